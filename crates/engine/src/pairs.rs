//! The pair table: candidate pairs keyed by their sorted particle ids `(i < j)`, each with its
//! contact state. States are carried across neighbour-list rebuilds by a merge of the two
//! sorted key lists, so a contact never loses its history when the list is rebuilt.

use crate::contact::PairState;

#[derive(Debug, Clone, Default, PartialEq)]
pub struct PairTable {
    /// Sorted keys `[i, j]`, i < j.
    pub keys: Vec<[u32; 2]>,
    /// Contact state of each key.
    pub states: Vec<PairState>,
}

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
    /// giving new pairs a fresh state. `scratch` is reused to avoid allocation.
    pub fn rekey(&mut self, new_keys: &mut Vec<[u32; 2]>, scratch: &mut Vec<PairState>) {
        debug_assert!(new_keys.windows(2).all(|w| w[0] < w[1]));
        scratch.clear();
        let mut k = 0;
        for key in new_keys.iter() {
            while k < self.keys.len() && self.keys[k] < *key {
                k += 1;
            }
            if k < self.keys.len() && self.keys[k] == *key {
                scratch.push(self.states[k]);
            } else {
                scratch.push(PairState::default());
            }
        }
        std::mem::swap(&mut self.keys, new_keys);
        std::mem::swap(&mut self.states, scratch);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn contact_state_survives_a_rebuild_keyed_by_the_sorted_pair() {
        let mut t = PairTable::default();
        let mut keys = vec![[0, 1], [0, 2], [3, 4]];
        let mut scratch = Vec::new();
        t.rekey(&mut keys, &mut scratch);
        t.states[1].normal.a = 7.0;
        t.states[2].normal.a = 9.0;
        let mut keys = vec![[0, 2], [1, 5], [3, 4]];
        t.rekey(&mut keys, &mut scratch);
        assert_eq!(t.keys, vec![[0, 2], [1, 5], [3, 4]]);
        assert_eq!(t.states[0].normal.a, 7.0);
        assert_eq!(t.states[1].normal.a, 0.0);
        assert_eq!(t.states[2].normal.a, 9.0);
        assert_eq!(t.find(4, 3), Some(2));
        assert_eq!(t.find(0, 1), None);
    }
}
