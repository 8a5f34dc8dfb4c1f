"""The ``nonlinear`` bench family (rodlaw.bench.nonlinear): its quick variant end to end.

The quick variant runs every built-in family on the ``stiffening``, ``softening`` and ``kink``
scenes at
:data:`~rodlaw.bench.nonlinear.QUICK_CELLS` cells (the knob sweep at noise 0 and the stability
map at noise 0 and 1e-3 h), about 6 s on 2 cores. What is asserted is what the families do
there, measured: polynomial keeps the kink's maximum (its rod reports the limit under a moment
2% past the lattice's), the stiffness field has no maximum in reach and its rod carries the
load the lattice cannot (fail), sinusoidal's law is excluded by the law check and its rod says
why it cannot solve (loud).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from rodlaw.bench import BENCHES, bench_tasks, nonlinear, run_bench
from rodlaw.bench.core import read_csv


@pytest.fixture(scope="module")
def quick(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    out = tmp_path_factory.mktemp("bench") / "nonlinear"
    result = run_bench(["nonlinear"], out=out, quick=True, baseline=None)
    return {"out": out, "result": result, "rows": read_csv(out / "bench.csv")}


def _one(rows: list[dict[str, Any]], method: str, case: str, value: str | None = None
         ) -> dict[str, Any]:
    """The one row of ``method`` and ``case`` (at knob ``value``: default its CV or the map)."""
    (r,) = [r for r in rows if r["method"] == method and r["case"] == case
            and (value is None or r["value"] == value)
            and (value is not None or r["value"] in ("CV", "0", "1.02 M*"))]
    return r


def test_registered_like_the_other_families() -> None:
    assert "nonlinear" in BENCHES
    tasks = bench_tasks(["nonlinear"], quick=True)
    assert {t.family for t in tasks} == {nonlinear.FAMILY}
    assert {t.kwargs["method"] for t in tasks} == set(nonlinear.METHODS)
    assert all(t.kwargs["cells"] == nonlinear.QUICK_CELLS for t in tasks)


def test_rows_for_every_family_and_case(quick: dict[str, Any]) -> None:
    rows = quick["rows"]
    assert rows and {r["family"] for r in rows} == {"nonlinear"}
    cases = ["stiffening (law vs curve)", "softening (law vs curve)", "kink (law vs curve)",
             "kink (limit moment)", "map: softening, noise 1e-3 h (law vs curve)",
             "map: stiffening, noise 1e-3 h (law vs curve)",
             "map: kink, noise 1e-3 h (limit moment)", nonlinear.EXTRAPOLATION_CASE]
    for method in nonlinear.METHODS:
        for case in cases:
            assert [r for r in rows if r["method"] == method and r["case"] == case], \
                (method, case)


def test_errors_finite_where_ok_and_verdicts_said(quick: dict[str, Any]) -> None:
    for r in quick["rows"]:
        assert r["status"] in ("ok", "failed"), r  # nothing skipped in the quick budget
        assert str(r["note"]).startswith("verdict: "), r  # a measured outcome, said
        if r["status"] == "ok":
            assert r["error"] is not None and math.isfinite(r["error"]) and r["error"] >= 0
            assert r["error_measure"] and r["reference"]
            assert 0 < r["seconds_min"] <= r["seconds_median"] <= r["seconds_max"]
        else:  # no number to give: the verdict says why
            assert r["error"] is None
            assert r["note"].split(";")[0] in ("verdict: fail", "verdict: loud"), r


def test_kink_extrapolation_verdicts(quick: dict[str, Any]) -> None:
    rows = quick["rows"]
    poly = _one(rows, "polynomial", nonlinear.EXTRAPOLATION_CASE)
    assert poly["status"] == "ok" and poly["note"].startswith("verdict: pass")
    assert "reports the law's limit moment" in poly["note"]
    assert poly["error"] < nonlinear.LIMIT_LIMIT  # the limit it reports is the lattice's
    # the stiffness field does not represent the kink: no maximum in reach, and its rod
    # silently carries the moment the lattice cannot
    field = _one(rows, "stiffness-field", nonlinear.EXTRAPOLATION_CASE)
    assert field["status"] == "failed" and field["note"].startswith("verdict: fail")
    assert "returned a shape" in field["note"]
    lim = _one(rows, "stiffness-field", "kink (limit moment)")
    assert lim["note"].startswith("verdict: fail") and "no limit moment in reach" in lim["note"]
    # sinusoidal's law is excluded by the law check (a maximum just beyond its data): loud
    sin = _one(rows, "sinusoidal", nonlinear.EXTRAPOLATION_CASE)
    assert sin["note"].startswith("verdict: loud") and "NotInvertibleError" in sin["note"]


def test_law_verdicts_follow_the_stated_criteria(quick: dict[str, Any]) -> None:
    rows = quick["rows"]
    for r in rows:
        if r["status"] != "ok" or r["case"] == nonlinear.EXTRAPOLATION_CASE:
            continue
        law_scored = any(n in r["case"] for n in ("stiffening", "softening"))
        bound = (nonlinear.LAW_LIMIT if r["case"].endswith("(law vs curve)") and law_scored
                 else nonlinear.LIMIT_LIMIT)
        if law_scored or r["case"].endswith("(limit moment)"):
            want = "pass" if r["error"] <= bound else "fail"
            assert r["note"].startswith(f"verdict: {want}"), r
    poly = _one(rows, "polynomial", "kink (limit moment)", "CV")
    assert poly["note"].startswith("verdict: pass")
    linear = _one(rows, "polynomial", "kink (limit moment)", "1")  # a straight line: no kink
    assert linear["status"] == "failed" and "no limit moment in reach" in linear["note"]
    assert nonlinear.law_verdict("kink", 0.0, None) == "fail"
    assert nonlinear.law_verdict("stiffening", 1e-3, None) == "pass"
    assert nonlinear.law_verdict("softening", 6e-3, None) == "fail"
    assert nonlinear.law_verdict("stiffening", 1e-3, None, raised=True) == "loud"
    assert [nonlinear.extrapolation_verdict(o) for o in ("limit", "shape", "error")] == [
        "pass", "fail", "loud"]


def test_chart_and_summary(quick: dict[str, Any]) -> None:
    out: Path = quick["out"]
    assert (out / "nonlinear.png").stat().st_size > 10_000
    assert out / "nonlinear.png" in quick["result"].charts
    text = (out / "summary.md").read_text()
    assert "## nonlinear" in text and "Knob sweep, noise 0" in text and "Stability map" in text
    assert "| polynomial |" in text and "extrapolation |" in text


def test_noise_is_drawn_as_a_scene_draws_it() -> None:
    from rodlaw.study import load_scene
    from rodlaw.study.pipeline import calibrate

    p = nonlinear.problem("stiffening", nonlinear.QUICK_CELLS)
    assert nonlinear.problem("stiffening", nonlinear.QUICK_CELLS) is p  # cached solves
    scene = load_scene("stiffening")
    scene = dataclasses.replace(
        scene, lattice=dataclasses.replace(scene.lattice, cells=nonlinear.QUICK_CELLS),
        measurement=dataclasses.replace(scene.measurement, noise=1e-3, seed=2))
    cal = calibrate(scene)
    mine = nonlinear.measured_shapes(p, 1e-3, seed=2)
    for a, b in zip(mine, cal.measured, strict=True):
        np.testing.assert_allclose(a, b.points, rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="noise"):
        nonlinear.measured_shapes(p, -1.0)
