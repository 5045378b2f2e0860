//! The lattice's constants against what symmetry and the bonds' own stiffness fix.

use glam::DVec3;

use super::*;
use crate::params::BeamTheory;

/// Table I, or its bonds as Timoshenko beams with shear modulus `g`.
fn params(theory: BeamTheory, g: f64) -> Params {
    let mut p = Params::default();
    p.beams.beam_theory = theory;
    p.beams.shear_modulus_pa = g;
    p
}

fn variants() -> [Params; 3] {
    [
        params(BeamTheory::EulerBernoulli, 6e9),
        params(BeamTheory::Timoshenko, 6e9),
        params(BeamTheory::Timoshenko, 2.5e9),
    ]
}

#[test]
fn every_site_has_twelve_bonds_of_length_a() {
    let a = 0.5e-3;
    let b = cell::bonds(a);
    assert_eq!(b.len(), 12);
    for site in 0..2 {
        let ends =
            b.iter().filter(|b| b.s == site).count() + b.iter().filter(|b| b.t == site).count();
        assert_eq!(ends, 12, "site {site}");
    }
    assert!(b.iter().all(|b| (b.rest.length() / a - 1.0).abs() < 1e-12));
}

#[test]
fn the_periodic_cell_matches_the_lattice_sum() {
    // Two computations share only the geometry: the engine's nonlinear law relaxed by Newton,
    // and the textbook element. At strains of 1e-6 the law is linear to 1e-6 and the central
    // differences are exact to O(h^2), so they must agree far inside 1e-5.
    for p in variants() {
        let l = Lattice::of(&p).unwrap();
        let props = LatticeProperties::of(&l).unwrap();
        assert!(
            props.sum_deviation() < 1e-5,
            "{:?}: {}",
            p.beams.beam_theory,
            props.sum_deviation()
        );
    }
}

#[test]
fn the_stiffness_has_hexagonal_symmetry() {
    // A hexagonal lattice is transversely isotropic about c: five independent constants.
    for p in variants() {
        let c = Cell::new(&Lattice::of(&p).unwrap())
            .stiffness(1e-6)
            .unwrap();
        let tol = 1e-6 * c[(0, 0)];
        let same = |a: f64, b: f64| assert!((a - b).abs() < tol, "{a} vs {b}");
        same(c[(0, 0)], c[(1, 1)]);
        same(c[(0, 2)], c[(1, 2)]);
        same(c[(3, 3)], c[(4, 4)]);
        same(c[(5, 5)], 0.5 * (c[(0, 0)] - c[(0, 1)]));
        for i in 0..6 {
            for j in 0..6 {
                same(c[(i, j)], c[(j, i)]);
                let coupled = (i < 3 && j < 3) || i == j;
                if !coupled {
                    same(c[(i, j)], 0.0);
                }
            }
        }
    }
}

#[test]
fn the_bulk_modulus_is_the_axial_sum_alone() {
    // A hydrostatic strain e stretches every bond by e and bends none, so the stress is
    // (1/V) sum_b EA e L n n^T = (4 EA / (sqrt 2 a^2)) e I (the 12 bonds' fabric is 4 I):
    // K = 4 EA / (3 sqrt 2 a^2), whatever the beams' transverse law.
    for p in variants() {
        let l = Lattice::of(&p).unwrap();
        let e = Elastic::of(&Cell::new(&l).stiffness(1e-6).unwrap(), l.bulk_density()).unwrap();
        let want = 4.0 * l.stiffness.axial / (3.0 * 2f64.sqrt() * l.spacing.powi(2));
        assert!((e.bulk / want - 1.0).abs() < 1e-6, "{} vs {want}", e.bulk);
    }
}

#[test]
fn shear_deformable_beams_soften_the_shear_moduli_only() {
    let [eb, ti, _] = variants().map(|p| {
        let l = Lattice::of(&p).unwrap();
        Elastic::of(&sum::stiffness(&l).unwrap(), l.bulk_density()).unwrap()
    });
    assert!(ti.shear_a < eb.shear_a && ti.shear_c < eb.shear_c);
    assert!(ti.young_a < eb.young_a && ti.young_c < eb.young_c);
    assert!((ti.bulk / eb.bulk - 1.0).abs() < 1e-9);
}

#[test]
fn hydrostatic_tension_breaks_every_bond_at_the_strain_threshold() {
    // Under a hydrostatic stress each bond's strain is the hydrostatic strain e with no
    // bending, so the first break is at e = eps_th, where the (Cauchy) stress is
    // 3 K e / (1 + e)^2: the chord grows by 1 + e and the volume by (1 + e)^3.
    let l = Lattice::of(&Params::default()).unwrap();
    let cell = Cell::new(&l);
    let c = sum::stiffness(&l).unwrap();
    let bulk = Elastic::of(&c, l.bulk_density()).unwrap().bulk;
    let law = ThresholdLaw::of(&l.beams);
    let s = cell
        .strength(
            &[1.0, 1.0, 1.0, 0.0, 0.0, 0.0],
            &c.try_inverse().unwrap(),
            &law,
            DVec3::X,
        )
        .unwrap();
    let e = law.strain_scale;
    let want = 3.0 * bulk * e / (1.0 + e).powi(2);
    assert!(
        (s.stress / want - 1.0).abs() < 1e-6,
        "{} vs {want}",
        s.stress
    );
    assert!((s.strain / e - 1.0).abs() < 1e-6);
    assert_eq!(s.mode, BreakMode::Axial);
}

#[test]
fn the_crystalline_label_sets_the_lattice() {
    let mut p = Params::default();
    p.bonds.crystalline.youngs_modulus_pa = Some(12e9);
    let l = Lattice::of(&p).unwrap();
    let twice = 2.0 * Lattice::of(&Params::default()).unwrap().stiffness.axial;
    assert!((l.stiffness.axial / twice - 1.0).abs() < 1e-12);
}

#[test]
fn the_intact_block_has_the_cell_s_young_modulus() {
    // The block is the cell repeated with its own periodic wrap: under uniaxial stress its
    // modulus along a1 and along c is the cell's, up to the solver's tolerance.
    let l = Lattice::of(&params(BeamTheory::Timoshenko, 2.5e9)).unwrap();
    let e = Elastic::of(&sum::stiffness(&l).unwrap(), l.bulk_density()).unwrap();
    let block = block::Block::new(&l, [3, 3, 2]).unwrap();
    let th = vec![(1.0, 1.0); block.len()];
    for (axis, want) in [(0, e.young_a), (2, e.young_c)] {
        let t = block.tension(axis, &th).unwrap();
        assert!(
            (t.young / want - 1.0).abs() < 1e-8,
            "axis {axis}: {} vs {want}",
            t.young
        );
    }
}

#[test]
fn a_block_without_disorder_first_breaks_at_the_ideal_strength() {
    // Every bond at the scales: along a1 the bonds parallel to the load break first, in pure
    // tension, when the pulled strain reaches eps_th (the linear block's stress E eps_th).
    let l = Lattice::of(&Params::default()).unwrap();
    let block = block::Block::new(&l, [3, 3, 2]).unwrap();
    let law = ThresholdLaw::of(&l.beams);
    let th = vec![(law.strain_scale, law.bending_scale); block.len()];
    let t = block.tension(0, &th).unwrap();
    let want = t.young * law.strain_scale;
    assert!(
        (t.stresses[0] / want - 1.0).abs() < 1e-6,
        "{} vs {want}",
        t.stresses[0]
    );
    assert_eq!(t.bending_at_peak, 0);
}

#[test]
fn a_drawn_block_separates_and_repeats_its_bits() {
    let l = Lattice::of(&Params::default()).unwrap();
    let block = block::Block::new(&l, [3, 3, 2]).unwrap();
    let t = block.tension_drawn(0, 7).unwrap();
    assert_eq!(t, block.tension_drawn(0, 7).unwrap());
    assert_ne!(t.stresses, block.tension_drawn(0, 8).unwrap().stresses);
    // The test ends past the peak: the last break's stress is under half the strength.
    assert!(*t.stresses.last().unwrap() < 0.5 * t.strength);
    assert!(t.broken_at_peak >= 1 && t.broken > t.broken_at_peak);
}

#[test]
fn a_block_needs_two_cells_each_way() {
    let l = Lattice::of(&Params::default()).unwrap();
    assert!(block::Block::new(&l, [1, 3, 3]).is_err());
}
