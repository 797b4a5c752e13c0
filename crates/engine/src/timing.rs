//! Wall-clock time per phase of a step, for the benchmarks (off unless asked for).
//!
//! Phases: neighbour search (the rebuilds; the test whether one is due is made during the
//! drift), pair forces (every candidate pair through the contact laws), accumulation (pair
//! results summed onto particles, the second half kick and the ledger's per-particle sums),
//! integration (first half kick, drift with the rebuild test, group motion) and recording
//! (the energy ledger, the recording bins and rows). Timing reads the clock between phases only; it changes no result.
//!
//! In a run on several threads the two parallel phases (pair forces, accumulation) are also
//! timed block by block, each block on the thread that works it ([`BlockClock`]): how long
//! each thread worked in the phase, against the phase's own time (which includes the wait
//! for the slowest block and the hand-over).

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// Phase index into [`PhaseTimes::seconds`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    Neighbours = 0,
    PairForces = 1,
    Accumulation = 2,
    Integration = 3,
    Recording = 4,
}

/// Names of the phases, in index order (the `split` keys of `powderdamp bench --json`).
pub const PHASE_NAMES: [&str; 5] = ["neighbours", "pair_forces", "accumulation", "integration", "recording"];

/// Threads whose work is timed one by one (the work of any beyond is booked to the last).
pub const TIMED_THREADS: usize = 16;

/// The parallel phases timed per thread, in the order of [`PhaseTimes::thread_seconds`].
pub const PARALLEL_PHASES: [Phase; 2] = [Phase::PairForces, Phase::Accumulation];

/// Seconds spent in each phase since timing was switched on, and in each parallel phase
/// ([`PARALLEL_PHASES`]) the seconds each thread worked (thread `t` works block `t`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PhaseTimes {
    pub seconds: [f64; 5],
    pub thread_seconds: [[f64; TIMED_THREADS]; 2],
}

/// One block's running total, on a cache line of its own (the threads book concurrently).
#[derive(Debug, Default)]
#[repr(align(128))]
struct Slot(AtomicU64);

/// The work time of each block of a parallel phase, booked by the thread that works it
/// ([`crate::chunks::for_blocks_timed`]) and taken by [`BlockClock::take`].
#[derive(Debug, Default)]
pub struct BlockClock {
    nanos: [Slot; TIMED_THREADS],
}

impl Clone for BlockClock {
    /// A fresh clock: what it holds is only ever between a phase and its booking.
    fn clone(&self) -> Self {
        BlockClock::default()
    }
}

impl BlockClock {
    /// Book `d` to block `b`.
    pub fn book(&self, b: usize, d: Duration) {
        let ns = u64::try_from(d.as_nanos()).unwrap_or(u64::MAX);
        self.nanos[b.min(TIMED_THREADS - 1)].0.fetch_add(ns, Ordering::Relaxed);
    }

    /// Add the booked time of each block to `seconds` and start again from zero.
    pub fn take(&self, seconds: &mut [f64; TIMED_THREADS]) {
        for (s, slot) in seconds.iter_mut().zip(&self.nanos) {
            *s += slot.0.swap(0, Ordering::Relaxed) as f64 * 1e-9;
        }
    }
}

/// A running clock that books the time since its last lap to a phase; inert when off.
pub(crate) struct Lap(Option<Instant>);

impl Lap {
    pub(crate) fn start(on: bool) -> Self {
        Lap(on.then(Instant::now))
    }

    /// Book the time since the last lap to `phase`.
    #[inline]
    pub(crate) fn book(&mut self, times: &mut Option<PhaseTimes>, phase: Phase) {
        if let (Some(t0), Some(times)) = (self.0, times.as_mut()) {
            let now = Instant::now();
            times.seconds[phase as usize] += (now - t0).as_secs_f64();
            self.0 = Some(now);
        }
    }
}
