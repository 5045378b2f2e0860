//! A group's per-lane sums and the helpers of the bond kernel's lane loop.

use crate::dem::kernels::lanes::{Lanes, V3, rotate};
use crate::dem::laws::beam::{BeamResponse, BeamTerms};

/// Each lane's record offsets in particle arrays of `stride` f64 per record, for the
/// particles `p[s[l]]` (`s` = `base..base + L::N` in a `FULL` group, whose offsets come from
/// one vector load of the particle indices), computed once for all the gathers of one end.
///
/// Callers ensure every `s[l] < p.len()`, and for a `FULL` group `base + L::N <= p.len()`.
#[inline(always)]
pub(in crate::dem::kernels) fn end_offsets<L: Lanes, const FULL: bool>(
    p: &[u32],
    base: usize,
    s: &L::Arr<usize>,
    stride: usize,
) -> L::Index {
    if FULL {
        // SAFETY: the caller guarantees base..base + L::N in range.
        unsafe { L::load_index(p, base, stride) }
    } else {
        L::index(&L::lanes(|l| at(p, s[l]) as usize), stride)
    }
}

/// Per-lane partial sums of a chunk's contact energy and power, and of its intact bonds'
/// energy: slot k of the chunk adds to entry k % 8 whatever the lane width, and the entries
/// are summed in order at the end, so the totals are the same bits on the four- and
/// eight-lane paths, and no add waits for the previous lane's.
#[derive(Default)]
pub(in crate::dem::kernels) struct LaneSums {
    pub(in crate::dem::kernels) energy: [f64; LaneSums::WIDTH],
    pub(in crate::dem::kernels) power: [f64; LaneSums::WIDTH],
    pub(in crate::dem::kernels) bond: [f64; LaneSums::WIDTH],
}

impl LaneSums {
    pub(in crate::dem::kernels) const WIDTH: usize = 8;

    /// Adds lanes `0..valid` of `energy` and `power` to entries `at..at + valid` (`at` is a
    /// multiple of the lane count, so `at + L::N <= 8`): in a `FULL` group as one vector
    /// add per quantity, the same additions as lane by lane.
    #[inline(always)]
    pub(in crate::dem::kernels) fn add<L: Lanes, const FULL: bool>(
        &mut self,
        at: usize,
        valid: usize,
        energy: L,
        power: L,
    ) {
        accumulate::<L, FULL>(&mut self.energy, at, valid, energy);
        accumulate::<L, FULL>(&mut self.power, at, valid, power);
    }

    /// Adds lanes `0..valid` of the bonds' `energy` as [`Self::add`] does.
    #[inline(always)]
    pub(in crate::dem::kernels) fn add_bond<L: Lanes, const FULL: bool>(
        &mut self,
        at: usize,
        valid: usize,
        energy: L,
    ) {
        accumulate::<L, FULL>(&mut self.bond, at, valid, energy);
    }
}

/// Lanes `0..valid` of `v` added to `sums[at..at + valid]` (see [`LaneSums::add`]).
#[inline(always)]
pub(super) fn accumulate<L: Lanes, const FULL: bool>(
    sums: &mut [f64; LaneSums::WIDTH],
    at: usize,
    valid: usize,
    v: L,
) {
    if FULL {
        let sums = &mut sums[at..at + L::N];
        let total = (L::from_array(L::lanes(|l| sums[l])) + v).to_array();
        for (s, t) in sums.iter_mut().zip(0..L::N) {
            *s = total[t];
        }
    } else {
        let v = v.to_array();
        for l in 0..valid {
            sums[at + l] += v[l];
        }
    }
}

/// Lane `l` of a lane-pack evaluation as a scalar response.
#[inline(always)]
pub(super) fn lane<L: Lanes>(t: &BeamTerms<L>, l: usize) -> BeamResponse {
    let v = |v: V3<L>| v.unpack()[l];
    let x = |x: L| x.to_array()[l];
    BeamResponse {
        force_j: v(t.force_j),
        torque_i: v(t.torque_i),
        torque_j: v(t.torque_j),
        energy: x(t.energy),
        strain: x(t.strain),
        bend_sin: [x(t.bend_sin2[0]).sqrt(), x(t.bend_sin2[1]).sqrt()],
        bend_cos: [x(t.bend_cos[0]), x(t.bend_cos[1])],
        twist: x(t.twist),
    }
}

/// The bond frame's x and y axes turned by each lane's particle orientation.
#[inline(always)]
pub(super) fn rotate_pair<L: Lanes>(q: (V3<L>, L), axis: V3<L>, normal: V3<L>) -> (V3<L>, V3<L>) {
    (rotate(q.0, q.1, axis), rotate(q.0, q.1, normal))
}

/// True when some flag of `flags[first..first + n]` is set, for n = 4 or 8: one word load
/// and test.
///
/// # Safety
/// `first + n <= flags.len()`.
#[inline(always)]
pub(super) unsafe fn any_set(flags: &[bool], first: usize, n: usize) -> bool {
    debug_assert!(first + n <= flags.len());
    // SAFETY: the caller guarantees the range; a bool is one byte, 0 or 1, so the word is
    // nonzero exactly when some flag is set.
    unsafe {
        let p = flags.as_ptr().add(first).cast::<u8>();
        match n {
            8 => p.cast::<u64>().read_unaligned() != 0,
            4 => p.cast::<u32>().read_unaligned() != 0,
            _ => (0..n).any(|l| *p.add(l) != 0),
        }
    }
}

/// `v[k]` without the bounds check, for the kernel's hot loads.
///
/// Callers ensure `k < v.len()`: `chunk` asserts, once per chunk, that every slot index is
/// below the bond count, every bond end below the particle count, and every particle and bond
/// array of its length.
#[inline(always)]
pub(super) fn at<T: Copy>(v: &[T], k: usize) -> T {
    debug_assert!(k < v.len());
    // SAFETY: k < v.len(), see above.
    unsafe { *v.get_unchecked(k) }
}
