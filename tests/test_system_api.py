"""The Python API of the engine: building, running, reading back, and bad input."""

import numpy as np
import pytest

from powderdamp import ContactModel, Domain, Material, ParameterError, System, constant_velocity, fixed


def two_spheres(**kw):
    return System([[-40.05e-6, 0, 0], [40.05e-6, 0, 0]], [40e-6, 40e-6], velocities=[[0.1, 0, 0], [-0.1, 0, 0]], **kw)


def test_run_returns_one_row_per_record_interval_and_closes_the_ledger():
    s = two_spheres(dt=1e-9)
    rec = s.run(1000, record_every=10, probes=[(0, 1)])
    assert rec["time"].shape == (100,)
    assert rec["probe_alpha"].shape == (100, 1)
    assert rec["group_force"].shape == (100, 0, 3)
    assert rec["virial"].shape == (100, 3, 3)
    assert np.isclose(rec["time"][-1], 1000 * 1e-9)
    assert s.steps == 1000
    led = s.ledger()
    assert abs(led["kinetic_identity_error"]) < 1e-9 * led["initial_kinetic"]
    assert abs(led["residual"]) < 1e-3 * led["initial_kinetic"]
    parts = led["residual_normal"] + led["residual_tangential"] + led["residual_damping"]
    assert parts + led["kinetic_identity_error"] == pytest.approx(led["residual"], rel=1e-9, abs=1e-25)
    assert rec["probe_in_contact"].max() == 1.0


def test_progress_run_gives_the_same_rows_as_a_plain_run():
    a = two_spheres().run(500, 5)
    b = two_spheres().run(500, 5, progress=True)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])


def test_group_members_follow_their_motion_and_record_the_force_on_them():
    # A free sphere resting on a fixed wall sphere below a wall sphere moving up into it.
    s = System(
        [[0, 0, 0], [0, 80.01e-6, 0], [0, 160.02e-6, 0]],
        [40e-6] * 3,
        group_index=[0, -1, 1],
        groups=[fixed(), constant_velocity([0, -0.05, 0])],
        dt=2e-9,
    )
    rec = s.run(2000, 100)
    x = s.positions()
    assert x[0, 1] == 0.0
    assert np.isclose(x[2, 1], 160.02e-6 - 0.05 * s.time)
    assert rec["group_force"].shape == (20, 2, 3)
    # The free sphere is squeezed: the bottom wall is pushed down, the top one up.
    assert rec["group_force"][-1, 0, 1] < 0 < rec["group_force"][-1, 1, 1]
    led = s.ledger()
    assert led["work_external"] > 0
    assert abs(led["kinetic_identity_error"]) < 1e-9 * led["work_external"]
    assert abs(led["residual"]) < 1e-3 * led["work_external"]


@pytest.mark.parametrize(
    "kw, name",
    [
        ({"radii": [40e-6, 0.0]}, "radius"),
        ({"radii": [40e-6, -1.0]}, "radius"),
        ({"materials": [Material.model_construct(young=-1.0)]}, "young"),
        ({"materials": [Material.model_construct(density=0.0)]}, "density"),
        ({"materials": [Material.model_construct(poisson=0.6)]}, "poisson"),
        ({"materials": [Material.model_construct(gamma_a=1.0, gamma_r=0.1)]}, "gamma_r"),
        ({"model": ContactModel.model_construct(hysteresis="sideways")}, "hysteresis"),
        ({"dt": float("inf")}, "dt"),
        ({"positions": [[0, 0, np.nan], [1e-4, 0, 0]]}, "position"),
        ({"domain": Domain(hi=(1e-4, 1, 1), periodic=(True, False, False))}, "domain"),
    ],
)
def test_bad_system_input_raises_parameter_error_naming_the_parameter(kw, name):
    args = {"positions": [[0, 0, 0], [1e-4, 0, 0]], "radii": [40e-6, 40e-6]}
    args.update(kw)
    with pytest.raises(ParameterError, match=name):
        System(args.pop("positions"), args.pop("radii"), **args)


def test_unknown_model_key_is_rejected():
    from powderdamp import _core

    with pytest.raises(ParameterError, match="unknown key"):
        _core.System(
            np.zeros((1, 3)), np.ones(1) * 1e-5, np.zeros((1, 3)), np.zeros((1, 3)),
            np.zeros(1, dtype=np.int64), np.full(1, -1, dtype=np.int64),
            [{}], [], {}, {"hysterisis": "switch"}, 1e-9, [0, 0, 0],
        )


def test_sampling_between_runs_does_not_change_the_recorded_rows():
    def walls():
        return System(
            [[0, 0, 0], [0, 80.01e-6, 0], [0, 160.02e-6, 0]], [40e-6] * 3,
            group_index=[0, -1, 1], groups=[fixed(), constant_velocity([0, -0.05, 0])],
        )
    a = walls()
    ra = a.run(1000, 100)
    b = walls()
    parts = [b.run(550, 100)]
    b.sample()
    parts.append(b.run(450, 100))
    from powderdamp.system import concat_records

    rb = concat_records(parts)
    np.testing.assert_array_equal(ra["group_force"], rb["group_force"])
    np.testing.assert_array_equal(ra["time"], rb["time"])


def test_a_run_of_zero_steps_returns_no_rows_with_or_without_progress():
    for progress in (False, True):
        rec = two_spheres().run(0, 10, progress=progress)
        assert rec["time"].shape == (0,)


@pytest.mark.parametrize("x, what", [(60e-6, "overlap by 50.000 %"), (0.0, "coincident or nested")])
def test_overlapping_or_coincident_particles_are_refused_naming_them(x, what):
    with pytest.raises(ParameterError, match=f"positions.*particles 0 and 1 .*{what}"):
        System([[0, 0, 0], [x, 0, 0]], [40e-6, 40e-6])


def test_unknown_group_and_bad_probe_are_refused_naming_them():
    with pytest.raises(ParameterError, match="group"):
        System([[0, 0, 0], [1e-4, 0, 0]], [40e-6, 40e-6], group_index=[0, 3], groups=[fixed()])
    s = System([[0, 0, 0], [1e-4, 0, 0]], [40e-6, 40e-6])
    with pytest.raises(ParameterError, match="probe"):
        s.run(10, 1, probes=[(0, 5)])


def test_a_pickled_system_continues_bit_for_bit():
    import pickle

    def pair():
        return System([[0, 0, 0], [80.5e-6, 0, 0]], [40e-6, 40e-6], velocities=[[0.1, 0.02, 0], [-0.1, 0, 0]])

    a, b = pair(), pair()
    ra = a.run(4000, 100, probes=[(0, 1)])
    b.run(2000, 100, probes=[(0, 1)])
    c = pickle.loads(pickle.dumps(b))
    rc = c.run(2000, 100, probes=[(0, 1)])
    assert np.array_equal(a.positions(), c.positions()) and np.array_equal(a.velocities(), c.velocities())
    assert a.ledger() == c.ledger()
    for k in ra:
        assert np.array_equal(ra[k][-len(rc[k]):], rc[k]), k
    with pytest.raises(ParameterError, match="checkpoint"):
        System.from_bytes(b.to_bytes()[:100])


def test_more_threads_than_cores_warn_and_at_most_as_many_do_not(monkeypatch):
    import warnings

    import powderdamp
    import powderdamp.system as system_module

    monkeypatch.setattr(system_module, "cores", lambda: 2)
    s = two_spheres()
    with pytest.warns(powderdamp.OversubscribedWarning, match="4 threads on 2 core"):
        s.set_threads(4)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        s.set_threads(2)
        s.set_threads(None)
    monkeypatch.setenv(system_module.THREADS_VARIABLE, "3")
    with pytest.warns(powderdamp.OversubscribedWarning, match="3 threads on 2 core"):
        two_spheres()
    monkeypatch.setenv(system_module.THREADS_VARIABLE, "99999999999999999999")  # a bare OverflowError
    with pytest.raises(ParameterError, match="`POWDERDAMP_THREADS` must be at most"):
        two_spheres()
    monkeypatch.setenv(system_module.THREADS_VARIABLE, "3")
    for bad in (0, -1, 2.5, True, "two"):
        with pytest.raises(ParameterError, match="threads"):
            s.set_threads(bad)
    # A warning only: the run goes on.
    with pytest.warns(powderdamp.OversubscribedWarning):
        s.set_threads(4)
    assert len(s.run(10, record_every=10)["time"]) == 1


def test_a_baseline_variable_other_than_0_or_1_is_refused_and_0_or_1_are_taken(monkeypatch):
    import powderdamp.system as system_module

    for bad in ("yes", "2", "true", "on"):
        monkeypatch.setenv(system_module.BASELINE_VARIABLE, bad)
        with pytest.raises(ParameterError, match="POWDERDAMP_BASELINE must be 0 or 1"):
            two_spheres()
    for good in ("0", " 1 ", ""):
        monkeypatch.setenv(system_module.BASELINE_VARIABLE, good)
        assert two_spheres().n_particles == 2


def test_particles_keep_their_input_indices_when_a_sheared_run_re_sorts_them():
    # 7 x 7 x 7 spheres 4 radii apart, each layer of y moving along x with its own speed (a
    # shear flow whose layers pass 80 um apart, so no pair ever interacts; a skin of 100 um
    # lists them as candidates): the layers carry the particles far from their storage
    # neighbours, the engine re-sorts them at a neighbour build, and every particle still
    # goes its own straight line in input order.
    r, n = 40e-6, 7
    spacing = 4 * r
    grid = np.array([[i, j, k] for i in range(n) for j in range(n) for k in range(n)], dtype=float)
    x0 = (grid + 0.5) * spacing
    v = np.zeros_like(x0)
    v[:, 0] = 10.0 * grid[:, 1] / n  # 0 to 8.6 m/s by layer
    box = n * spacing
    s = System(x0, np.full(len(x0), r), velocities=v, skin=100e-6,
               domain=Domain(hi=(box, box, box), periodic=(True, True, True)))
    steps = 100_000
    s.run(steps, record_every=steps)
    assert s.reorders >= 1 and s.neighbour_builds > s.reorders
    expect = x0 + v * steps * s.dt
    expect[:, 0] %= box
    np.testing.assert_allclose(s.positions(), expect, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(s.velocities(), v)


def test_the_api_refuses_what_it_cannot_read_instead_of_guessing():
    """`run(10.7)` ran 10 steps; `collide(True)` ran at 1 m/s and a numpy speed was refused;
    `with_overrides` with an unknown section raised KeyError."""
    import numpy as np

    from powderdamp import ParameterError, System
    from powderdamp.scenario import with_overrides
    from powderdamp.studies.collision import collide
    from powderdamp.studies.shear import ShearScenario

    s = System([[0.0, 0.0, 0.0], [1e-3, 0.0, 0.0]], [4e-5, 4e-5])
    with pytest.raises(ParameterError, match="`n_steps` must be a whole number, got 10.7"):
        s.run(10.7)
    s.run(np.int64(3))
    s.run(2.0)
    assert s.steps == 5
    with pytest.raises(ParameterError, match="`velocity` must be a finite speed"):
        collide(True)
    with pytest.raises(ParameterError, match="`angle` must lie"):
        collide(0.5, "10")
    assert collide(np.float64(0.5), warn=False).restitution == collide(0.5, warn=False).restitution
    with pytest.raises(ParameterError, match="`cel`: not a section of a shear scenario"):
        with_overrides(ShearScenario(), cel={"gap": 1e-3})


@pytest.mark.filterwarnings("ignore::powderdamp.TimeStepWarning")  # 1 µm spheres at 2 ns, on purpose
def test_indices_must_be_whole_and_a_spring_stable_at_the_time_step():
    """A material index of 0.9 was taken as 0 and a group index of −2 as free; a spring group
    with ω·dt ≥ 2 blew up to NaN without an error."""
    from powderdamp.system import spring

    pos, radii = [[0.0, 0.0, 0.0], [1e-5, 0.0, 0.0]], [1e-6, 1e-6]
    with pytest.raises(ParameterError, match="`material_index` must hold whole numbers"):
        System(pos, radii, material_index=[0, 0.9])
    with pytest.raises(ParameterError, match="`group_index` must be >= -1"):
        System(pos, radii, group_index=[-2, -1])
    with pytest.raises(ParameterError, match=r"`groups\[0\]`: the spring's ω·dt = 6.32"):
        System(pos, radii, groups=[spring(0, mass=1e-16, stiffness=1000.0, velocity=1.0)])
    s = System(pos, radii, groups=[spring(0, mass=1e-6, stiffness=1000.0, velocity=1.0)], material_index=[0.0, 0.0])
    s.run(10)


@pytest.mark.filterwarnings("ignore::powderdamp.TimeStepWarning")  # 1 µm spheres at 2 ns, on purpose
def test_a_damaged_state_is_refused_by_its_checksum_not_run():
    """A byte set to 0xff in a state's bytes loaded and then panicked or looped for ever in
    the JKR root-finder (a constant of the wrong sign)."""
    s = System([[0.0, 0.0, 0.0], [2e-6 - 1e-9, 0.0, 0.0]], [1e-6, 1e-6])
    s.run(10, 5)
    good = s.to_bytes()
    for at in (785 % len(good), len(good) // 2, len(good) - 1):
        bad = bytearray(good)
        bad[at] ^= 0xFF
        with pytest.raises(ParameterError, match="checkpoint"):
            System.from_bytes(bytes(bad))
    System.from_bytes(good).run(1, 1)


@pytest.mark.filterwarnings("ignore::powderdamp.TimeStepWarning")  # 1 µm spheres at 2 ns, on purpose
def test_plain_dicts_for_the_models_and_one_particle_twice_are_refused_by_name():
    pos, radii = [[0.0, 0.0, 0.0], [1e-5, 0.0, 0.0]], [1e-6, 1e-6]
    for kw, name in (({"materials": [{"young": 1e9}]}, "materials\\[0\\]"), ({"model": {}}, "model"), ({"domain": {}}, "domain")):
        with pytest.raises(ParameterError, match=f"`{name}` must be a powderdamp"):
            System(pos, radii, **kw)
    with pytest.raises(ParameterError, match="two particles"):
        System(pos, radii).pair_constants(0, 0)


def test_a_time_step_beyond_the_rayleigh_time_warns_and_the_papers_does_not():
    """At dt = 1e-6 s two 40 µm spheres pass through each other and nothing said so."""
    import warnings

    from powderdamp import TimeStepWarning
    from powderdamp.system import RAYLEIGH_FRACTION

    with pytest.warns(TimeStepWarning, match=r"smallest particle \(radius 4e-05 m, materials\[0\]\)"):
        two_spheres(dt=1e-6)
    t_r = 40e-6 * np.pi * np.sqrt(2700.0 / 25.92e9) / (0.1631 * 0.33 + 0.8766)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        two_spheres(dt=0.99 * RAYLEIGH_FRACTION * t_r)
        two_spheres(dt=1e-6, warn_time_step=False)
    with pytest.warns(TimeStepWarning):
        two_spheres(dt=1.01 * RAYLEIGH_FRACTION * t_r)


def test_a_radius_without_a_finite_mass_and_an_overflowing_box_are_refused():
    """1e-120 m gave a zero mass (an infinite inverse), 1e300 m an infinite one; a periodic
    box from -1e308 to 1e308 m has an infinite length, and every wrap was NaN."""
    for r in (1e-120, 1e300):
        with pytest.raises(ParameterError, match=r"`radius\[1\]`.*mass"):
            System([[0.0, 0.0, 0.0], [1e302, 0.0, 0.0]], [40e-6, r])
    box = Domain(lo=(-1e308, 0.0, 0.0), hi=(1e308, 1.0, 1.0), periodic=(True, False, False))
    with pytest.raises(ParameterError, match="overflows"):
        System([[0.0, 0.0, 0.0], [1e-3, 0.0, 0.0]], [40e-6, 40e-6], domain=box)


def test_counts_and_indices_out_of_range_are_refused_by_name_not_overflow():
    """Each of these raised a bare OverflowError, or took a probe (0, 1.5) as (0, 1)."""
    s = two_spheres()
    for call, name in (
        (lambda: s.run(2**70), "n_steps"),
        (lambda: s.run(1, 2**70), "record_every"),
        (lambda: s.set_threads(2**70), "threads"),
        (lambda: s.pair_constants(0, 2**70), "j"),
        (lambda: s.pair_constants(-1, 1), "i"),
        (lambda: s.run(1, 1, probes=[(0, -1)]), r"probes\[0\]\[1\]"),
        (lambda: s.run(1, 1, probes=[(0, 1.5)]), r"probes\[0\]\[1\]"),
        (lambda: s.run(1, 1, probes=[0]), r"probes\[0\]"),
        (lambda: s.sample(probes=[(1, 1)]), r"probes\[0\]"),
    ):
        with pytest.raises(ParameterError, match=f"`{name}`"):
            call()
    assert s.steps == 0
    assert s.run(1, 1, probes=[(0, 1.0)])["probe_alpha"].shape == (1, 1)


def test_a_group_that_is_not_a_motion_law_is_refused_naming_it():
    pos, radii = [[0.0, 0.0, 0.0], [1e-4, 0.0, 0.0]], [40e-6, 40e-6]
    for groups in (["fixed"], [fixed(), None]):
        with pytest.raises(ParameterError, match=rf"`groups\[{len(groups) - 1}\]` must be a motion law"):
            System(pos, radii, group_index=[0, -1], groups=groups)
    with pytest.raises(ParameterError, match="`groups` must be a list"):
        System(pos, radii, groups=fixed())


def test_a_run_of_long_bins_is_chunked_within_its_bins_to_the_same_bits(monkeypatch):
    """A chunk was at least one recorded row: a bin of 2e6 steps made an interruption wait for
    a minute. Chunks now end within a bin where a row takes longer than CHUNK_SECONDS (their
    records empty); the rows are those of the run in one piece, bit for bit."""
    import powderdamp.system as system_module

    plain = two_spheres(dt=1e-9).run(50_000, record_every=20_000, probes=[(0, 1)])
    monkeypatch.setattr(system_module, "CHUNK_SECONDS", 1e-4)
    chunks = []
    cut = two_spheres(dt=1e-9).run(50_000, record_every=20_000, probes=[(0, 1)], on_chunk=lambda r: chunks.append(len(r["time"])))
    assert len(chunks) > 5 and chunks.count(0) > 2 and sum(chunks) == 2, chunks
    assert set(cut) == set(plain)
    for k in plain:
        assert np.array_equal(cut[k], plain[k]), k


def test_a_state_saved_within_a_bin_continues_its_bin_bit_for_bit():
    """An interruption within a long bin checkpoints the open bin (its sums so far): the run
    continued from that state records the rows of the run that never stopped."""
    plain = two_spheres(dt=1e-9).run(50_000, record_every=20_000, probes=[(0, 1)])
    a = two_spheres(dt=1e-9)
    first = a.run(30_000, record_every=20_000, probes=[(0, 1)])
    b = System.from_bytes(a.to_bytes())
    rest = b.run(20_000, record_every=20_000, probes=[(0, 1)])
    for k in plain:
        assert np.array_equal(np.concatenate([first[k], rest[k]]), plain[k]), k
