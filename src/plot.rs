//! Plotting foundation: an embedded font, so PNG and SVG figures need no system fontconfig.
//!
//! Every figure in the project draws with plotters. Call [`register_font`] once before
//! drawing text (it is idempotent and cheap); then use the family name [`FONT`] with any
//! backend. The font is DejaVu Sans (assets/fonts, Bitstream Vera / public-domain licence,
//! see `assets/fonts/DejaVu-LICENSE.txt`).

use std::sync::Once;

use plotters::style::{FontStyle, register_font as plotters_register_font};

/// Family name under which the embedded font is registered.
pub const FONT: &str = "sans-serif";

static FONT_BYTES: &[u8] = include_bytes!("../assets/fonts/DejaVuSans.ttf");

/// Registers the embedded DejaVu Sans as [`FONT`] (normal, bold and italic styles).
pub fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        for style in [
            FontStyle::Normal,
            FontStyle::Bold,
            FontStyle::Italic,
            FontStyle::Oblique,
        ] {
            // The bytes are a valid TrueType font, checked by the unit test below; a failure
            // here would only mean text is not drawn, so it is not fatal.
            let _ = plotters_register_font(FONT, style, FONT_BYTES);
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use plotters::prelude::*;

    #[test]
    fn font_renders_text_to_png_and_svg() {
        register_font();
        let dir = tempfile::tempdir().unwrap();
        let png = dir.path().join("t.png");
        {
            let root = BitMapBackend::new(&png, (200, 80)).into_drawing_area();
            root.fill(&WHITE).unwrap();
            root.draw_text("m_1st / M", &(FONT, 20).into_font().color(&BLACK), (10, 30))
                .unwrap();
            root.present().unwrap();
        }
        assert!(std::fs::metadata(&png).unwrap().len() > 100);
        // The glyphs really are drawn: some pixels of a white canvas turn dark.
        let mut buf = vec![255u8; 200 * 80 * 3];
        {
            let root = BitMapBackend::with_buffer(&mut buf, (200, 80)).into_drawing_area();
            root.draw_text("m_1st / M", &(FONT, 20).into_font().color(&BLACK), (10, 30))
                .unwrap();
        }
        let dark = buf.chunks(3).filter(|p| p[0] < 128).count();
        assert!(
            dark > 50,
            "only {dark} dark pixels: the font did not render"
        );
        let mut svg = String::new();
        {
            let root = SVGBackend::with_string(&mut svg, (200, 80)).into_drawing_area();
            root.draw_text("K (J)", &(FONT, 20).into_font().color(&BLACK), (10, 30))
                .unwrap();
        }
        assert!(svg.contains("K (J)"));
    }
}
