//! The energy ledger closes: work = Δkinetic + Δstored + dissipated booked by the laws, up to
//! the integration error, which shrinks with dt; an element that creates energy shows.

mod common;
use common::*;
use powderdamp_engine::contact::thornton_yin::SpringRescale;
use powderdamp_engine::contact::{ContactModel, Hysteresis, Separation};
use powderdamp_engine::ledger::Ledger;
use powderdamp_engine::Material;

/// Residual and its parts relative to the initial kinetic energy after a collision.
fn collision_residual(model: ContactModel, dt: f64, v: f64, angle: f64) -> (f64, Ledger) {
    let th = angle.to_radians();
    let mut sys = pair(Material::default(), model, dt, v * th.cos(), v * th.sin(), 120e-9);
    collide(&mut sys, (3e-6 / dt) as u64);
    (sys.ledger.residual() / sys.ledger.initial_kinetic, sys.ledger)
}

#[test]
fn energy_ledger_closes_over_an_adhesive_oblique_collision_to_its_integration_error() {
    let dt = 1e-10;
    for mode in [Hysteresis::Switch, Hysteresis::Pinned] {
        for separation in [Separation::AlphaF, Separation::PullOffForce] {
            for (v, angle) in [(0.22f64, 30f64), (1.0, 60.0)] {
                let model = ContactModel { hysteresis: mode, separation, ..Default::default() };
                let (res, l) = collision_residual(model, dt, v, angle);
                assert!(l.dissipated() > 0.0);
                assert!(l.dissipated_friction > 0.0, "{mode:?}: friction must act at {angle} deg");
                // Losses are booked by the laws: the residual is the integration error (first
                // order: the force jumps at formation and rupture, and the sliding cap).
                assert!(res.abs() < 3e-4, "{mode:?} {separation:?} V = {v}: residual {res}");
                // The bookkeeping itself (work on the free particles = their ΔKE) is exact.
                assert!(l.kinetic_identity_error().abs() < 1e-9 * l.initial_kinetic);
            }
        }
    }
}

#[test]
fn collision_residual_is_below_1e_4_at_0_1_ns_and_shrinks_with_the_time_step() {
    for mode in [Hysteresis::Switch, Hysteresis::Pinned] {
        let model = ContactModel { hysteresis: mode, ..Default::default() };
        let r: Vec<f64> =
            [2e-10, 1e-10, 5e-11].iter().map(|&dt| collision_residual(model, dt, 1.0, 0.0).0.abs()).collect();
        assert!(r[1] <= 1e-4, "{mode:?}: residual {} at 0.1 ns", r[1]);
        assert!(r[1] < 0.8 * r[0] && r[2] < 0.8 * r[1], "{mode:?}: residuals {r:?} do not shrink with dt");
    }
    // Without adhesion nothing jumps: second order.
    let r: Vec<f64> =
        [2e-10, 1e-10].iter().map(|&dt| collision_residual(no_adhesion_model(), dt, 0.22, 0.0).0.abs()).collect();
    assert!(r[1] < 0.35 * r[0] && r[1] < 1e-9, "Hertz residuals {r:?}");
}

#[test]
fn a_spring_that_keeps_its_force_while_the_contact_shrinks_shows_in_the_residual() {
    // The broken element: keep_force stores more energy than the spring can hold.
    let passive = ContactModel::default();
    let broken = ContactModel { spring_rescale: SpringRescale::KeepForce, ..Default::default() };
    for mode in [Hysteresis::Switch, Hysteresis::Pinned] {
        let (good, gl) = collision_residual(ContactModel { hysteresis: mode, ..passive }, 1e-10, 0.22, 30.0);
        let (bad, bl) = collision_residual(ContactModel { hysteresis: mode, ..broken }, 1e-10, 0.22, 30.0);
        assert!(good.abs() < 1e-4, "{mode:?}: passive residual {good}");
        assert!(bad.abs() > 1e-3 && bad.abs() > 20.0 * good.abs(), "{mode:?}: keep_force residual {bad}");
        // It is the tangential account that fails to close.
        let t = bl.residual_tangential() / bl.initial_kinetic;
        assert!((t - bad).abs() < 0.05 * bad.abs(), "{mode:?}: tangential residual {t} of {bad}");
        assert!(gl.dissipated_friction > 0.0 && bl.dissipated_friction > 0.0);
    }
}

#[test]
fn friction_never_dissipates_negative_energy_in_any_step() {
    for mode in [Hysteresis::Switch, Hysteresis::Pinned] {
        let model = ContactModel { hysteresis: mode, ..Default::default() };
        let th = 45f64.to_radians();
        let mut sys = pair(Material::default(), model, 1e-10, 0.5 * th.cos(), 0.5 * th.sin(), 120e-9);
        let mut last = 0.0;
        for _ in 0..20_000 {
            sys.step();
            let f = sys.ledger.dissipated_friction;
            assert!(f >= last, "{mode:?}: friction loss fell from {last} to {f}");
            last = f;
        }
        assert!(last > 0.0);
    }
}

#[test]
fn elastic_collision_dissipates_nothing_and_its_residual_is_the_verlet_error() {
    let mut sys = pair(Material::default(), no_adhesion_model(), 1e-10, 0.22, 0.0, 1e-9);
    collide(&mut sys, 1_000_000);
    let l = sys.ledger;
    assert!(l.dissipated() < 1e-12 * l.initial_kinetic, "{l:?}");
    assert!(l.residual().abs() < 1e-9 * l.initial_kinetic, "{}", l.residual() / l.initial_kinetic);
}

#[test]
fn pinned_hysteresis_never_dissipates_negative_energy() {
    let model = ContactModel { hysteresis: Hysteresis::Pinned, ..Default::default() };
    let mut sys = pair(Material::default(), model, 1e-10, 0.22, 0.0, 1e-9);
    let mut last = 0.0;
    for _ in 0..40_000 {
        sys.step();
        let l = sys.ledger;
        let d = l.dissipated_hysteresis + l.dissipated_formation + l.dissipated_rupture;
        assert!(d >= last, "dissipation decreased: {last} -> {d}");
        last = d;
    }
    assert!(last > 0.0);
}

/// A free sphere squeezed between a fixed wall sphere and a sinusoidally driven one, under
/// gravity: every external account (moving group, gravity) must be booked.
#[test]
fn energy_ledger_closes_with_a_sinusoidally_driven_wall_and_gravity() {
    use powderdamp_engine::system::{ParticleInput, SystemConfig};
    use powderdamp_engine::{Motion, System};
    let r = 40e-6;
    let config = SystemConfig {
        gravity: [0.0, -9.81e3, 0.0],
        groups: vec![Motion::Fixed, Motion::Sinusoid { axis: 1, amplitude: 30e-9, frequency: 2e5, start: 0.0 }],
        ..Default::default()
    };
    let input = ParticleInput {
        position: vec![[0.0, 0.0, 0.0], [1e-6, 2.0 * r - 5e-9, 0.0], [0.0, 4.0 * r - 10e-9, 0.0]],
        velocity: vec![[0.0; 3]; 3],
        omega: vec![[0.0; 3]; 3],
        radius: vec![r; 3],
        material: vec![0; 3],
        group: vec![Some(0), None, Some(1)],
    };
    let mut s = System::new(config, input).unwrap();
    let mut work_scale: f64 = 0.0;
    for _ in 0..20_000 {
        s.step();
        work_scale = work_scale.max(s.ledger.work_external.abs());
    }
    let l = s.ledger;
    assert!(work_scale > 0.0 && l.dissipated() > 0.0);
    assert!(l.kinetic_identity_error().abs() < 1e-9 * work_scale, "{}", l.kinetic_identity_error());
    assert!(l.residual().abs() < 1e-3 * work_scale, "residual {} of {}", l.residual(), work_scale);
}

#[test]
fn a_free_sphere_falls_as_half_g_t_squared_and_its_energy_comes_from_gravity() {
    use powderdamp_engine::system::{ParticleInput, SystemConfig};
    use powderdamp_engine::System;
    let g = -9.81;
    let config = SystemConfig { gravity: [0.0, g, 0.0], dt: 1e-6, ..Default::default() };
    let input = ParticleInput {
        position: vec![[0.0; 3]],
        velocity: vec![[0.0; 3]],
        omega: vec![[0.0; 3]],
        radius: vec![40e-6],
        material: vec![0],
        group: vec![None],
    };
    let mut s = System::new(config, input).unwrap();
    for _ in 0..1000 {
        s.step();
    }
    let t = s.time;
    let y = s.particles.position[0][1];
    assert!((y / (0.5 * g * t * t) - 1.0).abs() < 1e-12, "{y}");
    let l = s.ledger;
    assert!((l.work_external / l.kinetic() - 1.0).abs() < 1e-12);
}
