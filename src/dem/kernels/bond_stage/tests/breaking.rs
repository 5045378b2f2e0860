//! The kernel's breaking against an independent reference: for every slot, the scalar rule
//! with that bond's own thresholds, drawn by its sample index from its label's law.

use super::*;
use crate::dem::laws::beam::beam_bond;
use crate::dem::laws::beam::{BeamTheory, BreakingAngle};
use crate::dem::simulation::tests::{MATERIALS, SEED, mixed_ball, params_of, reference_thresholds};
use crate::isa::Isa;

/// Every lane path this CPU can run, by name.
fn paths() -> Vec<(&'static str, Isa)> {
    let mut paths: Vec<(&'static str, Isa)> = ["portable", "avx2", "avx512"]
        .map(|name| (name, Isa::at_most(name).unwrap()))
        .into();
    paths.dedup_by_key(|(_, isa)| *isa);
    paths
}

/// Runs the stage over all slots in chunks of about `size` slots (buffer layout, each chunk
/// owning its first ends), so groups start at slots other than multiples of the lane width;
/// returns the breaks in slot order and the summed release.
fn in_chunks(stage: &BondStage, np: usize, size: usize) -> (Vec<(u32, BreakMode)>, f64) {
    let bounds = chunk_bounds(&stage.bonds.i, np, size);
    let (mut broke, mut released) = (Vec::new(), 0.0);
    for w in bounds.windows(2) {
        let ((s0, p0), (s1, p1)) = (w[0], w[1]);
        let mut out = vec![EndForce::default(); s1 - s0];
        let (mut force, mut torque) = (vec![DVec3::ZERO; p1 - p0], vec![DVec3::ZERO; p1 - p0]);
        let owned = Owned {
            first: p0,
            force: &mut force,
            torque: &mut torque,
        };
        let r = stage.run_chunk(
            s0,
            s1 - s0,
            Sums::Buffer {
                out: &mut out,
                owned,
            },
        );
        broke.extend(r.broke);
        released += r.released;
    }
    (broke, released)
}

#[test]
fn kernel_breaks_exactly_the_bonds_the_scalar_rule_breaks_with_their_own_thresholds() {
    // Four labels with their own laws, bonds listed shuffled (so the slot sort moves them),
    // deformed and spinning, some slots broken before the stage.
    let s = mixed_ball();
    let reference = reference_thresholds(&s, SEED);
    let c = ContactCoefficients::new(3e9, 0.2, 3e9, 0.2, 1e-4, 1e-4, 1.0);
    let dt = 1e-8;
    let mut sets = Vec::new();
    // Each model reading the kernel takes: the beam law's two forms, the rule's three angles.
    let readings = [
        (false, BeamTheory::EulerBernoulli, BreakingAngle::Chord),
        (true, BeamTheory::EulerBernoulli, BreakingAngle::Chord),
        (false, BeamTheory::Timoshenko, BreakingAngle::Relative),
        (true, BeamTheory::Timoshenko, BreakingAngle::ChordAndTwist),
    ];
    for (tension_only, theory, angle) in readings {
        let mut params = params_of(&MATERIALS, tension_only);
        params.beams.beam_theory = theory;
        params.beams.breaking_angle = angle;
        let mut sim = Simulation::new(&s, &params, SEED).unwrap();
        sim.particles.perturb(1.2e-5, 0.03);
        for k in (0..sim.bonds.len()).step_by(7) {
            sim.bonds.broken[k] = true;
        }
        let (p, b) = (&sim.particles, &sim.bonds);
        let np = p.len();

        // The reference: the scalar law and rule with the bond's own thresholds, and the
        // release of each broken bond, its energy plus half a step of its power.
        let (mut want, mut want_released, mut release_scale) = (Vec::new(), 0.0, 0.0);
        let (mut next_slot, mut sample_order) = (0, 0);
        let mut compressed = 0;
        let mut labels_broken = [0; 4];
        for k in 0..b.len() {
            if b.broken[k] {
                continue;
            }
            let g = b.geometry(k, &p.x, &p.q);
            let r = beam_bond(&g, b.rest_length[k], &b.stiffness(k));
            let theta = angle.angle(&g, &r);
            let rule = |(eps_th, theta_th): (f64, f64)| {
                breaking_rule(r.strain, theta, eps_th, theta_th, tension_only)
            };
            let got = rule(reference[b.id[k] as usize]);
            // How many slots would come out otherwise with the next slot's thresholds, or
            // with the draws taken in slot order rather than by sample index.
            next_slot += usize::from(rule(reference[b.id[(k + 1) % b.len()] as usize]) != got);
            sample_order += usize::from(rule(reference[k]) != got);
            if let Some(mode) = got {
                let (i, j) = (b.i[k] as usize, b.j[k] as usize);
                let power = r.force_j.dot(p.v[j] - p.v[i])
                    + r.torque_i.dot(p.w[i])
                    + r.torque_j.dot(p.w[j]);
                want_released += r.energy + 0.5 * dt * power;
                release_scale += r.energy.abs() + (0.5 * dt * power).abs();
                compressed += usize::from(r.strain < 0.0 && mode == BreakMode::Axial);
                labels_broken[b.label[k] as usize] += 1;
                want.push((k as u32, mode));
            }
        }
        let intact = b.broken.iter().filter(|&&x| !x).count();
        let axial = want.iter().filter(|w| w.1 == BreakMode::Axial).count();
        eprintln!(
            "tension_only {tension_only}: {} of {intact} break ({axial} axial, {compressed} \
             compressed), per label {labels_broken:?}; {next_slot} slots change with the next \
             slot's thresholds, {sample_order} with the slot-order draws",
            want.len()
        );
        // The scene tests what it claims: both modes, breaks of every label, intact bonds
        // left, and enough bonds near their thresholds that another bond's would show.
        assert!(want.len() > intact / 10 && want.len() < intact * 9 / 10);
        assert!(axial >= 20 && want.len() - axial >= 20, "{axial} axial");
        assert!(labels_broken.iter().all(|&n| n >= 10), "{labels_broken:?}");
        assert!(next_slot >= 20 && sample_order >= 20);
        assert_eq!(compressed == 0, tension_only);
        assert_eq!(b.shear(), theory == BeamTheory::Timoshenko);

        for (name, isa) in paths() {
            let stage = BondStage::new(p, b, &c, &params, dt, isa);
            for size in [1, 61, b.len()] {
                let (broke, released) = in_chunks(&stage, np, size);
                assert_eq!(broke, want, "{name}, chunks of {size}");
                // The lanes evaluate the law with fused multiply-adds, the reference without:
                // each term agrees to ~1e-15 relative (observed <= 1.2e-15 of the sum of the
                // terms' sizes), so 1e-13 of that sum holds with a margin.
                assert!(
                    (released - want_released).abs() <= 1e-13 * release_scale,
                    "{name}, chunks of {size}: released {released} vs {want_released}"
                );
            }
            let (_, rows) = evaluate_rows(np, |w| stage.run_chunk(0, b.len(), w));
            assert_eq!(rows.broke, want, "{name}, rows layout");
        }
        sets.push(want);
    }
    // tension_only spares bonds that compression alone broke.
    assert!(sets[1].len() < sets[0].len());
}
