"""The ``scaling`` bench family (rodlaw.bench.scaling): sizes, fits, chart, children.

The power-law fit is checked on synthetic rows (exact exponents must come back), the chart
on synthetic rows too; the quick sweep itself runs once (three small lattices, each in its own
process) and its rows are checked for shape and sense, never for a time.
"""

from __future__ import annotations

import math
import pickle
from pathlib import Path

import numpy as np
import pytest

from rodlaw.bench import scaling
from rodlaw.bench.core import COLUMNS
from rodlaw.lattice import Lattice


def _synthetic(springs: list[int], p: float = 1.25, q: float = 0.9) -> list[dict]:
    return [{"family": "scaling", "method": "newton banded", "status": "ok", "springs": n,
             "seconds_median": 3e-6 * n**p, "seconds_min": 2.5e-6 * n**p,
             "seconds_max": 4e-6 * n**p, "peak_mb": 0.01 * n**q} for n in springs]


def test_fit_exponent_recovers_a_power_law() -> None:
    rows = _synthetic([1_000, 3_000, 10_000, 100_000])
    fit = scaling.fit_exponent(rows)
    assert fit["time_exponent"] == pytest.approx(1.25, abs=1e-12)
    assert fit["time_prefactor"] == pytest.approx(3e-6, rel=1e-9)
    assert fit["memory_exponent"] == pytest.approx(0.9, abs=1e-12)
    assert fit["memory_prefactor"] == pytest.approx(0.01, rel=1e-9)
    assert fit["time_points"] == fit["memory_points"] == 4


def test_fit_exponent_ignores_unusable_rows() -> None:
    rows = _synthetic([1_000, 10_000, 100_000])
    rows += [{"status": "skipped", "springs": 1_000_000, "note": "budget"},
             {"status": "failed", "springs": 300_000, "seconds_median": 1e9, "peak_mb": 1e9},
             {"status": "ok", "springs": 500_000, "seconds_median": 3e-6 * 500_000**1.25,
              "peak_mb": 0.0}]
    fit = scaling.fit_exponent(rows)
    assert fit["time_exponent"] == pytest.approx(1.25, abs=1e-12)
    assert fit["time_points"] == 4  # the ok row at 500,000 springs counts for the time
    assert fit["memory_points"] == 3  # ... but not for memory (0 MB is no measurement)
    small = scaling.fit_exponent(rows, min_springs=10_000)
    assert small["time_points"] == 3
    one = scaling.fit_exponent(_synthetic([1_000]))
    assert math.isnan(one["time_exponent"]) and math.isnan(one["memory_exponent"])


def test_fit_exponent_is_least_squares() -> None:
    rows = _synthetic([1_000, 10_000, 100_000], p=1.0)
    rows[1]["seconds_median"] *= 10.0  # one decade too slow in the middle
    fit = scaling.fit_exponent(rows)
    n = np.log([1_000, 10_000, 100_000])
    t = np.log([r["seconds_median"] for r in rows])
    assert fit["time_exponent"] == pytest.approx(np.polyfit(n, t, 1)[0], abs=1e-12)
    assert fit["time_exponent"] == pytest.approx(1.0, abs=1e-12)  # symmetric outlier


def test_estimate_extrapolates_with_the_fitted_exponent() -> None:
    measured = [{"springs": 1_000, "seconds_median": 0.01},
                {"springs": 10_000, "seconds_median": 0.01 * 10**1.5}]
    est, how = scaling._estimate(measured, 100_000)
    assert est == pytest.approx(0.01 * 10**3, rel=1e-9) and "1.50" in how
    est, how = scaling._estimate(measured[:1], 4_000)  # one size: linear
    assert est == pytest.approx(0.04) and "linear" in how
    assert scaling._estimate([], 4_000) == (None, "")


def test_cells_for_and_bend_force() -> None:
    for target in (1_000, 10_000, 100_000):
        cells = scaling.cells_for(target, (8, 8))
        n = Lattice.cantilever(cells, (8, 8)).n_springs
        per_cell = Lattice.cantilever(2, (8, 8)).n_springs - Lattice.cantilever(1, (8, 8)).n_springs
        assert abs(n - target) <= per_cell / 2
    assert scaling.cells_for(10, (2, 2)) == 1
    assert scaling.bend_force(20, (8, 8), 0.05, ei=700.0) == pytest.approx(3 * 0.05 * 700 / 400)


def test_chart_is_written_atomically(tmp_path: Path) -> None:
    rows = _synthetic([1_000, 3_000, 10_000, 30_000])
    rows.append({"family": "scaling", "status": "skipped", "springs": 1_000_000,
                 "value": "1,000,000", "note": "budget"})
    out = scaling.chart(rows, tmp_path / "scaling.png")
    assert out == tmp_path / "scaling.png" and out.stat().st_size > 10_000
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scaling.png"]  # no temporary left
    with pytest.raises(ValueError, match="use a"):
        scaling.chart(rows, tmp_path / "scaling.txt")
    with pytest.raises(ValueError, match="no scaling row"):
        scaling.chart([{"status": "skipped", "springs": 10}], tmp_path / "empty.png")


def test_child_failure_is_an_error() -> None:
    with pytest.raises(RuntimeError, match="exited with"):
        scaling.run_child("rodlaw.bench.scaling:no_such_function", {}, timeout=60)


def test_memory_helpers() -> None:
    assert isinstance(scaling.reset_peak_rss(), bool)
    assert scaling.max_rss_mb() > 1.0


def test_quick_sweep_rows() -> None:
    (task,) = scaling.tasks(True)
    assert pickle.loads(pickle.dumps(task)).name == task.name
    # the quick task's own 8 s budget skips sizes on a loaded machine (a measured outcome, not
    # a failure); the rows' contents are checked here with a budget no load can exhaust
    spec = dict(task.kwargs)
    rows = scaling._scaling_sweep(600.0, spec["springs"], spec["section"], spec["bend"], 1)
    assert len(rows) == len(scaling.QUICK_SPRINGS)
    for r, target in zip(rows, scaling.QUICK_SPRINGS, strict=True):
        assert set(r) <= set(COLUMNS)
        assert r["family"] == "scaling" and r["status"] == "ok", r
        assert r["knob"] == "springs" and r["value"] == f"{target:,}"
        assert abs(r["springs"] - target) < 500
        assert 0 < r["seconds_min"] <= r["seconds_median"] <= r["seconds_max"]
        assert r["peak_mb"] > 0 and "iterations" in r["note"]
    # memory grows with the lattice (the band factor is linear in the cells)
    mem = [r["peak_mb"] for r in rows]
    assert mem[-1] > mem[0]
    assert scaling.fit_exponent(rows)["memory_exponent"] > 0.5


def test_a_spent_budget_skips_every_size() -> None:
    rows = scaling._scaling_sweep(0.0, [1_000, 3_000], (2, 2), 0.05, 1)
    assert [r["status"] for r in rows] == ["skipped", "skipped"]
    assert all("budget" in r["note"] for r in rows)
