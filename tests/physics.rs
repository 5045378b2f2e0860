//! Physics acceptance tests: the engine against numbers that physics predicts in closed form
//! (Hertz impact, beam vibration and statics, energy and momentum conservation).
//!
//! Run with `cargo test --release --test physics -- --nocapture` to see measured vs predicted.

use std::f64::consts::PI;

use glam::{DMat3, DQuat, DVec3};
use shatter::dem::laws::thresholds::gamma;
use shatter::dem::{BondEnergy, Simulation};
use shatter::impact::{Impact, ImpactSpeed};
use shatter::params::Params;
use shatter::sample::crystalline::hcp_sphere;
use shatter::sample::{BondLabel, Phase, Sample, SampleBond};

/// Element radius and diameter used throughout (Table I: 0.5 mm diameter).
const R: f64 = 0.25e-3;
const D: f64 = 0.5e-3;

/// Height of free-space tests: many sample radii above the plate z = 0.
const FREE_Z: f64 = 20e-3;

fn sphere_mass(r: f64, rho: f64) -> f64 {
    rho * 4.0 / 3.0 * PI * r.powi(3)
}

/// A sample of unbonded particles of radius `R` at `positions`.
fn particles(positions: &[DVec3]) -> Sample {
    let n = positions.len();
    Sample {
        position: positions.to_vec(),
        radius: vec![R; n],
        phase: vec![Phase::Crystalline; n],
        grain: vec![0; n],
        bonds: Vec::new(),
    }
}

/// Two particles, j at `xi + chord`, bonded with rest length `l0`.
fn bonded_pair(chord: DVec3, l0: f64) -> Sample {
    let xi = DVec3::new(0.0, 0.0, FREE_Z);
    let mut s = particles(&[xi, xi + chord]);
    s.bonds.push(SampleBond {
        i: 0,
        j: 1,
        label: BondLabel::Crystalline,
        rest_length: Some(l0),
    });
    s
}

/// MODEL.md's Euler-Bernoulli beam with G_b = E_b, which the closed forms of the element
/// below describe.
fn euler_bernoulli(mut p: Params) -> Params {
    p.beams.beam_theory = shatter::params::BeamTheory::EulerBernoulli;
    p.beams.shear_modulus_pa = p.beams.youngs_modulus_pa;
    p
}

fn undamped(mut p: Params) -> Params {
    p.interaction.gamma_n = 0.0;
    p.interaction.gamma_t = 0.0;
    p
}

/// Times at which `y` crosses zero from below (`up`) or from above, by linear interpolation
/// between samples. Near a zero crossing of a smooth oscillation the curvature vanishes, so the
/// interpolation error is O(dt^3) per crossing.
fn crossings(t: &[f64], y: &[f64], up: bool) -> Vec<f64> {
    let mut out = Vec::new();
    for k in 1..y.len() {
        let (a, b) = (y[k - 1], y[k]);
        let hit = if up {
            a < 0.0 && b >= 0.0
        } else {
            a > 0.0 && b <= 0.0
        };
        if hit {
            out.push(t[k - 1] + (t[k] - t[k - 1]) * a / (a - b));
        }
    }
    out
}

/// Mean period from same-direction crossings (first to last).
fn period(c: &[f64]) -> f64 {
    assert!(c.len() >= 3, "too few crossings: {c:?}");
    (c[c.len() - 1] - c[0]) / (c.len() - 1) as f64
}

/// A small deterministic RNG (splitmix64), uniform in [-1, 1).
struct Rng(u64);

impl Rng {
    fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        2.0 * ((z >> 11) as f64 / (1u64 << 53) as f64) - 1.0
    }

    fn vec3(&mut self) -> DVec3 {
        DVec3::new(self.uniform(), self.uniform(), self.uniform())
    }
}

fn relative(measured: f64, predicted: f64) -> f64 {
    (measured - predicted).abs() / predicted.abs()
}

// ---------------------------------------------------------------------------------------------
// 1. Hertz impact of one sphere on the plate
// ---------------------------------------------------------------------------------------------

struct Bounce {
    /// Contact duration from the interpolated entry and exit times, s.
    duration: f64,
    /// Steps with z < r, times dt, s.
    duration_steps: f64,
    /// Rebound speed, m/s.
    v_out: f64,
    /// Ledger damping loss at the end, J.
    damping_loss: f64,
    /// Total energy at start and end, J.
    total: (f64, f64),
}

/// Drops one sphere of radius `R` on the plate at `v_in`, time step `dt`.
fn bounce(params: &Params, v_in: f64, dt: f64) -> Bounce {
    let mut p = params.clone();
    p.run.time_step_s = dt;
    // Start just above the plate: the sphere touches it after about 10 steps.
    let z0 = R + 10.0 * v_in * dt;
    let mut sim = Simulation::new(&particles(&[DVec3::new(0.0, 0.0, z0)]), &p, 1).unwrap();
    sim.particles.v[0] = DVec3::new(0.0, 0.0, -v_in);
    let e0 = sim.thermo().total;
    let (mut t_in, mut t_out, mut inside) = (None, None, 0usize);
    let mut z_prev = z0;
    while t_out.is_none() {
        sim.step(BondEnergy::Skip);
        let z = sim.particles.x[0].z;
        let t = sim.time;
        if z < R {
            inside += 1;
        }
        if z_prev >= R && z < R {
            t_in = Some(t - dt + dt * (z_prev - R) / (z_prev - z));
        }
        if z_prev < R && z >= R {
            t_out = Some(t - dt + dt * (R - z_prev) / (z - z_prev));
        }
        z_prev = z;
        assert!(sim.steps < 1_000_000, "the sphere never left the plate");
    }
    assert!(sim.first_contact.is_some());
    // A few more steps in free flight: the velocity no longer changes.
    for _ in 0..3 {
        sim.step(BondEnergy::Skip);
    }
    let th = sim.thermo();
    assert_eq!(th.ledger.plate_contacts, 0);
    Bounce {
        duration: t_out.unwrap() - t_in.unwrap(),
        duration_steps: inside as f64 * dt,
        v_out: sim.particles.v[0].z,
        damping_loss: th.ledger.damping_loss,
        total: (e0, th.total),
    }
}

/// Hertz sphere-on-plate quantities for radius `R`: (mass, k = (4/3) E* sqrt(R)).
fn hertz_plate(p: &Params) -> (f64, f64) {
    let (el, pl) = (&p.elements, &p.plate);
    let inv_e_star = (1.0 - el.poisson_ratio.powi(2)) / el.youngs_modulus_pa
        + (1.0 - pl.poisson_ratio.powi(2)) / pl.youngs_modulus_pa;
    let k = 4.0 / 3.0 / inv_e_star * R.sqrt();
    (sphere_mass(R, el.density_kg_m3), k)
}

/// Table I moduli (and the Poisson ratio MODEL.md fixes) written out, so that the Hertz
/// references below are computed from the paper's numbers rather than from the code's defaults.
const E_ELEMENT: f64 = 3.0e9;
const E_PLATE: f64 = 1.0e12;
const NU: f64 = 0.2;
const RHO: f64 = 3000.0;

#[test]
fn hertz_contact_time_and_elastic_restitution() {
    let params = undamped(Params::default());
    let (el, pl) = (&params.elements, &params.plate);
    assert_eq!(
        (el.youngs_modulus_pa, pl.youngs_modulus_pa, el.density_kg_m3),
        (E_ELEMENT, E_PLATE, RHO)
    );
    assert_eq!((el.poisson_ratio, pl.poisson_ratio), (NU, NU));
    // Sphere on a plate: 1/E* = (1 - nu^2)/E_element + (1 - nu^2)/E_plate, R* = R, m* = m.
    // The plate's term is 3e-3 of the sum; the contact time goes as E*^(-2/5).
    let e_star = 1.0 / ((1.0 - NU * NU) / E_ELEMENT + (1.0 - NU * NU) / E_PLATE);
    let e_rigid = E_ELEMENT / (1.0 - NU * NU);
    let m = sphere_mass(R, RHO);
    // t_c = c (5 m / (4 k))^(2/5) v^(-1/5) with k = (4/3) E* sqrt(R) and
    // c = 2 int_0^1 du / sqrt(1 - u^(5/2)) = (4/5) B(2/5, 1/2) = 2.94329...
    // (Landau & Lifshitz, Theory of Elasticity, section 9).
    let c = 0.8 * gamma(0.4) * gamma(0.5) / gamma(0.9);
    assert!((c - 2.9432).abs() < 1e-4, "{c}");
    let contact_time = |e: f64, v: f64| {
        c * (5.0 * m / (4.0 * (4.0 / 3.0) * e * R.sqrt())).powf(0.4) * v.powf(-0.2)
    };
    // Velocity Verlet errs by O((pi dt / t_c)^2) ~ 1e-6 at over 3000 steps per contact, and
    // entry and exit are interpolated where the force vanishes like xi^(3/2): 2e-8 (1 m/s) and
    // 5e-8 (10 m/s) are observed. 1e-6 bounds that, and is a thousandth of what a rigid plate
    // (the plate's compliance left out) changes: 1.2e-3.
    let tol = 1e-6;
    let rigid_shift = relative(contact_time(e_rigid, 1.0), contact_time(e_star, 1.0));
    assert!(
        rigid_shift > 10.0 * tol,
        "the plate's compliance is {rigid_shift:e} of t_c"
    );
    for v in [1.0f64, 10.0] {
        let t_c = contact_time(e_star, v);
        // t_c is 5.0 us at 1 m/s and 3.1 us at 10 m/s.
        let dt = 1e-9;
        assert!(t_c / dt > 3000.0);
        let b = bounce(&params, v, dt);
        let e = b.v_out / v;
        eprintln!(
            "hertz v = {v} m/s: contact {:.9e} s (steps: {:.6e}), Hertz t_c {t_c:.9e} s, \
             rel. err {:.2e} (rigid plate: {:.2e}); restitution {e:.12}; energy {:.9e} -> \
             {:.9e} J",
            b.duration,
            b.duration_steps,
            relative(b.duration, t_c),
            relative(b.duration, contact_time(e_rigid, v)),
            b.total.0,
            b.total.1
        );
        assert!(relative(b.duration, t_c) < tol, "contact time");
        assert!((b.duration_steps - b.duration).abs() <= 1.01 * dt);
        // Without damping the Hertz force is conservative: e = 1 up to the integrator's
        // bounded energy error, O((omega dt)^2) ~ 1e-6 inside the contact and far less once
        // the force is off again (4e-10 and 1.3e-9 are observed); 1e-7 bounds it.
        assert!((e - 1.0).abs() < 1e-7, "restitution {e}");
        assert_eq!(b.damping_loss, 0.0);
    }
}

/// Two free elements of radius `R` fired head on along x at relative speed `v_rel`, time step
/// `dt`: (contact duration from the interpolated entry and exit, largest sampled overlap,
/// relative speed after / before).
fn collision(params: &Params, v_rel: f64, dt: f64) -> (f64, f64, f64) {
    let mut p = params.clone();
    p.run.time_step_s = dt;
    // Apart by 10 steps of approach.
    let half = R + 5.0 * v_rel * dt;
    let at = |x: f64| DVec3::new(x, 0.3e-3, FREE_Z);
    let mut sim = Simulation::new(&particles(&[at(-half), at(half)]), &p, 1).unwrap();
    sim.particles.v[0] = DVec3::new(0.5 * v_rel, 0.0, 0.0);
    sim.particles.v[1] = DVec3::new(-0.5 * v_rel, 0.0, 0.0);
    let gap = |sim: &Simulation| (sim.particles.x[1] - sim.particles.x[0]).length() - 2.0 * R;
    let (mut t_in, mut t_out, mut deepest) = (None, None, 0.0f64);
    let mut prev = gap(&sim);
    while t_out.is_none() {
        sim.step(BondEnergy::Skip);
        let (g, t) = (gap(&sim), sim.time);
        deepest = deepest.max(-g);
        if prev >= 0.0 && g < 0.0 {
            t_in = Some(t - dt + dt * prev / (prev - g));
        }
        if prev < 0.0 && g >= 0.0 {
            t_out = Some(t - dt + dt * (-prev) / (g - prev));
        }
        prev = g;
        assert!(sim.steps < 1_000_000, "the elements never separated");
    }
    for _ in 0..3 {
        sim.step(BondEnergy::Skip);
    }
    assert_eq!(sim.ledger.particle_contacts, 0);
    assert_eq!(sim.ledger.plate_contacts, 0);
    let v_out = (sim.particles.v[1] - sim.particles.v[0]).x;
    (t_out.unwrap() - t_in.unwrap(), deepest, v_out / v_rel)
}

#[test]
fn particle_particle_hertz_collision_time_and_restitution() {
    // Two equal elements: 1/E* = 2 (1 - nu^2) / E (1.5625 GPa), R* = R / 2, m* = m / 2. The
    // relative coordinate obeys m* xi'' = -(4/3) E* sqrt(R*) xi^(3/2); energy conservation gives
    // the deepest overlap at approach speed v and the duration t_c = 2.94329 xi_max / v
    // (Landau & Lifshitz, Theory of Elasticity, section 9; the constant as on the plate):
    //   xi_max = (15 m* v^2 / (16 E* sqrt(R*)))^(2/5),
    //   t_c = 2.94329 (15/16)^(2/5) (m*^2 / (R* E*^2 v))^(1/5) = 2.8683 (m*^2 / (R* E*^2 v))^(1/5).
    let params = undamped(Params::default());
    assert_eq!(params.elements.youngs_modulus_pa, E_ELEMENT);
    let e_star = E_ELEMENT / (2.0 * (1.0 - NU * NU));
    let (m_red, r_red) = (0.5 * sphere_mass(R, RHO), 0.5 * R);
    let c = 0.8 * gamma(0.4) * gamma(0.5) / gamma(0.9) * (15.0f64 / 16.0).powf(0.4);
    assert!((c - 2.8683).abs() < 1e-4, "{c}");
    for v in [2.0f64, 20.0] {
        let t_c = c * (m_red * m_red / (r_red * e_star * e_star * v)).powf(0.2);
        let xi_max = (15.0 * m_red * v * v / (16.0 * e_star * r_red.sqrt())).powf(0.4);
        let dt = 1e-9;
        // 5.0 us at 2 m/s, 3.2 us at 20 m/s: over 3000 steps per contact.
        assert!(t_c / dt > 3000.0);
        let (duration, deepest, e) = collision(&params, v, dt);
        eprintln!(
            "particle collision v = {v} m/s: contact {duration:.9e} s vs Hertz {t_c:.9e} s, rel. \
             err {:.2e}; overlap {deepest:.9e} m vs {xi_max:.9e} m, rel. err {:.2e}; \
             restitution {e:.12}",
            relative(duration, t_c),
            relative(deepest, xi_max)
        );
        // As on the plate: Verlet's O((pi dt / t_c)^2) ~ 1e-6 and the interpolation where the
        // force vanishes (2e-8 and 5e-8 are observed); 1e-6 bounds it. A wrong R* (R instead of
        // R / 2) or E* (one element's instead of both) changes t_c by 15% or more.
        assert!(relative(duration, t_c) < 1e-6, "contact time");
        // The deepest sampled overlap misses the true one by the curvature over half a step,
        // (pi dt / t_c)^2 / 8 ~ 1e-7, plus Verlet's error (2e-8 is observed); 1e-6 bounds it.
        assert!(relative(deepest, xi_max) < 1e-6, "largest overlap");
        // As on the plate (4e-10 and 1.6e-9 are observed).
        assert!((e - 1.0).abs() < 1e-7, "restitution {e}");
    }
}

#[test]
fn hertz_damped_restitution_matches_first_order_loss() {
    // Table I damping (gamma_n = 1e-4 kg/s) is weak: gamma_n / sqrt(k_eff m) ~ 1e-3. To first
    // order in gamma_n the loss is gamma_n int v^2 dt over the elastic trajectory,
    //   dE = gamma_n int v dxi = 2 gamma_n v xi_max int_0^1 sqrt(1 - u^(5/2)) du
    //      = 2 gamma_n v xi_max (2/5) B(2/5, 3/2),
    // with xi_max = (5 m v^2 / (4 k))^(2/5).
    let params = Params::default();
    let (m, k) = hertz_plate(&params);
    let gamma_n = params.interaction.gamma_n;
    let beta = 0.4 * gamma(0.4) * gamma(1.5) / gamma(1.9);
    for v in [1.0f64, 10.0] {
        let b = bounce(&params, v, 1e-9);
        let xi_max = (5.0 * m * v * v / (4.0 * k)).powf(0.4);
        let predicted = 2.0 * gamma_n * v * xi_max * beta;
        let lost = 0.5 * m * (v * v - b.v_out * b.v_out);
        let e = b.v_out / v;
        let e_pred = (1.0 - predicted / (0.5 * m * v * v)).sqrt();
        eprintln!(
            "damped hertz v = {v} m/s: restitution {e:.8} (first order {e_pred:.8}); \
             kinetic energy lost {lost:.6e} J, ledger {:.6e} J, predicted {predicted:.6e} J; \
             total {:.9e} -> {:.9e} J",
            b.damping_loss, b.total.0, b.total.1
        );
        assert!(e < 1.0);
        // Second-order terms in the damping ratio (~1e-3) and the clipping of the normal force
        // at zero in the last ~1% of the overlap (where k xi^(3/2) < gamma_n v) make the
        // first-order loss good to ~1% (0.3-0.4% is observed); 2% bounds that.
        assert!(
            relative(lost, predicted) < 2e-2,
            "loss {lost} vs {predicted}"
        );
        // The ledger must account for what the sphere actually lost: its rectangle rule with
        // half-step velocities errs by O(dt / t_c) ~ 3e-4 at most (1e-6 is observed).
        assert!(
            relative(b.damping_loss, lost) < 1e-3,
            "ledger {} vs {lost}",
            b.damping_loss
        );
        assert!(relative(b.total.1, b.total.0) < 1e-6, "total energy");
    }
}

// ---------------------------------------------------------------------------------------------
// 2. Axial vibration of a bonded pair
// ---------------------------------------------------------------------------------------------

#[test]
fn bonded_pair_axial_frequency() {
    let mut params = undamped(Params::default());
    // The pair oscillates by +-1e-4 L0 about L0 = 2 R, so it overlaps by up to 5e-8 m in the
    // compressed half; exclude the Hertz contact of the bonded pair to test the bond alone.
    params.interaction.bonded_contacts = false;
    let b = &params.beams;
    let l0 = D;
    let area = PI * b.diameter_m.powi(2) / 4.0;
    let k_a = b.youngs_modulus_pa * area / l0;
    let m = sphere_mass(R, params.elements.density_kg_m3);
    // Two equal masses on a spring: reduced mass m / 2.
    let omega = (2.0 * k_a / m).sqrt();
    let t_pred = 2.0 * PI / omega;
    params.run.time_step_s = t_pred / 1000.0;
    let dt = params.run.time_step_s;
    let chord = DVec3::new(l0 * (1.0 + 1e-4), 0.0, 0.0);
    let mut sim = Simulation::new(&bonded_pair(chord, l0), &params, 1).unwrap();
    let (mut t, mut y) = (vec![0.0], vec![1e-4 * l0]);
    let steps = (10.3 * t_pred / dt) as usize;
    for _ in 0..steps {
        sim.step(BondEnergy::Skip);
        t.push(sim.time);
        y.push((sim.particles.x[1] - sim.particles.x[0]).length() - l0);
    }
    let up = crossings(&t, &y, true);
    let down = crossings(&t, &y, false);
    let t_meas = 0.5 * (period(&up) + period(&down));
    let amp = y.iter().fold(0.0f64, |a, &b| a.max(b.abs()));
    eprintln!(
        "axial: period {t_meas:.8e} s vs sqrt(2 k_a / m) prediction {t_pred:.8e} s, rel. err \
         {:.2e} ({} up / {} down crossings); amplitude {amp:.4e} m (start {:.4e} m)",
        relative(t_meas, t_pred),
        up.len(),
        down.len(),
        1e-4 * l0
    );
    // Velocity Verlet shortens the period by (omega dt)^2 / 24 = 1.6e-6 at dt = T / 1000 (its
    // discrete frequency is (2 / dt) asin(omega dt / 2)); the collinear axial law is linear in L.
    // 1e-4 relative (the brief asks for 1%) allows any second-order integrator at this step.
    let t_verlet = PI * dt / (0.5 * omega * dt).asin();
    eprintln!(
        "axial: velocity-Verlet discrete period {t_verlet:.8e} s, measured rel. err vs it {:.2e}",
        relative(t_meas, t_verlet)
    );
    assert!(relative(t_meas, t_pred) < 1e-4, "axial period");
    // No energy leaks out of the mode: the amplitude stays 1e-4 L0.
    assert!(relative(amp, 1e-4 * l0) < 1e-3);
}

// ---------------------------------------------------------------------------------------------
// 3. Bending and twist against the Euler-Bernoulli element
// ---------------------------------------------------------------------------------------------

/// A bonded pair along x at its rest length, of Euler-Bernoulli beams; `deform` changes
/// positions or orientations, then one step from rest (v = w = 0, no forces at t = 0, so the
/// drift moves nothing) evaluates the forces and torques of the deformed state into
/// `particles.f` / `.t`.
fn static_response(deform: impl FnOnce(&mut Simulation)) -> (DVec3, DVec3, DVec3, DVec3) {
    let mut params = undamped(euler_bernoulli(Params::default()));
    params.interaction.bonded_contacts = false;
    let mut sim = Simulation::new(&bonded_pair(DVec3::new(D, 0.0, 0.0), D), &params, 1).unwrap();
    let p = &sim.particles;
    assert!(
        p.f.iter().chain(&p.t).all(|f| f.length() == 0.0),
        "undeformed bond exerts forces"
    );
    deform(&mut sim);
    let x0 = sim.particles.x.clone();
    sim.step(BondEnergy::Skip);
    assert_eq!(
        sim.particles.x, x0,
        "the particles moved in the evaluation step"
    );
    let p = &sim.particles;
    (p.f[0], p.f[1], p.t[0], p.t[1])
}

fn beam_constants(p: &Params) -> (f64, f64) {
    let d = p.beams.diameter_m;
    let i_b = PI * d.powi(4) / 64.0;
    (
        p.beams.youngs_modulus_pa * i_b,
        p.beams.shear_modulus_pa * 2.0 * i_b,
    )
}

#[test]
fn bending_matches_euler_bernoulli_element() {
    let (ei, gj) = beam_constants(&euler_bernoulli(Params::default()));
    let l = D;
    // Corrections to the linear element are O(delta/L) ~ 1e-6 (geometric) and round-off is
    // ~1e-16 * FREE_Z / delta ~ 1e-8; 1e-4 relative (the brief asks for 1%) is a safe bound
    // that still separates the balanced element from e.g. the 2008 paper's 3 E I / L^2 moment.
    let tol = 1e-4;
    let check = |what: &str, got: f64, want: f64| {
        eprintln!(
            "{what}: {got:.9e} vs EB {want:.9e}, rel. err {:.2e}",
            relative(got, want)
        );
        assert!(relative(got, want) < tol, "{what}: {got} vs {want}");
    };
    // Components the linear element says vanish: they are O(delta / L) = 1e-6 of the main
    // ones (the chord turns by delta / L), so 1e-5 of the scale.
    let small = |v: DVec3, scale: f64, what: &str| {
        assert!(v.length() < 1e-5 * scale, "{what} should vanish: {v}");
    };

    // (a) End j displaced transversely by delta, both ends clamped (no rotation): transverse
    // force 12 E I delta / L^3 against the displacement, end moments 6 E I delta / L^2 at both
    // ends, in the same sense.
    let delta = 1e-6 * l;
    let (fi, fj, ti, tj) = static_response(|s| s.particles.x[1].y += delta);
    let f_eb = 12.0 * ei * delta / l.powi(3);
    let m_eb = 6.0 * ei * delta / l.powi(2);
    check("displacement: force on j (-y)", -fj.y, f_eb);
    check("displacement: moment on i (+z)", ti.z, m_eb);
    check("displacement: moment on j (+z)", tj.z, m_eb);
    small(fi + fj, f_eb, "F_i + F_j");
    small(DVec3::new(fj.x, 0.0, fj.z), f_eb, "F_j off the y axis");
    small(DVec3::new(ti.x, ti.y, 0.0), m_eb, "T_i off the z axis");

    // (b) End i rotated by phi about z, j clamped, no displacement: moments 4 E I phi / L at i
    // and 2 E I phi / L at j (against the rotation), shear 6 E I phi / L^2.
    let phi = 1e-6;
    let (fi, fj, ti, tj) = static_response(|s| s.particles.q[0] = DQuat::from_rotation_z(phi));
    check("rotation: moment on i (-z)", -ti.z, 4.0 * ei * phi / l);
    check("rotation: moment on j (-z)", -tj.z, 2.0 * ei * phi / l);
    check(
        "rotation: shear on j (+y)",
        fj.y,
        6.0 * ei * phi / l.powi(2),
    );
    small(fi + fj, 6.0 * ei * phi / l.powi(2), "F_i + F_j");
    // Moment balance about i: T_i + T_j + d x F_j = 0.
    small(
        ti + tj + DVec3::new(l, 0.0, 0.0).cross(fj),
        4.0 * ei * phi / l,
        "moment balance",
    );

    // (c) End j twisted by psi about the bond axis: torque G J psi / L0 against the twist at j,
    // the opposite one at i, no force.
    let psi = 1e-6;
    let (fi, fj, ti, tj) = static_response(|s| s.particles.q[1] = DQuat::from_rotation_x(psi));
    check("twist: torque on j (-x)", -tj.x, gj * psi / l);
    check("twist: torque on i (+x)", ti.x, gj * psi / l);
    small(fi, gj * psi / l / l, "twist force on i");
    small(fj, gj * psi / l / l, "twist force on j");
}

#[test]
fn bonded_pair_torsional_frequency() {
    let mut params = undamped(Params::default());
    params.interaction.bonded_contacts = false;
    let (_, gj) = beam_constants(&params);
    let l0 = D;
    let m = sphere_mass(R, params.elements.density_kg_m3);
    let i_p = 0.4 * m * R * R;
    // Opposite twists theta_i = -theta_j: psi = theta_j - theta_i obeys
    // I_p psi'' = -2 (G J / L0) psi.
    let omega = (2.0 * gj / (l0 * i_p)).sqrt();
    let t_pred = 2.0 * PI / omega;
    params.run.time_step_s = t_pred / 1000.0;
    let dt = params.run.time_step_s;
    let mut sim = Simulation::new(&bonded_pair(DVec3::new(l0, 0.0, 0.0), l0), &params, 1).unwrap();
    // Amplitude psi_max = 2 w0 / omega = 1e-3 rad: the sin^2 law's nonlinearity is ~psi^2 = 1e-6.
    let w0 = 0.5e-3 * omega;
    sim.particles.w[0] = DVec3::new(-w0, 0.0, 0.0);
    sim.particles.w[1] = DVec3::new(w0, 0.0, 0.0);
    let (mut t, mut y) = (Vec::new(), Vec::new());
    let steps = (10.3 * t_pred / dt) as usize;
    let mut worst_bend: f64 = 0.0;
    for _ in 0..steps {
        sim.step(BondEnergy::Skip);
        let rel = sim.particles.q[0].inverse() * sim.particles.q[1];
        t.push(sim.time);
        y.push(2.0 * rel.x.atan2(rel.w));
        worst_bend = worst_bend.max(rel.y.abs().max(rel.z.abs()));
    }
    let up = crossings(&t, &y, true);
    let down = crossings(&t, &y, false);
    let t_meas = 0.5 * (period(&up) + period(&down));
    let amp = y.iter().fold(0.0f64, |a, &b| a.max(b.abs()));
    eprintln!(
        "torsion: period {t_meas:.8e} s vs sqrt(2 G J / (L0 I_p)) prediction {t_pred:.8e} s, \
         rel. err {:.2e}; amplitude {amp:.6e} rad (predicted {:.6e}); off-axis rotation {worst_bend:.1e}",
        relative(t_meas, t_pred),
        2.0 * w0 / omega
    );
    // As for the axial mode: Verlet shortens the period by (omega dt)^2 / 24 = 1.6e-6, and the
    // sin^2 twist energy softens it, lengthening it by psi_max^2 / 4 = 2.5e-7 (measured
    // together: 1.4e-6). 1e-4 relative (the brief asks for 1%) is safe.
    let a = 2.0 * w0 / omega;
    let t_expect = PI * dt / (0.5 * omega * dt).asin() * (1.0 + a * a / 4.0);
    eprintln!(
        "torsion: Verlet + anharmonic period {t_expect:.8e} s, measured rel. err vs it {:.2e}",
        relative(t_meas, t_expect)
    );
    assert!(relative(t_meas, t_pred) < 1e-4, "torsional period");
    assert!(
        relative(amp, 2.0 * w0 / omega) < 1e-3,
        "torsional amplitude"
    );
    // Pure twist about the bond axis excites no bending.
    assert!(worst_bend < 1e-12, "{worst_bend}");
}

// ---------------------------------------------------------------------------------------------
// 3b. The critical time step of a bonded pair
// ---------------------------------------------------------------------------------------------

/// The normal modes of two equal elements (mass m, moment of inertia I_p) joined by one beam
/// of length L (Euler-Bernoulli element, MODEL.md section 1), in closed form: omega^2 of the
/// axial, torsional and the two bending modes (each bending mode twice, in the two planes
/// through the axis). Six modes are rigid. For the bending modes take one plane: end
/// rotations theta_i, theta_j and transverse displacements v_i, v_j; the elastic modes are
/// M-orthogonal to the rigid translation and rotation, which leaves
/// - antisymmetric: theta_i = -theta_j = theta, v_i = v_j = 0. The chord keeps its direction, the
///   end angles are +-theta, U = (2 E I / L)(theta^2 - theta^2 + theta^2), T = I_p theta'^2:
///   omega^2 = 2 E I / (L I_p);
/// - symmetric: theta_i = theta_j = theta, v_j = -v_i = u = -2 I_p theta / (m L). The chord turns
///   by 2 u / L, both end angles are phi = theta (1 + 4 I_p / (m L^2)), U = (2 E I / L) 3 phi^2,
///   T = I_p theta'^2 (1 + 4 I_p / (m L^2)): omega^2 = 6 E I (1 + 4 I_p / (m L^2)) / (L I_p).
///
/// With I_p = m L^2 / 10 (L = d = 2 r) and d_b = L these are 20 and 84 E I / (m L^3), against
/// 32 (axial, 2 E A / (m L)) and 40 (torsion, 2 G J / (L I_p)): the symmetric bending mode is
/// the fastest. (A Jacobi diagonalisation of the 4x4 bending element gives 20 and 84 too.)
fn pair_modes(p: &Params, l: f64) -> [(&'static str, f64); 4] {
    let (ei, gj) = beam_constants(p);
    let area = PI * p.beams.diameter_m.powi(2) / 4.0;
    let m = sphere_mass(R, p.elements.density_kg_m3);
    let i_p = 0.4 * m * R * R;
    let chi = 1.0 + 4.0 * i_p / (m * l * l);
    [
        ("axial", 2.0 * p.beams.youngs_modulus_pa * area / (m * l)),
        ("torsion", 2.0 * gj / (l * i_p)),
        ("antisymmetric bending", 2.0 * ei / (l * i_p)),
        ("symmetric bending", 6.0 * ei * chi / (l * i_p)),
    ]
}

#[test]
fn bonded_pair_critical_step_bounds_its_fastest_mode() {
    let mut params = undamped(euler_bernoulli(Params::default()));
    params.interaction.bonded_contacts = false;
    let l = D;
    let modes = pair_modes(&params, l);
    let (fastest, w2_max) = modes
        .iter()
        .copied()
        .fold(("", 0.0f64), |a, b| if b.1 > a.1 { b } else { a });
    assert_eq!(fastest, "symmetric bending");
    let omega_max = w2_max.sqrt();

    // The engine carries that mode at the closed-form frequency: start it with v_j = -v_i =
    // -(2 I_p / (m L)) w0 y_hat and w_i = w_j = w0 z_hat (no momentum, no angular momentum) and
    // time the spin's zero crossings, at dt = T / 1000.
    let t_pred = 2.0 * PI / omega_max;
    params.run.time_step_s = t_pred / 1000.0;
    let dt = params.run.time_step_s;
    let mut sim = Simulation::new(&bonded_pair(DVec3::new(l, 0.0, 0.0), l), &params, 1).unwrap();
    let m = sim.particles.mass[0];
    let i_p = sim.particles.inertia(0);
    // Amplitude theta ~ w0 / omega = 1e-4 rad.
    let w0 = 1e-4 * omega_max;
    let u_dot = 2.0 * i_p / (m * l) * w0;
    sim.particles.w[0] = DVec3::new(0.0, 0.0, w0);
    sim.particles.w[1] = DVec3::new(0.0, 0.0, w0);
    sim.particles.v[0] = DVec3::new(0.0, u_dot, 0.0);
    sim.particles.v[1] = DVec3::new(0.0, -u_dot, 0.0);
    let (mut t, mut y) = (Vec::new(), Vec::new());
    for _ in 0..(10.3 * t_pred / dt) as usize {
        sim.step(BondEnergy::Skip);
        t.push(sim.time);
        y.push(sim.particles.w[0].z);
    }
    let t_meas = 0.5 * (period(&crossings(&t, &y, true)) + period(&crossings(&t, &y, false)));
    eprintln!(
        "pair modes omega^2 (1/s^2): {modes:?}; symmetric bending period {t_meas:.8e} s vs \
         {t_pred:.8e} s, rel. err {:.2e}",
        relative(t_meas, t_pred)
    );
    // As for the axial mode: Verlet's (omega dt)^2 / 24 = 1.6e-6 and the O(theta^2) = 1e-8
    // geometric terms; 1e-4 separates the symmetric mode from every other (20 to 40 against 84).
    assert!(relative(t_meas, t_pred) < 1e-4, "symmetric bending period");

    // The estimate: Verlet is stable for omega_max dt < 2, so the critical step is
    // 2 / omega_max = 2.52e-7 s. Without damping the estimate is 2 / omega_est, omega_est the
    // Gershgorin bound of the same 12x12 problem (2.33e-7 s): it must not exceed the true
    // critical step, and it is 1.08 times too small (omega_est^2 = 97.9 E I / (m L^3) against
    // 84), so it is not absurdly loose either: 1.25 bounds that ratio.
    let est = sim
        .critical_step(0.0)
        .expect("a bonded pair has a critical step");
    assert_eq!(est.limited_by, "beam bonds");
    assert_eq!(est.dt, est.undamped);
    let ratio = (2.0 / omega_max) / est.dt;
    eprintln!(
        "critical step: estimate {:.6e} s, true 2 / omega_max {:.6e} s, ratio {ratio:.5}",
        est.dt,
        2.0 / omega_max
    );
    assert!(
        (1.0..1.25).contains(&ratio),
        "true / estimated critical step {ratio}"
    );

    // The refusal: run.stability_fraction of the estimate is the largest step accepted.
    let safety = params.run.stability_fraction;
    let build = |dt: f64| {
        let mut p = params.clone();
        p.run.time_step_s = dt;
        Simulation::new(&bonded_pair(DVec3::new(l, 0.0, 0.0), l), &p, 1)
    };
    let allowed = safety * est.dt;
    let below = build(allowed * (1.0 - 1e-9)).expect("a step just below the limit");
    assert!(below.check_time_step(0.0).is_ok());
    match build(allowed * (1.0 + 1e-9)) {
        Err(shatter::Error::UnstableTimeStep {
            critical,
            safety: s,
            ..
        }) => {
            assert_eq!((critical, s), (est.dt, safety));
        }
        Err(e) => panic!("refused for another reason: {e}"),
        Ok(_) => panic!(
            "a step {:e} above {allowed:e} s was accepted",
            allowed * (1.0 + 1e-9)
        ),
    }
}

// ---------------------------------------------------------------------------------------------
// 4-6. Conservation laws in a bonded hcp ball
// ---------------------------------------------------------------------------------------------

/// An hcp ball of `radius` (elements of diameter `D`) centred at `centre`.
fn hcp_ball(radius: f64, centre: DVec3) -> Sample {
    let mut s = hcp_sphere(radius, D, DQuat::IDENTITY).unwrap();
    for p in &mut s.position {
        *p += centre;
    }
    s
}

/// Random velocities (components uniform in [-v, v]) and spins (in [-w, w]) with zero total
/// momentum and zero total angular momentum: the centre-of-mass velocity and the rigid rotation
/// omega = I^-1 L (I including the spins' inertia) are subtracted.
fn random_motion(sim: &mut Simulation, v: f64, w: f64, seed: u64) {
    let mut rng = Rng(seed);
    let p = &mut sim.particles;
    let n = p.len();
    for a in 0..n {
        p.v[a] = v * rng.vec3();
        p.w[a] = w * rng.vec3();
    }
    let mass: f64 = p.mass.iter().sum();
    let com = (0..n).map(|a| p.mass[a] * p.x[a]).sum::<DVec3>() / mass;
    let v_com = (0..n).map(|a| p.mass[a] * p.v[a]).sum::<DVec3>() / mass;
    let mut l = DVec3::ZERO;
    let mut inertia = DMat3::ZERO;
    for a in 0..n {
        p.v[a] -= v_com;
        let r = p.x[a] - com;
        l += p.mass[a] * r.cross(p.v[a]) + p.inertia(a) * p.w[a];
        inertia += p.mass[a]
            * (DMat3::from_diagonal(DVec3::splat(r.length_squared()))
                - DMat3::from_cols(r * r.x, r * r.y, r * r.z))
            + DMat3::from_diagonal(DVec3::splat(p.inertia(a)));
    }
    let omega = inertia.inverse() * l;
    for a in 0..n {
        let r = p.x[a] - com;
        p.v[a] -= omega.cross(r);
        p.w[a] -= omega;
    }
}

fn unbreakable(mut p: Params) -> Params {
    p.beams.strain_threshold = 1.0;
    p.beams.bending_threshold_deg = 90.0;
    p
}

/// Sum over particles of |F|^2 / m + |T|^2 / I for the current forces (W / s, i.e. J / s^2).
fn force_norm(sim: &Simulation) -> f64 {
    let p = &sim.particles;
    (0..p.len())
        .map(|a| {
            p.f[a].length_squared() * p.inv_mass[a] + p.t[a].length_squared() * p.inv_inertia[a]
        })
        .sum()
}

#[test]
fn undamped_ball_conserves_energy() {
    // Velocity Verlet does not conserve H exactly: for a linear system it conserves
    //   H_mod = H - (dt^2 / 8) sum_a (|F_a|^2 / m_a + |T_a|^2 / I_a)
    // (per normal mode: v^2/2 + omega^2 x^2/2 - (omega dt)^2 omega^2 x^2 / 8). H itself fluctuates
    // by up to (omega dt)^2 / 4 of each mode's energy, which at the default dt = 1e-8 s and the
    // ball's fastest modes (omega ~ 1e7 rad/s; Gershgorin bound 3e7) is ~1e-3, not 1e-4: that
    // part of the brief cannot hold for H at dt = 1e-8 whatever the engine does. Starting at
    // equilibrium (all energy kinetic), H - H(0) = sum_k (omega_k dt)^2 omega_k^2 x_k^2 / 8 >= 0,
    // whose time average is (dt^2 / 8) sum_k omega_k^2 E_k = (dt^2 / 8) (v^T K v / 2): the
    // stiffness quadratic form along the initial velocities, measured below by a static
    // evaluation of the bond energy at the displacement s (v, w). So this test checks
    //  (a) H - H(0) >= 0 on average, with the predicted mean (a bug in a force, a torque or the
    //      energy bookkeeping would not give it);
    //  (b) H_mod, the quantity the integrator does conserve, within the brief's 1e-4 at dt = 1e-8;
    //  (c) no drift: H - H(0) averages the same over both halves of the run.
    let params = unbreakable(undamped(Params::default()));
    let dt = params.run.time_step_s;
    assert_eq!(dt, 1e-8);
    let sample = hcp_ball(2e-3, DVec3::new(0.0, 0.0, FREE_Z));
    let mut sim = Simulation::new(&sample, &params, 3).unwrap();
    // 0.1 m/s and 400 rad/s (0.1 m/s at the surface): strains ~1e-4, far from any threshold.
    random_motion(&mut sim, 0.1, 400.0, 11);
    let (v, w) = (sim.particles.v.clone(), sim.particles.w.clone());

    // v^T K v / 2 = U(s v, s w) / s^2 for small s (displacements ~1e-10 m: the anharmonic
    // correction is ~1e-6; Hertz contacts at zero overlap add no stiffness).
    let s = 1e-9;
    let mut probe = Simulation::new(&sample, &params, 3).unwrap();
    for a in 0..probe.particles.len() {
        probe.particles.x[a] += s * v[a];
        probe.particles.q[a] = DQuat::from_scaled_axis(s * w[a]);
    }
    probe.step(BondEnergy::Skip);
    let quad = probe.thermo().ledger.bond_energy / (s * s);

    let th0 = sim.thermo();
    let e0 = th0.total;
    assert!(th0.ledger.bond_energy == 0.0 && th0.kinetic > 0.0);
    let h_mod = |sim: &Simulation| sim.thermo().total - dt * dt / 8.0 * force_norm(sim);
    let m0 = h_mod(&sim);
    let steps = 10_000;
    let (mut worst, mut worst_mod) = (0.0f64, 0.0f64);
    let mut halves = [0.0; 2];
    for k in 0..steps {
        sim.step(BondEnergy::Skip);
        let th = sim.thermo();
        let err = (th.total - e0) / e0;
        worst = worst.max(err.abs());
        worst_mod = worst_mod.max(((h_mod(&sim) - m0) / e0).abs());
        halves[2 * k / steps] += err / (steps / 2) as f64;
    }
    let th = sim.thermo();
    assert_eq!(th.broken_bonds, 0);
    let mean = 0.5 * (halves[0] + halves[1]);
    let predicted = dt * dt / 8.0 * quad / e0;
    eprintln!(
        "energy: {} particles, {} bonds, dt {dt:e} s, {steps} steps: |H - H0| / H0 max {worst:.3e}, \
         mean {mean:.4e} (predicted (dt^2/8) v^T K v / (2 H0) = {predicted:.4e}, rel. err {:.2e}), \
         halves {:.4e} / {:.4e}; modified energy H_mod max rel. change {worst_mod:.3e}; \
         {} particle contacts at the end",
        sim.particles.len(),
        sim.bonds.len(),
        relative(mean, predicted),
        halves[0],
        halves[1],
        th.ledger.particle_contacts
    );
    // (a) The mean is a time average over ~300 periods of the fast modes, so the oscillating
    // terms average out to ~1e-2 of it; contact forces and anharmonicity are < 1e-3 of the bond
    // forces. 5% bounds these (0.5% is observed).
    assert!(
        relative(mean, predicted) < 0.05,
        "mean energy error {mean} vs {predicted}"
    );
    // The largest excursion of H is at most twice its mean (each mode's term is between 0 and
    // twice its average).
    assert!(worst < 2.0 * predicted * 1.1, "energy excursion {worst}");
    // (b) What remains in H_mod is O((omega dt)^4) ~ 1e-5 of the vibrational energy plus
    // anharmonic terms: within the brief's 1e-4.
    assert!(worst_mod < 1e-4, "modified energy {worst_mod}");
    // (c) A linear drift D over the run makes the halves' means differ by D / 2: this bounds the
    // drift by 2e-5 of H (2e-7 is observed; the fluctuation itself is 1.8e-3).
    assert!((halves[0] - halves[1]).abs() < 1e-5, "drift {halves:?}");
}

#[test]
fn timoshenko_pair_softens_only_the_symmetric_bending_mode() {
    // The shear-deformable beam divides the S mode's stiffness by 1 + Phi and leaves the arc
    // mode alone (shatter::dem::laws::beam): the pair's symmetric bending mode has
    // omega^2 / (1 + Phi) and its antisymmetric one 2 E I / (L I_p), as for Euler-Bernoulli.
    let mut params = undamped(Params::default());
    params.interaction.bonded_contacts = false;
    params.beams.beam_theory = shatter::params::BeamTheory::Timoshenko;
    let b = &params.beams;
    let l = D;
    let phi = shatter::dem::laws::beam::shear_parameter(
        b.youngs_modulus_pa,
        b.shear_modulus_pa,
        b.diameter_m,
        l,
        b.shear_coefficient,
    );
    assert!(phi > 0.5, "{phi}");
    let modes = pair_modes(&params, l);
    let w2 = |name: &str| modes.iter().find(|m| m.0 == name).unwrap().1;
    let (sym, anti) = (
        w2("symmetric bending") / (1.0 + phi),
        w2("antisymmetric bending"),
    );
    let period = |symmetric: bool, omega: f64| {
        let mut p = params.clone();
        let t_pred = 2.0 * PI / omega;
        p.run.time_step_s = t_pred / 1000.0;
        let dt = p.run.time_step_s;
        let mut sim = Simulation::new(&bonded_pair(DVec3::new(l, 0.0, 0.0), l), &p, 1).unwrap();
        let (m, i_p) = (sim.particles.mass[0], sim.particles.inertia(0));
        let w0 = 1e-4 * omega;
        if symmetric {
            let u_dot = 2.0 * i_p / (m * l) * w0;
            sim.particles.w = vec![DVec3::new(0.0, 0.0, w0); 2];
            sim.particles.v = vec![DVec3::new(0.0, u_dot, 0.0), DVec3::new(0.0, -u_dot, 0.0)];
        } else {
            sim.particles.w = vec![DVec3::new(0.0, 0.0, w0), DVec3::new(0.0, 0.0, -w0)];
        }
        let (mut t, mut y) = (Vec::new(), Vec::new());
        for _ in 0..(10.3 * t_pred / dt) as usize {
            sim.step(BondEnergy::Skip);
            t.push(sim.time);
            y.push(sim.particles.w[0].z);
        }
        let t_meas = 0.5 * (period(&crossings(&t, &y, true)) + period(&crossings(&t, &y, false)));
        (t_meas, t_pred)
    };
    for (name, symmetric, omega2) in [("symmetric", true, sym), ("antisymmetric", false, anti)] {
        let (t_meas, t_pred) = period(symmetric, omega2.sqrt());
        eprintln!(
            "Timoshenko pair, Phi {phi:.3}: {name} bending period {t_meas:.8e} s vs {t_pred:.8e} s, \
             rel. err {:.2e}",
            relative(t_meas, t_pred)
        );
        // As for the Euler-Bernoulli modes: Verlet's (omega dt)^2 / 24 and the O(theta^2)
        // geometric terms are ~1e-6; the softening itself is sqrt(1 + Phi) - 1 > 20%.
        assert!(relative(t_meas, t_pred) < 1e-4, "{name} bending period");
    }
}

/// A 2 mm hcp ball (389 elements, 1902 bonds) fired at `speed` m/s with Table I parameters,
/// for at most `max_time_s`, thresholds drawn from `seed`.
fn ball_impact(speed: f64, max_time_s: f64, seed: u64) -> Impact {
    let mut params = Params::default();
    params.run.max_time_s = max_time_s;
    let sample = hcp_ball(2e-3, DVec3::ZERO);
    Impact::prepare(
        &sample,
        &params,
        ImpactSpeed::Velocity(speed),
        DQuat::IDENTITY,
        seed,
    )
    .unwrap()
}

#[test]
fn bond_stage_energy_is_the_bond_energy_of_the_state_after_the_step() {
    // The thermo rows of a run take the bond energy from the step's bond stage; it must be
    // the sum over the bonds intact after the step at the new positions, as a fresh pass
    // gives it, also in the steps where bonds break. Each term agrees to rounding and the
    // ~1,900 positive terms are added in another order: 1e-12 bounds both with room.
    let mut impact = ball_impact(120.0, 1e-4, 5);
    let sim = &mut impact.sim;
    let check = |sim: &Simulation| {
        let (fresh, staged) = (sim.thermo(), sim.thermo_after_step());
        let (a, b) = (fresh.ledger.bond_energy, staged.ledger.bond_energy);
        assert!(
            b == a || relative(b, a) < 1e-12,
            "bond energy {b} against {a}"
        );
        assert_eq!(
            (fresh.kinetic, fresh.rotational),
            (staged.kinetic, staged.rotational)
        );
        a
    };
    // Without asking, the same as thermo (here the rest state's exact 0).
    assert_eq!(check(sim), 0.0);
    let (mut broke_while_checked, mut largest) = (0, 0.0f64);
    for step in 0..3000 {
        let before = sim.broken_bonds();
        sim.step(BondEnergy::Sum);
        if step % 25 == 0 || sim.broken_bonds() > before {
            largest = largest.max(check(sim));
            broke_while_checked += sim.broken_bonds() - before;
        }
    }
    assert!(
        broke_while_checked > 10,
        "only {broke_while_checked} breaks were checked"
    );
    assert!(largest > 1e-4 * impact.energy, "bond energy {largest} J");
}

#[test]
fn impact_with_breaking_and_damping_conserves_energy() {
    // A 2 mm hcp ball (389 elements, 1902 bonds) at 120 m/s, Table I parameters, 1e4 steps.
    let mut impact = ball_impact(120.0, 1e-4, 5);
    let k = impact.energy;
    let mut e0 = None;
    let mut worst: f64 = 0.0;
    let out = impact
        .run(100, |_, th| {
            let e = *e0.get_or_insert(th.total);
            worst = worst.max(((th.total - e) / e).abs());
            Ok(())
        })
        .unwrap();
    let (a, b) = (out.initial_thermo, out.final_thermo);
    let l = &b.ledger;
    eprintln!(
        "impact: K = {k:.6e} J, total {:.8e} -> {:.8e} J, rel. change {:.2e} (worst {worst:.2e}); \
         {} bonds broken, fracture {:.4e} J, damping {:.4e} J, kinetic {:.4e} J, rotational \
         {:.4e} J, bonds {:.4e} J, contacts {:.4e} J; {} fragments",
        a.total,
        b.total,
        relative(b.total, a.total),
        b.broken_bonds,
        l.fracture_loss,
        l.damping_loss,
        b.kinetic,
        b.rotational,
        l.bond_energy,
        l.contact_energy,
        out.fragments.len()
    );
    // At t = 0 all energy is the collision energy K = M v^2 / 2.
    assert!(relative(a.total, k) < 1e-12);
    assert!(impact.sim.first_contact.is_some());
    assert!(b.broken_bonds > 0 && l.fracture_loss > 0.0 && l.damping_loss > 0.0);
    // The integrator's bounded error concerns only the vibrational energy (bond + contact
    // energy is ~1% of K), broken bonds release their half-step energy, and the damping power
    // is integrated by the rectangle rule: the balance closes to 3.6e-5 at worst and 3.1e-5 at
    // the end (observed, 810 bonds broken). 1e-4 bounds that with a factor ~3; it is under a
    // hundredth of the damping loss (1.6% of K) and of the fracture loss (21%), and the
    // smallest term of the fracture loss, the half-step work of the broken bonds' torques,
    // moves the balance by 3e-4.
    assert!(worst < 1e-4, "energy balance {worst}");
    assert!(relative(b.total, a.total) < 1e-4, "final energy balance");
}

#[test]
fn free_ball_conserves_momentum_and_angular_momentum() {
    // Table I parameters (damped, frictional contacts: bonded neighbors overlap as they
    // vibrate), random motion of 0.5 m/s and 2000 rad/s with zero total P and L, 2000 steps.
    let params = Params::default();
    let sample = hcp_ball(2e-3, DVec3::new(0.0, 0.0, FREE_Z));
    let mut sim = Simulation::new(&sample, &params, 3).unwrap();
    random_motion(&mut sim, 0.5, 2000.0, 29);
    let measure = |sim: &Simulation| {
        let p = &sim.particles;
        let n = p.len();
        let mass: f64 = p.mass.iter().sum();
        let com = (0..n).map(|a| p.mass[a] * p.x[a]).sum::<DVec3>() / mass;
        let (mut mom, mut ang, mut mom_scale, mut ang_scale) = (DVec3::ZERO, DVec3::ZERO, 0.0, 0.0);
        for a in 0..n {
            let pa = p.mass[a] * p.v[a];
            let la = (p.x[a] - com).cross(pa) + p.inertia(a) * p.w[a];
            mom += pa;
            ang += la;
            mom_scale += pa.length();
            ang_scale += (p.x[a] - com).cross(pa).length() + p.inertia(a) * p.w[a].length();
        }
        (mom, ang, mom_scale, ang_scale, com)
    };
    let (mut worst_p, mut worst_l) = (0.0f64, 0.0f64);
    let mut contacts = 0;
    for _ in 0..2000 {
        sim.step(BondEnergy::Skip);
        let (mom, ang, ps, ls, com) = measure(&sim);
        worst_p = worst_p.max(mom.length() / ps);
        worst_l = worst_l.max(ang.length() / ls);
        contacts = contacts.max(sim.ledger.particle_contacts);
        // The thermo sums agree (its L is about the origin: L_com + X x P).
        let th = sim.thermo();
        assert!((th.momentum - mom).length() < 1e-12 * ps);
        assert!(
            (th.angular_momentum - ang - com.cross(mom)).length()
                < 1e-12 * (ls + com.length() * ps)
        );
    }
    let th = sim.thermo();
    eprintln!(
        "momentum: 2000 steps, max |P| / sum |m v| = {worst_p:.2e}, max |L| / sum |r x m v| + I |w| \
         = {worst_l:.2e}; up to {contacts} particle contacts, damping loss {:.3e} J, {} broken",
        th.ledger.damping_loss, th.broken_bonds
    );
    // Forces act in equal and opposite pairs with balanced moments (bonds: T_i + T_j + d x F_j
    // = 0; contacts: lever arms a_i + a_j = |d|), and the kicks and drifts of velocity Verlet
    // preserve P and L exactly, so only round-off remains: ~1e-16 per operation, a random walk
    // over 4000 kicks of sums over ~10 pair forces per particle: ~1e-14 (3e-14 and 2e-15 are
    // observed). 1e-12 is the brief's bound.
    assert!(contacts > 0, "the test should exercise contacts");
    assert!(th.ledger.damping_loss > 0.0);
    assert!(worst_p < 1e-12, "momentum {worst_p}");
    assert!(worst_l < 1e-12, "angular momentum {worst_l}");
}

#[test]
fn undamped_ball_energy_within_1e4_at_fine_step() {
    // The brief's literal check on H itself: the Verlet fluctuation scales as dt^2 (up to 3e-3
    // at 1e-8 s above, 1.2e-4 measured at 2e-9 s), so at dt = 1.5e-9 s it is ~7e-5, within 1e-4
    // over 1e4 steps.
    let mut params = unbreakable(undamped(Params::default()));
    params.run.time_step_s = 1.5e-9;
    let sample = hcp_ball(2e-3, DVec3::new(0.0, 0.0, FREE_Z));
    let mut sim = Simulation::new(&sample, &params, 3).unwrap();
    random_motion(&mut sim, 0.1, 400.0, 11);
    let e0 = sim.thermo().total;
    let mut worst: f64 = 0.0;
    for k in 0..10_000 {
        sim.step(BondEnergy::Skip);
        if k % 10 == 0 {
            worst = worst.max(((sim.thermo().total - e0) / e0).abs());
        }
    }
    eprintln!("energy at dt = 1.5e-9 s: max |H - H0| / H0 = {worst:.3e} over 1e4 steps");
    assert!(worst < 1e-4, "{worst}");
}

#[test]
fn fragmenting_impact_misses_no_contact() {
    // A 2 mm hcp ball at 200 m/s sheds single elements and small clusters, some of which the
    // Verlet list treats as free (their own clearance instead of the shared skin); halfway, every
    // velocity is reversed. After every step, every touching pair must be in the list or have a
    // bond slot: brute force over all pairs, 6000 steps (60 us).
    let mut impact = ball_impact(200.0, 6e-5, 3);
    let max_time = impact.sim.params.run.max_time_s;
    let (mut most_free, mut touching, mut steps) = (0, 0, 0);
    while impact.sim.time < max_time {
        if steps == 3000 {
            // Send everything back where it came from: the ejecta fly into one another and
            // into the sample, the hard case for the free particles' clearances.
            let p = &mut impact.sim.particles;
            p.v.iter_mut().for_each(|v| *v = -*v);
            p.w.iter_mut().for_each(|w| *w = -*w);
        }
        impact.sim.step(BondEnergy::Skip);
        steps += 1;
        let sim = &impact.sim;
        let mut known = std::collections::HashSet::new();
        known.extend(
            sim.contacts
                .first
                .iter()
                .copied()
                .zip(sim.contacts.second.iter().copied()),
        );
        known.extend(sim.bonds.i.iter().copied().zip(sim.bonds.j.iter().copied()));
        let (x, r) = (&sim.particles.x, &sim.particles.radius);
        for i in 0..x.len() {
            for j in i + 1..x.len() {
                if (x[j] - x[i]).length() < r[i] + r[j] {
                    touching += 1;
                    assert!(
                        known.contains(&(i as u32, j as u32)),
                        "step {steps}: particles {i} and {j} touch, unlisted"
                    );
                }
            }
        }
        most_free = most_free.max(sim.contacts.free_count());
    }
    eprintln!(
        "{steps} steps, {} rebuilds, up to {most_free} free particles, {touching} touching pairs \
         checked, {} bonds broken",
        impact.sim.timers.rebuilds,
        impact.sim.broken_bonds()
    );
    assert!(
        most_free >= 10,
        "the run must exercise free particles: {most_free}"
    );
    assert!(touching > 100_000);
}

/// `s` with its particles renumbered by a fixed shuffle (bonds keep their order, so each keeps
/// its drawn thresholds, and get `i < j` in the new numbers).
fn renumbered(s: &Sample, seed: u64) -> Sample {
    let n = s.len();
    let mut new_of: Vec<u32> = (0..n as u32).collect();
    let mut rng = Rng(seed);
    for k in (1..n).rev() {
        let pick = ((0.5 * (rng.uniform() + 1.0) * (k + 1) as f64) as usize).min(k);
        new_of.swap(k, pick);
    }
    let mut out = Sample {
        position: vec![DVec3::ZERO; n],
        radius: vec![0.0; n],
        phase: s.phase.clone(),
        grain: s.grain.clone(),
        bonds: Vec::new(),
    };
    for (p, &q) in new_of.iter().enumerate() {
        let q = q as usize;
        out.position[q] = s.position[p];
        out.radius[q] = s.radius[p];
        out.phase[q] = s.phase[p];
        out.grain[q] = s.grain[p];
    }
    out.bonds = s
        .bonds
        .iter()
        .map(|b| {
            let (i, j) = (new_of[b.i as usize], new_of[b.j as usize]);
            SampleBond {
                i: i.min(j),
                j: i.max(j),
                ..*b
            }
        })
        .collect();
    out
}

#[test]
fn bond_layouts_and_numbering_change_only_the_rounding() {
    // A 6 mm hcp ball (10,269 elements, 57,792 bonds) at 120 m/s, numbered layer by layer as
    // the generator numbers it, so that the bond stage sums both ends of its slots in rows.
    let mut params = Params::default();
    params.run.max_time_s = 1e-3;
    let layered = hcp_ball(6e-3, DVec3::ZERO);
    let run = |sample: &Sample, buffer: bool, steps: usize| {
        let speed = ImpactSpeed::Velocity(120.0);
        let mut impact = Impact::prepare(sample, &params, speed, DQuat::IDENTITY, 5).unwrap();
        if buffer {
            impact.sim.use_buffer_layout();
        }
        let rows = impact.sim.bond_layout().rows();
        for _ in 0..steps {
            impact.sim.step(BondEnergy::Skip);
        }
        (rows, impact.sim.thermo())
    };
    // Each energy's difference is measured against the total energy (the bond energy is a
    // small part of it, ~1e-3, so its relative difference says little on its own).
    let close = |a: &shatter::dem::Thermo, b: &shatter::dem::Thermo, tol: f64| {
        let d = |x: f64, y: f64| (x - y).abs() / a.total;
        let diffs = [
            d(a.kinetic, b.kinetic),
            d(a.rotational, b.rotational),
            d(a.ledger.bond_energy, b.ledger.bond_energy),
            d(a.total, b.total),
        ];
        eprintln!(
            "kinetic {:.15e} / {:.15e}, bonds {:.15e} / {:.15e}, broken {} / {}; differences \
             / total: kinetic {:.2e}, rotational {:.2e}, bonds {:.2e}, total {:.2e}",
            a.kinetic,
            b.kinetic,
            a.ledger.bond_energy,
            b.ledger.bond_energy,
            a.broken_bonds,
            b.broken_bonds,
            diffs[0],
            diffs[1],
            diffs[2],
            diffs[3]
        );
        assert_eq!(a.broken_bonds, b.broken_bonds);
        assert!(diffs.iter().all(|&x| x < tol), "{diffs:?}");
    };
    // The rows layout against a buffer entry per slot, on the same numbering, 600 steps (6 us:
    // the contact zone crushed, 543 bonds broken): only the order of each particle's bond
    // force sum differs, by rounding (1e-16), which over this run stays at a unit in the last
    // place of the total: 1.2e-16 of it in the kinetic, 1.4e-16 in the bond energy
    // (observed). 1e-12 leaves room for that and catches any share that went astray.
    let (rows, a) = run(&layered, false, 600);
    let (rows_b, b) = run(&layered, true, 600);
    assert!(rows && !rows_b);
    assert!(a.broken_bonds > 100, "the impact must break bonds");
    close(&a, &b, 1e-12);
    // The same ball numbered at random: second ends anywhere, so the planned layout is the
    // buffer. The bonds' frames and every sum then round differently from the start, and the
    // difference grows with the impact's chaos: over the first 300 steps (10 bonds broken) it
    // reaches 2.1e-10 of the total in the kinetic energy, 5e-11 in the rotational, 1.4e-10
    // in the bond energy and 1.7e-12 in the total (observed; it passes 3e-10 in between). How
    // far rounding grows depends on how the law rounds, so 1e-8 leaves a factor ~50 for
    // another arrangement of the same arithmetic. A law that treats the two ends of a pair
    // differently, which the renumbering exchanges, shows above that once its effect does:
    // the wrong sign on one end's friction torque gives 1.3e-7 in the total. (Smaller
    // asymmetries drown in the rounding: one lever arm without its half overlap gives 4e-9;
    // free_ball_conserves_momentum_and_angular_momentum catches that one.)
    let shuffled = renumbered(&layered, 17);
    let (rows, a) = run(&layered, false, 300);
    let (rows_b, b) = run(&shuffled, false, 300);
    assert!(rows && !rows_b);
    close(&a, &b, 1e-8);
}

// ---------------------------------------------------------------------------------------------
// 7. Fragments and the break records
// ---------------------------------------------------------------------------------------------

#[test]
fn fragment_centre_of_mass_and_velocity_weigh_unequal_masses() {
    use shatter::analysis::find_fragments;
    // Fragments {0, 1, 3} (bonds 0-1, 1-3), {2, 4} (bond 2-4) and {5} alone, masses 1, 3, 2,
    // 4, 6, 5 kg. By hand:
    //   {0, 1, 3}: M = 8, sum m x = 1 (0,0,0) + 3 (4,0,0) + 4 (0,2,-2) = (12, 8, -8),
    //              sum m v = 1 (8,0,0) + 3 (0,4,0) + 4 (0,0,2) = (8, 12, 8);
    //   {2, 4}:    M = 8, sum m x = 2 (1,1,1) + 6 (-3,5,1) = (-16, 32, 8),
    //              sum m v = 2 (4,-4,0) + 6 (0,0,-4) = (8, -8, -24);
    //   {5}:       M = 5, x = (7,7,7), v = (1,2,3).
    // Every sum and quotient is exact in binary (dyadic values), so the results are too.
    let mass = [1.0, 3.0, 2.0, 4.0, 6.0, 5.0];
    let v3 = DVec3::new;
    let x = [
        v3(0.0, 0.0, 0.0),
        v3(4.0, 0.0, 0.0),
        v3(1.0, 1.0, 1.0),
        v3(0.0, 2.0, -2.0),
        v3(-3.0, 5.0, 1.0),
        v3(7.0, 7.0, 7.0),
    ];
    let v = [
        v3(8.0, 0.0, 0.0),
        v3(0.0, 4.0, 0.0),
        v3(4.0, -4.0, 0.0),
        v3(0.0, 0.0, 2.0),
        v3(0.0, 0.0, -4.0),
        v3(1.0, 2.0, 3.0),
    ];
    let f = find_fragments(&mass, &x, &v, [(0, 1), (2, 4), (1, 3)]);
    assert_eq!(f.len(), 3);
    // Largest first; the two of 8 kg in the order of their lowest particle.
    assert_eq!(f[0].particles, [0, 1, 3]);
    assert_eq!(f[1].particles, [2, 4]);
    assert_eq!(f[2].particles, [5]);
    assert_eq!([f[0].mass, f[1].mass, f[2].mass], [8.0, 8.0, 5.0]);
    assert_eq!(
        [f[0].mass_fraction, f[1].mass_fraction, f[2].mass_fraction],
        [8.0 / 21.0, 8.0 / 21.0, 5.0 / 21.0]
    );
    assert_eq!(f[0].com, v3(1.5, 1.0, -1.0));
    assert_eq!(f[0].velocity, v3(1.0, 1.5, 1.0));
    assert_eq!(f[1].com, v3(-2.0, 4.0, 1.0));
    assert_eq!(f[1].velocity, v3(1.0, -1.0, -3.0));
    assert_eq!(f[2].com, x[5]);
    assert_eq!(f[2].velocity, v[5]);
}

/// One row of `broken_bonds.csv`: time, midpoint, direction, label, mode, bond, initial
/// midpoint.
type BreakRow = (f64, DVec3, DVec3, String, String, u32, DVec3);

/// Reads `broken_bonds.csv` in `dir`.
fn read_break_rows(dir: &std::path::Path) -> Vec<BreakRow> {
    let path = dir.join("broken_bonds.csv");
    let mut r = csv::Reader::from_path(&path).unwrap();
    assert_eq!(
        r.headers().unwrap().iter().collect::<Vec<_>>(),
        [
            "time_s", "x", "y", "z", "nx", "ny", "nz", "label", "mode", "bond", "x0", "y0", "z0"
        ]
    );
    r.records()
        .map(|rec| {
            let rec = rec.unwrap();
            let f = |k: usize| rec[k].parse::<f64>().unwrap();
            (
                f(0),
                DVec3::new(f(1), f(2), f(3)),
                DVec3::new(f(4), f(5), f(6)),
                rec[7].to_string(),
                rec[8].to_string(),
                rec[9].parse().unwrap(),
                DVec3::new(f(10), f(11), f(12)),
            )
        })
        .collect()
}

#[test]
fn pulled_pairs_break_where_and_when_the_axial_law_says() {
    // Two bonded pairs far apart, each pulled along its own axis n (no component equal to
    // another) with end velocities -+u n: the bond stretches harmonically,
    // L - L0 = (2 u / omega) sin(omega t) with omega^2 = 2 E A / (m L0), and breaks by strain
    // (no bending: nothing turns) at the first step where eps = (L - L0) / L0 reaches its drawn
    // threshold eps_th. With 2 u / (omega L0) = a eps_th that is at t_b = asin(1 / a) / omega. The
    // pairs keep zero momentum, so the midpoint stays where it started and the chord along n.
    // The sample lists the pairs' bonds in the opposite order to their (i, j) slots, so the
    // `bond` column must be the sample's row, not the engine's slot.
    let mut params = undamped(Params::default());
    params.interaction.bonded_contacts = false;
    let l0 = D;
    let area = PI * params.beams.diameter_m.powi(2) / 4.0;
    let omega = (2.0 * params.beams.youngs_modulus_pa * area / (l0 * sphere_mass(R, RHO))).sqrt();
    params.run.time_step_s = 2.0 * PI / omega / 2000.0;
    let dt = params.run.time_step_s;
    let v3 = DVec3::new;
    // (midpoint, axis, a): pair 0 (particles 0, 1, sample bond 1) and pair 1 (2, 3, bond 0).
    let pairs = [
        (
            v3(0.3e-3, -0.7e-3, FREE_Z + 0.2e-3),
            v3(2.0, 3.0, 6.0) / 7.0,
            2.0,
        ),
        (
            v3(3.1e-3, 2.3e-3, FREE_Z - 1.3e-3),
            v3(-6.0, 2.0, 3.0) / 7.0,
            4.0,
        ),
    ];
    let mut positions = Vec::new();
    for (c, n, _) in pairs {
        positions.extend([c - 0.5 * l0 * n, c + 0.5 * l0 * n]);
    }
    let mut sample = particles(&positions);
    for (i, j) in [(2, 3), (0, 1)] {
        sample.bonds.push(SampleBond {
            i,
            j,
            label: BondLabel::Crystalline,
            rest_length: None,
        });
    }
    let mut sim = Simulation::new(&sample, &params, 9).unwrap();
    let mut expected = Vec::new();
    for (k, (c, n, a)) in pairs.into_iter().enumerate() {
        let bond = 1 - k as u32;
        let slot = sim.bonds.id.iter().position(|&id| id == bond).unwrap();
        let eps_th = sim.bonds.strain_threshold[slot];
        let u = 0.5 * a * eps_th * omega * l0;
        sim.particles.v[2 * k] = -u * n;
        sim.particles.v[2 * k + 1] = u * n;
        expected.push(((1.0 / a).asin() / omega, c, n, bond));
    }
    // Pair 1 (a = 4) breaks first, at omega t = asin(1 / 4); pair 0 at pi / 6.
    expected.reverse();
    while sim.broken_bonds() < 2 {
        sim.step(BondEnergy::Skip);
        assert!(sim.time < 1.0 / omega, "the pairs did not break");
    }
    let tmp = tempfile::tempdir().unwrap();
    shatter::output::run_files::write_breaks(tmp.path(), &sim.breaks).unwrap();
    let rows = read_break_rows(tmp.path());
    assert_eq!(rows.len(), 2);
    for (row, (t_b, c, n, bond)) in rows.iter().zip(expected) {
        let (time, mid, dir, label, mode, id, _) = row;
        eprintln!(
            "break of bond {id}: t {time:.9e} s (closed form {t_b:.9e} s, dt {dt:.3e} s); \
             midpoint off by {:.2e} m, direction by {:.2e}",
            (*mid - c).length(),
            (*dir - n).length()
        );
        assert_eq!(*id, bond);
        assert_eq!((label.as_str(), mode.as_str()), ("crystalline", "axial"));
        // The first step at or after t_b. Verlet's trajectory from x = 0 has the amplitude
        // (1 + (omega dt)^2 / 8) and the frequency (1 + (omega dt)^2 / 24) times the exact
        // one's ((omega dt)^2 = 1e-5): it reaches the threshold up to 1e-6 rad, 3e-4 dt,
        // early; 1e-3 dt allows that.
        assert!(
            *time >= t_b - 1e-3 * dt && *time < t_b + dt * (1.0 + 1e-3),
            "break at {time:e} s, expected within a step after {t_b:e} s"
        );
        // Round-off: positions of 2e-2 m carry 3.5e-18 m per operation, a random walk over the
        // ~200 steps: ~5e-17 m for the midpoint, and 1e-16 m on the 5e-4 m chord, 2e-13 of its
        // direction (observed: 1e-19 m, the ends move symmetrically, and 1.7e-14). 1e-16 m and
        // 1e-12 bound them.
        assert!((*mid - c).length() < 1e-16, "midpoint {mid} vs {c}");
        assert!((*dir - n).length() < 1e-12, "direction {dir} vs {n}");
    }
}

#[test]
fn impact_break_records_hold_the_bond_midpoint_and_chord_at_the_break() {
    // A 2 mm ball at 120 m/s, 2000 steps: every break event against the positions of the bond's
    // two particles (from the sample's bond list) in the state after the step that broke it,
    // and broken_bonds.csv against the events, bit for bit (reals written in shortest
    // round-trip form).
    let sample = hcp_ball(2e-3, DVec3::ZERO);
    let mut impact = ball_impact(120.0, 1e-4, 5);
    let sim = &mut impact.sim;
    let mut checked = 0;
    for _ in 0..2000 {
        sim.step(BondEnergy::Skip);
        let x = &sim.particles.x;
        for e in &sim.breaks[checked..] {
            let b = &sample.bonds[e.bond as usize];
            let (xi, xj) = (x[b.i as usize], x[b.j as usize]);
            assert_eq!(e.time, sim.time);
            assert_eq!(e.label, b.label);
            // The same arithmetic: equal to the last bit, up to a rounding of 1e-16 relative.
            let mid = 0.5 * (xi + xj);
            assert!((e.midpoint - mid).length() <= 1e-15 * mid.length(), "{e:?}");
            assert!(
                (e.direction - (xj - xi).normalize()).length() < 1e-15,
                "{e:?}"
            );
            assert!((e.direction.length() - 1.0).abs() < 1e-15);
            // The two are the bond's neighbors: thresholds of 0.02 (Weibull, shape 10: the
            // largest of ~2000 draws is ~0.026) bound the strain at the break.
            let strain = (xj - xi).length() / sample.rest_length(b) - 1.0;
            assert!(strain.abs() < 0.04, "strain {strain} at the break: {e:?}");
        }
        checked = sim.breaks.len();
    }
    assert!(checked > 50, "only {checked} breaks");
    let tmp = tempfile::tempdir().unwrap();
    shatter::output::run_files::write_breaks(tmp.path(), &sim.breaks).unwrap();
    let rows = read_break_rows(tmp.path());
    assert_eq!(rows.len(), sim.breaks.len());
    for (row, e) in rows.iter().zip(&sim.breaks) {
        assert_eq!(
            *row,
            (
                e.time,
                e.midpoint,
                e.direction,
                e.label.as_str().to_string(),
                e.mode.as_str().to_string(),
                e.bond,
                e.initial_midpoint
            )
        );
    }
}

#[test]
fn impact_break_records_hold_the_bond_midpoint_in_the_launched_sample() {
    // A 2 mm ball turned by 30, 20 and 10 degrees about x, y and z, at 120 m/s: each break's
    // initial midpoint is its bond's midpoint in the sample as launched, in the sample's own
    // frame: the given sample's midpoint turned about its centroid, with the centroid on the
    // impact axis (x = y = 0). Computed here from the sample given, not from the engine's state.
    let sample = hcp_ball(2e-3, DVec3::new(1e-3, -2e-3, 5e-3));
    let (ax, ay, az) = (30f64.to_radians(), 20f64.to_radians(), 10f64.to_radians());
    let q = DQuat::from_rotation_z(az) * DQuat::from_rotation_y(ay) * DQuat::from_rotation_x(ax);
    let mut params = Params::default();
    params.run.max_time_s = 1e-4;
    let mut impact = Impact::prepare(&sample, &params, ImpactSpeed::Velocity(120.0), q, 5).unwrap();
    let sim = &mut impact.sim;
    let launched = sim.initial_positions().to_vec();
    assert_eq!(launched, sim.particles.x);
    let c0 = sample.centroid();
    let c = launched.iter().copied().sum::<DVec3>() / launched.len() as f64;
    // Coordinates of a few mm carry ~4e-19 m per rounding, and a centroid sums ~1,200 of them
    // (a sum of ~6 m): its rounding is ~1e-17 m, which 1e-16 m bounds.
    assert!(c.x.abs() < 1e-16 && c.y.abs() < 1e-16, "centroid {c}");
    for _ in 0..2000 {
        sim.step(BondEnergy::Skip);
    }
    assert!(sim.breaks.len() > 50, "only {} breaks", sim.breaks.len());
    let mut moved = 0.0f64;
    for e in &sim.breaks {
        let b = &sample.bonds[e.bond as usize];
        let (i, j) = (b.i as usize, b.j as usize);
        assert_eq!(
            e.initial_midpoint,
            0.5 * (launched[i] + launched[j]),
            "{e:?}"
        );
        let expected = c + q * (0.5 * (sample.position[i] + sample.position[j]) - c0);
        // Two routes to one point that differ by the two centroids' rounding (above): 1e-16 m,
        // where a wrong frame (unturned, or off the axis) would be off by 1e-4 m or more.
        assert!(
            (e.initial_midpoint - expected).length() < 1e-16,
            "{e:?} vs {expected}"
        );
        moved = moved.max((e.midpoint - e.initial_midpoint).length());
    }
    // The records are not the positions at the break: by then the ball has moved.
    assert!(moved > 1e-5, "largest move {moved:e} m");
}

#[test]
fn oblique_bounce_slides_by_the_coulomb_law() {
    oblique_bounce(false);
}

#[test]
fn oblique_bounce_slides_by_the_coulomb_law_with_static_friction() {
    // The spring's force starts at the cap (mu F_n vanishes at first touch) and the contact
    // point slides throughout, so static friction gives the same Coulomb impulse.
    oblique_bounce(true);
}

fn oblique_bounce(static_friction: bool) {
    // One element hits the plate at 60 degrees from its normal, 1 m/s, with mu = 0.1 and
    // gamma_t = 0.05 kg/s. The viscous branch gamma_t |v_t| (at least 0.038 N) exceeds the
    // Coulomb cap mu F_n (at most 6.3e-3 N at this speed) all through the contact, so the
    // friction is mu F_n throughout, and the contact point slides the whole time
    // ((2/7) v_t = 0.25 m/s > mu (1 + e) v_n = 0.1 m/s). The tangential impulse is then mu
    // times the normal one: dv_x = -mu (1 + e) v_n, with e this bounce's normal restitution,
    // and the spin w_y = mu (1 + e) v_n m a / I, with the lever arm a = r - xi between
    // r (1 - xi_max / r) and r: below 5 mu (1 + e) v_n / (2 r) by at most xi_max / r.
    let mut p = Params::default();
    p.interaction.friction = 0.1;
    p.interaction.gamma_t = 0.05;
    p.plate.static_friction = static_friction;
    let (v, angle) = (1.0f64, 60f64.to_radians());
    let (v_t, v_n) = (v * angle.sin(), v * angle.cos());
    let dt = p.run.time_step_s;
    let z0 = R + 10.0 * v_n * dt;
    let mut sim = Simulation::new(&particles(&[DVec3::new(0.0, 0.0, z0)]), &p, 1).unwrap();
    sim.particles.v[0] = DVec3::new(v_t, 0.0, -v_n);
    let e0 = sim.thermo().total;
    let mut touched = false;
    while !(touched && sim.ledger.plate_contacts == 0) {
        sim.step(BondEnergy::Skip);
        touched |= sim.ledger.plate_contacts > 0;
        assert!(sim.steps < 100_000, "the element never left the plate");
    }
    let (out, spin) = (sim.particles.v[0], sim.particles.w[0]);
    let e = out.z / v_n;
    let impulse = p.interaction.friction * (1.0 + e) * v_n;
    eprintln!(
        "oblique: e = {e:.6}, dv_x = {:.9} (Coulomb {impulse:.9}), w_y = {:.6} rad/s \
         (Coulomb {:.6})",
        v_t - out.x,
        spin.y,
        2.5 * impulse / R
    );
    assert!(e > 0.5 && e < 1.0, "normal restitution {e}");
    assert!(relative(v_t - out.x, impulse) < 1e-4, "tangential impulse");
    let (m, k) = hertz_plate(&p);
    let xi_max = (5.0 * m * v_n * v_n / (4.0 * k)).powf(0.4);
    let rigid = 2.5 * impulse / R;
    assert!(
        spin.y <= rigid && spin.y >= rigid * (1.0 - xi_max / R),
        "spin {} outside [{}, {rigid}]",
        spin.y,
        rigid * (1.0 - xi_max / R)
    );
    assert!(out.y.abs() < 1e-15 && spin.x.abs() < 1e-9 && spin.z.abs() < 1e-9);
    // The loss to friction, about 0.17 of the energy, is booked at the full-step velocities,
    // the work the force does on the element over the half-steps either side: the balance
    // closes to 2e-8 (second order in dt / t_c = 2e-3). Booked at the half-step velocities it
    // would be off to first order, 0.17 x 2e-3; left out of the ledger, by 0.17.
    let th = sim.thermo();
    let error = relative(th.total, e0);
    assert!(error < 1e-6, "energy {e0} -> {} ({error:e})", th.total);
}

// ---------------------------------------------------------------------------------------------
// Crushing between two platens.

/// Presses `sample`, resting on the plate, with the upper platen closing at `speed` from its
/// highest surface, for `travel` m; `(travel, upper force, lower force, P_z)` every `every`
/// steps, and at the end the trapezoid sum of (lower - upper force) dt, the impulse the
/// platens gave, with P_z.
fn press(
    sample: &Sample,
    params: &Params,
    speed: f64,
    travel: f64,
    every: u64,
) -> (Vec<[f64; 4]>, f64, f64) {
    let top = sample.surface_z_range().1;
    let mut sim = Simulation::new(sample, params, 1).unwrap();
    sim.press(top, -speed).unwrap();
    let dt = params.run.time_step_s;
    let (mut rows, mut impulse, mut net) = (Vec::new(), 0.0, 0.0);
    while top - sim.platen_height().unwrap() < travel {
        sim.step(BondEnergy::Skip);
        let l = &sim.ledger;
        let now = l.plate_force - l.platen_force;
        impulse += 0.5 * (net + now) * dt;
        net = now;
        if sim.steps.is_multiple_of(every) {
            let d = top - sim.platen_height().unwrap();
            let p_z = sim.thermo_after_step().momentum.z;
            rows.push([d, l.platen_force, l.plate_force, p_z]);
        }
    }
    (rows, impulse, sim.thermo_after_step().momentum.z)
}

#[test]
fn element_between_platens_follows_hertz() {
    // One element on the plate, the upper platen closing at V from its top. Each contact
    // carries F = k xi^(3/2), k = (4/3) E* sqrt(R), and the two overlaps share the travel d.
    // Quasi-statically they are equal, F = k (d/2)^(3/2). The platen excites the element's
    // oscillation between the two contacts, of amplitude about V / omega with
    // omega = sqrt(2 k' / m), k' = (3/2) k sqrt(d/2): 1.4e-9 m against d/2 >= 0.5 um at
    // 1e-3 m/s, so the overlaps and the forces are within 0.3% and 0.45% of the static ones,
    // inside the 1% asked.
    let p = Params::default();
    let sample = particles(&[DVec3::new(0.0, 0.0, R)]);
    let (rows, _, _) = press(&sample, &p, 1e-3, 2e-6, 1000);
    let (_, k) = hertz_plate(&p);
    let mut checked = 0;
    for &[d, top, bottom, _] in rows.iter().filter(|r| r[0] >= 1e-6) {
        let hertz = k * (0.5 * d).powf(1.5);
        assert!(
            relative(top, hertz) < 0.01 && relative(bottom, hertz) < 0.01,
            "d = {d:e} m: forces {top:e} (upper) and {bottom:e} N (lower), Hertz {hertz:e} N"
        );
        checked += 1;
    }
    let &[d, top, bottom, _] = rows.last().unwrap();
    eprintln!(
        "element between platens: d = {d:e} m, upper {top:e} N, lower {bottom:e} N, Hertz {:e} N",
        k * (0.5 * d).powf(1.5)
    );
    assert!(checked >= 90, "{checked} rows checked");
}

#[test]
fn friction_that_stops_a_squeezed_element_is_booked_as_the_energy_it_takes() {
    // One element pressed between the platens to some 10 N, then thrown sideways at 150 m/s,
    // as a tip element that comes loose is: static friction mu F_n at both contacts (their
    // torques cancel) slows it by about 1 m/s a step until it sticks, after some 150 steps,
    // and it then rings on the two springs. The ledger must book the kinetic energy the slip
    // takes: booked at the half-step velocities alone, the loss would count
    // (2 mu F_n)^2 dt^2 / (2 m) too much a step, and the balance is off by 4.1e-2 of the
    // energy. Booked at the full-step velocities it is off by 1.2e-3, first order in dt as the
    // spring's work is (static_friction's module doc): 6.1e-4 and 3.0e-4 with this test run
    // at dt / 2 and dt / 4 (twice and four times the steps).
    let mut p = Params::default();
    p.plate.static_friction = true;
    let sample = particles(&[DVec3::new(0.0, 0.0, R)]);
    let mut sim = Simulation::new(&sample, &p, 1).unwrap();
    sim.press(2.0 * R, -0.05).unwrap();
    while 2.0 * R - sim.platen_height().unwrap() < 9e-5 {
        sim.step(BondEnergy::Skip);
    }
    sim.press(sim.platen_height().unwrap(), 0.0).unwrap();
    for _ in 0..2000 {
        sim.step(BondEnergy::Skip);
    }
    let squeeze = sim.ledger.platen_force;
    assert!(squeeze > 5.0, "{squeeze} N");
    sim.particles.v[0].x = 150.0;
    let start = sim.thermo();
    let kinetic = start.kinetic;
    for _ in 0..400 {
        sim.step(BondEnergy::Skip);
    }
    let end = sim.thermo();
    let lost = end.ledger.damping_loss - start.ledger.damping_loss;
    assert!(
        lost > 0.5 * kinetic,
        "{lost:e} J of {kinetic:e} J lost: it did not slip"
    );
    let error = (end.total - start.total).abs() / kinetic;
    eprintln!(
        "squeezed element: {squeeze:.3} N, {kinetic:e} J, {lost:e} J lost, the balance off by \
         {error:e} of it"
    );
    assert!(
        error < 2e-3,
        "the balance is off by {error:e} of the kinetic energy"
    );
}

/// An hcp ball of `radius` resting on the plate: its lowest surface at z = 0.
fn ball_on_plate(radius: f64) -> Sample {
    let mut s = hcp_ball(radius, DVec3::ZERO);
    let lowest = s.surface_z_range().0;
    for p in &mut s.position {
        p.z -= lowest;
    }
    s
}

#[test]
fn bonded_ball_between_platens_is_as_stiff_as_its_tip_contacts() {
    // An unbreakable hcp ball of radius 2 mm (389 elements) stands on one element at its
    // bottom and touches the upper platen with one at its top. Its compliance is that of those
    // two element-platen Hertz contacts, F = k xi^(3/2) each, in series with the ball's own
    // deformation. The ball's body can only add compliance, so F(d) <= k (d/2)^(3/2), the rigid
    // ball. If the body flattened like an elastic sphere of the lattice's moduli (MODEL.md's
    // beam: E = 12.0 GPa, nu = 0.05, `shatter lattice --params campaigns/euler-bernoulli.toml`:
    // F = (4/3) E* sqrt(R_b) xi_b^(3/2)), the ball would be
    // softer than the series of the two, d/2 = (F / k)^(2/3) + (F / k_b)^(2/3). The body's
    // share of d is measured between these: the ball is as stiff as its tip contacts, within
    // the continuum's compliance, and continuum Hertz alone (the ball as an elastic sphere
    // touching the platens over many elements) is over ten times too stiff at this
    // resolution. The mean of the two platen forces cancels the ball's rigid oscillation
    // between the contacts to first order.
    let p = unbreakable(euler_bernoulli(Params::default()));
    let ball = ball_on_plate(2e-3);
    assert_eq!(ball.len(), 389);
    let (rows, _, _) = press(&ball, &p, 0.1, 0.1e-3, 1000);
    let (_, k) = hertz_plate(&p);
    let e_star = 12.0e9 / (1.0 - 0.05f64.powi(2));
    let k_ball = 4.0 / 3.0 * e_star * (2e-3 + R).sqrt();
    let mut checked = 0;
    for &[d, top, bottom, _] in rows.iter().filter(|r| r[0] >= 0.03e-3) {
        let f = 0.5 * (top + bottom);
        let rigid = k * (0.5 * d).powf(1.5);
        let series_d = 2.0 * ((f / k).powf(2.0 / 3.0) + (f / k_ball).powf(2.0 / 3.0));
        let continuum = k_ball * (0.5 * d).powf(1.5);
        assert!(
            f <= rigid && d <= series_d && f < 0.1 * continuum,
            "d = {d:e} m: F = {f:e} N; rigid ball {rigid:e} N, series travel {series_d:e} m, \
             continuum {continuum:e} N"
        );
        checked += 1;
    }
    let &[d, top, bottom, _] = rows.last().unwrap();
    let f = 0.5 * (top + bottom);
    eprintln!(
        "ball between platens: d = {d:e} m, F = {f:e} N; rigid ball {:e} N, continuum Hertz \
         {:e} N",
        k * (0.5 * d).powf(1.5),
        k_ball * (0.5 * d).powf(1.5)
    );
    assert!(checked >= 50, "{checked} rows checked");
}

#[test]
fn platen_forces_balance_the_ball_momentum_and_agree_when_slow() {
    // Newton: the lower platen's force less the upper one's is the rate of change of the
    // ball's momentum, and velocity Verlet keeps P_z equal to the trapezoid sum of the
    // reported forces to rounding. Loading slowly, the two forces differ only by the ball's
    // rigid oscillation between the contacts, which the platen's arrival excites in
    // proportion to its speed: halving the speed about halves their difference.
    let p = unbreakable(Params::default());
    let ball = ball_on_plate(2e-3);
    let spread = |speed: f64| {
        let (rows, impulse, p_z) = press(&ball, &p, speed, 0.06e-3, 100);
        let scale = rows.iter().map(|r| r[1]).fold(0.0, f64::max) * 0.06e-3 / speed;
        assert!(
            (p_z - impulse).abs() < 1e-9 * scale,
            "P_z {p_z:e} against the impulse {impulse:e} N s (scale {scale:e})"
        );
        // The rms difference over the last two thirds, where the forces are well above zero,
        // over the mean force there.
        let late: Vec<_> = rows.iter().filter(|r| r[0] >= 0.02e-3).collect();
        let rms =
            (late.iter().map(|r| (r[1] - r[2]).powi(2)).sum::<f64>() / late.len() as f64).sqrt();
        let mean = late.iter().map(|r| 0.5 * (r[1] + r[2])).sum::<f64>() / late.len() as f64;
        rms / mean
    };
    let (fast, slow) = (spread(0.2), spread(0.1));
    eprintln!("platen forces: rms difference / mean force {fast:.4} at 0.2 m/s, {slow:.4} at 0.1");
    assert!(slow < 0.65 * fast && slow < 0.1, "{fast} -> {slow}");
}
