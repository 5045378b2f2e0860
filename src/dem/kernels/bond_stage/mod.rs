//! Stage 3 kernel: every bond slot, four or eight at a time in SIMD lanes.
//!
//! A slot holds an intact bond or a bond broken since the last compaction. For an intact
//! bond the kernel evaluates the beam law ([`crate::dem::laws::beam`]) with its breaking rule and, when the
//! two particles overlap, their Hertz contact ([`crate::dem::laws::hertz`]); pairs that have a bond slot
//! are left out of the Verlet list, so their contact is computed here, from the chord the beam
//! needs anyway. A broken slot exerts only the contact until a neighbor rebuild compacts it out
//! and its pair, if still close, joins the Verlet list. The laws are the generic ones of their
//! own modules evaluated in lanes. The lane paths (AVX-512, AVX2 with FMA, portable) give
//! the same bits; they agree with the scalar evaluation to rounding, since only the packs fuse
//! multiply-adds ([`crate::dem::kernels::lanes`]).
//!
//! Slots are sorted by their first particle i, and a chunk of slots holds every slot of the
//! particles it owns as first end ([`chunk_bounds`]). The kernel sums each slot's shares in
//! slot order into one 64-byte row per particle ([`Row`]), where a [`BondLayout`] allows:
//!
//! - **Rows** (the layout of samples numbered layer by layer, as the generators number them):
//!   a chunk's rows cover every end of its slots, so both ends' shares (first end: force -F_j,
//!   torque T_i; second end: F_j, T_j) are summed in them; the gather adds the rows of the
//!   chunks that cover a particle, in chunk order. Nothing per slot goes to memory: against a
//!   buffer entry per slot this saves its write (with the read for ownership) and the
//!   gather's scattered read, 144 of the about 320 bytes a bond-step moved.
//! - **Buffer** (where the second ends lie too far from the first for rows to pay, as in a
//!   sample numbered at random): the first ends' sums go to the owned particles and each
//!   slot's second-end share to its buffer entry ([`EndForce`]), which the gather reads
//!   through [`crate::dem::kernels::incidence::SecondEnds`].
//!
//! Either way every particle's sum has one fixed order, whatever the thread count.

use glam::{DQuat, DVec3};

use crate::dem::kernels::contact_stage::lane_contact;
use crate::dem::kernels::incidence::{EndForce, prefetch_line};
use crate::dem::kernels::lanes::{F4, Lanes, Row, V3, flat3, flat4, quat, vec3};
use crate::dem::laws::beam::{
    BeamFrames, BreakMode, BreakingAngle, RuleAngles, beam_law, breaking_rule, surely_intact,
};
use crate::dem::laws::hertz::ContactCoefficients;
use crate::dem::state::{Bonds, Particles, bond_normal};
use crate::isa::Isa;
#[cfg(target_arch = "x86_64")]
use crate::isa::Level;
use crate::params::Params;

/// How many slots ahead the kernel prefetches its second ends' particle data (x, q, v, w):
/// a few percent off the one-thread step; farther ahead gains nothing (docs/performance.md,
/// "Stage 3").
const PREFETCH_SLOTS: usize = 16;

mod group;
mod lane_sums;
mod layout;

#[cfg(test)]
mod tests;

pub(in crate::dem::kernels) use lane_sums::{LaneSums, end_offsets};
use lane_sums::{any_set, at, lane, rotate_pair};
pub use layout::{BondLayout, BondRows, RowCursor, chunk_bounds};

/// Where a chunk puts its shares.
pub enum Sums<'s> {
    /// Each slot's second-end share into `out` (one entry per slot of the chunk), the
    /// first-end sums into the owned particles.
    Buffer {
        /// The chunk's slots' entries.
        out: &'s mut [EndForce],
        /// The owned particles.
        owned: Owned<'s>,
    },
    /// Both ends' shares summed into `rows[p - first]` for particle p (force, then torque),
    /// which must cover every end of the chunk's slots; the kernel zeroes them first.
    Rows {
        /// The particle of `rows[0]`.
        first: usize,
        /// The rows.
        rows: &'s mut [Row],
    },
}

/// What the kernel reads.
pub struct BondStage<'a> {
    /// Particle centres.
    pub x: &'a [DVec3],
    /// Half-step velocities.
    pub v: &'a [DVec3],
    /// Half-step angular velocities.
    pub w: &'a [DVec3],
    /// Orientations (body to world).
    pub q: &'a [DQuat],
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
    /// The breaking rule's angle.
    pub angle: BreakingAngle,
    /// Time step (0 when priming the forces): weights the half-step release of broken bonds.
    pub dt: f64,
    /// Also sum the energy of the bonds intact after the stage ([`ChunkResult::bond_energy`];
    /// off by default: that kernel issues 2.3% more instructions, `kernel_bench 2.5 50 energy`).
    pub sum_energy: bool,
    /// The lane path.
    pub isa: Isa,
}

/// The particles a chunk owns as first ends, and where their summed shares go.
pub struct Owned<'s> {
    /// The first owned particle.
    pub first: usize,
    /// Force on each owned particle from the chunk's slots, N (one entry per owned particle).
    pub force: &'s mut [DVec3],
    /// Torque on each owned particle from the chunk's slots, N m.
    pub torque: &'s mut [DVec3],
}

/// The sums of a chunk, added in slot order into one [`Row`] per particle (force, then
/// torque), which starts at zero: the first ends', and in the rows layout the second ends'
/// too; in the buffer layout they are written to the owned particles at the end.
/// A first end's subtractions follow each other (its slots are consecutive), so its row
/// stays in the first-level cache; a second end's row lies at most a layer of the sample
/// ahead, in the second-level cache; no branch or call breaks the kernel's flow. A slot
/// subtracts (F_j, -T_i) from its first end's row and (-F_j, -T_j) from its second end's, as
/// x - (-y) is x + y bit for bit.
///
/// Both other forms measured slower: a running sum in registers with a branch and a store at
/// each new particle spills every vector register at the call, and a branch-free running sum
/// stored at every slot does a store per slot (docs/performance.md, "The rows' sums in
/// registers").
struct EndSums<'s> {
    first: usize,
    rows: &'s mut [Row],
}

thread_local! {
    /// Each worker's rows for [`EndSums`] in the buffer layout, grown to the largest chunk it
    /// has run: 64 bytes per particle the chunk owns (about 90 for 512 slots of an hcp sample).
    static ROWS: std::cell::RefCell<Vec<Row>> = const { std::cell::RefCell::new(Vec::new()) };
}

impl<'s> EndSums<'s> {
    /// Subtracts a group's `a` and `b` (lane `l`'s from particle `p[l]`'s row), for lanes
    /// `0..valid`, in lane order: a first end's share is (F_j, -T_i), a second end's
    /// (-F_j, -T_j), as x - (-y) is x + y bit for bit.
    ///
    /// Callers ensure every `p[l]` has a row: `chunk` asserts that every end of its slots
    /// (every first end, in the buffer layout) lies in the rows' range.
    #[inline(always)]
    fn sub<L: Lanes>(&mut self, p: L::Arr<usize>, a: V3<L>, b: V3<L>, valid: usize) {
        let at = L::lanes(|l| p[l] - self.first);
        debug_assert!((0..valid).all(|l| at[l] < self.rows.len()));
        // SAFETY: at[l] < rows.len() for l < valid, see above; valid <= L::N.
        unsafe { L::sub_rows(a, b, self.rows, at, valid) };
    }

    /// Writes the sums to the owned particles.
    fn finish(self, owned: Owned) {
        for ((row, f), t) in self.rows.iter().zip(owned.force).zip(owned.torque) {
            let r = &row.0;
            *f = DVec3::new(r[0], r[1], r[2]);
            *t = DVec3::new(r[3], r[4], r[5]);
        }
    }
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
    /// With [`BondStage::sum_energy`], the elastic energy of the slots' bonds that are intact
    /// after this stage, J (at the positions it evaluated, the terms
    /// [`super::Simulation::bond_energy`] sums); else 0.
    pub bond_energy: f64,
    /// Slots broken in this step, with the dominant term.
    pub broke: Vec<(u32, BreakMode)>,
}

impl<'a> BondStage<'a> {
    /// The stage over `particles` and `bonds` with the run's switches, on the lane path
    /// `isa`; `dt` weighs the release of broken bonds (0 when priming the forces).
    pub fn new(
        particles: &'a Particles,
        bonds: &'a Bonds,
        contact: &'a ContactCoefficients,
        params: &Params,
        dt: f64,
        isa: Isa,
    ) -> Self {
        Self {
            x: &particles.x,
            v: &particles.v,
            w: &particles.w,
            q: &particles.q,
            radius: &particles.radius,
            bonds,
            contact,
            bonded_contacts: params.interaction.bonded_contacts,
            tension_only: params.beams.tension_only,
            angle: params.beams.breaking_angle,
            dt,
            sum_energy: false,
            isa,
        }
    }

    /// Evaluates slots `first..first + n`, on the lane path `isa`, into `sums`
    /// (slots sorted by first end, [`chunk_bounds`]; in the buffer layout the owned particles
    /// must include every first end of these slots and `out` hold `n` entries).
    pub fn run_chunk(&self, first: usize, n: usize, sums: Sums) -> ChunkResult {
        match self.isa.level() {
            // SAFETY: an Isa at this level exists only where the CPU has it (crate::isa).
            #[cfg(target_arch = "x86_64")]
            Level::Avx512 => unsafe { self.run_chunk_avx512(first, n, sums) },
            // SAFETY: as above.
            #[cfg(target_arch = "x86_64")]
            Level::Avx2 => unsafe { self.run_chunk_avx2(first, n, sums) },
            _ => self.chunk::<F4>(first, n, sums),
        }
    }

    /// AVX2: four lanes in one register.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn run_chunk_avx2(&self, first: usize, n: usize, sums: Sums) -> ChunkResult {
        self.chunk::<crate::dem::kernels::lanes::F4Avx>(first, n, sums)
    }

    /// AVX-512: eight lanes in one register.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,avx512f,avx512vl")]
    fn run_chunk_avx512(&self, first: usize, n: usize, sums: Sums) -> ChunkResult {
        self.chunk::<crate::dem::kernels::lanes::F8Avx512>(first, n, sums)
    }

    #[inline(always)]
    fn chunk<L: Lanes>(&self, first: usize, n: usize, sums: Sums) -> ChunkResult {
        let mut res = ChunkResult::default();
        // The unchecked loads in `group` rely on these bounds, checked once per chunk.
        let b = self.bonds;
        let np = self.x.len();
        assert!(first + n <= b.len() && b.check_lengths());
        assert!(
            self.v.len() == np
                && self.w.len() == np
                && self.q.len() == np
                && self.radius.len() == np
        );
        // Both checks walk every slot of the chunk, so they are folds without an early exit,
        // which the compiler turns into vector max and compare (an `all` with its early exit
        // does not vectorise).
        let (first_ends, second_ends) = (&b.i[first..first + n], &b.j[first..first + n]);
        let last_end = first_ends
            .iter()
            .zip(second_ends)
            .fold(0, |m, (&i, &j)| m.max(i).max(j));
        assert!(n == 0 || (last_end as usize) < np, "bond end out of range");
        let sorted = first_ends
            .iter()
            .zip(first_ends.iter().skip(1))
            .fold(true, |ok, (&a, &z)| ok & (a <= z));
        // The particles with rows: the owned ones in the buffer layout, where only the first
        // ends need one, else the rows' span, which must hold the second ends too.
        let (lo, hi, seconds_too) = match &sums {
            Sums::Buffer { out, owned } => {
                assert!(out.len() == n && owned.torque.len() == owned.force.len());
                (owned.first, owned.first + owned.force.len(), false)
            }
            Sums::Rows { first, rows } => (*first, first + rows.len(), true),
        };
        assert!(
            sorted
                && first_ends
                    .first()
                    .zip(first_ends.last())
                    .is_none_or(|(&a, &z)| lo <= a as usize && (z as usize) < hi)
                && (n == 0 || !seconds_too || (last_end as usize) < hi),
            "slots not sorted by first end, or an end outside the chunk's rows"
        );
        assert!(
            4 * np < i32::MAX as usize,
            "too many particles for 32-bit gathers"
        );
        const _: () =
            assert!(std::mem::size_of::<DVec3>() == 24 && std::mem::size_of::<DQuat>() == 32);
        let mut lane_sums = LaneSums::default();
        match sums {
            Sums::Buffer { out, owned } => {
                // Taken out of the thread's cell and put back, rather than borrowed in a
                // closure: a closure would not inherit the SIMD path's target features.
                let mut rows = ROWS.take();
                rows.clear();
                rows.resize(owned.force.len(), Row::default());
                let mut ends = EndSums {
                    first: owned.first,
                    rows: &mut rows,
                };
                let acc = (&mut res, &mut lane_sums, &mut ends);
                self.slots_of::<L>(first, n, Some(out), acc);
                ends.finish(owned);
                ROWS.set(rows);
            }
            Sums::Rows { first: p0, rows } => {
                rows.fill(Row::default());
                let mut ends = EndSums { first: p0, rows };
                let acc = (&mut res, &mut lane_sums, &mut ends);
                self.slots_of::<L>(first, n, None, acc);
            }
        }
        res.contact_energy = lane_sums.energy.iter().sum();
        res.dissipation = lane_sums.power.iter().sum();
        res.bond_energy = lane_sums.bond.iter().sum();
        res
    }

    /// [`Self::slots`] with the kernel of the run's switches: the bond energy's sum, and the
    /// beam law's general (Timoshenko) form where the bonds have it.
    #[inline(always)]
    fn slots_of<L: Lanes>(
        &self,
        first: usize,
        n: usize,
        out: Option<&mut [EndForce]>,
        acc: (&mut ChunkResult, &mut LaneSums, &mut EndSums),
    ) {
        match (self.sum_energy, self.bonds.shear()) {
            (true, true) => self.slots::<L, true, true>(first, n, out, acc),
            (true, false) => self.slots::<L, true, false>(first, n, out, acc),
            (false, true) => self.slots::<L, false, true>(first, n, out, acc),
            (false, false) => self.slots::<L, false, false>(first, n, out, acc),
        }
    }

    /// The chunk's `n` slots, group by group; second-end shares into `out` where given, else
    /// into `ends`; with `ENERGY`, the intact bonds' energy into the sums too (a kernel of its
    /// own: a test of [`Self::sum_energy`] in every group cost 2.3% more instructions).
    #[inline(always)]
    fn slots<L: Lanes, const ENERGY: bool, const SHEAR: bool>(
        &self,
        first: usize,
        n: usize,
        mut out: Option<&mut [EndForce]>,
        (res, sums, ends): (&mut ChunkResult, &mut LaneSums, &mut EndSums),
    ) {
        let b = self.bonds;
        let mut k = 0;
        while k < n {
            // The second ends of the group PREFETCH_SLOTS ahead: their particles lie anywhere,
            // so the hardware cannot guess them; the first ends run in order.
            if k + PREFETCH_SLOTS + L::N <= n {
                for l in 0..L::N {
                    let j = at(&b.j, first + k + PREFETCH_SLOTS + l) as usize;
                    prefetch_line(self.x.as_ptr().wrapping_add(j));
                    prefetch_line(self.q.as_ptr().wrapping_add(j));
                    prefetch_line(self.v.as_ptr().wrapping_add(j));
                    prefetch_line(self.w.as_ptr().wrapping_add(j));
                }
            }
            let valid = (n - k).min(L::N);
            let group = out.as_deref_mut().map(|o| &mut o[k..k + valid]);
            // Slot k's contact energy and power go to sums slot k % 8 with any lane width.
            let at_sum = k % LaneSums::WIDTH;
            let acc = (&mut *res, &mut *sums, &mut *ends);
            if valid == L::N {
                self.group::<L, true, ENERGY, SHEAR>(first + k, valid, group, acc, at_sum);
            } else {
                self.group::<L, false, ENERGY, SHEAR>(first + k, valid, group, acc, at_sum);
            }
            k += L::N;
        }
    }
}
