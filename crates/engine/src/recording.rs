//! Recording: bins of group forces and contact virial summed over the steps of a row, and
//! the rows of observables appended to a [`Record`].

use crate::observe::{Probe, ProbeSample, Record};
use crate::system::System;
use crate::vec3::{self, Vec3};

/// Sums over the steps of a recording bin.
#[derive(Debug, Clone, Default)]
pub(crate) struct Bin {
    group_force: Vec<Vec3>,
    group_torque: Vec<Vec3>,
    virial: [[f64; 3]; 3],
    steps: u64,
}

impl Bin {
    pub(crate) fn new(groups: usize) -> Self {
        Bin { group_force: vec![[0.0; 3]; groups], group_torque: vec![[0.0; 3]; groups], ..Default::default() }
    }
    pub(crate) fn clear(&mut self) {
        self.group_force.iter_mut().for_each(|f| *f = [0.0; 3]);
        self.group_torque.iter_mut().for_each(|f| *f = [0.0; 3]);
        self.virial = [[0.0; 3]; 3];
        self.steps = 0;
    }
}

impl System {
    /// Add the current group forces, torques and contact virial to `bin`.
    pub(crate) fn add_to_bin(&self, bin: &mut Bin) {
        let p = &self.particles;
        for (g, group) in self.groups.iter().enumerate() {
            let c = vec3::add(group.centroid, group.motion.displacement(self.time));
            let mut f = [0.0; 3];
            let mut t = [0.0; 3];
            for &i in &group.members {
                let fi = self.forces.total(i);
                vec3::add_assign(&mut f, fi);
                let r = self.config.domain.displacement(c, p.position[i]);
                vec3::add_assign(&mut t, vec3::add(vec3::cross(r, fi), self.forces.torque[i]));
            }
            vec3::add_assign(&mut bin.group_force[g], f);
            vec3::add_assign(&mut bin.group_torque[g], t);
        }
        for a in 0..3 {
            for b in 0..3 {
                bin.virial[a][b] += self.forces.virial[a][b];
            }
        }
        bin.steps += 1;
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
                s.normal_force = r.p[0] + r.p[1] + r.p[2];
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
        rec.n_contacts.push(self.forces.n_contacts as f64);
        rec.n_contacts_free.push(self.forces.n_contacts_free as f64);
        let norm = 1.0 / bin.steps as f64;
        for g in 0..self.groups.len() {
            rec.group_force.push(vec3::scale(bin.group_force[g], norm));
            rec.group_torque.push(vec3::scale(bin.group_torque[g], norm));
            rec.group_displacement.push(self.groups[g].motion.displacement(self.time));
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
