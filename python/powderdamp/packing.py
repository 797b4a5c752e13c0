"""Seeded, reproducible random packings of free spheres in a shear-cell slab.

What it does
------------
:func:`generate_packing` places ``N`` free spheres at random in a slab that is
periodic in ``x`` (length ``lx``) and ``z`` (length ``lz``) and bounded in
``y`` by the two planes ``y_lo`` and ``y_hi``.  Those planes are the planes
tangent to the wall particles of the shear cell, so every free sphere centre
satisfies ``y_lo + r <= y <= y_hi - r`` exactly and no free sphere can touch a
wall sphere.  The result has no pair overlap larger than ``max_overlap`` times
the smaller radius of the pair (minimum-image distances in ``x`` and ``z``).
Target solid fractions from 0.30 up to 0.62 are supported; anything below
0.64 is accepted and either succeeds or raises :class:`ValueError` after a
bounded number of iterations.

Optionally the slab holds fixed *obstacle* spheres (``obstacles=(positions,
radii)``), e.g. the teeth of a toothed shear cell: columns of wall particles
standing out of the walls into the slab.  Their ``x`` and ``z`` are wrapped
into the box, ``y`` is free (an obstacle may lie partly or wholly outside the
slab).  Obstacles never move, and no free sphere overlaps an obstacle by more
than ``max_overlap`` times the *free sphere's* radius (minimum image in ``x``
and ``z``).  Obstacles are assumed not to overlap each other.

Solid fraction
--------------
::

    solid_fraction = sum_i (4/3) pi r_i**3 / (lx * lz * (y_hi - y_lo))

i.e. the total free-sphere volume divided by the volume between the two wall
planes.  With obstacles the denominator is the *free volume*::

    free_volume = lx * lz * (y_hi - y_lo) - sum_k V_k
    V_k = (4/3) pi R_k**3 - cap(h_lo,k) - cap(h_hi,k),  cap(h) = pi h**2 (3 R_k - h) / 3

where ``V_k`` is the exact part of obstacle ``k`` between ``y_lo`` and
``y_hi``: ``h_lo,k`` (``h_hi,k``) is the height of the spherical cap below
``y_lo`` (above ``y_hi``), clipped to ``[0, 2 R_k]``
(:func:`obstacle_volume_in_slab`).  ``Packing.free_volume`` reports the
denominator used (``lx * lz * (y_hi - y_lo)`` without obstacles).  The radii are drawn, in order, from
``numpy.random.default_rng(seed)`` with :meth:`SizeDistribution.sample`, and
``N`` is the prefix length whose total volume is closest to the target (times
the free volume), so the achieved fraction is within half of one sphere's
volume fraction of the target.

Method
------
A force-biased ("Jodrey-Tory" style) collective rearrangement:

1. Centres are placed uniformly at random (``x``, ``z`` in the periodic box,
   ``y`` inside the allowed band of each sphere).
2. Every sphere is given an *outer* radius ``s * r`` with the inflation
   factor ``s`` chosen so that the outer solid fraction is 0.95, far above
   random close packing.  Each iteration, every pair whose outer spheres
   overlap is pushed apart along the line of centres by half its outer
   overlap on each side (the displacements of all pairs are summed, a Jacobi
   step), ``y`` is clipped to the allowed band and ``s`` shrinks
   geometrically towards 1 (``s - 1`` decreases by 0.1 % per iteration).
   While the outer system is over-full the pushes keep stirring the spheres
   and they rearrange into a dense, disordered configuration; the slow
   contraction lets the *true* spheres become overlap free at a density
   above what a plain overlap-removal quench from random positions reaches
   (in the default shear cell, 6.25 diameters high, a quench jams between
   0.60 and 0.62; this reaches 0.62 for every seed tried and 0.625 for most,
   0.63 monodisperse).
   Obstacles are immovable: a free sphere whose outer sphere (``s * r``)
   overlaps an obstacle (radius ``R``, not inflated) is pushed by the *whole*
   outer overlap, away from the obstacle centre, in the same Jacobi step.
   Initial centres that fall inside an obstacle (``d < r + R``) are re-drawn
   from the same generator, for up to 20 rounds, before the iteration starts.
3. The iteration stops as soon as every pair overlap of the true spheres is
   below ``max_overlap`` of the smaller radius (and every free-sphere/obstacle
   overlap below ``max_overlap`` of the free radius).  ``s`` never goes below
   ``1 + max_overlap / 4``.  If it sits at that floor for a while without
   converging (a locally jammed configuration), the outer spheres are
   re-inflated and contracted again at half the rate; the total number of
   iterations is bounded by ``max_iterations``, after which a
   :class:`ValueError` is raised.

Neighbour pairs come from :class:`scipy.spatial.cKDTree` with ``boxsize``
periodic in ``x`` and ``z`` (``y`` is given a box larger than the gap plus the
cut-off, so it never wraps), kept as a Verlet list with a skin of 0.7 mean
radii and rebuilt when some sphere has moved more than half the skin.
Everything is vectorised with numpy; the pair list is sorted and forces are
accumulated with ``numpy.bincount``, so the result depends only on the inputs
and the seed (no threads, no BLAS), bit for bit.  Free-sphere/obstacle pairs
come from a second :class:`scipy.spatial.cKDTree` query (the static obstacle
tree against the free spheres, sorted by ``i * M + k``), on the same Verlet
schedule; obstacles that no inflated free sphere can reach are left out.
Without obstacles (``None`` or ``M == 0``) none of this runs and the result is
bit-identical to the generator before obstacles were added.
"""

from __future__ import annotations

import math
import numbers
import time
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["SizeDistribution", "Packing", "generate_packing", "obstacle_volume_in_slab"]

_KINDS = ("monodisperse", "uniform", "lognormal")

# Outer (inflated) solid fraction at the start of the rearrangement.
_INFLATED_FRACTION = 0.95
# Relative contraction of (s - 1) per iteration.
_CONTRACTION_RATE = 1.0e-3
# Fraction of each pair's outer overlap each partner is moved per iteration.
_STEP = 0.5
# Verlet skin, in units of the mean radius.
_SKIN = 0.7
# Iterations at the floor of s without converging before re-inflating.
_STALL_ITERATIONS = 1500
# Inflation (s - 1) to re-inflate to, as a fraction of the initial one.
_REINFLATE = 0.25
# Progress callback period (iterations).
_PROGRESS_EVERY = 100
# Largest solid fraction accepted (random close packing).
_MAX_FRACTION = 0.64
# Rounds of re-drawing initial centres that fall inside an obstacle.
_RESAMPLE_ROUNDS = 20


def _is_real(x) -> bool:
    return isinstance(x, numbers.Real) and not isinstance(x, bool)


def _check_positive(name: str, value) -> float:
    if not _is_real(value) or not math.isfinite(float(value)) or float(value) <= 0.0:
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class SizeDistribution:
    """Distribution of free-sphere radii (metres).

    ``kind``:
      * ``"monodisperse"``: every radius is ``mean_radius`` (``width`` ignored);
      * ``"uniform"``: radii uniform in ``mean_radius * (1 +- width)``,
        ``0 <= width < 1``;
      * ``"lognormal"``: ``ln r`` is normal with standard deviation ``width``
        and the median chosen so that the mean radius is ``mean_radius``
        (``median = mean_radius * exp(-width**2 / 2)``), ``width >= 0``.
    """

    kind: str = "uniform"
    mean_radius: float = 40e-6
    width: float = 0.10

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Raise ValueError naming the offending field if the distribution is invalid."""
        if self.kind not in _KINDS:
            raise ValueError(
                f"kind must be one of {', '.join(map(repr, _KINDS))}, got {self.kind!r}"
            )
        _check_positive("mean_radius", self.mean_radius)
        if self.kind == "monodisperse":
            return
        w = self.width
        if not _is_real(w) or not math.isfinite(float(w)):
            raise ValueError(f"width must be a finite number, got {w!r}")
        if self.kind == "uniform" and not (0.0 <= float(w) < 1.0):
            raise ValueError(f"width must be in [0, 1) for a uniform distribution, got {w!r}")
        if self.kind == "lognormal" and float(w) < 0.0:
            raise ValueError(f"width must be >= 0 for a lognormal distribution, got {w!r}")

    @property
    def max_radius(self) -> float:
        """Largest possible radius (``inf`` for a lognormal with ``width > 0``)."""
        if self.kind == "monodisperse":
            return float(self.mean_radius)
        if self.kind == "uniform":
            return float(self.mean_radius) * (1.0 + float(self.width))
        return float(self.mean_radius) if float(self.width) == 0.0 else math.inf

    def mean_volume(self) -> float:
        """Expected sphere volume ``E[4/3 pi r^3]``."""
        m = float(self.mean_radius)
        if self.kind == "monodisperse":
            return 4.0 / 3.0 * math.pi * m**3
        w = float(self.width)
        if self.kind == "uniform":
            # E[r^3] for r uniform in m(1 +- w) = m^3 (1 + w^2)
            return 4.0 / 3.0 * math.pi * m**3 * (1.0 + w * w)
        # lognormal: E[r^3] = exp(3 mu + 9 s^2 / 2), mu = ln m - s^2 / 2
        return 4.0 / 3.0 * math.pi * m**3 * math.exp(3.0 * w * w)

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """Draw ``n`` radii (float64 array, metres) from ``rng``."""
        self.validate()
        if not isinstance(n, numbers.Integral) or isinstance(n, bool) or n < 0:
            raise ValueError(f"n must be a non-negative integer, got {n!r}")
        m = float(self.mean_radius)
        if self.kind == "monodisperse":
            return np.full(int(n), m, dtype=np.float64)
        w = float(self.width)
        if self.kind == "uniform":
            return rng.uniform(m * (1.0 - w), m * (1.0 + w), int(n)).astype(np.float64)
        return rng.lognormal(math.log(m) - 0.5 * w * w, w, int(n)).astype(np.float64)


@dataclass(frozen=True)
class Packing:
    """A generated packing (SI units, metres)."""

    positions: np.ndarray  # (N, 3) float64, x in [0, lx), z in [0, lz)
    radii: np.ndarray  # (N,) float64
    solid_fraction: float  # achieved: sum of sphere volumes / free_volume
    # largest (r_i + r_j - d_ij) / min(r_i, r_j) over free pairs and, with obstacles,
    # (r_i + R_k - d_ik) / r_i over free-sphere/obstacle pairs; 0 if none
    max_overlap: float
    iterations: int
    seconds: float  # wall-clock time of the generation
    # lx * lz * (y_hi - y_lo) minus the obstacle volume inside the slab (always set
    # by generate_packing; the default only keeps hand-made instances working)
    free_volume: float = math.nan


def _draw_radii(
    rng: np.random.Generator, dist: SizeDistribution, volume: float, target: float
) -> np.ndarray:
    """Draw radii in order and keep the prefix whose volume is closest to target."""
    want = target * volume
    n_est = want / dist.mean_volume()
    chunk = int(math.ceil(1.25 * n_est)) + 16
    radii = np.empty(0, dtype=np.float64)
    total = 0.0
    while True:
        new = dist.sample(rng, chunk)
        radii = np.concatenate([radii, new])
        total += float(np.sum(4.0 / 3.0 * math.pi * new**3))
        if total >= want:
            break
    cum = np.cumsum(4.0 / 3.0 * math.pi * radii**3)
    k = int(np.searchsorted(cum, want))  # first prefix with volume >= want
    # candidates: k + 1 spheres (cum[k] >= want) or k spheres (cum[k-1] < want)
    n = k + 1
    if k >= 1 and abs(cum[k - 1] - want) <= abs(cum[k] - want):
        n = k
    return radii[:n].copy()


def obstacle_volume_in_slab(positions, radii, y_lo: float, y_hi: float) -> np.ndarray:
    """Volume (m^3) of each obstacle sphere that lies between the planes y_lo and y_hi.

    ``positions`` is (M, 3) (only ``y`` is used) or the (M,) array of ``y``
    centres, ``radii`` is (M,).  Exact: the sphere volume minus the spherical
    caps below ``y_lo`` and above ``y_hi``, ``cap(h) = pi h^2 (3 R - h) / 3``
    (the two caps are disjoint because ``y_lo < y_hi``).  A sphere wholly
    outside the slab contributes 0, one wholly inside ``4/3 pi R^3``.
    """
    p = np.asarray(positions, dtype=np.float64)
    y = p[:, 1] if p.ndim == 2 else p
    big_r = np.asarray(radii, dtype=np.float64)
    h_lo = np.clip(y_lo - (y - big_r), 0.0, 2.0 * big_r)  # cap below y_lo
    h_hi = np.clip((y + big_r) - y_hi, 0.0, 2.0 * big_r)  # cap above y_hi
    cap_lo = math.pi * h_lo**2 * (3.0 * big_r - h_lo) / 3.0
    cap_hi = math.pi * h_hi**2 * (3.0 * big_r - h_hi) / 3.0
    vol = 4.0 / 3.0 * math.pi * big_r**3 - cap_lo - cap_hi
    outside = (y + big_r <= y_lo) | (y - big_r >= y_hi)
    return np.where(outside, 0.0, np.maximum(vol, 0.0))


def _check_obstacles(obstacles, lx, lz):
    """Validate and copy ``obstacles``; None when there are none (M == 0)."""
    if obstacles is None:
        return None
    if isinstance(obstacles, (str, bytes)) or not hasattr(obstacles, "__len__") or len(obstacles) != 2:
        raise ValueError(
            "obstacles must be None or a pair (positions (M, 3), radii (M,)), "
            f"got {type(obstacles).__name__}"
        )
    try:
        q = np.array(obstacles[0], dtype=np.float64)
        big_r = np.array(obstacles[1], dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"obstacles must hold numeric arrays: {exc}") from None
    if q.ndim != 2 or q.shape[1] != 3:
        raise ValueError(f"obstacles positions must have shape (M, 3), got {q.shape}")
    if big_r.shape != (q.shape[0],):
        raise ValueError(
            f"obstacles radii must have shape (M,) = ({q.shape[0]},), got {big_r.shape}"
        )
    if not np.all(np.isfinite(q)):
        raise ValueError("obstacles positions must all be finite")
    if not np.all(np.isfinite(big_r)) or not np.all(big_r > 0.0):
        raise ValueError("obstacles radii must all be positive and finite")
    if q.shape[0] == 0:
        return None
    return _wrap(q, lx, lz), big_r


def _obstacle_tree(p, y_shift, lx, lz, y_box):
    """Tree with y shifted by ``y_shift`` (shared by free spheres and obstacles)."""
    q = _wrap(p.copy(), lx, lz)
    q[:, 1] -= y_shift
    return cKDTree(q, boxsize=[lx, y_box, lz])


def _obstacle_pairs(free_tree, obs_tree, cutoff):
    """(free index, obstacle index) pairs closer than cutoff, sorted (fixed order)."""
    sdm = free_tree.sparse_distance_matrix(obs_tree, cutoff, output_type="ndarray")
    if sdm.size == 0:
        e = np.empty(0, dtype=np.intp)
        return e, e.copy()
    a = np.asarray(sdm["i"], dtype=np.intp)
    b = np.asarray(sdm["j"], dtype=np.intp)
    key = a.astype(np.int64) * obs_tree.n + b
    order = np.argsort(key, kind="stable")
    return a[order], b[order]


def _obstacle_geometry(p, q, a, b, lx, lz):
    """Minimum-image vectors from free sphere a to obstacle b and their lengths."""
    d = q[b] - p[a]
    d[:, 0] -= lx * np.round(d[:, 0] / lx)
    d[:, 2] -= lz * np.round(d[:, 2] / lz)
    dist = np.sqrt((d * d).sum(axis=1))
    return d, dist


def _pair_geometry(p, i, j, lx, lz):
    """Minimum-image separation vectors j - i and their lengths."""
    d = p[j] - p[i]
    d[:, 0] -= lx * np.round(d[:, 0] / lx)
    d[:, 2] -= lz * np.round(d[:, 2] / lz)
    dist = np.sqrt((d * d).sum(axis=1))
    return d, dist


def _unit_vectors(d, dist):
    """d / dist row by row; a fixed direction (+x) for coincident centres."""
    safe = dist > 0.0
    unit = np.zeros_like(d)
    unit[:, 0] = 1.0
    unit[safe] = d[safe] / dist[safe, None]
    return unit


def _wrap(p, lx, lz):
    """Wrap x into [0, lx) and z into [0, lz) in place."""
    for k, length in ((0, lx), (2, lz)):
        c = np.mod(p[:, k], length)
        c[c >= length] -= length  # np.mod may round up to `length`
        c[c < 0.0] = 0.0
        p[:, k] = c
    return p


def _tree(p, y_lo, lx, lz, y_box):
    q = _wrap(p.copy(), lx, lz)
    q[:, 1] -= y_lo
    return cKDTree(q, boxsize=[lx, y_box, lz])


def _sorted_pairs(tree, cutoff):
    pairs = tree.query_pairs(cutoff, output_type="ndarray")
    if pairs.size == 0:
        return np.empty((0, 2), dtype=np.intp)
    pairs = np.asarray(pairs, dtype=np.intp)
    # i < j for every pair: sort by the unique key i * n + j (fixed order)
    key = pairs[:, 0].astype(np.int64) * tree.n + pairs[:, 1]
    return pairs[np.argsort(key, kind="stable")]


def _max_relative_overlap(p, r, lx, lz, y_lo, y_box):
    """Largest pair overlap / smaller radius over all pairs (fresh search)."""
    if len(r) < 2:
        return 0.0
    pairs = _sorted_pairs(_tree(p, y_lo, lx, lz, y_box), 2.0 * float(r.max()))
    if len(pairs) == 0:
        return 0.0
    i, j = pairs[:, 0], pairs[:, 1]
    _, dist = _pair_geometry(p, i, j, lx, lz)
    rel = (r[i] + r[j] - dist) / np.minimum(r[i], r[j])
    return max(0.0, float(rel.max()))


class PackingError(ValueError):
    """A packing that did not reach its overlap bound: its spheres ``n``, the largest overlap
    ``best`` it got down to and the bound ``max_overlap`` (fractions of the smaller radius)."""

    def __init__(self, message: str, n: int, best: float, max_overlap: float):
        super().__init__(message)
        self.n, self.best, self.max_overlap = n, best, max_overlap


def generate_packing(
    lx: float,
    lz: float,
    y_lo: float,
    y_hi: float,
    solid_fraction: float,
    distribution: SizeDistribution = SizeDistribution(),
    seed: int = 0,
    max_overlap: float = 1e-3,
    max_iterations: int = 20000,
    progress: Optional[Callable[[int, float], None]] = None,
    obstacles: tuple[np.ndarray, np.ndarray] | None = None,
) -> Packing:
    """Generate a random packing of free spheres in a shear-cell slab.

    Parameters (SI units):
      lx, lz: periodic lengths in x and z (each > 4 * largest radius).
      y_lo, y_hi: the wall planes (tangent to the wall particles), y_hi > y_lo.
      solid_fraction: target, 0 < solid_fraction < 0.64 (0.30-0.62 supported).
      distribution: the :class:`SizeDistribution` of radii.
      seed: seed of ``numpy.random.default_rng`` (non-negative int).
      max_overlap: largest allowed pair overlap / smaller radius of the pair.
      max_iterations: bound on the number of rearrangement iterations.
      progress: optional ``callable(iteration, max_overlap)`` called now and then.
      obstacles: optional fixed spheres ``(positions (M, 3), radii (M,))`` (the
        teeth of a toothed cell), x and z wrapped into the box, any y.  Free
        spheres end up overlapping none of them by more than ``max_overlap``
        times the free radius, and ``solid_fraction`` refers to the slab volume
        minus the obstacle volume inside the slab.  None or M == 0: no obstacles.

    Returns a :class:`Packing`.  Raises ValueError naming the parameter for bad
    input, and ValueError if no packing within ``max_overlap`` was reached in
    ``max_iterations`` iterations.
    """
    t_start = time.perf_counter()

    # ---- validation ------------------------------------------------------
    lx = _check_positive("lx", lx)
    lz = _check_positive("lz", lz)
    for name, value in (("y_lo", y_lo), ("y_hi", y_hi)):
        if not _is_real(value) or not math.isfinite(float(value)):
            raise ValueError(f"{name} must be a finite number, got {value!r}")
    y_lo, y_hi = float(y_lo), float(y_hi)
    if not y_hi > y_lo:
        raise ValueError(f"y_hi must be greater than y_lo, got y_lo={y_lo!r}, y_hi={y_hi!r}")
    if (
        not _is_real(solid_fraction)
        or not math.isfinite(float(solid_fraction))
        or not (0.0 < float(solid_fraction) < _MAX_FRACTION)
    ):
        raise ValueError(
            f"solid_fraction must be in (0, {_MAX_FRACTION}), got {solid_fraction!r}"
        )
    target = float(solid_fraction)
    if not isinstance(distribution, SizeDistribution):
        raise ValueError(
            f"distribution must be a SizeDistribution, got {type(distribution).__name__}"
        )
    distribution.validate()
    if not isinstance(seed, numbers.Integral) or isinstance(seed, bool) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    max_overlap = _check_positive("max_overlap", max_overlap)
    if (
        not isinstance(max_iterations, numbers.Integral)
        or isinstance(max_iterations, bool)
        or max_iterations < 1
    ):
        raise ValueError(f"max_iterations must be a positive integer, got {max_iterations!r}")
    max_iterations = int(max_iterations)
    if progress is not None and not callable(progress):
        raise ValueError("progress must be callable or None")
    obs = _check_obstacles(obstacles, lx, lz)

    gap = y_hi - y_lo

    def check_sizes(r_max: float, source: str) -> None:
        if 2.0 * r_max > gap:
            raise ValueError(
                f"distribution: {source} radius {r_max:.6g} m does not fit the gap "
                f"y_hi - y_lo = {gap:.6g} m (needs 2 * radius <= gap)"
            )
        if not lx > 4.0 * r_max:
            raise ValueError(
                f"lx = {lx:.6g} m must be larger than 4 * {source} radius = {4.0 * r_max:.6g} m"
            )
        if not lz > 4.0 * r_max:
            raise ValueError(
                f"lz = {lz:.6g} m must be larger than 4 * {source} radius = {4.0 * r_max:.6g} m"
            )

    if math.isfinite(distribution.max_radius):
        check_sizes(distribution.max_radius, "largest possible")

    # ---- radii and N -----------------------------------------------------
    rng = np.random.default_rng(int(seed))
    volume = lx * lz * gap
    if obs is not None:
        obstacle_volume = float(np.sum(obstacle_volume_in_slab(obs[0], obs[1], y_lo, y_hi)))
        if not obstacle_volume < volume:
            raise ValueError(
                f"obstacles fill the slab: their volume inside it, {obstacle_volume:.6g} m^3, "
                f"is not less than lx * lz * (y_hi - y_lo) = {volume:.6g} m^3"
            )
        volume = volume - obstacle_volume
    r = _draw_radii(rng, distribution, volume, target)
    check_sizes(float(r.max()), "largest drawn")
    if obs is not None and not 2.0 * (float(obs[1].max()) + float(r.max())) < min(lx, lz):
        raise ValueError(
            f"obstacles: largest obstacle radius {float(obs[1].max()):.6g} m plus largest "
            f"drawn radius {float(r.max()):.6g} m must be less than min(lx, lz) / 2"
        )
    n = len(r)
    achieved = float(np.sum(4.0 / 3.0 * math.pi * r**3)) / volume

    # ---- initial random placement -----------------------------------------
    lo = y_lo + r
    hi = y_hi - r
    p = np.empty((n, 3), dtype=np.float64)
    p[:, 0] = rng.uniform(0.0, lx, n)
    p[:, 1] = lo + rng.uniform(0.0, 1.0, n) * (hi - lo)
    p[:, 2] = rng.uniform(0.0, lz, n)
    np.clip(p[:, 1], lo, hi, out=p[:, 1])
    _wrap(p, lx, lz)

    r_max = float(r.max())
    r_mean = float(r.mean())
    s_initial = max(1.0, (_INFLATED_FRACTION / achieved) ** (1.0 / 3.0))
    s_floor = 1.0 + 0.25 * max_overlap
    skin = _SKIN * r_mean
    y_box = 2.0 * gap + 4.0 * s_initial * r_max + 2.0 * skin  # y never wraps
    rate = _CONTRACTION_RATE

    # ---- obstacles (fixed spheres) -----------------------------------------
    has_obs = False
    if obs is not None:
        # Only obstacles an (inflated) free sphere can reach take part.
        reach = (s_initial - 1.0) * r_max
        near = (obs[0][:, 1] + obs[1] > y_lo - reach) & (obs[0][:, 1] - obs[1] < y_hi + reach)
        q, big_r = obs[0][near], obs[1][near]
        has_obs = len(big_r) > 0
    if has_obs:
        big_r_max = float(big_r.max())
        o_off = big_r_max + s_initial * r_max + skin
        o_shift = y_lo - o_off  # every shifted y is in (0, gap + 2 o_off)
        o_box = 2.0 * gap + 4.0 * o_off  # larger than that plus the cut-off: never wraps
        obs_tree = _obstacle_tree(q, o_shift, lx, lz, o_box)
        # Re-draw (a few rounds) the centres that start inside an obstacle.
        for _ in range(_RESAMPLE_ROUNDS):
            oa, ob = _obstacle_pairs(
                _obstacle_tree(p, o_shift, lx, lz, o_box), obs_tree, r_max + big_r_max
            )
            if oa.size == 0:
                break
            _, o_dist = _obstacle_geometry(p, q, oa, ob, lx, lz)
            bad = np.unique(oa[o_dist < r[oa] + big_r[ob]])
            if bad.size == 0:
                break
            k = bad.size
            p[bad, 0] = rng.uniform(0.0, lx, k)
            p[bad, 1] = lo[bad] + rng.uniform(0.0, 1.0, k) * (hi[bad] - lo[bad])
            p[bad, 2] = rng.uniform(0.0, lz, k)
            np.clip(p[:, 1], lo, hi, out=p[:, 1])
            _wrap(p, lx, lz)
        oa = ob = np.empty(0, dtype=np.intp)
        o_r = o_big_r = np.empty(0)
    accept = max_overlap * (1.0 - 1e-6)  # margin for the final y nudge

    s = s_initial
    p_ref = None
    i = j = np.empty(0, dtype=np.intp)
    r_sum = r_min = np.empty(0)
    stalled = 0
    worst = best = math.inf
    iterations = 0
    converged = n < 2

    while not converged and iterations < max_iterations:
        # Verlet list: rebuild when a sphere moved more than skin / 2.
        if p_ref is None or float(((p - p_ref) ** 2).sum(axis=1).max()) > (0.5 * skin) ** 2:
            _wrap(p, lx, lz)
            pairs = _sorted_pairs(_tree(p, y_lo, lx, lz, y_box), 2.0 * s * r_max + skin)
            i, j = pairs[:, 0], pairs[:, 1]
            _, dist = _pair_geometry(p, i, j, lx, lz)
            keep = dist < s * (r[i] + r[j]) + skin
            i, j = i[keep], j[keep]
            r_sum = r[i] + r[j]
            r_min = np.minimum(r[i], r[j])
            if has_obs:
                oa, ob = _obstacle_pairs(
                    _obstacle_tree(p, o_shift, lx, lz, o_box),
                    obs_tree,
                    s * r_max + big_r_max + skin,
                )
                _, o_dist = _obstacle_geometry(p, q, oa, ob, lx, lz)
                keep = o_dist < s * r[oa] + big_r[ob] + skin
                oa, ob = oa[keep], ob[keep]
                o_r, o_big_r = r[oa], big_r[ob]
            p_ref = p.copy()

        d, dist = _pair_geometry(p, i, j, lx, lz)
        if len(dist):
            worst = max(0.0, float(((r_sum - dist) / r_min).max()))
        else:
            worst = 0.0
        if has_obs:
            o_d, o_dist = _obstacle_geometry(p, q, oa, ob, lx, lz)
            if len(o_dist):
                worst = max(worst, float(((o_r + o_big_r - o_dist) / o_r).max()))
        best = min(best, worst)
        if progress is not None and iterations % _PROGRESS_EVERY == 0:
            progress(iterations, worst)
        if worst < accept:
            converged = True
            break

        # Push apart every pair whose outer spheres overlap.
        outer = s * r_sum - dist
        m = outer > 0.0
        im, jm = i[m], j[m]
        dm = d[m]
        unit = _unit_vectors(dm, dist[m])
        push = (_STEP * outer[m])[:, None] * unit
        for k in range(3):
            p[:, k] += np.bincount(jm, weights=push[:, k], minlength=n)
            p[:, k] -= np.bincount(im, weights=push[:, k], minlength=n)
        if has_obs:
            # Obstacles do not move: the free sphere takes the whole outer overlap.
            o_outer = s * o_r + o_big_r - o_dist
            om = o_outer > 0.0
            if np.any(om):
                am = oa[om]
                o_dm = o_d[om]
                unit = _unit_vectors(o_dm, o_dist[om])
                push = o_outer[om][:, None] * unit  # unit points at the obstacle
                for k in range(3):
                    p[:, k] -= np.bincount(am, weights=push[:, k], minlength=n)
        np.clip(p[:, 1], lo, hi, out=p[:, 1])

        iterations += 1
        # Contract the outer spheres; re-inflate if stuck at the floor.
        s = max(s_floor, s - rate * (s - 1.0))
        if s <= s_floor:
            stalled += 1
            if stalled >= _STALL_ITERATIONS:
                stalled = 0
                rate *= 0.5
                s = 1.0 + _REINFLATE * (s_initial - 1.0)
                p_ref = None  # cut-off grew: rebuild the pair list

    if not converged:
        raise PackingError(
            f"could not reach max_overlap={max_overlap:g} for solid_fraction={target:g} "
            f"({n} spheres) within max_iterations={max_iterations}: the largest overlap got down to "
            f"{best:.3g} of the smaller radius only; lower solid_fraction or raise max_iterations",
            n, best, max_overlap,
        )

    # ---- output in the exact box -------------------------------------------
    _wrap(p, lx, lz)
    margin = 1e-12 * gap
    y_min = (y_lo + r) + margin
    y_max = (y_hi - r) - margin
    squeeze = y_min > y_max
    if np.any(squeeze):
        mid = 0.5 * (y_lo + y_hi)
        y_min = np.where(squeeze, mid, y_min)
        y_max = np.where(squeeze, mid, y_max)
    p[:, 1] = np.minimum(np.maximum(p[:, 1], y_min), y_max)

    final = _max_relative_overlap(p, r, lx, lz, y_lo, y_box)
    if has_obs:
        oa, ob = _obstacle_pairs(
            _obstacle_tree(p, o_shift, lx, lz, o_box), obs_tree, r_max + big_r_max
        )
        if oa.size:
            _, o_dist = _obstacle_geometry(p, q, oa, ob, lx, lz)
            final = max(final, float(((r[oa] + big_r[ob] - o_dist) / r[oa]).max()))
    if progress is not None:
        progress(iterations, final)
    return Packing(
        positions=p,
        radii=r,
        solid_fraction=achieved,
        max_overlap=final,
        iterations=iterations,
        seconds=time.perf_counter() - t_start,
        free_volume=volume,
    )
