"""The ``stability`` bench family: the map's rows, its CSV and PNG, and the missing variants.

Nothing here asserts a time (the machines are shared).
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any

import pytest

import rodlaw.estimators
from rodlaw.bench import BENCHES, bench_tasks
from rodlaw.bench import stability as st
from rodlaw.bench.core import COLUMNS, run_task
from rodlaw.bench.report import write_report


@pytest.fixture(scope="module")
def rows() -> list[dict[str, Any]]:
    """The quick sweep's polynomial rows (every curvature method), plus the variants."""
    out: list[dict[str, Any]] = []
    for task in st.tasks(True):
        if task.kwargs["estimator"] == "output-error":  # slow; its rows are checked by
            continue                                    # test_bench_quick
        out += run_task(task)
    return out


def _errors(rows: list[dict[str, Any]], method: str, validation: bool = False
            ) -> dict[float, float]:
    return {float(r["value"]): r["error"] for r in rows
            if r["method"] == method and r["knob"] == "noise" and r["status"] == "ok"
            and r["case"].endswith("(validation)") == validation}


def test_registered() -> None:
    assert "stability" in BENCHES
    fams = {t.family for t in bench_tasks(["all"], quick=True)}
    assert "stability" in fams


def test_rows_are_valid(rows: list[dict[str, Any]]) -> None:
    assert rows
    for r in rows:
        assert set(r) <= set(COLUMNS), r
        assert r["family"] == "stability"
        assert r["status"] in ("ok", "skipped", "failed"), r
        if r["status"] != "ok":
            assert r["note"], r
            continue
        assert r["knob"] == "noise" and r["case"].startswith(f"noise {r['value']} h"), r
        assert 0 < r["seconds_min"] <= r["seconds_median"] <= r["seconds_max"], r
        assert math.isfinite(r["error"]) and r["error"] >= 0, r
        assert r["error_measure"] and r["reference"], r
    methods = {r["method"] for r in rows}
    for c in st.CURVATURES[True]:
        assert f"{c} + polynomial" in methods
    keys = [(r["method"], r["case"], r["knob"], r["value"]) for r in rows]
    assert len(keys) == len(set(keys))  # a row's identity is unique


def test_noise_free_law_error_is_small(rows: list[dict[str, Any]]) -> None:
    law = _errors(rows, "tikhonov + polynomial")
    assert law[0.0] < 1e-2  # EI(0) within 1% of the lattice's EI_interior
    assert _errors(rows, "tikhonov + polynomial", validation=True)[0.0] < 2e-3


def test_fd_errors_grow_with_noise(rows: list[dict[str, Any]]) -> None:
    for validation in (False, True):
        err = _errors(rows, "fd + polynomial", validation)
        levels = sorted(err)
        assert levels == list(st.NOISES[True])
        values = [err[nz] for nz in levels]
        assert values == sorted(values) and values[-1] > 10 * values[0], err


def test_map_csv_png_and_summary(rows: list[dict[str, Any]], tmp_path: Path) -> None:
    result = write_report(rows, tmp_path, quick=True, comparison=None, seconds=1.0)
    png, table = tmp_path / "stability.png", tmp_path / "stability.csv"
    assert png in result.charts and png.stat().st_size > 10_000
    with table.open(newline="") as fh:
        lines = list(csv.DictReader(fh))
    assert list(lines[0]) == ["method", "noise", "law_error", "validation_error", "law_status",
                              "validation_status"]
    here = [x for x in lines if x["method"] == "tikhonov + polynomial"]
    assert [float(x["noise"]) for x in here] == list(st.NOISES[True])
    assert float(here[0]["law_error"]) == pytest.approx(_errors(rows, here[0]["method"])[0.0])
    text = result.summary.read_text()
    assert "## stability" in text and "| tikhonov + polynomial |" in text


def test_chart_marks_failed_and_skipped_cells(rows: list[dict[str, Any]], tmp_path: Path
                                              ) -> None:
    bad = [dict(r) for r in rows if r["method"] == "fd + polynomial"]
    for r in bad:
        if r["value"] == "1e-2":
            r.update(status="failed", note="the prediction failed: test")
    extra = st.skipped(st.FAMILY, "nothing + polynomial", "", "not available yet: test")
    out = st.chart([*bad, extra], tmp_path / "map.png")
    assert out.stat().st_size > 5_000
    st.write_map_csv([*bad, extra], tmp_path / "map.csv")
    text = (tmp_path / "map.csv").read_text()
    assert "failed" in text and "nothing + polynomial,,,,skipped,skipped" in text
    with pytest.raises(ValueError, match="no stability row"):
        st.chart([], tmp_path / "empty.png")


def test_missing_variants_give_skipped_rows(monkeypatch: pytest.MonkeyPatch) -> None:
    # not callable = not there (rodlaw.estimators imports its names lazily: deleting the
    # attribute would only make the module import it again)
    monkeypatch.setattr(rodlaw.estimators, "fit_output_error", None, raising=False)
    real = rodlaw.estimators.create

    def create(name: str, /, **params: Any) -> Any:
        if "regress" in params:
            raise ValueError("got an unexpected parameter 'regress'")
        return real(name, **params)

    monkeypatch.setattr(rodlaw.estimators, "create", create)
    for estimator, curvature in (("output-error", None), ("eiv", "tikhonov")):
        out = st.sweep_method(5.0, curvature=curvature, estimator=estimator, noises=(0.0,),
                              seeds=(0,), repeats=1)
        assert len(out) == 1 and out[0]["status"] == "skipped", out
        assert "not available yet" in out[0]["note"]
    assert st.variant_missing("polynomial") is None


def test_a_failed_prediction_is_a_failed_row(monkeypatch: pytest.MonkeyPatch) -> None:
    def broken(law: Any, ei0: float) -> float:
        raise RuntimeError("shooting did not converge")

    monkeypatch.setattr(st, "predict", broken)
    out = st.sweep_method(5.0, curvature="savgol", estimator="polynomial", noises=(1e-3,),
                          seeds=(0, 1), repeats=1)
    law, val = out
    assert law["status"] == "ok" and math.isfinite(law["error"])
    assert val["status"] == "failed" and "shooting did not converge" in val["note"]
    assert "error" not in val
