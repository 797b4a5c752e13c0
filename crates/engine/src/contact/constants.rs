//! The constants of one pair of particles (physics.md §1): the materials' mixed constants
//! (`material::MaterialPair`) with R*, m* and the JKR branch constants Pc = 3πΓR* and α_f.

use super::jkr;
use crate::material::MaterialPair;

/// Every constant of one pair of particles, derived from the materials and the radii/masses.
#[derive(serde::Serialize, serde::Deserialize, Debug, Clone, Copy, PartialEq)]
pub struct PairConstants {
    /// Effective radius R*, m.
    pub r_star: f64,
    /// Effective mass m*, kg (infinite mass of a wall particle counts as 1/m = 0).
    pub m_star: f64,
    /// Effective modulus E*, Pa.
    pub e_star: f64,
    /// Effective shear modulus G*, Pa.
    pub g_star: f64,
    pub gamma_a: f64,
    pub gamma_r: f64,
    pub friction: f64,
    /// Pull-off force of the advancing branch, `3πΓaR*`, N.
    pub pc_a: f64,
    /// Pull-off force of the receding branch, `3πΓrR*`, N.
    pub pc_r: f64,
    /// Largest tensile approach on the advancing branch, m.
    pub alpha_f_a: f64,
    /// Largest tensile approach on the receding branch, m.
    pub alpha_f_r: f64,
    /// JKR curves of the advancing (Γa) and receding (Γr) branches.
    pub curve_a: jkr::JkrCurve,
    pub curve_r: jkr::JkrCurve,
}

impl PairConstants {
    pub fn new(m: &MaterialPair, r_i: f64, r_j: f64, inv_m_i: f64, inv_m_j: f64) -> Self {
        let r_star = r_i * r_j / (r_i + r_j);
        let inv_m = inv_m_i + inv_m_j;
        let pc_a = jkr::pull_off_force(m.gamma_a, r_star);
        let pc_r = jkr::pull_off_force(m.gamma_r, r_star);
        PairConstants {
            r_star,
            m_star: if inv_m > 0.0 { 1.0 / inv_m } else { f64::INFINITY },
            e_star: m.e_star,
            g_star: m.g_star,
            gamma_a: m.gamma_a,
            gamma_r: m.gamma_r,
            friction: m.friction,
            pc_a,
            pc_r,
            alpha_f_a: jkr::alpha_f(pc_a, r_star, m.e_star),
            alpha_f_r: jkr::alpha_f(pc_r, r_star, m.e_star),
            curve_a: jkr::JkrCurve::new(r_star, m.e_star, 2.0 * m.gamma_a),
            curve_r: jkr::JkrCurve::new(r_star, m.e_star, 2.0 * m.gamma_r),
        }
    }
    /// Work of adhesion of the advancing branch, `w = 2Γa`, J/m².
    #[inline]
    pub fn w_a(&self) -> f64 {
        2.0 * self.gamma_a
    }
    /// Work of adhesion of the receding branch, `w = 2Γr`, J/m².
    #[inline]
    pub fn w_r(&self) -> f64 {
        2.0 * self.gamma_r
    }
}
