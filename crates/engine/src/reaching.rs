//! The pairs of earlier blocks that reach each block of particles, listed once for a pair table
//! and a placement of the blocks, for the scatter ([`crate::forces::scatter_block`]).
//!
//! A block of particles `first..end` takes, before its own pairs, every pair `k` whose first
//! particle is before the block and whose second is in it (`key[0] < first ≤ key[1] < end`),
//! in ascending `k`. Without a list the block finds them by a pass over all earlier pairs'
//! keys at every step (on two threads, ~600 keys for ~50 pairs). The list holds the same pairs
//! in the same order, so the forces' sums, and so the bits, are those of the pass. It is made
//! again whenever the table or the blocks change ([`Reaching::update`]).

use crate::chunks::PARTICLE_CHUNK;
use crate::pairs::PairTable;

/// Each block's list (module docs), for one table and placement.
#[derive(Debug, Clone, Default)]
pub struct Reaching {
    /// What the lists were made for: the table's (neighbour builds, re-sorts, pairs), the
    /// particle count and the blocks' end chunks; `None` before the first.
    made_for: Option<((u64, u64, usize), usize)>,
    ends: Vec<usize>,
    /// Per block after the first: its first and end particle, and its list; only the first
    /// `used` are this placement's (the others are kept, so that a placement of more blocks
    /// later allocates nothing).
    blocks: Vec<(usize, usize, Vec<u32>)>,
    used: usize,
}

impl Reaching {
    /// Make the lists for `table` and the particle blocks ending at chunks `ends` over
    /// `particles` particles, unless they are made for these already. `version` is the
    /// table's (neighbour builds, re-sorts): the keys change only with one of them. Allocates
    /// only when the table grows or the number of blocks exceeds every earlier one (each list
    /// has room for every pair).
    pub fn update(&mut self, table: &PairTable, version: (u64, u64), particles: usize, ends: &[usize]) {
        let made_for = Some(((version.0, version.1, table.len()), particles));
        if self.made_for == made_for && self.ends[..] == *ends {
            return;
        }
        let bound = |c: usize| (c * PARTICLE_CHUNK).min(particles);
        self.used = ends.len().saturating_sub(1);
        if self.blocks.len() < self.used {
            self.blocks.resize_with(self.used, Default::default);
        }
        for (b, block) in self.blocks[..self.used].iter_mut().enumerate() {
            (block.0, block.1) = (bound(ends[b]), bound(ends[b + 1]));
            block.2.clear();
            block.2.reserve(table.len());
        }
        let block_of = |i: usize| ends.partition_point(|&c| bound(c) <= i);
        for (k, key) in table.keys.iter().enumerate() {
            let (bi, bj) = (block_of(key[0] as usize), block_of(key[1] as usize));
            if bj > bi && bj <= self.used {
                self.blocks[bj - 1].2.push(k as u32);
            }
        }
        self.ends.clear();
        self.ends.extend_from_slice(ends);
        self.made_for = made_for;
    }

    /// The list of the block `first..end`, if one was made for exactly that block.
    pub fn of_block(&self, first: usize, end: usize) -> Option<&[u32]> {
        self.blocks[..self.used].iter().find(|b| b.0 == first && b.1 == end).map(|b| &b.2[..])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_block_lists_the_earlier_pairs_that_reach_it_in_pair_order() {
        let mut table = PairTable::default();
        // 100 particles, pairs between particles up to 40 apart, in key order.
        let mut keys: Vec<[u32; 2]> = (0..100u32)
            .flat_map(|i| (i + 1..100).filter(move |j| (j - i) % 7 == 3 && j - i < 40).map(move |j| [i, j]))
            .collect();
        table.rekey(&mut keys, &mut Vec::new(), &mut Vec::new());
        table.index_particles(100);
        let ends = [1, 2, 4]; // chunks of 32: blocks 0..32, 32..64, 64..100
        let mut r = Reaching::default();
        r.update(&table, (1, 0), 100, &ends);
        assert_eq!(r.of_block(0, 32), None, "the first block has no earlier pairs");
        for (first, end) in [(32, 64), (64, 100)] {
            let pass: Vec<u32> = (0..table.len() as u32)
                .filter(|&k| {
                    let [i, j] = table.keys[k as usize].map(|e| e as usize);
                    i < first && j >= first && j < end
                })
                .collect();
            assert!(!pass.is_empty());
            assert_eq!(r.of_block(first, end), Some(&pass[..]), "block {first}..{end}");
        }
        assert_eq!(r.of_block(32, 63), None, "no list for a block it was not made for");
        // Other blocks: made again.
        r.update(&table, (1, 0), 100, &[2, 4]);
        assert_eq!(r.of_block(32, 64), None);
        assert!(r.of_block(64, 100).is_some_and(|l| !l.is_empty()));
    }
}
