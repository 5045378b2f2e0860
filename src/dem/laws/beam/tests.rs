//! Tests of the beam law: gradients, balances, analytic limits, and the breaking rule.

use super::*;
use glam::DQuat;

/// The rule with the chord angle of a response, as the kernel applies it by default.
fn chord_rule(
    r: &BeamResponse,
    eps_th: f64,
    theta_th: f64,
    tension_only: bool,
) -> Option<BreakMode> {
    breaking_rule(r.strain, r.bending_angle(), eps_th, theta_th, tension_only)
}

fn stiffness() -> BeamStiffness {
    BeamStiffness::new(6e9, 6e9, 0.5e-3, 0.5e-3)
}

/// The Euler-Bernoulli beam and the Timoshenko beam of the same material (Phi = 0.83).
fn both_theories() -> [BeamStiffness; 2] {
    [
        stiffness(),
        BeamStiffness::of(BeamTheory::Timoshenko, 6e9, 6e9, 0.5e-3, 0.5e-3, 0.9),
    ]
}

/// A generic deformed state: two particles with their own rotations.
struct State {
    xi: DVec3,
    xj: DVec3,
    qi: DQuat,
    qj: DQuat,
}

const EX: DVec3 = DVec3::X;
const EY: DVec3 = DVec3::Y;

fn geom(s: &State) -> BeamGeometry {
    BeamGeometry {
        chord: s.xj - s.xi,
        e_i: s.qi * EX,
        y_i: s.qi * EY,
        e_j: s.qj * EX,
        y_j: s.qj * EY,
    }
}

fn deformed() -> State {
    State {
        xi: DVec3::new(1e-6, -2e-6, 0.5e-6),
        xj: DVec3::new(0.5e-3 * 1.004, 3e-6, -4e-6),
        qi: DQuat::from_scaled_axis(DVec3::new(0.01, -0.02, 0.015)),
        qj: DQuat::from_scaled_axis(DVec3::new(-0.012, 0.008, 0.03)),
    }
}

#[test]
fn forces_are_minus_energy_gradient() {
    for k in both_theories() {
        forces_are_minus_energy_gradient_of(&k);
    }
}

fn forces_are_minus_energy_gradient_of(k: &BeamStiffness) {
    let l0 = 0.5e-3;
    let s = deformed();
    let r = beam_bond(&geom(&s), l0, k);
    let h = 1e-10;
    for axis in 0..3 {
        let mut dx = DVec3::ZERO;
        dx[axis] = h;
        let up = State {
            xj: s.xj + dx,
            ..deformed()
        };
        let dn = State {
            xj: s.xj - dx,
            ..deformed()
        };
        let du = beam_bond(&geom(&up), l0, k).energy - beam_bond(&geom(&dn), l0, k).energy;
        let fd = -du / (2.0 * h);
        let scale = r.force_j.length();
        assert!(
            (fd - r.force_j[axis]).abs() < 1e-6 * scale,
            "F_j[{axis}] {fd} vs {}",
            r.force_j[axis]
        );
    }
}

#[test]
fn torques_are_minus_energy_gradient() {
    for k in both_theories() {
        torques_are_minus_energy_gradient_of(&k);
    }
}

fn torques_are_minus_energy_gradient_of(k: &BeamStiffness) {
    let l0 = 0.5e-3;
    let s = deformed();
    let r = beam_bond(&geom(&s), l0, k);
    let h = 1e-7;
    for axis in 0..3 {
        let mut w = DVec3::ZERO;
        w[axis] = h;
        let rot = |d: f64| DQuat::from_scaled_axis(w * d);
        for end in 0..2 {
            let (up, dn) = if end == 0 {
                (
                    State {
                        qi: rot(1.0) * s.qi,
                        ..deformed()
                    },
                    State {
                        qi: rot(-1.0) * s.qi,
                        ..deformed()
                    },
                )
            } else {
                (
                    State {
                        qj: rot(1.0) * s.qj,
                        ..deformed()
                    },
                    State {
                        qj: rot(-1.0) * s.qj,
                        ..deformed()
                    },
                )
            };
            let du = beam_bond(&geom(&up), l0, k).energy - beam_bond(&geom(&dn), l0, k).energy;
            let fd = -du / (2.0 * h);
            let t = if end == 0 { r.torque_i } else { r.torque_j };
            assert!(
                (fd - t[axis]).abs() < 1e-6 * t.length(),
                "T{end}[{axis}] {fd} vs {}",
                t[axis]
            );
        }
    }
}

#[test]
fn action_reaction_and_moment_balance() {
    let k = stiffness();
    let s = deformed();
    let g = geom(&s);
    let r = beam_bond(&g, 0.5e-3, &k);
    let m = r.torque_i + r.torque_j + g.chord.cross(r.force_j);
    assert!(m.length() < 1e-12 * r.torque_i.length().max(1e-30), "{m}");
}

#[test]
fn small_angle_limit_is_euler_bernoulli() {
    // End i rotated by phi about z, end j fixed, chord along x: transverse force
    // 6 E I phi / L^2 and end moments (2 E I / L)(2 phi, phi).
    let (e, d, l) = (6e9, 0.5e-3, 0.5e-3);
    let k = BeamStiffness::new(e, e, d, l);
    let ib = std::f64::consts::PI * d.powi(4) / 64.0;
    let phi = 1e-5;
    let s = State {
        xi: DVec3::ZERO,
        xj: DVec3::new(l, 0.0, 0.0),
        qi: DQuat::from_rotation_z(phi),
        qj: DQuat::IDENTITY,
    };
    let r = beam_bond(&geom(&s), l, &k);
    let f_expect = 6.0 * e * ib * phi / (l * l);
    assert!(
        (r.force_j.y - f_expect).abs() < 1e-4 * f_expect,
        "{} vs {f_expect}",
        r.force_j.y
    );
    assert!((r.torque_i.z + 4.0 * e * ib * phi / l).abs() < 1e-4 * 4.0 * e * ib * phi / l);
    assert!((r.torque_j.z + 2.0 * e * ib * phi / l).abs() < 1e-4 * 2.0 * e * ib * phi / l);
    assert!((r.bending_angle() - phi).abs() < 1e-12);
}

#[test]
fn small_angle_limit_is_timoshenko() {
    // End i rotated by phi about z, end j fixed, chord along x: transverse force
    // 6 E I phi / (L^2 (1 + Phi)) and end moments (E I / (L (1 + Phi)))((4 + Phi) phi,
    // (2 - Phi) phi), the shear-deformable beam element; Phi = 3 E d^2 / (4 kappa G L^2).
    let (e, g, d, l, kappa) = (6e9, 3e9, 0.5e-3, 0.5e-3, 0.9);
    let k = BeamStiffness::of(BeamTheory::Timoshenko, e, g, d, l, kappa);
    let ib = std::f64::consts::PI * d.powi(4) / 64.0;
    let area = std::f64::consts::PI * d * d / 4.0;
    let phi_t = 12.0 * e * ib / (kappa * g * area * l * l);
    assert!((shear_parameter(e, g, d, l, kappa) / phi_t - 1.0).abs() < 1e-14);
    assert!(phi_t > 1.5, "{phi_t}: the test wants shear to matter");
    let phi = 1e-5;
    let s = State {
        xi: DVec3::ZERO,
        xj: DVec3::new(l, 0.0, 0.0),
        qi: DQuat::from_rotation_z(phi),
        qj: DQuat::IDENTITY,
    };
    let r = beam_bond(&geom(&s), l, &k);
    let close = |got: f64, want: f64| (got - want).abs() < 1e-4 * want.abs();
    let f_expect = 6.0 * e * ib * phi / (l * l * (1.0 + phi_t));
    assert!(
        close(r.force_j.y, f_expect),
        "{} vs {f_expect}",
        r.force_j.y
    );
    let m = e * ib * phi / (l * (1.0 + phi_t));
    assert!(close(-r.torque_i.z, (4.0 + phi_t) * m), "{}", r.torque_i.z);
    assert!(close(-r.torque_j.z, (2.0 - phi_t) * m), "{}", r.torque_j.z);
    // An arc (equal and opposite end angles) carries no transverse force: its moment is the
    // Euler-Bernoulli one, 2 E I phi / L, whatever Phi.
    let arc = State {
        qi: DQuat::from_rotation_z(phi),
        qj: DQuat::from_rotation_z(-phi),
        ..s
    };
    let r = beam_bond(&geom(&arc), l, &k);
    assert!(r.force_j.y.abs() < 1e-6 * f_expect, "{}", r.force_j.y);
    assert!(
        close(-r.torque_i.z, 2.0 * e * ib * phi / l),
        "{}",
        r.torque_i.z
    );
}

#[test]
fn the_rule_angles_of_arc_s_shape_and_twist() {
    let k = stiffness();
    let l = 0.5e-3;
    let phi = 0.01;
    let at = |qi: DQuat, qj: DQuat| {
        let s = State {
            xi: DVec3::ZERO,
            xj: DVec3::new(l, 0.0, 0.0),
            qi,
            qj,
        };
        let g = geom(&s);
        let r = beam_bond(&g, l, &k);
        [
            BreakingAngle::Chord,
            BreakingAngle::Relative,
            BreakingAngle::ChordAndTwist,
        ]
        .map(|a| a.angle(&g, &r))
    };
    let close = |got: [f64; 3], want: [f64; 3]| (0..3).all(|k| (got[k] - want[k]).abs() < 1e-12);
    // An arc: each end at phi to the chord, 2 phi apart.
    let arc = at(DQuat::from_rotation_z(phi), DQuat::from_rotation_z(-phi));
    assert!(close(arc, [phi, 2.0 * phi, phi]), "{arc:?}");
    // An S: both ends turned alike, parallel to each other.
    let s = at(DQuat::from_rotation_z(phi), DQuat::from_rotation_z(phi));
    assert!(close(s, [phi, 0.0, phi]), "{s:?}");
    // A twist about the chord alone enters only the twist reading.
    let t = at(DQuat::from_rotation_x(phi), DQuat::IDENTITY);
    assert!(close(t, [0.0, 0.0, phi]), "{t:?}");
    // Bending and twist together: sqrt(theta^2 + psi^2) (the twist measure s is exact here:
    // the end axes stay on the chord).
    let both = at(
        DQuat::from_rotation_z(phi) * DQuat::from_rotation_x(phi),
        DQuat::IDENTITY,
    );
    assert!((both[2] - phi.hypot(phi)).abs() < 1e-6 * phi, "{both:?}");
}

#[test]
fn surely_intact_bounds_every_angle_reading() {
    // Random bonds near the rule's boundary: wherever the bound clears a bond, the exact rule
    // keeps it, for each reading, in lanes as in f64.
    let (eps_th, theta_th) = (0.02, 3.5f64.to_radians());
    let l = 0.5e-3;
    let k = stiffness();
    let mut cleared = [0; 3];
    for n in 0..20_000u32 {
        let f = |m: u32| {
            ((n.wrapping_mul(2_654_435_761).wrapping_add(m * 40_503)) % 10_007) as f64 / 10_007.0
                - 0.5
        };
        let a = 2.0 * theta_th;
        let s = State {
            xi: DVec3::ZERO,
            xj: DVec3::new(l * (1.0 + 0.04 * f(1)), 0.0, 0.0),
            qi: DQuat::from_scaled_axis(DVec3::new(f(2), f(3), f(4)) * a),
            qj: DQuat::from_scaled_axis(DVec3::new(f(5), f(6), f(7)) * a),
        };
        let g = geom(&s);
        let r = beam_bond(&g, l, &k);
        let frames = BeamFrames {
            chord: g.chord.into(),
            e_i: g.e_i.into(),
            y_i: g.y_i.into(),
            e_j: g.e_j.into(),
            y_j: g.y_j.into(),
        };
        let t = beam_law::<f64, false>(
            &frames,
            l,
            1.0 / l,
            (k.axial, k.bending, k.bending, k.torsion),
        );
        for (c, kind) in [
            BreakingAngle::Chord,
            BreakingAngle::Relative,
            BreakingAngle::ChordAndTwist,
        ]
        .into_iter()
        .enumerate()
        {
            let angles = kind.angles(&frames, &t);
            let theta = kind.angle(&g, &r);
            assert!(
                (angles.angle() - theta).abs() <= 1e-15 * theta.max(1e-3),
                "{kind:?}"
            );
            if surely_intact(r.strain, eps_th, theta_th, &angles) > 0.0 {
                cleared[c] += 1;
                assert_eq!(
                    breaking_rule(r.strain, theta, eps_th, theta_th, false),
                    None
                );
            }
        }
    }
    // The bound is tight enough to clear most intact bonds of each reading.
    assert!(cleared.iter().all(|&c| c > 2_000), "{cleared:?}");
}

#[test]
fn breaking_rule_is_the_ellipse() {
    let at = |strain: f64, theta: f64| BeamResponse {
        strain,
        bend_sin: [theta.sin(), 0.0],
        bend_cos: [theta.cos(), 1.0],
        ..Default::default()
    };
    let (eps_th, theta_th) = (0.02, 0.06);
    // On the ellipse (eps/eps_th)^2 + theta/theta_th = 1 the bond breaks, just inside not.
    for (frac, mode) in [(0.9, BreakMode::Axial), (0.3, BreakMode::Bending)] {
        let eps = -eps_th * frac;
        let theta = theta_th * (1.0 - frac * frac);
        assert_eq!(
            chord_rule(&at(eps, theta * 1.000001), eps_th, theta_th, false),
            Some(mode)
        );
        assert_eq!(
            chord_rule(&at(eps, theta * 0.999999), eps_th, theta_th, false),
            None
        );
        // In compression with tension_only, only bending counts.
        assert_eq!(
            chord_rule(&at(eps, theta * 1.000001), eps_th, theta_th, true),
            None
        );
    }
    assert_eq!(
        chord_rule(&at(0.0, 2.0), eps_th, theta_th, false),
        Some(BreakMode::Bending)
    );
}

/// The lane bound clears a bond only where the exact rule keeps it, on a grid through the
/// ellipse and past pi/2, and it is tight: it clears every bond 0.5% inside the ellipse.
#[test]
fn surely_intact_is_conservative_and_tight() {
    let (eps_th, theta_th) = (0.02, 3.5f64.to_radians());
    let mut cleared = 0;
    for a in 0..=400 {
        for t in 0..=400 {
            let eps = eps_th * (a as f64 / 200.0 - 1.0) * 1.1;
            let theta = theta_th * t as f64 / 400.0 * 1.1;
            for (theta_i, theta_j) in [(theta, 0.0), (0.3 * theta, theta), (theta, 2.0)] {
                let (s, c) = (
                    [theta_i.sin(), theta_j.sin()],
                    [theta_i.cos(), theta_j.cos()],
                );
                let r = BeamResponse {
                    strain: eps,
                    bend_sin: s,
                    bend_cos: c,
                    ..Default::default()
                };
                let clear = surely_intact(
                    eps,
                    eps_th,
                    theta_th,
                    &RuleAngles {
                        ends: [(s[0] * s[0], c[0]), (s[1] * s[1], c[1])],
                        twist: None,
                    },
                ) > 0.0;
                if clear {
                    cleared += 1;
                    assert_eq!(chord_rule(&r, eps_th, theta_th, false), None);
                }
                let lhs = (eps / eps_th).powi(2) + theta_i.max(theta_j) / theta_th;
                assert!(clear || lhs > 0.995, "eps {eps}, theta {theta_i} {theta_j}");
            }
        }
    }
    assert!(cleared > 50_000, "{cleared}");
}

/// A response at strain `eps` with bending angles `theta` at ends i and j.
fn bent(eps: f64, theta: [f64; 2]) -> BeamResponse {
    BeamResponse {
        strain: eps,
        bend_sin: theta.map(f64::sin),
        bend_cos: theta.map(f64::cos),
        ..Default::default()
    }
}

/// The rule at its edges, with terms that are exact in binary: x / x = 1 and halving and
/// doubling are exact, so each sum below is exactly 1 (or exactly above or below it).
#[test]
fn breaking_rule_at_its_boundaries() {
    let eps_th = 0.02;
    let rule = |r: &BeamResponse, theta_th: f64, tension_only: bool| {
        chord_rule(r, eps_th, theta_th, tension_only)
    };
    let flat = |eps| bent(eps, [0.0, 0.0]);
    // Strain term alone, exactly 1: breaks, as axial; one ulp of strain less keeps the bond.
    assert_eq!(rule(&flat(eps_th), 0.06, false), Some(BreakMode::Axial));
    assert_eq!(rule(&flat(eps_th.next_down()), 0.06, false), None);
    // Bending term alone, exactly 1 (theta_th = the bond's angle): breaks, as bending; with
    // theta_th one ulp larger it is below 1.
    let r = bent(0.0, [0.05, 0.0]);
    let theta = r.bending_angle();
    assert_eq!(rule(&r, theta, false), Some(BreakMode::Bending));
    assert_eq!(rule(&r, theta.next_up(), false), None);
    // Both terms, 1/4 + 3/4 = 1 exactly: a theta_th with theta / theta_th = 0.75 exactly
    // lies within a few ulps of theta / 0.75.
    let quarter = bent(0.5 * eps_th, [0.05, 0.0]);
    let near = (theta / 0.75).to_bits();
    let three_quarters = (near - 4..=near + 4)
        .map(f64::from_bits)
        .find(|&t| theta / t == 0.75)
        .expect("a theta_th with theta / theta_th = 0.75");
    assert_eq!(
        rule(&quarter, three_quarters, false),
        Some(BreakMode::Bending)
    );
    assert_eq!(rule(&quarter, three_quarters.next_up(), false), None);
    // A tie (both terms 1, or both 4) is reported as axial: the rule takes the strain term
    // when it is not the smaller.
    assert_eq!(
        rule(&bent(eps_th, [0.05, 0.0]), theta, false),
        Some(BreakMode::Axial)
    );
    assert_eq!(
        rule(&bent(2.0 * eps_th, [0.05, 0.0]), 0.25 * theta, false),
        Some(BreakMode::Axial)
    );
    // Just off the tie, the larger term names the mode.
    assert_eq!(
        rule(&bent(eps_th, [0.05, 0.0]), theta.next_down(), false),
        Some(BreakMode::Bending)
    );
    assert_eq!(
        rule(&bent(eps_th.next_up(), [0.05, 0.0]), theta, false),
        Some(BreakMode::Axial)
    );

    // tension_only: a stretched bond breaks as without it; a compressed one not by its strain,
    // and by its bending alone (then as bending, no tie).
    for tension_only in [false, true] {
        assert_eq!(
            rule(&flat(eps_th), 0.06, tension_only),
            Some(BreakMode::Axial)
        );
    }
    assert_eq!(rule(&flat(-eps_th), 0.06, false), Some(BreakMode::Axial));
    assert_eq!(rule(&flat(-eps_th), 0.06, true), None);
    assert_eq!(rule(&flat(-10.0 * eps_th), 0.06, true), None);
    let squeezed = bent(-eps_th, [0.05, 0.0]);
    assert_eq!(rule(&squeezed, theta, false), Some(BreakMode::Axial));
    assert_eq!(rule(&squeezed, theta, true), Some(BreakMode::Bending));
    assert_eq!(rule(&squeezed, theta.next_up(), true), None);

    // The larger end angle counts, whichever end it is at.
    for (ends, larger) in [([0.01, 0.05], 1), ([0.05, 0.01], 0), ([0.05, 0.05], 0)] {
        let r = bent(0.0, ends);
        let at = |k: usize| r.bend_sin[k].atan2(r.bend_cos[k]);
        assert_eq!(r.bending_angle(), at(larger), "{ends:?}");
        assert_eq!(rule(&r, at(larger), false), Some(BreakMode::Bending));
        assert_eq!(rule(&r, at(larger).next_up(), false), None);
    }
}

/// Both particles of a bond of rest length `l` along the turned x axis `turn * x`, end i
/// turned by `turn * qi`, end j by `turn * qj`, stretched to length `l * (1 + eps)`.
fn turned(turn: DQuat, l: f64, eps: f64, qi: DQuat, qj: DQuat) -> State {
    State {
        xi: DVec3::ZERO,
        xj: turn * DVec3::new(l * (1.0 + eps), 0.0, 0.0),
        qi: turn * qi,
        qj: turn * qj,
    }
}

/// Rotations that leave the bond frame as it is, and one that turns it generically.
fn turns() -> [DQuat; 2] {
    [
        DQuat::IDENTITY,
        DQuat::from_scaled_axis(DVec3::new(0.7, -1.9, 1.2)),
    ]
}

#[test]
fn pure_torsion_gives_the_torsional_moment() {
    // Chord along the bond axis at its rest length, end j twisted by phi about it, end i not:
    // no strain and no bending (b_i = b_j = 0), twist s = n . (y_i x y_j) = sin phi. From
    // U = (G J / (2 L0)) s^2 with J = pi d^4 / 32 (module doc), by hand: h = (G J / L0) sin phi,
    // T_j = -h (y_i . y_j) n = -(G J / L0) sin phi cos phi n, T_i = -T_j, F_j = 0: for small
    // phi the textbook torsion moment G J phi / L0. G differs from E so that one standing in
    // for the other shows.
    let (e, g, d, l) = (6e9, 2.5e9, 0.5e-3, 0.5e-3);
    let k = BeamStiffness::new(e, g, d, l);
    let k_t = g * std::f64::consts::PI * d.powi(4) / 32.0 / l;
    for turn in turns() {
        let n = turn * DVec3::X;
        for phi in [1e-4, 0.05, -0.3] {
            let s = turned(turn, l, 0.0, DQuat::IDENTITY, DQuat::from_rotation_x(phi));
            let r = beam_bond(&geom(&s), l, &k);
            let want = -k_t * phi.sin() * phi.cos();
            let u = 0.5 * k_t * phi.sin().powi(2);
            // The turned end axes and the chord direction are unit vectors rounded to ~1e-16
            // per component, and the chord's length gives a strain of that size: the torques
            // carry ~1e-16 k_t to 1e-15 k_t (observed <= 7e-16 k_t), the force the axial
            // rigidity times that strain (observed 2.6e-13 N = 2.2e-16 E A, one unit in the
            // last place of the strain), the energy ~1e-16 k_t |phi| (observed <= 1.9e-16
            // k_t |phi|). The bounds are about ten times those.
            let tol = 1e-14 * k_t;
            assert!(
                (r.torque_j - want * n).length() < tol,
                "{phi}: {}",
                r.torque_j
            );
            assert!(
                (r.torque_i + want * n).length() < tol,
                "{phi}: {}",
                r.torque_i
            );
            assert!(r.force_j.length() < 2e-15 * k.axial, "{phi}: {}", r.force_j);
            assert!(
                (r.energy - u).abs() < 2e-15 * k_t * phi.abs(),
                "{phi}: {}",
                r.energy
            );
            assert!(r.strain.abs() < 1e-15 && r.bending_angle() < 1e-15);
        }
        // The small-angle limit, T = G J phi / L0, to its O(phi^2) correction (2 phi^2 / 3).
        let phi = 1e-4;
        let s = turned(turn, l, 0.0, DQuat::IDENTITY, DQuat::from_rotation_x(phi));
        let r = beam_bond(&geom(&s), l, &k);
        assert!((r.torque_j.dot(n) + k_t * phi).abs() < k_t * phi * phi * phi);
    }
}

#[test]
fn pure_bending_with_equal_end_angles() {
    // Chord along the bond axis at its rest length, both ends turned by theta about the same
    // normal z. From U = k_b (b_i.b_i + b_i.b_j + b_j.b_j), k_b = 2 E I / L0, by hand:
    // - opposite senses (a circular arc, b_j = -b_i, |b| = sin theta): T_i = -k_b sin theta
    //   cos theta z = -T_j and no force: the constant moment E I kappa, kappa = 2 theta / L0;
    // - the same sense (an S, b_j = b_i): T_i = T_j = -3 k_b sin theta cos theta z and a
    //   transverse force F_j = (6 k_b / L0) sin theta cos theta y: for small theta the
    //   element's 6 E I theta / L0 moments and 12 E I theta / L0^2 shear.
    let (e, d, l) = (6e9, 0.5e-3, 0.5e-3);
    let k = BeamStiffness::new(e, 2.5e9, d, l);
    let k_b = 2.0 * e * std::f64::consts::PI * d.powi(4) / 64.0 / l;
    for turn in turns() {
        let (y, z) = (turn * DVec3::Y, turn * DVec3::Z);
        for theta in [1e-4, 0.03, 0.2f64] {
            let m = k_b * theta.sin() * theta.cos();
            for (sense, t_i, t_j, f_j, u) in [
                (-1.0, -m * z, m * z, DVec3::ZERO, k_b * theta.sin().powi(2)),
                (
                    1.0,
                    -3.0 * m * z,
                    -3.0 * m * z,
                    6.0 * m / l * y,
                    3.0 * k_b * theta.sin().powi(2),
                ),
            ] {
                let s = turned(
                    turn,
                    l,
                    0.0,
                    DQuat::from_rotation_z(theta),
                    DQuat::from_rotation_z(sense * theta),
                );
                let r = beam_bond(&geom(&s), l, &k);
                // As in the torsion test: the rounded unit vectors give the torques ~1e-16 k_b
                // to 1e-15 k_b (observed <= 5.5e-16 k_b), the force the axial rigidity times
                // the rounded chord's strain (observed 2.4e-16 E A), the
                // energy 1e-16 k_b theta (observed <= 1.2e-16 k_b at theta = 0.2 and
                // 1.1e-19 k_b at 1e-4), and sin theta 1e-16 (observed <= 1.9e-16). The
                // bounds are about ten times those.
                let tol = 1e-14 * k_b;
                assert!((r.torque_i - t_i).length() < tol, "{theta} {sense}");
                assert!((r.torque_j - t_j).length() < tol, "{theta} {sense}");
                assert!(
                    (r.force_j - f_j).length() < 2e-15 * k.axial,
                    "{theta} {sense}"
                );
                assert!(
                    (r.energy - u).abs() < 1e-14 * k_b * theta,
                    "{theta} {sense}"
                );
                assert!(r.bend_sin.iter().all(|s| (s - theta.sin()).abs() < 2e-15));
                assert!((r.bending_angle() - theta).abs() < 2e-15);
            }
        }
    }
}

#[test]
fn non_coplanar_bending_of_a_stretched_bond() {
    // End i turned by alpha about z, end j by beta about y, chord stretched by eps: the ends
    // bend in perpendicular planes, so e_j . b_i = -sin alpha sin beta is not zero and the
    // term k_b (e_i . b_j) n of T_i = -e_i x (g_i x n) (= -c_i g_i + k_b (e_i . b_j) n) shows.
    // By hand, with n = x, b_i = sin alpha z, b_j = sin beta y, twist s = 0, and (sa, ca, sb,
    // cb) the sines and cosines:
    //   g_i = k_b (0, sb, 2 sa), g_j = k_b (0, 2 sb, sa),
    //   T_i = k_b (sa sb, -ca sb, -2 sa ca),  T_j = k_b (-sa sb, -2 sb cb, -sa cb),
    //   P q = k_b (0, -sa (2 ca + cb), sb (ca + 2 cb)),
    //   F_j = -E A eps x - P q / L, L = L0 (1 + eps) the current length,
    //   U = E A L0 eps^2 / 2 + k_b (sa^2 + sb^2).
    // The x components of the torques are the twisting pair of non-coplanar bending; the
    // transverse force has the current length as its lever arm (T_i + T_j + d x F_j = 0).
    let (e, g, d, l) = (6e9, 2.5e9, 0.5e-3, 0.5e-3);
    let k = BeamStiffness::new(e, g, d, l);
    let area = std::f64::consts::PI * d * d / 4.0;
    let k_b = 2.0 * e * std::f64::consts::PI * d.powi(4) / 64.0 / l;
    for turn in turns() {
        let axes = [turn * DVec3::X, turn * DVec3::Y, turn * DVec3::Z];
        let world = |v: DVec3| v.x * axes[0] + v.y * axes[1] + v.z * axes[2];
        for (alpha, beta, eps) in [(0.02, 0.03, 0.004), (-0.15, 0.07, -0.01)] {
            let s = turned(
                turn,
                l,
                eps,
                DQuat::from_rotation_z(alpha),
                DQuat::from_rotation_y(beta),
            );
            let r = beam_bond(&geom(&s), l, &k);
            let (sa, ca, sb, cb) = (alpha.sin(), alpha.cos(), beta.sin(), beta.cos());
            let t_i = world(k_b * DVec3::new(sa * sb, -ca * sb, -2.0 * sa * ca));
            let t_j = world(k_b * DVec3::new(-sa * sb, -2.0 * sb * cb, -sa * cb));
            let len = l * (1.0 + eps);
            let p_q = k_b * DVec3::new(0.0, -sa * (2.0 * ca + cb), sb * (ca + 2.0 * cb));
            let f_j = world(DVec3::new(-e * area * eps, 0.0, 0.0) - p_q / len);
            let u = 0.5 * e * area * l * eps * eps + k_b * (sa * sa + sb * sb);
            // The rounded unit vectors give the torques ~1e-15 k_b (observed <= 6e-16 k_b),
            // the force the axial rigidity times the chord's rounding, 2e-16 in a strain of
            // 0.4% (observed 2.5e-14 of F), the energy ~1e-15 of U (observed 2e-15). The
            // bounds are ten to fifty times those.
            let tol = 1e-14 * k_b;
            assert!(
                (r.torque_i - t_i).length() < tol,
                "{alpha}: {} vs {t_i}",
                r.torque_i
            );
            assert!(
                (r.torque_j - t_j).length() < tol,
                "{alpha}: {} vs {t_j}",
                r.torque_j
            );
            assert!((r.force_j - f_j).length() < 1e-12 * f_j.length(), "{alpha}");
            assert!((r.energy - u).abs() < 1e-13 * u, "{alpha}");
        }
    }
}
