"""Every candidate in the selection (issue 15, item 6): a scene's default list holds the laws
along s, and the output-error law is scored by leave-one-load-out shape error beside the
sample-based estimators (three or more loads) or excluded with the reason (fewer).

Small homogeneous 10-cell scenes; the output-error fold is recomputed independently.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from rodlaw.estimators import SCENE_CANDIDATES, fit_output_error, fit_output_error_field
from rodlaw.estimators.service import SHAPE_RULE, SHARED_CV_RULE
from rodlaw.rod import Rod, solve_forward
from rodlaw.study import Scene
from rodlaw.study.pipeline import (
    OUTPUT_ERROR,
    OUTPUT_ERROR_FIELD,
    ROD_ATOL,
    ROD_RTOL,
    compute_study,
)
from rodlaw.study.report_md import render_report
from rodlaw.study.scene import SceneError
from rodlaw.viz import centerline_error

CALIBRATION = [{"force": [0.0, 0.012, 0.0]},
               {"force": [0.0, 0.0, 0.0], "moment": [0.0, 0.0, 0.05]},
               {"force": [-0.003, 0.006, 0.0], "moment": [0.0, 0.0, -0.03]}]


def scene(calibration: list[dict[str, Any]], field: str = "auto", **lattice: Any) -> Scene:
    return Scene.from_dict({
        "name": "candidates",
        "lattice": {"cells": 10, **lattice},
        "calibration": calibration,
        "validation": [{"force": [-0.003, 0.009, 0.0], "moment": [0.0, 0.0, 0.01]},
                       {"force": [0.0, 0.017, 0.0]}],
        "estimators": {"use": ["polynomial", "stiffness-field"], "output_error": "linear",
                       "output_error_field": field},
    })


@pytest.fixture(scope="module")
def three() -> Any:
    return compute_study(scene(CALIBRATION))


def test_the_default_list_holds_the_laws_along_s() -> None:
    plain = Scene.from_dict({"name": "d", "lattice": {"cells": 10},
                             "calibration": CALIBRATION[:1],
                             "validation": CALIBRATION[1:2]})
    assert plain.estimators == tuple(SCENE_CANDIDATES)
    assert {"stiffness-field", "tensor"} <= set(plain.estimators)
    typed = Scene.from_dict({"name": "d", "lattice": {"cells": 6, "sequence": "ABABAB",
                                                      "types": {"A": 0.8, "B": 1.2}},
                             "calibration": CALIBRATION[:1],
                             "validation": CALIBRATION[1:2]})
    assert typed.estimators == (*SCENE_CANDIDATES, "typed")
    assert Scene.from_dict(plain.to_dict()).estimators == plain.estimators


def test_output_error_is_a_candidate_of_the_shape_rule(three: Any) -> None:
    sel = three.metrics["selected"]
    assert sel["rule"] == SHAPE_RULE
    names = [c["estimator"] for c in sel["candidates"]]
    assert names == ["polynomial", "stiffness-field", OUTPUT_ERROR, OUTPUT_ERROR_FIELD]
    oe = next(c for c in sel["candidates"] if c["estimator"] == OUTPUT_ERROR)
    assert oe["excluded"] is None and oe["score"] > 0 and oe["effective_parameters"] == 1
    assert "fitted to the centerlines" in oe["chosen"]
    assert "output-error" in render_report(three.metrics, rendered=False)


def test_the_output_error_fold_matches_an_independent_refit(three: Any) -> None:
    cal, k = three.calibration, 0
    rest = [j for j in range(3) if j != k]
    fit = fit_output_error("linear", [(cal.measured[j].s, cal.measured[j].points)
                                      for j in rest],
                           [(cal.measured[j].force, cal.measured[j].moment) for j in rest],
                           samples=[cal.inverses[j].planar for j in rest])
    ld, m = cal.scene.calibration[k], cal.measured[k]
    sol = solve_forward(Rod(length=cal.length, bending=(fit.law, fit.law)), force=ld.force,
                        moment=ld.moment, rtol=ROD_RTOL, atol=ROD_ATOL, stations=m.s)
    e = centerline_error((m.s, m.points), sol, length=cal.length)[1]
    fold = three.fits.shape_scores[OUTPUT_ERROR]["folds"][k]
    assert fold == pytest.approx(float(np.sqrt(np.mean(e * e))), rel=1e-6)


def test_the_output_error_predictions_are_kept_for_the_selected_law(three: Any) -> None:
    sols = three.validation.predictions_of(OUTPUT_ERROR)
    assert sols is not None and len(sols) == 2 and all(s is not None for s in sols)
    rows = three.metrics["output_error"]["validation"]
    for sol, row, (s, c) in zip(sols, rows, three.validation.centerlines, strict=True):
        e = centerline_error((s, c), sol, length=three.calibration.length)[1]
        assert row["centerline_rms_error"] == pytest.approx(float(np.sqrt(np.mean(e * e))),
                                                            rel=1e-12)
    assert three.validation.predictions_of("polynomial") is three.validation.predictions[
        "polynomial"]


def test_with_one_load_output_error_is_listed_and_excluded_with_the_reason() -> None:
    study = compute_study(scene(CALIBRATION[:1]))
    sel = study.metrics["selected"]
    assert sel["rule"] == SHARED_CV_RULE
    oe = next(c for c in sel["candidates"] if c["estimator"] == OUTPUT_ERROR)
    assert "fitted to the shapes, not to the samples" in oe["excluded"]
    assert sel["estimator"] != OUTPUT_ERROR


def test_the_per_cell_output_error_fit_is_a_scored_candidate(three: Any) -> None:
    entry = three.metrics["output_error_field"]
    assert entry["run"] is True and len(entry["stiffness_profile"]["EI"]) == 10
    sel = three.metrics["selected"]
    cand = next(c for c in sel["candidates"] if c["estimator"] == OUTPUT_ERROR_FIELD)
    assert cand["excluded"] is None and cand["score"] > 0
    assert cand["effective_parameters"] == pytest.approx(entry["effective_parameters"])
    assert len(entry["validation"]) == 2
    sols = three.validation.predictions_of(OUTPUT_ERROR_FIELD)
    assert sols is not None and all(s is not None for s in sols)
    # the fold of held-out load 2, recomputed: refitted at the chosen penalty, predicted
    cal, k = three.calibration, 1
    rest = [j for j in range(3) if j != k]
    fit = fit_output_error_field([(cal.measured[j].s, cal.measured[j].points) for j in rest],
                                 [(cal.measured[j].force, cal.measured[j].moment)
                                  for j in rest], n_cells=10, length=cal.length,
                                 penalty=entry["penalty"])
    law, ld, m = fit.to_law(), cal.scene.calibration[k], cal.measured[k]
    sol = solve_forward(Rod(length=cal.length, bending=(law, law)), force=ld.force,
                        moment=ld.moment, rtol=ROD_RTOL, atol=ROD_ATOL, stations=m.s)
    e = centerline_error((m.s, m.points), sol, length=cal.length)[1]
    fold = three.fits.shape_scores[OUTPUT_ERROR_FIELD]["folds"][k]
    assert fold == pytest.approx(float(np.sqrt(np.mean(e * e))), rel=1e-6)
    assert "One stiffness per cell" in render_report(three.metrics, rendered=False)


def test_the_per_cell_output_error_fit_says_why_it_did_not_run() -> None:
    one = compute_study(scene(CALIBRATION[:1]))
    assert one.metrics["output_error_field"]["run"] is False
    assert "3 or more calibration loads" in one.metrics["output_error_field"]["note"]
    off = scene(CALIBRATION, field="none")
    assert off.output_error_field == "none"
    with pytest.raises(SceneError, match="output_error_field must be 'auto' or 'none'"):
        scene(CALIBRATION, field="always")


def test_a_per_cell_fit_that_fails_is_listed_with_its_reason(
        monkeypatch: pytest.MonkeyPatch) -> None:
    import rodlaw.study.pipeline as pipeline

    def fail(*args: Any, **kwargs: Any) -> Any:
        raise RuntimeError("Levenberg-Marquardt did not converge (forced by the test)")

    monkeypatch.setattr(pipeline, "_fit_output_error_field", fail)
    study = compute_study(scene(CALIBRATION))
    entry = study.metrics["output_error_field"]
    assert entry["run"] is False and entry["note"].startswith("the fit failed")
    cand = next(c for c in study.metrics["selected"]["candidates"]
                if c["estimator"] == OUTPUT_ERROR_FIELD)
    assert "forced by the test" in cand["excluded"] and cand["score"] is None
    assert study.metrics["selected"]["estimator"] != OUTPUT_ERROR_FIELD
