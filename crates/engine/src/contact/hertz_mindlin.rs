//! Hertz–Mindlin contact without adhesion, the Γ → 0 limit of the JKR and Thornton–Yin laws
//! (physics.md §2, §4): `P = (4/3)E*sqrt(R*)α^(3/2)`, `a = sqrt(R*α)`, `T = 8G*aδ` capped at μP.
//!
//! The kernel evaluates it through the JKR and Thornton–Yin code with Γ = 0, which reduces to
//! these expressions without any division by zero. This module holds the closed-form results
//! of a head-on Hertz impact that tests and time-step guidance compare against.

/// Hertz force at approach `α ≥ 0`, N.
#[inline]
pub fn force(alpha: f64, r_star: f64, e_star: f64) -> f64 {
    4.0 / 3.0 * e_star * r_star.sqrt() * alpha.max(0.0).powf(1.5)
}

/// Maximum approach of a head-on elastic impact at relative speed `v`:
/// `α_max = (15 m* v² / (16 E* sqrt(R*)))^(2/5)`.
pub fn max_approach(v: f64, m_star: f64, r_star: f64, e_star: f64) -> f64 {
    (15.0 * m_star * v * v / (16.0 * e_star * r_star.sqrt())).powf(0.4)
}

/// Duration of a head-on elastic impact: `t_c = C α_max / v` with
/// `C = 2∫₀¹ dx/sqrt(1 − x^(5/2)) = 4sqrt(π)Γ(2/5)/(5Γ(9/10)) = 2.943275…`.
pub fn contact_time(v: f64, m_star: f64, r_star: f64, e_star: f64) -> f64 {
    CONTACT_TIME_FACTOR * max_approach(v, m_star, r_star, e_star) / v
}

/// `2∫₀¹ (1 − x^(5/2))^(−1/2) dx`.
pub const CONTACT_TIME_FACTOR: f64 = 2.943_275_184_324_7;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn contact_time_factor_is_the_hertz_integral() {
        // ∫₀¹ dx / sqrt(1 − x^(5/2)) with x = 1 − s² (dx = −2s ds) removes the singularity.
        let n = 200_000;
        let mut sum = 0.0;
        for k in 0..n {
            let s = (k as f64 + 0.5) / n as f64;
            let x: f64 = 1.0 - s * s;
            sum += 2.0 * s / (1.0 - x.powf(2.5)).sqrt() / n as f64;
        }
        assert!((2.0 * sum / CONTACT_TIME_FACTOR - 1.0).abs() < 1e-6, "{}", 2.0 * sum);
    }
}
