"""The reproduction of the paper's figures: trends judged with error bars (each judgement able
to say no), and `powderdamp reproduce` end to end on the fast figure."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from powderdamp.reproduce import FIGURES, judge, names
from powderdamp import ParameterError

ROOT = Path(__file__).resolve().parents[1]


def test_an_increase_is_shown_only_when_the_slope_exceeds_twice_its_error():
    x = np.array([0.35, 0.45, 0.55])
    assert judge("increasing", x, [1.0, 2.0, 3.0], [0.1, 0.1, 0.1]).shown
    assert not judge("increasing", x, [1.0, 1.1, 1.2], [0.3, 0.3, 0.3]).shown, "within the error bars"
    assert not judge("increasing", x, [3.0, 2.0, 1.0], [0.1, 0.1, 0.1]).shown
    # Scatter beyond the error bars widens the slope's error (Birge ratio): no false claim.
    assert not judge("increasing", np.arange(6.0), [1, 5, 0.5, 6, 1, 6.5], [0.01] * 6).shown
    assert judge("increasing", x, [1e-3, 1e-1, 10.0], [1e-4, 1e-2, 1.0], log_y=True).shown
    assert judge("increasing", x, [1.0, 2.0, 3.0], [0, 0, 0]).shown and not judge("increasing", x, [1.0, 3.0, 2.0], [0, 0, 0]).shown


def test_a_maximum_must_be_inside_the_range_and_above_both_ends():
    x = [0.032, 0.1, 0.32, 1.0, 3.2]
    assert judge("maximum", x, [1, 2, 4, 2, 1], [0.2] * 5).shown
    assert not judge("maximum", x, [1, 2, 3, 4, 5], [0.2] * 5).shown, "at the end"
    assert not judge("maximum", x, [1, 2, 1.5, 1.3, 1.2], [0.5] * 5).shown, "not clear of the ends"
    assert judge("above_first", [0, 2, 4], [1, 2, 3], [0.1] * 3).shown
    assert not judge("above_first", [0, 2, 4], [1, 2, 1.1], [0.1] * 3).shown
    assert judge("positive", [0], [1.0], [0.3]).shown and not judge("positive", [0], [1.0], [0.6]).shown


def test_figures_are_named_or_refused():
    assert names(["all"]) == list(FIGURES) and names(["fig9", "fig1"]) == ["fig1", "fig9"]
    with pytest.raises(ParameterError, match="fig2"):
        names(["fig2"])


def test_reproduce_fig1_writes_the_report_with_its_verdict(tmp_path):
    r = subprocess.run([sys.executable, "-m", "powderdamp", "reproduce", "fig1", "--workers", "2", "--out", str(tmp_path), "--json"],
                       capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert r.returncode == 0, r.stderr
    fig = json.loads(r.stdout)["figures"]["fig1"]
    assert fig["shown"], fig["statistic"]
    assert fig["x"] == sorted(fig["x"]) and len(fig["x"]) >= 2, "the rebounds"
    text = (tmp_path / "REPRODUCTION.md").read_text()
    assert "## fig1" in text and "shown" in text and "(fig1.png)" in text
    assert (tmp_path / "fig1.png").stat().st_size > 1000 and (tmp_path / "fig1_dissipated_total.png").exists()
    assert json.loads((tmp_path / "reproduction.json").read_text())["figures"]["fig1"]["shown"]


def test_fig9_is_shown_only_where_the_loop_area_is_the_ledgers_dissipation(tmp_path):
    """Fig. 9 claims the loop's area is the energy dissipated per cycle: a positive energy alone
    (what was judged, as for Fig. 8) cannot fail where the two disagree."""
    from types import SimpleNamespace

    from powderdamp.reproduce import FIGURES, _figure, load_figure

    fig = FIGURES["fig9"]
    s = load_figure(fig, quick=True)
    point = next(p for p in s.points if p.values["powder.solid_fraction"] == 0.5)

    def verdict(overall):
        row = {"status": "done", "name": point.name, "powder.solid_fraction": 0.5, "energy_per_cycle_mean": 1e-8,
               "energy_per_cycle_stderr": 1e-9, "loop_area_vs_ledger_overall": overall}
        run = SimpleNamespace(rows=[row], counts={"points": 1, "failed": 0})
        return _figure(tmp_path, fig, s, run)

    assert verdict(-0.085)["shown"] and "-8.5 %" in verdict(-0.085)["statistic"]
    assert not verdict(0.3)["shown"]
    assert not verdict(None)["shown"]  # a point without the check (an older run's result.json)


def test_a_shear_figure_is_judged_on_its_steady_points_only(tmp_path):
    """A point without a steady window reports its second half's mean, not the steady stress
    the paper plots: it counted for the claim (the quick Fig. 4 was "shown" with three of its
    five points not steady)."""
    from types import SimpleNamespace

    from powderdamp.reproduce import _figure, load_figure

    fig = FIGURES["fig3"]
    s = load_figure(fig, quick=True)
    by_x = {p.values["powder.solid_fraction"]: p.name for p in s.points}

    def verdict(steady):
        rows = [{"status": "done", "name": by_x[x], "powder.solid_fraction": x, "shear_stress_mean": tau,
                 "shear_stress_stderr": 0.02 * tau, "steady": ok}
                for x, tau, ok in zip((0.35, 0.4, 0.45), (1e3, 2e3, 4e3), steady)]
        return _figure(tmp_path, fig, s, SimpleNamespace(rows=rows, counts={"points": 3, "failed": 0}))

    assert verdict([True, True, True])["shown"]
    two = verdict([True, False, True])
    assert two["shown"] and two["x"] == [0.35, 0.45] and "left out: powder.solid_fraction = 0.4" in two["statistic"]
    assert not verdict([False, True, False])["shown"]  # one steady point: no trend to judge
