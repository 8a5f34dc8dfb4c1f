"""``rodlaw bench all --quick`` end to end, as a user runs it: the CSV, one chart per family,
the summary, sane numbers in every family, and no accuracy worse than the shipped baseline.

Nothing here asserts a time (the machines are shared): the quick run's wall time is measured
by the bench itself and reported in its summary.
"""

from __future__ import annotations

import io
import json
import math
from pathlib import Path
from typing import Any

import pytest

from rodlaw.bench import BENCHES, default_baseline
from rodlaw.bench.core import COLUMNS, read_csv
from rodlaw.study.cli import main

FAMILIES = ("lattice", "scaling", "peers", "rod", "inverse", "estimators", "study", "stability",
            "nonlinear")


@pytest.fixture(scope="module")
def quick(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    out = tmp_path_factory.mktemp("bench") / "quick"
    buf = io.StringIO()
    code = main(["bench", "all", "--quick", "--out", str(out), "--json", "--check"], out=buf)
    return {"code": code, "doc": json.loads(buf.getvalue()), "out": out}


def test_exit_code_and_files(quick: dict[str, Any]) -> None:
    out = quick["out"]
    assert quick["code"] == 0, quick["doc"].get("comparison")
    assert (out / "bench.csv").is_file() and (out / "summary.md").is_file()
    names = {Path(p).name for p in quick["doc"]["charts"]}
    for fam in ("lattice", "scaling", "rod", "inverse", "estimators", "study", "stability",
                "nonlinear"):
        assert f"{fam}.png" in names
        assert (out / f"{fam}.png").stat().st_size > 10_000
    assert (out / "stability.csv").is_file()


def test_csv_rows_are_sane(quick: dict[str, Any]) -> None:
    rows = read_csv(quick["out"] / "bench.csv")
    assert (quick["out"] / "bench.csv").read_text().splitlines()[0] == ",".join(COLUMNS)
    assert {r["family"] for r in rows} >= set(FAMILIES)
    # a failed cell of the stability map is a measured outcome (a method that breaks down at
    # some noise level), not a broken bench, and so is a nonlinear row with its verdict (a law
    # with no limit moment in reach, a rod that carries a load past the lattice's limit);
    # every other family must not fail
    failed = [r for r in rows if r["status"] == "failed" and r["family"] != "stability"
              and not (r["family"] == "nonlinear" and str(r["note"]).startswith("verdict: "))]
    assert not failed, failed
    for r in rows:
        assert r["status"] in ("ok", "skipped", "failed")
        if r["status"] != "ok":
            assert r["note"], r  # says why
            continue
        assert 0 < r["seconds_min"] <= r["seconds_median"] <= r["seconds_max"] < 120, r
        assert r["repeats"] >= 1
        if r["family"] != "scaling":
            assert r["error"] is not None and math.isfinite(r["error"]) and r["error"] >= 0, r
            assert r["error_measure"], r
        else:
            assert r["springs"] >= 500 and r["peak_mb"] > 0, r


def test_every_family_reaches_a_small_error(quick: dict[str, Any]) -> None:
    rows = [r for r in read_csv(quick["out"] / "bench.csv") if r["status"] == "ok"]
    best = {fam: min(r["error"] for r in rows if r["family"] == fam)
            for fam in ("lattice", "rod", "inverse", "estimators", "study", "stability")}
    assert best["lattice"] < 1e-8  # tip / L against the tightest Newton solve
    assert best["rod"] < 1e-8  # tip / L against the closed form
    assert best["inverse"] < 1e-4
    assert best["estimators"] < 1e-4
    assert best["study"] < 2e-3  # validation centerline RMS / L (the paper's target 0.2%)
    assert best["stability"] < 1e-2  # law error |EI(0)/EI_interior - 1| noise-free


def test_summary_and_baseline(quick: dict[str, Any]) -> None:
    text = (quick["out"] / "summary.md").read_text()
    for fam in FAMILIES:
        assert f"## {fam}" in text
    assert "Fastest point within each error budget" in text
    scaling = [r for r in read_csv(quick["out"] / "bench.csv") if r["family"] == "scaling"]
    if sum(r["status"] == "ok" for r in scaling) >= 2:
        assert "Fitted exponents" in text
    else:  # a loaded machine: sizes beyond the time budget are skipped, and say why
        assert all(r["status"] == "ok" or "budget" in r["note"] for r in scaling), scaling
        assert "of the budget" in text or "budget left" in text
    c = quick["doc"]["comparison"]
    assert default_baseline().is_file() and c is not None
    assert c["matched"] > 0 and c["worse"] == [], c["worse"]
    assert "## Against the baseline" in text


def test_unknown_bench_is_bad_input(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "latice"]) == 1
    err = capsys.readouterr().err
    assert "unknown bench 'latice'" in err and ", ".join([*BENCHES, "all"]) in err
