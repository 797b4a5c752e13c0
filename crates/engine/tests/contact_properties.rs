//! Property tests of the contact laws (proptest): for any finite material, sizes, model and
//! path of approaches and slips, every output is finite; the law is symmetric under exchange
//! of the pair; the JKR force is continuous along a branch; and a closed loop in pinned mode
//! never creates energy.

use powderdamp_engine::contact::thornton_yin::SpringRescale;
use powderdamp_engine::contact::{
    self, ContactModel, HamakerForm, Hysteresis, NormalLaw, PairConstants, PairGeometry, PairState, Separation,
    TangentialLaw,
};
use powderdamp_engine::material::{Material, MaterialPair};
use proptest::prelude::*;

fn constants(young: f64, poisson: f64, gamma_a: f64, ratio: f64, friction: f64, r1: f64, r2: f64) -> PairConstants {
    let m = Material {
        young,
        shear: young / (2.0 * (1.0 + poisson)),
        poisson,
        gamma_a,
        gamma_r: gamma_a * ratio,
        friction,
        ..Default::default()
    };
    let pair = MaterialPair::mix(&m, &m);
    let mass = |r: f64| 2700.0 * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    PairConstants::new(&pair, r1, r2, 1.0 / mass(r1), 1.0 / mass(r2))
}

fn model(normal: bool, pinned: bool, pull_off: bool, hamaker: u8, rescale: bool, damping: f64) -> ContactModel {
    ContactModel {
        normal: if normal { NormalLaw::Jkr } else { NormalLaw::Hertz },
        hysteresis: if pinned { Hysteresis::Pinned } else { Hysteresis::Switch },
        separation: if pull_off { Separation::PullOffForce } else { Separation::AlphaF },
        hamaker: [HamakerForm::Paper, HamakerForm::Derjaguin, HamakerForm::Off][hamaker as usize % 3],
        tangential: TangentialLaw::ThorntonYin,
        spring_rescale: if rescale { SpringRescale::KeepForce } else { SpringRescale::Passive },
        damping_ratio: damping,
        ..Default::default()
    }
}

fn geometry(alpha: f64, slip: [f64; 3], v_n: f64, dt: f64) -> PairGeometry {
    PairGeometry { n: [1.0, 0.0, 0.0], alpha, slip: [0.0, slip[1], slip[2]], v_n, dt }
}

fn finite(f: &contact::PairForces) -> bool {
    let l = &f.losses;
    [f.p_contact, f.p_hamaker, f.p_damping, f.a, f.energy_normal, f.energy_hamaker, f.energy_tangential]
        .iter()
        .chain(f.tangential.iter())
        .chain([l.hysteresis, l.formation, l.rupture, l.friction, l.damping].iter())
        .all(|x| x.is_finite())
}

prop_compose! {
    fn any_pair()(young_exp in 3.0..15.0f64, poisson in -0.99..0.499f64, gamma_a in prop_oneof![Just(0.0), 1e-6..1e3f64], ratio in 1.0..100.0f64,
                  friction in 0.0..2.0f64, r1_exp in -9.0..-1.0f64, r2_exp in -9.0..-1.0f64) -> PairConstants {
        constants(10f64.powf(young_exp), poisson, gamma_a, ratio, friction, 10f64.powf(r1_exp), 10f64.powf(r2_exp))
    }
}

prop_compose! {
    fn any_model()(normal in any::<bool>(), pinned in any::<bool>(), pull_off in any::<bool>(), hamaker in 0u8..3,
                   rescale in any::<bool>(), damping in 0.0..1.0f64) -> ContactModel {
        model(normal, pinned, pull_off, hamaker, rescale, damping)
    }
}

/// A path of approaches as fractions of a scale (α_f(Γr) or, without adhesion, 1e-3 R*).
fn path() -> impl Strategy<Value = Vec<(f64, [f64; 3], f64)>> {
    prop::collection::vec((-3.0..40.0f64, prop::array::uniform3(-1.0..1.0f64), -1.0..1.0f64), 1..40)
}

fn scale(c: &PairConstants) -> f64 {
    if c.alpha_f_r > 0.0 {
        c.alpha_f_r
    } else {
        1e-3 * c.r_star
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    #[test]
    fn every_output_is_finite_for_any_finite_geometry(c in any_pair(), m in any_model(), steps in path()) {
        let c = m.effective(&c);
        let s0 = scale(&c);
        let mut s = PairState::default();
        for (x, slip, v) in steps {
            let f = contact::interact(&m, &c, &geometry(x * s0, [0.0, slip[1] * s0, slip[2] * s0], v, 1e-9), &mut s);
            prop_assert!(finite(&f), "{f:?}");
            prop_assert!(f.a >= 0.0);
        }
    }

    #[test]
    fn the_law_is_symmetric_under_exchange_of_the_pair(c in any_pair(), m in any_model(), steps in path()) {
        // Seen from the other particle the normal flips and so does the slip: the normal force
        // and every energy are the same, the tangential force is opposite.
        let c = m.effective(&c);
        let s0 = scale(&c);
        let (mut a, mut b) = (PairState::default(), PairState::default());
        for (x, slip, v) in steps {
            let slip = [0.0, slip[1] * s0, slip[2] * s0];
            let ga = geometry(x * s0, slip, v, 1e-9);
            let gb = PairGeometry { n: [-1.0, 0.0, 0.0], slip: [0.0, -slip[1], -slip[2]], ..ga };
            let fa = contact::interact(&m, &c, &ga, &mut a);
            let fb = contact::interact(&m, &c, &gb, &mut b);
            prop_assert_eq!(fa.p_contact, fb.p_contact);
            prop_assert_eq!(fa.energy_tangential, fb.energy_tangential);
            prop_assert_eq!(fa.losses, fb.losses);
            for k in 0..3 {
                prop_assert_eq!(fa.tangential[k], -fb.tangential[k]);
            }
        }
    }

    #[test]
    fn the_jkr_force_is_continuous_along_a_branch(c in any_pair(), x in 0.01..30.0f64) {
        // One Γ (no hysteresis): the force is the JKR curve, Lipschitz on the branch.
        prop_assume!(c.gamma_a > 0.0);
        let one = PairConstants::new(
            &MaterialPair { e_star: c.e_star, g_star: c.g_star, gamma_a: c.gamma_a, gamma_r: c.gamma_a, friction: 0.0 },
            2.0 * c.r_star, 2.0 * c.r_star, 1.0, 1.0,
        );
        let m = ContactModel { hamaker: HamakerForm::Off, tangential: TangentialLaw::Off, ..Default::default() };
        let s0 = one.alpha_f_a;
        let force = |alpha: f64| {
            let mut s = PairState::default();
            contact::interact(&m, &one, &geometry(0.0, [0.0; 3], 0.0, 0.0), &mut s);
            contact::interact(&m, &one, &geometry(alpha, [0.0; 3], 0.0, 0.0), &mut s).p_contact
        };
        let (a, h) = (x * s0, 1e-6 * s0);
        let (f0, f1) = (force(a), force(a + h));
        // |dP/dα| on the JKR curve is below 2E*a ≤ 2E* sqrt(R*(α + α_f)) · 2 near pull-off.
        let bound = 4.0 * one.e_star * (one.r_star * (a + 2.0 * s0)).sqrt() * h;
        prop_assert!((f1 - f0).abs() <= bound, "jump {} over {h} m (bound {bound})", f1 - f0);
    }

    #[test]
    fn a_closed_loop_in_pinned_mode_never_creates_energy(c in any_pair(), turns in prop::collection::vec(0.0..30.0f64, 2..8)) {
        // In contact from α = 0 through turning points and back to 0: the work done on the pair,
        // ∮P dα, is the energy it took, never negative.
        prop_assume!(c.gamma_a > 0.0);
        let m = ContactModel { hysteresis: Hysteresis::Pinned, hamaker: HamakerForm::Off, tangential: TangentialLaw::Off, ..Default::default() };
        let s0 = c.alpha_f_r;
        let mut s = PairState::default();
        let mut points = vec![0.0];
        points.extend(turns.iter().map(|t| t * s0));
        points.push(0.0);
        let mut work = 0.0;
        let mut prev = (0.0, contact::interact(&m, &c, &geometry(0.0, [0.0; 3], 0.0, 0.0), &mut s).p_contact);
        for w in points.windows(2) {
            for k in 1..=400 {
                let alpha = w[0] + (w[1] - w[0]) * k as f64 / 400.0;
                let p = contact::interact(&m, &c, &geometry(alpha, [0.0; 3], 0.0, 0.0), &mut s).p_contact;
                work += 0.5 * (p + prev.1) * (alpha - prev.0);
                prev = (alpha, p);
            }
        }
        let scale = c.pc_r * s0;
        prop_assert!(work >= -1e-6 * scale, "loop created {} J (scale {scale} J)", -work);
    }
}
