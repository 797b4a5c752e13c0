//! The first half of a step ([`DriftSetup::kick_drift_run`]: the half kick, the copies of v
//! and ω, the drift `x ← wrap(x + dt v)` and the squared displacement since the last
//! neighbour build) four free particles at a time, on the twelve consecutive numbers of their
//! four 3-vectors in three AVX registers, in place (x86-64 with AVX2, detected at run time).
//!
//! Each number gets its scalar operations, in the scalar order: `v + (F (h/m) + g h)` with
//! `F = (N + T) + D` as `forces::total_of` sums it, `ω + (h/I) T`, and the wrap's near case
//! (`t = x − lo` in `(−0.999 999 L, 0.999 999 L)`: `t` or `t + L`, less `L` at `L` or above, then
//! `lo + t`), so the results are the scalar loop's to the last bit (tested below). The
//! per-particle factors are spread over their particle's components; the squared
//! displacements are summed after a transpose (`x² + y² + z²`). A group member's lanes take
//! its group's motion instead (`v`, `ω = 0`, the step velocity, and the position
//! `wrap(reference + d1)` with the free particles' wrap), selected lane by lane, so that a
//! batch with wall particles stays in the lanes. A batch goes to the scalar code when it holds
//! a particle of no group, or a position beyond the near case along a periodic axis; a
//! particle whose plain displacement is beyond the rebuild limit gets the scalar minimum image
//! ([`crate::neighbours::NeighbourSearch::displacement2`]).
//! The numbers stay in their storage order (no transpose in and out but the one for the
//! squared displacements): in component lanes the batch's thirty live values spilled to the
//! stack (docs/performance-log.md, sixteenth stop).

use super::{DriftRun, DriftSetup, Own};
use crate::simd::{Flat12, F12, F4, M12};
use crate::vec3::{self, Vec3};

/// The particles of a batch.
const BATCH: usize = 4;

/// [`DriftSetup::kick_drift_run`] on AVX2: batches of four free particles in lanes, the others
/// one by one; whether a particle moved beyond the rebuild limit. The caller has checked that
/// the search has a reference position for every particle of the run.
///
/// # Safety
/// The processor must have AVX2.
#[target_feature(enable = "avx2")]
#[inline]
pub(super) unsafe fn kick_drift_run_avx2(s: &DriftSetup, r: &mut DriftRun) -> bool {
    let steps = s.run_steps();
    let (periodic, lo, l, inner) = steps.images.wrap_constants();
    let c = Constants {
        per: M12::new(spread_bools(periodic)),
        lo: Flat12::repeat(lo).lanes(),
        len: Flat12::repeat(l).lanes(),
        inner: Flat12::repeat(inner).lanes(),
        outer: -Flat12::repeat(inner).lanes(),
        gh: Flat12::repeat(vec3::scale(s.gravity, steps.h)).lanes(),
        dt: F12::splat(s.dt),
        zero: F12::splat(0.0),
        h: steps.h,
        limit: F4::splat(steps.limit),
    };
    let n = r.x.len();
    let same = [
        r.v.len(),
        r.w.len(),
        r.v0.len(),
        r.w0.len(),
        r.step_velocity.len(),
        r.moved2.len(),
        r.force.len(),
        r.torque.len(),
    ];
    assert!(same.iter().all(|&m| m == n), "a drift run with slices of different lengths");
    // The run's per-particle constants and the positions at the last neighbour build, at its
    // length.
    let (own, built) = (s.own(r), &s.search.reference[r.first..r.first + n]);
    let mut moved = false;
    let mut k = 0;
    while k < n {
        let end = (k + BATCH).min(n);
        match if end == k + BATCH { batch(s, r, (&own, built), k, &c) } else { None } {
            Some(m) => moved |= m,
            None => {
                for q in k..end {
                    moved |= s.kick_drift_one(r, &own, q, &steps);
                }
            }
        }
        k = end;
    }
    moved
}

/// The constants of a run's batches: the periodic axes' flags, the box's low corner, length
/// and `±0.999 999 L` (the wrap's near case), `g h`, the step, zero, the half step (s) and the
/// rebuild limit (m², per particle), in lanes where the lanes need them.
struct Constants {
    per: M12,
    lo: F12,
    len: F12,
    inner: F12,
    outer: F12,
    gh: F12,
    dt: F12,
    zero: F12,
    h: f64,
    limit: F4,
}

/// The group members of a batch, lane by lane: their mask (spread over the components), and
/// their group's velocity, step velocity and `reference + d1` (the scalar code's values; zero
/// in the free particles' lanes).
struct Members {
    mask: M12,
    v: F12,
    v_step: F12,
    at: F12,
}

impl Members {
    /// Those of particles `k..k + 4` that are not free (`free`); `None` when one of them is
    /// of no group.
    #[inline(always)]
    fn of(s: &DriftSetup, own: &Own, k: usize, free: [bool; BATCH]) -> Option<Members> {
        let (mut v, mut v_step, mut at) = ([0.0; 12], [0.0; 12], [0.0; 12]);
        let mut mask = [false; 12];
        for l in 0..BATCH {
            if !free[l] {
                let g = s.groups.get(own.group[k + l] as usize)?;
                let to = vec3::add(own.reference[k + l], g.d1);
                for c in 0..3 {
                    (v[3 * l + c], v_step[3 * l + c], at[3 * l + c]) = (g.v[c], g.v_step[c], to[c]);
                    mask[3 * l + c] = true;
                }
            }
        }
        Some(Members { mask: M12::new(mask), v: F12::new(v), v_step: F12::new(v_step), at: F12::new(at) })
    }
}

/// Particles `k..k + 4` of the run in lanes; whether one moved beyond the rebuild limit, or
/// `None` (nothing written) when the batch must go to the scalar code: a particle of no group
/// among them, or a position beyond the wrap's near case.
#[inline(always)]
fn batch(s: &DriftSetup, r: &mut DriftRun, (own, built): (&Own, &[Vec3]), k: usize, c: &Constants) -> Option<bool> {
    let im = F4::new(four(own.inv_mass, k));
    let free = im.gt(F4::splat(0.0));
    let members = if free.all() { None } else { Some(Members::of(s, own, k, free.to_array())?) };
    let (v, w, x) =
        (Flat12::of(quad(r.v, k)).lanes(), Flat12::of(quad(r.w, k)).lanes(), Flat12::of(quad(r.x, k)).lanes());
    let ii = F4::new(four(own.inv_inertia, k));
    let total = Flat12::family_totals(quad(r.force, k)).lanes();
    let vk = v + (total * Flat12::spread(c.h * im).lanes() + c.gh);
    let wk = w + Flat12::spread(c.h * ii).lanes() * Flat12::of(quad(r.torque, k)).lanes();
    let a = x + c.dt * vk;
    // A member's lanes: its group's motion (as the scalar code's).
    let (vk, wk, sv, a) = match &members {
        None => (vk, wk, vk, a),
        Some(m) => {
            (m.mask.select(m.v, vk), m.mask.select(c.zero, wk), m.mask.select(m.v_step, vk), m.mask.select(m.at, a))
        }
    };
    let t = a - c.lo;
    if c.per.and_not(t.lt(c.inner).and(t.gt(c.outer))).any() {
        // A position beyond the near case: the scalar wrap's general formula.
        return None;
    }
    let wrapped = t.ge(c.zero).select(t, t + c.len);
    let wrapped = wrapped.ge(c.len).select(wrapped - c.len, wrapped);
    let at = c.per.select(c.lo + wrapped, a);
    Flat12::of_lanes(v).store(quad_mut(r.v0, k));
    Flat12::of_lanes(w).store(quad_mut(r.w0, k));
    Flat12::of_lanes(vk).store(quad_mut(r.v, k));
    Flat12::of_lanes(sv).store(quad_mut(r.step_velocity, k));
    Flat12::of_lanes(wk).store(quad_mut(r.w, k));
    Flat12::of_lanes(at).store(quad_mut(r.x, k));
    let d = at - Flat12::of(quad(built, k)).lanes();
    let [dx, dy, dz] = Flat12::of_lanes(d * d).transpose();
    let d2 = dx + dy + dz;
    let (over, d2) = (d2.gt(c.limit).to_array(), d2.to_array());
    *quad_mut(r.moved2, k) = d2;
    let mut moved = false;
    for q in 0..BATCH {
        if over[q] {
            // The plain difference is beyond the limit: the scalar test, with the minimum
            // image (a particle that crossed a periodic boundary).
            let d2 = s.search.displacement2(r.first + k + q, r.x[k + q], s.domain);
            r.moved2[k + q] = d2;
            moved |= d2 > s.search.rebuild_limit2();
        }
    }
    Some(moved)
}

/// Items `k..k + 4`.
#[inline(always)]
fn quad<T>(x: &[T], k: usize) -> &[T; BATCH] {
    x[k..k + BATCH].try_into().expect("four items")
}

/// Items `k..k + 4`, to write.
#[inline(always)]
fn quad_mut<T>(x: &mut [T], k: usize) -> &mut [T; BATCH] {
    (&mut x[k..k + BATCH]).try_into().expect("four items")
}

/// `x[k..k + 4]`.
#[inline(always)]
fn four(x: &[f64], k: usize) -> [f64; BATCH] {
    *quad(x, k)
}

/// Each axis's flag for the twelve numbers of four vectors (number `q` is component `q % 3`).
#[inline(always)]
fn spread_bools(b: [bool; 3]) -> [bool; 12] {
    let mut out = [false; 12];
    for q in 0..12 {
        out[q] = b[q % 3];
    }
    out
}

#[cfg(test)]
mod tests {
    use super::super::{DriftRun, DriftSetup, GroupStep};
    use crate::domain::Domain;
    use crate::neighbours::NeighbourSearch;
    use crate::random::Lcg;
    use crate::vec3::Vec3;

    /// Every output of one run, as bits.
    type Outputs = Vec<Vec<[u64; 3]>>;

    struct Run {
        x: Vec<Vec3>,
        v: Vec<Vec3>,
        w: Vec<Vec3>,
        v0: Vec<Vec3>,
        w0: Vec<Vec3>,
        sv: Vec<Vec3>,
        moved2: Vec<f64>,
    }

    impl Run {
        fn drift(&mut self, s: &DriftSetup, first: usize, force: &[[Vec3; 3]], torque: &[Vec3], lanes: bool) -> bool {
            let mut r = DriftRun {
                first,
                x: &mut self.x,
                v: &mut self.v,
                w: &mut self.w,
                v0: &mut self.v0,
                w0: &mut self.w0,
                step_velocity: &mut self.sv,
                moved2: &mut self.moved2,
                force,
                torque,
            };
            if lanes {
                // SAFETY: the caller checked AVX2.
                unsafe { super::kick_drift_run_avx2(s, &mut r) }
            } else {
                s.kick_drift_scalar(&mut r)
            }
        }

        fn bits(&self) -> Outputs {
            let b = |v: &Vec<Vec3>| v.iter().map(|a| a.map(f64::to_bits)).collect::<Vec<_>>();
            let d2 = self.moved2.iter().map(|d| [d.to_bits(), 0, 0]).collect();
            vec![b(&self.x), b(&self.v), b(&self.w), b(&self.v0), b(&self.w0), b(&self.sv), d2]
        }
    }

    /// Random runs (free particles, wall members, a particle of no group; positions near and
    /// beyond the box's edges, displacements below and beyond the rebuild limit): the lanes
    /// give the scalar loop's bits, output by output.
    #[test]
    fn lanes_give_the_scalar_bits() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            return;
        }
        let mut g = Lcg(7);
        let domain = Domain { lo: [-1e-4, 0.0, 2e-5], hi: [1.9e-3, 1.0, 4.2e-4], periodic: [true, false, true] };
        let (n, first) = (203, 5);
        let total = n + first;
        let mut search = NeighbourSearch::new(1e-7, 4e-6);
        // Positions in the box (walls and free particles alike), some moved below to its edges
        // and beyond.
        let mut x: Vec<Vec3> =
            (0..total).map(|_| [0, 1, 2].map(|c| domain.lo[c] + (domain.hi[c] - domain.lo[c]) * g.next())).collect();
        let v = g.vecs(total, 0.2, -0.1);
        let w = g.vecs(total, 2e3, -1e3);
        let torque = g.vecs(total, 2e-11, -1e-11);
        let (normal, tangential, damping) =
            (g.vecs(total, 4e-6, -2e-6), g.vecs(total, 2e-6, -1e-6), g.vecs(total, 6e-7, -3e-7));
        let force: Vec<[Vec3; 3]> = (0..total).map(|i| [normal[i], tangential[i], damping[i]]).collect();
        let mut reference = x.clone();
        let (mut inv_mass, mut inv_inertia, mut group) = (vec![0.0; total], vec![0.0; total], vec![0u32; total]);
        for i in 0..total {
            let u = g.next();
            // Positions near the box's low and high edges along x and z, and far outside.
            if u < 0.1 {
                x[i][0] = domain.lo[0] + 1e-9 * (g.next() - 0.5);
            } else if u < 0.2 {
                x[i][2] = domain.hi[2] - 1e-9 * g.next();
            } else if u < 0.26 {
                // More than a box length out, below or above (the wrap's general formula).
                let (lo, l) = (domain.lo[0], domain.hi[0] - domain.lo[0]);
                x[i][0] = if g.next() < 0.5 { lo - l * (1.2 + g.next()) } else { lo + l * (2.1 + g.next()) };
            }
            // References: most within the limit (skin/2 = 2e-6), some beyond, some a box apart.
            let e = g.next();
            reference[i] = if e < 0.8 {
                [x[i][0] + 1e-6 * (g.next() - 0.5), x[i][1] + 1e-6 * (g.next() - 0.5), x[i][2] - 1e-6 * g.next()]
            } else if e < 0.9 {
                [x[i][0] + 3e-6, x[i][1], x[i][2]]
            } else {
                [x[i][0] - 2e-3, x[i][1], x[i][2]]
            };
            let m = g.next();
            (inv_mass[i], inv_inertia[i], group[i]) = if m < 0.8 {
                (1.0 / (5.8e-10 * (0.5 + g.next())), 1.0 / (3.7e-19 * (0.5 + g.next())), u32::MAX)
            } else if m < 0.97 {
                (0.0, 0.0, (m * 100.0) as u32 % 2)
            } else {
                (0.0, 0.0, 7)
            };
        }
        search.reference = reference;
        let groups: Vec<GroupStep> = (0..2)
            .map(|k| GroupStep {
                d1: [1e-7 * k as f64, 0.0, -3e-8],
                centre: [0.0; 3],
                v: [0.1 * k as f64, 0.0, 0.0],
                v_step: [0.05, 0.0, 0.0],
            })
            .collect();
        // Members' references: most where the group's motion puts them within the rebuild
        // limit of their last build's position (their lanes' plain displacement), the others
        // anywhere in the box.
        let mut member_reference = g.vecs(total, 1.9e-3, -1e-4);
        for i in 0..total {
            if let Some(gs) = groups.get(group[i] as usize) {
                if g.next() < 0.7 {
                    member_reference[i] =
                        [0, 1, 2].map(|c| search.reference[i][c] - gs.d1[c] + 1e-6 * (g.next() - 0.5));
                }
            }
        }
        let setup = DriftSetup {
            inv_mass: &inv_mass,
            inv_inertia: &inv_inertia,
            group: &group,
            gravity: [0.3, -9.81, 0.1],
            dt: 2e-9,
            domain: &domain,
            groups: &groups,
            reference: &member_reference,
            search: &search,
        };
        let start = |v: &Vec<Vec3>| v[first..].to_vec();
        let make = || Run {
            x: start(&x),
            v: start(&v),
            w: start(&w),
            v0: vec![[0.0; 3]; n],
            w0: vec![[0.0; 3]; n],
            sv: vec![[0.0; 3]; n],
            moved2: vec![0.0; n],
        };
        let (mut scalar, mut lanes) = (make(), make());
        let (f, t) = (&force[first..], &torque[first..]);
        for step in 0..3 {
            let moved_s = scalar.drift(&setup, first, f, t, false);
            let moved_l = lanes.drift(&setup, first, f, t, true);
            assert_eq!(moved_s, moved_l, "step {step}: the rebuild test");
            let (bs, bl) = (scalar.bits(), lanes.bits());
            for (o, (a, b)) in bs.iter().zip(&bl).enumerate() {
                let bad = a.iter().zip(b).position(|(p, q)| p != q);
                assert!(bad.is_none(), "step {step}, output {o}, particle {bad:?}: lanes differ from the scalar loop");
            }
        }
        assert!(scalar.moved2.iter().any(|&d| d > search.rebuild_limit2()), "some particle beyond the limit");
    }
}
