use rayon::prelude::*;
use std::time::Instant;
fn main() {
    chunk_probe();
    let v: Vec<f64> = (0..4_000_000).map(|i| i as f64).collect();
    for threads in [1, 2, 1, 2] {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        let t0 = Instant::now();
        let s: f64 = pool.install(|| (0..20).map(|_| v.par_iter().map(|x| (x.sqrt() + 1.0).ln()).sum::<f64>()).sum());
        println!("{threads} threads: {:.3} s ({s:e})", t0.elapsed().as_secs_f64());
        // many small regions
        let t0 = Instant::now();
        let small = &v[..3000];
        let s: f64 = pool.install(|| (0..3000).map(|_| small.par_chunks(64).with_min_len(small.len() / 64 / threads).map(|c| c.iter().map(|x| (x.sqrt() + 1.0).ln()).sum::<f64>()).sum::<f64>()).sum());
        println!("   small regions: {:.1} us each ({s:e})", t0.elapsed().as_secs_f64() / 3000.0 * 1e6);
    }
}

#[allow(dead_code)]
pub fn chunk_probe() {
    for threads in [1, 2, 1, 2, 1, 2, 1, 2, 1, 2] {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        let mut a = vec![1.0f64; 3000];
        let mut b = vec![0.0f64; 3000];
        let mut partials: Vec<f64> = Vec::new();
        let t0 = Instant::now();
        pool.install(|| {
            for _ in 0..3000 {
                powderdamp_engine::chunks::for_each_chunk2(&mut a, &mut b, 64, &mut partials, |_, sa, sb, p| {
                    let mut acc = 0.0;
                    for (x, y) in sa.iter_mut().zip(sb.iter_mut()) {
                        let mut z = *x;
                        for _ in 0..20 { z = (z * 1.0000001).sqrt() + 0.5; }
                        *y = z;
                        acc += z;
                    }
                    *p = acc;
                });
            }
        });
        println!("chunks {threads} threads: {:.1} us per region", t0.elapsed().as_secs_f64() / 3000.0 * 1e6);
    }
}
