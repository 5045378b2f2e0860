fn main() {
    let r: f64 = std::env::args().nth(1).unwrap().parse().unwrap();
    let mut params = shatter::params::Params::default();
    params.packing.bond_cutoff = 3.0;
    if let Some(c) = std::env::args().nth(2) {
        params.packing.packing_fraction = c.parse().unwrap();
    }
    let (s, st) = shatter::sample::amorphous::amorphous_sphere(r * 1e-3, &params, 1).unwrap();
    println!(
        "{}\n{}",
        st.describe(),
        serde_json::to_string(&st.generator).unwrap()
    );
    let rr = st.radius_m;
    for cut in [1.2, 1.3, 1.35, 1.4, 1.5, 1.6, 1.8, 3.0] {
        let ls: Vec<f64> = s
            .bonds
            .iter()
            .map(|b| s.rest_length(b) / 0.5e-3)
            .filter(|l| *l <= cut)
            .collect();
        // interior particles: |x| < R - 2d
        let mut deg = vec![0; s.len()];
        for b in &s.bonds {
            if s.rest_length(b) / 0.5e-3 <= cut {
                deg[b.i as usize] += 1;
                deg[b.j as usize] += 1;
            }
        }
        let inner: Vec<usize> = (0..s.len())
            .filter(|&k| s.position[k].length() < rr - 1.0e-3)
            .collect();
        let zin = inner.iter().map(|&k| deg[k]).sum::<usize>() as f64 / inner.len() as f64;
        println!(
            "cut {cut}: bpp {:.3} mean {:.4} interior z/2 {:.3}",
            ls.len() as f64 / s.len() as f64,
            ls.iter().sum::<f64>() / ls.len() as f64,
            zin / 2.0
        );
    }
}
