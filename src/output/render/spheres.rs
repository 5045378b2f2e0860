//! The two largest fragments in 3D (the paper's Fig. 4): each particle a sphere, orthographic
//! view from an oblique direction, Lambert shading under one directional light, spheres painted
//! far to near (painter's algorithm). The fragments are pulled apart along y so both show.

use std::path::Path;

use glam::DVec3;
use plotters::prelude::*;

use super::{Frame, plot_err};
use crate::plot::{FONT, register_font};
use crate::{Error, Result};

/// Image size, px.
const SIZE: (u32, u32) = (900, 700);
/// Height of the title band, px.
const TITLE: u32 = 50;
/// Share of the light that is ambient (unshaded).
const AMBIENT: f64 = 0.25;
/// Fragment colours, largest first.
const COLORS: [(f64, f64, f64); 2] = [(230.0, 120.0, 40.0), (60.0, 120.0, 200.0)];

/// An orthographic camera: screen axes `right`, `up`, and `toward` the viewer.
struct Camera {
    right: DVec3,
    up: DVec3,
    toward: DVec3,
}

impl Camera {
    /// The viewer in front (-y side) turned by azimuth `az` about z and raised by elevation
    /// `el` (radians); z points up on screen.
    fn oblique(az: f64, el: f64) -> Self {
        let toward = DVec3::new(el.cos() * az.sin(), -el.cos() * az.cos(), el.sin());
        let right = DVec3::Z.cross(toward).normalize();
        let up = toward.cross(right);
        Self { right, up, toward }
    }
}

/// A sphere to draw: centre, radius (m), fragment index.
struct Ball {
    c: DVec3,
    r: f64,
    frag: usize,
}

/// Renders the largest two fragments of `frame` (one if there is only one) to `path`.
pub fn largest_fragments(f: &Frame, path: &Path) -> Result<()> {
    register_font();
    let n_frag = f.fragment.iter().copied().max().map_or(0, |m| m + 1) as usize;
    let shown = n_frag.min(2);
    if shown == 0 {
        return Err(Error::InvalidInput("the snapshot has no particles".into()));
    }
    // Members, mass (uniform density: r^3) and centre of each shown fragment.
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); shown];
    for (k, &fr) in f.fragment.iter().enumerate() {
        if (fr as usize) < shown {
            members[fr as usize].push(k);
        }
    }
    let total: f64 = f.radius.iter().map(|r| r.powi(3)).sum();
    let mut balls = Vec::new();
    let mut extent = [0.0f64; 2];
    let mut mass = [0.0; 2];
    for (fr, ks) in members.iter().enumerate() {
        let m: f64 = ks.iter().map(|&k| f.radius[k].powi(3)).sum();
        let com = ks
            .iter()
            .map(|&k| f.x[k] * f.radius[k].powi(3))
            .sum::<DVec3>()
            / m;
        mass[fr] = m / total;
        for &k in ks {
            extent[fr] = extent[fr].max((f.x[k] - com).length() + f.radius[k]);
            balls.push(Ball {
                c: f.x[k] - com,
                r: f.radius[k],
                frag: fr,
            });
        }
    }
    // Pull apart along y: the largest at -y, the second at +y, a tenth of their size between.
    if shown == 2 {
        let gap = 0.1 * (extent[0] + extent[1]);
        let shift = [-(extent[0] + 0.5 * gap), extent[1] + 0.5 * gap];
        for b in &mut balls {
            b.c.y += shift[b.frag];
        }
    }
    let cam = Camera::oblique(35f64.to_radians(), 20f64.to_radians());
    let (w, h) = (SIZE.0, SIZE.1 - TITLE);
    let (mut lo, mut hi) = (DVec3::splat(f64::MAX), DVec3::splat(f64::MIN));
    for b in &balls {
        let p = DVec3::new(b.c.dot(cam.right), b.c.dot(cam.up), 0.0);
        lo = lo.min(p - DVec3::splat(b.r));
        hi = hi.max(p + DVec3::splat(b.r));
    }
    let span = hi - lo;
    let scale = 0.9 * (w as f64 / span.x).min(h as f64 / span.y);
    let centre = 0.5 * (lo + hi);
    let to_px = |p: DVec3| {
        (
            w as f64 / 2.0 + (p.dot(cam.right) - centre.x) * scale,
            h as f64 / 2.0 - (p.dot(cam.up) - centre.y) * scale,
        )
    };
    // Far to near.
    balls.sort_by(|a, b| a.c.dot(cam.toward).total_cmp(&b.c.dot(cam.toward)));
    let light = (0.5 * cam.right + 0.7 * cam.up + cam.toward).normalize();
    let mut img = vec![255u8; (w * h * 3) as usize];
    for b in &balls {
        let (cx, cy) = to_px(b.c);
        let rp = b.r * scale;
        let (x0, x1) = (
            (cx - rp).floor().max(0.0) as i64,
            (cx + rp).ceil().min(w as f64 - 1.0) as i64,
        );
        let (y0, y1) = (
            (cy - rp).floor().max(0.0) as i64,
            (cy + rp).ceil().min(h as f64 - 1.0) as i64,
        );
        let base = COLORS[b.frag];
        for py in y0..=y1 {
            for px in x0..=x1 {
                let (dx, dy) = ((px as f64 + 0.5 - cx) / rp, (py as f64 + 0.5 - cy) / rp);
                let d2 = dx * dx + dy * dy;
                if d2 > 1.0 {
                    continue;
                }
                let normal = dx * cam.right - dy * cam.up + (1.0 - d2).sqrt() * cam.toward;
                let shade = AMBIENT + (1.0 - AMBIENT) * normal.dot(light).max(0.0);
                let at = ((py as u32 * w + px as u32) * 3) as usize;
                img[at] = (base.0 * shade) as u8;
                img[at + 1] = (base.1 * shade) as u8;
                img[at + 2] = (base.2 * shade) as u8;
            }
        }
    }
    let bar_mm = nice_length(0.25 * w as f64 / scale * 1e3);
    let draw = || -> std::result::Result<(), String> {
        let root = BitMapBackend::new(path, SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let image = BitMapElement::with_owned_buffer((0, TITLE as i32), (w, h), img)
            .ok_or("image buffer of the wrong size")?;
        root.draw(&image).map_err(|e| e.to_string())?;
        let title = if shown == 2 {
            format!(
                "Two largest fragments at t = {:.1} us: m1/M = {:.3} (orange), m2/M = {:.3} (blue)",
                f.time * 1e6,
                mass[0],
                mass[1]
            )
        } else {
            format!(
                "One fragment at t = {:.1} us: m/M = {:.3}",
                f.time * 1e6,
                mass[0]
            )
        };
        root.draw_text(&title, &(FONT, 19).into_font().color(&BLACK), (15, 15))
            .map_err(|e| e.to_string())?;
        let len = (bar_mm * 1e-3 * scale).round() as i32;
        let (x, y) = (30, SIZE.1 as i32 - 30);
        root.draw(&Rectangle::new([(x, y), (x + len, y + 6)], BLACK.filled()))
            .map_err(|e| e.to_string())?;
        root.draw_text(
            &format!("{bar_mm} mm"),
            &(FONT, 15).into_font().color(&BLACK),
            (x, y - 22),
        )
        .map_err(|e| e.to_string())?;
        root.draw_text(
            "pulled apart along y; view from azimuth 35°, elevation 20°",
            &(FONT, 13).into_font().color(&RGBColor(90, 90, 90)),
            (x + len + 30, y - 10),
        )
        .map_err(|e| e.to_string())?;
        root.present().map_err(|e| e.to_string())
    };
    draw().map_err(|e| plot_err(path, e))
}

/// The largest 1, 2 or 5 times a power of ten not above `x` (for a scale bar).
pub fn nice_length(x: f64) -> f64 {
    let p = 10f64.powf(x.log10().floor());
    [5.0, 2.0, 1.0]
        .into_iter()
        .map(|m| m * p)
        .find(|&v| v <= x)
        .unwrap_or(p)
}
