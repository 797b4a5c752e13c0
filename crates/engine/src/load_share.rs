//! Each thread's share of a parallel phase, set from the time its blocks took.
//!
//! The two parallel phases of a step (the pair loop and the end of the step,
//! [`crate::chunks::for_blocks_then`]) meet between them, so each phase lasts as long as its
//! slowest block. Balanced by estimated cost alone, the blocks are not equal in time: on the
//! 832-particle reference case (two threads) the helper's block took 21.9 against 19.8 µs a
//! step in the pair loop and 18.0 against 13.3 µs in the end of the step, however the
//! particles were counted (docs/performance-log.md, fourteenth stop): the block after another
//! reads what the other core wrote (the results of the pairs across the boundary, the
//! particles it drifted), and starts each phase later.
//!
//! So each block's share of a phase's estimated cost is set by feedback: every [`WINDOW`]
//! steps, block `b`, which took time `t_b` for its share `s_b`, is given
//! `s_b ← (1 − γ) s_b + γ s*_b` with `s*_b ∝ s_b / t_b` (normalised: the shares that would
//! have made the times equal were time proportional to share), each kept at least
//! [`MIN_SHARE`] of an equal share. Where a block's work is placed never changes a result
//! (every sum is made per fixed chunk, [`crate::chunks`]), so the shares, which follow the
//! machine's timing, change no bit either.

use crate::timing::BlockClock;

/// Steps between two updates of the shares.
pub const WINDOW: u64 = 64;
/// Weight `γ` of the measured shares in an update.
const GAIN: f64 = 0.3;
/// Smallest share of a block, as a fraction of an equal share.
const MIN_SHARE: f64 = 0.25;

/// The phases placed by measured time, in the order of their clocks.
pub const PHASES: usize = 2;

/// The shares of each block in each parallel phase, and the clocks that time the blocks.
#[derive(Debug, Default, Clone)]
pub struct LoadShares {
    /// Per phase, each block's share of the phase's estimated cost (summing to 1); empty:
    /// equal shares.
    shares: [Vec<f64>; PHASES],
    /// Per phase, the work time of each block since it was made.
    clocks: [BlockClock; PHASES],
    /// Per phase, each block's booked seconds at the start of the window.
    start: [Vec<f64>; PHASES],
    /// Steps timed in the window so far.
    steps: u64,
    /// Shares set by [`LoadShares::fix`], which the times do not change.
    fixed: bool,
    /// Times the shares were set (made, fixed or updated): [`LoadShares::version`].
    version: u64,
    /// Scratch of an update (kept, so that a step allocates nothing): the clock's seconds now
    /// and each block's time in the window.
    now: Vec<f64>,
    took: Vec<f64>,
}

impl LoadShares {
    /// Equal shares for `blocks` blocks, unless they are kept for that many already.
    pub fn ensure(&mut self, blocks: usize) {
        if self.shares[0].len() == blocks {
            return;
        }
        for p in 0..PHASES {
            self.shares[p] = vec![1.0 / blocks as f64; blocks];
            self.clocks[p].ensure(blocks);
            self.start[p] = self.clocks[p].seconds();
        }
        self.steps = 0;
        self.version += 1;
    }

    /// Fix the shares of the pair loop's blocks and of the end of the step's (one per block,
    /// each positive; normalised here), which the times then no longer change: placements
    /// far from balance for the tests that every placement gives the same bits.
    pub fn fix(&mut self, pairs: &[f64], particles: &[f64]) {
        assert!(
            pairs.len() == particles.len() && pairs.iter().chain(particles).all(|&s| s > 0.0),
            "one positive share per block"
        );
        for (p, s) in [pairs, particles].into_iter().enumerate() {
            let total: f64 = s.iter().sum();
            self.shares[p] = s.iter().map(|x| x / total).collect();
            self.clocks[p].ensure(s.len());
            self.start[p] = self.clocks[p].seconds();
        }
        self.fixed = true;
        self.version += 1;
    }

    /// A number that changes whenever the shares may have changed: a placement made from
    /// shares of the same version is still theirs.
    pub fn version(&self) -> u64 {
        self.version
    }

    /// Each block's share of phase `phase` (empty: equal shares).
    pub fn shares(&self, phase: usize) -> &[f64] {
        &self.shares[phase]
    }

    /// The clock that times phase `phase`'s blocks.
    pub fn clock(&self, phase: usize) -> &BlockClock {
        &self.clocks[phase]
    }

    /// After a step whose blocks were timed: at the end of a window, set the shares from the
    /// times of the window (module docs).
    pub fn after_step(&mut self) {
        self.steps += 1;
        if self.fixed || self.steps < WINDOW {
            return;
        }
        self.steps = 0;
        for p in 0..PHASES {
            self.clocks[p].seconds_into(&mut self.now);
            self.took.clear();
            self.took.extend(self.now.iter().zip(&self.start[p]).map(|(a, b)| a - b));
            std::mem::swap(&mut self.start[p], &mut self.now);
            update(&mut self.shares[p], &self.took);
        }
        self.version += 1;
    }
}

/// One update of `shares` from the times `took` of their blocks (module docs); none unless
/// every block was timed.
fn update(shares: &mut [f64], took: &[f64]) {
    let n = shares.len();
    if n < 2 || took.len() < n || took[..n].iter().any(|&t| !(t > 0.0 && t.is_finite())) {
        return;
    }
    // The shares that would have made the times equal: ∝ s / t.
    let sum: f64 = shares.iter().zip(took).map(|(s, t)| s / t).sum();
    let floor = MIN_SHARE / n as f64;
    for (s, t) in shares.iter_mut().zip(took) {
        *s = (1.0 - GAIN) * *s + GAIN * (*s / t) / sum;
    }
    // Raise the shares below the floor to it, taking the difference from the others in
    // proportion (a few rounds: a share so reduced may fall below the floor in turn).
    for _ in 0..n {
        let low = shares.iter().filter(|&&s| s <= floor).count();
        let rest: f64 = shares.iter().filter(|&&s| s > floor).sum();
        let scale = (1.0 - low as f64 * floor) / rest;
        shares.iter_mut().for_each(|s| *s = if *s <= floor { floor } else { *s * scale });
        if shares.iter().all(|&s| s >= floor) {
            break;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_slower_block_is_given_less_until_the_times_would_be_equal() {
        // Block 1 works at half block 0's speed: the shares go to 2/3 and 1/3.
        let mut s = vec![0.5, 0.5];
        for _ in 0..60 {
            let took = [s[0] * 1.0, s[1] * 2.0];
            update(&mut s, &took);
        }
        assert!((s[0] - 2.0 / 3.0).abs() < 1e-6 && (s[1] - 1.0 / 3.0).abs() < 1e-6, "{s:?}");
        // Equal times leave the shares as they are.
        let mut e = vec![0.7, 0.3];
        update(&mut e, &[1.0, 1.0]);
        assert!((e[0] - 0.7).abs() < 1e-12, "{e:?}");
    }

    #[test]
    fn a_share_never_falls_below_its_floor_and_an_untimed_block_changes_nothing() {
        let mut s = vec![0.5, 0.5];
        for _ in 0..100 {
            update(&mut s, &[1.0, 1e6]);
        }
        assert!(s[1] >= MIN_SHARE / 2.0 && (s.iter().sum::<f64>() - 1.0).abs() < 1e-12, "{s:?}");
        let before = s.clone();
        update(&mut s, &[1.0, 0.0]);
        update(&mut s, &[f64::NAN, 1.0]);
        assert_eq!(s, before);
    }
}
