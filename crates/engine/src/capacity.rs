//! How much arithmetic several threads at once get from this machine against one alone.
//!
//! A virtual machine's processors may be cores of their own or share one core's arithmetic
//! units (hyperthreads of one core, or virtual processors that the host runs on one). The
//! step keeps those units busy on one thread, so where they are shared no thread count runs it
//! much faster than one (docs/performance-log.md, "Twenty-second stop"). [`work_over_one`] runs a
//! loop of independent multiplies and adds, bound by the units' throughput, on one thread alone,
//! then on `threads` threads at once (started together), then alone again, and returns the work
//! the threads did in the time the slowest took over the work of the faster lone run: near
//! `threads` on separate cores, near 1 where they share one. (A lone run slowed by something
//! else on its core would make the ratio too large and hide a sharing; the faster of two is
//! less likely slowed.) It measures the machine, not the engine; it changes nothing of a run.
//!
//! Processors with arithmetic units of their own may still be far apart: the host may place
//! them on two core complexes or sockets, where a cache line written by one takes several
//! times longer to reach the other. The two-thread step hands cache lines between the threads
//! at every step (the particles and pairs at the blocks' interfaces, the job's parts), so it
//! slows with that time: 27 µs a step at a 100 ns round trip, 52 µs at 390 ns, in minutes
//! when [`work_over_one`] was 1.9–2.0 both times (docs/performance-log.md, "Twenty-third stop").
//! [`round_trip`] measures it: two threads pass a count back and forth through two cache
//! lines, each spinning until it sees the other's write.

use std::hint::black_box;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Barrier;
use std::time::{Duration, Instant};

/// Independent accumulators: twelve chains of two lanes, enough for the loop to be bound by
/// the units' throughput rather than by one chain's latency, and few enough to stay in the
/// sixteen vector registers of the baseline x86-64 code it is compiled to.
const LANES: usize = 24;

/// The most threads [`measure`] starts.
pub const MAX_THREADS: usize = 1024;

/// Seconds of one run of the loop, `passes` passes over the accumulators, on this thread.
fn loop_seconds(passes: u64) -> f64 {
    let t0 = Instant::now();
    let mut x = [0.0f64; LANES];
    for (k, v) in x.iter_mut().enumerate() {
        *v = black_box(k as f64);
    }
    let (m, c) = (black_box(0.999_999_9), black_box(1e-7));
    for _ in 0..passes {
        for v in x.iter_mut() {
            *v = *v * m + c;
        }
    }
    black_box(x);
    t0.elapsed().as_secs_f64()
}

/// Passes of the loop that take about `seconds` on one thread (at least one).
pub fn passes_for(seconds: f64) -> u64 {
    let (mut passes, mut took) = (1_000u64, 0.0);
    // Double until a trial is long enough to scale from (a millisecond), then scale.
    while took < 1e-3 && passes < 1 << 40 {
        passes *= 2;
        took = loop_seconds(passes);
    }
    ((passes as f64 * seconds / took.max(1e-9)) as u64).max(1)
}

/// One measure: the seconds of a run of the loop alone (the faster of one before and one
/// after the threads), and of each of the threads running it at once.
#[derive(Debug, Clone, PartialEq)]
pub struct Capacity {
    pub alone: f64,
    pub together: Vec<f64>,
}

impl Capacity {
    /// The work of the threads at once in the time the slowest took, over one alone's.
    pub fn work_over_one(&self) -> f64 {
        let slowest = self.together.iter().cloned().fold(0.0, f64::max);
        self.together.len() as f64 * self.alone / slowest.max(1e-12)
    }
}

/// [`Capacity`] of `passes` passes on `threads` threads (1 to [`MAX_THREADS`]), which wait
/// for each other before they start their clocks.
pub fn measure(threads: usize, passes: u64) -> Capacity {
    let threads = threads.clamp(1, MAX_THREADS);
    let before = loop_seconds(passes);
    let start = Barrier::new(threads);
    let together = std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads)
            .map(|_| {
                let start = &start;
                s.spawn(move || {
                    start.wait();
                    loop_seconds(passes)
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().expect("a capacity thread panicked")).collect()
    });
    let after = loop_seconds(passes);
    Capacity { alone: before.min(after), together }
}

/// The work of `threads` threads at once over one alone's, each running the loop for about
/// `seconds` (module docs).
pub fn work_over_one(threads: usize, seconds: f64) -> f64 {
    measure(threads, passes_for(seconds)).work_over_one()
}

/// A counter on a cache line of its own (the line [`round_trip`] passes).
#[repr(align(128))]
struct Line(AtomicU64);

/// Spins before a waiting thread of [`round_trip`] also yields (so that two threads on one
/// processor still make progress, if slowly).
const SPINS_BEFORE_YIELD: u32 = 1 << 14;

/// Trips between two looks at the clock of a batch of [`round_trip`].
const TRIPS_BETWEEN_LOOKS: u64 = 256;

/// Wait until `line` holds `value`: whether the wait had to yield (`Some`), or `None` when
/// `stop` is set or `deadline` passes first (the clock is read only once the wait has spun
/// for a while).
fn wait_for(line: &Line, value: u64, stop: &AtomicBool, deadline: Instant) -> Option<bool> {
    let mut spins = 0u32;
    while line.0.load(Ordering::Acquire) != value {
        if stop.load(Ordering::Relaxed) {
            return None;
        }
        if spins < SPINS_BEFORE_YIELD {
            spins += 1;
            std::hint::spin_loop();
        } else {
            if Instant::now() > deadline {
                return None;
            }
            std::thread::yield_now();
        }
    }
    Some(spins >= SPINS_BEFORE_YIELD)
}

/// One batch of [`round_trip`]: the seconds a round trip took over the trips completed, up to
/// `trips`, until the first look at the clock past `limit`, and how many trips that time
/// covers; None when not one trip completed (the other thread did not run for a second). The
/// clock is read every [`TRIPS_BETWEEN_LOOKS`] trips and after each trip whose wait had to
/// yield (a trip of many microseconds), and the time is that of the trips up to the last
/// reading. A first trip, untimed and allowed `limit` and a second, lets the other thread
/// wake from the barrier.
fn trip_batch(trips: u64, limit: Duration) -> Option<(f64, u64)> {
    // Counts up to `trips + 1` pass through the lines.
    let trips = trips.min(u64::MAX - 1);
    let (there, back) = (Line(AtomicU64::new(0)), Line(AtomicU64::new(0)));
    let stop = AtomicBool::new(false);
    let start = Barrier::new(2);
    std::thread::scope(|s| {
        s.spawn(|| {
            start.wait();
            // Stopped by `stop`; the deadline is a net only.
            let deadline = Instant::now() + limit + Duration::from_secs(1);
            for k in 1..=trips + 1 {
                if wait_for(&there, k, &stop, deadline).is_none() {
                    break;
                }
                back.0.store(k, Ordering::Release);
            }
        });
        start.wait();
        // A first trip, untimed: the other thread may still be waking from the barrier.
        there.0.store(1, Ordering::Release);
        let first = wait_for(&back, 1, &stop, Instant::now() + limit + Duration::from_secs(1));
        let t0 = Instant::now();
        let deadline = t0 + limit;
        // A trip under way at the limit is waited for (up to a second more), so that a batch
        // ends at a look at the clock, with the trips up to it timed, whenever the other
        // thread runs at all.
        let net = deadline + Duration::from_secs(1);
        // The trips timed so far, and when the last of them ended.
        let (mut timed, mut last) = (0, t0);
        if first.is_some() {
            for k in 1..=trips {
                there.0.store(k + 1, Ordering::Release);
                let Some(slow) = wait_for(&back, k + 1, &stop, net) else { break };
                if slow || k % TRIPS_BETWEEN_LOOKS == 0 || k == trips {
                    (timed, last) = (k, Instant::now());
                    if last > deadline {
                        break;
                    }
                }
            }
        }
        // The other thread stops waiting, wherever it is.
        stop.store(true, Ordering::Relaxed);
        (timed > 0).then(|| ((last - t0).as_secs_f64() / timed as f64, timed))
    })
}

/// Batches of [`round_trip`].
const TRIP_BATCHES: usize = 7;

/// The time a cache line takes from one thread to another and back, s: the median over the
/// batches (seven, of up to `trips` trips each) that completed one, each batch cut at about
/// 20 ms (so that a measure takes about 0.15 s at most, also where two threads on one
/// processor pass the line only when the scheduler switches them, unless the other thread
/// cannot run at all: then ~1 s a batch). None when no batch completed a trip.
pub fn round_trip(trips: u64) -> Option<f64> {
    let trips = trips.max(1);
    let mut each: Vec<f64> =
        (0..TRIP_BATCHES).filter_map(|_| trip_batch(trips, Duration::from_millis(20)).map(|(t, _)| t)).collect();
    if each.is_empty() {
        return None;
    }
    each.sort_by(f64::total_cmp);
    Some(each[each.len() / 2])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Held by each test of this module, so that their threads do not compete with each other
    /// for the processors.
    static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

    fn alone() -> std::sync::MutexGuard<'static, ()> {
        ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner())
    }

    #[test]
    fn a_round_trip_is_a_positive_time_under_the_batch_limit() {
        let _alone = alone();
        let t = round_trip(200).expect("two threads pass a line at least once in 20 ms");
        assert!(t > 0.0 && t < 0.02, "{t}");
    }

    #[test]
    fn a_batch_of_endless_trips_ends_at_its_first_look_past_the_limit() {
        let _alone = alone();
        // With no time allowed, the batch stops at the first reading of the clock: after
        // TRIPS_BETWEEN_LOOKS trips, or sooner after a trip whose wait had to yield, however
        // busy the processors are with the other tests' threads.
        let (t, timed) = trip_batch(u64::MAX, Duration::ZERO)
            .expect("a batch with no time allowed still times the trips to its first look");
        assert!((1..=TRIPS_BETWEEN_LOOKS).contains(&timed), "{timed} trips");
        assert!(t > 0.0 && t.is_finite(), "{t}");
    }

    #[test]
    fn the_measure_has_a_time_for_each_thread_and_a_ratio_from_them() {
        let _alone = alone();
        let c = measure(3, passes_for(0.002));
        assert_eq!(c.together.len(), 3);
        assert_eq!(measure(0, 10).together.len(), 1, "no threads is one");
        assert!(c.alone > 0.0 && c.together.iter().all(|&t| t > 0.0), "{c:?}");
        let made = Capacity { alone: 1.0, together: vec![1.0, 2.0] };
        assert_eq!(made.work_over_one(), 1.0, "two threads, the slower at twice one's time: the work of one");
        let apart = Capacity { alone: 1.0, together: vec![1.0, 1.0] };
        assert_eq!(apart.work_over_one(), 2.0);
    }
}
