//! The step's two hot loops compiled twice: for the x86-64 baseline, and with the AVX2
//! generation's instructions (`x86-64-v3`: AVX2, FMA, BMI1/2, LZCNT), entered when the
//! processor has them (checked once, at run time).
//!
//! The second copy is the same source: what changes is the encoding (three-operand VEX
//! instructions need fewer register copies: 7 % fewer instructions a step; docs/performance-log.md,
//! thirteenth stop), never the arithmetic. Rust does not fuse a multiply with an add unless
//! asked (`mul_add`), so enabling FMA changes no result: both copies give the same bits. The
//! AVX2 lanes of the contact laws, the ledger and the drift run with the wide copy only, so
//! `POWDERDAMP_BASELINE=1` in the environment runs the step as a processor without AVX2
//! would: the baseline copy and the scalar laws. `tests/test_regression.py` runs the
//! reference case both ways against the same stored bits.

/// Whether the step runs its AVX2-generation copy: the processor has every feature of it,
/// and `POWDERDAMP_BASELINE` is not set to `1` in the environment (blanks around it ignored; the
/// Python package refuses any value but `0` and `1`, `powderdamp.system.check_baseline_variable`).
#[inline]
pub fn wide() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        use std::sync::OnceLock;
        static WIDE: OnceLock<bool> = OnceLock::new();
        *WIDE.get_or_init(|| {
            let has = std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
                && std::arch::is_x86_feature_detected!("bmi1")
                && std::arch::is_x86_feature_detected!("bmi2")
                && std::arch::is_x86_feature_detected!("lzcnt");
            has && std::env::var("POWDERDAMP_BASELINE").map_or(true, |v| v.trim() != "1")
        })
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// The copy the step runs on this machine: `"x86-64-v3"` or `"baseline"` ([`wide`]).
pub fn name() -> &'static str {
    if wide() {
        "x86-64-v3"
    } else {
        "baseline"
    }
}
