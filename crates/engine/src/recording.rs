//! Recording bins: group forces and contact virial summed over the steps of a row (the rows
//! themselves are appended by `system::rows`).

use crate::vec3::{self, Vec3};

/// Sums over the steps of a recording bin.
#[derive(serde::Serialize, serde::Deserialize, Debug, Clone, Default)]
pub(crate) struct Bin {
    pub(crate) group_force: Vec<Vec3>,
    pub(crate) group_torque: Vec<Vec3>,
    pub(crate) virial: [[f64; 3]; 3],
    pub(crate) steps: u64,
}

impl Bin {
    pub(crate) fn new(groups: usize) -> Self {
        Bin { group_force: vec![[0.0; 3]; groups], group_torque: vec![[0.0; 3]; groups], ..Default::default() }
    }
    /// Add one step: each group's `[force, torque]` ([`combine`]) and the virial.
    pub(crate) fn add_step(&mut self, totals: &[[Vec3; 2]], virial: &[[f64; 3]; 3]) {
        for (g, t) in totals.iter().enumerate() {
            vec3::add_assign(&mut self.group_force[g], t[0]);
            vec3::add_assign(&mut self.group_torque[g], t[1]);
        }
        for a in 0..3 {
            for b in 0..3 {
                self.virial[a][b] += virial[a][b];
            }
        }
        self.steps += 1;
    }

    pub(crate) fn clear(&mut self) {
        self.group_force.iter_mut().for_each(|f| *f = [0.0; 3]);
        self.group_torque.iter_mut().for_each(|f| *f = [0.0; 3]);
        self.virial = [[0.0; 3]; 3];
        self.steps = 0;
    }
}

/// Each group's `[force, torque]` from per-chunk sums `partials` (chunk-major, `[force,
/// torque]` per group), combined in chunk order.
pub(crate) fn combine(partials: &[[Vec3; 2]], n_groups: usize) -> Vec<[Vec3; 2]> {
    let mut totals = Vec::new();
    combine_into(partials, n_groups, &mut totals);
    totals
}

/// [`combine`] into `totals` (refilled in place: a step's combine allocates nothing).
pub(crate) fn combine_into(partials: &[[Vec3; 2]], n_groups: usize, totals: &mut Vec<[Vec3; 2]>) {
    totals.clear();
    totals.resize(n_groups, [vec3::ZERO; 2]);
    for chunk in partials.chunks(n_groups.max(1)) {
        for (g, s) in chunk.iter().enumerate() {
            vec3::add_assign(&mut totals[g][0], s[0]);
            vec3::add_assign(&mut totals[g][1], s[1]);
        }
    }
}

/// What a group member at `x` with total force `f` and contact torque `torque` adds to its
/// group: `[force, torque about centre]`, N and N m (`images`: the domain's, made once for
/// a loop over the members).
#[inline]
pub(crate) fn member_terms(f: Vec3, torque: Vec3, x: Vec3, centre: Vec3, images: &crate::domain::Images) -> [Vec3; 2] {
    let r = images.displacement(centre, x);
    [f, vec3::add(vec3::cross(r, f), torque)]
}
