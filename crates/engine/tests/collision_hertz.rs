//! Non-adhesive collisions against Hertz theory and the rigid-body result.

mod common;
use common::*;
use powderdamp_engine::contact::hertz_mindlin;
use powderdamp_engine::Material;

#[test]
fn hertz_head_on_collision_is_elastic_with_analytic_contact_time_and_overlap() {
    let dt = 1e-10;
    let v = 0.22;
    let mut sys = pair(Material::default(), no_adhesion_model(), dt, v, 0.0, 1e-9);
    let c = sys.pair_constants(0, 1);
    let out = collide(&mut sys, 1_000_000);
    assert!(!out.stuck);
    let e = out.restitution();
    assert!((e - 1.0).abs() < 1e-4, "restitution {e}");
    let t_c = out.contact_steps as f64 * dt;
    let t_theory = hertz_mindlin::contact_time(v, c.m_star, c.r_star, c.e_star);
    assert!((t_c / t_theory - 1.0).abs() < 5e-3, "contact time {t_c} vs {t_theory}");
    let a_theory = hertz_mindlin::max_approach(v, c.m_star, c.r_star, c.e_star);
    assert!((out.max_alpha / a_theory - 1.0).abs() < 5e-3, "max approach {} vs {a_theory}", out.max_alpha);
}

#[test]
fn hertz_contact_time_matches_analytic_for_unequal_spheres() {
    let dt = 1e-10;
    let v = 0.5;
    let mut sys = pair_sized(Material::default(), no_adhesion_model(), dt, v, 0.0, 1e-9, 30e-6, 55e-6);
    let c = sys.pair_constants(0, 1);
    let out = collide(&mut sys, 1_000_000);
    let t_theory = hertz_mindlin::contact_time(v, c.m_star, c.r_star, c.e_star);
    assert!((out.contact_steps as f64 * dt / t_theory - 1.0).abs() < 5e-3);
    assert!((out.restitution() - 1.0).abs() < 1e-4);
}

#[test]
fn oblique_impact_in_gross_sliding_matches_the_rigid_body_result() {
    // Gross sliding throughout needs tan θ > 3.5 μ (1 + e) = 2.1: take θ = 80°.
    let dt = 1e-10;
    let v = 0.22;
    let theta = 80f64.to_radians();
    let (vn, vt) = (v * theta.cos(), v * theta.sin());
    let mat = Material::default();
    let mut sys = pair(mat, no_adhesion_model(), dt, vn, vt, 1e-9);
    let out = collide(&mut sys, 1_000_000);
    let e = out.restitution();
    let mu = mat.friction;
    // Tangential impulse μ(1+e)m*vn: centre velocity drops by μ(1+e)vn; each sphere spins at
    // R μ(1+e) m* vn / I = 1.25 μ (1+e) vn / R for equal spheres (m* = m/2, I = 0.4 m R²).
    let et_theory = 1.0 - mu * (1.0 + e) * vn / vt;
    let et = out.vt1 / vt;
    assert!((et / et_theory - 1.0).abs() < 0.01, "tangential restitution {et} vs {et_theory}");
    let spin_theory = 1.25 * mu * (1.0 + e) * vn / R;
    for i in 0..2 {
        let w = sys.particles.omega[i];
        let spin = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
        assert!((spin / spin_theory - 1.0).abs() < 0.01, "spin {spin} vs {spin_theory}");
    }
    // Both spheres spin the same way about z.
    assert!(sys.particles.omega[0][2] * sys.particles.omega[1][2] > 0.0);
}

#[test]
fn sphere_bouncing_off_a_wall_particle_has_the_hertz_contact_time_of_infinite_wall_mass() {
    use powderdamp_engine::system::{ParticleInput, SystemConfig};
    use powderdamp_engine::{Motion, Probe, System};
    let (rf, rw, v, dt) = (40e-6, 50e-6, 0.3, 1e-10);
    let config = SystemConfig { model: no_adhesion_model(), dt, groups: vec![Motion::Fixed], ..Default::default() };
    let input = ParticleInput {
        position: vec![[0.0; 3], [rf + rw + 1e-9, 0.0, 0.0]],
        velocity: vec![[0.0; 3], [-v, 0.0, 0.0]],
        omega: vec![[0.0; 3]; 2],
        radius: vec![rw, rf],
        material: vec![0, 0],
        group: vec![Some(0), None],
    };
    let mut s = System::new(config, input).unwrap();
    let c = s.pair_constants(0, 1);
    assert!((c.m_star / s.particles.mass[1] - 1.0).abs() < 1e-15, "m* of a wall pair is the free mass");
    let mut steps = 0u64;
    for _ in 0..200_000 {
        s.step();
        if s.probe(Probe { i: 0, j: 1 }).in_contact {
            steps += 1;
        } else if steps > 0 {
            break;
        }
    }
    let t = hertz_mindlin::contact_time(v, c.m_star, c.r_star, c.e_star);
    assert!((steps as f64 * dt / t - 1.0).abs() < 5e-3);
    assert!((s.particles.velocity[1][0] / v - 1.0).abs() < 1e-4, "rebounds at the impact speed");
    assert_eq!(s.particles.position[0], [0.0; 3]);
}

#[test]
fn viscous_damping_on_the_hertz_stiffness_gives_a_restitution_independent_of_impact_speed() {
    // The damping coefficient 2β sqrt(m* 2E*a) grows as α^(1/4) (Tsuji's form), which makes the
    // restitution of a damped Hertz impact the same at every impact speed.
    let model = powderdamp_engine::ContactModel { damping_ratio: 0.1, ..no_adhesion_model() };
    let e: Vec<f64> = [0.02, 0.2, 2.0]
        .iter()
        .map(|&v| {
            let mut sys = pair(Material::default(), model, 5e-11, v, 0.0, 1e-9);
            let out = collide(&mut sys, 1_000_000);
            assert!(!out.stuck);
            assert!(sys.ledger.dissipated_damping > 0.0);
            out.restitution()
        })
        .collect();
    assert!(e[0] < 0.95, "damping must dissipate: {e:?}");
    for x in &e[1..] {
        assert!((x / e[0] - 1.0).abs() < 5e-3, "{e:?}");
    }
}
