//! The uniform cell grid: points binned by cell, and the pairs within a cell side.

use glam::DVec3;
use rayon::prelude::*;
use rustc_hash::FxHashMap;

use super::near_scan::{CellRuns, NearScan};
use crate::isa::Isa;

/// A uniform grid of cubic cells holding particle indices, sorted by cell.
///
/// Points are ordered by cell, cells in lexicographic (x, y, z) order, and a cell's points in
/// ascending index order. The occupied cells are listed in that order with their runs, which
/// is all [`Self::pairs`] needs. Single cells are looked up ([`Self::neighborhood`]) in a
/// dense array of cells over the bounding box for compact clouds, or in a hash map of the
/// occupied cells for sparse ones (fragments flying apart, more than
/// [`DENSE_CELLS_PER_POINT`] cells per point), behind a bitmap of the occupied cells that
/// skips the empty ones a word at a time.
#[derive(Debug, Clone)]
pub struct CellGrid {
    pub(super) cell: f64,
    pub(super) lo: (i64, i64, i64),
    pub(super) dims: (i64, i64, i64),
    /// Points ordered by cell.
    pub(super) entries: Vec<u32>,
    /// Occupied cells in order, and where their runs of `entries` start.
    pub(super) occupied: Occupied,
    pub(super) cells: Cells,
}

/// The occupied cells of a [`CellGrid`], in lexicographic order.
#[derive(Debug, Clone, Default)]
pub(super) struct Occupied {
    /// Cell coordinates.
    pub(super) key: Vec<(i64, i64, i64)>,
    /// Start of each cell's run in `entries`, and one extra at the end.
    pub(super) start: Vec<u32>,
}

impl Occupied {
    /// The cells' runs in `entries`, with their keys, from the keys of the points in cell
    /// order.
    pub(super) fn from_sorted(sorted_keys: impl Iterator<Item = (i64, i64, i64)>) -> Self {
        let mut occ = Self::default();
        let mut n = 0u32;
        for k in sorted_keys {
            if occ.key.last() != Some(&k) {
                occ.key.push(k);
                occ.start.push(n);
            }
            n += 1;
        }
        occ.start.push(n);
        occ
    }

    pub(super) fn len(&self) -> usize {
        self.key.len()
    }

    /// Positions in `entries` of the points in occupied cells `a..b`.
    pub(super) fn points(&self, a: usize, b: usize) -> std::ops::Range<usize> {
        self.start[a] as usize..self.start[b] as usize
    }
}

#[derive(Debug, Clone)]
pub(super) enum Cells {
    /// Start of each cell's run in `entries` (one extra at the end).
    Dense(Vec<u32>),
    /// Occupied cells: (start, end) of their run, and a bitmap of them over the bounding box
    /// (empty when the box has more than [`BITMAP_CELLS_PER_POINT`] cells per point).
    Sparse {
        map: FxHashMap<(i64, i64, i64), (u32, u32)>,
        bits: Vec<u64>,
    },
}

/// Above this many bounding-box cells per point the grid is stored sparse.
pub const DENSE_CELLS_PER_POINT: i64 = 8;

/// Up to this many bounding-box cells per point, a sparse grid also keeps a bitmap of its
/// occupied cells (at most 32 bytes per point), so that looking up an empty cell, which
/// most lookups in a sparse box are, costs one bit test instead of a hash probe.
pub(super) const BITMAP_CELLS_PER_POINT: i64 = 256;

/// Bits per axis of the packed cell keys a sparse grid sorts by.
pub(super) const KEY_BITS: u32 = 21;

impl CellGrid {
    /// Bins `points` into cells of side `cell` (m, > 0).
    pub fn new(points: &[DVec3], cell: f64) -> Self {
        // In parallel (units of at least 4,096 points): serial binning is a tenth of a
        // paper-size rebuild (docs/performance.md, "The rebuild").
        let keys: Vec<(i64, i64, i64)> = points
            .par_iter()
            .with_min_len(4096)
            .map(|p| Self::key(*p, cell))
            .collect();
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
        let span = |a: i64, b: i64| b.saturating_sub(a).saturating_add(1);
        let dims = (span(lo.0, hi.0), span(lo.1, hi.1), span(lo.2, hi.2));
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
            let occupied = Occupied::from_sorted(entries.iter().map(|&p| keys[p as usize]));
            Self {
                cell,
                lo,
                dims,
                entries,
                occupied,
                cells: Cells::Dense(offsets),
            }
        } else {
            // Sorted by (cell, index), in parallel; the pairs are distinct, so the order is
            // unique. Keys pack into 63 bits unless the box spans more than 2^21 cells (1.5 km
            // with the default cells), when they are compared as tuples.
            let fits = [dims.0, dims.1, dims.2].iter().all(|&d| d < 1 << KEY_BITS);
            let entries: Vec<u32> = if fits {
                let pack = |k: (i64, i64, i64)| {
                    let (x, y, z) = (
                        (k.0 - lo.0) as u64,
                        (k.1 - lo.1) as u64,
                        (k.2 - lo.2) as u64,
                    );
                    (x << (2 * KEY_BITS)) | (y << KEY_BITS) | z
                };
                let mut order: Vec<(u64, u32)> = keys
                    .par_iter()
                    .with_min_len(4096)
                    .enumerate()
                    .map(|(p, k)| (pack(*k), p as u32))
                    .collect();
                order.par_sort_unstable();
                order.into_iter().map(|(_, p)| p).collect()
            } else {
                let mut order: Vec<u32> = (0..points.len() as u32).collect();
                order.par_sort_unstable_by_key(|&p| (keys[p as usize], p));
                order
            };
            let occupied = Occupied::from_sorted(entries.iter().map(|&p| keys[p as usize]));
            let map = occupied
                .key
                .iter()
                .zip(occupied.start.windows(2))
                .map(|(&k, w)| (k, (w[0], w[1])))
                .collect();
            let mut bits = Vec::new();
            if n_cells <= BITMAP_CELLS_PER_POINT * points.len() as i64 + 1024 {
                bits = vec![0u64; (n_cells as usize).div_ceil(64)];
                for &k in &occupied.key {
                    let c = linear(k);
                    bits[c / 64] |= 1 << (c % 64);
                }
            }
            Self {
                cell,
                lo,
                dims,
                entries,
                occupied,
                cells: Cells::Sparse { map, bits },
            }
        }
    }

    #[inline]
    pub(super) fn key(p: DVec3, cell: f64) -> (i64, i64, i64) {
        let c = p / cell;
        (floor_i64(c.x), floor_i64(c.y), floor_i64(c.z))
    }

    /// Index of cell `k` in the bounding box, `None` outside it.
    #[inline]
    pub(super) fn linear(&self, k: (i64, i64, i64)) -> Option<usize> {
        let (x, y, z) = (k.0 - self.lo.0, k.1 - self.lo.1, k.2 - self.lo.2);
        let inside = (0..self.dims.0).contains(&x)
            && (0..self.dims.1).contains(&y)
            && (0..self.dims.2).contains(&z);
        inside.then(|| ((x * self.dims.1 + y) * self.dims.2 + z) as usize)
    }

    /// Positions in `entries` of the points binned in cell `k`.
    #[inline]
    pub(super) fn cell_range(&self, k: (i64, i64, i64)) -> std::ops::Range<usize> {
        let (start, end) = match &self.cells {
            Cells::Dense(offsets) => match self.linear(k) {
                Some(c) => (offsets[c], offsets[c + 1]),
                None => return 0..0,
            },
            Cells::Sparse { map, .. } => match map.get(&k) {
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
    /// and all points of the 13 neighbor cells that come after it in (x, y, z) order. Those
    /// are the next cell of its z row and three cells (z - 1 to z + 1) of each of the rows
    /// (x, y + 1), (x + 1, y - 1), (x + 1, y) and (x + 1, y + 1); in the cell order each such
    /// run of three is one run of points. The work goes over the occupied cells in order, and
    /// each row's run is found by a cursor that only moves forward, so no cell is looked up
    /// and an empty box costs nothing, dense or sparse. The distance tests run over contiguous
    /// runs of the cell-ordered coordinates, four at a time in AVX2 vectors ([`NearScan`]).
    /// Pairs farther apart than the cell side are dropped before `accept` sees them. The result
    /// is sorted by a counting sort on i and a short insertion sort on j per i, so it does not
    /// depend on the thread count.
    pub fn pairs(
        &self,
        points: &[DVec3],
        accept: impl Fn(usize, usize, f64) -> bool + Sync,
    ) -> Vec<(u32, u32)> {
        self.pairs_with(points, accept, Isa::detect())
    }

    /// [`Self::pairs`], with the distance tests in AVX2 vectors where `isa` has AVX2, else one
    /// candidate at a time (the same tests, so the same pairs).
    pub fn pairs_with(
        &self,
        points: &[DVec3],
        accept: impl Fn(usize, usize, f64) -> bool + Sync,
        isa: Isa,
    ) -> Vec<(u32, u32)> {
        /// Occupied cells per parallel work unit (at least this many points; cells are never
        /// split).
        const CHUNK: usize = 2048;
        /// The (dx, dy) of the forward rows whose cells z - 1..=z + 1 are searched.
        const ROWS: [(i64, i64); 4] = [(0, 1), (1, -1), (1, 0), (1, 1)];
        // Points in cell order, so the scans below read memory in runs.
        let sorted: Vec<DVec3> = self
            .entries
            .par_iter()
            .map(|&p| points[p as usize])
            .collect();
        let scan = NearScan::new(&sorted, self.cell * self.cell, isa);
        let occ = &self.occupied;
        // Work units of whole cells, about CHUNK points each.
        let mut units = vec![0usize];
        let mut acc = 0;
        for c in 0..occ.len() {
            acc += occ.points(c, c + 1).len();
            if acc >= CHUNK {
                units.push(c + 1);
                acc = 0;
            }
        }
        if *units.last().unwrap() != occ.len() {
            units.push(occ.len());
        }
        let row_key = |k: (i64, i64, i64), (dx, dy): (i64, i64), dz: i64| {
            (
                k.0.saturating_add(dx),
                k.1.saturating_add(dy),
                k.2.saturating_add(dz),
            )
        };
        let chunks: Vec<Vec<(u32, u32)>> = units
            .par_windows(2)
            .map(|u| {
                let mut out = Vec::new();
                let mut near: Vec<[u32; 2]> = Vec::new();
                let mut others: Vec<std::ops::Range<usize>> = Vec::with_capacity(ROWS.len());
                // Per row, the first occupied cell at or after the current cell's z - 1 in
                // that row, and the first one past its z + 1. Cells come in increasing order,
                // and so do both bounds, so the cursors only move forward.
                let k0 = occ.key[u[0]];
                let mut from = ROWS.map(|r| occ.key.partition_point(|&q| q < row_key(k0, r, -1)));
                let mut to = from;
                for c in u[0]..u[1] {
                    let k = occ.key[c];
                    others.clear();
                    for (r, &row) in ROWS.iter().enumerate() {
                        let (lo, hi) = (row_key(k, row, -1), row_key(k, row, 1));
                        while from[r] < occ.len() && occ.key[from[r]] < lo {
                            from[r] += 1;
                        }
                        to[r] = to[r].max(from[r]);
                        while to[r] < occ.len() && occ.key[to[r]] <= hi {
                            to[r] += 1;
                        }
                        if to[r] > from[r] {
                            others.push(occ.points(from[r], to[r]));
                        }
                    }
                    let own = occ.points(c, c + 1);
                    // The own cell's later points and, when it is occupied, the next cell of
                    // the row, which follows it in `entries`.
                    let next = c + 1 < occ.len() && occ.key[c + 1] == row_key(k, (0, 0), 1);
                    let tail_end = if next {
                        occ.points(c + 1, c + 2).end
                    } else {
                        own.end
                    };
                    let runs = CellRuns {
                        own,
                        tail_end,
                        others: &others,
                    };
                    scan.cell(&runs, &mut near);
                    for &[e, f] in &near {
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
}

/// `v.floor() as i64` without the libm call (the default x86-64 target has no SSE4.1 `roundsd`).
#[inline]
pub(super) fn floor_i64(v: f64) -> i64 {
    let t = v as i64;
    t.saturating_sub(i64::from((t as f64) > v))
}

/// Pairs (i < j) from `chunks`, sorted by (i, j): a counting sort on i over `n_points`, then an
/// insertion sort on j within each i (a particle has a handful of pairs).
pub(super) fn sort_pairs(chunks: Vec<Vec<(u32, u32)>>, n_points: usize) -> Vec<(u32, u32)> {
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
