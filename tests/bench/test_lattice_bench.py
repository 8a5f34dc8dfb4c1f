"""The ``lattice`` and ``peers`` bench families (rodlaw.bench.lattice).

Runs the quick tolerance sweep and a few hand-picked points of the other sweeps on the
paper's lattice (each solve takes milliseconds) and checks what the rows say: the documented
columns, positive times, errors that fall as the tolerance tightens down to round-off, dynamic
relaxation far less accurate than Newton at its loose tolerances, budget skips and failures
as rows. No assertion is about a time.
"""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

from rodlaw.bench import lattice as bench
from rodlaw.bench import opensees
from rodlaw.bench.core import COLUMNS, Task, run_task


def _check_columns(rows: list[dict]) -> None:
    for r in rows:
        assert set(r) <= set(COLUMNS), sorted(set(r) - set(COLUMNS))
        assert r["family"] in ("lattice", "peers") and r["method"] and r["status"]
        if r["status"] == "ok":
            assert 0 < r["seconds_min"] <= r["seconds_median"] <= r["seconds_max"]
            assert r["repeats"] >= 1
            assert math.isfinite(r["error"]) and r["error"] >= 0
            assert r["error_measure"] and r["reference"]


def _sweep(points: list[dict], budget_s: float = 30.0) -> list[dict]:
    return run_task(Task("lattice", "test", bench._sweep,
                         {"problem": "paper", "points": points, "repeats": 1},
                         budget_s=budget_s))


def test_tasks_are_picklable_with_unique_names() -> None:
    for quick in (True, False):
        ts = bench.tasks(quick) + bench.peer_tasks(quick)
        assert len({t.name for t in ts}) == len(ts)
        assert {t.family for t in ts} == {"lattice", "peers"}
        assert pickle.loads(pickle.dumps(ts))[0].name == ts[0].name
    # quick is the paper's lattice only; full adds the larger problems
    assert all("(paper)" in t.name for t in bench.tasks(True))
    assert any("100x8x8" in t.name for t in bench.tasks(False))


def test_quick_tolerance_sweep() -> None:
    task = next(t for t in bench.tasks(True) if t.name.startswith("newton rtol"))
    rows = run_task(task)
    _check_columns(rows)
    assert all(r["status"] == "ok" for r in rows), rows
    assert {r["case"] for r in rows} == {"30x2x2 (540 springs), tip shear 0.004"}
    assert {r["springs"] for r in rows} == {540}
    assert {r["method"] for r in rows} >= {"newton banded", "newton superlu", "newton spsolve",
                                           "newton cg (jacobi)"}
    banded = [r for r in rows if r["method"] == "newton banded"]
    assert {r["knob"] for r in banded} == {"rtol"}
    rtol = np.array([float(r["value"]) for r in banded])
    err = np.array([r["error"] for r in banded])
    assert np.all(np.diff(rtol) < 0)  # the sweep runs from loose to tight
    # the error falls (or stays) as the tolerance tightens, down to round-off
    assert np.all(np.diff(err) <= 1e-13), err
    assert err[0] > 1e-8  # rtol 0.1 stops visibly early
    assert err[-1] < 1e-12  # the tightest tolerance agrees with the reference to round-off
    # every linear solver converges to the same tip at rtol 1e-10
    tight = [r["error"] for r in rows if r["value"] == "1e-10"]
    assert len(tight) == 4 and max(tight) < 1e-12


def test_step_policies_and_relaxation() -> None:
    points = [
        bench._point("newton fixed steps", "load_steps", 3, {"load_steps": 3}),
        bench._point("newton adaptive steps", "initial", 0.5, {"adaptive": 0.5}),
        bench._point("arc-length", "initial", 0.25, {"arc": 0.25}),
        bench._point("dynamic relaxation (kinetic)", "rtol", 1e-2,
                     {"rtol": 1e-2, "relaxation": {"damping": "kinetic"}}, warmup=False),
        bench._point("dynamic relaxation, step budget", "max_iter", 200,
                     {"rtol": 1e-10, "relaxation": {"max_iter": 200}}, warmup=False),
    ]
    rows = _sweep(points)
    _check_columns(rows)
    by = {r["method"]: r for r in rows}
    assert len(by) == 5 and all(r["status"] == "ok" for r in rows), rows
    for m in ("newton fixed steps", "newton adaptive steps", "arc-length"):
        assert by[m]["error"] < 1e-12, by[m]
    assert "3 load step(s)" in by["newton fixed steps"]["note"]
    # relaxation at a loose tolerance, and stopped after 200 steps, is visibly off
    assert 1e-6 < by["dynamic relaxation (kinetic)"]["error"] < 1e-1
    stopped = by["dynamic relaxation, step budget"]
    assert stopped["error"] > by["dynamic relaxation (kinetic)"]["error"]
    assert "stopped at max_iter" in stopped["note"] and "200 relaxation steps" in stopped["note"]


def test_spent_budget_skips_and_bad_points_fail() -> None:
    pts = [bench._point("newton banded", "rtol", 1e-8, {"rtol": 1e-8})]
    rows = _sweep(pts, budget_s=0.0)
    assert [r["status"] for r in rows] == ["skipped"]
    assert "budget" in rows[0]["note"] and rows[0]["value"] == "1e-08"
    rows = _sweep([bench._point("newton nonsense", "rtol", 1e-8,
                                {"rtol": 1e-8, "solver": "nonsense"}),
                   *pts])
    assert [r["status"] for r in rows] == ["failed", "ok"]
    assert "unknown linear solver 'nonsense'" in rows[0]["note"]


def test_reference_is_converged_and_cached() -> None:
    tip = bench.reference_tip("paper")
    assert bench.reference_tip("paper") is tip
    # the paper's case 1 bends the 30-cell cantilever by well over half its length
    assert 0.5 < tip[1] / 30.0 < 0.7 and tip[0] < 0


def test_jacobi_cg_solves_an_spd_system() -> None:
    import scipy.sparse as sp

    n = 50
    a = sp.diags([-np.ones(n - 1), 2.5 * np.ones(n), -np.ones(n - 1)], [-1, 0, 1], format="csr")
    x = np.linspace(-1.0, 2.0, n)
    np.testing.assert_allclose(bench.jacobi_cg(a, a @ x), x, rtol=0, atol=1e-9)


def test_peer_estimate_follows_the_measured_power_law() -> None:
    hist = [(1_000, 0.01, 2.0), (10_000, 0.1, 2.0 * 10**1.5)]
    # OpenSees grew as N^1.5 over the two sizes: 10x more springs -> 10^1.5 x the time
    est = bench._peer_estimate(hist, 100_000, t_rodlaw=1.0)
    assert est == pytest.approx(2.0 * 10**3.0, rel=1e-9)
    # one size: the peer grows at least like rodlaw and at least linearly
    assert bench._peer_estimate(hist[:1], 2_000, t_rodlaw=0.05) == pytest.approx(10.0)
    assert bench._peer_estimate([], 2_000, t_rodlaw=0.05) is None


def test_peers_without_openseespy_is_one_skipped_row(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(opensees, "installed", lambda: False)
    (task,) = bench.peer_tasks(True)
    rows = run_task(task)
    assert len(rows) == 1
    (r,) = rows
    assert (r["family"], r["method"], r["status"]) == ("peers", "openseespy", "skipped")
    assert r["note"] == "openseespy not installed: pip install 'rodlaw-bench[peers]'"


@pytest.mark.peer
def test_peers_quick_against_openseespy() -> None:
    if not (opensees.installed() and opensees.available()):
        pytest.skip("openseespy is not installed or does not import")
    (task,) = bench.peer_tasks(True)
    rows = run_task(task)
    _check_columns(rows)
    assert [r["method"] for r in rows] == ["rodlaw", "openseespy"]
    assert all(r["status"] == "ok" for r in rows), rows
    assert rows[0]["case"] == rows[1]["case"] == "540 springs (30x2x2)"
    assert all(r["springs"] == 540 and r["peak_mb"] > 0 for r in rows)
    # both converged on the same equations: the tips agree to round-off
    assert rows[0]["error"] < 1e-12 and rows[1]["error"] < 1e-10
    assert "openseespy / rodlaw = " in rows[1]["note"]
