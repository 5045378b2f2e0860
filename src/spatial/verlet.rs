//! The Verlet list of contact candidates and the displacement summary that says when it is
//! stale.

use glam::DVec3;
use rayon::prelude::*;

use super::cells::CellGrid;
use super::incidence::Incidence;
use super::neighborhood::Neighborhood;
use crate::isa::Isa;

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
    /// Per particle: 0 for an ordinary particle, or the clearance c > 0 of a free one
    /// ([`Self::build_with_clearance`]), rounded down.
    clearance: Vec<f32>,
    /// Shift of the next staleness test ([`Self::shift`]).
    shift: DVec3,
    skin: f64,
}

impl VerletList {
    /// Builds the list, with the pair search on the lane path `isa`; `exclude(i, j)` removes
    /// pairs (e.g. bonded ones) from it. Every
    /// particle is ordinary: the list is stale once the two largest displacements add up to
    /// the skin.
    pub fn build(
        x: &[DVec3],
        radius: &[f64],
        skin: f64,
        exclude: impl Fn(usize, usize) -> bool + Sync,
        isa: Isa,
    ) -> Self {
        Self::build_with_clearance(x, radius, skin, exclude, |_| false, isa)
    }

    /// Builds the list as [`Self::build`] does, and makes every particle p for which `loose(p)`
    /// holds *free* (the caller's guess that p may fly off alone, for example a particle with
    /// few intact bonds): p's list also gets every pair closer than [`FREE_SKINS`] skins, and
    /// p is given its clearance, the least gap to any particle it is neither listed nor
    /// excluded with, searched up to [`CLEARANCE_SHELLS`] cells away (at least `FREE_SKINS`
    /// skins). A free particle leaves the ordinary test and is held to its own clearance
    /// instead ([`Drift`]), so an ejected element, or a spray of them flying side by side,
    /// does not force a rebuild every time one crosses the skin.
    pub fn build_with_clearance(
        x: &[DVec3],
        radius: &[f64],
        skin: f64,
        exclude: impl Fn(usize, usize) -> bool + Sync,
        loose: impl Fn(usize) -> bool + Sync,
        isa: Isa,
    ) -> Self {
        let r_max = radius.iter().copied().fold(0.0, f64::max);
        let grid = CellGrid::new(x, 2.0 * r_max + skin);
        let mut pairs = grid.pairs_with(
            x,
            |i, j, d| d < radius[i] + radius[j] + skin && !exclude(i, j),
            isa,
        );
        let loose: Vec<u32> = (0..x.len() as u32)
            .into_par_iter()
            .with_min_len(DRIFT_CHUNK)
            .filter(|&p| loose(p as usize))
            .collect();
        let found: Vec<Option<Neighborhood>> = loose
            .par_iter()
            .map(|&p| {
                let p = p as usize;
                let band = (skin, FREE_SKINS * skin);
                let skip = |q: usize| exclude(p.min(q), p.max(q));
                grid.neighborhood(
                    x,
                    radius,
                    p,
                    r_max,
                    CLEARANCE_SHELLS,
                    band,
                    FREE_COMPANIONS,
                    skip,
                )
            })
            .collect();
        let mut clearance = vec![0.0f32; x.len()];
        let mut extra = Vec::new();
        for (&p, n) in loose.iter().zip(&found) {
            // A crowded particle stays ordinary, and its pairs in the band stay out of the list,
            // as the ordinary rule allows. The search's reach, 3 cells of 2 r_max + skin, makes
            // every clearance at least 3 skins; the check keeps the proof's 2 explicit.
            let Some(n) = n else { continue };
            let c = round_down(n.clearance);
            if f64::from(c) >= FREE_CLEARANCE * skin {
                clearance[p as usize] = c;
                extra.extend(n.between.iter().map(|&q| (p.min(q), p.max(q))));
            }
        }
        if !extra.is_empty() {
            extra.sort_unstable();
            extra.dedup();
            pairs = merge_sorted(&pairs, &extra);
        }
        let (first, second): (Vec<u32>, Vec<u32>) = pairs.into_iter().unzip();
        let incidence = Incidence::build(x.len(), &first, &second);
        Self {
            first,
            second,
            incidence,
            reference: x.to_vec(),
            clearance,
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
                .zip(self.clearance.par_chunks(DRIFT_CHUNK))
                .map(|((a, b), c)| {
                    let mut d = Drift::default();
                    for ((p, r), c) in a.iter().zip(b).zip(c) {
                        d.add(*p - *r, u, *c);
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

    /// Per particle, the clearance of a free particle or 0 for an ordinary one (the third
    /// argument of [`Drift::add`]).
    pub fn clearance(&self) -> &[f32] {
        &self.clearance
    }

    /// Number of free particles.
    pub fn free_count(&self) -> usize {
        self.clearance.iter().filter(|&&c| c > 0.0).count()
    }

    /// The shift u the next [`Drift`] measures displacements against: the centre of the last
    /// observed displacements' bounding box (zero at a build).
    pub fn shift(&self) -> DVec3 {
        self.shift
    }

    /// Staleness from a [`Drift`] of every particle's displacement since the build, measured
    /// against [`Self::shift`]; keeps the drift's box centre as the next shift. True once some
    /// pair may have come closer than the build distance minus the skin, less `reserve` (m):
    /// the share of the skin that radii may grow into, by at most `reserve` per pair.
    pub fn observe(&mut self, drift: &Drift, reserve: f64) -> bool {
        self.shift = drift.centre();
        drift.exceeds(self.skin - reserve) || drift.free > -reserve
    }
}

/// Particles per partial [`Drift`] in [`VerletList::is_stale`].
pub(super) const DRIFT_CHUNK: usize = 4096;

/// Cells searched around a free particle for its clearance: 3 shells reach at least 3 cell
/// sides, 8 skins with the default skin of 0.4 diameters.
pub const CLEARANCE_SHELLS: i64 = 3;

/// A free particle's list holds every pair closer than this many skins, so its clearance is at
/// least that: it may move half of it before the list is stale.
pub const FREE_SKINS: f64 = 3.0;

/// A loose particle with more than this many particles (not excluded, not already listed)
/// closer than [`FREE_SKINS`] skins is crowded and stays ordinary: it lies on a fragment, not
/// in a spray, and listing its pairs would cost more than the rebuilds it saves.
pub const FREE_COMPANIONS: usize = 3;

/// The least clearance of a free particle, in skins, that [`Drift`]'s proof needs.
pub(super) const FREE_CLEARANCE: f64 = 2.0;

/// The union of two sorted lists of distinct pairs with none in common, sorted.
pub(super) fn merge_sorted(a: &[(u32, u32)], b: &[(u32, u32)]) -> Vec<(u32, u32)> {
    let mut out = Vec::with_capacity(a.len() + b.len());
    let (mut i, mut j) = (0, 0);
    while i < a.len() && j < b.len() {
        if a[i] < b[j] {
            out.push(a[i]);
            i += 1;
        } else {
            out.push(b[j]);
            j += 1;
        }
    }
    out.extend_from_slice(&a[i..]);
    out.extend_from_slice(&b[j..]);
    out
}

/// The largest f32 not above `c` (> 0, finite): a clearance may only shrink when stored.
pub(super) fn round_down(c: f64) -> f32 {
    let r = c as f32;
    if f64::from(r) > c { r.next_down() } else { r }
}

/// Displacements d = x - x_ref since a Verlet build, summarised for the staleness test: their
/// bounding box, the two largest |d - u| of the ordinary particles for a shift u, and the
/// largest 2 |d - u| - c of the free ones.
///
/// A pair's distance changes by at most a_i + a_j, a = |d - u|, for any common shift u; a pair
/// missing from the list is stale once a_i + a_j reaches its gap at the build. Two rules cover
/// every such pair:
/// - two ordinary particles: their gap was at least the skin, so the list is stale once the
///   two largest ordinary a add up to more than the skin;
/// - a pair missing from the list with a free particle F, whose clearance c_F is at least two
///   skins (every such gap from F was at least c_F): the list is stale once some 2 a_F exceeds its c_F. Until then, with q
///   the pair's other end, a_F + a_q <= c_F: if q moved less than F, a_F + a_q <= 2 a_F; if q
///   is free and moved more, 2 a_q <= c_q and the gap was also at least c_q; if q is ordinary,
///   a_q <= skin (else the first rule fired), so a_F + a_q <= c_F / 2 + skin <= c_F.
///
/// The test holds for every u; the centre of the displacements' box makes a rigid translation
/// (the whole sample flying) free, and the time-step loop uses the previous step's centre,
/// which lets it summarise the displacements in the same pass that moves the particles.
/// Partial summaries merge with max/min only, so the result does not depend on how the
/// particles were split.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drift {
    lo: DVec3,
    hi: DVec3,
    /// The two largest |d - u|^2 of the ordinary particles, largest first.
    top: (f64, f64),
    /// max over free particles of 2 a_F - c_F.
    free: f64,
}

impl Default for Drift {
    fn default() -> Self {
        Self {
            lo: DVec3::splat(f64::INFINITY),
            hi: DVec3::splat(f64::NEG_INFINITY),
            top: (0.0, 0.0),
            free: f64::NEG_INFINITY,
        }
    }
}

impl Drift {
    /// Adds one particle's displacement `d`, measured against the shift `u`; `clearance` is
    /// the particle's entry in [`VerletList::clearance`] (0 for an ordinary particle).
    #[inline]
    pub fn add(&mut self, d: DVec3, u: DVec3, clearance: f32) {
        self.lo = self.lo.min(d);
        self.hi = self.hi.max(d);
        let a2 = (d - u).length_squared();
        if clearance > 0.0 {
            self.free = self.free.max(2.0 * a2.sqrt() - f64::from(clearance));
        } else {
            self.push_top(a2);
        }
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

    /// The summary of displacements whose box is `lo..hi`, whose two largest ordinary
    /// |d - u|^2 are `top` (largest first) and whose largest free 2 |d - u| - c is `free`
    /// (summaries kept elsewhere, such as per SIMD lane, merged with [`Self::merge`]).
    pub fn from_parts(lo: DVec3, hi: DVec3, top: (f64, f64), free: f64) -> Self {
        Self { lo, hi, top, free }
    }

    /// The summary of both parts.
    pub fn merge(mut self, o: Drift) -> Drift {
        self.lo = self.lo.min(o.lo);
        self.hi = self.hi.max(o.hi);
        self.push_top(o.top.0);
        self.push_top(o.top.1);
        self.free = self.free.max(o.free);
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

    /// True when every particle's displacement stays within `reach` (m) along each axis (an
    /// infinite one fails it; a NaN one is ignored by the min and max, and left to the energy
    /// check of the run).
    pub fn within(&self, reach: f64) -> bool {
        self.lo.x > self.hi.x || (self.lo.min_element() >= -reach && self.hi.max_element() <= reach)
    }

    /// True when some pair missing from the list may have closed its gap: the two largest
    /// ordinary |d - u| add up to more than `skin`, or a free particle has moved more than
    /// half its clearance.
    pub(super) fn exceeds(&self, skin: f64) -> bool {
        self.top.0.sqrt() + self.top.1.sqrt() > skin || self.free > 0.0
    }
}
