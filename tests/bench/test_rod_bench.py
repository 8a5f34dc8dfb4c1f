"""The ``rod`` bench family (forward solvers) and its PyElastica peer task, in quick mode.

The quick tasks run once per module (about a second); the tests check the accuracy the rows
report, never their times (the machines are shared).
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np
import pytest

from rodlaw.bench import elastica, rod
from rodlaw.bench.core import COLUMNS, key, run_task

LINEAR, CUBIC = rod.CASES["linear"], rod.CASES["cubic"]


@pytest.fixture(scope="module")
def rows() -> list[dict[str, Any]]:
    return [r for t in rod.tasks(quick=True) for r in run_task(t)]


def _series(rows: list[dict[str, Any]], method: str, case: str) -> list[dict[str, Any]]:
    out = [r for r in rows if r["method"] == method and r["case"] == case]
    assert out, (method, case)
    return out


def test_rows_have_valid_columns_and_unique_keys(rows: list[dict[str, Any]]) -> None:
    assert {r["case"] for r in rows} == {LINEAR, CUBIC}
    assert len({key(r) for r in rows}) == len(rows)
    for r in rows:
        assert set(r) <= set(COLUMNS), r
        assert r["family"] == "rod" and r["status"] == "ok", r
        assert 0 < r["seconds_min"] <= r["seconds_median"] <= r["seconds_max"], r
        assert r["repeats"] >= 1 and isinstance(r["value"], str)
        assert math.isfinite(r["error"]) and r["error"] >= 0, r
        assert r["error_measure"] == "tip |dr| / L" and r["reference"], r
    methods = {r["method"] for r in rows}
    assert methods == set(rod.SERIES)


def test_closed_form_row_is_at_round_off(rows: list[dict[str, Any]]) -> None:
    (r,) = _series(rows, "elastica closed form", LINEAR)
    # elastica_shape (the solver's path) against elastica_tip: the same elliptic integrals
    assert r["error"] < 1e-14
    assert "closed-form" in r["reference"]


@pytest.mark.parametrize("case", [LINEAR, CUBIC])
@pytest.mark.parametrize("method", ["shooting planar", "shooting 3-D", "collocation"])
def test_error_falls_with_the_knob(rows: list[dict[str, Any]], method: str, case: str) -> None:
    pts = _series(rows, method, case)
    values = [float(r["value"]) for r in pts]
    assert values == sorted(values, reverse=True)  # loosest first
    errors = [r["error"] for r in pts]
    # each tighter setting is at least as accurate, up to a factor 2 of round-off noise
    assert all(b <= 2 * a for a, b in itertools.pairwise(errors)), errors
    assert errors[-1] < 1e-3 * errors[0], errors
    # the tightest setting is accurate to well below 1e-8 L (measured 1e-14 .. 2e-13)
    assert errors[-1] < 1e-10, errors


def test_loose_shooting_error_is_of_the_order_of_rtol(rows: list[dict[str, Any]]) -> None:
    # a sweep that ignored its knob (e.g. rtol not passed on) would be flat
    r = _series(rows, "shooting planar", LINEAR)[0]
    assert r["value"] == "1e-4"
    assert 1e-7 < r["error"] < 1e-3


def test_planar_and_3d_solvers_agree_on_the_planar_problem() -> None:
    for case in ("linear", "cubic"):
        _, planar = rod._solve(case, "shooting planar", 1e-12)
        sol3, spatial = rod._solve(case, "shooting 3-D", 1e-12)
        assert sol3.positions.shape == (101, 3)
        # the 3-D solver really ran in 3-D and stayed in the plane of the load
        assert abs(spatial[2]) < 1e-12 * rod.LENGTH
        assert np.linalg.norm(planar - spatial) / rod.LENGTH < 1e-10
        assert spatial[1] > 0.5 * rod.LENGTH  # bent the right way: 0.59 L


def test_cubic_references_agree_with_each_other() -> None:
    shoot, _ = rod.reference("cubic", "collocation")
    coll, text = rod.reference("cubic", "shooting planar")
    assert "collocation" in text
    assert np.linalg.norm(shoot - coll) / rod.LENGTH < 1e-11
    # and the cubic law stiffens: less deflection than the linear law under the same load
    lin, _ = rod.reference("linear", "shooting planar")
    assert coll[1] < lin[1] - 1e-3 * rod.LENGTH


def test_cubic_law_inverse_is_exact() -> None:
    law = rod.CubicLaw()
    k = np.linspace(-0.3, 0.3, 41)
    np.testing.assert_allclose(law.curvature(law.moment(k)), k, rtol=0, atol=1e-15)


def test_spent_budget_skips_points_saying_why() -> None:
    out = rod.series(0.0, case="linear", method="shooting planar", values=(1e-4, 1e-8))
    assert [r["status"] for r in out] == ["skipped", "skipped"]
    assert all("budget" in r["note"] and r["knob"] == "rtol" for r in out)


def test_peer_without_pyelastica_is_one_skipped_row(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(elastica, "available", lambda: False)
    (task,) = rod.peer_tasks(quick=True)
    assert task.family == "peers"
    (r,) = run_task(task)
    assert r["status"] == "skipped" and r["method"] == "pyelastica"
    assert "pip install 'rodlaw-bench[peers]'" in r["note"]


@pytest.mark.peer
def test_peer_quick_rows() -> None:
    pytest.importorskip("elastica", exc_type=ImportError)
    (task,) = rod.peer_tasks(quick=True)
    out = run_task(task)
    by = {(r["method"], r.get("value")): r for r in out}
    peer = by.get(("pyelastica", "100"))
    assert peer is not None, out
    if peer["status"] == "skipped":  # a cold numba cache: the quick run says so
        assert "numba" in peer["note"]
        return
    # first-order clamp error ~0.67 / 100 L, within the 1e-2 L target it stopped at
    assert 2e-3 < peer["error"] < rod.PEER_TOL
    assert "rodlaw's shooting" in peer["note"] and "1e-3 L is not attempted" in peer["note"]
    ours = [r for r in out if r["method"] == "rodlaw"]
    assert len(ours) == 2 and all(r["error"] < rod.PEER_TOL for r in ours)
    assert any(r["value"] == "1e-10" and r["error"] < 1e-8 for r in ours)
    (closed,) = [r for r in out if r["method"] == "rodlaw closed form"]
    assert closed["error"] < 1e-14
    assert all(r["case"] == LINEAR and r["family"] == "peers" for r in out)
