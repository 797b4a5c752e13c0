//! Exact restart: a run saved and restored after N steps continues bit for bit as the run that
//! never stopped, for a sheared adhesive cell with a moving wall and a spring-driven group.

use powderdamp_engine::system::{ParticleInput, SystemConfig};
use powderdamp_engine::{Domain, Motion, Record, System};

fn cell() -> System {
    // A 3 × 3 wall lattice below, a spring-carried plate above, and a dozen free spheres between.
    let rw = 50e-6;
    let mut position = vec![];
    let mut group = vec![];
    for (y, g) in [(0.0, 0usize), (3.2e-4, 1usize)] {
        for i in 0..3 {
            for k in 0..3 {
                position.push([(i as f64 + 0.5) * 2.0 * rw, y, (k as f64 + 0.5) * 2.0 * rw]);
                group.push(Some(g));
            }
        }
    }
    let mut velocity = vec![[0.0; 3]; position.len()];
    for n in 0..12 {
        let (i, k) = (n % 3, n / 3 % 3);
        // Just above the bottom wall (0.3 µm apart), a second row 1 µm above the first, and
        // falling onto it faster: they hit, stick, rub and are dragged by the moving wall.
        let layer = (n / 9) as f64;
        position.push([
            (i as f64 + 0.5) * 2.0 * rw + 3e-6 * n as f64,
            8.83e-5 + layer * 7.8e-5,
            (k as f64 + 0.5) * 2.0 * rw,
        ]);
        velocity.push([0.05 * ((n % 2) as f64 - 0.5), -0.1 - 0.2 * layer, 0.01]);
        group.push(None);
    }
    let n = position.len();
    let config = SystemConfig {
        domain: Domain { lo: [0.0; 3], hi: [6.0 * rw, 0.0, 6.0 * rw], periodic: [true, false, true] },
        groups: vec![
            Motion::ConstantVelocity { velocity: [0.2, 0.0, 0.0] },
            Motion::Spring { axis: 1, mass: 1e-8, stiffness: 0.5, rest: 1e-6, velocity: 0.0, start: 1e-7 },
        ],
        ..Default::default()
    };
    let input = ParticleInput {
        position,
        velocity,
        omega: vec![[0.0; 3]; n],
        radius: (0..n).map(|i| if i < 18 { rw } else { 38e-6 }).collect(),
        material: vec![0; n],
        group,
    };
    System::new(config, input).expect("valid cell")
}

fn state_bits(s: &System) -> Vec<u64> {
    let p = &s.particles;
    let mut v: Vec<u64> = p.position.iter().chain(&p.velocity).chain(&p.omega).flatten().map(|x| x.to_bits()).collect();
    v.extend(s.ledger.losses().iter().map(|x| x.to_bits()));
    v.extend([
        s.ledger.work_external.to_bits(),
        s.ledger.residual().to_bits(),
        s.groups[1].state.displacement.to_bits(),
    ]);
    v
}

#[test]
fn a_restored_run_continues_bit_for_bit() {
    let mut straight = cell();
    let mut rec_a = Record::default();
    straight.run(3000, 250, &[], &mut rec_a).unwrap();
    straight.run(3000, 250, &[], &mut rec_a).unwrap();

    let mut first = cell();
    let mut rec_b = Record::default();
    first.run(3000, 250, &[], &mut rec_b).unwrap();
    let bytes = first.to_bytes();
    drop(first);
    let mut resumed = System::from_bytes(&bytes).expect("a checkpoint reads back");
    resumed.run(3000, 250, &[], &mut rec_b).unwrap();

    assert_eq!(state_bits(&straight), state_bits(&resumed));
    assert_eq!(rec_a, rec_b, "the rows recorded after the restart are those of the run that never stopped");
    assert!(straight.ledger.dissipated() > 0.0, "the cell did something: {:?}", straight.ledger);
    assert!(rec_a.n_contacts.iter().any(|&c| c > 0.0));
}

#[test]
fn a_damaged_or_foreign_checkpoint_is_refused() {
    let bytes = cell().to_bytes();
    assert!(System::from_bytes(&bytes[..bytes.len() / 2]).is_err());
    let mut other = bytes.clone();
    other[0] ^= 0xff;
    let err = System::from_bytes(&other).unwrap_err().to_string();
    assert!(err.contains("layout version"), "{err}");
    // A flipped bit anywhere in the state is refused by its checksum (it could load a state
    // that panicked or looped when run).
    for at in [12, bytes.len() / 3, bytes.len() / 2, bytes.len() - 1] {
        let mut flipped = bytes.clone();
        flipped[at] ^= 0x10;
        let err = System::from_bytes(&flipped).expect_err("a damaged state").to_string();
        assert!(err.contains("checksum") || err.contains("cannot be read"), "{at}: {err}");
    }
}

#[test]
fn a_checkpoint_of_layout_1_without_its_checksum_still_reads() {
    // Version 1: the version, then the state (version 2 puts an 8-byte checksum between).
    let bytes = cell().to_bytes();
    let mut v1 = 1u32.to_le_bytes().to_vec();
    v1.extend_from_slice(&bytes[12..]);
    let old = System::from_bytes(&v1).expect("a layout-1 checkpoint reads");
    assert_eq!(state_bits(&old), state_bits(&System::from_bytes(&bytes).unwrap()));
}
