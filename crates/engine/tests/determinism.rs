//! Bit-identical results for any number of threads.

mod common;

use powderdamp_engine::System;

/// A periodic cubic lattice of adhesive spheres 20 nm apart with deterministic random
/// velocities (each component within ±`speed`/2, m/s), large enough that the pair loop runs in
/// parallel.
fn lattice(n: usize, speed: f64) -> System {
    common::lattice(n, 20e-9, speed, 1e3)
}

fn run_with_threads(threads: usize) -> System {
    let mut s = lattice(15, 0.5); // 3375 particles, 10125 pairs: neither a whole number of chunks
    s.threads = Some(threads);
    let mut rec = powderdamp_engine::Record::default();
    s.run(150, 50, &[], &mut rec).unwrap();
    s.run(150, 50, &[], &mut rec).unwrap();
    s
}

#[test]
fn results_are_bit_identical_for_any_number_of_threads() {
    let one = run_with_threads(1);
    assert!(one.pairs.len() >= powderdamp_engine::forces::PARALLEL_THRESHOLD, "the parallel path must run");
    assert!(one.forces.totals.n_contacts > 100, "contacts must form: {}", one.forces.totals.n_contacts);
    // Seven blocks: the later blocks find the pairs reaching them through the incidence lists
    // (`forces::scatter_block`), the others by a pass over the earlier pairs. Two, eight and
    // nine: each size of the hand-overs' parts (`chunks::PerBlock`: two places, eight, a
    // vector).
    for threads in [2, 3, 7, 8, 9] {
        let other = run_with_threads(threads);
        assert_eq!(one.particles.position, other.particles.position, "{threads} threads");
        assert_eq!(one.particles.velocity, other.particles.velocity);
        assert_eq!(one.particles.omega, other.particles.omega);
        assert_eq!(one.ledger, other.ledger);
        assert_eq!(one.forces.totals.virial, other.forces.totals.virial);
    }
}

/// The scatter in registers (`forces::scatter_lanes`), which a run takes where the pairs are
/// dense, gives the bits of the scalar scatter, on one thread and on several; and so do the two
/// in turns, step by step: a step in registers leaves the next step's force slot uncleared
/// (the scatter in registers writes it whole), which the scalar scatter of the step after must
/// clear first.
#[test]
fn the_scatter_in_registers_changes_no_bit() {
    let run = |threads: usize, choose: &dyn Fn(&mut System)| {
        // Pressed together: each particle touches its lattice neighbours (3 contacts each).
        let mut s = common::lattice(11, -2e-9, 0.5, 1e3);
        s.threads = Some(threads);
        choose(&mut s);
        let mut rec = powderdamp_engine::Record::default();
        s.run(120, 40, &[], &mut rec).unwrap();
        s
    };
    let plain = run(1, &|s| s.choose_scatter(Some(false)));
    let (contacts, n) = (plain.forces.totals.n_contacts, plain.particles.len());
    assert!(contacts >= n, "a dense packing, where the run chooses the registers: {contacts} contacts, {n} particles");
    let check = |other: &System, what: &str| {
        assert_eq!(plain.particles.position, other.particles.position, "{what}");
        assert_eq!(plain.particles.velocity, other.particles.velocity, "{what}");
        assert_eq!(plain.particles.omega, other.particles.omega, "{what}");
        assert_eq!(plain.forces.force, other.forces.force, "{what}");
        assert_eq!(plain.forces.torque, other.forces.torque, "{what}");
        assert_eq!(plain.ledger, other.ledger, "{what}");
    };
    for (threads, lanes) in [(1, None), (1, Some(true)), (2, None), (3, None), (2, Some(false))] {
        check(&run(threads, &|s| s.choose_scatter(lanes)), &format!("{threads} threads, {lanes:?}"));
    }
    for threads in [1, 2] {
        check(&run(threads, &|s| s.scatter_in_turns()), &format!("{threads} threads, in turns"));
    }
}

/// Each thread's share of a phase follows the times of its blocks (`load_share`); wherever
/// the blocks' ends fall, the bits are those of one thread.
#[test]
fn results_are_bit_identical_for_any_placement_of_the_threads_work() {
    let one = run_with_threads(1);
    for (pairs, particles) in [(vec![0.15, 0.85], vec![0.8, 0.2]), (vec![0.6, 0.1, 0.3], vec![0.1, 0.3, 0.6])] {
        let mut s = lattice(15, 0.5);
        s.threads = Some(pairs.len());
        s.fix_load_shares(&pairs, &particles);
        let mut rec = powderdamp_engine::Record::default();
        s.run(150, 50, &[], &mut rec).unwrap();
        s.run(150, 50, &[], &mut rec).unwrap();
        let label = format!("shares {pairs:?} and {particles:?}");
        assert_eq!(one.particles.position, s.particles.position, "{label}");
        assert_eq!(one.particles.velocity, s.particles.velocity, "{label}");
        assert_eq!(one.particles.omega, s.particles.omega, "{label}");
        assert_eq!(one.ledger, s.ledger, "{label}");
        assert_eq!(one.forces.totals.virial, s.forces.totals.virial, "{label}");
    }
}

/// A run makes each step's first half at the end of the step before (`System::advance`); it
/// must give the bits of the same steps taken one by one, neighbour rebuilds included.
#[test]
fn a_run_gives_the_bits_of_its_steps_taken_one_by_one() {
    for threads in [1, 2] {
        let mut stepped = lattice(8, 10.0);
        for _ in 0..3000 {
            stepped.step();
        }
        let mut run = lattice(8, 10.0);
        run.threads = Some(threads);
        let mut rec = powderdamp_engine::Record::default();
        run.run(1000, 7, &[], &mut rec).unwrap(); // recorded steps in between, and the last
        run.run(2000, 5000, &[], &mut rec).unwrap();
        assert!(stepped.search.builds > 2, "the neighbour list must be rebuilt: {} builds", stepped.search.builds);
        assert_eq!(stepped.search.builds, run.search.builds, "{threads} threads");
        assert_eq!(stepped.particles.position, run.particles.position, "{threads} threads");
        assert_eq!(stepped.particles.velocity, run.particles.velocity);
        assert_eq!(stepped.particles.omega, run.particles.omega);
        assert_eq!(stepped.ledger, run.ledger);
    }
}

/// The pair loop passes over pairs certainly out of reach (`forces::ReachSkip`); a system
/// restored from a checkpoint knows no displacement and passes over none in its first step.
/// Restored before every step, a run must give the bits of a run that passes over pairs.
#[test]
fn passing_over_pairs_out_of_reach_changes_no_bit() {
    let mut passing = lattice(8, 10.0);
    let mut rec = powderdamp_engine::Record::default();
    passing.run(2500, 5000, &[], &mut rec).unwrap();
    let mut restored = lattice(8, 10.0);
    for _ in 0..2500 {
        restored = System::from_bytes(&restored.to_bytes()).unwrap();
        restored.step();
    }
    assert!(passing.search.builds > 2, "the neighbour list must be rebuilt: {} builds", passing.search.builds);
    assert_eq!(passing.particles.position, restored.particles.position);
    assert_eq!(passing.particles.velocity, restored.particles.velocity);
    assert_eq!(passing.particles.omega, restored.particles.omega);
    assert_eq!(passing.ledger, restored.ledger);
}

/// A run makes the energies now (kinetic, stored) and the count of contacts between free
/// particles only on the steps whose state is observed: the recorded ones and its last two
/// (`System::run_steps`). Its rows must be those of a run that records (and so makes them) at
/// every step, and so must the state it ends in, to the checkpoint's bytes.
#[test]
fn a_run_records_the_energies_it_would_make_at_every_step() {
    let mut every = lattice(8, 10.0);
    let mut sparse = lattice(8, 10.0);
    let (mut all, mut rec) = (powderdamp_engine::Record::default(), powderdamp_engine::Record::default());
    every.run(504, 1, &[], &mut all).unwrap();
    for n in [500, 3, 1] {
        sparse.run(n, 7, &[], &mut rec).unwrap();
    }
    assert_eq!(rec.rows(), 72);
    for row in 0..rec.rows() {
        let k = rec.step[row] as usize;
        assert_eq!(all.step[k - 1], k as u64);
        let columns = |r: &powderdamp_engine::Record, i: usize| {
            let e = [
                r.kinetic_translational[i],
                r.kinetic_rotational[i],
                r.stored_normal[i],
                r.stored_hamaker[i],
                r.stored_tangential[i],
                r.energy_residual[i],
            ];
            (e.map(f64::to_bits), r.n_contacts[i], r.n_contacts_free[i])
        };
        assert_eq!(columns(&rec, row), columns(&all, k - 1), "row at step {k}");
    }
    assert!(every.ledger.stored_normal != 0.0 && every.ledger.kinetic() > 0.0, "energies to compare");
    assert!(every.forces.totals.n_contacts_free > 0, "contacts to count");
    let (a, b) = (every.to_bytes(), sparse.to_bytes());
    let first = a.iter().zip(&b).position(|(x, y)| x != y);
    assert!(
        a.len() == b.len() && first.is_none(),
        "the state after the run: {} and {} bytes, first difference at {first:?}",
        a.len(),
        b.len()
    );
}
