//! Normal contact with adhesion hysteresis (paper §2.3; physics.md §2 "Adhesion hysteresis" and
//! "Contact life"), and the energy each step of it dissipates.
//!
//! The paper uses Γa while the contact advances and Γr while it recedes. Two readings:
//! - [`Hysteresis::Switch`] (paper mode): the force lies on the JKR curve of Γa while the
//!   contact is loaded and of Γr while it is unloaded. The branch reverses only once α has
//!   moved a dead band `δ = reversal_band · α_f(Γr)` past the last turning point (the extreme α
//!   reached on the current branch), so a resting contact does not flip every step; inside the
//!   band the contact stays on its curve, elastically. Where the Γa curve has no root
//!   (α < −α_f(Γa)) the contact is on the Γr curve (our choice; the paper is silent).
//! - [`Hysteresis::Pinned`] (improved mode): the contact radius is state; each step
//!   `a ← clamp(a, a_JKR(α; Γa), a_JKR(α; Γr))` (lower bound 0 where the Γa curve has no root)
//!   and `P = 2E*aα − (2/3)E*a³/R*`. The force is continuous and exactly JKR when Γa = Γr.
//!
//! Contact life (Thornton's rule): a contact forms when α reaches 0 and jumps onto the Γa
//! curve; it breaks below −α_f(Γr) ([`Separation::AlphaF`], default) or, as LAMMPS does, below
//! the approach where the receding curve reaches −Pc(Γr) ([`Separation::PullOffForce`]).
//!
//! Stored energy: `U = U_el(a, α) − w_s π a²` with `w_s` the current branch's `2Γ` in switch
//! mode and `2Γa` in pinned mode.
//!
//! Losses are booked where they happen, from the contact state (never as work minus stored
//! energy), so that the ledger's residual measures the integration error:
//! - switch reversal, in the step in which α crosses `α_turn ∓ δ`: `U_old(ᾱ) − U_new(ᾱ)` at the
//!   step's mid-approach `ᾱ = (α_prev + α)/2` (clamped to where both curves exist), where the
//!   trapezoidal work of velocity Verlet places the jump, so that the jump adds no first-order
//!   error of its own (positive loading → unloading, negative back);
//! - pinned edge receding from `a` to `a' < a` along the Γr curve: `π(2Γr − 2Γa)(a² − a'²)`
//!   (the edge advances only along the Γa curve, where `∂U/∂a = 0`: no loss);
//! - formation: the law is followed from α = 0 and the event reports `U(α = 0)` on the Γa curve;
//!   breaking: the law is followed to the break approach, and the event reports `U` there
//!   (the caller adds the Hamaker energy on the other side of the jump).

use super::jkr::{self, JkrCurve};
use super::PairConstants;
use super::{Hysteresis, Separation};
use std::f64::consts::PI;

/// Which JKR curve a switch-mode contact is on.
#[derive(serde::Serialize, serde::Deserialize, Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Branch {
    /// Advancing, Γa.
    #[default]
    Loading,
    /// Receding, Γr.
    Unloading,
}

/// Per-contact normal state.
#[derive(serde::Serialize, serde::Deserialize, Debug, Clone, Copy, PartialEq, Default)]
pub struct NormalState {
    pub in_contact: bool,
    /// Contact radius, m (0 when not in contact).
    pub a: f64,
    pub branch: Branch,
    /// Approach at the previous evaluation, m.
    pub alpha_prev: f64,
    /// Switch mode: the extreme approach reached on the current branch (largest while
    /// loading, smallest while unloading), m.
    pub alpha_turn: f64,
}

/// A change of contact this evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Event {
    #[default]
    None,
    /// The contact formed (α reached 0).
    Formed,
    /// The contact broke (α fell below the break approach).
    Broke,
}

/// What the normal law returns for one pair at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct NormalOutput {
    /// Contact force, positive repulsive, N (0 when not in contact).
    pub p: f64,
    /// Contact radius, m.
    pub a: f64,
    /// Pull-off force the tangential law must use, N.
    pub pc_eff: f64,
    /// Stored normal energy, J.
    pub energy: f64,
    pub in_contact: bool,
    /// Adhesion-hysteresis loss of this step (reversal jumps, pinned-edge recession), J.
    pub loss_hysteresis: f64,
    /// Switch-mode branch reversals this step.
    pub reversals: u32,
    pub event: Event,
    /// Approach of the event: 0 when formed, the break approach when broken, m.
    pub event_alpha: f64,
    /// Stored normal energy at the event's approach, on the contact side of the jump, J.
    pub event_energy: f64,
}

/// Approach below which an existing contact breaks.
pub fn break_approach(c: &PairConstants, separation: Separation) -> f64 {
    match separation {
        Separation::AlphaF => -c.alpha_f_r,
        Separation::PullOffForce => {
            if c.gamma_r > 0.0 {
                jkr::pull_off_approach(c.r_star, c.e_star, c.w_r())
            } else {
                0.0
            }
        }
    }
}

/// Stored energy `U_el(a, α) − wπa²` of a contact of radius `a`, J.
#[inline]
fn stored(a: f64, alpha: f64, w: f64, c: &PairConstants) -> f64 {
    jkr::elastic_energy(a, alpha, c.r_star, c.e_star) - w * PI * a * a
}

/// Stored energy on a JKR curve at approach `alpha` (at most at the fold: see
/// [`at_curve`]), from the curve's root there (`None`: the fold radius), J.
fn curve_energy(curve: &JkrCurve, alpha: f64, root: Option<f64>, c: &PairConstants) -> f64 {
    let a = root.unwrap_or_else(|| jkr::fold_radius(curve.r, curve.e, curve.w));
    stored(a, alpha, curve.w, c)
}

/// The approach at which [`curve_energy`] takes a curve: α, or the fold where α is below it.
fn at_curve(curve: &JkrCurve, alpha: f64) -> f64 {
    alpha.max(curve.alpha_min())
}

/// A branch reversal's three roots from the radius `a` (one loop: [`JkrCurve::stable_radii`]):
/// the new branch's curve at α, and the loss `U(old curve) − U(new curve)` at `at`.
fn reversal(old: &JkrCurve, new: &JkrCurve, alpha: f64, at: f64, a: f64, c: &PairConstants) -> (Option<f64>, f64) {
    let (at_old, at_new) = (at_curve(old, at), at_curve(new, at));
    let [root, on_old, on_new] = JkrCurve::stable_radii([new, old, new], [alpha, at_old, at_new], [a; 3]);
    (root, curve_energy(old, at_old, on_old, c) - curve_energy(new, at_new, on_new, c))
}

/// Advance the normal state of a pair to approach `alpha` and return the force. `band` is
/// the switch-mode dead band δ, m.
pub fn normal_force(
    alpha: f64,
    c: &PairConstants,
    mode: Hysteresis,
    separation: Separation,
    band: f64,
    s: &mut NormalState,
) -> NormalOutput {
    if s.in_contact {
        let brk = break_approach(c, separation);
        if alpha >= brk {
            return advance(alpha, c, mode, band, s);
        }
        // Follow the law down to the break approach, then let go of what is stored there.
        let at = advance(brk, c, mode, band, s);
        *s = NormalState { alpha_prev: alpha, ..Default::default() };
        return NormalOutput {
            loss_hysteresis: at.loss_hysteresis,
            reversals: at.reversals,
            event: Event::Broke,
            event_alpha: brk,
            event_energy: at.energy,
            ..Default::default()
        };
    }
    if alpha < 0.0 {
        s.alpha_prev = alpha;
        return NormalOutput::default();
    }
    // Form at α = 0 on the Γa curve, then follow the law to α.
    *s = NormalState { in_contact: true, ..Default::default() };
    let at_zero = advance(0.0, c, mode, band, s);
    let out = advance(alpha, c, mode, band, s);
    NormalOutput { event: Event::Formed, event_alpha: 0.0, event_energy: at_zero.energy, ..out }
}

/// Whether a switch-mode contact in state `s` (before the step) passes the dead band `band`
/// at approach `alpha`, away from its branch: loaded, then unloaded below its turning point
/// less the band; unloaded, then reloaded above its turning point plus the band where the Γa
/// curve exists. [`advance`] reverses such a contact (and one the Γa curve no longer holds);
/// the contact lanes batch them apart (`lanes::pair_reverses`).
#[inline]
pub fn passes_band(alpha: f64, c: &PairConstants, band: f64, s: &NormalState) -> bool {
    match s.branch {
        Branch::Loading => alpha < s.alpha_turn.max(alpha) - band,
        Branch::Unloading => alpha > s.alpha_turn.min(alpha) + band && alpha >= c.curve_a.alpha_min(),
    }
}

/// Move an existing contact to approach `alpha`.
fn advance(alpha: f64, c: &PairConstants, mode: Hysteresis, band: f64, s: &mut NormalState) -> NormalOutput {
    let (r, e) = (c.r_star, c.e_star);
    let out = match mode {
        Hysteresis::Switch => {
            let mut loss = 0.0;
            let mut reversals = 0;
            let leaves = passes_band(alpha, c, band, s);
            if s.branch == Branch::Loading {
                s.alpha_turn = s.alpha_turn.max(alpha);
                let on_loading = if !leaves { c.curve_a.stable_radius(alpha, s.a) } else { None };
                match on_loading {
                    Some(a) => s.a = a,
                    None => {
                        // Unloaded past the band (or below the end of the Γa curve).
                        let at = (0.5 * (s.alpha_prev + alpha)).max(c.curve_a.alpha_min());
                        let (root, jump) = reversal(&c.curve_a, &c.curve_r, alpha, at, s.a, c);
                        loss = jump;
                        reversals = 1;
                        s.branch = Branch::Unloading;
                        s.alpha_turn = alpha;
                        s.a = root.unwrap_or(0.0);
                    }
                }
            } else {
                s.alpha_turn = s.alpha_turn.min(alpha);
                // The reversal's roots all at once (its loss unused when there is no root).
                let (root, jump) = if leaves {
                    let at = (0.5 * (s.alpha_prev + alpha)).max(c.curve_a.alpha_min());
                    reversal(&c.curve_r, &c.curve_a, alpha, at, s.a, c)
                } else {
                    (None, 0.0)
                };
                match root {
                    Some(a) => {
                        loss = jump;
                        reversals = 1;
                        s.branch = Branch::Loading;
                        s.alpha_turn = alpha;
                        s.a = a;
                    }
                    None => s.a = c.curve_r.stable_radius(alpha, s.a).unwrap_or(0.0),
                }
            }
            let (w, pc) = match s.branch {
                Branch::Loading => (c.w_a(), c.pc_a),
                Branch::Unloading => (c.w_r(), c.pc_r),
            };
            let a = s.a;
            NormalOutput {
                p: jkr::force_at_fixed_radius(a, alpha, r, e),
                a,
                pc_eff: pc,
                energy: stored(a, alpha, w, c),
                in_contact: true,
                loss_hysteresis: loss,
                reversals,
                ..Default::default()
            }
        }
        Hysteresis::Pinned => {
            let lo = c.curve_a.stable_radius(alpha, s.a).unwrap_or(0.0);
            let hi = c.curve_r.stable_radius(alpha, s.a).unwrap_or(lo);
            let a = s.a.clamp(lo, hi.max(lo));
            // The edge recedes only along the Γr curve, releasing 2Γr − 2Γa per unit area.
            let loss = if a < s.a { PI * (c.w_r() - c.w_a()) * (s.a * s.a - a * a) } else { 0.0 };
            s.a = a;
            let g = jkr::energy_release_rate(a, alpha, r, e) / 2.0;
            let gamma_eff = g.clamp(c.gamma_a, c.gamma_r);
            NormalOutput {
                p: jkr::force_at_fixed_radius(a, alpha, r, e),
                a,
                pc_eff: jkr::pull_off_force(gamma_eff, r),
                energy: stored(a, alpha, c.w_a(), c),
                in_contact: true,
                loss_hysteresis: loss,
                ..Default::default()
            }
        }
    };
    s.alpha_prev = alpha;
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::{Material, MaterialPair};

    fn constants(gamma_a: f64, gamma_r: f64) -> PairConstants {
        let m = Material { gamma_a, gamma_r, ..Default::default() };
        PairConstants::new(&MaterialPair::mix(&m, &m), 40e-6, 40e-6, 1.0, 1.0)
    }

    /// Drive α through a load–unload path and return (α, P) samples.
    fn drive(c: &PairConstants, mode: Hysteresis, path: &[f64]) -> Vec<(f64, f64, bool)> {
        let mut s = NormalState { alpha_prev: path[0], ..Default::default() };
        path.iter()
            .map(|&alpha| {
                let o = normal_force(alpha, c, mode, Separation::AlphaF, 0.0, &mut s);
                (alpha, o.p, o.in_contact)
            })
            .collect()
    }

    fn load_unload_path(c: &PairConstants, n: usize) -> Vec<f64> {
        let top = 5.0 * c.alpha_f_r;
        let bottom = -1.2 * c.alpha_f_r;
        let mut path: Vec<f64> =
            (0..n).map(|k| -0.5 * c.alpha_f_a + (top + 0.5 * c.alpha_f_a) * k as f64 / n as f64).collect();
        path.extend((0..=2 * n).map(|k| top + (bottom - top) * k as f64 / (2 * n) as f64));
        path
    }

    #[test]
    fn both_hysteresis_modes_equal_single_gamma_jkr_when_gamma_a_equals_gamma_r() {
        let c = constants(0.32, 0.32);
        let path = load_unload_path(&c, 400);
        let switch = drive(&c, Hysteresis::Switch, &path);
        let pinned = drive(&c, Hysteresis::Pinned, &path);
        for ((alpha, ps, cs), (_, pp, cp)) in switch.iter().zip(pinned.iter()) {
            assert_eq!(cs, cp, "contact state differs at alpha = {alpha}");
            if *cs {
                let a = jkr::stable_radius(*alpha, c.r_star, c.e_star, c.w_a(), f64::NAN).unwrap();
                let p = jkr::force_of_radius(a, c.r_star, c.e_star, c.w_a());
                assert!((ps - p).abs() < 1e-9 * c.pc_a, "switch at {alpha}");
                assert!((pp - p).abs() < 1e-9 * c.pc_a, "pinned at {alpha}");
            }
        }
    }

    /// Largest force change between consecutive samples while in contact.
    fn max_jump(out: &[(f64, f64, bool)]) -> f64 {
        out.windows(2).filter(|w| w[0].2 && w[1].2).map(|w| (w[1].1 - w[0].1).abs()).fold(0.0, f64::max)
    }

    #[test]
    fn pinned_force_is_continuous_in_alpha() {
        let c = constants(0.32, 3.2);
        // Continuity: the largest change per sample shrinks as the sampling is refined
        // (a jump would stay of the same size). Switch mode, in contrast, jumps by ~Pc.
        let coarse = max_jump(&drive(&c, Hysteresis::Pinned, &load_unload_path(&c, 2000)));
        let fine = max_jump(&drive(&c, Hysteresis::Pinned, &load_unload_path(&c, 32000)));
        assert!(fine < coarse / 3.0, "coarse {coarse}, fine {fine}");
        // Near the fold P varies as sqrt(α + α_f), so the finest step still moves P by ~0.5%.
        assert!(fine < 1e-2 * c.pc_r, "fine {}", fine / c.pc_r);
        let sw = max_jump(&drive(&c, Hysteresis::Switch, &load_unload_path(&c, 32000)));
        assert!(sw > 0.1 * c.pc_r);
    }

    #[test]
    fn contact_forms_at_zero_approach_on_the_loading_curve_and_breaks_at_minus_alpha_f_r() {
        let c = constants(0.32, 3.2);
        for mode in [Hysteresis::Switch, Hysteresis::Pinned] {
            let mut s = NormalState { alpha_prev: -1e-9, ..Default::default() };
            let o = normal_force(-1e-12, &c, mode, Separation::AlphaF, 0.0, &mut s);
            assert!(!o.in_contact);
            let o = normal_force(0.0, &c, mode, Separation::AlphaF, 0.0, &mut s);
            assert!(o.in_contact);
            assert!((o.p / c.pc_a + 8.0 / 9.0).abs() < 1e-9, "{mode:?}: {}", o.p / c.pc_a);
            // Load, then pull to just above and below −α_f(Γr).
            normal_force(3.0 * c.alpha_f_r, &c, mode, Separation::AlphaF, 0.0, &mut s);
            // Near the fold P − P(−α_f) ∝ sqrt(α + α_f): at 1e-10 below, within ~1e-4.
            let o = normal_force(-c.alpha_f_r * (1.0 - 1e-10), &c, mode, Separation::AlphaF, 0.0, &mut s);
            assert!(o.in_contact);
            assert!((o.p / c.pc_r + 5.0 / 9.0).abs() < 1e-4, "{mode:?}: {}", o.p / c.pc_r);
            let o = normal_force(-c.alpha_f_r * (1.0 + 1e-9), &c, mode, Separation::AlphaF, 0.0, &mut s);
            assert!(!o.in_contact);
        }
    }

    #[test]
    fn pull_off_separation_breaks_where_the_receding_force_is_minus_pc() {
        let c = constants(0.32, 3.2);
        let at = break_approach(&c, Separation::PullOffForce);
        assert!((at / c.alpha_f_r + 0.480750).abs() < 1e-6);
        let mut s = NormalState::default();
        normal_force(0.0, &c, Hysteresis::Switch, Separation::PullOffForce, 0.0, &mut s);
        normal_force(c.alpha_f_r, &c, Hysteresis::Switch, Separation::PullOffForce, 0.0, &mut s);
        let o = normal_force(at * 0.999, &c, Hysteresis::Switch, Separation::PullOffForce, 0.0, &mut s);
        assert!(o.in_contact && (o.p / c.pc_r + 1.0).abs() < 1e-4);
        let o = normal_force(at * 1.001, &c, Hysteresis::Switch, Separation::PullOffForce, 0.0, &mut s);
        assert!(!o.in_contact);
    }

    #[test]
    fn zero_adhesion_gives_hertz() {
        let c = constants(0.0, 0.0);
        for mode in [Hysteresis::Switch, Hysteresis::Pinned] {
            let mut s = NormalState::default();
            let alpha: f64 = 1e-8;
            let o = normal_force(alpha, &c, mode, Separation::AlphaF, 0.0, &mut s);
            let hertz = 4.0 / 3.0 * c.e_star * c.r_star.sqrt() * alpha.powf(1.5);
            assert!(((o.p - hertz) / hertz).abs() < 1e-13);
            let o = normal_force(-1e-15, &c, mode, Separation::AlphaF, 0.0, &mut s);
            assert!(!o.in_contact && o.p == 0.0);
        }
    }
}
