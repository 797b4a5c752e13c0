//! A team of spinning threads for the short parallel phases of a step.
//!
//! A step of the reference shear cell lasts tens of microseconds, split into phases of a few
//! to some tens. Waking a sleeping worker for each phase costs about as much as the phase on
//! this class of machine: measured with rayon, two threads were no faster than one (1.4× on
//! back-to-back 110 µs phases, none on the real step), while two threads that spin between
//! phases run them 1.6–1.95× faster (`cargo run --release -p powderdamp-bench --example
//! spin_probe`). [`with_team`] therefore keeps `threads − 1` helpers spinning for the length
//! of one [`crate::System::run`]; [`Team::run`] hands each of them one block of a phase and
//! does block 0 itself. Block `b` always goes to the same thread, so its data stay in that
//! core's cache. Which thread does a block never changes a result: the callers fix their
//! arithmetic per chunk ([`crate::chunks`]).
//!
//! The helpers spin only while a run is in progress, and yield after a few microseconds of
//! waiting (so that more threads than free cores still make progress, if slowly).

use std::cell::{Cell, UnsafeCell};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// A job: run block `b`.
type Job<'a> = &'a (dyn Fn(usize) + Sync);

struct Shared {
    /// Jobs posted so far.
    posted: AtomicUsize,
    /// Blocks finished by helpers so far (over all jobs).
    finished: AtomicUsize,
    /// A helper's block panicked.
    panicked: AtomicBool,
    stop: AtomicBool,
    /// The current job, valid while `posted` is ahead of what the helpers have finished.
    job: UnsafeCell<Option<Job<'static>>>,
}

// SAFETY: `job` is written only by the posting thread while every helper is idle (all blocks
// of the previous job finished) and read by helpers only after they observe the new `posted`
// value (Release/Acquire), so there is never a concurrent read and write.
unsafe impl Sync for Shared {}

/// Handle to a running team (see the module docs).
pub struct Team {
    shared: *const Shared,
    threads: usize,
}

thread_local! {
    /// The team of the run in progress on this thread, if any.
    static CURRENT: Cell<*const Team> = const { Cell::new(std::ptr::null()) };
}

impl Team {
    /// Number of threads, the caller included.
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// Run `f(b)` for every block `b < threads`: block 0 here, block `b` on helper `b`;
    /// returns when all are done. A panic in a helper's block is raised here.
    pub fn run(&self, f: &(dyn Fn(usize) + Sync)) {
        // SAFETY: the team (and so `shared`) lives for the whole of `with_team`'s body, which
        // is the only place a `Team` is reachable from.
        let shared = unsafe { &*self.shared };
        let helpers = self.threads - 1;
        if helpers == 0 {
            return f(0);
        }
        // SAFETY: every helper finished the previous job (checked below before returning),
        // so none reads `job` now. The lifetime is erased for the slot only: `f` outlives its
        // use because this function waits for every block before it returns.
        unsafe {
            *shared.job.get() = Some(std::mem::transmute::<Job<'_>, Job<'static>>(f));
        }
        let target = (shared.posted.fetch_add(1, Ordering::Release) + 1) * helpers;
        let mine = catch_unwind(AssertUnwindSafe(|| f(0)));
        let mut spins = 0u32;
        while shared.finished.load(Ordering::Acquire) < target {
            backoff(&mut spins);
        }
        if let Err(e) = mine {
            std::panic::resume_unwind(e);
        }
        if shared.panicked.load(Ordering::Acquire) {
            panic!("a thread of the team panicked in its block");
        }
    }

    /// Run `a(b)` for every block `b < threads`, then, once every block's `a` has returned,
    /// `b(b)` for every block, in one hand-over: each thread goes from its `a` to its `b` as
    /// soon as the last `a` is done (a meeting point in the job, [`Meeting`]), without the
    /// return to the caller and the second posting that two [`Team::run`] calls take. Every
    /// write of any block's `a` happens before every block's `b` starts. A panic in an `a`
    /// skips every `b` and is raised here, as in [`Team::run`].
    pub fn run_two(&self, a: &(dyn Fn(usize) + Sync), b: &(dyn Fn(usize) + Sync)) {
        let meeting = Meeting::new(self.threads);
        self.run(&|block| {
            let first = catch_unwind(AssertUnwindSafe(|| a(block)));
            if meeting.arrive(first.is_ok()) {
                b(block);
            }
            if let Err(e) = first {
                std::panic::resume_unwind(e);
            }
        });
    }

    /// The team of the run in progress on this thread, if any.
    pub fn current<R>(body: impl FnOnce(Option<&Team>) -> R) -> R {
        let p = CURRENT.with(|c| c.get());
        // SAFETY: `CURRENT` points to a team only for the duration of that team's `with_team`
        // body on this thread, during which the `Team` is alive (an inner `with_team` sets it
        // back to the outer team, still alive, as it returns); it is reset before the team is
        // dropped.
        body(unsafe { p.as_ref() })
    }
}

/// Spin; after a few microseconds of waiting, also yield, so that a thread that waits for a
/// descheduled one (more threads than free cores) lets it run.
#[inline]
fn backoff(spins: &mut u32) {
    if *spins < SPINS_BEFORE_YIELD {
        *spins += 1;
        std::hint::spin_loop();
    } else {
        std::thread::yield_now();
    }
}

/// Where the blocks of a job wait for each other between two phases ([`Team::run_two`]), on a
/// cache line of its own (the threads spin on it).
#[repr(align(128))]
struct Meeting {
    /// Blocks arrived.
    arrived: AtomicUsize,
    /// A block's first phase panicked.
    failed: AtomicBool,
    blocks: usize,
}

impl Meeting {
    fn new(blocks: usize) -> Self {
        Meeting { arrived: AtomicUsize::new(0), failed: AtomicBool::new(false), blocks }
    }

    /// Arrive (`ok`: the first phase returned), wait for every block; whether all were ok.
    /// The Release of each arrival and the Acquire of the waits order every block's first
    /// phase before any block's second.
    fn arrive(&self, ok: bool) -> bool {
        if !ok {
            self.failed.store(true, Ordering::Release);
        }
        self.arrived.fetch_add(1, Ordering::AcqRel);
        let mut spins = 0u32;
        while self.arrived.load(Ordering::Acquire) < self.blocks {
            backoff(&mut spins);
        }
        !self.failed.load(Ordering::Acquire)
    }
}

/// Spins (about 10 ns each) before a waiting thread starts to yield.
const SPINS_BEFORE_YIELD: u32 = 1 << 12;

fn helper(shared: &Shared, block: usize) {
    let mut seen = 0;
    loop {
        let mut spins = 0u32;
        let posted = loop {
            let p = shared.posted.load(Ordering::Acquire);
            if p > seen || shared.stop.load(Ordering::Acquire) {
                break p;
            }
            backoff(&mut spins);
        };
        if posted == seen {
            return; // stopped
        }
        seen += 1;
        // SAFETY: the Acquire load of `posted` orders this read after the job's write.
        let job = unsafe { *shared.job.get() };
        if let Some(f) = job {
            if catch_unwind(AssertUnwindSafe(|| f(block))).is_err() {
                shared.panicked.store(true, Ordering::Release);
            }
        }
        shared.finished.fetch_add(1, Ordering::Release);
    }
}

/// Run `body` with a team of `threads` threads (this one and `threads − 1` spinning helpers)
/// set as this thread's current team (none for one thread); the team current before, if any,
/// is current again afterwards.
pub fn with_team<R>(threads: usize, body: impl FnOnce() -> R) -> R {
    let threads = threads.max(1);
    if threads == 1 {
        let _current = Current::set(std::ptr::null());
        return body();
    }
    let shared = Shared {
        posted: AtomicUsize::new(0),
        finished: AtomicUsize::new(0),
        panicked: AtomicBool::new(false),
        stop: AtomicBool::new(false),
        job: UnsafeCell::new(None),
    };
    let team = Team { shared: &shared, threads };
    std::thread::scope(|scope| {
        for b in 1..threads {
            let s = &shared;
            scope.spawn(move || helper(s, b));
        }
        // On the way out (a panic too): the team before current again, then the helpers stopped.
        struct Stop<'a>(&'a Shared);
        impl Drop for Stop<'_> {
            fn drop(&mut self) {
                self.0.stop.store(true, Ordering::Release);
            }
        }
        let _stop = Stop(&shared);
        let _current = Current::set(&team);
        body()
    })
}

/// This thread's current team set to another for as long as it lives, and the one before
/// given back when it is dropped.
struct Current(*const Team);

impl Current {
    fn set(team: *const Team) -> Current {
        Current(CURRENT.with(|c| c.replace(team)))
    }
}

impl Drop for Current {
    fn drop(&mut self) {
        CURRENT.with(|c| c.set(self.0));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Mutex;

    #[test]
    fn an_inner_team_gives_the_outer_one_back_and_one_thread_has_none() {
        let threads = || Team::current(|t| t.map(|t| t.threads()));
        assert_eq!(threads(), None);
        with_team(3, || {
            assert_eq!(threads(), Some(3));
            with_team(2, || assert_eq!(threads(), Some(2)));
            assert_eq!(threads(), Some(3), "the outer team again");
            with_team(1, || assert_eq!(threads(), None, "one thread: no team"));
            assert_eq!(threads(), Some(3));
        });
        assert_eq!(threads(), None);
    }

    #[test]
    fn every_block_runs_once_per_job_on_its_own_thread() {
        with_team(3, || {
            Team::current(|t| {
                let t = t.expect("a team is current");
                let seen = Mutex::new(Vec::new());
                for job in 0..100 {
                    t.run(&|b| seen.lock().unwrap().push((job, b, std::thread::current().id())));
                }
                let seen = seen.into_inner().unwrap();
                assert_eq!(seen.len(), 300);
                for b in 0..3 {
                    let ids: Vec<_> = seen.iter().filter(|s| s.1 == b).map(|s| s.2).collect();
                    assert_eq!(ids.len(), 100);
                    assert!(ids.iter().all(|id| *id == ids[0]), "block {b} moved between threads");
                }
            })
        });
        Team::current(|t| assert!(t.is_none(), "the team is unset after the run"));
    }

    #[test]
    fn the_second_phase_of_every_block_sees_the_first_phase_of_every_block() {
        use std::sync::atomic::AtomicU64;
        for threads in [2, 3] {
            with_team(threads, || {
                Team::current(|t| {
                    let t = t.unwrap_or_else(|| panic!("a team of {threads}"));
                    let written: Vec<AtomicU64> = (0..threads).map(|_| AtomicU64::new(0)).collect();
                    let seen = Mutex::new(Vec::new());
                    for job in 1..=200u64 {
                        // Block 0 is slowed so that a block that did not wait would see the
                        // value of the job before.
                        let first = |b: usize| {
                            if b == 0 {
                                std::thread::sleep(std::time::Duration::from_micros(50));
                            }
                            written[b].store(job, Ordering::Relaxed);
                        };
                        let second = |b: usize| {
                            let all: Vec<u64> = written.iter().map(|w| w.load(Ordering::Relaxed)).collect();
                            seen.lock().unwrap().push((b, all));
                        };
                        t.run_two(&first, &second);
                        let seen = std::mem::take(&mut *seen.lock().unwrap());
                        assert_eq!(seen.len(), threads, "every block's second phase ran");
                        for (b, all) in seen {
                            assert!(all.iter().all(|&v| v == job), "job {job}, block {b} saw {all:?}");
                        }
                    }
                })
            });
        }
    }

    #[test]
    fn a_panic_in_a_first_phase_skips_every_second_phase_and_reaches_the_caller() {
        let second_ran = AtomicBool::new(false);
        let r = catch_unwind(AssertUnwindSafe(|| {
            with_team(2, || {
                Team::current(|t| {
                    t.unwrap().run_two(&|b| assert!(b == 0), &|_| second_ran.store(true, Ordering::SeqCst))
                })
            })
        }));
        assert!(r.is_err(), "the helper's panic reached the caller");
        assert!(!second_ran.load(Ordering::SeqCst), "no second phase after a failed first");
    }

    #[test]
    fn a_panic_in_a_helper_block_reaches_the_caller() {
        let r = catch_unwind(|| with_team(2, || Team::current(|t| t.unwrap().run(&|b| assert!(b == 0)))));
        assert!(r.is_err());
    }
}
