"""The fit-and-select service (:mod:`rodlaw.estimators.service`): one answer from every door."""

from __future__ import annotations

import math
import subprocess
import sys
from typing import Any

import numpy as np
import pytest

from rodlaw.estimators import (
    DEFAULT_CANDIDATES,
    DEFAULT_ODD,
    DEFAULT_RULE,
    FIELD_CANDIDATES,
    RULES,
    FitReport,
    available,
    fit_named,
    law_check,
    select,
    stiffness_at_zero,
)

EI = 1.25


def samples(n: int = 41, cubic: float = 0.0, seed: int | None = None) -> Any:
    from rodlaw.rod.inverse import LawSamples

    s = np.linspace(0.0, 30.0, n)
    kappa = 0.06 * (1.0 - s / 30.0) + 1e-3
    moment = EI * kappa + cubic * kappa**3
    if seed is not None:
        moment = moment + np.random.default_rng(seed).normal(0.0, 1e-4, n)
    w = np.full(n, s[1] - s[0])
    return LawSamples(s=s, kappa=kappa, moment=moment, weight=w)


def test_defaults_are_the_built_ins_odd_and_a_named_rule() -> None:
    assert DEFAULT_ODD is True
    assert RULES.get(DEFAULT_RULE)
    built_in = {i.name for i in available() if i.source == "built-in"}
    assert set(DEFAULT_CANDIDATES) | set(FIELD_CANDIDATES) == built_in
    assert not set(DEFAULT_CANDIDATES) & set(FIELD_CANDIDATES)


@pytest.mark.parametrize("name", DEFAULT_CANDIDATES)
def test_fit_named_reports_the_fit(name: str) -> None:
    rep = fit_named(name, samples())
    assert isinstance(rep, FitReport) and rep.name == name
    assert rep.options.get("odd") is True  # the shared default, for every built-in
    assert rep.stiffness_at_zero == pytest.approx(EI, rel=1e-3)
    assert rep.stiffness_at_zero == stiffness_at_zero(rep.estimator)
    assert rep.n_samples == 41 and rep.n_coefficients >= 1
    assert rep.law_rms_residual < 1e-4 * EI * 0.06
    assert math.isfinite(rep.cv_error) and math.isfinite(rep.cv_std_error)
    assert rep.chosen and rep.fitted_range[0] < rep.fitted_range[1]
    info = rep.info()
    assert FitReport(name=name, estimator=rep.estimator, **info) == rep


def test_odd_false_is_passed_on_and_other_options_too() -> None:
    rep = fit_named("polynomial", samples(), odd=False, max_degree=3)
    assert rep.options == {"max_degree": 3}
    assert rep.estimator.odd is False and rep.estimator.max_degree == 3


def test_stiffness_at_zero_of_a_law_and_of_an_estimator_agree() -> None:
    rep = fit_named("polynomial", samples(cubic=-50.0))
    law = rep.estimator.to_law(warn=False)
    assert stiffness_at_zero(law) == pytest.approx(rep.stiffness_at_zero, rel=1e-12)


def _rep(cv: float, se: float, n: int, chosen: str = "basis") -> dict[str, Any]:
    return {"cv_error": cv, "cv_std_error": se, "n_coefficients": n, "chosen": chosen,
            "law_rms_residual": 1e-3}


def test_the_rules_differ_and_say_which_chose() -> None:
    reports = {"rich": _rep(1.0e-9, 0.5e-9, 8), "lean": _rep(1.3e-9, 0.2e-9, 2),
               "bad": _rep(5e-9, 1e-9, 1)}
    cv = select(reports, rule="smallest-cv")
    lean = select(reports, rule="fewest-within-1se")
    assert cv["estimator"] == "rich" and lean["estimator"] == "lean"
    assert cv["by"] == RULES["smallest-cv"] and lean["by"] == RULES["fewest-within-1se"]
    assert cv["rule"] == "smallest-cv" and lean["rule"] == "fewest-within-1se"
    assert [c["estimator"] for c in cv["candidates"]] == ["rich", "lean", "bad"]


def test_select_excludes_and_explains() -> None:
    reports = {"a": _rep(1e-9, 0, 3), "b": _rep(2e-9, 0, 3), "c": None}
    sel = select(reports, exclusions={"a": ["its prediction failed"],
                                      "c": ["the fit failed: boom"]},
                 order=["a", "b", "c"])
    assert sel["estimator"] == "b"
    cand = {c["estimator"]: c for c in sel["candidates"]}
    assert "prediction failed" in cand["a"]["excluded"] and cand["b"]["excluded"] is None
    assert "fit failed" in cand["c"]["excluded"] and cand["c"]["chosen"] is None
    none = select({"a": _rep(1e-9, 0, 3)}, exclusions={"a": ["EI(0) <= 0"]})
    assert none["estimator"] is None and none["score"] is None


def test_without_cv_errors_the_residual_decides() -> None:
    reports = {"a": {**_rep(float("nan"), 0, 3), "law_rms_residual": 2e-3},
               "b": {**_rep(float("nan"), 0, 3), "law_rms_residual": 1e-3}}
    sel = select(reports)
    assert sel["estimator"] == "b" and "residual" in sel["by"]


def test_an_unknown_rule_names_the_valid_ones() -> None:
    with pytest.raises(ValueError, match="rule must be one of") as info:
        select({"a": _rep(1e-9, 0, 1)}, rule="best")
    assert all(r in str(info.value) for r in RULES)


def test_law_check_excludes_a_nonpositive_stiffness() -> None:
    rep = fit_named("polynomial", samples())
    law = rep.estimator.to_law(warn=False)
    ok, check = law_check(law, rep, samples())
    assert ok == [] and check["monotone"] is True
    why, _ = law_check(law, {**rep.info(), "stiffness_at_zero": -0.01}, samples(), " (bend2)")
    assert len(why) == 1 and "(bend2)" in why[0] and "<= 0" in why[0]


def test_importing_the_registry_does_not_load_scikit_learn() -> None:
    code = ("import sys, rodlaw.estimators, rodlaw.estimators.registry, "
            "rodlaw.estimators.service; from rodlaw.estimators import hookimpl, select; "
            "print('sklearn' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=120)
    assert out.stdout.strip() == "False"
