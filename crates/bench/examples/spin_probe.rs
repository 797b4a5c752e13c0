use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;
fn work(v: &[f64]) -> f64 {
    let mut acc = 0.0;
    for x in v {
        let mut z = *x;
        for _ in 0..20 {
            z = (z * 1.0000001).sqrt() + 0.5;
        }
        acc += z;
    }
    acc
}
fn main() {
    let n: usize = std::env::args().nth(1).map(|s| s.parse().unwrap()).unwrap_or(3000);
    let v = vec![1.0f64; n];
    for _ in 0..3 {
        let t0 = Instant::now();
        let mut s = 0.0;
        for _ in 0..3000 {
            s += work(&v);
        }
        let t1 = t0.elapsed().as_secs_f64() / 3000.0 * 1e6;
        let gen = AtomicUsize::new(0);
        let done = AtomicUsize::new(0);
        let t0 = Instant::now();
        let mut s2 = 0.0;
        std::thread::scope(|sc| {
            sc.spawn(|| {
                for g in 1..=3000 {
                    while gen.load(Ordering::Acquire) < g {
                        std::hint::spin_loop();
                    }
                    std::hint::black_box(work(&v[n / 2..]));
                    done.fetch_add(1, Ordering::Release);
                }
            });
            for g in 1..=3000 {
                gen.store(g, Ordering::Release);
                s2 += work(&v[..n / 2]);
                while done.load(Ordering::Acquire) < g {
                    std::hint::spin_loop();
                }
            }
        });
        let t2 = t0.elapsed().as_secs_f64() / 3000.0 * 1e6;
        println!("serial {t1:.1} us/region, spin team of 2 {t2:.1} us/region ({s:e} {s2:e})");
    }
}
