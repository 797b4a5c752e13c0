//! The energy ledger: work done on the system = Δkinetic + Δstored + dissipated, with the
//! dissipation booked by mechanism where it happens.
//!
//! Each loss is booked from the contact state by the law that causes it ([`crate::contact::Losses`]):
//! reversal jumps and pinned-edge recession (hysteresis), the jumps into and out of contact
//! (formation, rupture), frictional slip and spring rescaling (friction), viscous damping.
//! Stored energy is computed from the state (`U_n`, `U_h`, `U_t`). The work of every force
//! over a step is measured with the discrete identity of velocity Verlet: for a particle,
//! `ΔKE = dt · ½(F_n + F_{n+1}) · ½(v_n + v_{n+1})` exactly (and the same for torques and
//! spins); moving groups (and gravity) do the external work `W_ext`, the negative of what the
//! contact forces do on the group members.
//!
//! The residual `W_ext − ΔKE − ΔU − ΣD` is then the integration error: it vanishes only as
//! dt → 0, and an element that creates or loses energy the laws do not book shows in it. Per
//! mechanism family (normal = JKR + Hamaker, tangential, damping) the ledger also keeps the
//! work the contact forces absorbed, `A_k = −W_k`, so that `A_k − ΔU_k − D_k` says where the
//! residual comes from. The kinetic identity `Σ_free W − ΔKE` (work on the free particles
//! minus their kinetic-energy change) is the bookkeeping check: it vanishes to round-off.

#[cfg(target_arch = "x86_64")]
mod lanes;

use crate::forces::{self, Forces, DAMPING, MECHANISMS, NORMAL, TANGENTIAL};
use crate::integrator;
use crate::particles::Particles;
use crate::vec3::{self, Vec3};

/// Names of the dissipation mechanisms, in the order of [`Ledger::losses`] (the ledger and the
/// record name their accounts `dissipated_<name>`).
pub const LOSS_MECHANISMS: [&str; 5] = ["hysteresis", "formation", "rupture", "friction", "damping"];

/// Cumulative energy accounts since the start of the run, J.
#[derive(serde::Serialize, serde::Deserialize, Debug, Clone, Copy, PartialEq, Default)]
pub struct Ledger {
    /// Translational kinetic energy of the free particles now.
    pub kinetic_translational: f64,
    /// Rotational kinetic energy of the free particles now.
    pub kinetic_rotational: f64,
    /// Stored energy now: JKR normal (elastic + surface), Hamaker, tangential spring.
    pub stored_normal: f64,
    pub stored_hamaker: f64,
    pub stored_tangential: f64,
    /// Kinetic and stored energy at the start (stored: normal + Hamaker, tangential).
    pub initial_kinetic: f64,
    pub initial_normal_hamaker: f64,
    pub initial_tangential: f64,
    /// Work done on the system by moving groups and gravity since the start.
    pub work_external: f64,
    /// Dissipated since the start, by mechanism.
    pub dissipated_hysteresis: f64,
    pub dissipated_formation: f64,
    pub dissipated_rupture: f64,
    pub dissipated_friction: f64,
    pub dissipated_damping: f64,
    /// Work absorbed by the contact forces since the start (minus the work they did on all
    /// particles): normal (JKR + Hamaker), tangential (forces and torques), damping.
    pub absorbed_normal: f64,
    pub absorbed_tangential: f64,
    pub absorbed_damping: f64,
    /// Work done on the free particles by every force (contacts and gravity) since the start.
    pub work_on_free: f64,
    /// Switch-mode branch reversals since the start.
    pub branch_reversals: u64,
}

impl Ledger {
    /// The dissipated energy of each mechanism of [`LOSS_MECHANISMS`], J.
    pub fn losses(&self) -> [f64; 5] {
        [
            self.dissipated_hysteresis,
            self.dissipated_formation,
            self.dissipated_rupture,
            self.dissipated_friction,
            self.dissipated_damping,
        ]
    }

    /// Every account by name (the names of the Python ledger dict), J (reversals: a count).
    pub fn accounts(&self) -> Vec<(String, f64)> {
        let mut out: Vec<(String, f64)> = vec![
            ("kinetic_translational".into(), self.kinetic_translational),
            ("kinetic_rotational".into(), self.kinetic_rotational),
            ("stored_normal".into(), self.stored_normal),
            ("stored_hamaker".into(), self.stored_hamaker),
            ("stored_tangential".into(), self.stored_tangential),
            ("initial_kinetic".into(), self.initial_kinetic),
            ("initial_stored".into(), self.initial_stored()),
            ("work_external".into(), self.work_external),
        ];
        out.extend(LOSS_MECHANISMS.iter().zip(self.losses()).map(|(m, v)| (format!("dissipated_{m}"), v)));
        out.extend([
            ("absorbed_normal".into(), self.absorbed_normal),
            ("absorbed_tangential".into(), self.absorbed_tangential),
            ("absorbed_damping".into(), self.absorbed_damping),
            ("work_on_free".into(), self.work_on_free),
            ("residual".into(), self.residual()),
            ("residual_normal".into(), self.residual_normal()),
            ("residual_tangential".into(), self.residual_tangential()),
            ("residual_damping".into(), self.residual_damping()),
            ("kinetic_identity_error".into(), self.kinetic_identity_error()),
        ]);
        out
    }

    pub fn kinetic(&self) -> f64 {
        self.kinetic_translational + self.kinetic_rotational
    }
    /// Whether every account is finite: the energies now (made on observed steps only,
    /// [`Working::kinetic`]) and the running works and losses, which every step adds to. A
    /// non-finite velocity, spin, force or torque of a step makes that step's works
    /// non-finite (a velocity through `F̄·v̄` wherever any family works, `0·∞` being NaN), so
    /// this is the run's guard at every step (`System::run`).
    pub fn is_finite(&self) -> bool {
        let running = [
            self.work_external,
            self.work_on_free,
            self.absorbed_normal,
            self.absorbed_tangential,
            self.absorbed_damping,
        ];
        self.kinetic().is_finite()
            && self.stored().is_finite()
            && self.dissipated().is_finite()
            && running.iter().all(|x| x.is_finite())
    }
    pub fn stored(&self) -> f64 {
        self.stored_normal + self.stored_hamaker + self.stored_tangential
    }
    /// Stored energy at the start, J.
    pub fn initial_stored(&self) -> f64 {
        self.initial_normal_hamaker + self.initial_tangential
    }
    pub fn dissipated(&self) -> f64 {
        self.dissipated_hysteresis
            + self.dissipated_formation
            + self.dissipated_rupture
            + self.dissipated_friction
            + self.dissipated_damping
    }
    /// `W_ext − ΔKE − ΔU − D`, J: the integration error (plus any energy an element creates).
    pub fn residual(&self) -> f64 {
        self.work_external
            - (self.kinetic() - self.initial_kinetic)
            - (self.stored() - self.initial_stored())
            - self.dissipated()
    }
    /// Residual of the normal forces: `A_normal − Δ(U_n + U_h) − (hysteresis + formation + rupture)`, J.
    pub fn residual_normal(&self) -> f64 {
        self.absorbed_normal
            - (self.stored_normal + self.stored_hamaker - self.initial_normal_hamaker)
            - (self.dissipated_hysteresis + self.dissipated_formation + self.dissipated_rupture)
    }
    /// Residual of the tangential forces: `A_tangential − ΔU_t − friction`, J.
    pub fn residual_tangential(&self) -> f64 {
        self.absorbed_tangential - (self.stored_tangential - self.initial_tangential) - self.dissipated_friction
    }
    /// Residual of the damping forces: `A_damping − damping`, J.
    pub fn residual_damping(&self) -> f64 {
        self.absorbed_damping - self.dissipated_damping
    }
    /// Bookkeeping check `Σ_free W − ΔKE`, J: zero up to round-off by the Verlet identity.
    /// The residual is the three mechanism residuals plus this.
    pub fn kinetic_identity_error(&self) -> f64 {
        self.work_on_free - (self.kinetic() - self.initial_kinetic)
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
            stored_normal: f.totals.stored[0],
            stored_hamaker: f.totals.stored[1],
            stored_tangential: f.totals.stored[2],
            initial_kinetic: kt + kr,
            initial_normal_hamaker: f.totals.stored[0] + f.totals.stored[1],
            initial_tangential: f.totals.stored[2],
            ..Default::default()
        };
    }

    /// The mechanisms that did work over a step (a mechanism without any force at either end
    /// does exactly zero work and is skipped), and whether any torque did, from which families
    /// any pair exerted at the step before and now; with the kinetic energies made where
    /// `observed` ([`Working::kinetic`]).
    pub fn working_from(prev: [bool; MECHANISMS], now: [bool; MECHANISMS], observed: bool) -> Working {
        Working {
            mechanisms: std::array::from_fn(|k| prev[k] || now[k]),
            torques: prev[TANGENTIAL] || now[TANGENTIAL],
            kinetic: observed,
        }
    }

    /// Book one step (see the module docs) from the per-chunk sums of the particles
    /// ([`StepSums::add_particle`], combined here in chunk order) and the pairs' losses; the
    /// energies now (kinetic, stored) only where the step is `observed`, as they were made
    /// then only (otherwise they stay those of the last observed step).
    pub fn book_step(&mut self, sums: &[StepSums], now: &Forces, observed: bool) {
        let mut t = StepSums::default();
        for s in sums {
            t.add(s);
        }
        let StepSums { work, external, on_free, kt, kr } = t;
        if observed {
            // Kinetic energies summed with the work, as `kinetic_of` sums them, and the
            // stored energies (both made on observed steps only: `Working::kinetic`,
            // `forces::ForceInputs::observed`).
            self.kinetic_translational = kt;
            self.kinetic_rotational = kr;
            self.stored_normal = now.totals.stored[0];
            self.stored_hamaker = now.totals.stored[1];
            self.stored_tangential = now.totals.stored[2];
        }
        self.work_external += external;
        self.work_on_free += on_free;
        self.absorbed_normal -= work[NORMAL];
        self.absorbed_tangential -= work[TANGENTIAL];
        self.absorbed_damping -= work[DAMPING];
        let d = &now.totals.losses;
        self.dissipated_hysteresis += d.hysteresis;
        self.dissipated_formation += d.formation;
        self.dissipated_rupture += d.rupture;
        self.dissipated_friction += d.friction;
        self.dissipated_damping += d.damping;
        self.branch_reversals += now.totals.reversals;
    }
}

/// Sums of one step over a run of particles: work by mechanism, external work, work on the
/// free particles and their kinetic energies, J.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepSums {
    pub(crate) work: [f64; MECHANISMS],
    external: f64,
    on_free: f64,
    kt: f64,
    kr: f64,
}

impl StepSums {
    /// Add one particle's step: the trapezoidal work `dt ½(F_n + F_{n+1})·½(v_n + v_{n+1})` of
    /// each working mechanism (and of the torques), gravity, and the kinetic energy.
    #[inline]
    pub fn add_particle(&mut self, s: &ParticleStep, w: &Working, gravity: Vec3, dt: f64) {
        let vbar = vec3::scale(vec3::add(s.v0, s.v1), 0.5);
        let mut on_i = 0.0;
        for k in (0..MECHANISMS).filter(|&k| w.mechanisms[k]) {
            let fbar = vec3::scale(vec3::add(s.f_prev[k], s.f_now[k]), 0.5);
            let dw = dt * vec3::dot(fbar, vbar);
            self.work[k] += dw;
            on_i += dw;
        }
        if s.inv_mass > 0.0 {
            // Torques come from tangential forces only; zero terms are skipped (adding ±0
            // changes no sum).
            let mut on = on_i;
            if w.torques {
                let wbar = vec3::scale(vec3::add(s.w0, s.w1), 0.5);
                let tbar = vec3::scale(vec3::add(s.t_prev, s.t_now), 0.5);
                let torque_work = dt * vec3::dot(tbar, wbar);
                self.work[TANGENTIAL] += torque_work;
                on += torque_work;
            }
            if gravity != vec3::ZERO {
                let gravity_work = dt * s.mass * vec3::dot(gravity, vbar);
                self.external += gravity_work;
                on += gravity_work;
            }
            self.on_free += on;
            if w.kinetic {
                self.kt += 0.5 * s.mass * vec3::dot(s.v1, s.v1);
                self.kr += 0.5 / s.inv_inertia * vec3::dot(s.w1, s.w1);
            }
        } else {
            self.external -= on_i;
        }
    }

    /// The end of a step for a run of particles, in order: the second half kick of each free
    /// particle ([`integrator::kick_one`], `run.v`/`run.w` from the half step to the end of
    /// it), then its [`StepSums::add_particle`]. Four particles at a time in the lanes of an
    /// AVX register where the processor has AVX2 (the same bits); done together because both
    /// read the same forces and velocities.
    pub fn kick_and_add_run(&mut self, run: &mut ParticleRun, w: &Working, gravity: Vec3, dt: f64) {
        #[cfg(target_arch = "x86_64")]
        let done = lanes::kick_and_add_run(self, run, w, gravity, dt);
        #[cfg(not(target_arch = "x86_64"))]
        let done = 0;
        let h = 0.5 * dt;
        for k in done..run.len() {
            let total = forces::total_of(&run.f_now[k]);
            let (im, ii) = (run.inv_mass[k], run.inv_inertia[k]);
            integrator::kick_one(&mut run.v[k], &mut run.w[k], total, run.t_now[k], gravity, h, im, ii);
            self.add_particle(&run.step(k), w, gravity, dt);
        }
    }

    /// The sums as the lanes add to them: `[work N, T, D, external]` and `[on free, kt, kr, 0]`.
    #[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
    pub(crate) fn lanes(&self) -> ([f64; 4], [f64; 4]) {
        ([self.work[0], self.work[1], self.work[2], self.external], [self.on_free, self.kt, self.kr, 0.0])
    }

    /// The sums from their lanes ([`StepSums::lanes`]).
    #[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
    pub(crate) fn set_lanes(&mut self, [w_n, w_t, w_d, external]: [f64; 4], [on_free, kt, kr, _]: [f64; 4]) {
        (self.work, self.external, self.on_free, self.kt, self.kr) = ([w_n, w_t, w_d], external, on_free, kt, kr);
    }

    fn add(&mut self, o: &StepSums) {
        for k in 0..MECHANISMS {
            self.work[k] += o.work[k];
        }
        self.external += o.external;
        self.on_free += o.on_free;
        self.kt += o.kt;
        self.kr += o.kr;
    }
}

/// What the ledger needs of one particle over one step.
pub struct ParticleStep<'a> {
    pub v0: Vec3,
    pub v1: Vec3,
    pub w0: Vec3,
    pub w1: Vec3,
    pub f_prev: &'a [Vec3; MECHANISMS],
    pub f_now: &'a [Vec3; MECHANISMS],
    pub t_prev: Vec3,
    pub t_now: Vec3,
    pub mass: f64,
    pub inv_mass: f64,
    pub inv_inertia: f64,
}

/// What the end of a step needs of a run of particles (every slice of one length): velocities
/// and spins at the start of the step and at its half (`v`, `w`: kicked to its end by
/// [`StepSums::kick_and_add_run`]), the forces by family and the torques at both ends, masses
/// and inverse masses and moments of inertia.
pub struct ParticleRun<'a> {
    pub v0: &'a [Vec3],
    pub v: &'a mut [Vec3],
    pub w0: &'a [Vec3],
    pub w: &'a mut [Vec3],
    pub f_prev: &'a [[Vec3; MECHANISMS]],
    pub f_now: &'a [[Vec3; MECHANISMS]],
    pub t_prev: &'a [Vec3],
    pub t_now: &'a [Vec3],
    pub mass: &'a [f64],
    pub inv_mass: &'a [f64],
    pub inv_inertia: &'a [f64],
}

impl ParticleRun<'_> {
    pub fn len(&self) -> usize {
        self.v0.len()
    }

    pub fn is_empty(&self) -> bool {
        self.v0.is_empty()
    }

    /// Particle `k` of the run.
    pub fn step(&self, k: usize) -> ParticleStep<'_> {
        ParticleStep {
            v0: self.v0[k],
            v1: self.v[k],
            w0: self.w0[k],
            w1: self.w[k],
            f_prev: &self.f_prev[k],
            f_now: &self.f_now[k],
            t_prev: self.t_prev[k],
            t_now: self.t_now[k],
            mass: self.mass[k],
            inv_mass: self.inv_mass[k],
            inv_inertia: self.inv_inertia[k],
        }
    }
}

impl Working {
    /// Whether each family did work, whether the torques did, and whether the kinetic
    /// energies are made.
    #[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
    pub(crate) fn parts(&self) -> ([bool; MECHANISMS], bool, bool) {
        (self.mechanisms, self.torques, self.kinetic)
    }
}

/// The mechanisms that did work over a step ([`Ledger::working_from`]).
#[derive(Debug, Clone, Copy)]
pub struct Working {
    /// Whether each family did work.
    mechanisms: [bool; MECHANISMS],
    torques: bool,
    /// Whether to make the kinetic energies (a step whose state is observed: a recorded one,
    /// the end of a run); without, their sums stay zero. Nothing within a run reads them.
    kinetic: bool,
}
