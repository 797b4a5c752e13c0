//! Storage order of the particles: by position, so that neighbours sit close in memory.
//!
//! Particles are stored sorted by the cell (of a grid of neighbour-cutoff cells) they start in,
//! the axis with the most cells varying slowest; ties keep the input order. Pairs, listed by
//! their first particle, then touch nearby memory, and when the particle and pair loops are
//! split between threads by index range, most pairs have both particles in one thread's range
//! (docs/performance-log.md, "Seventh stop"). Systems of at most [`MIN_SORTED`] particles keep
//! the input order.
//!
//! The order is internal: [`crate::System`] takes and gives particle indices in input order
//! (`rank` maps input → storage, `order` storage → input).

use crate::vec3::Vec3;

/// Systems up to this many particles are stored in input order.
pub const MIN_SORTED: usize = 256;

/// Storage order (`order[k]` = input index of the particle stored at k) of particles at
/// `positions`, for cells of size `cell`.
pub fn spatial_order(positions: &[Vec3], cell: f64) -> Vec<u32> {
    let n = positions.len();
    if n <= MIN_SORTED || !(cell.is_finite() && cell > 0.0) {
        return (0..n as u32).collect();
    }
    let grid = Grid::over(positions, cell);
    // Each key made once (a sort by a key function makes both keys again at every comparison,
    // a division and a floor per axis each: ~0.2 ms at each neighbour build of 832
    // particles), sorted with the index after it: the stable sort by key, ties in input order.
    let mut keyed: Vec<(u64, u32)> = positions.iter().zip(0..).map(|(x, i)| (grid.key(x), i)).collect();
    keyed.sort_unstable();
    keyed.into_iter().map(|(_, i)| i).collect()
}

/// The grid of the order: cells of size `cell` from the positions' low corner, the axis with
/// the most cells first.
struct Grid {
    lo: Vec3,
    cells: [u64; 3],
    axes: [usize; 3],
    cell: f64,
}

impl Grid {
    fn over(positions: &[Vec3], cell: f64) -> Grid {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for x in positions {
            for k in 0..3 {
                lo[k] = lo[k].min(x[k]);
                hi[k] = hi[k].max(x[k]);
            }
        }
        let cells: [u64; 3] = std::array::from_fn(|k| (((hi[k] - lo[k]) / cell).floor() as u64).min(1 << 20) + 1);
        let mut axes = [0usize, 1, 2];
        axes.sort_by_key(|&k| std::cmp::Reverse(cells[k])); // stable: ties keep x, y, z
        Grid { lo, cells, axes, cell }
    }

    /// The cell of `x`, numbered along the axes in order.
    fn key(&self, x: &Vec3) -> u64 {
        self.axes.iter().fold(0u64, |acc, &k| {
            let c = (((x[k] - self.lo[k]) / self.cell).floor() as u64).min(self.cells[k] - 1);
            acc * self.cells[k] + c
        })
    }
}

/// The inverse permutation: `rank[order[k]] = k`.
pub fn ranks(order: &[u32]) -> Vec<u32> {
    let mut rank = vec![0u32; order.len()];
    for (k, &i) in order.iter().enumerate() {
        rank[i as usize] = k as u32;
    }
    rank
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn particles_are_ordered_by_cell_along_the_longest_axis_first() {
        // 300 points on a line along z, given in reverse: sorted they come back in z order.
        let xs: Vec<Vec3> = (0..300).rev().map(|k| [0.5, 0.1, k as f64]).collect();
        let order = spatial_order(&xs, 1.0);
        assert_eq!(order[0], 299);
        assert!(order.windows(2).all(|w| xs[w[0] as usize][2] < xs[w[1] as usize][2]));
        let rank = ranks(&order);
        for (k, &i) in order.iter().enumerate() {
            assert_eq!(rank[i as usize] as usize, k);
        }
        // Many particles to a cell, given out of order: by cell, and in input order within one.
        let cloud = crate::random::Lcg(7).vecs(2000, 1.0, 0.0);
        let grid = Grid::over(&cloud, 0.2);
        let order = spatial_order(&cloud, 0.2);
        assert_eq!(ranks(&order).len(), cloud.len());
        for w in order.windows(2) {
            let (a, b) = (grid.key(&cloud[w[0] as usize]), grid.key(&cloud[w[1] as usize]));
            assert!(a < b || (a == b && w[0] < w[1]), "{w:?}: cells {a} and {b}");
        }
        let mut seen = order.clone();
        seen.sort_unstable();
        assert_eq!(seen, (0..2000).collect::<Vec<u32>>(), "a permutation");
        // Small systems keep their order.
        assert_eq!(spatial_order(&xs[..10], 1.0), (0..10).collect::<Vec<u32>>());
    }
}
