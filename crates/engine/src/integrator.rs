//! Velocity Verlet for translation and rotation of free particles (physics.md §5):
//! `v_{n+½} = v_n + (dt/2m)F_n`, `x_{n+1} = x_n + dt v_{n+½}`, `v_{n+1} = v_{n+½} + (dt/2m)F_{n+1}`,
//! and the same for `ω` with `I = (2/5)mR²`. Group members follow their motion law instead.

use crate::domain::Domain;
use crate::forces::Forces;
use crate::groups::RigidGroup;
use crate::particles::Particles;
use crate::vec3::{self, Vec3};

/// The first half of a velocity-Verlet step in one pass: remember each particle's velocities
/// (for the ledger), half kick with `f` and drift (the arithmetic of [`half_kick`], then
/// `x ← wrap(x + dt v)`).
pub fn kick_drift(
    p: &mut Particles,
    f: &Forces,
    gravity: Vec3,
    dt: f64,
    domain: &Domain,
    v0: &mut [Vec3],
    w0: &mut [Vec3],
    step_velocity: &mut [Vec3],
) {
    let h = 0.5 * dt;
    for i in 0..p.len() {
        v0[i] = p.velocity[i];
        w0[i] = p.omega[i];
        let im = p.inv_mass[i];
        if im > 0.0 {
            let force = f.total(i);
            let v = vec3::add(p.velocity[i], vec3::add(vec3::scale(force, h * im), vec3::scale(gravity, h)));
            p.velocity[i] = v;
            p.omega[i] = vec3::axpy(p.omega[i], h * p.inv_inertia[i], f.torque[i]);
            p.position[i] = domain.wrap(vec3::axpy(p.position[i], dt, v));
            step_velocity[i] = v;
        }
    }
}

/// Half kick of the free particles' velocities and spins with the forces `f`.
pub fn half_kick(p: &mut Particles, f: &Forces, gravity: Vec3, dt: f64) {
    let h = 0.5 * dt;
    for i in 0..p.len() {
        let im = p.inv_mass[i];
        if im > 0.0 {
            let force = f.total(i);
            p.velocity[i] = vec3::add(p.velocity[i], vec3::add(vec3::scale(force, h * im), vec3::scale(gravity, h)));
            p.omega[i] = vec3::axpy(p.omega[i], h * p.inv_inertia[i], f.torque[i]);
        }
    }
}

/// Place group members at time `t1` (coming from `t0`) with their exact velocity.
pub fn move_groups(
    p: &mut Particles,
    groups: &[RigidGroup],
    domain: &Domain,
    t0: f64,
    t1: f64,
    step_velocity: &mut [Vec3],
) {
    for g in groups {
        let d1 = g.motion.displacement(t1);
        let d0 = g.motion.displacement(t0);
        let v_step = if t1 > t0 { vec3::scale(vec3::sub(d1, d0), 1.0 / (t1 - t0)) } else { g.motion.velocity(t1) };
        let v = g.motion.velocity(t1);
        for (&i, r) in g.members.iter().zip(g.reference.iter()) {
            p.position[i] = domain.wrap(vec3::add(*r, d1));
            p.velocity[i] = v;
            p.omega[i] = vec3::ZERO;
            step_velocity[i] = v_step;
        }
    }
}
