//! The simulation box: an axis-aligned domain periodic along any chosen axes.
//!
//! Displacements use the minimum-image convention along periodic axes; positions are wrapped
//! into `[lo, hi)` there. Non-periodic axes are unbounded (particle walls confine the powder).

use crate::error::{require_finite, EngineError};
use crate::vec3::Vec3;

#[derive(serde::Serialize, serde::Deserialize, Debug, Clone, Copy, PartialEq)]
pub struct Domain {
    /// Lower corner, m.
    pub lo: Vec3,
    /// Upper corner, m (only used along periodic axes).
    pub hi: Vec3,
    pub periodic: [bool; 3],
}

impl Domain {
    /// A domain with no periodic axis (an open space).
    pub fn open() -> Self {
        Domain { lo: [0.0; 3], hi: [0.0; 3], periodic: [false; 3] }
    }

    pub fn validate(&self) -> Result<(), EngineError> {
        for k in 0..3 {
            require_finite(&format!("domain.lo[{k}]"), self.lo[k])?;
            require_finite(&format!("domain.hi[{k}]"), self.hi[k])?;
            if self.periodic[k] && self.hi[k] <= self.lo[k] {
                return Err(EngineError::invalid(
                    format!("domain.hi[{k}]"),
                    format!("a periodic axis needs hi > lo, got lo = {} m, hi = {} m", self.lo[k], self.hi[k]),
                ));
            }
            // hi − lo of two finite bounds can overflow to inf, and every wrap would be NaN.
            if self.periodic[k] && !self.length(k).is_finite() {
                return Err(EngineError::invalid(
                    format!("domain.hi[{k}]"),
                    format!(
                        "the periodic length hi − lo overflows, got lo = {:e} m, hi = {:e} m",
                        self.lo[k], self.hi[k]
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Box length along axis k, m.
    #[inline]
    pub fn length(&self, k: usize) -> f64 {
        self.hi[k] - self.lo[k]
    }

    /// Minimum-image displacement `b − a` ([`Images::displacement`]).
    #[inline(always)]
    pub fn displacement(&self, a: Vec3, b: Vec3) -> Vec3 {
        self.images().displacement(a, b)
    }

    /// The position wrapped into the box along periodic axes ([`Images::wrap`]).
    #[inline(always)]
    pub fn wrap(&self, x: Vec3) -> Vec3 {
        self.images().wrap(x)
    }

    /// The periodic axes' constants, for a loop over many particles or pairs.
    #[inline(always)]
    pub fn images(&self) -> Images {
        let mut m =
            Images { periodic: self.periodic, lo: self.lo, l: [0.0; 3], h: [0.0; 3], far: [0.0; 3], inner: [0.0; 3] };
        for k in 0..3 {
            let l = self.hi[k] - self.lo[k];
            m.l[k] = l;
            m.h[k] = 0.5 * l;
            m.far[k] = l + 0.5 * l;
            m.inner[k] = 0.999_999 * l;
        }
        m
    }
}

/// The box's periodic constants, computed once ([`Domain::images`]) for the minimum image and
/// the wrap of many particles: the box length `L`, `L/2`, `3L/2` and `0.999 999 L` per axis.
#[derive(Debug, Clone, Copy)]
pub struct Images {
    periodic: [bool; 3],
    lo: Vec3,
    l: Vec3,
    h: Vec3,
    far: Vec3,
    inner: Vec3,
}

impl Images {
    /// The wrap's constants per axis: whether it is periodic, the box's low corner `lo`, its
    /// length `L` and `0.999 999 L` ([`Images::wrap`]), for a wrap in lanes.
    pub(crate) fn wrap_constants(&self) -> ([bool; 3], Vec3, Vec3, Vec3) {
        (self.periodic, self.lo, self.l, self.inner)
    }

    /// Minimum-image displacement `b − a`.
    ///
    /// For wrapped positions |d| < L and `d − L round(d/L)` is one conditional shift; the
    /// general formula is kept for unwrapped input. Both give the same bits.
    #[inline(always)]
    pub fn displacement(&self, a: Vec3, b: Vec3) -> Vec3 {
        let mut d = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        for k in 0..3 {
            if self.periodic[k] {
                let (l, h) = (self.l[k], self.h[k]);
                if d[k] >= h {
                    if d[k] < self.far[k] {
                        d[k] -= l;
                    } else {
                        d[k] -= l * (d[k] / l).round();
                    }
                } else if d[k] <= -h {
                    if d[k] > -self.far[k] {
                        d[k] += l;
                    } else {
                        d[k] -= l * (d[k] / l).round();
                    }
                }
            }
        }
        d
    }

    /// The position wrapped into `[lo, hi)` along periodic axes.
    #[inline(always)]
    pub fn wrap(&self, mut x: Vec3) -> Vec3 {
        for k in 0..3 {
            if self.periodic[k] {
                let (l, inner) = (self.l[k], self.inner[k]);
                let t = x[k] - self.lo[k];
                // Away from the box edges floor(t/l) is 0 (inside) or −1 (just below): the
                // general formula's arithmetic without its division and floor.
                let mut w = if t >= 0.0 && t < inner {
                    t
                } else if t < 0.0 && t > -inner {
                    t + l
                } else {
                    t - l * (t / l).floor()
                };
                if w >= l {
                    w -= l;
                }
                x[k] = self.lo[k] + w;
            }
        }
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn minimum_image_displacement_is_at_most_half_a_box() {
        let d = Domain { lo: [0.0; 3], hi: [1.0, 1.0, 2.0], periodic: [true, false, true] };
        let r = d.displacement([0.05, 0.0, 0.1], [0.95, 3.0, 1.9]);
        assert!((r[0] + 0.1).abs() < 1e-15 && (r[1] - 3.0).abs() < 1e-15 && (r[2] + 0.2).abs() < 1e-15);
        let w = d.wrap([-0.25, -5.0, 4.5]);
        assert!((w[0] - 0.75).abs() < 1e-15 && w[1] == -5.0 && (w[2] - 0.5).abs() < 1e-15);
        assert!(d.wrap([1.0, 0.0, 0.0])[0] == 0.0);
    }

    #[test]
    fn minimum_image_equals_the_rounding_formula_bit_for_bit() {
        let d = Domain { lo: [0.0; 3], hi: [1.3e-3, 1.0, 0.4e-3], periodic: [true, false, true] };
        let mut s: u64 = 99;
        for _ in 0..100_000 {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            let u = (s >> 11) as f64 / (1u64 << 53) as f64;
            let x = (u - 0.5) * 8e-3; // up to about 3 box lengths either way
            let r = d.displacement([0.0; 3], [x, 0.0, x * 0.3]);
            for (k, v) in [(0, x), (2, x * 0.3)] {
                let l = d.length(k);
                assert_eq!(r[k].to_bits(), (v - l * (v / l).round()).to_bits());
            }
        }
        // Ties at half a box go the way `round` takes them (away from zero).
        let l = d.length(0);
        assert_eq!(d.displacement([0.0; 3], [0.5 * l, 0.0, 0.0])[0], 0.5 * l - l);
        assert_eq!(d.displacement([0.0; 3], [-0.5 * l, 0.0, 0.0])[0], -0.5 * l + l);
    }

    #[test]
    fn wrap_equals_the_floor_formula_bit_for_bit() {
        let d = Domain { lo: [-0.3e-3, 0.0, 0.1e-3], hi: [1.7e-3, 1.0, 0.5e-3], periodic: [true, false, true] };
        let mut s: u64 = 7;
        let l = d.length(0);
        let mut xs: Vec<f64> = (0..100_000)
            .map(|_| {
                s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                let u = (s >> 11) as f64 / (1u64 << 53) as f64;
                d.lo[0] + (u - 0.5) * 5.0 * l
            })
            .collect();
        // The edges, where t/l rounds: one ulp either side of lo, hi and lo − l.
        for e in [d.lo[0], d.hi[0], d.lo[0] - l, d.hi[0] + l] {
            for k in -3i64..=3 {
                xs.push(f64::from_bits((e.to_bits() as i64 + k) as u64));
            }
        }
        for x in xs {
            let t = x - d.lo[0];
            let mut w = t - l * (t / l).floor();
            if w >= l {
                w -= l;
            }
            assert_eq!(d.wrap([x, 0.0, 0.2e-3])[0].to_bits(), (d.lo[0] + w).to_bits(), "x = {x:e}");
        }
    }
}
