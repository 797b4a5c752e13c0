//! Velocity Verlet for translation and rotation of free particles (physics.md §5):
//! `v_{n+½} = v_n + (dt/2m)F_n`, `x_{n+1} = x_n + dt v_{n+½}`, `v_{n+1} = v_{n+½} + (dt/2m)F_{n+1}`,
//! and the same for `ω` with `I = (2/5)mR²`. Group members follow their motion law instead.

use crate::chunks::{self, PerChunk, PARTICLE_CHUNK};
use crate::domain::Domain;
use crate::forces::Forces;
use crate::groups::RigidGroup;
use crate::particles::Particles;
use crate::vec3::{self, Vec3};

/// Velocity after a half kick of a free particle (`im` = 1/m) by `force`.
#[inline]
fn kicked(v: Vec3, force: Vec3, gravity: Vec3, h: f64, im: f64) -> Vec3 {
    vec3::add(v, vec3::add(vec3::scale(force, h * im), vec3::scale(gravity, h)))
}

/// The first half of a velocity-Verlet step in one pass: remember each particle's velocities
/// (for the ledger), half kick with `f` and drift the free particles (the arithmetic of
/// [`kick_one`], then `x ← wrap(x + dt v)`), and place the group members (`groups[g]` for
/// this step, `reference` the members' reference positions; as [`move_groups`]). `moved[c]`
/// is set when `moved_far(i, x)` holds for a particle of chunk `c` at its new place (the
/// neighbour list's rebuild test). In parallel over the `blocks` of particles during a run.
#[allow(clippy::too_many_arguments)]
pub fn kick_drift(
    p: &mut Particles,
    f: &Forces,
    gravity: Vec3,
    dt: f64,
    domain: &Domain,
    v0: &mut [Vec3],
    w0: &mut [Vec3],
    step_velocity: &mut [Vec3],
    groups: &[GroupStep],
    reference: &[Vec3],
    moved_far: impl Fn(usize, Vec3) -> bool + Sync,
    moved: &mut Vec<bool>,
    blocks: &[usize],
) {
    let h = 0.5 * dt;
    let n = p.len();
    let (inv_mass, inv_inertia, group) = (&p.inv_mass, &p.inv_inertia, &p.group);
    chunks::reset_partials(moved, n, PARTICLE_CHUNK);
    let data = (
        &mut p.position[..],
        &mut p.velocity[..],
        &mut p.omega[..],
        (v0, w0),
        step_velocity,
        PerChunk(&mut moved[..], PARTICLE_CHUNK),
    );
    chunks::for_blocks(data, n, PARTICLE_CHUNK, blocks, |first, (x, v, w, (v0, w0), sv, moved)| {
        for k in 0..x.len() {
            let i = first + k;
            v0[k] = v[k];
            w0[k] = w[k];
            let im = inv_mass[i];
            // The new position is kept in registers for the rebuild test (read back from
            // memory, its freshly stored parts would stall the load).
            let at = if im > 0.0 {
                let vk = kicked(v[k], f.total(i), gravity, h, im);
                v[k] = vk;
                w[k] = vec3::axpy(w[k], h * inv_inertia[i], f.torque[i]);
                sv[k] = vk;
                domain.wrap(vec3::axpy(x[k], dt, vk))
            } else if let Some(g) = groups.get(group[i] as usize) {
                // A group member goes where its group's motion puts it (as `move_groups`).
                v[k] = g.v;
                w[k] = vec3::ZERO;
                sv[k] = g.v_step;
                domain.wrap(vec3::add(reference[i], g.d1))
            } else {
                x[k]
            };
            x[k] = at;
            if moved_far(i, at) {
                moved.0[k / PARTICLE_CHUNK] = true;
            }
        }
    });
}

/// Half kick of one free particle's velocity and spin (`im` = 1/m, `ii` = 1/I) by its force
/// and torque.
#[allow(clippy::too_many_arguments)]
#[inline]
pub fn kick_one(v: &mut Vec3, w: &mut Vec3, force: Vec3, torque: Vec3, gravity: Vec3, h: f64, im: f64, ii: f64) {
    if im > 0.0 {
        *v = kicked(*v, force, gravity, h, im);
        *w = vec3::axpy(*w, h * ii, torque);
    }
}

/// Where a group goes over a step from `t0` to `t1`: its displacement and centre at `t1`, its
/// exact velocity there and its mean velocity over the step (what the contact laws see).
#[derive(Debug, Clone, Copy, Default)]
pub struct GroupStep {
    pub d1: Vec3,
    pub centre: Vec3,
    pub v: Vec3,
    pub v_step: Vec3,
}

impl GroupStep {
    /// A group's step from `t0` to `t1` (a dynamic group after its [`RigidGroup::kick_drift`]).
    pub fn new(g: &RigidGroup, t0: f64, t1: f64) -> Self {
        let d1 = g.displacement(t1);
        let (v, v_step) = if g.motion.is_dynamic() {
            let (v_step, v_end) = g.step_velocities(t1 - t0);
            (v_end, v_step)
        } else {
            let d0 = g.motion.displacement(t0);
            let v_step = if t1 > t0 { vec3::scale(vec3::sub(d1, d0), 1.0 / (t1 - t0)) } else { g.motion.velocity(t1) };
            (g.motion.velocity(t1), v_step)
        };
        GroupStep { d1, centre: vec3::add(g.centroid, d1), v, v_step }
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
        let s = GroupStep::new(g, t0, t1);
        for (&i, r) in g.members.iter().zip(g.reference.iter()) {
            p.position[i] = domain.wrap(vec3::add(*r, s.d1));
            p.velocity[i] = s.v;
            p.omega[i] = vec3::ZERO;
            step_velocity[i] = s.v_step;
        }
    }
}
