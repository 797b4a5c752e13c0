//! Particle storage: structure of arrays behind one owner.
//!
//! These arrays hold the particles between steps; during a step their state lives in
//! `blocks::Block`s (`system::loading` fills and writes back).
//!
//! Free particles integrate by velocity Verlet; members of a rigid group (walls, teeth, piston
//! discs) follow the group's prescribed motion and have infinite mass (`inv_mass = 0`).

use crate::vec3::Vec3;

/// Marker of a free particle in [`Particles::group`].
pub const FREE: u32 = u32::MAX;

#[derive(serde::Serialize, serde::Deserialize, Debug, Clone, Default, PartialEq)]
pub struct Particles {
    /// Positions, m (wrapped into the box along periodic axes).
    pub position: Vec<Vec3>,
    /// Velocities, m/s.
    pub velocity: Vec<Vec3>,
    /// Angular velocities, rad/s.
    pub omega: Vec<Vec3>,
    /// Radii, m.
    pub radius: Vec<f64>,
    /// Masses, kg (of the material's density; a group member's counts as infinite).
    pub mass: Vec<f64>,
    /// 1/m, 1/kg; 0 for group members.
    pub inv_mass: Vec<f64>,
    /// 1/I with I = (2/5)mR², 1/(kg m²); 0 for group members.
    pub inv_inertia: Vec<f64>,
    /// Index into the material list.
    pub material: Vec<u32>,
    /// Index of the rigid group, or [`FREE`].
    pub group: Vec<u32>,
}

impl Particles {
    pub fn len(&self) -> usize {
        self.position.len()
    }
    pub fn is_empty(&self) -> bool {
        self.position.is_empty()
    }
    #[inline]
    pub fn is_free(&self, i: usize) -> bool {
        self.group[i] == FREE
    }
}
