//! Time-step guidance (physics.md §5).
//!
//! Rayleigh time `T_R = πR sqrt(ρ/G)/(0.1631ν + 0.8766)` (43.6 ns for the default material at
//! R = 40 µm). A step above 0.1 T_R, or fewer than ~10 steps across α_f(Γa) at the impact speed,
//! is reported as a warning by the Python layer.

/// Rayleigh time of a sphere, s.
pub fn rayleigh_time(radius: f64, density: f64, shear: f64, poisson: f64) -> f64 {
    std::f64::consts::PI * radius * (density / shear).sqrt() / (0.1631 * poisson + 0.8766)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rayleigh_time_of_default_material_is_43_6_ns() {
        let t = rayleigh_time(40e-6, 2700.0, 25.92e9, 0.33);
        assert!((t / 43.6e-9 - 1.0).abs() < 2e-3, "{t}");
    }
}
