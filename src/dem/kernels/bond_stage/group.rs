//! One group of slots, 1 to `L::N` of them, in lanes ([`BondStage::group`]): the beam law at
//! the slots' current frames, the breaking rule ([`BondStage::breaking`]), the pairs that
//! touch ([`BondStage::touching`]) and their contact ([`BondStage::pair_contact`]), and the
//! shares' sums ([`BondStage::store`]).

use super::*;
use crate::dem::laws::beam::BeamTerms;
use crate::dem::laws::hertz::ContactTerms;

/// The slots of a group and the offsets of their ends in the particle arrays.
struct GroupSlots<L: Lanes> {
    /// Slot of each lane: `base + l`, with the last valid slot repeated past `valid`.
    s: L::Arr<usize>,
    /// Offsets of the first ends in arrays of 1 and 3 f64 per particle.
    i1: L::Index,
    i3: L::Index,
    /// Offsets of the second ends.
    j1: L::Index,
    j3: L::Index,
}

/// Which beams of a group act after its breaking rule.
struct BeamMask<L: Lanes> {
    /// 1 for a lane whose bond is intact after this step, else 0.
    on: L,
    /// Every lane intact and cleared by the bound ([`surely_intact`]): no lane was visited.
    all_on: bool,
    /// The lanes whose slot was broken before this step.
    was_broken: L::Arr<bool>,
}

/// The slots' pairs in contact.
struct Touch<L: Lanes> {
    /// Radii of the first and second ends.
    radii: (L, L),
    /// r_i + r_j - L.
    overlap: L,
    /// 1 for a lane whose pair touches and may interact by contact, else 0.
    active: L,
}

impl BondStage<'_> {
    /// Slots `base..base + valid` (1 to `L::N` of them): the second ends' shares into `out`
    /// (`valid` entries) where given, else into `ends`. A `FULL` group loads its per-bond data
    /// with one vector load per quantity; a short one repeats its last slot in the lanes past
    /// `valid`, whose results are discarded.
    #[inline(always)]
    pub(super) fn group<L: Lanes, const FULL: bool, const ENERGY: bool, const SHEAR: bool>(
        &self,
        base: usize,
        valid: usize,
        out: Option<&mut [EndForce]>,
        (res, sums, ends): (&mut ChunkResult, &mut LaneSums, &mut EndSums),
        at_sum: usize,
    ) {
        debug_assert!(valid == L::N || !FULL);
        // A constant in a FULL group, for the lane loops below to unroll.
        let valid = if FULL { L::N } else { valid };
        let b = self.bonds;
        let s: L::Arr<usize> = L::lanes(|l| base + l.min(valid - 1));
        // The slots' per-bond values. The beam law stays in this body and the loads in this
        // closure: as a helper, or a function, either made the kernel 5-6% slower
        // (docs/performance.md, "The bond kernel's helpers").
        // SAFETY: `chunk` asserted base + valid <= b.len() and every array's length; a FULL
        // group has all L::N slots in range.
        let load = |v: &[f64]| -> L {
            if FULL {
                unsafe { L::load(v, base) }
            } else {
                L::from_array(L::lanes(|l| at(v, s[l])))
            }
        };
        // The beam law at the slots' current frames.
        let axis = V3::new(load(&b.axis.x), load(&b.axis.y), load(&b.axis.z));
        let normal = bond_normal(axis);
        let offsets = |p: &[u32], stride: usize| end_offsets::<L, FULL>(p, base, &s, stride);
        let (i1, i3, i4) = (offsets(&b.i, 1), offsets(&b.i, 3), offsets(&b.i, 4));
        let (j1, j3, j4) = (offsets(&b.j, 1), offsets(&b.j, 3), offsets(&b.j, 4));
        // SAFETY (all gathers): `chunk` asserted every bond end below the particle count and
        // the flattened arrays' lengths below i32::MAX.
        let q_flat = flat4(self.q);
        let (ei, yi) = rotate_pair(unsafe { quat::<L>(q_flat, i4) }, axis, normal);
        let (ej, yj) = rotate_pair(unsafe { quat::<L>(q_flat, j4) }, axis, normal);
        let xi: V3<L> = unsafe { vec3(flat3(self.x), i3) };
        let xj: V3<L> = unsafe { vec3(flat3(self.x), j3) };
        let frames = BeamFrames {
            chord: xj - xi,
            e_i: ei,
            y_i: yi,
            e_j: ej,
            y_j: yj,
        };
        // The Euler-Bernoulli form does not read k_c (nor does it exist then).
        let bending_cross = if SHEAR {
            load(&b.bending_cross)
        } else {
            L::splat(0.0)
        };
        let beam = beam_law::<L, SHEAR>(
            &frames,
            load(&b.rest_length),
            load(&b.inv_rest_length),
            (
                load(&b.axial),
                load(&b.bending),
                bending_cross,
                load(&b.torsion),
            ),
        );
        let slots = GroupSlots { s, i1, i3, j1, j3 };
        let mask = self.breaking::<L, FULL>(base, valid, &slots.s, (&frames, &beam), &load, res);
        let touch = self.touching::<L, FULL>(valid, &slots, &beam, &mask.was_broken);

        // The beam's share: `on` is 0 or 1, so multiplying by it keeps or zeroes a term
        // exactly, and a group with every beam on skips the products.
        let zero = L::splat(0.0);
        let beam_share = |v: V3<L>| if mask.all_on { v } else { v.scale(mask.on) };
        if ENERGY {
            // The energy of the bonds that stay intact (a select, not a product: a broken
            // slot's energy need not be finite).
            let stored = if mask.all_on {
                beam.energy
            } else {
                mask.on.select_gt(zero, beam.energy, zero)
            };
            sums.add_bond::<L, FULL>(at_sum, valid, stored);
        }
        let beam_terms = (
            beam_share(beam.force_j),
            beam_share(beam.torque_i),
            beam_share(beam.torque_j),
        );
        let shares = if touch.active.any_positive() {
            let c = self.pair_contact(&slots, &beam, &touch);
            // A lane with no contact has xi = 0, where `contact_law` returns exact zeros: the
            // values a product by its mask of 0 would give, so no mask is applied.
            sums.add::<L, FULL>(at_sum, valid, c.energy, c.dissipation);
            res.contacts += touch.active.count_positive();
            (
                beam_terms.0 + c.force_j,
                beam_terms.1 + c.torque_i,
                beam_terms.2 + c.torque_j,
            )
        } else {
            beam_terms
        };
        self.store::<L, FULL>(valid, &slots, shares, out, ends);
    }

    /// The breaking rule: a conservative bound in lanes, with multiplications only; the exact
    /// rule, with its atan2, only for lanes the bound does not clear. A bond that breaks adds
    /// its energy and half a step of its power to `res.released`, and its event to `res.broke`.
    #[inline(always)]
    fn breaking<L: Lanes, const FULL: bool>(
        &self,
        base: usize,
        valid: usize,
        s: &L::Arr<usize>,
        (frames, beam): (&BeamFrames<L>, &BeamTerms<L>),
        load: &impl Fn(&[f64]) -> L,
        res: &mut ChunkResult,
    ) -> BeamMask<L> {
        let b = self.bonds;
        let angles = self.angle.angles(frames, beam);
        let zero = L::splat(0.0);
        let strain = if self.tension_only {
            beam.strain.max(zero)
        } else {
            beam.strain
        };
        let clear = surely_intact(
            strain,
            load(&b.strain_threshold),
            load(&b.bending_threshold),
            &angles,
        );
        let was_broken: L::Arr<bool> = L::lanes(|l| at(&b.broken, s[l]));
        let none_broken = if FULL {
            // SAFETY: a FULL group has slots base..base + L::N in range.
            !unsafe { any_set(&b.broken, base, L::N) }
        } else {
            !(0..L::N).any(|l| was_broken[l])
        };
        // The common group: every slot intact and cleared by the bound, no lane to visit.
        let all_on = none_broken && clear.all_positive();
        // The lanes that the bound did not clear, one by one with the exact rule.
        let on = if all_on {
            L::splat(1.0)
        } else {
            let clear = clear.to_array();
            let mut beam_on = L::lanes(|_| 0.0);
            for l in 0..valid {
                if was_broken[l] {
                    continue;
                }
                if clear[l] > 0.0 {
                    beam_on[l] = 1.0;
                    continue;
                }
                let r = lane(beam, l);
                let (eps_th, theta_th) = (
                    at(&b.strain_threshold, s[l]),
                    at(&b.bending_threshold, s[l]),
                );
                let x = |v: L| v.to_array()[l];
                let theta = RuleAngles {
                    ends: angles.ends.map(|(s2, c)| (x(s2), x(c))),
                    twist: angles.twist.map(x),
                }
                .angle();
                match breaking_rule(r.strain, theta, eps_th, theta_th, self.tension_only) {
                    None => beam_on[l] = 1.0,
                    Some(mode) => {
                        let (i, j) = (at(&b.i, s[l]) as usize, at(&b.j, s[l]) as usize);
                        let power = r.force_j.dot(self.v[j] - self.v[i])
                            + r.torque_i.dot(self.w[i])
                            + r.torque_j.dot(self.w[j]);
                        res.released += r.energy + 0.5 * self.dt * power;
                        res.broke.push((s[l] as u32, mode));
                    }
                }
            }
            L::from_array(beam_on)
        };
        BeamMask {
            on,
            all_on,
            was_broken,
        }
    }

    /// Which of the slots' pairs touch: they overlap and may interact by contact (every pair
    /// with `bonded_contacts`, else only those of broken slots).
    #[inline(always)]
    fn touching<L: Lanes, const FULL: bool>(
        &self,
        valid: usize,
        slots: &GroupSlots<L>,
        beam: &BeamTerms<L>,
        was_broken: &L::Arr<bool>,
    ) -> Touch<L> {
        let zero = L::splat(0.0);
        // SAFETY: as for the gathers of the beam law (`group`).
        let ri = unsafe { L::gather_at(self.radius, slots.i1, 0) };
        let rj = unsafe { L::gather_at(self.radius, slots.j1, 0) };
        let overlap = ri + rj - beam.length;
        let allowed = if FULL && self.bonded_contacts {
            L::splat(1.0)
        } else {
            L::from_array(L::lanes(|l| {
                if l < valid && (self.bonded_contacts || was_broken[l]) {
                    1.0
                } else {
                    0.0
                }
            }))
        };
        Touch {
            radii: (ri, rj),
            overlap,
            active: overlap.select_gt(zero, allowed, zero),
        }
    }

    /// The Hertz contact of the pairs that touch, evaluated at zero overlap in the other lanes.
    #[inline(always)]
    fn pair_contact<L: Lanes>(
        &self,
        slots: &GroupSlots<L>,
        beam: &BeamTerms<L>,
        touch: &Touch<L>,
    ) -> ContactTerms<L> {
        let zero = L::splat(0.0);
        // Active lanes overlap (overlap > 0), the others get xi = 0.
        let xi = touch.active.select_gt(zero, touch.overlap, zero);
        // SAFETY: as for the gathers of the beam law (`group`).
        unsafe {
            lane_contact(
                beam.direction,
                xi,
                touch.radii,
                (slots.i3, slots.j3),
                (self.v, self.w),
                self.contact,
            )
        }
    }

    /// Adds the group's shares (force on j, torque on i, torque on j) to the first ends' rows,
    /// and the second ends' to `out` where given, else to their rows.
    #[inline(always)]
    fn store<L: Lanes, const FULL: bool>(
        &self,
        valid: usize,
        slots: &GroupSlots<L>,
        (force, t_i, t_j): (V3<L>, V3<L>, V3<L>),
        out: Option<&mut [EndForce]>,
        ends: &mut EndSums,
    ) {
        let b = self.bonds;
        let s = &slots.s;
        let first_ends = L::lanes(|l| at(&b.i, s[l]) as usize);
        match out {
            Some(out) if FULL => {
                const _: () = assert!(std::mem::size_of::<EndForce>() == 48);
                // SAFETY: a FULL group's `out` holds L::N entries of six f64 each (EndForce
                // is repr(C), two DVec3 of three f64).
                unsafe { L::store_pairs(force, t_j, out.as_mut_ptr().cast::<f64>()) };
            }
            Some(out) => {
                let (force_l, t_j) = (force.unpack(), t_j.unpack());
                for (l, slot) in out.iter_mut().enumerate() {
                    slot.force = force_l[l];
                    slot.torque = t_j[l];
                }
            }
            None => {
                let second_ends = L::lanes(|l| at(&b.j, s[l]) as usize);
                ends.sub::<L>(second_ends, -force, -t_j, valid);
            }
        }
        ends.sub::<L>(first_ends, force, -t_i, valid);
    }
}
