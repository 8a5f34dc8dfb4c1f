"""SinusoidalEstimator: the paper's sinusoidal-basis expansion, fitted by least squares.

Hinkle, Goyal & Palanthandalam-Madapusi (2009) express the law as a
"sinusoidal-basis-function expansion" whose coefficients are found by
least-squares fitting. Here each column's curvature is mapped to
``t in [-1, 1]`` over its fitted range and

    Q = c0 + sum_j (a_j sin(j w t) + b_j cos(j w t)),   w = 2 pi / (2 period),

i.e. the fundamental period is ``period`` times the width of the fitted range
(default 2). A truncated Fourier series on exactly the fitted range would be
periodic over it, forcing Q(lo) = Q(hi) and producing Gibbs oscillations at the
ends for any law that is not periodic (every stiffening or softening law); with
``period > 1`` the period's wrap-around lies outside the fitted range, so no
period artefact lands inside it (a "Fourier extension": the least-squares fit
chooses a smooth continuation beyond the data). The price is conditioning,
which grows with ``period`` and the number of terms; the default balances the
two (a straight line is matched to 4e-4 of its range by 7 terms and to 6e-5 by
9; the design's condition number is 3e4 at 12 terms, 2e8 with period 4).

``trend=True`` (not the paper's form) puts a linear term ``t`` first, so a
linear law needs one function and the sinusoids only carry the nonlinearity.

``odd=True`` keeps the sines on the symmetric range (Q odd); ``zero=True``
subtracts each function's value at kappa = 0. The number of terms (functions,
in the order sin 1, cos 1, sin 2, cos 2, ...; sines only when odd) is chosen by
grouped cross-validation and the one-standard-error rule. Outside the fitted
range the law continues with its end slope, never periodically.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .base import BasisEstimator, column_domain

__all__ = ["SinusoidalBasis", "SinusoidalEstimator"]


def sinusoid_terms(n_terms: int, odd: bool, trend: bool = False
                   ) -> tuple[tuple[int, int], ...]:
    """``(kind, j)`` of the first ``n_terms`` functions; kind 0 = sin, 1 = cos, 2 = t (trend)."""
    if odd:
        terms = [(0, j) for j in range(1, n_terms + 1)]
    else:
        terms = [(i % 2, i // 2 + 1) for i in range(n_terms)]
    if trend:
        terms = [(2, 1), *terms[:n_terms - 1]]
    return tuple(terms)


@dataclass(frozen=True)
class SinusoidalBasis:
    """``sin(j w t)`` and ``cos(j w t)`` with ``t = (x - center) / half``.

    Attributes
    ----------
    lo, hi : float
        Fitted range, mapped to t in [-1, 1].
    terms : tuple of (kind, j)
        kind 0 for sine, 1 for cosine; j the harmonic.
    omega : float
        Fundamental angular frequency in t (pi / period).
    t0 : float or None
        If set, every function is shifted to vanish at t0 (Q(0) = 0).
    """

    lo: float
    hi: float
    terms: tuple[tuple[int, int], ...]
    omega: float
    t0: float | None = None

    @property
    def n_params(self) -> int:
        return len(self.terms)

    def _t(self, x: np.ndarray) -> np.ndarray:
        return (np.asarray(x, dtype=float) - 0.5 * (self.lo + self.hi)) / (0.5 * (self.hi -
                                                                               self.lo))

    def _phase(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        kind = np.array([k for k, _ in self.terms])
        freq = self.omega * np.array([j for _, j in self.terms], dtype=float)
        return kind, freq, np.outer(t, freq)

    @staticmethod
    def _values(kind: np.ndarray, t: np.ndarray, ph: np.ndarray) -> np.ndarray:
        return np.where(kind == 0, np.sin(ph), np.where(kind == 1, np.cos(ph), t[:, None]))

    def raw(self, x: np.ndarray) -> np.ndarray:
        t = self._t(x)
        kind, _, ph = self._phase(t)
        v = self._values(kind, t, ph)
        if self.t0 is not None:
            t0 = np.array([self.t0])
            v = v - self._values(kind, t0, self._phase(t0)[2])
        return v

    def raw_deriv(self, x: np.ndarray) -> np.ndarray:
        kind, freq, ph = self._phase(self._t(x))
        d = np.where(kind == 0, np.cos(ph) * freq, np.where(kind == 1, -np.sin(ph) * freq, 1.0))
        return d / (0.5 * (self.hi - self.lo))


class SinusoidalEstimator(BasisEstimator):
    """Law ``Q(kappa)`` as a sinusoidal-basis expansion scaled to the data (the paper's form).

    Parameters
    ----------
    n_terms : int or None, default None
        Number of basis functions; None chooses it by cross-validation among
        ``1..max_terms``.
    max_terms : int, default 10
        Most functions tried.
    period : float, default 2.0
        Fundamental period in units of the fitted range's width (> 1, so that
        the period's wrap-around lies outside the fitted range).
    trend : bool, default False
        Add a linear term before the sinusoids (False: the paper's pure
        sinusoidal expansion).
    odd : bool, default False
        Odd law (sines on the symmetric range).
    zero : bool, default True
        Q(0) = 0.
    cv, one_se, cv_scope :
        Model selection, as for :class:`~rodlaw.estimators.polynomial.PolynomialEstimator`.
    regress : {"moment", "curvature"}, default "moment"
        "moment": fit the moment as a function of the curvature (least squares in
        the moment; a noisy curvature biases the stiffness low, errors in
        variables). "curvature": fit the curvature as a function of the moment
        with the same basis and take the law as its inverse (unbiased when the
        noise is in the curvature; one column of X only; see
        :class:`~rodlaw.estimators.base.BasisEstimator`).

    Attributes
    ----------
    complexity_ : int
        Chosen number of basis functions (per column).
    domain_, cv_results_, coef_, n_parameters_ :
        As for the other built-in estimators.
    """

    _complexity_name = "n_terms"

    def __init__(self, n_terms: int | None = None, max_terms: int = 10, period: float = 2.0,
                 trend: bool = False, odd: bool = False, zero: bool = True, cv: Any = 5,
                 one_se: bool = True, cv_scope: str = "inside",
                 regress: str = "moment") -> None:
        self.n_terms = n_terms
        self.max_terms = max_terms
        self.period = period
        self.trend = trend
        self.odd = odd
        self.zero = zero
        self.cv = cv
        self.one_se = one_se
        self.cv_scope = cv_scope
        self.regress = regress

    def _candidates(self) -> list[int]:
        if not (isinstance(self.period, int | float) and self.period > 1 and
                np.isfinite(self.period)):
            raise ValueError(f"period must be a number > 1 (in units of the fitted range's "
                             f"width), got {self.period!r}")
        if self.n_terms is not None:
            if not (isinstance(self.n_terms, int | np.integer) and self.n_terms >= 1):
                raise ValueError(f"n_terms must be None or an integer >= 1, got {self.n_terms!r}")
            return [int(self.n_terms)]
        if not (isinstance(self.max_terms, int | np.integer) and self.max_terms >= 1):
            raise ValueError(f"max_terms must be an integer >= 1, got {self.max_terms!r}")
        return list(range(1, int(self.max_terms) + 1))

    def _column_params(self, complexity: int) -> int:
        return int(complexity)

    def _column_basis(self, x: np.ndarray, w: np.ndarray, complexity: int) -> SinusoidalBasis:
        lo, hi = column_domain(x, odd=self.odd, zero=self.zero)
        t0 = None
        if self.zero and not self.odd:
            t0 = (0.0 - 0.5 * (lo + hi)) / (0.5 * (hi - lo))
        # t spans a width of 2: the fundamental period 2 * period in t
        return SinusoidalBasis(lo, hi, sinusoid_terms(int(complexity), self.odd,
                                                      bool(self.trend)),
                               np.pi / float(self.period), t0)
