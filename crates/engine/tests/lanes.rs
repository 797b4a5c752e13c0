//! The lane kernel of steady contacts (`contact::lanes`) against the scalar laws
//! (`contact::interact`): along random contact paths (approach oscillating with noise, slips
//! in random directions with a turning normal, both hysteresis branches, sticking and sliding,
//! peeling and peeled; switch and pinned hysteresis), every lane that takes its pair returns the
//! scalar forces and state to the last bit, and most lanes take their pair.

use powderdamp_engine::contact::lanes::{self, LANES};
use powderdamp_engine::contact::thornton_yin::SpringRescale;
use powderdamp_engine::contact::{self, ContactModel, Hysteresis, PairConstants, PairGeometry, PairState};
use powderdamp_engine::material::{Material, MaterialPair};

/// A small deterministic generator of uniform numbers in [0, 1).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn sym(&mut self) -> f64 {
        2.0 * self.next() - 1.0
    }
}

fn pair(rng: &mut Lcg) -> PairConstants {
    let m = Material {
        gamma_a: 0.32 * (0.2 + rng.next()),
        gamma_r: 3.2 * (0.1 + rng.next()),
        friction: 0.1 + 0.5 * rng.next(),
        ..Default::default()
    };
    let (r1, r2) = (36e-6 + 8e-6 * rng.next(), 36e-6 + 8e-6 * rng.next());
    let wall = rng.next() < 0.2;
    let mass = |r: f64| 2500.0 * 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
    ContactModel::default().effective(&PairConstants::new(
        &MaterialPair::mix(&m, &m),
        r1,
        r2,
        1.0 / mass(r1),
        if wall { 0.0 } else { 1.0 / mass(r2) },
    ))
}

fn unit(v: [f64; 3]) -> [f64; 3] {
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    [v[0] / n, v[1] / n, v[2] / n]
}

/// Every float of the forces and the state, by its bits (Debug prints each f64 exactly).
fn bits(f: &contact::PairForces, s: &PairState) -> String {
    format!("{f:?} {s:?}")
}

fn check(model: ContactModel, seed: u64) {
    let mut rng = Lcg(seed);
    let dt = 2e-9;
    let paths = 64;
    let consts: Vec<PairConstants> = (0..paths).map(|_| pair(&mut rng)).collect();
    let mut states = vec![PairState::default(); paths];
    let mut normals: Vec<[f64; 3]> = (0..paths).map(|_| unit([rng.sym(), rng.sym(), rng.sym()])).collect();
    // Each path: a mean approach, an oscillation of some amplitude and period, noise, a slip.
    let shape: Vec<[f64; 5]> = (0..paths)
        .map(|_| [rng.sym() * 0.3, 0.2 + 1.5 * rng.next(), 50.0 + 400.0 * rng.next(), 1e-3 * rng.next(), rng.next()])
        .collect();
    // (offered, taken) of the steady lanes and of the reversing ones.
    let mut counts = [(0usize, 0usize); 2];
    for step in 0..3000 {
        let mut geo = Vec::with_capacity(paths);
        for k in 0..paths {
            let c = &consts[k];
            let [mean, amp, period, noise, slip_scale] = shape[k];
            let phase = step as f64 / period * std::f64::consts::TAU;
            let alpha = c.alpha_f_r * (mean + amp * phase.sin() + noise * rng.sym());
            // Turn the normal a little, slip a little (sometimes enough to slide).
            let n = unit([
                normals[k][0] + 1e-4 * rng.sym(),
                normals[k][1] + 1e-4 * rng.sym(),
                normals[k][2] + 1e-4 * rng.sym(),
            ]);
            normals[k] = n;
            let s = slip_scale * slip_scale * 2e-10;
            let slip = [s * rng.sym(), s * rng.sym(), s * rng.sym()];
            geo.push(PairGeometry { n, alpha, slip, v_n: 0.01 * rng.sym(), dt });
        }
        // The pairs in contact go through the lanes, LANES at a time, those reversing their
        // branch apart; the scalar law is the reference for every one of them and advances
        // the paths.
        let ready: Vec<usize> = (0..paths).filter(|&k| lanes::pair_takes_lanes(&consts[k], &states[k])).collect();
        for reverse in [false, true] {
            let group_of: Vec<usize> = ready
                .iter()
                .copied()
                .filter(|&k| lanes::pair_reverses(&model, &consts[k], geo[k].alpha, &states[k]) == reverse)
                .collect();
            for group in group_of.chunks(LANES) {
                let idx: [usize; LANES] = std::array::from_fn(|l| group[l.min(group.len() - 1)]);
                let mut s: [PairState; LANES] = std::array::from_fn(|l| states[idx[l]]);
                let c = std::array::from_fn(|l| &consts[idx[l]]);
                let (f, ok) = lanes::steady(&model, c, std::array::from_fn(|l| &geo[idx[l]]), &mut s, reverse);
                for l in 0..group.len() {
                    let k = idx[l];
                    let mut scalar = states[k];
                    let fs = contact::interact(&model, &consts[k], &geo[k], &mut scalar);
                    let count = &mut counts[reverse as usize];
                    count.0 += 1;
                    if ok[l] {
                        count.1 += 1;
                        assert_eq!(
                            fs.reversals, reverse as u32,
                            "pair {k} at step {step}: a reversal as the queue said"
                        );
                        assert_eq!(
                            bits(&f[l], &s[l]),
                            bits(&fs, &scalar),
                            "pair {k} at step {step} (reversing: {reverse})"
                        );
                    }
                }
            }
        }
        for k in 0..paths {
            contact::interact(&model, &consts[k], &geo[k], &mut states[k]);
        }
    }
    let [(offered, taken), (reversing, reversed)] = counts;
    assert!(offered > 20_000, "the paths must keep contacts: {offered} offered");
    assert!(taken as f64 > 0.8 * offered as f64, "the lanes took only {taken} of {offered}");
    if model.hysteresis == Hysteresis::Switch {
        // Reversals are rare (the dead band holds most turns): enough to compare, most taken.
        assert!(reversing > 200, "the paths must reverse: {reversing} reversals offered");
        assert!(reversed as f64 > 0.8 * reversing as f64, "the reversing lanes took only {reversed} of {reversing}");
    } else {
        assert_eq!(reversing, 0, "pinned contacts never reverse a branch");
    }
    eprintln!("seed {seed}: steady {taken}/{offered}, reversing {reversed}/{reversing}");
}

#[test]
fn lanes_give_the_scalar_laws_to_the_last_bit() {
    if !lanes::model_takes_lanes(&ContactModel::default()) {
        eprintln!("no lanes on this processor: nothing to compare");
        return;
    }
    check(ContactModel::default(), 1);
    check(ContactModel { reversal_band: 0.0, damping_ratio: 0.3, ..Default::default() }, 2);
    check(ContactModel { spring_rescale: SpringRescale::KeepForce, ..Default::default() }, 3);
    // Pinned hysteresis: the radius held between both curves' roots, the edge's recession
    // booked, Pc of the edge's effective Γ.
    check(ContactModel { hysteresis: Hysteresis::Pinned, ..Default::default() }, 4);
    check(
        ContactModel {
            hysteresis: Hysteresis::Pinned,
            damping_ratio: 0.3,
            spring_rescale: SpringRescale::KeepForce,
            ..Default::default()
        },
        5,
    );
}
