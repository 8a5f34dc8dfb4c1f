"""scikit-learn's estimator checks for every registered built-in estimator (from the registry,
``available()``, so an estimator added later is checked without editing this file).

Two checks conflict with the issue's design and are listed as expected failures:

* ``check_fit1d``: the check requires fit on a 1-D X to raise; rodlaw's public
  contract is ``est.fit(kappa, moment)`` with kappa of shape (n,) (one column).
* ``check_sample_weight_equivalence_on_dense_data``: the check fits 30 features
  on 15 distinct samples; an additive basis needs at least one (unpenalized)
  parameter per column, and fewer samples than parameters is a ValueError by
  design ("never a silent fit"). Weight equivalence itself (zero weight =
  removed, integer weight = repeated) is tested on well-posed data in
  test_selection.py.
"""

from __future__ import annotations

from sklearn.utils.estimator_checks import parametrize_with_checks

from rodlaw.estimators import available, create

_EXPECTED = {
    "check_fit1d": "1-D X is the curvature of one column by design (est.fit(kappa, moment))",
    "check_sample_weight_equivalence_on_dense_data":
        "30 features on 15 distinct samples: fewer samples than parameters is a ValueError",
}


def _expected_failed_checks(estimator: object) -> dict[str, str]:
    # the (kappa, s) estimators name the generic checks that cannot apply to them (X of other
    # widths, negative arc lengths, moments without a positive stiffness), each with its reason
    return {**_EXPECTED, **getattr(estimator, "sklearn_not_applicable", {})}


BUILT_IN = [create(info.name) for info in available() if info.source == "built-in"]


def test_the_registry_lists_the_built_in_estimators() -> None:
    assert {type(e).__name__ for e in BUILT_IN} >= {
        "SinusoidalEstimator", "PolynomialEstimator", "SplineEstimator", "RidgeEstimator"}


@parametrize_with_checks(BUILT_IN, expected_failed_checks=_expected_failed_checks)
def test_sklearn_compatible(estimator, check):
    # each check asserts scikit-learn's estimator contract (fit/predict, params, validation)
    check(estimator)
