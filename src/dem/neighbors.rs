//! Neighbour search: a uniform cell grid, and the Verlet list of contact candidates built on it.
//!
//! Cells have the side of the largest interaction range, so every pair within range lies in
//! the same or an adjacent cell (27 cells), and the search is O(N). The Verlet list holds all
//! pairs (i < j) closer than r_i + r_j + skin; it stays valid until the two largest
//! displacements since it was built, measured against a common shift, add up to the skin
//! ([`Drift`]). Lists are assembled in particle order, so they do not depend on the thread
//! count.

use glam::DVec3;
use rayon::prelude::*;
use rustc_hash::FxHashMap;

use super::incidence::Incidence;

/// A uniform grid of cubic cells holding particle indices, sorted by cell.
///
/// Compact clouds use a dense array of cells over their bounding box; sparse ones (fragments
/// flying apart, more than [`DENSE_CELLS_PER_POINT`] cells per point) a hash map of the
/// occupied cells. Either way a cell's points are in ascending index order.
#[derive(Debug, Clone)]
pub struct CellGrid {
    cell: f64,
    lo: (i64, i64, i64),
    dims: (i64, i64, i64),
    /// Points ordered by cell.
    entries: Vec<u32>,
    cells: Cells,
}

#[derive(Debug, Clone)]
enum Cells {
    /// Start of each cell's run in `entries` (one extra at the end).
    Dense(Vec<u32>),
    /// Occupied cells: (start, end) of their run.
    Sparse(FxHashMap<(i64, i64, i64), (u32, u32)>),
}

/// Above this many bounding-box cells per point the grid is stored sparse.
pub const DENSE_CELLS_PER_POINT: i64 = 8;

impl CellGrid {
    /// Bins `points` into cells of side `cell` (m, > 0).
    pub fn new(points: &[DVec3], cell: f64) -> Self {
        let keys: Vec<(i64, i64, i64)> = points.iter().map(|p| Self::key(*p, cell)).collect();
        let (mut lo, mut hi) = (
            (i64::MAX, i64::MAX, i64::MAX),
            (i64::MIN, i64::MIN, i64::MIN),
        );
        for k in &keys {
            lo = (lo.0.min(k.0), lo.1.min(k.1), lo.2.min(k.2));
            hi = (hi.0.max(k.0), hi.1.max(k.1), hi.2.max(k.2));
        }
        if keys.is_empty() {
            (lo, hi) = ((0, 0, 0), (0, 0, 0));
        }
        let dims = (hi.0 - lo.0 + 1, hi.1 - lo.1 + 1, hi.2 - lo.2 + 1);
        let n_cells = dims.0.saturating_mul(dims.1).saturating_mul(dims.2);
        let dense_limit = DENSE_CELLS_PER_POINT * points.len() as i64 + 1024;
        let linear = |k: (i64, i64, i64)| {
            (((k.0 - lo.0) * dims.1 + (k.1 - lo.1)) * dims.2 + (k.2 - lo.2)) as usize
        };
        if n_cells <= dense_limit {
            // Counting sort by linear cell index (stable: ascending point index within a cell).
            let mut offsets = vec![0u32; n_cells as usize + 1];
            for k in &keys {
                offsets[linear(*k) + 1] += 1;
            }
            for c in 0..n_cells as usize {
                offsets[c + 1] += offsets[c];
            }
            let mut cursor = offsets.clone();
            let mut entries = vec![0u32; points.len()];
            for (p, k) in keys.iter().enumerate() {
                let c = linear(*k);
                entries[cursor[c] as usize] = p as u32;
                cursor[c] += 1;
            }
            Self {
                cell,
                lo,
                dims,
                entries,
                cells: Cells::Dense(offsets),
            }
        } else {
            let mut order: Vec<u32> = (0..points.len() as u32).collect();
            order.sort_unstable_by_key(|&p| (keys[p as usize], p));
            let mut map = FxHashMap::default();
            let mut start = 0;
            while start < order.len() {
                let k = keys[order[start] as usize];
                let mut end = start + 1;
                while end < order.len() && keys[order[end] as usize] == k {
                    end += 1;
                }
                map.insert(k, (start as u32, end as u32));
                start = end;
            }
            Self {
                cell,
                lo,
                dims,
                entries: order,
                cells: Cells::Sparse(map),
            }
        }
    }

    #[inline]
    fn key(p: DVec3, cell: f64) -> (i64, i64, i64) {
        let c = p / cell;
        (floor_i64(c.x), floor_i64(c.y), floor_i64(c.z))
    }

    /// Positions in `entries` of the points binned in cell `k`.
    #[inline]
    fn cell_range(&self, k: (i64, i64, i64)) -> std::ops::Range<usize> {
        let (start, end) = match &self.cells {
            Cells::Dense(offsets) => {
                let (x, y, z) = (k.0 - self.lo.0, k.1 - self.lo.1, k.2 - self.lo.2);
                if x < 0
                    || y < 0
                    || z < 0
                    || x >= self.dims.0
                    || y >= self.dims.1
                    || z >= self.dims.2
                {
                    return 0..0;
                }
                let c = ((x * self.dims.1 + y) * self.dims.2 + z) as usize;
                (offsets[c], offsets[c + 1])
            }
            Cells::Sparse(map) => match map.get(&k) {
                Some(&range) => range,
                None => return 0..0,
            },
        };
        start as usize..end as usize
    }

    /// All pairs (i < j) accepted by `accept(i, j, distance)`, sorted by (i, j); the grid's cell
    /// side must be at least the largest accepted distance.
    ///
    /// Each pair is examined once: the points of a cell meet the later points of their own cell
    /// and all points of the 13 neighbour cells that come after it in (x, y, z) order. The work
    /// goes cell by cell (the 13 neighbour runs are looked up once per cell, not per point), and
    /// the distance tests run over contiguous runs of the cell-ordered coordinates. Pairs farther
    /// apart than the cell side are dropped before `accept` sees them. The result is sorted by a
    /// counting sort on i and a short insertion sort on j per i, so it does not depend on the
    /// thread count.
    pub fn pairs(
        &self,
        points: &[DVec3],
        accept: impl Fn(usize, usize, f64) -> bool + Sync,
    ) -> Vec<(u32, u32)> {
        /// Cell runs per parallel work unit (at least this many points; cells are never split).
        const CHUNK: usize = 2048;
        const FORWARD: [(i64, i64, i64); 13] = [
            (0, 0, 1),
            (0, 1, -1),
            (0, 1, 0),
            (0, 1, 1),
            (1, -1, -1),
            (1, -1, 0),
            (1, -1, 1),
            (1, 0, -1),
            (1, 0, 0),
            (1, 0, 1),
            (1, 1, -1),
            (1, 1, 0),
            (1, 1, 1),
        ];
        // Points in cell order, so the scans below read memory in runs.
        let sorted: Vec<DVec3> = self
            .entries
            .par_iter()
            .map(|&p| points[p as usize])
            .collect();
        // Runs of equal cells in `entries`: (start, end) of each occupied cell.
        let runs = self.occupied_runs(&sorted);
        // Work units of whole cells, about CHUNK points each.
        let mut units = vec![0usize];
        let mut acc = 0;
        for (k, r) in runs.iter().enumerate() {
            acc += r.1 - r.0;
            if acc >= CHUNK {
                units.push(k + 1);
                acc = 0;
            }
        }
        if *units.last().unwrap() != runs.len() {
            units.push(runs.len());
        }
        let cut2 = self.cell * self.cell;
        let chunks: Vec<Vec<(u32, u32)>> = units
            .par_windows(2)
            .map(|u| {
                let mut out = Vec::new();
                let mut near: Vec<(u32, u32)> = Vec::new();
                let mut others: Vec<std::ops::Range<usize>> = Vec::with_capacity(14);
                for &(start, end) in &runs[u[0]..u[1]] {
                    let k = Self::key(sorted[start], self.cell);
                    others.clear();
                    for d in FORWARD {
                        let r = self.cell_range((k.0 + d.0, k.1 + d.1, k.2 + d.2));
                        if !r.is_empty() {
                            others.push(r);
                        }
                    }
                    // Branch-free tests: every candidate is written, and the count advances
                    // only for those within the cut (about half of them, so a branch would
                    // mispredict often).
                    let own = end - start;
                    let bound = own * (own + others.iter().map(|r| r.len()).sum::<usize>());
                    near.clear();
                    near.resize(bound, (0, 0));
                    let mut count = 0;
                    for e in start..end {
                        let pe = sorted[e];
                        for (f, pf) in sorted[e + 1..end].iter().enumerate() {
                            near[count] = (e as u32, (e + 1 + f) as u32);
                            count += usize::from((*pf - pe).length_squared() < cut2);
                        }
                        for r in &others {
                            for (f, pf) in sorted[r.clone()].iter().enumerate() {
                                near[count] = (e as u32, (r.start + f) as u32);
                                count += usize::from((*pf - pe).length_squared() < cut2);
                            }
                        }
                    }
                    for &(e, f) in &near[..count] {
                        let (a, b) = (
                            self.entries[e as usize] as usize,
                            self.entries[f as usize] as usize,
                        );
                        let (i, j) = (a.min(b), a.max(b));
                        let d = (sorted[f as usize] - sorted[e as usize]).length();
                        if accept(i, j, d) {
                            out.push((i as u32, j as u32));
                        }
                    }
                }
                out
            })
            .collect();
        sort_pairs(chunks, points.len())
    }

    /// (start, end) in `entries` of every occupied cell, in cell order.
    fn occupied_runs(&self, sorted: &[DVec3]) -> Vec<(usize, usize)> {
        match &self.cells {
            Cells::Dense(offsets) => offsets
                .windows(2)
                .filter(|w| w[1] > w[0])
                .map(|w| (w[0] as usize, w[1] as usize))
                .collect(),
            Cells::Sparse(_) => {
                let mut runs = Vec::new();
                let mut start = 0;
                while start < sorted.len() {
                    let k = Self::key(sorted[start], self.cell);
                    let end = self.cell_range(k).end;
                    runs.push((start, end));
                    start = end;
                }
                runs
            }
        }
    }
}

/// `v.floor() as i64` without the libm call (the default x86-64 target has no SSE4.1 `roundsd`).
#[inline]
fn floor_i64(v: f64) -> i64 {
    let t = v as i64;
    t.saturating_sub(i64::from((t as f64) > v))
}

/// Pairs (i < j) from `chunks`, sorted by (i, j): a counting sort on i over `n_points`, then an
/// insertion sort on j within each i (a particle has a handful of pairs).
fn sort_pairs(chunks: Vec<Vec<(u32, u32)>>, n_points: usize) -> Vec<(u32, u32)> {
    let total: usize = chunks.iter().map(Vec::len).sum();
    let mut offsets = vec![0u32; n_points + 1];
    for c in &chunks {
        for &(i, _) in c {
            offsets[i as usize + 1] += 1;
        }
    }
    for k in 0..n_points {
        offsets[k + 1] += offsets[k];
    }
    let mut cursor = offsets.clone();
    let mut out = vec![(0u32, 0u32); total];
    for c in &chunks {
        for &(i, j) in c {
            out[cursor[i as usize] as usize] = (i, j);
            cursor[i as usize] += 1;
        }
    }
    for w in offsets.windows(2) {
        let run = &mut out[w[0] as usize..w[1] as usize];
        for a in 1..run.len() {
            let mut b = a;
            while b > 0 && run[b - 1].1 > run[b].1 {
                run.swap(b - 1, b);
                b -= 1;
            }
        }
    }
    out
}

/// Contact candidates: pairs closer than r_i + r_j + skin, with their incidence lists.
#[derive(Debug, Clone, Default)]
pub struct VerletList {
    /// First particle of each pair.
    pub first: Vec<u32>,
    /// Second particle of each pair (> first).
    pub second: Vec<u32>,
    /// Per-particle incidence over the pairs.
    pub incidence: Incidence,
    /// Positions when the list was built.
    reference: Vec<DVec3>,
    /// Shift of the next staleness test ([`Self::shift`]).
    shift: DVec3,
    skin: f64,
}

impl VerletList {
    /// Builds the list; `exclude(i, j)` removes pairs (e.g. bonded ones) from it.
    pub fn build(
        x: &[DVec3],
        radius: &[f64],
        skin: f64,
        exclude: impl Fn(usize, usize) -> bool + Sync,
    ) -> Self {
        let r_max = radius.iter().copied().fold(0.0, f64::max);
        let grid = CellGrid::new(x, 2.0 * r_max + skin);
        let pairs = grid.pairs(x, |i, j, d| {
            d < radius[i] + radius[j] + skin && !exclude(i, j)
        });
        let (first, second): (Vec<u32>, Vec<u32>) = pairs.into_iter().unzip();
        let incidence = Incidence::build(x.len(), &first, &second);
        Self {
            first,
            second,
            incidence,
            reference: x.to_vec(),
            shift: DVec3::ZERO,
            skin,
        }
    }

    /// Number of candidate pairs.
    pub fn len(&self) -> usize {
        self.first.len()
    }

    /// True when there are no candidate pairs.
    pub fn is_empty(&self) -> bool {
        self.first.is_empty()
    }

    /// True once some pair may have come closer than the build distance minus the skin, with
    /// the shift u that is the centre of the current displacements' bounding box (two passes
    /// over the positions; the time-step loop folds the test into its drift instead, see
    /// [`Self::observe`]).
    pub fn is_stale(&self, x: &[DVec3]) -> bool {
        let survey = |u: DVec3| {
            let parts: Vec<Drift> = x
                .par_chunks(DRIFT_CHUNK)
                .zip(self.reference.par_chunks(DRIFT_CHUNK))
                .map(|(a, b)| {
                    let mut d = Drift::default();
                    for (p, r) in a.iter().zip(b) {
                        d.add(*p - *r, u);
                    }
                    d
                })
                .collect();
            parts.into_iter().fold(Drift::default(), Drift::merge)
        };
        let centre = survey(DVec3::ZERO).centre();
        survey(centre).exceeds(self.skin)
    }

    /// Positions when the list was built.
    pub fn reference(&self) -> &[DVec3] {
        &self.reference
    }

    /// The shift u the next [`Drift`] measures displacements against: the centre of the last
    /// observed displacements' bounding box (zero at a build).
    pub fn shift(&self) -> DVec3 {
        self.shift
    }

    /// Staleness from a [`Drift`] of every particle's displacement since the build, measured
    /// against [`Self::shift`]; keeps the drift's box centre as the next shift. True once some
    /// pair may have come closer than the build distance minus the skin.
    pub fn observe(&mut self, drift: &Drift) -> bool {
        self.shift = drift.centre();
        drift.exceeds(self.skin)
    }
}

/// Particles per partial [`Drift`] in [`VerletList::is_stale`].
const DRIFT_CHUNK: usize = 4096;

/// Displacements d = x - x_ref since a Verlet build, summarised for the staleness test: their
/// bounding box and the two largest |d - u| for a shift u.
///
/// A pair's distance changes by at most |d_i - u| + |d_j - u| for any common shift u, so the
/// list is stale once the two largest add up to more than the skin. The test holds for every
/// u; the centre of the displacements' box makes a rigid translation (the whole sample flying)
/// free, and the time-step loop uses the previous step's centre, which lets it summarise the
/// displacements in the same pass that moves the particles. Partial summaries merge with
/// max/min only, so the result does not depend on how the particles were split.
#[derive(Debug, Clone, Copy)]
pub struct Drift {
    lo: DVec3,
    hi: DVec3,
    /// The two largest |d - u|^2, largest first.
    top: (f64, f64),
}

impl Default for Drift {
    fn default() -> Self {
        Self {
            lo: DVec3::splat(f64::INFINITY),
            hi: DVec3::splat(f64::NEG_INFINITY),
            top: (0.0, 0.0),
        }
    }
}

impl Drift {
    /// Adds one particle's displacement `d`, measured against the shift `u`.
    #[inline]
    pub fn add(&mut self, d: DVec3, u: DVec3) {
        self.lo = self.lo.min(d);
        self.hi = self.hi.max(d);
        self.push_top((d - u).length_squared());
    }

    #[inline]
    fn push_top(&mut self, d2: f64) {
        let t = self.top;
        self.top = if d2 > t.0 {
            (d2, t.0)
        } else {
            (t.0, t.1.max(d2))
        };
    }

    /// The summary of both parts.
    pub fn merge(mut self, o: Drift) -> Drift {
        self.lo = self.lo.min(o.lo);
        self.hi = self.hi.max(o.hi);
        self.push_top(o.top.0);
        self.push_top(o.top.1);
        self
    }

    /// Centre of the displacements' bounding box (zero when there are none).
    fn centre(&self) -> DVec3 {
        if self.lo.x > self.hi.x {
            DVec3::ZERO
        } else {
            0.5 * (self.lo + self.hi)
        }
    }

    /// True when the two largest |d - u| add up to more than `skin`.
    fn exceeds(&self, skin: f64) -> bool {
        self.top.0.sqrt() + self.top.1.sqrt() > skin
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn radius_of(n: usize) -> Vec<f64> {
        vec![0.1; n]
    }

    #[test]
    fn staleness_uses_the_two_largest_relative_displacements() {
        let x: Vec<DVec3> = (0..10).map(|k| DVec3::new(k as f64, 0.0, 0.0)).collect();
        let list = VerletList::build(&x, &radius_of(10), 0.4, |_, _| false);
        let moved = |shifts: &[(usize, DVec3)]| {
            let mut y: Vec<DVec3> = x.iter().map(|p| *p + DVec3::new(0.0, 5.0, 0.0)).collect();
            for &(k, d) in shifts {
                y[k] += d;
            }
            list.is_stale(&y)
        };
        // A rigid translation is free; one particle may use almost the whole skin, since its
        // partner can only have moved as much as the second largest displacement.
        assert!(!moved(&[]));
        assert!(!moved(&[(3, DVec3::new(0.39, 0.0, 0.0))]));
        assert!(!moved(&[(3, DVec3::X * 0.2), (4, -DVec3::X * 0.19)]));
        assert!(moved(&[(3, DVec3::X * 0.2), (4, -DVec3::X * 0.21)]));
    }

    /// The time-step loop's form: one drift per step against the previous step's box centre.
    #[test]
    fn observed_drift_lags_the_shift_by_one_step() {
        let x: Vec<DVec3> = (0..10).map(|k| DVec3::new(k as f64, 0.0, 0.0)).collect();
        let mut list = VerletList::build(&x, &radius_of(10), 0.4, |_, _| false);
        let step = |y: &[DVec3], list: &mut VerletList| {
            let mut d = Drift::default();
            for (p, r) in y.iter().zip(list.reference()) {
                d.add(*p - *r, list.shift());
            }
            list.observe(&d)
        };
        // The sample flies at 0.1 per step: each step's test sees 0.1 per particle against the
        // lagged shift (0.1 + 0.1 < 0.4), so flying for 50 steps never makes the list stale.
        let mut y = x.clone();
        for _ in 0..50 {
            y.iter_mut().for_each(|p| p.y += 0.1);
            assert!(!step(&y, &mut list));
        }
        assert!((list.shift().y - 5.0).abs() < 1e-12);
        // Two particles approaching by 0.45 on top of the flight: stale (their |d - u| are
        // |(0.25, 0.1)| + |(0.2, 0.1)| = 0.49 > 0.4 with the lag); by 0.2, not.
        y.iter_mut().for_each(|p| p.y += 0.1);
        let mut close = y.clone();
        close[3].x += 0.1;
        close[4].x -= 0.1;
        assert!(!step(&close, &mut list.clone()));
        y[3].x += 0.25;
        y[4].x -= 0.2;
        assert!(step(&y, &mut list));
    }

    #[test]
    fn pairs_match_brute_force() {
        let mut pts = Vec::new();
        let mut s = 12345u64;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..2000 {
            pts.push(DVec3::new(rnd(), rnd(), rnd()) * 10.0 - 5.0);
        }
        let cut = 0.7;
        let grid = CellGrid::new(&pts, cut);
        let got = grid.pairs(&pts, |_, _, d| d < cut);
        // A far outlier makes the bounding box huge: the sparse layout must agree.
        let mut sparse_pts = pts.clone();
        sparse_pts.push(DVec3::splat(1e4));
        let sparse = CellGrid::new(&sparse_pts, cut);
        assert!(matches!(sparse.cells, Cells::Sparse(_)));
        assert!(matches!(grid.cells, Cells::Dense(_)));
        assert_eq!(sparse.pairs(&sparse_pts, |_, _, d| d < cut), got);
        let mut want = Vec::new();
        for i in 0..pts.len() {
            for j in i + 1..pts.len() {
                if (pts[j] - pts[i]).length() < cut {
                    want.push((i as u32, j as u32));
                }
            }
        }
        assert_eq!(got, want);
    }
}
