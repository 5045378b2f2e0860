//! Neighbour search: a uniform cell grid, and the Verlet list of contact candidates built on it.
//!
//! Cells have the side of the largest interaction range, so every pair within range lies in
//! the same or an adjacent cell (27 cells), and the search is O(N). The Verlet list holds all
//! pairs (i < j) closer than r_i + r_j + skin; it stays valid until some particle has moved
//! more than skin / 2 since it was built. Lists are assembled in particle order, so they do not
//! depend on the thread count.

use glam::DVec3;
use rayon::prelude::*;
use rustc_hash::FxHashMap;

use super::incidence::Incidence;

/// A uniform grid of cubic cells holding particle indices.
#[derive(Debug, Clone)]
pub struct CellGrid {
    cell: f64,
    cells: FxHashMap<(i64, i64, i64), Vec<u32>>,
}

impl CellGrid {
    /// Bins `points` into cells of side `cell` (m, > 0).
    pub fn new(points: &[DVec3], cell: f64) -> Self {
        let mut cells: FxHashMap<(i64, i64, i64), Vec<u32>> = FxHashMap::default();
        for (k, p) in points.iter().enumerate() {
            cells.entry(Self::key(*p, cell)).or_default().push(k as u32);
        }
        Self { cell, cells }
    }

    fn key(p: DVec3, cell: f64) -> (i64, i64, i64) {
        let c = (p / cell).floor();
        (c.x as i64, c.y as i64, c.z as i64)
    }

    /// Calls `visit(j)` for every binned point in the 27 cells around `p`, cells in a fixed order.
    pub fn for_each_near(&self, p: DVec3, mut visit: impl FnMut(u32)) {
        let (cx, cy, cz) = Self::key(p, self.cell);
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    if let Some(list) = self.cells.get(&(cx + dx, cy + dy, cz + dz)) {
                        list.iter().for_each(|&j| visit(j));
                    }
                }
            }
        }
    }

    /// All pairs (i < j) accepted by `accept(i, j, distance)`, sorted by (i, j); the grid's cell
    /// side must be at least the largest accepted distance.
    pub fn pairs(
        &self,
        points: &[DVec3],
        accept: impl Fn(usize, usize, f64) -> bool + Sync,
    ) -> Vec<(u32, u32)> {
        const CHUNK: usize = 1024;
        let chunks: Vec<Vec<(u32, u32)>> = (0..points.len().div_ceil(CHUNK))
            .into_par_iter()
            .map(|c| {
                let mut out = Vec::new();
                let mut near = Vec::new();
                for i in c * CHUNK..((c + 1) * CHUNK).min(points.len()) {
                    near.clear();
                    self.for_each_near(points[i], |j| {
                        let j = j as usize;
                        if j > i {
                            let d = (points[j] - points[i]).length();
                            if accept(i, j, d) {
                                near.push(j as u32);
                            }
                        }
                    });
                    near.sort_unstable();
                    out.extend(near.iter().map(|&j| (i as u32, j)));
                }
                out
            })
            .collect();
        chunks.concat()
    }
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
        let pairs = grid.pairs(x, |i, j, d| d < radius[i] + radius[j] + skin && !exclude(i, j));
        let (first, second): (Vec<u32>, Vec<u32>) = pairs.into_iter().unzip();
        let incidence = Incidence::build(x.len(), &first, &second);
        Self {
            first,
            second,
            incidence,
            reference: x.to_vec(),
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

    /// True once some pair may have come closer than the build distance minus the skin.
    ///
    /// A pair's distance changes by at most |dx_i - u| + |dx_j - u| for any common shift u, so
    /// the list is stale once max |dx_i - u| > skin / 2; u is the centre of the displacements'
    /// bounding box, which makes a rigid translation (the whole sample flying) free.
    pub fn is_stale(&self, x: &[DVec3]) -> bool {
        let (lo, hi) = x
            .par_iter()
            .zip(&self.reference)
            .map(|(a, b)| {
                let d = *a - *b;
                (d, d)
            })
            .reduce(
                || (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
                |a, b| (a.0.min(b.0), a.1.max(b.1)),
            );
        let u = 0.5 * (lo + hi);
        let limit2 = 0.25 * self.skin * self.skin;
        x.par_iter()
            .zip(&self.reference)
            .any(|(a, b)| (*a - *b - u).length_squared() > limit2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pairs_match_brute_force() {
        let mut pts = Vec::new();
        let mut s = 12345u64;
        let mut rnd = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..2000 {
            pts.push(DVec3::new(rnd(), rnd(), rnd()) * 10.0 - 5.0);
        }
        let cut = 0.7;
        let grid = CellGrid::new(&pts, cut);
        let got = grid.pairs(&pts, |_, _, d| d < cut);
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
