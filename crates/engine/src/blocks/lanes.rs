//! [`super::end_of_step`] on AVX2: the four particles of a block are the four lanes of one
//! register, component by component, and every lane does the scalar arithmetic of its
//! particle ([`super::end_of_step_scalar`]) operation for operation.
//!
//! One pass a block, so that few values stay live between its parts:
//! 1. by component: the second half kick, the means the ledger takes, and where drifting ahead
//!    the next half kick with the group members' motion, stored at once;
//! 2. the ledger's terms, brought into the sums' registers by three 4 × 4 transposes and added
//!    particle after particle, as `ledger::lanes` adds them (a term the scalar code skips is a
//!    zero, which changes no sum that starts at +0);
//! 3. where drifting ahead, the drift, the wrap and the squared displacement.
//!
//! A block goes to the scalar code for its first half when it holds a particle of no group
//! (found before anything is stored) or a position beyond the wrap's near case (the velocities
//! stored in part 1 are then the scalar code's, or are put back), and for everything when it
//! is the last, partly filled one.

use super::{
    first_half_scalar, kick_and_add_scalar, load_in, unload_in, Block, Drifted, EndOfStep, Given, Lanes3, Unloaded,
    BLOCK,
};
use crate::integrator::DriftSetup;
use crate::ledger::StepSums;
use crate::simd::{Flat12, F4, M4};
use crate::vec3::Vec3;

/// A block's 3-vector, in lanes.
#[inline(always)]
fn load(a: &Lanes3) -> [F4; 3] {
    [F4::new(a[0]), F4::new(a[1]), F4::new(a[2])]
}

/// [`super::load`] compiled for AVX2.
///
/// # Safety
/// The processor must have AVX2.
#[target_feature(enable = "avx2")]
pub(super) unsafe fn load_avx2(out: &mut [Block], vectors: [&[Vec3]; 6], g: &Given, now: usize) {
    load_in::<true>(out, vectors, g, now)
}

/// [`super::unload`] compiled for AVX2.
///
/// # Safety
/// The processor must have AVX2.
#[target_feature(enable = "avx2")]
pub(super) unsafe fn unload_avx2(blocks: &[Block], to: Unloaded, now: usize) {
    unload_in::<true>(blocks, to, now)
}

/// A whole block's four vectors by component.
#[inline(always)]
pub(super) fn by_component(v: &[Vec3]) -> Lanes3 {
    let [x, y, z] = Flat12::of(v).transpose();
    [x.to_array(), y.to_array(), z.to_array()]
}

/// A whole block's four vectors `v` from their components `a`.
#[inline(always)]
pub(super) fn by_particle(a: &Lanes3, v: &mut [Vec3]) {
    Flat12::of_components(load(a)).store(v)
}

/// `a·b` as `vec3::dot` sums it.
#[inline(always)]
fn dot(a: &[F4; 3], b: &[F4; 3]) -> F4 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// `½(a + b)` of component `k`, as the ledger makes it.
#[inline(always)]
fn mean(a: &Lanes3, b: &Lanes3, k: usize) -> F4 {
    (F4::new(a[k]) + F4::new(b[k])) * 0.5
}

/// [`super::end_of_step`] of the first `count` particles of `blocks`, each run of
/// `per_chunk` blocks adding to its own sums (`sums[k]` for the `k`-th run), with the
/// constants made once.
///
/// # Safety
/// The processor must have AVX2.
#[target_feature(enable = "avx2")]
pub(super) unsafe fn end_of_step_avx2(
    blocks: &mut [Block],
    count: usize,
    e: &EndOfStep,
    (sums, per_chunk): (&mut [StepSums], usize),
    (moved, out): (&mut [bool], Drifted),
) -> bool {
    let (mechanisms, torques, kinetic) = e.working.parts();
    let c = Constants {
        mechanisms,
        torques,
        kinetic,
        with_gravity: e.gravity != [0.0; 3],
        g: e.gravity.map(F4::splat),
        gh: e.gravity.map(|g| F4::splat(g * (0.5 * e.dt))),
        h: F4::splat(0.5 * e.dt),
        dt: e.dt,
        wrap: e.next.map(|n| n.domain.images().wrap_constants()).unwrap_or_default(),
        limit: e.next.map_or(0.0, |n| n.run_steps().limit),
        now: e.now,
    };
    let mut any = false;
    // The drifted arrays of each whole block (none where not drifting ahead), and those of the
    // last, partly filled one.
    let (mut whole, mut rest) = DriftedBlock::cut(out, count);
    for (j, (run, sums)) in blocks.chunks_mut(per_chunk).zip(sums.iter_mut()).enumerate() {
        let (a, b) = sums.lanes();
        let mut acc = [F4::new(a), F4::new(b)];
        let mut chunk_moved = false;
        for (k, block) in run.iter_mut().enumerate() {
            let at = (j * per_chunk + k) * BLOCK;
            let lanes = count.saturating_sub(at).min(BLOCK);
            if lanes < BLOCK {
                // The last, partly filled block: the scalar code, on the sums as they stand.
                sums.set_lanes(acc[0].to_array(), acc[1].to_array());
                kick_and_add_scalar(block, lanes, e, sums);
                let (a, b) = sums.lanes();
                acc = [F4::new(a), F4::new(b)];
                if let Some(next) = e.next {
                    chunk_moved |= first_half_scalar(block, lanes, next, c.now, &mut rest.part(0, lanes));
                    if e.clear_next {
                        super::clear_slot(block, 1 - c.now);
                    }
                }
                continue;
            }
            let next =
                e.next.map(|n| (n, whole.next().expect("drifted arrays for every particle (checked by end_of_step)")));
            chunk_moved |= block_end(block, next, &c, &mut acc);
            if e.next.is_some() && e.clear_next {
                super::clear_slot(block, 1 - c.now);
            }
        }
        sums.set_lanes(acc[0].to_array(), acc[1].to_array());
        if e.next.is_some() {
            moved[j] = chunk_moved;
        }
        any |= chunk_moved;
    }
    any
}

/// The constants of a run, in lanes where the lanes need them: the ledger's working
/// mechanisms, gravity, `g h`, the half step and the step; the box's wrap constants and the
/// rebuild limit (m²) of the first half, where drifting ahead; the slot of this step's forces.
struct Constants {
    mechanisms: [bool; 3],
    torques: bool,
    kinetic: bool,
    with_gravity: bool,
    g: [F4; 3],
    gh: [F4; 3],
    h: F4,
    dt: f64,
    wrap: ([bool; 3], Vec3, Vec3, Vec3),
    limit: f64,
    now: usize,
}

/// The group members of a block, lane by lane: their mask, and their group's velocity, step
/// velocity and `reference + d1`, by component (zero in the free particles' lanes).
#[derive(Clone, Copy)]
struct Members {
    mask: M4,
    v: [F4; 3],
    v_step: [F4; 3],
    at: [F4; 3],
}

/// The [`Members`] of a block; `None` when one of them is of no group.
#[inline(always)]
fn members(b: &Block, next: &DriftSetup, free: [bool; BLOCK]) -> Option<Members> {
    let (mut v, mut v_step, mut at) = ([[0.0; BLOCK]; 3], [[0.0; BLOCK]; 3], [[0.0; BLOCK]; 3]);
    for l in 0..BLOCK {
        if !free[l] {
            let g = next.groups.get(b.group[l] as usize)?;
            let to = crate::vec3::add(super::get(&b.reference, l), g.d1);
            for k in 0..3 {
                (v[k][l], v_step[k][l], at[k][l]) = (g.v[k], g.v_step[k], to[k]);
            }
        }
    }
    Some(Members { mask: M4::new(free.map(|f| !f)), v: load(&v), v_step: load(&v_step), at: load(&at) })
}

/// A whole block's [`Drifted`] arrays, each at the block's length.
struct DriftedBlock<'a> {
    moved2: &'a mut [f64; BLOCK],
    x: &'a mut [Vec3; BLOCK],
    w: &'a mut [Vec3; BLOCK],
    step_velocity: &'a mut [Vec3; BLOCK],
}

impl<'a> DriftedBlock<'a> {
    /// `out`'s first `count` particles (none where `out` is empty) cut into whole blocks, and
    /// the rest (the last block's, where it is partly filled), so that a block's arrays are
    /// found without a bounds test each.
    fn cut(out: Drifted<'a>, count: usize) -> (impl Iterator<Item = DriftedBlock<'a>>, Drifted<'a>) {
        let n = if out.moved2.is_empty() { 0 } else { count };
        let (moved2, m_rest) = out.moved2[..n].as_chunks_mut::<BLOCK>();
        let (x, x_rest) = out.x[..n].as_chunks_mut::<BLOCK>();
        let (w, w_rest) = out.w[..n].as_chunks_mut::<BLOCK>();
        let (sv, sv_rest) = out.step_velocity[..n].as_chunks_mut::<BLOCK>();
        let whole = moved2.iter_mut().zip(x).zip(w).zip(sv).map(|(((moved2, x), w), step_velocity)| DriftedBlock {
            moved2,
            x,
            w,
            step_velocity,
        });
        (whole, Drifted { moved2: m_rest, x: x_rest, w: w_rest, step_velocity: sv_rest })
    }

    /// The block's arrays as [`Drifted`]'s slices.
    fn as_drifted(&mut self) -> Drifted<'_> {
        Drifted {
            moved2: &mut self.moved2[..],
            x: &mut self.x[..],
            w: &mut self.w[..],
            step_velocity: &mut self.step_velocity[..],
        }
    }
}

/// A block's end of a step (module docs), its ledger terms added to the sums' registers `acc`
/// (`[work N, T, D, external]`, `[on free, kt, kr, 0]`) particle after particle, where
/// drifting ahead (`next`) with the block's drifted arrays; whether a particle moved beyond
/// the rebuild limit.
#[inline(always)]
fn block_end(b: &mut Block, next: Option<(&DriftSetup, DriftedBlock)>, c: &Constants, acc: &mut [F4; 2]) -> bool {
    let free = F4::new(b.inv_mass).gt(F4::splat(0.0));
    // A particle of no group sends the block's first half to the scalar code.
    let (next, members) = match next {
        Some((n, mut out)) if !free.all() => match members(b, n, free.to_array()) {
            Some(m) => (Some((n, out)), Some(m)),
            None => {
                ledger_part(b, c, acc, None);
                return first_half_scalar(b, BLOCK, n, c.now, &mut out.as_drifted());
            }
        },
        other => (other, None),
    };
    let vk = ledger_part(b, c, acc, next.as_ref().map(|_| &members));
    match next {
        Some((n, mut out)) => positions(b, n, c, vk, members.map(|m| m.at), &mut out),
        None => false,
    }
}

/// Parts 1 and 2 of a block's end (module docs). Where drifting ahead (`ahead`: the block's
/// members), the next half kick's velocities and spins are stored (and `v0`, `w0` get the
/// kicked ones), and the next half's velocities are returned for the drift; otherwise the
/// kicked velocities and spins are stored.
#[inline(always)]
fn ledger_part(b: &mut Block, c: &Constants, acc: &mut [F4; 2], ahead: Option<&Option<Members>>) -> [F4; 3] {
    let zero = F4::splat(0.0);
    let (im, ii) = (F4::new(b.inv_mass), F4::new(b.inv_inertia));
    let (now, prev) = (c.now, 1 - c.now);
    let free = im.gt(zero);
    let (hm, hi) = (c.h * im, c.h * ii);
    let (mut vbar, mut wbar, mut vk, mut kinetic) = ([zero; 3], [zero; 3], [zero; 3], [zero; 2]);
    for k in 0..3 {
        // The second half kick (`integrator::kick_one`), its kicks the next half's too (the
        // forces are the same).
        let total = (F4::new(b.f[now][0][k]) + F4::new(b.f[now][1][k])) + F4::new(b.f[now][2][k]);
        let (kick_v, kick_w) = (total * hm + c.gh[k], hi * F4::new(b.t[now][k]));
        let (vh, wh) = (F4::new(b.v[k]), F4::new(b.w[k]));
        let (v1, w1) = (free.select(vh + kick_v, vh), free.select(wh + kick_w, wh));
        vbar[k] = (F4::new(b.v0[k]) + v1) * 0.5;
        wbar[k] = (F4::new(b.w0[k]) + w1) * 0.5;
        if c.kinetic {
            (kinetic[0], kinetic[1]) = (kinetic[0] + v1 * v1, kinetic[1] + w1 * w1);
        }
        match ahead {
            None => {
                v1.store(&mut b.v[k]);
                w1.store(&mut b.w[k]);
            }
            Some(members) => {
                let (v_next, w_next) = (v1 + kick_v, w1 + kick_w);
                let (v_next, w_next, sv) = match members {
                    None => (v_next, w_next, v_next),
                    Some(g) => {
                        (g.mask.select(g.v[k], v_next), g.mask.select(zero, w_next), g.mask.select(g.v_step[k], v_next))
                    }
                };
                v1.store(&mut b.v0[k]);
                w1.store(&mut b.w0[k]);
                v_next.store(&mut b.v[k]);
                w_next.store(&mut b.w[k]);
                sv.store(&mut b.step_velocity[k]);
                vk[k] = v_next;
            }
        }
    }
    // The ledger's terms (`StepSums::add_particle`).
    let (mut dw, mut on_i) = ([zero; 3], zero);
    for (k, dw) in dw.iter_mut().enumerate() {
        if c.mechanisms[k] {
            let f = |j: usize| mean(&b.f[prev][k], &b.f[now][k], j);
            let d = c.dt * (f(0) * vbar[0] + f(1) * vbar[1] + f(2) * vbar[2]);
            on_i = on_i + d;
            *dw = d;
        }
    }
    let (mut on, mut torque_work, mut gravity_work) = (on_i, zero, zero);
    if c.torques {
        let t = |j: usize| mean(&b.t[prev], &b.t[now], j);
        torque_work = c.dt * (t(0) * wbar[0] + t(1) * wbar[1] + t(2) * wbar[2]);
        on = on + torque_work;
    }
    let m = F4::new(b.mass);
    if c.with_gravity {
        gravity_work = c.dt * m * dot(&c.g, &vbar);
        on = on + gravity_work;
    }
    let (kt, kr) = if c.kinetic { (0.5 * m * kinetic[0], 0.5 / ii * kinetic[1]) } else { (zero, zero) };
    let rows = F4::transpose4([dw[0], dw[1], dw[2], free.select(gravity_work, -on_i)]);
    let torque_rows = F4::transpose4([zero, free.select(torque_work, zero), zero, zero]);
    let on_rows = F4::transpose4([free.select(on, zero), free.select(kt, zero), free.select(kr, zero), zero]);
    for l in 0..BLOCK {
        acc[0] = acc[0] + rows[l];
        acc[0] = acc[0] + torque_rows[l];
        acc[1] = acc[1] + on_rows[l];
    }
    vk
}

/// Part 3 of a block's end (module docs): the drift from the next half's velocities `vk`
/// (the members placed at `at`), the wrap and the squared displacement; whether a particle
/// moved beyond the rebuild limit. A position beyond the wrap's near case puts the kicked
/// velocities and spins back and sends the first half to the scalar code.
#[inline(always)]
fn positions(
    b: &mut Block,
    next: &DriftSetup,
    c: &Constants,
    vk: [F4; 3],
    at: Option<[F4; 3]>,
    out: &mut DriftedBlock,
) -> bool {
    let zero = F4::splat(0.0);
    let free = F4::new(b.inv_mass).gt(zero);
    let (periodic, lo, len, inner) = c.wrap;
    let dt = F4::splat(next.dt);
    let mut x = [zero; 3];
    for k in 0..3 {
        let a = F4::new(b.x[k]) + dt * vk[k];
        let a = match at {
            None => a,
            Some(at) => free.select(a, at[k]),
        };
        x[k] = if periodic[k] {
            let (lo, len, inner) = (F4::splat(lo[k]), F4::splat(len[k]), F4::splat(inner[k]));
            let t = a - lo;
            if !t.lt(inner).and(t.gt(-inner)).all() {
                // The scalar wrap's general formula, from the kicked velocities and spins.
                (b.v, b.w) = (b.v0, b.w0);
                return first_half_scalar(b, BLOCK, next, c.now, &mut out.as_drifted());
            }
            let t = t.ge(zero).select(t, t + len);
            lo + t.ge(len).select(t - len, t)
        } else {
            a
        };
    }
    let mut d2 = zero;
    for (k, at) in x.iter().enumerate() {
        at.store(&mut b.x[k]);
        let d = *at - F4::new(b.built[k]);
        d2 = d2 + d * d;
    }
    // The drifted arrays: the displacements, and the positions, spins and step velocities by
    // particle (the pair loop's).
    let moved2 = &mut *out.moved2;
    d2.store(moved2);
    Flat12::of_components(x).store(&mut out.x[..]);
    Flat12::of_components(load(&b.w)).store(&mut out.w[..]);
    Flat12::of_components(load(&b.step_velocity)).store(&mut out.step_velocity[..]);
    let over = d2.gt(F4::splat(c.limit));
    if !over.any() {
        return false;
    }
    let mut moved = false;
    for (l, o) in over.to_array().into_iter().enumerate() {
        if o {
            // The plain difference is beyond the limit: the scalar test, with the minimum image.
            let d2 = next.search.displacement2_from(super::get(&b.built, l), super::get(&b.x, l), next.domain);
            moved2[l] = d2;
            moved |= d2 > c.limit;
        }
    }
    moved
}
