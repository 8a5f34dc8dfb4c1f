"""The ``inverse`` bench family (curvature methods x rules x noise), in quick mode.

The quick tasks run once per module (about a second); the tests check the errors the rows
report, never their times.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from rodlaw.bench import inverse
from rodlaw.bench.core import COLUMNS, key, run_task

FREE, NOISY = inverse.case_name(0.0), inverse.case_name(1e-3)


@pytest.fixture(scope="module")
def rows() -> list[dict[str, Any]]:
    return [r for t in inverse.tasks(quick=True) for r in run_task(t)]


def _ok(rows: list[dict[str, Any]]) -> dict[tuple[str, str, str], dict[str, Any]]:
    return {(r["method"], r["value"], r["case"]): r for r in rows if r["status"] == "ok"}


def test_rows_have_valid_columns(rows: list[dict[str, Any]]) -> None:
    assert (FREE, NOISY) == ("noise-free", "noise 1e-3 h")
    assert {r["case"] for r in rows} == {FREE, NOISY}
    assert {r["method"] for r in rows} == set(inverse.KNOBS)
    assert len({key(r) for r in rows}) == len(rows)
    for r in rows:
        assert set(r) <= set(COLUMNS), r
        assert r["family"] == "inverse" and r["knob"] == inverse.KNOBS[r["method"]][0]
        assert r["status"] in ("ok", "skipped"), r
        if r["status"] == "skipped":
            continue
        assert 0 < r["seconds_min"] <= r["seconds_median"] <= r["seconds_max"], r
        assert math.isfinite(r["error"]) and r["error"] >= 0, r
        assert "curvature range" in r["error_measure"] and "exact curvature" in r["reference"]


def test_rules_that_need_the_noise_are_skipped_on_clean_data(rows: list[dict[str, Any]]
                                                             ) -> None:
    skipped = {(r["method"], r["value"]) for r in rows if r["status"] == "skipped"}
    assert skipped == {("tikhonov", "discrepancy"), ("spline", "discrepancy"),
                       ("kalman", "given"), ("gdm", "given")}
    for r in rows:
        if r["status"] == "skipped":
            assert r["case"] == FREE and "needs noise > 0" in r["note"]


def test_noise_free_errors_are_tiny(rows: list[dict[str, Any]]) -> None:
    ok = _ok(rows)
    # the default (REML Tikhonov) and high-order finite differences: near exact on clean data
    assert ok["tikhonov", "reml", FREE]["error"] < 1e-7  # measured 1.3e-9
    assert ok["fd", "8", FREE]["error"] < 1e-8  # measured 3.2e-10
    assert ok["fd", "4", FREE]["error"] < 1e-5  # O(h^4): measured 3.8e-7
    # every method, biased ones included (savgol's window, gdm's midpoint tangents), within
    # 0.1% of the curvature range
    for (_, _, case), r in ok.items():
        if case == FREE:
            assert r["error"] < 1e-3, r


def test_errors_grow_with_noise(rows: list[dict[str, Any]]) -> None:
    ok = _ok(rows)
    pairs = [(r, ok[m, v, NOISY]) for (m, v, c), r in ok.items() if c == FREE]
    assert len(pairs) == 14
    for clean, noisy in pairs:
        assert noisy["error"] > clean["error"], (clean, noisy)
    # noise 1e-3 h amplified by double differentiation: well above the noise-free errors of
    # the regularized methods, but they still keep it below 1% of the range
    for m in ("tikhonov", "spline"):
        assert 1e-4 < ok[m, "reml", NOISY]["error"] < 1e-2
    # finite differences amplify noise more as the order grows
    assert ok["fd", "2", NOISY]["error"] < ok["fd", "8", NOISY]["error"]


def test_given_noise_reaches_the_filter() -> None:
    data = inverse.shape("tip shear", 1e-3, 0)
    given = inverse.invert(data, "kalman", "given").planar.kappa
    estimated = inverse.invert(data, "kalman", "estimated").planar.kappa
    # the estimated noise is not the true one, so the smoothing and the answer differ
    assert not np.array_equal(given, estimated)
    assert inverse.curvature_error(given, data["kappa"]) < 1e-2


def test_noise_is_seeded_and_spares_the_clamp() -> None:
    a, b = inverse.shape("tip shear", 1e-3, 0), inverse.shape("tip shear", 1e-3, 0)
    np.testing.assert_array_equal(a["points"], b["points"])
    c = inverse.shape("tip shear", 1e-3, 1)
    assert not np.array_equal(a["points"], c["points"])
    clean = inverse.shape("tip shear", 0.0, 0)
    np.testing.assert_array_equal(a["points"][0], clean["points"][0])
    dev = (a["points"] - clean["points"])[1:]
    assert dev.std() == pytest.approx(1e-3 * inverse.SPACING, rel=0.2)
    # the exact curvature is the forward solution's: positive, largest at the clamp
    assert clean["kappa"][0] == pytest.approx(clean["kappa"].max())


def test_full_mode_draws_are_aggregated() -> None:
    out = inverse.method_sweep(10.0, method="tikhonov", values=("reml",), noises=(1e-3,),
                               seeds=2, shapes=tuple(inverse.SHAPES), repeats=1)
    (r,) = out
    assert r["status"] == "ok" and "4 draws" in r["note"] and "worst" in r["note"]
    errs = [inverse.curvature_error(inverse.invert(d, "tikhonov", "reml").planar.kappa,
                                    d["kappa"])
            for d in (inverse.shape(n, 1e-3, k) for n in inverse.SHAPES for k in range(2))]
    assert r["error"] == pytest.approx(math.sqrt(np.mean(np.square(errs))), rel=1e-12)
