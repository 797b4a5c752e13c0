//! The end of a step, block by block of particles, and the step's pairs and end in one
//! hand-over to the threads.
//!
//! [`finish_block`] is one block's end of a step, on the particles' [`Block`]s: the forces
//! from the pairs ([`forces::scatter_block`] into [`BlockForces`], or summed in registers
//! where the pairs are dense, [`forces::scatter_lanes`]), the group members' terms
//! of the recording bin chunk by chunk, then every particle's second half kick and ledger sums
//! and (drifting ahead) the next step's first half ([`blocks::end_of_step`]).
//! [`System::pairs_and_finish`] runs the pair loop's blocks and these blocks in one
//! [`chunks::for_blocks_then`]: each thread goes from its pairs to its particles when the
//! last block of pairs is done, instead of returning to the main thread, which would total
//! the pairs and post the particles as a second job. On one thread the two phases run one
//! after the other; the arithmetic per chunk is the same, so the bits are.

use super::System;
use crate::blocks::{self, Block, Drifted, EndOfStep, LaterBlocks};
use crate::chunks::{self, Handed, Later, LaterChunks, PerChunk, PhaseBlocks, Strided, PAIR_CHUNK, PARTICLE_CHUNK};
use crate::domain::Domain;
use crate::forces::scatter_lanes::Terms;
use crate::forces::{self, BlockForces, ForceInputs, Forces, PairPass, PairResult, PairSums, MECHANISMS};
use crate::integrator::{DriftSetup, GroupStep};
use crate::isa;
use crate::ledger::{Ledger, StepSums, Working};
use crate::pairs::PairTable;
use crate::particles::FREE;
use crate::reaching::Reaching;
use crate::recording;
use crate::timing::{Lap, Phase};
use crate::vec3::{self, Vec3};
use std::sync::Mutex;

/// What every block of the end of a step reads.
pub(super) struct FinishReads<'a> {
    pub table: &'a PairTable,
    /// The earlier blocks' pairs that reach each block, listed for this table and placement.
    pub reaching: &'a Reaching,
    pub results: &'a [PairResult],
    pub group: &'a [u32],
    pub domain: &'a Domain,
    /// This step's group motion.
    pub steps: &'a [GroupStep],
    pub n_groups: usize,
    /// The next step's first half, when drifting ahead.
    pub next: Option<&'a DriftSetup<'a>>,
    pub working: Working,
    pub gravity: Vec3,
    pub dt: f64,
    /// The slot of this step's forces in the blocks ([`Block::f`]).
    pub now: usize,
    /// Whether that slot is all zero already (cleared at the end of the step before,
    /// [`blocks::end_of_step`]), so that the scatter does not clear it.
    pub clear: bool,
    /// Whether the scatter sums in registers ([`forces::scatter_lanes`], where compiled with
    /// AVX2; the same bits either way): [`lanes_scatter_pays`].
    pub lanes_scatter: bool,
    /// Whether the end of the step clears the step before's slot where drifting ahead
    /// ([`blocks::EndOfStep::clear_next`]): not where this step's scatter sums in registers,
    /// which the next step's most likely does too (the contacts change slowly).
    pub clear_next: bool,
}

/// Whether the scatter in registers ([`forces::scatter_lanes`]) is the faster for `contacts`
/// contacts (the last step's) on `particles` particles. It saves about a third of the
/// scalar scatter's instructions a pair but costs a pass of 4 × 4 transposes over every
/// particle, so it pays only where a particle has many pairs: at one contact a particle and
/// more (docs/performance-log.md, "Thirty-first stop": 4.6 % faster in the grown network of 1.8
/// contacts a particle, 3 % slower on the reference window's 0.6).
pub(super) fn lanes_scatter_pays(contacts: usize, particles: usize) -> bool {
    contacts >= particles
}

/// One block of particles at the end of a step: their [`Block`]s (with their count) and the
/// scatter's sums by block ([`BlockTerms`]), their [`Drifted`] arrays (squared
/// displacements, positions, spins, step velocities), the chunks' ledger sums, their group
/// sums and their rebuild flags.
pub(super) type FinishPart<'a> = (
    ((&'a mut [Block], usize), PerChunk<'a, BlockTerms>),
    Drifted<'a>,
    PerChunk<'a, StepSums>,
    Strided<'a, [Vec3; 2]>,
    PerChunk<'a, bool>,
);

/// The scatter's sums of a block of particles ([`forces::scatter_lanes`]).
pub(super) type BlockTerms = [Terms; blocks::BLOCK];

/// The end of a step of the particles from `first` (see the module docs).
pub(super) fn finish_block(r: &FinishReads, first: usize, part: FinishPart) {
    #[cfg(target_arch = "x86_64")]
    if isa::wide() {
        // SAFETY: the processor has the features it is compiled with (`isa::wide`).
        return unsafe { finish_block_wide(r, first, part) };
    }
    finish_block_in::<false>(r, first, part)
}

/// [`finish_block`] compiled with the AVX2 generation's instructions ([`isa`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma,bmi1,bmi2,lzcnt")]
fn finish_block_wide(r: &FinishReads, first: usize, part: FinishPart) {
    finish_block_in::<true>(r, first, part)
}

#[inline(always)]
fn finish_block_in<const WIDE: bool>(r: &FinishReads, first: usize, part: FinishPart) {
    let (((own, count), terms), drifted, sums, gsums, moved) = part;
    // This block's group sums from zero (each block resets its own, on its own thread; the
    // ledger sums and the rebuild flags are set for every chunk by `end_of_step`).
    gsums.0.fill([vec3::ZERO; 2]);
    let reaching = r.reaching.of_block(first, first + count);
    let now = r.now;
    let terms = terms.0.as_flattened_mut();
    if WIDE && r.lanes_scatter {
        // The sums in registers' layout, then into the blocks (the same bits).
        #[cfg(target_arch = "x86_64")]
        forces::scatter_block(
            r.table,
            r.results,
            first,
            &mut forces::scatter_lanes::LaneForces { terms, blocks: own, count, now },
            reaching,
        );
    } else {
        forces::scatter_block(
            r.table,
            r.results,
            first,
            &mut BlockForces { blocks: own, count, now, clear: r.clear },
            reaching,
        );
    }
    let n_groups = r.n_groups;
    let group = &r.group[first..first + count];
    let images = r.domain.images();
    // Per chunk, the group members' terms of the recording bin (per chunk as `add_to_bin`
    // makes them), before the end of the step moves them.
    for c in 0..count.div_ceil(PARTICLE_CHUNK) {
        let chunk = c * PARTICLE_CHUNK..((c + 1) * PARTICLE_CHUNK).min(count);
        // The chunk's members as the set bits of a mask, taken in ascending order.
        let mut members = member_mask(&group[chunk.clone()]);
        while members != 0 {
            let k = chunk.start + members.trailing_zeros() as usize;
            members &= members - 1;
            let g = group[k] as usize;
            let (b, l) = blocks::place(k);
            let b = &own[b];
            let total = forces::total_of(&blocks::families(&b.f[now], l));
            let t = recording::member_terms(
                total,
                blocks::get(&b.t[now], l),
                blocks::get(&b.x, l),
                r.steps[g].centre,
                &images,
            );
            let slot = &mut gsums.0[c * n_groups + g];
            vec3::add_assign(&mut slot[0], t[0]);
            vec3::add_assign(&mut slot[1], t[1]);
        }
    }
    let e = EndOfStep { working: r.working, gravity: r.gravity, dt: r.dt, now, next: r.next, clear_next: r.clear_next };
    let drifted = if r.next.is_some() { drifted } else { Drifted::default() };
    blocks::end_of_step(own, count, &e, sums.0, (moved.0, drifted));
}

/// Bit `b` set where particle `b` of a chunk (at most [`PARTICLE_CHUNK`]) is a group member:
/// four particles at a time by SSE2 (which every x86-64 has, so the baseline copy of the step
/// uses it too), the rest, and other processors, by the plain loop.
#[inline(always)]
fn member_mask(group: &[u32]) -> u64 {
    const _: () = assert!(PARTICLE_CHUNK <= 64);
    assert!(group.len() <= PARTICLE_CHUNK, "a chunk longer than PARTICLE_CHUNK");
    let mut mask = 0u64;
    #[cfg(not(target_arch = "x86_64"))]
    let start = 0;
    #[cfg(target_arch = "x86_64")]
    let start = {
        use std::arch::x86_64::{_mm_castsi128_ps, _mm_cmpeq_epi32, _mm_loadu_si128, _mm_movemask_ps, _mm_set1_epi32};
        let (quads, _) = group.as_chunks::<4>();
        for (q, quad) in quads.iter().enumerate() {
            // SAFETY: SSE2 is part of x86-64; the load reads the four items of `quad`.
            let free = unsafe {
                let v = _mm_loadu_si128(quad.as_ptr().cast());
                _mm_movemask_ps(_mm_castsi128_ps(_mm_cmpeq_epi32(v, _mm_set1_epi32(FREE as i32)))) as u64
            };
            mask |= (!free & 0xf) << (4 * q);
        }
        4 * quads.len()
    };
    for (b, &g) in group.iter().enumerate().skip(start) {
        mask |= u64::from(g != FREE) << b;
    }
    mask
}

/// A [`Later`] of a vector's items.
///
/// # Safety
/// As [`Later::new`]: until the `for_blocks_then` it goes to returns, only that call's first
/// phase may use the items, and only to read them.
unsafe fn later<'a, T>(v: &mut Vec<T>) -> Later<'a, T> {
    // SAFETY: `as_mut_ptr` makes no reference to the items; the caller keeps the rest.
    unsafe { Later::new(v.as_mut_ptr(), v.len()) }
}

impl System {
    /// Whether a run's scatter sums in registers: `Some` to choose (tests), `None` where it
    /// pays ([`lanes_scatter_pays`], the default). Either gives the same bits.
    #[doc(hidden)]
    pub fn choose_scatter(&mut self, lanes: Option<bool>) {
        self.scatter_choice = lanes;
    }

    /// A run's scatter in registers at even steps and scalar at odd ones (tests: a slot the
    /// one leaves uncleared is the other's to write).
    #[doc(hidden)]
    pub fn scatter_in_turns(&mut self) {
        self.scatter_turns = true;
    }

    /// Evaluate the pairs (as [`System::evaluate_pairs`] with the step `dt`) and end the step,
    /// the two in one hand-over to the threads (module docs; on one thread, one after the
    /// other). The time up to where the main thread leaves its pairs is booked to the pair
    /// forces.
    pub(super) fn pairs_and_finish(
        &mut self,
        gravity: Vec3,
        dt: f64,
        (drift_ahead, observed): (bool, bool),
        lap: &mut Lap,
    ) {
        let n = self.particles.len();
        self.lanes_known();
        let mut sums = self.start_finish(dt, drift_ahead);
        let lanes_scatter = if self.scatter_turns {
            self.steps.is_multiple_of(2)
        } else {
            self.scatter_choice.unwrap_or_else(|| lanes_scatter_pays(self.forces.totals.n_contacts, n))
        };
        // Where the scatter writes the whole slot in registers, the slot it will write next is
        // not cleared first (the scatter's code where compiled with AVX2: `finish_block`).
        let clear_next = !(lanes_scatter && isa::wide());
        let n_groups = self.groups.len();
        let mut group_sums = std::mem::take(&mut self.group_sums);
        // What the pairs read and the particles then write, deferred to the second phase.
        // SAFETY: until `for_blocks_then` returns, these items are used by its first phase
        // alone (the pair loop reads positions, spins, step velocities and displacements, and
        // the blocks not at all), and taken by the second only (`Later::take` in `second`
        // below).
        let deferred = unsafe {
            let p = &mut self.particles;
            (
                LaterBlocks(later(&mut self.blocks), n),
                (later(&mut self.moved2), later(&mut p.position), later(&mut p.omega), later(&mut self.step_velocity)),
            )
        };
        // The states out of the table, so that the end of the step may read the table whole.
        let mut states = std::mem::take(&mut self.pairs.states);
        let inputs = ForceInputs {
            particles: &self.particles,
            step_velocity: &self.step_velocity,
            moved2: &self.moved2,
            domain: &self.config.domain,
            model: &self.config.model,
            constants: &self.constants,
            lanes_ok: &self.lanes_ok,
            reach: self.reach,
            dt,
            observed,
            clock: self.clocks.as_ref().map(|c| &c[0]),
        };
        let (reads, mut pass) = PairPass::begin(
            &inputs,
            (&self.pairs.keys, &mut states),
            &mut self.forces,
            &mut self.pair_work,
            &mut self.reach_skip,
        );
        let Forces { results, pair_costs, .. } = &mut self.forces;
        let results = Handed::new(&mut results[..]);
        let p = &self.particles;
        let constants = (&p.inv_mass[..], &p.inv_inertia[..], &p.group[..]);
        let next = drift_ahead.then(|| {
            System::drift_setup_of(
                constants,
                &self.config,
                &self.member_reference,
                &self.search,
                gravity,
                dt,
                &self.next_group_steps,
            )
        });
        let moved: &mut [bool] = if drift_ahead { &mut self.rebuild_flags } else { &mut [] };
        self.scatter_terms.resize(n.div_ceil(blocks::BLOCK), Default::default());
        let particle_data = (
            (deferred.0, PerChunk(&mut self.scatter_terms[..], blocks::BLOCK)),
            deferred.1,
            PerChunk(&mut sums[..], PARTICLE_CHUNK),
            Strided(&mut group_sums[..], PARTICLE_CHUNK, n_groups),
            PerChunk(moved, PARTICLE_CHUNK),
        );
        let prev_any = self.prev_forces.totals.any;
        let base = FinishReads {
            table: &self.pairs,
            reaching: &self.reaching,
            results: &[],
            group: &p.group,
            domain: &self.config.domain,
            steps: &self.group_steps,
            n_groups,
            next: next.as_ref(),
            working: Ledger::working_from(prev_any, prev_any, observed),
            gravity,
            dt,
            now: self.slot,
            clear: self.clear_slot == Some(self.slot),
            lanes_scatter,
            clear_next,
        };
        let clocks = self.clocks.as_ref();
        let (pair_data, pair_sums) = pass.data_handed(results.parts());
        // The pairs' totals, made by the main thread after its particles (it is the first to
        // finish them, as a rule), and their chunks' costs.
        let totals = Mutex::new(None);
        let costs = Mutex::new(pair_costs);
        let pairs = PhaseBlocks {
            data: pair_data,
            len: reads.keys.len(),
            chunk: PAIR_CHUNK,
            ends: &self.partition.pairs,
            clock: clocks.map(|c| &c[0]),
            tally: Some(self.load_shares.clock(0)),
        };
        let particles = PhaseBlocks {
            data: particle_data,
            len: n,
            chunk: PARTICLE_CHUNK,
            ends: &self.partition.particles,
            clock: clocks.map(|c| &c[1]),
            tally: Some(self.load_shares.clock(1)),
        };
        let first = |first: usize,
                     (st, res, su, wk, idle): forces::PairPart<
            '_,
            Later<'_, PairResult>,
            LaterChunks<'_, PairSums>,
        >| {
            // SAFETY: parts of `results` and of the chunk totals, taken in the first phase,
            // where only their block writes them.
            let (res, su) = unsafe { (res.take(), PerChunk(su.0.take(), su.1)) };
            reads.evaluate(&inputs, first, (st, res, su, wk, idle))
        };
        let second = |first: usize, part: DeferredPart, now: [bool; MECHANISMS]| {
            // SAFETY: the second phase: every block of pairs is done (results written, and the
            // deferred items no longer read).
            let r = FinishReads {
                results: unsafe { results.whole() },
                working: Ledger::working_from(prev_any, now, observed),
                ..base
            };
            let ((LaterBlocks(own, count), terms), (d2, x, w, sv), su, gs, mv) = part;
            // SAFETY: the second phase: the pair loop, the only other user of these items, is
            // done on every thread.
            let (own, drifted) = unsafe {
                (own.take(), Drifted { moved2: d2.take(), x: x.take(), w: w.take(), step_velocity: sv.take() })
            };
            finish_block(&r, first, (((own, count), terms), drifted, su, gs, mv));
            if first == 0 {
                let mut costs = costs.lock().unwrap_or_else(|e| e.into_inner());
                // SAFETY: the second phase: every block's chunk totals are written.
                let total = forces::totals_of(unsafe { pair_sums.whole() }, &mut costs);
                *totals.lock().unwrap_or_else(|e| e.into_inner()) = Some(total);
            }
        };
        let either = |a: [bool; MECHANISMS], b: [bool; MECHANISMS]| std::array::from_fn(|k| a[k] || b[k]);
        let passed = chunks::for_blocks_then(pairs, particles, self.timing.is_some(), either, first, second);
        self.load_shares.after_step();
        match totals.into_inner().unwrap_or_else(|e| e.into_inner()) {
            Some(total) => pass.end_with(&mut self.forces, total),
            None => pass.end(&mut self.forces),
        }
        self.pairs.states = states;
        // Drifting ahead, the end of the step cleared the step before's slot, the next step's
        // (unless the scatter in registers is to write it whole).
        self.clear_slot = (drift_ahead && clear_next).then_some(1 - self.slot);
        self.note_worst_overlap();
        if let Some(at) = passed {
            lap.book_until(&mut self.timing, Phase::PairForces, at);
        }
        self.group_sums = group_sums;
        self.end_finish(sums, (drift_ahead, observed), dt);
    }
}

/// A block's part of the end of a step, with its blocks and [`Drifted`] arrays deferred (the
/// pairs read the arrays).
type DeferredPart<'a> = (
    (LaterBlocks<'a>, PerChunk<'a, BlockTerms>),
    (Later<'a, f64>, Later<'a, Vec3>, Later<'a, Vec3>, Later<'a, Vec3>),
    PerChunk<'a, StepSums>,
    Strided<'a, [Vec3; 2]>,
    PerChunk<'a, bool>,
);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_member_mask_has_a_bit_for_each_member_of_the_chunk() {
        let mut state = 11u64;
        for len in 0..=PARTICLE_CHUNK {
            for _ in 0..20 {
                let group: Vec<u32> = (0..len)
                    .map(|_| {
                        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                        if (state >> 33) % 3 == 0 {
                            ((state >> 40) % 4) as u32
                        } else {
                            FREE
                        }
                    })
                    .collect();
                let plain = group.iter().enumerate().fold(0u64, |m, (b, &g)| m | (u64::from(g != FREE) << b));
                assert_eq!(member_mask(&group), plain, "{group:?}");
            }
        }
    }
}
