//! The energy ledger closes: work = Δkinetic + Δstored + dissipated.

mod common;
use common::*;
use powderdamp_engine::contact::{ContactModel, HamakerForm, Hysteresis, Separation};
use powderdamp_engine::Material;

#[test]
fn energy_ledger_closes_over_an_adhesive_oblique_collision() {
    let dt = 1e-10;
    for mode in [Hysteresis::Switch, Hysteresis::Pinned] {
        for separation in [Separation::AlphaF, Separation::PullOffForce] {
            for (v, angle) in [(0.22f64, 30f64), (1.0, 60.0)] {
                let model = ContactModel { hysteresis: mode, separation, ..Default::default() };
                let th = angle.to_radians();
                let mut sys = pair(Material::default(), model, dt, v * th.cos(), v * th.sin(), 120e-9);
                collide(&mut sys, 30_000);
                let l = sys.ledger;
                assert!(l.dissipated() > 0.0);
                assert!(l.dissipated_friction > 0.0, "{mode:?}: friction must act at {angle} deg");
                assert!(
                    l.residual().abs() < 1e-6 * l.initial_kinetic,
                    "{mode:?} {separation:?} V = {v}: residual {} of {}",
                    l.residual(),
                    l.initial_kinetic
                );
            }
        }
    }
}

#[test]
fn elastic_collision_dissipates_nothing_but_integration_error() {
    let mut sys = pair(Material::default(), no_adhesion_model(), 1e-10, 0.22, 0.0, 1e-9);
    collide(&mut sys, 1_000_000);
    let l = sys.ledger;
    assert!(l.dissipated().abs() < 1e-5 * l.initial_kinetic, "{}", l.dissipated() / l.initial_kinetic);
    assert!(l.residual().abs() < 1e-9 * l.initial_kinetic);
}

#[test]
fn pinned_hysteresis_never_dissipates_negative_energy() {
    // Hamaker off: its steep force near z0 has a Verlet error of its own (~1e-6 of the
    // kinetic energy here), which is not what this test is about.
    let model = ContactModel { hysteresis: Hysteresis::Pinned, hamaker: HamakerForm::Off, ..Default::default() };
    let mut sys = pair(Material::default(), model, 1e-10, 0.22, 0.0, 1e-9);
    let mut last = 0.0;
    for _ in 0..40_000 {
        sys.step();
        let l = sys.ledger;
        let d = l.dissipated_hysteresis + l.dissipated_formation + l.dissipated_rupture;
        // The booked dissipation also carries the (oscillating, bounded) Verlet energy error of
        // the elastic part, ~1e-8 of the kinetic energy per step here: allow 1e-6.
        assert!(d >= last - 1e-6 * sys.ledger.initial_kinetic, "dissipation decreased: {last} -> {d}");
        last = last.max(d);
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
        groups: vec![Motion::Fixed, Motion::Sinusoid { axis: 1, amplitude: 30e-9, frequency: 2e5 }],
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
    assert!(l.residual().abs() < 1e-9 * work_scale, "residual {} of {}", l.residual(), work_scale);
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
