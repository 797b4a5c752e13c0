//! The pair loop's results (`forces::PairResult`, what the scatter, the probes and the contact
//! lists read) against the state each pair's laws left: for every contact of a run, the
//! contact radius is the state's, the normal force is the JKR force at that radius and
//! approach (`jkr::force_at_fixed_radius`, to the bit), the tangential force is the spring's
//! `8G*a δ`, the lever arms share the approach, and there is no damping (the default model has
//! none); a pair apart holds only the Hamaker attraction at its gap (to the bit). Contacts of
//! the lanes and of the scalar laws go through the same checks (both occur unless
//! `POWDERDAMP_BASELINE=1` turns the lanes off).

mod common;

use powderdamp_engine::contact::hamaker;
use powderdamp_engine::contact::jkr;
use powderdamp_engine::contact::HamakerForm;
use powderdamp_engine::observe::Record;
use powderdamp_engine::vec3;

#[test]
fn each_pair_result_holds_the_forces_of_its_state() {
    // Overlapping, moving and spinning: contacts load, unload, slide and break.
    let mut s = common::lattice(5, -20e-9, 0.05, 2e3);
    let m = s.config.model;
    assert!(
        m.damping_ratio == 0.0 && m.hamaker != HamakerForm::Off,
        "the default model changed: this test expects no damping and Hamaker on"
    );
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
                // The contact's force plus a Hamaker force of zero, as the result sums them.
                let jkr = jkr::force_at_fixed_radius(r.a, alpha, c.r_star, c.e_star) + 0.0;
                assert_eq!(r.p, [jkr, 0.0], "pair {k}: normal and damping forces");
                let spring = vec3::scale(st.tangential.delta, 8.0 * c.g_star * st.tangential.a_prev);
                let t = vec3::norm(r.tangential);
                assert!(
                    vec3::norm(vec3::sub(r.tangential, spring)) <= 1e-12 * t.max(1e-30),
                    "pair {k}: tangential {:?} against {spring:?}",
                    r.tangential
                );
            } else {
                apart += 1;
                assert_eq!(
                    (r.a, r.tangential, r.p[1]),
                    (0.0, vec3::ZERO, 0.0),
                    "pair {k}: forces of a contact on a pair apart"
                );
                let a_h = hamaker::hamaker_constant(c.gamma_a, m.hamaker_z0);
                let pull = 0.0 + hamaker::hamaker(-alpha, a_h, c.r_star, m.hamaker_z0, m.hamaker_range, m.hamaker).0;
                assert_eq!(r.p[0], pull, "pair {k}: the Hamaker force at gap {}", -alpha);
                assert!(pull <= 0.0 && r.active == (pull != 0.0), "pair {k}: a pair apart only attracts, {pull}");
            }
        }
    }
    assert!(contacts > 500 && apart > 50, "too few cases: {contacts} contacts, {apart} pairs apart within reach");
}
