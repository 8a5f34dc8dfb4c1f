"""The bench's outputs from synthetic rows: error budgets, the fastest point within each, the
baseline comparison (accuracy checked, time advisory), the CSV round trip, charts, summary."""

from __future__ import annotations

from pathlib import Path

import pytest

from rodlaw.bench.core import COLUMNS, read_csv, row, skipped, write_csv_atomic
from rodlaw.bench.report import (
    ACCURACY_FLOOR,
    FAMILY_FLOORS,
    best_points,
    budgets,
    compare,
    write_report,
)


def rows() -> list[dict]:
    out = []
    for method, t0, e0 in (("fast", 1e-3, 1e-2), ("slow", 1e-2, 1e-6)):
        for i, knob in enumerate(("1e-4", "1e-8")):
            t = t0 * (1 + i)
            out.append(row("toy", method, "case A", knob="rtol", value=knob,
                           seconds_median=t, seconds_min=0.9 * t, seconds_max=1.2 * t,
                           repeats=5, error=e0 * 10.0 ** (-2 * i), error_measure="tip / L",
                           reference="closed form"))
    out.append(skipped("toy", "peer", "case A", "peer not installed"))
    return out


def test_budgets_span_the_errors() -> None:
    assert budgets(rows()) == [1e-2, 1e-4, 1e-6, 1e-8]
    assert budgets(rows(), most=2) == [1e-2, 1e-8]
    assert budgets([]) == []


def test_best_points_are_the_fastest_within_budget() -> None:
    best = {bp["budget"]: bp["row"] for bp in best_points(rows(), [1e-2, 1e-4, 1e-7, 1e-9])}
    assert best[1e-2]["method"] == "fast" and best[1e-2]["value"] == "1e-4"
    assert best[1e-4]["method"] == "fast" and best[1e-4]["value"] == "1e-8"
    assert best[1e-7]["method"] == "slow" and best[1e-7]["value"] == "1e-8"
    assert best[1e-9] is None


def test_compare_checks_accuracy_and_reports_time() -> None:
    base = rows()
    new = [dict(r) for r in base]
    new[0]["error"] *= 10  # worse
    new[3]["error"] /= 10  # better
    new[1]["error"] *= 1.2  # within the tolerance
    for r in new:
        if r.get("seconds_median"):
            r["seconds_median"] *= 2
    new.append(row("toy", "fresh", "case A", seconds_median=1.0, error=0.1))
    c = compare(new, base, floor=1e-12)  # the 1e-8 row is above this floor
    assert c["matched"] == 4
    assert [e["key"] for e in c["worse"]] == ["toy | fast | case A | rtol | 1e-4"]
    assert [e["key"] for e in c["better"]] == ["toy | slow | case A | rtol | 1e-8"]
    assert c["time_ratio_median"] == pytest.approx(2.0)
    assert c["new"] == ["toy | fresh | case A"] and c["missing"] == []


def test_compare_treats_round_off_as_equal() -> None:
    """Errors below the floor differ between CPUs and BLAS builds: never worse or better."""
    def one(error: float) -> list[dict]:
        return [row("toy", "tikhonov", "noise-free", knob="rule", value="lcurve",
                    seconds_median=1e-3, error=error, error_measure="kappa RMS / range")]

    # measured on two machines: 4.8e-9 on the one that wrote the baseline, 9.1e-9 on another
    for base, new in ((4.8e-9, 9.1e-9), (1.3e-9, 3.5e-9), (1e-15, 9e-9), (9e-9, 1e-15)):
        c = compare(one(new), one(base))
        assert c["worse"] == [] and c["better"] == [], (base, new)
    # above the floor the rule still bites, also from a baseline below the floor
    assert len(compare(one(1e-6), one(1e-9))["worse"]) == 1
    assert len(compare(one(1e-9), one(1e-6))["better"]) == 1
    assert len(compare(one(1.4e-6), one(1e-6))["worse"]) == 0
    assert len(compare(one(1.6e-6), one(1e-6))["worse"]) == 1
    assert compare(one(1e-9), one(1e-9))["floor"] == ACCURACY_FLOOR


def test_family_floor_covers_noise_free_regularization_rules() -> None:
    """Measured between two OpenBLAS kernels on one CPU: noise-free REML 1.3e-9 -> 1.5e-8,
    GCV 3.0e-7 -> 4.5e-7; both are round-off for the inverse family, not regressions."""
    def one(family: str, error: float) -> list[dict]:
        return [row(family, "tikhonov", "noise-free", knob="rule", value="reml",
                    seconds_median=1e-3, error=error, error_measure="kappa RMS / range")]

    for base, new in ((1.33e-9, 1.46e-8), (2.98e-7, 4.47e-7)):
        assert compare(one("inverse", new), one("inverse", base))["worse"] == []
    # the same change beyond the default floor counts in another family
    assert len(compare(one("other", 4.5e-7), one("other", 2.0e-7))["worse"]) == 1
    assert compare(one("inverse", 4.5e-7), one("inverse", 2.0e-7))["worse"] == []
    assert len(compare(one("inverse", 1e-4), one("inverse", 1e-9))["worse"]) == 1
    assert compare(one("inverse", 1.0), one("inverse", 1e-9),
                   family_floors={})["worse"] != []
    assert FAMILY_FLOORS["inverse"] > ACCURACY_FLOOR


def test_csv_round_trip(tmp_path: Path) -> None:
    path = write_csv_atomic(tmp_path / "b.csv", rows())
    assert path.read_text().splitlines()[0] == ",".join(COLUMNS)
    back = read_csv(path)
    assert len(back) == 5
    assert back[0]["error"] == rows()[0]["error"] and back[0]["repeats"] == 5
    assert back[4]["status"] == "skipped" and back[4]["error"] is None
    (tmp_path / "bad.csv").write_text("a,b\n1,2\n")
    with pytest.raises(ValueError, match="not a rodlaw bench CSV"):
        read_csv(tmp_path / "bad.csv")


def test_write_report(tmp_path: Path) -> None:
    res = write_report(rows(), tmp_path / "out", quick=True, comparison=compare(rows(), rows()),
                       seconds=1.5)
    assert res.csv.is_file() and res.summary.is_file()
    assert [p.name for p in res.charts] == ["toy.png"] and res.charts[0].stat().st_size > 5000
    text = res.summary.read_text()
    assert "| case A | 1e-06 | slow rtol=1e-4 |" in text
    assert "skipped: peer (case A): peer not installed" in text
    assert "4 rows matched" in text and "0 worse" in text


def test_a_row_skipped_before_any_point_names_its_knob(tmp_path: Path) -> None:
    # e.g. the PyElastica peer skipped because numba's cache was cold: a knob, no value yet
    cold = skipped("toy", "peer", "case A", "warm-up too slow", knob="elements")
    res = write_report([*rows()[:-1], cold], tmp_path / "out", quick=True, comparison=None,
                       seconds=1.0)
    assert "skipped: peer elements (case A): warm-up too slow" in res.summary.read_text()
