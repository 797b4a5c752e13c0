//! The energy ledger: work done on the system = Δkinetic + Δstored + dissipated, per step and
//! cumulative, with dissipation split by mechanism.
//!
//! The work of every force over a step is booked with the discrete identity of velocity
//! Verlet: for a particle, `ΔKE = dt · ½(F_n + F_{n+1}) · ½(v_n + v_{n+1})` exactly (and the
//! same for torques and spins). Each mechanism k does work `W_k` on all particles (free and
//! wall members, whose velocity is prescribed); the contact absorbs `−W_k`, of which `ΔU_k` is
//! stored and the rest dissipated: `D_k = −W_k − ΔU_k`. Moving groups (and gravity) do the
//! external work `W_ext`, the negative of what the contact forces do on the group members.
//! Then `W_ext − ΔKE − ΔU − ΣD` vanishes up to round-off if no force is missed: the residual
//! checks the bookkeeping. The time-step error of a conservative force (Hertz, Hamaker, JKR
//! away from its jumps) shows up in that mechanism's dissipation, where it can be measured.
//!
//! Mechanisms: the normal forces (JKR and Hamaker together) dissipate at contact formation
//! (the jump into contact releases the Hamaker and JKR surface energy), at rupture, and in
//! between through adhesion hysteresis (switch-mode reversals, pinned-edge motion, and the
//! time-step error of the normal forces); friction (tangential slip, with the spring's stored
//! energy); damping. Formation and rupture are the stored energy a pair releases in the step
//! its contact forms or breaks; hysteresis is the rest of the normal forces' dissipation.

use crate::forces::{Forces, DAMPING, HAMAKER, MECHANISMS, NORMAL, TANGENTIAL};
use crate::particles::Particles;
use crate::vec3::{self, Vec3};

/// Cumulative energy accounts since the start of the run, J.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Ledger {
    /// Translational kinetic energy of the free particles now.
    pub kinetic_translational: f64,
    /// Rotational kinetic energy of the free particles now.
    pub kinetic_rotational: f64,
    /// Stored energy now: JKR normal (elastic + surface), Hamaker, tangential spring.
    pub stored_normal: f64,
    pub stored_hamaker: f64,
    pub stored_tangential: f64,
    /// Kinetic and stored energy at the start.
    pub initial_kinetic: f64,
    pub initial_stored: f64,
    /// Work done on the system by moving groups and gravity since the start.
    pub work_external: f64,
    /// Dissipated since the start, by mechanism.
    pub dissipated_hysteresis: f64,
    pub dissipated_formation: f64,
    pub dissipated_rupture: f64,
    pub dissipated_friction: f64,
    pub dissipated_damping: f64,
}

impl Ledger {
    pub fn kinetic(&self) -> f64 {
        self.kinetic_translational + self.kinetic_rotational
    }
    pub fn stored(&self) -> f64 {
        self.stored_normal + self.stored_hamaker + self.stored_tangential
    }
    pub fn dissipated(&self) -> f64 {
        self.dissipated_hysteresis
            + self.dissipated_formation
            + self.dissipated_rupture
            + self.dissipated_friction
            + self.dissipated_damping
    }
    /// `W_ext − ΔKE − ΔU − D`, J.
    pub fn residual(&self) -> f64 {
        self.work_external
            - (self.kinetic() - self.initial_kinetic)
            - (self.stored() - self.initial_stored)
            - self.dissipated()
    }

    /// Kinetic energies of the free particles.
    pub fn kinetic_of(p: &Particles) -> (f64, f64) {
        let mut kt = 0.0;
        let mut kr = 0.0;
        for i in 0..p.len() {
            if p.inv_mass[i] > 0.0 {
                kt += 0.5 * p.mass[i] * vec3::dot(p.velocity[i], p.velocity[i]);
                kr += 0.5 / p.inv_inertia[i] * vec3::dot(p.omega[i], p.omega[i]);
            }
        }
        (kt, kr)
    }

    /// Start the accounts from the current state.
    pub fn start(&mut self, p: &Particles, f: &Forces) {
        let (kt, kr) = Self::kinetic_of(p);
        *self = Ledger {
            kinetic_translational: kt,
            kinetic_rotational: kr,
            stored_normal: f.stored[0],
            stored_hamaker: f.stored[1],
            stored_tangential: f.stored[2],
            initial_kinetic: kt + kr,
            initial_stored: f.stored.iter().sum(),
            ..Default::default()
        };
    }

    /// Book one step from the forces and velocities before (`prev`, `v0`, `w0`) and after it.
    #[allow(clippy::too_many_arguments)]
    pub fn book_step(
        &mut self,
        p: &Particles,
        v0: &[Vec3],
        w0: &[Vec3],
        prev: &Forces,
        now: &Forces,
        gravity: Vec3,
        dt: f64,
    ) {
        let mut work = [0.0; MECHANISMS];
        let mut external = 0.0;
        for i in 0..p.len() {
            let vbar = vec3::scale(vec3::add(v0[i], p.velocity[i]), 0.5);
            let mut on_i = 0.0;
            for (k, w) in work.iter_mut().enumerate() {
                let fbar = vec3::scale(vec3::add(prev.force[k][i], now.force[k][i]), 0.5);
                let dw = dt * vec3::dot(fbar, vbar);
                *w += dw;
                on_i += dw;
            }
            if p.inv_mass[i] > 0.0 {
                let wbar = vec3::scale(vec3::add(w0[i], p.omega[i]), 0.5);
                let tbar = vec3::scale(vec3::add(prev.torque[i], now.torque[i]), 0.5);
                work[TANGENTIAL] += dt * vec3::dot(tbar, wbar);
                external += dt * p.mass[i] * vec3::dot(gravity, vbar);
            } else {
                external -= on_i;
            }
        }
        let (kt, kr) = Self::kinetic_of(p);
        self.kinetic_translational = kt;
        self.kinetic_rotational = kr;
        let du = [
            now.stored[0] - self.stored_normal,
            now.stored[1] - self.stored_hamaker,
            now.stored[2] - self.stored_tangential,
        ];
        self.stored_normal = now.stored[0];
        self.stored_hamaker = now.stored[1];
        self.stored_tangential = now.stored[2];
        self.work_external += external;
        let normal = -(work[NORMAL] + work[HAMAKER]) - (du[0] + du[1]);
        self.dissipated_formation += now.formation_release;
        self.dissipated_rupture += now.rupture_release;
        self.dissipated_hysteresis += normal - now.formation_release - now.rupture_release;
        self.dissipated_friction += -work[TANGENTIAL] - du[2];
        self.dissipated_damping += -work[DAMPING];
    }
}
