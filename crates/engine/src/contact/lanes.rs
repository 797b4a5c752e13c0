//! Steady contacts in lanes: [`super::interact`] for [`LANES`] pairs at once, without branches,
//! in the eight lanes of two AVX registers ([`crate::simd`]; x86-64 with AVX2, detected at run
//! time).
//!
//! A pair is *steady* when it stays in contact on its switch-mode branch (no reversal, no
//! break: physics.md §2) and the warm starts of the JKR root (Newton from last step's radius,
//! paper eq. 5 in `t = √a`) and of the Thornton–Yin stiffness radius (the binomial series of
//! the cube root, paper eqs. 8–10) converge as they do from one step to the next. Every lane
//! does the arithmetic of the scalar laws ([`super::hysteresis`], [`super::jkr`],
//! [`super::thornton_yin`]) operation for operation, with the branches of those laws turned
//! into selections: a lane's result is the scalar result to the last bit. Contacts that
//! reverse their branch this step ([`pair_reverses`], tested on the state before the step) go
//! to the lanes together, eight at a time, through the same kernel with the reversal's three
//! roots (`hysteresis::reversal`) in place of the one. With pinned hysteresis (physics.md §2)
//! the same contacts go to the lanes, with no reversal queue: the radius held between both
//! curves' roots at α, the edge's recession booked, the pull-off force of the edge's
//! effective Γ (`hysteresis::advance`'s pinned mode). A lane that leaves its path (a break, a
//! root the warm start does not reach) is reported, and the pair loop evaluates it with
//! [`super::interact`] from the table's state, which the lanes never write (tests/lanes.rs
//! compares both on random contacts).

use super::hysteresis::Branch;
use super::thornton_yin::SpringRescale;
use super::{
    ContactModel, Hysteresis, Losses, PairConstants, PairForces, PairGeometry, PairState, Separation, TangentialLaw,
};
#[cfg(target_arch = "x86_64")]
use crate::simd::{F8, M8};
use crate::vec3::Vec3;
use std::f64::consts::PI;
#[cfg(target_arch = "x86_64")]
use std::ops::Not;

/// Pairs evaluated together.
pub const LANES: usize = 8;

/// The geometry of [`LANES`] pairs stored by field, each field's lanes side by side, so that
/// the kernel loads a field's lanes at once instead of gathering them pair by pair (the pair
/// loop writes each pair's geometry here as it makes it: `forces::LaneQueue`).
#[derive(Debug, Clone, Copy, Default)]
#[repr(C, align(64))]
pub struct LaneGeometry {
    /// [`PairGeometry::alpha`] of each lane, m.
    pub alpha: [f64; LANES],
    /// [`PairGeometry::v_n`], m/s.
    pub v_n: [f64; LANES],
    /// [`PairGeometry::dt`], s.
    pub dt: [f64; LANES],
    /// [`PairGeometry::n`] by component.
    pub n: [[f64; LANES]; 3],
    /// [`PairGeometry::slip`] by component, m.
    pub slip: [[f64; LANES]; 3],
}

impl LaneGeometry {
    /// Lane `l` takes `g`.
    #[inline(always)]
    pub fn set(&mut self, l: usize, g: &PairGeometry) {
        // SAFETY: a set of its own, valid for writes (`write` tests `l`).
        unsafe { LaneGeometry::write(self, l, g) }
    }

    /// Lane `l` of the sets at `at` takes `g`, the other lanes left as they are (written or
    /// not): for sets made lane by lane without being zeroed first.
    ///
    /// # Safety
    /// `at` is valid for writes and `l < LANES`.
    #[inline(always)]
    pub unsafe fn write(at: *mut LaneGeometry, l: usize, g: &PairGeometry) {
        assert!(l < LANES, "a lane beyond the set");
        // SAFETY: `at` is valid for writes (the caller's guarantee); each place is one `f64`
        // of it (`l < LANES`), written without a reference to the rest.
        unsafe {
            let lane = |field: *mut [f64; LANES]| field.cast::<f64>().add(l);
            lane(std::ptr::addr_of_mut!((*at).alpha)).write(g.alpha);
            lane(std::ptr::addr_of_mut!((*at).v_n)).write(g.v_n);
            lane(std::ptr::addr_of_mut!((*at).dt)).write(g.dt);
            for k in 0..3 {
                lane(std::ptr::addr_of_mut!((*at).n[k])).write(g.n[k]);
                lane(std::ptr::addr_of_mut!((*at).slip[k])).write(g.slip[k]);
            }
        }
    }

    /// Lane `l` of the sets at `at`.
    ///
    /// # Safety
    /// `at` is valid for reads, its lane `l < LANES` written (the others need not be).
    #[inline(always)]
    pub unsafe fn read(at: *const LaneGeometry, l: usize) -> PairGeometry {
        assert!(l < LANES, "a lane beyond the set");
        // SAFETY: as in `write`, for reads of lane `l`, which is written.
        unsafe {
            let lane = |field: *const [f64; LANES]| field.cast::<f64>().add(l).read();
            let (n, slip) = (
                [0, 1, 2].map(|k| lane(std::ptr::addr_of!((*at).n[k]))),
                [0, 1, 2].map(|k| lane(std::ptr::addr_of!((*at).slip[k]))),
            );
            PairGeometry {
                n,
                alpha: lane(std::ptr::addr_of!((*at).alpha)),
                slip,
                v_n: lane(std::ptr::addr_of!((*at).v_n)),
                dt: lane(std::ptr::addr_of!((*at).dt)),
            }
        }
    }

    /// Lane `l`'s geometry.
    #[inline(always)]
    pub fn get(&self, l: usize) -> PairGeometry {
        // SAFETY: a whole set, every lane written (`read` tests `l`).
        unsafe { LaneGeometry::read(self, l) }
    }

    /// Each lane's pair's geometry.
    pub fn of(g: [&PairGeometry; LANES]) -> LaneGeometry {
        let mut out = LaneGeometry::default();
        for (l, g) in g.into_iter().enumerate() {
            out.set(l, g);
        }
        out
    }
}

/// Newton steps the lanes take from the warm start before a lane is handed back.
#[cfg(target_arch = "x86_64")]
const NEWTON_STEPS: usize = 6;
/// Newton steps of a reversal's roots, whose guess is the other curve's radius.
#[cfg(target_arch = "x86_64")]
const REVERSAL_NEWTON_STEPS: usize = 16;
/// Halley steps of the cube root before a lane is handed back (as `jkr::cbrt_near`).
#[cfg(target_arch = "x86_64")]
const HALLEY_STEPS: usize = 8;

#[cfg(target_arch = "x86_64")]
/// A vector per lane, stored by component.
#[derive(Clone, Copy)]
struct V3 {
    x: F8,
    y: F8,
    z: F8,
}

#[cfg(target_arch = "x86_64")]
impl V3 {
    #[inline(always)]
    fn of(f: impl Fn(usize) -> Vec3) -> V3 {
        V3 { x: F8::from_fn(|l| f(l)[0]), y: F8::from_fn(|l| f(l)[1]), z: F8::from_fn(|l| f(l)[2]) }
    }
    /// The lanes of a vector stored by component.
    #[inline(always)]
    fn load(a: &[[f64; LANES]; 3]) -> V3 {
        V3 { x: F8::new(a[0]), y: F8::new(a[1]), z: F8::new(a[2]) }
    }
    #[inline(always)]
    fn lanes(&self) -> [Vec3; LANES] {
        let (x, y, z) = (self.x.to_array(), self.y.to_array(), self.z.to_array());
        let mut out = [[0.0; 3]; LANES];
        for l in 0..LANES {
            out[l] = [x[l], y[l], z[l]];
        }
        out
    }
    /// `a·b` as `vec3::dot` sums it.
    #[inline(always)]
    fn dot(&self, b: &V3) -> F8 {
        self.x * b.x + self.y * b.y + self.z * b.z
    }
    #[inline(always)]
    fn scale(&self, s: F8) -> V3 {
        V3 { x: self.x * s, y: self.y * s, z: self.z * s }
    }
    /// `self + s b`, as `vec3::axpy`.
    #[inline(always)]
    fn axpy(&self, s: F8, b: &V3) -> V3 {
        V3 { x: self.x + s * b.x, y: self.y + s * b.y, z: self.z + s * b.z }
    }
    #[inline(always)]
    fn add(&self, b: &V3) -> V3 {
        V3 { x: self.x + b.x, y: self.y + b.y, z: self.z + b.z }
    }
    #[inline(always)]
    fn sub(&self, b: &V3) -> V3 {
        V3 { x: self.x - b.x, y: self.y - b.y, z: self.z - b.z }
    }
    #[inline(always)]
    fn select(m: M8, a: &V3, b: &V3) -> V3 {
        V3 { x: m.select(a.x, b.x), y: m.select(a.y, b.y), z: m.select(a.z, b.z) }
    }
}

/// Whether this processor and the model let steady contacts run in lanes: the step's wide copy
/// ([`crate::isa::wide`]: AVX2, and `POWDERDAMP_BASELINE=1` not set), switch or pinned
/// hysteresis, the α_f break rule and Thornton–Yin (otherwise every pair runs on its own).
pub fn model_takes_lanes(m: &ContactModel) -> bool {
    matches!(m.hysteresis, Hysteresis::Switch | Hysteresis::Pinned)
        && m.separation == Separation::AlphaF
        && m.tangential == TangentialLaw::ThorntonYin
        && crate::isa::wide()
}

/// Whether a pair can go to the lanes: in contact, and its constants take them
/// ([`constants_take_lanes`]).
#[inline]
pub fn pair_takes_lanes(c: &PairConstants, s: &PairState) -> bool {
    s.normal.in_contact && constants_take_lanes(c)
}

/// Whether a pair's constants take the lanes: adhesive on both branches, with friction. The
/// pair loop reads it made once a table (`ForceInputs::lanes_ok`).
#[inline]
pub fn constants_take_lanes(c: &PairConstants) -> bool {
    c.curve_a.w > 0.0 && c.curve_r.w > 0.0 && c.friction > 0.0
}

/// Whether a pair that goes to the lanes ([`pair_takes_lanes`]) at approach `alpha` reverses
/// its switch-mode branch this step (`hysteresis::advance`: unloaded past the dead band, or
/// reloaded past it where the Γa curve exists): such pairs go to the lanes together
/// ([`steady_lanes`] with `reverse`).
#[inline]
pub fn pair_reverses(model: &ContactModel, c: &PairConstants, alpha: f64, s: &PairState) -> bool {
    model.hysteresis == Hysteresis::Switch
        && super::hysteresis::passes_band(alpha, c, model.reversal_band * c.alpha_f_r, &s.normal)
}

#[cfg(target_arch = "x86_64")]
/// The root finder's constants of each lane's JKR curve (`jkr::JkrCurve`).
struct Curves {
    inv_r: F8,
    c: F8,
    t_m: F8,
    alpha_min: F8,
}

#[cfg(target_arch = "x86_64")]
impl Curves {
    /// Each lane's curve of the two of its pair, Γa where `on_a` is set.
    #[inline(always)]
    fn of(c: &[&PairConstants; LANES], on_a: &[bool; LANES]) -> Curves {
        let curve = |l: usize| if on_a[l] { &c[l].curve_a } else { &c[l].curve_r };
        Curves {
            inv_r: F8::from_fn(|l| curve(l).inv_r),
            c: F8::from_fn(|l| curve(l).c),
            t_m: F8::from_fn(|l| curve(l).t_m),
            alpha_min: F8::from_fn(|l| curve(l).alpha_min),
        }
    }
}

#[cfg(target_arch = "x86_64")]
/// The stored normal energy `U_el(a, α) − wπa²` (`jkr::elastic_energy`, the powers as
/// written out there).
#[inline(always)]
fn stored_energy(a: F8, alpha: F8, w: F8, r: F8, e: F8) -> F8 {
    let a2 = a * a;
    let elastic = e * (a * alpha * alpha - 2.0 / 3.0 * (a * a2) * alpha / r + a * (a2 * a2) / (5.0 * r * r));
    elastic - w * PI * a * a
}

#[cfg(target_arch = "x86_64")]
/// The JKR quartic in `t = √a` (`JkrCurve`'s root function). A function, not a closure, so
/// that it is always inlined into the caller's AVX2 code.
#[inline(always)]
fn quartic(t: F8, inv_r: F8, c: F8, alpha: F8) -> F8 {
    let t2 = t * t;
    t2 * t2 * inv_r - c * t - alpha
}

#[cfg(target_arch = "x86_64")]
/// The quartic's derivative.
#[inline(always)]
fn slope(t: F8, inv_r: F8, c: F8) -> F8 {
    4.0 * t * t * t * inv_r - c
}

#[cfg(target_arch = "x86_64")]
/// The displacement-stable JKR radius of each lane's curve (`JkrCurve::stable_radius` from
/// the warm start `guess`), and whether the lane converged as the scalar root finder does
/// within `steps` steps.
#[inline(always)]
fn stable_radius(k: &Curves, alpha: F8, guess: F8, steps: usize) -> (F8, M8) {
    let [root] = stable_radii([k], [alpha], guess, steps);
    root
}

#[cfg(target_arch = "x86_64")]
/// [`stable_radius`] of `N` curves, each at its own approach, all from `guess`, their Newton
/// steps taken in turns: the `N` chains are independent, so the core overlaps them instead of
/// waiting on each step of one root after the other. Each root's lanes take exactly the steps
/// they would take in a loop of their own (a root whose lanes are all done takes no more), so
/// each result is that of `N = 1` ([`stable_radius`]) to the last bit, and so the scalar
/// `JkrCurve::stable_radius`'s (tests/lanes.rs).
#[inline(always)]
fn stable_radii<const N: usize>(k: [&Curves; N], alpha: [F8; N], guess: F8, steps: usize) -> [(F8, M8); N] {
    let zero = F8::splat(0.0);
    let start = guess.sqrt();
    let (mut t, mut gt) = ([start; N], [zero; N]);
    let mut ok = [M8::new([false; LANES]); N];
    for r in 0..N {
        let (inv_r, c, t_m) = (k[r].inv_r, k[r].c, k[r].t_m);
        let g = |t: F8| quartic(t, inv_r, c, alpha[r]);
        ok[r] = guess.is_finite().and(guess.gt(t_m * t_m));
        gt[r] = g(t[r]);
        // Left of the root: one Newton step, which convexity puts right of it.
        let left = gt[r].lt(zero);
        if left.any() {
            let slope = slope(t[r], inv_r, c);
            let next = t[r] - gt[r] / slope;
            let take = left.and(slope.gt(zero)).and(next.is_finite()).and(next.gt(t[r]));
            t[r] = take.select(next, t[r]);
            gt[r] = left.select(g(t[r]), gt[r]);
            ok[r] = ok[r].and_not(gt[r].lt(zero));
        }
    }
    let mut active = ok;
    let mut going = [true; N];
    for _ in 0..steps {
        for r in 0..N {
            if !going[r] {
                continue;
            }
            active[r] = active[r].and_not(gt[r].le(zero));
            if !active[r].any() {
                going[r] = false;
                continue;
            }
            let (inv_r, c, t_m) = (k[r].inv_r, k[r].c, k[r].t_m);
            let slope = slope(t[r], inv_r, c);
            let step = gt[r] / slope;
            let next = (t[r] - step).max(t_m);
            active[r] = active[r].and(next.lt(t[r]));
            t[r] = active[r].select(next, t[r]);
            let converged = (6.0 * t[r] * t[r] * inv_r * step * step).le(1e-15 * t[r] * slope);
            active[r] = active[r].and_not(converged);
            gt[r] = active[r].select(quartic(t[r], inv_r, c, alpha[r]), gt[r]);
            active[r] = active[r].and_not(step.le(1e-16 * t[r]));
        }
        if !going.iter().any(|&g| g) {
            break;
        }
    }
    let mut out = [(zero, ok[0]); N];
    for r in 0..N {
        out[r] = (t[r] * t[r], ok[r].and_not(active[r]));
    }
    out
}

#[cfg(target_arch = "x86_64")]
/// A root of [`stable_radius`] at an approach at or above the curve's fold, and the fold
/// radius `t_m²` at the fold itself, as `JkrCurve::stable_radius` gives it there.
#[inline(always)]
fn or_fold(k: &Curves, alpha: F8, (root, ok): (F8, M8)) -> (F8, M8) {
    let fold = alpha.le(k.alpha_min);
    let at_fold = fold.and(alpha.ge(k.alpha_min * (1.0 + 1e-12)));
    (fold.select(k.t_m * k.t_m, root), fold.select_mask(at_fold, ok))
}

#[cfg(target_arch = "x86_64")]
/// A root of [`stable_radius`] as `JkrCurve::stable_radius` gives it in every lane, with the
/// fold and no root: the radius (the fold radius `t_m²` at the fold; unspecified where there
/// is no root), whether the curve has a root at α, and whether the lane converged as the
/// scalar root finder does (set where there is no root).
#[inline(always)]
fn if_any(k: &Curves, alpha: F8, (root, ok): (F8, M8)) -> (F8, M8, M8) {
    let fold = alpha.le(k.alpha_min);
    let at_fold = fold.and(alpha.ge(k.alpha_min * (1.0 + 1e-12)));
    let has = fold.not().or(at_fold);
    (fold.select(k.t_m * k.t_m, root), has, fold.select_mask(M8::new([true; LANES]), ok))
}

#[cfg(target_arch = "x86_64")]
/// `x.clamp(lo, hi)` in every lane (`lo ≤ hi`).
#[inline(always)]
fn clamp(x: F8, lo: F8, hi: F8) -> F8 {
    x.lt(lo).select(lo, x.gt(hi).select(hi, x))
}

#[cfg(target_arch = "x86_64")]
/// `jkr::cbrt_near` in every lane: the binomial series near the guess, Halley's method
/// farther (lanes that would need `f64::cbrt` are reported).
#[inline(always)]
fn cbrt_near(x: F8, guess: F8) -> (F8, M8) {
    let zero = F8::splat(0.0);
    let e = x / (guess * guess * guess) - 1.0;
    let series = guess * (1.0 + e * (1.0 / 3.0 + e * (-1.0 / 9.0 + e * (5.0 / 81.0 + e * (-10.0 / 243.0)))));
    let positive = x.le(zero).not();
    let usable = guess.gt(zero).and(guess.is_finite());
    let near = e.abs().lt(F8::splat(1e-3));
    let mut active = positive.and(usable).and_not(near);
    let mut a = guess;
    for _ in 0..HALLEY_STEPS {
        if !active.any() {
            break;
        }
        let a3 = a * a * a;
        let next = a * (a3 + 2.0 * x) / (2.0 * a3 + x);
        let step = next - a;
        a = active.select(next, a);
        active = active.and_not(step.abs().le(5e-6 * a));
    }
    let root = positive.select(near.select(series, a), zero);
    (root, positive.not().or(usable.and_not(active)))
}

#[cfg(target_arch = "x86_64")]
/// `thornton_yin::sliding_limit` in every lane.
#[inline(always)]
fn sliding_limit(p: F8, pc: F8, mu: F8) -> F8 {
    let zero = F8::splat(0.0);
    let high = mu * (p + 2.0 * pc).max(zero);
    let is_high = p.ge(-0.3 * pc);
    if is_high.all() {
        return high;
    }
    let root = (p * pc + pc * pc).max(zero).sqrt();
    let pp = p + 2.0 * pc + 2.0 * root;
    let b = (1.0 - (pp - p) / (3.0 * pp)).max(zero);
    let low = pp.le(zero).select(zero, mu * pp * b * b.sqrt());
    is_high.select(high, low)
}

#[cfg(target_arch = "x86_64")]
/// `thornton_yin::critical_force` in every lane.
#[inline(always)]
fn critical_force(p: F8, pc: F8, e: F8, g: F8) -> F8 {
    4.0 * ((p * pc + pc * pc).max(F8::splat(0.0)) * g / e).sqrt()
}

#[cfg(target_arch = "x86_64")]
/// Evaluate `LANES` contacts from their states `s` ([`Steady`]): steady contacts, or with
/// `REV` contacts that reverse their branch this step (`hysteresis::advance`'s reversal: the
/// other curve's root at α and the jump `U_old(ᾱ) − U_new(ᾱ)` from two more roots, each from
/// the contact's radius), or with `PINNED` contacts of the pinned mode (module docs). The
/// stored energies are made where `energies`, and are zero otherwise.
#[inline(always)]
fn lanes_impl<const REV: bool, const PINNED: bool>(
    model: &ContactModel,
    c: [&PairConstants; LANES],
    g: &LaneGeometry,
    s: [&PairState; LANES],
    energies: bool,
) -> Steady {
    let zero = F8::splat(0.0);
    let alpha = F8::new(g.alpha);
    let alpha_f_r = F8::from_fn(|l| c[l].alpha_f_r);
    let alpha_turn = F8::from_fn(|l| s[l].normal.alpha_turn);
    let alpha_min_a = F8::from_fn(|l| c[l].curve_a.alpha_min);
    let unbroken = alpha.ge(-alpha_f_r);
    let guess = F8::from_fn(|l| s[l].normal.a);
    let r = F8::from_fn(|l| c[l].r_star);
    let e = F8::from_fn(|l| c[l].e_star);
    let w_a = || F8::from_fn(|l| c[l].w_a());
    let w_r = || F8::from_fn(|l| c[l].w_r());
    // The normal law (hysteresis::advance): the contact radius, the turning point, whether the
    // lane follows the scalar law, the hysteresis loss, and the pull-off force and w the
    // tangential law and the stored energy take.
    let (a, turn, normal_ok, hysteresis, pc, w) = if PINNED {
        // Pinned: the radius held between the two curves' roots at α (each from the contact's
        // radius; no root on Γa: 0, none on Γr: the lower bound), the edge's recession along
        // Γr booked, and Pc of the edge's effective Γ.
        let (on_a, on_r) = (Curves::of(&c, &[true; LANES]), Curves::of(&c, &[false; LANES]));
        let [on_a_root, on_r_root] = stable_radii([&on_a, &on_r], [alpha, alpha], guess, REVERSAL_NEWTON_STEPS);
        let (root_a, has_a, ok_a) = if_any(&on_a, alpha, on_a_root);
        let (root_r, has_r, ok_r) = if_any(&on_r, alpha, on_r_root);
        let lo = has_a.select(root_a, zero);
        let hi = has_r.select(root_r, lo);
        let a = clamp(guess, lo, hi.max(lo));
        let (w_a, w_r) = (w_a(), w_r());
        let loss = a.lt(guess).select(PI * (w_r - w_a) * (guess * guess - a * a), zero);
        // jkr::energy_release_rate / 2, clamped to [Γa, Γr], and jkr::pull_off_force of it.
        let d = a * a / r - alpha;
        let half_g = a.le(zero).select(zero, e * d * d / (2.0 * PI * a)) / 2.0;
        let gamma_eff = clamp(half_g, F8::from_fn(|l| c[l].gamma_a), F8::from_fn(|l| c[l].gamma_r));
        let pc = 3.0 * PI * gamma_eff * r;
        (a, alpha_turn, unbroken.and(ok_a).and(ok_r), loss, pc, w_a)
    } else {
        // Switch: on the current branch, or onto the other (REV).
        let band = model.reversal_band * alpha_f_r;
        let mut loading_lanes = [false; LANES];
        for l in 0..LANES {
            loading_lanes[l] = s[l].normal.branch == Branch::Loading;
        }
        let loading = M8::new(loading_lanes);
        // The branch each lane ends on: Γa where set.
        let mut on_a_lanes = loading_lanes;
        if REV {
            for v in on_a_lanes.iter_mut() {
                *v = !*v;
            }
        }
        let on_a = M8::new(on_a_lanes);
        let turn = if REV { alpha } else { loading.select(alpha_turn.max(alpha), alpha_turn.min(alpha)) };
        let curves = Curves::of(&c, &on_a_lanes);
        let (turn_loading, turn_unloading) = (alpha_turn.max(alpha), alpha_turn.min(alpha));
        let stays_loading = alpha.ge(turn_loading - band);
        let reloads = alpha.gt(turn_unloading + band).and(alpha.ge(alpha_min_a));
        let on_branch = if REV {
            loading.select_mask(stays_loading.not(), reloads)
        } else {
            loading.select_mask(stays_loading, reloads.not())
        };
        let stays = unbroken.and(on_branch).and(alpha.gt(curves.alpha_min));
        let steps = if REV { REVERSAL_NEWTON_STEPS } else { NEWTON_STEPS };
        // The reversal's jump at the step's mid-approach, on both curves (hysteresis::reversal),
        // its two roots found with the radius at α.
        let ((a, root_ok), (hysteresis, jump_ok)) = if REV {
            let at = (0.5 * (F8::from_fn(|l| s[l].normal.alpha_prev) + alpha)).max(alpha_min_a);
            let old = Curves::of(&c, &loading_lanes);
            let (at_old, at_new) = (at.max(old.alpha_min), at.max(curves.alpha_min));
            let [root, old_root, new_root] =
                stable_radii([&curves, &old, &curves], [alpha, at_old, at_new], guess, steps);
            let (on_old, old_ok) = or_fold(&old, at_old, old_root);
            let (on_new, new_ok) = or_fold(&curves, at_new, new_root);
            let w_of = |on: &[bool; LANES]| F8::from_fn(|l| if on[l] { c[l].curve_a.w } else { c[l].curve_r.w });
            let jump = stored_energy(on_old, at_old, w_of(&loading_lanes), r, e)
                - stored_energy(on_new, at_new, w_of(&on_a_lanes), r, e);
            (root, (jump, old_ok.and(new_ok)))
        } else {
            (stable_radius(&curves, alpha, guess, steps), (zero, M8::new([true; LANES])))
        };
        let pc = on_a.select(F8::from_fn(|l| c[l].pc_a), F8::from_fn(|l| c[l].pc_r));
        // w only for the stored energy.
        let w = if energies { on_a.select(w_a(), w_r()) } else { zero };
        (a, turn, stays.and(root_ok).and(jump_ok), hysteresis, pc, w)
    };
    // jkr::force_at_fixed_radius and the stored energy U_el − wπa² (jkr::elastic_energy).
    let a2 = a * a;
    let a3_n = a * a2;
    let p = 2.0 * e * a * alpha - 2.0 / 3.0 * e * a3_n / r;
    let energy_normal = if energies { stored_energy(a, alpha, w, r, e) } else { zero };

    // Damping (damping::damping_force).
    let v_n = F8::new(g.v_n);
    let m_star = F8::from_fn(|l| c[l].m_star);
    let damped = m_star.is_finite().and_not(a.le(zero));
    let p_damping = if model.damping_ratio == 0.0 {
        zero
    } else {
        damped.select(-2.0 * model.damping_ratio * (m_star * 2.0 * e * a).sqrt() * v_n, zero)
    };

    // Thornton–Yin (thornton_yin::tangential_force).
    let gs = F8::from_fn(|l| c[l].g_star);
    let n = V3::load(&g.n);
    let slip = V3::load(&g.slip);
    let delta0 = V3::of(|l| s[l].tangential.delta);
    let a_prev = F8::from_fn(|l| s[l].tangential.a_prev);
    let t_prev_sq = F8::from_fn(|l| s[l].tangential.t_prev_sq);
    let mut peeled0 = [false; LANES];
    for l in 0..LANES {
        peeled0[l] = s[l].tangential.peeled;
    }
    let peeled0 = M8::new(peeled0);
    // Keep δ in the tangent plane with its magnitude.
    let m2 = delta0.dot(&delta0);
    let dn = delta0.dot(&n);
    let proj = delta0.axpy(-dn, &n);
    let q = dn * dn / m2;
    let by_series = proj.scale(1.0 + q * (0.5 + 0.375 * q));
    let small = q.lt(F8::splat(1e-6));
    let turned = if small.all() {
        by_series
    } else {
        let p2 = proj.dot(&proj);
        let zero3 = V3 { x: zero, y: zero, z: zero };
        let by_root = V3::select(p2.gt(zero), &proj.scale((m2 / p2).sqrt()), &zero3);
        V3::select(small, &by_series, &by_root)
    };
    let delta = V3::select(m2.gt(zero).and(dn.ne(zero)), &turned, &delta0);
    // Stiffness radius: Savkoor–Briggs while peeling, the peeled radius after.
    let d0 = (4.0 * p * pc + 4.0 * pc * pc).max(zero);
    let x = t_prev_sq * e / (4.0 * gs);
    let d = d0 - x;
    let vanished = d.lt(zero).or(pc.eq(zero).and(t_prev_sq.gt(zero)));
    let peeling = peeled0.or(vanished).not();
    let k3 = 3.0 * r / (4.0 * e);
    let drop = x.gt(zero).select(x / (d0.sqrt() + d.sqrt()), zero);
    let a3 = peeling.select((a3_n - k3 * drop).max(zero), (a3_n - k3 * d0.sqrt()).max(zero));
    let (a_t, cbrt_ok) = cbrt_near(a3, a_prev.gt(zero).select(a_prev, a));
    let before = 4.0 * gs * a_prev * delta.dot(&delta);
    let rescale = if model.spring_rescale == SpringRescale::KeepForce {
        a_prev.gt(zero)
    } else {
        a_prev.gt(zero).and(a_t.gt(a_prev))
    };
    let delta = if rescale.any() { V3::select(rescale, &delta.scale(a_prev / a_t), &delta) } else { delta };
    let k = 8.0 * gs * a_t;
    let dd = delta.dot(&delta);
    let after = 0.5 * k * dd;
    let mut loss = (before - after).max(zero);
    let limit = sliding_limit(p, pc, F8::from_fn(|l| c[l].friction));
    let t0_sq = k * k * dd;
    let over = t0_sq.gt(limit * limit);
    let delta = if over.any() {
        loss = over.select(loss + (after - 0.5 * limit * limit / k), loss);
        V3::select(over, &delta.scale(limit / t0_sq.sqrt()), &delta)
    } else {
        delta
    };
    let ts = slip.sub(&n.scale(slip.dot(&n)));
    let delta = delta.add(&ts);
    let force = delta.scale(k);
    let t_sq = force.dot(&force);
    let sliding = t_sq.gt(limit * limit);
    let (force, delta, t_sq) = if sliding.any() {
        let t = t_sq.sqrt();
        loss = sliding.select(loss + limit * (t - limit) / k, loss);
        let f = limit / t;
        let force = V3::select(sliding, &force.scale(f), &force);
        let delta = V3::select(sliding, &delta.scale(f), &delta);
        (force, delta, sliding.select(limit * limit, t_sq))
    } else {
        (force, delta, t_sq)
    };
    let peeled = if peeling.any() {
        let tc = critical_force(p, pc, e, gs);
        peeling.not().or(t_sq.ge(tc * tc))
    } else {
        peeling.not()
    };
    let energy_t = if energies { 0.5 * k * delta.dot(&delta) } else { zero };
    // A stiffness radius of zero lets the spring go (thornton_yin::tangential_force): its
    // energy is lost, and its state starts again, peeled as it was.
    let gone = a_t.le(zero);
    // Every lane is taken but one whose radius is not a number.
    let taken = a_t.gt(zero).or(gone);
    let (delta, force, t_sq, a_t, peeled, energy_t, loss) = if gone.any() {
        let none = V3 { x: zero, y: zero, z: zero };
        let t_sq = gone.select(zero, t_sq);
        let peeled = gone.select_mask(peeling.not(), peeled);
        (
            V3::select(gone, &none, &delta),
            V3::select(gone, &none, &force),
            t_sq,
            gone.select(zero, a_t),
            peeled,
            gone.select(zero, energy_t),
            gone.select(before, loss),
        )
    } else {
        (delta, force, t_sq, a_t, peeled, energy_t, loss)
    };
    let friction = 0.0 + loss;
    let damping = -p_damping * v_n * F8::new(g.dt);

    Steady {
        ok: normal_ok.and(cbrt_ok).and(taken).to_array(),
        reversed: REV,
        hysteresis: hysteresis.to_array(),
        a: a.to_array(),
        turn: turn.to_array(),
        alpha: alpha.to_array(),
        delta: delta.lanes(),
        peeled: peeled.to_array(),
        t_sq: t_sq.to_array(),
        a_t: a_t.to_array(),
        p: p.to_array(),
        p_damping: p_damping.to_array(),
        force: force.lanes(),
        energy_normal: energy_normal.to_array(),
        energy_t: energy_t.to_array(),
        friction: friction.to_array(),
        damping: damping.to_array(),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn steady_avx2(
    model: &ContactModel,
    c: [&PairConstants; LANES],
    g: &LaneGeometry,
    s: [&PairState; LANES],
    energies: bool,
) -> Steady {
    lanes_impl::<false, false>(model, c, g, s, energies)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn reversing_avx2(
    model: &ContactModel,
    c: [&PairConstants; LANES],
    g: &LaneGeometry,
    s: [&PairState; LANES],
    energies: bool,
) -> Steady {
    lanes_impl::<true, false>(model, c, g, s, energies)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn pinned_avx2(
    model: &ContactModel,
    c: [&PairConstants; LANES],
    g: &LaneGeometry,
    s: [&PairState; LANES],
    energies: bool,
) -> Steady {
    lanes_impl::<false, true>(model, c, g, s, energies)
}

/// What the lanes made of `LANES` steady contacts: whether each lane took its pair, and for
/// those that did, the fields of its state that the step changed and its forces. A lane that
/// did not take its pair is unspecified; the caller evaluates that pair with
/// [`super::interact`] from its own state.
#[derive(Debug, Clone, Copy)]
pub struct Steady {
    pub ok: [bool; LANES],
    /// The lanes' contacts reversed their branch ([`pair_reverses`]).
    reversed: bool,
    /// The reversals' adhesion-hysteresis loss, J (0 without).
    hysteresis: [f64; LANES],
    a: [f64; LANES],
    turn: [f64; LANES],
    alpha: [f64; LANES],
    delta: [Vec3; LANES],
    peeled: [bool; LANES],
    t_sq: [f64; LANES],
    a_t: [f64; LANES],
    p: [f64; LANES],
    p_damping: [f64; LANES],
    force: [Vec3; LANES],
    energy_normal: [f64; LANES],
    energy_t: [f64; LANES],
    friction: [f64; LANES],
    damping: [f64; LANES],
}

impl Steady {
    /// Advance `s`, lane `l`'s state before the step, to its state after it.
    #[inline]
    pub fn advance(&self, l: usize, s: &mut PairState) {
        if self.reversed {
            s.normal.branch = match s.normal.branch {
                Branch::Loading => Branch::Unloading,
                Branch::Unloading => Branch::Loading,
            };
        }
        s.normal.a = self.a[l];
        s.normal.alpha_turn = self.turn[l];
        s.normal.alpha_prev = self.alpha[l];
        s.tangential.delta = self.delta[l];
        s.tangential.peeled = self.peeled[l];
        s.tangential.t_prev_sq = self.t_sq[l];
        s.tangential.a_prev = self.a_t[l];
    }

    /// Lane `l`'s forces, energies and losses.
    #[inline]
    pub fn forces(&self, l: usize) -> PairForces {
        PairForces {
            p_contact: self.p[l],
            p_hamaker: 0.0,
            p_damping: self.p_damping[l],
            tangential: self.force[l],
            a: self.a[l],
            energy_normal: self.energy_normal[l],
            energy_hamaker: 0.0,
            energy_tangential: self.energy_t[l],
            in_contact: true,
            losses: Losses {
                hysteresis: self.hysteresis[l],
                formation: 0.0,
                rupture: 0.0,
                friction: self.friction[l],
                damping: self.damping[l],
            },
            reversals: self.reversed as u32,
        }
    }
}

/// Evaluate `LANES` steady contacts from their states `s` (lanes may repeat a pair: nothing
/// is written), or with `reverse` contacts that reverse their branch this step
/// ([`pair_reverses`]); with pinned hysteresis every contact through the pinned kernel
/// (`reverse` unused: a pinned contact never reverses). The stored energies are made where
/// `energies` (zero otherwise: `forces::ForceInputs::observed`). Without the wide copy
/// ([`crate::isa::wide`]) no lane takes its pair.
#[inline]
pub fn steady_lanes(
    model: &ContactModel,
    c: [&PairConstants; LANES],
    g: &LaneGeometry,
    s: [&PairState; LANES],
    reverse: bool,
    energies: bool,
) -> Steady {
    #[cfg(target_arch = "x86_64")]
    if crate::isa::wide() {
        // SAFETY: the processor has AVX2 (`isa::wide`).
        return unsafe {
            if model.hysteresis == Hysteresis::Pinned {
                pinned_avx2(model, c, g, s, energies)
            } else if reverse {
                reversing_avx2(model, c, g, s, energies)
            } else {
                steady_avx2(model, c, g, s, energies)
            }
        };
    }
    let _ = (model, c, g, s, energies);
    let zero = [0.0; LANES];
    Steady {
        ok: [false; LANES],
        reversed: reverse,
        hysteresis: zero,
        a: zero,
        turn: zero,
        alpha: zero,
        delta: [[0.0; 3]; LANES],
        peeled: [false; LANES],
        t_sq: zero,
        a_t: zero,
        p: zero,
        p_damping: zero,
        force: [[0.0; 3]; LANES],
        energy_normal: zero,
        energy_t: zero,
        friction: zero,
        damping: zero,
    }
}

/// [`steady_lanes`] on states held apart: each lane's forces, and whether it took its pair (a
/// lane that took it has `s[l]` advanced; the others leave `s[l]` as it was, and the caller
/// evaluates that pair with [`super::interact`] from its own state).
pub fn steady(
    model: &ContactModel,
    c: [&PairConstants; LANES],
    g: [&PairGeometry; LANES],
    s: &mut [PairState; LANES],
    reverse: bool,
) -> ([PairForces; LANES], [bool; LANES]) {
    let mut refs = [&s[0]; LANES];
    for l in 0..LANES {
        refs[l] = &s[l];
    }
    let out = steady_lanes(model, c, &LaneGeometry::of(g), refs, reverse, true);
    let mut f = [PairForces::default(); LANES];
    for l in 0..LANES {
        if out.ok[l] {
            out.advance(l, &mut s[l]);
            f[l] = out.forces(l);
        }
    }
    (f, out.ok)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::mem::MaybeUninit;

    /// A geometry whose every number tells its lane and field apart.
    fn geometry(l: usize) -> PairGeometry {
        let v = |f: usize| (10 * l + f) as f64;
        PairGeometry { n: [v(0), v(1), v(2)], alpha: v(3), slip: [v(4), v(5), v(6)], v_n: v(7), dt: v(8) }
    }

    #[test]
    fn a_set_written_lane_by_lane_reads_back_each_lane_as_it_was_given() {
        let given: [PairGeometry; LANES] = std::array::from_fn(geometry);
        let mut set = MaybeUninit::<LaneGeometry>::uninit();
        for (l, g) in given.iter().enumerate() {
            // SAFETY: a set of this test's own, `l < LANES`; lanes `0..=l` are written.
            unsafe {
                LaneGeometry::write(set.as_mut_ptr(), l, g);
                let back = LaneGeometry::read(set.as_ptr(), l);
                assert_eq!(format!("{back:?}"), format!("{g:?}"), "lane {l} read back");
            }
        }
        // SAFETY: every lane is written.
        let set = unsafe { set.assume_init() };
        let of = LaneGeometry::of(std::array::from_fn(|l| &given[l]));
        for l in 0..LANES {
            assert_eq!(format!("{:?}", set.get(l)), format!("{:?}", given[l]), "lane {l}");
            assert_eq!(format!("{:?}", of.get(l)), format!("{:?}", given[l]), "lane {l} of `of`");
        }
        assert_eq!(set.n[1][3], 31.0);
        assert_eq!(set.slip[2][5], 56.0);
    }
}
