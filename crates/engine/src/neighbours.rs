//! Cell-list neighbour search with a Verlet skin.
//!
//! A pair is a candidate when its centre distance is below `R_i + R_j + reach + skin`, where
//! `reach` is the largest gap at which any pair can interact: the JKR neck of the receding
//! branch (α_f(Γr)) and the Hamaker range, taken explicitly from the contact model. The list is
//! rebuilt when some particle has moved more than skin/2 since the last build. Pairs of two
//! group members (wall–wall) are never candidates.

use crate::domain::Domain;
use crate::particles::{Particles, FREE};
use crate::vec3::{self, Vec3};

#[derive(serde::Serialize, serde::Deserialize, Debug, Clone, Default)]
pub struct NeighbourSearch {
    /// Largest interaction gap beyond touch, m.
    pub reach: f64,
    /// Verlet skin, m.
    pub skin: f64,
    /// Positions at the last build.
    pub reference: Vec<Vec3>,
    /// Number of builds so far.
    pub builds: u64,
    cell_of: Vec<usize>,
    order: Vec<usize>,
    cell_start: Vec<usize>,
}

impl NeighbourSearch {
    pub fn new(reach: f64, skin: f64) -> Self {
        NeighbourSearch { reach, skin, ..Default::default() }
    }

    /// Largest centre distance at which a pair of radius `r_max` spheres is listed.
    pub fn list_cutoff(&self, r_max: f64) -> f64 {
        2.0 * r_max + self.reach + self.skin
    }

    /// Squared distance the particle stored at `i`, now at `x`, moved since the last build, m²
    /// (checked by the first half of each step, as it drifts the particle; infinite for a
    /// search without a reference for every particle, which needs a build). Beyond
    /// [`NeighbourSearch::rebuild_limit2`] the list must be rebuilt. Below that limit it is
    /// the plain difference's square, which is never less than the minimum image's: an upper
    /// bound of the distance moved on the periodic box either way.
    #[inline]
    pub fn displacement2(&self, i: usize, x: Vec3, domain: &Domain) -> f64 {
        let Some(r) = self.reference.get(i) else { return f64::INFINITY };
        self.displacement2_from(*r, x, domain)
    }

    /// [`NeighbourSearch::displacement2`] from the position `r` of the last build, m².
    #[inline]
    pub fn displacement2_from(&self, r: Vec3, x: Vec3, domain: &Domain) -> f64 {
        // The plain difference is the minimum image unless the particle crossed a periodic
        // boundary; only a large plain difference needs the minimum image.
        let d = vec3::sub(x, r);
        let plain = vec3::dot(d, d);
        if plain > self.rebuild_limit2() {
            let d = domain.displacement(r, x);
            vec3::dot(d, d)
        } else {
            plain
        }
    }

    /// Squared displacement since the last build beyond which the list must be rebuilt (half
    /// the skin, squared), m².
    #[inline]
    pub fn rebuild_limit2(&self) -> f64 {
        0.25 * self.skin * self.skin
    }

    /// Whether the list must be rebuilt for `n` particles, `moved` the flags of the drift (one
    /// per chunk of particles: one of them moved beyond [`NeighbourSearch::rebuild_limit2`]).
    pub fn needs_rebuild(&self, n: usize, moved: &[bool]) -> bool {
        self.reference.len() != n || moved.iter().any(|&f| f)
    }

    /// Build the sorted candidate list into `out`.
    pub fn build(&mut self, p: &Particles, domain: &Domain, out: &mut Vec<[u32; 2]>) {
        out.clear();
        self.builds += 1;
        self.reference.clear();
        self.reference.extend_from_slice(&p.position);
        let n = p.len();
        if n < 2 {
            return;
        }
        let r_max = p.radius.iter().cloned().fold(0.0, f64::max);
        let cutoff = self.list_cutoff(r_max);
        // Cell grid.
        let mut origin = [0.0; 3];
        let mut size = [0.0; 3];
        let mut cells = [1usize; 3];
        let mut extent = [0.0; 3];
        for k in 0..3 {
            let (lo, len) = if domain.periodic[k] {
                (domain.lo[k], domain.length(k))
            } else {
                let (mn, mx) =
                    p.position.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(x[k]), b.max(x[k])));
                (mn, (mx - mn).max(0.0))
            };
            origin[k] = lo;
            extent[k] = len;
            cells[k] = ((len / cutoff).floor().min(1e9) as usize).max(1);
        }
        // At most a few cells per particle, so a sparse wide box cannot exhaust memory.
        let max_cells = 4 * n + 27;
        while cells[0].saturating_mul(cells[1]).saturating_mul(cells[2]) > max_cells {
            let k = (0..3).max_by_key(|&k| cells[k]).unwrap_or(0);
            cells[k] = (cells[k] / 2).max(1);
        }
        for k in 0..3 {
            let c = cells[k] as f64;
            size[k] = if domain.periodic[k] { extent[k] / c } else { (extent[k] / c).max(cutoff) };
        }
        let n_cells = cells[0] * cells[1] * cells[2];
        let coord = |x: Vec3, k: usize| -> usize {
            let c = ((x[k] - origin[k]) / size[k]).floor();
            if c < 0.0 {
                0
            } else {
                (c as usize).min(cells[k] - 1)
            }
        };
        // Counting sort of particles by cell.
        self.cell_of.clear();
        self.cell_of
            .extend(p.position.iter().map(|x| (coord(*x, 0) * cells[1] + coord(*x, 1)) * cells[2] + coord(*x, 2)));
        self.cell_start.clear();
        self.cell_start.resize(n_cells + 1, 0);
        for &c in &self.cell_of {
            self.cell_start[c + 1] += 1;
        }
        for c in 0..n_cells {
            self.cell_start[c + 1] += self.cell_start[c];
        }
        self.order.clear();
        self.order.resize(n, 0);
        let mut fill = self.cell_start.clone();
        for (i, &c) in self.cell_of.iter().enumerate() {
            self.order[fill[c]] = i;
            fill[c] += 1;
        }
        // Scan each cell against its (deduplicated) neighbour cells.
        let mut neighbours: Vec<usize> = Vec::with_capacity(27);
        for cx in 0..cells[0] {
            for cy in 0..cells[1] {
                for cz in 0..cells[2] {
                    let c = (cx * cells[1] + cy) * cells[2] + cz;
                    neighbours.clear();
                    for ox in -1i64..=1 {
                        for oy in -1i64..=1 {
                            for oz in -1i64..=1 {
                                let mut idx = [0usize; 3];
                                let mut ok = true;
                                for (k, (base, off)) in [(cx, ox), (cy, oy), (cz, oz)].into_iter().enumerate() {
                                    let m = cells[k] as i64;
                                    let v = base as i64 + off;
                                    if domain.periodic[k] {
                                        idx[k] = v.rem_euclid(m) as usize;
                                    } else if v < 0 || v >= m {
                                        ok = false;
                                    } else {
                                        idx[k] = v as usize;
                                    }
                                }
                                if ok {
                                    neighbours.push((idx[0] * cells[1] + idx[1]) * cells[2] + idx[2]);
                                }
                            }
                        }
                    }
                    neighbours.sort_unstable();
                    neighbours.dedup();
                    for &i in &self.order[self.cell_start[c]..self.cell_start[c + 1]] {
                        for &nc in &neighbours {
                            for &j in &self.order[self.cell_start[nc]..self.cell_start[nc + 1]] {
                                if j <= i || (p.group[i] != FREE && p.group[j] != FREE) {
                                    continue;
                                }
                                let d = domain.displacement(p.position[i], p.position[j]);
                                let reach = p.radius[i] + p.radius[j] + self.reach + self.skin;
                                if vec3::dot(d, d) < reach * reach {
                                    out.push([i as u32, j as u32]);
                                }
                            }
                        }
                    }
                }
            }
        }
        out.sort_unstable();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cloud(n: usize, l: f64, seed: u64) -> Particles {
        // A small deterministic LCG: positions in [0, l)³.
        let mut s = seed;
        let mut next = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut p = Particles::default();
        for _ in 0..n {
            p.position.push([next() * l, next() * l, next() * l]);
            p.radius.push(0.04 + 0.01 * next());
            p.group.push(FREE);
        }
        p
    }

    #[test]
    fn cell_list_finds_exactly_the_pairs_of_a_brute_force_search() {
        let p = cloud(400, 1.0, 7);
        for periodic in [[false; 3], [true, false, true], [true; 3]] {
            let domain = Domain { lo: [0.0; 3], hi: [1.0; 3], periodic };
            let mut search = NeighbourSearch::new(0.01, 0.02);
            let mut list = Vec::new();
            search.build(&p, &domain, &mut list);
            let mut brute = Vec::new();
            for i in 0..p.len() {
                for j in i + 1..p.len() {
                    let d = domain.displacement(p.position[i], p.position[j]);
                    let r = p.radius[i] + p.radius[j] + 0.03;
                    if vec3::dot(d, d) < r * r {
                        brute.push([i as u32, j as u32]);
                    }
                }
            }
            assert_eq!(list, brute, "periodic = {periodic:?}");
            assert!(!list.is_empty());
        }
    }

    #[test]
    fn a_sparse_wide_box_uses_a_bounded_number_of_cells_and_still_finds_every_pair() {
        // Two close pairs a kilometre apart: a naive grid would need ~1e12 cells.
        let mut p = Particles::default();
        for x in [[0.0, 0.0, 0.0], [0.09, 0.0, 0.0], [1000.0, 5.0, 3.0], [1000.09, 5.0, 3.0]] {
            p.position.push(x);
            p.radius.push(0.05);
            p.group.push(FREE);
        }
        let mut search = NeighbourSearch::new(0.0, 0.01);
        let mut list = Vec::new();
        search.build(&p, &Domain::open(), &mut list);
        assert_eq!(list, vec![[0, 1], [2, 3]]);
        assert!(search.cell_start.len() <= 4 * 4 + 27 + 1);
    }
}
