"""The ``estimators`` bench family: the tasks, the rows, and accuracies that can fail (a rich
noise-free fit reproduces the known law, noise and a too-simple model do not, a law the forward
solver cannot use is a failed row, a spent budget gives skipped rows). No time is asserted."""

from __future__ import annotations

import math
import pickle
from typing import Any

import numpy as np
import pytest

from rodlaw.bench import estimators as bench
from rodlaw.bench.core import COLUMNS, Task, run_task


def by_key(rows: list[dict[str, Any]]) -> dict[tuple[str, str, str], dict[str, Any]]:
    return {(r["case"], r["knob"], r["value"]): r for r in rows}


def check_row(r: dict[str, Any]) -> None:
    assert set(r) <= set(COLUMNS), set(r) - set(COLUMNS)
    assert r["family"] == "estimators" and r["knob"] and isinstance(r["value"], str)
    if r["status"] == "skipped":
        assert r["note"]
        return
    assert 0 < r["seconds_min"] <= r["seconds_median"] <= r["seconds_max"]
    assert r["repeats"] >= 1
    if r["status"] == "ok":
        assert math.isfinite(r["error"]) and r["error"] >= 0
        assert r["error_measure"] and r["reference"]


@pytest.fixture(scope="module")
def polynomial() -> list[dict[str, Any]]:
    return bench.sweep_estimator(30.0, estimator="polynomial", param="degree", values=(1, 9),
                                 noises=(0.0, 1e-2), repeats=1)


def test_quick_tasks_are_picklable_and_cover_every_estimator() -> None:
    tasks = bench.tasks(quick=True)
    assert all(isinstance(t, Task) and t.family == "estimators" for t in tasks)
    assert sorted(t.kwargs["estimator"] for t in tasks) == sorted(bench.SWEEPS)
    assert pickle.loads(pickle.dumps(tasks)) == tasks
    full = bench.tasks(quick=False)
    assert all(len(f.kwargs["values"]) >= len(q.kwargs["values"])
               for f, q in zip(full, tasks, strict=True))


def test_rows_law_and_validation(polynomial: list[dict[str, Any]]) -> None:
    assert len(polynomial) == 2 * 3 * 2  # (law, validation) x (1, 9, CV) x 2 noise levels
    for r in polynomial:
        check_row(r)
        assert r["status"] == "ok" and r["method"] == "polynomial" and r["knob"] == "degree"
    rows = by_key(polynomial)
    assert {c for c, _, _ in rows} == {"noise 0", "noise 0 (validation)", "noise 1e-2",
                                       "noise 1e-2 (validation)"}
    # the law row and its validation row share the fit's timing
    for case in ("noise 0", "noise 1e-2"):
        for value in ("1", "9", "CV"):
            law, val = rows[case, "degree", value], rows[f"{case} (validation)", "degree", value]
            assert law["seconds_median"] == val["seconds_median"]


def test_accuracy_follows_complexity_and_noise(polynomial: list[dict[str, Any]]) -> None:
    rows = by_key(polynomial)
    exact, line = rows["noise 0", "degree", "9"], rows["noise 0", "degree", "1"]
    assert exact["error"] < 1e-5  # a degree-9 odd polynomial reproduces tanh on [0, 0.82]
    assert rows["noise 0 (validation)", "degree", "9"]["error"] < 1e-6
    assert line["error"] > 0.05  # a straight line cannot follow the softening
    assert rows["noise 0 (validation)", "degree", "1"]["error"] > 1e-3
    noisy = rows["noise 1e-2", "degree", "9"]
    assert noisy["error"] > 100 * exact["error"]  # noise 1% of the moment range
    assert rows["noise 1e-2 (validation)", "degree", "9"]["error"] > 100 * rows[
        "noise 0 (validation)", "degree", "9"]["error"]
    cv = rows["noise 1e-2", "degree", "CV"]
    assert "by CV" in cv["note"]
    assert cv["error"] < noisy["error"]  # the selection avoids the noisy rich fit


def test_unusable_law_is_a_failed_validation_row() -> None:
    # one odd sine term flattens at the end of its range: the shooting cannot carry the load
    rows = by_key(bench.sweep_estimator(30.0, estimator="sinusoidal", param="n_terms",
                                        values=(1,), noises=(0.0,), repeats=1))
    val = rows["noise 0 (validation)", "n_terms", "1"]
    assert val["status"] == "failed" and "forward solve failed" in val["note"]
    assert rows["noise 0", "n_terms", "1"]["status"] == "ok"
    check_row(val)


def test_spent_budget_gives_skipped_rows() -> None:
    rows = bench.sweep_estimator(0.0, estimator="ridge", param="alpha", values=(1e-2, 1e-6),
                                 noises=(0.0,), repeats=1)
    assert len(rows) == 6 and all(r["status"] == "skipped" for r in rows)
    assert all("time budget of 0 s" in r["note"] for r in rows)
    assert {r["value"] for r in rows} == {"0.01", "1e-06", "CV"}


def test_quick_tasks_run_clean() -> None:
    rows = [r for t in bench.tasks(quick=True) for r in run_task(t)]
    for r in rows:
        check_row(r)
    assert all(r["status"] == "ok" for r in rows), [r for r in rows if r["status"] != "ok"]
    assert {r["method"] for r in rows} == set(bench.SWEEPS)
    best = min(r["error"] for r in rows if r["case"] == "noise 0")
    assert best < 1e-6


def test_true_law_and_labels() -> None:
    law = bench.SofteningLaw(EI=2.0, k0=0.5)
    k = np.linspace(-0.8, 0.8, 9)
    assert np.allclose(law.curvature(law.moment(k)), k)
    h = 1e-6
    assert np.allclose(law.stiffness(k), (law.moment(k + h) - law.moment(k - h)) / (2 * h))
    assert law.stiffness(np.zeros(1))[0] == 2.0
    assert [bench.noise_case(x) for x in (0.0, 1e-3, 0.03, 1e-4)] == [
        "noise 0", "noise 1e-3", "noise 3e-2", "noise 1e-4"]
