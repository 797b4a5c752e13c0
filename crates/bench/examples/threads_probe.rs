use powderdamp_engine::system::{ParticleInput, SystemConfig};
use powderdamp_engine::{Domain, System};
use std::time::Instant;
fn lattice(n: usize) -> System {
    let r = 40e-6;
    let spacing = 2.0 * r + 20e-9;
    let l = n as f64 * spacing;
    let mut input = ParticleInput::default();
    for i in 0..n {
        for j in 0..n {
            for k in 0..n {
                input.position.push([i as f64 * spacing, j as f64 * spacing, k as f64 * spacing]);
                input.velocity.push([0.01 * ((i * 7 + j * 3 + k) % 5) as f64, 0.0, 0.0]);
                input.omega.push([0.0; 3]);
                input.radius.push(r);
                input.material.push(0);
                input.group.push(None);
            }
        }
    }
    let config =
        SystemConfig { domain: Domain { lo: [0.0; 3], hi: [l; 3], periodic: [true; 3] }, ..Default::default() };
    System::new(config, input).unwrap()
}
fn main() {
    let n: usize = std::env::args().nth(1).map(|s| s.parse().unwrap()).unwrap_or(10);
    for threads in [1, 2, 1, 2] {
        let mut s = lattice(n);
        s.threads = Some(threads);
        let t = (|| {
            for _ in 0..200 {
                s.step();
            }
            s.set_timing(true);
            let t0 = Instant::now();
            let mut rec = powderdamp_engine::Record::default();
            s.run(3000, 3000, &[], &mut rec).unwrap();
            t0.elapsed().as_secs_f64() / 3000.0
        })();
        let ph: Vec<String> = s.timing.unwrap().seconds.iter().map(|x| format!("{:.1}", x / 3000.0 * 1e6)).collect();
        println!(
            "{} particles, {} pairs, {} threads: {:.1} us/step; phases {:?}",
            s.particles.len(),
            s.pairs.len(),
            threads,
            t * 1e6,
            ph
        );
    }
}
