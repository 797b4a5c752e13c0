//! Whether this machine's processors are cores of their own or share one core's arithmetic
//! units (hyperthreads of one core, or virtual processors that the host runs on one core).
//!
//! A loop of independent multiply-adds that keeps a core's floating-point units busy runs
//! first on one thread alone, then on two threads at once, round after round (the host's
//! state can change between minutes). Two real cores do twice the work of one in the same
//! time (`two at once` near 2.0 × one); two threads on one core's units do about as much as
//! one (near 1.0 ×). The step of the reference case keeps those units busy too, so it cannot
//! run much faster on two threads than on one where they share a core (docs/performance.md,
//! "Twenty-second stop").
//!
//! `cargo run --release -p powderdamp-bench --example cores_probe -- [ROUNDS]` (default 5).

use std::hint::black_box;
use std::time::Instant;

/// Independent accumulators: enough for the multiply-adds to be bound by the units'
/// throughput rather than by one chain's latency.
const LANES: usize = 48;
/// Passes over the accumulators per run: about a second on one core of this project's
/// machine.
const PASSES: u64 = 100_000_000;

/// One run of the loop; its wall time in seconds.
fn run() -> f64 {
    let t0 = Instant::now();
    let mut x = [0.0f64; LANES];
    for (k, v) in x.iter_mut().enumerate() {
        *v = black_box(k as f64);
    }
    let (m, c) = (black_box(0.999_999_9), black_box(1e-7));
    for _ in 0..PASSES {
        for v in x.iter_mut() {
            *v = *v * m + c;
        }
    }
    black_box(x);
    t0.elapsed().as_secs_f64()
}

fn main() {
    let rounds: usize = match std::env::args().nth(1).map(|s| s.parse()) {
        None => 5,
        Some(Ok(n)) if n > 0 => n,
        Some(_) => {
            eprintln!("error: ROUNDS must be a whole number above 0");
            std::process::exit(2);
        }
    };
    println!("multiply-add loop, {PASSES} passes over {LANES} numbers; work done in the same time, two threads at once against one alone");
    for r in 1..=rounds {
        let alone = run();
        let both: Vec<f64> = std::thread::scope(|s| {
            let h: Vec<_> = (0..2).map(|_| s.spawn(run)).collect();
            h.into_iter().map(|h| h.join().expect("a probe thread panicked")).collect()
        });
        let slower = both.iter().cloned().fold(0.0, f64::max);
        println!(
            "round {r}: one alone {alone:.3} s; two at once {:.3} and {:.3} s: {:.2} × the work of one",
            both[0],
            both[1],
            2.0 * alone / slower
        );
    }
}
