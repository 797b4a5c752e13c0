//! Rigid groups of particles: walls, teeth, piston discs (physics.md §5; architecture.md §12).
//!
//! A group's members keep their reference offsets; the group displaces as a whole. Its motion
//! is either prescribed:
//! - `Fixed`: no motion;
//! - `ConstantVelocity { v }`: `d(t) = v t`;
//! - `Sinusoid { axis, amplitude, frequency, start }`: `d(t) = A sin(2π f (t − t_s)) e_axis`
//!   after `t_s` (0 before), i.e. the paper's `y(t) = y0 + A sin(2π f t)` after a settling period;
//!
//! or integrated from its force:
//! - `Spring { axis, mass, stiffness, rest, velocity, start }`: a rigid body of mass M guided
//!   along `axis` on a linear spring, `M ü = F_axis − k (u − u_rest)` with F the force of the
//!   free particles on the members (the other components and the torque are taken by the
//!   guide). Held at its reference position until `start`, then released with velocity
//!   `velocity`; integrated by velocity Verlet with the particles (half kick with the force of
//!   the step before, drift, and after the step's forces the second half kick).
//!
//! The force and torque the free particles exert on each group are recorded every step.

use crate::error::{require_finite, require_non_negative, require_positive, EngineError};
use crate::vec3::Vec3;
use std::f64::consts::PI;

#[derive(serde::Serialize, serde::Deserialize, Debug, Clone, Copy, PartialEq)]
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
        /// Start of the motion, s (held at the reference position before).
        start: f64,
    },
    /// Integrated from its force along `axis`: mass kg, stiffness N/m, spring rest position
    /// `rest` (displacement from the reference, m), velocity at release m/s, release time s.
    Spring {
        axis: usize,
        mass: f64,
        stiffness: f64,
        rest: f64,
        velocity: f64,
        start: f64,
    },
}

fn check_axis(prefix: &str, axis: usize) -> Result<(), EngineError> {
    if axis > 2 {
        return Err(EngineError::invalid(format!("{prefix}.axis"), format!("must be 0, 1 or 2, got {axis}")));
    }
    Ok(())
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
            Motion::Sinusoid { axis, amplitude, frequency, start } => {
                check_axis(prefix, axis)?;
                require_finite(&format!("{prefix}.amplitude"), amplitude)?;
                require_non_negative(&format!("{prefix}.start"), start)?;
                require_non_negative(&format!("{prefix}.frequency"), frequency)
            }
            Motion::Spring { axis, mass, stiffness, rest, velocity, start } => {
                check_axis(prefix, axis)?;
                require_positive(&format!("{prefix}.mass"), mass)?;
                require_non_negative(&format!("{prefix}.stiffness"), stiffness)?;
                require_finite(&format!("{prefix}.rest"), rest)?;
                require_finite(&format!("{prefix}.velocity"), velocity)?;
                require_non_negative(&format!("{prefix}.start"), start)
            }
        }
    }

    /// Whether the group is integrated from its force.
    pub fn is_dynamic(&self) -> bool {
        matches!(self, Motion::Spring { .. })
    }

    /// Prescribed displacement of the group from its reference position at time t, m (a
    /// dynamic group's comes from its [`RigidGroup::state`]).
    #[inline]
    pub fn displacement(&self, t: f64) -> Vec3 {
        match *self {
            Motion::Fixed | Motion::Spring { .. } => [0.0; 3],
            Motion::ConstantVelocity { velocity } => [velocity[0] * t, velocity[1] * t, velocity[2] * t],
            Motion::Sinusoid { axis, amplitude, frequency, start } => {
                let mut d = [0.0; 3];
                if t > start {
                    d[axis] = amplitude * (2.0 * PI * frequency * (t - start)).sin();
                }
                d
            }
        }
    }

    /// Prescribed velocity of the group at time t, m/s.
    #[inline]
    pub fn velocity(&self, t: f64) -> Vec3 {
        match *self {
            Motion::Fixed | Motion::Spring { .. } => [0.0; 3],
            Motion::ConstantVelocity { velocity } => velocity,
            Motion::Sinusoid { axis, amplitude, frequency, start } => {
                let mut v = [0.0; 3];
                if t >= start {
                    let w = 2.0 * PI * frequency;
                    v[axis] = amplitude * w * (w * (t - start)).cos();
                }
                v
            }
        }
    }
}

/// State of a group integrated from its force (along its axis): displacement from the
/// reference m, velocity m/s, the force of the last step N, and whether it is released.
#[derive(serde::Serialize, serde::Deserialize, Debug, Clone, Copy, PartialEq, Default)]
pub struct DynamicState {
    pub displacement: f64,
    pub velocity: f64,
    pub force: f64,
    pub released: bool,
}

/// A rigid group: its motion, members and reference positions (at t = 0, unwrapped).
#[derive(serde::Serialize, serde::Deserialize, Debug, Clone, PartialEq)]
pub struct RigidGroup {
    pub motion: Motion,
    pub members: Vec<usize>,
    pub reference: Vec<Vec3>,
    /// Centroid of the reference positions, m (torques are taken about its current position).
    pub centroid: Vec3,
    /// State of a dynamic group (unused by prescribed motions).
    pub state: DynamicState,
}

impl RigidGroup {
    pub fn new(motion: Motion) -> Self {
        RigidGroup {
            motion,
            members: Vec::new(),
            reference: Vec::new(),
            centroid: [0.0; 3],
            state: DynamicState::default(),
        }
    }

    fn along(axis: usize, x: f64) -> Vec3 {
        let mut v = [0.0; 3];
        v[axis] = x;
        v
    }

    /// Acceleration of a dynamic group under force `force` at displacement `u`, m/s².
    fn acceleration(&self, force: f64, u: f64) -> f64 {
        match self.motion {
            Motion::Spring { mass, stiffness, rest, .. } => (force - stiffness * (u - rest)) / mass,
            _ => 0.0,
        }
    }

    /// First half of a dynamic group's step from `t0` by `dt` (release at `start`, half kick
    /// with the last step's force, drift); nothing for a prescribed motion.
    pub fn kick_drift(&mut self, t0: f64, dt: f64) {
        if let Motion::Spring { velocity, start, .. } = self.motion {
            if t0 < start {
                return;
            }
            let s = &mut self.state;
            if !s.released {
                s.released = true;
                s.velocity = velocity;
            }
            let a = self.acceleration(self.state.force, self.state.displacement);
            let s = &mut self.state;
            s.velocity += 0.5 * dt * a;
            s.displacement += dt * s.velocity;
        }
    }

    /// Second half kick of a dynamic group with this step's force on it (`force`, N); a
    /// held or prescribed group only remembers the force.
    pub fn kick(&mut self, force: Vec3, dt: f64) {
        if let Motion::Spring { axis, .. } = self.motion {
            let f = force[axis];
            if self.state.released {
                let a = self.acceleration(f, self.state.displacement);
                self.state.velocity += 0.5 * dt * a;
            }
            self.state.force = f;
        }
    }

    /// Displacement from the reference position at time `t`, m.
    pub fn displacement(&self, t: f64) -> Vec3 {
        match self.motion {
            Motion::Spring { axis, .. } => Self::along(axis, self.state.displacement),
            m => m.displacement(t),
        }
    }

    /// Velocity at time `t`, m/s (a dynamic group's after its last full step).
    pub fn velocity(&self, t: f64) -> Vec3 {
        match self.motion {
            Motion::Spring { axis, .. } => Self::along(axis, self.state.velocity),
            m => m.velocity(t),
        }
    }

    /// Where a dynamic group's members move over the step being taken (after [`Self::kick_drift`]):
    /// the mean velocity of the step `v_step` = Δu/dt, and the velocity at its end predicted
    /// from the last force (exact to O(dt²); the ledger's trapezoid uses it).
    pub fn step_velocities(&self, dt: f64) -> (Vec3, Vec3) {
        match self.motion {
            Motion::Spring { axis, .. } if self.state.released => {
                let s = &self.state;
                let v_end = s.velocity + 0.5 * dt * self.acceleration(s.force, s.displacement);
                (Self::along(axis, s.velocity), Self::along(axis, v_end))
            }
            _ => ([0.0; 3], [0.0; 3]),
        }
    }

    /// Energy of a dynamic group's structure, `½ M u̇² + ½ k (u − u_rest)²`, J (0 otherwise).
    pub fn structure_energy(&self) -> f64 {
        match self.motion {
            Motion::Spring { mass, stiffness, rest, .. } => {
                let s = &self.state;
                0.5 * mass * s.velocity * s.velocity + 0.5 * stiffness * (s.displacement - rest).powi(2)
            }
            _ => 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sinusoid_velocity_is_the_derivative_of_its_displacement() {
        let m = Motion::Sinusoid { axis: 1, amplitude: 1e-5, frequency: 700.0, start: 0.0 };
        let t = 3.1e-4;
        let h = 1e-9;
        let fd = (m.displacement(t + h)[1] - m.displacement(t - h)[1]) / (2.0 * h);
        assert!((fd / m.velocity(t)[1] - 1.0).abs() < 1e-6);
        assert_eq!(m.displacement(0.0), [0.0; 3]);
    }

    #[test]
    fn spring_group_oscillates_at_its_natural_frequency_without_decay() {
        let (mass, k): (f64, f64) = (2e-6, 40.0);
        let omega = (k / mass).sqrt();
        let x0 = 1e-5;
        let mut g =
            RigidGroup::new(Motion::Spring { axis: 1, mass, stiffness: k, rest: -x0, velocity: 0.0, start: 0.0 });
        let dt = 2e-3 / omega;
        let e0 = g.structure_energy();
        let period = 2.0 * PI / omega;
        let n = (period / dt).round() as usize;
        let mut worst: f64 = 0.0;
        for step in 0..10 * n {
            g.kick_drift(step as f64 * dt, dt);
            g.kick([0.0; 3], dt);
            worst = worst.max((g.structure_energy() / e0 - 1.0).abs());
        }
        // Velocity Verlet keeps the oscillator's energy within O((ω dt)²) and without drift.
        assert!(worst < 1e-5, "energy wander {worst}");
        let expected = -x0 + x0 * (omega * 10.0 * n as f64 * dt).cos();
        assert!((g.state.displacement - expected).abs() < 1e-3 * x0);
    }
}
