//! Hamaker (van der Waals) attraction before contact (paper eqs. 1–2; physics.md §3).
//!
//! For a pair not in contact with gap `z > 0`: `F = −k A R*/z²` (attractive), `A = 24π z0² Γa`,
//! with `k = 1/12` (the paper's prefactor, default) or `k = 1/6` (Derjaguin's sphere–sphere
//! form). The gap is capped at `z0` (0.165 nm) so the force stays finite, and the force is cut
//! off beyond a range (default 100 nm, where it is ~1e-6 Pc). The potential is shifted to vanish
//! at the cut-off, `U = −kAR*(1/z − 1/z_c)`, and continued linearly below `z0`, so that
//! `F = −dU/dz` everywhere inside the range.

use super::HamakerForm;

/// Default cut-off distance z0 of the Hamaker gap, m.
pub const DEFAULT_Z0: f64 = 0.165e-9;
/// Default range beyond which the Hamaker force is cut off, m.
pub const DEFAULT_RANGE: f64 = 100e-9;

/// Hamaker constant from the advancing energy release rate, `A = 24π z0² Γa`, J.
#[inline]
pub fn hamaker_constant(gamma_a: f64, z0: f64) -> f64 {
    24.0 * std::f64::consts::PI * z0 * z0 * gamma_a
}

#[inline]
fn prefactor(form: HamakerForm) -> f64 {
    match form {
        HamakerForm::Off => 0.0,
        HamakerForm::Paper => 1.0 / 12.0,
        HamakerForm::Derjaguin => 1.0 / 6.0,
    }
}

/// Normal force (positive repulsive, so negative here) and shifted potential energy at gap `z`.
#[inline]
pub fn hamaker(gap: f64, a_h: f64, r_star: f64, z0: f64, range: f64, form: HamakerForm) -> (f64, f64) {
    if gap > range || a_h == 0.0 {
        return (0.0, 0.0);
    }
    let k = prefactor(form) * a_h * r_star;
    if gap >= z0 {
        (-k / (gap * gap), -k * (1.0 / gap - 1.0 / range))
    } else {
        let f = -k / (z0 * z0);
        (f, -k * (1.0 / z0 - 1.0 / range) + f * (z0 - gap))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const R: f64 = 20e-6;

    #[test]
    fn hamaker_force_is_minus_a_r_over_12_z_squared() {
        let a = hamaker_constant(0.32, DEFAULT_Z0);
        let z = 3e-9;
        let (f, _) = hamaker(z, a, R, DEFAULT_Z0, DEFAULT_RANGE, HamakerForm::Paper);
        assert!((f / (-a * R / (12.0 * z * z)) - 1.0).abs() < 1e-14);
        let (fd, _) = hamaker(z, a, R, DEFAULT_Z0, DEFAULT_RANGE, HamakerForm::Derjaguin);
        assert!((fd / f - 2.0).abs() < 1e-14);
    }

    #[test]
    fn hamaker_force_at_z0_is_two_thirds_of_pull_off_force() {
        // A R/(12 z0²) = 2πΓaR = (2/3)·3πΓaR.
        let a = hamaker_constant(0.32, DEFAULT_Z0);
        let (f, _) = hamaker(0.5 * DEFAULT_Z0, a, R, DEFAULT_Z0, DEFAULT_RANGE, HamakerForm::Paper);
        let pc = 3.0 * std::f64::consts::PI * 0.32 * R;
        assert!((f / pc + 2.0 / 3.0).abs() < 1e-12);
    }

    #[test]
    fn hamaker_force_is_minus_gradient_of_its_energy() {
        let a = hamaker_constant(0.32, DEFAULT_Z0);
        for z in [0.05e-9, 0.3e-9, 5e-9, 80e-9] {
            let h = 1e-6 * z;
            let up = hamaker(z + h, a, R, DEFAULT_Z0, DEFAULT_RANGE, HamakerForm::Paper).1;
            let dn = hamaker(z - h, a, R, DEFAULT_Z0, DEFAULT_RANGE, HamakerForm::Paper).1;
            let f = hamaker(z, a, R, DEFAULT_Z0, DEFAULT_RANGE, HamakerForm::Paper).0;
            assert!(((-(up - dn) / (2.0 * h)) / f - 1.0).abs() < 1e-6, "z = {z}");
        }
    }

    #[test]
    fn hamaker_vanishes_beyond_range_and_when_off() {
        let a = hamaker_constant(0.32, DEFAULT_Z0);
        assert_eq!(hamaker(DEFAULT_RANGE * 1.0001, a, R, DEFAULT_Z0, DEFAULT_RANGE, HamakerForm::Paper), (0.0, 0.0));
        let (_, u) = hamaker(DEFAULT_RANGE, a, R, DEFAULT_Z0, DEFAULT_RANGE, HamakerForm::Paper);
        assert!(u.abs() < 1e-30);
        assert_eq!(hamaker(1e-9, a, R, DEFAULT_Z0, DEFAULT_RANGE, HamakerForm::Off).0, 0.0);
        // At the range the force is of order 1e-6 Pc.
        let (f, _) = hamaker(DEFAULT_RANGE, a, R, DEFAULT_Z0, DEFAULT_RANGE, HamakerForm::Paper);
        let pc = 3.0 * std::f64::consts::PI * 0.32 * R;
        assert!(f.abs() / pc < 1e-5);
    }
}
