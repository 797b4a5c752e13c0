//! Force evaluation: every candidate pair through the contact laws, then a fixed-order
//! accumulation onto particles.
//!
//! Pairs are evaluated independently, in fixed chunks (in parallel during a run with more than
//! one thread), into a per-pair result buffer, with the per-step totals summed per chunk and the
//! chunks in order; each particle then receives its pairs' results in ascending pair order
//! ([`scatter_block`], in parallel over blocks of particles). No sum order depends on the
//! thread count, so no bit does.
//! Steady contacts go through the laws eight at a time ([`contact::lanes`], the same bits as
//! [`contact::interact`], which takes every other pair).
//! Forces are kept per family (normal: JKR or Hamaker; tangential; damping) so that the energy
//! ledger can book the work of each.

use crate::blocks::{self, Block};
use crate::chunks::{self, Handed, LaterChunks, PerChunk, PAIR_CHUNK};
use crate::contact::lanes::{self, LaneGeometry, LANES};
use crate::contact::PairConstants;
use crate::contact::{self, ContactModel, Losses, PairForces, PairGeometry};
use crate::domain::{Domain, Images};
use crate::isa;
use crate::pairs::PairTable;
use crate::particles::{Particles, FREE};
use crate::timing::BlockClock;
use crate::vec3::{self, Vec3};
use std::mem::MaybeUninit;

pub mod scatter_lanes;

/// Family index of the per-particle force arrays: the normal force (JKR contact and Hamaker
/// attraction: a pair has one or the other), the tangential force and viscous damping, which
/// the energy ledger books apart.
pub const NORMAL: usize = 0;
pub const TANGENTIAL: usize = 1;
pub const DAMPING: usize = 2;
pub const MECHANISMS: usize = 3;

/// Pairs at or above this count make more than one chunk, so the pair loop can run in parallel
/// (during a run with more than one thread; every thread count gives the same bits).
pub const PARALLEL_THRESHOLD: usize = 2 * PAIR_CHUNK;

/// What the gather needs of one pair (and what a probe reads), kept small: the pair loop and
/// the gather may run on different cores, and every byte of it crosses between them.
#[derive(serde::Serialize, serde::Deserialize, Debug, Clone, Copy, Default)]
pub struct PairResult {
    /// Normal-direction forces by family (JKR contact or Hamaker, damping), positive
    /// repulsive (the force on i is `−P n`), N.
    pub p: [f64; 2],
    /// Tangential force on i, N.
    pub tangential: Vec3,
    /// Unit normal from i to j.
    pub n: Vec3,
    /// Lever arms from each centre to the contact point, m.
    pub arm_i: f64,
    pub arm_j: f64,
    /// Contact radius, m.
    pub a: f64,
    /// Whether the pair exerts any force.
    pub active: bool,
    pub in_contact: bool,
    /// Out of reach and not in contact: `active` is false and no other field is set (stale).
    pub idle: bool,
}

/// Family of each entry of [`PairResult::p`].
const NORMAL_PARTS: [usize; 2] = [NORMAL, DAMPING];

/// Per-particle force buffers, per family, and per-step totals. Between steps the buffers hold
/// the last step's forces (`prev_forces` the step before's); during a step they live in the
/// blocks' two slots (`system::loading`).
#[derive(serde::Serialize, serde::Deserialize, Debug, Clone, Default)]
pub struct Forces {
    /// Force on each particle, by family ([`NORMAL`], [`TANGENTIAL`], [`DAMPING`]), N.
    pub force: Vec<[Vec3; MECHANISMS]>,
    /// Torque from tangential forces, N m.
    pub torque: Vec<Vec3>,
    pub results: Vec<PairResult>,
    /// Totals of the last evaluation over the pairs.
    pub totals: PairSums,
    /// Per-chunk sums of the last evaluation (scratch).
    partials: Vec<PairSums>,
    /// Estimated cost of each chunk of pairs at the last evaluation (places the threads' work).
    pub(crate) pair_costs: Vec<f64>,
}

impl Forces {
    pub fn resize(&mut self, n: usize) {
        self.force.clear();
        self.force.resize(n, [vec3::ZERO; MECHANISMS]);
        self.torque.clear();
        self.torque.resize(n, vec3::ZERO);
    }

    /// Make these forces (on particles, and the totals) the previous step's in `prev`, keeping
    /// the per-pair results and scratch here: one set of pair buffers serves every step.
    pub fn hand_over(&mut self, prev: &mut Forces) {
        std::mem::swap(&mut self.force, &mut prev.force);
        std::mem::swap(&mut self.torque, &mut prev.torque);
        prev.totals = self.totals;
    }

    /// Estimated cost of each chunk of pairs at the last evaluation.
    pub fn pair_costs(&self) -> &[f64] {
        &self.pair_costs
    }

    /// Total force on particle i, N.
    #[inline]
    pub fn total(&self, i: usize) -> Vec3 {
        total_of(&self.force[i])
    }
}

/// Sum of a particle's forces over the families, in family order, N.
#[inline]
pub fn total_of(m: &[Vec3; MECHANISMS]) -> Vec3 {
    let mut f = m[0];
    for v in &m[1..] {
        vec3::add_assign(&mut f, *v);
    }
    f
}

/// Inputs of one force evaluation, borrowed from the system.
pub struct ForceInputs<'a> {
    pub particles: &'a Particles,
    /// Velocity over the last step of each particle (half-step velocity), m/s.
    pub step_velocity: &'a [Vec3],
    pub domain: &'a Domain,
    pub model: &'a ContactModel,
    pub constants: &'a [PairConstants],
    /// Per pair: whether its constants take the lanes ([`lanes::constants_take_lanes`] of
    /// `constants`, at their length).
    pub lanes_ok: &'a [bool],
    /// Largest gap at which a pair interacts, m.
    pub reach: f64,
    pub dt: f64,
    /// Each particle's squared displacement since the last neighbour build, m² (the drift's;
    /// empty: none known, no pair is passed over, [`ReachSkip`]).
    pub moved2: &'a [f64],
    /// Whether this step's state is observed (a recorded step, the end of a run:
    /// `System::run`): only then are the pairs' stored energies ([`PairSums::stored`], their
    /// terms in the lanes) and the count of contacts between free particles made; otherwise
    /// they stay zero. Nothing else depends on them.
    pub observed: bool,
    /// Books each thread's work time when the run is timed ([`crate::timing`]).
    pub clock: Option<&'a BlockClock>,
}

/// What the pair loop keeps of a pair between its passes (scratch, one per pair, kept by the
/// caller so that it is allocated once); the rest goes straight into its [`PairResult`].
#[derive(Debug, Clone, Copy, Default)]
pub struct PairWork {
    /// Branch vector from i to j, m.
    d: Vec3,
    /// Approach, m ([`PairGeometry::alpha`]; the rest of the geometry goes to the laws).
    alpha: f64,
    tally: PairTally,
}

/// What the per-step totals take of a pair's laws besides its result ([`PairSums::add_pair`]).
#[derive(Debug, Clone, Copy, Default)]
struct PairTally {
    /// Stored energies: normal, Hamaker, tangential spring, J (as [`PairForces`] has them).
    energy: [f64; 3],
    losses: Losses,
    reversals: u32,
    /// The result's `in_contact` again: the totals read from the result took 4 k more
    /// instructions a step with one Γ, 8 k in the grown network (twenty-first stop).
    in_contact: bool,
}

/// A pair's forces from its laws into its result (the forces, whether it acts, whether it
/// touches) and its tally (the rest, for the totals). The result's normal and lever arms are
/// [`geometry`]'s.
#[inline(always)]
fn record(f: &PairForces, r: &mut PairResult, t: &mut PairTally) {
    // In contact there is no Hamaker force and out of contact no contact force: the sum is
    // the one that acts.
    r.p = [f.p_contact + f.p_hamaker, f.p_damping];
    r.tangential = f.tangential;
    r.a = f.a;
    r.active = f.in_contact || f.p_hamaker != 0.0;
    r.in_contact = f.in_contact;
    *t = PairTally {
        energy: [f.energy_normal, f.energy_hamaker, f.energy_tangential],
        losses: f.losses,
        reversals: f.reversals,
        in_contact: f.in_contact,
    };
}

/// Pairs certainly out of reach, which the pair loop passes over without their geometry.
///
/// A pair `D` apart at the last neighbour build, whose particles have since moved by `b_i`
/// and `b_j`, is now at least `D − b_i − b_j` apart (the triangle inequality on the periodic
/// box). When that exceeds its reach `R_i + R_j + reach` and the pair was out of reach and not
/// in contact at its last evaluation, it is out of reach still, and its result is the idle
/// one it holds. The test takes the squared displacements of the drift's rebuild test
/// ([`crate::neighbours::NeighbourSearch::displacement2`]) without a square root:
/// `(b_i + b_j)² ≤ 2(b_i² + b_j²)`, so a slack `s > 0` with `s² > 2(b_i² + b_j²)` is enough,
/// tested as `½s² > b_i² + b_j²` (halving is exact, so it is the same test bit for bit).
/// Particles must move only by the drift (as they do) for this to hold.
#[derive(Debug, Clone, Default)]
pub struct ReachSkip {
    /// Per pair: half its squared slack `½s²`, m², the slack `s` being its distance at the
    /// last build minus its reach, less a margin of 1e-9 of the reach (far above the rounding
    /// of either); −1 (never passed over) where `s ≤ 0`, or where `s²` is too small for its
    /// half to be exact; empty: no pair is passed over.
    bound: Vec<f64>,
    /// Per pair: out of reach and not in contact at its last evaluation.
    idle: Vec<bool>,
}

/// Margin of [`ReachSkip`]'s test, relative to the reach.
const SKIP_MARGIN: f64 = 1e-9;

impl ReachSkip {
    /// After a neighbour build, at the positions of the build: every pair's bound (from its
    /// slack), and no pair known idle (each is evaluated once before it can be passed over).
    pub fn after_build(&mut self, keys: &[[u32; 2]], p: &Particles, domain: &Domain, reach: f64) {
        self.bound.clear();
        self.bound.extend(keys.iter().map(|&[i, j]| {
            let (i, j) = (i as usize, j as usize);
            let d = domain.displacement(p.position[i], p.position[j]);
            let far = p.radius[i] + p.radius[j] + reach;
            let s = vec3::dot(d, d).sqrt() - far * (1.0 + SKIP_MARGIN);
            let half = 0.5 * (s * s);
            if s > 0.0 && 2.0 * half == s * s {
                half
            } else {
                -1.0
            }
        }));
        self.idle.clear();
        self.idle.resize(keys.len(), false);
    }
}

/// Scratch of the pair loop, kept by the caller so that it is allocated once.
#[derive(Debug, Clone, Default)]
pub struct PairScratch {
    /// Per pair: what the loop keeps of it between its passes.
    work: Vec<PairWork>,
    /// Per block of pairs, from its start: the (block) indices of its pairs within reach.
    within: Vec<u32>,
}

/// The particles' arrays that the pair loop reads at a pair's two indices, each at the
/// particle count, so that one test of a pair's larger index covers every read of it.
struct ByParticle<'a> {
    position: &'a [Vec3],
    radius: &'a [f64],
    omega: &'a [Vec3],
    group: &'a [u32],
    step_velocity: &'a [Vec3],
}

impl<'a> ByParticle<'a> {
    #[inline(always)]
    fn new(x: &ForceInputs<'a>) -> Self {
        let (p, n) = (x.particles, x.particles.len());
        ByParticle {
            position: &p.position[..n],
            radius: &p.radius[..n],
            omega: &p.omega[..n],
            group: &p.group[..n],
            step_velocity: &x.step_velocity[..n],
        }
    }

    /// A pair's indices, tested once against the particle count.
    #[inline(always)]
    fn ends(&self, key: [u32; 2]) -> (usize, usize) {
        let (i, j) = (key[0] as usize, key[1] as usize);
        assert!(i.max(j) < self.position.len(), "a pair of particles beyond the particle count");
        (i, j)
    }
}

/// The geometry of pair `key`, for its laws, with its branch vector and approach in `w` and
/// its normal and lever arms in its result `r`; `None` (and `r` marked idle) when the pair is
/// out of reach and not in contact.
#[inline(always)]
fn geometry(
    x: &ForceInputs,
    p: &ByParticle,
    images: &Images,
    key: [u32; 2],
    s: &contact::PairState,
    r: &mut PairResult,
    w: &mut PairWork,
) -> Option<PairGeometry> {
    let (i, j) = p.ends(key);
    let d = images.displacement(p.position[i], p.position[j]);
    let dist2 = vec3::dot(d, d);
    let touch = p.radius[i] + p.radius[j];
    // Fast path: a pair not in contact and beyond the reach exerts nothing (no square root).
    let far = touch + x.reach;
    if !s.normal.in_contact && dist2 > far * far {
        r.active = false;
        r.idle = true;
        return None;
    }
    let dist = dist2.sqrt();
    let alpha = touch - dist;
    let n = vec3::scale(d, 1.0 / dist);
    let arm_i = p.radius[i] - 0.5 * alpha;
    let arm_j = p.radius[j] - 0.5 * alpha;
    let (vi, vj) = (p.step_velocity[i], p.step_velocity[j]);
    let dv = vec3::sub(vj, vi);
    let spin = vec3::add(vec3::scale(p.omega[i], arm_i), vec3::scale(p.omega[j], arm_j));
    let v_contact = vec3::sub(dv, vec3::cross(spin, n));
    (w.d, w.alpha) = (d, alpha);
    (r.n, r.arm_i, r.arm_j, r.idle) = (n, arm_i, arm_j, false);
    Some(PairGeometry { n, alpha, slip: vec3::scale(v_contact, x.dt), v_n: vec3::dot(dv, n), dt: x.dt })
}

/// Pairs a [`LaneQueue`] holds before it evaluates them: several sets of lanes, so that the
/// lanes' kernel runs that many times in a row. Its code and the pair loop's do not both fit in
/// the 32 KB first-level instruction cache, and each of the kernel's calls from the pair loop
/// would fetch most of it again (docs/performance-log.md, nineteenth stop). Each pair's laws read
/// and write only that pair's state, so when they run changes no bit.
const QUEUE: usize = 8 * LANES;

/// What the laws write of a block's pairs: their states, results and scratch.
type LawOutputs<'s> = (&'s mut [contact::PairState], &'s mut [PairResult], &'s mut [PairWork]);

/// Contacts of a block waiting for their lanes: steady ones, or (`reverse`) those reversing
/// their branch ([`lanes::pair_reverses`]), with their geometry by lane (the kernel loads
/// each field's lanes at once).
struct LaneQueue {
    pairs: [u32; QUEUE],
    /// The queued pairs' geometry, set by set, not zeroed first (9 KB of stores a block): the
    /// queue's `q`-th pair writes lane `q % LANES` of set `q / LANES` when it is pushed, and
    /// the flush writes the rest of a partly filled set before it reads the set. So no lane is
    /// read before it is written.
    geometry: [MaybeUninit<LaneGeometry>; QUEUE / LANES],
    len: usize,
    reverse: bool,
}

impl LaneQueue {
    fn new(reverse: bool) -> Self {
        LaneQueue { pairs: [0; QUEUE], geometry: [const { MaybeUninit::uninit() }; QUEUE / LANES], len: 0, reverse }
    }

    /// Queue pair `k` of geometry `g`, and evaluate the queue when it is full.
    #[inline(always)]
    fn push(
        &mut self,
        k: usize,
        g: &PairGeometry,
        x: &ForceInputs,
        constants: &[PairConstants],
        (states, results, work): LawOutputs,
    ) {
        let at = self.len;
        self.pairs[at] = k as u32;
        // SAFETY: a set of the queue's own, lane `at % LANES < LANES`.
        unsafe { LaneGeometry::write(self.geometry[at / LANES].as_mut_ptr(), at % LANES, g) };
        self.len += 1;
        if self.len == QUEUE {
            self.flush(x, constants, (states, results, work));
        }
    }

    /// Evaluate the queued pairs in lanes, [`LANES`] at a time (the last set padded with the
    /// queue's last pair); a pair the lanes hand back goes through [`contact::interact`].
    #[inline(always)]
    fn flush(&mut self, x: &ForceInputs, constants: &[PairConstants], (states, results, work): LawOutputs) {
        let len = self.len;
        let mut start = 0;
        while start < len {
            let end = (start + LANES).min(len);
            let set = &mut self.geometry[start / LANES];
            if end - start < LANES {
                // SAFETY: as in `push`; the set's last pushed lane is written, and the lanes
                // after it, which no push wrote, take its geometry (as its pair fills them).
                unsafe {
                    let last = LaneGeometry::read(set.as_ptr(), end - start - 1);
                    for l in end - start..LANES {
                        LaneGeometry::write(set.as_mut_ptr(), l, &last);
                    }
                }
            }
            // SAFETY: every lane of the set is written now: lanes `0..end − start` by the
            // pushes of pairs `start..end`, the others just above.
            let geometry = unsafe { set.assume_init_ref() };
            // Plain loops, not `std::array::from_fn` (whose inlining is not certain).
            let mut k = [0; LANES];
            for l in 0..LANES {
                k[l] = self.pairs[(start + l).min(len - 1)] as usize;
            }
            let mut s = [&states[k[0]]; LANES];
            let mut c = [&constants[k[0]]; LANES];
            for l in 0..LANES {
                s[l] = &states[k[l]];
                c[l] = &constants[k[l]];
            }
            // The lanes read the states where they are and hand back what changed.
            let out = lanes::steady_lanes(x.model, c, geometry, s, self.reverse, x.observed);
            for l in 0..end - start {
                let k = k[l];
                // A `record` in each branch: one after the branch made the compiler build the
                // `PairForces` in memory first (docs/decisions.md).
                if out.ok[l] {
                    out.advance(l, &mut states[k]);
                    record(&out.forces(l), &mut results[k], &mut work[k].tally);
                } else {
                    let g = geometry.get(l);
                    let f = contact::interact(x.model, &constants[k], &g, &mut states[k]);
                    record(&f, &mut results[k], &mut work[k].tally);
                }
            }
            start = end;
        }
        self.len = 0;
    }
}

/// Evaluate one block of pairs into `results` (and the scratch `work`), with the totals of
/// each chunk of [`PAIR_CHUNK`] pairs in `sums`. First pass: the geometry of every pair, the
/// laws of each pair within reach, steady contacts and, in a queue of their own, contacts
/// reversing their branch [`LANES`] at a time ([`contact::lanes`], where the model allows),
/// the others one by one, each pair's result written where its geometry and its forces are
/// made ([`geometry`], [`record`]); second pass: the totals, in pair order.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn evaluate_block(
    x: &ForceInputs,
    keys: &[[u32; 2]],
    (constants, lanes_ok): (&[PairConstants], &[bool]),
    bound: &[f64],
    idle: &mut [bool],
    states: &mut [contact::PairState],
    results: &mut [PairResult],
    sums: &mut [PairSums],
    (work, within_list): (&mut [PairWork], &mut [u32]),
) {
    // This block's chunk totals from zero (each block resets its own, on its own thread).
    sums.fill(PairSums::default());
    let use_lanes = lanes::model_takes_lanes(x.model);
    let mut n_within = 0;
    let (mut queue, mut reversing) = (LaneQueue::new(false), LaneQueue::new(true));
    let skips = !bound.is_empty();
    let images = x.domain.images();
    // Every per-pair slice at the block's length, so that the loop's indices need no checks.
    let n = states.len();
    let (keys, constants, idle, results, work) =
        (&keys[..n], &constants[..n], &mut idle[..n], &mut results[..n], &mut work[..n]);
    let lanes_ok = &lanes_ok[..n];
    let bound = if skips { &bound[..n] } else { bound };
    let by = ByParticle::new(x);
    for k in 0..n {
        if skips && idle[k] {
            // Certainly still out of reach ([`ReachSkip`]): its idle result stands.
            let (half_s2, [i, j]) = (bound[k], keys[k].map(|e| e as usize));
            assert!(i.max(j) < x.moved2.len(), "a pair of particles beyond the displacements");
            if half_s2 > x.moved2[i] + x.moved2[j] {
                continue;
            }
        }
        // The geometry in each of the two ways apart, so that the lanes' way keeps it in
        // registers until it is written into its queue (one copy of it on the stack for both
        // ways cost 9 instructions a pair).
        if use_lanes && lanes_ok[k] && states[k].normal.in_contact {
            // In contact, so within reach: `geometry` is `Some`.
            let within = geometry(x, &by, &images, keys[k], &states[k], &mut results[k], &mut work[k]);
            idle[k] = within.is_none();
            let Some(g) = within else {
                continue;
            };
            within_list[n_within] = k as u32;
            n_within += 1;
            if lanes::pair_reverses(x.model, &constants[k], g.alpha, &states[k]) {
                reversing.push(k, &g, x, constants, (states, results, work));
            } else {
                queue.push(k, &g, x, constants, (states, results, work));
            }
            continue;
        }
        let within = geometry(x, &by, &images, keys[k], &states[k], &mut results[k], &mut work[k]);
        idle[k] = within.is_none();
        let Some(g) = within else {
            continue;
        };
        within_list[n_within] = k as u32;
        n_within += 1;
        if contact::is_apart(&g, &states[k]) {
            let f = contact::apart(x.model, &constants[k], g.alpha, &mut states[k]);
            record(&f, &mut results[k], &mut work[k].tally);
        } else {
            let f = contact::interact(x.model, &constants[k], &g, &mut states[k]);
            record(&f, &mut results[k], &mut work[k].tally);
        }
    }
    queue.flush(x, constants, (states, results, work));
    reversing.flush(x, constants, (states, results, work));
    // The pairs within reach, in pair order, each chunk's totals summed in a local (kept in
    // registers) from its default, as they would be in place.
    let mut chunk = 0;
    let mut acc = PairSums::default();
    for &k in &within_list[..n_within] {
        let k = k as usize;
        if k / PAIR_CHUNK != chunk {
            sums[chunk] = acc;
            chunk = k / PAIR_CHUNK;
            acc = sums[chunk];
        }
        let w = &work[k];
        acc.add_pair(&by, keys[k], &w.tally, &results[k], w.d, w.alpha, x.observed);
    }
    if let Some(last) = sums.get_mut(chunk) {
        *last = acc;
    }
}

/// Per-step totals over a run of pairs, summed in pair order (and chunks in chunk order).
#[derive(serde::Serialize, serde::Deserialize, Debug, Clone, Copy, Default, PartialEq)]
pub struct PairSums {
    /// Pairs within reach (evaluated through the contact laws).
    pub evaluated: usize,
    /// Stored energies: normal (JKR elastic + surface), Hamaker, tangential spring, J (zero
    /// when not made: [`ForceInputs::observed`]).
    pub stored: [f64; 3],
    /// Pairs in contact.
    pub n_contacts: usize,
    /// Pairs in contact with both particles free (zero when not made, as the stored
    /// energies: [`ForceInputs::observed`]).
    pub n_contacts_free: usize,
    /// Contact virial Σ d ⊗ f_j over interacting pairs with a free particle, N m.
    pub virial: [[f64; 3]; 3],
    /// Energy dissipated over the step, by mechanism, J.
    pub losses: Losses,
    /// Switch-mode branch reversals over the step.
    pub reversals: u64,
    /// Whether any pair exerted a force of each family (a family without is skipped by the
    /// ledger: its work is exactly zero).
    pub any: [bool; MECHANISMS],
    /// Largest overlap of a contact as a fraction of the smaller radius, and its pair
    /// (storage indices; the first such pair in pair order), for the run guards.
    pub max_overlap: f64,
    pub max_overlap_pair: [u32; 2],
}

impl PairSums {
    /// Add the totals of one evaluated pair (`d`: branch vector from i to j, m), with its
    /// stored energies and its count as a contact between free particles on an `observed`
    /// step ([`ForceInputs::observed`]).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn add_pair(
        &mut self,
        p: &ByParticle,
        key: [u32; 2],
        t: &PairTally,
        r: &PairResult,
        d: Vec3,
        alpha: f64,
        observed: bool,
    ) {
        self.evaluated += 1;
        self.losses.add(&t.losses);
        self.reversals += t.reversals as u64;
        if !r.active {
            return;
        }
        let mut on_j = vec3::ZERO;
        for (&k, &pn) in NORMAL_PARTS.iter().zip(r.p.iter()) {
            if pn != 0.0 {
                self.any[k] = true;
                vec3::add_assign(&mut on_j, vec3::scale(r.n, pn));
            }
        }
        if r.tangential != vec3::ZERO {
            self.any[TANGENTIAL] = true;
            vec3::sub_assign(&mut on_j, r.tangential);
        }
        if observed {
            for (s, e) in self.stored.iter_mut().zip(t.energy) {
                *s += e;
            }
        }
        if t.in_contact {
            let (i, j) = p.ends(key);
            let overlap = alpha / p.radius[i].min(p.radius[j]);
            if overlap > self.max_overlap {
                self.max_overlap = overlap;
                self.max_overlap_pair = key;
            }
            self.n_contacts += 1;
            if observed && p.group[i] == FREE && p.group[j] == FREE {
                self.n_contacts_free += 1;
            }
        }
        for a in 0..3 {
            for b in 0..3 {
                self.virial[a][b] += d[a] * on_j[b];
            }
        }
    }

    fn add(&mut self, o: &PairSums) {
        self.evaluated += o.evaluated;
        for k in 0..3 {
            self.stored[k] += o.stored[k];
        }
        self.n_contacts += o.n_contacts;
        self.n_contacts_free += o.n_contacts_free;
        for a in 0..3 {
            for b in 0..3 {
                self.virial[a][b] += o.virial[a][b];
            }
        }
        self.losses.add(&o.losses);
        self.reversals += o.reversals;
        for k in 0..MECHANISMS {
            self.any[k] |= o.any[k];
        }
        if o.max_overlap > self.max_overlap {
            self.max_overlap = o.max_overlap;
            self.max_overlap_pair = o.max_overlap_pair;
        }
    }
}

/// Evaluate every pair into `out.results`, advancing each pair's state, and total the
/// per-step sums (stored energies, contacts, virial, losses) in fixed chunks of pairs;
/// `blocks` places the chunks on threads ([`chunks::for_blocks`]).
pub fn evaluate(
    x: &ForceInputs,
    table: &mut PairTable,
    out: &mut Forces,
    scratch: &mut PairScratch,
    skip: &mut ReachSkip,
    blocks: &[usize],
) {
    let (reads, mut pass) = PairPass::begin(x, (&table.keys, &mut table.states), out, scratch, skip);
    let n = reads.keys.len();
    chunks::for_blocks_timed(pass.data(&mut out.results[..]), n, PAIR_CHUNK, blocks, x.clock, |first, part| {
        reads.evaluate(x, first, part);
    });
    pass.end(out);
}

/// One evaluation of the pairs, made in three parts so that its blocks can run in one
/// hand-over with the particles' ([`chunks::for_blocks_then`]): [`PairPass::begin`] (buffers
/// sized), [`PairReads::evaluate`] of each block of [`PairPass::data`] (which resets its own
/// chunks' totals first), and
/// [`PairPass::end`] (the totals over the chunks, in chunk order).
pub struct PairPass<'a> {
    states: &'a mut [contact::PairState],
    partials: Vec<PairSums>,
    work: &'a mut [PairWork],
    within: &'a mut [u32],
    idle: &'a mut [bool],
}

/// What the blocks of a [`PairPass`] read: the pairs' keys and [`ReachSkip`]'s bounds
/// (empty: no pair is passed over).
pub struct PairReads<'a> {
    pub keys: &'a [[u32; 2]],
    bound: &'a [f64],
}

/// A block of pairs: their states, results (`R`), chunk totals (`C`), scratch and idle flags.
pub type PairPart<'a, R, C = PerChunk<'a, PairSums>> =
    (&'a mut [contact::PairState], R, C, (&'a mut [PairWork], &'a mut [u32]), &'a mut [bool]);

impl<'a> PairPass<'a> {
    /// Size the buffers for the pairs (the table's keys and states).
    pub fn begin(
        x: &ForceInputs,
        (keys, states): (&'a [[u32; 2]], &'a mut [contact::PairState]),
        out: &mut Forces,
        scratch: &'a mut PairScratch,
        skip: &'a mut ReachSkip,
    ) -> (PairReads<'a>, Self) {
        let n = keys.len();
        assert_eq!(states.len(), n, "a state for every pair");
        out.results.resize(n, PairResult::default());
        // Each block resets its own chunks' totals (`evaluate_block`), on its own thread.
        let mut partials = std::mem::take(&mut out.partials);
        chunks::size_partials(&mut partials, n, PAIR_CHUNK);
        scratch.work.resize(n, PairWork::default());
        scratch.within.resize(n, 0);
        // Passing over pairs needs this build's bounds and this drift's displacements.
        let skips = skip.bound.len() == n && x.moved2.len() == x.particles.len();
        if skip.idle.len() != n {
            skip.idle.clear();
            skip.idle.resize(n, false);
        }
        let reads = PairReads { keys, bound: if skips { &skip.bound[..] } else { &[] } };
        let pass = PairPass {
            states,
            partials,
            work: &mut scratch.work[..],
            within: &mut scratch.within[..],
            idle: &mut skip.idle[..],
        };
        (reads, pass)
    }

    /// The blocks' data, with `results` the pairs' results (a slice of them, or a
    /// [`chunks::Later`] part of them).
    pub fn data<R: chunks::Split>(&mut self, results: R) -> PairPart<'_, R> {
        (
            &mut self.states[..],
            results,
            PerChunk(&mut self.partials[..], PAIR_CHUNK),
            (&mut self.work[..], &mut self.within[..]),
            &mut self.idle[..],
        )
    }

    /// [`PairPass::data`] with the chunk totals handed ([`chunks::Handed`]), so that they may
    /// be totalled in the second phase of a [`chunks::for_blocks_then`]; returns them too.
    pub fn data_handed<R: chunks::Split>(
        &mut self,
        results: R,
    ) -> (PairPart<'_, R, LaterChunks<'_, PairSums>>, Handed<'_, PairSums>) {
        let (ptr, len) = (self.partials.as_mut_ptr(), self.partials.len());
        // SAFETY: the chunk totals stay in `self.partials`, which this borrow of `self` keeps
        // unchanged; they are used through the parts and the handed whole only.
        let handed = unsafe { Handed::from_raw(ptr, len) };
        let data = (
            &mut self.states[..],
            results,
            LaterChunks(handed.parts(), PAIR_CHUNK),
            (&mut self.work[..], &mut self.within[..]),
            &mut self.idle[..],
        );
        (data, handed)
    }

    /// The totals over the chunks, in chunk order, and each chunk's cost, into `out`.
    pub fn end(self, out: &mut Forces) {
        let total = totals_of(&self.partials, &mut out.pair_costs);
        self.end_with(out, total);
    }

    /// [`PairPass::end`] with the totals and costs already made ([`totals_of`]).
    pub fn end_with(self, out: &mut Forces, total: PairSums) {
        out.partials = self.partials;
        out.totals = total;
    }
}

/// The totals over the chunks, in chunk order; each chunk's cost into `costs`.
pub fn totals_of(partials: &[PairSums], costs: &mut Vec<f64>) -> PairSums {
    let mut total = PairSums::default();
    for p in partials {
        total.add(p);
    }
    // A pair within reach costs about 25 times one out of reach: an estimate that only places the
    // threads' blocks of pairs (no result depends on it).
    costs.clear();
    costs.extend(partials.iter().map(|p| PAIR_CHUNK as f64 + 25.0 * p.evaluated as f64));
    total
}

impl PairReads<'_> {
    /// Evaluate the block of pairs from `first` ([`PairPass::data`]'s part, its results
    /// given as a slice); returns which families any of its pairs exerted.
    pub fn evaluate(&self, x: &ForceInputs, first: usize, part: PairPart<'_, &mut [PairResult]>) -> [bool; MECHANISMS] {
        #[cfg(target_arch = "x86_64")]
        if isa::wide() {
            // SAFETY: the processor has the features it is compiled with (`isa::wide`).
            return unsafe { self.evaluate_wide(x, first, part) };
        }
        self.evaluate_in(x, first, part)
    }

    /// [`PairReads::evaluate`] compiled with the AVX2 generation's instructions ([`isa`]).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma,bmi1,bmi2,lzcnt")]
    fn evaluate_wide(
        &self,
        x: &ForceInputs,
        first: usize,
        part: PairPart<'_, &mut [PairResult]>,
    ) -> [bool; MECHANISMS] {
        self.evaluate_in(x, first, part)
    }

    #[inline(always)]
    fn evaluate_in(
        &self,
        x: &ForceInputs,
        first: usize,
        (states, results, sums, work, idle): PairPart<'_, &mut [PairResult]>,
    ) -> [bool; MECHANISMS] {
        let block = first..first + states.len();
        let bound = if self.bound.is_empty() { &[][..] } else { &self.bound[block.clone()] };
        let (keys, constants, lanes_ok) = (&self.keys[block.clone()], &x.constants[block.clone()], &x.lanes_ok[block]);
        evaluate_block(x, keys, (constants, lanes_ok), bound, idle, states, results, sums.0, work);
        let mut any = [false; MECHANISMS];
        for s in sums.0.iter() {
            for k in 0..MECHANISMS {
                any[k] |= s.any[k];
            }
        }
        any
    }
}

/// Where [`scatter_block`] puts the forces by family and the torques of a run of particles
/// (indices from the run's first): the engine's arrays, or the blocks ([`BlockForces`]).
pub trait ForceSink {
    /// Particles of the run.
    fn count(&self) -> usize;
    /// Every force and torque of the run zero.
    fn clear(&mut self);
    /// `f += v` (or `f -= v`, with `minus`), component by component, for the force `f` of
    /// family `m` of particle `k`.
    fn add_force(&mut self, k: usize, m: usize, v: Vec3, minus: bool);
    /// `t += v` for the torque `t` of particle `k`.
    fn add_torque(&mut self, k: usize, v: Vec3);
}

/// What [`scatter_block`] adds the pairs' terms to: the particles `0..count()` of a run.
/// Every [`ForceSink`] is one ([`add_terms`]); [`scatter_lanes::LaneForces`] sums in registers.
pub trait PairSink {
    /// Particles of the run.
    fn count(&self) -> usize;
    /// Every force and torque of the run zero.
    fn clear(&mut self);
    /// An active pair's terms to both its particles, `i` and `j` of the run.
    fn pair_both(&mut self, r: &PairResult, i: usize, j: usize);
    /// An active pair's terms to its first particle (`second` false) or its second, `k` of
    /// the run.
    fn pair_one(&mut self, r: &PairResult, second: bool, k: usize);
    /// After the last pair: the sums where they belong.
    fn done(&mut self) {}
}

impl<S: ForceSink> PairSink for S {
    #[inline(always)]
    fn count(&self) -> usize {
        ForceSink::count(self)
    }
    #[inline(always)]
    fn clear(&mut self) {
        ForceSink::clear(self)
    }
    #[inline(always)]
    fn pair_both(&mut self, r: &PairResult, i: usize, j: usize) {
        add_terms_both(r, self, i, j)
    }
    #[inline(always)]
    fn pair_one(&mut self, r: &PairResult, second: bool, k: usize) {
        add_terms(r, second, self, k)
    }
}

/// A run's forces and torques in the engine's arrays (the torques at the forces' length).
pub struct ArrayForces<'a>(pub &'a mut [[Vec3; MECHANISMS]], pub &'a mut [Vec3]);

impl ForceSink for ArrayForces<'_> {
    #[inline(always)]
    fn count(&self) -> usize {
        self.0.len()
    }
    #[inline(always)]
    fn clear(&mut self) {
        self.0.iter_mut().for_each(|f| *f = [vec3::ZERO; MECHANISMS]);
        self.1.iter_mut().for_each(|t| *t = vec3::ZERO);
    }
    #[inline(always)]
    fn add_force(&mut self, k: usize, m: usize, v: Vec3, minus: bool) {
        if minus {
            vec3::sub_assign(&mut self.0[k][m], v);
        } else {
            vec3::add_assign(&mut self.0[k][m], v);
        }
    }
    #[inline(always)]
    fn add_torque(&mut self, k: usize, v: Vec3) {
        vec3::add_assign(&mut self.1[k], v);
    }
}

/// A run's forces and torques in slot `now` of its blocks ([`Block::f`]): `count` particles
/// from the first of `blocks` (a run starts a block); `clear`: the slot is all zero already
/// (not cleared again).
pub struct BlockForces<'a> {
    pub blocks: &'a mut [Block],
    pub count: usize,
    pub now: usize,
    pub clear: bool,
}

impl ForceSink for BlockForces<'_> {
    #[inline(always)]
    fn count(&self) -> usize {
        self.count
    }
    #[inline(always)]
    fn clear(&mut self) {
        if self.clear {
            return;
        }
        let used = self.count.div_ceil(blocks::BLOCK);
        for b in &mut self.blocks[..used] {
            blocks::clear_slot(b, self.now);
        }
    }
    #[inline(always)]
    fn add_force(&mut self, k: usize, m: usize, v: Vec3, minus: bool) {
        let (b, l) = blocks::place(k);
        let f = &mut self.blocks[b].f[self.now][m];
        for c in 0..3 {
            if minus {
                f[c][l] -= v[c];
            } else {
                f[c][l] += v[c];
            }
        }
    }
    #[inline(always)]
    fn add_torque(&mut self, k: usize, v: Vec3) {
        let (b, l) = blocks::place(k);
        let t = &mut self.blocks[b].t[self.now];
        for c in 0..3 {
            t[c][l] += v[c];
        }
    }
}

/// Forces and torques onto every particle from the pair results (buffers overwritten), one
/// pass over the pairs ([`scatter_block`] of all particles).
pub fn scatter(table: &PairTable, out: &mut Forces) {
    scatter_block(table, &out.results, 0, &mut ArrayForces(&mut out.force, &mut out.torque), None);
}

/// Forces and torques onto the particles `first..first + to.count()` (one block; buffers
/// overwritten): first the pairs of earlier blocks that reach them (a pair whose first particle
/// is before the block: a prefix of the particle's incidence list), then the block's own pairs
/// (those whose first particle it holds) in ascending order, each added to both its particles
/// when both are in the block. Every particle so receives its pairs' terms in ascending pair
/// order, as one pass over all the pairs adds them: the bits do not depend on the blocks, nor
/// on the thread count. Each pair is read once, by the block of its first particle, and again
/// only by the block of its second particle when that is another. `reaching`: the earlier
/// blocks' pairs that reach this block, listed ([`crate::reaching`]); without it they are
/// found here.
#[inline(always)]
pub fn scatter_block<S: PairSink>(
    table: &PairTable,
    results: &[PairResult],
    first: usize,
    to: &mut S,
    reaching: Option<&[u32]>,
) {
    let end = first + to.count();
    let keys = &table.keys;
    let own = keys.partition_point(|k| (k[0] as usize) < first)..keys.partition_point(|k| (k[0] as usize) < end);
    to.clear();
    // The earlier blocks' pairs that reach this block, for each particle in pair order (as
    // its incidence list has them): listed, else found by a pass over the earlier pairs' keys
    // while they are few for the block (the block's thread then reads only their keys and the
    // results of the pairs that reach it), else through the particles' incidence lists.
    if let Some(list) = reaching {
        for &k in list {
            let (j, r) = (keys[k as usize][1] as usize, &results[k as usize]);
            if r.active {
                to.pair_one(r, true, j - first);
            }
        }
    } else if own.start <= 8 * to.count() {
        for (key, r) in keys[..own.start].iter().zip(&results[..own.start]) {
            let j = key[1] as usize;
            if j >= first && j < end && r.active {
                to.pair_one(r, true, j - first);
            }
        }
    } else {
        for j in first..end {
            for &e in table.pairs_of(j) {
                let k = (e >> 1) as usize;
                if k >= own.start {
                    break;
                }
                if results[k].active {
                    to.pair_one(&results[k], true, j - first);
                }
            }
        }
    }
    for (key, r) in keys[own.clone()].iter().zip(&results[own]) {
        if !r.active {
            continue;
        }
        let (i, j) = (key[0] as usize - first, key[1] as usize);
        if j < end {
            to.pair_both(r, i, j - first);
        } else {
            to.pair_one(r, false, i);
        }
    }
    to.done();
}

/// [`add_terms`] to both particles of a pair, `i` and `j` of `to`, each product made once
/// (each particle receives the terms [`add_terms`] gives it, in the same order).
#[inline(always)]
fn add_terms_both<S: ForceSink>(r: &PairResult, to: &mut S, i: usize, j: usize) {
    for (&m, &pn) in NORMAL_PARTS.iter().zip(r.p.iter()) {
        if pn != 0.0 {
            let v = vec3::scale(r.n, pn);
            to.add_force(i, m, v, true);
            to.add_force(j, m, v, false);
        }
    }
    let tf = r.tangential;
    if tf != vec3::ZERO {
        let nxt = vec3::cross(r.n, tf);
        to.add_force(i, TANGENTIAL, tf, false);
        to.add_torque(i, vec3::scale(nxt, r.arm_i));
        to.add_force(j, TANGENTIAL, tf, true);
        to.add_torque(j, vec3::scale(nxt, r.arm_j));
    }
}

/// Add the terms of an active pair's result to its first particle (`second` false: the force
/// on i) or its second (the reaction on j), particle `k` of `to`.
#[inline(always)]
fn add_terms<S: ForceSink>(r: &PairResult, second: bool, to: &mut S, k: usize) {
    for (&m, &pn) in NORMAL_PARTS.iter().zip(r.p.iter()) {
        if pn != 0.0 {
            to.add_force(k, m, vec3::scale(r.n, pn), !second);
        }
    }
    let tf = r.tangential;
    if tf != vec3::ZERO {
        let nxt = vec3::cross(r.n, tf);
        to.add_force(k, TANGENTIAL, tf, second);
        to.add_torque(k, vec3::scale(nxt, if second { r.arm_j } else { r.arm_i }));
    }
}
