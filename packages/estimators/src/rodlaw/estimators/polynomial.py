"""PolynomialEstimator: an orthogonal polynomial basis (Legendre or Chebyshev) on the scaled range.

Each column's curvature is mapped to ``t in [-1, 1]`` over its fitted range
(``t = (kappa - center) / half``) and the law is ``Q = sum_j c_j P_j(t)``, with
``P_j`` Legendre or Chebyshev polynomials (well conditioned, unlike raw
monomials). ``odd=True`` keeps the odd degrees on the symmetric range
``[-max|kappa|, max|kappa|]``; ``zero=True`` uses ``P_j(t) - P_j(t0)`` with t0
the image of kappa = 0, so Q(0) = 0 exactly. The degree is chosen by grouped
cross-validation and the one-standard-error rule.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.polynomial import chebyshev, legendre

from .base import BasisEstimator, column_domain

__all__ = ["POLYNOMIAL_KINDS", "OrthoPolyBasis", "PolynomialEstimator"]

#: The orthogonal polynomial families by name: (Vandermonde matrix, derivative) functions.
POLYNOMIAL_KINDS = {"legendre": (legendre.legvander, legendre.legder),
          "chebyshev": (chebyshev.chebvander, chebyshev.chebder)}


@dataclass(frozen=True)
class OrthoPolyBasis:
    """Orthogonal polynomials ``P_j((x - center) / half)`` of the given degrees.

    Attributes
    ----------
    lo, hi : float
        Fitted range (the map sends it to [-1, 1]).
    degrees : tuple of int
        Degrees of the basis functions (>= 1; the constant is the model's intercept).
    kind : {"legendre", "chebyshev"}
    t0 : float or None
        If set, every function is shifted to vanish at t0 (Q(0) = 0).
    """

    lo: float
    hi: float
    degrees: tuple[int, ...]
    kind: str = "legendre"
    t0: float | None = None

    @property
    def n_params(self) -> int:
        return len(self.degrees)

    @property
    def center(self) -> float:
        return 0.5 * (self.lo + self.hi)

    @property
    def half(self) -> float:
        return 0.5 * (self.hi - self.lo)

    def _vander(self, t: np.ndarray) -> np.ndarray:
        return POLYNOMIAL_KINDS[self.kind][0](t, max(self.degrees))

    def raw(self, x: np.ndarray) -> np.ndarray:
        t = (np.asarray(x, dtype=float) - self.center) / self.half
        v = self._vander(t)[:, list(self.degrees)]
        if self.t0 is not None:
            v = v - self._vander(np.array([self.t0]))[:, list(self.degrees)]
        return v

    def raw_deriv(self, x: np.ndarray) -> np.ndarray:
        t = (np.asarray(x, dtype=float) - self.center) / self.half
        m = max(self.degrees)
        # (m, m + 1): the derivative of each P_j
        d_coef = POLYNOMIAL_KINDS[self.kind][1](np.eye(m + 1), axis=0)
        v = self._vander(t)[:, :m] @ d_coef if m > 0 else np.zeros((t.size, 1))
        return v[:, list(self.degrees)] / self.half


def poly_degrees(degree: int, odd: bool) -> tuple[int, ...]:
    """Degrees 1..degree (odd ones only with ``odd``)."""
    return tuple(j for j in range(1, degree + 1) if not odd or j % 2 == 1)


def scaled_poly_basis(x: np.ndarray, degrees: tuple[int, ...], *, kind: str, odd: bool,
                      zero: bool) -> OrthoPolyBasis:
    """An :class:`OrthoPolyBasis` on the fitted range of ``x`` with the odd/zero options."""
    lo, hi = column_domain(x, odd=odd, zero=zero)
    t0 = None
    if zero and not odd:
        t0 = (0.0 - 0.5 * (lo + hi)) / (0.5 * (hi - lo))
    return OrthoPolyBasis(lo, hi, degrees, kind, t0)


class PolynomialEstimator(BasisEstimator):
    """Law ``Q(kappa)`` as an orthogonal polynomial on the scaled curvature range.

    Parameters
    ----------
    degree : int or None, default None
        Polynomial degree; None chooses it by cross-validation among
        ``1..max_degree`` (odd degrees only with ``odd``).
    max_degree : int, default 10
        Largest degree tried.
    kind : {"legendre", "chebyshev"}, default "legendre"
        Orthogonal family.
    odd : bool, default False
        Odd law Q(-kappa) = -Q(kappa) (odd degrees on the symmetric range).
    zero : bool, default True
        Q(0) = 0 (no constant term).
    cv : int, splitter or iterable of (train, test), default 5
        Cross-validation folds (grouped by load case, see ``fit``).
    one_se : bool, default True
        One-standard-error rule (the smallest degree within one standard error).
    cv_scope : {"inside", "all"}, default "inside"
        Score only held-out samples inside the training fold's range, or all.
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
        Chosen degree.
    n_parameters_ : int
        Number of coefficients.
    domain_ : (float, float) or ndarray of shape (k, 2)
        Fitted curvature range (per column for k > 1).
    cv_results_ : dict of ndarray
        ``complexity`` (degrees tried), ``mean_cv_error``, ``std_error``,
        ``chosen``, ``fold_errors`` (candidates x folds), ``scheme``.
    coef_ : ndarray
        Coefficients of the Legendre/Chebyshev basis (intercept first if any).
    """

    _complexity_name = "degree"

    def __init__(self, degree: int | None = None, max_degree: int = 10, kind: str = "legendre",
                 odd: bool = False, zero: bool = True, cv: Any = 5, one_se: bool = True,
                 cv_scope: str = "inside",
                 regress: str = "moment") -> None:
        self.degree = degree
        self.max_degree = max_degree
        self.kind = kind
        self.odd = odd
        self.zero = zero
        self.cv = cv
        self.one_se = one_se
        self.cv_scope = cv_scope
        self.regress = regress

    def _candidates(self) -> list[int]:
        if self.kind not in POLYNOMIAL_KINDS:
            raise ValueError(f"kind must be 'legendre' or 'chebyshev', got {self.kind!r}")
        if self.degree is not None:
            if not (isinstance(self.degree, int | np.integer) and self.degree >= 1):
                raise ValueError(f"degree must be None or an integer >= 1, got {self.degree!r}")
            if self.odd and self.degree % 2 == 0:
                raise ValueError(f"degree must be odd with odd=True, got {self.degree}")
            return [int(self.degree)]
        if not (isinstance(self.max_degree, int | np.integer) and self.max_degree >= 1):
            raise ValueError(f"max_degree must be an integer >= 1, got {self.max_degree!r}")
        return [d for d in range(1, int(self.max_degree) + 1) if not self.odd or d % 2 == 1]

    def _column_params(self, complexity: int) -> int:
        return len(poly_degrees(complexity, self.odd))

    def _column_basis(self, x: np.ndarray, w: np.ndarray, complexity: int) -> OrthoPolyBasis:
        return scaled_poly_basis(x, poly_degrees(complexity, self.odd), kind=self.kind,
                                 odd=self.odd, zero=self.zero)
