"""The fitted Law: to_law, the extension outside the fitted range, monotonicity, the inverse."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from rodlaw.estimators.base import from_samples
from rodlaw.estimators.law import FittedLaw
from rodlaw.estimators.polynomial import PolynomialEstimator
from rodlaw.estimators.ridge import RidgeEstimator
from rodlaw.estimators.sinusoidal import SinusoidalEstimator
from rodlaw.estimators.spline import SplineEstimator
from rodlaw.estimators.warnings import (
    EstimatorWarning,
    ExtrapolationError,
    ExtrapolationWarning,
    NotMonotoneWarning,
)
from rodlaw.rod import (
    Law,
    LinearLaw,
    NotInvertibleError,
    Rod,
    RodWarning,
    check_law,
    invert_shape,
    solve_forward,
)

EI, KMAX = 1.25, 0.1
ALL = [SinusoidalEstimator, PolynomialEstimator, SplineEstimator, RidgeEstimator]


def _tanh(k):
    return EI * 0.05 * np.tanh(k / 0.05)


def _samples(law, n_cases: int = 4, n: int = 31):
    s = np.linspace(0.0, 30.0, n)
    k = np.concatenate([KMAX * (c + 1) / n_cases * (1 - s / 30.0) for c in range(n_cases)])
    return k, law(k), np.repeat(np.arange(n_cases), n)


@pytest.fixture(scope="module", params=ALL, ids=lambda c: c.__name__)
def fitted(request):
    k, y, g = _samples(_tanh)
    return request.param().fit(k, y, groups=g)


def test_warning_classes_are_rodlaw_warnings():
    assert issubclass(EstimatorWarning, RodWarning)
    assert issubclass(ExtrapolationWarning, EstimatorWarning)
    assert issubclass(NotMonotoneWarning, EstimatorWarning)
    assert issubclass(ExtrapolationError, ValueError)


def test_to_law_is_a_rod_law_matching_the_estimator(fitted):
    law = fitted.to_law()
    assert isinstance(law, Law)
    check_law(law, "bending")
    k = np.linspace(0.0, KMAX, 57)
    assert np.allclose(law.moment(k), fitted.predict(k), rtol=0, atol=1e-15)  # same function
    assert np.allclose(law.stiffness(k), fitted.derivative(k), rtol=0, atol=1e-12)
    assert law.domain == fitted.domain_ == (0.0, KMAX)
    assert law.breakpoints == law.domain  # the C1 joins with the extension: table nodes
    assert law.monotone
    pickle.loads(pickle.dumps(law))  # a law must survive pickling (dask workers)


def test_derivative_matches_finite_differences(fitted):
    k = np.linspace(0.01, 0.09, 9)
    h = 1e-6
    fd = (fitted.predict(k + h) - fitted.predict(k - h)) / (2 * h)
    assert np.allclose(fitted.derivative(k), fd, rtol=1e-6, atol=1e-8)  # central FD, O(h^2)


def test_inverse_round_trip_vectorized(fitted):
    law = fitted.to_law()
    k = np.linspace(0.0, KMAX, 60).reshape(3, 4, 5)  # any shape
    q = law.moment(k)
    back = law.curvature(q)
    assert back.shape == k.shape
    assert np.allclose(back, k, rtol=0, atol=1e-13)  # Newton converges to rounding
    assert np.ndim(law.curvature(0.03)) == 0  # scalars stay scalars


def test_extension_outside_range_is_linear_and_warns(fitted):
    law = fitted.to_law()
    lo, hi = law.domain
    s_hi = float(fitted.derivative(np.array([hi]))[0])
    q_hi = float(fitted.predict(np.array([hi]))[0])
    k = np.array([hi + 0.05, hi + 0.2])
    with pytest.warns(ExtrapolationWarning, match="outside the fitted range"):
        q = law.moment(k)
    assert np.allclose(q, q_hi + s_hi * (k - hi), rtol=1e-12)  # the end slope, exactly
    with pytest.warns(ExtrapolationWarning):
        assert np.allclose(law.stiffness(k), s_hi, rtol=1e-12)
    with pytest.warns(ExtrapolationWarning):
        assert np.allclose(law.curvature(q), k, rtol=1e-12)  # the inverse extends too
    # the estimator's predict extends the same way, silently
    assert np.allclose(fitted.predict(k), q, rtol=1e-12)
    with pytest.warns(ExtrapolationWarning):  # below the range as well (zero: lo = 0)
        assert np.allclose(law.moment(np.array([-0.01])),
                           law.moment(np.array([lo])) - 0.01 * law.stiffness(np.array([lo])))


def test_strict_law_raises_and_quiet_law_does_not_warn(fitted):
    with pytest.raises(ExtrapolationError, match="outside the fitted range"):
        fitted.to_law(strict=True).moment(np.array([0.5]))
    quiet = fitted.to_law(warn=False)
    assert np.isfinite(quiet.moment(np.array([0.5]))).all()  # no warning (would be an error)


def test_extension_does_not_oscillate():
    # a high-degree fit continued far outside its range stays on the tangent line
    k, y, g = _samples(_tanh)
    est = PolynomialEstimator(degree=10).fit(k, y, groups=g)
    far = np.linspace(KMAX, 10 * KMAX, 50)
    d = np.diff(est.predict(far))
    assert np.allclose(d, d[0], rtol=1e-9)  # linear: constant increments


def test_non_monotone_law_is_flagged_and_not_inverted():
    law_fn = lambda k: np.sin(k / KMAX * 2.5)  # noqa: E731  (a maximum inside the range)
    k, y, g = _samples(law_fn)
    est = PolynomialEstimator().fit(k, y, groups=g)
    with pytest.warns(NotMonotoneWarning, match="not monotone"):
        law = est.to_law()
    assert not law.monotone
    assert law.not_monotone_at.min() == pytest.approx(KMAX * np.pi / 5, abs=2e-3)  # the peak
    with pytest.raises(NotInvertibleError, match="not monotone"):
        law.curvature(np.array([0.5]))
    assert np.allclose(law.moment(np.array([0.02])), law_fn(0.02), atol=1e-6)  # moment works


def test_fitted_law_validates_domain():
    with pytest.raises(ValueError, match="domain"):
        FittedLaw(lambda k: (k, np.ones_like(k)), (1.0, 1.0))


def test_to_law_needs_one_column():
    rng = np.random.default_rng(0)
    X = rng.uniform(0, 0.1, (50, 2))
    est = PolynomialEstimator().fit(X, X.sum(axis=1))
    with pytest.raises(ValueError, match="one column"):
        est.to_law()


@pytest.mark.parametrize("est_cls", [PolynomialEstimator, SplineEstimator])
def test_law_from_rod_shapes_drives_the_forward_solve(est_cls):
    # rod shapes under three tip shears -> LawSamples -> fit -> law -> forward solve of a new
    # load, compared with the same rod's linear law
    rod = Rod(length=30.0, bending=(LinearLaw(EI), LinearLaw(EI)), torsion=LinearLaw(1.0))
    samples = []
    for f in (0.001, 0.002, 0.004):
        sol = solve_forward(rod, force=(0, f, 0), moment=(0, 0, 0))
        samples.append(invert_shape(sol.positions, force=(0, f, 0), moment=(0, 0, 0),
                                    s=sol.s).planar)
    X, y, w, groups, s = from_samples(samples)
    assert X.shape == y.shape == w.shape == groups.shape == s.shape == (3 * samples[0].s.size,)
    assert set(groups) == {0, 1, 2}
    est = est_cls(odd=True).fit(X, y, sample_weight=w, groups=groups, s=s)
    assert est.complexity_ == 1  # a straight line is all the data need
    assert "grouped by load case (3 load cases" in est.selection_
    assert float(est.derivative(np.zeros(1))[0]) == pytest.approx(EI, rel=1e-6)
    # warn=False: the solver probes the law at a bound on the moment beyond the fitted range
    law = est.to_law(warn=False)
    fitted_rod = Rod(length=30.0, bending=(law, law), torsion=LinearLaw(1.0))
    new = dict(force=(0, 0.003, 0), moment=(0, 0, 0))
    tip = solve_forward(fitted_rod, **new).tip_position
    ref = solve_forward(rod, **new).tip_position
    assert np.max(np.abs(tip - ref)) <= 1e-5 * 30.0  # 1e-5 L (measured 1e-7 / 30)


def test_from_samples_validates():
    with pytest.raises(ValueError, match="at least one"):
        from_samples([])
    with pytest.raises(ValueError, match="LawSamples"):
        from_samples([object()])
