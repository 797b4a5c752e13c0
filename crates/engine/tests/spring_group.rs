//! A group integrated from its force: a sphere on a spring struck by a free sphere. The
//! structure (mass and spring) and the free sphere exchange energy and momentum exactly as an
//! isolated two-body system must, and the ledger's external work is what the structure lost.

use powderdamp_engine::contact::{ContactModel, HamakerForm, NormalLaw};
use powderdamp_engine::system::{ParticleInput, SystemConfig};
use powderdamp_engine::{Material, Motion, System};

const R: f64 = 40e-6;

fn struck(mass: f64, stiffness: f64, v: f64) -> System {
    let model = ContactModel { normal: NormalLaw::Hertz, hamaker: HamakerForm::Off, ..Default::default() };
    let config = SystemConfig {
        materials: vec![Material::default()],
        model,
        dt: 1e-10,
        groups: vec![Motion::Spring { axis: 0, mass, stiffness, rest: 0.0, velocity: 0.0, start: 0.0 }],
        ..Default::default()
    };
    let input = ParticleInput {
        position: vec![[0.0; 3], [2.0 * R + 2e-9, 0.0, 0.0]],
        velocity: vec![[0.0; 3], [-v, 0.0, 0.0]],
        omega: vec![[0.0; 3]; 2],
        radius: vec![R, R],
        material: vec![0, 0],
        group: vec![Some(0), None],
    };
    System::new(config, input).expect("valid system")
}

#[test]
fn a_struck_spring_group_takes_the_energy_and_momentum_the_free_sphere_loses() {
    let v = 0.2;
    let m_free = 4.0 / 3.0 * std::f64::consts::PI * R.powi(3) * Material::default().density;
    // A structure as heavy as the sphere on a soft spring: an elastic impact of equal masses
    // hands the sphere's momentum to the structure (the spring barely acts during contact).
    let mut sys = struck(m_free, 1e-3, v);
    let e0 = 0.5 * m_free * v * v;
    let mut worst: f64 = 0.0;
    for _ in 0..20_000 {
        sys.step();
        let e_s = sys.groups[0].structure_energy();
        let total = sys.ledger.kinetic() + sys.ledger.stored() + e_s;
        worst = worst.max((total / e0 - 1.0).abs());
        // The structure's energy is what the ledger says the group did not give the powder.
        assert!(
            (e_s + sys.ledger.work_external).abs() < 1e-5 * e0,
            "structure {e_s} vs work {}",
            sys.ledger.work_external
        );
    }
    assert!(worst < 1e-4, "energy of sphere + structure wandered by {worst}");
    let u = sys.groups[0].state.velocity;
    assert!((u / -v - 1.0).abs() < 1e-3, "structure velocity {u} (equal masses: the sphere's {})", -v);
    assert!(sys.particles.velocity[sys.storage_index(1)][0].abs() < 1e-3 * v);
}

#[test]
fn a_spring_group_is_held_until_its_release_time() {
    let mut sys = struck(1e-9, 1.0, 0.0);
    if let Motion::Spring { ref mut start, ref mut rest, .. } = sys.groups[0].motion {
        *start = 1e-8;
        *rest = -1e-7;
    }
    for _ in 0..100 {
        sys.step();
    }
    assert_eq!(sys.groups[0].state.displacement, 0.0, "held for 100 steps of 0.1 ns");
    for _ in 0..10 {
        sys.step();
    }
    assert!(sys.groups[0].state.displacement < 0.0, "released towards its rest position");
}
