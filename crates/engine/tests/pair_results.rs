//! The pair loop's results (`forces::PairResult`, what the scatter, the probes and the contact
//! lists read) against the state each pair's laws left: for every contact of a run, the
//! contact radius is the state's, the normal force is the JKR force at that radius and
//! approach (`jkr::force_at_fixed_radius` written out), the tangential force is the spring's
//! `8G*a δ`, the lever arms share the approach; pairs apart hold only the Hamaker attraction.
//! Contacts of the lanes and of the scalar laws (`POWDERDAMP_BASELINE` is not set here, so
//! both occur) go through the same checks.

mod common;

use powderdamp_engine::observe::Record;
use powderdamp_engine::vec3;

#[test]
fn each_pair_result_holds_the_forces_of_its_state() {
    // Overlapping, moving and spinning: contacts load, unload, slide and break.
    let mut s = common::lattice(5, -20e-9, 0.05, 2e3);
    let (mut contacts, mut apart, mut rec) = (0, 0, Record::default());
    for _ in 0..6 {
        s.run(50, 50, &[], &mut rec).unwrap();
        let p = &s.particles;
        for (k, (&[i, j], r)) in s.pairs.keys.iter().zip(&s.forces.results).enumerate() {
            if r.idle {
                continue;
            }
            let (st, c) = (&s.pairs.states[k], &s.constants[k]);
            let (i, j) = (i as usize, j as usize);
            let alpha = st.normal.alpha_prev;
            assert!((vec3::norm(r.n) - 1.0).abs() < 1e-14, "pair {k}: a normal of length {}", vec3::norm(r.n));
            let arms = r.arm_i + r.arm_j;
            assert!((arms - (p.radius[i] + p.radius[j] - alpha)).abs() < 1e-15 * arms, "pair {k}: arms {arms}");
            assert!((r.arm_i - r.arm_j - (p.radius[i] - p.radius[j])).abs() < 1e-15 * arms, "pair {k}: arms apart");
            assert_eq!(r.in_contact, st.normal.in_contact, "pair {k}");
            if r.in_contact {
                contacts += 1;
                assert!(r.active, "pair {k}: a contact that does not act");
                assert_eq!(r.a, st.normal.a, "pair {k}: the contact radius");
                let a = r.a;
                let jkr = 2.0 * c.e_star * a * alpha - 2.0 / 3.0 * c.e_star * a * a * a / c.r_star;
                assert!((r.p[0] - jkr).abs() <= 1e-12 * jkr.abs().max(c.pc_r), "pair {k}: normal force {} against {jkr}", r.p[0]);
                let spring = vec3::scale(st.tangential.delta, 8.0 * c.g_star * st.tangential.a_prev);
                let t = vec3::norm(r.tangential);
                assert!(vec3::norm(vec3::sub(r.tangential, spring)) <= 1e-12 * t.max(1e-30), "pair {k}: tangential {:?} against {spring:?}", r.tangential);
            } else {
                apart += 1;
                assert_eq!((r.a, r.tangential, r.p[1]), (0.0, vec3::ZERO, 0.0), "pair {k}: forces of a contact on a pair apart");
                assert!(r.p[0] <= 0.0 && r.active == (r.p[0] != 0.0), "pair {k}: a pair apart only attracts, {}", r.p[0]);
            }
        }
    }
    assert!(contacts > 500 && apart > 50, "too few cases: {contacts} contacts, {apart} pairs apart within reach");
}
