//! Tests of what [`Simulation::new`] makes of the parameters: each bond's thresholds and
//! stiffness from its label's material, in radians, following the bond through the slot sort,
//! and the `[bonds.<label>]` tables reaching the bond kernel.

use std::path::Path;

use glam::{DQuat, DVec3};

use super::*;
use crate::dem::laws::thresholds::gamma;
use crate::params::{ThresholdDraws, ThresholdValues};
use crate::sample::crystalline::hcp_sphere;
use crate::specimen::{Phase, SampleBond};

/// A beam material of one bond label, as the parameter file gives it.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Material {
    /// The label.
    pub label: BondLabel,
    /// Weibull scale of eps_th.
    pub strain: f64,
    /// Weibull scale of theta_th, degrees.
    pub bending_deg: f64,
    /// Weibull shape of both.
    pub shape: f64,
    /// E_b, Pa.
    pub youngs: f64,
    /// G_b, Pa.
    pub shear: f64,
    /// d_b, m.
    pub diameter: f64,
}

/// The materials of [`mixed_ball`], in label order. Between any two labels the strain scales
/// differ by at least 25% and the bending scales by at least 30%, so a bond given another
/// label's law shows in the per-label means; the shapes (3 to 8) spread the draws of one label
/// by 15-35%, so neighboring slots of one label have different thresholds too.
pub(crate) const MATERIALS: [Material; 4] = [
    Material {
        label: BondLabel::Crystalline,
        strain: 0.02,
        bending_deg: 3.5,
        shape: 4.0,
        youngs: 6.0e9,
        shear: 6.0e9,
        diameter: 0.5e-3,
    },
    Material {
        label: BondLabel::Amorphous,
        strain: 0.012,
        bending_deg: 2.0,
        shape: 6.0,
        youngs: 4.0e9,
        shear: 4.0e9,
        diameter: 0.5e-3,
    },
    Material {
        label: BondLabel::AmorphousCrystalline,
        strain: 0.03,
        bending_deg: 5.0,
        shape: 3.0,
        youngs: 6.0e9,
        shear: 3.0e9,
        diameter: 0.45e-3,
    },
    Material {
        label: BondLabel::InterCrystalline,
        strain: 0.016,
        bending_deg: 2.6,
        shape: 8.0,
        youngs: 5.0e9,
        shear: 6.0e9,
        diameter: 0.4e-3,
    },
];

/// The realization seed of the tests that use [`mixed_ball`].
pub(crate) const SEED: u64 = 23;

/// Parameters with `materials` as a parameter file gives them: the crystalline one as
/// `[beams]`, which that label falls back to, the others as `[bonds.<label>]` tables.
pub(crate) fn params_of(materials: &[Material; 4], tension_only: bool) -> Params {
    let keys = |m: &Material| {
        format!(
            "strain_threshold = {:?}\nbending_threshold_deg = {:?}\nweibull_shape = {:?}\n\
             youngs_modulus_pa = {:?}\nshear_modulus_pa = {:?}\ndiameter_m = {:?}\n",
            m.strain, m.bending_deg, m.shape, m.youngs, m.shear, m.diameter
        )
    };
    assert_eq!(materials[0].label, BondLabel::Crystalline);
    let mut text = format!(
        "[beams]\nbeam_theory = \"euler-bernoulli\"\ntension_only = {tension_only}\n{}",
        keys(&materials[0])
    );
    for m in &materials[1..] {
        text += &format!("[bonds.{}]\n{}", m.label.as_str(), keys(m));
    }
    Params::from_toml_str(&text, Path::new("mixed.toml")).unwrap()
}

/// An hcp ball (about 1,000 bonds) whose bonds carry all four labels, drawn at random per
/// bond, and are listed in a shuffled order, so that the slot sort moves nearly every bond and
/// neighboring slots mostly have different labels. (The phases do not match the labels:
/// the engine reads only the labels.)
pub(crate) fn mixed_ball() -> Sample {
    let mut s = hcp_sphere(1.6e-3, 0.5e-3, DQuat::IDENTITY).unwrap();
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    for b in &mut s.bonds {
        b.label = BondLabel::ALL[(next() >> 20) as usize % 4];
    }
    for k in (1..s.bonds.len()).rev() {
        s.bonds.swap(k, (next() % (k as u64 + 1)) as usize);
    }
    s
}

/// The Weibull laws of `materials` with the bending scale in `unit` per degree.
pub(crate) fn laws_of(materials: &[Material; 4], unit: f64) -> Vec<ThresholdLaw> {
    materials
        .iter()
        .map(|m| ThresholdLaw {
            strain_scale: m.strain,
            bending_scale: m.bending_deg * unit,
            shape: m.shape,
            shared: false,
        })
        .collect()
}

/// Each bond's thresholds as the model defines them, by sample bond index: one stream from
/// the seed, in sample order, strain then bending, from its label's law (radians).
pub(crate) fn reference_thresholds(sample: &Sample, seed: u64) -> Vec<(f64, f64)> {
    let class: Vec<usize> = sample.bonds.iter().map(|b| b.label as usize).collect();
    draw_thresholds_by_class(
        &laws_of(&MATERIALS, std::f64::consts::PI / 180.0),
        &class,
        seed,
    )
    .unwrap()
}

#[test]
fn each_slot_keeps_its_bonds_thresholds_and_labels_material() {
    let s = mixed_ball();
    let sim = Simulation::new(&s, &params_of(&MATERIALS, false), SEED).unwrap();
    let b = &sim.bonds;
    assert_eq!(b.len(), s.bonds.len());
    // The sort moved the bonds: most slots hold another sample index.
    let moved = (0..b.len()).filter(|&k| b.id[k] as usize != k).count();
    assert!(moved > 9 * b.len() / 10, "{moved} of {} moved", b.len());
    // The same stream with the bending scales left in degrees: Weibull draws are the scale
    // times a standard variate, so each bond's theta_th is its degree draw times pi / 180, to
    // the three roundings of the two products and of the conversion (< 4e-16 relative).
    let class: Vec<usize> = s.bonds.iter().map(|b| b.label as usize).collect();
    let in_degrees = draw_thresholds_by_class(&laws_of(&MATERIALS, 1.0), &class, SEED).unwrap();
    let reference = reference_thresholds(&s, SEED);
    let per_radian = std::f64::consts::PI / 180.0;
    for k in 0..b.len() {
        let id = b.id[k] as usize;
        let bond = &s.bonds[id];
        assert_eq!((b.i[k], b.j[k], b.label[k]), (bond.i, bond.j, bond.label));
        if k > 0 {
            assert!(
                (b.i[k - 1], b.j[k - 1]) < (b.i[k], b.j[k]),
                "slot {k} unsorted"
            );
        }
        assert_eq!(b.strain_threshold[k], in_degrees[id].0, "slot {k}");
        let ratio = b.bending_threshold[k] / in_degrees[id].1;
        assert!(
            (ratio / per_radian - 1.0).abs() < 1e-15,
            "slot {k}: {ratio}"
        );
        assert_eq!(
            (b.strain_threshold[k], b.bending_threshold[k]),
            reference[id]
        );
        // The stiffness of the label's material at the bond's rest length (BeamStiffness's
        // formulas by hand; two roundings apart at most).
        let m = &MATERIALS[bond.label as usize];
        let l0 = (s.position[bond.j as usize] - s.position[bond.i as usize]).length();
        let (area, i_b) = (
            std::f64::consts::PI * m.diameter.powi(2) / 4.0,
            std::f64::consts::PI * m.diameter.powi(4) / 64.0,
        );
        let near = |a: f64, w: f64| (a / w - 1.0).abs() < 1e-15;
        assert!(near(b.axial[k], m.youngs * area), "slot {k}");
        assert!(near(b.bending[k], 2.0 * m.youngs * i_b / l0), "slot {k}");
        assert!(near(b.torsion[k], m.shear * 2.0 * i_b / l0), "slot {k}");
        assert_eq!(b.rest_length[k], l0);
    }
    // Independently of the draw function: each label's thresholds have its law's mean,
    // scale Gamma(1 + 1/m), in radians for theta_th. The mean of n draws has a relative
    // standard error cv / sqrt(n), cv^2 = Gamma(1 + 2/m) / Gamma(1 + 1/m)^2 - 1 (at most
    // 2.4% here, n >= 200), so 4 standard errors (< 10%) separate every pair of laws (>= 25%
    // apart) and the factor 57 of a lost conversion.
    for m in &MATERIALS {
        let slots: Vec<usize> = (0..b.len()).filter(|&k| b.label[k] == m.label).collect();
        let n = slots.len() as f64;
        assert!(n >= 200.0, "{:?}: {n} bonds", m.label);
        let (g1, g2) = (gamma(1.0 + 1.0 / m.shape), gamma(1.0 + 2.0 / m.shape));
        let se = (g2 / (g1 * g1) - 1.0).sqrt() / n.sqrt();
        for (what, values, scale) in [
            ("eps_th", &b.strain_threshold, m.strain),
            ("theta_th", &b.bending_threshold, m.bending_deg * per_radian),
        ] {
            let mean = slots.iter().map(|&k| values[k]).sum::<f64>() / n;
            let dev = (mean / (scale * g1) - 1.0) / se;
            assert!(
                dev.abs() < 4.0,
                "{:?} {what}: mean {mean}, {dev} se",
                m.label
            );
        }
    }
}

#[test]
fn label_tables_reach_the_kernel() {
    // Every bond strained by the same eps = 1.5% at no bending breaks exactly where its
    // eps_th <= 1.5%. With shape 50 the draws stay within a few percent of their scale, so
    // the amorphous bonds (scale 1%: P(eps_th > 1.5 scale) = exp(-1.5^50) = 0) all break and
    // the others (scales 2.4% to 4.5%: P(eps_th < 0.625 scale) = 1 - exp(-0.625^50) < 1e-10)
    // none.
    let materials = MATERIALS.map(|m| Material {
        shape: 50.0,
        strain: if m.label == BondLabel::Amorphous {
            0.01
        } else {
            1.5 * m.strain
        },
        ..m
    });
    let s = mixed_ball();
    let n_amorphous = s
        .bonds
        .iter()
        .filter(|b| b.label == BondLabel::Amorphous)
        .count();
    for (stretch, tension_only, breaks) in [
        (1.015, false, true),
        (0.985, false, true),
        (0.985, true, false),
    ] {
        let mut sim = Simulation::new(&s, &params_of(&materials, tension_only), 5).unwrap();
        let b = &sim.bonds;
        for k in 0..b.len() {
            let weak = b.label[k] == BondLabel::Amorphous;
            assert_eq!(b.strain_threshold[k] < 0.015, weak, "slot {k}");
        }
        let c = s.centroid();
        for x in &mut sim.particles.x {
            *x = c + stretch * (*x - c);
        }
        sim.step(BondEnergy::Skip);
        let labels: Vec<BondLabel> = sim.breaks.iter().map(|e| e.label).collect();
        let want = if breaks { n_amorphous } else { 0 };
        assert_eq!(
            labels.len(),
            want,
            "stretch {stretch}, tension_only {tension_only}"
        );
        assert!(labels.iter().all(|&l| l == BondLabel::Amorphous));
        assert!(sim.breaks.iter().all(|e| e.mode == BreakMode::Axial));
    }
}

#[test]
fn threshold_draws_are_pinned_for_a_fixed_seed() {
    // Pasted once from this build: they pin rand's Xoshiro256++ seeding and rand_distr's
    // Weibull sampling, the stream order (each bond's eps_th, then its theta_th) and the
    // degree conversion. A dependency bump that changes them changes every stored
    // realization, so it must fail here, loudly, rather than shift results quietly.
    let d = 0.5e-3;
    let h = 0.75f64.sqrt() * d;
    let bond = |i, j, label| SampleBond {
        i,
        j,
        label,
        rest_length: None,
    };
    let sample = Sample {
        position: vec![
            DVec3::ZERO,
            DVec3::new(d, 0.0, 0.0),
            DVec3::new(0.5 * d, h, 0.0),
        ],
        radius: vec![0.5 * d; 3],
        phase: vec![Phase::Crystalline; 3],
        grain: vec![0; 3],
        bonds: vec![
            bond(1, 2, BondLabel::Crystalline),
            bond(0, 1, BondLabel::Amorphous),
            bond(0, 2, BondLabel::Crystalline),
        ],
    };
    let sim = Simulation::new(&sample, &params_of(&MATERIALS, false), 2024).unwrap();
    let b = &sim.bonds;
    let by_id = |id: u32| {
        let k = b.id.iter().position(|&x| x == id).unwrap();
        (b.strain_threshold[k], b.bending_threshold[k])
    };
    let pinned = [
        (0.01792643905276588, 0.06421451704691586),
        (0.012710880238069865, 0.03406354589195529),
        (0.014677976659157179, 0.041490653858456406),
    ];
    for (id, want) in pinned.iter().enumerate() {
        assert_eq!(by_id(id as u32), *want, "bond {id}");
    }
}

#[test]
fn table_values_as_means_and_shared_draws_reach_the_bonds() {
    // With `threshold_values = "mean"` the drawn thresholds average to the table values
    // (within 4 standard errors, sd / mean = 0.124 for m = 10); with shared draws each bond's
    // two thresholds are its two scales times one variate.
    let s = hcp_sphere(2.5e-3, 0.5e-3, DQuat::IDENTITY).unwrap();
    let mut params = Params::default();
    params.beams.threshold_values = ThresholdValues::Mean;
    let sim = Simulation::new(&s, &params, 4).unwrap();
    let b = &sim.bonds;
    let n = b.len() as f64;
    let m = params.beams.weibull_shape;
    let (g1, g2) = (gamma(1.0 + 1.0 / m), gamma(1.0 + 2.0 / m));
    let se = (g2 / (g1 * g1) - 1.0).sqrt() / n.sqrt();
    let mean = |v: &[f64]| v.iter().sum::<f64>() / n;
    let strain = mean(&b.strain_threshold) / params.beams.strain_threshold;
    let bending = mean(&b.bending_threshold) / params.beams.bending_threshold_deg.to_radians();
    assert!(
        (strain - 1.0).abs() < 4.0 * se,
        "strain mean ratio {strain}, se {se}"
    );
    assert!(
        (bending - 1.0).abs() < 4.0 * se,
        "bending mean ratio {bending}, se {se}"
    );
    // The scale reading gives means Gamma(1 + 1/m) = 0.951 of the table values: far outside.
    assert!((g1 - 1.0).abs() > 10.0 * se);

    params.beams.threshold_draws = ThresholdDraws::Shared;
    let sim = Simulation::new(&s, &params, 4).unwrap();
    let b = &sim.bonds;
    let per = b.bending_threshold[0] / b.strain_threshold[0];
    assert!((per / (3.5f64.to_radians() / 0.02) - 1.0).abs() < 1e-12);
    assert!(
        b.strain_threshold
            .iter()
            .zip(&b.bending_threshold)
            .all(|(e, t)| (t / e / per - 1.0).abs() < 1e-12)
    );
}
