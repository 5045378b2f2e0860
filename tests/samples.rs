//! The amorphous and multiphase generators: targets on a reduced radius, no overlapping grains,
//! particles inside the sphere, label counts consistent with phases, stress-free start,
//! determinism.
//!
//! Reduced sizes: the amorphous sphere has R = 4 mm (8 diameters, ~2,600 particles) instead of
//! 12 mm. Its surface layer, about one diameter thick, holds ~1/3 of the particles (vs ~1/8 at
//! 12 mm) and is looser and less bonded, so the whole-sample fraction and bonds per particle sit
//! lower than at the paper's size; the targets are checked on the interior (more than two
//! diameters from the surface) where the bulk structure is, and the whole sample gets the
//! bounds the surface allows.

use std::sync::OnceLock;

use shatter::dem::Simulation;
use shatter::params::Params;
use shatter::sample::amorphous::amorphous_sphere;
use shatter::sample::multiphase::multiphase_sphere;
use shatter::sample::stats::SampleStats;
use shatter::sample::{BondLabel, Phase, Sample, sphere_volume};

const D: f64 = 0.5e-3;

fn amorphous() -> &'static (Sample, SampleStats) {
    static S: OnceLock<(Sample, SampleStats)> = OnceLock::new();
    S.get_or_init(|| amorphous_sphere(4e-3, &Params::default(), 7).unwrap())
}

/// A 6 mm multiphase sphere with the grain size of the paper's (100 grains per 12.7 mm).
fn multiphase() -> &'static (Sample, SampleStats) {
    static S: OnceLock<(Sample, SampleStats)> = OnceLock::new();
    S.get_or_init(|| {
        let (s, st, _) = multiphase_sphere(6e-3, &Params::default(), 3).unwrap();
        (s, st)
    })
}

fn degrees(s: &Sample) -> Vec<usize> {
    let mut deg = vec![0; s.len()];
    for b in &s.bonds {
        deg[b.i as usize] += 1;
        deg[b.j as usize] += 1;
    }
    deg
}

/// Every particle inside the sphere, no two overlapping, bonds i < j unique.
fn check_geometry(s: &Sample, radius: f64) {
    for (p, r) in s.position.iter().zip(&s.radius) {
        assert!(
            p.length() + r <= radius * (1.0 + 1e-9),
            "particle at {p} outside R = {radius}"
        );
    }
    let grid = shatter::spatial::CellGrid::new(&s.position, D);
    let close = grid.pairs(&s.position, |i, j, d| d < s.radius[i] + s.radius[j] - 1e-12);
    assert!(
        close.is_empty(),
        "{} overlapping pairs, e.g. {:?}",
        close.len(),
        close.first()
    );
    let mut seen = std::collections::HashSet::new();
    for b in &s.bonds {
        assert!(b.i < b.j);
        assert!(seen.insert((b.i, b.j)), "duplicate bond {}-{}", b.i, b.j);
    }
}

/// At t = 0 every bond is at its rest length and no force acts anywhere.
fn check_stress_free(s: &Sample) {
    // Lifted clear of the plate z = 0.
    let mut s = s.clone();
    let lift = glam::DVec3::Z * 0.1;
    s.position.iter_mut().for_each(|p| *p += lift);
    let sim = Simulation::new(&s, &Params::default(), 1).unwrap();
    let f_max = sim
        .particles
        .f
        .iter()
        .map(|f| f.length())
        .fold(0.0, f64::max);
    let t_max = sim
        .particles
        .t
        .iter()
        .map(|t| t.length())
        .fold(0.0, f64::max);
    // A bond strained by 1e-3 carries E A eps ~ 1 N; round-off of the rest lengths leaves
    // forces some 1e-12 of that.
    assert!(f_max < 1e-9, "a force of {f_max} N acts at rest");
    assert!(t_max < 1e-12, "a torque of {t_max} N m acts at rest");
    assert!(
        sim.bond_energy() < 1e-18,
        "bond energy {} J at rest",
        sim.bond_energy()
    );
}

#[test]
fn amorphous_sample_meets_the_paper_targets() {
    let (s, st) = amorphous();
    let radius = st.radius_m;
    // Jammed slightly beyond the requested radius at most (the wall holds against the packing).
    assert!((4e-3..4.2e-3).contains(&radius), "radius {radius}");
    check_geometry(s, radius);
    assert!(s.phase.iter().all(|p| *p == Phase::Amorphous));
    assert!(s.bonds.iter().all(|b| b.label == BondLabel::Amorphous));
    // Whole sample: random packings in a sphere of 8 diameters reach 0.57-0.62.
    assert!(
        (0.56..0.66).contains(&st.packing_fraction),
        "{}",
        st.packing_fraction
    );
    assert!(
        (1.0..1.12).contains(&st.mean_bond_length_diameters),
        "{}",
        st.mean_bond_length_diameters
    );
    // Interior: bonds per particle (half the coordination) as the paper's 6.3-7.5.
    let deg = degrees(s);
    let inner: Vec<usize> = (0..s.len())
        .filter(|&k| s.position[k].length() < radius - 2.0 * D)
        .collect();
    assert!(inner.len() > 500);
    let bpp = inner.iter().map(|&k| deg[k]).sum::<usize>() as f64 / inner.len() as f64 / 2.0;
    assert!(
        (6.3..7.5).contains(&bpp),
        "interior bonds per particle {bpp}"
    );
    // Interior solid fraction in a sphere of radius R - 2d, by particle volume.
    let ri = radius - 2.0 * D;
    let v: f64 = s
        .position
        .iter()
        .zip(&s.radius)
        .filter(|(p, _)| p.length() < ri)
        .map(|(_, r)| sphere_volume(*r))
        .sum();
    let phi = v / (sphere_volume(ri));
    // The wall holds the packing at a pressure that leaves overlaps of up to the inflation;
    // in an 8-diameter sphere that pressure reaches the whole interior and packs it ~0.01
    // denser than the 12 mm sphere as a whole (0.630).
    assert!(
        (0.60..0.67).contains(&phi),
        "interior packing fraction {phi}"
    );
    check_stress_free(s);
}

#[test]
fn multiphase_sample_has_crystallites_labels_and_no_overlaps() {
    let (s, st) = multiphase();
    let radius = st.radius_m;
    check_geometry(s, radius);
    // Labels follow phases and grains.
    for b in &s.bonds {
        let (i, j) = (b.i as usize, b.j as usize);
        let expected = match (s.grain[i] >= 0, s.grain[j] >= 0) {
            (true, true) if s.grain[i] == s.grain[j] => BondLabel::Crystalline,
            (true, true) => BondLabel::InterCrystalline,
            (false, false) => BondLabel::Amorphous,
            _ => BondLabel::AmorphousCrystalline,
        };
        assert_eq!(b.label, expected, "bond {i}-{j}");
        assert_eq!(s.phase[i] == Phase::Crystalline, s.grain[i] >= 0);
        if b.label == BondLabel::Crystalline {
            // Crystallites are hcp: same-grain bonds join nearest neighbors only.
            assert!((s.rest_length(b) - D).abs() < 1e-9 * D);
        }
    }
    let counts = &st.label_counts;
    assert_eq!(counts.values().sum::<usize>(), s.bonds.len());
    for label in [
        "crystalline",
        "amorphous_crystalline",
        "inter_crystalline",
        "amorphous",
    ] {
        assert!(counts[label] > 0, "no {label} bonds: {counts:?}");
    }
    let g = &st.generator;
    let amorphous = st.phase_volume_fractions["amorphous"];
    assert_eq!(
        st.phase_volume_fractions["crystalline"],
        g["grain_volume_fraction"].as_f64().unwrap()
    );
    // Paper: 0.2 +- 0.05 at its size; the 6 mm sphere holds only ~11 grains, so the fraction
    // fluctuates more: 0.2 +- 0.1.
    assert!(
        (0.1..0.3).contains(&amorphous),
        "amorphous volume fraction {amorphous}"
    );
    let grains = g["grains"].as_u64().unwrap();
    assert_eq!(
        grains, 11,
        "100 grains per 12.7 mm sphere, scaled by volume"
    );
    let crystallites = st.crystallites.as_ref().unwrap();
    assert!(crystallites.in_sample as u64 >= grains - 1);
    // The matrix holds its share of the elements: 12-17% of the volume at the random packing's
    // density against the crystal's 0.74 would give 9-13%; the thin gaps between grains stay
    // empty, and seeds 3-5 give 5.9-9.1%. A matrix grown with one growth for all, stopped by
    // the first pocket to jam, held 2.7%.
    let share = s.phase.iter().filter(|p| **p == Phase::Amorphous).count() as f64 / s.len() as f64;
    assert!(share > 0.04, "amorphous share of the elements {share}");
    check_stress_free(s);
}

/// The statistics of sample.json, recounted from the sample: per-label bonds and lengths, and
/// the bonds inside and around the whole crystallites.
#[test]
fn sample_statistics_match_a_recount() {
    let (s, st) = multiphase();
    let n = s.len() as f64;
    let per_label: f64 = st.bonds_per_element_by_label.values().sum();
    assert!((per_label - st.bonds_per_particle).abs() < 1e-12);
    for label in BondLabel::ALL {
        let bonds: Vec<_> = s.bonds.iter().filter(|b| b.label == label).collect();
        let key = label.as_str();
        assert_eq!(
            st.bonds_per_element_by_label[key],
            bonds.len() as f64 / n,
            "{key}"
        );
        let Some(reported) = st.mean_bond_length_by_label_m.get(key) else {
            assert!(bonds.is_empty(), "{key} has bonds but no mean length");
            continue;
        };
        let mean = bonds.iter().map(|b| s.rest_length(b)).sum::<f64>() / bonds.len() as f64;
        assert!((reported - mean).abs() < 1e-12 * mean, "{key}");
        assert!((st.mean_bond_length_by_label_diameters[key] - mean / D).abs() < 1e-9);
    }
    // Crystallites, recounted from the particles' grain ids and the bonds over the grains the
    // generator names whole.
    let c = st.crystallites.as_ref().unwrap();
    assert!(
        c.whole >= 1,
        "the 6 mm sample has a whole crystallite: {c:?}"
    );
    let n_grains = s.grain.iter().copied().max().unwrap() as usize + 1;
    let mut elements = vec![0usize; n_grains];
    let mut inside = vec![0usize; n_grains];
    let mut touching = vec![0usize; n_grains];
    for g in s.grain.iter().filter(|g| **g >= 0) {
        elements[*g as usize] += 1;
    }
    for b in &s.bonds {
        let (gi, gj) = (s.grain[b.i as usize], s.grain[b.j as usize]);
        if gi >= 0 && gi == gj {
            inside[gi as usize] += 1;
            touching[gi as usize] += 1;
        } else {
            for g in [gi, gj].into_iter().filter(|g| *g >= 0) {
                touching[g as usize] += 1;
            }
        }
    }
    assert_eq!(c.in_sample, elements.iter().filter(|e| **e > 0).count());
    let mean = |v: &[usize]| c.whole_ids.iter().map(|&g| v[g] as f64).sum::<f64>() / c.whole as f64;
    assert_eq!(c.mean_elements, mean(&elements));
    assert_eq!(c.mean_bonds_inside, mean(&inside));
    assert_eq!(c.mean_bonds_touching, mean(&touching));
    assert!(c.whole_ids.iter().all(|&g| elements[g] > 0));
    // Inside a crystallite every bond is a lattice bond: at most 6 per element (12 neighbors).
    assert!(
        (3.0..6.0).contains(&c.bonds_per_element_inside),
        "{}",
        c.bonds_per_element_inside
    );
    assert!(c.mean_bonds_inside < c.mean_bonds_touching);
}

/// A sphere smaller than ten grains is cut from the middle of a ten-grain packing, so the
/// grain size stays the material's and the placement does not fail.
#[test]
fn a_small_multiphase_sphere_is_cut_from_ten_grains() {
    let (s, st, _) = multiphase_sphere(3.5e-3, &Params::default(), 2).unwrap();
    assert_eq!(st.generator["grains"].as_u64().unwrap(), 10);
    check_geometry(&s, 3.5e-3);
    assert!(s.phase.contains(&Phase::Amorphous) && s.phase.contains(&Phase::Crystalline));
}

#[test]
fn same_seed_same_sample_other_seed_differs() {
    let p = Params::default();
    let a = amorphous_sphere(2e-3, &p, 5).unwrap().0;
    let b = amorphous_sphere(2e-3, &p, 5).unwrap().0;
    let c = amorphous_sphere(2e-3, &p, 6).unwrap().0;
    assert_eq!(a.position, b.position);
    assert_eq!(a.bonds.len(), b.bonds.len());
    assert!(
        a.bonds
            .iter()
            .zip(&b.bonds)
            .all(|(x, y)| (x.i, x.j) == (y.i, y.j))
    );
    assert_ne!(a.position, c.position);
    let m1 = multiphase_sphere(3e-3, &p, 2).unwrap().0;
    let m2 = multiphase_sphere(3e-3, &p, 2).unwrap().0;
    assert_eq!(m1.position, m2.position);
    assert_eq!(m1.grain, m2.grain);
    assert!(
        m1.bonds
            .iter()
            .zip(&m2.bonds)
            .all(|(x, y)| (x.i, x.j, x.label) == (y.i, y.j, y.label))
    );
}

#[test]
fn generation_does_not_depend_on_thread_count() {
    let p = Params::default();
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let two = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    // The whole sample, bit for bit: positions and radii, each particle's phase and grain, and
    // the bond list in order (particle pairs, labels and rest lengths). The multiphase
    // generator runs every stage (grain packing, lattices, amorphous packing, Delaunay
    // bonding), so this covers the other two kinds' stages as well; the amorphous one is
    // checked on its own below.
    let same = |a: &Sample, b: &Sample, what: &str| {
        assert_eq!(a.position, b.position, "{what}: positions");
        assert_eq!(a.radius, b.radius, "{what}: radii");
        assert_eq!(a.phase, b.phase, "{what}: phases");
        assert_eq!(a.grain, b.grain, "{what}: grains");
        assert_eq!(a.bonds.len(), b.bonds.len(), "{what}: bond count");
        if let Some(k) = (0..a.bonds.len()).find(|&k| a.bonds[k] != b.bonds[k]) {
            panic!(
                "{what}: bond {k} differs: {:?} vs {:?}",
                a.bonds[k], b.bonds[k]
            );
        }
    };
    let a = one.install(|| multiphase_sphere(5e-3, &p, 4).unwrap().0);
    let b = two.install(|| multiphase_sphere(5e-3, &p, 4).unwrap().0);
    same(&a, &b, "multiphase");
    // The comparison of labels means little unless the sample has every kind of bond: at 5 mm
    // (cut from 10 grains of the paper's size) it has all four.
    for label in BondLabel::ALL {
        assert!(
            a.bonds.iter().any(|b| b.label == label),
            "no {label:?} bond in the multiphase sample"
        );
    }
    let a = one.install(|| amorphous_sphere(2e-3, &p, 5).unwrap().0);
    let b = two.install(|| amorphous_sphere(2e-3, &p, 5).unwrap().0);
    same(&a, &b, "amorphous");
}

#[test]
fn impossible_generator_settings_are_named() {
    let mut p = Params::default();
    p.packing.packing_fraction = 0.9;
    let e = amorphous_sphere(3e-3, &p, 1).unwrap_err().to_string();
    assert!(e.contains("packing.packing_fraction"), "{e}");
    let e = amorphous_sphere(0.2e-3, &Params::default(), 1)
        .unwrap_err()
        .to_string();
    assert!(e.contains("element diameters"), "{e}");
    let mut p = Params::default();
    p.grains.scale_factor = -1.0;
    let e = multiphase_sphere(3e-3, &p, 1)
        .map(|_| ())
        .unwrap_err()
        .to_string();
    assert!(e.contains("grains.scale_factor"), "{e}");
}
