//! The end of a step ([`StepSums::kick_and_add_run`]: the second half kick, then the ledger's
//! per-particle sums, [`StepSums::add_particle`]) four particles at a time, in the lanes of an
//! AVX register (x86-64 with AVX2, detected at run time).
//!
//! The kick `v + (F (h/m) + g h)`, `ω + (h/I) T` of the free particles is component by
//! component on the twelve consecutive numbers of four 3-vectors, the per-particle factors
//! spread over their particle's components and the total force summed family by family as
//! `forces::total_of` sums it. For the sums each lane does the scalar arithmetic of one
//! particle operation for operation — the means `½(a + b)` of the velocities, spins, forces
//! and torques at both ends of the step, the trapezoidal works `dt F̄·v̄` of each family and
//! of the torques, gravity's work, the kinetic energies (on observed steps only, in a copy of
//! the loop of their own: [`Working::kinetic`]) — and the four particles' terms are then
//! added to the sums one particle after the other in the scalar order: the sums are the lanes
//! of two registers, each particle's terms brought into them by a 4 × 4 transpose
//! ([`crate::simd::F4::transpose4`]), and a term the scalar code skips is added as a zero,
//! which changes no sum that starts at +0. The sums are the scalar sums to the last bit
//! (tested below on random runs). The inputs come into lanes by
//! [`crate::simd::Flat12::transpose`]: four consecutive vectors are twelve consecutive numbers.

use super::{ParticleRun, StepSums, Working};
use crate::forces::{MECHANISMS, TANGENTIAL};
use crate::simd::{Flat12, F4};
use crate::vec3::{self, Vec3};

/// The particles of a batch.
const BATCH: usize = 4;

// The family forces of four particles are read as twelve consecutive vectors, and the
// tangential work is the sums' second lane.
const _: () = assert!(MECHANISMS == 3 && TANGENTIAL == 1);

/// Kick and add the first `4 ⌊n/4⌋` particles of `run` to `sums` and return how many that is
/// (none without AVX2: the caller does the rest one by one).
pub(super) fn kick_and_add_run(
    sums: &mut StepSums,
    run: &mut ParticleRun,
    w: &Working,
    gravity: Vec3,
    dt: f64,
) -> usize {
    let n = run.len();
    let same = [run.v.len(), run.w0.len(), run.w.len(), run.f_prev.len(), run.f_now.len(), run.t_prev.len()];
    let same_too = [run.t_now.len(), run.mass.len(), run.inv_mass.len(), run.inv_inertia.len()];
    assert!(same.iter().chain(&same_too).all(|&m| m == n), "a particle run with slices of different lengths");
    // AVX2, and the step's wide copy (`POWDERDAMP_BASELINE=1` turns both off).
    if !crate::isa::wide() {
        return 0;
    }
    // SAFETY: the processor has AVX2. A copy of its own for the steps that make the kinetic
    // energies (`Working::kinetic`), so that the others carry none of their terms.
    unsafe {
        if w.kinetic {
            kick_and_add_avx2::<true>(sums, run, w, gravity, dt)
        } else {
            kick_and_add_avx2::<false>(sums, run, w, gravity, dt)
        }
    }
}

/// `½(a + b)` of four vectors, in lanes.
#[inline(always)]
fn mean_of(a: Flat12, b: Flat12) -> [F4; 3] {
    (a + b).scale(0.5).transpose()
}

/// `a·b` as `vec3::dot` sums it.
#[inline(always)]
fn dot(a: &[F4; 3], b: &[F4; 3]) -> F4 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// `½(F_prev + F_now)` of each family of four particles: `[family][component]`.
#[inline(always)]
fn mean_families(prev: &[[Vec3; MECHANISMS]; BATCH], now: &[[Vec3; MECHANISMS]; BATCH]) -> [[F4; 3]; MECHANISMS] {
    // The twelve family vectors of the four particles, particle by particle, in three groups
    // of four consecutive vectors; transposed, each component's twelve values are in vector
    // order again, and a second transpose puts each family's four particles in lanes.
    let (rp, rn) = (prev.as_flattened(), now.as_flattened());
    let mut by_group = [[F4::splat(0.0); 3]; 3];
    for (g, out) in by_group.iter_mut().enumerate() {
        *out = mean_of(Flat12::of(&rp[4 * g..]), Flat12::of(&rn[4 * g..]));
    }
    let mut out = [[F4::splat(0.0); 3]; MECHANISMS];
    for c in 0..3 {
        let [f0, f1, f2] = Flat12::from_lanes([by_group[0][c], by_group[1][c], by_group[2][c]]).transpose();
        (out[0][c], out[1][c], out[2][c]) = (f0, f1, f2);
    }
    out
}

/// A slice of `n` items as its `n / 4` whole batches (the rest is the caller's).
#[inline(always)]
fn batches<T>(x: &[T], n: usize) -> &[[T; BATCH]] {
    x[..n].as_chunks::<BATCH>().0
}

#[target_feature(enable = "avx2")]
fn kick_and_add_avx2<const KINETIC: bool>(
    sums: &mut StepSums,
    run: &mut ParticleRun,
    w: &Working,
    gravity: Vec3,
    dt: f64,
) -> usize {
    let n = run.len() / BATCH * BATCH;
    // Every slice as its whole batches, all of one count (no bounds test in the loop).
    let (v0, w0, f_prev, f_now) =
        (batches(run.v0, n), batches(run.w0, n), batches(run.f_prev, n), batches(run.f_now, n));
    let (t_prev, t_now) = (batches(run.t_prev, n), batches(run.t_now, n));
    let (mass, inv_mass, inv_inertia) = (batches(run.mass, n), batches(run.inv_mass, n), batches(run.inv_inertia, n));
    let v = run.v[..n].as_chunks_mut::<BATCH>().0;
    let wv = run.w[..n].as_chunks_mut::<BATCH>().0;
    let count = v.len();
    let (v0, w0, f_prev, f_now, t_prev, t_now) =
        (&v0[..count], &w0[..count], &f_prev[..count], &f_now[..count], &t_prev[..count], &t_now[..count]);
    let (mass, inv_mass, inv_inertia, wv) =
        (&mass[..count], &inv_mass[..count], &inv_inertia[..count], &mut wv[..count]);
    let g = [F4::splat(gravity[0]), F4::splat(gravity[1]), F4::splat(gravity[2])];
    let (mechanisms, torques, with_gravity) = (w.mechanisms, w.torques, gravity != vec3::ZERO);
    let h = 0.5 * dt;
    let gh = Flat12::repeat(vec3::scale(gravity, h));
    // The sums in two registers, lane by lane (`[work N, work T, work D, external]` and
    // `[on free, kt, kr, −]`), each added to in the scalar order.
    let zero = F4::splat(0.0);
    let (a, b) = sums.lanes();
    let (mut acc_a, mut acc_b) = (F4::new(a), F4::new(b));
    for b in 0..count {
        // The second half kick of the free particles (integrator::kick_one).
        let (im, ii) = (F4::new(inv_mass[b]), F4::new(inv_inertia[b]));
        let free = im.gt(zero);
        let free_numbers = Flat12::spread_mask(free);
        let total = Flat12::family_totals(&f_now[b]);
        let (vh, wh) = (Flat12::of(&v[b]), Flat12::of(&wv[b]));
        let v1 = Flat12::select(free_numbers, vh + (total * Flat12::spread(h * im) + gh), vh);
        let w1 = Flat12::select(free_numbers, wh + Flat12::spread(h * ii) * Flat12::of(&t_now[b]), wh);
        v1.store(&mut v[b]);
        w1.store(&mut wv[b]);
        let vbar = mean_of(Flat12::of(&v0[b]), v1);
        let fbar = mean_families(&f_prev[b], &f_now[b]);
        let mut dw = [zero; MECHANISMS];
        let mut on_i = zero;
        for k in 0..MECHANISMS {
            if mechanisms[k] {
                let d = dt * dot(&fbar[k], &vbar);
                on_i = on_i + d;
                dw[k] = d;
            }
        }
        let mut on = on_i;
        let mut torque_work = zero;
        if torques {
            let wbar = mean_of(Flat12::of(&w0[b]), w1);
            let tbar = mean_of(Flat12::of(&t_prev[b]), Flat12::of(&t_now[b]));
            let t = dt * dot(&tbar, &wbar);
            on = on + t;
            torque_work = t;
        }
        let m = F4::new(mass[b]);
        let mut gravity_work = zero;
        if with_gravity {
            let gw = dt * m * dot(&g, &vbar);
            on = on + gw;
            gravity_work = gw;
        }
        // The kinetic energies where the step is observed (`Working::kinetic`), else zeros.
        let (kt, kr) = if KINETIC {
            let (v1, w1) = (v1.transpose(), w1.transpose());
            (0.5 * m * dot(&v1, &v1), 0.5 / ii * dot(&w1, &w1))
        } else {
            (zero, zero)
        };
        // Each particle's terms of each sum, as `add_particle` adds them: a free particle's
        // torque and gravity works, its work on it and kinetic energies; a member's work as
        // external work done on the system. A term the scalar code skips is a zero here,
        // which changes no sum: one that starts at +0 is never −0 (in round-to-nearest
        // `x + y` is −0 only when both are), so adding ±0 leaves its bits.
        let external = free.select(gravity_work, -on_i);
        let rows_a = F4::transpose4([dw[0], dw[1], dw[2], external]);
        let rows_torque = F4::transpose4([zero, free.select(torque_work, zero), zero, zero]);
        let rows_b = F4::transpose4([free.select(on, zero), free.select(kt, zero), free.select(kr, zero), zero]);
        // The sums, particle after particle (the tangential work gets the family's term, then
        // the torques').
        for l in 0..BATCH {
            acc_a = acc_a + rows_a[l];
            acc_a = acc_a + rows_torque[l];
            acc_b = acc_b + rows_b[l];
        }
    }
    sums.set_lanes(acc_a.to_array(), acc_b.to_array());
    n
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A number of varied magnitude and sign from a simple generator.
    fn draw(state: &mut u64) -> f64 {
        *state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        let u = (*state >> 11) as f64 / (1u64 << 53) as f64;
        (u - 0.5) * 10f64.powi(((*state >> 3) % 7) as i32 - 3)
    }

    #[test]
    fn the_lanes_kick_and_sum_as_the_scalar_loop_to_the_last_bit() {
        let mut st = 7u64;
        for case in 0..24 {
            let n = 3 + case * 5;
            let mut v = |_: usize| -> Vec3 { [draw(&mut st), draw(&mut st), draw(&mut st)] };
            let vecs: Vec<Vec<Vec3>> = (0..6).map(|_| (0..n).map(&mut v).collect()).collect();
            let fam: Vec<Vec<[Vec3; MECHANISMS]>> =
                (0..2).map(|_| (0..n).map(|i| [v(i), v(i), v(i)]).collect()).collect();
            let mass: Vec<f64> = (0..n).map(|_| 1.0 + draw(&mut st).abs()).collect();
            // Group members (no inverse mass): every third particle, or (every third case, with
            // and without the tangential family and the torques) one in eleven, so that many
            // batches hold free particles only.
            let member = |i: usize| if case % 3 != 1 { i % 3 == 1 } else { i % 11 == 5 };
            let inv_mass: Vec<f64> =
                mass.iter().enumerate().map(|(i, m)| if member(i) { 0.0 } else { 1.0 / m }).collect();
            let inv_inertia: Vec<f64> = mass.iter().map(|m| 2.5 / m).collect();
            let working = Working {
                mechanisms: [true, case % 2 == 0, case % 3 != 0],
                torques: case % 4 != 1,
                kinetic: case % 6 != 2,
            };
            let gravity = if case % 5 == 0 { vec3::ZERO } else { [0.0, -9.81, 0.1] };
            let dt = 2e-3;
            // The scalar loop: kick_one, then add_particle, particle after particle.
            let (mut v_scalar, mut w_scalar) = (vecs[1].clone(), vecs[3].clone());
            let mut scalar = StepSums::default();
            for k in 0..n {
                let total = crate::forces::total_of(&fam[1][k]);
                crate::integrator::kick_one(
                    &mut v_scalar[k],
                    &mut w_scalar[k],
                    total,
                    vecs[5][k],
                    gravity,
                    0.5 * dt,
                    inv_mass[k],
                    inv_inertia[k],
                );
                let step = super::super::ParticleStep {
                    v0: vecs[0][k],
                    v1: v_scalar[k],
                    w0: vecs[2][k],
                    w1: w_scalar[k],
                    f_prev: &fam[0][k],
                    f_now: &fam[1][k],
                    t_prev: vecs[4][k],
                    t_now: vecs[5][k],
                    mass: mass[k],
                    inv_mass: inv_mass[k],
                    inv_inertia: inv_inertia[k],
                };
                scalar.add_particle(&step, &working, gravity, dt);
            }
            let (mut v, mut w) = (vecs[1].clone(), vecs[3].clone());
            let mut run = ParticleRun {
                v0: &vecs[0],
                v: &mut v,
                w0: &vecs[2],
                w: &mut w,
                f_prev: &fam[0],
                f_now: &fam[1],
                t_prev: &vecs[4],
                t_now: &vecs[5],
                mass: &mass,
                inv_mass: &inv_mass,
                inv_inertia: &inv_inertia,
            };
            let mut lanes = StepSums::default();
            lanes.kick_and_add_run(&mut run, &working, gravity, dt);
            let bits = |a: &[Vec3]| a.iter().flatten().map(|z| z.to_bits()).collect::<Vec<u64>>();
            assert_eq!(bits(&v), bits(&v_scalar), "case {case}: velocities");
            assert_eq!(bits(&w), bits(&w_scalar), "case {case}: spins");
            assert_eq!(format!("{lanes:?}"), format!("{scalar:?}"), "case {case}: {n} particles");
        }
    }
}
