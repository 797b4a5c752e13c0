//! Single-Γ JKR collisions against the exact cycle energy 0.935503 Pc α_f.

mod common;
use common::*;
use powderdamp_engine::contact::{ContactModel, HamakerForm, Hysteresis};
use powderdamp_engine::Material;

const CYCLE: f64 = 0.935503;

fn single_gamma(hysteresis: Hysteresis) -> (Material, ContactModel) {
    let m = Material { gamma_a: 0.32, gamma_r: 0.32, ..Default::default() };
    (m, ContactModel { hamaker: HamakerForm::Off, hysteresis, ..Default::default() })
}

fn sticking_velocity(m: Material, model: ContactModel) -> f64 {
    let sys = pair(m, model, 1e-10, 0.1, 0.0, 1e-10);
    let c = sys.pair_constants(0, 1);
    (2.0 * CYCLE * c.pc_a * c.alpha_f_a / c.m_star).sqrt()
}

#[test]
fn jkr_pair_sticks_below_and_rebounds_above_the_sticking_velocity() {
    for mode in [Hysteresis::Switch, Hysteresis::Pinned] {
        let (m, model) = single_gamma(mode);
        let vs = sticking_velocity(m, model);
        for (factor, should_stick) in [(0.995, true), (1.005, false)] {
            let mut sys = pair(m, model, 1e-10, factor * vs, 0.0, 1e-10);
            let out = collide(&mut sys, 400_000);
            assert_eq!(out.stuck, should_stick, "{mode:?} at {factor} V_s = {} m/s", factor * vs);
        }
    }
}

#[test]
fn jkr_restitution_follows_sqrt_one_minus_vs_over_v_squared() {
    let (m, model) = single_gamma(Hysteresis::Switch);
    let vs = sticking_velocity(m, model);
    for v in [1.5 * vs, 3.0 * vs, 0.22] {
        let mut sys = pair(m, model, 1e-10, v, 0.0, 1e-10);
        let out = collide(&mut sys, 400_000);
        assert!(!out.stuck);
        let e = out.restitution();
        let theory = (1.0 - (vs / v).powi(2)).sqrt();
        assert!((e / theory - 1.0).abs() < 5e-3, "V = {v}: e = {e}, theory {theory}");
    }
}
