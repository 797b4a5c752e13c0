//! The scatter's sums in AVX2 registers ([`super::scatter_block`] into [`LaneForces`]).
//!
//! While the pairs are added, each particle's forces by family and its torque are four
//! `[x, y, z, 0]` vectors ([`Terms`]), so that one term of a pair onto a particle is one
//! vector add or subtract instead of three scalar ones into the blocks' strided lanes. When
//! every pair is added, each block's four particles go into its force slot by 4 × 4 transposes.
//!
//! Same bits as [`super::add_terms`] into [`super::BlockForces`], operation for operation:
//! every component gets the scalar code's add or subtract of the same product, in the same pair
//! order (`n P` for the normal families, `n × T` times the lever arm for the torque, no fused
//! multiply-add). The scalar code skips a family whose force is zero and a zero tangential
//! force; here their terms are added. A zero term changes no sum: the sums start at +0, `x ± 0`
//! is `x` for `x ≠ 0`, and `+0 ± 0` is `+0` in round-to-nearest (a sum is −0 only when both of
//! its terms are; tested in `tests` below, the lanes against the scalar code).
//!
//! The transposes cost a pass over every particle, so a run takes this scatter only where a
//! particle has many pairs (`system::finish`, `lanes_scatter_pays`; docs/performance-log.md,
//! "Thirty-first stop").

#[cfg(target_arch = "x86_64")]
pub use wide::LaneForces;

/// One particle's sums: the forces of families `NORMAL`, `TANGENTIAL` and `DAMPING` at
/// their indices and the torque at index 3, each `[x, y, z, 0]` (N, N m).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[repr(C, align(32))]
pub struct Terms(pub [[f64; 4]; 4]);

#[cfg(target_arch = "x86_64")]
mod wide {
    use super::Terms;
    use crate::blocks::{Block, BLOCK};
    use crate::forces::{PairResult, PairSink, DAMPING, NORMAL, NORMAL_PARTS, TANGENTIAL};
    use crate::simd::F4;
    use std::arch::x86_64::*;

    /// Index of the torque in [`Terms`].
    const TORQUE: usize = 3;
    const _: () = assert!(NORMAL < TORQUE && TANGENTIAL < TORQUE && DAMPING < TORQUE);

    /// The forces of `count` particles, from the first of `blocks` (a run starts a block), summed
    /// in `terms` (at least `count` rounded up to whole blocks, all zero, as `done` leaves them)
    /// and put into slot `now` of the blocks by [`PairSink::done`]. Only for code compiled with
    /// AVX2 (`isa::wide`).
    pub struct LaneForces<'a> {
        pub terms: &'a mut [Terms],
        pub blocks: &'a mut [Block],
        pub count: usize,
        pub now: usize,
    }

    /// The vector `[v, 0]`.
    #[inline(always)]
    fn load3(v: [f64; 3]) -> __m256d {
        // SAFETY: AVX, which every caller is compiled with (module docs).
        unsafe { _mm256_set_pd(0.0, v[2], v[1], v[0]) }
    }

    /// `a × b` of two `[v, 0]` vectors, as `vec3::cross` makes it (`[a₁b₂ − a₂b₁, a₂b₀ − a₀b₂,
    /// a₀b₁ − a₁b₀, 0]`).
    #[inline(always)]
    fn cross(a: __m256d, b: __m256d) -> __m256d {
        // SAFETY: AVX2 (module docs).
        unsafe {
            let a_yzx = _mm256_permute4x64_pd::<0b11_00_10_01>(a);
            let b_zxy = _mm256_permute4x64_pd::<0b11_01_00_10>(b);
            let a_zxy = _mm256_permute4x64_pd::<0b11_01_00_10>(a);
            let b_yzx = _mm256_permute4x64_pd::<0b11_00_10_01>(b);
            _mm256_sub_pd(_mm256_mul_pd(a_yzx, b_zxy), _mm256_mul_pd(a_zxy, b_yzx))
        }
    }

    /// A pair's terms: the normal families' `n P` (added to j, taken from i), the tangential
    /// force (added to i, taken from j), and `n × T` (times each arm, added to both torques).
    #[inline(always)]
    fn pair_terms(r: &PairResult) -> ([__m256d; 2], __m256d, __m256d) {
        let n = load3(r.n);
        // SAFETY: AVX (module docs). Plain statements: a closure would be compiled without AVX.
        let normal = unsafe { [_mm256_mul_pd(n, _mm256_set1_pd(r.p[0])), _mm256_mul_pd(n, _mm256_set1_pd(r.p[1]))] };
        let t = load3(r.tangential);
        (normal, t, cross(n, t))
    }

    impl LaneForces<'_> {
        /// `terms[k][m] ± v`.
        #[inline(always)]
        fn add(&mut self, k: usize, m: usize, v: __m256d, minus: bool) {
            let to = &mut self.terms[k].0[m];
            // SAFETY: AVX; `to` is four f64 (unaligned loads and stores).
            unsafe {
                let f = _mm256_loadu_pd(to.as_ptr());
                let f = if minus { _mm256_sub_pd(f, v) } else { _mm256_add_pd(f, v) };
                _mm256_storeu_pd(to.as_mut_ptr(), f);
            }
        }

        /// Particle `k`'s terms of pair `r`: the force on its first particle (`second` false) or
        /// the reaction on its second.
        #[inline(always)]
        fn add_one(&mut self, k: usize, second: bool, (normal, t, nxt): ([__m256d; 2], __m256d, __m256d), arm: f64) {
            for (&m, &v) in NORMAL_PARTS.iter().zip(&normal) {
                self.add(k, m, v, !second);
            }
            self.add(k, TANGENTIAL, t, second);
            // SAFETY: AVX (module docs).
            let torque = unsafe { _mm256_mul_pd(nxt, _mm256_set1_pd(arm)) };
            self.add(k, TORQUE, torque, false);
        }
    }

    impl PairSink for LaneForces<'_> {
        #[inline(always)]
        fn count(&self) -> usize {
            self.count
        }

        /// Nothing: the sums are zero already ([`PairSink::done`] leaves them so), and the slot
        /// needs no clearing (`done` writes all of it).
        #[inline(always)]
        fn clear(&mut self) {
            debug_assert!(self.terms[..self.count].iter().all(|t| *t == Terms::default()), "the scatter's sums zero");
        }

        #[inline(always)]
        fn pair_both(&mut self, r: &PairResult, i: usize, j: usize) {
            let terms = pair_terms(r);
            self.add_one(i, false, terms, r.arm_i);
            self.add_one(j, true, terms, r.arm_j);
        }

        #[inline(always)]
        fn pair_one(&mut self, r: &PairResult, second: bool, k: usize) {
            let terms = pair_terms(r);
            self.add_one(k, second, terms, if second { r.arm_j } else { r.arm_i });
        }

        /// Each block's sums into its slot `now`, every lane (the lanes beyond `count` zero), and
        /// the sums zero again.
        #[inline(always)]
        fn done(&mut self) {
            let used = self.count.div_ceil(BLOCK);
            let (terms, now) = (&mut self.terms[..used * BLOCK], self.now);
            for (b, four) in self.blocks[..used].iter_mut().zip(terms.chunks_exact_mut(BLOCK)) {
                for m in 0..=TORQUE {
                    let rows =
                        [F4::new(four[0].0[m]), F4::new(four[1].0[m]), F4::new(four[2].0[m]), F4::new(four[3].0[m])];
                    let [x, y, z, _] = F4::transpose4(rows);
                    let to = if m == TORQUE { &mut b.t[now] } else { &mut b.f[now][m] };
                    x.store(&mut to[0]);
                    y.store(&mut to[1]);
                    z.store(&mut to[2]);
                }
                // Zero again while its lines are at hand (the next scatter's start).
                four.fill(Terms::default());
            }
        }
    }
}

#[cfg(all(test, target_arch = "x86_64"))]
mod tests {
    use super::*;
    use crate::blocks::{Block, BLOCK};
    use crate::forces::{scatter_block, BlockForces, PairResult};
    use crate::pairs::PairTable;
    use crate::random::Lcg;

    /// Pairs of `n` particles with results of every kind: zero normal forces, zero tangential
    /// forces, negative zeros, idle pairs.
    fn table_and_results(n: usize, rng: &mut Lcg) -> (PairTable, Vec<PairResult>) {
        let mut keys = Vec::new();
        for i in 0..n as u32 {
            for j in i + 1..n as u32 {
                if rng.next() < 0.3 {
                    keys.push([i, j]);
                }
            }
        }
        let pick = |rng: &mut Lcg| match (rng.next() * 5.0) as usize {
            0 => 0.0,
            1 => -0.0,
            _ => rng.next() * 2.0 - 1.0,
        };
        let results = keys
            .iter()
            .map(|_| {
                let n = [pick(rng), pick(rng), pick(rng)];
                let zero_t = rng.next() < 0.3;
                PairResult {
                    p: [pick(rng), pick(rng)],
                    tangential: if zero_t { [0.0; 3] } else { [pick(rng), pick(rng), pick(rng)] },
                    n,
                    arm_i: rng.next(),
                    arm_j: rng.next(),
                    active: rng.next() < 0.8,
                    ..Default::default()
                }
            })
            .collect();
        let mut table = PairTable { keys, ..Default::default() };
        table.index_particles(n);
        (table, results)
    }

    fn bits(blocks: &[Block]) -> Vec<u64> {
        blocks
            .iter()
            .flat_map(|b| {
                b.f.iter().flatten().chain(b.t.iter()).flatten().flatten().map(|x| x.to_bits()).collect::<Vec<_>>()
            })
            .collect()
    }

    #[test]
    fn the_lanes_give_the_scalar_scatter_bit_for_bit() {
        if !crate::isa::wide() {
            return;
        }
        let mut rng = Lcg(7);
        for n in [1, 5, 9, 23] {
            let (table, results) = table_and_results(n, &mut rng);
            let blocks_of = || vec![Block::default(); n.div_ceil(BLOCK)];
            // Every run: the whole, and a run from a later block (earlier pairs reaching it).
            for first in [0, 4 * (n / 8)] {
                let count = n - first;
                let mut plain = blocks_of();
                let mut wide = blocks_of();
                let mut terms = vec![Terms::default(); count.div_ceil(BLOCK) * BLOCK];
                for now in 0..2 {
                    scatter_block(
                        &table,
                        &results,
                        first,
                        &mut BlockForces { blocks: &mut plain[first / BLOCK..], count, now, clear: false },
                        None,
                    );
                    // SAFETY: the test runs only where the processor has AVX2 (above).
                    unsafe {
                        wide_scatter(
                            &table,
                            &results,
                            first,
                            &mut LaneForces { terms: &mut terms, blocks: &mut wide[first / BLOCK..], count, now },
                        )
                    };
                }
                assert_eq!(bits(&plain), bits(&wide), "{n} particles from {first}");
                assert!(terms.iter().all(|t| *t == Terms::default()), "the sums left zero");
            }
        }
    }

    #[target_feature(enable = "avx2,fma,bmi1,bmi2,lzcnt")]
    fn wide_scatter(table: &PairTable, results: &[PairResult], first: usize, to: &mut LaneForces) {
        scatter_block(table, results, first, to, None);
    }
}
