//! Random inputs for the unit tests: a linear congruential generator (the same numbers on
//! every machine and run).

use crate::vec3::Vec3;

/// A linear congruential generator of numbers in [0, 1).
pub(crate) struct Lcg(pub u64);

impl Lcg {
    pub fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }

    /// `n` vectors, each component `off + sc u`.
    pub fn vecs(&mut self, n: usize, sc: f64, off: f64) -> Vec<Vec3> {
        (0..n).map(|_| [off + sc * self.next(), off + sc * self.next(), off + sc * self.next()]).collect()
    }
}
