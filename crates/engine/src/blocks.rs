//! The particles' state at the end of a step in blocks of four, stored by component, and the
//! end of a step on it (docs/performance-log.md, "Twenty-fourth stop" and "Twenty-fifth stop").
//!
//! Each [`Block`] holds every field of four particles, each component's four numbers
//! together: `x[c][l]` is component `c` of particle `l`'s position. On AVX2 the four
//! particles of a block are four lanes, and nothing is transposed or spread on the way in.
//!
//! [`end_of_step`] makes, for a run of blocks:
//! - the second half kick and the ledger's sums ([`StepSums::kick_and_add_run`]);
//! - where drifting ahead, the next step's first half kick, the drift and the squared
//!   displacement ([`DriftSetup::kick_drift_run`]), and the [`Drifted`] arrays by particle
//!   that the pair loop reads (displacements, positions, spins, step velocities).
//!
//! Each number gets the scalar operations of those functions, in their order, and each
//! particle's terms are added to the sums particle after particle. So the results are theirs
//! to the last bit (tested below, against [`end_of_step_on_arrays`], the engine's end of a
//! step before the blocks).
//!
//! The engine's scatter writes its forces into the blocks ([`crate::forces::BlockForces`]),
//! and `system::finish` runs this end of the step; `system::loading` fills the blocks from the
//! arrays of [`crate::particles`], [`crate::forces`] and the system and writes them back.
//! `end_probe` (crates/bench) times this pass against the arrays' passes.

use crate::chunks::{Later, Split, PARTICLE_CHUNK};
use crate::forces::{self, MECHANISMS};
use crate::integrator::{self, DriftRun, DriftSetup, FirstHalf};
use crate::ledger::{ParticleRun, ParticleStep, StepSums, Working};
use crate::vec3::Vec3;

/// Particles a block.
pub const BLOCK: usize = 4;
const _: () = assert!(PARTICLE_CHUNK.is_multiple_of(BLOCK), "a chunk of particles must be whole blocks");

/// A 3-vector of each particle of a block, by component: `[component][particle]`.
pub type Lanes3 = [[f64; BLOCK]; 3];

/// Four particles' state at the end of a step, by component (module docs).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[repr(C, align(64))]
pub struct Block {
    /// Positions (m), velocities (m/s), spins (rad/s).
    pub x: Lanes3,
    pub v: Lanes3,
    pub w: Lanes3,
    /// Velocities and spins at the start of the step.
    pub v0: Lanes3,
    pub w0: Lanes3,
    /// Velocities over the step (m/s).
    pub step_velocity: Lanes3,
    /// Forces by family (N) and torques (N m) of this step and of the step before, in two
    /// slots: slot [`EndOfStep::now`] is this step's, the other the step before's. The next
    /// step's are made in the other slot, so that no force is copied from step to step.
    pub f: [[Lanes3; MECHANISMS]; 2],
    pub t: [Lanes3; 2],
    /// Masses (kg), inverse masses and inverse moments of inertia (zero for a group member).
    pub mass: [f64; BLOCK],
    pub inv_mass: [f64; BLOCK],
    pub inv_inertia: [f64; BLOCK],
    /// Group index (`particles::FREE` for a free particle).
    pub group: [u32; BLOCK],
    /// Positions at the last neighbour build, and the group members' reference positions (m).
    pub built: Lanes3,
    pub reference: Lanes3,
}

/// Every force and torque of slot `slot` of `b` zero.
#[inline(always)]
pub(crate) fn clear_slot(b: &mut Block, slot: usize) {
    b.f[slot] = Default::default();
    b.t[slot] = Default::default();
}

/// Particle `l`'s vector of `a`.
#[inline(always)]
pub(crate) fn get(a: &Lanes3, l: usize) -> Vec3 {
    [a[0][l], a[1][l], a[2][l]]
}

/// Set particle `l`'s vector of `a`.
#[inline(always)]
pub(crate) fn set(a: &mut Lanes3, l: usize, v: Vec3) {
    for c in 0..3 {
        a[c][l] = v[c];
    }
}

/// Particle `l`'s forces by family.
#[inline(always)]
pub(crate) fn families(f: &[Lanes3; MECHANISMS], l: usize) -> [Vec3; MECHANISMS] {
    [get(&f[0], l), get(&f[1], l), get(&f[2], l)]
}

/// The block and the place in it of particle `i`.
#[inline(always)]
pub(crate) fn place(i: usize) -> (usize, usize) {
    (i / BLOCK, i % BLOCK)
}

/// What the end of a step writes of a run of particles, in the engine's arrays (one length):
/// positions, velocities, spins, their copies at the start of the step and step velocities
/// (`vectors`, in [`Motion::NAMES`]' order), and squared displacements.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Motion {
    pub vectors: [Vec<Vec3>; 6],
    pub moved2: Vec<f64>,
}

impl Motion {
    /// The vectors' names, in order.
    pub const NAMES: [&'static str; 6] = ["x", "v", "w", "v0", "w0", "step_velocity"];
}

/// What the end of a step reads besides [`Motion`], in the engine's arrays (one length):
/// forces by family and torques now and at the step before, masses, inverse masses and
/// inertias, groups, positions at the last neighbour build (or none, before the first build:
/// then the blocks hold NaN, which no drift may read) and the members' references.
pub struct Given<'a> {
    pub f_now: &'a [[Vec3; MECHANISMS]],
    pub f_prev: &'a [[Vec3; MECHANISMS]],
    pub t_now: &'a [Vec3],
    pub t_prev: &'a [Vec3],
    pub mass: &'a [f64],
    pub inv_mass: &'a [f64],
    pub inv_inertia: &'a [f64],
    pub group: &'a [u32],
    pub built: &'a [Vec3],
    pub reference: &'a [Vec3],
}

/// The blocks of a run of particles (the last block's unused places zero), this step's forces
/// in slot 0.
pub fn blocks_of(m: &Motion, g: &Given) -> Vec<Block> {
    let mut out = Vec::new();
    load(&mut out, m.vectors.each_ref().map(|v| &v[..]), g, 0);
    out
}

/// Fill `out` with the blocks of the particles of the arrays `vectors` ([`Motion`]'s) and
/// `g`, this step's forces in slot `now`. Every place of a particle is written; the last
/// block's unused places are zero from when `out` got its length.
pub fn load(out: &mut Vec<Block>, vectors: [&[Vec3]; 6], g: &Given, now: usize) {
    let n = g.mass.len();
    let vectors_len = vectors.iter().map(|v| v.len()).chain([g.t_now.len(), g.t_prev.len(), g.reference.len()]);
    let others = [g.f_now.len(), g.f_prev.len(), g.mass.len(), g.inv_mass.len(), g.inv_inertia.len(), g.group.len()];
    assert!(vectors_len.chain(others).all(|k| k == n), "particle arrays of different lengths");
    assert!(now < 2, "a force slot is 0 or 1");
    if out.len() != n.div_ceil(BLOCK) {
        out.clear();
        out.resize(n.div_ceil(BLOCK), Block::default());
    }
    #[cfg(target_arch = "x86_64")]
    if crate::isa::wide() {
        // SAFETY: the processor has AVX2 (`isa::wide`).
        return unsafe { lanes::load_avx2(out, vectors, g, now) };
    }
    load_in::<false>(out, vectors, g, now);
}

/// [`load`]'s body; with `WIDE` (only in a copy compiled for AVX2), a whole block's vectors
/// by transposes.
#[inline(always)]
fn load_in<const WIDE: bool>(out: &mut [Block], vectors: [&[Vec3]; 6], g: &Given, now: usize) {
    let n = g.mass.len();
    let built = if g.built.len() == n { Some(g.built) } else { None };
    for (k, b) in out.iter_mut().enumerate() {
        let r = k * BLOCK..(k * BLOCK + BLOCK).min(n);
        for (to, from) in b.motion_mut().into_iter().zip(&vectors) {
            fill::<WIDE>(to, &from[r.clone()]);
        }
        match built {
            Some(x) => fill::<WIDE>(&mut b.built, &x[r.clone()]),
            None => (0..r.len()).for_each(|l| set(&mut b.built, l, [f64::NAN; 3])),
        }
        fill::<WIDE>(&mut b.t[now], &g.t_now[r.clone()]);
        fill::<WIDE>(&mut b.t[1 - now], &g.t_prev[r.clone()]);
        fill::<WIDE>(&mut b.reference, &g.reference[r.clone()]);
        for (slot, f) in [(now, g.f_now), (1 - now, g.f_prev)] {
            for m in 0..MECHANISMS {
                let mut quad = [[0.0; 3]; BLOCK];
                for (q, f) in f[r.clone()].iter().enumerate() {
                    quad[q] = f[m];
                }
                fill::<WIDE>(&mut b.f[slot][m], &quad[..r.len()]);
            }
        }
        let l = r.len();
        b.mass[..l].copy_from_slice(&g.mass[r.clone()]);
        b.inv_mass[..l].copy_from_slice(&g.inv_mass[r.clone()]);
        b.inv_inertia[..l].copy_from_slice(&g.inv_inertia[r.clone()]);
        b.group[..l].copy_from_slice(&g.group[r]);
    }
}

/// `to` from a block's vectors `from` (at most [`BLOCK`]; a whole block by a transpose with
/// `WIDE`).
#[inline(always)]
fn fill<const WIDE: bool>(to: &mut Lanes3, from: &[Vec3]) {
    #[cfg(target_arch = "x86_64")]
    if WIDE && from.len() == BLOCK {
        *to = lanes::by_component(from);
        return;
    }
    for (l, v) in from.iter().enumerate() {
        set(to, l, *v);
    }
}

/// A block's vectors `to` (at most [`BLOCK`]) from `from` (a whole block by a transpose with
/// `WIDE`).
#[inline(always)]
fn drain<const WIDE: bool>(from: &Lanes3, to: &mut [Vec3]) {
    #[cfg(target_arch = "x86_64")]
    if WIDE && to.len() == BLOCK {
        return lanes::by_particle(from, to);
    }
    for (l, v) in to.iter_mut().enumerate() {
        *v = get(from, l);
    }
}

/// What [`unload`] writes: [`Motion`]'s vectors, and the forces by family and torques of this
/// step and of the step before, in the engine's arrays (one length).
pub struct Unloaded<'a> {
    pub vectors: [&'a mut [Vec3]; 6],
    pub f_now: &'a mut [[Vec3; MECHANISMS]],
    pub f_prev: &'a mut [[Vec3; MECHANISMS]],
    pub t_now: &'a mut [Vec3],
    pub t_prev: &'a mut [Vec3],
}

/// Write the blocks' motion and forces (this step's in slot `now`) into the arrays of `to`.
pub fn unload(blocks: &[Block], to: Unloaded, now: usize) {
    let n = to.t_now.len();
    let lens = to.vectors.iter().map(|v| v.len()).chain([to.f_now.len(), to.f_prev.len(), to.t_prev.len()]);
    assert!(lens.into_iter().all(|k| k == n) && n <= BLOCK * blocks.len(), "particle arrays of different lengths");
    #[cfg(target_arch = "x86_64")]
    if crate::isa::wide() {
        // SAFETY: the processor has AVX2 (`isa::wide`).
        return unsafe { lanes::unload_avx2(blocks, to, now) };
    }
    unload_in::<false>(blocks, to, now);
}

/// [`unload`]'s body; with `WIDE` (only in a copy compiled for AVX2), a whole block's vectors
/// by transposes.
#[inline(always)]
fn unload_in<const WIDE: bool>(blocks: &[Block], to: Unloaded, now: usize) {
    let n = to.t_now.len();
    let Unloaded { mut vectors, f_now, f_prev, t_now, t_prev } = to;
    for (k, b) in blocks.iter().enumerate().take(n.div_ceil(BLOCK)) {
        let r = k * BLOCK..(k * BLOCK + BLOCK).min(n);
        for (to, from) in vectors.iter_mut().zip(b.motion()) {
            drain::<WIDE>(from, &mut to[r.clone()]);
        }
        drain::<WIDE>(&b.t[now], &mut t_now[r.clone()]);
        drain::<WIDE>(&b.t[1 - now], &mut t_prev[r.clone()]);
        for (slot, f) in [(now, &mut *f_now), (1 - now, &mut *f_prev)] {
            for m in 0..MECHANISMS {
                let mut quad = [[0.0; 3]; BLOCK];
                drain::<WIDE>(&b.f[slot][m], &mut quad[..r.len()]);
                for (q, f) in f[r.clone()].iter_mut().enumerate() {
                    f[m] = quad[q];
                }
            }
        }
    }
}

/// The blocks of a run of particles, deferred as a [`Later`] (for the end of a step, whose
/// blocks the pair loop reads first), with its particle count: cut at a particle index, which
/// must start a block.
pub struct LaterBlocks<'a>(pub Later<'a, Block>, pub usize);

impl Split for LaterBlocks<'_> {
    fn split_at(self, mid: usize) -> (Self, Self) {
        let mid = mid.min(self.1);
        assert!(mid.is_multiple_of(BLOCK) || mid == self.1, "a cut inside a block of particles");
        let (a, b) = self.0.split_at(mid.div_ceil(BLOCK));
        (LaterBlocks(a, mid), LaterBlocks(b, self.1 - mid))
    }
}

/// The run's [`Motion`] from its blocks and squared displacements.
pub fn motion_of(blocks: &[Block], moved2: &[f64]) -> Motion {
    let n = moved2.len();
    let mut m = Motion { vectors: Default::default(), moved2: moved2.to_vec() };
    for i in 0..n {
        let (b, l) = (&blocks[i / BLOCK], i % BLOCK);
        for (to, from) in m.vectors.iter_mut().zip(b.motion()) {
            to.push(get(from, l));
        }
    }
    m
}

impl Block {
    /// The [`Motion`] vectors, in its order.
    fn motion(&self) -> [&Lanes3; 6] {
        [&self.x, &self.v, &self.w, &self.v0, &self.w0, &self.step_velocity]
    }
    fn motion_mut(&mut self) -> [&mut Lanes3; 6] {
        [&mut self.x, &mut self.v, &mut self.w, &mut self.v0, &mut self.w0, &mut self.step_velocity]
    }
}

/// The same end of a step on the engine's arrays, as `system::finish` makes it: per chunk of
/// [`PARTICLE_CHUNK`] particles, [`StepSums::kick_and_add_run`] into the chunk's sums, then
/// where drifting ahead [`DriftSetup::kick_drift_run`] (the run being `next`'s particles from
/// 0). What the blocks are tested and timed against; whether a particle moved beyond the
/// rebuild limit (and, where `moved` has room, each chunk's answer).
pub fn end_of_step_on_arrays(
    m: &mut Motion,
    g: &Given,
    e: &EndOfStep,
    sums: &mut [StepSums],
    moved: &mut [bool],
) -> bool {
    let n = m.moved2.len();
    let [x, v, w, v0, w0, sv] = &mut m.vectors;
    let mut any = false;
    for (k, at) in (0..n).step_by(PARTICLE_CHUNK).enumerate() {
        let r = at..(at + PARTICLE_CHUNK).min(n);
        sums[k] = StepSums::default();
        let mut run = ParticleRun {
            v0: &v0[r.clone()],
            v: &mut v[r.clone()],
            w0: &w0[r.clone()],
            w: &mut w[r.clone()],
            f_prev: &g.f_prev[r.clone()],
            f_now: &g.f_now[r.clone()],
            t_prev: &g.t_prev[r.clone()],
            t_now: &g.t_now[r.clone()],
            mass: &g.mass[r.clone()],
            inv_mass: &g.inv_mass[r.clone()],
            inv_inertia: &g.inv_inertia[r.clone()],
        };
        sums[k].kick_and_add_run(&mut run, &e.working, e.gravity, e.dt);
        if let Some(next) = e.next {
            let run = DriftRun {
                first: at,
                x: &mut x[r.clone()],
                v: &mut v[r.clone()],
                w: &mut w[r.clone()],
                v0: &mut v0[r.clone()],
                w0: &mut w0[r.clone()],
                step_velocity: &mut sv[r.clone()],
                moved2: &mut m.moved2[r.clone()],
                force: &g.f_now[r.clone()],
                torque: &g.t_now[r],
            };
            let chunk_moved = next.kick_drift_run(run);
            if let Some(m) = moved.get_mut(k) {
                *m = chunk_moved;
            }
            any |= chunk_moved;
        }
    }
    any
}

/// What the next step's first half writes besides the blocks, in the engine's arrays, by
/// particle (empty where not drifting ahead): squared displacements (m²), and the positions,
/// spins and step velocities, which the pair loop reads there.
#[derive(Default)]
pub struct Drifted<'a> {
    pub moved2: &'a mut [f64],
    pub x: &'a mut [Vec3],
    pub w: &'a mut [Vec3],
    pub step_velocity: &'a mut [Vec3],
}

impl Drifted<'_> {
    /// The part of particles `at..at + len` (empty where this is).
    pub(crate) fn part(&mut self, at: usize, len: usize) -> Drifted<'_> {
        if self.moved2.is_empty() {
            return Drifted::default();
        }
        let r = at..at + len;
        Drifted {
            moved2: &mut self.moved2[r.clone()],
            x: &mut self.x[r.clone()],
            w: &mut self.w[r.clone()],
            step_velocity: &mut self.step_velocity[r],
        }
    }

    /// Particle `l`'s squared displacement and, from block `b`, its position, spin and step
    /// velocity.
    #[inline(always)]
    fn set(&mut self, l: usize, d2: f64, b: &Block) {
        (self.moved2[l], self.x[l], self.w[l], self.step_velocity[l]) =
            (d2, get(&b.x, l), get(&b.w, l), get(&b.step_velocity, l));
    }
}

/// The end of a step of the first `n` particles of `blocks` (module docs), chunk by chunk of
/// [`PARTICLE_CHUNK`] particles as the engine runs it, each chunk's terms into its sums (from
/// zero); whether a particle moved beyond the rebuild limit, and where drifting ahead each
/// chunk's answer in `moved` (one per chunk) and the [`Drifted`] arrays (at least `n` each).
/// Every particle must have its position at the last neighbour build (`built`).
pub fn end_of_step(
    blocks: &mut [Block],
    n: usize,
    e: &EndOfStep,
    sums: &mut [StepSums],
    (moved, mut out): (&mut [bool], Drifted),
) -> bool {
    const PER_CHUNK: usize = PARTICLE_CHUNK / BLOCK;
    let runs = blocks.len().div_ceil(PER_CHUNK);
    assert!(
        n <= BLOCK * blocks.len() && sums.len() >= runs,
        "more particles than the blocks hold, or fewer sums than chunks"
    );
    assert!(e.now < 2, "a force slot is 0 or 1");
    if let Some(next) = e.next {
        let lens = [out.moved2.len(), out.x.len(), out.w.len(), out.step_velocity.len()];
        assert!(
            moved.len() >= runs && lens.iter().all(|&k| k >= n),
            "fewer rebuild flags than chunks, or drifted arrays than particles"
        );
        let same = next.dt.to_bits() == e.dt.to_bits() && next.gravity.map(f64::to_bits) == e.gravity.map(f64::to_bits);
        assert!(same, "the next step's first half must have this step's dt and gravity");
    }
    sums[..runs].fill(StepSums::default());
    #[cfg(target_arch = "x86_64")]
    if crate::isa::wide() {
        // SAFETY: the processor has AVX2 (`isa::wide`).
        return unsafe { lanes::end_of_step_avx2(blocks, n, e, (&mut sums[..runs], PER_CHUNK), (moved, out)) };
    }
    let mut any = false;
    for (k, chunk) in blocks.chunks_mut(PER_CHUNK).enumerate() {
        let at = k * PARTICLE_CHUNK;
        let count = n.saturating_sub(at).min(PARTICLE_CHUNK);
        let chunk_moved = end_of_step_scalar(chunk, count, e, &mut sums[k], out.part(at, count));
        if e.next.is_some() {
            moved[k] = chunk_moved;
        }
        any |= chunk_moved;
    }
    any
}

/// What a run's end of a step reads besides the blocks: the ledger's working mechanisms,
/// gravity (m/s²) and the step (s), the slot of this step's forces ([`Block::f`]), and where
/// drifting ahead the next step's first half. The
/// next step must have the same step and gravity (the lanes make both half kicks from one
/// kick; [`end_of_step`] checks it). Its per-particle slices are not read: the blocks hold
/// the inverse masses, groups and references.
pub struct EndOfStep<'a> {
    pub working: Working,
    pub gravity: Vec3,
    pub dt: f64,
    pub now: usize,
    pub next: Option<&'a DriftSetup<'a>>,
    /// Where drifting ahead, whether the step before's slot (the next step's) is cleared once
    /// the ledger has read it; not where the next step's scatter writes the whole slot
    /// (`forces::scatter_lanes`), and then the scalar scatter clears it if it runs instead.
    pub clear_next: bool,
}

/// [`end_of_step`] of one chunk's blocks (`count` particles), one particle after the other
/// (`out`: the chunk's [`Drifted`] arrays, where drifting ahead).
pub(crate) fn end_of_step_scalar(
    blocks: &mut [Block],
    count: usize,
    e: &EndOfStep,
    sums: &mut StepSums,
    mut out: Drifted,
) -> bool {
    let mut moved = false;
    for (k, b) in blocks.iter_mut().enumerate() {
        let lanes = count.saturating_sub(k * BLOCK).min(BLOCK);
        kick_and_add_scalar(b, lanes, e, sums);
        if let Some(next) = e.next {
            moved |= first_half_scalar(b, lanes, next, e.now, &mut out.part(k * BLOCK, lanes));
            if e.clear_next {
                clear_slot(b, 1 - e.now);
            }
        }
    }
    moved
}

/// The second half kick and the ledger's terms of a block's first `lanes` particles, as
/// [`StepSums::kick_and_add_run`] makes them one by one.
fn kick_and_add_scalar(b: &mut Block, lanes: usize, e: &EndOfStep, sums: &mut StepSums) {
    let h = 0.5 * e.dt;
    for l in 0..lanes {
        let (f_now, f_prev) = (families(&b.f[e.now], l), families(&b.f[1 - e.now], l));
        let (mut v, mut w, t_now) = (get(&b.v, l), get(&b.w, l), get(&b.t[e.now], l));
        integrator::kick_one(
            &mut v,
            &mut w,
            forces::total_of(&f_now),
            t_now,
            e.gravity,
            h,
            b.inv_mass[l],
            b.inv_inertia[l],
        );
        set(&mut b.v, l, v);
        set(&mut b.w, l, w);
        let step = ParticleStep {
            v0: get(&b.v0, l),
            v1: v,
            w0: get(&b.w0, l),
            w1: w,
            f_prev: &f_prev,
            f_now: &f_now,
            t_prev: get(&b.t[1 - e.now], l),
            t_now,
            mass: b.mass[l],
            inv_mass: b.inv_mass[l],
            inv_inertia: b.inv_inertia[l],
        };
        sums.add_particle(&step, &e.working, e.gravity, e.dt);
    }
}

/// The next step's first half of a block's first `lanes` particles, as
/// [`DriftSetup::kick_drift_run`] makes it one by one; whether one moved beyond the rebuild
/// limit (`now`: the slot of this step's forces; `out`: the [`Drifted`] arrays of the block's
/// `lanes` particles).
fn first_half_scalar(b: &mut Block, lanes: usize, next: &DriftSetup, now: usize, out: &mut Drifted) -> bool {
    let s = next.run_steps();
    let mut moved = false;
    for l in 0..lanes {
        let (v, w) = (get(&b.v, l), get(&b.w, l));
        set(&mut b.v0, l, v);
        set(&mut b.w0, l, w);
        let mut p = FirstHalf { x: get(&b.x, l), v, w, step_velocity: get(&b.step_velocity, l) };
        let force = families(&b.f[now], l);
        next.first_half_one(
            &mut p,
            (&force, get(&b.t[now], l)),
            (b.inv_mass[l], b.inv_inertia[l]),
            (b.group[l], get(&b.reference, l)),
            &s,
        );
        for (to, value) in [(&mut b.x, p.x), (&mut b.v, p.v), (&mut b.w, p.w), (&mut b.step_velocity, p.step_velocity)]
        {
            set(to, l, value);
        }
        let d2 = next.search.displacement2_from(get(&b.built, l), p.x, next.domain);
        out.set(l, d2, b);
        moved |= d2 > s.limit;
    }
    moved
}

#[cfg(target_arch = "x86_64")]
mod lanes;

#[cfg(test)]
mod tests;
