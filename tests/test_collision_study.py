"""The collision study, end to end through the Python API."""

import math

import pytest

from powderdamp import ContactModel, ParameterError
from powderdamp.collision import collide

CYCLE = 4 / 45 + 8 * 2 ** (2 / 3) / 15  # 0.935503: single-Γ energy loss / (Pc α_f)


@pytest.mark.filterwarnings("ignore:only")
def test_default_collision_with_hysteresis_sticks_and_reports_zero_restitution():
    r = collide(velocity=0.22)
    assert r.stuck is True
    assert r.restitution == 0.0
    assert r.dissipated["hysteresis"] > 0 and r.dissipated["formation"] > 0
    assert abs(r.energy_residual) < 1e-9


def test_single_gamma_restitution_matches_the_exact_cycle_energy():
    r = collide(velocity=0.1, gamma_a=0.32, gamma_r=0.32, dt=1e-10, model=ContactModel(hamaker="off"))
    c = r.constants
    vs = math.sqrt(2 * CYCLE * c["pc_a"] * c["alpha_f_a"] / c["m_star"])
    assert not r.stuck
    assert r.restitution == pytest.approx(math.sqrt(1 - (vs / 0.1) ** 2), rel=5e-3)
    # Energy lost = ½ m* V² (1 − e²) = CYCLE Pc α_f: with one Γ all of it at the jump into
    # contact, −U(α=0), and at rupture, U(−α_f); hysteresis only carries time-step error.
    loss = CYCLE * c["pc_a"] * c["alpha_f_a"]
    d = r.dissipated
    assert d["formation"] + d["rupture"] == pytest.approx(loss, rel=5e-3)
    assert abs(d["hysteresis"]) < 5e-3 * loss
    assert d["total"] == pytest.approx(loss, rel=5e-3)


def test_hamaker_attraction_adds_energy_before_contact():
    with_h = collide(velocity=0.1, gamma_a=0.32, gamma_r=0.32, dt=1e-10)
    without = collide(velocity=0.1, gamma_a=0.32, gamma_r=0.32, dt=1e-10, model=ContactModel(hamaker="off"))
    assert with_h.restitution > without.restitution
    # The Hamaker energy gathered on the way in became kinetic energy: the jump into contact
    # starts from the Hamaker well, U(z ≤ z0) between −k/z0 and −2k/z0 (k/z0 = 2π z0 Γa R*),
    # and releases that much less.
    c = with_h.constants
    k_over_z0 = 2 * math.pi * 0.165e-9 * 0.32 * c["r_star"]
    less = without.dissipated["formation"] - with_h.dissipated["formation"]
    assert 0.99 * k_over_z0 < less < 2.01 * k_over_z0


def test_oblique_collision_reports_tangential_restitution_and_spin():
    r = collide(velocity=0.5, angle=45.0, gamma_a=0.0, gamma_r=0.0, dt=1e-10)
    assert not r.stuck
    assert 0.0 < r.tangential_restitution < 1.0
    assert r.rebound_spin > 0.0
    assert r.dissipated["friction"] > 0.0


def test_pinned_mode_dissipates_less_than_switch_mode_at_high_speed():
    # Pinned unloading runs at fixed contact radius above the Γr curve until it meets it;
    # switch mode drops onto the Γr curve at once: the pinned loop encloses less area.
    sw = collide(velocity=1.0, hysteresis="switch", dt=2e-10)
    pn = collide(velocity=1.0, hysteresis="pinned", dt=2e-10)
    assert not sw.stuck and not pn.stuck
    assert pn.dissipated["hysteresis"] < sw.dissipated["hysteresis"]
    assert pn.restitution > sw.restitution
    for r in (sw, pn):
        assert abs(r.energy_residual) < 1e-9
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
