//! Tangential force with adhesion: Thornton & Yin (paper eqs. 8–13; physics.md §4).
//!
//! - Peeling stage: Mindlin no-slip `T = 8G*aδ`, with the contact radius reduced by the
//!   tangential load (Savkoor–Briggs)
//!   `a³ = (3R*/(4E*)) [P + 2Pc + sqrt(4PPc + 4Pc² − T²E*/(4G*))]`, evaluated with the previous
//!   step's T. At T = 0 this is the JKR radius, so it is computed from the contact's actual
//!   radius `a_n` (the normal law's): `a³ = a_n³ − (3R*/(4E*))(√D − √(D − T²E*/(4G*)))`,
//!   `D = 4PPc + 4Pc²`, with the Pc that belongs to `a_n`.
//! - Peeling completes when |T| reaches `T_c = 4 sqrt((PPc + Pc²) G*/E*)` (where that square
//!   root vanishes); afterwards `a³ = 3R*(P + 2Pc)/(4E*) = a_n³ − (3R*/(4E*))√D`.
//! - Sliding limit `T_s = μ(P + 2Pc)` for P ≥ −0.3Pc, and
//!   `T_s = μP'(1 − (P' − P)/(3P'))^(3/2)`, `P' = P + 2Pc + 2sqrt(PPc + Pc²)`, below.
//!   |T| is capped at T_s in every stage; on sliding δ is rescaled so T stays on the limit.
//! - δ is kept in the current tangent plane (rotated, magnitude kept, as the normal turns).
//! - When the stiffness radius changes, δ follows [`SpringRescale`]: `Passive` (default,
//!   physics.md §4; Thornton et al. 2013 eq. 18, LAMMPS `mindlin_rescale/force`) keeps T when
//!   `a` grows and scales it by a/a_prev when `a` shrinks (δ kept): the spring energy
//!   T²/(16G*a) can only fall. `KeepForce` keeps T on every change (LAMMPS `mindlin/force`):
//!   when `a` shrinks that raises the spring energy without work, i.e. it creates energy.
//!
//! Losses booked (friction): the sliding force times the slip the cap removes from the step's
//! slip increment, `T_s (|T_trial| − T_s)/k`; where the limit itself has fallen below the
//! spring's force (a branch reversal, a drop of load), the whole spring energy above the limit,
//! `(T² − T_s²)/(2k)`, as the spring slips back at once; the fall of the spring energy when δ is
//! rescaled (a rise is not a loss, so an energy-creating rule shows in the ledger's residual);
//! the spring energy let go when the contact ends.
//!
//! With Pc = 0 this is Hertz–Mindlin with Coulomb sliding at μP.

use crate::vec3::{self, Vec3};

/// Per-contact tangential state.
#[derive(serde::Serialize, serde::Deserialize, Debug, Clone, Copy, PartialEq, Default)]
pub struct TangentialState {
    /// Spring displacement in the tangent plane (of j relative to i at the contact point), m.
    pub delta: Vec3,
    /// Peeling complete.
    pub peeled: bool,
    /// |T|² at the previous step, N².
    pub t_prev_sq: f64,
    /// Stiffness radius at the previous step, m.
    pub a_prev: f64,
}

impl TangentialState {
    /// Energy stored in the spring, `½·8G*a_prev·|δ|²` (= T²/(16G*a)), J.
    #[inline]
    pub fn energy(&self, g_star: f64) -> f64 {
        4.0 * g_star * self.a_prev * vec3::dot(self.delta, self.delta)
    }
}

/// Inputs of the tangential law at one contact.
#[derive(Debug, Clone, Copy)]
pub struct TangentialInput {
    /// Unit normal from i to j.
    pub n: Vec3,
    /// Displacement increment of j's contact point relative to i's over the step, m.
    pub slip: Vec3,
    /// Normal force (positive repulsive), N.
    pub p: f64,
    /// Pull-off force of the current branch, N.
    pub pc: f64,
    /// Contact radius of the normal law, m (a starting guess for the cube roots).
    pub a_normal: f64,
    pub r_star: f64,
    pub e_star: f64,
    pub g_star: f64,
    pub friction: f64,
    pub rescale: SpringRescale,
}

/// Tangential force on particle i (on j it is opposite) and the spring energy.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TangentialOutput {
    pub force: Vec3,
    pub energy: f64,
    pub sliding: bool,
    /// Energy dissipated this step (slip, rescaling), J.
    pub loss: f64,
}

/// How the spring displacement follows a change of the stiffness radius.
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
pub enum SpringRescale {
    /// Keep T on every change (LAMMPS `mindlin/force`); creates energy when `a` shrinks.
    KeepForce,
    /// Keep T when the radius grows, δ when it shrinks: never creates spring energy.
    #[default]
    Passive,
}

/// Sliding limit T_s (paper eqs. 11–13).
#[inline]
pub fn sliding_limit(p: f64, pc: f64, mu: f64) -> f64 {
    if p >= -0.3 * pc {
        mu * (p + 2.0 * pc).max(0.0)
    } else {
        let root = (p * pc + pc * pc).max(0.0).sqrt();
        let pp = p + 2.0 * pc + 2.0 * root;
        if pp <= 0.0 {
            return 0.0;
        }
        let b = (1.0 - (pp - p) / (3.0 * pp)).max(0.0);
        mu * pp * b * b.sqrt()
    }
}

/// Critical tangential force at which peeling completes, `T_c = 4 sqrt((PPc + Pc²)G*/E*)`.
#[inline]
pub fn critical_force(p: f64, pc: f64, e_star: f64, g_star: f64) -> f64 {
    4.0 * ((p * pc + pc * pc).max(0.0) * g_star / e_star).sqrt()
}

/// `4PPc + 4Pc²`, the Savkoor–Briggs discriminant at T = 0.
#[inline]
fn discriminant(p: f64, pc: f64) -> f64 {
    (4.0 * p * pc + 4.0 * pc * pc).max(0.0)
}

/// Cube of the Savkoor–Briggs contact radius under the tangential load of square `t2`, from
/// the contact radius `a_n` at T = 0; `None` once the root vanishes (peeling complete).
/// `√D − √(D − x)` is written `x/(√D + √(D − x))`, exact to rounding as x → 0.
#[inline]
fn peeling_radius_cubed(a_n: f64, p: f64, pc: f64, t2: f64, r: f64, e: f64, g: f64) -> Option<f64> {
    let d0 = discriminant(p, pc);
    let x = t2 * e / (4.0 * g);
    let d = d0 - x;
    if d < 0.0 || (pc == 0.0 && t2 > 0.0) {
        return None;
    }
    let drop = if x > 0.0 { x / (d0.sqrt() + d.sqrt()) } else { 0.0 };
    Some((a_n * a_n * a_n - 3.0 * r / (4.0 * e) * drop).max(0.0))
}

/// Savkoor–Briggs contact radius under tangential load `t`, `a³ = (3R*/(4E*))[P + 2Pc +
/// sqrt(4PPc + 4Pc² − T²E*/(4G*))]`; `None` once the root vanishes.
#[inline]
pub fn peeling_radius(p: f64, pc: f64, t: f64, r: f64, e: f64, g: f64) -> Option<f64> {
    let d = discriminant(p, pc) - t * t * e / (4.0 * g);
    if d < 0.0 || (pc == 0.0 && t > 0.0) {
        return None;
    }
    Some((3.0 * r / (4.0 * e) * (p + 2.0 * pc + d.sqrt())).max(0.0).cbrt())
}

/// Cube of the contact radius after peeling, from the radius `a_n` at T = 0:
/// `a³ = a_n³ − (3R*/(4E*))sqrt(4PPc + 4Pc²)`, which is `3R*(P + 2Pc)/(4E*)`.
#[inline]
fn peeled_radius_cubed(a_n: f64, p: f64, pc: f64, r: f64, e: f64) -> f64 {
    (a_n * a_n * a_n - 3.0 * r / (4.0 * e) * discriminant(p, pc).sqrt()).max(0.0)
}

/// Contact radius after peeling, `a³ = 3R*(P + 2Pc)/(4E*)`.
#[inline]
pub fn peeled_radius(p: f64, pc: f64, r: f64, e: f64) -> f64 {
    (3.0 * r * (p + 2.0 * pc) / (4.0 * e)).max(0.0).cbrt()
}

/// Advance the tangential state by one step and return the force on i.
///
/// Magnitudes are compared as squares, so that the common path (sticking, no cap) takes no
/// square root but the Savkoor–Briggs one and one cube root (the stiffness radius).
pub fn tangential_force(x: &TangentialInput, s: &mut TangentialState) -> TangentialOutput {
    // Keep δ in the current tangent plane, with its magnitude (and so its energy).
    // The factor back to |δ| is 1/sqrt(1 − q), q = (δ·n)²/|δ|²: for the small turns of one step
    // (q < 1e-6) its series 1 + q/2 + 3q²/8 (next term 5q³/16 < 1e-18), else from |proj|².
    let m2 = vec3::dot(s.delta, s.delta);
    let dn = vec3::dot(s.delta, x.n);
    if m2 > 0.0 && dn != 0.0 {
        let proj = vec3::axpy(s.delta, -dn, x.n);
        let q = dn * dn / m2;
        s.delta = if q < 1e-6 {
            vec3::scale(proj, 1.0 + q * (0.5 + 0.375 * q))
        } else {
            let p2 = vec3::dot(proj, proj);
            if p2 > 0.0 {
                vec3::scale(proj, (m2 / p2).sqrt())
            } else {
                vec3::ZERO
            }
        };
    }
    let (r, e, g) = (x.r_star, x.e_star, x.g_star);
    let peeling = if s.peeled { None } else { peeling_radius_cubed(x.a_normal, x.p, x.pc, s.t_prev_sq, r, e, g) };
    if peeling.is_none() {
        s.peeled = true;
    }
    let a3 = peeling.unwrap_or_else(|| peeled_radius_cubed(x.a_normal, x.p, x.pc, r, e));
    let guess = if s.a_prev > 0.0 { s.a_prev } else { x.a_normal };
    let a = super::jkr::cbrt_near(a3, guess);
    let before = s.energy(g);
    if a <= 0.0 {
        *s = TangentialState { peeled: s.peeled, ..Default::default() };
        return TangentialOutput { loss: before, ..Default::default() };
    }
    if s.a_prev > 0.0 && (a > s.a_prev || x.rescale == SpringRescale::KeepForce) {
        s.delta = vec3::scale(s.delta, s.a_prev / a);
    }
    let k = 8.0 * g * a;
    let after = 0.5 * k * vec3::dot(s.delta, s.delta);
    let mut loss = (before - after).max(0.0);
    let limit = sliding_limit(x.p, x.pc, x.friction);
    // Where the limit fell below the spring's force (a branch reversal, a drop of load), the
    // spring slips back to the limit at once and all the energy above it is lost.
    let t0_sq = k * k * vec3::dot(s.delta, s.delta);
    if t0_sq > limit * limit {
        s.delta = vec3::scale(s.delta, limit / t0_sq.sqrt());
        loss += after - 0.5 * limit * limit / k;
    }
    let ts = vec3::sub(x.slip, vec3::scale(x.n, vec3::dot(x.slip, x.n)));
    s.delta = vec3::add(s.delta, ts);
    let mut force = vec3::scale(s.delta, k);
    let mut t_sq = vec3::dot(force, force);
    let sliding = t_sq > limit * limit;
    if sliding {
        let t = t_sq.sqrt();
        loss += limit * (t - limit) / k;
        let f = limit / t;
        force = vec3::scale(force, f);
        s.delta = vec3::scale(s.delta, f);
        t_sq = limit * limit;
    }
    if !s.peeled {
        let tc = critical_force(x.p, x.pc, e, g);
        if t_sq >= tc * tc {
            s.peeled = true;
        }
    }
    s.t_prev_sq = t_sq;
    s.a_prev = a;
    TangentialOutput { force, energy: 0.5 * k * vec3::dot(s.delta, s.delta), sliding, loss }
}

#[cfg(test)]
mod tests {
    use super::*;

    const R: f64 = 20e-6;
    const E: f64 = 3.868_862_1e10;
    const G: f64 = 7.760_479e9;

    fn pc() -> f64 {
        3.0 * std::f64::consts::PI * 0.32 * R
    }

    /// Input along normal y with the given load, pull-off force, slip and friction.
    fn input(p: f64, pc: f64, slip: Vec3, friction: f64, rescale: SpringRescale) -> TangentialInput {
        TangentialInput {
            n: [0.0, 1.0, 0.0],
            slip,
            p,
            pc,
            a_normal: peeling_radius(p, pc, 0.0, R, E, G).unwrap(),
            r_star: R,
            e_star: E,
            g_star: G,
            friction,
            rescale,
        }
    }

    #[test]
    fn savkoor_briggs_radius_at_zero_tangential_load_is_the_jkr_radius() {
        let w = 0.64;
        let alpha = 3e-9;
        let a = super::super::jkr::stable_radius(alpha, R, E, w, f64::NAN).unwrap();
        let p = super::super::jkr::force_of_radius(a, R, E, w);
        let b = peeling_radius(p, pc(), 0.0, R, E, G).unwrap();
        assert!((b / a - 1.0).abs() < 1e-9);
    }

    #[test]
    fn peeling_root_vanishes_at_the_critical_force() {
        let p = 0.5 * pc();
        let tc = critical_force(p, pc(), E, G);
        assert!(peeling_radius(p, pc(), tc * (1.0 - 1e-9), R, E, G).is_some());
        assert!(peeling_radius(p, pc(), tc * (1.0 + 1e-9), R, E, G).is_none());
        let a_peeled = peeled_radius(p, pc(), R, E);
        let a_at_tc = peeling_radius(p, pc(), tc * (1.0 - 1e-12), R, E, G).unwrap();
        assert!((a_at_tc / a_peeled - 1.0).abs() < 1e-4);
    }

    #[test]
    fn sliding_limit_is_mu_p_plus_2pc_above_minus_0_3_pc() {
        assert!((sliding_limit(0.4 * pc(), pc(), 0.3) - 0.3 * 2.4 * pc()).abs() < 1e-15);
        // Below −0.3Pc the second form; it stays within 1% of the first at the junction.
        let lo = sliding_limit(-0.3 * pc() - 1e-18, pc(), 0.3);
        let hi = sliding_limit(-0.3 * pc(), pc(), 0.3);
        assert!(((lo - hi) / hi).abs() < 0.01, "{lo} {hi}");
        assert_eq!(sliding_limit(1.0, 0.0, 0.0), 0.0);
    }

    #[test]
    fn tangential_force_is_mindlin_stiffness_times_displacement_before_sliding() {
        let p = 2.0 * pc();
        let x = input(p, pc(), [1e-12, 0.0, 0.0], 0.3, SpringRescale::KeepForce);
        let mut s = TangentialState::default();
        let out = tangential_force(&x, &mut s);
        let a = peeling_radius(p, pc(), 0.0, R, E, G).unwrap();
        assert!((out.force[0] / (8.0 * G * a * 1e-12) - 1.0).abs() < 1e-12);
        assert!(!out.sliding);
        assert_eq!(out.force[1], 0.0);
    }

    #[test]
    fn sliding_caps_the_force_at_the_limit_and_rescales_the_spring() {
        let p = 2.0 * pc();
        let x = input(p, pc(), [0.0, 0.0, 1e-6], 0.3, SpringRescale::KeepForce);
        let mut s = TangentialState::default();
        let out = tangential_force(&x, &mut s);
        let limit = sliding_limit(p, pc(), 0.3);
        assert!(out.sliding);
        assert!((vec3::norm(out.force) / limit - 1.0).abs() < 1e-12);
        assert!(out.force[2] > 0.0);
        // The stored spring then carries exactly the limit force.
        let k = 8.0 * G * s.a_prev;
        assert!((vec3::norm(s.delta) * k / limit - 1.0).abs() < 1e-12);
    }

    /// Net work done on the spring over a cycle: load tangentially at a large radius, shrink
    /// the radius, unload by the same displacement, restore the radius. Work is Σ T·slip.
    fn cycle_work(rescale: SpringRescale) -> f64 {
        let mut s = TangentialState::default();
        let step = |p: f64, slip: f64, s: &mut TangentialState| {
            tangential_force(&input(p, 0.0, [slip, 0.0, 0.0], 10.0, rescale), s).force[0] * slip
        };
        // Without adhesion the radius goes as P^(1/3): halve it by dividing P by 8.
        let (hi, lo) = (4.0 * pc(), 0.5 * pc());
        let mut work = 0.0;
        for _ in 0..100 {
            work += step(hi, 1e-11, &mut s);
        }
        step(lo, 0.0, &mut s);
        for _ in 0..100 {
            work += step(lo, -1e-11, &mut s);
        }
        step(hi, 0.0, &mut s);
        work
    }

    #[test]
    fn passive_spring_rescaling_never_returns_more_work_than_it_received() {
        // Net work done on the spring over the cycle (energy put in minus energy got back).
        assert!(cycle_work(SpringRescale::Passive) > 0.0);
        // Keeping the force while the radius shrinks gives back more than was put in.
        assert!(cycle_work(SpringRescale::KeepForce) < 0.0);
    }

    #[test]
    fn spring_is_rotated_into_the_new_tangent_plane_keeping_its_magnitude() {
        let mut s = TangentialState { delta: [1e-10, 0.0, 0.0], peeled: true, t_prev_sq: 0.0, a_prev: 0.0 };
        let c = std::f64::consts::FRAC_1_SQRT_2;
        let x = TangentialInput {
            n: [c, c, 0.0],
            slip: [0.0; 3],
            p: pc(),
            pc: 0.0,
            a_normal: peeling_radius(pc(), 0.0, 0.0, R, E, G).unwrap(),
            r_star: R,
            e_star: E,
            g_star: G,
            friction: 1e9,
            rescale: SpringRescale::KeepForce,
        };
        tangential_force(&x, &mut s);
        assert!(vec3::dot(s.delta, x.n).abs() < 1e-25);
        assert!((vec3::norm(s.delta) / 1e-10 - 1.0).abs() < 1e-12);
    }
}
