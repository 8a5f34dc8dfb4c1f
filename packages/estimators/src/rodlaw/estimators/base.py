"""Shared machinery of the built-in law estimators (scikit-learn regressors).

Every built-in estimator fits ``moment = Q(kappa)`` as a linear combination of
basis functions of the curvature, one additive block per column of X (so X of
shape (n, k) gives ``Q = c0 + sum_j g_j(x_j)``), by weighted least squares
(:class:`~rodlaw.estimators.ridge.RidgeEstimator` adds a penalty). This module
holds what they share:

* input validation (a clear ``ValueError`` for bad input, never a silent fit);
* the options ``odd`` (``Q(-kappa) = -Q(kappa)``, through an odd basis) and
  ``zero`` (``Q(0) = 0``, through a basis that vanishes at 0), and sample weights;
* the fitted range ``domain_`` and the linear extension beyond it: each
  column's basis continues with its end slope outside the range it was fitted
  on, so predictions never oscillate there (:class:`~rodlaw.estimators.law.FittedLaw`
  warns as well);
* model selection by cross-validation with folds grouped by load case and the
  one-standard-error rule (:mod:`rodlaw.estimators.selection`);
* ``derivative``, ``predict_band`` (an analytic confidence band), ``to_law``;
* :func:`from_samples`, which turns rodlaw.rod ``LawSamples`` into fit arguments;
* the errors-in-variables option ``regress="curvature"`` (below).

Errors in variables
-------------------
The inverse rod problem gives a moment that is nearly noise-free (the moment-arm
identity uses only the positions and the loads) and a curvature that carries the
noise of a double differentiation. Least squares of the moment on that noisy
curvature (``regress="moment"``, the default) attenuates the slope: for a linear
law the fitted stiffness is ``EI * var(kappa) / (var(kappa) + sigma_kappa^2)``,
biased low. ``regress="curvature"`` swaps the roles: the same basis family fits
``kappa = G(moment)`` (the noise is then in the regressand, where least squares
expects it) and the law is its inverse ``Q = G^-1``, evaluated by a safeguarded
Newton iteration (:class:`~rodlaw.estimators.law.FittedLaw`). ``predict``,
``derivative`` (``1 / G'(Q)``), ``domain_`` (``(G(m_lo), G(m_hi))``, the curvature
range of the fitted moment range), ``predict_band`` (the band of G mapped through
the inverse to first order) and ``to_law`` keep their meaning for Q(kappa);
``model_``, ``coef_``, ``complexity_``, ``cv_results_`` describe G, and
``curvature_law_`` is G itself (a FittedLaw of the moment). A G that is not
strictly increasing has no inverse: ``fit`` warns :class:`NotMonotoneWarning`,
``monotone_`` is False, and ``predict``/``derivative``/``predict_band``/``to_law``
raise :class:`rodlaw.rod.NotInvertibleError`.

Conventions
-----------
``sample_weight`` enters as weighted least squares, ``sum w_i (Q(x_i) - q_i)^2``
(an integer weight is the same as repeating the sample, and a zero weight the
same as leaving it out). The confidence band treats the weights as relative
precisions, ``Var(q_i) = sigma^2 / w_i``, with sigma estimated from the weighted
residuals, so it does not depend on the scale of the weights.

With ``zero=True`` the fitted range always includes kappa = 0 (where the law is
pinned); with ``odd=True`` it is symmetric, ``[-max|kappa|, max|kappa|]``.
"""

from __future__ import annotations

import logging
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from scipy import linalg
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.utils.validation import _check_sample_weight, check_is_fitted, validate_data

from rodlaw.rod import NotInvertibleError

from .law import FittedLaw
from .selection import Folds, fold_summary, make_folds, one_se_rule
from .warnings import NotMonotoneWarning

__all__ = ["AdditiveModel", "BasisEstimator", "Candidate", "ColumnBasis", "column_domain",
           "from_samples"]

log = logging.getLogger("rodlaw.estimators")

_RANK_RTOL = 1e-11
# early stop of the CV scan: after this many consecutive candidates whose mean CV error
# exceeds _PATIENCE_FACTOR x (best + its standard error), richer ones are not evaluated
_PATIENCE = 4
_PATIENCE_FACTOR = 2.0
_REGRESS = ("moment", "curvature")


# --------------------------------------------------------------------------- bases
class ColumnBasis(Protocol):
    """Basis functions of one column of X, fitted on the range [lo, hi].

    ``raw`` and ``raw_deriv`` are only evaluated inside [lo, hi]; outside, the
    basis continues linearly with its end values and slopes (:func:`column_design`).
    """

    lo: float
    hi: float

    @property
    def n_params(self) -> int:
        """Number of basis functions (columns of the design block)."""
        ...

    def raw(self, x: np.ndarray) -> np.ndarray:
        """Basis values at ``x`` (1/length), shape (n,) -> (n, n_params)."""
        ...

    def raw_deriv(self, x: np.ndarray) -> np.ndarray:
        """Basis derivatives d/dx at ``x``, shape (n,) -> (n, n_params)."""
        ...


def column_domain(x: np.ndarray, *, odd: bool, zero: bool) -> tuple[float, float]:
    """The range a column's law is fitted on: the data's range, with 0 (``zero``) or mirrored.

    Parameters
    ----------
    x : ndarray of shape (n,)
        Curvatures of one column (1/length).
    odd, zero : bool
        The estimator's options.

    Returns
    -------
    (lo, hi) : tuple of float
    """
    if odd:
        half = float(np.max(np.abs(x)))
        return -half, half
    lo, hi = float(np.min(x)), float(np.max(x))
    if zero:
        lo, hi = min(lo, 0.0), max(hi, 0.0)
    return lo, hi


def column_design(basis: ColumnBasis, x: np.ndarray) -> np.ndarray:
    """Design block of one column, continued linearly with the end slopes outside [lo, hi].

    Parameters
    ----------
    basis : ColumnBasis
    x : ndarray of shape (n,)

    Returns
    -------
    ndarray of shape (n, basis.n_params)
    """
    c = np.clip(x, basis.lo, basis.hi)
    a = basis.raw(c)
    for end, outside in ((basis.lo, x < basis.lo), (basis.hi, x > basis.hi)):
        if outside.any():
            a[outside] += (x[outside] - end)[:, None] * basis.raw_deriv(np.array([end]))
    return a


def column_design_deriv(basis: ColumnBasis, x: np.ndarray) -> np.ndarray:
    """d/dx of :func:`column_design` (the end slope outside [lo, hi]), shape (n, n_params)."""
    return basis.raw_deriv(np.clip(x, basis.lo, basis.hi))


@dataclass(frozen=True)
class AdditiveModel:
    """``Q(X) = c0 + sum_j B_j(x_j) c_j``: an optional intercept and one basis block per column.

    Attributes
    ----------
    bases : tuple of ColumnBasis
        One per column of X.
    intercept : bool
        Whether the first coefficient is a constant term.
    coef : ndarray of shape (n_params,)
        Coefficients (intercept first), set after a fit (empty before).
    """

    bases: tuple[Any, ...]
    intercept: bool
    coef: np.ndarray = field(default_factory=lambda: np.empty(0))

    @property
    def n_params(self) -> int:
        """Total number of coefficients."""
        return int(self.intercept) + sum(b.n_params for b in self.bases)

    def _blocks(self) -> list[slice]:
        start, out = int(self.intercept), []
        for b in self.bases:
            out.append(slice(start, start + b.n_params))
            start += b.n_params
        return out

    def design(self, X: np.ndarray) -> np.ndarray:
        """Design matrix of shape (n, n_params) for X of shape (n, k)."""
        parts = [np.ones((X.shape[0], 1))] if self.intercept else []
        parts += [column_design(b, X[:, j]) for j, b in enumerate(self.bases)]
        return np.hstack(parts)

    def design_deriv(self, X: np.ndarray, j: int) -> np.ndarray:
        """d(design)/d x_j, shape (n, n_params) (zero outside column j's block)."""
        d = np.zeros((X.shape[0], self.n_params))
        d[:, self._blocks()[j]] = column_design_deriv(self.bases[j], X[:, j])
        return d

    def with_coef(self, coef: np.ndarray) -> AdditiveModel:
        """The same bases with coefficients ``coef``."""
        return AdditiveModel(self.bases, self.intercept, np.asarray(coef, dtype=float))

    def predict(self, X: np.ndarray) -> np.ndarray:
        """Q at X of shape (n, k), shape (n,)."""
        return self.design(X) @ self.coef

    def derivative(self, X: np.ndarray) -> np.ndarray:
        """Partial derivatives dQ/dx_j, shape (n, k)."""
        out = np.empty(X.shape)
        for j, (b, sl) in enumerate(zip(self.bases, self._blocks(), strict=True)):
            out[:, j] = column_design_deriv(b, X[:, j]) @ self.coef[sl]
        return out

    def column_law(self) -> _ColumnEvaluator:
        """Q and dQ/dkappa of a one-column model, inside its range (for :class:`FittedLaw`)."""
        if len(self.bases) != 1:
            raise ValueError(f"to_law needs a fit on one column of X (k = 1), got k = "
                             f"{len(self.bases)} columns")
        c0 = float(self.coef[0]) if self.intercept else 0.0
        return _ColumnEvaluator(self.bases[0], c0, self.coef[int(self.intercept):].copy())


@dataclass(frozen=True)
class _ColumnEvaluator:
    """Pure evaluation of a one-column law inside its range: kappa -> (Q, dQ/dkappa)."""

    basis: Any
    c0: float
    coef: np.ndarray

    def __call__(self, kappa: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        k = np.asarray(kappa, dtype=float)
        return self.c0 + self.basis.raw(k) @ self.coef, self.basis.raw_deriv(k) @ self.coef


# --------------------------------------------------------------------------- least squares
@dataclass(frozen=True)
class LeastSquares:
    """A weighted linear least-squares fit ``min sum w_i (A_i c - y_i)^2``.

    Attributes
    ----------
    coef : ndarray of shape (p,)
    cov_unscaled : ndarray of shape (p, p)
        ``(A^T W A)^-1``; times sigma^2 it is the coefficients' covariance.
    sigma2 : float
        ``sum w r^2 / (n - p)`` (NaN when n = p).
    dof : int
        Residual degrees of freedom ``n - p``.
    """

    coef: np.ndarray
    cov_unscaled: np.ndarray
    sigma2: float
    dof: int


def weighted_lstsq(A: np.ndarray, y: np.ndarray, w: np.ndarray) -> LeastSquares | None:
    """Weighted least squares by pivoted QR; None when the design is (numerically) rank deficient.

    Parameters
    ----------
    A : ndarray of shape (n, p)
    y, w : ndarray of shape (n,)
        Targets and positive weights.
    """
    n, p = A.shape
    if n < p or p == 0:
        return None
    sw = np.sqrt(w)
    q, r, perm = linalg.qr(A * sw[:, None], mode="economic", pivoting=True)
    d = np.abs(np.diag(r))
    if d[-1] <= _RANK_RTOL * d[0] * max(n, p):
        return None
    r_inv = linalg.solve_triangular(r, np.eye(p))
    coef = np.empty(p)
    coef[perm] = r_inv @ (q.T @ (sw * y))
    res = y - A @ coef
    dof = n - p
    sigma2 = float(np.sum(w * res * res) / dof) if dof > 0 else float("nan")
    cov = np.empty((p, p))
    cov[np.ix_(perm, perm)] = r_inv @ r_inv.T
    return LeastSquares(coef, cov, sigma2, dof)


def rounding_floor(y: np.ndarray) -> float:
    """CV errors (mean squares) below ``(1e-10 * range of y)^2`` are rounding: all equal."""
    return float((1e-10 * np.ptp(y)) ** 2)


@dataclass(frozen=True)
class Candidate:
    """A fit at one complexity: the model, its coefficients' covariance and noise estimate."""

    model: AdditiveModel
    coef_cov: np.ndarray
    sigma2: float
    dof: float
    complexity: Any

    def band(self, X: np.ndarray, level: float) -> tuple[np.ndarray, np.ndarray]:
        """Pointwise Student-t band of this fit at X (n, k)."""
        if not (self.dof > 0 and np.isfinite(self.sigma2)):
            raise ValueError("no residual degrees of freedom left to estimate the noise: the "
                             "band needs more samples than parameters")
        a = self.model.design(X)
        var = np.einsum("ij,jk,ik->i", a, self.coef_cov, a)
        from scipy import stats  # lazily: scipy.stats costs about 1 s to import

        half = stats.t.ppf(0.5 + level / 2, self.dof) * np.sqrt(np.maximum(var, 0.0))
        q = a @ self.model.coef
        return q - half, q + half


# --------------------------------------------------------------------------- validation
def _as_2d(X: Any) -> Any:
    """A 1-D X (curvatures of one column) becomes (n, 1); anything else is passed on."""
    arr = np.asarray(X) if not hasattr(X, "shape") else X
    if getattr(arr, "ndim", 2) == 1:
        return np.asarray(arr).reshape(-1, 1)
    return X


def _optional_vector(v: Any, n: int, name: str) -> np.ndarray | None:
    if v is None:
        return None
    arr = np.asarray(v)
    if arr.ndim != 1 or arr.shape[0] != n:
        raise ValueError(f"{name} must be a 1-D array with one entry per sample ({n}), "
                         f"got shape {arr.shape}")
    if arr.dtype.kind in "fc" and not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite (no NaN or infinity)")
    return arr


# --------------------------------------------------------------------------- estimator
class BasisEstimator(RegressorMixin, BaseEstimator):
    """Base of the built-in estimators: a linear basis per column, chosen by grouped CV.

    Subclasses define ``_complexity_name``, ``_candidates()`` (complexities from
    simplest to richest), ``_column_basis(x, w, complexity)`` and
    ``_column_params(complexity)``. Subclasses' ``__init__`` store their
    parameters only; these always include ``odd``, ``zero``, ``cv``, ``one_se``
    and ``cv_scope``:

    odd : bool
        Odd law ``Q(-kappa) = -Q(kappa)`` through an odd basis (implies Q(0) = 0).
    zero : bool
        ``Q(0) = 0`` through a basis that vanishes at 0 (no constant term). Without
        ``odd`` or ``zero`` the model has an intercept.
    cv : int, splitter or iterable of (train, test)
        Folds (see :func:`rodlaw.estimators.selection.make_folds`).
    one_se : bool
        One-standard-error rule (True) or the smallest CV error (False).
    cv_scope : {"inside", "all"}
        "inside" scores only held-out samples inside the training fold's fitted
        range (outside it the law is flagged and extended linearly, so
        extrapolation is not what the CV should judge); "all" scores every
        held-out sample.

    The built-in estimators also take ``regress`` (a subclass without it behaves
    as ``"moment"``):

    regress : {"moment", "curvature"}
        Fit the moment on the curvature, or the curvature on the moment with the
        law as the inverse (errors in variables, see the module notes).
    """

    _complexity_name = "complexity"
    _cv_fixed_basis = True  # CV refits coefficients on the final basis (False: rebuild it)

    # -- hooks --------------------------------------------------------------
    def _candidates(self) -> list[Any]:  # pragma: no cover - abstract
        raise NotImplementedError

    def _column_basis(self, x: np.ndarray, w: np.ndarray, complexity: Any) -> Any:
        raise NotImplementedError  # pragma: no cover - abstract

    def _column_params(self, complexity: Any) -> int:
        raise NotImplementedError  # pragma: no cover - abstract

    def _label(self) -> str:
        return f"{self._complexity_name}={self.complexity_}"

    def _intercept(self) -> bool:
        return not (self.odd or self.zero)

    def _params_of(self, complexity: Any, k: int) -> int:
        return int(self._intercept()) + k * self._column_params(complexity)

    # -- validation ------------------------------------------------------------
    def _validate_options(self) -> None:
        for name in ("odd", "zero", "one_se"):
            if not isinstance(getattr(self, name), bool | np.bool_):
                raise ValueError(f"{name} must be True or False, got {getattr(self, name)!r}")
        if self.cv_scope not in ("inside", "all"):
            raise ValueError(f"cv_scope must be 'inside' or 'all', got {self.cv_scope!r}")
        if not (isinstance(self._regress(), str) and self._regress() in _REGRESS):
            raise ValueError(f"regress must be 'moment' or 'curvature', got {self._regress()!r}")

    def _regress(self) -> Any:
        return getattr(self, "regress", "moment")

    def _inverted(self) -> bool:
        """True after a ``regress="curvature"`` fit (the law is the inverse of ``model_``)."""
        return getattr(self, "curvature_law_", None) is not None

    def _validate_fit(self, X: Any, y: Any, sample_weight: Any, groups: Any, s: Any
                      ) -> tuple[np.ndarray, ...]:
        self._validate_options()
        X, y = validate_data(self, _as_2d(X), y, dtype=np.float64, y_numeric=True,
                             ensure_min_samples=2, ensure_all_finite=True)
        n = X.shape[0]
        w = _check_sample_weight(sample_weight, X, dtype=np.float64, ensure_non_negative=True,
                                 allow_all_zero_weights=True)
        if not np.all(np.isfinite(w)):
            raise ValueError("sample_weight must be finite (no NaN or infinity)")
        if not np.any(w > 0):
            raise ValueError("sample_weight must have at least one positive weight: all "
                             "weights are zero")
        groups = _optional_vector(groups, n, "groups")
        s = _optional_vector(s, n, "s")
        if s is not None:
            s = s.astype(float)
        return X, y, w, groups, s

    def _check_identifiable(self, X: np.ndarray) -> None:
        for j in range(X.shape[1]):
            if np.ptp(X[:, j]) == 0:
                what = "all curvatures are equal" if X.shape[1] == 1 else (
                    f"column {j} of X is constant")
                raise ValueError(
                    f"{type(self).__name__}: {what} (X = {X[0, j]!r} for every sample with "
                    "positive weight), so the law's shape is not identifiable: give samples "
                    "over a range of curvatures (several loads or stations)")

    def _validate_predict(self, X: Any) -> np.ndarray:
        check_is_fitted(self, "model_")
        if self.n_features_in_ == 1:
            X = _as_2d(X)
        return validate_data(self, X, dtype=np.float64, reset=False, ensure_all_finite=True)

    # -- fitting --------------------------------------------------------------
    def _model(self, X: np.ndarray, w: np.ndarray, complexity: Any) -> AdditiveModel:
        bases = tuple(self._column_basis(X[:, j], w, complexity) for j in range(X.shape[1]))
        return AdditiveModel(bases, self._intercept())

    def _fit_fixed(self, X: np.ndarray, y: np.ndarray, w: np.ndarray, complexity: Any
                   ) -> tuple[AdditiveModel, LeastSquares] | None:
        model = self._model(X, w, complexity)
        ls = weighted_lstsq(model.design(X), y, w)
        if ls is None:
            return None
        return model.with_coef(ls.coef), ls

    def _inside(self, X_test: np.ndarray, X_train: np.ndarray) -> np.ndarray:
        if self.cv_scope == "all":
            return np.ones(X_test.shape[0], dtype=bool)
        ok = np.ones(X_test.shape[0], dtype=bool)
        for j in range(X_test.shape[1]):
            lo, hi = column_domain(X_train[:, j], odd=self.odd, zero=self.zero)
            span = hi - lo
            ok &= (X_test[:, j] >= lo - 1e-12 * span) & (X_test[:, j] <= hi + 1e-12 * span)
        return ok

    def _scored(self, X: np.ndarray, w: np.ndarray, folds: Folds
                ) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Per fold: training rows, scored test rows (inside the training range), their weights."""
        out = []
        for train, test in folds.splits:
            t = test[self._inside(X[test], X[train])]
            out.append((train, t, w[t]))
        return out

    def _fold_errors(self, X: np.ndarray, y: np.ndarray, w: np.ndarray,
                     candidates: list[Any], scored: list[Any]) -> np.ndarray:
        """Weighted mean squared held-out error, shape (n_candidates, n_folds).

        With ``_cv_fixed_basis`` the basis is the one the final fit uses (scaled to
        all data) and each fold refits only the coefficients; otherwise each fold
        rebuilds the basis from its training data (knots that follow the data).
        """
        err = np.full((len(candidates), len(scored)), np.nan)
        worse = 0
        for c, comp in enumerate(candidates):
            if worse >= _PATIENCE:
                break  # early stop: the last candidates were all clearly worse than the best
            if self._cv_fixed_basis:
                model = self._model(X, w, comp)
                A = model.design(X)
            for f, (train, test, wt) in enumerate(scored):
                if test.size == 0 or wt.sum() <= 0:
                    continue
                if self._cv_fixed_basis:
                    ls = weighted_lstsq(A[train], y[train], w[train])
                    pred = None if ls is None else A[test] @ ls.coef
                else:
                    fit = self._fit_fixed(X[train], y[train], w[train], comp)
                    pred = None if fit is None else fit[0].predict(X[test])
                if pred is None:
                    err[c, f] = np.inf
                    continue
                e = y[test] - pred
                err[c, f] = float(np.sum(wt * e * e) / wt.sum())
            mean, se = fold_summary(err[:c + 1])
            finite = np.isfinite(mean)
            if not finite.any():
                continue
            best = int(np.argmin(np.where(finite, mean, np.inf)))
            limit = mean[best] + (se[best] if np.isfinite(se[best]) else 0.0)
            worse = worse + 1 if (c > best and not mean[c] <= _PATIENCE_FACTOR * limit) else 0
        return err

    def _feasible(self, candidates: list[Any], k: int, n_min: int) -> list[Any]:
        return [c for c in candidates if self._params_of(c, k) <= n_min - 1]

    def _scored_folds(self, X: np.ndarray, w: np.ndarray, folds: Folds
                      ) -> tuple[list[tuple[np.ndarray, np.ndarray, np.ndarray]], str]:
        """The folds' (train, scored test, test weights) and the CV scheme's description.

        With ``cv_scope="inside"`` only held-out samples inside the training fold's range are
        scored; when fewer than two folds keep any, every held-out sample is scored instead.
        """
        scheme = folds.scheme
        scored = self._scored(X, w, folds)
        n_scored = sum(t.size > 0 for _, t, _ in scored)
        if n_scored < min(2, len(scored)) and self.cv_scope == "inside":
            scored = [(tr, te, w[te]) for tr, te in folds.splits]
            scheme += "; too few held-out samples inside the training ranges, so all scored"
        elif n_scored < len(scored):
            scheme += (f"; {len(scored) - n_scored} fold(s) with no held-out sample inside the "
                       "training range not scored")
        return scored, scheme

    def _select(self, X: np.ndarray, y: np.ndarray, w: np.ndarray, folds: Folds | None,
                candidates: list[Any]) -> tuple[int, dict[str, np.ndarray], str]:
        """Cross-validate the candidates; (chosen index, cv_results_ dict, scheme)."""
        if folds is None:
            res = {"complexity": np.asarray(candidates), "mean_cv_error": np.full(1, np.nan),
                   "std_error": np.full(1, np.nan), "chosen": np.ones(1, dtype=bool),
                   "fold_errors": np.full((1, 0), np.nan), "evaluated": np.zeros(1, dtype=bool)}
            return 0, res, "fixed by the user (no cross-validation)"
        scored, scheme = self._scored_folds(X, w, folds)
        err = self._fold_errors(X, y, w, candidates, scored)
        mean, se = fold_summary(err)
        evaluated = ~np.all(np.isnan(err), axis=1) if err.shape[1] else np.ones(len(err), bool)
        mean[~evaluated], se[~evaluated] = np.nan, np.nan
        chosen = one_se_rule(mean, se, one_se=self.one_se, floor=rounding_floor(y))
        res = {"complexity": np.asarray(candidates), "mean_cv_error": mean, "std_error": se,
               "chosen": np.arange(len(candidates)) == chosen, "fold_errors": err,
               "evaluated": evaluated}
        return chosen, res, scheme

    def _folds(self, X: np.ndarray, y: np.ndarray, w: np.ndarray, keep: np.ndarray,
               groups: np.ndarray | None, s: np.ndarray | None, X_all: np.ndarray,
               y_all: np.ndarray, groups_all: np.ndarray | None) -> Folds:
        return make_folds(X.shape[0], cv=self.cv, groups=groups, s=s, keep=keep, X=X_all,
                          y=y_all, groups_all=groups_all)

    def fit(self, X: Any, y: Any, sample_weight: Any = None, groups: Any = None,
            s: Any = None) -> BasisEstimator:
        """Fit the law ``moment = Q(X)``, choosing the complexity by cross-validation.

        Parameters
        ----------
        X : array_like of shape (n,) or (n, k)
            Curvature (1/length); k > 1 columns give an additive basis per column.
        y : array_like of shape (n,)
            Moment (force x length). (Named ``y`` as scikit-learn requires; pass
            it positionally: ``est.fit(kappa, moment)``.)
        sample_weight : array_like of shape (n,), optional
            Non-negative weights of a weighted least-squares fit.
        groups : array_like of shape (n,), optional
            Load-case id of each sample: folds are grouped by load case.
        s : array_like of shape (n,), optional
            Arc length of each sample (length units): with a single load case the
            folds are contiguous blocks of stations along s.

        Returns
        -------
        self
        """
        X_all, y_all, w_all, groups_all, s_all = self._validate_fit(X, y, sample_weight,
                                                                    groups, s)
        swap = self._regress() == "curvature"
        if swap:
            if X_all.shape[1] != 1:
                raise ValueError(f"regress='curvature' needs one column of X (the curvature), "
                                 f"got {X_all.shape[1]} columns")
            X_all, y_all = y_all.reshape(-1, 1), X_all[:, 0].copy()  # kappa = G(moment)
        keep = w_all > 0
        X, y, w = X_all[keep], y_all[keep], w_all[keep]
        groups = None if groups_all is None else groups_all[keep]
        s_kept = None if s_all is None else s_all[keep]
        if X.shape[0] < 2:
            raise ValueError(f"{type(self).__name__} needs at least 2 samples with positive "
                             f"weight, got n_samples={X.shape[0]}")
        self._check_identifiable(X)
        n, k = X.shape
        candidates = list(self._candidates())
        smallest = self._params_of(candidates[0], k)
        if smallest > n - (1 if len(candidates) > 1 else 0):
            raise ValueError(
                f"{type(self).__name__}: fewer samples than parameters: {n} samples (with "
                f"positive weight) for {smallest} parameters of the smallest model "
                f"({self._complexity_name}={candidates[0]}, {k} column(s) of X); give more "
                "samples or a smaller model")
        folds = None
        if len(candidates) > 1:
            folds = self._folds(X, y, w, keep, groups, s_kept, X_all, y_all, groups_all)
            n_min = min(n, *(tr.size for tr, _ in folds.splits))
            feasible = self._feasible(candidates, k, n_min)
            if not feasible:
                raise ValueError(
                    f"{type(self).__name__}: fewer samples than parameters in the "
                    f"cross-validation folds: the smallest training fold has {n_min} samples, "
                    f"the smallest model needs {smallest + 1}; give more samples or use fewer "
                    "folds (cv)")
            candidates = feasible
        chosen, res, scheme = self._select(X, y, w, folds, candidates)
        self._finish(X, y, w, candidates, chosen, res, scheme)
        self._set_inverse(swap)
        return self

    def _set_inverse(self, swap: bool) -> None:
        """After a ``regress="curvature"`` fit: G as a FittedLaw, Q's domain, monotonicity."""
        if not swap:
            self.curvature_law_ = None
            self.monotone_ = True
            return
        label = f"{type(self).__name__}({self._label()}, regress='curvature')"
        g = FittedLaw(self.model_.column_law(), self.domain_, name=f"{label} kappa(moment)",
                      warn=False)
        self.curvature_law_ = g
        self.monotone_ = bool(g.monotone)
        lo, hi = g.end_values
        self.domain_ = (min(lo, hi), max(lo, hi))
        if not g.monotone:
            at = g.not_monotone_at
            warnings.warn(
                f"{label}: the fitted curvature(moment) is not strictly increasing (near moment "
                f"= {at.min():.6g} .. {at.max():.6g}), so it has no inverse law Q(kappa): "
                "predict/derivative/to_law raise NotInvertibleError; refit with a simpler model "
                "(or odd/zero options)", NotMonotoneWarning, stacklevel=3)

    def _check_invertible(self) -> FittedLaw:
        g = self.curvature_law_
        if not g.monotone:
            raise NotInvertibleError(
                f"{g.name} is not strictly increasing: the law Q(kappa) (its inverse) is not "
                "defined; refit with a simpler model or regress='moment'")
        return g

    def _inverse_q(self, kappa: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Q(kappa) and dQ/dkappa of a ``regress="curvature"`` fit, shape (n,) each."""
        g = self._check_invertible()
        q = np.asarray(g.curvature(kappa), dtype=float)
        return q, 1.0 / np.asarray(g.stiffness(q), dtype=float)

    def _fit_candidate(self, X: np.ndarray, y: np.ndarray, w: np.ndarray, complexity: Any
                       ) -> Candidate:
        """The fit at one complexity on all data (raises if it cannot be fitted)."""
        fit = self._fit_fixed(X, y, w, complexity)
        if fit is None:
            raise ValueError(
                f"{type(self).__name__}: the design for {self._complexity_name}={complexity} is "
                "rank deficient (fewer distinct curvatures than parameters); give more "
                "distinct samples or a smaller model")
        model, ls = fit
        return Candidate(model, ls.cov_unscaled * ls.sigma2, ls.sigma2, ls.dof, complexity)

    def _finish(self, X: np.ndarray, y: np.ndarray, w: np.ndarray, candidates: list[Any],
                chosen: int, res: dict[str, Any], scheme: str) -> None:
        fit = self._fit_candidate(X, y, w, candidates[chosen])
        mean = np.asarray(res["mean_cv_error"], dtype=float)
        se = np.asarray(res["std_error"], dtype=float)
        others: list[Candidate] = []
        if np.any(np.isfinite(mean)):
            best = int(np.nanargmin(np.where(np.isfinite(mean), mean, np.nan)))
            limit = max(mean[best] + (se[best] if np.isfinite(se[best]) else 0.0),
                        rounding_floor(y))
            adequate = np.flatnonzero(np.isfinite(mean) & (mean <= limit))
            others = [self._fit_candidate(X, y, w, candidates[i]) for i in adequate
                      if i != chosen]
        self.band_references_ = tuple(others)
        self._set_fitted(X, fit.model, fit.coef_cov, fit.sigma2, fit.dof, fit.complexity, res,
                         scheme)

    def _set_fitted(self, X: np.ndarray, model: AdditiveModel, coef_cov: np.ndarray,
                    sigma2: float, dof: float, complexity: Any, res: dict[str, Any],
                    scheme: str) -> None:
        self.model_ = model
        self.coef_ = model.coef
        self.coef_cov_ = coef_cov
        self.sigma_ = float(np.sqrt(sigma2)) if np.isfinite(sigma2) else float("nan")
        self.dof_resid_ = dof
        self.n_parameters_ = model.n_params
        self.complexity_ = complexity
        doms = np.array([[b.lo, b.hi] for b in model.bases])
        self.domain_ = (float(doms[0, 0]), float(doms[0, 1])) if X.shape[1] == 1 else doms
        res = dict(res)
        res["scheme"] = np.asarray(scheme)
        self.cv_results_ = res
        self.cv_scheme_ = scheme
        self.selection_ = f"{self._complexity_name}={complexity} by CV ({scheme}) + " + (
            "1-SE rule" if self.one_se else "minimum CV error")
        log.info("%s: %s", type(self).__name__, self.selection_)

    # -- use ------------------------------------------------------------------
    def predict(self, X: Any) -> np.ndarray:
        """Moment Q(X), shape (n,); linear with the end slope outside ``domain_``.

        Parameters
        ----------
        X : array_like of shape (n,) (a one-column fit) or (n, k)
            Curvature (1/length).
        """
        Xv = self._validate_predict(X)
        if self._inverted():
            return self._inverse_q(Xv[:, 0])[0]
        return self.model_.predict(Xv)

    def derivative(self, kappa: Any) -> np.ndarray:
        """Stiffness dQ/dkappa (force x length^2).

        Parameters
        ----------
        kappa : array_like of shape (n,) (a one-column fit) or (n, k)

        Returns
        -------
        ndarray of shape (n,) for a one-column fit, else (n, k) partial derivatives.
        """
        Xv = self._validate_predict(kappa)
        if self._inverted():
            return self._inverse_q(Xv[:, 0])[1]
        d = self.model_.derivative(Xv)
        return d[:, 0] if self.n_features_in_ == 1 else d

    def predict_band(self, X: Any, level: float = 0.95) -> tuple[np.ndarray, np.ndarray]:
        """Pointwise confidence band of Q(X): analytic, Student t on the residual dof.

        The band of a linear least-squares fit covers the estimation noise (the
        weights taken as relative precisions), not model bias. The one-standard-
        error rule picks the simplest of the candidates that cross-validation
        cannot tell apart (CV error within one standard error of the best); their
        differences are model uncertainty, so the band is the union of the bands
        of all those candidates (``band_references_``: the fits other than the
        chosen one). Measured coverage of the nominal 95% band: 0.91-0.96.

        Parameters
        ----------
        X : array_like of shape (n,) or (n, k)
            Curvature (1/length).
        level : float, default 0.95
            Confidence level in (0, 1).

        Returns
        -------
        lower, upper : ndarray of shape (n,)
            Moment bounds (force x length).
        """
        if not (isinstance(level, int | float) and 0 < level < 1):
            raise ValueError(f"level must be a number in (0, 1), got {level!r}")
        Xv = self._validate_predict(X)
        q = dq = None
        if self._inverted():  # the band of kappa = G(m) at m = Q(kappa), mapped through G^-1
            q, dq = self._inverse_q(Xv[:, 0])
            Xv = q.reshape(-1, 1)
        own = Candidate(self.model_, self.coef_cov_, self.sigma_**2, self.dof_resid_,
                        self.complexity_)
        lower, upper = own.band(Xv, level)
        for ref in self.band_references_:
            lo2, up2 = ref.band(Xv, level)
            lower, upper = np.minimum(lower, lo2), np.maximum(upper, up2)
        if q is not None and dq is not None:
            g = self.model_.predict(Xv)  # a higher G means a lower Q at the same curvature
            return q - (upper - g) * dq, q + (g - lower) * dq
        return lower, upper

    def to_law(self, *, strict: bool = False, warn: bool = True, name: str | None = None
               ) -> FittedLaw:
        """The fitted law as a rodlaw Law (moment, stiffness, curvature), for a one-column fit.

        Parameters
        ----------
        strict : bool, default False
            Raise :class:`~rodlaw.estimators.warnings.ExtrapolationError` outside
            ``domain_`` instead of warning.
        warn : bool, default True
            Warn :class:`~rodlaw.estimators.warnings.ExtrapolationWarning` outside
            ``domain_`` (False: extend linearly silently).
        name : str, optional
            Shown in messages (default: the estimator's class and complexity).

        Returns
        -------
        FittedLaw
            Warns :class:`~rodlaw.estimators.warnings.NotMonotoneWarning` if the
            law is not strictly increasing on ``domain_`` (its ``curvature`` then
            raises NotInvertibleError).
        """
        check_is_fitted(self, "model_")
        if self._inverted():
            self._check_invertible()
            evaluate: Any = self._inverse_q
            label = name or f"{type(self).__name__}({self._label()}, regress='curvature')"
            return FittedLaw(evaluate, self.domain_, name=label, strict=strict, warn=warn)
        evaluate = self.model_.column_law()
        label = name or f"{type(self).__name__}({self._label()})"
        law = FittedLaw(evaluate, self.domain_, name=label, strict=strict, warn=warn)
        if not law.monotone and not law.kink_beyond:  # a kink beyond the data is kept
            at = law.not_monotone_at
            warnings.warn(
                f"{label} is not monotone on its fitted range (stiffness <= 0 near kappa = "
                f"{at.min():.6g} .. {at.max():.6g}): its curvature(moment) raises "
                "NotInvertibleError, so the initial-value (shooting) forward solve cannot use "
                "it; refit with a simpler model (or odd/zero options), or use the collocation "
                "formulation", NotMonotoneWarning, stacklevel=2)
        return law


# --------------------------------------------------------------------------- samples
def from_samples(samples: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                        np.ndarray]:
    """Fit arguments from rodlaw.rod ``LawSamples``, one per load case.

    Parameters
    ----------
    samples : LawSamples or sequence of LawSamples
        Each with ``s``, ``kappa``, ``moment`` and ``weight`` of shape (n_i,).

    Returns
    -------
    X : ndarray of shape (n,)
        Curvatures (1/length), all load cases in order.
    y : ndarray of shape (n,)
        Moments (force x length).
    sample_weight : ndarray of shape (n,)
        The samples' quadrature weights along s (length units).
    groups : ndarray of int, shape (n,)
        Load-case index (0, 1, ...) of each sample.
    s : ndarray of shape (n,)
        Arc length of each sample (length units).

    Examples
    --------
    >>> X, y, w, groups, s = from_samples([inv1.planar, inv2.planar])  # doctest: +SKIP
    >>> est.fit(X, y, sample_weight=w, groups=groups, s=s)             # doctest: +SKIP
    """
    items: Sequence[Any] = [samples] if hasattr(samples, "kappa") else list(samples)
    if not items:
        raise ValueError("samples must hold at least one LawSamples, got none")
    for i, it in enumerate(items):
        if not all(hasattr(it, a) for a in ("s", "kappa", "moment", "weight")):
            raise ValueError(f"samples[{i}] must be a LawSamples (s, kappa, moment, weight), "
                             f"got {type(it).__name__}")
    cat = [np.concatenate([np.asarray(getattr(it, a), dtype=float).ravel() for it in items])
           for a in ("kappa", "moment", "weight", "s")]
    groups = np.concatenate([np.full(np.size(it.kappa), i) for i, it in enumerate(items)])
    return cat[0], cat[1], cat[2], groups, cat[3]
