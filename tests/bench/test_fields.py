"""The ``fields`` bench family and the stability map of the laws along s (rodlaw.bench.fields).

The lattices here are small (12 cells, the random two-type profile of the bench) so that each
test takes well under a few seconds; the assertions are on behaviour (rows measured, verdicts
by the stated criteria: validation <= 0.1 % of L, per-cell <= 3 %), never on round-off figures.
The boundary tests sit where a method breaks: one calibration load (the per-cell field is not
identified: the method must say so, or the map must mark the claim), high noise (the
validation criterion fails and the map says so), and a law that the forward rod cannot use
(a loud failure, never a silent number).
"""

from __future__ import annotations

import csv
import math
from typing import Any

import pytest

from rodlaw.bench import bench_tasks, fields
from rodlaw.bench.report import write_report
from rodlaw.bench.stability import (
    FIELD_CASE_PREFIX,
    field_map,
    field_summary_lines,
    is_field_row,
    map_cells,
)

CELLS = 12  # small lattices: fast, and the same profile rule as the bench's 30 cells


@pytest.fixture(scope="module")
def small() -> fields.FieldProblem:
    return fields.problem(CELLS)


def _finite_row(r: dict[str, Any]) -> None:
    assert r["status"] == "ok", r
    assert 0 < r["seconds_min"] <= r["seconds_median"] <= r["seconds_max"], r
    assert r["repeats"] >= 1
    assert math.isfinite(r["error"]) and r["error"] >= 0, r
    assert r["error_measure"] and r["reference"], r


# ----------------------------------------------------------------------------- the criteria
def test_verdicts_follow_the_stated_criteria() -> None:
    lim, cell = fields.VALIDATION_LIMIT, fields.PER_CELL_LIMIT
    cov = fields.BAND_COVERAGE
    assert fields.verdicts(cell / 2, 0.0, [], lim / 2) == ("pass", "pass")
    assert fields.verdicts(cell / 2, 0.0, [], 2 * lim)[1] == "fail"
    assert fields.verdicts(2 * cell, 0.0, [3], lim / 2)[0] == "flagged"  # cells said unknown
    assert fields.verdicts(2 * cell, cov, [], lim / 2)[0] == "flagged"  # an honest band
    assert fields.verdicts(2 * cell, cov / 2, [], lim / 2)[0] == "silent"  # claims precision
    assert fields.verdicts(None, None, [], None) == ("loud", "loud")
    assert fields.verdicts(cell / 2, 1.0, [], lim / 2, raised=True) == ("loud", "loud")
    assert fields.verdicts(cell / 2, 1.0, [], None)[1] == "loud"  # the prediction raised


def test_problem_is_the_two_type_lattice_and_cached(small: fields.FieldProblem) -> None:
    assert fields.problem(CELLS) is small  # the solves are shared by every knob setting
    assert set(small.profile.tolist()) <= set(fields.FACTORS)
    assert small.s.shape == (CELLS + 1,) and len(small.calibration) == 3
    assert all(c.shape == (CELLS + 1, 3) for c in (*small.calibration, small.val_points))
    assert [lab == "a" for lab in small.labels] == [f == fields.FACTORS[0]
                                                    for f in small.profile]
    with pytest.raises(ValueError, match="n_loads"):
        fields.measured_shapes(small, 4, 0.0)
    noisy = fields.measured_shapes(small, 1, 1e-3)[0][1]
    assert (noisy[0] == small.calibration[0][0]).all()  # the clamp stays exact
    assert 0 < abs(noisy[1:] - small.calibration[0][1:]).max() < 1e-2


# ----------------------------------------------------------------------------- the family
@pytest.mark.parametrize("method", list(fields.METHODS))
def test_quick_sweep_gives_finite_rows(method: str) -> None:
    task = next(t for t in fields.tasks(quick=True) if t.kwargs["method"] == method)
    assert task.family == fields.FAMILY
    rows = task.fn(budget_s=task.budget_s, **{**task.kwargs, "cells": CELLS})
    values = task.kwargs["values"]
    assert len(rows) == 2 * len(values) * len(task.kwargs["noises"])
    for r in rows:
        _finite_row(r)
        assert r["knob"] == task.kwargs["knob"] and "verdicts: per-cell " in r["note"]
        # both bands are reported: the method's own and the one from the shapes
        assert "own band" in r["note"] and "shapes band" in r["note"], r["note"]
    per_cell = [r for r in rows if r["case"].endswith("(per-cell EI)")]
    val = [r for r in rows if r["case"].endswith("(validation)")]
    assert len(per_cell) == len(val) == len(rows) // 2
    # both rows of a point carry the same estimation time
    for a, b in zip(per_cell, val, strict=True):
        assert a["value"] == b["value"] and a["seconds_median"] == b["seconds_median"]


def test_benches_register_the_family_and_the_map() -> None:
    assert {t.family for t in bench_tasks(["fields"], True)} == {"fields"}
    stab = bench_tasks(["stability"], True)
    names = {t.name for t in stab}
    assert {fields.map_method(m) for m in fields.METHODS} <= names
    assert all(t.family == "stability" for t in stab)


# ----------------------------------------------------------------------------- the boundary
def test_one_load_does_not_identify_the_per_cell_field(small: fields.FieldProblem) -> None:
    """A tip shear alone: q -> 0 at the free end, so the cells there are not identified. The
    free per-cell estimators say so, and none of them is reported as precise per cell."""
    one = fields.measured_shapes(small, 1, 0.0)
    for method, knob, value in (("stiffness-field", None, None),
                                ("output-error field", "penalty", 1e-5)):
        est = fields.estimate(method, small, one, 0.0, knob, value)
        assert CELLS - 1 in est.not_identified, (method, est.not_identified)
        ev = fields.evaluate(small, est, one, 0.0)
        cell, _ = fields.verdicts(ev["per_cell_error"], ev["shape_coverage"],
                                  ev["flagged_cells"], ev["validation_error"])
        assert cell != "pass", (method, ev)
    # with the pure moment added every cell is loaded: the free end is identified
    three = fields.estimate("stiffness-field", small, fields.measured_shapes(small, 3, 0.0))
    assert CELLS - 1 not in three.not_identified
    # the typed law pools the cells of each type: one load identifies it
    typed = fields.estimate("typed", small, one)
    ev = fields.evaluate(small, typed, one, 0.0)
    assert fields.verdicts(ev["per_cell_error"], ev["shape_coverage"], ev["flagged_cells"],
                           ev["validation_error"]) == ("pass", "pass")


def _given(p: fields.FieldProblem, stiffness: Any, band: Any, law_ei: Any,
           typed: bool) -> fields.FieldEstimate:
    """A fitted field given by hand: per-cell linear law ``law_ei``, centre and own band."""
    import numpy as np

    from rodlaw.rod import PiecewiseLaw

    law = PiecewiseLaw.linear(np.linspace(0.0, p.length, p.cells + 1), law_ei)
    return fields.FieldEstimate(np.asarray(stiffness, float), np.asarray(band, float), law, (),
                                (), "given", cell_types=p.labels if typed else None)


def test_the_per_cell_verdict_judges_the_shapes_band(small: fields.FieldProblem) -> None:
    """The method's own band is reported, never trusted: the verdict takes the band that the
    measured centerlines give at the fitted law (rodlaw.estimators.identifiability_from_shapes).

    - a uniform law with a zero-width own band (it covers nothing of the two-type reference)
      misses the shapes, so the shapes band is wide and covers the reference: flagged;
    - a typed law 30 % too stiff with an own band [0.5, 2] x EI (it covers the reference)
      is pinned by the shapes (one stiffness per type, identified) away from the reference:
      silent, a precision it does not have;
    - the exact typed law: pass, and its shapes band covers the reference.
    """
    import numpy as np

    shapes = fields.measured_shapes(small, 3, 0.0)
    ref = small.reference
    mean = np.full(small.cells, ref.mean())
    uniform = _given(small, mean, np.column_stack([mean, mean]), mean, typed=False)
    ev = fields.evaluate(small, uniform, shapes, 0.0)
    assert ev["shape_failure"] is None and ev["per_cell_error"] > fields.PER_CELL_LIMIT
    assert ev["coverage"] < fields.BAND_COVERAGE <= ev["shape_coverage"]
    assert fields.verdicts(ev["per_cell_error"], ev["shape_coverage"], ev["flagged_cells"],
                           ev["validation_error"])[0] == "flagged"
    # the same judged by its own band would be silent
    assert fields.verdicts(ev["per_cell_error"], ev["coverage"], [], None)[0] == "silent"

    wide = np.column_stack([0.5 * ref, 2.0 * ref])
    stiff = _given(small, 1.3 * ref, 1.3 * wide, 1.3 * ref, typed=True)
    ev = fields.evaluate(small, stiff, shapes, 0.0)
    assert ev["per_cell_error"] > fields.PER_CELL_LIMIT
    assert ev["shape_coverage"] < fields.BAND_COVERAGE <= ev["coverage"]
    assert fields.verdicts(ev["per_cell_error"], ev["shape_coverage"], ev["flagged_cells"],
                           ev["validation_error"])[0] == "silent"

    exact = _given(small, ref, wide, ref, typed=True)
    ev = fields.evaluate(small, exact, shapes, 0.0)
    assert ev["per_cell_error"] <= fields.PER_CELL_LIMIT
    assert ev["shape_coverage"] >= fields.BAND_COVERAGE
    assert fields.verdicts(ev["per_cell_error"], ev["shape_coverage"], ev["flagged_cells"],
                           ev["validation_error"]) == ("pass", "pass")


def test_a_shapes_band_that_cannot_be_computed_is_said(small: fields.FieldProblem) -> None:
    """A smooth law along s (not constant per cell) has no shapes band: the coverage is None,
    the reason kept, and the verdict does not credit the own band in its place."""
    import numpy as np

    from rodlaw.rod import LinearLaw, SeparableLaw, SplineField

    shapes = fields.measured_shapes(small, 3, 0.0)
    ref = small.reference
    ei = float(ref.mean())
    law = SeparableLaw(SplineField([0.0, 0.0, small.length, small.length], [1.0, 1.0], 1),
                       LinearLaw(ei))
    est = fields.FieldEstimate(np.full(small.cells, ei), np.column_stack([0.5 * ref, 2 * ref]),
                               law, (), (), "given")
    with pytest.raises(ValueError, match="constant along s"):
        fields.shape_band(small, est, shapes, 0.0)
    ev = fields.evaluate(small, est, shapes, 0.0)
    assert ev["shape_coverage"] is None and "constant along s" in ev["shape_failure"]
    assert ev["coverage"] == 1.0 and ev["per_cell_error"] > fields.PER_CELL_LIMIT
    assert ev["validation_error"] is not None  # the forward rod takes the law
    assert fields.verdicts(ev["per_cell_error"], ev["shape_coverage"], ev["flagged_cells"],
                           ev["validation_error"])[0] == "silent"


def test_one_load_tensor_law_fails_loudly(small: fields.FieldProblem) -> None:
    """From one load the tensor law confounds s and kappa and comes out non-monotone: its
    prediction must raise (a loud cell of the map, the reason in the note), never a number."""
    rows = fields.sweep_stability(10.0, method="tensor", noises=(), loads=(1,), contrasts=(),
                                  seeds=(0,), cells=CELLS)
    val = next(r for r in rows if r["case"].endswith("(validation)"))
    assert val["status"] == "failed" and "error" not in val
    assert "validation loud" in val["note"] and "prediction failed" in val["note"]
    # no band is linearized at a law the law check excludes: said, and not counted
    assert "shapes band not computed: the law check excludes the law" in val["note"]
    _, _, cells = field_map(rows)
    assert cells[(fields.map_method("tensor"), "loads", "1", "validation")].verdict == "loud"


def test_high_noise_fails_the_validation_criterion() -> None:
    """The typed law passes at 1e-3 h and fails at 1e-2 h on this lattice; the map says so."""
    rows = fields.sweep_stability(10.0, method="typed", noises=(1e-3, 1e-2), loads=(),
                                  contrasts=(), seeds=(0,), cells=CELLS)
    assert all(r["family"] == "stability" and is_field_row(r) for r in rows)
    _, values, cells = field_map(rows)
    assert values["noise"] == ["1e-3", "1e-2"]
    m = fields.map_method("typed")
    low, high = cells[(m, "noise", "1e-3", "validation")], cells[(m, "noise", "1e-2",
                                                                    "validation")]
    assert low.verdict == "pass" and low.error <= fields.VALIDATION_LIMIT
    assert high.verdict == "fail" and high.error > fields.VALIDATION_LIMIT
    table = "\n".join(field_summary_lines(rows))
    assert "**fail**" in table and "pass" in table


# ----------------------------------------------------------------------------- the outputs
def _synthetic() -> list[dict[str, Any]]:
    from rodlaw.bench.core import row
    from rodlaw.bench.stability import field_case

    out = []
    for dim, value, cell_v, val_v, err in (("noise", "0", "silent", "pass", 3e-4),
                                           ("noise", "1e-2", "silent", "fail", 2e-3),
                                           ("loads", "1", "flagged", "loud", None)):
        note = f"verdicts: per-cell {cell_v}, validation {val_v}; chosen: x"
        for validation in (False, True):
            e = err if validation else 0.2
            cols: dict[str, Any] = {"status": "failed" if (validation and e is None) else "ok"}
            if e is not None:
                cols.update(error=e, seconds_median=0.1, seconds_min=0.1, seconds_max=0.1,
                            repeats=1)
            out.append(row("stability", "field: m", field_case(dim, value, "c", validation),
                           knob=dim, value=value, note=note, **cols))
    return out


def test_report_writes_the_field_map(tmp_path: Any) -> None:
    rows = _synthetic()
    assert all(r["case"].startswith(FIELD_CASE_PREFIX) for r in rows)
    assert map_cells(rows)[0] == []  # the homogeneous map leaves them out
    res = write_report(rows, tmp_path, quick=True, comparison=None, seconds=1.0)
    assert (tmp_path / "stability-fields.png").stat().st_size > 10_000
    assert not (tmp_path / "stability.csv").exists()
    assert tmp_path / "stability-fields.png" in res.charts
    with open(tmp_path / "stability-fields.csv", encoding="utf-8") as fh:
        lines = list(csv.DictReader(fh))
    got = {(r["dimension"], r["value"]): (r["per_cell_verdict"], r["validation_verdict"])
           for r in lines}
    assert got == {("noise", "0"): ("silent", "pass"), ("noise", "1e-2"): ("silent", "fail"),
                   ("loads", "1"): ("flagged", "loud")}
    summary = (tmp_path / "summary.md").read_text()
    assert "stability-fields.png" in summary and "**loud**" in summary
