//! Observables recorded during a run: scalar time series, the energy ledger, bin-averaged
//! group forces and contact virial, and pair probes (the contact history of chosen pairs).

use crate::ledger::LOSS_MECHANISMS;
use crate::vec3::Vec3;

/// A pair whose contact history is recorded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Probe {
    pub i: usize,
    pub j: usize,
}

/// One probe sample.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ProbeSample {
    /// Approach, m.
    pub alpha: f64,
    /// Normal force (JKR + Hamaker + damping), positive repulsive, N.
    pub normal_force: f64,
    /// Magnitude of the tangential force, N.
    pub tangential_force: f64,
    /// Contact radius, m.
    pub contact_radius: f64,
    pub in_contact: bool,
}

/// Recorded rows, column by column. Row r was taken after `step[r]` steps.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Record {
    pub n_groups: usize,
    pub n_probes: usize,
    pub step: Vec<u64>,
    pub time: Vec<f64>,
    pub kinetic_translational: Vec<f64>,
    pub kinetic_rotational: Vec<f64>,
    pub stored_normal: Vec<f64>,
    pub stored_hamaker: Vec<f64>,
    pub stored_tangential: Vec<f64>,
    pub work_external: Vec<f64>,
    pub dissipated_hysteresis: Vec<f64>,
    pub dissipated_formation: Vec<f64>,
    pub dissipated_rupture: Vec<f64>,
    pub dissipated_friction: Vec<f64>,
    pub dissipated_damping: Vec<f64>,
    pub energy_residual: Vec<f64>,
    pub n_contacts: Vec<f64>,
    pub n_contacts_free: Vec<f64>,
    /// Mean over the bin of the force of the free particles on each group, `[row][group]`, N.
    pub group_force: Vec<Vec3>,
    /// Mean over the bin of the torque on each group about its centroid, N m.
    pub group_torque: Vec<Vec3>,
    /// Group displacement from its reference position at the row's time, m.
    pub group_displacement: Vec<Vec3>,
    /// Group velocity at the row's time, m/s.
    pub group_velocity: Vec<Vec3>,
    /// Energy of a dynamic group's structure (mass and spring) at the row's time, `[row][group]`, J.
    pub structure_energy: Vec<f64>,
    /// Mean over the bin of the contact virial Σ d ⊗ f_j, row-major 3×3 per row, N m.
    pub virial: Vec<[f64; 9]>,
    /// Kinetic tensor Σ m v ⊗ v of the free particles at the row's time, row-major, J.
    pub kinetic_tensor: Vec<[f64; 9]>,
    /// Probe samples `[row][probe]`.
    pub probes: Vec<ProbeSample>,
}

impl Record {
    pub fn rows(&self) -> usize {
        self.time.len()
    }

    /// The scalar columns by name (one value per row), the names the binding hands on.
    pub fn scalar_columns(&self) -> Vec<(String, &[f64])> {
        let mut out: Vec<(String, &[f64])> = vec![
            ("time".into(), &self.time),
            ("kinetic_translational".into(), &self.kinetic_translational),
            ("kinetic_rotational".into(), &self.kinetic_rotational),
            ("stored_normal".into(), &self.stored_normal),
            ("stored_hamaker".into(), &self.stored_hamaker),
            ("stored_tangential".into(), &self.stored_tangential),
            ("work_external".into(), &self.work_external),
        ];
        let losses: [&[f64]; 5] = [
            &self.dissipated_hysteresis,
            &self.dissipated_formation,
            &self.dissipated_rupture,
            &self.dissipated_friction,
            &self.dissipated_damping,
        ];
        out.extend(LOSS_MECHANISMS.iter().zip(losses).map(|(m, v)| (format!("dissipated_{m}"), v)));
        out.extend([
            ("energy_residual".into(), &self.energy_residual[..]),
            ("n_contacts".into(), &self.n_contacts[..]),
            ("n_contacts_free".into(), &self.n_contacts_free[..]),
        ]);
        out
    }
}
