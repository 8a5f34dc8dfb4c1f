"""TensorLawEstimator: a general law psi(kappa, s) = sum_jk c_jk B_j(s) phi_k(kappa).

For laws that are both nonlinear and non-homogeneous: ``B_j`` are ``n_s`` clamped B-splines of
degree ``min(3, n_s - 1)`` on uniform knots over ``[0, L]`` (``n_s = 1``: a constant), and
``phi_k`` the first ``n_kappa`` odd Legendre polynomials ``P_1, P_3, ...`` of ``t = kappa /
kappa_max`` (``kappa_max`` the largest ``|kappa|`` of the samples), so ``psi(0, s) = 0`` and
``psi(-kappa, s) = -psi(kappa, s)``; beyond ``|kappa| > kappa_max`` each ``phi_k`` continues
with its end slope. ``(n_s, n_kappa) = (1, 1)`` is the homogeneous linear law, ``(n_s, 1)`` a
smooth stiffness field times kappa, ``(1, n_kappa)`` a homogeneous odd polynomial law.

The sizes are chosen by cross-validation grouped by load case (contiguous blocks along s for one
load case) with the one-standard-error rule toward fewer coefficients; the moment is fitted on
the curvature by weighted least squares (the basis is nonlinear in kappa, so the compliance form
of :mod:`rodlaw.estimators.stiffness_field` does not apply). The per-cell stiffness
``stiffness_profile_`` is ``d psi / d kappa`` at ``kappa = 0`` at each cell midpoint (cells as
for the other field estimators), with the least-squares band (Student t, linear scale, the
lower end floored at 0). A cell is not identified when the noise amplification of its stiffness
(as in :func:`rodlaw.estimators.cells.identifiability`, for that linear functional of the
coefficients) exceeds ``1 / identify_tol``; its band is widened like the others'. The smooth
s-basis leaves no cell free: a cell that is not identified takes the spline's continuation from
its neighbours.
"""

from __future__ import annotations

import math
import numbers
from typing import Any, ClassVar

import numpy as np
from scipy.interpolate import BSpline

from .base import rounding_floor, weighted_lstsq
from .cells import CellFieldEstimator
from .law import FittedLaw
from .selection import fold_summary, make_folds, one_se_rule

__all__ = ["TensorLawEstimator", "odd_legendre", "s_basis"]


def s_basis(s: np.ndarray, n_s: int, length: float) -> np.ndarray:
    """Clamped uniform B-splines of degree ``min(3, n_s - 1)`` on ``[0, length]``, (n, n_s)."""
    if n_s == 1:
        return np.ones((s.size, 1))
    k = min(3, n_s - 1)
    inner = np.linspace(0.0, length, n_s - k + 1)
    t = np.r_[[0.0] * k, inner, [length] * k]
    return BSpline.design_matrix(np.clip(s, 0.0, length), t, k).toarray()


def _odd_legendre_pair(kappa: np.ndarray, n_kappa: int, kmax: float
                       ) -> tuple[np.ndarray, np.ndarray]:
    """(values linear beyond ``kmax``, d/dkappa) of ``P_1, P_3, ...``, each (n, n_kappa).

    Bonnet's recurrence ``(j + 1) P_{j+1} = (2j + 1) t P_j - j P_{j-1}`` and
    ``P'_{j+1} = P'_{j-1} + (2j + 1) P_j``, on ``t`` clipped to [-1, 1]: one pass over the
    degrees, the samples vectorized (the rod's integrator calls this on a few points at a time).
    """
    t = np.asarray(kappa, dtype=float).ravel() / kmax
    c = np.clip(t, -1.0, 1.0)
    val = np.empty((c.size, n_kappa))
    der = np.empty((c.size, n_kappa))
    p_prev, p = np.ones_like(c), c  # P_0, P_1
    d_prev, d = np.zeros_like(c), np.ones_like(c)  # P'_0, P'_1
    val[:, 0], der[:, 0] = p, d
    for j in range(1, 2 * n_kappa - 1):  # P_{j+1} from P_j, P_{j-1}
        p_prev, p, d_prev, d = p, ((2 * j + 1) * c * p - j * p_prev) / (j + 1), d, \
            d_prev + (2 * j + 1) * p
        if j % 2 == 0:  # j + 1 odd
            val[:, j // 2], der[:, j // 2] = p, d
    return val + (t - c)[:, None] * der, der / kmax


def odd_legendre(kappa: np.ndarray, n_kappa: int, kmax: float, deriv: bool = False
                 ) -> np.ndarray:
    """``P_1, P_3, ...`` of ``kappa / kmax`` (linear beyond ``|kappa| > kmax``), (n, n_kappa).

    With ``deriv`` the derivatives d/dkappa (1/length units removed by ``kmax``).
    """
    val, der = _odd_legendre_pair(kappa, n_kappa, kmax)
    return der if deriv else val


def _design(kappa: np.ndarray, s: np.ndarray, n_s: int, n_k: int, length: float, kmax: float
            ) -> np.ndarray:
    B, P = s_basis(s, n_s, length), odd_legendre(kappa, n_k, kmax)
    return (B[:, :, None] * P[:, None, :]).reshape(kappa.size, n_s * n_k)


class TensorLawEstimator(CellFieldEstimator):
    """General ``psi(kappa, s)``: B-splines in s times odd Legendre polynomials in kappa.

    Parameters
    ----------
    n_s : int or None, default None
        Number of s-basis functions; None chooses it by CV among 1, 2, 3, 4, 6, 8, ...,
        ``max_s``.
    n_kappa : int or None, default None
        Number of odd kappa-basis functions (degrees 1, 3, ...); None chooses it by CV among
        ``1 .. max_kappa``.
    max_s : int, default 8
    max_kappa : int, default 3
    n_cells, length :
        Cells of ``stiffness_profile_`` and ``to_law`` (as for
        :class:`~rodlaw.estimators.stiffness_field.StiffnessFieldEstimator`).
    cv, one_se, identify_tol, level :
        As for the other field estimators (1-SE toward fewer coefficients).

    Attributes
    ----------
    n_s_, n_kappa_ : int
        Chosen sizes.
    coef_ : ndarray of shape (n_s_, n_kappa_)
        ``c_jk`` (force x length).
    kappa_max_ : float
        Scale of the kappa basis (1/length).
    edges_, compliance_, stiffness_profile_, n_effective_parameters_, n_parameters_,
    complexity_, selection_, identifiability_, cv_results_, domain_ :
        As for the other field estimators; ``compliance_`` is ``1 / (d psi / d kappa)`` at
        ``kappa = 0`` at the cell midpoints.
    """

    #: As for the other field estimators, but any data of positive stiffness refits identically.
    sklearn_not_applicable: ClassVar[dict[str, str]] = {
        k: v for k, v in CellFieldEstimator.sklearn_not_applicable.items()
        if k != "check_fit_idempotent"}
    _band_kind = ("least-squares covariance of d psi / d kappa at kappa = 0 at the cell "
                  "midpoints, Student t, log scale; cells not identified widened")

    def __init__(self, n_s: int | None = None, n_kappa: int | None = None, max_s: int = 8,
                 max_kappa: int = 3, n_cells: int | None = None, length: float | None = None,
                 cv: Any = 5, one_se: bool = True, identify_tol: float = 0.05,
                 level: float = 0.95) -> None:
        self.n_s = n_s
        self.n_kappa = n_kappa
        self.max_s = max_s
        self.max_kappa = max_kappa
        self.n_cells = n_cells
        self.length = length
        self.cv = cv
        self.one_se = one_se
        self.identify_tol = identify_tol
        self.level = level

    def _candidates(self, has_s: bool) -> list[tuple[int, int]]:
        def sizes(fixed: Any, top: Any, name: str, grid: list[int]) -> list[int]:
            if fixed is not None:
                if not (isinstance(fixed, numbers.Integral) and fixed >= 1):
                    raise ValueError(f"{name} must be None or an integer >= 1, got {fixed!r}")
                return [int(fixed)]
            if not (isinstance(top, numbers.Integral) and top >= 1):
                raise ValueError(f"max_{name[2:]} must be an integer >= 1, got {top!r}")
            return [g for g in grid if g <= top] or [1]

        ns = sizes(self.n_s, self.max_s, "n_s", [1, 2, 3, 4, *range(6, 65, 2)])
        nk = sizes(self.n_kappa, self.max_kappa, "n_kappa", list(range(1, 11)))
        if not has_s:
            ns = [1]
        return sorted(((a, b) for a in ns for b in nk), key=lambda c: (c[0] * c[1], c[1]))

    def fit(self, X: Any, y: Any, sample_weight: Any = None, groups: Any = None,
            s: Any = None) -> TensorLawEstimator:
        """Fit ``psi(kappa, s)``, the sizes chosen by grouped CV + 1-SE.

        Parameters
        ----------
        X : array_like of shape (n, 2)
            Curvature (1/length) and arc length (length units); (n,) or (n, 1): curvature
            only (a homogeneous odd law).
        y : array_like of shape (n,)
            Moment (force x length).
        sample_weight, groups : array_like of shape (n,), optional
        s : array_like of shape (n,), optional
            Accepted for the common call; the arc length is X[:, 1].

        Returns
        -------
        self
        """
        X, y, w, groups = self._validate_fit(X, y, sample_weight, groups, s)
        kappa, s_col = self._split(X)
        candidates = self._candidates(s_col is not None)
        self.edges_, m = self._geometry(s_col, None, groups)
        length = float(self.edges_[-1])
        keep = w > 0
        k, q, wk = kappa[keep], y[keep], w[keep]
        sk = s_col[keep] if s_col is not None else np.zeros(k.size)
        kmax = float(np.max(np.abs(k)))
        if not kmax > 0:
            raise ValueError(f"{type(self).__name__}: every curvature is 0: the law's shape is "
                             "not identifiable; give loaded samples")
        n = k.size
        candidates = [c for c in candidates if c[0] * c[1] <= n - 1] or candidates[:1]
        chosen, mean, se, err, scheme = 0, np.full(1, np.nan), np.full(1, np.nan), None, ""
        if len(candidates) > 1:
            folds = make_folds(n, cv=self.cv, groups=None if groups is None else groups[keep],
                               s=sk if s_col is not None else None, keep=keep, X=X, y=y,
                               groups_all=groups)
            scheme = folds.scheme
            err = np.full((len(candidates), len(folds.splits)), np.nan)
            for c, (a, b) in enumerate(candidates):
                A = _design(k, sk, a, b, length, kmax)
                for f, (train, test) in enumerate(folds.splits):
                    ls = weighted_lstsq(A[train], q[train], wk[train])
                    if ls is None:
                        err[c, f] = np.inf
                        continue
                    e = q[test] - A[test] @ ls.coef
                    err[c, f] = float(np.sum(wk[test] * e * e) / np.sum(wk[test]))
            mean, se = fold_summary(err)
            chosen = one_se_rule(mean, se, one_se=bool(self.one_se), floor=rounding_floor(y))
        else:
            scheme = "fixed by the user (no cross-validation)"
        a, b = candidates[chosen]
        A = _design(k, sk, a, b, length, kmax)
        ls = weighted_lstsq(A, q, wk)
        if ls is None:
            raise ValueError(f"{type(self).__name__}: the design for n_s={a}, n_kappa={b} is "
                             "rank deficient; give more samples or smaller sizes")
        self.n_s_, self.n_kappa_, self.kappa_max_ = a, b, kmax
        self.coef_ = ls.coef.reshape(a, b)
        sigma2 = ls.sigma2 if math.isfinite(ls.sigma2) else 0.0
        # stiffness at kappa = 0 at the cell midpoints: a linear functional g_j of the coefficients
        mid = 0.5 * (self.edges_[:-1] + self.edges_[1:])
        d0 = odd_legendre(np.zeros(1), b, kmax, deriv=True)[0]
        g = (s_basis(mid, a, length)[:, :, None] * d0[None, None, :]).reshape(m, a * b)
        ei0 = g @ ls.coef
        if not np.all(ei0 > 0):
            bad = np.flatnonzero(~(ei0 > 0))
            raise ValueError(f"{type(self).__name__}: the fitted stiffness at zero curvature is "
                             f"<= 0 in cell(s) {bad[:5].tolist()} (n_s={a}, n_kappa={b}); give "
                             "more loads or fix smaller sizes (n_s, n_kappa)")
        G = A.T @ (A * wk[:, None])
        lam_max = float(np.linalg.eigvalsh(G)[-1])
        gi = np.einsum("ij,jk,ik->i", g, ls.cov_unscaled, g)
        amp = np.sqrt(np.maximum(gi, 0.0) * lam_max) / np.maximum(np.linalg.norm(g, axis=1),
                                                                   1e-300)
        tol = float(self.identify_tol)
        ident = amp <= 1.0 / tol
        self.compliance_ = 1.0 / ei0
        self.cell_amplification_, self.cell_identified_ = amp, ident
        from scipy import stats  # lazily: scipy.stats is slow to import

        z = float(stats.t.ppf(0.5 + float(self.level) / 2, max(ls.dof, 1)))
        var_c = sigma2 * gi / ei0**4  # delta method: var(1/EI) = var(EI) / EI^4
        self._set_profile(var_c, z)
        sv = np.sqrt(np.maximum(np.linalg.eigvalsh(G), 0.0))
        not_id = [int(j) for j in np.flatnonzero(~ident)]
        self.identifiability_ = {
            "rank": int(np.sum(sv > 1e-12 * sv[-1] * max(A.shape))), "n_parameters": a * b,
            "condition_number": float(sv[-1] / sv[0]) if sv[0] > 0 else math.inf,
            "amplification": [float(v) for v in amp], "not_identified": not_id,
            "identify_tol": tol,
            "advice": ("every cell is identified by the calibration loads" if not not_id else
                       f"cells {not_id[:8]} are not identified (the moment is ~0 there at every "
                       "load); add a pure tip moment (it bends every cell equally)"),
            "note": ("from one load case, variation along s and nonlinearity in kappa cannot "
                     "be told apart (each s sees one curvature)" if groups is None or
                     np.unique(groups[keep]).size < 2 else ""),
        }
        self.n_parameters_ = a * b
        self.n_effective_parameters_ = float(a * b)
        self.complexity_ = f"n_s={a}, n_kappa={b}"
        self.sigma_ = float(np.sqrt(sigma2))
        self.domain_ = (-kmax, kmax)
        self.cv_results_ = {"complexity": np.asarray([f"n_s={c[0]}, n_kappa={c[1]}"
                                                      for c in candidates]),
                            "mean_cv_error": mean, "std_error": se,
                            "chosen": np.arange(len(candidates)) == chosen,
                            "fold_errors": err if err is not None else np.full((1, 0), np.nan),
                            "scheme": np.asarray(scheme)}
        self.cv_scheme_ = scheme
        self.selection_ = (f"n_s={a}, n_kappa={b} ({a * b} coefficients) by CV ({scheme}) + "
                           + ("1-SE rule toward fewer coefficients" if self.one_se else
                              "minimum CV error") if len(candidates) > 1 else
                           f"n_s={a}, n_kappa={b}, {scheme}")
        return self

    def _psi(self, kappa: np.ndarray, s: np.ndarray | None, deriv: bool) -> np.ndarray:
        length = float(self.edges_[-1])
        sv = np.zeros(kappa.size) if s is None else s
        B = s_basis(sv, self.n_s_, length)
        P = odd_legendre(kappa, self.n_kappa_, self.kappa_max_, deriv=deriv)
        if deriv:  # beyond kappa_max the derivative is the end slope
            P = odd_legendre(np.clip(kappa, -self.kappa_max_, self.kappa_max_), self.n_kappa_,
                             self.kappa_max_, deriv=True)
        return np.einsum("ij,jk,ik->i", B, self.coef_, P)

    def predict(self, X: Any) -> np.ndarray:
        """Moment ``psi(kappa, s)`` (force x length), shape (n,), for X of shape (n, 2)."""
        kappa, s = self._validate_predict(X)
        return self._psi(kappa, s, deriv=False)

    def derivative(self, X: Any) -> np.ndarray:
        """Stiffness ``d psi / d kappa`` (force x length^2), shape (n,)."""
        kappa, s = self._validate_predict(X)
        return self._psi(kappa, s, deriv=True)

    def to_law(self) -> Any:
        """:class:`rodlaw.rod.PiecewiseLaw`: per cell, psi(kappa, s) at the cell's midpoint.

        Each cell's law is a :class:`~rodlaw.estimators.law.FittedLaw` of the odd polynomial
        ``sum_k (sum_j c_jk B_j(s_mid)) phi_k(kappa)`` (linear beyond ``kappa_max``), exact at
        the midpoints; the field varies within a cell only through the s-splines (a cell
        resolution approximation).
        """
        from rodlaw.rod import PiecewiseLaw

        length = float(self.edges_[-1])
        mid = 0.5 * (self.edges_[:-1] + self.edges_[1:])
        coefs = s_basis(mid, self.n_s_, length) @ self.coef_  # (m, n_kappa)
        kmax, nk = self.kappa_max_, self.n_kappa_

        def evaluator(c: np.ndarray) -> Any:
            def evaluate(kk: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
                val, der = _odd_legendre_pair(kk, nk, kmax)
                return val @ c, der @ c
            return evaluate

        laws = [FittedLaw(evaluator(c), (-kmax, kmax), name=f"TensorLawEstimator cell {j}",
                          warn=False) for j, c in enumerate(coefs)]
        return PiecewiseLaw(self.edges_, laws)

