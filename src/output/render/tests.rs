//! The pictures show what they claim: colours decoded back from the PNGs.

use glam::DVec3;

use super::slab::stress_color;
use super::*;

/// A 4 x 3 grid of elements in the plane y = 0 (0.5 mm apart, 1 mm above the plate), one more
/// far outside the slab; horizontal bonds with stress `hoop`, the left column amorphous, the
/// two right columns a second fragment.
fn frame(hoop: f64) -> Frame {
    let mut f = Frame {
        time: 12e-6,
        ..Default::default()
    };
    for k in 0..12 {
        let (c, r) = (k % 4, k / 4);
        f.x.push(DVec3::new(c as f64 * 0.5e-3, 0.0, 1e-3 + r as f64 * 0.5e-3));
        f.radius.push(0.25e-3);
        f.phase.push(i32::from(c == 0));
        f.fragment.push(i32::from(c >= 2));
    }
    f.x.push(DVec3::new(0.0, 5e-3, 1e-3));
    f.radius.push(0.25e-3);
    f.phase.push(0);
    f.fragment.push(0);
    for r in 0..3u32 {
        for c in [0u32, 2] {
            f.bonds.push((4 * r + c, 4 * r + c + 1));
            // Left bonds amorphous-crystalline (label 2), right ones crystalline.
            f.label.push(if c == 0 { 2 } else { 0 });
            f.hoop.push(hoop);
        }
    }
    f.broken.push((f.x[1], f.x[2]));
    f
}

fn count(img: &image::RgbImage, x_max: u32, c: plotters::style::RGBColor) -> usize {
    img.enumerate_pixels()
        .filter(|(x, _, p)| {
            *x < x_max && (0..3).all(|k| (p[k] as i32 - [c.0, c.1, c.2][k] as i32).abs() <= 6)
        })
        .count()
}

#[test]
fn stress_colours_follow_the_sign() {
    assert_eq!(stress_color(0.0), plotters::style::RGBColor(247, 247, 247));
    assert_eq!(stress_color(-250e6), stress_color(-100e6));
    let red = stress_color(100e6);
    let blue = stress_color(-100e6);
    assert!(red.0 > 150 && red.2 < 60 && blue.2 > 150 && blue.0 < 60);
    let dir = tempfile::tempdir().unwrap();
    for (sign, shown, absent) in [(1.0, red, blue), (-1.0, blue, red)] {
        let files = render_all(&frame(sign * 150e6), dir.path(), 0.5e-3).unwrap();
        let img = image::open(&files[1]).unwrap().to_rgb8();
        let main = img.width() - super::slab::BAR_WIDTH;
        eprintln!(
            "hoop {sign:+}: {} px of the tension/compression colour in the slab",
            count(&img, main, shown)
        );
        assert!(
            count(&img, main, shown) > 200,
            "bonds drawn in the colour of their sign"
        );
        assert_eq!(count(&img, main, absent), 0, "no bond of the other sign");
        // The colour bar carries both ends of the scale.
        assert!(count(&img, img.width(), absent) > 100);
        // The broken bond is black; so are axes and text, but a thick segment adds pixels.
        assert!(count(&img, main, plotters::style::RGBColor(0, 0, 0)) > 300);
    }
}

#[test]
fn phase_slab_and_fragments_are_drawn() {
    let dir = tempfile::tempdir().unwrap();
    let files = render_all(&frame(0.0), dir.path(), 0.5e-3).unwrap();
    let phases = image::open(&files[0]).unwrap().to_rgb8();
    let w = phases.width();
    let crystalline = count(&phases, w, plotters::style::RGBColor(158, 188, 218));
    let amorphous = count(&phases, w, plotters::style::RGBColor(240, 200, 120));
    let interface = count(&phases, w, plotters::style::RGBColor(215, 25, 28));
    eprintln!(
        "phases: {crystalline} crystalline px, {amorphous} amorphous px, {interface} interface px"
    );
    // Three crystalline columns against one amorphous one (legend markers add a few pixels).
    assert!(
        amorphous > 500 && crystalline > 2 * amorphous,
        "{crystalline} {amorphous}"
    );
    assert!(interface > 50, "interface bonds in their label colour");

    let frags = image::open(&files[2]).unwrap().to_rgb8();
    assert_eq!(frags.dimensions(), (900, 700));
    // Shaded spheres: many distinct tones of each fragment's hue.
    let tones = |warm: bool| {
        let mut set = std::collections::BTreeSet::new();
        for p in frags.pixels() {
            let is = if warm {
                p[0] > p[2] + 40
            } else {
                p[2] > p[0] + 40
            };
            if is {
                set.insert((p[0], p[1], p[2]));
            }
        }
        set.len()
    };
    assert!(
        tones(true) > 20 && tones(false) > 20,
        "{} {}",
        tones(true),
        tones(false)
    );
}
