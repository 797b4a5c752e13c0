//! Inputs of the Criterion benchmarks (`benches/kernels.rs`): a contact of the reference shear
//! cell's size and a cloud of particles at its number density; and the probes' (`examples/`)
//! rounds argument.
//!
//! The reference pair: two 40 µm spheres of the default material, Γa = 0.32 J/m² and
//! Γr = 3.2 J/m², pressed to α = α_f(Γr) and then moved by a small fraction of α_f per call,
//! as a contact moves from one 2 ns step to the next.

use powderdamp_engine::contact::ContactModel;
use powderdamp_engine::contact::PairConstants;
use powderdamp_engine::material::{Material, MaterialPair};
use powderdamp_engine::particles::{Particles, FREE};

/// Pair constants of two 40 µm spheres of the default material (Γa = 0.32, Γr = 3.2 J/m²).
pub fn reference_constants() -> PairConstants {
    let m = Material::default();
    ContactModel::default().effective(&PairConstants::new(&MaterialPair::mix(&m, &m), 40e-6, 40e-6, 1.0, 1.0))
}

/// Approach of call `k` of a path oscillating about α_f(Γr) by ±1 % over 64 calls, m.
pub fn approach_path(c: &PairConstants, k: usize) -> f64 {
    let phase = (k % 64) as f64 / 64.0 * std::f64::consts::TAU;
    c.alpha_f_r * (1.0 + 0.01 * phase.sin())
}

/// Numbers in [0, 1) from a linear congruential generator seeded with `seed` (the same on
/// every machine and run).
pub fn uniform(mut seed: u64) -> impl FnMut() -> f64 {
    move || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// 832 spheres (radius 36–44 µm) jittered about a lattice in the reference cell's box
/// (2.0 × 0.567 × 0.4 mm, periodic in x and z), deterministic.
pub fn reference_cloud() -> (Particles, powderdamp_engine::Domain) {
    let (lx, ly, lz) = (2.0e-3, 0.567e-3, 0.4e-3);
    let (nx, ny, nz) = (26, 8, 4);
    let mut p = Particles::default();
    let mut next = uniform(12345);
    for i in 0..nx {
        for j in 0..ny {
            for k in 0..nz {
                let jitter = |u: f64| (u - 0.5) * 10e-6;
                p.position.push([
                    (i as f64 + 0.5) * lx / nx as f64 + jitter(next()),
                    (j as f64 + 0.5) * ly / ny as f64 + jitter(next()),
                    (k as f64 + 0.5) * lz / nz as f64 + jitter(next()),
                ]);
                p.radius.push(36e-6 + 8e-6 * next());
                p.group.push(FREE);
            }
        }
    }
    let domain = powderdamp_engine::Domain { lo: [0.0; 3], hi: [lx, ly, lz], periodic: [true, false, true] };
    (p, domain)
}

/// The reference packing (`python/powderdamp/data/shear_cell_832.csv`: 832 spheres, the walls' 160 of
/// radius 50 µm among them) in the spatial order a system stores it in, with the box of its
/// header, or `None` where the file cannot be read as the benchmark's table (id, group,
/// radius, density, x, y, z, ...).
pub fn reference_packing() -> Option<(Particles, powderdamp_engine::Domain)> {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../python/powderdamp/data/shear_cell_832.csv");
    let text = std::fs::read_to_string(path).ok()?;
    let mut rows = Vec::new();
    for line in text.lines().filter(|l| !l.starts_with('#')).skip(1) {
        let cells: Vec<&str> = line.split(',').collect();
        let number = |k: usize| cells.get(k)?.parse::<f64>().ok();
        rows.push(([number(4)?, number(5)?, number(6)?], number(2)?, cells.get(1)? != &"free"));
    }
    let positions: Vec<_> = rows.iter().map(|r| r.0).collect();
    let r_max = rows.iter().map(|r| r.1).fold(0.0, f64::max);
    let mut p = Particles::default();
    for k in powderdamp_engine::order::spatial_order(&positions, 2.2 * r_max) {
        let (x, r, wall) = rows[k as usize];
        p.position.push(x);
        p.radius.push(r);
        p.group.push(if wall { 0 } else { FREE });
    }
    Some((p, box_of(&text)?))
}

/// The box of the packing's header line `# Box: x in [lo, hi] periodic, z in [lo, hi]
/// periodic, ...` (the axes it names periodic; the others open).
fn box_of(text: &str) -> Option<powderdamp_engine::Domain> {
    let line = text.lines().find(|l| l.starts_with("# Box:"))?;
    let mut domain = powderdamp_engine::Domain { lo: [0.0; 3], hi: [0.0; 3], periodic: [false; 3] };
    for (k, axis) in ["x", "y", "z"].into_iter().enumerate() {
        let key = format!("{axis} in [");
        let Some(at) = line.find(&key) else { continue };
        let rest = &line[at + key.len()..];
        let (interval, after) = rest.split_once(']')?;
        let (lo, hi) = interval.split_once(',')?;
        (domain.lo[k], domain.hi[k]) = (lo.trim().parse().ok()?, hi.trim().parse().ok()?);
        domain.periodic[k] = after.trim_start().starts_with("periodic");
    }
    domain.periodic.iter().any(|&p| p).then_some(domain)
}

/// The probes' first argument, ROUNDS (`default` when absent); a value that is not a whole
/// number above 0 ends the program with a message and exit status 2.
pub fn rounds_arg(default: usize) -> usize {
    match std::env::args().nth(1).map(|s| s.parse::<usize>()) {
        None => default,
        Some(Ok(n)) if n > 0 => n,
        Some(_) => {
            eprintln!("error: ROUNDS must be a whole number above 0");
            std::process::exit(2);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_reference_packing_has_the_box_of_its_header() {
        let (p, domain) = reference_packing().expect("python/powderdamp/data/shear_cell_832.csv");
        assert_eq!(p.len(), 832);
        assert_eq!((domain.hi, domain.periodic), ([2.0e-3, 0.0, 4.0e-4], [true, false, true]));
        assert!(box_of("# Box: y bounded\n").is_none(), "no periodic axis");
    }
}
