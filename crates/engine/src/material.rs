//! Materials and the mixed constants of a pair of materials (physics.md §1); the constants of
//! a pair of particles, which need the JKR law, are `contact::PairConstants`.
//!
//! `1/E* = (1−ν_i²)/E_i + (1−ν_j²)/E_j`, `1/G* = (2−ν_i)/G_i + (2−ν_j)/G_j`,
//! `1/R* = 1/R_i + 1/R_j`, `1/m* = 1/m_i + 1/m_j` (a wall particle has infinite mass).
//! Γ is the paper's energy release rate: pull-off force `Pc = 3πΓR*`, work of adhesion `w = 2Γ`.
//! Between different materials Γa, Γr and μ mix by the geometric mean (our choice; the paper
//! uses one material throughout).

use crate::error::{require_non_negative, require_positive, EngineError};

/// Material parameters, SI units. Defaults: the paper's Table 1 (silica-like).
#[derive(serde::Serialize, serde::Deserialize, Debug, Clone, Copy, PartialEq)]
pub struct Material {
    /// Young's modulus E, Pa (default 68.95e9).
    pub young: f64,
    /// Shear modulus G, Pa (default 25.92e9).
    pub shear: f64,
    /// Poisson's ratio ν, in (−1, 0.5) (default 0.33).
    pub poisson: f64,
    /// Density ρ, kg/m³ (default 2700).
    pub density: f64,
    /// Energy release rate while the contact advances, Γa, J/m² (default 0.32).
    pub gamma_a: f64,
    /// Energy release rate while the contact recedes, Γr ≥ Γa, J/m² (default 3.2).
    pub gamma_r: f64,
    /// Sliding friction coefficient μ (default 0.3).
    pub friction: f64,
}

impl Default for Material {
    fn default() -> Self {
        Material {
            young: 68.95e9,
            shear: 25.92e9,
            poisson: 0.33,
            density: 2700.0,
            gamma_a: 0.32,
            gamma_r: 3.2,
            friction: 0.3,
        }
    }
}

impl Material {
    /// Validate every field; the error names the field as `prefix.field`.
    pub fn validate(&self, prefix: &str) -> Result<(), EngineError> {
        let name = |f: &str| format!("{prefix}.{f}");
        require_positive(&name("young"), self.young)?;
        require_positive(&name("shear"), self.shear)?;
        require_positive(&name("density"), self.density)?;
        if !(self.poisson.is_finite() && self.poisson > -1.0 && self.poisson < 0.5) {
            return Err(EngineError::invalid(name("poisson"), format!("must lie in (-1, 0.5), got {}", self.poisson)));
        }
        require_non_negative(&name("gamma_a"), self.gamma_a)?;
        require_non_negative(&name("gamma_r"), self.gamma_r)?;
        if self.gamma_r < self.gamma_a {
            return Err(EngineError::invalid(
                name("gamma_r"),
                format!("must be >= gamma_a ({}), got {}", self.gamma_a, self.gamma_r),
            ));
        }
        require_non_negative(&name("friction"), self.friction)?;
        Ok(())
    }
}

/// Constants of a pair of materials that do not depend on the particle sizes.
#[derive(serde::Serialize, serde::Deserialize, Debug, Clone, Copy, PartialEq)]
pub struct MaterialPair {
    pub e_star: f64,
    pub g_star: f64,
    pub gamma_a: f64,
    pub gamma_r: f64,
    pub friction: f64,
}

impl MaterialPair {
    pub fn mix(a: &Material, b: &Material) -> Self {
        let inv_e = (1.0 - a.poisson * a.poisson) / a.young + (1.0 - b.poisson * b.poisson) / b.young;
        let inv_g = (2.0 - a.poisson) / a.shear + (2.0 - b.poisson) / b.shear;
        MaterialPair {
            e_star: 1.0 / inv_e,
            g_star: 1.0 / inv_g,
            gamma_a: (a.gamma_a * b.gamma_a).sqrt(),
            gamma_r: (a.gamma_r * b.gamma_r).sqrt(),
            friction: (a.friction * b.friction).sqrt(),
        }
    }
}

/// Mixed constants of every pair of materials, indexed `[i * n + j]`, built once.
#[derive(serde::Serialize, serde::Deserialize, Debug, Clone)]
pub struct MaterialTable {
    n: usize,
    pairs: Vec<MaterialPair>,
}

impl MaterialTable {
    pub fn new(materials: &[Material]) -> Self {
        let n = materials.len();
        let mut pairs = Vec::with_capacity(n * n);
        for a in materials {
            for b in materials {
                pairs.push(MaterialPair::mix(a, b));
            }
        }
        MaterialTable { n, pairs }
    }
    #[inline]
    pub fn get(&self, i: usize, j: usize) -> &MaterialPair {
        &self.pairs[i * self.n + j]
    }
    pub fn iter(&self) -> impl Iterator<Item = &MaterialPair> {
        self.pairs.iter()
    }
}

/// Mass of a sphere, kg.
pub fn sphere_mass(density: f64, radius: f64) -> f64 {
    density * 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3)
}

/// Moment of inertia of a solid sphere of `mass` and `radius` about a diameter, (2/5) m R², kg m².
pub fn sphere_inertia(mass: f64, radius: f64) -> f64 {
    0.4 * mass * radius * radius
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn effective_modulus_of_identical_materials_is_half_plane_strain_modulus() {
        let m = Material::default();
        let p = MaterialPair::mix(&m, &m);
        let expected = m.young / (2.0 * (1.0 - m.poisson * m.poisson));
        assert!((p.e_star / expected - 1.0).abs() < 1e-14);
        let g_expected = m.shear / (2.0 * (2.0 - m.poisson));
        assert!((p.g_star / g_expected - 1.0).abs() < 1e-14);
    }

    #[test]
    fn bad_material_values_are_rejected_by_name() {
        let bad = [
            (Material { young: 0.0, ..Default::default() }, "m.young"),
            (Material { shear: -1.0, ..Default::default() }, "m.shear"),
            (Material { density: f64::NAN, ..Default::default() }, "m.density"),
            (Material { poisson: 0.5, ..Default::default() }, "m.poisson"),
            (Material { poisson: -1.0, ..Default::default() }, "m.poisson"),
            (Material { gamma_r: 0.1, ..Default::default() }, "m.gamma_r"),
            (Material { gamma_a: f64::INFINITY, ..Default::default() }, "m.gamma_a"),
            (Material { friction: -0.1, ..Default::default() }, "m.friction"),
        ];
        for (mat, name) in bad {
            match mat.validate("m") {
                Err(EngineError::InvalidParameter { name: n, .. }) => assert_eq!(n, name),
                other => panic!("{name}: expected an error, got {other:?}"),
            }
        }
        assert!(Material::default().validate("m").is_ok());
    }
}
