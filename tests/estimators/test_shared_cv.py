"""The rule of fewer than three calibration loads (issue 15, item 6): every candidate,
homogeneous or along s, scored by cross-validation on the same law-space folds
(:func:`rodlaw.estimators.shared_cv_scores`, rule ``shared-cv-1se``), each at the size it
chose on all the samples (:func:`rodlaw.estimators.service.pinned_options`).

Synthetic samples of known laws: a linear rod with a stiffer first cell (the clamp's boundary
layer) under a tip shear, where a flexible homogeneous law reads the stiffer cell as a
stiffening and the rule must not reward it, and a pure moment plus a tip shear (two loads).
"""

from __future__ import annotations

import numpy as np
import pytest

from rodlaw.estimators import RULES, SHARED_CV_RULE, fit_named, select, shared_cv_scores
from rodlaw.estimators.base import from_samples
from rodlaw.estimators.registry import create
from rodlaw.estimators.service import pinned_options
from rodlaw.rod import LawSamples

L, CELLS, EI = 30.0, 30, 1.25
FAMILIES = ["sinusoidal", "polynomial", "spline", "ridge", "stiffness-field", "tensor"]
FIELD_OPTIONS = {"stiffness-field": {"length": L, "n_cells": CELLS},
                 "tensor": {"length": L, "n_cells": CELLS}}


def samples(moment: np.ndarray, clamp: float = 1.08) -> LawSamples:
    """Samples at the 31 stations of a rod whose first cell is ``clamp`` times stiffer."""
    s = np.linspace(0.0, L, CELLS + 1)
    ei = np.where(s < 1.0 - 1e-9, EI * clamp, EI)
    w = np.full(s.size, L / CELLS)
    w[[0, -1]] *= 0.5
    return LawSamples(s=s, kappa=moment / ei, moment=moment, weight=w)


def shear(f: float = 0.004) -> LawSamples:
    return samples(f * (L - np.linspace(0.0, L, CELLS + 1)))


def pure_moment(m: float = 0.05) -> LawSamples:
    return samples(np.full(CELLS + 1, m))


def fitted(data: object) -> dict[str, object]:
    return {n: fit_named(n, data, **FIELD_OPTIONS.get(n, {})) for n in FAMILIES}


def test_the_rule_is_registered_and_needs_scores() -> None:
    assert SHARED_CV_RULE in RULES and "shared folds" in RULES[SHARED_CV_RULE]
    with pytest.raises(ValueError, match="shape_scores"):
        select({}, rule=SHARED_CV_RULE)


@pytest.mark.parametrize("name", FAMILIES)
def test_pinned_options_refit_the_same_law(name: str) -> None:
    """Each built-in family refitted at its pinned size reproduces its fit exactly."""
    data = [shear(), pure_moment()]
    rep = fit_named(name, data, **FIELD_OPTIONS.get(name, {}))
    est = create(name, **pinned_options(name, rep))
    X, y, w, g, s = from_samples(data)
    XX = np.column_stack([X, s]) if name in FIELD_OPTIONS else X
    est.fit(XX, y, sample_weight=w, groups=g, s=s)
    scale = np.max(np.abs(y))
    assert np.max(np.abs(est.predict(XX) - rep.estimator.predict(XX))) <= 1e-9 * scale


def test_one_load_blocks_along_s_shared_by_every_candidate() -> None:
    scores = shared_cv_scores(fitted(shear()), shear())
    schemes = {e["scheme"] for e in scores.values()}
    assert len(schemes) == 1 and "5 contiguous blocks" in schemes.pop()
    for name, e in scores.items():
        assert e["excluded"] is None, (name, e["excluded"])
        assert len(e["folds"]) == 5 and e["score"] == pytest.approx(np.mean(e["folds"]))
        assert e["std_error"] == pytest.approx(np.std(e["folds"], ddof=1) / np.sqrt(5))
        assert e["effective_parameters"] >= 1


def test_one_load_with_a_stiffer_clamp_cell_selects_one_parameter() -> None:
    """The stiffer first cell holds the largest curvatures: a flexible law bends up there,
    its own CV rewards it; on shared folds (the clamp block predicted from the rest) it
    gains nothing, and the rule takes the fewest effective parameters."""
    reps = fitted(shear())
    scores = shared_cv_scores(reps, shear())
    sel = select(reps, rule=SHARED_CV_RULE, shape_scores=scores, order=FAMILIES)
    assert sel["rule"] == SHARED_CV_RULE
    win = next(c for c in sel["candidates"] if c["estimator"] == sel["estimator"])
    assert win["within_one_se"] and win["effective_parameters"] == 1
    # its law is the linear one: EI within 1% of the interior stiffness
    assert reps[sel["estimator"]].stiffness_at_zero == pytest.approx(EI, rel=0.01)


def test_two_loads_are_held_out_in_turn_at_the_chosen_size() -> None:
    """Held out, the pure moment leaves a shear alone and vice versa: a family refitted on one
    load keeps the size the two loads chose (a linear law stays linear), so its prediction
    of the other load is the linear law's, within 2% of the moment."""
    data = [shear(), pure_moment()]
    reps = fitted(data)
    scores = shared_cv_scores(reps, data)
    assert "each of the 2 load cases" in scores["polynomial"]["scheme"]
    assert reps["polynomial"].n_coefficients == 1
    assert max(scores["polynomial"]["folds"]) < 0.02
    sel = select(reps, rule=SHARED_CV_RULE, shape_scores=scores, order=FAMILIES)
    assert sel["estimator"] is not None and "within one standard error" in sel["why"]


def test_a_failed_refit_excludes_with_the_fold_and_reason() -> None:
    data = shear()
    reps = {"polynomial": fit_named("polynomial", data), "gone": None}
    scores = shared_cv_scores(reps, data)
    assert scores["gone"]["excluded"] == "not fitted" and scores["gone"]["score"] is None
    assert scores["polynomial"]["excluded"] is None


@pytest.mark.parametrize("blocks", [1, 0, 2.5, True])
def test_bad_blocks_name_the_parameter(blocks: object) -> None:
    with pytest.raises(ValueError, match="blocks must be an integer >= 2"):
        shared_cv_scores({}, shear(), blocks=blocks)  # type: ignore[arg-type]


def test_too_few_samples_for_the_blocks_say_what_to_change() -> None:
    few = LawSamples(s=np.linspace(0, 1, 6), kappa=np.linspace(1, 0, 6),
                     moment=np.linspace(1, 0, 6), weight=np.full(6, 0.2))
    with pytest.raises(ValueError, match="more stations or fewer blocks"):
        shared_cv_scores({}, few, blocks=5)
