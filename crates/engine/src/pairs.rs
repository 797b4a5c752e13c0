//! The pair table: candidate pairs keyed by their sorted particle ids `(i < j)`, each with its
//! contact state. States are carried across neighbour-list rebuilds by a merge of the two
//! sorted key lists, so a contact never loses its history when the list is rebuilt.
//!
//! The table also lists, per particle, the pairs it belongs to in ascending pair order (a
//! compressed sparse row index), so that forces can be gathered per particle in parallel in
//! exactly the order a serial loop over the pairs would add them.

use crate::contact::PairState;

#[derive(serde::Serialize, serde::Deserialize, Debug, Clone, Default, PartialEq)]
pub struct PairTable {
    /// Sorted keys `[i, j]`, i < j.
    pub keys: Vec<[u32; 2]>,
    /// Contact state of each key.
    pub states: Vec<PairState>,
    /// Pairs of particle `i`: `incidence[offsets[i]..offsets[i + 1]]`, ascending, each entry
    /// `2k` (i is the pair's first particle) or `2k + 1` (its second).
    pub offsets: Vec<u32>,
    pub incidence: Vec<u32>,
}

/// [`PairTable::rekey`]'s `from` of a pair that was not in the table.
pub const NEW_PAIR: u32 = u32::MAX;

impl PairTable {
    pub fn len(&self) -> usize {
        self.keys.len()
    }
    pub fn is_empty(&self) -> bool {
        self.keys.is_empty()
    }

    /// Index of a key, if the pair is in the table.
    pub fn find(&self, i: u32, j: u32) -> Option<usize> {
        let key = if i < j { [i, j] } else { [j, i] };
        self.keys.binary_search(&key).ok()
    }

    /// Replace the keys by `new_keys` (sorted), keeping the state of every surviving pair and
    /// giving new pairs a fresh state; `from[k]` is then the index new pair `k` had before
    /// ([`NEW_PAIR`] for a pair not in the table before). `scratch` is reused to avoid
    /// allocation.
    pub fn rekey(&mut self, new_keys: &mut Vec<[u32; 2]>, scratch: &mut Vec<PairState>, from: &mut Vec<u32>) {
        debug_assert!(new_keys.windows(2).all(|w| w[0] < w[1]));
        scratch.clear();
        from.clear();
        let mut k = 0;
        for key in new_keys.iter() {
            while k < self.keys.len() && self.keys[k] < *key {
                k += 1;
            }
            if k < self.keys.len() && self.keys[k] == *key {
                scratch.push(self.states[k]);
                from.push(k as u32);
            } else {
                scratch.push(PairState::default());
                from.push(NEW_PAIR);
            }
        }
        std::mem::swap(&mut self.keys, new_keys);
        std::mem::swap(&mut self.states, scratch);
    }

    /// Rebuild the per-particle index for `n` particles (after [`PairTable::rekey`]).
    pub fn index_particles(&mut self, n: usize) {
        self.offsets.clear();
        self.offsets.resize(n + 1, 0);
        for key in &self.keys {
            self.offsets[key[0] as usize + 1] += 1;
            self.offsets[key[1] as usize + 1] += 1;
        }
        for i in 0..n {
            self.offsets[i + 1] += self.offsets[i];
        }
        self.incidence.clear();
        self.incidence.resize(2 * self.keys.len(), 0);
        let mut fill: Vec<u32> = self.offsets[..n].to_vec();
        for (k, key) in self.keys.iter().enumerate() {
            for (side, &i) in key.iter().enumerate() {
                self.incidence[fill[i as usize] as usize] = 2 * k as u32 + side as u32;
                fill[i as usize] += 1;
            }
        }
    }

    /// Pair entries of particle `i` (see [`PairTable::incidence`]).
    #[inline]
    pub fn pairs_of(&self, i: usize) -> &[u32] {
        &self.incidence[self.offsets[i] as usize..self.offsets[i + 1] as usize]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn contact_state_survives_a_rebuild_keyed_by_the_sorted_pair() {
        let mut t = PairTable::default();
        let mut keys = vec![[0, 1], [0, 2], [3, 4]];
        let (mut scratch, mut from) = (Vec::new(), Vec::new());
        t.rekey(&mut keys, &mut scratch, &mut from);
        assert_eq!(from, vec![NEW_PAIR; 3]);
        t.states[1].normal.a = 7.0;
        t.states[2].normal.a = 9.0;
        let mut keys = vec![[0, 2], [1, 5], [3, 4]];
        t.rekey(&mut keys, &mut scratch, &mut from);
        assert_eq!(from, vec![1, NEW_PAIR, 2], "where each pair was");
        assert_eq!(t.keys, vec![[0, 2], [1, 5], [3, 4]]);
        assert_eq!(t.states[0].normal.a, 7.0);
        assert_eq!(t.states[1].normal.a, 0.0);
        assert_eq!(t.states[2].normal.a, 9.0);
        assert_eq!(t.find(4, 3), Some(2));
        assert_eq!(t.find(0, 1), None);
    }

    #[test]
    fn each_particle_lists_its_pairs_in_ascending_order_with_its_side() {
        let mut t = PairTable::default();
        t.rekey(&mut vec![[0, 2], [0, 3], [1, 2], [2, 3]], &mut Vec::new(), &mut Vec::new());
        t.index_particles(5);
        assert_eq!(t.pairs_of(0), &[0, 2]);
        assert_eq!(t.pairs_of(1), &[4]);
        assert_eq!(t.pairs_of(2), &[1, 5, 6]);
        assert_eq!(t.pairs_of(3), &[3, 7]);
        assert!(t.pairs_of(4).is_empty());
    }
}
