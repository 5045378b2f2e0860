//! Tests of the bond kernel: every SIMD path against the scalar law, and the layouts.

use glam::DQuat;

use super::*;
use crate::dem::Simulation;
use crate::dem::kernels::incidence::PairForce;
use crate::isa::Isa;
use crate::params::Params;
use crate::sample::crystalline::hcp_sphere;

mod breaking;

/// A deformed, spinning, partly overlapping hcp ball with the bonds of `params` and some
/// slots broken.
fn scene_of(params: &Params) -> (Simulation, ContactCoefficients) {
    let s = hcp_sphere(1.6e-3, 0.5e-3, DQuat::IDENTITY).unwrap();
    let mut sim = Simulation::new(&s, params, 9).unwrap();
    sim.particles.perturb(1e-5, 0.025);
    for k in (0..sim.bonds.len()).step_by(7) {
        sim.bonds.broken[k] = true;
    }
    let c = ContactCoefficients::new(3e9, 0.2, 3e9, 0.2, 1e-4, 1e-4, 1.0);
    (sim, c)
}

/// Runs `run` over slots `0..n` in the buffer layout, owning every particle; returns the
/// slots' second-end shares, the particles' first-end sums and the chunk's result.
fn evaluate(
    n: usize,
    np: usize,
    run: impl FnOnce(Sums) -> ChunkResult,
) -> (Vec<EndForce>, Vec<DVec3>, Vec<DVec3>, ChunkResult) {
    let mut out = vec![EndForce::default(); n];
    // Stale values in the sums must be overwritten.
    let (mut force, mut torque) = (vec![DVec3::ONE; np], vec![DVec3::ONE; np]);
    let owned = Owned {
        first: 0,
        force: &mut force,
        torque: &mut torque,
    };
    let res = run(Sums::Buffer {
        out: &mut out,
        owned,
    });
    (out, force, torque, res)
}

/// Runs `run` over slots `0..n` in the rows layout, one row per particle (stale values
/// that the kernel must clear); returns the rows' bits and the chunk's result.
fn evaluate_rows(np: usize, run: impl FnOnce(Sums) -> ChunkResult) -> (Vec<u64>, ChunkResult) {
    let mut rows = vec![Row([1.0; 8]); np];
    let res = run(Sums::Rows {
        first: 0,
        rows: &mut rows,
    });
    let bits = rows.iter().flat_map(|r| r.0.map(f64::to_bits)).collect();
    (bits, res)
}

#[test]
fn simd_lanes_are_bit_identical_to_portable_lanes_and_scalar_laws() {
    let mut timoshenko = Params::default();
    timoshenko.beams.beam_theory = crate::params::BeamTheory::Timoshenko;
    timoshenko.beams.breaking_angle = crate::params::BreakingAngle::ChordAndTwist;
    for model in [Params::default(), timoshenko] {
        simd_lanes_are_bit_identical_with(&model);
    }
}

/// The kernel's paths against each other and the scalar laws, with the beams of `model`.
fn simd_lanes_are_bit_identical_with(model: &Params) {
    let (sim, c) = scene_of(model);
    let p = &sim.particles;
    let np = p.len();
    for bonded_contacts in [true, false] {
        let mut params = model.clone();
        params.interaction.bonded_contacts = bonded_contacts;
        // The kernel that sums the bond energy with contacts, the other one without.
        let stage = BondStage {
            sum_energy: bonded_contacts,
            ..BondStage::new(p, &sim.bonds, &c, &params, 1e-8, Isa::portable())
        };
        // An odd length exercises the padded last group.
        let n = sim.bonds.len() - 3;
        let (portable, f_port, t_port, rp) = evaluate(n, np, |w| stage.run_chunk(0, n, w));
        // Every wider path this CPU has, through the dispatch; the widest is `fast` below.
        let widest = BondStage {
            isa: Isa::detect(),
            ..stage
        };
        let (fast, f_fast, t_fast, rf) = evaluate(n, np, |w| widest.run_chunk(0, n, w));
        for name in ["avx2", "avx512"] {
            let stage = BondStage {
                isa: Isa::at_most(name).unwrap(),
                ..stage
            };
            let (got, f_got, t_got, ra) = evaluate(n, np, |w| stage.run_chunk(0, n, w));
            assert_eq!(got, portable, "{name}");
            assert_eq!((&f_got, &t_got), (&f_port, &t_port), "{name}");
            assert_eq!(ra.broke, rp.broke);
            assert_eq!(ra.released.to_bits(), rp.released.to_bits());
            assert_eq!(ra.contact_energy.to_bits(), rp.contact_energy.to_bits());
            assert_eq!(ra.dissipation.to_bits(), rp.dissipation.to_bits());
            assert_eq!(ra.bond_energy.to_bits(), rp.bond_energy.to_bits());
            assert_eq!(ra.contacts, rp.contacts);
        }
        assert_eq!(rf.bond_energy.to_bits(), rp.bond_energy.to_bits());
        assert_eq!(rf.bond_energy > 0.0, bonded_contacts);
        assert_eq!(rf.broke, rp.broke);
        assert_eq!(rf.released.to_bits(), rp.released.to_bits());
        assert_eq!(rf.contact_energy.to_bits(), rp.contact_energy.to_bits());
        assert_eq!(rf.dissipation.to_bits(), rp.dissipation.to_bits());
        assert_eq!(rf.contacts, rp.contacts);
        assert!(
            rf.contacts > 0 && !rf.broke.is_empty(),
            "the scene must exercise contacts and breaks"
        );

        // Against the scalar laws, slot by slot for the second ends, summed per particle
        // for the first ends (with the sum of the terms' sizes as the scale).
        let b = &sim.bonds;
        let mut want_first = vec![(DVec3::ZERO, DVec3::ZERO, 0.0, 0.0); np];
        let (mut want_contacts, mut want_energy, mut energy_scale) = (0, 0.0, 0.0);
        let mut want_stored = 0.0;
        let close = |a: DVec3, b: DVec3, scale: f64| (a - b).length() <= 1e-12 * scale + 1e-30;
        for (k, got) in fast.iter().enumerate() {
            let (i, j) = (b.i[k] as usize, b.j[k] as usize);
            let g = b.geometry(k, &p.x, &p.q);
            let beam = crate::dem::laws::beam::beam_bond(&g, b.rest_length[k], &b.stiffness(k));
            let broke_now = rf.broke.iter().any(|&(s, _)| s as usize == k);
            let mut want = PairForce::default();
            if !b.broken[k] && !broke_now {
                want.force_j = beam.force_j;
                want.torque = [beam.torque_i, beam.torque_j];
                want_stored += beam.energy;
            }
            let body = |a: usize| crate::dem::laws::hertz::Body {
                x: p.x[a],
                v: p.v[a],
                w: p.w[a],
                r: p.radius[a],
            };
            if (bonded_contacts || b.broken[k])
                && let Some(r) = crate::dem::laws::hertz::hertz_contact(&body(i), &body(j), &c)
            {
                want.force_j += r.force_j;
                want.torque[0] += r.torque_i;
                want.torque[1] += r.torque_j;
                want_contacts += 1;
                want_energy += r.energy;
                energy_scale += r.energy.abs();
            }
            let scale = |a: DVec3, b: DVec3| a.length() + b.length();
            assert!(
                close(got.force, want.force_j, scale(got.force, want.force_j)),
                "slot {k}: {got:?} vs {want:?}"
            );
            assert!(
                close(
                    got.torque,
                    want.torque[1],
                    scale(got.torque, want.torque[1])
                ),
                "slot {k}"
            );
            let w = &mut want_first[i];
            w.0 -= want.force_j;
            w.1 += want.torque[0];
            w.2 += want.force_j.length();
            w.3 += want.torque[0].length();
        }
        assert_eq!(rf.contacts, want_contacts);
        // The intact bonds' energy: positive terms, so relative to the sum.
        if bonded_contacts {
            assert!(
                (rf.bond_energy - want_stored).abs() <= 1e-12 * want_stored,
                "bond energy {} vs {want_stored}",
                rf.bond_energy
            );
        }
        assert!(
            (rf.contact_energy - want_energy).abs() <= 1e-12 * energy_scale,
            "contact energy {} vs {want_energy}",
            rf.contact_energy
        );
        for (a, &(f, t, fs, ts)) in want_first.iter().enumerate() {
            assert!(
                close(f_fast[a], f, fs),
                "particle {a}: {} vs {f}",
                f_fast[a]
            );
            assert!(
                close(t_fast[a], t, ts),
                "particle {a}: {} vs {t}",
                t_fast[a]
            );
        }

        // The rows layout: the same bits on every path, and each particle's row the sum of
        // its first-end sums and its second-end shares (in another order, so to rounding).
        let (rows_fast, rr) = evaluate_rows(np, |w| widest.run_chunk(0, n, w));
        let (rows_port, _) = evaluate_rows(np, |w| stage.run_chunk(0, n, w));
        assert_eq!(rows_fast, rows_port);
        let avx2 = BondStage {
            isa: Isa::at_most("avx2").unwrap(),
            ..stage
        };
        assert_eq!(evaluate_rows(np, |w| avx2.run_chunk(0, n, w)).0, rows_port);
        assert_eq!(rr.broke, rf.broke);
        assert_eq!(rr.contacts, rf.contacts);
        assert_eq!(rr.contact_energy.to_bits(), rf.contact_energy.to_bits());
        let second = crate::dem::kernels::incidence::SecondEnds::build(np, &b.j[..n]);
        for a in 0..np {
            let row = |c: usize| f64::from_bits(rows_fast[8 * a + c]);
            let (f, t) = second.gather(a, &fast, (f_fast[a], t_fast[a]));
            let scale = |v: DVec3| {
                let mut s = v.length() + 1e-30;
                for &k in second.slots(a) {
                    s += fast[k as usize].force.length() + fast[k as usize].torque.length();
                }
                s + want_first[a].2 + want_first[a].3
            };
            let (rf_, rt_) = (
                DVec3::new(row(0), row(1), row(2)),
                DVec3::new(row(3), row(4), row(5)),
            );
            assert!(close(rf_, f, scale(f)), "particle {a}: {rf_} vs {f}");
            assert!(close(rt_, t, scale(t)), "particle {a}: {rt_} vs {t}");
            assert_eq!((row(6), row(7)), (0.0, 0.0), "padding of particle {a}");
        }
    }
}

#[test]
fn layout_takes_rows_for_layered_numbering_and_buffer_for_random() {
    // Slots (i, j) of a chain of n particles in layers of 100: each particle bonds to the
    // next one and to the one a layer on.
    let n = 100_000;
    let mut pairs: Vec<(u32, u32)> = Vec::new();
    for p in 0..n as u32 {
        for q in [p + 1, p + 100] {
            if (q as usize) < n {
                pairs.push((p, q));
            }
        }
    }
    let (i, j): (Vec<u32>, Vec<u32>) = pairs.iter().copied().unzip();
    let layered = BondLayout::plan(&i, &j, n);
    assert!(layered.rows());
    assert_eq!(layered.spans.len(), layered.chunks.len() - 1);
    for (c, w) in layered.chunks.windows(2).enumerate() {
        let (lo, end) = layered.spans[c];
        assert_eq!(lo, w[0].1);
        for k in w[0].0..w[1].0 {
            assert!(lo <= i[k] as usize && (j[k] as usize) < end, "slot {k}");
        }
    }
    assert!(
        layered
            .spans
            .windows(2)
            .all(|s| s[0].0 <= s[1].0 && s[0].1 <= s[1].1)
    );
    // Rows only a fraction past the owned particles: 16 chunks of about 12,500 particles
    // reach 100 beyond.
    let rows: usize = layered.spans.iter().map(|(a, b)| b - a).sum();
    assert!(rows < n + 20 * 100, "{rows} rows");

    // The same pairs with the particles renumbered at random: second ends anywhere.
    let mut perm: Vec<u32> = (0..n as u32).collect();
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    for k in (1..n).rev() {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        perm.swap(k, (state % (k as u64 + 1)) as usize);
    }
    let mut shuffled: Vec<(u32, u32)> = pairs
        .iter()
        .map(|&(a, b)| {
            let (a, b) = (perm[a as usize], perm[b as usize]);
            (a.min(b), a.max(b))
        })
        .collect();
    shuffled.sort_unstable();
    let (i, j): (Vec<u32>, Vec<u32>) = shuffled.into_iter().unzip();
    let random = BondLayout::plan(&i, &j, n);
    assert!(!random.rows());
    assert_eq!(random, BondLayout::buffer(&i, n));
}

#[test]
fn row_cursor_adds_the_covering_chunks_in_order() {
    let spans = [(0, 3), (2, 5), (4, 5), (6, 7)];
    let row = |v: f64| Row([v, 0.0, 0.0, -v, 0.0, 0.0, 0.0, 0.0]);
    // rows[c][p - lo] = 10^c (p + 1): every particle's sum shows which chunks it took.
    let rows: Vec<Vec<Row>> = spans
        .iter()
        .enumerate()
        .map(|(c, &(lo, end))| {
            (lo..end)
                .map(|p| row(10f64.powi(c as i32) * (p + 1) as f64))
                .collect()
        })
        .collect();
    let reader = BondRows::new(&spans, &rows);
    let want = [1.0, 2.0, 3.0 + 30.0, 40.0, 50.0 + 500.0, 0.0, 7000.0];
    for start in 0..want.len() {
        let mut cursor = reader.cursor(start).unwrap();
        for (p, &w) in want.iter().enumerate().skip(start) {
            let (f, t) = cursor.sum(p);
            assert_eq!((f.x, t.x), (w, -w), "particle {p} from {start}");
        }
    }
    assert!(BondRows::new(&[], &[]).cursor(0).is_none());
}

#[test]
fn chunks_own_whole_runs_of_first_ends() {
    //  slot:   0  1  2  3  4  5  6  7
    let i = [1, 1, 1, 2, 4, 4, 4, 6];
    assert_eq!(chunk_bounds(&i, 8, 2), vec![(0, 0), (3, 2), (7, 6), (8, 8)]);
    assert_eq!(chunk_bounds(&i, 8, 100), vec![(0, 0), (8, 8)]);
    assert_eq!(chunk_bounds(&[], 5, 4), vec![(0, 0), (0, 5)]);
}
