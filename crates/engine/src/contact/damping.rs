//! Optional linear viscous normal damping (not in the paper; off by default, physics.md §5).
//!
//! `P_d = −2β sqrt(m* k_n) v_n` with the contact's normal stiffness `k_n = 2E*a`, the relative
//! normal velocity `v_n` (positive when separating) and the dimensionless damping ratio β.
//! It acts only in contact.

/// Damping force (positive repulsive), N.
#[inline]
pub fn damping_force(ratio: f64, m_star: f64, e_star: f64, a: f64, v_n: f64) -> f64 {
    if ratio == 0.0 || !m_star.is_finite() || a <= 0.0 {
        return 0.0;
    }
    -2.0 * ratio * (m_star * 2.0 * e_star * a).sqrt() * v_n
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn damping_opposes_the_relative_normal_velocity_and_is_off_by_default() {
        assert!(damping_force(0.1, 1e-9, 4e10, 1e-6, 0.1) < 0.0);
        assert!(damping_force(0.1, 1e-9, 4e10, 1e-6, -0.1) > 0.0);
        assert_eq!(damping_force(0.0, 1e-9, 4e10, 1e-6, 0.1), 0.0);
        let f = damping_force(0.5, 1e-9, 4e10, 1e-6, 1.0);
        assert!((f + 2.0 * 0.5 * (1e-9f64 * 8e4).sqrt()).abs() < 1e-15);
    }
}
