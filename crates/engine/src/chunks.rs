//! Deterministic data parallelism.
//!
//! Work is split into chunks of a fixed size that never depends on the thread count; chunks
//! run on rayon's pool when it has more than one thread, and partial sums are combined in
//! chunk order. Any thread count therefore does the same floating-point operations in the
//! same order, and gives the same bits.
//!
//! Each thread takes one contiguous block of chunks (rayon splits no further than
//! chunks/threads), so that a thread works on the same pairs and particles every step and
//! their data stay in its core's cache: with adaptive splitting the blocks moved between cores
//! from step to step and two threads were slower than one.

use rayon::prelude::*;

/// Pairs per chunk of the pair loop.
pub const PAIR_CHUNK: usize = 64;
/// Particles per chunk of the particle loops.
pub const PARTICLE_CHUNK: usize = 128;

/// Whether the current pool has more than one thread and the work more than one chunk.
#[inline]
pub fn parallel(len: usize, chunk: usize) -> bool {
    len > chunk && rayon::current_num_threads() > 1
}

/// `f(first_index, chunk, partial)` on each `chunk`-sized piece of `items`, with one partial
/// result per piece in `partials` (resized; combine them in order).
pub fn for_each_chunk<T, P, F>(items: &mut [T], chunk: usize, partials: &mut Vec<P>, f: F)
where
    T: Send,
    P: Send + Default + Clone,
    F: Fn(usize, &mut [T], &mut P) + Sync + Send,
{
    partials.clear();
    partials.resize(items.len().div_ceil(chunk), P::default());
    if parallel(items.len(), chunk) {
        let per_thread = (partials.len() / rayon::current_num_threads()).max(1);
        items
            .par_chunks_mut(chunk)
            .zip(partials.par_iter_mut())
            .enumerate()
            .with_min_len(per_thread)
            .for_each(|(c, (s, p))| f(c * chunk, s, p));
    } else {
        for (c, (s, p)) in items.chunks_mut(chunk).zip(partials.iter_mut()).enumerate() {
            f(c * chunk, s, p);
        }
    }
}

/// `f(first_index, chunk_a, chunk_b, partial)` on matching pieces of two equally long slices.
pub fn for_each_chunk2<A, B, P, F>(a: &mut [A], b: &mut [B], chunk: usize, partials: &mut Vec<P>, f: F)
where
    A: Send,
    B: Send,
    P: Send + Default + Clone,
    F: Fn(usize, &mut [A], &mut [B], &mut P) + Sync + Send,
{
    debug_assert_eq!(a.len(), b.len());
    partials.clear();
    partials.resize(a.len().div_ceil(chunk), P::default());
    if parallel(a.len(), chunk) {
        let per_thread = (partials.len() / rayon::current_num_threads()).max(1);
        a.par_chunks_mut(chunk)
            .zip(b.par_chunks_mut(chunk))
            .zip(partials.par_iter_mut())
            .enumerate()
            .with_min_len(per_thread)
            .for_each(|(c, ((sa, sb), p))| f(c * chunk, sa, sb, p));
    } else {
        for (c, ((sa, sb), p)) in a.chunks_mut(chunk).zip(b.chunks_mut(chunk)).zip(partials.iter_mut()).enumerate() {
            f(c * chunk, sa, sb, p);
        }
    }
}

/// `f(first_index, chunk_a, chunk_b)` on matching pieces of two equally long slices.
pub fn for_each_chunk_pair<A, B, F>(a: &mut [A], b: &mut [B], chunk: usize, f: F)
where
    A: Send,
    B: Send,
    F: Fn(usize, &mut [A], &mut [B]) + Sync + Send,
{
    let mut none: Vec<()> = Vec::new(); // zero-sized partials: no allocation
    for_each_chunk2(a, b, chunk, &mut none, |first, sa, sb, _| f(first, sa, sb));
}
