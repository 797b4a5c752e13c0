//! The benchmarks' timing: the phases and each thread's work are booked while it is on, from
//! zero, and never change a result.

mod common;

use powderdamp_engine::timing::PHASE_NAMES;
use powderdamp_engine::{Material, Record};

#[test]
fn timing_books_the_phases_and_the_work_of_steps_and_runs_and_changes_no_bit() {
    let pair = || common::pair(Material::default(), Default::default(), 2e-9, 0.5, 0.1, 20e-9);
    let (mut timed, mut plain) = (pair(), pair());
    assert!(timed.thread_seconds().is_none() && timed.timing.is_none());
    timed.set_timing(true);
    for s in [&mut timed, &mut plain] {
        for _ in 0..50 {
            s.step();
        }
    }
    let after_steps = timed.thread_seconds().unwrap();
    assert!(after_steps[0][0] > 0.0 && after_steps[1][0] > 0.0, "steps taken one by one are timed: {after_steps:?}");
    for s in [&mut timed, &mut plain] {
        s.run(200, 100, &[], &mut Record::default()).unwrap();
    }
    let [pairs, particles] = timed.thread_seconds().expect("timing is on");
    // Two particles run on one thread: one entry per phase, and work within the phase's time.
    assert_eq!((pairs.len(), particles.len()), (1, 1));
    let phases = timed.timing.unwrap().seconds;
    let at = |name: &str| phases[PHASE_NAMES.iter().position(|n| *n == name).unwrap()];
    assert!(pairs[0] > 0.0 && pairs[0] <= at("pair_forces"), "{pairs:?} {phases:?}");
    assert!(particles[0] > 0.0 && particles[0] <= at("accumulation"), "{particles:?} {phases:?}");
    assert_eq!(timed.particles.position, plain.particles.position);
    assert_eq!(timed.ledger, plain.ledger);
    // Switched on again: from zero; off: none.
    timed.set_timing(true);
    assert_eq!(timed.thread_seconds().unwrap()[0], vec![0.0]);
    timed.set_timing(false);
    assert!(timed.thread_seconds().is_none() && timed.timing.is_none());
}
