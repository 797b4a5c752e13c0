"""The collision study, end to end through the Python API."""

import math

import pytest

from powderdamp import ContactModel, ParameterError
from powderdamp.studies.collision import collide

CYCLE = 4 / 45 + 8 * 2 ** (2 / 3) / 15  # 0.935503: single-Γ energy loss / (Pc α_f)


@pytest.mark.filterwarnings("ignore:only")
def test_default_collision_with_hysteresis_sticks_and_reports_zero_restitution():
    r = collide(velocity=0.22)
    assert r.stuck is True
    assert r.restitution == 0.0
    assert r.dissipated["hysteresis"] > 0 and r.dissipated["formation"] > 0
    # Losses are booked by the laws: the residual is the integration error, ~3e-4 at 2 ns.
    assert abs(r.energy_residual) < 1e-3


def test_default_collision_residual_at_0_1_ns_is_below_1e_4_and_the_bookkeeping_is_exact():
    r = collide(velocity=0.22, dt=1e-10)
    assert r.stuck
    assert abs(r.energy_residual) <= 1e-4
    assert abs(r.ledger["kinetic_identity_error"]) < 1e-9 * r.ledger["initial_kinetic"]


def test_single_gamma_restitution_matches_the_exact_cycle_energy():
    r = collide(velocity=0.1, gamma_a=0.32, gamma_r=0.32, dt=1e-10, model=ContactModel(hamaker="off"))
    c = r.constants
    vs = math.sqrt(2 * CYCLE * c["pc_a"] * c["alpha_f_a"] / c["m_star"])
    assert not r.stuck
    assert r.restitution == pytest.approx(math.sqrt(1 - (vs / 0.1) ** 2), rel=5e-3)
    # Energy lost = ½ m* V² (1 − e²) = CYCLE Pc α_f: with one Γ all of it at the jump into
    # contact, −U(α=0), and at rupture, U(−α_f); hysteresis only carries time-step error.
    # Formation and rupture are booked at α = 0 and α = −α_f exactly, so their sum is the
    # cycle loss to round-off; with one Γ there is no hysteresis loss at all.
    loss = CYCLE * c["pc_a"] * c["alpha_f_a"]
    d = r.dissipated
    assert d["formation"] + d["rupture"] == pytest.approx(loss, rel=1e-9)
    assert d["hysteresis"] == 0.0
    assert abs(r.energy_residual) < 1e-3


def test_hamaker_attraction_adds_energy_before_contact():
    with_h = collide(velocity=0.1, gamma_a=0.32, gamma_r=0.32, dt=1e-10)
    without = collide(velocity=0.1, gamma_a=0.32, gamma_r=0.32, dt=1e-10, model=ContactModel(hamaker="off"))
    assert with_h.restitution > without.restitution
    # The Hamaker energy gathered on the way in became kinetic energy: the jump into contact
    # at zero gap starts from the bottom of the Hamaker well, U(0) = −k(2/z0 − 1/z_c)
    # (k/z0 = 2π z0 Γa R*, z_c = 100 nm), and releases that much less.
    c = with_h.constants
    z0, zc = 0.165e-9, 100e-9
    k = 2 * math.pi * z0 * z0 * 0.32 * c["r_star"]
    less = without.dissipated["formation"] - with_h.dissipated["formation"]
    assert less == pytest.approx(k * (2 / z0 - 1 / zc), rel=1e-9)


def test_oblique_collision_reports_tangential_restitution_and_spin():
    r = collide(velocity=0.5, angle=45.0, gamma_a=0.0, gamma_r=0.0, dt=1e-10)
    assert not r.stuck
    assert 0.0 < r.tangential_restitution < 1.0
    assert r.rebound_spin > 0.0
    assert r.dissipated["friction"] > 0.0


def test_an_elastic_oblique_rebound_is_read_where_the_pair_left_the_reach():
    """Frictionless Hertz spheres at 80°: no energy is lost, so e_n² cos²θ + e_t² sin²θ = 1, and
    e_n ≤ 1. Read on the line of centres at the end of the run (turned while the spheres pass
    each other), e_n was 1.05 and the identity 1 − 6e-4."""
    theta = math.radians(80.0)
    r = collide(velocity=5.0, angle=80.0, model=ContactModel(normal="hertz", tangential="off"))
    assert r.dissipated["total"] == 0.0 and not r.stuck
    assert 0.99 < r.restitution <= 1.0
    energy = (r.restitution * math.cos(theta)) ** 2 + (r.tangential_restitution * math.sin(theta)) ** 2
    assert energy == pytest.approx(1.0, abs=2e-5)


def test_pinned_mode_dissipates_less_than_switch_mode_at_high_speed():
    # Pinned unloading runs at fixed contact radius above the Γr curve until it meets it;
    # switch mode drops onto the Γr curve at once: the pinned loop encloses less area.
    sw = collide(velocity=1.0, hysteresis="switch", dt=2e-10)
    pn = collide(velocity=1.0, hysteresis="pinned", dt=2e-10)
    assert not sw.stuck and not pn.stuck
    assert pn.dissipated["hysteresis"] < sw.dissipated["hysteresis"]
    assert pn.restitution > sw.restitution
    for r in (sw, pn):
        assert abs(r.energy_residual) < 1e-3
        assert r.max_approach > 0 and r.contact_duration > 0


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"velocity": -0.1}, "velocity"),
        ({"velocity": float("nan")}, "velocity"),
        ({"angle": 95.0}, "angle"),
        ({"gamma_a": 1.0, "gamma_r": 0.5}, "gamma_r"),
        ({"dt": 0.0}, "dt"),
        ({"dt": -1e-9}, "dt"),
    ],
)
def test_bad_collision_input_raises_parameter_error_naming_the_parameter(kwargs, name):
    with pytest.raises(ParameterError, match=name):
        collide(**kwargs)


def test_coarse_time_step_is_warned_about():
    with pytest.warns(UserWarning, match="steps resolve alpha_f"):
        collide(velocity=0.22, dt=2e-9)


def test_the_pull_off_force_rule_gives_the_pair_the_energy_of_the_well_and_is_warned(recwarn):
    """Breaking at −0.48 α_f(Γr) (LAMMPS's rule), inside the adhesive well, gives the pair the
    contact's stored energy there: the ledger books it as a negative rupture of about
    −0.38 Pc·α_f, where Thornton's rule releases +(4/45) Pc·α_f."""
    from powderdamp.preflight import PreflightWarning

    lammps = collide(velocity=1.0, model=ContactModel(separation="pull_off_force"))
    thornton = collide(velocity=1.0)
    scale = lammps.pull_off_force * lammps.alpha_f
    assert -0.40 < lammps.dissipated["rupture"] / scale < -0.36
    assert thornton.dissipated["rupture"] / scale == pytest.approx(4 / 45, rel=2e-3)
    assert lammps.restitution > thornton.restitution
    assert any(issubclass(w.category, PreflightWarning) and "negative rupture" in str(w.message) for w in recwarn)


@pytest.mark.filterwarnings("ignore:only")
def test_the_contact_is_followed_at_every_step_whatever_the_history_rows():
    """`contact_duration` and `max_approach` were read from the history's rows: at
    record_every = 1000 a 0.5 m/s impact read as no contact (duration 0, approach −1e-7 m),
    and a stuck pair's duration grew with record_every (9.9e-6 s at 1, 4e-3 s at 1e6, and a
    record_every of 1e9 ran for ever). The history keeps the rows at its multiples, the same
    values as the every-step history, and ends on the final state."""
    import numpy as np

    for kw in ({"velocity": 0.5, "gamma_r": 0.32}, {"velocity": 0.22}):
        fine = collide(**kw)
        for every in (7, 1000, 10**9):
            coarse = collide(**kw, record_every=every)
            assert (coarse.contact_duration, coarse.max_approach, coarse.restitution, coarse.stuck) == (
                fine.contact_duration, fine.max_approach, fine.restitution, fine.stuck), (kw, every)
            kept = fine.history["step"] % every == 0
            kept[-1] = True  # and the final state
            for k, v in coarse.history.items():
                assert np.array_equal(v, fine.history[k][kept]), (kw, every, k)
    assert fine.stuck and fine.contact_duration < 2e-5


@pytest.mark.filterwarnings("ignore:only")
def test_a_grazing_pass_that_never_touches_has_no_restitution():
    """At 89.99° the spheres only feel the Hamaker pull (never in contact), and the normal
    restitution read 6.3 and the tangential 1.0000127."""
    r = collide(velocity=0.22, angle=89.99)
    assert not r.touched and r.contact_duration == 0.0 and r.max_approach < 0
    assert r.restitution is None and r.tangential_restitution is None
    assert r.summary()["touched"] is False
    head_on = collide(velocity=0.5, gamma_r=0.32)
    assert head_on.touched and head_on.restitution > 0.9


@pytest.mark.filterwarnings("ignore:only")
def test_a_hertz_collision_reports_no_adhesion():
    """`normal = "hertz"` has no adhesion whatever the material's Γ, yet the result reported the
    material's Pc and α_f of Γr (6.03e-4 N, 1.32e-8 m) and normalised its history by them."""
    from powderdamp.studies.collision import history_columns

    r = collide(velocity=0.5, model=ContactModel(normal="hertz"))
    assert r.pull_off_force == 0.0 and r.alpha_f == 0.0
    assert "P_over_Pc" not in history_columns(r)
    assert collide(velocity=0.5).pull_off_force > 0
