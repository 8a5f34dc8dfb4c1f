"""High-order bases on noisy data: where a fixed rich basis fails and what keeps the fit stable.

Samples as in test_accuracy: a stiffening law ``EI k + 0.5 EI k^3 / kmax^2``, 4 load cases of
31 stations (curvature linear in s up to 1/4 .. 4/4 of kmax = 0.1), grouped by load case, noise
1 % of the moment range on the moment. Errors relative to the moment range on [0, kmax].
(Extrapolation beyond the fitted range and too few samples are covered in test_laws.py,
test_accuracy.py and, for regress="curvature", test_errors_in_variables.py.)
"""

from __future__ import annotations

import numpy as np
import pytest

from rodlaw.estimators import PolynomialEstimator, RidgeEstimator, SinusoidalEstimator

EI, KMAX = 1.25, 0.1
GRID = np.linspace(0.0, KMAX, 401)


def law(k: np.ndarray) -> np.ndarray:
    return EI * k + 0.5 * EI * k**3 / KMAX**2


def samples(seed: int, noise: float = 1e-2) -> tuple[np.ndarray, ...]:
    s = np.linspace(0.0, 30.0, 31)
    k = np.concatenate([KMAX * (c + 1) / 4 * (1 - s / 30.0) for c in range(4)])
    y = law(k) + noise * np.ptp(law(GRID)) * np.random.default_rng(seed).standard_normal(k.size)
    return k, y, np.repeat(np.arange(4), 31), np.tile(s, 4)


def max_error(est) -> float:
    return float(np.abs(est.predict(GRID) - law(GRID)).max() / np.ptp(law(GRID)))


@pytest.mark.parametrize("seed", [0, 1])
def test_fixed_degree_20_overfits_and_cv_keeps_the_degree_low(seed: int) -> None:
    k, y, g, s = samples(seed)
    rich = PolynomialEstimator(degree=20).fit(k, y, groups=g, s=s)
    chosen = PolynomialEstimator(max_degree=20).fit(k, y, groups=g, s=s)
    assert chosen.complexity_ <= 4  # the 1-SE rule: a low degree for a cubic law
    assert max_error(chosen) < 0.02
    assert max_error(rich) > 2 * max_error(chosen)  # the failure region of a fixed rich basis
    # the rich fit's stiffness oscillates (noise fitted); the chosen one stays positive
    assert np.ptp(rich.derivative(GRID)) > 2 * np.ptp(chosen.derivative(GRID))
    assert np.all(chosen.derivative(GRID) > 0)


def test_sinusoidal_16_terms_by_cv_stays_stable() -> None:
    k, y, g, s = samples(0)
    est = SinusoidalEstimator(max_terms=16).fit(k, y, groups=g, s=s)
    assert est.complexity_ <= 6
    assert max_error(est) < 0.03


def test_ridge_with_a_degree_30_basis_stays_bounded() -> None:
    k, y, g, s = samples(0)
    est = RidgeEstimator(degree=30).fit(k, y, groups=g, s=s)
    assert est.complexity_ < 10  # effective dof (measured 7.9), far below the 30 functions
    assert max_error(est) < 0.03
    assert np.all(est.derivative(GRID) > 0)
