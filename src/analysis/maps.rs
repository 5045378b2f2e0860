//! Broken-bond maps (MODEL.md section 4, the paper's Fig. 8): the probability of a broken bond at
//! (x, y), the plane perpendicular to the impact axis z, in the sample's own frame.
//!
//! The broken bonds of all realizations at one energy, each at its initial position (the bond's
//! midpoint at t = 0, in the sample at rest as launched, see [`super::ensemble`]) projected on
//! the x-y plane, over a square [-R, R]^2 centred on the impact axis with [`MAP_BINS`] cells a
//! side, normalised so the cells sum to 1 (each cell is the probability that a broken bond lies
//! in it). Where a bond sat in the sample, not where it broke: bonds of flying fragments break
//! far from the sample, and the crack planes show only in the sample's frame. R is chosen by the
//! caller (the analysis uses [`map_half_width`] over all energies of a sample, so its maps share
//! one frame, which spans the sample).
//!
//! Each break is spread over the cells by a Gaussian of standard deviation sigma (the integral of
//! the kernel over each cell), sigma = one bond spacing ([`bond_spacing`]). The initial positions
//! of a crystal lie on a lattice, whose projected columns a plain histogram with cells near the
//! lattice period aliases into a checkerboard; the kernel damps the lattice's first harmonic, of
//! period p ~ 1.7 sigma for hcp, by exp(-2 pi^2 sigma^2 / p^2) < 1e-2, and blurs a crack plane
//! seen edge-on by less than one element.

use serde::Serialize;

use super::ensemble::{BreakRecord, RunRecord};

/// Cells per side of a broken-bond map.
pub const MAP_BINS: usize = 40;

/// Half-width of the kernel's support, in standard deviations (the mass beyond, 6e-5 per axis,
/// is left out and the map renormalised).
const KERNEL_REACH: f64 = 4.0;

/// A normalised broken-bond map.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BrokenBondMap {
    /// Collision energy, J.
    pub energy_j: f64,
    /// Realizations at that energy.
    pub realizations: usize,
    /// Breaks counted.
    pub breaks: usize,
    /// Half-width R of the square, m (x and y in [-R, R]).
    pub half_width_m: f64,
    /// Cells per side.
    pub bins: usize,
    /// Standard deviation of the Gaussian each break is spread over, m (0: a plain histogram).
    pub kernel_m: f64,
    /// Probability per cell, row-major with y the row: `probability[iy * bins + ix]`.
    #[serde(skip)]
    pub probability: Vec<f64>,
}

impl BrokenBondMap {
    /// Cell width, m.
    pub fn cell_m(&self) -> f64 {
        2.0 * self.half_width_m / self.bins as f64
    }

    /// Lower-left corner (x, y) of cell (ix, iy), m.
    pub fn cell_origin(&self, ix: usize, iy: usize) -> (f64, f64) {
        let c = self.cell_m();
        (
            -self.half_width_m + ix as f64 * c,
            -self.half_width_m + iy as f64 * c,
        )
    }

    /// The largest cell probability.
    pub fn max_probability(&self) -> f64 {
        self.probability.iter().copied().fold(0.0, f64::max)
    }
}

/// The initial (x, y) of a break, m, when it is recorded and finite.
fn initial_xy(b: &BreakRecord) -> Option<(f64, f64)> {
    let p = b.initial_position?;
    (p.x.is_finite() && p.y.is_finite()).then_some((p.x, p.y))
}

/// The largest distance from the impact axis of any broken bond's initial position in
/// `records`, m (0 without one): where bonds break all through the sample, its radius less
/// about half an element.
pub fn map_half_width<'a>(records: impl IntoIterator<Item = &'a RunRecord>) -> f64 {
    records
        .into_iter()
        .flat_map(|r| r.breaks.iter())
        .filter_map(initial_xy)
        .map(|(x, y)| x.hypot(y))
        .fold(0.0, f64::max)
}

/// Whether any break of `records` has its initial position recorded.
pub fn has_initial_positions<'a>(records: impl IntoIterator<Item = &'a RunRecord>) -> bool {
    records
        .into_iter()
        .flat_map(|r| r.breaks.iter())
        .any(|b| b.initial_position.is_some())
}

/// The mean distance between bond midpoints in a ball of radius `radius_m` holding `n_bonds`
/// bonds, (4/3 pi R^3 / N_b)^(1/3), m (0 without bonds): half an element diameter in the hcp
/// sample (0.25 mm for elements of 0.5 mm, 6 bonds each).
pub fn bond_spacing(radius_m: f64, n_bonds: usize) -> f64 {
    if n_bonds == 0 || !(radius_m > 0.0 && radius_m.is_finite()) {
        return 0.0;
    }
    (4.0 / 3.0 * std::f64::consts::PI * radius_m.powi(3) / n_bonds as f64).cbrt()
}

/// The error function, by Abramowitz & Stegun 7.1.26 (absolute error below 1.5e-7).
fn erf(x: f64) -> f64 {
    const P: f64 = 0.327_591_1;
    const A: [f64; 5] = [
        0.254_829_592,
        -0.284_496_736,
        1.421_413_741,
        -1.453_152_027,
        1.061_405_429,
    ];
    let t = 1.0 / (1.0 + P * x.abs());
    let poly = A.iter().rev().fold(0.0, |acc, a| acc * t + a) * t;
    let y = 1.0 - poly * (-x * x).exp();
    if x < 0.0 { -y } else { y }
}

/// The share of a unit Gaussian kernel at `x` (standard deviation `sigma`) in each cell along
/// one axis of `bins` cells of width `cell` from `lo`: (first cell, shares) over the cells
/// within [`KERNEL_REACH`] sigma; the one cell holding `x` when `sigma` is 0.
fn shares(x: f64, lo: f64, cell: f64, bins: usize, sigma: f64) -> (usize, Vec<f64>) {
    let index = |v: f64| (((v - lo) / cell).floor().max(0.0) as usize).min(bins - 1);
    if sigma <= 0.0 {
        return (index(x), vec![1.0]);
    }
    let (first, last) = (
        index(x - KERNEL_REACH * sigma),
        index(x + KERNEL_REACH * sigma),
    );
    let cdf = |v: f64| 0.5 * (1.0 + erf((v - x) / (sigma * std::f64::consts::SQRT_2)));
    let w = (first..=last)
        .map(|i| {
            let a = lo + i as f64 * cell;
            cdf(a + cell) - cdf(a)
        })
        .collect();
    (first, w)
}

/// The map of the initial positions of the breaks of `runs` over [-half_width, half_width]^2,
/// each spread by a Gaussian of standard deviation `kernel_m` (0: a plain histogram); `None`
/// without finite initial positions or with a non-positive half-width. Breaks outside the square
/// are left out.
pub fn broken_bond_map(
    runs: &[&RunRecord],
    energy_j: f64,
    half_width_m: f64,
    bins: usize,
    kernel_m: f64,
) -> Option<BrokenBondMap> {
    if !(half_width_m > 0.0 && half_width_m.is_finite()) || bins == 0 {
        return None;
    }
    let sigma = if kernel_m.is_finite() {
        kernel_m.max(0.0)
    } else {
        0.0
    };
    let mut weight = vec![0.0f64; bins * bins];
    let cell = 2.0 * half_width_m / bins as f64;
    let mut total = 0usize;
    for (x, y) in runs
        .iter()
        .flat_map(|r| r.breaks.iter())
        .filter_map(initial_xy)
    {
        if x.abs() > half_width_m || y.abs() > half_width_m {
            continue;
        }
        let (ix0, wx) = shares(x, -half_width_m, cell, bins, sigma);
        let (iy0, wy) = shares(y, -half_width_m, cell, bins, sigma);
        for (dy, wy) in wy.iter().enumerate() {
            let row = &mut weight[(iy0 + dy) * bins..(iy0 + dy + 1) * bins];
            for (dx, wx) in wx.iter().enumerate() {
                row[ix0 + dx] += wx * wy;
            }
        }
        total += 1;
    }
    let sum: f64 = weight.iter().sum();
    if total == 0 || sum <= 0.0 {
        return None;
    }
    Some(BrokenBondMap {
        energy_j,
        realizations: runs.len(),
        breaks: total,
        half_width_m,
        bins,
        kernel_m: sigma,
        probability: weight.iter().map(|w| w / sum).collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::ensemble_stats::tests::record;
    use crate::specimen::BondLabel;
    use glam::DVec3;

    /// A run whose bonds sat at `points` (x, y) at t = 0 and broke far away, as in a fragment
    /// flying off: 0.3 m out, well outside any square the initial positions span.
    fn with_breaks(points: &[(f64, f64)]) -> RunRecord {
        let mut r = record("s", 60.0, 0, 0.5);
        r.breaks = points
            .iter()
            .map(|&(x, y)| BreakRecord {
                time_s: 1e-6,
                position: DVec3::new(x + 0.3, y - 0.3, 3e-3),
                direction: DVec3::X,
                initial_position: Some(DVec3::new(x, y, 3e-3)),
                label: BondLabel::Amorphous,
            })
            .collect();
        r
    }

    #[test]
    fn map_sums_to_one_and_puts_breaks_at_their_initial_positions() {
        let a = with_breaks(&[(0.0, 0.0), (7e-3, -7e-3), (-1e-2, 0.0), (0.0, 0.0)]);
        let mut b = with_breaks(&[(3e-3, 1e-3), (f64::NAN, 0.0), (0.0, 0.0)]);
        // A break without a recorded initial position is left out.
        b.breaks[2].initial_position = None;
        let r = map_half_width([&a, &b]);
        assert_eq!(r, 1e-2);
        let m = broken_bond_map(&[&a, &b], 60.0, r, 10, 0.0).unwrap();
        assert_eq!(m.breaks, 5);
        let sum: f64 = m.probability.iter().sum();
        assert!((sum - 1.0).abs() < 1e-12, "{sum}");
        // Cells of 2 mm: (0, 0) lies at the lower-left corner of cell (5, 5), two breaks of
        // five; (7 mm, -7 mm) in cell (8, 1); (-10 mm, 0) on the left edge, in (0, 5); (3 mm,
        // 1 mm) in (6, 5).
        let p = |ix: usize, iy: usize| m.probability[iy * 10 + ix];
        assert!((p(5, 5) - 0.4).abs() < 1e-12);
        for (ix, iy) in [(8, 1), (0, 5), (6, 5)] {
            assert!((p(ix, iy) - 0.2).abs() < 1e-12, "cell ({ix}, {iy})");
        }
        let (x, y) = m.cell_origin(5, 5);
        assert!(x.abs() < 1e-15 && y.abs() < 1e-15);
        assert!((m.max_probability() - 0.4).abs() < 1e-12);
        assert!(has_initial_positions([&a]));
    }

    #[test]
    fn the_frame_spans_the_sample_not_where_fragments_fly() {
        // Initial positions fill a 3 mm disk (a sunflower spiral); the breaks happen 13 times
        // farther out, up to 39 mm. The frame is the outermost point's distance,
        // R sqrt(1 - 1 / (2 n)) = 0.99937 R: the disk, not where the bonds broke.
        let radius = 3e-3;
        let n = 400;
        let mut run = with_breaks(&[]);
        run.breaks = (0..n)
            .map(|k| {
                let rho = radius * ((k as f64 + 0.5) / n as f64).sqrt();
                let phi = 2.399_963 * k as f64;
                let p0 = DVec3::new(rho * phi.cos(), rho * phi.sin(), 1e-3);
                BreakRecord {
                    time_s: 1e-6,
                    position: p0 * 13.0,
                    direction: DVec3::Z,
                    initial_position: Some(p0),
                    label: BondLabel::Crystalline,
                }
            })
            .collect();
        let r = map_half_width([&run]);
        assert!(r <= radius && r > 0.998 * radius, "{r}");
        let m = broken_bond_map(&[&run], 60.0, r, MAP_BINS, 0.0).unwrap();
        assert_eq!(m.breaks, n);
    }

    #[test]
    fn erf_matches_tabulated_values() {
        // Abramowitz & Stegun, Table 7.1; the approximation is good to 1.5e-7.
        for (x, e) in [
            (0.0, 0.0),
            (0.5, 0.520_499_877_8),
            (1.0, 0.842_700_792_9),
            (2.0, 0.995_322_265_0),
            (3.5, 0.999_999_256_9),
        ] {
            assert!((erf(x) - e).abs() < 1.5e-7, "erf({x}) = {}", erf(x));
            assert!((erf(-x) + e).abs() < 1.5e-7, "erf(-{x}) = {}", erf(-x));
        }
    }

    /// Bonds on a rectangular lattice (0.433 mm by 0.375 mm, the projected spacings of an hcp
    /// lattice of 0.5 mm elements) filling a 3 mm disk, each broken once.
    fn lattice_run() -> RunRecord {
        let (px, py) = (0.433e-3, 0.375e-3);
        let mut pts = Vec::new();
        for i in -8..=8 {
            for j in -9..=9 {
                let (x, y) = (i as f64 * px + 1e-4, j as f64 * py + 5e-5);
                if x.hypot(y) <= 3e-3 {
                    pts.push((x, y));
                }
            }
        }
        with_breaks(&pts)
    }

    #[test]
    fn the_kernel_removes_the_lattice_checkerboard() {
        // 40 cells of 0.15 mm over the disk: a plain histogram puts 0, 1 or 2 lattice points
        // in a cell (a relative spread of 2.5 measured); the kernel of one bond spacing (0.25
        // mm) damps the lattice's longest period by exp(-2 pi^2 (0.25 / 0.433)^2) = 1.4e-3,
        // so cells away from the rim hold the same probability to that order (0.25% measured;
        // 1% allowed).
        let run = lattice_run();
        let interior = |m: &BrokenBondMap| -> Vec<f64> {
            let c = m.cell_m();
            let mut v = Vec::new();
            for iy in 0..m.bins {
                for ix in 0..m.bins {
                    let (x, y) = m.cell_origin(ix, iy);
                    if (x + 0.5 * c).hypot(y + 0.5 * c) < 3e-3 - 4.0 * 0.25e-3 - c {
                        v.push(m.probability[iy * m.bins + ix]);
                    }
                }
            }
            v
        };
        let spread = |v: &[f64]| {
            let mean = v.iter().sum::<f64>() / v.len() as f64;
            let worst = v.iter().map(|p| (p / mean - 1.0).abs()).fold(0.0, f64::max);
            (mean, worst)
        };
        let plain = broken_bond_map(&[&run], 60.0, 3e-3, MAP_BINS, 0.0).unwrap();
        let smooth = broken_bond_map(&[&run], 60.0, 3e-3, MAP_BINS, 0.25e-3).unwrap();
        let (v0, v1) = (interior(&plain), interior(&smooth));
        assert!(v1.len() > 400, "{} interior cells", v1.len());
        assert!(spread(&v0).1 > 1.0, "plain: {:?}", spread(&v0));
        assert!(spread(&v1).1 < 1e-2, "smoothed: {:?}", spread(&v1));
        let sum: f64 = smooth.probability.iter().sum();
        assert!((sum - 1.0).abs() < 1e-12);
        assert_eq!((smooth.breaks, smooth.kernel_m), (plain.breaks, 0.25e-3));
    }

    #[test]
    fn the_kernel_keeps_a_break_where_it_was() {
        // One break off-centre: the smoothed map's centroid is the break's position, up to the
        // cells' discreteness and erf's 1.5e-7 (5e-9 m measured; 1e-7 m, 1/1500 of a cell).
        let run = with_breaks(&[(0.31e-3, -0.17e-3)]);
        let m = broken_bond_map(&[&run], 60.0, 3e-3, MAP_BINS, 0.25e-3).unwrap();
        let c = m.cell_m();
        let (mut mx, mut my) = (0.0, 0.0);
        for iy in 0..m.bins {
            for ix in 0..m.bins {
                let (x, y) = m.cell_origin(ix, iy);
                mx += m.probability[iy * m.bins + ix] * (x + 0.5 * c);
                my += m.probability[iy * m.bins + ix] * (y + 0.5 * c);
            }
        }
        assert!(
            (mx - 0.31e-3).abs() < 1e-7 && (my + 0.17e-3).abs() < 1e-7,
            "{mx} {my}"
        );
        assert!(
            m.max_probability() < 0.2,
            "spread over cells: {}",
            m.max_probability()
        );
    }

    #[test]
    fn the_bond_spacing_of_an_hcp_ball() {
        // The 3 mm hcp ball: 1,261 elements, 6 bonds each in the bulk; spacing about half the
        // 0.5 mm diameter, (sqrt 2 / d^3 * 6)^(-1/3) = 0.49 d in the bulk.
        let s = bond_spacing(3e-3, 6 * 1261);
        assert!((s / 0.5e-3 - 0.49).abs() < 0.03, "{s}");
        assert_eq!(bond_spacing(3e-3, 0), 0.0);
    }

    #[test]
    fn no_breaks_is_none() {
        let a = with_breaks(&[]);
        assert!(broken_bond_map(&[&a], 60.0, 1e-2, 10, 0.0).is_none());
        assert!(broken_bond_map(&[&a], 60.0, 0.0, 10, 0.0).is_none());
        assert_eq!(map_half_width([&a]), 0.0);
        assert!(!has_initial_positions([&a]));
        // Breaks without initial positions (an older database) make no map either.
        let mut b = with_breaks(&[(1e-3, 1e-3)]);
        b.breaks[0].initial_position = None;
        assert!(!has_initial_positions([&b]));
        assert_eq!(map_half_width([&b]), 0.0);
        assert!(broken_bond_map(&[&b], 60.0, 1e-2, 10, 0.0).is_none());
    }
}
