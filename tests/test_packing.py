"""Tests of powderdamp.packing: random sphere packings in a shear-cell slab."""

import math

import numpy as np
import pytest

from powderdamp.packing import Packing, SizeDistribution, generate_packing, obstacle_volume_in_slab

# The default shear cell.
LX, LZ, Y_LO, Y_HI = 2.0e-3, 0.4e-3, 0.0, 0.5e-3
GEOMETRY = dict(lx=LX, lz=LZ, y_lo=Y_LO, y_hi=Y_HI)
# A thinner cell (smaller lz) for the cheap checks.
SMALL = dict(lx=LX, lz=0.3e-3, y_lo=Y_LO, y_hi=Y_HI)


def _brute_force_max_overlap(positions, radii, lx, lz):
    """Largest (r_i + r_j - d_ij) / min(r_i, r_j) over all pairs, minimum image in x, z.

    Independent of the module: plain O(N^2) numpy, row by row.
    """
    worst = 0.0
    n = len(radii)
    for a in range(n - 1):
        d = positions[a + 1 :] - positions[a]
        d[:, 0] -= lx * np.rint(d[:, 0] / lx)
        d[:, 2] -= lz * np.rint(d[:, 2] / lz)
        dist = np.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2 + d[:, 2] ** 2)
        rel = (radii[a] + radii[a + 1 :] - dist) / np.minimum(radii[a], radii[a + 1 :])
        if rel.size:
            worst = max(worst, float(rel.max()))
    return worst


def _solid_fraction(packing, lx, lz, y_lo, y_hi):
    return float(np.sum(4.0 / 3.0 * math.pi * packing.radii**3)) / (lx * lz * (y_hi - y_lo))


@pytest.fixture(scope="module")
def packings():
    """One packing per target fraction in the default shear cell, shared by tests."""
    return {phi: generate_packing(**GEOMETRY, solid_fraction=phi, seed=1) for phi in (0.35, 0.45, 0.55, 0.60)}


@pytest.fixture(scope="module")
def dense():
    """The densest supported target, 0.62, in the default shear cell."""
    return generate_packing(**GEOMETRY, solid_fraction=0.62, seed=3)


@pytest.mark.parametrize("phi", [0.35, 0.45, 0.55, 0.60])
def test_achieved_solid_fraction_within_0_005_of_target(packings, phi):
    p = packings[phi]
    assert isinstance(p, Packing)
    achieved = _solid_fraction(p, **GEOMETRY)
    assert p.solid_fraction == pytest.approx(achieved, rel=1e-12)
    assert abs(achieved - phi) <= 0.005
    # closest N: within half of one (largest possible) sphere's volume fraction
    r_largest = SizeDistribution().mean_radius * (1.0 + SizeDistribution().width)
    one_sphere = 4.0 / 3.0 * math.pi * r_largest**3 / (LX * LZ * (Y_HI - Y_LO))
    assert abs(achieved - phi) <= 0.5 * one_sphere + 1e-15


def test_dense_packing_at_0_62_reaches_target(dense):
    assert abs(_solid_fraction(dense, **GEOMETRY) - 0.62) <= 0.005
    assert dense.max_overlap <= 1e-3
    assert _brute_force_max_overlap(dense.positions, dense.radii, LX, LZ) <= 1e-3


@pytest.mark.parametrize("phi", [0.35, 0.60])
def test_no_overlap_above_0_1_percent_of_smaller_radius(packings, phi):
    p = packings[phi]
    brute = _brute_force_max_overlap(p.positions, p.radii, LX, LZ)
    assert brute <= 1e-3
    assert p.max_overlap <= 1e-3
    assert p.max_overlap == pytest.approx(brute, abs=1e-12)


def test_reported_max_overlap_matches_brute_force_for_a_looser_tolerance():
    p = generate_packing(**SMALL, solid_fraction=0.55, seed=2, max_overlap=2e-2)
    brute = _brute_force_max_overlap(p.positions, p.radii, SMALL["lx"], SMALL["lz"])
    assert brute <= 2e-2
    assert p.max_overlap == pytest.approx(brute, abs=1e-12)


def test_spheres_stay_inside_the_wall_planes(packings, dense):
    for p in list(packings.values()) + [dense]:
        y, r = p.positions[:, 1], p.radii
        assert np.all(y - r >= Y_LO)
        assert np.all(y + r <= Y_HI)
        assert np.all(y >= Y_LO + r)
        assert np.all(y <= Y_HI - r)


def test_positions_are_wrapped_into_the_periodic_box(packings, dense):
    for p in list(packings.values()) + [dense]:
        assert p.positions.shape == (len(p.radii), 3)
        assert p.positions.dtype == np.float64 and p.radii.dtype == np.float64
        x, z = p.positions[:, 0], p.positions[:, 2]
        assert np.all((x >= 0.0) & (x < LX))
        assert np.all((z >= 0.0) & (z < LZ))


def test_spheres_fill_the_whole_slab(packings):
    # a random packing, not a layer: every x slice and y band is populated
    p = packings[0.45]
    x, y = p.positions[:, 0], p.positions[:, 1]
    assert np.all(np.histogram(x, bins=10, range=(0.0, LX))[0] > 0)
    assert np.all(np.histogram(y, bins=5, range=(Y_LO, Y_HI))[0] > 0)


def test_same_seed_gives_identical_packing():
    a = generate_packing(**SMALL, solid_fraction=0.5, seed=7)
    b = generate_packing(**SMALL, solid_fraction=0.5, seed=7)
    assert np.array_equal(a.positions, b.positions)
    assert np.array_equal(a.radii, b.radii)
    assert a.iterations == b.iterations
    assert a.solid_fraction == b.solid_fraction
    assert a.max_overlap == b.max_overlap


def test_different_seed_gives_a_different_packing():
    a = generate_packing(**SMALL, solid_fraction=0.5, seed=7)
    c = generate_packing(**SMALL, solid_fraction=0.5, seed=8)
    assert len(a.radii) != len(c.radii) or not np.array_equal(a.positions, c.positions)
    assert not np.array_equal(a.radii[:10], c.radii[:10])


def test_size_distributions():
    rng = np.random.default_rng(0)
    mono = SizeDistribution("monodisperse", 30e-6, 0.5).sample(rng, 1000)
    assert mono.shape == (1000,)
    assert np.all(mono == 30e-6)

    uni = SizeDistribution("uniform", 40e-6, 0.2).sample(rng, 20000)
    assert uni.min() >= 40e-6 * 0.8 and uni.max() <= 40e-6 * 1.2
    assert uni.mean() == pytest.approx(40e-6, rel=0.01)
    assert uni.max() - uni.min() > 0.3 * 40e-6 * 0.4  # actually spread out

    logn = SizeDistribution("lognormal", 40e-6, 0.3).sample(rng, 50000)
    assert np.all(logn > 0.0)
    assert logn.mean() == pytest.approx(40e-6, rel=0.01)
    assert np.std(np.log(logn)) == pytest.approx(0.3, rel=0.02)
    assert np.median(logn) == pytest.approx(40e-6 * math.exp(-0.3**2 / 2), rel=0.02)


@pytest.mark.parametrize(
    "dist",
    [
        SizeDistribution("monodisperse", 40e-6),
        SizeDistribution("uniform", 40e-6, 0.3),
        SizeDistribution("lognormal", 40e-6, 0.15),
    ],
)
def test_packing_with_each_size_distribution(dist):
    p = generate_packing(**SMALL, solid_fraction=0.5, distribution=dist, seed=4)
    assert abs(_solid_fraction(p, **SMALL) - 0.5) <= 0.01
    assert _brute_force_max_overlap(p.positions, p.radii, SMALL["lx"], SMALL["lz"]) <= 1e-3
    assert np.all(p.positions[:, 1] >= Y_LO + p.radii)
    assert np.all(p.positions[:, 1] <= Y_HI - p.radii)
    if dist.kind == "monodisperse":
        assert np.all(p.radii == 40e-6)


def test_progress_is_called_with_iteration_and_overlap():
    calls = []
    p = generate_packing(**SMALL, solid_fraction=0.45, seed=0, progress=lambda i, ov: calls.append((i, ov)))
    assert calls
    assert all(isinstance(i, int) and isinstance(ov, float) for i, ov in calls)
    assert calls[-1][0] == p.iterations
    assert calls[-1][1] == p.max_overlap


def test_too_dense_target_raises_value_error_within_max_iterations():
    with pytest.raises(ValueError, match="max_iterations"):
        generate_packing(**SMALL, solid_fraction=0.635, seed=0, max_iterations=300)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(lx=-1e-3), "lx"),
        (dict(lx=0.0), "lx"),
        (dict(lz=float("nan")), "lz"),
        (dict(lz=0.1e-3), "lz"),  # not larger than 4 * max radius
        (dict(lx=0.15e-3), "lx"),
        (dict(y_hi=-1e-3), "y_hi"),
        (dict(y_hi=0.0), "y_hi"),
        (dict(y_lo=float("inf")), "y_lo"),
        (dict(y_hi=0.07e-3), "y_hi"),  # radii do not fit the gap
        (dict(solid_fraction=0.0), "solid_fraction"),
        (dict(solid_fraction=-0.2), "solid_fraction"),
        (dict(solid_fraction=0.64), "solid_fraction"),
        (dict(solid_fraction=0.7), "solid_fraction"),
        (dict(max_overlap=0.0), "max_overlap"),
        (dict(max_iterations=0), "max_iterations"),
        (dict(seed=-1), "seed"),
        (dict(seed=1.5), "seed"),
        (dict(distribution="uniform"), "distribution"),
        (dict(progress=3), "progress"),
    ],
)
def test_bad_input_raises_value_error_naming_the_parameter(kwargs, name):
    args = dict(GEOMETRY, solid_fraction=0.5)
    args.update(kwargs)
    with pytest.raises(ValueError, match=name):
        generate_packing(**args)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(kind="gaussian"), "kind"),
        (dict(kind="uniform", width=1.0), "width"),
        (dict(kind="uniform", width=-0.1), "width"),
        (dict(kind="lognormal", width=-0.1), "width"),
        (dict(mean_radius=0.0), "mean_radius"),
        (dict(mean_radius=-40e-6), "mean_radius"),
    ],
)
def test_bad_size_distribution_raises_value_error_naming_the_parameter(kwargs, name):
    with pytest.raises(ValueError, match=name):
        SizeDistribution(**kwargs)


def test_lognormal_radius_too_large_for_the_gap_raises_value_error():
    # a wide lognormal draws some radii bigger than half the gap
    with pytest.raises(ValueError, match="gap"):
        generate_packing(
            lx=4e-3,
            lz=4e-3,
            y_lo=Y_LO,
            y_hi=Y_HI,
            solid_fraction=0.4,
            distribution=SizeDistribution("lognormal", 100e-6, 0.8),
        )


# ---- fixed obstacles (the teeth of a toothed shear cell) -----------------------

# Toothed cell: wall particles of radius R_W, bottom wall centres at y = 0, top at
# y = 6e-4; the planes tangent to them are y_lo = 5e-5 and y_hi = 5.5e-4.  Two teeth
# per wall, each a 4 (z) x 2 (y) column of wall particles standing into the slab.
R_W = 5e-5
TOOTHED = dict(lx=2e-3, lz=4e-4, y_lo=5e-5, y_hi=5.5e-4)


def _teeth():
    pos = []
    for k in range(2):
        for z in (0.5e-4, 1.5e-4, 2.5e-4, 3.5e-4):
            for y in (1e-4, 2e-4):  # bottom teeth
                pos.append((0.5e-4 + k * 1e-3, y, z))
            for y in (6e-4 - 1e-4, 6e-4 - 2e-4):  # top teeth
                pos.append((0.5e-4 + 0.5e-3 + k * 1e-3, y, z))
    pos = np.array(pos, dtype=np.float64)
    return pos, np.full(len(pos), R_W)


def _brute_force_max_obstacle_overlap(positions, radii, obs_positions, obs_radii, lx, lz):
    """Largest (r_i + R_k - d_ik) / r_i over free spheres i and obstacles k (minimum image)."""
    worst = -math.inf
    for k in range(len(obs_radii)):
        d = positions - obs_positions[k]
        d[:, 0] -= lx * np.rint(d[:, 0] / lx)
        d[:, 2] -= lz * np.rint(d[:, 2] / lz)
        dist = np.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2 + d[:, 2] ** 2)
        worst = max(worst, float(((radii + obs_radii[k] - dist) / radii).max()))
    return worst


def _volume_between_planes_by_quadrature(yc, radius, y_lo, y_hi):
    """Independent of the module: integrate the disc area pi (R^2 - t^2) over the slab."""
    from scipy.integrate import quad

    a, b = max(y_lo, yc - radius), min(y_hi, yc + radius)
    if a >= b:
        return 0.0
    val, _ = quad(lambda y: math.pi * (radius**2 - (y - yc) ** 2), a, b, epsabs=0.0, epsrel=1e-13)
    return val


@pytest.fixture(scope="module")
def toothed():
    q, rw = _teeth()
    return {
        phi: generate_packing(**TOOTHED, solid_fraction=phi, seed=0, obstacles=(q, rw))
        for phi in (0.40, 0.50)
    }


def _toothed_free_volume():
    slab = TOOTHED["lx"] * TOOTHED["lz"] * (TOOTHED["y_hi"] - TOOTHED["y_lo"])
    # every tooth particle lies wholly inside the slab (the outer ones touch the planes)
    return slab - 32 * 4.0 / 3.0 * math.pi * R_W**3


@pytest.mark.parametrize("phi", [0.40, 0.50])
def test_toothed_cell_solid_fraction_against_the_free_volume_is_within_0_005_of_target(toothed, phi):
    p = toothed[phi]
    free = _toothed_free_volume()
    assert p.free_volume == pytest.approx(free, rel=1e-12)
    achieved = float(np.sum(4.0 / 3.0 * math.pi * p.radii**3)) / free
    assert p.solid_fraction == pytest.approx(achieved, rel=1e-12)
    assert abs(achieved - phi) <= 0.005
    r_largest = SizeDistribution().mean_radius * (1.0 + SizeDistribution().width)
    assert abs(achieved - phi) <= 0.5 * 4.0 / 3.0 * math.pi * r_largest**3 / free + 1e-12


@pytest.mark.parametrize("phi", [0.40, 0.50])
def test_toothed_cell_no_free_sphere_overlaps_an_obstacle_by_more_than_0_1_percent(toothed, phi):
    p = toothed[phi]
    q, rw = _teeth()
    lx, lz = TOOTHED["lx"], TOOTHED["lz"]
    obstacle = _brute_force_max_obstacle_overlap(p.positions, p.radii, q, rw, lx, lz)
    pairs = _brute_force_max_overlap(p.positions, p.radii, lx, lz)
    assert obstacle <= 1e-3
    assert pairs <= 1e-3
    assert p.max_overlap == pytest.approx(max(0.0, obstacle, pairs), abs=1e-12)
    y, r = p.positions[:, 1], p.radii
    assert np.all(y >= TOOTHED["y_lo"] + r) and np.all(y <= TOOTHED["y_hi"] - r)
    x, z = p.positions[:, 0], p.positions[:, 2]
    assert np.all((x >= 0.0) & (x < lx)) and np.all((z >= 0.0) & (z < lz))


def test_toothed_cell_spheres_fill_the_gaps_between_the_teeth(toothed):
    # the teeth are obstacles, not a barrier: free spheres sit beside them at every level
    p = toothed[0.40]
    x, y = p.positions[:, 0], p.positions[:, 1]
    beside_bottom_teeth = (y < 2.5e-4) & (np.abs(x - 0.5e-4 - np.rint((x - 0.5e-4) / 1e-3) * 1e-3) > 1e-4)
    assert np.count_nonzero(beside_bottom_teeth) > 20
    assert np.all(np.histogram(y, bins=5, range=(TOOTHED["y_lo"], TOOTHED["y_hi"]))[0] > 0)


def test_obstacle_volume_in_slab_matches_quadrature_and_monte_carlo():
    y_lo, y_hi, radius = 5e-5, 5.5e-4, 5e-5
    ys = np.array([y_lo + 0.3 * radius, y_lo - 0.6 * radius, y_hi - 0.2 * radius, 3e-4, y_lo - radius, -1e-3])
    got = obstacle_volume_in_slab(np.column_stack([np.zeros(6), ys, np.zeros(6)]), np.full(6, radius), y_lo, y_hi)
    want = [_volume_between_planes_by_quadrature(y, radius, y_lo, y_hi) for y in ys]
    assert got == pytest.approx(want, rel=1e-12, abs=1e-30)
    assert got[3] == pytest.approx(4.0 / 3.0 * math.pi * radius**3, rel=1e-14)  # inside
    assert got[4] == 0.0 and got[5] == 0.0  # tangent from below, far outside
    # a sphere larger than the slab: both caps cut off
    big = obstacle_volume_in_slab(np.array([[0.0, 3e-4, 0.0]]), np.array([4e-4]), y_lo, y_hi)[0]
    assert big == pytest.approx(_volume_between_planes_by_quadrature(3e-4, 4e-4, y_lo, y_hi), rel=1e-12)
    # Monte Carlo for the one straddling y_lo (seeded; 4 sigma of 1e6 samples ~ 0.2 %)
    rng = np.random.default_rng(0)
    u = rng.uniform(-radius, radius, (1_000_000, 3))
    inside = (u * u).sum(axis=1) <= radius**2
    yy = ys[0] + u[:, 1]
    mc = (2.0 * radius) ** 3 * np.count_nonzero(inside & (yy >= y_lo) & (yy <= y_hi)) / len(u)
    assert got[0] == pytest.approx(mc, rel=5e-3)


def test_free_volume_is_the_slab_minus_the_exact_obstacle_caps():
    # teeth plus one obstacle straddling y_lo and one straddling y_hi (partly outside)
    q, rw = _teeth()
    q = np.vstack([q, [[1.5e-3, 5e-5 + 0.3 * R_W, 2e-4], [0.3e-3, 5.5e-4 + 0.5 * R_W, 2e-4]]])
    rw = np.concatenate([rw, [R_W, R_W]])
    p = generate_packing(**TOOTHED, solid_fraction=0.35, seed=3, obstacles=(q, rw))
    slab = TOOTHED["lx"] * TOOTHED["lz"] * (TOOTHED["y_hi"] - TOOTHED["y_lo"])
    caps = sum(_volume_between_planes_by_quadrature(y, R_W, TOOTHED["y_lo"], TOOTHED["y_hi"]) for y in q[:, 1])
    assert p.free_volume == pytest.approx(slab - caps, rel=1e-12)
    assert p.solid_fraction == pytest.approx(float(np.sum(4.0 / 3.0 * math.pi * p.radii**3)) / (slab - caps), rel=1e-12)
    assert abs(p.solid_fraction - 0.35) <= 0.005
    assert _brute_force_max_obstacle_overlap(p.positions, p.radii, q, rw, TOOTHED["lx"], TOOTHED["lz"]) <= 1e-3


def test_obstacles_outside_the_box_in_x_and_z_are_wrapped():
    # shifted by whole periods: the free spheres must still avoid the obstacles' true places
    q, rw = _teeth()
    shifted = q.copy()
    shifted[:, 0] += np.where(np.arange(len(q)) % 2 == 0, TOOTHED["lx"], -2 * TOOTHED["lx"])
    shifted[:, 2] -= 3 * TOOTHED["lz"]
    p = generate_packing(**TOOTHED, solid_fraction=0.3, seed=5, obstacles=(shifted, rw))
    assert p.free_volume == pytest.approx(_toothed_free_volume(), rel=1e-12)
    overlap = _brute_force_max_obstacle_overlap(p.positions, p.radii, q, rw, TOOTHED["lx"], TOOTHED["lz"])
    assert overlap <= 1e-3 + 1e-9
    assert p.max_overlap == pytest.approx(max(0.0, overlap, _brute_force_max_overlap(p.positions, p.radii, TOOTHED["lx"], TOOTHED["lz"])), abs=1e-9)


def test_no_or_empty_obstacles_give_the_packing_without_obstacles():
    base = generate_packing(**SMALL, solid_fraction=0.4, seed=11)
    for obstacles in (None, (np.empty((0, 3)), np.empty(0))):
        p = generate_packing(**SMALL, solid_fraction=0.4, seed=11, obstacles=obstacles)
        assert np.array_equal(p.positions, base.positions)
        assert np.array_equal(p.radii, base.radii)
        assert p.iterations == base.iterations
        assert p.free_volume == SMALL["lx"] * SMALL["lz"] * (SMALL["y_hi"] - SMALL["y_lo"])


_Q1 = np.array([[1e-3, 2e-4, 1e-4]])
_R1 = np.array([5e-5])


@pytest.mark.parametrize(
    "obstacles",
    [
        _Q1,  # not a pair
        "teeth",
        (_Q1,),
        (_Q1, _R1, _R1),
        (_Q1[:, :2], _R1),  # positions not (M, 3)
        (_Q1[0], _R1),
        (_Q1, np.array([5e-5, 5e-5])),  # radii not (M,)
        (_Q1, np.array([[5e-5]])),
        (np.array([[1e-3, np.nan, 1e-4]]), _R1),
        (np.array([[np.inf, 2e-4, 1e-4]]), _R1),
        (_Q1, np.array([np.inf])),
        (_Q1, np.array([np.nan])),
        (_Q1, np.array([0.0])),
        (_Q1, np.array([-5e-5])),
        ([["a", "b", "c"]], ["d"]),
        (_Q1, np.array([1e-2])),  # fills the slab
        (_Q1, np.array([1.8e-4])),  # too large for the periodic box (lz = 0.4 mm)
    ],
)
def test_bad_obstacles_raise_value_error_naming_obstacles(obstacles):
    with pytest.raises(ValueError, match="obstacles"):
        generate_packing(**GEOMETRY, solid_fraction=0.3, obstacles=obstacles)
