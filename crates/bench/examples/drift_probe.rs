//! What limits the drift (docs/performance-log.md, sixth stop): the arithmetic of the engine's
//! first half kick and drift (`integrator::kick_drift_run`: the kick with the three force
//! families, the spin kick, the copies of v and ω, the drift, the wrap into a box periodic
//! along x and z, the squared displacement since a reference and the rebuild test) on 832
//! particles, timed in isolation three ways:
//! - the engine's layout (`[f64; 3]` arrays) and a scalar loop, as the engine runs it;
//! - one array per component and loops the compiler vectorises (structure of arrays);
//! - the engine's layout four particles (twelve numbers) at a time in AVX2 registers, the
//!   per-particle factors spread over the components and the squared displacements summed
//!   after a transpose (as `simd::Flat12` does in the ledger).
//!
//! Each is timed drift after drift, and each drift after 4 MiB of other writes (its data then
//! come from beyond the core's caches, as in the engine, whose pair loop runs between two
//! drifts).
//!
//! A model of the drift's operations, not the engine's code: the vector versions leave out the
//! wrap's far case (a particle more than a box length out). Run:
//! `cargo run --release -p powderdamp-bench --example drift_probe` (the vector versions need
//! x86-64 with AVX2; without it only the first is timed).

use powderdamp_engine::Domain;
use std::hint::black_box;
use std::time::Instant;
type V = [f64; 3];
const N: usize = 832;

struct Aos {
    x: Vec<V>,
    v: Vec<V>,
    w: Vec<V>,
    v0: Vec<V>,
    w0: Vec<V>,
    sv: Vec<V>,
    f: Vec<[V; 3]>,
    t: Vec<V>,
    im: Vec<f64>,
    ii: Vec<f64>,
    r: Vec<V>,
    d2: Vec<f64>,
}
struct Soa {
    x: [Vec<f64>; 3],
    v: [Vec<f64>; 3],
    w: [Vec<f64>; 3],
    v0: [Vec<f64>; 3],
    w0: [Vec<f64>; 3],
    sv: [Vec<f64>; 3],
    f: [[Vec<f64>; 3]; 3],
    t: [Vec<f64>; 3],
    im: Vec<f64>,
    ii: Vec<f64>,
    r: [Vec<f64>; 3],
    d2: Vec<f64>,
}

#[inline(never)]
fn drift_aos(p: &mut Aos, h: f64, dt: f64, g: V, domain: &Domain, limit: f64) -> bool {
    let mut moved = false;
    for k in 0..N {
        p.v0[k] = p.v[k];
        p.w0[k] = p.w[k];
        let im = p.im[k];
        let f = p.f[k];
        let tot = [f[0][0] + f[1][0] + f[2][0], f[0][1] + f[1][1] + f[2][1], f[0][2] + f[1][2] + f[2][2]];
        let mut vk = p.v[k];
        for c in 0..3 {
            vk[c] = vk[c] + (tot[c] * (h * im) + g[c] * h);
        }
        p.v[k] = vk;
        for c in 0..3 {
            p.w[k][c] = p.w[k][c] + h * p.ii[k] * p.t[k][c];
        }
        p.sv[k] = vk;
        let x = p.x[k];
        // The engine's own wrap.
        let at = domain.wrap([x[0] + dt * vk[0], x[1] + dt * vk[1], x[2] + dt * vk[2]]);
        p.x[k] = at;
        let d = [at[0] - p.r[k][0], at[1] - p.r[k][1], at[2] - p.r[k][2]];
        let d2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
        p.d2[k] = d2;
        if d2 > limit {
            moved = true;
        }
    }
    moved
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline(never)]
fn drift_soa(p: &mut Soa, h: f64, dt: f64, g: V, domain: &Domain, limit: f64) -> bool {
    let (lo, l) = (domain.lo, [0, 1, 2].map(|c| domain.length(c)));
    // Per component: kick, copies, drift, wrap by selects (the rare far case left out here).
    let mut moved = 0u64;
    for c in 0..3 {
        let (v, v0, sv, x) = (&mut p.v[c][..N], &mut p.v0[c][..N], &mut p.sv[c][..N], &mut p.x[c][..N]);
        let (f0, f1, f2) = (&p.f[0][c][..N], &p.f[1][c][..N], &p.f[2][c][..N]);
        let im = &p.im[..N];
        let (gh, lo_c, l_c, inner) = (g[c] * h, lo[c], l[c], 0.999_999 * l[c]);
        let per = domain.periodic[c];
        for k in 0..N {
            v0[k] = v[k];
            let vk = v[k] + ((f0[k] + f1[k] + f2[k]) * (h * im[k]) + gh);
            v[k] = vk;
            sv[k] = vk;
            let a = x[k] + dt * vk;
            x[k] = if per {
                let t = a - lo_c;
                let w = if t >= 0.0 && t < inner { t } else { t + l_c };
                let w = if w >= l_c { w - l_c } else { w };
                lo_c + w
            } else {
                a
            };
        }
        let (w, w0, t, ii) = (&mut p.w[c][..N], &mut p.w0[c][..N], &p.t[c][..N], &p.ii[..N]);
        for k in 0..N {
            w0[k] = w[k];
            w[k] = w[k] + h * ii[k] * t[k];
        }
    }
    let d2 = &mut p.d2[..N];
    let (x0, x1, x2, r0, r1, r2) = (&p.x[0][..N], &p.x[1][..N], &p.x[2][..N], &p.r[0][..N], &p.r[1][..N], &p.r[2][..N]);
    for k in 0..N {
        let (a, b, c) = (x0[k] - r0[k], x1[k] - r1[k], x2[k] - r2[k]);
        let q = a * a + b * b + c * c;
        d2[k] = q;
        moved |= (q > limit) as u64;
    }
    moved != 0
}

/// The drift on the [f64; 3] arrays, four particles (twelve numbers) at a time in AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline(never)]
fn drift_flat(p: &mut Aos, h: f64, dt: f64, g: V, domain: &Domain, limit: f64) -> bool {
    use std::arch::x86_64::*;
    let (lo, l) = (domain.lo, [0, 1, 2].map(|c| domain.length(c)));
    // SAFETY: the caller checked AVX2; every pointer below reads or writes four particles'
    // numbers within the arrays (the loop stops at a multiple of four, N = 832).
    unsafe {
        // Per-number patterns of the twelve: component c of number q is q % 3.
        let pat = |f: &dyn Fn(usize) -> f64| -> [__m256d; 3] {
            let a: [f64; 12] = std::array::from_fn(|q| f(q % 3));
            [_mm256_loadu_pd(a.as_ptr()), _mm256_loadu_pd(a.as_ptr().add(4)), _mm256_loadu_pd(a.as_ptr().add(8))]
        };
        let gh = pat(&|c| g[c] * h);
        let lo_v = pat(&|c| lo[c]);
        let len_v = pat(&|c| l[c]);
        let inner = pat(&|c| 0.999_999 * l[c]);
        let per = pat(&|c| if domain.periodic[c] { f64::from_bits(u64::MAX) } else { 0.0 });
        let zero = _mm256_setzero_pd();
        let dtv = _mm256_set1_pd(dt);
        let mut moved = false;
        let three = _mm256_set_epi64x(0, -1, -1, -1);
        let spread = |s: __m256d| -> [__m256d; 3] {
            [
                _mm256_permute4x64_pd::<0b01_00_00_00>(s),
                _mm256_permute4x64_pd::<0b10_10_01_01>(s),
                _mm256_permute4x64_pd::<0b11_11_11_10>(s),
            ]
        };
        for at in (0..N).step_by(4) {
            let x = p.x[at..].as_mut_ptr() as *mut f64;
            let v = p.v[at..].as_mut_ptr() as *mut f64;
            let w = p.w[at..].as_mut_ptr() as *mut f64;
            let v0 = p.v0[at..].as_mut_ptr() as *mut f64;
            let w0 = p.w0[at..].as_mut_ptr() as *mut f64;
            let sv = p.sv[at..].as_mut_ptr() as *mut f64;
            let t = p.t[at..].as_ptr() as *const f64;
            let r = p.r[at..].as_ptr() as *const f64;
            let f = p.f[at..].as_ptr() as *const f64;
            let fs = |q: usize| -> __m256d {
                let b = f.add(9 * q);
                _mm256_add_pd(
                    _mm256_add_pd(_mm256_loadu_pd(b), _mm256_loadu_pd(b.add(3))),
                    _mm256_maskload_pd(b.add(6), three),
                )
            };
            let tt = [fs(0), fs(1), fs(2), fs(3)];
            let tot = [
                _mm256_blend_pd::<0b1000>(tt[0], _mm256_permute4x64_pd::<0>(tt[1])),
                _mm256_blend_pd::<0b1100>(
                    _mm256_permute4x64_pd::<0b00_00_10_01>(tt[1]),
                    _mm256_permute4x64_pd::<0b01_00_00_00>(tt[2]),
                ),
                _mm256_blend_pd::<0b1110>(
                    _mm256_permute4x64_pd::<0b00_00_00_10>(tt[2]),
                    _mm256_permute4x64_pd::<0b10_01_00_00>(tt[3]),
                ),
            ];
            let him = spread(_mm256_mul_pd(_mm256_set1_pd(h), _mm256_loadu_pd(p.im[at..].as_ptr())));
            let hii = spread(_mm256_mul_pd(_mm256_set1_pd(h), _mm256_loadu_pd(p.ii[at..].as_ptr())));
            let mut d2 = [zero; 3];
            for j in 0..3 {
                let o = 4 * j;
                let vj = _mm256_loadu_pd(v.add(o));
                let wj = _mm256_loadu_pd(w.add(o));
                _mm256_storeu_pd(v0.add(o), vj);
                _mm256_storeu_pd(w0.add(o), wj);
                let vk = _mm256_add_pd(vj, _mm256_add_pd(_mm256_mul_pd(tot[j], him[j]), gh[j]));
                _mm256_storeu_pd(v.add(o), vk);
                _mm256_storeu_pd(sv.add(o), vk);
                _mm256_storeu_pd(w.add(o), _mm256_add_pd(wj, _mm256_mul_pd(hii[j], _mm256_loadu_pd(t.add(o)))));
                let a = _mm256_add_pd(_mm256_loadu_pd(x.add(o)), _mm256_mul_pd(dtv, vk));
                let tq = _mm256_sub_pd(a, lo_v[j]);
                let inside =
                    _mm256_and_pd(_mm256_cmp_pd::<_CMP_GE_OQ>(tq, zero), _mm256_cmp_pd::<_CMP_LT_OQ>(tq, inner[j]));
                let wq = _mm256_blendv_pd(_mm256_add_pd(tq, len_v[j]), tq, inside);
                let wq = _mm256_blendv_pd(wq, _mm256_sub_pd(wq, len_v[j]), _mm256_cmp_pd::<_CMP_GE_OQ>(wq, len_v[j]));
                let xn = _mm256_blendv_pd(a, _mm256_add_pd(lo_v[j], wq), per[j]);
                _mm256_storeu_pd(x.add(o), xn);
                let d = _mm256_sub_pd(xn, _mm256_loadu_pd(r.add(o)));
                d2[j] = _mm256_mul_pd(d, d);
            }
            // Sum each particle's three squares: transpose the twelve numbers.
            let [a, b, c] = d2;
            let u0 = _mm256_blend_pd::<0b1100>(a, b);
            let u1 = _mm256_permute2f128_pd::<0x21>(a, c);
            let u2 = _mm256_blend_pd::<0b1100>(b, c);
            let sx = _mm256_shuffle_pd::<0b1010>(u0, u1);
            let sy = _mm256_shuffle_pd::<0b0101>(u0, u2);
            let sz = _mm256_shuffle_pd::<0b1010>(u1, u2);
            let q = _mm256_add_pd(_mm256_add_pd(sx, sy), sz);
            _mm256_storeu_pd(p.d2[at..].as_mut_ptr(), q);
            moved |= _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_GT_OQ>(q, _mm256_set1_pd(limit))) != 0;
        }
        moved
    }
}

fn main() {
    let mut s = 1u64;
    let mut rnd = || {
        s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut vecs = |sc: V, off: f64| -> Vec<V> {
        (0..N).map(|_| [off + sc[0] * rnd(), off + sc[1] * rnd(), off + sc[2] * rnd()]).collect()
    };
    // Positions in the reference cell's box (2 × 0.57 × 0.4 mm), its speeds, spins and forces.
    let mut a = Aos {
        x: vecs([2e-3, 5.7e-4, 4e-4], 0.0),
        v: vecs([0.1; 3], -0.05),
        w: vecs([1e3; 3], -5e2),
        v0: vecs([0.0; 3], 0.0),
        w0: vecs([0.0; 3], 0.0),
        sv: vecs([0.0; 3], 0.0),
        f: (0..N).map(|_| [[1e-6; 3], [2e-6; 3], [3e-7; 3]]).collect(),
        t: vecs([1e-11; 3], 0.0),
        im: vec![1.0 / 5.8e-10; N],
        ii: vec![1.0 / 3.7e-19; N],
        r: vec![[0.0; 3]; N],
        d2: vec![0.0; N],
    };
    a.r = a.x.clone();
    let comp = |v: &Vec<V>| -> [Vec<f64>; 3] {
        [v.iter().map(|p| p[0]).collect(), v.iter().map(|p| p[1]).collect(), v.iter().map(|p| p[2]).collect()]
    };
    let fam = |m: usize| comp(&a.f.iter().map(|f| f[m]).collect());
    let mut b = Soa {
        x: comp(&a.x),
        v: comp(&a.v),
        w: comp(&a.w),
        v0: comp(&a.v0),
        w0: comp(&a.w0),
        sv: comp(&a.sv),
        f: [fam(0), fam(1), fam(2)],
        t: comp(&a.t),
        im: a.im.clone(),
        ii: a.ii.clone(),
        r: comp(&a.r),
        d2: a.d2.clone(),
    };
    let (h, dt, g, limit) = (1e-9, 2e-9, [0.0, -9.81, 0.0], 1e-12);
    let domain = Domain { lo: [0.0; 3], hi: [2e-3, 1.0, 4e-4], periodic: [true, false, true] };
    // Each way twice: drift after drift (the data stay in the caches), and each drift after
    // 4 MiB of other writes (the caches' contents replaced, as the pair loop does between two
    // drifts of the engine; only the drift is timed).
    let mut other = vec![0u64; 1 << 19];
    for round in 0..5 {
        for evict in [false, true] {
            let mut other = evict.then_some(&mut other);
            let ta = timed(&mut other, || black_box(drift_aos(black_box(&mut a), h, dt, g, &domain, limit)));
            let how = if evict { "after other writes" } else { "drift after drift" };
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the processor has AVX2.
                let tb =
                    timed(&mut other, || black_box(unsafe { drift_soa(black_box(&mut b), h, dt, g, &domain, limit) }));
                // SAFETY: the processor has AVX2.
                let tc =
                    timed(&mut other, || black_box(unsafe { drift_flat(black_box(&mut a), h, dt, g, &domain, limit) }));
                println!("round {round}, {how}: AoS scalar {ta:.2} µs, SoA {tb:.2} µs, AoS in AVX2 lanes {tc:.2} µs per drift of {N} particles");
                continue;
            }
            println!("round {round}, {how}: AoS scalar {ta:.2} µs per drift of {N} particles (no AVX2: the vector versions not timed)");
        }
        let _ = &mut b;
    }
}

/// µs per call of `drift`: over 20 000 calls in a row, or (with `other`) over 4 000 calls,
/// each after a write to every word of `other`, timed call by call.
fn timed(other: &mut Option<&mut Vec<u64>>, mut drift: impl FnMut() -> bool) -> f64 {
    let Some(other) = other else {
        let reps = 20_000;
        let t0 = Instant::now();
        for _ in 0..reps {
            drift();
        }
        return t0.elapsed().as_secs_f64() / reps as f64 * 1e6;
    };
    let reps = 4_000;
    let mut total = 0.0;
    for _ in 0..reps {
        other.iter_mut().for_each(|x| *x = x.wrapping_add(1));
        black_box(&mut *other);
        let t0 = Instant::now();
        drift();
        total += t0.elapsed().as_secs_f64();
    }
    total / reps as f64 * 1e6
}
