//! A step between neighbour rebuilds allocates nothing once a run is under way, on one thread
//! and on several (the "no allocation per step"): a counting allocator around the
//! system allocator. (A rebuild, every ~600 steps of the reference case, makes a few.)
//!
//! The runs compared share one team of threads, held by the test (`team::with_team`; a run
//! takes the caller's team of its size): a team of its own would start its helper threads
//! inside the count, and the standard library's start of a thread allocates a varying number
//! of times (a map of the threads' stack guards grows by nodes, with the number of threads
//! alive then: 36 or 38 allocations for eight threads).

mod common;

use powderdamp_engine::{Motion, Record};
use std::alloc::{GlobalAlloc, Layout, System as Heap};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);
/// While set, the sizes (bytes) of the first allocations are kept, `KEPT` counting them: for
/// the message of a failure.
static KEEP_SIZES: AtomicBool = AtomicBool::new(false);
static KEPT: AtomicUsize = AtomicUsize::new(0);
static SIZES: [AtomicUsize; 16] = [const { AtomicUsize::new(0) }; 16];

/// Count an allocation of `size` bytes.
fn count(size: usize) {
    ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
    if KEEP_SIZES.load(Ordering::Relaxed) {
        if let Some(slot) = SIZES.get(KEPT.fetch_add(1, Ordering::Relaxed)) {
            slot.store(size, Ordering::Relaxed);
        }
    }
}

// SAFETY: every call goes to the system allocator unchanged; only a count is kept.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count(layout.size());
        unsafe { Heap.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { Heap.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count(new_size);
        unsafe { Heap.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static COUNTING: Counting = Counting;

/// Allocations during `steps` steps of a run (recording nothing), after a first run long
/// enough for every scratch buffer to be made (two windows of the threads' shares), with the
/// sizes of the first 16 (bytes).
fn allocations_of_steps(threads: usize, steps: u64, motions: &[Motion]) -> (usize, Vec<usize>) {
    // 1 000 touching spheres (10 nm overlaps), slow: no neighbour rebuild in the runs; its
    // first layers the groups of `motions`.
    let mut s = common::lattice_with_groups(10, -10e-9, 0.02, 0.0, motions);
    s.threads = Some(threads);
    let mut rec = Record::default();
    s.run(2 * powderdamp_engine::load_share::WINDOW + 2, 1_000_000, &[], &mut rec).unwrap();
    let (before, builds) = (ALLOCATIONS.load(Ordering::Relaxed), s.search.builds);
    KEPT.store(0, Ordering::Relaxed);
    KEEP_SIZES.store(true, Ordering::Relaxed);
    s.run(steps, 1_000_000, &[], &mut rec).unwrap();
    KEEP_SIZES.store(false, Ordering::Relaxed);
    let after = ALLOCATIONS.load(Ordering::Relaxed);
    let kept = KEPT.load(Ordering::Relaxed).min(SIZES.len());
    let sizes = SIZES[..kept].iter().map(|z| z.load(Ordering::Relaxed)).collect();
    assert_eq!(s.search.builds, builds, "steps between rebuilds are counted");
    assert!(s.forces.totals.n_contacts > 1000, "contacts must form: {}", s.forces.totals.n_contacts);
    (after - before, sizes)
}

/// The allocations a run makes once (a few, on several threads) are allowed; a step's are
/// not: a run of 210 steps allocates exactly as many times as one of 10.
#[test]
fn steps_allocate_nothing() {
    // One test, so that no other test's allocations fall between the counts. Two and eight:
    // the largest thread counts of each size of the hand-overs' parts on the stack.
    // And, on one and two threads, with two layers moved as walls are (two groups), and with
    // one layer on a spring (a group integrated from its force: steps without their first
    // half made ahead).
    let walls = [Motion::Fixed, Motion::ConstantVelocity { velocity: [0.01, 0.0, 0.0] }];
    let spring = [Motion::Spring { axis: 1, mass: 1e-9, stiffness: 1.0, rest: 0.0, velocity: 0.0, start: 0.0 }];
    for (threads, motions) in
        [(1, &[][..]), (2, &[]), (3, &[]), (8, &[]), (1, &walls), (2, &walls), (1, &spring), (2, &spring)]
    {
        let ((short, short_sizes), (long, long_sizes)) = powderdamp_engine::team::with_team(threads, || {
            (allocations_of_steps(threads, 10, motions), allocations_of_steps(threads, 210, motions))
        });
        let groups = motions.len();
        assert_eq!(long, short, "{threads} thread(s), {groups} groups: {short} allocations in a run of 10 steps, {long} in one of 210 (the first ones' bytes: {short_sizes:?} and {long_sizes:?})");
    }
}
