//! Four f64 lanes in one AVX register ([`F4`]) with lane masks ([`M4`]), for the lane kernels
//! of [`crate::contact::lanes`].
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
//! processor has it.

use std::arch::x86_64::*;
use std::ops::{Add, Div, Mul, Neg, Not, Sub};

/// Lane comparisons `self <op> b`, each with its predicate (ordered: false for NaN, but `ne`).
macro_rules! compare {
    ($($name:ident $predicate:ident),+ $(,)?) => {
        $(
            #[inline(always)]
            pub fn $name(self, b: F4) -> M4 {
                unsafe { M4(_mm256_cmp_pd::<$predicate>(self.0, b.0)) }
            }
        )+
    };
}

/// Four f64 lanes.
#[derive(Clone, Copy)]
#[repr(transparent)]
pub struct F4(__m256d);

/// A mask of four lanes (all bits set in a lane that is true).
#[derive(Clone, Copy)]
#[repr(transparent)]
pub struct M4(__m256d);

// SAFETY (every `unsafe` block below): the intrinsics need AVX/AVX2, which the only callers
// (functions compiled with AVX2, entered after the processor check) have.

impl F4 {
    #[inline(always)]
    pub fn splat(x: f64) -> F4 {
        unsafe { F4(_mm256_set1_pd(x)) }
    }
    #[inline(always)]
    pub fn new(a: [f64; 4]) -> F4 {
        unsafe { F4(_mm256_loadu_pd(a.as_ptr())) }
    }
    /// `[f(0), f(1), f(2), f(3)]`.
    #[inline(always)]
    pub fn from_fn(mut f: impl FnMut(usize) -> f64) -> F4 {
        F4::new([f(0), f(1), f(2), f(3)])
    }
    #[inline(always)]
    pub fn to_array(self) -> [f64; 4] {
        let mut out = [0.0; 4];
        unsafe { _mm256_storeu_pd(out.as_mut_ptr(), self.0) };
        out
    }
    #[inline(always)]
    pub fn sqrt(self) -> F4 {
        unsafe { F4(_mm256_sqrt_pd(self.0)) }
    }
    #[inline(always)]
    pub fn abs(self) -> F4 {
        unsafe { F4(_mm256_andnot_pd(_mm256_set1_pd(-0.0), self.0)) }
    }
    /// `self.max(b)` for `b` never NaN.
    #[inline(always)]
    pub fn max(self, b: F4) -> F4 {
        // MAXPD returns its second operand when the first is NaN.
        unsafe { F4(_mm256_max_pd(self.0, b.0)) }
    }
    /// `self.min(b)` for `b` never NaN.
    #[inline(always)]
    pub fn min(self, b: F4) -> F4 {
        unsafe { F4(_mm256_min_pd(self.0, b.0)) }
    }
    compare! {
        lt _CMP_LT_OQ,
        le _CMP_LE_OQ,
        gt _CMP_GT_OQ,
        ge _CMP_GE_OQ,
        eq _CMP_EQ_OQ,
        ne _CMP_NEQ_UQ,
    }
    /// Finite (neither infinite nor NaN).
    #[inline(always)]
    pub fn is_finite(self) -> M4 {
        self.abs().lt(F4::splat(f64::INFINITY))
    }
}

impl M4 {
    #[inline(always)]
    pub fn new(b: [bool; 4]) -> M4 {
        let bit = |x: bool| if x { -1i64 } else { 0 };
        unsafe { M4(_mm256_castsi256_pd(_mm256_set_epi64x(bit(b[3]), bit(b[2]), bit(b[1]), bit(b[0])))) }
    }
    #[inline(always)]
    pub fn to_array(self) -> [bool; 4] {
        let bits = unsafe { _mm256_movemask_pd(self.0) };
        [bits & 1 != 0, bits & 2 != 0, bits & 4 != 0, bits & 8 != 0]
    }
    #[inline(always)]
    pub fn any(self) -> bool {
        unsafe { _mm256_movemask_pd(self.0) != 0 }
    }
    #[inline(always)]
    pub fn all(self) -> bool {
        unsafe { _mm256_movemask_pd(self.0) == 15 }
    }
    #[inline(always)]
    pub fn and(self, b: M4) -> M4 {
        unsafe { M4(_mm256_and_pd(self.0, b.0)) }
    }
    #[inline(always)]
    pub fn or(self, b: M4) -> M4 {
        unsafe { M4(_mm256_or_pd(self.0, b.0)) }
    }
    /// `self && !b`.
    #[inline(always)]
    pub fn and_not(self, b: M4) -> M4 {
        unsafe { M4(_mm256_andnot_pd(b.0, self.0)) }
    }
    /// `if self { a } else { b }` per lane, for masks.
    #[inline(always)]
    pub fn select_mask(self, a: M4, b: M4) -> M4 {
        unsafe { M4(_mm256_blendv_pd(b.0, a.0, self.0)) }
    }
    /// `if self { a } else { b }` per lane.
    #[inline(always)]
    pub fn select(self, a: F4, b: F4) -> F4 {
        unsafe { F4(_mm256_blendv_pd(b.0, a.0, self.0)) }
    }
}

macro_rules! binary {
    ($trait:ident, $method:ident, $intrinsic:ident) => {
        impl $trait for F4 {
            type Output = F4;
            #[inline(always)]
            fn $method(self, b: F4) -> F4 {
                unsafe { F4($intrinsic(self.0, b.0)) }
            }
        }
        impl $trait<f64> for F4 {
            type Output = F4;
            #[inline(always)]
            fn $method(self, b: f64) -> F4 {
                unsafe { F4($intrinsic(self.0, _mm256_set1_pd(b))) }
            }
        }
        impl $trait<F4> for f64 {
            type Output = F4;
            #[inline(always)]
            fn $method(self, b: F4) -> F4 {
                unsafe { F4($intrinsic(_mm256_set1_pd(self), b.0)) }
            }
        }
    };
}

binary!(Add, add, _mm256_add_pd);
binary!(Sub, sub, _mm256_sub_pd);
binary!(Mul, mul, _mm256_mul_pd);
binary!(Div, div, _mm256_div_pd);

impl Neg for F4 {
    type Output = F4;
    #[inline(always)]
    fn neg(self) -> F4 {
        unsafe { F4(_mm256_xor_pd(self.0, _mm256_set1_pd(-0.0))) }
    }
}

impl Not for M4 {
    type Output = M4;
    #[inline(always)]
    fn not(self) -> M4 {
        unsafe { M4(_mm256_xor_pd(self.0, _mm256_castsi256_pd(_mm256_set1_epi64x(-1)))) }
    }
}
