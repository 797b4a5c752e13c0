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
use std::cell::UnsafeCell;
use std::marker::PhantomData;
use std::mem::MaybeUninit;
use std::sync::atomic::{AtomicBool, Ordering};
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

/// Items that a block may take only in the second phase of [`for_blocks_then`], because the
/// first phase reads them (by reference, through the caller's other borrows): a slice held as
/// its address and length, cut as a slice is, and made a slice again by [`Later::take`].
pub struct Later<'a, T> {
    ptr: *mut T,
    len: usize,
    _items: PhantomData<&'a mut [T]>,
}

// SAFETY: a `Later` is a `&mut [T]` whose use is deferred; it is sent as one would be.
unsafe impl<T: Send> Send for Later<'_, T> {}

impl<'a, T> Later<'a, T> {
    /// The `len` items from `ptr` (from `Vec::as_mut_ptr`, which makes no reference to them),
    /// deferred, so that the caller may borrow them again, read-only, for the first phase.
    ///
    /// # Safety
    /// The items stay allocated and initialised for `'a`, and nothing but the first phase of
    /// the one [`for_blocks_then`] this goes to reads or writes them meanwhile, and that only
    /// reads them.
    pub unsafe fn new(ptr: *mut T, len: usize) -> Self {
        Later { ptr, len, _items: PhantomData }
    }

    /// The items, now.
    ///
    /// # Safety
    /// Nothing else may read or write these items while the slice returned is in use: in
    /// [`for_blocks_then`], take items the first phase reads in the second phase only (the
    /// first has then finished on every thread), and the parts of a [`Handed`] in the first
    /// phase only (the second only reads them, after).
    pub unsafe fn take(self) -> &'a mut [T] {
        // SAFETY: the pointer and length are those of a `&'a mut [T]` (cut into disjoint
        // parts only), and the caller guarantees there is no other use.
        unsafe { std::slice::from_raw_parts_mut(self.ptr, self.len) }
    }
}

impl<T: Send> Split for Later<'_, T> {
    fn split_at(self, mid: usize) -> (Self, Self) {
        assert!(mid <= self.len, "a cut beyond the items");
        // SAFETY: `mid` is within the items.
        let tail = unsafe { self.ptr.add(mid) };
        (
            Later { ptr: self.ptr, len: mid, _items: PhantomData },
            Later { ptr: tail, len: self.len - mid, _items: PhantomData },
        )
    }
}

/// [`PerChunk`] entries deferred as a [`Later`] (cut at chunk boundaries): `.1` items per
/// entry.
pub struct LaterChunks<'a, P>(pub Later<'a, P>, pub usize);

impl<P: Send> Split for LaterChunks<'_, P> {
    fn split_at(self, mid: usize) -> (Self, Self) {
        let at = mid.div_ceil(self.1).min(self.0.len);
        let (a, b) = self.0.split_at(at);
        (LaterChunks(a, self.1), LaterChunks(b, self.1))
    }
}

/// Items written block by block in the first phase of [`for_blocks_then`] (each block its
/// part, as a [`Split`]) and read whole, by every block, in the second ([`Handed::whole`]).
pub struct Handed<'a, T> {
    ptr: *mut T,
    len: usize,
    _items: PhantomData<&'a mut [T]>,
}

// SAFETY: shared between the threads of one `for_blocks_then` call, which writes through it
// only in disjoint parts in the first phase and reads it only in the second.
unsafe impl<T: Send + Sync> Sync for Handed<'_, T> {}

impl<'a, T> Handed<'a, T> {
    pub fn new(items: &'a mut [T]) -> Self {
        Handed { ptr: items.as_mut_ptr(), len: items.len(), _items: PhantomData }
    }

    /// The `len` items from `ptr` (from `Vec::as_mut_ptr`).
    ///
    /// # Safety
    /// The items stay allocated and initialised for `'a`, and nothing else uses them
    /// meanwhile.
    pub unsafe fn from_raw(ptr: *mut T, len: usize) -> Self {
        Handed { ptr, len, _items: PhantomData }
    }

    /// The parts for the first phase (a [`Split`] of the items).
    pub fn parts(&self) -> Later<'a, T> {
        Later { ptr: self.ptr, len: self.len, _items: PhantomData }
    }

    /// Every item, read-only.
    ///
    /// # Safety
    /// Only in the second phase of [`for_blocks_then`] (every block's part is then written,
    /// and no part is written again).
    pub unsafe fn whole(&self) -> &'a [T] {
        // SAFETY: as the caller guarantees, nothing writes the items any more.
        unsafe { std::slice::from_raw_parts(self.ptr, self.len) }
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
    let timed = |b: usize, first: usize, data: S| booked(clock, None, b, || f(first, data));
    if !parallel(len, chunk) {
        return timed(0, 0, data);
    }
    Team::current(|team| {
        let team = team.expect("parallel() checked that a team runs");
        if team.threads() <= 2 {
            run_blocks::<S, 2>(team, data, (len, chunk, ends), &timed);
        } else {
            run_blocks::<S, FEW_BLOCKS>(team, data, (len, chunk, ends), &timed);
        }
    })
}

/// [`for_blocks_timed`]'s hand-over to `team`, with room for `N` blocks' parts ([`PerBlock`]).
#[inline(never)]
fn run_blocks<S: Split, const N: usize>(
    team: &Team,
    data: S,
    (len, chunk, ends): (usize, usize, &[usize]),
    timed: &(dyn Fn(usize, usize, S) + Sync),
) {
    // Each block's part is taken once, by the one thread that runs it.
    let mut parts = PerBlock::<_, N>::new(team.threads(), |_| BlockPart::empty());
    block_parts(data, (len, chunk, ends), &mut parts);
    team.run(&|b| {
        if let Some((first, data)) = take_part(&parts, b) {
            timed(b, first, data);
        }
    });
}

/// One phase of [`for_blocks_then`]: its data, its number of items, chunk size, the end chunk
/// of each block (as for [`for_blocks`]) and the clocks its blocks' work is booked to (the
/// benchmark's, and the one that places the blocks, [`crate::load_share`]).
pub struct PhaseBlocks<'a, S> {
    pub data: S,
    pub len: usize,
    pub chunk: usize,
    pub ends: &'a [usize],
    pub clock: Option<&'a BlockClock>,
    pub tally: Option<&'a BlockClock>,
}

/// Whether both phases would be split between threads now ([`for_blocks_then`]'s team path).
pub fn parallel_both<A, B>(a: &PhaseBlocks<A>, b: &PhaseBlocks<B>) -> bool {
    parallel(a.len, a.chunk) && parallel(b.len, b.chunk)
}

/// Two phases over blocks, as [`for_blocks`] each, in one hand-over to the threads: block `b`
/// runs `fa(first, part)` of the first phase, waits until every block's `fa` has returned (a
/// meeting point, [`Team::run_two`]), then `fb(first, part, r)` of the second, with `r` the
/// values of every block's `fa` combined in block order (`combine(combine(R::default(), r₀),
/// r₁)…`). So the second phase may read what any block wrote in the first ([`Handed`]) and take
/// items the first read ([`Later`]). Serial (no team, or a phase too small to split), `fa` over
/// everything, then `fb`. Returns, when `stamp`, when the first block passed the meeting point
/// (every block's `fa` ends before it and every `fb` starts after it, whichever thread the
/// system runs first after the meeting).
pub fn for_blocks_then<A, B, R, FA, FB>(
    a: PhaseBlocks<A>,
    b: PhaseBlocks<B>,
    stamp: bool,
    combine: fn(R, R) -> R,
    fa: FA,
    fb: FB,
) -> Option<Instant>
where
    A: Split,
    B: Split,
    R: Copy + Default + Send,
    FA: Fn(usize, A) -> R + Sync,
    FB: Fn(usize, B, R) + Sync,
{
    if !parallel_both(&a, &b) {
        let r = booked(a.clock, None, 0, || fa(0, a.data));
        let at = stamp.then(Instant::now);
        booked(b.clock, None, 0, || fb(0, b.data, combine(R::default(), r)));
        return at;
    }
    Team::current(|team| {
        let team = team.expect("parallel_both() checked that a team runs");
        if team.threads() <= 2 {
            hand_over::<A, B, R, FA, FB, 2>(team, a, b, stamp, combine, fa, fb)
        } else {
            hand_over::<A, B, R, FA, FB, FEW_BLOCKS>(team, a, b, stamp, combine, fa, fb)
        }
    })
}

/// [`for_blocks_then`]'s hand-over to `team`, with room for `N` blocks' parts ([`PerBlock`]).
#[inline(never)]
fn hand_over<A, B, R, FA, FB, const N: usize>(
    team: &Team,
    a: PhaseBlocks<A>,
    b: PhaseBlocks<B>,
    stamp: bool,
    combine: fn(R, R) -> R,
    fa: FA,
    fb: FB,
) -> Option<Instant>
where
    A: Split,
    B: Split,
    R: Copy + Default + Send,
    FA: Fn(usize, A) -> R + Sync,
    FB: Fn(usize, B, R) + Sync,
{
    let (mut parts_a, mut parts_b) = (
        PerBlock::<_, N>::new(team.threads(), |_| BlockPart::empty()),
        PerBlock::<_, N>::new(team.threads(), |_| BlockPart::empty()),
    );
    block_parts(a.data, (a.len, a.chunk, a.ends), &mut parts_a);
    block_parts(b.data, (b.len, b.chunk, b.ends), &mut parts_b);
    let results = PerBlock::<_, N>::new(team.threads(), |_| Slot(Mutex::new(R::default())));
    let passed = Mutex::new(None);
    let first = |block: usize| {
        if let Some((first, data)) = take_part(&parts_a, block) {
            let r = booked(a.clock, a.tally, block, || fa(first, data));
            *results[block].0.lock().unwrap_or_else(|e| e.into_inner()) = r;
        }
    };
    let second = |block: usize| {
        if stamp {
            let now = Instant::now();
            let mut first_pass = passed.lock().unwrap_or_else(|e| e.into_inner());
            *first_pass = Some(first_pass.map_or(now, |at: Instant| at.min(now)));
        }
        if let Some((first, data)) = take_part(&parts_b, block) {
            let all =
                results.iter().fold(R::default(), |r, s| combine(r, *s.0.lock().unwrap_or_else(|e| e.into_inner())));
            booked(b.clock, b.tally, block, || fb(first, data, all));
        }
    };
    team.run_two(&first, &second);
    passed.into_inner().unwrap_or_else(|e| e.into_inner())
}

/// `work()`, its time booked to block `block` of `clock` and of `tally`, where there are.
#[inline]
fn booked<T>(clock: Option<&BlockClock>, tally: Option<&BlockClock>, block: usize, work: impl FnOnce() -> T) -> T {
    if clock.is_none() && tally.is_none() {
        return work();
    }
    let t0 = Instant::now();
    let r = work();
    let d = t0.elapsed();
    for c in [clock, tally].into_iter().flatten() {
        c.book(block, d);
    }
    r
}

/// A block's value, on a cache line of its own.
#[repr(align(128))]
struct Slot<R>(Mutex<R>);

/// Blocks up to which the hand-overs of more than two threads keep their [`PerBlock`] items on
/// the stack.
const FEW_BLOCKS: usize = 8;

/// One item per block, made for one hand-over to the threads: on the stack for up to `N`
/// blocks (so that a step allocates nothing), in a vector for more. The hand-overs take `N` =
/// 2 for two threads and [`FEW_BLOCKS`] for more, each in a function of its own, so that two
/// threads make, move and keep two places of each phase's parts, not eight (the main thread's
/// cutting of the data into the parts was most of the ~1 µs it took before it could post the
/// job; with two places the one-Γ two-thread step is 0.3–0.5 µs shorter, docs/performance-log.md,
/// "Twenty-third stop").
enum PerBlock<T, const N: usize> {
    Few([T; N], usize),
    Many(Vec<T>),
}

impl<T, const N: usize> PerBlock<T, N> {
    /// `make(b)` for the blocks `b` in `0..n`, in order (and, on the stack, for the unused
    /// places up to `N` after them).
    #[inline(always)]
    fn new(n: usize, make: impl FnMut(usize) -> T) -> Self {
        if n <= N {
            PerBlock::Few(std::array::from_fn(make), n)
        } else {
            PerBlock::Many((0..n).map(make).collect())
        }
    }
}

impl<T, const N: usize> std::ops::Deref for PerBlock<T, N> {
    type Target = [T];
    #[inline(always)]
    fn deref(&self) -> &[T] {
        match self {
            PerBlock::Few(items, n) => &items[..*n],
            PerBlock::Many(items) => items,
        }
    }
}

impl<T, const N: usize> std::ops::DerefMut for PerBlock<T, N> {
    #[inline(always)]
    fn deref_mut(&mut self) -> &mut [T] {
        match self {
            PerBlock::Few(items, n) => &mut items[..*n],
            PerBlock::Many(items) => items,
        }
    }
}

/// A block's part of the data: its first item and its items, written in its place by the
/// posting thread ([`block_parts`]) and taken once by the block's thread, on cache lines of its
/// own (the threads take their parts at the same time). Written and taken in place, a part is
/// moved twice a hand-over; held as an `Option` in a `Mutex` in an array made and returned by
/// value, it was moved about eight times, each a call of `memcpy` of its 100–170 bytes
/// (docs/performance-log.md, "Twenty-ninth stop").
#[repr(align(128))]
struct BlockPart<S> {
    first: usize,
    data: UnsafeCell<MaybeUninit<S>>,
    /// Whether `data` holds a part not taken yet.
    held: AtomicBool,
}

// SAFETY: a part is written only before the hand-over (through `&mut`), and taken once, by one
// thread ([`take_part`]'s swap of `held`), which then owns it: it is sent, as an `S` is.
unsafe impl<S: Send> Sync for BlockPart<S> {}

impl<S> BlockPart<S> {
    fn empty() -> Self {
        BlockPart { first: 0, data: UnsafeCell::new(MaybeUninit::uninit()), held: AtomicBool::new(false) }
    }

    fn put(&mut self, first: usize, data: S) {
        const { assert!(!std::mem::needs_drop::<S>(), "a part must need no drop: one never taken is left") };
        self.first = first;
        self.data.get_mut().write(data);
        *self.held.get_mut() = true;
    }
}

/// `data` cut into one part per block (`ends` as for [`for_blocks`]; equal blocks when it does
/// not fit), each with its first item, written into `parts` (one place per thread, empty), to be
/// taken once by the block's thread.
fn block_parts<S: Split, const N: usize>(
    data: S,
    (len, chunk, ends): (usize, usize, &[usize]),
    parts: &mut PerBlock<BlockPart<S>, N>,
) {
    let threads = parts.len();
    let n = len.div_ceil(chunk);
    let equal: Vec<usize>;
    let ends = if ends.len() == threads && ends.last() == Some(&n) {
        ends
    } else {
        equal = block_ends(n, threads.min(n), &[]);
        &equal
    };
    let mut rest = data;
    let mut first = 0;
    for (b, &end_chunk) in ends.iter().enumerate() {
        if b + 1 == ends.len() {
            // The last block: the rest (its end is the items' end).
            parts[b].put(first, rest);
            return;
        }
        let end = (end_chunk * chunk).clamp(first, len);
        let (head, tail) = rest.split_at(end - first);
        parts[b].put(first, head);
        (rest, first) = (tail, end);
    }
}

/// Block `b`'s part, once.
fn take_part<S>(parts: &[BlockPart<S>], b: usize) -> Option<(usize, S)> {
    let part = parts.get(b)?;
    // SAFETY: `held` was set after the part was written, before the hand-over; the swap lets
    // one caller only read it out, and nothing reads it after.
    part.held.swap(false, Ordering::Acquire).then(|| (part.first, unsafe { (*part.data.get()).assume_init_read() }))
}

/// End chunk of each of `blocks` blocks over `n` chunks: equal counts, or equal sums of
/// `weights` when there is one per chunk (every block non-empty).
pub fn block_ends(n: usize, blocks: usize, weights: &[f64]) -> Vec<usize> {
    block_ends_shared(n, &vec![1.0; blocks], weights)
}

/// End chunk of each of `shares.len()` blocks over `n` chunks, block `b` taking about the
/// fraction `shares[b] / Σ shares` of the chunks' count, or of the sum of `weights` when there
/// is one per chunk (every block non-empty).
pub fn block_ends_shared(n: usize, shares: &[f64], weights: &[f64]) -> Vec<usize> {
    let mut ends = Vec::with_capacity(shares.len());
    block_ends_into(&mut ends, n, shares, weights);
    ends
}

/// [`block_ends_shared`] into `ends` (emptied first; no allocation once it has the room).
pub fn block_ends_into(ends: &mut Vec<usize>, n: usize, shares: &[f64], weights: &[f64]) {
    let blocks = shares.len();
    let share_total: f64 = shares.iter().sum();
    let weighted = weights.len() == n && weights.iter().sum::<f64>() > 0.0;
    let weight = |c: usize| if weighted { weights[c] } else { 1.0 };
    let total: f64 = if weighted { weights.iter().sum() } else { n as f64 };
    ends.clear();
    let (mut sum, mut before) = (0.0, 0.0);
    let mut c = 0;
    for b in 1..blocks {
        before += shares[b - 1];
        let target = total * before / share_total;
        // Leave at least one chunk for each remaining block.
        while c < n - (blocks - b) && (sum + 0.5 * weight(c) < target || c < ends.last().copied().unwrap_or(0) + 1) {
            sum += weight(c);
            c += 1;
        }
        ends.push(c);
    }
    ends.push(n);
}

/// Give `partials` one entry per chunk of `chunk` among `len` items, leaving the entries it
/// has as they are (for loops that set each of their chunks' entries themselves).
pub fn size_partials<P: Default + Clone>(partials: &mut Vec<P>, len: usize, chunk: usize) {
    partials.resize(len.div_ceil(chunk), P::default());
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
    fn shared_blocks_take_their_shares_of_the_count_or_of_the_weights() {
        assert_eq!(block_ends_shared(100, &[1.0, 3.0], &[]), vec![25, 100]);
        assert_eq!(block_ends_shared(100, &[0.2, 0.3, 0.5], &[]), vec![20, 50, 100]);
        // The first ten chunks weigh nine each, the others one: a quarter of the weight (27.5
        // of 110) is the first three chunks and a half.
        let w: Vec<f64> = (0..30).map(|c| if c < 10 { 9.0 } else { 1.0 }).collect();
        assert_eq!(block_ends_shared(30, &[0.25, 0.75], &w), vec![3, 30]);
        // Every block keeps a chunk, however small its share.
        assert_eq!(block_ends_shared(3, &[1e-9, 1e-9, 1.0], &[]), vec![1, 2, 3]);
        let mut p = Partition::default();
        p.balance(2, 64 * PARTICLE_CHUNK, 64 * PAIR_CHUNK, &[], (&[0.75, 0.25], &[0.125, 0.875]));
        assert_eq!((p.pairs, p.particles), (vec![48, 64], vec![8, 64]));
    }

    #[test]
    fn the_second_phase_reads_what_every_block_of_the_first_wrote() {
        // First phase: item k of `written` gets k + `read[k]` (each block its part) and each
        // block returns (1, its first item), combined in block order into (blocks, last
        // first); second: item k of `read` (which the first read) gets the sum of all
        // `written`, and each chunk of `seen` the number of blocks combined.
        let run = |threads: usize| {
            let (n_a, n_b): (usize, usize) = (1000, 700);
            let mut written = vec![0u64; n_a];
            let mut read: Vec<u64> = (0..n_b as u64).map(|k| 3 * k).collect();
            let mut seen = vec![0usize; n_b.div_ceil(50)];
            with_team(threads, || {
                let handed = Handed::new(&mut written[..]);
                // SAFETY: `read` is used by the first phase (read-only) and taken in the second.
                let later = unsafe { Later::new(read.as_mut_ptr(), read.len()) };
                let reads: &[u64] = unsafe { std::slice::from_raw_parts(read.as_ptr(), n_b) };
                let a = PhaseBlocks { data: handed.parts(), len: n_a, chunk: 64, ends: &[], clock: None, tally: None };
                let b = PhaseBlocks {
                    data: (later, PerChunk(&mut seen[..], 50)),
                    len: n_b,
                    chunk: 50,
                    ends: &[],
                    clock: None,
                    tally: None,
                };
                for_blocks_then(
                    a,
                    b,
                    false,
                    |x: (usize, usize), y: (usize, usize)| {
                        assert!(x.0 == 0 || y.1 > x.1, "block order: {x:?} then {y:?}");
                        (x.0 + y.0, y.1)
                    },
                    |first, part: Later<u64>| {
                        let part = unsafe { part.take() };
                        for (k, v) in part.iter_mut().enumerate() {
                            *v = (first + k) as u64 + reads[(first + k) % n_b];
                        }
                        (1, first)
                    },
                    |_, (part, seen): (Later<u64>, PerChunk<usize>), blocks: (usize, usize)| {
                        let total: u64 = unsafe { handed.whole() }.iter().sum();
                        for v in unsafe { part.take() } {
                            *v = total;
                        }
                        seen.0.fill(blocks.0);
                    },
                );
            });
            (written, read, seen)
        };
        let (w1, r1, s1) = run(1);
        let expect: u64 = (0..1000u64).map(|k| k + 3 * (k % 700)).sum();
        assert!(w1.iter().enumerate().all(|(k, &v)| v == k as u64 + 3 * (k as u64 % 700)));
        assert!(r1.iter().all(|&v| v == expect));
        assert!(s1.iter().all(|&b| b == 1));
        for threads in [2, 3] {
            let (w, r, s) = run(threads);
            assert_eq!(w, w1, "{threads} threads: first phase");
            assert_eq!(r, r1, "{threads} threads: second phase saw every block's writes");
            assert!(s.iter().all(|&b| b == threads), "{threads} threads: one value per block");
        }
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

    #[test]
    fn each_block_part_covers_its_items_and_is_taken_once() {
        let mut items: Vec<u32> = (0..100).collect();
        for (threads, ends) in [(2, vec![1, 4]), (3, vec![1, 2, 4]), (3, vec![2, 4]), (9, vec![])] {
            let mut parts = PerBlock::<BlockPart<&mut [u32]>, 2>::new(threads, |_| BlockPart::empty());
            block_parts(&mut items[..], (100, 32, &ends), &mut parts);
            let mut seen = Vec::new();
            for b in 0..threads {
                if let Some((first, part)) = take_part(&parts, b) {
                    assert_eq!(part.first().copied(), Some(first as u32), "{threads} threads, block {b}");
                    seen.extend(part.iter().copied());
                }
                assert!(take_part(&parts, b).is_none(), "{threads} threads: block {b} taken twice");
            }
            assert_eq!(seen, (0..100).collect::<Vec<_>>(), "{threads} threads, ends {ends:?}");
        }
    }
}

/// Where each thread's work starts and ends: blocks of particle chunks and blocks of pair
/// chunks, each phase's blocks sized by their shares ([`crate::load_share`]).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Partition {
    /// End particle chunk of each block.
    pub particles: Vec<usize>,
    /// End pair chunk of each block.
    pub pairs: Vec<usize>,
}

impl Partition {
    /// Blocks over `n` particles and `n_pairs` pairs: the pairs by the cost of each pair chunk
    /// at the last step (`pair_costs`; empty: by pair count), the particles by count, block
    /// `b` taking `pair_shares[b]` and `particle_shares[b]` of them (empty: equal shares).
    /// Called every step of a run on several threads, it allocates nothing once its blocks
    /// have their room (and the shares are given).
    pub fn balance(
        &mut self,
        blocks: usize,
        n: usize,
        n_pairs: usize,
        pair_costs: &[f64],
        (pair_shares, particle_shares): (&[f64], &[f64]),
    ) {
        let (n_pc, n_kc) = (n.div_ceil(PARTICLE_CHUNK), n_pairs.div_ceil(PAIR_CHUNK));
        if blocks <= 1 || n_pc < blocks || n_kc < blocks {
            block_ends_into(&mut self.particles, n_pc, &[1.0], &[]);
            block_ends_into(&mut self.pairs, n_kc, &[1.0], &[]);
            return;
        }
        let given = |s: &[f64]| s.len() == blocks;
        let equal = if given(pair_shares) && given(particle_shares) { Vec::new() } else { vec![1.0; blocks] };
        let (pair_shares, particle_shares) =
            [pair_shares, particle_shares].map(|s| if given(s) { s } else { &equal[..] }).into();
        block_ends_into(&mut self.particles, n_pc, particle_shares, &[]);
        block_ends_into(&mut self.pairs, n_kc, pair_shares, pair_costs);
    }
}
