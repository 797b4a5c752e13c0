//! Contact laws and their composition.
//!
//! Each law is a pure function in its own module: [`jkr`] (normal JKR curve), [`hysteresis`]
//! (contact life and Γa/Γr branches), [`hamaker`] (attraction before contact),
//! [`thornton_yin`] (adhesive friction), [`hertz_mindlin`] (the non-adhesive limit) and
//! [`damping`] (optional viscous damping). [`ContactModel`] holds the slots as enums and
//! [`interact`] evaluates one pair: the normal law's outputs (force, contact radius, effective
//! Pc) are the tangential law's inputs.

pub mod constants;
pub mod damping;
pub mod hamaker;
pub mod hertz_mindlin;
pub mod hysteresis;
pub mod jkr;
pub mod lanes;
pub mod thornton_yin;

use crate::error::{require_non_negative, require_positive, EngineError};
use crate::vec3::Vec3;
pub use constants::PairConstants;
use hysteresis::{Event, NormalOutput, NormalState};
use thornton_yin::{SpringRescale, TangentialInput, TangentialState};

/// Normal law.
#[derive(
    serde::Serialize,
    serde::Deserialize,
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Default,
    strum::EnumString,
    strum::IntoStaticStr,
    strum::VariantNames,
)]
#[strum(serialize_all = "snake_case")]
pub enum NormalLaw {
    /// JKR with adhesion hysteresis (the paper's model).
    #[default]
    Jkr,
    /// Hertz without adhesion (Γa = Γr = 0 whatever the materials say).
    Hertz,
}

/// How Γa and Γr are combined (physics.md §2).
#[derive(
    serde::Serialize,
    serde::Deserialize,
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Default,
    strum::EnumString,
    strum::IntoStaticStr,
    strum::VariantNames,
)]
#[strum(serialize_all = "snake_case")]
pub enum Hysteresis {
    /// Paper mode: Γa while dα/dt > 0, Γr while dα/dt < 0; the force jumps at reversals.
    #[default]
    Switch,
    /// Improved mode: the contact radius is pinned between the two JKR curves.
    Pinned,
}

/// When an existing contact breaks.
#[derive(
    serde::Serialize,
    serde::Deserialize,
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Default,
    strum::EnumString,
    strum::IntoStaticStr,
    strum::VariantNames,
)]
#[strum(serialize_all = "snake_case")]
pub enum Separation {
    /// Below −α_f(Γr) (Thornton's rule, the paper's).
    #[default]
    AlphaF,
    /// Where the receding force reaches −Pc(Γr), as LAMMPS does.
    PullOffForce,
}

/// Form of the Hamaker attraction before contact.
#[derive(
    serde::Serialize,
    serde::Deserialize,
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Default,
    strum::EnumString,
    strum::IntoStaticStr,
    strum::VariantNames,
)]
#[strum(serialize_all = "snake_case")]
pub enum HamakerForm {
    Off,
    /// `F = −AR*/(12z²)`, the paper's.
    #[default]
    Paper,
    /// `F = −AR*/(6z²)`, Derjaguin's sphere–sphere form.
    Derjaguin,
}

/// Tangential law.
#[derive(
    serde::Serialize,
    serde::Deserialize,
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Default,
    strum::EnumString,
    strum::IntoStaticStr,
    strum::VariantNames,
)]
#[strum(serialize_all = "snake_case")]
pub enum TangentialLaw {
    #[default]
    ThorntonYin,
    /// No tangential force.
    Off,
}

/// Default switch-mode dead band, as a fraction of α_f(Γr) (docs/decisions.md).
pub const DEFAULT_REVERSAL_BAND: f64 = 0.005;

/// The composed contact model. Every field documents its unit and default.
#[derive(serde::Serialize, serde::Deserialize, Debug, Clone, Copy, PartialEq)]
pub struct ContactModel {
    /// Normal law (default JKR).
    pub normal: NormalLaw,
    /// Hysteresis reading (default `Switch`, the paper's).
    pub hysteresis: Hysteresis,
    /// Separation rule (default `AlphaF`).
    pub separation: Separation,
    /// Hamaker form (default `Paper`).
    pub hamaker: HamakerForm,
    /// Gap cap of the Hamaker force z0, m (default 0.165e-9). Also sets A = 24π z0² Γa.
    pub hamaker_z0: f64,
    /// Range beyond which the Hamaker force is cut off, m (default 100e-9).
    pub hamaker_range: f64,
    /// Tangential law (default Thornton–Yin).
    pub tangential: TangentialLaw,
    /// How the tangential spring follows a change of contact radius (default `Passive`,
    /// physics.md §4: never creates spring energy; `KeepForce` is LAMMPS's `mindlin/force`).
    pub spring_rescale: SpringRescale,
    /// Switch-mode dead band: a branch reverses once α has moved this fraction of α_f(Γr)
    /// past the last turning point, dimensionless (default 0.005; 0 reverses at every turn).
    pub reversal_band: f64,
    /// Viscous normal damping ratio β, dimensionless (default 0: off).
    pub damping_ratio: f64,
}

impl Default for ContactModel {
    fn default() -> Self {
        ContactModel {
            normal: NormalLaw::Jkr,
            hysteresis: Hysteresis::Switch,
            separation: Separation::AlphaF,
            hamaker: HamakerForm::Paper,
            hamaker_z0: hamaker::DEFAULT_Z0,
            hamaker_range: hamaker::DEFAULT_RANGE,
            tangential: TangentialLaw::ThorntonYin,
            spring_rescale: SpringRescale::Passive,
            reversal_band: DEFAULT_REVERSAL_BAND,
            damping_ratio: 0.0,
        }
    }
}

impl ContactModel {
    pub fn validate(&self) -> Result<(), EngineError> {
        require_positive("model.hamaker_z0", self.hamaker_z0)?;
        require_positive("model.hamaker_range", self.hamaker_range)?;
        if self.hamaker_range <= self.hamaker_z0 {
            return Err(EngineError::invalid(
                "model.hamaker_range",
                format!("must exceed hamaker_z0 ({} m), got {} m", self.hamaker_z0, self.hamaker_range),
            ));
        }
        require_non_negative("model.damping_ratio", self.damping_ratio)?;
        require_non_negative("model.reversal_band", self.reversal_band)?;
        if self.reversal_band >= 1.0 {
            return Err(EngineError::invalid(
                "model.reversal_band",
                format!("must be below 1 (a fraction of α_f(Γr)), got {}", self.reversal_band),
            ));
        }
        Ok(())
    }

    /// The pair constants as this model sees them (Hertz drops adhesion).
    pub fn effective(&self, c: &PairConstants) -> PairConstants {
        match self.normal {
            NormalLaw::Jkr => *c,
            NormalLaw::Hertz => PairConstants {
                gamma_a: 0.0,
                gamma_r: 0.0,
                pc_a: 0.0,
                pc_r: 0.0,
                alpha_f_a: 0.0,
                alpha_f_r: 0.0,
                curve_a: jkr::JkrCurve::new(c.r_star, c.e_star, 0.0),
                curve_r: jkr::JkrCurve::new(c.r_star, c.e_star, 0.0),
                ..*c
            },
        }
    }

    /// How far beyond touching (gap, m) a pair with these constants can still interact.
    pub fn reach(&self, c: &PairConstants) -> f64 {
        let c = self.effective(c);
        let hamaker = if self.hamaker == HamakerForm::Off || c.gamma_a == 0.0 { 0.0 } else { self.hamaker_range };
        c.alpha_f_r.max(hamaker)
    }
}

/// Per-pair state carried across steps and neighbour rebuilds.
#[derive(serde::Serialize, serde::Deserialize, Debug, Clone, Copy, PartialEq, Default)]
pub struct PairState {
    pub normal: NormalState,
    pub tangential: TangentialState,
}

/// Geometry of a pair at one instant.
#[derive(Debug, Clone, Copy, Default)]
pub struct PairGeometry {
    /// Unit normal from i to j.
    pub n: Vec3,
    /// Approach `R_i + R_j − d`, m.
    pub alpha: f64,
    /// Displacement of j's contact point relative to i's over the last step, m.
    pub slip: Vec3,
    /// Relative normal velocity, positive when separating, m/s.
    pub v_n: f64,
    /// Duration of the step that led here, s (0 at the first evaluation).
    pub dt: f64,
}

/// Energy dissipated by one pair (or summed over pairs) in one step, by mechanism, J. Each is
/// booked where it happens (module docs of [`hysteresis`], [`thornton_yin`], [`damping`]).
#[derive(serde::Serialize, serde::Deserialize, Debug, Clone, Copy, PartialEq, Default)]
pub struct Losses {
    /// Switch-mode reversal jumps and pinned-edge recession.
    pub hysteresis: f64,
    /// The jump into contact at α = 0: Hamaker energy at zero gap minus the JKR energy there.
    pub formation: f64,
    /// The jump out of contact at the break approach: JKR energy there minus Hamaker energy.
    pub rupture: f64,
    /// Frictional slip, spring rescaling and the spring energy let go when a contact breaks.
    pub friction: f64,
    /// Viscous damping.
    pub damping: f64,
}

impl Losses {
    pub fn add(&mut self, o: &Losses) {
        self.hysteresis += o.hysteresis;
        self.formation += o.formation;
        self.rupture += o.rupture;
        self.friction += o.friction;
        self.damping += o.damping;
    }
}

/// Forces of one pair: scalars along the normal (positive repulsive; the force on i is
/// `−P n`), the tangential force on i, and the stored energies.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PairForces {
    pub p_contact: f64,
    pub p_hamaker: f64,
    pub p_damping: f64,
    pub tangential: Vec3,
    pub a: f64,
    pub energy_normal: f64,
    pub energy_hamaker: f64,
    pub energy_tangential: f64,
    pub in_contact: bool,
    /// Energy this pair dissipated over the step, by mechanism.
    pub losses: Losses,
    /// Switch-mode branch reversals this step.
    pub reversals: u32,
}

/// Hamaker force and energy at gap `gap` (none when the model or Γa has none).
#[inline]
fn hamaker_at(model: &ContactModel, c: &PairConstants, gap: f64) -> (f64, f64) {
    if model.hamaker == HamakerForm::Off || c.gamma_a <= 0.0 {
        return (0.0, 0.0);
    }
    let a_h = hamaker::hamaker_constant(c.gamma_a, model.hamaker_z0);
    hamaker::hamaker(gap, a_h, c.r_star, model.hamaker_z0, model.hamaker_range, model.hamaker)
}

/// Whether a pair is apart: not in contact and not touching (`α < 0`), so that only the
/// Hamaker attraction acts on it ([`apart`]).
#[inline(always)]
pub fn is_apart(g: &PairGeometry, s: &PairState) -> bool {
    !s.normal.in_contact && g.alpha < 0.0
}

/// [`interact`] for a pair apart ([`is_apart`]): the normal law only remembers the approach
/// (`hysteresis::normal_force`), the tangential spring stays undone, and the Hamaker
/// attraction at the gap `−α` is the only force.
#[inline(always)]
pub fn apart(model: &ContactModel, c: &PairConstants, alpha: f64, s: &mut PairState) -> PairForces {
    s.normal.alpha_prev = alpha;
    s.tangential = TangentialState::default();
    let (p_hamaker, energy_hamaker) = hamaker_at(model, c, -alpha);
    PairForces { p_hamaker, energy_hamaker, ..Default::default() }
}

/// Evaluate one pair: normal law, then Hamaker (out of contact), damping and tangential law,
/// with the energy each dissipated over the step. `constants` must be as the model sees them
/// ([`ContactModel::effective`], applied once per pair when the pair table is built).
pub fn interact(model: &ContactModel, c: &PairConstants, g: &PairGeometry, s: &mut PairState) -> PairForces {
    if is_apart(g, s) {
        return apart(model, c, g.alpha, s);
    }
    let band = model.reversal_band * c.alpha_f_r;
    let normal: NormalOutput =
        hysteresis::normal_force(g.alpha, c, model.hysteresis, model.separation, band, &mut s.normal);
    let mut out = PairForces {
        p_contact: normal.p,
        a: normal.a,
        energy_normal: normal.energy,
        in_contact: normal.in_contact,
        reversals: normal.reversals,
        ..Default::default()
    };
    out.losses.hysteresis = normal.loss_hysteresis;
    match normal.event {
        Event::None => {}
        Event::Formed => out.losses.formation = hamaker_at(model, c, 0.0).1 - normal.event_energy,
        Event::Broke => {
            out.losses.rupture = normal.event_energy - hamaker_at(model, c, -normal.event_alpha).1;
            // The spring lets go of its energy with the contact.
            out.losses.friction = s.tangential.energy(c.g_star);
        }
    }
    if !normal.in_contact {
        s.tangential = TangentialState::default();
        (out.p_hamaker, out.energy_hamaker) = hamaker_at(model, c, -g.alpha);
        return out;
    }
    out.p_damping = damping::damping_force(model.damping_ratio, c.m_star, c.e_star, normal.a, g.v_n);
    out.losses.damping = -out.p_damping * g.v_n * g.dt;
    if model.tangential == TangentialLaw::ThorntonYin && c.friction > 0.0 {
        let x = TangentialInput {
            n: g.n,
            slip: g.slip,
            p: normal.p,
            pc: normal.pc_eff,
            a_normal: normal.a,
            r_star: c.r_star,
            e_star: c.e_star,
            g_star: c.g_star,
            friction: c.friction,
            rescale: model.spring_rescale,
        };
        let t = thornton_yin::tangential_force(&x, &mut s.tangential);
        out.tangential = t.force;
        out.energy_tangential = t.energy;
        out.losses.friction += t.loss;
    }
    out
}
