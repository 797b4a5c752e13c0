//! Velocity Verlet for translation and rotation of free particles (physics.md §5):
//! `v_{n+½} = v_n + (dt/2m)F_n`, `x_{n+1} = x_n + dt v_{n+½}`, `v_{n+1} = v_{n+½} + (dt/2m)F_{n+1}`,
//! and the same for `ω` with `I = (2/5)mR²`. Group members follow their motion law instead.

use crate::chunks::{self, PerChunk, PARTICLE_CHUNK};
use crate::domain::Domain;
use crate::forces::{self, Forces, MECHANISMS};
use crate::groups::RigidGroup;
use crate::neighbours::NeighbourSearch;
use crate::particles::Particles;
use crate::vec3::{self, Vec3};

#[cfg(target_arch = "x86_64")]
mod lanes;

/// Velocity after a half kick of a free particle (`im` = 1/m) by `force`.
#[inline]
fn kicked(v: Vec3, force: Vec3, gravity: Vec3, h: f64, im: f64) -> Vec3 {
    vec3::add(v, vec3::add(vec3::scale(force, h * im), vec3::scale(gravity, h)))
}

/// What the first half of a step reads besides the particles' own state: the per-particle
/// constants (storage order), this step's group motion (`groups[g]`, `reference` the members'
/// reference positions) and the neighbour search whose rebuild test it makes.
pub struct DriftSetup<'a> {
    pub inv_mass: &'a [f64],
    pub inv_inertia: &'a [f64],
    pub group: &'a [u32],
    pub gravity: Vec3,
    pub dt: f64,
    pub domain: &'a Domain,
    pub groups: &'a [GroupStep],
    pub reference: &'a [Vec3],
    pub search: &'a NeighbourSearch,
}

/// The particles `first..first + x.len()` of one run (each slice holds exactly those), with
/// the forces and torques of the step before (the first half kick's).
pub struct DriftRun<'a> {
    pub first: usize,
    pub x: &'a mut [Vec3],
    pub v: &'a mut [Vec3],
    pub w: &'a mut [Vec3],
    pub v0: &'a mut [Vec3],
    pub w0: &'a mut [Vec3],
    pub step_velocity: &'a mut [Vec3],
    /// Gets each particle's squared displacement since the last neighbour build, m².
    pub moved2: &'a mut [f64],
    pub force: &'a [[Vec3; MECHANISMS]],
    pub torque: &'a [Vec3],
}

impl DriftSetup<'_> {
    /// The first half of a velocity-Verlet step of one run of particles: remember each
    /// particle's velocities (for the ledger), half kick with the force and drift the free
    /// particles (the arithmetic of [`kick_one`], then `x ← wrap(x + dt v)`), and place the
    /// group members (as [`move_groups`]). Each particle's squared distance moved since the
    /// last neighbour build ([`NeighbourSearch::displacement2`], m²) goes to `r.moved2` (the
    /// pair loop passes over pairs certainly out of reach by it, [`crate::forces::ReachSkip`]);
    /// returns whether one moved beyond [`NeighbourSearch::rebuild_limit2`] (the rebuild test).
    /// On the step's wide copy ([`crate::isa::wide`]) four free particles at a time in AVX2
    /// lanes (`integrator::lanes`), to the same bits.
    #[inline(always)]
    pub fn kick_drift_run(&self, mut r: DriftRun) -> bool {
        #[cfg(target_arch = "x86_64")]
        if crate::isa::wide() && self.search.reference.len() >= r.first + r.x.len() {
            // SAFETY: the processor has AVX2 (`isa::wide`).
            return unsafe { lanes::kick_drift_run_avx2(self, &mut r) };
        }
        self.kick_drift_scalar(&mut r)
    }

    /// [`DriftSetup::kick_drift_run`] one particle after the other.
    #[inline(always)]
    fn kick_drift_scalar(&self, r: &mut DriftRun) -> bool {
        let (steps, own) = (self.run_steps(), self.own(r));
        let mut moved = false;
        for k in 0..r.x.len() {
            moved |= self.kick_drift_one(r, &own, k, &steps);
        }
        moved
    }

    /// The run's own slices of the per-particle constants.
    #[inline(always)]
    fn own(&self, r: &DriftRun) -> Own<'_> {
        let at = r.first..r.first + r.x.len();
        Own {
            inv_mass: &self.inv_mass[at.clone()],
            inv_inertia: &self.inv_inertia[at.clone()],
            group: &self.group[at.clone()],
            reference: &self.reference[at],
        }
    }

    /// What [`DriftSetup::kick_drift_one`] takes for every particle of a run.
    #[inline(always)]
    pub(crate) fn run_steps(&self) -> RunSteps {
        RunSteps { h: 0.5 * self.dt, images: self.domain.images(), limit: self.search.rebuild_limit2() }
    }

    /// [`DriftSetup::kick_drift_run`] of particle `k` of the run; whether it moved beyond
    /// the rebuild limit.
    #[inline(always)]
    fn kick_drift_one(&self, r: &mut DriftRun, own: &Own, k: usize, s: &RunSteps) -> bool {
        let i = r.first + k;
        r.v0[k] = r.v[k];
        r.w0[k] = r.w[k];
        let mut p = FirstHalf { x: r.x[k], v: r.v[k], w: r.w[k], step_velocity: r.step_velocity[k] };
        self.first_half_one(
            &mut p,
            (&r.force[k], r.torque[k]),
            (own.inv_mass[k], own.inv_inertia[k]),
            (own.group[k], own.reference[k]),
            s,
        );
        (r.x[k], r.v[k], r.w[k], r.step_velocity[k]) = (p.x, p.v, p.w, p.step_velocity);
        // The new position is taken from registers for the rebuild test (read back from
        // memory, its freshly stored parts would stall the load).
        let d2 = self.search.displacement2(i, p.x, self.domain);
        r.moved2[k] = d2;
        d2 > s.limit
    }

    /// The first half of a step of one particle, on its values (the arithmetic of
    /// [`DriftSetup::kick_drift_run`] without the copies and the displacement): a free particle
    /// (`im` > 0) kicked by its force (by family) and torque and drifted, a group member placed
    /// where its group's motion puts it (`reference`: its reference position), a particle of no
    /// group left where it is.
    #[inline(always)]
    pub(crate) fn first_half_one(
        &self,
        p: &mut FirstHalf,
        (force, torque): (&[Vec3; MECHANISMS], Vec3),
        (im, ii): (f64, f64),
        (group, reference): (u32, Vec3),
        s: &RunSteps,
    ) {
        if im > 0.0 {
            let vk = kicked(p.v, forces::total_of(force), self.gravity, s.h, im);
            p.v = vk;
            p.w = vec3::axpy(p.w, s.h * ii, torque);
            p.step_velocity = vk;
            p.x = s.images.wrap(vec3::axpy(p.x, self.dt, vk));
        } else if let Some(g) = self.groups.get(group as usize) {
            // A group member goes where its group's motion puts it (as `move_groups`).
            p.v = g.v;
            p.w = vec3::ZERO;
            p.step_velocity = g.v_step;
            p.x = s.images.wrap(vec3::add(reference, g.d1));
        }
    }
}

/// One particle's position, velocity, spin and step velocity, for
/// [`DriftSetup::first_half_one`].
#[derive(Debug, Clone, Copy)]
pub(crate) struct FirstHalf {
    pub x: Vec3,
    pub v: Vec3,
    pub w: Vec3,
    pub step_velocity: Vec3,
}

/// A run's own slices of [`DriftSetup`]'s per-particle constants (its particle `k` at `k`),
/// cut once so that the loops over the run test their indices against one length.
struct Own<'a> {
    inv_mass: &'a [f64],
    inv_inertia: &'a [f64],
    group: &'a [u32],
    /// The members' reference positions.
    reference: &'a [Vec3],
}

/// The constants of a run's drift: the half step (s), the box's periodic constants and the
/// rebuild limit (m²).
pub(crate) struct RunSteps {
    pub h: f64,
    pub images: crate::domain::Images,
    pub limit: f64,
}

/// The first half of a velocity-Verlet step of every particle ([`DriftSetup::kick_drift_run`]
/// per chunk of [`PARTICLE_CHUNK`] particles, with `f` the forces of the step before), with
/// `moved2[i]` the squared displacement of particle `i` since the last neighbour build and
/// `moved[c]` set when a particle of chunk `c` moved far enough for a rebuild (`x`,
/// `v`, `w` the positions, velocities and spins; `v0`, `w0` get the velocities before the
/// kick, `step_velocity` the velocity over the step). In parallel over the `blocks` of
/// particles during a run.
pub fn kick_drift(
    (x, v, w): (&mut [Vec3], &mut [Vec3], &mut [Vec3]),
    (v0, w0, step_velocity): (&mut [Vec3], &mut [Vec3], &mut [Vec3]),
    f: &Forces,
    setup: &DriftSetup,
    (moved2, moved): (&mut [f64], &mut Vec<bool>),
    blocks: &[usize],
) {
    let n = x.len();
    chunks::reset_partials(moved, n, PARTICLE_CHUNK);
    let data = (x, v, w, (v0, w0, moved2), step_velocity, PerChunk(&mut moved[..], PARTICLE_CHUNK));
    chunks::for_blocks(data, n, PARTICLE_CHUNK, blocks, |first, (x, v, w, (v0, w0, d2), sv, moved)| {
        let chunks = x
            .chunks_mut(PARTICLE_CHUNK)
            .zip(v.chunks_mut(PARTICLE_CHUNK))
            .zip(w.chunks_mut(PARTICLE_CHUNK))
            .zip(v0.chunks_mut(PARTICLE_CHUNK).zip(w0.chunks_mut(PARTICLE_CHUNK)))
            .zip(sv.chunks_mut(PARTICLE_CHUNK).zip(d2.chunks_mut(PARTICLE_CHUNK)));
        for (c, ((((x, v), w), (v0, w0)), (sv, d2))) in chunks.enumerate() {
            let at = first + c * PARTICLE_CHUNK;
            let chunk = at..at + x.len();
            let run = DriftRun {
                first: at,
                x,
                v,
                w,
                v0,
                w0,
                step_velocity: sv,
                moved2: d2,
                force: &f.force[chunk.clone()],
                torque: &f.torque[chunk],
            };
            moved.0[c] = setup.kick_drift_run(run);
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
