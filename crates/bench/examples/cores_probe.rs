//! Whether this machine's processors are cores of their own or share one core's arithmetic
//! units, round after round (the host's placement can change between minutes): the work two
//! threads at once do against one alone, from [`powderdamp_engine::capacity`] — near 2 × on
//! two cores, near 1 × where they share one (docs/performance-log.md, "Twenty-second stop"); and
//! the time a cache line takes from one thread to the other and back, which on processors far
//! apart (two core complexes or sockets) is several times that of neighbours and slows the
//! two-thread step with it ("Twenty-third stop").
//!
//! `cargo run --release -p powderdamp-bench --example cores_probe -- [ROUNDS]` (default 5).

use powderdamp_engine::capacity;

/// Round trips of a cache line a batch.
const TRIPS: u64 = 20_000;

fn main() {
    let rounds = powderdamp_bench::rounds_arg(5);
    // About half a second a run of the loop on one core.
    let passes = capacity::passes_for(0.5);
    println!("multiply-add loop, {passes} passes; work done in the same time, two threads at once against one alone");
    for r in 1..=rounds {
        let c = capacity::measure(2, passes);
        let trip = capacity::round_trip(TRIPS).map_or("none completed".to_string(), |t| format!("{:.0} ns", t * 1e9));
        println!(
            "round {r}: one alone {:.3} s (the faster of one before and one after); two at once {:.3} and {:.3} s: {:.2} × the work of one; a cache line there and back {trip}",
            c.alone,
            c.together[0],
            c.together[1],
            c.work_over_one()
        );
    }
}
