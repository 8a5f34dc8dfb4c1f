"""StiffnessFieldEstimator: a per-cell stiffness field EI(s), psi(kappa, s) = EI(s) kappa.

The separable law ``psi = EI(s) g(kappa)`` with the normalized linear ``g(kappa) = kappa``
(``g'(0) = 1``), ``EI`` constant on each of ``n_cells`` equal cells of ``[0, length]``. It is
fitted as ``kappa = C(s) q`` in the compliances ``C_j = 1 / EI_j`` (errors in variables: the
noise is in the curvature; a station at an interior cell edge sees the two adjacent cells, the
hat-weighted turning angle of :func:`rodlaw.estimators.cells.moment_design`), by penalized
weighted least squares

    sum_i w_i (kappa_i - A_i C)^2 + lambda |D_r C|^2,

with ``D_r`` the ``order``-th differences of ``C`` along the cells (default 2: the penalty
vanishes on a linear compliance field, so the smoothest field is linear in s, which is what a
single load identifies). The relative weight ``alpha`` (``lambda = alpha tr(A^T W A) /
tr(D^T D)``) is chosen over a grid by cross-validation grouped by load case (contiguous blocks
along s for a single load) and the one-standard-error rule toward the **largest** alpha (the
smoother field); held-out residuals come in closed form
(:func:`~rodlaw.estimators.selection.holdout_residuals`), converted to moments
(``e_q = e_kappa EI``) so the CV error is comparable with the homogeneous estimators'.
Candidates with a compliance <= 0 anywhere are infeasible.

Cells that are not identified (:func:`~rodlaw.estimators.cells.identifiability`) are not fitted
to their own samples: they are **filled** from the identified cells, linearly interpolated
between identified neighbours and constant beyond the last one (the smoothest fill), and their
band is widened. The band is the Bayesian (penalized least-squares posterior) covariance
``sigma^2 (A^T W A + lambda P)^-1`` of the compliances, Student t on the residual degrees of
freedom ``n - tr(H)``, mapped to ``EI`` on a log scale, joined with the range of the fields of
every penalty whose CV error is within one standard error of the best (the 1-SE rule trades
bias for smoothness, and those fields are what the data cannot tell apart: model uncertainty,
as in the homogeneous estimators' ``predict_band``); ``band_kind`` says so.
"""

from __future__ import annotations

import numbers
from typing import Any

import numpy as np

from rodlaw.rod import LinearLaw

from .base import rounding_floor
from .cells import CellFieldEstimator, cell_weights, identifiability, moment_design
from .selection import fold_summary, holdout_residuals, is_partition, make_folds, one_se_rule

__all__ = ["StiffnessFieldEstimator", "difference_matrix", "fill_matrix", "identify_advice"]

_DEFAULT_ALPHAS = tuple(float(a) for a in np.logspace(4, -10, 29))


def difference_matrix(m: int, order: int) -> np.ndarray:
    """The ``order``-th difference operator on ``m`` values, shape (m - order, m)."""
    return np.diff(np.eye(m), n=order, axis=0)


def fill_matrix(identified: np.ndarray) -> np.ndarray:
    """Cell values from the identified cells' values: shape (m, p), p = identified.sum().

    Identified cells map to themselves; the others are linearly interpolated between the
    nearest identified cells (in cell index) and constant beyond the first or last one.
    """
    m = identified.size
    ids = np.flatnonzero(identified)
    E = np.zeros((m, ids.size))
    for col in range(ids.size):  # p columns: each is the interpolant of a unit vector
        unit = np.zeros(ids.size)
        unit[col] = 1.0
        E[:, col] = np.interp(np.arange(m), ids, unit)
    return E


def _cubic_law(d: float, kappa_max: float) -> Any:
    """The normalized law ``g`` with ``g^-1(m) = m + d m^3`` on ``[-kappa_max, kappa_max]``
    (a FittedLaw: linear with its end slope beyond)."""
    from .law import FittedLaw

    def evaluate(kappa: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        kk = np.asarray(kappa, dtype=float)
        m = kk.copy()
        for _ in range(60):  # Newton on m + d m^3 = kappa (increasing on the range)
            m = m - (m + d * m**3 - kk) / (1 + 3 * d * m**2)
        return m, 1.0 / (1 + 3 * d * m**2)

    return FittedLaw(evaluate, (-kappa_max, kappa_max), name=f"cubic-corrected law, d={d:.4g}",
                     warn=False)


def identify_advice(not_identified: list[int], m: int, n_loads: int) -> str:
    """A sentence naming the loads that would make the cells that are not identified so."""
    if not not_identified:
        return "every cell is identified by the calibration loads"
    cells = ", ".join(str(j) for j in not_identified[:8]) + (
        f" and {len(not_identified) - 8} more" if len(not_identified) > 8 else "")
    tip = all(j >= m // 2 for j in not_identified)
    why = ("the bending moment is ~0 there at every load (near a free end loaded by a tip "
           "force, q -> 0)" if tip else
           "the bending moment is ~0 there at every load (an inflection point)")
    return (f"cells {cells} of {m} are not identified from {n_loads} load case(s): {why}; they "
            "are filled from the identified neighbours. Add a pure tip moment (it bends every "
            "cell equally), or a tip force in another direction, to identify them")


class StiffnessFieldEstimator(CellFieldEstimator):
    """Per-cell stiffness field ``EI(s)`` with a roughness penalty chosen by grouped CV + 1-SE.

    Parameters
    ----------
    n_cells : int or None, default None
        Number of equal cells on ``[0, length]``; None infers it as the number of distinct
        arc lengths minus 1 (lattice stations at the cell edges).
    length : float or None, default None
        Rod length (length units); None takes the largest s.
    order : int, default 2
        Order of the differences of the compliance that are penalized (1: toward a constant
        field; 2: toward a linear one).
    alpha : float or None, default None
        Relative penalty; None chooses it by cross-validation among ``alphas``.
    alphas : sequence of float or None, default None
        Relative penalties tried (default 29 values from 1e4 down to 1e-10).
    cv : int, splitter or iterable of (train, test), default 5
        Folds (grouped by load case; :func:`~rodlaw.estimators.selection.make_folds`).
    one_se : bool, default True
        One-standard-error rule toward the smoother field (True) or the smallest CV error.
    identify_tol : float, default 0.05
        A cell is identified when its noise amplification is at most ``1 / identify_tol``
        (:mod:`rodlaw.estimators.cells`).
    level : float, default 0.95
        Confidence level of the per-cell band.
    cubic : bool, default True
        Allow the odd cubic correction of the normalized law, ``kappa = g^-1(q / EI(s))`` with
        ``g^-1(m) = m + d m^3`` (so ``g'(0) = 1``), when grouped CV supports it against the
        linear law (1-SE rule toward the linear law), at the chosen penalty.

    Attributes
    ----------
    edges_ : ndarray of shape (m + 1,)
        Cell edges (length units).
    compliance_ : ndarray of shape (m,)
        ``1 / EI`` per cell (1 / (force x length^2)).
    stiffness_profile_ : dict
        ``{"s": cell midpoints, "EI": per cell, "band": [[lo, hi], ...], "identified": [bool],
        "band_kind": str}``.
    n_effective_parameters_ : float
        Trace of the hat matrix of the chosen fit.
    n_parameters_ : int
        Free compliances (the identified cells).
    complexity_ : float
        Same as ``n_effective_parameters_`` (the service's "complexity").
    alpha_ : float
        Chosen relative penalty.
    cubic_ : float or None
        ``d`` of the cubic correction (length^2: ``m = q / EI`` is a curvature), None when the
        linear law was kept.
    base_law_ : Law
        The normalized law ``g`` (LinearLaw(1.0), or a FittedLaw of the cubic correction).
    selection_ : str
        What was chosen and by which rule.
    identifiability_ : dict
        ``rank``, ``n_parameters``, ``condition_number`` (of the weighted design, before the
        penalty), ``amplification`` (per cell), ``not_identified`` (cell indices),
        ``identify_tol``, ``advice`` (the loads that would identify the rest).
    cv_results_ : dict of ndarray
        ``alpha``, ``complexity`` (effective dof), ``mean_cv_error`` (moment^2),
        ``std_error``, ``chosen``, ``fold_errors``, ``scheme`` of the chosen law (with the cubic
        correction: its scan, and the linear law's under ``linear_mean_cv_error``,
        ``linear_std_error``, ``linear_fold_errors``).
    domain_ : (float, float)
        Fitted curvature range (1/length).
    """

    _band_kind = ("Bayesian penalized least-squares posterior of the compliance, Student t, "
                  "log scale, joined with the range of the fields within 1 SE of the best CV "
                  "error; cells not identified widened")

    def __init__(self, n_cells: int | None = None, length: float | None = None, order: int = 2,
                 alpha: float | None = None, alphas: Any = None, cv: Any = 5,
                 one_se: bool = True, identify_tol: float = 0.05, level: float = 0.95,
                 cubic: bool = True) -> None:
        self.n_cells = n_cells
        self.length = length
        self.order = order
        self.alpha = alpha
        self.alphas = alphas
        self.cv = cv
        self.one_se = one_se
        self.identify_tol = identify_tol
        self.level = level
        self.cubic = cubic

    def _alphas(self) -> list[float]:
        if not (isinstance(self.order, numbers.Integral) and self.order in (1, 2, 3)):
            raise ValueError(f"order must be 1, 2 or 3 (differences penalized), got "
                             f"{self.order!r}")
        if self.alpha is not None:
            if not (isinstance(self.alpha, numbers.Real) and np.isfinite(self.alpha)
                    and self.alpha >= 0):
                raise ValueError(f"alpha must be None or a finite number >= 0, got "
                                 f"{self.alpha!r}")
            return [float(self.alpha)]
        grid = _DEFAULT_ALPHAS if self.alphas is None else self.alphas
        a = np.asarray(grid, dtype=float).ravel()
        if a.size == 0 or not np.all(np.isfinite(a)) or np.any(a < 0):
            raise ValueError(f"alphas must be a non-empty sequence of finite numbers >= 0, got "
                             f"{grid!r}")
        return sorted({float(v) for v in a}, reverse=True)  # smoothest first

    def fit(self, X: Any, y: Any, sample_weight: Any = None, groups: Any = None,
            s: Any = None) -> StiffnessFieldEstimator:
        """Fit the per-cell stiffness field.

        Parameters
        ----------
        X : array_like of shape (n, 2)
            Curvature (1/length) and arc length (length units) per sample; (n,) or (n, 1):
            curvature only (one cell).
        y : array_like of shape (n,)
            Moment (force x length).
        sample_weight : array_like of shape (n,), optional
            Non-negative weights (the stations' quadrature weights).
        groups : array_like of shape (n,), optional
            Load case of each sample: CV folds grouped by load case.
        s : array_like of shape (n,), optional
            Accepted for the common ``fit(X, y, sample_weight=, groups=, s=)`` call; the arc
            length is X[:, 1] (a varying s with a one-column X is a ValueError).

        Returns
        -------
        self
        """
        alphas = self._alphas()
        X, y, w, groups = self._validate_fit(X, y, sample_weight, groups, s)
        kappa, s_col = self._split(X)
        self.edges_, m = self._geometry(s_col, None, groups)
        keep = w > 0
        H = (cell_weights(s_col, self.edges_) if s_col is not None else np.ones((y.size, 1)))
        A_all = (moment_design(s_col, y, groups, self.edges_) if s_col is not None
                 else y[:, None] * H)
        A, k, wk, q, Hk = A_all[keep], kappa[keep], w[keep], y[keep], H[keep]
        if not np.any(np.abs(q) > 0):
            raise ValueError(f"{type(self).__name__}: every moment is 0, so no stiffness is "
                             "identifiable: give loaded samples")
        tol = float(self.identify_tol)
        report, amp, ident = identifiability(A, wk, tol, [str(j) for j in range(m)])
        if not ident.any():
            raise ValueError(f"{type(self).__name__}: no cell is identified by the samples "
                             "(design of rank 0); give samples with nonzero moment")
        n_loads = int(np.unique(groups[keep]).size) if groups is not None else 1
        report["not_identified"] = [int(j) for j in report["not_identified"]]
        report["identify_tol"] = tol
        report["advice"] = identify_advice(report["not_identified"], m, n_loads)
        E = fill_matrix(ident)
        A2 = A @ E
        p = E.shape[1]
        order = min(int(self.order), m - 1)
        P = (E.T @ (difference_matrix(m, order).T @ difference_matrix(m, order)) @ E
             if order >= 1 else np.zeros((p, p)))
        G = A2.T @ (A2 * wk[:, None])
        b = A2.T @ (wk * k)
        scale = float(np.trace(G) / np.trace(P)) if np.trace(P) > 0 else 0.0
        if scale == 0.0:
            alphas = [0.0]
        n = k.size
        if n < 2:
            raise ValueError(f"{type(self).__name__} needs at least 2 samples with positive "
                             f"weight, got {n}")

        def solve(lam: float) -> tuple[np.ndarray, np.ndarray] | None:
            try:
                m_inv = np.linalg.inv(G + lam * P)
            except np.linalg.LinAlgError:
                return None
            if not np.all(np.isfinite(m_inv)):
                return None
            return m_inv @ b, m_inv

        fits = [solve(a * scale) for a in alphas]
        feasible = [f is not None and bool(np.all(E @ f[0] > 0)) for f in fits]
        if not any(feasible):
            raise ValueError(f"{type(self).__name__}: no penalty gives a positive stiffness in "
                             "every cell (the samples' moment and curvature disagree in sign, or "
                             "a rank-deficient design); check the samples or give more loads")
        dofs = np.array([float(np.trace(f[1] @ G)) if f is not None else np.nan for f in fits])
        err = np.full((len(alphas), 0), np.nan)
        scheme = "fixed by the user (no cross-validation)"
        chosen = next(i for i, ok in enumerate(feasible) if ok)
        if len(alphas) > 1:
            folds = make_folds(n, cv=self.cv, groups=None if groups is None else groups[keep],
                               s=None if s_col is None else s_col[keep], keep=keep, X=X, y=y,
                               groups_all=groups)
            scheme = folds.scheme
            partition = is_partition(folds.splits, n)
            err = np.full((len(alphas), len(folds.splits)), np.nan)
            for c, (fit, ok) in enumerate(zip(fits, feasible, strict=True)):
                if not ok or fit is None:
                    err[c] = np.inf
                    continue
                coef, m_inv = fit
                ei_eff = 1.0 / (Hk @ (E @ coef))
                r = k - A2 @ coef
                for f, (train, test) in enumerate(folds.splits):
                    test = np.sort(test)
                    if partition:
                        e = holdout_residuals(A2, wk, r, m_inv, test)
                    else:
                        at, wt = A2[train], wk[train]
                        try:
                            cf = np.linalg.solve(at.T @ (at * wt[:, None]) + alphas[c] * scale
                                                 * P, at.T @ (wt * k[train]))
                        except np.linalg.LinAlgError:
                            err[c, f] = np.inf
                            continue
                        e = k[test] - A2[test] @ cf
                    eq = e * ei_eff[test]
                    err[c, f] = float(np.sum(wk[test] * eq * eq) / np.sum(wk[test]))
            mean, se = fold_summary(err)
            chosen = one_se_rule(mean, se, one_se=bool(self.one_se), floor=rounding_floor(y))
        else:
            mean, se = np.full(1, np.nan), np.full(1, np.nan)
        coef, m_inv = fits[chosen]  # type: ignore[misc]
        self.cubic_, self.base_law_ = None, LinearLaw(1.0)
        cubic_note, lin_cv = "", {}
        if self.cubic and len(alphas) > 1 and s_col is not None:
            B2 = (moment_design(s_col, y**3, groups, self.edges_)[keep])
            cubic = self._cubic(coef, A2, B2, E, k, wk, [a * scale * P for a in alphas], Hk,
                                folds.splits, err[chosen], rounding_floor(y))
            if cubic is not None:
                coef, d, m_inv, dof_c, chosen, cubic_note = cubic
                dofs = dofs.copy()
                dofs[chosen] = dof_c
                lin_cv = {"linear_mean_cv_error": mean, "linear_std_error": se,
                          "linear_fold_errors": err}
                mean, se, err = self._cubic_cv
                del self._cubic_cv
                self.cubic_ = d
                self.base_law_ = _cubic_law(d, float(np.max(np.abs(k))))
            else:
                cubic_note = "; linear law kept (the cubic correction is not supported by CV)"
        self.compliance_ = E @ coef
        dof = float(dofs[chosen])
        r = k - A2 @ coef
        if self.cubic_ is not None:
            r = r - self.cubic_ * (B2 @ (E @ coef) ** 3)
        resid_dof = n - dof
        sigma2 = float(np.sum(wk * r * r) / resid_dof) if resid_dof > 1e-9 else 0.0
        var_c = np.einsum("ij,jk,ik->i", E, sigma2 * m_inv, E)
        from scipy import stats  # lazily: scipy.stats is slow to import

        z = float(stats.t.ppf(0.5 + float(self.level) / 2, max(resid_dof, 1.0)))
        self.cell_amplification_ = amp
        self.cell_identified_ = ident
        spread = None
        if np.any(np.isfinite(mean)):  # model uncertainty: every fit within 1 SE of the best
            best = int(np.nanargmin(np.where(np.isfinite(mean), mean, np.nan)))
            limit = max(mean[best] + (se[best] if np.isfinite(se[best]) else 0.0),
                        rounding_floor(y))
            ei_ok = np.array([1.0 / (E @ fits[c][0]) for c in range(len(alphas))  # type: ignore
                              if feasible[c] and np.isfinite(mean[c]) and mean[c] <= limit])
            if ei_ok.size:
                spread = np.column_stack([ei_ok.min(axis=0), ei_ok.max(axis=0)])
        self._set_profile(var_c, z, spread)
        self.alpha_ = float(alphas[chosen])
        self.n_effective_parameters_ = dof
        self.complexity_ = dof
        self.n_parameters_ = int(p)
        self.sigma_ = float(np.sqrt(sigma2))
        self.identifiability_ = report
        self.domain_ = (float(min(np.min(k), 0.0)), float(max(np.max(k), 0.0)))
        self.cv_results_ = {"alpha": np.asarray(alphas), "complexity": dofs,
                            "mean_cv_error": mean, "std_error": se,
                            "chosen": np.arange(len(alphas)) == chosen, "fold_errors": err,
                            "scheme": np.asarray(scheme), **lin_cv}
        self.cv_scheme_ = scheme
        rule = ("1-SE rule toward the smoother field (largest alpha)" if self.one_se
                else "minimum CV error")
        self.selection_ = (f"alpha={self.alpha_:.3g} (effective dof {dof:.3g} of {m} cells, "
                           f"penalty on order-{order} differences of the compliance) by CV "
                           f"({scheme}) + {rule}" if len(alphas) > 1 else
                           f"alpha={self.alpha_:.3g} (effective dof {dof:.3g} of {m} cells), "
                           f"{scheme}")
        self.selection_ += cubic_note
        if report["not_identified"]:
            self.selection_ += (f"; {len(report['not_identified'])} cell(s) not identified, "
                                "filled from their neighbours")
        return self

    # -- use -----------------------------------------------------------------------------
    def _nonlinear(self, X: Any) -> tuple[np.ndarray, np.ndarray]:
        """Moment and stiffness with the cubic correction: ``sum_j H_j g^-1(q C_j) = kappa``."""
        kappa, s = self._validate_predict(X)
        H = self._weights(s, kappa.size)
        g, C = self.base_law_, self.compliance_
        q = kappa / (H @ C)
        for _ in range(60):  # Newton on the moment (each g^-1 is increasing)
            m = q[:, None] * C[None, :]
            kap_j = np.asarray(g.curvature(m), dtype=float)
            f = (H * kap_j).sum(axis=1) - kappa
            df = (H * C[None, :] / np.asarray(g.stiffness(kap_j), dtype=float)).sum(axis=1)
            q = q - f / df
        return q, 1.0 / df

    def predict(self, X: Any) -> np.ndarray:
        """Moment ``psi(kappa, s) = EI(s) g(kappa)`` (force x length), shape (n,).

        Parameters
        ----------
        X : array_like of shape (n, 2)
            Curvature (1/length) and arc length (length units); a sample at an interior cell
            edge sees the two adjacent cells (mean of their curvatures at the same moment).
        """
        if getattr(self, "cubic_", None) is None:
            return super().predict(X)
        return self._nonlinear(X)[0]

    def derivative(self, X: Any) -> np.ndarray:
        """Stiffness ``d psi / d kappa`` (force x length^2), shape (n,)."""
        if getattr(self, "cubic_", None) is None:
            return super().derivative(X)
        return self._nonlinear(X)[1]

    def to_law(self) -> Any:
        """The forward solvers' law: ``PiecewiseLaw`` of LinearLaws per cell, or with the cubic
        correction ``SeparableLaw(PiecewiseField(edges, EI), g)``."""
        if getattr(self, "cubic_", None) is None:
            return super().to_law()
        from rodlaw.rod import PiecewiseField, SeparableLaw

        return SeparableLaw(PiecewiseField(self.edges_, 1.0 / self.compliance_), self.base_law_)

    # -- the odd cubic correction ------------------------------------------------------
    @staticmethod
    def _gauss_newton(c: np.ndarray, d: float, A: np.ndarray, B: np.ndarray, E: np.ndarray,
                      k: np.ndarray, w: np.ndarray, pen: np.ndarray, iters: int = 10,
                      cov: bool = True) -> tuple[np.ndarray, float, Any, float] | None:
        """Penalized Gauss-Newton for ``kappa = A c + d B (E c)^3``; (c, d, normal inverse)."""
        p = c.size
        Pt = np.zeros((p + 1, p + 1))
        Pt[:p, :p] = pen
        theta = np.r_[c, d]
        for _ in range(iters):
            C = E @ theta[:p]
            r = k - A @ theta[:p] - theta[p] * (B @ C**3)
            J = np.column_stack([A + 3 * theta[p] * (B * (C**2)[None, :]) @ E, B @ C**3])
            N = J.T @ (J * w[:, None]) + Pt
            try:
                step = np.linalg.solve(N, J.T @ (w * r) - Pt @ theta)
            except np.linalg.LinAlgError:
                return None
            theta = theta + step
            if np.max(np.abs(step[:p]) / np.maximum(np.abs(theta[:p]), 1e-300)) < 1e-9:
                break
        if not np.all(np.isfinite(theta)) or not np.all(E @ theta[:p] > 0):
            return None
        if not cov:
            return theta[:p], float(theta[p]), None, float("nan")
        n_inv = np.linalg.inv(N)
        dof = float(np.trace(n_inv @ (J.T @ (J * w[:, None]))))
        return theta[:p], float(theta[p]), n_inv[:p, :p], dof

    def _cubic(self, c_lin: np.ndarray, A: np.ndarray, B: np.ndarray, E: np.ndarray,
               k: np.ndarray, w: np.ndarray, pens: list[np.ndarray], Hk: np.ndarray,
               splits: list[Any], err_lin: np.ndarray, floor: float
               ) -> tuple[np.ndarray, float, np.ndarray, float, int, str] | None:
        """The cubic correction if grouped CV supports it, else None.

        Its penalty is chosen over the same grid by the same CV + 1-SE rule (a linear fit of a
        nonlinear law prefers the smoothest field); then the linear and the cubic law are
        compared by their fold errors, 1-SE rule toward the linear law.
        """
        m_max = float(np.max(np.abs(k)))  # |q C| ~ |kappa|: g^-1 must increase up to there
        ei_eff = 1.0 / (Hk @ (E @ c_lin))
        fits: list[Any] = []
        err = np.full((len(pens), len(splits)), np.inf)
        start: tuple[np.ndarray, float] = (c_lin, 0.0)
        for a, pen in enumerate(pens):
            full = self._gauss_newton(start[0], start[1], A, B, E, k, w, pen)
            if full is None or not 1 + 3 * full[1] * m_max**2 > 0:
                fits.append(None)
                continue
            fits.append(full)
            c, d = full[0], full[1]
            start = (c, d)  # warm start along the penalty grid
            for f, (train, test) in enumerate(splits):
                fit = self._gauss_newton(c, d, A[train], B[train], E, k[train], w[train], pen,
                                         iters=5, cov=False)
                if fit is None:
                    continue
                e = k[test] - A[test] @ fit[0] - fit[1] * (B[test] @ (E @ fit[0]) ** 3)
                eq = e * ei_eff[test]
                err[a, f] = float(np.sum(w[test] * eq * eq) / np.sum(w[test]))
        mean, se = fold_summary(err)
        if not np.any(np.isfinite(mean)):
            return None
        a = one_se_rule(mean, se, one_se=bool(self.one_se), floor=floor)
        both = np.vstack([err_lin, err[a]])
        m2, s2 = fold_summary(both)
        if one_se_rule(m2, s2, one_se=bool(self.one_se), floor=floor) != 1:
            return None
        c, d, m_inv, dof = fits[a]
        self._cubic_cv = (mean, se, err)
        return c, d, m_inv, dof, a, (
            f"; odd cubic correction g^-1(m) = m + d m^3, d = {d:.4g} (at alpha chosen by "
            f"the same CV + 1-SE), by CV (error {m2[1]:.3g} vs {m2[0]:.3g} for the linear "
            "law) + 1-SE rule toward the linear law")
