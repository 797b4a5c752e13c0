//! Force evaluation: every candidate pair through [`contact::interact`], then a fixed-order
//! accumulation onto particles.
//!
//! Pairs are evaluated independently (in parallel above a size threshold) into a per-pair
//! result buffer; the results are then summed onto particles serially in the pair table's
//! sorted order. The sum order never depends on the thread count, so neither do the bits.
//! Forces are kept per mechanism (JKR normal, Hamaker, tangential, damping) so that the energy
//! ledger can book the work of each.

use crate::contact::{self, ContactModel, Losses, PairForces, PairGeometry};
use crate::domain::Domain;
use crate::material::PairConstants;
use crate::pairs::PairTable;
use crate::particles::{Particles, FREE};
use crate::vec3::{self, Vec3};
use rayon::prelude::*;

/// Mechanism index of the per-particle force arrays.
pub const NORMAL: usize = 0;
pub const HAMAKER: usize = 1;
pub const TANGENTIAL: usize = 2;
pub const DAMPING: usize = 3;
pub const MECHANISMS: usize = 4;

/// Pairs at or above this count are evaluated with rayon (when it has more than one thread;
/// the serial and parallel paths give the same bits).
pub const PARALLEL_THRESHOLD: usize = 1024;

/// Result of one pair, with the geometry needed to apply it.
#[derive(Debug, Clone, Copy, Default)]
pub struct PairResult {
    pub forces: PairForces,
    /// Unit normal from i to j.
    pub n: Vec3,
    /// Branch vector from i to j (minimum image), m.
    pub d: Vec3,
    /// Lever arms from each centre to the contact point, m.
    pub arm_i: f64,
    pub arm_j: f64,
    /// Whether the pair exerts any force.
    pub active: bool,
    /// Out of reach and not in contact: no other field of the result is set (stale).
    pub idle: bool,
}

/// Per-particle force buffers, per mechanism, and per-step totals.
#[derive(Debug, Clone, Default)]
pub struct Forces {
    /// Force on each particle, by mechanism (index [`NORMAL`], ..., [`DAMPING`]), N.
    pub force: Vec<[Vec3; MECHANISMS]>,
    /// Torque from tangential forces, N m.
    pub torque: Vec<Vec3>,
    pub results: Vec<PairResult>,
    /// Stored energies: normal (JKR elastic + surface), Hamaker, tangential spring, J.
    pub stored: [f64; 3],
    /// Pairs in contact.
    pub n_contacts: usize,
    /// Pairs in contact with both particles free.
    pub n_contacts_free: usize,
    /// Contact virial Σ d ⊗ f_j over interacting pairs with a free particle, N m.
    pub virial: [[f64; 3]; 3],
    /// Energy dissipated over the last step, summed over pairs, by mechanism, J.
    pub losses: Losses,
    /// Switch-mode branch reversals over the last step.
    pub reversals: u64,
    /// Whether any pair exerted a force of each mechanism (a mechanism without is skipped by
    /// the ledger: its work is exactly zero).
    pub any: [bool; MECHANISMS],
}

impl Forces {
    pub fn resize(&mut self, n: usize) {
        self.force.clear();
        self.force.resize(n, [vec3::ZERO; MECHANISMS]);
        self.torque.clear();
        self.torque.resize(n, vec3::ZERO);
    }

    /// Total force on particle i, N.
    #[inline]
    pub fn total(&self, i: usize) -> Vec3 {
        let m = &self.force[i];
        let mut f = m[0];
        for v in &m[1..] {
            vec3::add_assign(&mut f, *v);
        }
        f
    }
}

/// Inputs of one force evaluation, borrowed from the system.
pub struct ForceInputs<'a> {
    pub particles: &'a Particles,
    /// Velocity over the last step of each particle (half-step velocity), m/s.
    pub step_velocity: &'a [Vec3],
    pub domain: &'a Domain,
    pub model: &'a ContactModel,
    pub constants: &'a [PairConstants],
    /// Largest gap at which a pair interacts, m.
    pub reach: f64,
    pub dt: f64,
}

#[inline]
fn evaluate_pair(x: &ForceInputs, key: [u32; 2], c: &PairConstants, s: &mut contact::PairState, r: &mut PairResult) {
    let (i, j) = (key[0] as usize, key[1] as usize);
    let p = x.particles;
    let d = x.domain.displacement(p.position[i], p.position[j]);
    let dist2 = vec3::dot(d, d);
    let touch = p.radius[i] + p.radius[j];
    // Fast path: a pair not in contact and beyond the reach exerts nothing (no square root).
    let far = touch + x.reach;
    if !s.normal.in_contact && dist2 > far * far {
        r.active = false;
        r.idle = true;
        return;
    }
    let dist = dist2.sqrt();
    let alpha = touch - dist;
    let n = vec3::scale(d, 1.0 / dist);
    let arm_i = p.radius[i] - 0.5 * alpha;
    let arm_j = p.radius[j] - 0.5 * alpha;
    let (vi, vj) = (x.step_velocity[i], x.step_velocity[j]);
    let dv = vec3::sub(vj, vi);
    let spin = vec3::add(vec3::scale(p.omega[i], arm_i), vec3::scale(p.omega[j], arm_j));
    let v_contact = vec3::sub(dv, vec3::cross(spin, n));
    let g = PairGeometry { n, alpha, slip: vec3::scale(v_contact, x.dt), v_n: vec3::dot(dv, n), dt: x.dt };
    let forces = contact::interact(x.model, c, &g, s);
    let active = forces.in_contact || forces.p_hamaker != 0.0;
    *r = PairResult { forces, n, d, arm_i, arm_j, active, idle: false };
}

/// Evaluate every pair and accumulate onto the particles (buffers are overwritten).
pub fn compute(x: &ForceInputs, table: &mut PairTable, out: &mut Forces) {
    evaluate(x, table, out);
    accumulate(x.particles, &table.keys, out);
}

/// Evaluate every pair into `out.results`, advancing each pair's state.
pub fn evaluate(x: &ForceInputs, table: &mut PairTable, out: &mut Forces) {
    let keys = &table.keys;
    let states = &mut table.states;
    out.results.resize(keys.len(), PairResult::default());
    if keys.len() >= PARALLEL_THRESHOLD && rayon::current_num_threads() > 1 {
        keys.par_iter()
            .zip(states.par_iter_mut())
            .zip(x.constants.par_iter())
            .zip(out.results.par_iter_mut())
            .for_each(|(((k, s), c), r)| evaluate_pair(x, *k, c, s, r));
    } else {
        for (((k, s), c), r) in keys.iter().zip(states.iter_mut()).zip(x.constants.iter()).zip(out.results.iter_mut()) {
            evaluate_pair(x, *k, c, s, r);
        }
    }
}

/// Sum the pair results onto the particles in the pair table's order (buffers overwritten).
pub fn accumulate(p: &Particles, keys: &[[u32; 2]], out: &mut Forces) {
    out.force.iter_mut().for_each(|m| *m = [vec3::ZERO; MECHANISMS]);
    out.torque.iter_mut().for_each(|v| *v = vec3::ZERO);
    out.stored = [0.0; 3];
    out.n_contacts = 0;
    out.n_contacts_free = 0;
    out.virial = [[0.0; 3]; 3];
    out.losses = Losses::default();
    out.reversals = 0;
    out.any = [false; MECHANISMS];
    for (key, r) in keys.iter().zip(out.results.iter()) {
        if r.idle {
            continue;
        }
        let f = &r.forces;
        out.losses.add(&f.losses);
        out.reversals += f.reversals as u64;
        if !r.active {
            continue;
        }
        let (i, j) = (key[0] as usize, key[1] as usize);
        let parts = [(NORMAL, f.p_contact), (HAMAKER, f.p_hamaker), (DAMPING, f.p_damping)];
        let mut on_j = vec3::ZERO;
        for (k, pn) in parts {
            if pn != 0.0 {
                out.any[k] = true;
                let fj = vec3::scale(r.n, pn);
                vec3::sub_assign(&mut out.force[i][k], fj);
                vec3::add_assign(&mut out.force[j][k], fj);
                vec3::add_assign(&mut on_j, fj);
            }
        }
        let t = f.tangential;
        if t != vec3::ZERO {
            out.any[TANGENTIAL] = true;
            vec3::add_assign(&mut out.force[i][TANGENTIAL], t);
            vec3::sub_assign(&mut out.force[j][TANGENTIAL], t);
            vec3::sub_assign(&mut on_j, t);
            let nxt = vec3::cross(r.n, t);
            vec3::add_assign(&mut out.torque[i], vec3::scale(nxt, r.arm_i));
            vec3::add_assign(&mut out.torque[j], vec3::scale(nxt, r.arm_j));
        }
        out.stored[0] += f.energy_normal;
        out.stored[1] += f.energy_hamaker;
        out.stored[2] += f.energy_tangential;
        if f.in_contact {
            out.n_contacts += 1;
            if p.group[i] == FREE && p.group[j] == FREE {
                out.n_contacts_free += 1;
            }
        }
        for a in 0..3 {
            for b in 0..3 {
                out.virial[a][b] += r.d[a] * on_j[b];
            }
        }
    }
}
