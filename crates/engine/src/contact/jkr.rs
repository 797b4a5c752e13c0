//! JKR normal contact (paper eqs. 5–7; physics.md §2), written in the contact radius `a`.
//!
//! With `w = 2Γ` (the paper's Γ is half the work of adhesion):
//! - approach `α(a) = a²/R* − sqrt(2π w a / E*)`,
//! - force on the JKR curve `P(a) = 4E*a³/(3R*) − sqrt(8π w E* a³)`,
//! - force at fixed `a` (Hertz plus flat punch) `P = 2E*aα − (2/3)E*a³/R*`,
//! - energy release rate at the edge `G(a, α) = E*(a²/R* − α)²/(2πa)`; equilibrium is `G = w`,
//! - pull-off force `Pc = 3πΓR*`, largest tensile approach `α_f = (3Pc²/(16R*E*²))^(1/3)`.
//!
//! The elastic energy of a contact of radius `a` at approach `α` is
//! `U_el = E*(aα² − (2/3)a³α/R* + a⁵/(5R*²))`: its α-derivative is the fixed-`a` force and its
//! a-derivative is `2πa·G`, so `U_el − wπa²` is stationary exactly on the JKR curve.
//! `w = 0` gives Hertz without any division by zero.

use std::f64::consts::PI;

/// Pull-off force `Pc = 3πΓR*`, N.
#[inline]
pub fn pull_off_force(gamma: f64, r_star: f64) -> f64 {
    3.0 * PI * gamma * r_star
}

/// Largest tensile approach `α_f = (3Pc²/(16R*E*²))^(1/3)`, m (positive number).
#[inline]
pub fn alpha_f(pc: f64, r_star: f64, e_star: f64) -> f64 {
    (3.0 * pc * pc / (16.0 * r_star * e_star * e_star)).cbrt()
}

/// Approach on the JKR curve at contact radius `a`.
#[inline]
pub fn approach_of_radius(a: f64, r: f64, e: f64, w: f64) -> f64 {
    a * a / r - (2.0 * PI * w * a / e).sqrt()
}

/// Force on the JKR curve at contact radius `a` (positive repulsive).
#[inline]
pub fn force_of_radius(a: f64, r: f64, e: f64, w: f64) -> f64 {
    4.0 * e * a.powi(3) / (3.0 * r) - (8.0 * PI * w * e * a.powi(3)).sqrt()
}

/// Force at fixed contact radius `a` and approach `α`: `P = 2E*aα − (2/3)E*a³/R*`.
#[inline]
pub fn force_at_fixed_radius(a: f64, alpha: f64, r: f64, e: f64) -> f64 {
    2.0 * e * a * alpha - 2.0 / 3.0 * e * (a * a * a) / r
}

/// Energy release rate at the contact edge, `G = E*(a²/R* − α)²/(2πa)`, J/m².
#[inline]
pub fn energy_release_rate(a: f64, alpha: f64, r: f64, e: f64) -> f64 {
    if a <= 0.0 {
        return 0.0;
    }
    let d = a * a / r - alpha;
    e * d * d / (2.0 * PI * a)
}

/// Elastic energy of a contact of radius `a` at approach `α`, J.
#[inline]
pub fn elastic_energy(a: f64, alpha: f64, r: f64, e: f64) -> f64 {
    // The powers as written out (a⁵ = a·(a²)²), so that the lanes (contact::lanes) can do the
    // same operations.
    let a2 = a * a;
    e * (a * alpha * alpha - 2.0 / 3.0 * (a * a2) * alpha / r + a * (a2 * a2) / (5.0 * r * r))
}

/// Contact radius at the fold of α(a), where `α = −α_f`: `a_m³ = πwR*²/(8E*)`.
#[inline]
pub fn fold_radius(r: f64, e: f64, w: f64) -> f64 {
    (PI * w * r * r / (8.0 * e)).cbrt()
}

/// Approach at which the force on the curve reaches −Pc (the pull-off point under load
/// control): `a³ = 3R*Pc/(4E*)`. It is −0.480750 α_f.
pub fn pull_off_approach(r: f64, e: f64, w: f64) -> f64 {
    let pc = 1.5 * PI * w * r;
    let a = (3.0 * r * pc / (4.0 * e)).cbrt();
    approach_of_radius(a, r, e, w)
}

/// A JKR curve of one pair and one Γ, with the constants of its root finder precomputed
/// (built once per pair at neighbour rebuilds, so the hot loop needs no cube root).
#[derive(serde::Serialize, serde::Deserialize, Debug, Clone, Copy, PartialEq, Default)]
pub struct JkrCurve {
    pub r: f64,
    pub e: f64,
    /// Work of adhesion w = 2Γ, J/m².
    pub w: f64,
    /// sqrt(2πw/E*).
    pub(crate) c: f64,
    /// 1/R*.
    pub(crate) inv_r: f64,
    /// sqrt of the fold radius.
    pub(crate) t_m: f64,
    /// Approach at the fold, −α_f.
    pub(crate) alpha_min: f64,
}

impl JkrCurve {
    pub fn new(r: f64, e: f64, w: f64) -> Self {
        if w <= 0.0 {
            return JkrCurve { r, e, w: 0.0, c: 0.0, inv_r: 1.0 / r, t_m: 0.0, alpha_min: 0.0 };
        }
        let a_m = fold_radius(r, e, w);
        JkrCurve {
            r,
            e,
            w,
            c: (2.0 * PI * w / e).sqrt(),
            inv_r: 1.0 / r,
            t_m: a_m.sqrt(),
            alpha_min: -3.0 * a_m * a_m / r,
        }
    }

    /// Approach below which the curve has no contact, −α_f (0 without adhesion).
    pub fn alpha_min(&self) -> f64 {
        self.alpha_min
    }

    /// The displacement-stable contact radius (the larger root of α(a) = α) for α ≥ −α_f;
    /// `None` below −α_f (no contact can exist there). `guess` (e.g. the last step's radius)
    /// only speeds up convergence; any value works.
    ///
    /// Newton's method on the quartic `g(t) = t⁴/R* − ct − α` in `t = sqrt(a)`
    /// (c = sqrt(2πw/E*)), which is increasing and convex for t ≥ t_m: iterates started right
    /// of the root decrease monotonically onto it.
    pub fn stable_radius(&self, alpha: f64, guess: f64) -> Option<f64> {
        let (mut t, mut gt) = match self.newton_start(alpha, guess) {
            Ok(start) => start,
            Err(done) => return done,
        };
        for _ in 0..NEWTON_LIMIT {
            if !self.newton_step(alpha, &mut t, &mut gt) {
                break;
            }
        }
        Some(t * t)
    }

    /// [`JkrCurve::stable_radius`] of several curves, approaches and guesses at once, to the
    /// same bits: the Newton iterations of every root in one loop, so that the core overlaps
    /// their dependent chains of divisions (a branch reversal needs three roots).
    pub fn stable_radii<const N: usize>(
        curves: [&JkrCurve; N],
        alphas: [f64; N],
        guesses: [f64; N],
    ) -> [Option<f64>; N] {
        let mut out = [None; N];
        let mut state = [(0.0, 0.0); N];
        let mut started = [false; N];
        for l in 0..N {
            match curves[l].newton_start(alphas[l], guesses[l]) {
                Ok(start) => (state[l], started[l]) = (start, true),
                Err(done) => out[l] = done,
            }
        }
        let mut active = started;
        for _ in 0..NEWTON_LIMIT {
            let mut any = false;
            for l in 0..N {
                if active[l] {
                    let (t, gt) = &mut state[l];
                    active[l] = curves[l].newton_step(alphas[l], t, gt);
                    any |= active[l];
                }
            }
            if !any {
                break;
            }
        }
        for l in 0..N {
            if started[l] {
                out[l] = Some(state[l].0 * state[l].0);
            }
        }
        out
    }

    /// The quartic `g(t)` at approach α.
    #[inline(always)]
    fn g(&self, alpha: f64, t: f64) -> f64 {
        let t2 = t * t;
        t2 * t2 * self.inv_r - self.c * t - alpha
    }

    /// `g'(t)`.
    #[inline(always)]
    fn gp(&self, t: f64) -> f64 {
        4.0 * t * t * t * self.inv_r - self.c
    }

    /// Where the root finder starts, `(t, g(t))` right of the root: the guess if it is, one
    /// Newton step from it if it is left of the root (convexity puts that step right of the
    /// root), else a doubling bracket. `Err` holds the answer when no iteration is needed
    /// (no adhesion, or at or below the fold).
    #[inline(always)]
    fn newton_start(&self, alpha: f64, guess: f64) -> Result<(f64, f64), Option<f64>> {
        if self.w <= 0.0 {
            return Err(if alpha >= 0.0 { Some((self.r * alpha).sqrt()) } else { None });
        }
        if alpha <= self.alpha_min {
            // Within rounding of the fold (α_f computed from Pc differs in the last bits) the
            // root is the fold itself; below it there is none.
            return Err(if alpha >= self.alpha_min * (1.0 + 1e-12) { Some(self.t_m * self.t_m) } else { None });
        }
        let t_m = self.t_m;
        let mut t = if guess.is_finite() && guess > t_m * t_m { guess.sqrt() } else { t_m * 1.5 };
        let mut gt = self.g(alpha, t);
        if gt < 0.0 {
            let slope = self.gp(t);
            let next = t - gt / slope;
            if slope > 0.0 && next.is_finite() && next > t {
                t = next;
            }
            gt = self.g(alpha, t);
            while gt < 0.0 {
                t *= 2.0;
                gt = self.g(alpha, t);
            }
        }
        Ok((t, gt))
    }

    /// One Newton step from `t` (with `gt = g(t)`); `false` when the root is reached (`t`
    /// then holds it).
    #[inline(always)]
    fn newton_step(&self, alpha: f64, t: &mut f64, gt: &mut f64) -> bool {
        if *gt <= 0.0 {
            return false;
        }
        let slope = self.gp(*t);
        let step = *gt / slope;
        let next = (*t - step).max(self.t_m);
        if !(next < *t) {
            return false;
        }
        *t = next;
        // Newton's error after this step is (g''/2g')·step² with g'' = 12t²/R*: once it is
        // below 1e-15 t (a few ulps) the root is reached and the check of g(t) skipped.
        if 6.0 * *t * *t * self.inv_r * step * step <= 1e-15 * *t * slope {
            return false;
        }
        *gt = self.g(alpha, *t);
        // (Written as the negation, so that a NaN step goes on as the loop always did.)
        !(step <= 1e-16 * *t)
    }
}

/// Newton steps at most of the root finder.
const NEWTON_LIMIT: usize = 200;

/// The displacement-stable contact radius at approach α (see [`JkrCurve::stable_radius`]).
pub fn stable_radius(alpha: f64, r: f64, e: f64, w: f64, guess: f64) -> Option<f64> {
    JkrCurve::new(r, e, w).stable_radius(alpha, guess)
}

/// Cube root of `x ≥ 0` from a nearby `guess` (e.g. last step's value), to the last bits; falls
/// back to `f64::cbrt` without a usable guess. Within 1e-3 of the guess it sums the binomial
/// series (one division); farther, Halley's method, whose relative error goes as ε → (2/3)ε³,
/// so that a step below 5e-6 leaves an error below 1e-16.
#[inline]
pub fn cbrt_near(x: f64, guess: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if !(guess > 0.0 && guess.is_finite()) {
        return x.cbrt();
    }
    // Close to the guess, the binomial series (1 + e)^(1/3) = 1 + e/3 − e²/9 + 5e³/81 −
    // 10e⁴/243 + …: for |e| < 1e-3 the first omitted term, (22/729)e⁵, is below 3.1e-17.
    let e = x / (guess * guess * guess) - 1.0;
    if e.abs() < 1e-3 {
        return guess * (1.0 + e * (1.0 / 3.0 + e * (-1.0 / 9.0 + e * (5.0 / 81.0 + e * (-10.0 / 243.0)))));
    }
    let mut a = guess;
    for _ in 0..8 {
        let a3 = a * a * a;
        let next = a * (a3 + 2.0 * x) / (2.0 * a3 + x);
        let step = next - a;
        a = next;
        if step.abs() <= 5e-6 * a {
            return a; // the error left is below (2/3)(5e-6)³ < 1e-16
        }
    }
    x.cbrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    // A default-material pair of 40 µm spheres, Γ = 0.32 J/m².
    const R: f64 = 20e-6;
    const E: f64 = 3.868_862_1e10;
    const W: f64 = 0.64;

    fn pc() -> f64 {
        pull_off_force(W / 2.0, R)
    }
    fn af() -> f64 {
        alpha_f(pc(), R, E)
    }
    fn force(alpha: f64) -> f64 {
        let a = stable_radius(alpha, R, E, W, f64::NAN).unwrap();
        force_of_radius(a, R, E, W)
    }
    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs()
    }

    /// Bisection on [a_m, hi] in exact-as-possible arithmetic: the reference root finder.
    fn bracketed_root(alpha: f64) -> f64 {
        let a_m = fold_radius(R, E, W);
        let mut lo = a_m;
        let mut hi = a_m * 2.0;
        while approach_of_radius(hi, R, E, W) < alpha {
            hi *= 2.0;
        }
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if mid <= lo || mid >= hi {
                break;
            }
            if approach_of_radius(mid, R, E, W) < alpha {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    }

    #[test]
    fn roots_found_together_are_the_roots_found_one_by_one() {
        // Curves of several Γ (and none), approaches from below the fold to deep loading,
        // guesses good, poor, absent: stable_radii returns each stable_radius, bit for bit.
        let curves = [JkrCurve::new(R, E, W), JkrCurve::new(R, E, 10.0 * W), JkrCurve::new(R, E, 0.0)];
        let (mut checked, mut st) = (0, 11u64);
        let mut draw = || {
            st = st.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (st >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..2000 {
            let k: [&JkrCurve; 3] = std::array::from_fn(|_| &curves[(draw() * 3.0) as usize]);
            let alphas: [f64; 3] = std::array::from_fn(|_| af() * (6.0 * draw() - 2.0));
            let guesses: [f64; 3] = std::array::from_fn(|_| match (draw() * 4.0) as usize {
                0 => f64::NAN,
                1 => 0.0,
                _ => 1e-6 * 3.0 * draw(),
            });
            let together = JkrCurve::stable_radii(k, alphas, guesses);
            for l in 0..3 {
                let alone = k[l].stable_radius(alphas[l], guesses[l]);
                assert_eq!(together[l].map(f64::to_bits), alone.map(f64::to_bits), "{alphas:?} {guesses:?}");
                checked += alone.is_some() as usize;
            }
        }
        assert!(checked > 3000, "too few roots: {checked}");
    }

    #[test]
    fn jkr_force_at_zero_approach_is_minus_eight_ninths_pc() {
        assert!(rel(force(0.0), -8.0 / 9.0 * pc()) < 1e-9);
    }

    #[test]
    fn jkr_pull_off_force_is_reached_at_minus_0_480750_alpha_f() {
        let alpha = pull_off_approach(R, E, W);
        assert!(rel(alpha / af(), -0.480750) < 1e-6, "{}", alpha / af());
        assert!(rel(force(alpha), -pc()) < 1e-9);
    }

    #[test]
    fn jkr_force_at_minus_alpha_f_is_minus_five_ninths_pc() {
        assert!(rel(force(-af()), -5.0 / 9.0 * pc()) < 1e-9);
        assert!(stable_radius(-af() * (1.0 + 1e-9), R, E, W, f64::NAN).is_none());
    }

    #[test]
    fn jkr_force_vanishes_at_1_211414_alpha_f() {
        // Zero force: 4E*a³/(3R) = sqrt(8πwE*a³) → a³ = 9πwR²/(2E*).
        let a0 = (9.0 * PI * W * R * R / (2.0 * E)).cbrt();
        let alpha0 = approach_of_radius(a0, R, E, W);
        assert!(rel(alpha0 / af(), 1.211414) < 1e-6, "{}", alpha0 / af());
        assert!(force(alpha0).abs() < 1e-9 * pc());
    }

    #[test]
    fn fold_of_alpha_of_a_is_at_minus_alpha_f() {
        let a_m = fold_radius(R, E, W);
        assert!(rel(approach_of_radius(a_m, R, E, W), -af()) < 1e-12);
    }

    #[test]
    fn jkr_tends_to_hertz_as_gamma_vanishes() {
        let alpha: f64 = 1e-8;
        let hertz = 4.0 / 3.0 * E * R.sqrt() * alpha.powf(1.5);
        for w in [1e-6, 1e-9, 1e-12] {
            let a = stable_radius(alpha, R, E, w, f64::NAN).unwrap();
            let p = force_of_radius(a, R, E, w);
            // Leading-order relative correction to Hertz: sqrt(2πwa/E*)/α.
            let scale = (2.0 * PI * w * (R * alpha).sqrt() / E).sqrt() / alpha;
            assert!(rel(p, hertz) < 10.0 * scale, "w = {w}: {} vs {scale}", rel(p, hertz));
        }
        let a = stable_radius(alpha, R, E, 0.0, f64::NAN).unwrap();
        assert!(rel(force_of_radius(a, R, E, 0.0), hertz) < 1e-14);
        assert_eq!(stable_radius(-1e-12, R, E, 0.0, 0.0), None);
    }

    #[test]
    fn stable_radius_agrees_with_bracketed_root_finder() {
        let af = af();
        let n = 2000;
        for k in 0..=n {
            // log-spaced and linear points over [−α_f, 100 α_f], fold included exactly.
            let alpha = -af + (101.0 * af) * (k as f64 / n as f64).powi(3);
            let a = stable_radius(alpha, R, E, W, f64::NAN).unwrap();
            let reference = if k == 0 { fold_radius(R, E, W) } else { bracketed_root(alpha) };
            let tol = if k == 0 { 1e-15 } else { 1e-12 };
            assert!(rel(a, reference) < tol, "alpha/af = {}: {} vs {}", alpha / af, a, reference);
            // A warm start from any side gives the same root: to 1e-12, or, next to the fold
            // where dα/da → 0 and the root is ill-conditioned, to rounding in α (backward error).
            for guess in [a * 0.5, a * 0.999, a * 1.001, a * 3.0] {
                let b = stable_radius(alpha, R, E, W, guess).unwrap();
                let backward = (approach_of_radius(b, R, E, W) - alpha).abs() / af;
                assert!(rel(b, a) < 1e-12 || backward < 1e-14, "guess {guess}: {b} vs {a} ({backward:e})");
            }
        }
    }

    #[test]
    fn cube_root_from_a_guess_agrees_with_cbrt() {
        for x in [1e-30, 3.7e-18, 1.0, 8.0, 5e12] {
            for g in [0.5, 0.99, 0.9995, 0.99999, 1.0, 1.0001, 1.0009, 1.01, 2.0] {
                let r = cbrt_near(x, g * x.cbrt());
                assert!((r / x.cbrt() - 1.0).abs() < 4e-16, "{x} {g}");
            }
            assert_eq!(cbrt_near(x, f64::NAN), x.cbrt());
        }
        assert_eq!(cbrt_near(0.0, 1.0), 0.0);
    }

    #[test]
    fn force_at_fixed_radius_equals_curve_force_on_the_curve() {
        for alpha in [-0.9 * af(), -0.3 * af(), 0.0, 2.0 * af(), 50.0 * af()] {
            let a = stable_radius(alpha, R, E, W, f64::NAN).unwrap();
            assert!((force_at_fixed_radius(a, alpha, R, E) - force_of_radius(a, R, E, W)).abs() < 1e-9 * pc());
            assert!(rel(energy_release_rate(a, alpha, R, E), W) < 1e-9);
        }
    }

    #[test]
    fn elastic_energy_derivatives_are_force_and_release_rate() {
        let a = 1.3 * fold_radius(R, E, W);
        let alpha = 0.4 * af();
        let h = 1e-6 * af();
        let dua = (elastic_energy(a, alpha + h, R, E) - elastic_energy(a, alpha - h, R, E)) / (2.0 * h);
        assert!(rel(dua, force_at_fixed_radius(a, alpha, R, E)) < 1e-6);
        let ha = 1e-6 * a;
        let dub = (elastic_energy(a + ha, alpha, R, E) - elastic_energy(a - ha, alpha, R, E)) / (2.0 * ha);
        assert!(rel(dub, 2.0 * PI * a * energy_release_rate(a, alpha, R, E)) < 1e-6);
    }

    #[test]
    fn single_gamma_cycle_energy_is_0_935503_pc_alpha_f() {
        // Loss = U(−α_f) − U(0) on the curve (jump in at α = 0, jump out at −α_f).
        let u = |alpha: f64| {
            let a = stable_radius(alpha, R, E, W, f64::NAN).unwrap();
            elastic_energy(a, alpha, R, E) - W * PI * a * a
        };
        let loss = u(-af()) - u(0.0);
        assert!(rel(loss / (pc() * af()), 0.935503) < 1e-6, "{}", loss / (pc() * af()));
        let exact = 4.0 / 45.0 + 8.0 * 2f64.powf(2.0 / 3.0) / 15.0;
        assert!(rel(loss / (pc() * af()), exact) < 1e-9);
    }
}
