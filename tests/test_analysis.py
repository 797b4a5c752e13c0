"""Block averaging and steady-state detection on series with known answers."""

import numpy as np
import pytest

from powderdamp.analysis import block_average, equilibration_start, steady_state_start, trend


def ar1(n, phi, rng):
    x = np.empty(n)
    x[0] = rng.normal()
    for k in range(1, n):
        x[k] = phi * x[k - 1] + rng.normal()
    return x


def test_block_average_of_white_noise_gives_the_textbook_standard_error():
    rng = np.random.default_rng(1)
    x = rng.normal(3.0, 2.0, 4096)
    mean, err = block_average(x)
    assert abs(mean - 3.0) < 4 * 2.0 / 64
    assert 0.8 * 2.0 / 64 < err < 1.3 * 2.0 / 64


def test_block_average_grows_the_error_of_correlated_samples():
    # AR(1) with φ = 0.9: the error of the mean is sqrt((1+φ)/(1−φ)) ≈ 4.36 times the naive one.
    rng = np.random.default_rng(2)
    x = ar1(2 ** 14, 0.9, rng)
    naive = x.std(ddof=1) / np.sqrt(x.size)
    _, err = block_average(x)
    assert err > 3.0 * naive


def test_steady_state_is_found_after_a_transient_and_not_in_a_ramp():
    rng = np.random.default_rng(3)
    t = np.arange(2000)
    x = 5.0 * np.exp(-t / 150.0) + rng.normal(0, 0.3, t.size)
    i0 = steady_state_start(x)
    assert i0 is not None and 150 <= i0 <= 1000
    assert steady_state_start(np.linspace(0, 10, 2000) + rng.normal(0, 0.3, 2000)) is None


def test_growing_fluctuations_are_not_steady():
    rng = np.random.default_rng(4)
    x = rng.normal(0, 1, 2000) * np.exp(np.arange(2000) / 400.0)
    assert steady_state_start(x) is None


def test_a_series_without_any_fluctuation_is_not_steady():
    # A stress still exactly zero (a run stopped before any particle reached the wall) has
    # nothing to judge a steady state by; nor has a flat line after a transient.
    assert steady_state_start(np.zeros(2000)) is None
    assert steady_state_start(np.r_[np.linspace(1, 0, 500), np.zeros(1500)]) is None
    rng = np.random.default_rng(6)
    assert steady_state_start(rng.normal(0, 1e-9, 2000)) == 0


def test_a_window_is_steady_only_where_every_series_given_is():
    # A stress whose noise hides the start-up beside a kinetic energy still rising over the
    # first half: steady by the stress alone from its first row, by both only after the rise.
    rng = np.random.default_rng(7)
    t = np.arange(2000)
    tau = 1.0 + rng.normal(0, 1.0, t.size)
    ke = np.minimum(t / 1000.0, 1.0) + rng.normal(0, 0.01, t.size)
    # By the stress alone the window is steady before the kinetic energy's rise ends (its noise
    # is stationary, so any start the test takes is a chance one: the claim is only "< 1000").
    assert steady_state_start(tau) < 1000
    i0 = steady_state_start(tau, ke)
    assert i0 is not None and 1000 <= i0 <= 1200
    with pytest.raises(ValueError, match="differ in length"):
        steady_state_start(tau, ke[:-1])


def test_a_slowly_rising_series_is_not_steady_and_the_trend_says_so():
    # The failure the trend test prevents: a stress still growing, by about its noise, over
    # the window (the old half-means test called such runs steady).
    rng = np.random.default_rng(5)
    t = np.arange(2000)
    x = 1.0 - np.exp(-t / 3000.0) + rng.normal(0, 0.05, t.size)
    assert steady_state_start(x) is None
    b, se = trend(x[1000:])
    assert b > 2 * se


def test_trend_error_of_correlated_noise_is_inflated_like_the_error_of_the_mean():
    # AR(1), φ = 0.9: the slope's error must exceed the independent-sample error ~4×, so
    # that correlated noise is not mistaken for a trend.
    rng = np.random.default_rng(6)
    x = ar1(2 ** 14, 0.9, rng)
    i = np.arange(x.size) - (x.size - 1) / 2
    naive = x.std() / np.sqrt(np.dot(i, i))
    b, se = trend(x)
    assert se > 3.0 * naive
    assert abs(b) < 3 * se


def test_our_steady_start_agrees_with_pymbar_detect_equilibration():
    rng = np.random.default_rng(3)
    t = np.arange(2000)
    x = 5.0 * np.exp(-t / 150.0) + rng.normal(0, 0.3, t.size)
    ours, theirs = steady_state_start(x), equilibration_start(x)
    assert ours is not None and theirs is not None
    assert abs(ours - theirs) < 0.1 * x.size
