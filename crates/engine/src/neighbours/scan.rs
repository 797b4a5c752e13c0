//! The scan of a neighbour build: the pairs within the cut-off `R_a + R_b + reach + skin` of a
//! cell's particles, with the particles of the cell and of its stencil's cells after it, read
//! in place from the particles in cell order by component ([`Columns`]), cell after cell or in
//! runs of cells ([`Run`]).
//!
//! Where each stencil cell is seen through one periodic image (`NeighbourSearch::build`), a
//! pair's displacement is `(b − a) − shift` with its cell's shift, and the test
//! `|d|² < (((R_a + R_b) + reach) + skin)²` is made four pairs at a time in AVX2 lanes
//! ([`scan_shifted_wide`]), each lane with the scalar operations of [`scan_shifted`] in their
//! order: both give the same pairs. (Which pairs beyond the reach are listed changes no force
//! in any case, docs/decisions.md; the same list keeps the re-sort test's spread the same.)

use crate::domain::Images;
use crate::vec3::{self, Vec3};
use std::ops::Range;

/// Particles by component: positions, radii, storage indices and whether each is free.
#[derive(Debug, Clone, Default)]
pub(super) struct Columns {
    x: [Vec<f64>; 3],
    r: Vec<f64>,
    index: Vec<u32>,
    free: Vec<bool>,
}

impl Columns {
    /// `n` particles (their values stale until set).
    pub(super) fn resize(&mut self, n: usize) {
        for c in &mut self.x {
            c.resize(n, 0.0);
        }
        self.r.resize(n, 0.0);
        self.index.resize(n, 0);
        self.free.resize(n, false);
    }

    /// Particle `k` of the columns.
    pub(super) fn set(&mut self, k: usize, x: Vec3, r: f64, index: u32, free: bool) {
        for (column, x) in self.x.iter_mut().zip(x) {
            column[k] = x;
        }
        (self.r[k], self.index[k], self.free[k]) = (r, index, free);
    }

    fn position(&self, k: usize) -> Vec3 {
        [self.x[0][k], self.x[1][k], self.x[2][k]]
    }
}

/// A run of particles of the columns in cell order (`start..end`), all seen through `shift`:
/// one cell, or cells next to each other in the order with the same shift.
#[derive(Debug, Clone, Copy)]
pub(super) struct Run {
    pub start: usize,
    pub end: usize,
    pub shift: Vec3,
}

/// The runs of a cell `c` (its own particles first) and of its stencil's cells after it:
/// `cells` (each with its shift) as runs of `cell_start`'s ranges, merged where a cell starts
/// where the run before it ends with the same shift.
pub(super) fn runs_of(cells: &[(usize, Vec3)], cell_start: &[usize], runs: &mut Vec<Run>) {
    runs.clear();
    for &(nc, shift) in cells {
        let (start, end) = (cell_start[nc], cell_start[nc + 1]);
        match runs.last_mut() {
            Some(last) if last.end == start && last.shift == shift => last.end = end,
            _ => runs.push(Run { start, end, shift }),
        }
    }
}

/// Where the particles `b` of run `k` that the scanned particle `a` meets start: after `a` in
/// the first run (which starts with the scanned cell's particles), at the start of the others.
#[inline(always)]
fn from(runs: &[Run], k: usize, a: usize) -> usize {
    if k == 0 {
        a + 1
    } else {
        runs[k].start
    }
}

/// The pair of particles `a` and `b` of `p`, as a key `[i < j]`, when either is free.
#[inline(always)]
fn push(p: &Columns, a: usize, b: usize, out: &mut Vec<[u32; 2]>) {
    let (i, j) = (p.index[a], p.index[b]);
    if p.free[a] | p.free[b] {
        out.push([i.min(j), i.max(j)]);
    }
}

/// Whether particles `a` and `b` of `p`, `d` apart, are within the cut-off.
#[inline(always)]
fn within(p: &Columns, a: usize, b: usize, d: Vec3, (reach, skin): (f64, f64)) -> bool {
    let cut = p.r[a] + p.r[b] + reach + skin;
    vec3::dot(d, d) < cut * cut
}

/// The displacement from `a` to `b` seen through `shift`: `(b − a) − shift`.
#[inline(always)]
fn shifted(a: Vec3, b: Vec3, shift: Vec3) -> Vec3 {
    vec3::sub(vec3::sub(b, a), shift)
}

/// The pairs within the cut-off of each particle `a` of `own` (the scanned cell's, where the
/// first of `runs` starts) with the particles it meets ([`from`]), into `out`, for a gap
/// `reach + skin` beyond touch, each pair's displacement `displacement(a, b, shift)` with its
/// run's shift.
#[inline(always)]
fn scan_with(
    p: &Columns,
    (own, runs): (Range<usize>, &[Run]),
    gap: (f64, f64),
    displacement: impl Fn(Vec3, Vec3, Vec3) -> Vec3,
    out: &mut Vec<[u32; 2]>,
) {
    for a in own {
        for (k, run) in runs.iter().enumerate() {
            for b in from(runs, k, a)..run.end {
                if within(p, a, b, displacement(p.position(a), p.position(b), run.shift), gap) {
                    push(p, a, b, out);
                }
            }
        }
    }
}

/// [`scan_with`] with each pair's displacement `(b − a) − shift`.
pub(super) fn scan_shifted(p: &Columns, own: Range<usize>, runs: &[Run], gap: (f64, f64), out: &mut Vec<[u32; 2]>) {
    scan_with(p, (own, runs), gap, shifted, out)
}

/// [`scan_with`] with each pair's minimum-image displacement (the shifts not used). The
/// displacement's square and the sum of the radii are the same bits from either end
/// (b − a = −(a − b), exactly).
pub(super) fn scan_images(
    p: &Columns,
    own: Range<usize>,
    runs: &[Run],
    images: &Images,
    gap: (f64, f64),
    out: &mut Vec<[u32; 2]>,
) {
    scan_with(p, (own, runs), gap, |a, b, _| images.displacement(a, b), out)
}

/// [`scan_shifted`] four pairs at a time in AVX2 lanes (the same pairs, in the same order).
///
/// # Safety
/// The processor must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
pub(super) unsafe fn scan_shifted_wide(
    p: &Columns,
    own: Range<usize>,
    runs: &[Run],
    gap: (f64, f64),
    out: &mut Vec<[u32; 2]>,
) {
    use crate::simd::F4;
    let (x, r) = ([&p.x[0][..], &p.x[1][..], &p.x[2][..]], &p.r[..]);
    let (reach, skin) = gap;
    for a in own {
        let ax = [F4::splat(x[0][a]), F4::splat(x[1][a]), F4::splat(x[2][a])];
        let ar = F4::splat(r[a]);
        for (k, run) in runs.iter().enumerate() {
            let s = [F4::splat(run.shift[0]), F4::splat(run.shift[1]), F4::splat(run.shift[2])];
            // Four particles at a time, the last one to three in the first lanes of a masked
            // load (the lanes beyond the run's end left out of the pairs found).
            let mut b = from(runs, k, a);
            while b < run.end {
                let lanes = &run_slice(x, r, b, run.end);
                let d = [
                    (F4::load_first(lanes.0[0]) - ax[0]) - s[0],
                    (F4::load_first(lanes.0[1]) - ax[1]) - s[1],
                    (F4::load_first(lanes.0[2]) - ax[2]) - s[2],
                ];
                let cut = ((ar + F4::load_first(lanes.1)) + reach) + skin;
                let inside = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).lt(cut * cut).bits();
                let mut bits = inside & ((1 << (run.end - b).min(4)) - 1);
                while bits != 0 {
                    push(p, a, b + bits.trailing_zeros() as usize, out);
                    bits &= bits - 1;
                }
                b += 4;
            }
        }
    }
}

/// The positions by component and the radii of particles `b..end`.
#[inline(always)]
fn run_slice<'a>(x: [&'a [f64]; 3], r: &'a [f64], b: usize, end: usize) -> ([&'a [f64]; 3], &'a [f64]) {
    ([&x[0][b..end], &x[1][b..end], &x[2][b..end]], &r[b..end])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A cloud of particles by component, one in five not free, cut into runs (the first the
    /// scanned particles') with shifts of 0 or ±1.
    fn cloud(n: usize, seed: u64) -> (Columns, Vec<Run>) {
        let mut u = crate::random::Lcg(seed);
        let mut p = Columns::default();
        p.resize(n);
        for k in 0..n {
            let x = [u.next(), u.next(), u.next()];
            p.set(k, x, 0.05 + 0.05 * u.next(), k as u32, k % 5 != 0);
        }
        let (a, b) = (n / 4, n / 2);
        let runs = vec![
            Run { start: 0, end: a, shift: [0.0; 3] },
            Run { start: a, end: b, shift: [1.0, 0.0, -1.0] },
            Run { start: b, end: n, shift: [0.0, -1.0, 1.0] },
        ];
        (p, runs)
    }

    #[test]
    fn the_lanes_find_the_pairs_of_the_scalar_scan_in_its_order() {
        for n in [60, 61, 9, 3, 200] {
            let (p, runs) = cloud(n, n as u64);
            let gap = (0.01, 0.3);
            let mut scalar = Vec::new();
            scan_shifted(&p, 0..n / 8, &runs, gap, &mut scalar);
            assert!(scalar.len() > 2 || n < 10, "n = {n}: few pairs found ({})", scalar.len());
            // The processor's features, not `isa::wide`, which `POWDERDAMP_BASELINE` turns off.
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx2") {
                let mut lanes = Vec::new();
                // SAFETY: the processor has AVX2 (above).
                unsafe { scan_shifted_wide(&p, 0..n / 8, &runs, gap, &mut lanes) };
                assert_eq!(lanes, scalar, "n = {n}");
            }
        }
    }

    #[test]
    fn cells_next_to_each_other_with_one_shift_make_one_run() {
        let cell_start = [0, 2, 5, 5, 9, 12];
        let (z, s) = ([0.0; 3], [1.0, 0.0, 0.0]);
        let mut runs = Vec::new();
        runs_of(&[(1, z), (2, z), (3, z), (4, s), (0, s)], &cell_start, &mut runs);
        let got: Vec<_> = runs.iter().map(|r| (r.start, r.end, r.shift)).collect();
        assert_eq!(got, vec![(2, 9, z), (9, 12, s), (0, 2, s)]);
    }
}
