//! The distance tests of the pair search, one cell at a time, four candidates at a time in
//! AVX2 where the CPU has it.

use glam::DVec3;
use rayon::prelude::*;

use crate::isa::{Isa, Level};

/// The candidates of one cell's points in [`CellGrid::pairs`]: point e of `own` meets the
/// cell's later points up to `tail_end`, then the points of each run of `others`.
pub(super) struct CellRuns<'r> {
    pub(super) own: std::ops::Range<usize>,
    pub(super) tail_end: usize,
    pub(super) others: &'r [std::ops::Range<usize>],
}

impl CellRuns<'_> {
    /// Point e's runs of candidates, in order.
    pub(super) fn of(&self, e: usize) -> impl Iterator<Item = std::ops::Range<usize>> + '_ {
        std::iter::once(e + 1..self.tail_end).chain(self.others.iter().cloned())
    }

    /// A bound on the candidates of all the cell's points.
    pub(super) fn candidates(&self) -> usize {
        let per_point = self.tail_end - self.own.start;
        self.own.len() * (per_point + self.others.iter().map(|r| r.len()).sum::<usize>())
    }
}

/// The distance tests of [`CellGrid::pairs`] for one cell at a time, over the points in cell
/// order: a candidate f is near a point e when |x_f - x_e|^2 < `cut2`, computed as
/// (dx^2 + dy^2) + dz^2 on both paths, so both find the same pairs, in the same order.
pub(super) struct NearScan<'a> {
    sorted: &'a [DVec3],
    /// The coordinates of `sorted` by axis, followed by [`NearScan::LANES`] - 1 points at
    /// infinity (never near), so that a vector of four may start at any point; empty on the
    /// one-at-a-time path.
    axes: [Vec<f64>; 3],
    cut2: f64,
}

impl<'a> NearScan<'a> {
    /// Candidates per vector test.
    pub(super) const LANES: usize = 4;

    pub(super) fn new(sorted: &'a [DVec3], cut2: f64, isa: Isa) -> Self {
        let simd = isa.level() >= Level::Avx2;
        let axis = |c: usize| -> Vec<f64> {
            if !simd {
                return Vec::new();
            }
            let mut v: Vec<f64> = sorted.par_iter().map(|p| p[c]).collect();
            v.extend([f64::INFINITY; Self::LANES - 1]);
            v
        };
        Self {
            sorted,
            axes: [axis(0), axis(1), axis(2)],
            cut2,
        }
    }

    /// Sets `near` to the pairs [e, f] (positions in cell order) of every point e of the cell
    /// with its near candidates, in the order of [`CellRuns::of`], each run ascending.
    pub(super) fn cell(&self, runs: &CellRuns, near: &mut Vec<[u32; 2]>) {
        // Room for every candidate, and for a last vector's four stores past the count.
        near.clear();
        near.resize(runs.candidates() + Self::LANES, [0, 0]);
        #[cfg(target_arch = "x86_64")]
        let count = if self.axes[0].is_empty() {
            self.cell_one_by_one(runs, near)
        } else {
            // SAFETY: `axes` is filled only for an Isa with AVX2 and POPCNT (`new`), which the CPU
            // has (crate::isa).
            unsafe { self.cell_avx2(runs, near) }
        };
        #[cfg(not(target_arch = "x86_64"))]
        let count = self.cell_one_by_one(runs, near);
        near.truncate(count);
    }

    /// [`Self::cell`] one candidate at a time, branch-free: every candidate is written, and
    /// the count advances only for those within the cut (about half of them, so a branch
    /// would mispredict often).
    pub(super) fn cell_one_by_one(&self, runs: &CellRuns, near: &mut [[u32; 2]]) -> usize {
        let (sorted, cut2) = (self.sorted, self.cut2);
        let mut count = 0;
        for e in runs.own.clone() {
            let pe = sorted[e];
            for r in runs.of(e) {
                for (f, pf) in sorted[r.clone()].iter().enumerate() {
                    near[count] = [e as u32, (r.start + f) as u32];
                    count += usize::from((*pf - pe).length_squared() < cut2);
                }
            }
        }
        count
    }

    /// [`Self::cell`] four candidates at a time: one vector compare, and the near ones' pairs
    /// moved to the front of one 32-byte store by a permutation looked up from the compare's
    /// mask ([`COMPRESS`]); the count advances by the mask's population.
    ///
    /// # Safety
    /// The CPU must have AVX2 and POPCNT, and `axes` be filled (`new` with `simd`).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,popcnt")]
    unsafe fn cell_avx2(&self, runs: &CellRuns, near: &mut [[u32; 2]]) -> usize {
        use std::arch::x86_64::*;
        let [xs, ys, zs] = &self.axes;
        let padded = self.sorted.len() + Self::LANES - 1;
        assert!(xs.len() == padded && ys.len() == padded && zs.len() == padded);
        assert!(padded < i32::MAX as usize);
        let cut2 = _mm256_set1_pd(self.cut2);
        // The second 32-bit word of each pair: f, f + 1, f + 2, f + 3.
        let step = _mm256_setr_epi32(0, 0, 0, 1, 0, 2, 0, 3);
        let out = near.as_mut_ptr().cast::<i32>();
        let mut count = 0;
        for e in runs.own.clone() {
            let (px, py, pz) = (
                _mm256_set1_pd(xs[e]),
                _mm256_set1_pd(ys[e]),
                _mm256_set1_pd(zs[e]),
            );
            let first = _mm256_set1_epi32(e as i32);
            for r in runs.of(e) {
                // Every run lies within the points; the loads below rely on it.
                assert!(r.end <= self.sorted.len());
                let mut f = r.start;
                while f < r.end {
                    // SAFETY: f < r.end <= sorted.len(), so f + 3 < padded, the axes'
                    // length (both asserted above); the store writes entries count..count + 4
                    // of `near`, which holds the candidates plus four, and count is at most
                    // the candidates scanned before this vector.
                    unsafe {
                        let d = |axis: &[f64], p: __m256d| {
                            let d = _mm256_sub_pd(_mm256_loadu_pd(axis.as_ptr().add(f)), p);
                            _mm256_mul_pd(d, d)
                        };
                        let d2 = _mm256_add_pd(_mm256_add_pd(d(xs, px), d(ys, py)), d(zs, pz));
                        let lt = _mm256_cmp_pd::<_CMP_LT_OQ>(d2, cut2);
                        let mut mask = _mm256_movemask_pd(lt) as usize;
                        let left = r.end - f;
                        if left < Self::LANES {
                            mask &= (1 << left) - 1;
                        }
                        let pairs = _mm256_blend_epi32::<0b1010_1010>(
                            first,
                            _mm256_add_epi32(_mm256_set1_epi32(f as i32), step),
                        );
                        let order = _mm256_loadu_si256(COMPRESS[mask].as_ptr().cast());
                        let moved = _mm256_permutevar8x32_epi32(pairs, order);
                        _mm256_storeu_si256(out.add(2 * count).cast(), moved);
                        count += mask.count_ones() as usize;
                    }
                    f += Self::LANES;
                }
            }
        }
        count
    }
}

/// For each 4-bit mask of near candidates, the 32-bit words of four pairs [e, f] in the order
/// that puts the pairs of its set bits first, lowest bit first.
#[cfg(target_arch = "x86_64")]
pub(super) static COMPRESS: [[i32; 8]; 16] = {
    let mut table = [[0i32; 8]; 16];
    let mut mask = 0;
    while mask < 16 {
        let (mut k, mut lane) = (0, 0i32);
        while lane < 4 {
            if mask >> lane & 1 == 1 {
                table[mask][2 * k] = 2 * lane;
                table[mask][2 * k + 1] = 2 * lane + 1;
                k += 1;
            }
            lane += 1;
        }
        mask += 1;
    }
    table
};
