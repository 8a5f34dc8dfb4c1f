"""The ``study`` bench family: the tasks, the rows, and results that can fail (fewer measured
stations give fewer samples, strong noise a worse validation, a failed realization is named,
a spent budget gives skipped rows). No time is asserted."""

from __future__ import annotations

import math
import pickle
from typing import Any

import pytest

from rodlaw.bench import study as bench
from rodlaw.bench.core import COLUMNS, Task


def check_row(r: dict[str, Any]) -> None:
    assert set(r) <= set(COLUMNS), set(r) - set(COLUMNS)
    assert r["family"] == "study" and r["knob"] == "stations"
    assert r["case"].startswith("noise ")
    if r["status"] == "skipped":
        assert r["note"]
        return
    assert 0 < r["seconds_min"] <= r["seconds_median"] <= r["seconds_max"]
    assert r["status"] == "ok" and math.isfinite(r["error"]) and r["error"] > 0
    assert r["error_measure"] and r["reference"]


@pytest.fixture(scope="module")
def clean() -> list[dict[str, Any]]:
    return bench.sweep_study(30.0, noise=0.0, stations=(31, 6), estimators=("polynomial",),
                             seeds=(0,), repeats=1)


def test_quick_tasks() -> None:
    tasks = bench.tasks(quick=True)
    assert all(isinstance(t, Task) and t.family == "study" for t in tasks)
    assert [t.kwargs["noise"] for t in tasks] == [0.0, 1e-2]
    assert all(t.kwargs["stations"] == (31, 6) for t in tasks)
    assert pickle.loads(pickle.dumps(tasks)) == tasks
    full = bench.tasks(quick=False)
    assert full[0].kwargs["stations"] == (31, 16, 11, 7, 6) and len(full[0].kwargs["seeds"]) > 1


def test_rows_and_samples(clean: list[dict[str, Any]]) -> None:
    assert [(r["method"], r["case"], r["value"]) for r in clean] == [
        ("polynomial", "noise 0", "31"), ("polynomial", "noise 0", "6")]
    for r in clean:
        check_row(r)
        assert r["error"] < 2e-3  # the paper's target: 0.2% of L
        assert "steps (s): lattice" in r["note"]
    assert "31 samples" in clean[0]["note"] and "6 samples" in clean[1]["note"]


def test_strong_noise_worsens_the_validation(clean: list[dict[str, Any]]) -> None:
    noisy = bench.sweep_study(30.0, noise=0.1, stations=(31,), estimators=("polynomial",),
                              seeds=(0,), repeats=1)
    check_row(noisy[0])
    assert noisy[0]["case"] == "noise 1e-1"
    assert noisy[0]["error"] > 3 * clean[0]["error"]


def test_failed_realization_is_named(monkeypatch: pytest.MonkeyPatch) -> None:
    real = bench._validation_error

    def fail_seed_1(state: dict[str, Any], estimator: str) -> tuple[float | None, str]:
        if state["scene"].measurement.seed == 1:
            return None, "boom"
        return real(state, estimator)

    monkeypatch.setattr(bench, "_validation_error", fail_seed_1)
    rows = bench.sweep_study(30.0, noise=1e-3, stations=(6,), estimators=("polynomial",),
                             seeds=(0, 1, 2), repeats=1)
    check_row(rows[0])
    assert "median of 2 noise realization(s) of seeds 0, 1, 2" in rows[0]["note"]
    assert "seed 1: the prediction failed: boom" in rows[0]["note"]
    monkeypatch.setattr(bench, "_validation_error", lambda state, estimator: (None, "boom"))
    rows = bench.sweep_study(30.0, noise=0.0, stations=(6,), estimators=("polynomial",),
                             seeds=(0,), repeats=1)
    assert rows[0]["status"] == "failed" and "boom" in rows[0]["note"]


def test_spent_budget_gives_skipped_rows() -> None:
    rows = bench.sweep_study(0.0, noise=0.0, stations=(31, 6),
                             estimators=("polynomial", "spline"), seeds=(0,), repeats=1)
    assert len(rows) == 4 and all(r["status"] == "skipped" for r in rows)
    for r in rows:
        check_row(r)
        assert "time budget of 0 s" in r["note"]
