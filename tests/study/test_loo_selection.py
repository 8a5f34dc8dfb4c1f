"""Selection by predicted shape (issue 15, item 6): with three or more calibration loads the
study selects by leave-one-load-out shape error and the one-standard-error rule toward fewer
effective parameters (rule ``loo-shape-1se``); with fewer it selects by the CV error on shared
law-space folds (rule ``shared-cv-1se``) and names it.

The scores are checked against an independent recomputation of one fold (refit on the other
loads with :func:`rodlaw.estimators.fit_named`, predict with :func:`rodlaw.rod.solve_forward`),
and the winner against the rule's definition applied to the candidate table.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from rodlaw.estimators import RULES, fit_named, select
from rodlaw.estimators.service import MIN_SHAPE_LOADS, SHAPE_RULE, SHARED_CV_RULE
from rodlaw.rod import LinearLaw, Rod, solve_forward
from rodlaw.study import Scene
from rodlaw.study.pipeline import ROD_ATOL, ROD_RTOL, compute_study
from rodlaw.study.report_md import render_report
from rodlaw.viz import centerline_error

USE = ["sinusoidal", "polynomial", "stiffness-field", "typed"]
CALIBRATION = [{"force": [0.0, 0.012, 0.0]},
               {"force": [0.0, 0.0, 0.0], "moment": [0.0, 0.0, 0.05]},
               {"force": [-0.003, 0.006, 0.0], "moment": [0.0, 0.0, -0.03]}]


def scene(calibration: list[dict[str, Any]], use: list[str]) -> Scene:
    """A 10-cell planar sequence scene (two cell types) with the given calibration loads."""
    return Scene.from_dict({
        "name": "loo-small",
        "lattice": {"cells": 10, "sequence": "AAAGGGAAGG", "types": {"A": 0.8, "G": 1.2}},
        "calibration": calibration,
        "validation": [{"force": [-0.003, 0.009, 0.0], "moment": [0.0, 0.0, 0.01]}],
        "estimators": {"use": use, "output_error": "none", "output_error_field": "none"},
    })


@pytest.fixture(scope="module")
def three_loads() -> Any:
    return compute_study(scene(CALIBRATION, USE))


def test_the_shape_rule_is_registered_and_documented() -> None:
    assert SHAPE_RULE in RULES and "leave-one-load-out" in RULES[SHAPE_RULE]
    assert MIN_SHAPE_LOADS == 3
    with pytest.raises(ValueError, match="shape_scores"):
        select({}, rule=SHAPE_RULE)


def test_three_loads_select_by_leave_one_load_out_shape_error(three_loads: Any) -> None:
    sel = three_loads.metrics["selected"]
    assert sel["rule"] == SHAPE_RULE and sel["by"] == RULES[SHAPE_RULE]
    assert {"estimator", "chosen", "by", "candidates"} <= set(sel)
    cands = {c["estimator"]: c for c in sel["candidates"]}
    assert list(cands) == USE
    scored = [c for c in cands.values() if c["excluded"] is None]
    assert scored, "no candidate scored"
    for c in scored:
        assert math.isfinite(c["score"]) and c["score"] > 0
        assert math.isfinite(c["score_std_error"]) and c["score_std_error"] >= 0
        assert c["effective_parameters"] >= 1
    # the rule, applied to the table: the fewest effective parameters within 1 SE of the best
    best = min(scored, key=lambda c: c["score"])
    within = [c for c in scored if c["score"] <= best["score"] + best["score_std_error"]]
    win = cands[sel["estimator"]]
    assert win in within
    assert win["effective_parameters"] == min(c["effective_parameters"] for c in within)
    assert {c["estimator"] for c in within} == {c["estimator"] for c in scored
                                                 if c["within_one_se"]}
    assert sel["why"].startswith(sel["estimator"])
    # the report shows the table and why the winner won
    text = render_report(three_loads.metrics, rendered=False)
    assert "leave-one-load-out shape error" in text and f"Why {sel['estimator']}:" in text


def test_a_law_excluded_by_the_law_check_is_never_selected(three_loads: Any) -> None:
    fits = three_loads.fits
    excluded = [n for n in fits.names if fits.checks[n]["excluded"]]
    sel = three_loads.metrics["selected"]
    for name in excluded:
        cand = next(c for c in sel["candidates"] if c["estimator"] == name)
        assert cand["excluded"] and cand["score"] is None
        assert sel["estimator"] != name
    # even with the best score, a law the check excludes is not chosen
    scores = {n: dict(v) for n, v in fits.shape_scores.items()}
    victim = sel["estimator"]
    scores[victim]["score"] = 0.0
    exclusions = {victim: ["its law is not monotone (the law check)"]}
    reports = {n: fits.reports[n][fits.calibration.primary] for n in fits.names}
    again = select(reports, rule=SHAPE_RULE, exclusions=exclusions, shape_scores=scores,
                   order=USE)
    assert again["estimator"] != victim


def test_one_fold_matches_an_independent_refit_and_forward_solve(three_loads: Any) -> None:
    """The polynomial's error on held-out load 2 (the pure moment), recomputed."""
    cal, fits = three_loads.calibration, three_loads.fits
    k, axis = 1, cal.primary
    rep = fit_named("polynomial", [inv.axes[axis] for j, inv in enumerate(cal.inverses)
                                   if j != k], odd=cal.scene.odd)
    law = rep.estimator.to_law()
    ld, m = cal.scene.calibration[k], cal.measured[k]
    sol = solve_forward(Rod(length=cal.length, bending=(law, law),
                            torsion=LinearLaw(rep.stiffness_at_zero)),
                        force=ld.force, moment=ld.moment, rtol=ROD_RTOL, atol=ROD_ATOL,
                        stations=m.s)
    e = centerline_error((m.s, m.points), sol, length=cal.length)[1]
    fold = fits.shape_scores["polynomial"]["folds"][k]
    assert fold == pytest.approx(float(np.sqrt(np.mean(e * e))), rel=1e-6)


def test_one_calibration_load_selects_on_shared_folds_and_names_the_rule() -> None:
    study = compute_study(scene(CALIBRATION[:1], ["polynomial", "typed"]))
    sel = study.metrics["selected"]
    assert study.fits.shape_scores is None and study.fits.cv_scores is not None
    assert sel["rule"] == SHARED_CV_RULE and sel["by"] == RULES[SHARED_CV_RULE]
    assert "blocks" in sel["scheme"]
    assert all("score_std_error" in c for c in sel["candidates"])
    text = render_report(study.metrics, rendered=False)
    assert f"needs at least {MIN_SHAPE_LOADS} calibration loads" in text
    assert "CV error on shared folds" in text


def test_a_load_that_alone_calibrates_an_axis_uses_shared_folds_and_says_so() -> None:
    """3-D, three loads: only the second bends the rod about a1 (bend1); without it that law
    is not calibrated, so no leave-one-load-out score exists and the rule of fewer loads is
    used (shared law-space folds on the primary axis), with the reason. Only the first load
    informs the primary axis (bend2: the others do not bend the rod about a2, their samples
    are left out), so its folds are blocks along s: 16 cells give enough samples."""
    study = compute_study(Scene.from_dict({
        "name": "loo-3d",
        "lattice": {"cells": 16},
        "calibration": [{"force": [0.0, 0.003, 0.0]}, {"force": [0.0, 0.0, 0.003]},
                        {"force": [0.0, 0.0, 0.0], "moment": [0.01, 0.0, 0.0]}],
        "validation": [{"force": [-0.001, 0.002, 0.002], "moment": [0.004, 0.0, 0.005]}],
        "measurement": {"frames": True},
        "estimators": {"use": ["polynomial"], "output_error": "none"},
    }))
    sel = study.metrics["selected"]
    assert study.fits.shape_scores is None
    assert sel["rule"] == SHARED_CV_RULE and sel["by"] == RULES[SHARED_CV_RULE]
    assert "calibration load 2 alone bends the rod about bend1" in sel["rule_note"]
    assert sel["estimator"] == "polynomial"
    assert sel["rule_note"][1:] in render_report(study.metrics, rendered=False)
