//! Wall-clock time per phase of a step, for the benchmarks (off unless asked for).
//!
//! Phases: neighbour search (the rebuilds; the test whether one is due is made during the
//! drift), pair forces (every candidate pair through the contact laws), accumulation (pair
//! results summed onto particles, the second half kick and the ledger's per-particle sums),
//! integration (first half kick, drift with the rebuild test, group motion) and recording
//! (the energy ledger, the recording bins and rows). Timing reads the clock between phases only; it changes no result.

use std::time::Instant;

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

/// Seconds spent in each phase since timing was switched on.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PhaseTimes {
    pub seconds: [f64; 5],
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
