//! Criterion benchmarks of the contact kernels and the neighbour rebuild (docs/performance.md).
//!
//! Run: `cargo bench -p powderdamp-bench`. Each kernel is called along a path that moves the
//! contact by a small fraction of α_f per call, so warm starts behave as in a run.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use powderdamp_bench::{approach_path, reference_cloud, reference_constants, reference_packing, uniform};
use powderdamp_engine::contact::hysteresis::{normal_force, NormalState};
use powderdamp_engine::contact::lanes::{self, LANES};
use powderdamp_engine::contact::thornton_yin::{tangential_force, TangentialInput, TangentialState};
use powderdamp_engine::contact::{interact, ContactModel, PairGeometry, PairState};
use powderdamp_engine::neighbours::NeighbourSearch;

fn jkr_radius(cr: &mut Criterion) {
    let c = reference_constants();
    let mut a = c.curve_r.stable_radius(c.alpha_f_r, f64::NAN).unwrap();
    let mut k = 0;
    cr.bench_function("jkr_radius (warm start)", |b| {
        b.iter(|| {
            k += 1;
            a = c.curve_r.stable_radius(black_box(approach_path(&c, k)), a).unwrap();
            a
        })
    });
}

fn hysteresis_update(cr: &mut Criterion) {
    let c = reference_constants();
    let model = ContactModel::default();
    let band = model.reversal_band * c.alpha_f_r;
    let mut s = NormalState::default();
    normal_force(c.alpha_f_r, &c, model.hysteresis, model.separation, band, &mut s);
    let mut k = 0;
    cr.bench_function("hysteresis update (switch)", |b| {
        b.iter(|| {
            k += 1;
            normal_force(black_box(approach_path(&c, k)), &c, model.hysteresis, model.separation, band, &mut s).p
        })
    });
}

fn thornton_yin(cr: &mut Criterion) {
    let c = reference_constants();
    let a = c.curve_r.stable_radius(c.alpha_f_r, f64::NAN).unwrap();
    let p = powderdamp_engine::contact::jkr::force_at_fixed_radius(a, c.alpha_f_r, c.r_star, c.e_star);
    let mut s = TangentialState::default();
    let mut k = 0;
    cr.bench_function("thornton_yin (sticking)", |b| {
        b.iter(|| {
            k += 1;
            let sign = if (k / 32) % 2 == 0 { 1.0 } else { -1.0 };
            let x = TangentialInput {
                n: [0.0, 1.0, 0.0],
                slip: [sign * 1e-13, 0.0, 0.0],
                p,
                pc: c.pc_r,
                a_normal: a,
                r_star: c.r_star,
                e_star: c.e_star,
                g_star: c.g_star,
                friction: c.friction,
                rescale: ContactModel::default().spring_rescale,
            };
            tangential_force(black_box(&x), &mut s).force
        })
    });
}

fn whole_pair(cr: &mut Criterion) {
    let c = reference_constants();
    let model = ContactModel::default();
    let mut s = PairState::default();
    let mut k = 0;
    cr.bench_function("whole pair (interact)", |b| {
        b.iter(|| {
            k += 1;
            let sign = if (k / 32) % 2 == 0 { 1.0 } else { -1.0 };
            let g = PairGeometry {
                n: [0.0, 1.0, 0.0],
                alpha: approach_path(&c, k),
                slip: [sign * 1e-13, 0.0, 0.0],
                v_n: 1e-3,
                dt: 2e-9,
            };
            interact(&model, &c, black_box(&g), &mut s).p_contact
        })
    });
}

/// [`LANES`] (eight) steady contacts through the lanes (`contact::lanes::steady`), on eight
/// phases of the reference path: compare with eight times the whole pair.
fn pairs_in_lanes(cr: &mut Criterion) {
    let c = reference_constants();
    let model = ContactModel::default();
    if !lanes::model_takes_lanes(&model) {
        return;
    }
    // Into contact and onto the path by the scalar law, then the lanes.
    let mut s = [PairState::default(); LANES];
    let geometry = |k: usize, l: usize| PairGeometry {
        n: [0.0, 1.0, 0.0],
        alpha: approach_path(&c, k + 16 * l),
        slip: [if (k / 32) % 2 == 0 { 1e-13 } else { -1e-13 }, 0.0, 0.0],
        v_n: 1e-3,
        dt: 2e-9,
    };
    for (l, st) in s.iter_mut().enumerate() {
        for k in 0..64 {
            interact(&model, &c, &geometry(k, l), st);
        }
    }
    let mut k = 64;
    cr.bench_function("eight steady pairs in lanes", |b| {
        b.iter(|| {
            k += 1;
            let g: [PairGeometry; LANES] = std::array::from_fn(|l| geometry(k, l));
            let (f, _) = lanes::steady(&model, [&c; LANES], std::array::from_fn(|l| black_box(&g[l])), &mut s, false);
            f[0].p_contact
        })
    });
}

/// The neighbour search the rebuild benchmarks time: a reach of 100 nm and the skin of earlier
/// stops (3.6 µm, 0.1 R_min), not today's default, so that the figures compare across stops
/// (docs/performance-log.md, thirtieth stop).
fn search_of_earlier_stops() -> NeighbourSearch {
    NeighbourSearch::new(100e-9, 3.6e-6)
}

fn neighbour_rebuild(cr: &mut Criterion) {
    let (p, domain) = reference_cloud();
    let mut search = search_of_earlier_stops();
    let mut out = Vec::new();
    cr.bench_function("neighbour rebuild (832 particles)", |b| {
        b.iter(|| {
            search.build(black_box(&p), &domain, &mut out);
            out.len()
        })
    });
}

/// The reference packing in 16 versions, each particle moved by up to ±1 µm along each axis
/// (a quarter of the skin) and taken in turns: the same packing at every call would let the
/// processor learn the scan's branches, which a run's builds, each of new positions, cannot.
fn neighbour_rebuild_of_the_reference_packing(cr: &mut Criterion) {
    let Some((p, domain)) = reference_packing() else {
        eprintln!("python/powderdamp/data/shear_cell_832.csv not readable: no rebuild of the reference packing timed");
        return;
    };
    let mut u = uniform(99);
    let mut next = || u() - 0.5;
    let versions: Vec<_> = (0..16)
        .map(|_| {
            let mut q = p.clone();
            for x in &mut q.position {
                for c in x.iter_mut() {
                    *c += 2e-6 * next();
                }
            }
            q
        })
        .collect();
    let mut search = search_of_earlier_stops();
    let (mut out, mut k) = (Vec::new(), 0);
    cr.bench_function("neighbour rebuild (reference packing)", |b| {
        b.iter(|| {
            k = (k + 1) % versions.len();
            search.build(black_box(&versions[k]), &domain, &mut out);
            out.len()
        })
    });
}

criterion_group!(
    kernels,
    jkr_radius,
    hysteresis_update,
    thornton_yin,
    whole_pair,
    pairs_in_lanes,
    neighbour_rebuild,
    neighbour_rebuild_of_the_reference_packing
);
criterion_main!(kernels);
