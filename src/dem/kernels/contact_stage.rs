//! Stage 4 kernel: the Hertz contact of every Verlet candidate pair, four or eight pairs at a
//! time in SIMD lanes.
//!
//! A group gathers both ends' centres and radii and tests the overlap xi = r_i + r_j - |d| > 0
//! (as |d|^2 < (r_i + r_j)^2). A group without an overlapping pair writes zero slots; any
//! other gathers the velocities and spins and evaluates [`crate::dem::laws::hertz::contact_law`], the
//! law of the scalar [`crate::dem::laws::hertz::hertz_contact`], in lanes. Pairs that do not overlap get
//! exactly zero (selected, not multiplied, so that nothing of their lanes leaks in). The lane
//! paths (AVX-512, AVX2 with FMA, portable) give the same bits; they agree with the scalar
//! law to rounding, since only the packs fuse multiply-adds ([`crate::dem::kernels::lanes`]).
//!
//! Each chunk's energy and power are summed as the bond stage sums its own
//! ([`crate::dem::kernels::bond_stage`]'s per-lane partial sums, pair k to entry k % 8), so they too are
//! the same bits on every path and for any thread count.

use glam::DVec3;

use crate::dem::kernels::bond_stage::{LaneSums, end_offsets};
use crate::dem::kernels::incidence::PairForce;
use crate::dem::kernels::lanes::{F4, Lanes, V3, flat3, vec3};
use crate::dem::laws::hertz::{ContactCoefficients, ContactTerms, contact_law};
use crate::isa::Isa;
#[cfg(target_arch = "x86_64")]
use crate::isa::Level;

/// What the contact kernel reads.
pub struct ContactStage<'a> {
    /// Particle centres.
    pub x: &'a [DVec3],
    /// Half-step velocities.
    pub v: &'a [DVec3],
    /// Half-step angular velocities.
    pub w: &'a [DVec3],
    /// Radii.
    pub radius: &'a [f64],
    /// First particle of each pair.
    pub first: &'a [u32],
    /// Second particle of each pair.
    pub second: &'a [u32],
    /// Particle-particle contact coefficients.
    pub contact: &'a ContactCoefficients,
    /// The lane path.
    pub isa: Isa,
}

/// Sums of one chunk of pairs.
#[derive(Debug, Default, Clone, Copy, PartialEq)]
pub struct ContactSums {
    /// Hertz energy of the chunk's contacts, J.
    pub energy: f64,
    /// Power dissipated by them, W.
    pub dissipation: f64,
    /// Pairs in contact.
    pub contacts: usize,
}

impl ContactStage<'_> {
    /// Evaluates pairs `first..first + out.len()` into `out`, on the lane path `isa`.
    pub fn run_chunk(&self, first: usize, out: &mut [PairForce]) -> ContactSums {
        match self.isa.level() {
            // SAFETY: an Isa at this level exists only where the CPU has it (crate::isa).
            #[cfg(target_arch = "x86_64")]
            Level::Avx512 => unsafe { self.run_chunk_avx512(first, out) },
            // SAFETY: as above.
            #[cfg(target_arch = "x86_64")]
            Level::Avx2 => unsafe { self.run_chunk_avx2(first, out) },
            _ => self.chunk::<F4>(first, out),
        }
    }

    /// AVX2: four lanes in one register.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn run_chunk_avx2(&self, first: usize, out: &mut [PairForce]) -> ContactSums {
        self.chunk::<crate::dem::kernels::lanes::F4Avx>(first, out)
    }

    /// AVX-512: eight lanes in one register.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,avx512f,avx512vl")]
    fn run_chunk_avx512(&self, first: usize, out: &mut [PairForce]) -> ContactSums {
        self.chunk::<crate::dem::kernels::lanes::F8Avx512>(first, out)
    }

    #[inline(always)]
    fn chunk<L: Lanes>(&self, first: usize, out: &mut [PairForce]) -> ContactSums {
        let n = out.len();
        let np = self.x.len();
        // The unchecked loads and gathers in `group` rely on these bounds, checked once.
        assert!(first + n <= self.first.len() && self.first.len() == self.second.len());
        assert!(self.v.len() == np && self.w.len() == np && self.radius.len() == np);
        let (a, b) = (
            &self.first[first..first + n],
            &self.second[first..first + n],
        );
        let last_end = a.iter().zip(b).fold(0, |m, (&i, &j)| m.max(i).max(j));
        assert!(n == 0 || (last_end as usize) < np, "pair end out of range");
        assert!(
            4 * np < i32::MAX as usize,
            "too many particles for 32-bit gathers"
        );
        let mut sums = LaneSums::default();
        let mut contacts = 0;
        let mut k = 0;
        while k < n {
            let valid = (n - k).min(L::N);
            let group = &mut out[k..k + valid];
            let at_sum = k % LaneSums::WIDTH;
            contacts += if valid == L::N {
                self.group::<L, true>(first + k, group, &mut sums, at_sum)
            } else {
                self.group::<L, false>(first + k, group, &mut sums, at_sum)
            };
            k += L::N;
        }
        ContactSums {
            energy: sums.energy.iter().sum(),
            dissipation: sums.power.iter().sum(),
            contacts,
        }
    }

    /// Pairs `base..base + out.len()` into `out` (1 to `L::N` of them; a short group repeats
    /// its last pair in the lanes past `out.len()`, whose results are discarded). Returns the
    /// pairs in contact.
    #[inline(always)]
    fn group<L: Lanes, const FULL: bool>(
        &self,
        base: usize,
        out: &mut [PairForce],
        sums: &mut LaneSums,
        at_sum: usize,
    ) -> usize {
        let valid = if FULL { L::N } else { out.len() };
        let s: L::Arr<usize> = L::lanes(|l| base + l.min(valid - 1));
        let offsets = |p: &[u32], stride: usize| end_offsets::<L, FULL>(p, base, &s, stride);
        let (i1, i3) = (offsets(self.first, 1), offsets(self.first, 3));
        let (j1, j3) = (offsets(self.second, 1), offsets(self.second, 3));
        // SAFETY (all gathers): `chunk` asserted every pair end below the particle count and
        // the flattened arrays' lengths below i32::MAX.
        let (xi, xj): (V3<L>, V3<L>) =
            unsafe { (vec3(flat3(self.x), i3), vec3(flat3(self.x), j3)) };
        let (ri, rj) = unsafe {
            (
                L::gather_at(self.radius, i1, 0),
                L::gather_at(self.radius, j1, 0),
            )
        };
        let d = xj - xi;
        let dist2 = d.length_squared();
        let reach = ri + rj;
        let zero = L::splat(0.0);
        let in_group = if FULL {
            L::splat(1.0)
        } else {
            L::from_array(L::lanes(|l| if l < valid { 1.0 } else { 0.0 }))
        };
        // 1 where the pair overlaps (and is one of the group's), else 0.
        let active = (reach * reach - dist2).select_gt(zero, in_group, zero);
        if !active.any_positive() {
            out.fill(PairForce::default());
            return 0;
        }
        let dist = dist2.sqrt();
        let n = d.scale(L::splat(1.0) / dist);
        let xi_ = active.select_gt(zero, reach - dist, zero);
        // SAFETY: as for the gathers above.
        let c = unsafe { lane_contact(n, xi_, (ri, rj), (i3, j3), (self.v, self.w), self.contact) };
        let keep = |v: V3<L>| V3::select_gt(active, zero, v, V3::new(zero, zero, zero));
        let (force, t_i, t_j) = (keep(c.force_j), keep(c.torque_i), keep(c.torque_j));
        let energy = active.select_gt(zero, c.energy, zero);
        let power = active.select_gt(zero, c.dissipation, zero);
        sums.add::<L, FULL>(at_sum, valid, energy, power);
        let (force, t_i, t_j) = (force.unpack(), t_i.unpack(), t_j.unpack());
        for (l, slot) in out.iter_mut().enumerate() {
            *slot = PairForce {
                force_j: force[l],
                torque: [t_i[l], t_j[l]],
            };
        }
        active.count_positive()
    }
}

/// The contact of lanes of pairs with unit normal `n` (i to j), overlap `xi` (0 where there
/// is none) and radii `r`: the lever arms r - xi / 2, the relative velocity of the contact
/// points from the ends' velocities and spins `vw` (gathered at the record offsets `at` of
/// stride 3), the effective radius r_i r_j / (r_i + r_j), and [`contact_law`], as the scalar
/// [`crate::dem::laws::hertz::hertz_contact`] does. Shared by this stage and the bond kernel, whose
/// bonded pairs' contacts are the same law.
///
/// # Safety
/// As [`crate::dem::kernels::lanes::Lanes::gather_at`], for every record of `at` in `vw`'s arrays.
#[inline(always)]
pub(super) unsafe fn lane_contact<L: Lanes>(
    n: V3<L>,
    xi: L,
    (ri, rj): (L, L),
    (i3, j3): (L::Index, L::Index),
    (v, w): (&[DVec3], &[DVec3]),
    contact: &ContactCoefficients,
) -> ContactTerms<L> {
    let half = L::splat(0.5);
    let (arm_i, arm_j) = (ri - half * xi, rj - half * xi);
    // SAFETY (both gathers): forwarded to the caller.
    let (vi, vj): (V3<L>, V3<L>) = unsafe { (vec3(flat3(v), i3), vec3(flat3(v), j3)) };
    let (wi, wj): (V3<L>, V3<L>) = unsafe { (vec3(flat3(w), i3), vec3(flat3(w), j3)) };
    // v_c,j - v_c,i = (v_j - w_j x a_j n) - (v_i + w_i x a_i n)
    //               = (v_j - v_i) - (a_j w_j + a_i w_i) x n.
    let v_rel = (vj - vi) - wj.mul_add(arm_j, wi.scale(arm_i)).cross_fused(n);
    contact_law(n, xi, ri * rj / (ri + rj), v_rel, arm_i, arm_j, contact)
}

#[cfg(test)]
mod tests {
    use glam::DQuat;

    use super::*;
    use crate::dem::Simulation;
    use crate::dem::laws::hertz::{Body, hertz_contact};
    use crate::params::Params;
    use crate::sample::crystalline::hcp_sphere;
    use crate::spatial::VerletList;

    #[test]
    fn simd_lanes_are_bit_identical_to_portable_lanes_and_match_the_scalar_law() {
        let s = hcp_sphere(1.6e-3, 0.5e-3, DQuat::IDENTITY).unwrap();
        let mut sim = Simulation::new(&s, &Params::default(), 9).unwrap();
        // Squeezed together and spinning: many pairs overlap, and the friction cap is hit.
        sim.particles.perturb(2e-5, 0.05);
        for x in &mut sim.particles.x {
            *x *= 0.97;
        }
        // Radii from 0.2 to 0.3 mm, so that the two spheres of a pair have their own lever
        // arms (an arm taken from the other sphere shows only where the radii differ).
        for (a, r) in sim.particles.radius.iter_mut().enumerate() {
            *r *= 0.8 + 0.1 * (a % 5) as f64;
        }
        let p = &sim.particles;
        let list = VerletList::build(&p.x, &p.radius, 0.4 * 0.5e-3, |_, _| false, Isa::detect());
        let c = ContactCoefficients::new(3e9, 0.2, 3e9, 0.2, 1e-4, 1e-4, 0.3);
        let stage = ContactStage {
            x: &p.x,
            v: &p.v,
            w: &p.w,
            radius: &p.radius,
            first: &list.first,
            second: &list.second,
            contact: &c,
            isa: Isa::portable(),
        };
        // An odd length exercises the padded last group.
        let n = list.first.len() - 3;
        let eval = |run: &dyn Fn(&mut [PairForce]) -> ContactSums| {
            // Stale values must be overwritten.
            let mut out = vec![
                PairForce {
                    force_j: DVec3::ONE,
                    torque: [DVec3::ONE; 2]
                };
                n
            ];
            let sums = run(&mut out);
            (out, sums)
        };
        let (portable, sp) = eval(&|o| stage.run_chunk(0, o));
        // Every wider lane path this CPU has, through the dispatch.
        for name in ["avx2", "avx512"] {
            let stage = ContactStage {
                isa: Isa::at_most(name).unwrap(),
                ..stage
            };
            let (fast, sf) = eval(&|o| stage.run_chunk(0, o));
            assert_eq!(fast, portable, "{name}");
            assert_eq!(sf.energy.to_bits(), sp.energy.to_bits(), "{name}");
            assert_eq!(sf.dissipation.to_bits(), sp.dissipation.to_bits(), "{name}");
            assert_eq!(sf.contacts, sp.contacts, "{name}");
        }

        // Against the scalar law, pair by pair, with the size of the terms as the scale.
        let body = |a: usize| Body {
            x: p.x[a],
            v: p.v[a],
            w: p.w[a],
            r: p.radius[a],
        };
        let (mut contacts, mut energy, mut power, mut scale) = (0, 0.0, 0.0, 0.0);
        let close = |a: DVec3, b: DVec3, s: f64| (a - b).length() <= 1e-12 * s + 1e-30;
        for (k, got) in portable.iter().enumerate() {
            let (i, j) = (list.first[k] as usize, list.second[k] as usize);
            match hertz_contact(&body(i), &body(j), &c) {
                None => assert_eq!(*got, PairForce::default(), "pair {k}"),
                Some(r) => {
                    contacts += 1;
                    energy += r.energy;
                    power += r.dissipation;
                    scale += r.energy.abs();
                    let s = r.force_j.length() + r.normal_force;
                    assert!(close(got.force_j, r.force_j, s), "pair {k}");
                    let arm = p.radius[i] + p.radius[j];
                    assert!(close(got.torque[0], r.torque_i, s * arm), "pair {k}");
                    assert!(close(got.torque[1], r.torque_j, s * arm), "pair {k}");
                }
            }
        }
        assert!(
            contacts > n / 4,
            "the scene must have many contacts: {contacts} of {n}"
        );
        assert_eq!(sp.contacts, contacts);
        assert!((sp.energy - energy).abs() <= 1e-12 * scale);
        // Every pair's dissipation is >= 0, so the total is the scale of its terms.
        assert!(power > 0.0 && (sp.dissipation - power).abs() <= 1e-12 * power);
    }
}
