//! Deterministic data parallelism.
//!
//! Work is split into chunks of a fixed size that never depends on the thread count; partial
//! sums are kept per chunk and combined in chunk order. Any thread count therefore does the
//! same floating-point operations in the same order, and gives the same bits.
//!
//! When a [`Team`] is running (during [`crate::System::run`]), each thread takes one
//! contiguous block of chunks, the same block every time; otherwise the chunks run in order
//! on the calling thread. The data of a block are handed over as sub-slices ([`Split`]), so
//! no two threads can touch the same element.

use crate::team::Team;
use crate::timing::BlockClock;
use std::sync::Mutex;
use std::time::Instant;

/// Pairs per chunk of the pair loop.
pub const PAIR_CHUNK: usize = 32;
/// Particles per chunk of the particle loops.
pub const PARTICLE_CHUNK: usize = 32;
/// A run uses more than one thread only for at least this many particles or pairs (below, the
/// threads' synchronisation costs more than it saves).
pub const MIN_PARALLEL: usize = 256;

/// Whether `len` items in chunks of `chunk` would be split between threads now.
#[inline]
pub fn parallel(len: usize, chunk: usize) -> bool {
    len > chunk && Team::current(|t| t.is_some_and(|t| t.threads() > 1))
}

/// Data that can be cut in two at an item index: a slice of items, a [`PerChunk`] slice, or a
/// tuple of those covering the same items.
pub trait Split: Sized + Send {
    fn split_at(self, mid: usize) -> (Self, Self);
}

impl<T: Send> Split for &mut [T] {
    fn split_at(self, mid: usize) -> (Self, Self) {
        self.split_at_mut(mid)
    }
}

/// One entry per chunk of `chunk` items (partial sums), cut at chunk boundaries.
pub struct PerChunk<'a, P>(pub &'a mut [P], pub usize);

impl<P: Send> Split for PerChunk<'_, P> {
    fn split_at(self, mid: usize) -> (Self, Self) {
        let (a, b) = self.0.split_at_mut(mid.div_ceil(self.1).min(self.0.len()));
        (PerChunk(a, self.1), PerChunk(b, self.1))
    }
}

/// `.2` entries per chunk of `.1` items (e.g. one partial sum per group), cut at chunk
/// boundaries.
pub struct Strided<'a, P>(pub &'a mut [P], pub usize, pub usize);

impl<P: Send> Split for Strided<'_, P> {
    fn split_at(self, mid: usize) -> (Self, Self) {
        let (a, b) = self.0.split_at_mut((mid.div_ceil(self.1) * self.2).min(self.0.len()));
        (Strided(a, self.1, self.2), Strided(b, self.1, self.2))
    }
}

/// No data (a loop that only reads).
impl Split for () {
    fn split_at(self, _: usize) -> (Self, Self) {
        ((), ())
    }
}

macro_rules! split_tuple {
    ($($t:ident $v:ident $w:ident),+) => {
        impl<$($t: Split),+> Split for ($($t,)+) {
            fn split_at(self, mid: usize) -> (Self, Self) {
                let ($($v,)+) = self;
                $(let $v = $v.split_at(mid);)+
                (($($v.0,)+), ($($v.1,)+))
            }
        }
    };
}
split_tuple!(A a a2, B b b2);
split_tuple!(A a a2, B b b2, C c c2);
split_tuple!(A a a2, B b b2, C c c2, D d d2);
split_tuple!(A a a2, B b b2, C c c2, D d d2, E e e2);
split_tuple!(A a a2, B b b2, C c c2, D d d2, E e e2, F f f2);

/// Run `f(first, part)` over `len` items in chunks of `chunk`: `part` holds the data of items
/// `first..` up to the end of a block of whole chunks (the whole range when serial). `f` must
/// do the same arithmetic for an item whatever block it is in. `ends` gives the end chunk of
/// each block (one block per thread; empty: equal numbers of chunks). The blocks place work
/// on threads only, and so never change a result.
pub fn for_blocks<S, F>(data: S, len: usize, chunk: usize, ends: &[usize], f: F)
where
    S: Split,
    F: Fn(usize, S) + Sync,
{
    for_blocks_timed(data, len, chunk, ends, None, f)
}

/// [`for_blocks`], with each block's work time booked to `clock` (block `b` is worked by
/// thread `b`; the whole range, when serial, is block 0).
pub fn for_blocks_timed<S, F>(data: S, len: usize, chunk: usize, ends: &[usize], clock: Option<&BlockClock>, f: F)
where
    S: Split,
    F: Fn(usize, S) + Sync,
{
    let timed = |b: usize, first: usize, data: S| match clock {
        Some(clock) => {
            let t0 = Instant::now();
            f(first, data);
            clock.book(b, t0.elapsed());
        }
        None => f(first, data),
    };
    if !parallel(len, chunk) {
        return timed(0, 0, data);
    }
    Team::current(|team| {
        let team = team.expect("parallel() checked that a team runs");
        let n = len.div_ceil(chunk);
        let equal: Vec<usize>;
        let ends = if ends.len() == team.threads() && ends.last() == Some(&n) {
            ends
        } else {
            equal = block_ends(n, team.threads().min(n), &[]);
            &equal
        };
        // Each block is locked once, by the one thread that runs it.
        let mut parts = Vec::with_capacity(ends.len());
        let mut rest = data;
        let mut first = 0;
        for &end_chunk in ends {
            let end = (end_chunk * chunk).clamp(first, len);
            let (head, tail) = rest.split_at(end - first);
            parts.push(Mutex::new(Some((first, head))));
            rest = tail;
            first = end;
        }
        team.run(&|b| {
            let part = parts.get(b).and_then(|m| m.lock().unwrap_or_else(|e| e.into_inner()).take());
            if let Some((first, data)) = part {
                timed(b, first, data);
            }
        });
    })
}

/// End chunk of each of `blocks` blocks over `n` chunks: equal counts, or equal sums of
/// `weights` when there is one per chunk (every block non-empty).
pub fn block_ends(n: usize, blocks: usize, weights: &[f64]) -> Vec<usize> {
    if weights.len() != n || weights.iter().sum::<f64>() <= 0.0 {
        return (1..=blocks).map(|b| b * n / blocks).collect();
    }
    let total: f64 = weights.iter().sum();
    let mut ends = Vec::with_capacity(blocks);
    let mut sum = 0.0;
    let mut c = 0;
    for b in 1..blocks {
        let target = total * b as f64 / blocks as f64;
        // Leave at least one chunk for each remaining block.
        while c < n - (blocks - b) && (sum + 0.5 * weights[c] < target || c < ends.last().copied().unwrap_or(0) + 1) {
            sum += weights[c];
            c += 1;
        }
        ends.push(c);
    }
    ends.push(n);
    ends
}

/// Reset `partials` to one default entry per chunk of `chunk` among `len` items.
pub fn reset_partials<P: Default + Clone>(partials: &mut Vec<P>, len: usize, chunk: usize) {
    partials.clear();
    partials.resize(len.div_ceil(chunk), P::default());
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::team::with_team;

    #[test]
    fn weighted_blocks_balance_the_weights_and_are_never_empty() {
        assert_eq!(block_ends(10, 2, &[]), vec![5, 10]);
        let w = [9.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0];
        assert_eq!(block_ends(10, 2, &w), vec![1, 10]);
        assert_eq!(block_ends(4, 3, &[0.0, 0.0, 0.0, 9.0]), vec![2, 3, 4]);
        assert_eq!(block_ends(3, 3, &[5.0, 5.0, 5.0]), vec![1, 2, 3]);
    }

    #[test]
    fn each_block_books_its_own_work_to_its_thread() {
        // Block 0 sleeps 1 ms, block 1 20 ms: each thread's slot gets its own, the others none.
        let worked = |threads: usize| {
            let mut clock = BlockClock::default();
            clock.ensure(3);
            with_team(threads, || {
                let mut items = vec![0u8; 1024];
                for_blocks_timed(&mut items[..], 1024, 64, &[], Some(&clock), |first, _| {
                    std::thread::sleep(std::time::Duration::from_millis(if first == 0 { 1 } else { 20 }));
                });
            });
            clock.seconds()
        };
        let two = worked(2);
        assert!(two[0] >= 1e-3 && two[0] < 15e-3 && two[1] >= 20e-3, "{:?}", &two[..3]);
        assert!(two[2..].iter().all(|&s| s == 0.0));
        // Serial (no team): the whole range is block 0.
        let one = worked(1);
        assert!(one[0] >= 1e-3 && one[1..].iter().all(|&s| s == 0.0), "{:?}", &one[..3]);
    }

    #[test]
    fn chunks_see_the_same_items_and_indices_with_any_team() {
        let run = |threads: usize| {
            with_team(threads, || {
                let a: Vec<f64> = (0..1000).map(|i| i as f64).collect();
                let mut b = vec![0.0; 1000];
                let mut partials: Vec<f64> = Vec::new();
                reset_partials(&mut partials, a.len(), 64);
                for_blocks((&mut b[..], PerChunk(&mut partials[..], 64)), a.len(), 64, &[], |first, (b, p)| {
                    for (c, (bc, pc)) in b.chunks_mut(64).zip(p.0.iter_mut()).enumerate() {
                        for (k, y) in bc.iter_mut().enumerate() {
                            *y = a[first + 64 * c + k].sqrt();
                            *pc += *y;
                        }
                    }
                });
                (b, partials)
            })
        };
        let one = run(1);
        assert_eq!(one.1.len(), 16);
        assert_eq!(one.0[999], 999f64.sqrt());
        for t in [2, 3, 7] {
            let other = run(t);
            let bad: Vec<usize> = (0..1000).filter(|&i| other.0[i] != one.0[i]).collect();
            assert!(bad.is_empty(), "{t} threads: items {:?}", &bad[..bad.len().min(5)]);
            assert_eq!(other.1, one.1, "{t} threads");
        }
    }
}

/// Where each thread's work starts and ends: blocks of particle chunks, and the blocks of pair
/// chunks whose pairs have their first particle in the same particle block (to the nearest
/// pair chunk), so that a thread works on its own particles' data throughout a step.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Partition {
    /// End particle chunk of each block.
    pub particles: Vec<usize>,
    /// End pair chunk of each block.
    pub pairs: Vec<usize>,
}

impl Partition {
    /// Blocks of about equal cost over `n` particles and the sorted pair `keys`, with
    /// `pair_costs` the cost of each pair chunk at the last step (empty: by pair count).
    pub fn balance(&mut self, blocks: usize, n: usize, keys: &[[u32; 2]], pair_costs: &[f64]) {
        let (n_pc, n_kc) = (n.div_ceil(PARTICLE_CHUNK), keys.len().div_ceil(PAIR_CHUNK));
        if blocks <= 1 || n_pc == 0 {
            self.particles = vec![n_pc];
            self.pairs = vec![n_kc];
            return;
        }
        // Cost of a particle chunk: its particles plus the pairs whose first particle it holds.
        let mut w = vec![PARTICLE_CHUNK as f64; n_pc];
        for c in 0..n_kc {
            let first = keys[c * PAIR_CHUNK][0] as usize / PARTICLE_CHUNK;
            w[first.min(n_pc - 1)] += pair_costs.get(c).copied().unwrap_or(PAIR_CHUNK as f64);
        }
        self.particles = block_ends(n_pc, blocks.min(n_pc), &w);
        self.pairs.clear();
        for (b, &end) in self.particles.iter().enumerate() {
            let at = if b + 1 == self.particles.len() {
                n_kc
            } else {
                let p = end * PARTICLE_CHUNK;
                let idx = keys.partition_point(|k| (k[0] as usize) < p);
                ((idx + PAIR_CHUNK / 2) / PAIR_CHUNK).min(n_kc)
            };
            let prev = self.pairs.last().copied().unwrap_or(0);
            self.pairs.push(at.max(prev));
        }
    }
}
