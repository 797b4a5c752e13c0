//! What the end of a step (without the scatter) costs with the particles stored by component
//! in blocks of four (docs/performance-log.md, "Twenty-fourth stop"). It times two versions on the
//! same 832 particles:
//! - the arrays' passes, as the engine ran them before the blocks (and as
//!   `blocks::end_of_step_on_arrays` still does, the blocks' reference), chunk by chunk of 32:
//!   `StepSums::kick_and_add_run` (the second half kick and the ledger's sums), then
//!   `DriftSetup::kick_drift_run` (the next step's first half kick, the drift, the wrap and the
//!   squared displacement since the last neighbour build). Both work on `[f64; 3]` arrays and
//!   bring four particles into lanes by transposes;
//! - `blocks::end_of_step` on the same particles in `blocks::Block`s, chunk by chunk too, as the
//!   engine runs it now. It does the same arithmetic with each component's four numbers
//!   together, so nothing is transposed on the way in, and adds each particle's terms to the
//!   sums in the same order; it also writes the positions, spins, step velocities and
//!   displacements into arrays by particle, for the pair loop (`blocks::Drifted`).
//!
//! The probe first checks one step from the same state: every per-particle output and every
//! chunk's sums must be the same bits (the engine's unit test `blocks::tests` checks every
//! path on random runs). It then times each version step after step, and each step after 4 MiB
//! of other writes, so that the data come from beyond the core's caches, as in the engine,
//! whose pair loop runs between two ends of a step.
//!
//! 160 particles are wall members, the first and last 80, as in the spatially sorted reference
//! cell. The magnitudes are small enough that no particle leaves the rebuild limit or the box
//! over the timed steps.
//!
//! It also times the blocks' fill from the arrays and their write-back (`blocks::load`,
//! `blocks::unload`), which every step that does not start drifted or does not drift ahead
//! makes (a recorded step, the last of a run).
//!
//! `cargo run --release -p powderdamp-bench --example end_probe -- [ROUNDS]` (default 15)

use powderdamp_engine::blocks::{self, Block, Drifted, EndOfStep, Given, Motion};
use powderdamp_engine::chunks::PARTICLE_CHUNK;
use powderdamp_engine::domain::Domain;
use powderdamp_engine::integrator::{DriftSetup, GroupStep};
use powderdamp_engine::ledger::{Ledger, StepSums};
use powderdamp_engine::neighbours::NeighbourSearch;
use std::hint::black_box;
use std::time::Instant;

type V = [f64; 3];
const N: usize = 832;
/// Wall members at each end of the storage order.
const WALL: usize = 80;
const DT: f64 = 2e-9;
/// Steps a round.
const STEPS: usize = 4_000;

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

/// The arrays of [`Given`]: forces by family and torques now and before, masses, inverse
/// masses and inertias (zero for a member), groups (`u32::MAX`: free), positions at the last
/// neighbour build and the members' references.
struct Inputs {
    f: [Vec<[V; 3]>; 2],
    t: [Vec<V>; 2],
    scalars: [Vec<f64>; 3],
    group: Vec<u32>,
    built: Vec<V>,
}

impl Inputs {
    fn given(&self) -> Given<'_> {
        let [mass, inv_mass, inv_inertia] = &self.scalars;
        Given {
            f_now: &self.f[0],
            f_prev: &self.f[1],
            t_now: &self.t[0],
            t_prev: &self.t[1],
            mass,
            inv_mass,
            inv_inertia,
            group: &self.group,
            built: &self.built,
            reference: &self.built,
        }
    }
}

fn particles() -> (Motion, Inputs) {
    let mut g = Lcg(12345);
    let x = g.vecs(1e-3);
    let member = |i: usize| !(WALL..N - WALL).contains(&i);
    let motion = Motion {
        vectors: [x.clone(), g.vecs(1e-7), g.vecs(1e-2), g.vecs(1e-7), g.vecs(1e-2), g.vecs(1e-7)],
        moved2: vec![0.0; N],
    };
    let inputs = Inputs {
        f: [g.families(), g.families()],
        t: [g.vecs(1e-24), g.vecs(1e-24)],
        scalars: [
            vec![5.8e-10; N],
            (0..N).map(|i| if member(i) { 0.0 } else { 1.0 / 5.8e-10 }).collect(),
            (0..N).map(|i| if member(i) { 0.0 } else { 1.0 / 3.7e-19 }).collect(),
        ],
        group: (0..N).map(|i| if member(i) { u32::from(i >= N - WALL) } else { u32::MAX }).collect(),
        built: x,
    };
    (motion, inputs)
}

/// The box, the groups' step and the neighbour search the first half reads.
struct World {
    domain: Domain,
    groups: [GroupStep; 2],
    search: NeighbourSearch,
}

fn world_of(i: &Inputs) -> World {
    let mut search = NeighbourSearch::new(1e-7, 4e-6);
    search.reference = i.built.clone();
    let groups = [0.0, 1.0].map(|k| GroupStep {
        d1: [2e-10 * k, 0.0, 0.0],
        centre: [0.0; 3],
        v: [0.1 * k, 0.0, 0.0],
        v_step: [0.1 * k, 0.0, 0.0],
    });
    World { domain: Domain { lo: [-5e-4; 3], hi: [5e-4; 3], periodic: [true, false, true] }, groups, search }
}

/// Run `f` with the end of a step's setup for these inputs.
fn with_setup<R>(i: &Inputs, world: &World, f: impl FnOnce(&EndOfStep) -> R) -> R {
    let g = i.given();
    let next = DriftSetup {
        inv_mass: g.inv_mass,
        inv_inertia: g.inv_inertia,
        group: g.group,
        gravity: [0.0; 3],
        dt: DT,
        domain: &world.domain,
        groups: &world.groups,
        reference: g.reference,
        search: &world.search,
    };
    f(&EndOfStep {
        working: Ledger::working_from([true; 3], [true; 3], false),
        gravity: [0.0; 3],
        dt: DT,
        now: 0,
        next: Some(&next),
        clear_next: true,
    })
}

/// The arrays the blocks' end of a step writes besides the blocks ([`Drifted`]), and its
/// rebuild flags.
struct Outputs {
    moved: Vec<bool>,
    moved2: Vec<f64>,
    vectors: [Vec<V>; 3],
}

impl Outputs {
    fn new() -> Self {
        Outputs {
            moved: vec![false; N.div_ceil(PARTICLE_CHUNK)],
            moved2: vec![0.0; N],
            vectors: [0; 3].map(|_| vec![[0.0; 3]; N]),
        }
    }

    /// [`blocks::end_of_step`] of `b` into these.
    fn end_of_step(&mut self, b: &mut [Block], e: &EndOfStep, sums: &mut [StepSums]) -> bool {
        let [x, w, sv] = &mut self.vectors;
        blocks::end_of_step(
            b,
            N,
            e,
            sums,
            (&mut self.moved, Drifted { moved2: &mut self.moved2, x, w, step_velocity: sv }),
        )
    }
}

/// One step of each from the same state: every output and every chunk's sums must be the
/// same bits.
fn check() {
    let (mut motion, inputs) = particles();
    let world = world_of(&inputs);
    let mut blocks = blocks::blocks_of(&motion, &inputs.given());
    let chunks = N.div_ceil(PARTICLE_CHUNK);
    let (mut engine, mut by_blocks) = (vec![StepSums::default(); chunks], vec![StepSums::default(); chunks]);
    let mut out = Outputs::new();
    with_setup(&inputs, &world, |e| {
        blocks::end_of_step_on_arrays(&mut motion, &inputs.given(), e, &mut engine, &mut []);
        out.end_of_step(&mut blocks, e, &mut by_blocks);
    });
    assert_eq!(format!("{engine:?}"), format!("{by_blocks:?}"), "the chunks' sums differ");
    let bits = |m: &Motion| {
        format!(
            "{:?}",
            (
                m.vectors.iter().flatten().flatten().map(|z| z.to_bits()).collect::<Vec<_>>(),
                m.moved2.iter().map(|d| d.to_bits()).collect::<Vec<_>>()
            )
        )
    };
    assert!(
        bits(&blocks::motion_of(&blocks, &out.moved2)) == bits(&motion),
        "the blocks' outputs differ from the arrays'"
    );
    let [x, w, sv] = &out.vectors;
    assert!(
        [x, w, sv] == [&motion.vectors[0], &motion.vectors[2], &motion.vectors[5]],
        "the drifted arrays differ from the arrays'"
    );
    println!("check: one step, every output and every chunk's sums the same bits in both");
}

/// Median µs a step of `step` over `rounds` rounds, each step after 4 MiB of other writes when
/// `cold`.
fn time<R>(rounds: usize, cold: bool, mut step: impl FnMut() -> R) -> f64 {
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
            black_box(step());
            total += t0.elapsed().as_secs_f64();
        }
        medians.push(total / steps as f64 * 1e6);
    }
    medians.sort_by(f64::total_cmp);
    medians[rounds / 2]
}

/// Times the blocks' fill from the arrays and their write-back (`blocks::load`, `blocks::unload`),
/// which a step that does not start drifted and one that does not drift ahead make.
fn fill_and_write_back(rounds: usize) {
    let (mut motion, inputs) = particles();
    let mut b: Vec<Block> = blocks::blocks_of(&motion, &inputs.given());
    let (mut f, mut t) = (inputs.f.clone(), inputs.t.clone());
    let fill =
        time(rounds, false, || blocks::load(&mut b, motion.vectors.each_ref().map(|v| &v[..]), &inputs.given(), 0));
    let back = time(rounds, false, || {
        let [f_now, f_prev] = &mut f;
        let [t_now, t_prev] = &mut t;
        let [a, v, w, v0, w0, sv] = &mut motion.vectors;
        let to = blocks::Unloaded { vectors: [a, v, w, v0, w0, sv], f_now, f_prev, t_now, t_prev };
        blocks::unload(&b, to, 0)
    });
    println!(
        "fill {fill:.2} µs, write-back {back:.2} µs ({:.2} ns a particle together)",
        (fill + back) * 1e3 / N as f64
    );
}

fn main() {
    let rounds = powderdamp_bench::rounds_arg(15);
    if !powderdamp_engine::isa::wide() {
        eprintln!("end_probe needs AVX2 (and POWDERDAMP_BASELINE not set to 1)");
        std::process::exit(2);
    }
    check();
    let chunks = N.div_ceil(PARTICLE_CHUNK);
    fill_and_write_back(rounds);
    for cold in [false, true] {
        let (mut motion, inputs) = particles();
        let world = world_of(&inputs);
        let mut sums = vec![StepSums::default(); chunks];
        let given = inputs.given();
        let engine = with_setup(&inputs, &world, |e| {
            time(rounds, cold, || black_box(blocks::end_of_step_on_arrays(&mut motion, &given, e, &mut sums, &mut [])))
        });
        let (motion, inputs) = particles();
        let mut b: Vec<Block> = blocks::blocks_of(&motion, &inputs.given());
        let mut out = Outputs::new();
        let by_blocks =
            with_setup(&inputs, &world, |e| time(rounds, cold, || black_box(out.end_of_step(&mut b, e, &mut sums))));
        let words = if cold { "each after 4 MiB of other writes" } else { "step after step" };
        println!(
            "{words}: the arrays' passes {engine:.2} µs a step ({:.2} ns a particle), blocks by component {by_blocks:.2} µs ({:.2} ns), {:.2} ×",
            engine * 1e3 / N as f64,
            by_blocks * 1e3 / N as f64,
            engine / by_blocks
        );
    }
}
