//! The rows of observables a system appends to a [`Record`]: the energy ledger, bin means of
//! the group forces and the contact virial ([`Bin`]), group motion and probe samples.

use super::System;
use crate::chunks::PARTICLE_CHUNK;
use crate::observe::{Probe, ProbeSample, Record};
use crate::particles::FREE;
use crate::recording::{combine, member_terms, Bin};
use crate::vec3::{self, Vec3};

impl System {
    /// Add the current group forces, torques and contact virial to `bin`.
    pub(crate) fn add_to_bin(&self, bin: &mut Bin) {
        bin.add_step(&self.group_totals(), &self.forces.totals.virial);
    }

    /// The force and torque of the free particles on each group now (the group sums per
    /// chunk of particles, as the step computes them in parallel: [`member_terms`]).
    pub(crate) fn group_totals(&self) -> Vec<[Vec3; 2]> {
        let n_groups = self.groups.len();
        let n = self.particles.len();
        let centres = self.group_centres(self.time);
        let mut partials = vec![[vec3::ZERO; 2]; n.div_ceil(PARTICLE_CHUNK) * n_groups];
        let images = self.config.domain.images();
        for i in 0..n {
            let g = self.particles.group[i];
            if g != FREE {
                let (f, p) = (&self.forces, &self.particles);
                let t = member_terms(f.total(i), f.torque[i], p.position[i], centres[g as usize], &images);
                let slot = &mut partials[i / PARTICLE_CHUNK * n_groups + g as usize];
                vec3::add_assign(&mut slot[0], t[0]);
                vec3::add_assign(&mut slot[1], t[1]);
            }
        }
        combine(&partials, n_groups)
    }

    /// Centre of each group at time `t` (its reference centroid, displaced), m.
    pub(crate) fn group_centres(&self, t: f64) -> Vec<Vec3> {
        self.groups.iter().map(|g| vec3::add(g.centroid, g.displacement(t))).collect()
    }

    /// Sample a probe pair now (storage indices, [`System::storage_index`]).
    pub fn probe(&self, probe: Probe) -> ProbeSample {
        let p = &self.particles;
        let d = self.config.domain.displacement(p.position[probe.i], p.position[probe.j]);
        let alpha = p.radius[probe.i] + p.radius[probe.j] - vec3::norm(d);
        let mut s = ProbeSample { alpha, ..Default::default() };
        if let Some(k) = self.pairs.find(probe.i as u32, probe.j as u32) {
            let r = &self.forces.results[k];
            if r.active {
                s.normal_force = r.p[0] + r.p[1];
                s.tangential_force = vec3::norm(r.tangential);
                s.contact_radius = r.a;
                s.in_contact = r.in_contact;
            }
        }
        s
    }

    /// Append one row of observables to `rec` (bin means since the last row) and start a new
    /// bin; `probes` in storage indices. A row taken before any step of its bin reports the instantaneous values.
    pub fn record_row(&mut self, probes: &[Probe], rec: &mut Record) {
        let mut bin = std::mem::take(&mut self.bin);
        if bin.steps == 0 {
            self.add_to_bin(&mut bin);
        }
        self.push_row(probes, rec, &bin);
        bin.clear();
        self.bin = bin;
    }

    /// Append one row of instantaneous observables to `rec`; the state is not touched.
    pub fn sample_row(&self, probes: &[Probe], rec: &mut Record) {
        let mut bin = Bin::new(self.groups.len());
        self.add_to_bin(&mut bin);
        self.push_row(&self.stored_probes(probes), rec, &bin);
    }

    fn push_row(&self, probes: &[Probe], rec: &mut Record, bin: &Bin) {
        let l = &self.ledger;
        rec.n_groups = self.groups.len();
        rec.n_probes = probes.len();
        rec.step.push(self.steps);
        rec.time.push(self.time);
        rec.kinetic_translational.push(l.kinetic_translational);
        rec.kinetic_rotational.push(l.kinetic_rotational);
        rec.stored_normal.push(l.stored_normal);
        rec.stored_hamaker.push(l.stored_hamaker);
        rec.stored_tangential.push(l.stored_tangential);
        rec.work_external.push(l.work_external);
        rec.dissipated_hysteresis.push(l.dissipated_hysteresis);
        rec.dissipated_formation.push(l.dissipated_formation);
        rec.dissipated_rupture.push(l.dissipated_rupture);
        rec.dissipated_friction.push(l.dissipated_friction);
        rec.dissipated_damping.push(l.dissipated_damping);
        rec.energy_residual.push(l.residual());
        rec.n_contacts.push(self.forces.totals.n_contacts as f64);
        rec.n_contacts_free.push(self.forces.totals.n_contacts_free as f64);
        let norm = 1.0 / bin.steps as f64;
        for g in 0..self.groups.len() {
            rec.group_force.push(vec3::scale(bin.group_force[g], norm));
            rec.group_torque.push(vec3::scale(bin.group_torque[g], norm));
            rec.group_displacement.push(self.groups[g].displacement(self.time));
            rec.group_velocity.push(self.groups[g].velocity(self.time));
            rec.structure_energy.push(self.groups[g].structure_energy());
        }
        let mut v = [0.0; 9];
        for a in 0..3 {
            for b in 0..3 {
                v[3 * a + b] = bin.virial[a][b] * norm;
            }
        }
        rec.virial.push(v);
        let p = &self.particles;
        let mut kt = [0.0; 9];
        for i in 0..p.len() {
            if p.inv_mass[i] > 0.0 {
                for a in 0..3 {
                    for b in 0..3 {
                        kt[3 * a + b] += p.mass[i] * p.velocity[i][a] * p.velocity[i][b];
                    }
                }
            }
        }
        rec.kinetic_tensor.push(kt);
        for pr in probes {
            rec.probes.push(self.probe(*pr));
        }
    }
}
