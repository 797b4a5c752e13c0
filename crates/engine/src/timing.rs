//! Wall-clock time per phase of a step, for the benchmarks (off unless asked for).
//!
//! Phases: neighbour search (the rebuilds; the test whether one is due is made during the
//! drift), pair forces (every candidate pair through the contact laws), accumulation (pair
//! results summed onto particles, the second half kick and the ledger's per-particle sums),
//! integration (first half kick, drift with the rebuild test, group motion) and recording
//! (the energy ledger, the recording bins and rows). Timing reads the clock between phases and, on each
//! thread, around its block of a parallel phase; it changes no result.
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

/// The parallel phases timed per thread, in the order of [`crate::System::thread_seconds`].
pub const PARALLEL_PHASES: [Phase; 2] = [Phase::PairForces, Phase::Accumulation];

/// Seconds spent in each phase since timing was switched on.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PhaseTimes {
    pub seconds: [f64; 5],
}

/// One block's running total, on a cache line of its own (the threads book concurrently).
#[derive(Debug, Default)]
#[repr(align(128))]
struct Slot(AtomicU64);

/// The work time of each block of a parallel phase since the clock was made, booked by the
/// thread that works the block ([`crate::chunks::for_blocks_timed`]; block `b` is worked by
/// thread `b`).
#[derive(Debug, Default)]
pub struct BlockClock {
    nanos: Vec<Slot>,
}

impl Clone for BlockClock {
    fn clone(&self) -> Self {
        BlockClock { nanos: self.nanos.iter().map(|s| Slot(AtomicU64::new(s.0.load(Ordering::Relaxed)))).collect() }
    }
}

impl BlockClock {
    /// Have a slot for each of `blocks` blocks at least (the time booked so far kept).
    pub fn ensure(&mut self, blocks: usize) {
        while self.nanos.len() < blocks.max(1) {
            self.nanos.push(Slot::default());
        }
    }

    /// Book `d` to block `b` (to the last slot when there are fewer).
    pub fn book(&self, b: usize, d: Duration) {
        if let Some(slot) = self.nanos.get(b).or(self.nanos.last()) {
            slot.0.fetch_add(u64::try_from(d.as_nanos()).unwrap_or(u64::MAX), Ordering::Relaxed);
        }
    }

    /// The seconds booked to each block.
    pub fn seconds(&self) -> Vec<f64> {
        let mut out = Vec::with_capacity(self.nanos.len());
        self.seconds_into(&mut out);
        out
    }

    /// [`BlockClock::seconds`] into `out` (emptied first).
    pub fn seconds_into(&self, out: &mut Vec<f64>) {
        out.clear();
        out.extend(self.nanos.iter().map(|s| s.0.load(Ordering::Relaxed) as f64 * 1e-9));
    }
}

/// A running clock that books the time since its last lap to a phase; inert when off.
pub(crate) struct Lap(Option<Instant>);

impl Lap {
    pub(crate) fn start(on: bool) -> Self {
        Lap(on.then(Instant::now))
    }

    /// Book the time from the last lap to `at` to `phase` (the next lap starts at `at`).
    pub(crate) fn book_until(&mut self, times: &mut Option<PhaseTimes>, phase: Phase, at: Instant) {
        if let (Some(t0), Some(times)) = (self.0, times.as_mut()) {
            times.seconds[phase as usize] += at.saturating_duration_since(t0).as_secs_f64();
            self.0 = Some(at);
        }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_clock_books_each_block_apart_and_a_block_beyond_its_slots_to_the_last() {
        let mut c = BlockClock::default();
        c.book(0, Duration::from_micros(5)); // no slot yet: nothing booked, no panic
        assert!(c.seconds().is_empty());
        c.ensure(2);
        c.book(0, Duration::from_micros(3));
        c.book(1, Duration::from_micros(4));
        c.book(5, Duration::from_micros(6));
        assert_eq!(c.seconds(), vec![3e-6, 10e-6]);
        c.ensure(3); // growing keeps what was booked
        assert_eq!(c.seconds(), vec![3e-6, 10e-6, 0.0]);
        assert_eq!(c.clone().seconds(), c.seconds());
    }
}
