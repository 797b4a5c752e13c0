//! Periodic boundaries: no force jump across the boundary; moving walls wrap.

use powderdamp_engine::system::{ParticleInput, SystemConfig};
use powderdamp_engine::{Domain, Motion, System};

const R: f64 = 40e-6;
const L: f64 = 1e-3;

/// Default material and model in a box periodic in x and z.
fn config(groups: Vec<Motion>) -> SystemConfig {
    SystemConfig {
        domain: Domain { lo: [0.0; 3], hi: [L, 0.0, L], periodic: [true, false, true] },
        groups,
        ..Default::default()
    }
}

fn pair_at(x0: f64) -> System {
    // Overlapping by 10 nm, tilted, with relative sliding so every force law acts.
    let d = [2.0 * R - 10e-9, 3e-6, -2e-6];
    let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    let s = (2.0 * R - 10e-9) / n;
    let input = ParticleInput {
        position: vec![[x0, 5e-4, 5e-4], [x0 + d[0] * s, 5e-4 + d[1] * s, 5e-4 + d[2] * s]],
        velocity: vec![[0.01, 0.02, 0.0], [-0.01, -0.02, 0.005]],
        omega: vec![[0.0, 0.0, 100.0], [50.0, 0.0, 0.0]],
        radius: vec![R, R],
        material: vec![0, 0],
        group: vec![None, None],
    };
    System::new(config(vec![]), input).unwrap()
}

#[test]
fn a_pair_across_the_periodic_boundary_feels_the_same_force_as_inside() {
    let mut inside = pair_at(0.3e-3);
    let mut across = pair_at(L - 30e-6); // the second sphere's centre lies beyond x = L
    assert!(across.particles.position[1][0] < 0.2e-3, "the second sphere must be wrapped");
    for step in 0..2000 {
        inside.step();
        across.step();
        for i in 0..2 {
            let (a, b) = (inside.forces.total(i), across.forces.total(i));
            let scale = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt().max(1e-12);
            for k in 0..3 {
                assert!((a[k] - b[k]).abs() <= 1e-6 * scale, "step {step}, particle {i}: {a:?} vs {b:?}");
            }
        }
    }
    assert!(inside.forces.totals.n_contacts == across.forces.totals.n_contacts);
}

#[test]
fn a_moving_wall_wraps_around_the_periodic_box_and_keeps_its_lattice() {
    let n = 10;
    let spacing = L / n as f64;
    let mut input = ParticleInput::default();
    for k in 0..n {
        input.position.push([(k as f64 + 0.5) * spacing, 0.0, 0.5e-3]);
        input.velocity.push([0.0; 3]);
        input.omega.push([0.0; 3]);
        input.radius.push(R);
        input.material.push(0);
        input.group.push(Some(0));
    }
    let v = 5.0;
    let mut s = System::new(config(vec![Motion::ConstantVelocity { velocity: [v, 0.0, 0.0] }]), input).unwrap();
    let steps = 150_000; // the wall travels 1.5 L
    for _ in 0..steps {
        s.step();
    }
    let shift = v * s.time;
    assert!(shift > L);
    let mut xs: Vec<f64> = s.particles.position.iter().map(|p| p[0]).collect();
    assert!(xs.iter().all(|&x| (0.0..L).contains(&x)), "{xs:?}");
    xs.sort_by(|a, b| a.partial_cmp(b).unwrap());
    for w in xs.windows(2) {
        assert!(((w[1] - w[0]) - spacing).abs() < 1e-12, "lattice spacing broken: {xs:?}");
    }
    // Every member sits where reference + v t lands after wrapping.
    let expected0 = ((0.5 * spacing + shift) % L + L) % L;
    assert!((s.particles.position[0][0] - expected0).abs() < 1e-12);
}
