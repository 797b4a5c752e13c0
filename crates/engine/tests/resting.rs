//! A contact at rest: a sphere seated on three wall spheres under gravity and a sideways load
//! stays put below the sliding limit and slides above it, in both hysteresis modes; a resting
//! switch-mode contact does not flip its branch every step.

use powderdamp_engine::contact::{ContactModel, Hysteresis};
use powderdamp_engine::system::{ParticleInput, SystemConfig};
use powderdamp_engine::{Material, Motion, System};

const RW: f64 = 50e-6;
const R: f64 = 40e-6;

/// A free sphere touching three fixed wall spheres (which touch each other), pulled down by
/// gravity and sideways (along x) by a body force `side` N.
fn seat(model: ContactModel, dt: f64, side: f64) -> System {
    let rc = 2.0 * RW / 3f64.sqrt();
    let h = ((R + RW).powi(2) - rc * rc).sqrt();
    let mut position: Vec<[f64; 3]> = (0..3)
        .map(|k| {
            let t = 2.0 * std::f64::consts::PI * k as f64 / 3.0;
            [rc * t.cos(), 0.0, rc * t.sin()]
        })
        .collect();
    position.push([0.0, h, 0.0]);
    let mass = powderdamp_engine::material::sphere_mass(Material::default().density, R);
    let config = SystemConfig {
        model,
        dt,
        gravity: [side / mass, -9.81, 0.0],
        groups: vec![Motion::Fixed],
        ..Default::default()
    };
    let input = ParticleInput {
        position,
        velocity: vec![[0.0; 3]; 4],
        omega: vec![[0.0; 3]; 4],
        radius: vec![RW, RW, RW, R],
        material: vec![0; 4],
        group: vec![Some(0), Some(0), Some(0), None],
    };
    System::new(config, input).unwrap()
}

/// Sliding capacity scale of the seat: three contacts at zero load on the advancing branch,
/// `3 μ · 2Pc(Γa)`, N.
fn capacity(s: &System) -> f64 {
    let c = s.pair_constants(0, 3);
    3.0 * c.friction * 2.0 * c.pc_a
}

fn horizontal_drift(model: ContactModel, fraction: f64, steps: u64) -> (f64, System) {
    let probe = seat(model, 2e-9, 0.0);
    let mut s = seat(model, 2e-9, fraction * capacity(&probe));
    let x0 = s.particles.position[3];
    let mut drift: f64 = 0.0;
    for _ in 0..steps {
        s.step();
        let x = s.particles.position[3];
        drift = drift.max(((x[0] - x0[0]).powi(2) + (x[2] - x0[2]).powi(2)).sqrt());
    }
    (drift, s)
}

#[test]
fn a_seated_sphere_under_a_sideways_load_below_the_sliding_limit_stays_put() {
    for mode in [Hysteresis::Switch, Hysteresis::Pinned] {
        let model = ContactModel { hysteresis: mode, ..Default::default() };
        let (drift, s) = horizontal_drift(model, 0.25, 100_000);
        // Elastic tangential deflection only: T/(8G*a) is ~1 nm here.
        assert!(drift < 5e-9, "{mode:?}: drifted {drift} m");
        assert_eq!(s.forces.totals.n_contacts, 3, "{mode:?}: lost a contact");
        assert!(s.ledger.dissipated_friction >= 0.0);
    }
}

#[test]
fn a_seated_sphere_under_a_sideways_load_above_the_sliding_limit_slides() {
    for mode in [Hysteresis::Switch, Hysteresis::Pinned] {
        let model = ContactModel { hysteresis: mode, ..Default::default() };
        // Ten times the receding branch's capacity: nothing can hold it.
        let (drift, _) = horizontal_drift(model, 100.0, 20_000);
        assert!(drift > 1e-6, "{mode:?}: moved only {drift} m");
    }
}

#[test]
fn a_resting_switch_mode_contact_does_not_flip_its_branch_every_step() {
    // Seated sphere: without the dead band each of the three contacts reverses every step.
    let steps = 20_000;
    let count = |band: f64| {
        let model = ContactModel { hysteresis: Hysteresis::Switch, reversal_band: band, ..Default::default() };
        let (_, s) = horizontal_drift(model, 0.25, steps);
        s.ledger.branch_reversals
    };
    let without = count(0.0);
    let with = count(ContactModel::default().reversal_band);
    assert!(without > 2 * steps, "without the band: {without} reversals in {steps} steps");
    assert!(with * 10 < without, "with the band: {with} reversals (without: {without})");
    // Pinned mode has no branches.
    let (_, s) = horizontal_drift(ContactModel { hysteresis: Hysteresis::Pinned, ..Default::default() }, 0.25, steps);
    assert_eq!(s.ledger.branch_reversals, 0);
}

#[test]
fn a_switch_mode_contact_at_rest_on_its_branch_stays_there() {
    // Two spheres at the zero-force approach of the Γa curve, at rest: round-off moves α by
    // ~1e-20 m. Without the band that is a reversal onto the Γr curve and a chatter that never
    // ends; with it the contact stays on its branch.
    let run = |band: f64| {
        let model = ContactModel { hysteresis: Hysteresis::Switch, reversal_band: band, ..Default::default() };
        let config = SystemConfig { model, dt: 2e-9, ..Default::default() };
        let at = |alpha: f64| {
            let x = R - 0.5 * alpha;
            let input = ParticleInput {
                position: vec![[-x, 0.0, 0.0], [x, 0.0, 0.0]],
                velocity: vec![[0.0; 3]; 2],
                omega: vec![[0.0; 3]; 2],
                radius: vec![R, R],
                material: vec![0, 0],
                group: vec![None, None],
            };
            System::new(config.clone(), input).unwrap()
        };
        let alpha_f_a = at(0.0).pair_constants(0, 1).alpha_f_a;
        let mut s = at(1.211414 * alpha_f_a);
        for _ in 0..20_000 {
            s.step();
        }
        s.ledger.branch_reversals
    };
    assert!(run(0.0) > 100, "without the band the contact should chatter");
    assert_eq!(run(ContactModel::default().reversal_band), 0);
}

#[test]
fn the_dead_band_changes_the_papers_collision_restitution_by_less_than_1e_3() {
    use powderdamp_engine::Probe;
    // Head-on collisions of the paper's Fig. 1 material (Γr = 10 Γa) at dt = 0.1 ns: the
    // band shifts the one reversal at maximum approach by δ, which must not show in e.
    let restitution = |band: f64, v: f64| {
        let model = ContactModel { reversal_band: band, ..Default::default() };
        let config = SystemConfig { model, dt: 1e-10, ..Default::default() };
        let x = R + 60e-9;
        let input = ParticleInput {
            position: vec![[-x, 0.0, 0.0], [x, 0.0, 0.0]],
            velocity: vec![[0.5 * v, 0.0, 0.0], [-0.5 * v, 0.0, 0.0]],
            omega: vec![[0.0; 3]; 2],
            radius: vec![R, R],
            material: vec![0, 0],
            group: vec![None, None],
        };
        let mut s = System::new(config, input).unwrap();
        let mut touched = false;
        for _ in 0..200_000 {
            s.step();
            let p = s.probe(Probe { i: 0, j: 1 });
            touched |= p.in_contact;
            if touched && -p.alpha > s.reach() {
                break;
            }
        }
        (s.particles.velocity[1][0] - s.particles.velocity[0][0]) / v
    };
    for v in [0.5, 1.0, 2.0] {
        let (paper, banded) = (restitution(0.0, v), restitution(ContactModel::default().reversal_band, v));
        assert!(paper > 0.5, "V = {v}: e = {paper}");
        assert!(((banded - paper) / paper).abs() < 1e-3, "V = {v}: e {paper} -> {banded}");
    }
}
