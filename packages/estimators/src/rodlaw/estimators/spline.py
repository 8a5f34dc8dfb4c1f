"""SplineEstimator: a regression spline with knots chosen from the data.

Each column's law is a B-spline of degree ``degree`` (cubic by default) on
``n_knots`` knots spanning the fitted range, placed at weighted quantiles of the
curvatures (``knots="quantile"``, so knots follow the data) or uniformly. The
basis is scikit-learn's :class:`~sklearn.preprocessing.SplineTransformer` basis
(the same knot padding beyond the range), evaluated with
:meth:`scipy.interpolate.BSpline.design_matrix` because the cross-validation
refits it many times. The number of knots is chosen by grouped
cross-validation and the one-standard-error rule.

The candidates run from a straight line (a linear spline on the range's ends)
through cubic splines on 2, 3, ... knots; ``complexity_`` is the basis size
(functions per column). ``natural=True`` makes the spline natural (second
derivative zero at both ends for a cubic), so that it joins its linear
extension beyond the fitted range smoothly. The options are
linear constraints on the B-spline coefficients, applied through an
orthonormal null-space basis: ``odd=True`` (knots symmetric about 0,
``c_j = -c_{n-1-j}``), ``zero=True`` (``Q(0) = 0``), or without either a zero
at the range's start so that the model's intercept carries the constant.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.interpolate import BSpline

from .base import BasisEstimator, column_domain

__all__ = ["BSplineBasis", "SplineEstimator", "bspline_design", "constrained_null",
           "padded_knots", "weighted_quantiles"]


def weighted_quantiles(x: np.ndarray, w: np.ndarray, levels: np.ndarray) -> np.ndarray:
    """Weighted quantiles by the inverted empirical CDF (a weight-k sample = k copies).

    Parameters
    ----------
    x, w : ndarray of shape (n,)
        Values and positive weights.
    levels : ndarray
        Levels in [0, 1].
    """
    order = np.argsort(x, kind="stable")
    xs, cw = x[order], np.cumsum(w[order])
    idx = np.searchsorted(cw, levels * cw[-1] * (1 - 1e-12), side="left")
    return xs[np.clip(idx, 0, xs.size - 1)]


def padded_knots(base: np.ndarray, degree: int) -> np.ndarray:
    """The knot vector with ``degree`` equally spaced knots added beyond each end.

    The same padding as :class:`~sklearn.preprocessing.SplineTransformer`.
    """
    d0, d1 = base[1] - base[0], base[-1] - base[-2]
    left = base[0] - d0 * np.arange(degree, 0, -1)
    right = base[-1] + d1 * np.arange(1, degree + 1)
    return np.concatenate([left, base, right])


def _dedupe(knots: np.ndarray, span: float) -> np.ndarray:
    knots = np.unique(knots)
    keep = np.concatenate([[True], np.diff(knots) > 1e-9 * span])
    return knots[keep]


@dataclass(frozen=True)
class BSplineBasis:
    """B-splines on the knot vector ``t`` (padded), restricted by linear constraints.

    The column's functions are ``B(x) @ N``, with ``B`` the B-spline design and
    ``N`` an orthonormal basis of the coefficient vectors that satisfy the
    constraints (natural ends, Q(0) = 0, odd symmetry, or a zero at ``lo`` to
    leave the constant to the model's intercept).

    Attributes
    ----------
    lo, hi : float
        Fitted range (the first and last base knot).
    t : ndarray
        Full (padded) knot vector.
    degree : int
    null : ndarray of shape (n_bsplines, n_params)
        ``N``.
    """

    lo: float
    hi: float
    t: np.ndarray
    degree: int
    null: np.ndarray

    @property
    def n_params(self) -> int:
        return int(self.null.shape[1])

    def raw(self, x: np.ndarray) -> np.ndarray:
        return bspline_design(np.asarray(x, dtype=float), self.t, self.degree) @ self.null

    def raw_deriv(self, x: np.ndarray) -> np.ndarray:
        return bspline_design(np.asarray(x, dtype=float), self.t, self.degree, 1) @ self.null


def bspline_design(x: np.ndarray, t: np.ndarray, degree: int, nu: int = 0) -> np.ndarray:
    """B-spline design matrix (or its ``nu``-th derivative), shape (len(x), len(t) - degree - 1)."""
    if nu == 0:
        return BSpline.design_matrix(x, t, degree, extrapolate=True).toarray()
    n = t.size - degree - 1
    return BSpline(t, np.eye(n), degree, extrapolate=True).derivative(nu)(x)


def constrained_null(constraints: np.ndarray, n: int) -> np.ndarray:
    """Orthonormal basis (n, n - rank) of the vectors c with ``constraints @ c = 0``."""
    if constraints.shape[0] == 0:
        return np.eye(n)
    _, sv, vt = np.linalg.svd(constraints)
    rank = int(np.sum(sv > 1e-10 * sv[0]))
    return vt[rank:].T


class SplineEstimator(BasisEstimator):
    """Law ``Q(kappa)`` as a regression spline with data-chosen knots.

    Parameters
    ----------
    n_knots : int or None, default None
        Number of knots including the two ends (``n_knots + degree - 1``
        B-splines before the natural/odd/zero constraints: a cubic with ``zero``
        has ``n_knots + 1`` functions, a natural one ``n_knots - 1``); None
        chooses it by cross-validation among ``2..max_knots`` (odd counts 3, 5,
        ... with ``odd``, the knots symmetric about 0), with a straight line as
        the simplest candidate.
    max_knots : int, default 16
        Most knots tried.
    degree : int, default 3
        Spline degree (>= 1).
    knots : {"uniform", "quantile"}, default "uniform"
        Knot placement: weighted quantiles of the curvatures (of |kappa| when
        odd, mirrored), or uniform over the fitted range.
    natural : bool, default False
        Natural spline: derivatives of order (degree+1)/2 .. degree-1 vanish at
        both ends (Q'' = 0 for a cubic), so the spline runs into its linear
        extension smoothly (C2), at the price of a bias where the law curves at
        the ends (a stiffening law). Needs an odd degree.
    odd, zero, cv, one_se, cv_scope :
        As for :class:`~rodlaw.estimators.polynomial.PolynomialEstimator`.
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
        Chosen basis size: spline functions per column (its degrees of freedom);
        1 is the straight line (a linear spline on the two ends).
    n_knots_, degree_ : int
        Knots (including both ends) and degree of the chosen spline.
    knots_ : ndarray or list of ndarray
        Base knots of the fit (per column for k > 1).
    domain_, cv_results_, coef_, n_parameters_ :
        As for the other built-in estimators.
    """

    _complexity_name = "basis_size"
    _cv_fixed_basis = False  # each fold places its own knots on its training data

    def __init__(self, n_knots: int | None = None, max_knots: int = 16, degree: int = 3,
                 knots: str = "uniform", natural: bool = False, odd: bool = False,
                 zero: bool = True, cv: Any = 5, one_se: bool = True,
                 cv_scope: str = "inside",
                 regress: str = "moment") -> None:
        self.n_knots = n_knots
        self.max_knots = max_knots
        self.degree = degree
        self.knots = knots
        self.natural = natural
        self.odd = odd
        self.zero = zero
        self.cv = cv
        self.one_se = one_se
        self.cv_scope = cv_scope
        self.regress = regress

    def _size(self, degree: int, n_knots: int) -> int:
        """Basis functions per column of a spline of this degree on ``n_knots`` base knots."""
        natural = (degree - 1) // 2 if self.natural else 0  # constraints per end
        if self.odd:
            q = (n_knots + 1) // 2  # base knots 0..hi on each side
            return (2 * q - 1 + degree - 1) // 2 - natural
        return n_knots + degree - 2 - 2 * natural

    def _specs(self) -> dict[int, tuple[int, int]]:
        """Candidate basis size -> (degree, n_knots), from simplest (a straight line) up."""
        if not (isinstance(self.degree, int | np.integer) and self.degree >= 1):
            raise ValueError(f"degree must be an integer >= 1, got {self.degree!r}")
        if self.natural and self.degree % 2 == 0:
            raise ValueError(f"natural=True needs an odd degree (1, 3, 5, ...), got degree="
                             f"{self.degree}; use natural=False for even degrees")
        if self.knots not in ("quantile", "uniform"):
            raise ValueError(f"knots must be 'quantile' or 'uniform', got {self.knots!r}")
        start, step = (3, 2) if self.odd else (2, 1)
        if self.n_knots is not None:
            if not (isinstance(self.n_knots, int | np.integer) and self.n_knots >= start):
                raise ValueError(f"n_knots must be None or an integer >= {start}, got "
                                 f"{self.n_knots!r}")
            counts = [int(self.n_knots)]
        else:
            if not (isinstance(self.max_knots, int | np.integer) and self.max_knots >= start):
                raise ValueError(f"max_knots must be an integer >= {start}, got "
                                 f"{self.max_knots!r}")
            counts = list(range(start, int(self.max_knots) + 1, step))
        specs = {self._size(int(self.degree), m): (int(self.degree), m) for m in counts}
        specs = {p: v for p, v in specs.items() if p >= 1}
        if self.n_knots is None and 1 not in specs:
            specs[1] = (1, start)  # the straight line, simplest of all
        return dict(sorted(specs.items()))

    def _candidates(self) -> list[int]:
        return list(self._specs())

    def _column_params(self, complexity: int) -> int:
        return int(complexity)

    def _base_knots(self, x: np.ndarray, w: np.ndarray, n_knots: int, lo: float, hi: float
                    ) -> np.ndarray:
        span = hi - lo
        if self.odd:
            m = (n_knots + 1) // 2
            levels = np.linspace(0.0, 1.0, m)[1:-1]
            inner = (weighted_quantiles(np.abs(x), w, levels) if self.knots == "quantile"
                     else levels * hi)
            half = _dedupe(np.concatenate([[0.0], inner, [hi]]), span)
            half = half[(half >= 0) & (half <= hi)]
            return np.concatenate([-half[:0:-1], half])
        levels = np.linspace(0.0, 1.0, n_knots)[1:-1]
        inner = (weighted_quantiles(x, w, levels) if self.knots == "quantile"
                 else lo + levels * span)
        return _dedupe(np.concatenate([[lo], inner[(inner > lo) & (inner < hi)], [hi]]), span)

    def _column_basis(self, x: np.ndarray, w: np.ndarray, complexity: int) -> BSplineBasis:
        lo, hi = column_domain(x, odd=self.odd, zero=self.zero)
        d, n_knots = self._specs()[int(complexity)]
        base = self._base_knots(x, w, n_knots, lo, hi)
        t = padded_knots(base, d)
        n = t.size - d - 1
        rows = []
        if self.natural or d < self.degree:
            ends = np.array([lo, hi])
            rows += [bspline_design(ends, t, d, nu) for nu in range((d + 1) // 2, d)]
        if self.odd:
            pair = np.zeros((n // 2 + n % 2, n))
            idx = np.arange(n // 2)
            pair[idx, idx] = 1.0
            pair[idx, n - 1 - idx] = 1.0
            if n % 2:
                pair[-1, n // 2] = 1.0
            rows.append(pair)
        elif self.zero:
            rows.append(bspline_design(np.zeros(1), t, d))
        else:
            rows.append(bspline_design(np.array([lo]), t, d))  # the intercept holds Q(lo)
        return BSplineBasis(lo, hi, t, d, constrained_null(np.vstack(rows), n))

    def _set_fitted(self, X: np.ndarray, model: Any, *args: Any) -> None:
        super()._set_fitted(X, model, *args)
        knots = [b.t[b.degree:b.t.size - b.degree] for b in model.bases]
        self.knots_ = knots[0] if len(knots) == 1 else knots
        self.n_knots_ = int(knots[0].size)
        self.degree_ = int(model.bases[0].degree)
