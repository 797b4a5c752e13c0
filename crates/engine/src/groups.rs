//! Rigid groups of particles with a prescribed motion law (physics.md §5).
//!
//! A group's members keep their reference offsets; the group displaces as a whole by
//! - `Fixed`: no motion;
//! - `ConstantVelocity { v }`: `d(t) = v t`;
//! - `Sinusoid { axis, amplitude, frequency }`: `d(t) = A sin(2π f t) e_axis`, i.e.
//!   `y(t) = y0 + A sin(2π f t)`.
//! The force and torque the free particles exert on each group are recorded every step.

use crate::error::{require_finite, require_non_negative, EngineError};
use crate::vec3::Vec3;
use std::f64::consts::PI;

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Motion {
    Fixed,
    /// Constant velocity, m/s.
    ConstantVelocity {
        velocity: Vec3,
    },
    /// `A sin(2π f t)` along `axis` (0 = x, 1 = y, 2 = z): amplitude m, frequency Hz.
    Sinusoid {
        axis: usize,
        amplitude: f64,
        frequency: f64,
    },
}

impl Motion {
    pub fn validate(&self, prefix: &str) -> Result<(), EngineError> {
        match *self {
            Motion::Fixed => Ok(()),
            Motion::ConstantVelocity { velocity } => {
                for (k, v) in velocity.iter().enumerate() {
                    require_finite(&format!("{prefix}.velocity[{k}]"), *v)?;
                }
                Ok(())
            }
            Motion::Sinusoid { axis, amplitude, frequency } => {
                if axis > 2 {
                    return Err(EngineError::invalid(
                        format!("{prefix}.axis"),
                        format!("must be 0, 1 or 2, got {axis}"),
                    ));
                }
                require_finite(&format!("{prefix}.amplitude"), amplitude)?;
                require_non_negative(&format!("{prefix}.frequency"), frequency)
            }
        }
    }

    /// Displacement of the group from its reference position at time t, m.
    #[inline]
    pub fn displacement(&self, t: f64) -> Vec3 {
        match *self {
            Motion::Fixed => [0.0; 3],
            Motion::ConstantVelocity { velocity } => [velocity[0] * t, velocity[1] * t, velocity[2] * t],
            Motion::Sinusoid { axis, amplitude, frequency } => {
                let mut d = [0.0; 3];
                d[axis] = amplitude * (2.0 * PI * frequency * t).sin();
                d
            }
        }
    }

    /// Velocity of the group at time t, m/s.
    #[inline]
    pub fn velocity(&self, t: f64) -> Vec3 {
        match *self {
            Motion::Fixed => [0.0; 3],
            Motion::ConstantVelocity { velocity } => velocity,
            Motion::Sinusoid { axis, amplitude, frequency } => {
                let mut v = [0.0; 3];
                let w = 2.0 * PI * frequency;
                v[axis] = amplitude * w * (w * t).cos();
                v
            }
        }
    }
}

/// A rigid group: its motion, members and reference positions (at t = 0, unwrapped).
#[derive(Debug, Clone, PartialEq)]
pub struct RigidGroup {
    pub motion: Motion,
    pub members: Vec<usize>,
    pub reference: Vec<Vec3>,
    /// Centroid of the reference positions, m (torques are taken about its current position).
    pub centroid: Vec3,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sinusoid_velocity_is_the_derivative_of_its_displacement() {
        let m = Motion::Sinusoid { axis: 1, amplitude: 1e-5, frequency: 700.0 };
        let t = 3.1e-4;
        let h = 1e-9;
        let fd = (m.displacement(t + h)[1] - m.displacement(t - h)[1]) / (2.0 * h);
        assert!((fd / m.velocity(t)[1] - 1.0).abs() < 1e-6);
        assert_eq!(m.displacement(0.0), [0.0; 3]);
    }
}
