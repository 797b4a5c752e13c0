//! What the end of a step (without the scatter) would cost with the particles stored by
//! component in blocks of four (docs/performance.md, "Twenty-fourth stop"). The engine does
//! two passes per chunk of 32 particles (as `system::finish` runs them):
//! - `StepSums::kick_and_add_run`: the second half kick and the ledger's sums;
//! - `DriftSetup::kick_drift_run`: the next step's first half kick, the drift, the wrap and the
//!   squared displacement since the last neighbour build.
//!
//! Both passes work on `[f64; 3]` arrays and bring four particles into lanes by transposes. The
//! model does the same arithmetic on a layout the engine does not have. Each block of four
//! particles holds every field, each component's four numbers in one register's worth, so no
//! number is transposed. Its ledger sums are kept lane by lane and added up at the end. That
//! order differs from the engine's, which adds particle after particle.
//!
//! The probe checks the model against the engine on one step from the same state:
//! - every per-particle output must be bit for bit the engine's;
//! - the sums must agree within 1e-12 of their size.
//!
//! It then times both on 832 particles:
//! - step after step;
//! - each step after 4 MiB of other writes, so that the data come from beyond the core's
//!   caches, as in the engine, whose pair loop runs between two ends of a step.
//!
//! 160 particles are wall members, the first and last 80, as in the spatially sorted
//! reference cell. The magnitudes are small enough that no particle leaves the rebuild limit
//! or the box over the timed steps.
//!
//! The model leaves out two rare paths and only counts them: the wrap's far case (a particle
//! more than a box length out) and the minimum image of a particle past the rebuild limit. It
//! also leaves out the kinetic energies, which the engine makes only on observed steps.
//!
//! `cargo run --release -p powderdamp-bench --example end_probe -- [ROUNDS]` (default 15)

use powderdamp_engine::chunks::PARTICLE_CHUNK;
use powderdamp_engine::domain::Domain;
use powderdamp_engine::integrator::{DriftRun, DriftSetup, GroupStep};
use powderdamp_engine::ledger::{Ledger, ParticleRun, StepSums};
use powderdamp_engine::neighbours::NeighbourSearch;
use powderdamp_engine::simd::{F4, M4};
use std::hint::black_box;
use std::time::Instant;

type V = [f64; 3];
const N: usize = 832;
/// Wall members at each end of the storage order.
const WALL: usize = 80;
const DT: f64 = 2e-9;
/// Steps a round.
const STEPS: usize = 4_000;

/// The engine's layout.
#[derive(Clone)]
struct Aos {
    /// Positions, velocities and spins (m, m/s, rad/s).
    x: Vec<V>, v: Vec<V>, w: Vec<V>,
    /// Their copies at the start of the step, the step velocities and the squared
    /// displacements since the last neighbour build (m²).
    v0: Vec<V>, w0: Vec<V>, sv: Vec<V>, d2: Vec<f64>,
    /// Forces by family (N) and torques (N m), now and at the step before.
    f: Vec<[V; 3]>, fp: Vec<[V; 3]>, t: Vec<V>, tp: Vec<V>,
    /// Masses, inverse masses and inertias (zero for a member) and groups (`u32::MAX`: free).
    mass: Vec<f64>, im: Vec<f64>, ii: Vec<f64>, group: Vec<u32>,
    /// Positions at the last neighbour build, and the members' reference positions.
    built: Vec<V>, reference: Vec<V>,
}

/// Four particles, every field by component: `[component][particle]`.
#[derive(Clone, Copy, Default)]
#[repr(C, align(64))]
struct Block {
    x: [[f64; 4]; 3],
    v: [[f64; 4]; 3],
    w: [[f64; 4]; 3],
    v0: [[f64; 4]; 3],
    w0: [[f64; 4]; 3],
    sv: [[f64; 4]; 3],
    d2: [f64; 4],
    f: [[[f64; 4]; 3]; 3],
    fp: [[[f64; 4]; 3]; 3],
    t: [[f64; 4]; 3],
    tp: [[f64; 4]; 3],
    mass: [f64; 4],
    im: [f64; 4],
    ii: [f64; 4],
    /// The group of a member (0 or 1), unread for a free particle.
    group: [f64; 4],
    built: [[f64; 4]; 3],
    reference: [[f64; 4]; 3],
}

/// The model's ledger sums (work by family, external work, work on the free particles), kept
/// one of two ways:
/// - lane by lane (`work`, `external`, `on_free`);
/// - in the engine's order, particle after particle (`in_order`: `[work N, T, D, external]`
///   and `[on free, 0, 0, 0]`, the lanes of the engine's two registers).
#[derive(Clone, Copy, Default)]
struct LaneSums {
    work: [[f64; 4]; 3],
    external: [f64; 4],
    on_free: [f64; 4],
    in_order: [[f64; 4]; 2],
}

impl LaneSums {
    /// `[work N, work T, work D, external, on free]`: the sums in order, or each sum's lanes
    /// added in pairs.
    fn totals(&self, in_order: bool) -> [f64; 5] {
        if in_order {
            let [a, b] = self.in_order;
            return [a[0], a[1], a[2], a[3], b[0]];
        }
        let add = |a: [f64; 4]| (a[0] + a[1]) + (a[2] + a[3]);
        [add(self.work[0]), add(self.work[1]), add(self.work[2]), add(self.external), add(self.on_free)]
    }
}

/// The constants of the model's step.
struct Step {
    h: f64,
    lo: V,
    len: V,
    /// `0.999 999 L`: the wrap's near case.
    inner: V,
    periodic: [bool; 3],
    groups: [GroupStep; 2],
    limit: f64,
}

/// A linear congruential generator of numbers in [0, 1).
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn vecs(&mut self, scale: f64) -> Vec<V> {
        (0..N).map(|_| [0; 3].map(|_| scale * (self.next() - 0.5))).collect()
    }
    fn families(&mut self) -> Vec<[V; 3]> {
        let (n, t, d) = (self.vecs(1e-14), self.vecs(1e-14), self.vecs(1e-15));
        (0..N).map(|i| [n[i], t[i], d[i]]).collect()
    }
}

fn particles() -> Aos {
    let mut g = Lcg(12345);
    let x = g.vecs(1e-3);
    let member = |i: usize| !(WALL..N - WALL).contains(&i);
    let mass = vec![5.8e-10; N];
    Aos {
        built: x.clone(),
        reference: x.clone(),
        x,
        v: g.vecs(1e-7),
        w: g.vecs(1e-2),
        v0: g.vecs(1e-7),
        w0: g.vecs(1e-2),
        sv: g.vecs(1e-7),
        d2: vec![0.0; N],
        f: g.families(),
        fp: g.families(),
        t: g.vecs(1e-24),
        tp: g.vecs(1e-24),
        im: (0..N).map(|i| if member(i) { 0.0 } else { 1.0 / mass[i] }).collect(),
        ii: (0..N).map(|i| if member(i) { 0.0 } else { 1.0 / 3.7e-19 }).collect(),
        group: (0..N).map(|i| if member(i) { u32::from(i >= N - WALL) } else { u32::MAX }).collect(),
        mass,
    }
}

fn domain() -> Domain {
    Domain { lo: [-5e-4; 3], hi: [5e-4; 3], periodic: [true, false, true] }
}

fn groups() -> [GroupStep; 2] {
    [0.0, 1.0].map(|k| GroupStep { d1: [2e-10 * k, 0.0, 0.0], centre: [0.0; 3], v: [0.1 * k, 0.0, 0.0], v_step: [0.1 * k, 0.0, 0.0] })
}

fn blocks_of(p: &Aos) -> Vec<Block> {
    let mut out = vec![Block::default(); N / 4];
    for i in 0..N {
        let (q, l) = (&mut out[i / 4], i % 4);
        for c in 0..3 {
            (q.x[c][l], q.v[c][l], q.w[c][l], q.v0[c][l], q.w0[c][l]) = (p.x[i][c], p.v[i][c], p.w[i][c], p.v0[i][c], p.w0[i][c]);
            (q.sv[c][l], q.t[c][l], q.tp[c][l], q.built[c][l], q.reference[c][l]) = (p.sv[i][c], p.t[i][c], p.tp[i][c], p.built[i][c], p.reference[i][c]);
            for m in 0..3 {
                (q.f[m][c][l], q.fp[m][c][l]) = (p.f[i][m][c], p.fp[i][m][c]);
            }
        }
        (q.d2[l], q.mass[l], q.im[l], q.ii[l]) = (p.d2[i], p.mass[i], p.im[i], p.ii[i]);
        q.group[l] = if p.group[i] == u32::MAX { 0.0 } else { p.group[i] as f64 };
    }
    out
}

/// The engine's end of a step, chunk by chunk, and its sums.
fn engine_step(p: &mut Aos, world: &World) -> StepSums {
    let setup = DriftSetup {
        inv_mass: &p.im,
        inv_inertia: &p.ii,
        group: &p.group,
        gravity: [0.0; 3],
        dt: DT,
        domain: &world.domain,
        groups: &world.groups,
        reference: &p.reference,
        search: &world.search,
    };
    let working = Ledger::working_from([true; 3], [true; 3], false);
    let mut sums = StepSums::default();
    let mut moved = false;
    for start in (0..N).step_by(PARTICLE_CHUNK) {
        let c = start..(start + PARTICLE_CHUNK).min(N);
        let mut run = ParticleRun {
            v0: &p.v0[c.clone()],
            v: &mut p.v[c.clone()],
            w0: &p.w0[c.clone()],
            w: &mut p.w[c.clone()],
            f_prev: &p.fp[c.clone()],
            f_now: &p.f[c.clone()],
            t_prev: &p.tp[c.clone()],
            t_now: &p.t[c.clone()],
            mass: &p.mass[c.clone()],
            inv_mass: &p.im[c.clone()],
            inv_inertia: &p.ii[c.clone()],
        };
        sums.kick_and_add_run(&mut run, &working, [0.0; 3], DT);
        let run = DriftRun {
            first: start,
            x: &mut p.x[c.clone()],
            v: &mut p.v[c.clone()],
            w: &mut p.w[c.clone()],
            v0: &mut p.v0[c.clone()],
            w0: &mut p.w0[c.clone()],
            step_velocity: &mut p.sv[c.clone()],
            moved2: &mut p.d2[c.clone()],
            force: &p.f[c.clone()],
            torque: &p.t[c],
        };
        moved |= setup.kick_drift_run(run);
    }
    black_box(moved);
    sums
}

/// The first five numbers of a `StepSums`'s debug form (work by family, external, on free).
fn numbers_of(s: &str) -> [f64; 5] {
    let numbers: Vec<f64> = s.split(|c: char| !(c.is_ascii_digit() || "+-.eE".contains(c))).filter_map(|t| t.parse().ok()).collect();
    assert!(numbers.len() >= 5, "no sums in {s}");
    [numbers[0], numbers[1], numbers[2], numbers[3], numbers[4]]
}

/// The model's end of a step over the blocks, its sums in the engine's order where `IN_ORDER`
/// (each block's terms transposed and added particle after particle, as the engine does), else
/// lane by lane; whether a particle passed the rebuild limit, and the count of lanes that
/// would need the wrap's far case.
#[target_feature(enable = "avx2")]
fn model_step<const IN_ORDER: bool>(blocks: &mut [Block], s: &Step, sums: &mut LaneSums) -> (bool, usize) {
    let zero = F4::splat(0.0);
    let (h, dt) = (F4::splat(s.h), F4::splat(DT));
    let mut work = [F4::new(sums.work[0]), F4::new(sums.work[1]), F4::new(sums.work[2])];
    let (mut external, mut on_free) = (F4::new(sums.external), F4::new(sums.on_free));
    let mut in_order = [F4::new(sums.in_order[0]), F4::new(sums.in_order[1])];
    let mut moved = zero.gt(zero);
    let mut far = 0;
    for q in blocks.iter_mut() {
        let im = F4::new(q.im);
        let free = im.gt(zero);
        let top = F4::new(q.group).gt(F4::splat(0.5));
        let (hm, hi) = (h * im, h * F4::new(q.ii));
        let (mut vbar, mut wbar, mut vk) = ([zero; 3], [zero; 3], [zero; 3]);
        for c in 0..3 {
            // The second half kick (integrator::kick_one), then the next step's first.
            let total = (F4::new(q.f[0][c]) + F4::new(q.f[1][c])) + F4::new(q.f[2][c]);
            let kick = total * hm + 0.0;
            let (vh, wh, tq) = (F4::new(q.v[c]), F4::new(q.w[c]), F4::new(q.t[c]));
            let v1 = free.select(vh + kick, vh);
            let w1 = free.select(wh + hi * tq, wh);
            vbar[c] = (F4::new(q.v0[c]) + v1) * 0.5;
            wbar[c] = (F4::new(q.w0[c]) + w1) * 0.5;
            q.v0[c] = v1.to_array();
            q.w0[c] = w1.to_array();
            let pick = |f: fn(&GroupStep) -> V| top.select(F4::splat(f(&s.groups[1])[c]), F4::splat(f(&s.groups[0])[c]));
            let v_next = free.select(v1 + kick, pick(|g| g.v));
            vk[c] = v_next;
            q.v[c] = v_next.to_array();
            q.sv[c] = free.select(v_next, pick(|g| g.v_step)).to_array();
            q.w[c] = free.select(w1 + hi * tq, zero).to_array();
        }
        // The ledger's trapezoids (StepSums::add_particle), gravity being zero.
        let (mut on_i, mut dw) = (zero, [zero; 3]);
        for m in 0..3 {
            let mean = |c: usize| (F4::new(q.fp[m][c]) + F4::new(q.f[m][c])) * 0.5;
            dw[m] = dt * (mean(0) * vbar[0] + mean(1) * vbar[1] + mean(2) * vbar[2]);
            on_i = on_i + dw[m];
        }
        let tmean = |c: usize| (F4::new(q.tp[c]) + F4::new(q.t[c])) * 0.5;
        let torque_work = dt * (tmean(0) * wbar[0] + tmean(1) * wbar[1] + tmean(2) * wbar[2]);
        let (torque_term, external_term, on_term) = (free.select(torque_work, zero), free.select(zero, -on_i), free.select(on_i + torque_work, zero));
        if IN_ORDER {
            // As `ledger::lanes`: each particle's family works and external work, then its
            // torque work, and its work on it, particle after particle.
            let rows = F4::transpose4([dw[0], dw[1], dw[2], external_term]);
            let torque_rows = F4::transpose4([zero, torque_term, zero, zero]);
            let on_rows = F4::transpose4([on_term, zero, zero, zero]);
            for l in 0..4 {
                in_order[0] = in_order[0] + rows[l];
                in_order[0] = in_order[0] + torque_rows[l];
                in_order[1] = in_order[1] + on_rows[l];
            }
        } else {
            for m in 0..3 {
                work[m] = work[m] + dw[m];
            }
            work[1] = work[1] + torque_term;
            external = external + external_term;
            on_free = on_free + on_term;
        }
        // The drift, the wrap's near case and the squared displacement.
        let mut d2 = zero;
        for c in 0..3 {
            let d1 = top.select(F4::splat(s.groups[1].d1[c]), F4::splat(s.groups[0].d1[c]));
            let a = free.select(F4::new(q.x[c]) + dt * vk[c], F4::new(q.reference[c]) + d1);
            let at = if s.periodic[c] {
                let (lo, len) = (F4::splat(s.lo[c]), F4::splat(s.len[c]));
                let t = a - lo;
                let near: M4 = t.lt(F4::splat(s.inner[c])).and(t.gt(F4::splat(-s.inner[c])));
                far += (!near).to_array().iter().filter(|&&b| b).count();
                let t = t.ge(zero).select(t, t + len);
                lo + t.ge(len).select(t - len, t)
            } else {
                a
            };
            q.x[c] = at.to_array();
            let e = at - F4::new(q.built[c]);
            d2 = d2 + e * e;
        }
        q.d2 = d2.to_array();
        moved = moved.or(d2.gt(F4::splat(s.limit)));
    }
    for m in 0..3 {
        sums.work[m] = work[m].to_array();
    }
    (sums.external, sums.on_free) = (external.to_array(), on_free.to_array());
    sums.in_order = [in_order[0].to_array(), in_order[1].to_array()];
    (moved.any(), far)
}

fn model_constants() -> Step {
    let d = domain();
    let len = [0, 1, 2].map(|c| d.hi[c] - d.lo[c]);
    Step { h: 0.5 * DT, lo: d.lo, len, inner: len.map(|l| 0.999_999 * l), periodic: d.periodic, groups: groups(), limit: NeighbourSearch::new(1e-7, 4e-6).rebuild_limit2() }
}

/// What the engine's drift reads besides the particles: the box, the groups' step and the
/// positions at the last neighbour build.
struct World {
    domain: Domain,
    groups: [GroupStep; 2],
    search: NeighbourSearch,
}

fn world_of(p: &Aos) -> World {
    let mut search = NeighbourSearch::new(1e-7, 4e-6);
    search.reference = p.built.clone();
    World { domain: domain(), groups: groups(), search }
}

/// One step of the engine and of the model (each order of its sums) from the same state: the
/// model's per-particle outputs must be the engine's bit for bit, and so must its sums in the
/// engine's order; its sums lane by lane must agree within 1e-12.
fn check() {
    let mut p = particles();
    let start = blocks_of(&p);
    let world = world_of(&p);
    let engine = numbers_of(&format!("{:?}", engine_step(&mut p, &world)));
    let expect = blocks_of(&p);
    let outputs = |b: &[Block]| b.iter().map(|q| format!("{:?}", (q.x, q.v, q.w, q.v0, q.w0, q.sv, q.d2))).collect::<Vec<_>>();
    for in_order in [true, false] {
        let (mut blocks, mut sums) = (start.clone(), LaneSums::default());
        // SAFETY: main checked AVX2.
        let (_, far) = unsafe { if in_order { model_step::<true>(&mut blocks, &model_constants(), &mut sums) } else { model_step::<false>(&mut blocks, &model_constants(), &mut sums) } };
        assert_eq!(far, 0, "a lane beyond the wrap's near case");
        assert!(outputs(&blocks) == outputs(&expect), "the model's per-particle outputs differ from the engine's");
        for (k, (a, b)) in sums.totals(in_order).iter().zip(engine).enumerate() {
            if in_order {
                assert_eq!(a.to_bits(), b.to_bits(), "sum {k} in the engine's order: model {a:e}, engine {b:e}");
            } else {
                assert!((a - b).abs() <= 1e-12 * b.abs().max(1e-300), "sum {k} lane by lane: model {a:e}, engine {b:e}");
            }
        }
    }
    println!("check: one step, the model's positions, velocities, spins, copies and displacements bit for bit the engine's; its sums in the engine's order bit for bit, lane by lane within 1e-12");
}

/// Median µs a step of `step` over `rounds` rounds, each step after 4 MiB of other writes when
/// `cold`.
fn time(rounds: usize, cold: bool, mut step: impl FnMut()) -> f64 {
    let mut junk = vec![0u8; 4 << 20];
    let steps = if cold { STEPS / 8 } else { STEPS };
    let mut medians = Vec::with_capacity(rounds);
    for _ in 0..rounds {
        let mut total = 0.0;
        for k in 0..steps {
            if cold {
                junk.fill(k as u8);
                black_box(&mut junk);
            }
            let t0 = Instant::now();
            step();
            total += t0.elapsed().as_secs_f64();
        }
        medians.push(total / steps as f64 * 1e6);
    }
    medians.sort_by(f64::total_cmp);
    medians[rounds / 2]
}

fn main() {
    let rounds = powderdamp_bench::rounds_arg(15);
    if !(std::arch::is_x86_feature_detected!("avx2") && powderdamp_engine::isa::wide()) {
        eprintln!("end_probe needs AVX2 (and POWDERDAMP_BASELINE not set to 1)");
        std::process::exit(2);
    }
    check();
    let s = model_constants();
    for cold in [false, true] {
        let mut p = particles();
        let world = world_of(&p);
        let engine = time(rounds, cold, || {
            black_box(engine_step(&mut p, &world));
        });
        let mut models = [0.0; 2];
        for (in_order, t) in [true, false].into_iter().zip(&mut models) {
            let (mut blocks, mut sums) = (blocks_of(&particles()), LaneSums::default());
            *t = time(rounds, cold, || {
                // SAFETY: AVX2 checked above.
                black_box(unsafe { if in_order { model_step::<true>(&mut blocks, &s, &mut sums) } else { model_step::<false>(&mut blocks, &s, &mut sums) } });
            });
        }
        let words = if cold { "each after 4 MiB of other writes" } else { "step after step" };
        let [ordered, lanes] = models;
        println!(
            "{words}: engine {engine:.2} µs a step ({:.2} ns a particle); by component, sums in the engine's order {ordered:.2} µs ({:.2} ×), sums lane by lane {lanes:.2} µs ({:.2} ×)",
            engine * 1e3 / N as f64,
            engine / ordered,
            engine / lanes
        );
    }
}
