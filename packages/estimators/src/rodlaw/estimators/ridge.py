"""RidgeEstimator: a rich polynomial basis with a roughness (ridge) penalty chosen by CV.

Each column's law is a Legendre series of high degree (default 20) on the scaled
fitted range, ``Q = c0 + sum_j c_j P_j(t)``, fitted by penalized weighted least
squares ``sum w_i (Q(x_i) - q_i)^2 + lambda sum_j p_j c_j^2``. The penalty
weights are ``p_j = (j (j + 1))^2 2 / (2 j + 1)``: the Legendre polynomials are
eigenfunctions of ``L f = ((1 - t^2) f')'`` with eigenvalue ``-j (j + 1)``, so
``sum p_j c_j^2 = int_{-1}^{1} (L Q)^2 dt`` is a roughness penalty, diagonal in
this basis, that vanishes on straight lines: the intercept and the linear
term are unpenalized, and a linear law is fitted without bias.

The penalty ``lambda = alpha * tr(A_p^T W A_p) / tr(P)`` (alpha relative to the
data's scale) is chosen over a grid by grouped cross-validation and the
one-standard-error rule (the largest alpha within one standard error of the
best). The model is linear in its parameters, so the held-out residuals of
every fold come in closed form from one factorization per alpha
(:func:`rodlaw.estimators.selection.holdout_residuals`), with no refit.
scikit-learn's ``RidgeCV`` is not used because it has neither grouped
closed-form CV, nor the one-standard-error rule, nor per-coefficient penalties.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .base import AdditiveModel, BasisEstimator, Candidate, rounding_floor
from .polynomial import POLYNOMIAL_KINDS, poly_degrees, scaled_poly_basis
from .selection import Folds, fold_summary, holdout_residuals, is_partition, one_se_rule

__all__ = ["RidgeEstimator", "legendre_roughness"]

_DEFAULT_ALPHAS = tuple(float(a) for a in np.logspace(0, -12, 25))


def legendre_roughness(degrees: tuple[int, ...]) -> np.ndarray:
    """Penalty weights ``(j (j + 1))^2 2 / (2 j + 1)`` (0 for j <= 1), shape (len(degrees),)."""
    j = np.asarray(degrees, dtype=float)
    return np.where(j <= 1, 0.0, (j * (j + 1)) ** 2 * 2.0 / (2.0 * j + 1.0))


class RidgeEstimator(BasisEstimator):
    """Law ``Q(kappa)`` as a penalized high-degree Legendre series, the penalty chosen by CV.

    Parameters
    ----------
    alpha : float or None, default None
        Relative penalty; None chooses it by cross-validation among ``alphas``.
    alphas : sequence of float or None, default None
        Relative penalties tried (default 25 values from 1 down to 1e-12).
    degree : int, default 20
        Degree of the rich basis (odd degrees only with ``odd``).
    kind : {"legendre", "chebyshev"}, default "legendre"
        Orthogonal family (the penalty weights are Legendre's).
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
    alpha_ : float
        Chosen relative penalty.
    complexity_ : float
        Effective degrees of freedom ``tr(H)`` of the chosen fit.
    domain_, coef_, n_parameters_ :
        As for the other built-in estimators.
    cv_results_ : dict of ndarray
        ``alpha``, ``complexity`` (effective dof), ``mean_cv_error``, ``std_error``,
        ``chosen``, ``fold_errors``, ``scheme``.
    """

    _complexity_name = "alpha"

    def __init__(self, alpha: float | None = None, alphas: Any = None, degree: int = 20,
                 kind: str = "legendre", odd: bool = False, zero: bool = True, cv: Any = 5,
                 one_se: bool = True, cv_scope: str = "inside",
                 regress: str = "moment") -> None:
        self.alpha = alpha
        self.alphas = alphas
        self.degree = degree
        self.kind = kind
        self.odd = odd
        self.zero = zero
        self.cv = cv
        self.one_se = one_se
        self.cv_scope = cv_scope
        self.regress = regress

    # -- hooks ------------------------------------------------------------------
    def _candidates(self) -> list[float]:
        if self.kind not in POLYNOMIAL_KINDS:
            raise ValueError(f"kind must be 'legendre' or 'chebyshev', got {self.kind!r}")
        if not (isinstance(self.degree, int | np.integer) and self.degree >= 2):
            raise ValueError(f"degree must be an integer >= 2, got {self.degree!r}")
        if self.alpha is not None:
            if not (isinstance(self.alpha, int | float) and self.alpha >= 0
                    and np.isfinite(self.alpha)):
                raise ValueError(f"alpha must be None or a finite number >= 0, got "
                                 f"{self.alpha!r}")
            return [float(self.alpha)]
        grid = _DEFAULT_ALPHAS if self.alphas is None else self.alphas
        a = np.asarray(grid, dtype=float).ravel()
        if a.size == 0 or not np.all(np.isfinite(a)) or np.any(a < 0):
            raise ValueError(f"alphas must be a non-empty sequence of finite numbers >= 0, got "
                             f"{grid!r}")
        return sorted({float(v) for v in a}, reverse=True)  # simplest (largest penalty) first

    def _column_params(self, complexity: Any) -> int:
        return 1  # the unpenalized linear term; the rest is penalized

    def _column_basis(self, x: np.ndarray, w: np.ndarray, complexity: Any) -> Any:
        return scaled_poly_basis(x, poly_degrees(int(self.degree), self.odd), kind=self.kind,
                                 odd=self.odd, zero=self.zero)

    def _label(self) -> str:
        return f"alpha={self.alpha_:.3g}, dof={self.complexity_:.3g}"

    # -- penalized least squares ----------------------------------------------------
    def _penalty(self, model: AdditiveModel) -> np.ndarray:
        parts = [np.zeros(1)] if model.intercept else []
        parts += [legendre_roughness(b.degrees) for b in model.bases]
        return np.concatenate(parts)

    @staticmethod
    def _unpenalized_ok(A: np.ndarray, w: np.ndarray, pen: np.ndarray) -> bool:
        a0 = A[:, pen == 0] * np.sqrt(w)[:, None]
        if a0.shape[1] == 0:
            return True
        if a0.shape[0] < a0.shape[1]:
            return False
        sv = np.linalg.svd(a0, compute_uv=False)
        return bool(sv[-1] > 1e-11 * sv[0] * max(a0.shape))

    @staticmethod
    def _scale(G: np.ndarray, pen: np.ndarray) -> float:
        return float(np.sum(np.diag(G)[pen > 0]) / np.sum(pen)) if pen.sum() > 0 else 1.0

    def _solve(self, G: np.ndarray, b: np.ndarray, lam: float, pen: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
        m_inv = np.linalg.inv(G + lam * np.diag(pen))
        return m_inv @ b, m_inv

    def _select(self, X: np.ndarray, y: np.ndarray, w: np.ndarray, folds: Folds | None,
                candidates: list[Any]) -> tuple[int, dict[str, np.ndarray], str]:
        model = self._model(X, w, None)
        A = model.design(X)
        pen = self._penalty(model)
        if not self._unpenalized_ok(A, w, pen):
            raise ValueError(
                f"{type(self).__name__}: fewer distinct samples than unpenalized parameters "
                f"(intercept and linear terms of {X.shape[1]} column(s)); give more samples")
        G = A.T @ (A * w[:, None])
        b = A.T @ (w * y)
        scale = self._scale(G, pen)
        lams = [a * scale for a in candidates]
        dofs = np.array([np.trace(self._solve(G, b, lam, pen)[1] @ G) for lam in lams])
        if folds is None:
            res = {"alpha": np.asarray(candidates), "complexity": dofs,
                   "mean_cv_error": np.full(1, np.nan), "std_error": np.full(1, np.nan),
                   "chosen": np.ones(1, dtype=bool), "fold_errors": np.full((1, 0), np.nan),
                   "evaluated": np.zeros(1, dtype=bool)}
            return 0, res, "fixed by the user (no cross-validation)"
        scored, scheme = self._scored_folds(X, w, folds)
        err = np.full((len(candidates), len(scored)), np.nan)
        partition = is_partition(folds.splits, X.shape[0])
        fold_ok = [self._unpenalized_ok(A[tr], w[tr], pen) for tr, _, _ in scored]
        for c, lam in enumerate(lams):
            coef, m_inv = self._solve(G, b, lam, pen)
            r = y - A @ coef
            for f, ((train, test_all), (_, test, wt)) in enumerate(zip(folds.splits, scored,
                                                                       strict=True)):
                if test.size == 0 or wt.sum() <= 0:
                    continue
                if not fold_ok[f]:
                    err[c, f] = np.inf
                    continue
                if partition:
                    test_all = np.sort(test_all)
                    e_all = holdout_residuals(A, w, r, m_inv, test_all)
                    pos = np.searchsorted(test_all, test)
                    e = e_all[pos]
                else:
                    at, wtr = A[train], w[train]
                    coef_f, _ = self._solve(at.T @ (at * wtr[:, None]), at.T @ (wtr * y[train]),
                                            lam, pen)
                    e = y[test] - A[test] @ coef_f
                err[c, f] = float(np.sum(wt * e * e) / wt.sum())
        mean, se = fold_summary(err)
        chosen = one_se_rule(mean, se, one_se=self.one_se, floor=rounding_floor(y))
        res = {"alpha": np.asarray(candidates), "complexity": dofs, "mean_cv_error": mean,
               "std_error": se, "chosen": np.arange(len(candidates)) == chosen,
               "fold_errors": err, "evaluated": np.ones(len(candidates), dtype=bool)}
        return chosen, res, scheme

    def _scored(self, X: np.ndarray, w: np.ndarray, folds: Folds) -> list[Any]:
        out = []
        for train, test in folds.splits:
            test = np.sort(test)
            t = test[self._inside(X[test], X[train])]
            out.append((train, t, w[t]))
        return out

    def _fit_candidate(self, X: np.ndarray, y: np.ndarray, w: np.ndarray, complexity: Any
                       ) -> Candidate:
        model = self._model(X, w, None)
        A = model.design(X)
        pen = self._penalty(model)
        G = A.T @ (A * w[:, None])
        coef, m_inv = self._solve(G, A.T @ (w * y), complexity * self._scale(G, pen), pen)
        r = y - A @ coef
        dof = float(np.trace(m_inv @ G))
        resid_dof = X.shape[0] - dof
        sigma2 = float(np.sum(w * r * r) / resid_dof) if resid_dof > 1e-9 else float("nan")
        return Candidate(model.with_coef(coef), sigma2 * (m_inv @ G @ m_inv), sigma2,
                         resid_dof, dof)

    def _finish(self, X: np.ndarray, y: np.ndarray, w: np.ndarray, candidates: list[Any],
                chosen: int, res: dict[str, Any], scheme: str) -> None:
        self.alpha_ = float(candidates[chosen])
        super()._finish(X, y, w, candidates, chosen, res, scheme)
        self.selection_ = (f"alpha={self.alpha_:.3g} (effective dof {self.complexity_:.3g}) by "
                           f"CV ({scheme}) + " + ("1-SE rule" if self.one_se else
                                                   "minimum CV error"))
