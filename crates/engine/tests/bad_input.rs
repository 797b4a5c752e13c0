//! Bad input gets an error naming the parameter, never a panic.

mod common;

use powderdamp_engine::system::{ParticleInput, SystemConfig};
use powderdamp_engine::{Domain, EngineError, Motion, System};

fn config() -> SystemConfig {
    SystemConfig { groups: vec![Motion::Fixed], ..Default::default() }
}

fn input() -> ParticleInput {
    ParticleInput {
        position: vec![[0.0; 3], [1e-4, 0.0, 0.0]],
        velocity: vec![[0.0; 3]; 2],
        omega: vec![[0.0; 3]; 2],
        radius: vec![40e-6, 40e-6],
        material: vec![0, 0],
        group: vec![None, Some(0)],
    }
}

fn expect_error(config: SystemConfig, input: ParticleInput, name: &str) {
    match System::new(config, input) {
        Err(EngineError::InvalidParameter { name: n, reason }) => {
            assert_eq!(n, name, "reason: {reason}");
            assert!(!reason.is_empty());
        }
        Err(other) => panic!("{name}: unexpected error {other}"),
        Ok(_) => panic!("{name}: accepted"),
    }
}

#[test]
fn bad_particle_values_are_rejected_by_name() {
    for (r, name) in [(0.0, "radius[1]"), (-1e-6, "radius[1]"), (f64::NAN, "radius[1]"), (f64::INFINITY, "radius[1]")] {
        let mut i = input();
        i.radius[1] = r;
        expect_error(config(), i, name);
    }
    let mut i = input();
    i.position[0][2] = f64::NAN;
    expect_error(config(), i, "position[0][2]");
    let mut i = input();
    i.velocity[1][0] = f64::INFINITY;
    expect_error(config(), i, "velocity[1][0]");
    let mut i = input();
    i.material[0] = 3;
    expect_error(config(), i, "material[0]");
    let mut i = input();
    i.group[0] = Some(5);
    expect_error(config(), i, "group[0]");
    let mut i = input();
    i.radius.pop();
    expect_error(config(), i, "radius");
}

#[test]
fn bad_material_and_time_step_are_rejected_by_name() {
    let cases: Vec<(Box<dyn Fn(&mut SystemConfig)>, &str)> = vec![
        (Box::new(|c| c.dt = 0.0), "dt"),
        (Box::new(|c| c.dt = -1e-9), "dt"),
        (Box::new(|c| c.dt = f64::NAN), "dt"),
        (Box::new(|c| c.materials[0].young = 0.0), "materials[0].young"),
        (Box::new(|c| c.materials[0].young = -1.0), "materials[0].young"),
        (Box::new(|c| c.materials[0].shear = f64::NAN), "materials[0].shear"),
        (Box::new(|c| c.materials[0].density = 0.0), "materials[0].density"),
        (Box::new(|c| c.materials[0].poisson = 0.5), "materials[0].poisson"),
        (Box::new(|c| c.materials[0].poisson = -1.2), "materials[0].poisson"),
        (Box::new(|c| c.materials[0].gamma_r = 0.1), "materials[0].gamma_r"),
        (Box::new(|c| c.materials[0].gamma_a = f64::INFINITY), "materials[0].gamma_a"),
        (Box::new(|c| c.model.hamaker_range = 0.0), "model.hamaker_range"),
        (Box::new(|c| c.model.damping_ratio = -0.1), "model.damping_ratio"),
        (Box::new(|c| c.gravity[1] = f64::NAN), "gravity[1]"),
        (Box::new(|c| c.skin = Some(0.0)), "skin"),
        (
            Box::new(|c| c.groups[0] = Motion::Sinusoid { axis: 4, amplitude: 1e-6, frequency: 1.0, start: 0.0 }),
            "groups[0].axis",
        ),
        (
            Box::new(|c| c.groups[0] = Motion::ConstantVelocity { velocity: [f64::NAN, 0.0, 0.0] }),
            "groups[0].velocity[0]",
        ),
        (Box::new(|c| c.materials.clear()), "materials"),
        (
            Box::new(|c| c.domain = Domain { lo: [0.0; 3], hi: [1e-4, 1.0, 1.0], periodic: [true, false, false] }),
            "domain.hi[0]",
        ),
        (
            Box::new(|c| c.domain = Domain { lo: [0.0; 3], hi: [0.0; 3], periodic: [false, true, false] }),
            "domain.hi[1]",
        ),
    ];
    for (edit, name) in cases {
        let mut c = config();
        edit(&mut c);
        expect_error(c, input(), name);
    }
}

#[test]
fn a_blown_up_run_reports_a_simulation_error_not_garbage() {
    // Two spheres driven into each other at a huge time step (a radius per step): the run must
    // stop with an error (or stay finite), never return non-finite numbers silently.
    let mut c = config();
    c.dt = 1e-5;
    c.groups.clear();
    let mut i = input();
    i.group = vec![None, None];
    i.position[1] = [81e-6, 0.0, 0.0];
    i.velocity[1] = [-4.0, 0.0, 0.0];
    let mut s = System::new(c, i).unwrap();
    let mut rec = powderdamp_engine::Record::default();
    match s.run(2000, 10, &[], &mut rec) {
        Ok(()) => assert!(rec.kinetic_translational.iter().all(|k| k.is_finite())),
        Err(EngineError::NonFinite { .. }) => {}
        Err(e) => panic!("unexpected {e}"),
    }
}

#[test]
fn overlapping_or_coincident_initial_positions_are_refused_naming_the_pair() {
    for (x, what) in [(60e-6, "overlap by 50.000 %"), (0.0, "coincident or nested")] {
        let mut c = config();
        c.groups.clear();
        let mut i = input();
        i.group = vec![None, None];
        i.position[1] = [x, 0.0, 0.0];
        match System::new(c, i) {
            Err(EngineError::InvalidParameter { name, reason }) => {
                assert_eq!(name, "positions");
                assert!(reason.contains("particles 0 and 1") && reason.contains(what), "{reason}");
            }
            other => panic!("expected a refusal, got {:?}", other.map(|_| ())),
        }
    }
}

/// A run makes its kinetic energies only on the steps it observes (`System::run_steps`); its
/// guard at every other step is the ledger's running works, which a non-finite velocity,
/// force or torque makes non-finite. A run whose motion goes wrong (here a velocity made NaN
/// in an adhesive lattice) must stop at the same step whether it records every step or only
/// at its end.
#[test]
fn a_run_stops_at_the_step_its_motion_goes_wrong_however_often_it_records() {
    let stop = |record_every: u64| {
        let mut s = common::lattice(4, 20e-9, 10.0, 1e3);
        let mut rec = powderdamp_engine::Record::default();
        s.run(20, 1, &[], &mut rec).unwrap();
        s.particles.velocity[5][1] = f64::NAN;
        match s.run(2000, record_every, &[], &mut rec) {
            Err(EngineError::NonFinite { step, .. }) => step,
            other => panic!("expected the run to stop, got {other:?}"),
        }
    };
    let every = stop(1);
    assert!(every <= 21, "stopped at step {every}");
    assert_eq!(stop(1_000_000), every);
}
