"""Errors in variables: noisy curvature biases the default fit's stiffness low; regress="curvature".

Samples of the linear law EI = 1.25: curvature uniform on [0, 0.1] (a tip-shear cantilever's
curvature is linear in s), moment exact (the moment-arm identity is nearly noise-free), and
Gaussian noise of std ``rel * 0.1`` on the curvature only. For the zero-intercept line the
least-squares slope of moment on curvature is attenuated by ``E[k^2] / (E[k^2] + sigma^2)``,
i.e. by ``-3 rel^2`` (-3e-4 at rel 1e-2, -1.2e-3 at 2e-2): small against one fit's spread
(~ rel * sqrt(3 / n)), so it is measured over 100 seeds, and most sharply by the paired
difference of the two fits on the same draws.

Measured (300 samples, 100 seeds, mean relative stiffness error +- standard error; paired
difference default - curvature; prediction -3 rel^2):
rel 1e-3: default -8.3e-6 +- 1.1e-5, curvature -5.4e-6 +- 1.1e-5, paired -2.92e-6 (pred -3.0e-6);
rel 1e-2: default -3.45e-4 +- 1.1e-4, curvature -5.3e-5 +- 1.1e-4, paired -2.92e-4 +- 2.4e-6;
rel 2e-2: default -1.27e-3 +- 2.2e-4, curvature -1.0e-4 +- 2.2e-4, paired -1.17e-3 +- 1e-5.
"""

from __future__ import annotations

import numpy as np
import pytest

from rodlaw.estimators import (
    ExtrapolationError,
    FittedLaw,
    NotMonotoneWarning,
    PolynomialEstimator,
    RidgeEstimator,
    SinusoidalEstimator,
    SplineEstimator,
)
from rodlaw.rod import NotInvertibleError

EI, KMAX, N = 1.25, 0.1, 300


def draw(rel: float, seed: int, n: int = N) -> tuple[np.ndarray, np.ndarray]:
    k = np.linspace(0.0, KMAX, n)
    noisy = k + rel * KMAX * np.random.default_rng(seed).standard_normal(n)
    return noisy, EI * k


@pytest.mark.parametrize("rel", [1e-2, 2e-2])
def test_default_fit_is_attenuated_and_regress_curvature_is_not(rel: float) -> None:
    default, inverse = [], []
    for seed in range(100):
        k, q = draw(rel, seed)
        default.append(PolynomialEstimator(degree=1).fit(k, q).derivative([0.05])[0])
        inverse.append(PolynomialEstimator(degree=1, regress="curvature").fit(k, q)
                       .derivative([0.05])[0])
    a, b = np.array(default) / EI - 1, np.array(inverse) / EI - 1
    se = a.std(ddof=1) / np.sqrt(a.size)
    predicted = -3 * rel**2 / (1 + 3 * rel**2)
    assert a.mean() < -2 * se  # biased low, measurably over the seeds (3.1 se at rel 1e-2)
    assert abs(a.mean() - predicted) < 3 * se  # by the attenuation factor
    assert abs(b.mean()) < 3 * b.std(ddof=1) / np.sqrt(b.size)  # unbiased within its spread
    d = a - b  # paired: the common sampling noise cancels
    assert d.mean() < -5 * d.std(ddof=1) / np.sqrt(d.size)


@pytest.mark.parametrize("est", [
    PolynomialEstimator(regress="curvature"), SinusoidalEstimator(regress="curvature"),
    SplineEstimator(regress="curvature"), RidgeEstimator(regress="curvature"),
], ids=["polynomial", "sinusoidal", "spline", "ridge"])
def test_every_builtin_estimator_inverts_its_curvature_fit(est) -> None:
    k = np.linspace(0.0, KMAX, 124)
    q = EI * k + 0.5 * EI * k**3 / KMAX**2  # stiffening
    k_noisy = k + 1e-3 * KMAX * np.random.default_rng(1).standard_normal(k.size)
    est.fit(k_noisy, q)
    assert est.monotone_ and isinstance(est.curvature_law_, FittedLaw)
    lo, hi = est.domain_
    assert lo < 0.01 * KMAX and hi > 0.98 * KMAX  # the curvature range of the moment range
    grid = np.linspace(0.1 * KMAX, 0.9 * KMAX, 9)
    truth = EI * grid + 0.5 * EI * grid**3 / KMAX**2
    assert np.abs(est.predict(grid) - truth).max() < 0.02 * q.max()
    # derivative = 1 / G'(Q): matches a central difference of predict
    h = 1e-6
    fd = (est.predict(grid + h) - est.predict(grid - h)) / (2 * h)
    np.testing.assert_allclose(est.derivative(grid), fd, rtol=1e-5)
    lower, upper = est.predict_band(grid)
    assert np.all(lower < est.predict(grid)) and np.all(est.predict(grid) < upper)
    law = est.to_law(strict=True)
    np.testing.assert_allclose(law.moment(grid), est.predict(grid), rtol=1e-10)
    np.testing.assert_allclose(law.curvature(law.moment(grid)), grid, rtol=1e-8)
    with pytest.raises(ExtrapolationError):
        law.moment(np.array([2 * KMAX]))
    # outside the range the estimator continues linearly, as with regress="moment"
    far = est.predict([1.5 * KMAX, 2 * KMAX])
    slope = est.derivative([hi])[0]
    assert far[1] - far[0] == pytest.approx(0.5 * KMAX * slope, rel=1e-6)


def test_regress_is_a_plain_parameter() -> None:
    from sklearn.base import clone

    est = SplineEstimator(regress="curvature")
    assert est.get_params()["regress"] == "curvature"
    assert clone(est).regress == "curvature"
    assert est.set_params(regress="moment").regress == "moment"
    k, q = draw(1e-3, 0, 60)
    with pytest.raises(ValueError, match="regress must be 'moment' or 'curvature'"):
        PolynomialEstimator(regress="x").fit(k, q)
    with pytest.raises(ValueError, match="one column"):
        PolynomialEstimator(regress="curvature").fit(np.column_stack([k, k**2]), q)
    # refitting with regress="moment" drops the inverse
    est = PolynomialEstimator(degree=1, regress="curvature").fit(k, q)
    est.set_params(regress="moment").fit(k, q)
    assert est.curvature_law_ is None


def test_non_monotone_inverse_fit_is_flagged_and_refused() -> None:
    # curvature that first grows and then falls with the moment: no law Q(kappa) exists
    q = np.linspace(0.0, 1.0, 80)
    k = q - 0.9 * q**3
    with pytest.warns(NotMonotoneWarning, match="no inverse law"):
        est = PolynomialEstimator(degree=3, regress="curvature").fit(k, q)
    assert not est.monotone_
    for call in (est.predict, est.derivative, est.predict_band):
        with pytest.raises(NotInvertibleError, match="not strictly increasing"):
            call(np.array([0.05]))
    with pytest.raises(NotInvertibleError):
        est.to_law()


def test_too_few_samples_for_the_inverse_fit_names_the_minimum() -> None:
    k, q = draw(0.0, 0, 4)
    with pytest.raises(ValueError, match=r"4 samples .* for 6 parameters"):
        PolynomialEstimator(degree=6, regress="curvature").fit(k, q)
