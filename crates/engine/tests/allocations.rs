//! A step allocates nothing once a run is under way, on one thread and on several (the
//! issue's "no allocation per step"): a counting allocator around the system allocator.

use powderdamp_engine::system::{ParticleInput, SystemConfig};
use powderdamp_engine::{Domain, Record, System};
use std::alloc::{GlobalAlloc, Layout, System as Heap};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: every call goes to the system allocator unchanged; only a count is kept.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { Heap.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { Heap.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { Heap.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static COUNTING: Counting = Counting;

/// A periodic cubic lattice of touching adhesive spheres with small random velocities.
fn lattice(n: usize) -> System {
    let r = 40e-6;
    let spacing = 2.0 * r - 10e-9;
    let l = n as f64 * spacing;
    let mut s: u64 = 99;
    let mut next = || {
        s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let mut input = ParticleInput::default();
    for i in 0..n * n * n {
        let (x, y, z) = (i % n, (i / n) % n, i / (n * n));
        input.position.push([x as f64 * spacing, y as f64 * spacing, z as f64 * spacing]);
        input.velocity.push([0.02 * next(), 0.02 * next(), 0.02 * next()]);
        input.omega.push([0.0; 3]);
        input.radius.push(r * (1.0 + 0.002 * next()));
        input.material.push(0);
        input.group.push(None);
    }
    let config = SystemConfig { domain: Domain { lo: [0.0; 3], hi: [l; 3], periodic: [true; 3] }, ..Default::default() };
    System::new(config, input).unwrap()
}

/// Allocations during `steps` steps of a run (recording nothing), after a first run long
/// enough for every scratch buffer to be made (two windows of the threads' shares).
fn allocations_of_steps(threads: usize, steps: u64) -> usize {
    let mut s = lattice(10);
    s.threads = Some(threads);
    let mut rec = Record::default();
    s.run(2 * powderdamp_engine::load_share::WINDOW + 2, 1_000_000, &[], &mut rec).unwrap();
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    s.run(steps, 1_000_000, &[], &mut rec).unwrap();
    let after = ALLOCATIONS.load(Ordering::Relaxed);
    assert!(s.forces.totals.n_contacts > 1000, "contacts must form: {}", s.forces.totals.n_contacts);
    after - before
}

/// The allocations of a run that do not grow with its steps are allowed (none are made now);
/// a step's are not: a run of 210 steps allocates no more than one of 10.
#[test]
fn steps_allocate_nothing() {
    // One test, so that no other test's allocations fall between the counts.
    for threads in [1, 2, 3] {
        let (short, long) = (allocations_of_steps(threads, 10), allocations_of_steps(threads, 210));
        assert_eq!(long, short, "{threads} thread(s): {short} allocations in a run of 10 steps, {long} in one of 210");
    }
}
