//! The blocks' end of a step against the engine's, chunk by chunk, on random runs that take
//! these paths: free particles, group members, a particle of no group, positions near the
//! box's edges and beyond them, displacements beyond the rebuild limit, gravity or none, the
//! families and the torques working or not, the kinetic energies made or not, drifting ahead or not.

use super::{
    blocks_of, end_of_step, end_of_step_on_arrays, end_of_step_scalar, load, motion_of, unload, Drifted, EndOfStep,
    Given, Motion, Unloaded, BLOCK,
};
use crate::chunks::PARTICLE_CHUNK;
use crate::domain::Domain;
use crate::integrator::{DriftSetup, GroupStep};
use crate::ledger::{Ledger, StepSums};
use crate::neighbours::NeighbourSearch;
use crate::particles::FREE;
use crate::random::Lcg;
use crate::vec3::Vec3;

/// What a case gives the end of a step besides its motion (the arrays of [`Given`]).
struct Inputs {
    f_now: Vec<[Vec3; 3]>,
    f_prev: Vec<[Vec3; 3]>,
    t_now: Vec<Vec3>,
    t_prev: Vec<Vec3>,
    mass: Vec<f64>,
    inv_mass: Vec<f64>,
    inv_inertia: Vec<f64>,
    group: Vec<u32>,
    built: Vec<Vec3>,
    reference: Vec<Vec3>,
}

impl Inputs {
    fn given(&self) -> Given<'_> {
        Given {
            f_now: &self.f_now,
            f_prev: &self.f_prev,
            t_now: &self.t_now,
            t_prev: &self.t_prev,
            mass: &self.mass,
            inv_mass: &self.inv_mass,
            inv_inertia: &self.inv_inertia,
            group: &self.group,
            built: &self.built,
            reference: &self.reference,
        }
    }
}

fn domain() -> Domain {
    Domain { lo: [-1e-4, 0.0, 2e-5], hi: [1.9e-3, 1.0, 4.2e-4], periodic: [true, false, true] }
}

/// `n` particles: free ones in runs and group members between them, a few members elsewhere
/// and a few particles of no group; positions in the box, at its edges and beyond; positions
/// at the last build within the rebuild limit, beyond it, and a box length away.
fn case(g: &mut Lcg, n: usize) -> (Motion, Inputs) {
    let d = domain();
    let mut x: Vec<Vec3> = (0..n).map(|_| [0, 1, 2].map(|c| d.lo[c] + (d.hi[c] - d.lo[c]) * g.next())).collect();
    let families = |g: &mut Lcg| -> Vec<[Vec3; 3]> {
        let (a, b, c) = (g.vecs(n, 4e-6, -2e-6), g.vecs(n, 2e-6, -1e-6), g.vecs(n, 6e-7, -3e-7));
        (0..n).map(|i| [a[i], b[i], c[i]]).collect()
    };
    let (f_now, f_prev) = (families(g), families(g));
    let mut built = x.clone();
    let (mut mass, mut inv_mass, mut inv_inertia, mut group) =
        (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![FREE; n]);
    for i in 0..n {
        let u = g.next();
        if u < 0.1 {
            x[i][0] = d.lo[0] + 1e-9 * (g.next() - 0.5);
        } else if u < 0.2 {
            x[i][2] = d.hi[2] - 1e-9 * g.next();
        } else if u < 0.23 {
            // More than a box length out (the wrap's general formula).
            x[i][0] = d.lo[0] - (d.hi[0] - d.lo[0]) * (1.2 + g.next());
        }
        let e = g.next();
        built[i] = if e < 0.8 {
            [x[i][0] + 1e-6 * (g.next() - 0.5), x[i][1], x[i][2] - 1e-6 * g.next()]
        } else if e < 0.9 {
            [x[i][0] + 3e-6, x[i][1], x[i][2]]
        } else {
            [x[i][0] - 2e-3, x[i][1], x[i][2]]
        };
        mass[i] = 5.8e-10 * (0.5 + g.next());
        let m = g.next();
        (inv_mass[i], inv_inertia[i], group[i]) = if (i / 24) % 3 != 1 && m < 0.93 {
            (1.0 / mass[i], 1.0 / (3.7e-19 * (0.5 + g.next())), FREE)
        } else if m < 0.985 {
            (0.0, 0.0, (i % 2) as u32)
        } else {
            (0.0, 0.0, 7)
        };
    }
    let reference = (0..n).map(|i| [built[i][0] - 1e-7, built[i][1], built[i][2] + 3e-8]).collect();
    let motion = Motion {
        vectors: [
            x,
            g.vecs(n, 0.2, -0.1),
            g.vecs(n, 2e3, -1e3),
            g.vecs(n, 0.2, -0.1),
            g.vecs(n, 2e3, -1e3),
            g.vecs(n, 0.2, -0.1),
        ],
        moved2: vec![0.0; n],
    };
    let inputs = Inputs {
        t_now: g.vecs(n, 2e-11, -1e-11),
        t_prev: g.vecs(n, 2e-11, -1e-11),
        f_now,
        f_prev,
        mass,
        inv_mass,
        inv_inertia,
        group,
        built,
        reference,
    };
    (motion, inputs)
}

/// The bits of every output.
fn bits(m: &Motion) -> (Vec<Vec<u64>>, Vec<u64>) {
    (
        m.vectors.iter().map(|v| v.iter().flatten().map(|z| z.to_bits()).collect()).collect(),
        m.moved2.iter().map(|d| d.to_bits()).collect(),
    )
}

#[test]
fn the_blocks_end_a_step_as_the_engine_does_to_the_last_bit() {
    let mut g = Lcg(11);
    let groups: Vec<GroupStep> = (0..2)
        .map(|k| GroupStep {
            d1: [1e-7 * k as f64, 0.0, -3e-8],
            centre: [0.0; 3],
            v: [0.1 * k as f64, 0.0, 0.0],
            v_step: [0.05, 0.0, 0.0],
        })
        .collect();
    let dom = domain();
    let mut beyond_limit = 0;
    for case_no in 0..16 {
        let n = 203 + case_no;
        let (mut motion, inputs) = case(&mut g, n);
        let given = inputs.given();
        // This step's forces in either slot.
        let now = case_no % 2;
        let mut start = Vec::new();
        load(&mut start, motion.vectors.each_ref().map(|v| &v[..]), &given, now);
        let (start_moved2, start_vectors) = (motion.moved2.clone(), motion.vectors.clone());
        let mut search = NeighbourSearch::new(1e-7, 4e-6);
        search.reference = inputs.built.clone();
        let gravity = if case_no % 3 == 0 { [0.0; 3] } else { [0.3, -9.81, 0.1] };
        // Each family and the torques working or not (the tangential family and the torques
        // off where neither end of the step has a tangential force).
        let working = Ledger::working_from(
            [case_no % 2 == 0, case_no % 6 < 4, case_no % 4 != 1],
            [false, case_no % 5 == 2, false],
            case_no % 3 != 1,
        );
        let dt = 2e-9;
        let i = &inputs;
        let next = DriftSetup {
            inv_mass: &i.inv_mass,
            inv_inertia: &i.inv_inertia,
            group: &i.group,
            gravity,
            dt,
            domain: &dom,
            groups: &groups,
            reference: &i.reference,
            search: &search,
        };
        let e = EndOfStep { working, gravity, dt, now, next: (case_no % 7 != 3).then_some(&next), clear_next: true };
        let chunks = n.div_ceil(PARTICLE_CHUNK);
        let (mut engine_sums, mut engine_flags) = (vec![StepSums::default(); chunks], vec![false; chunks]);
        let engine_moved = end_of_step_on_arrays(&mut motion, &given, &e, &mut engine_sums, &mut engine_flags);
        beyond_limit += motion.moved2.iter().filter(|&&d| d > search.rebuild_limit2()).count();
        // The blocks: in lanes where the processor has AVX2, and one by one.
        for way in ["as built", "one by one"] {
            let (mut blocks, mut sums, mut flags) =
                (start.clone(), vec![StepSums::default(); chunks], vec![false; chunks]);
            // The drifted arrays, from the start (where not drifting ahead, none).
            let (mut moved2, [mut x, _, mut w, _, _, mut sv]) = (start_moved2.clone(), start_vectors.clone());
            let mut out = if e.next.is_some() {
                Drifted { moved2: &mut moved2, x: &mut x, w: &mut w, step_velocity: &mut sv }
            } else {
                Drifted::default()
            };
            let moved = if way == "as built" {
                end_of_step(&mut blocks, n, &e, &mut sums, (&mut flags, out))
            } else {
                let mut moved = false;
                for (k, chunk) in blocks.chunks_mut(PARTICLE_CHUNK / BLOCK).enumerate() {
                    let at = k * PARTICLE_CHUNK;
                    let count = (n - at).min(PARTICLE_CHUNK);
                    flags[k] = end_of_step_scalar(chunk, count, &e, &mut sums[k], out.part(at, count));
                    moved |= flags[k];
                }
                moved
            };
            assert_eq!(format!("{sums:?}"), format!("{engine_sums:?}"), "case {case_no}, {way}: the chunks' sums");
            assert_eq!(moved, engine_moved, "case {case_no}, {way}: the rebuild test");
            assert_eq!(flags, engine_flags, "case {case_no}, {way}: each chunk's rebuild test");
            let (got, want) = (bits(&motion_of(&blocks, &moved2)), bits(&motion));
            for (name, (a, b)) in Motion::NAMES.iter().zip(got.0.iter().zip(&want.0)) {
                assert!(a == b, "case {case_no}, {way}: {name}");
            }
            assert!(got.1 == want.1, "case {case_no}, {way}: moved2");
            // The drifted arrays, where drifting ahead: the engine's positions, spins and step
            // velocities.
            let drifted = Motion { vectors: [x, vec![], w, vec![], vec![], sv], moved2: vec![] };
            for c in [0, 2, 5].into_iter().filter(|_| e.next.is_some()) {
                assert!(bits(&drifted).0[c] == want.0[c], "case {case_no}, {way}: drifted {}", Motion::NAMES[c]);
            }
            // Drifting ahead, the step before's forces are cleared for the next step's scatter
            // (and this step's kept); otherwise both slots are as loaded.
            for (b, s) in blocks.iter().zip(&start) {
                assert!(b.f[now] == s.f[now] && b.t[now] == s.t[now], "case {case_no}, {way}: this step's forces kept");
                let (f, t) = if e.next.is_some() {
                    (Default::default(), Default::default())
                } else {
                    (s.f[1 - now], s.t[1 - now])
                };
                assert!(b.f[1 - now] == f && b.t[1 - now] == t, "case {case_no}, {way}: the step before's forces");
            }
        }
    }
    assert!(beyond_limit > 0, "some particle beyond the rebuild limit");
}

#[test]
#[should_panic(expected = "this step's dt and gravity")]
fn a_next_half_of_another_step_is_refused() {
    let (motion, inputs) = case(&mut Lcg(3), 8);
    let mut blocks = blocks_of(&motion, &inputs.given());
    let (dom, search) = (domain(), NeighbourSearch::new(1e-7, 4e-6));
    let i = &inputs;
    let next = DriftSetup {
        inv_mass: &i.inv_mass,
        inv_inertia: &i.inv_inertia,
        group: &i.group,
        gravity: [0.0; 3],
        dt: 3e-9,
        domain: &dom,
        groups: &[],
        reference: &i.reference,
        search: &search,
    };
    let e = EndOfStep {
        working: Ledger::working_from([true; 3], [true; 3], false),
        gravity: [0.0; 3],
        dt: 2e-9,
        now: 0,
        next: Some(&next),
        clear_next: true,
    };
    let (mut moved2, mut x, mut w, mut sv) = (vec![0.0; 8], vec![[0.0; 3]; 8], vec![[0.0; 3]; 8], vec![[0.0; 3]; 8]);
    let out = Drifted { moved2: &mut moved2, x: &mut x, w: &mut w, step_velocity: &mut sv };
    end_of_step(&mut blocks, 8, &e, &mut [StepSums::default()], (&mut [false], out));
}

#[test]
fn unloading_gives_back_what_was_loaded_with_the_forces_in_either_slot() {
    let (motion, inputs) = case(&mut Lcg(5), 37);
    let n = motion.moved2.len();
    for now in 0..2 {
        let mut blocks = Vec::new();
        load(&mut blocks, motion.vectors.each_ref().map(|v| &v[..]), &inputs.given(), now);
        let mut out = motion.clone();
        out.vectors.iter_mut().for_each(|v| v.fill([0.0; 3]));
        let (mut f_now, mut f_prev) = (vec![[[0.0; 3]; 3]; n], vec![[[0.0; 3]; 3]; n]);
        let (mut t_now, mut t_prev) = (vec![[0.0; 3]; n], vec![[0.0; 3]; n]);
        let [a, b, c, d, e, f] = &mut out.vectors;
        let to = Unloaded {
            vectors: [a, b, c, d, e, f],
            f_now: &mut f_now,
            f_prev: &mut f_prev,
            t_now: &mut t_now,
            t_prev: &mut t_prev,
        };
        unload(&blocks, to, now);
        assert!(bits(&out) == bits(&motion), "slot {now}: the motion");
        assert!(f_now == inputs.f_now && f_prev == inputs.f_prev, "slot {now}: the forces");
        assert!(t_now == inputs.t_now && t_prev == inputs.t_prev, "slot {now}: the torques");
        assert!(
            blocks[n / BLOCK].x[0][n % BLOCK..].iter().all(|&z| z == 0.0),
            "slot {now}: the last block's unused places"
        );
    }
}
