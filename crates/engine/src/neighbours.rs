//! Cell-list neighbour search with a Verlet skin.
//!
//! A pair is a candidate when its centre distance is below `R_i + R_j + reach + skin`, where
//! `reach` is the largest gap at which any pair can interact: the JKR neck of the receding
//! branch (α_f(Γr)) and the Hamaker range, taken explicitly from the contact model. The list is
//! rebuilt when some particle has moved more than skin/2 since the last build. Pairs of two
//! group members (wall–wall) are never candidates. The scan reads the particles in cell order
//! by component, four candidates at a time where the processor has AVX2 ([`scan`]); a periodic axis
//! of fewer than three cells, or a particle outside the box, takes the scalar scan with the
//! minimum image instead.

use crate::domain::Domain;
use crate::particles::{Particles, FREE};
use crate::vec3::{self, Vec3};

mod scan;
use scan::{Columns, Run};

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
    /// Unused (the build's particles in cell order are in `sorted`), kept empty so that the
    /// checkpoint layout stays that of `checkpoint::FORMAT` 1 (2 only adds a checksum before it).
    order: Vec<usize>,
    cell_start: Vec<usize>,
    /// Scratch of [`NeighbourSearch::build`]: the particles in cell order, and the runs of
    /// a cell and its stencil's cells.
    #[serde(skip)]
    sorted: Columns,
    #[serde(skip)]
    runs: Vec<Run>,
    /// Scratch of [`NeighbourSearch::build`]: the keys as numbers, to sort them.
    #[serde(skip)]
    keys: Vec<u64>,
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
        // A particle outside the box along a periodic axis is placed by its image in it.
        let images = domain.images();
        let in_box = |x: &Vec3| (0..3).all(|k| !domain.periodic[k] || (x[k] >= domain.lo[k] && x[k] < domain.hi[k]));
        let all_in_box = p.position.iter().all(in_box);
        let coord = |x: Vec3, k: usize| -> usize {
            let x = if all_in_box { x } else { images.wrap(x) };
            // Truncation is the floor for c ≥ 0 (and a NaN goes to cell 0 either way).
            let c = (x[k] - origin[k]) / size[k];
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
        // The particles in cell order, each with what the scan reads of it.
        self.order.clear();
        self.sorted.resize(n);
        let mut fill = self.cell_start.clone();
        for (i, &c) in self.cell_of.iter().enumerate() {
            self.sorted.set(fill[c], p.position[i], p.radius[i], i as u32, p.group[i] == FREE);
            fill[c] += 1;
        }
        // Where every periodic axis has three cells or more and every particle lies in the
        // box, the cells at −1, 0 and +1 along an axis are three different cells, each seen
        // through one periodic image. A pair within the cut-off (at most a third of a period)
        // is then seen from its cells through the image of its minimum-image displacement,
        // and `(b − a) − shift` with its cell's shift (0 or ±L) is the arithmetic of
        // `Images::displacement` for it, without its tests; a pair seen through another
        // image is farther than the cut-off either way. Otherwise the cells are
        // deduplicated and each pair takes the minimum image. The list is the same.
        let shifted = all_in_box && (0..3).all(|k| !domain.periodic[k] || cells[k] >= 3);
        // The cells at −1, 0 and +1 from cell `c` along axis `k` (wrapped where periodic,
        // within the grid otherwise) with the shift of their image, and how many there are.
        let around = |c: usize, k: usize| -> ([(usize, f64); 3], usize) {
            let (m, l) = (cells[k], domain.length(k));
            let mut at = ([(0, 0.0); 3], 0);
            for v in [c as i64 - 1, c as i64, c as i64 + 1] {
                at.0[at.1] = if !domain.periodic[k] {
                    if v < 0 || v >= m as i64 {
                        continue;
                    }
                    (v as usize, 0.0)
                } else if v < 0 {
                    (m - 1, l)
                } else if v as usize >= m {
                    (v as usize - m, -l)
                } else {
                    (v as usize, 0.0)
                };
                at.1 += 1;
            }
            at
        };
        let mut stencil: Vec<(usize, Vec3)> = Vec::with_capacity(27);
        let wide = crate::isa::wide();
        let gap = (self.reach, self.skin);
        for cx in 0..cells[0] {
            for cy in 0..cells[1] {
                for cz in 0..cells[2] {
                    let c = (cx * cells[1] + cy) * cells[2] + cz;
                    // Each cell against itself and the cells of its stencil after it (this
                    // cell's particles first): the stencil's relation is symmetric, so each
                    // pair of cells is scanned once, and each pair of particles seen once.
                    stencil.clear();
                    stencil.push((c, [0.0; 3]));
                    let (xs, ys, zs) = (around(cx, 0), around(cy, 1), around(cz, 2));
                    for &(x, sx) in &xs.0[..xs.1] {
                        for &(y, sy) in &ys.0[..ys.1] {
                            for &(z, sz) in &zs.0[..zs.1] {
                                let nc = (x * cells[1] + y) * cells[2] + z;
                                if nc > c {
                                    stencil.push((nc, [sx, sy, sz]));
                                }
                            }
                        }
                    }
                    if !shifted {
                        // A cell met along two offsets (an axis of one or two cells) once.
                        stencil.sort_unstable_by_key(|e| e.0);
                        stencil.dedup_by_key(|e| e.0);
                    }
                    scan::runs_of(&stencil, &self.cell_start, &mut self.runs);
                    let own = self.cell_start[c]..self.cell_start[c + 1];
                    if !shifted {
                        scan::scan_images(&self.sorted, own, &self.runs, &images, gap, out);
                    } else if wide {
                        #[cfg(target_arch = "x86_64")]
                        // SAFETY: `isa::wide` found AVX2 (and the rest of x86-64-v3).
                        unsafe {
                            scan::scan_shifted_wide(&self.sorted, own, &self.runs, gap, out)
                        };
                    } else {
                        scan::scan_shifted(&self.sorted, own, &self.runs, gap, out);
                    }
                }
            }
        }
        // Sorted as one number each (`i·2³² + j`, the keys' order): about twice as fast.
        self.keys.clear();
        self.keys.extend(out.iter().map(|&[i, j]| (i as u64) << 32 | j as u64));
        self.keys.sort_unstable();
        out.clear();
        out.extend(self.keys.iter().map(|&k| [(k >> 32) as u32, k as u32]));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cloud(n: usize, l: f64, seed: u64) -> Particles {
        // Positions in [0, l)³.
        let mut u = crate::random::Lcg(seed);
        let mut next = || u.next();
        let mut p = Particles::default();
        for _ in 0..n {
            p.position.push([next() * l, next() * l, next() * l]);
            p.radius.push(0.04 + 0.01 * next());
            p.group.push(FREE);
        }
        p
    }

    /// Every pair `[i < j]` whose minimum-image distance is below the sum of the radii and
    /// `gap`, by a test of every pair.
    fn brute_force(p: &Particles, domain: &Domain, gap: f64) -> Vec<[u32; 2]> {
        let mut pairs = Vec::new();
        for i in 0..p.len() {
            for j in i + 1..p.len() {
                let d = domain.displacement(p.position[i], p.position[j]);
                let r = p.radius[i] + p.radius[j] + gap;
                if vec3::dot(d, d) < r * r {
                    pairs.push([i as u32, j as u32]);
                }
            }
        }
        pairs
    }

    #[test]
    fn cell_list_finds_exactly_the_pairs_of_a_brute_force_search() {
        let p = cloud(400, 1.0, 7);
        // The same cloud with particles a period away from where they were, outside the box.
        let mut outside = p.clone();
        for x in outside.position.iter_mut().step_by(7) {
            x[0] += 1.0;
        }
        for (p, periodic) in [(&p, [false; 3]), (&p, [true, false, true]), (&p, [true; 3]), (&outside, [true; 3])] {
            let domain = Domain { lo: [0.0; 3], hi: [1.0; 3], periodic };
            let mut search = NeighbourSearch::new(0.01, 0.02);
            let mut list = Vec::new();
            search.build(p, &domain, &mut list);
            assert_eq!(list, brute_force(p, &domain, 0.03), "periodic = {periodic:?}");
            assert!(!list.is_empty());
        }
    }

    #[test]
    fn periodic_axes_of_one_two_and_three_cells_list_each_pair_once() {
        // Cut-off 0.13: x 0.3 long (two cells), z 0.2 (one), y 0.4 (three).
        let mut p = cloud(150, 1.0, 11);
        for x in &mut p.position {
            (x[0], x[1], x[2]) = (0.3 * x[0], 0.4 * x[1], 0.2 * x[2]);
        }
        let domain = Domain { lo: [0.0; 3], hi: [0.3, 0.4, 0.2], periodic: [true; 3] };
        let mut search = NeighbourSearch::new(0.01, 0.02);
        let mut list = Vec::new();
        search.build(&p, &domain, &mut list);
        assert_eq!(search.cell_start.len(), 2 * 3 + 1, "two cells by three by one");
        assert_eq!(list, brute_force(&p, &domain, 0.03));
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
