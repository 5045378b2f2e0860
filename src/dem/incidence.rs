//! Per-particle incidence lists (CSR) over pairs: the deterministic gather of pair forces.
//!
//! Pair laws write their force and torques into one buffer slot per pair, in parallel and
//! without conflicts; each particle then sums the slots of its own pairs in a fixed order. The
//! result is independent of the thread count (no float reduction in scheduling order).

use glam::DVec3;

/// The force and torques one pair exerts: force on j (-force on i) and a torque on each end.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PairForce {
    /// Force on the second particle j, N.
    pub force_j: DVec3,
    /// Torques on the first (i) and second (j) particle, N m.
    pub torque: [DVec3; 2],
}

/// Sign of the pair force on each end: -1 on i, +1 on j.
const END_SIGN: [f64; 2] = [-1.0, 1.0];

/// For every particle, the pairs it belongs to and at which end, in ascending pair order.
#[derive(Debug, Clone, Default)]
pub struct Incidence {
    offsets: Vec<u32>,
    /// `pair << 1 | end`, end 0 = first particle (i), 1 = second (j).
    entries: Vec<u32>,
}

impl Incidence {
    /// Builds the lists for `n` particles from the pairs' end indices (counting sort, O(n + pairs)).
    pub fn build(n: usize, first: &[u32], second: &[u32]) -> Self {
        let mut counts = vec![0u32; n + 1];
        for (&a, &b) in first.iter().zip(second) {
            counts[a as usize + 1] += 1;
            counts[b as usize + 1] += 1;
        }
        for k in 0..n {
            counts[k + 1] += counts[k];
        }
        let offsets = counts.clone();
        let mut cursor = counts;
        let mut entries = vec![0u32; 2 * first.len()];
        for (k, (&a, &b)) in first.iter().zip(second).enumerate() {
            let k = k as u32;
            entries[cursor[a as usize] as usize] = k << 1;
            cursor[a as usize] += 1;
            entries[cursor[b as usize] as usize] = (k << 1) | 1;
            cursor[b as usize] += 1;
        }
        Self { offsets, entries }
    }

    /// Asks the CPU to start loading the buffer slots of particle `p` (and the entries naming
    /// them) into cache, so that a later [`Self::gather`] of `p` does not wait on them: the
    /// slots of a particle's second-end pairs lie far apart in the buffer. A hint only; it
    /// changes no value.
    #[inline]
    pub fn prefetch(&self, p: usize, buffer: &[PairForce]) {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
            let (Some(&lo), Some(&hi)) = (self.offsets.get(p), self.offsets.get(p + 1)) else {
                return;
            };
            for &e in &self.entries[lo as usize..hi as usize] {
                if let Some(slot) = buffer.get((e >> 1) as usize) {
                    let at = (slot as *const PairForce).cast::<i8>();
                    // SAFETY: a prefetch never faults and reads nothing into the program; the
                    // address is that of a live slot. A slot (72 bytes) may span two lines.
                    unsafe {
                        _mm_prefetch::<_MM_HINT_T0>(at);
                        _mm_prefetch::<_MM_HINT_T0>(at.add(64));
                    }
                }
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = (p, buffer);
    }

    /// Number of pairs particle `p` belongs to.
    #[inline]
    pub fn count(&self, p: usize) -> usize {
        (self.offsets[p + 1] - self.offsets[p]) as usize
    }

    /// Sum of force and torque on particle `p` from the pair buffer.
    #[inline]
    pub fn gather(&self, p: usize, buffer: &[PairForce]) -> (DVec3, DVec3) {
        let (mut f, mut t) = (DVec3::ZERO, DVec3::ZERO);
        for &e in &self.entries[self.offsets[p] as usize..self.offsets[p + 1] as usize] {
            let pf = &buffer[(e >> 1) as usize];
            let end = (e & 1) as usize;
            f += END_SIGN[end] * pf.force_j;
            t += pf.torque[end];
        }
        (f, t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gather_applies_action_reaction() {
        let inc = Incidence::build(3, &[0, 1], &[1, 2]);
        let buf = [
            PairForce {
                force_j: DVec3::X,
                torque: [DVec3::Y, DVec3::Z],
            },
            PairForce {
                force_j: DVec3::Y,
                torque: [DVec3::X, DVec3::Z],
            },
        ];
        assert_eq!(inc.gather(0, &buf), (-DVec3::X, DVec3::Y));
        assert_eq!(
            inc.gather(1, &buf),
            (DVec3::X - DVec3::Y, DVec3::Z + DVec3::X)
        );
        assert_eq!(inc.gather(2, &buf), (DVec3::Y, DVec3::Z));
    }
}
