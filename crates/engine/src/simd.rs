//! f64 lanes in AVX registers, with lane masks, for the lane kernels: [`F8`]/[`M8`], eight
//! lanes in two registers ([`crate::contact::lanes`]), [`F4`]/[`M4`], four in one (the
//! ledger's sums, [`crate::ledger`]), and [`F12`]/[`M12`], the twelve numbers of four
//! consecutive 3-vectors in three (the drift, [`crate::integrator`]), with
//! [`Flat12::transpose`] to take the components of four consecutive vectors into lanes. In
//! [`F8`] every operation is two independent instructions,
//! so the core overlaps the dependent chains of two sets of four lanes: the contact lanes are
//! bound by the latency of their divisions and square roots more than by their number (eight
//! lanes in two registers: 14 % faster on the reference case than four in one; twelve in
//! three: no faster). `lane_types!` makes a type of any number of registers.
//!
//! Every operation is the IEEE operation of the scalar code (add, subtract, multiply, divide
//! and square root are correctly rounded; nothing fuses a multiply with an add), so a lane
//! computes what the scalar expression computes, to the last bit. Comparisons follow Rust's:
//! false when either side is NaN, except `ne`. `max`/`min` take a second operand that is never
//! NaN (a constant or a finite quantity), for which the x86 instruction returns what
//! `f64::max`/`f64::min` return.
//!
//! The functions are meant to be inlined into a function compiled with AVX2
//! (`#[target_feature(enable = "avx2")]`), which its caller enters only after checking that the
//! processor has it. They call the intrinsics directly (a closure or a wrapper between would
//! be compiled without AVX and call each intrinsic out of line).

use std::arch::x86_64::*;
use std::ops::{Add, Div, Mul, Neg, Not, Sub};

/// Lanes of one register.
const PER_REGISTER: usize = 4;

/// One operation per register: `$out` of `$intrinsic` over the registers of the operands
/// (`$first` and the others), by a plain loop: every loop and array here is written out
/// without closures or `std::array::from_fn`, whose inlining is not certain (not inlined,
/// their closures are compiled without AVX and call each intrinsic out of line).
macro_rules! per_register {
    ($out:ident, $intrinsic:expr, $first:expr $(, $arg:expr)*) => {{
        let mut r = $first.0;
        for h in 0..r.len() {
            // SAFETY: see the module docs (the callers have AVX2).
            r[h] = unsafe { $intrinsic($first.0[h] $(, $arg.0[h])*) };
        }
        $out(r)
    }};
}

/// Lane comparisons `self <op> b`, each with its predicate (ordered: false for NaN, but `ne`).
macro_rules! compare {
    ($mask:ident; $($name:ident $predicate:ident),+ $(,)?) => {
        $(
            #[inline(always)]
            pub fn $name(self, b: Self) -> $mask {
                per_register!($mask, _mm256_cmp_pd::<$predicate>, self, b)
            }
        )+
    };
}

/// Arithmetic operators of a lane type, with an f64 on either side.
macro_rules! binary {
    ($lanes:ident; $($trait:ident $method:ident $intrinsic:ident),+ $(,)?) => {
        $(
            impl $trait for $lanes {
                type Output = $lanes;
                #[inline(always)]
                fn $method(self, b: $lanes) -> $lanes {
                    per_register!($lanes, $intrinsic, self, b)
                }
            }
            impl $trait<f64> for $lanes {
                type Output = $lanes;
                #[inline(always)]
                fn $method(self, b: f64) -> $lanes {
                    let b = $lanes::splat(b);
                    per_register!($lanes, $intrinsic, self, b)
                }
            }
            impl $trait<$lanes> for f64 {
                type Output = $lanes;
                #[inline(always)]
                fn $method(self, b: $lanes) -> $lanes {
                    let a = $lanes::splat(self);
                    per_register!($lanes, $intrinsic, a, b)
                }
            }
        )+
    };
}

/// A lane type `$lanes` of `$regs` registers (`$n` lanes) and its mask type `$mask`.
macro_rules! lane_types {
    ($lanes:ident, $mask:ident, $regs:literal, $n:literal) => {
        #[doc = concat!($n, " f64 lanes in ", $regs, " AVX register(s).")]
        #[derive(Clone, Copy)]
        pub struct $lanes([__m256d; $regs]);

        #[doc = concat!("A mask of ", $n, " lanes (all bits set in a lane that is true).")]
        #[derive(Clone, Copy)]
        pub struct $mask([__m256d; $regs]);

        impl $lanes {
            #[inline(always)]
            pub fn splat(x: f64) -> $lanes {
                // SAFETY: see the module docs.
                $lanes([unsafe { _mm256_set1_pd(x) }; $regs])
            }
            #[inline(always)]
            pub fn new(a: [f64; $n]) -> $lanes {
                // SAFETY: see the module docs; each load reads four of the array's lanes.
                let mut r = $lanes::splat(0.0).0;
                for h in 0..$regs {
                    r[h] = unsafe { _mm256_loadu_pd(a[h * PER_REGISTER..].as_ptr()) };
                }
                $lanes(r)
            }
            /// `[f(0), f(1), …]`.
            #[inline(always)]
            pub fn from_fn(mut f: impl FnMut(usize) -> f64) -> $lanes {
                let mut a = [0.0; $n];
                for l in 0..$n {
                    a[l] = f(l);
                }
                $lanes::new(a)
            }
            #[inline(always)]
            pub fn to_array(self) -> [f64; $n] {
                let mut out = [0.0; $n];
                for h in 0..$regs {
                    // SAFETY: see the module docs; each store writes four of the array's lanes.
                    unsafe { _mm256_storeu_pd(out[h * PER_REGISTER..].as_mut_ptr(), self.0[h]) };
                }
                out
            }
            /// Store the lanes into `out` (straight from the registers).
            #[inline(always)]
            pub fn store(self, out: &mut [f64; $n]) {
                for h in 0..$regs {
                    // SAFETY: see the module docs; each store writes four of the array's lanes.
                    unsafe { _mm256_storeu_pd(out[h * PER_REGISTER..].as_mut_ptr(), self.0[h]) };
                }
            }
            #[inline(always)]
            pub fn sqrt(self) -> $lanes {
                per_register!($lanes, _mm256_sqrt_pd, self)
            }
            #[inline(always)]
            pub fn abs(self) -> $lanes {
                let sign = $lanes::splat(-0.0);
                per_register!($lanes, _mm256_andnot_pd, sign, self)
            }
            /// `self.max(b)` for `b` never NaN (MAXPD returns its second operand when the
            /// first is NaN).
            #[inline(always)]
            pub fn max(self, b: $lanes) -> $lanes {
                per_register!($lanes, _mm256_max_pd, self, b)
            }
            /// `self.min(b)` for `b` never NaN.
            #[inline(always)]
            pub fn min(self, b: $lanes) -> $lanes {
                per_register!($lanes, _mm256_min_pd, self, b)
            }
            compare! {
                $mask;
                lt _CMP_LT_OQ,
                le _CMP_LE_OQ,
                gt _CMP_GT_OQ,
                ge _CMP_GE_OQ,
                eq _CMP_EQ_OQ,
                ne _CMP_NEQ_UQ,
            }
            /// Finite (neither infinite nor NaN).
            #[inline(always)]
            pub fn is_finite(self) -> $mask {
                self.abs().lt($lanes::splat(f64::INFINITY))
            }
        }

        impl $mask {
            #[inline(always)]
            pub fn new(b: [bool; $n]) -> $mask {
                let mut r = $lanes::splat(0.0).0;
                for h in 0..$regs {
                    let l = h * PER_REGISTER;
                    // SAFETY: see the module docs.
                    r[h] = unsafe {
                        _mm256_castsi256_pd(_mm256_set_epi64x(
                            -(b[l + 3] as i64),
                            -(b[l + 2] as i64),
                            -(b[l + 1] as i64),
                            -(b[l] as i64),
                        ))
                    };
                }
                $mask(r)
            }
            /// One bit a lane, lane 0 lowest.
            #[inline(always)]
            pub fn bits(self) -> u32 {
                let mut bits = 0;
                for h in 0..$regs {
                    // SAFETY: see the module docs.
                    bits |= (unsafe { _mm256_movemask_pd(self.0[h]) } as u32) << (h * PER_REGISTER);
                }
                bits
            }
            #[inline(always)]
            pub fn to_array(self) -> [bool; $n] {
                let bits = self.bits();
                let mut out = [false; $n];
                for l in 0..$n {
                    out[l] = bits & (1 << l) != 0;
                }
                out
            }
            #[inline(always)]
            pub fn any(self) -> bool {
                self.bits() != 0
            }
            #[inline(always)]
            pub fn all(self) -> bool {
                self.bits() == (1 << $n) - 1
            }
            #[inline(always)]
            pub fn and(self, b: $mask) -> $mask {
                per_register!($mask, _mm256_and_pd, self, b)
            }
            #[inline(always)]
            pub fn or(self, b: $mask) -> $mask {
                per_register!($mask, _mm256_or_pd, self, b)
            }
            /// `self && !b`.
            #[inline(always)]
            pub fn and_not(self, b: $mask) -> $mask {
                per_register!($mask, _mm256_andnot_pd, b, self)
            }
            /// `if self { a } else { b }` per lane, for masks.
            #[inline(always)]
            pub fn select_mask(self, a: $mask, b: $mask) -> $mask {
                per_register!($mask, _mm256_blendv_pd, b, a, self)
            }
            /// `if self { a } else { b }` per lane.
            #[inline(always)]
            pub fn select(self, a: $lanes, b: $lanes) -> $lanes {
                per_register!($lanes, _mm256_blendv_pd, b, a, self)
            }
        }

        binary! { $lanes; Add add _mm256_add_pd, Sub sub _mm256_sub_pd, Mul mul _mm256_mul_pd, Div div _mm256_div_pd }

        impl Neg for $lanes {
            type Output = $lanes;
            #[inline(always)]
            fn neg(self) -> $lanes {
                let sign = $lanes::splat(-0.0);
                per_register!($lanes, _mm256_xor_pd, self, sign)
            }
        }

        impl Not for $mask {
            type Output = $mask;
            #[inline(always)]
            fn not(self) -> $mask {
                // SAFETY: see the module docs.
                let ones = $mask([unsafe { _mm256_castsi256_pd(_mm256_set1_epi64x(-1)) }; $regs]);
                per_register!($mask, _mm256_xor_pd, self, ones)
            }
        }
    };
}

lane_types!(F4, M4, 1, 4);
lane_types!(F8, M8, 2, 8);
lane_types!(F12, M12, 3, 12);

/// `(N + T) + D` of the three family vectors whose nine numbers start at `f`, in lanes 0–2
/// (lane 3: zero).
///
/// # Safety
/// `f[0..9]` must be readable (and the caller compiled with AVX2).
#[inline(always)]
unsafe fn family_sum(f: *const f64) -> __m256d {
    // SAFETY: the loads read f[0..4], f[3..7] and, masked to three lanes, f[6..9].
    unsafe {
        let three = _mm256_set_epi64x(0, -1, -1, -1);
        _mm256_add_pd(_mm256_add_pd(_mm256_loadu_pd(f), _mm256_loadu_pd(f.add(3))), _mm256_maskload_pd(f.add(6), three))
    }
}

impl F4 {
    /// The first `min(v.len(), 4)` numbers of `v` in the first lanes, zeros in the others (a
    /// masked load: nothing beyond `v` is read).
    #[inline(always)]
    pub fn load_first(v: &[f64]) -> F4 {
        let n = v.len().min(4) as i64;
        // SAFETY: see the module docs; the mask lets the load read lanes 0..n of `v` only.
        unsafe {
            let mask = _mm256_cmpgt_epi64(_mm256_set1_epi64x(n), _mm256_set_epi64x(3, 2, 1, 0));
            F4([_mm256_maskload_pd(v.as_ptr(), mask)])
        }
    }

    /// The 4 × 4 transpose: lane `l` of output `c` is lane `c` of input `l`.
    #[inline(always)]
    pub fn transpose4(r: [F4; 4]) -> [F4; 4] {
        let [a, b, c, d] = [r[0].0[0], r[1].0[0], r[2].0[0], r[3].0[0]];
        // SAFETY: see the module docs.
        unsafe {
            let (ab_even, ab_odd) = (_mm256_unpacklo_pd(a, b), _mm256_unpackhi_pd(a, b)); // a0 b0 a2 b2, a1 b1 a3 b3
            let (cd_even, cd_odd) = (_mm256_unpacklo_pd(c, d), _mm256_unpackhi_pd(c, d)); // c0 d0 c2 d2, c1 d1 c3 d3
            [
                F4([_mm256_permute2f128_pd::<0x20>(ab_even, cd_even)]),
                F4([_mm256_permute2f128_pd::<0x20>(ab_odd, cd_odd)]),
                F4([_mm256_permute2f128_pd::<0x31>(ab_even, cd_even)]),
                F4([_mm256_permute2f128_pd::<0x31>(ab_odd, cd_odd)]),
            ]
        }
    }
}

/// Twelve consecutive f64 (four 3-vectors stored one after the other) in three registers.
#[derive(Clone, Copy)]
pub struct Flat12([__m256d; 3]);

impl Flat12 {
    /// `x[0..12]`.
    #[inline(always)]
    pub fn load(x: &[f64; 12]) -> Flat12 {
        let p = x.as_ptr();
        // SAFETY: see the module docs; the loads read x[0..4], x[4..8], x[8..12].
        unsafe { Flat12([_mm256_loadu_pd(p), _mm256_loadu_pd(p.add(4)), _mm256_loadu_pd(p.add(8))]) }
    }
    /// Store the twelve numbers into `v[0..4]`.
    #[inline(always)]
    pub fn store(self, v: &mut [[f64; 3]]) {
        let v: &mut [[f64; 3]; 4] = (&mut v[..4]).try_into().expect("four vectors");
        let p = v.as_mut_ptr() as *mut f64;
        // SAFETY: see the module docs; `[[f64; 3]; 4]` is twelve f64, written 0..4, 4..8, 8..12.
        unsafe {
            _mm256_storeu_pd(p, self.0[0]);
            _mm256_storeu_pd(p.add(4), self.0[1]);
            _mm256_storeu_pd(p.add(8), self.0[2]);
        }
    }
    /// The total `(N + T) + D` of each of four particles' three family vectors (`f[0..4]`,
    /// as `forces::total_of` sums them), as twelve numbers.
    #[inline(always)]
    pub fn family_totals(f: &[[[f64; 3]; 3]]) -> Flat12 {
        let f: &[[[f64; 3]; 3]; 4] = f[..4].try_into().expect("four particles");
        let p = f.as_ptr() as *const f64;
        // SAFETY: see the module docs; particle q's nine numbers are p[9q..9q + 9]: the loads
        // read 9q..9q + 4, 9q + 3..9q + 7 and (masked, three lanes) 9q + 6..9q + 9.
        unsafe {
            let t = [family_sum(p), family_sum(p.add(9)), family_sum(p.add(18)), family_sum(p.add(27))];
            // t[q] = [x y z 0] of particle q, into [t0 t0 t0 t1 | t1 t1 t2 t2 | t2 t3 t3 t3].
            Flat12([
                _mm256_blend_pd::<0b1000>(t[0], _mm256_permute4x64_pd::<0>(t[1])),
                _mm256_blend_pd::<0b1100>(
                    _mm256_permute4x64_pd::<0b00_00_10_01>(t[1]),
                    _mm256_permute4x64_pd::<0b01_00_00_00>(t[2]),
                ),
                _mm256_blend_pd::<0b1110>(
                    _mm256_permute4x64_pd::<0b00_00_00_10>(t[2]),
                    _mm256_permute4x64_pd::<0b10_01_00_00>(t[3]),
                ),
            ])
        }
    }
    /// Per-vector numbers (lane `l` of `s` for vector `l`) spread over the components of the
    /// four vectors: `[s0 s0 s0 s1 | s1 s1 s2 s2 | s2 s3 s3 s3]`.
    #[inline(always)]
    pub fn spread(s: F4) -> Flat12 {
        let s = s.0[0];
        // SAFETY: see the module docs.
        unsafe {
            Flat12([
                _mm256_permute4x64_pd::<0b01_00_00_00>(s),
                _mm256_permute4x64_pd::<0b10_10_01_01>(s),
                _mm256_permute4x64_pd::<0b11_11_11_10>(s),
            ])
        }
    }
    /// A lane mask spread as [`Flat12::spread`] spreads numbers.
    #[inline(always)]
    pub fn spread_mask(m: M4) -> Flat12 {
        Flat12::spread(F4(m.0))
    }
    /// `if mask { a } else { b }` number by number (`mask` from [`Flat12::spread_mask`]).
    #[inline(always)]
    pub fn select(mask: Flat12, a: Flat12, b: Flat12) -> Flat12 {
        per_register!(Flat12, _mm256_blendv_pd, b, a, mask)
    }
    /// One vector repeated four times.
    #[inline(always)]
    pub fn repeat(v: [f64; 3]) -> Flat12 {
        let [a, b, c] = v;
        // SAFETY: see the module docs. Built in registers: a store of twelve numbers read back
        // by three 4-lane loads would wait for the stores (no store forwarding across them).
        unsafe { Flat12([_mm256_set_pd(a, c, b, a), _mm256_set_pd(b, a, c, b), _mm256_set_pd(c, b, a, c)]) }
    }
    /// Three registers of four lanes each, as twelve numbers in order.
    #[inline(always)]
    pub fn from_lanes(r: [F4; 3]) -> Flat12 {
        Flat12([r[0].0[0], r[1].0[0], r[2].0[0]])
    }
    /// `v[0..4]` (four vectors, their twelve components in order).
    #[inline(always)]
    pub fn of(v: &[[f64; 3]]) -> Flat12 {
        let v: &[[f64; 3]; 4] = v[..4].try_into().expect("four vectors");
        // SAFETY: `[[f64; 3]; 4]` is twelve f64 one after the other.
        Flat12::load(unsafe { &*(v as *const [[f64; 3]; 4] as *const [f64; 12]) })
    }
    /// The twelve numbers as twelve lanes, in order (for their lane arithmetic and masks).
    #[inline(always)]
    pub fn lanes(self) -> F12 {
        F12(self.0)
    }
    /// Twelve lanes as twelve numbers, in order.
    #[inline(always)]
    pub fn of_lanes(l: F12) -> Flat12 {
        Flat12(l.0)
    }
    #[inline(always)]
    pub fn scale(self, s: f64) -> Flat12 {
        let s = Flat12([F4::splat(s).0[0]; 3]);
        per_register!(Flat12, _mm256_mul_pd, self, s)
    }
    /// Four vectors from their components in lanes (`[x, y, z]`, lane `l` of each for vector
    /// `l`): the inverse of [`Flat12::transpose`].
    #[inline(always)]
    pub fn of_components(v: [F4; 3]) -> Flat12 {
        let [x, y, z] = v.map(|c| c.0[0]);
        // SAFETY: see the module docs.
        unsafe {
            let u0 = _mm256_shuffle_pd::<0b0000>(x, y); // x0 y0 x2 y2
            let u1 = _mm256_shuffle_pd::<0b1010>(z, x); // z0 x1 z2 x3
            let u2 = _mm256_shuffle_pd::<0b1111>(y, z); // y1 z1 y3 z3
            Flat12([
                _mm256_permute2f128_pd::<0x20>(u0, u1), // x0 y0 z0 x1
                _mm256_permute2f128_pd::<0x30>(u2, u0), // y1 z1 x2 y2
                _mm256_permute2f128_pd::<0x31>(u1, u2), // z2 x3 y3 z3
            ])
        }
    }
    /// The components of the four vectors in lanes: `[x, y, z]`, lane `l` of each from vector
    /// `l` (as `to_array` of each would give `[v[0][c], v[1][c], v[2][c], v[3][c]]`).
    #[inline(always)]
    pub fn transpose(self) -> [F4; 3] {
        let [a, b, c] = self.0;
        // SAFETY: see the module docs. a = [x0 y0 z0 x1], b = [y1 z1 x2 y2], c = [z2 x3 y3 z3].
        unsafe {
            let u0 = _mm256_blend_pd::<0b1100>(a, b); // x0 y0 x2 y2
            let u1 = _mm256_permute2f128_pd::<0x21>(a, c); // z0 x1 z2 x3
            let u2 = _mm256_blend_pd::<0b1100>(b, c); // y1 z1 y3 z3
            [
                F4([_mm256_shuffle_pd::<0b1010>(u0, u1)]),
                F4([_mm256_shuffle_pd::<0b0101>(u0, u2)]),
                F4([_mm256_shuffle_pd::<0b1010>(u1, u2)]),
            ]
        }
    }
}

impl Add for Flat12 {
    type Output = Flat12;
    #[inline(always)]
    fn add(self, b: Flat12) -> Flat12 {
        per_register!(Flat12, _mm256_add_pd, self, b)
    }
}

impl Mul for Flat12 {
    type Output = Flat12;
    #[inline(always)]
    fn mul(self, b: Flat12) -> Flat12 {
        per_register!(Flat12, _mm256_mul_pd, self, b)
    }
}
