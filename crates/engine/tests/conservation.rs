//! Newton's third law, momentum conservation, frame invariance and exchange symmetry of free
//! adhesive collisions with friction and spin.

use powderdamp_engine::system::{ParticleInput, SystemConfig};
use powderdamp_engine::System;

type M3 = [[f64; 3]; 3];

fn rotation() -> M3 {
    // Rotation by 0.7 rad about the axis (1, 2, 3)/√14.
    let (s, c) = 0.7f64.sin_cos();
    let n = 14f64.sqrt();
    let (x, y, z) = (1.0 / n, 2.0 / n, 3.0 / n);
    [
        [c + x * x * (1.0 - c), x * y * (1.0 - c) - z * s, x * z * (1.0 - c) + y * s],
        [y * x * (1.0 - c) + z * s, c + y * y * (1.0 - c), y * z * (1.0 - c) - x * s],
        [z * x * (1.0 - c) - y * s, z * y * (1.0 - c) + x * s, c + z * z * (1.0 - c)],
    ]
}

fn apply(m: &M3, v: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|r| m[r][0] * v[0] + m[r][1] * v[1] + m[r][2] * v[2])
}

/// An oblique adhesive impact of unequal spinning spheres (default material and model).
fn impact(transform: &M3, swap: bool) -> System {
    let mut position = vec![[-37.0e-6, -4e-6, 1e-6], [37.87e-6, 9e-6, -2e-6]];
    let mut velocity = vec![[0.12, 0.03, -0.01], [-0.1, -0.05, 0.02]];
    let mut omega = vec![[100.0, -300.0, 2000.0], [-500.0, 50.0, 0.0]];
    let mut radius = vec![40e-6, 36e-6];
    if swap {
        position.swap(0, 1);
        velocity.swap(0, 1);
        omega.swap(0, 1);
        radius.swap(0, 1);
    }
    let config = SystemConfig { dt: 1e-9, ..Default::default() };
    let input = ParticleInput {
        position: position.into_iter().map(|x| apply(transform, x)).collect(),
        velocity: velocity.into_iter().map(|x| apply(transform, x)).collect(),
        omega: omega.into_iter().map(|x| apply(transform, x)).collect(),
        radius,
        material: vec![0, 0],
        group: vec![None, None],
    };
    System::new(config, input).unwrap()
}

const IDENTITY: M3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

fn momenta(s: &System) -> ([f64; 3], [f64; 3]) {
    let p = &s.particles;
    let mut lin = [0.0; 3];
    let mut ang = [0.0; 3];
    for i in 0..2 {
        let m = p.mass[i];
        let x = p.position[i];
        let v = p.velocity[i];
        let inertia = 1.0 / p.inv_inertia[i];
        let xv = [x[1] * v[2] - x[2] * v[1], x[2] * v[0] - x[0] * v[2], x[0] * v[1] - x[1] * v[0]];
        for k in 0..3 {
            lin[k] += m * v[k];
            ang[k] += m * xv[k] + inertia * p.omega[i][k];
        }
    }
    (lin, ang)
}

fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

#[test]
fn newtons_third_law_holds_for_every_contact_force() {
    let mut s = impact(&IDENTITY, false);
    let mut in_contact = 0;
    for _ in 0..400 {
        s.step();
        let f0 = s.forces.total(0);
        let f1 = s.forces.total(1);
        let scale = norm(f0).max(1e-300);
        assert!(norm([f0[0] + f1[0], f0[1] + f1[1], f0[2] + f1[2]]) <= 1e-15 * scale);
        if s.forces.totals.n_contacts > 0 {
            in_contact += 1;
        }
    }
    assert!(in_contact > 10, "the pair must collide in this test");
}

#[test]
fn linear_and_angular_momentum_are_conserved_in_free_collisions() {
    let mut s = impact(&IDENTITY, false);
    let (l0, a0) = momenta(&s);
    let mut max_contacts = 0;
    for _ in 0..2000 {
        s.step();
        max_contacts = max_contacts.max(s.forces.totals.n_contacts);
    }
    assert!(max_contacts > 0);
    let (l1, a1) = momenta(&s);
    let dl = norm([l1[0] - l0[0], l1[1] - l0[1], l1[2] - l0[2]]);
    let da = norm([a1[0] - a0[0], a1[1] - a0[1], a1[2] - a0[2]]);
    // Scales: |m v| and |m v| R of one sphere.
    let p_scale = s.particles.mass[0] * 0.1;
    assert!(dl < 1e-12 * p_scale, "linear momentum changed by {dl}");
    assert!(da < 1e-9 * p_scale * 40e-6, "angular momentum changed by {da}");
}

#[test]
fn results_are_invariant_under_a_rotation_of_the_frame() {
    let rot = rotation();
    let mut a = impact(&IDENTITY, false);
    let mut b = impact(&rot, false);
    for _ in 0..1500 {
        a.step();
        b.step();
    }
    for i in 0..2 {
        let xa = apply(&rot, a.particles.position[i]);
        let va = apply(&rot, a.particles.velocity[i]);
        let wa = apply(&rot, a.particles.omega[i]);
        let (xb, vb, wb) = (b.particles.position[i], b.particles.velocity[i], b.particles.omega[i]);
        for k in 0..3 {
            assert!((xa[k] - xb[k]).abs() < 1e-9 * 40e-6, "position");
            assert!((va[k] - vb[k]).abs() < 1e-9 * 0.1, "velocity {} vs {}", va[k], vb[k]);
            assert!((wa[k] - wb[k]).abs() < 1e-9 * 2000.0, "spin {} vs {}", wa[k], wb[k]);
        }
    }
    let (la, lb) = (a.ledger, b.ledger);
    assert!((la.dissipated() - lb.dissipated()).abs() < 1e-9 * la.initial_kinetic);
}

#[test]
fn results_are_symmetric_under_exchange_of_the_pair() {
    let mut a = impact(&IDENTITY, false);
    let mut b = impact(&IDENTITY, true);
    for _ in 0..1500 {
        a.step();
        b.step();
    }
    for (i, j) in [(0, 1), (1, 0)] {
        for k in 0..3 {
            assert!((a.particles.position[i][k] - b.particles.position[j][k]).abs() < 1e-12 * 40e-6);
            assert!((a.particles.velocity[i][k] - b.particles.velocity[j][k]).abs() < 1e-10 * 0.1);
            assert!((a.particles.omega[i][k] - b.particles.omega[j][k]).abs() < 1e-10 * 2000.0);
        }
    }
}
