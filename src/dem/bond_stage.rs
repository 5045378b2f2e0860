//! Stage 3 kernel: every bond slot, four at a time in SIMD lanes.
//!
//! A slot holds an intact bond or a bond broken since the last neighbour rebuild. For an intact
//! bond the kernel evaluates the beam law ([`super::beam`]) with its breaking rule and, when the
//! two particles overlap, their Hertz contact ([`super::hertz`]); pairs that share an intact bond
//! are left out of the Verlet list, so their contact is computed here, from the chord the beam
//! needs anyway. A broken slot exerts only the contact until the next rebuild compacts it out and
//! its pair, if still close, joins the Verlet list. The laws are the generic ones of their own
//! modules evaluated on [`F4`] lanes; each lane is bit-identical to the scalar evaluation.

use glam::{DMat3, DVec3};

use super::beam::{BeamFrames, BeamResponse, BeamTerms, BreakMode, beam_law, breaking_rule};
use super::hertz::{ContactCoefficients, contact_law};
use super::incidence::PairForce;
use super::lanes::{F4, Real, V3};
use super::state::Bonds;

/// What the kernel reads.
pub struct BondStage<'a> {
    /// Particle centres.
    pub x: &'a [DVec3],
    /// Half-step velocities.
    pub v: &'a [DVec3],
    /// Half-step angular velocities.
    pub w: &'a [DVec3],
    /// Rotation matrices (body to world).
    pub rot: &'a [DMat3],
    /// Radii.
    pub radius: &'a [f64],
    /// Bond slots.
    pub bonds: &'a Bonds,
    /// Particle-particle contact coefficients.
    pub contact: &'a ContactCoefficients,
    /// Whether intact bonded pairs also interact by contact.
    pub bonded_contacts: bool,
    /// Breaking rule counts only tension.
    pub tension_only: bool,
    /// Time step (0 when priming the forces): weights the half-step release of broken bonds.
    pub dt: f64,
}

/// Sums and events of one chunk of slots.
#[derive(Debug, Default)]
pub struct ChunkResult {
    /// Energy released by bonds broken in this step, J.
    pub released: f64,
    /// Hertz energy of the slots' contacts, J.
    pub contact_energy: f64,
    /// Power dissipated by the slots' contacts, W.
    pub dissipation: f64,
    /// Slots whose particles are in contact.
    pub contacts: usize,
    /// Slots broken in this step, with the dominant term.
    pub broke: Vec<(u32, BreakMode)>,
}

impl BondStage<'_> {
    /// Evaluates slots `first..first + out.len()` into `out`.
    pub fn run_chunk(&self, first: usize, out: &mut [PairForce]) -> ChunkResult {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU supports AVX2, checked just above.
                return unsafe { self.run_chunk_avx2(first, out) };
            }
        }
        self.run_chunk_portable(first, out)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn run_chunk_avx2(&self, first: usize, out: &mut [PairForce]) -> ChunkResult {
        self.chunk(first, out)
    }

    fn run_chunk_portable(&self, first: usize, out: &mut [PairForce]) -> ChunkResult {
        self.chunk(first, out)
    }

    #[inline(always)]
    fn chunk(&self, first: usize, out: &mut [PairForce]) -> ChunkResult {
        let mut res = ChunkResult::default();
        let n = out.len();
        let mut k = 0;
        while k < n {
            let valid = (n - k).min(4);
            let slots: [usize; 4] = std::array::from_fn(|l| first + k + l.min(valid - 1));
            let group = self.group(slots, &mut res);
            for (l, g) in group.iter().enumerate().take(valid) {
                out[k + l] = *g;
            }
            k += 4;
        }
        res
    }

    /// Four slots (lanes may repeat the last slot of a chunk; only `res` of distinct slots is
    /// accumulated, see `chunk`).
    #[inline(always)]
    fn group(&self, s: [usize; 4], res: &mut ChunkResult) -> [PairForce; 4] {
        let b = self.bonds;
        let ii = s.map(|k| b.i[k] as usize);
        let jj = s.map(|k| b.j[k] as usize);
        let col = |p: [usize; 4], c: usize| V3::pack(p.map(|q| self.rot[q].col(c)));
        let rotate = |p: [usize; 4], v: V3<F4>| {
            let (c0, c1, c2) = (col(p, 0), col(p, 1), col(p, 2));
            c0.scale(v.x) + c1.scale(v.y) + c2.scale(v.z)
        };
        let axis = V3::pack(s.map(|k| b.axis[k]));
        let normal = V3::pack(s.map(|k| b.normal[k]));
        let xi_ = V3::pack(ii.map(|p| self.x[p]));
        let xj_ = V3::pack(jj.map(|p| self.x[p]));
        let frames = BeamFrames {
            chord: xj_ - xi_,
            e_i: rotate(ii, axis),
            y_i: rotate(ii, normal),
            e_j: rotate(jj, axis),
            y_j: rotate(jj, normal),
        };
        let l0 = f4(|l| b.rest_length[s[l]]);
        let beam = beam_law(
            &frames,
            l0,
            f4(|l| b.stiffness[s[l]].axial),
            f4(|l| b.stiffness[s[l]].bending),
            f4(|l| b.stiffness[s[l]].torsion),
        );

        // Breaking: a cheap bound first, the exact rule only for candidate lanes.
        let was_broken: [bool; 4] = s.map(|k| b.broken[k]);
        let mut beam_on = [false; 4];
        for l in 0..4 {
            if was_broken[l] || (l > 0 && s[l] == s[l - 1]) {
                continue;
            }
            let r = lane(&beam, l);
            let (eps_th, theta_th) = (b.strain_threshold[s[l]], b.bending_threshold[s[l]]);
            match breaking_rule(&r, eps_th, theta_th, self.tension_only) {
                None => beam_on[l] = true,
                Some(mode) => {
                    let (i, j) = (ii[l], jj[l]);
                    let power = r.force_j.dot(self.v[j] - self.v[i])
                        + r.torque_i.dot(self.w[i])
                        + r.torque_j.dot(self.w[j]);
                    res.released += r.energy + 0.5 * self.dt * power;
                    res.broke.push((s[l] as u32, mode));
                }
            }
        }

        // Contact of the slot's pair.
        let zero = F4::splat(0.0);
        let ri = f4(|l| self.radius[ii[l]]);
        let rj = f4(|l| self.radius[jj[l]]);
        let len = frames.chord.length();
        let overlap = ri + rj - len;
        let allowed = F4(std::array::from_fn(|l| {
            if self.bonded_contacts || was_broken[l] { 1.0 } else { 0.0 }
        }));
        // Active lanes: overlapping and allowed; others evaluate at zero overlap and are masked.
        let active = overlap.select_gt(zero, allowed, zero);
        let xi = overlap.max(zero);
        let n = frames.chord.scale(F4::splat(1.0) / len);
        let half = F4::splat(0.5);
        let arm_i = ri - half * xi;
        let arm_j = rj - half * xi;
        let vi = V3::pack(ii.map(|p| self.v[p]));
        let vj = V3::pack(jj.map(|p| self.v[p]));
        let wi = V3::pack(ii.map(|p| self.w[p]));
        let wj = V3::pack(jj.map(|p| self.w[p]));
        let v_rel = (vj + wj.cross(n.scale(-arm_j))) - (vi + wi.cross(n.scale(arm_i)));
        let c = contact_law(n, xi, ri * rj / (ri + rj), v_rel, arm_i, arm_j, self.contact);

        std::array::from_fn(|l| {
            let mut pf = PairForce::default();
            if beam_on[l] {
                pf.force_j = beam.force_j.lane(l);
                pf.torque[0] = beam.torque_i.lane(l);
                pf.torque[1] = beam.torque_j.lane(l);
            }
            let distinct = l == 0 || s[l] != s[l - 1];
            if active.0[l] > 0.5 {
                pf.force_j += c.force_j.lane(l);
                pf.torque[0] += c.torque_i.lane(l);
                pf.torque[1] += c.torque_j.lane(l);
                if distinct {
                    res.contact_energy += c.energy.0[l];
                    res.dissipation += c.dissipation.0[l];
                    res.contacts += 1;
                }
            }
            pf
        })
    }
}

/// Four lanes from a function of the lane index.
#[inline(always)]
fn f4(f: impl Fn(usize) -> f64) -> F4 {
    F4([f(0), f(1), f(2), f(3)])
}

/// Lane `l` of a four-bond evaluation as a scalar response.
#[inline(always)]
fn lane(t: &BeamTerms<F4>, l: usize) -> BeamResponse {
    BeamResponse {
        force_j: t.force_j.lane(l),
        torque_i: t.torque_i.lane(l),
        torque_j: t.torque_j.lane(l),
        energy: t.energy.0[l],
        strain: t.strain.0[l],
        bend_sin: [t.bend_sin[0].0[l], t.bend_sin[1].0[l]],
        bend_cos: [t.bend_cos[0].0[l], t.bend_cos[1].0[l]],
    }
}
