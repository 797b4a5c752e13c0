//! Storage order kept local during a run: the particles re-sorted at a neighbour build once
//! the powder has mixed them (module [`crate::order`]).
//!
//! The spatial order set at construction puts neighbours close in memory and gives each thread
//! a slab of the box (its block of storage indices). A sheared powder carries particles past
//! each other: after a strain γ, particles of one slab at heights y and y + h lie γh apart
//! along the flow, so storage neighbours are no longer space neighbours and the threads'
//! blocks interleave; on two threads the reference cell with its order sheared by γ = 11 (a
//! paper-length run) took 52–59 µs a step against 38–41 at γ = 0 (docs/performance-log.md,
//! "Seventh stop").
//!
//! At each build the mean index distance of the candidate pairs, `spread = Σ|i − j| / N`, is
//! compared with the spread the spatial order of the current positions would give; beyond
//! [`REORDER_SPREAD`] times that, every per-particle array, the groups' member lists and the
//! pair table are permuted into that order. The test reads only the state, so a restored run
//! re-sorts at the same steps. A pair whose two particles change places in its key
//! `(i < j)` keeps its history with its spring displacement negated (it is j's relative to
//! i's); its laws are exactly antisymmetric in the two particles. The sums over particles and
//! pairs then run in the new order, so the bits after a re-sort differ from those of a run
//! without it at round-off (docs/performance.md, "Regression baseline"); they do not depend on
//! the thread count.

use super::System;
use crate::order;
use crate::vec3;

/// A build re-sorts the particles when the candidate pairs' mean index distance exceeds this
/// multiple of the one the spatial order of the current positions gives.
pub const REORDER_SPREAD: f64 = 1.25;

/// Cell of the spatial order for spheres of largest radius `r_max`, m.
pub(super) fn order_cell(r_max: f64) -> f64 {
    2.2 * r_max
}

/// Mean of `|i − j|` over `keys` (0 for none).
fn spread(keys: impl ExactSizeIterator<Item = [u32; 2]>) -> f64 {
    let n = keys.len();
    let total: u64 = keys.map(|[i, j]| (i as i64 - j as i64).unsigned_abs()).sum();
    if n == 0 {
        0.0
    } else {
        total as f64 / n as f64
    }
}

/// `v` permuted so that `out[k] = v[perm[k]]`.
fn permuted<T: Copy>(v: &[T], perm: &[u32]) -> Vec<T> {
    perm.iter().map(|&k| v[k as usize]).collect()
}

/// A pair's key `(i < j)` in the new indices, and whether its two particles changed sides.
fn remapped([i, j]: [u32; 2], new_of: &[u32]) -> ([u32; 2], bool) {
    let (a, b) = (new_of[i as usize], new_of[j as usize]);
    if a < b {
        ([a, b], false)
    } else {
        ([b, a], true)
    }
}

fn permute<T: Copy>(v: &mut Vec<T>, perm: &[u32]) {
    if v.len() == perm.len() {
        *v = permuted(v, perm);
    }
}

impl System {
    /// After a neighbour build into `keys` (sorted, storage indices): re-sort the particles
    /// when the order has lost its locality ([`REORDER_SPREAD`]), with `keys` and the search's
    /// reference positions moved into the new order.
    pub(super) fn reorder_if_scattered(&mut self, keys: &mut [[u32; 2]]) {
        let r_max = self.particles.radius.iter().cloned().fold(0.0, f64::max);
        let perm = order::spatial_order(&self.particles.position, order_cell(r_max));
        if keys.is_empty() || perm.iter().enumerate().all(|(k, &i)| i as usize == k) {
            return;
        }
        let new_of = order::ranks(&perm);
        let now = spread(keys.iter().copied());
        let sorted = spread(keys.iter().map(|&[i, j]| [new_of[i as usize], new_of[j as usize]]));
        if now <= REORDER_SPREAD * sorted {
            return;
        }
        self.apply_order(&perm, &new_of);
        for key in keys.iter_mut() {
            *key = remapped(*key, &new_of).0;
        }
        keys.sort_unstable();
    }

    /// Move every particle stored at `perm[k]` to `k` (`new_of` the inverse): the particles'
    /// arrays, the forces of this and the last step, the half-step velocities, the search's
    /// reference positions, the groups' members, the order maps, the pair table (keys
    /// re-sorted, histories kept) with its constants, and the run guards' pair. No pair is
    /// passed over until the next build ([`crate::forces::ReachSkip`] is keyed by pair);
    /// the per-pair results and the threads' blocks are remade by the next step.
    pub(super) fn apply_order(&mut self, perm: &[u32], new_of: &[u32]) {
        let p = &mut self.particles;
        let (now, prev) = (&mut self.forces, &mut self.prev_forces);
        for v in [
            &mut p.position,
            &mut p.velocity,
            &mut p.omega,
            &mut now.torque,
            &mut prev.torque,
            &mut self.v0,
            &mut self.w0,
            &mut self.step_velocity,
            &mut self.member_reference,
            &mut self.search.reference,
        ] {
            permute(v, perm);
        }
        for v in [&mut p.radius, &mut p.mass, &mut p.inv_mass, &mut p.inv_inertia, &mut self.moved2] {
            permute(v, perm);
        }
        for v in [&mut p.material, &mut p.group] {
            permute(v, perm);
        }
        for v in [&mut now.force, &mut prev.force] {
            permute(v, perm);
        }
        self.order = permuted(&self.order, perm);
        self.rank = order::ranks(&self.order);
        for g in &mut self.groups {
            for m in &mut g.members {
                *m = new_of[*m] as usize;
            }
        }
        let (_, [a, b], _) = &mut self.worst_overlap;
        (*a, *b) = (new_of[*a as usize], new_of[*b as usize]);
        // The pair table in the new indices: a pair whose particles swap sides in its key
        // negates its spring displacement (j's relative to i's).
        let table = &mut self.pairs;
        let mut entries: Vec<([u32; 2], crate::contact::PairState)> = table
            .keys
            .iter()
            .zip(&table.states)
            .map(|(&key, &s)| {
                let (key, swapped) = remapped(key, new_of);
                let mut s = s;
                if swapped {
                    s.tangential.delta = vec3::scale(s.tangential.delta, -1.0);
                }
                (key, s)
            })
            .collect();
        entries.sort_unstable_by_key(|e| e.0);
        table.keys = entries.iter().map(|e| e.0).collect();
        table.states = entries.into_iter().map(|e| e.1).collect();
        table.index_particles(self.particles.len());
        self.remake_constants();
        self.reach_skip = crate::forces::ReachSkip::default();
        self.reorders += 1;
    }

    /// Times the particles were re-sorted since this system was made or restored.
    pub fn reorders(&self) -> u64 {
        self.reorders
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::groups::Motion;
    use crate::observe::{Probe, Record};
    use crate::pairs::NEW_PAIR;
    use crate::system::{ParticleInput, SystemConfig};
    use crate::vec3::Vec3;
    use crate::Domain;

    #[test]
    fn spread_is_the_mean_index_distance() {
        assert_eq!(spread([[0u32, 1], [2, 7], [3, 6]].into_iter()), 3.0);
        assert_eq!(spread(Vec::<[u32; 2]>::new().into_iter()), 0.0);
        let v: Vec<Vec3> = vec![[0.0; 3], [1.0; 3], [2.0; 3]];
        assert_eq!(permuted(&v, &[2, 0, 1]), vec![[2.0; 3], [0.0; 3], [1.0; 3]]);
    }

    /// Deterministic numbers in [−0.5, 0.5).
    fn noise(seed: u64) -> impl FnMut() -> f64 {
        let mut s = seed;
        move || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        }
    }

    /// 7³ adhesive spheres 20 nm apart on a periodic lattice, random velocities and spins, the
    /// bottom layer a moving group, and a skin of 40 nm so that the list is rebuilt every
    /// few tens of steps.
    fn cube() -> System {
        let (n, r) = (7, 40e-6);
        let spacing = 2.0 * r + 20e-9;
        let mut next = noise(7);
        let mut input = ParticleInput::default();
        for i in 0..n {
            for j in 0..n {
                for k in 0..n {
                    input.position.push([i as f64 * spacing, j as f64 * spacing, k as f64 * spacing]);
                    input.velocity.push([0.6 * next(), 0.6 * next(), 0.6 * next()]);
                    input.omega.push([2e3 * next(), 2e3 * next(), 2e3 * next()]);
                    input.radius.push(r * (1.0 + 0.01 * next()));
                    input.material.push(0);
                    input.group.push((j == 0).then_some(0));
                }
            }
        }
        let l = n as f64 * spacing;
        let config = SystemConfig {
            domain: Domain { lo: [0.0; 3], hi: [l; 3], periodic: [true; 3] },
            skin: Some(40e-9),
            groups: vec![Motion::ConstantVelocity { velocity: [0.3, 0.0, 0.0] }],
            ..Default::default()
        };
        System::new(config, input).unwrap()
    }

    /// `s` with its particles stored in a random order (storage indices scrambled).
    fn scrambled(mut s: System) -> System {
        let n = s.particles.len();
        let mut next = noise(11);
        let mut perm: Vec<u32> = (0..n as u32).collect();
        for k in (1..n).rev() {
            let j = ((next() + 0.5) * (k + 1) as f64) as usize;
            perm.swap(k, j.min(k));
        }
        let new_of = order::ranks(&perm);
        s.apply_order(&perm, &new_of);
        s.reorders = 0;
        s
    }

    fn run(s: &mut System, steps: u64, probes: &[Probe]) -> Record {
        let mut rec = Record::default();
        s.run(steps, 50, probes, &mut rec).unwrap();
        rec
    }

    /// The largest difference between two per-particle arrays, each taken in input order.
    fn largest_difference(a: &System, va: &[Vec3], b: &System, vb: &[Vec3]) -> f64 {
        let (a, b) = (a.in_input_order(va), b.in_input_order(vb));
        a.iter().zip(&b).flat_map(|(x, y)| (0..3).map(move |k| (x[k] - y[k]).abs())).fold(0.0, f64::max)
    }

    #[test]
    fn a_scrambled_order_is_sorted_again_at_the_next_build_and_the_run_keeps_its_physics() {
        let mut sorted = cube();
        let mut mixed = scrambled(sorted.clone());
        // A pair in contact at the start, in input indices.
        let k = sorted.pairs.states.iter().position(|s| s.normal.in_contact).expect("a contact");
        let [i, j] = sorted.pairs.keys[k];
        let probe = [Probe { i: sorted.input_index(i as usize), j: sorted.input_index(j as usize) }];
        let spread_of = |s: &System| spread(s.pairs.keys.iter().copied());
        assert!(spread_of(&mixed) > 3.0 * spread_of(&sorted), "{} vs {}", spread_of(&mixed), spread_of(&sorted));
        let (rec_sorted, rec_mixed) = (run(&mut sorted, 400, &probe), run(&mut mixed, 400, &probe));
        assert!(sorted.search.builds > 5, "the list must be rebuilt: {} builds", sorted.search.builds);
        assert_eq!((sorted.reorders(), mixed.reorders()), (0, 1));
        // Back to the locality of a sorted order (the ties within a cell of the order keep
        // their scrambled order, hence a little above the lattice's).
        assert!(spread_of(&mixed) < 1.5 * spread_of(&sorted), "{} vs {}", spread_of(&mixed), spread_of(&sorted));
        // The same motion to round-off (the sums now run in another order): positions within
        // 1e-12 of the radius, velocities and spins within 1e-9 of their scales.
        let p = (&sorted.particles, &mixed.particles);
        assert!(largest_difference(&sorted, &p.0.position, &mixed, &p.1.position) < 40e-18);
        assert!(largest_difference(&sorted, &p.0.velocity, &mixed, &p.1.velocity) < 0.6e-9);
        assert!(largest_difference(&sorted, &p.0.omega, &mixed, &p.1.omega) < 2e-6);
        assert_eq!(rec_sorted.n_contacts, rec_mixed.n_contacts);
        let members = |s: &System| {
            let mut m: Vec<usize> = s.groups[0].members.iter().map(|&k| s.input_index(k)).collect();
            m.sort_unstable();
            m
        };
        assert_eq!(members(&sorted), members(&mixed));
        assert!(mixed.groups[0].members.iter().all(|&k| mixed.particles.group[k] == 0));
        let (a, b) = (&sorted.ledger, &mixed.ledger);
        let close = |x: f64, y: f64| (x - y).abs() <= 1e-9 * x.abs().max(y.abs()).max(1e-30);
        assert!(close(a.dissipated(), b.dissipated()), "{} vs {}", a.dissipated(), b.dissipated());
        assert!(close(a.dissipated_friction, b.dissipated_friction));
        assert!(close(a.kinetic(), b.kinetic()));
        assert!(close(a.stored(), b.stored()));
        // The works the ledger books per particle (the step that re-sorts reads the last
        // step's forces and the velocities before its kick in the new order).
        for (x, y) in [
            (a.absorbed_normal, b.absorbed_normal),
            (a.absorbed_tangential, b.absorbed_tangential),
            (a.absorbed_damping, b.absorbed_damping),
            (a.work_external, b.work_external),
            (a.work_on_free, b.work_on_free),
        ] {
            assert!(close(x, y), "{x} vs {y}");
        }
        assert!(a.dissipated_friction > 0.0, "friction must act for the spring's sign to matter");
        // The probe follows its pair through the re-sort.
        for (x, y) in rec_sorted.probes.iter().zip(&rec_mixed.probes) {
            assert_eq!(x.in_contact, y.in_contact);
            assert!(close(x.normal_force, y.normal_force) && close(x.tangential_force, y.tangential_force));
        }
        assert!(rec_sorted.probes.iter().any(|p| p.in_contact && p.tangential_force > 0.0));
    }

    #[test]
    fn the_constants_carried_through_builds_and_a_re_sort_are_those_made_afresh() {
        let mut s = scrambled(cube());
        run(&mut s, 400, &[]);
        assert!(s.search.builds > 5 && s.reorders() == 1, "{} builds, {} re-sorts", s.search.builds, s.reorders());
        // The last build carried some pairs and made others.
        let from = &s.carried.0;
        assert_eq!(from.len(), s.pairs.len());
        assert!(from.contains(&NEW_PAIR) && from.iter().any(|&k| k != NEW_PAIR), "carried and new pairs");
        assert_eq!(s.constants.len(), s.pairs.len());
        for (k, &[i, j]) in s.pairs.keys.iter().enumerate() {
            let made = s.config.model.effective(&s.constants_of(i as usize, j as usize));
            assert_eq!(s.constants[k], made, "pair {k} ({i}, {j})");
        }
    }

    #[test]
    fn a_re_sorted_run_has_the_same_bits_on_any_thread_count_and_after_a_restart() {
        let start = scrambled(cube());
        let mut one = start.clone();
        one.threads = Some(1);
        run(&mut one, 300, &[]);
        assert_eq!(one.reorders(), 1);
        for threads in [2, 3] {
            let mut other = start.clone();
            other.threads = Some(threads);
            run(&mut other, 300, &[]);
            assert_eq!(one.particles.position, other.particles.position, "{threads} threads");
            assert_eq!(one.particles.velocity, other.particles.velocity);
            assert_eq!(one.ledger, other.ledger);
        }
        // Saved before the build that re-sorts, restored, run on: the same bits.
        let mut first = start.clone();
        run(&mut first, 1, &[]);
        assert_eq!(first.reorders(), 0);
        let mut restored = System::from_bytes(&first.to_bytes()).unwrap();
        run(&mut restored, 299, &[]);
        assert_eq!(restored.reorders(), 1);
        assert_eq!(one.particles.position, restored.particles.position);
        assert_eq!(one.particles.omega, restored.particles.omega);
        assert_eq!(one.ledger, restored.ledger);
    }
}
