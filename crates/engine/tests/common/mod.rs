//! Shared set-ups of the engine's integration tests: a pair of spheres and its collision, and a
//! periodic lattice of many.
#![allow(dead_code)]

use powderdamp_engine::contact::{ContactModel, HamakerForm, NormalLaw};
use powderdamp_engine::system::{ParticleInput, SystemConfig};
use powderdamp_engine::{Domain, Material, Motion, Probe, System};

pub const R: f64 = 40e-6;

/// Two free spheres of radius `r1`, `r2` approaching along x with relative normal speed `vn`
/// and relative tangential speed `vt` (along y), starting at gap `gap`.
pub fn pair(material: Material, model: ContactModel, dt: f64, vn: f64, vt: f64, gap: f64) -> System {
    pair_sized(material, model, dt, vn, vt, gap, R, R)
}

#[allow(clippy::too_many_arguments)]
pub fn pair_sized(
    material: Material,
    model: ContactModel,
    dt: f64,
    vn: f64,
    vt: f64,
    gap: f64,
    r1: f64,
    r2: f64,
) -> System {
    let config = SystemConfig { materials: vec![material], model, dt, ..Default::default() };
    let input = ParticleInput {
        position: vec![[-(r1 + 0.5 * gap), 0.0, 0.0], [r2 + 0.5 * gap, 0.0, 0.0]],
        velocity: vec![[0.5 * vn, 0.5 * vt, 0.0], [-0.5 * vn, -0.5 * vt, 0.0]],
        omega: vec![[0.0; 3]; 2],
        radius: vec![r1, r2],
        material: vec![0, 0],
        group: vec![None, None],
    };
    System::new(config, input).expect("valid pair")
}

pub fn no_adhesion_model() -> ContactModel {
    ContactModel { normal: NormalLaw::Hertz, hamaker: HamakerForm::Off, ..Default::default() }
}

/// What a collision did.
#[derive(Debug, Clone, Copy)]
pub struct Outcome {
    pub stuck: bool,
    pub contact_steps: u64,
    pub max_alpha: f64,
    /// Relative normal velocity (positive separating) at the start and end.
    pub vn0: f64,
    pub vn1: f64,
    /// Relative tangential speed of the centres at the start and end.
    pub vt0: f64,
    pub vt1: f64,
}

impl Outcome {
    /// Normal restitution −v_n'/v_n.
    pub fn restitution(&self) -> f64 {
        -self.vn1 / self.vn0
    }
}

fn relative(sys: &System) -> (f64, f64) {
    let p = &sys.particles;
    let d: Vec<f64> = (0..3).map(|k| p.position[1][k] - p.position[0][k]).collect();
    let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    let n: Vec<f64> = d.iter().map(|x| x / len).collect();
    let dv: Vec<f64> = (0..3).map(|k| p.velocity[1][k] - p.velocity[0][k]).collect();
    let vn = dv[0] * n[0] + dv[1] * n[1] + dv[2] * n[2];
    let t: Vec<f64> = (0..3).map(|k| dv[k] - vn * n[k]).collect();
    (vn, (t[0] * t[0] + t[1] * t[1] + t[2] * t[2]).sqrt())
}

/// Step until the pair is apart beyond the interaction reach and separating, or has stayed in
/// contact for `stick_steps` steps (stuck).
pub fn collide(sys: &mut System, stick_steps: u64) -> Outcome {
    let probe = Probe { i: 0, j: 1 };
    let (vn0, vt0) = relative(sys);
    let mut out =
        Outcome { stuck: false, contact_steps: 0, max_alpha: f64::NEG_INFINITY, vn0, vn1: 0.0, vt0, vt1: 0.0 };
    let mut run = 0;
    let reach = sys.reach();
    for _ in 0..50_000_000u64 {
        sys.step();
        let s = sys.probe(probe);
        if s.in_contact {
            out.contact_steps += 1;
            out.max_alpha = out.max_alpha.max(s.alpha);
            run += 1;
            if run > stick_steps {
                out.stuck = true;
                break;
            }
        } else {
            run = 0;
            let (vn, _) = relative(sys);
            if -s.alpha > reach && vn > 0.0 && out.contact_steps > 0 {
                break;
            }
        }
    }
    let (vn1, vt1) = relative(sys);
    out.vn1 = vn1;
    out.vt1 = vt1;
    out
}

/// A periodic cubic lattice of `n³` adhesive spheres of radius ~`R` (±0.1 %), `gap` apart
/// (negative: overlapping), with deterministic random velocities (each component within
/// ±`speed`/2, m/s) and spins (within ±`spin`/2, rad/s).
pub fn lattice(n: usize, gap: f64, speed: f64, spin: f64) -> System {
    lattice_with_groups(n, gap, speed, spin, &[])
}

/// [`lattice`] with the layers `j = 0, 1, …` of the second axis given to the groups of
/// `motions`, one layer each.
pub fn lattice_with_groups(n: usize, gap: f64, speed: f64, spin: f64, motions: &[Motion]) -> System {
    let spacing = 2.0 * R + gap;
    let l = n as f64 * spacing;
    let mut s: u64 = 12345;
    let mut next = || {
        s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let mut input = ParticleInput::default();
    for i in 0..n {
        for j in 0..n {
            for k in 0..n {
                input.position.push([i as f64 * spacing, j as f64 * spacing, k as f64 * spacing]);
                input.velocity.push([speed * next(), speed * next(), speed * next()]);
                input.omega.push([spin * next(), spin * next(), spin * next()]);
                input.radius.push(R * (1.0 + 0.002 * next()));
                input.material.push(0);
                input.group.push((j < motions.len()).then_some(j));
            }
        }
    }
    let domain = Domain { lo: [0.0; 3], hi: [l; 3], periodic: [true; 3] };
    let config = SystemConfig { domain, groups: motions.to_vec(), ..Default::default() };
    System::new(config, input).unwrap()
}
