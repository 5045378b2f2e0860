use glam::DQuat;
use shatter::sample::packing::*;
fn main() {
    let r: f64 = std::env::args().nth(1).unwrap().parse::<f64>().unwrap() * 1e-3;
    let mut params = shatter::params::Params::default();
    if let Some(c) = std::env::args().nth(2) {
        params.packing.packing_fraction = c.parse().unwrap();
    }
    if let Some(c) = std::env::args().nth(3) {
        params.packing.settle_steps = c.parse().unwrap();
    }
    let d = params.elements.diameter_m;
    let n = (params.packing.packing_fraction * (2.0 * r / d).powi(3)) as usize;
    let spacing = d * (0.7405f64 / params.packing.initial_fraction).cbrt();
    let mut sites = shatter::sample::crystalline::hcp_sites(spacing, 2.0 * r, DQuat::IDENTITY);
    sites.sort_by(|a, b| a.length().total_cmp(&b.length()));
    sites.truncate(n);
    let ws = sites.iter().map(|s| s.length()).fold(0.0, f64::max) + 0.26e-3;
    let radii = vec![0.25e-3; n];
    let p = pack(
        &sites,
        &radii,
        &vec![true; n],
        Schedule {
            wall_start: ws,
            wall_end: r,
            grow_start: 1.0,
        },
        &params,
        5,
    )
    .unwrap();
    println!(
        "n {n} wall_start {ws:.5} wall {:.5} R {r} overlap {:.4} wall_ov {:.4} kin {:.3e} dt {:.3e} rebuilds {}",
        p.wall, p.max_overlap, p.max_wall_overlap, p.residual_kinetic, p.dt, p.rebuilds
    );
    let inside = p
        .position
        .iter()
        .filter(|x| x.length() + 0.25e-3 <= r)
        .count();
    println!(
        "inside R: {inside} fraction {:.4}",
        inside as f64 * (0.25e-3f64 / r).powi(3)
    );
}
