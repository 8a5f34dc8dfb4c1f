"""TypedStiffnessEstimator: cells labelled by type (a sequence), one stiffness per type.

cgDNA's idea: the stiffness of a cell depends only on its type (its letter of a sequence), so
the law ``psi(kappa, s) = EI_{type(s)} kappa`` has one parameter per type, pooled over all the
cells of that type, and is identifiable from far fewer loads than a free per-cell field (a
single load case identifies every type that occurs where the moment is not ~0). It is fitted in
the compliances ``C_t = 1 / EI_t`` as ``kappa = C(s) q`` by weighted least squares (errors in
variables; a station at an interior cell edge sees the two adjacent cells:
:func:`rodlaw.estimators.cells.moment_design`).

Candidates are compared by cross-validation grouped by load case (contiguous blocks along s
for one load case) with the one-standard-error rule toward the simpler: one stiffness for the
whole rod (homogeneous), then one per type; then each of them times a shared nonlinear shape
``g(kappa) = kappa + sum_j a_j kmax (kappa / kmax)^(2j+1)`` (j = 1 .. ``max_shape``, ``kmax``
the largest |kappa| of the samples; ``g'(0) = 1``, odd), ``psi(kappa, s) = EI_{type(s)}
g(kappa)``: a softening shape whose ``g'`` vanishes inside the range is a kink (the law's
limit moment ``EI_t max g``, :func:`rodlaw.rod.limit_moment`), a stiffening one stiffens every
type alike. The shape keeps the compliance form linear in the unknowns,
``g(kappa) = C(s) q``, i.e. ``kappa = C(s) q - sum_j a_j phi_j(kappa)``. With
``cell_types=None`` (or one label) only the homogeneous law (and its shapes) is fitted. A
type that is not identified (every cell of it has moment ~0 at every load) takes the
homogeneous (pooled) stiffness and a wide band. The band is the least-squares covariance of
the compliances, Student t, mapped to EI on a log scale.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from .base import rounding_floor
from .cells import CellFieldEstimator, cell_weights, identifiability, moment_design
from .selection import fold_summary, make_folds, one_se_rule

__all__ = ["TypedStiffnessEstimator"]


def _shape_basis(kappa: np.ndarray, n: int, kmax: float, deriv: bool = False) -> np.ndarray:
    """``phi_j(kappa) = kmax (kappa / kmax)^(2j+1)``, j = 1..n (or d/dkappa), shape (len, n);
    beyond ``|kappa| > kmax`` each continues with its end slope."""
    t = np.clip(kappa / kmax, -1.0, 1.0)
    p = 2 * np.arange(1, n + 1) + 1
    d = p * t[:, None] ** (p - 1)
    if deriv:
        return d
    out = kmax * t[:, None] ** p
    return out + (kappa / kmax - t)[:, None] * kmax * d  # the linear continuation


def _lstsq(A: np.ndarray, k: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    G = A.T @ (A * w[:, None])
    try:
        g_inv = np.linalg.inv(G)
    except np.linalg.LinAlgError:
        return None
    if not np.all(np.isfinite(g_inv)):
        return None
    return g_inv @ (A.T @ (w * k)), g_inv


class TypedStiffnessEstimator(CellFieldEstimator):
    """One stiffness per cell type, pooled over the cells of that type.

    Parameters
    ----------
    cell_types : sequence of str or None, default None
        One label per cell, from the clamp to the tip (e.g. ``tuple("ATGC...")``); None: one
        type (a homogeneous linear law).
    n_cells : int or None, default None
        Number of equal cells; None: ``len(cell_types)``, or without types the number of
        distinct arc lengths minus 1.
    length : float or None, default None
        Rod length (length units); None: the largest s.
    cv : int, splitter or iterable of (train, test), default 5
        Folds (grouped by load case).
    one_se : bool, default True
        One-standard-error rule toward the homogeneous law (True) or the smaller CV error.
    identify_tol : float, default 0.05
        A type is identified when its noise amplification is at most ``1 / identify_tol``.
    level : float, default 0.95
        Confidence level of the bands.
    max_shape : int, default 3
        Most odd terms of the shared shape g beyond the linear one (0: linear laws only).

    Attributes
    ----------
    types_ : tuple of str
        The distinct labels, in order of first appearance.
    type_stiffness_ : dict of str to float
        EI per type (force x length^2) of the chosen model (all equal if homogeneous).
    type_band_ : dict of str to [lo, hi]
    shape_coef_ : ndarray of shape (j,)
        The coefficients ``a_j`` of the shape g (empty: a linear law).
    kappa_max_ : float
        ``kmax`` of the shape's basis (1/length).
    edges_, compliance_, stiffness_profile_, n_effective_parameters_, n_parameters_,
    complexity_, selection_, identifiability_, cv_results_, domain_ :
        As for :class:`~rodlaw.estimators.stiffness_field.StiffnessFieldEstimator`
        (``identifiability_["not_identified"]`` lists types, ``not_identified_cells`` cells).
    """

    _band_kind = "least-squares covariance of the compliance, Student t, log scale"

    def __init__(self, cell_types: Sequence[str] | None = None, n_cells: int | None = None,
                 length: float | None = None, cv: Any = 5, one_se: bool = True,
                 identify_tol: float = 0.05, level: float = 0.95, max_shape: int = 3) -> None:
        self.cell_types = cell_types
        self.n_cells = n_cells
        self.length = length
        self.cv = cv
        self.one_se = one_se
        self.identify_tol = identify_tol
        self.level = level
        self.max_shape = max_shape

    def _labels(self) -> list[str] | None:
        if self.cell_types is None:
            return None
        if isinstance(self.cell_types, str):
            labels = list(self.cell_types)
        else:
            try:
                labels = [str(t) for t in self.cell_types]
            except TypeError:
                raise ValueError(f"cell_types must be None or a sequence of labels (one per "
                                 f"cell), got {self.cell_types!r}") from None
        if not labels:
            raise ValueError("cell_types must hold one label per cell, got none")
        if self.n_cells is not None and self.n_cells != len(labels):
            raise ValueError(f"cell_types has {len(labels)} labels but n_cells = "
                             f"{self.n_cells}: give one label per cell (or n_cells=None)")
        return labels

    def fit(self, X: Any, y: Any, sample_weight: Any = None, groups: Any = None,
            s: Any = None) -> TypedStiffnessEstimator:
        """Fit one stiffness per type (or one for the rod), chosen by grouped CV + 1-SE.

        Parameters
        ----------
        X : array_like of shape (n, 2)
            Curvature (1/length) and arc length (length units); (n,) or (n, 1): curvature
            only (one cell).
        y : array_like of shape (n,)
            Moment (force x length).
        sample_weight : array_like of shape (n,), optional
        groups : array_like of shape (n,), optional
            Load case of each sample.
        s : array_like of shape (n,), optional
            Accepted for the common call; the arc length is X[:, 1] (a varying s with a
            one-column X is a ValueError).

        Returns
        -------
        self
        """
        labels = self._labels()
        X, y, w, groups = self._validate_fit(X, y, sample_weight, groups, s)
        kappa, s_col = self._split(X)
        if labels is not None and s_col is None and len(labels) > 1:
            raise ValueError("cell_types needs the arc length: give X of shape (n, 2), "
                             "columns (kappa, s)")
        self.edges_, m = self._geometry(s_col, None if labels is None or s_col is None
                                        else len(labels), groups)
        if labels is None:
            labels = ["all"] * m
        if len(labels) != m:
            raise ValueError(f"cell_types has {len(labels)} labels for {m} cells")
        types = list(dict.fromkeys(labels))
        T = np.zeros((m, len(types)))
        T[np.arange(m), [types.index(t) for t in labels]] = 1.0
        keep = w > 0
        H = cell_weights(s_col, self.edges_) if s_col is not None else np.ones((y.size, 1))
        Hk, k, wk, q = H[keep], kappa[keep], w[keep], y[keep]
        if not np.any(np.abs(q) > 0):
            raise ValueError(f"{type(self).__name__}: every moment is 0, so no stiffness is "
                             "identifiable: give loaded samples")
        Ak = (moment_design(s_col, y, groups, self.edges_) if s_col is not None
              else y[:, None] * H)[keep]
        A = Ak @ T
        tol = float(self.identify_tol)
        report, amp_t, ident_t = identifiability(A, wk, tol, types)
        maps = {"homogeneous": np.ones((m, 1))}
        if len(types) > 1 and ident_t.any():
            maps["typed"] = T[:, ident_t]
        designs = {name: Ak @ Tn for name, Tn in maps.items()}
        n_shape = self._max_shape()
        kmax = float(np.max(np.abs(k))) if k.size else 0.0
        shapes = {name: 0 for name in designs}
        if n_shape and kmax > 0:
            psi = _shape_basis(k, n_shape, kmax)
            linear = list(maps)
            for j in range(1, n_shape + 1):
                for name in linear:
                    shaped = f"{name}+shape{j}"
                    designs[shaped] = np.column_stack([designs[name], -psi[:, :j]])
                    shapes[shaped] = j
                    maps[shaped] = maps[name]
        names = list(designs)
        n = k.size
        err = np.full((len(names), 0), np.nan)
        scheme = "one candidate (no cross-validation)"
        chosen = 0
        if len(names) > 1:
            folds = make_folds(n, cv=self.cv, groups=None if groups is None else groups[keep],
                               s=None if s_col is None else s_col[keep], keep=keep, X=X, y=y,
                               groups_all=groups)
            scheme = folds.scheme
            err = np.full((len(names), len(folds.splits)), np.nan)
            for c, name in enumerate(names):
                D = designs[name]
                full = _lstsq(D, k, wk)
                nc = D.shape[1] - shapes[name]  # the compliances (the shape's a_j after them)
                ei_eff = (1.0 / (Hk @ (maps[name] @ full[0][:nc])) if full and
                          np.all(full[0][:nc] > 0) else None)
                for f, (train, test) in enumerate(folds.splits):
                    fit = _lstsq(D[train], k[train], wk[train])
                    if fit is None or ei_eff is None or not np.all(fit[0][:nc] > 0):
                        err[c, f] = np.inf
                        continue
                    eq = (k[test] - D[test] @ fit[0]) * ei_eff[test]
                    err[c, f] = float(np.sum(wk[test] * eq * eq) / np.sum(wk[test]))
            mean, se = fold_summary(err)
            chosen = one_se_rule(mean, se, one_se=bool(self.one_se), floor=rounding_floor(y))
        else:
            mean, se = np.full(1, np.nan), np.full(1, np.nan)
        fits = {name: _lstsq(D, k, wk) for name, D in designs.items()}
        if fits["homogeneous"] is None or not fits["homogeneous"][0][0] > 0:
            raise ValueError(f"{type(self).__name__}: the samples give no positive stiffness "
                             "(moment and curvature of opposite signs); check the samples")
        name = names[chosen]
        nshape = shapes[name]
        if fits[name] is None or not np.all(
                fits[name][0][:fits[name][0].size - nshape] > 0):  # type: ignore[index]
            name, nshape = "homogeneous", 0
        full_coef, full_inv = fits[name]  # type: ignore[misc]
        D = designs[name]
        r = k - D @ full_coef
        nc = full_coef.size - nshape
        coef, g_inv = full_coef[:nc], full_inv[:nc, :nc]
        self.shape_coef_ = full_coef[nc:].copy()
        self.kappa_max_ = kmax
        if name.startswith("typed"):
            # a type not identified takes the homogeneous fit's (with the same shape) stiffness
            pooled = fits["homogeneous" + (f"+shape{nshape}" if nshape else "")]
            if pooled is None or not pooled[0][0] > 0:
                pooled = fits["homogeneous"]
            c_h = float(pooled[0][0])  # type: ignore[index]
            E = np.zeros((len(types), coef.size))
            E[np.flatnonzero(ident_t), np.arange(coef.size)] = 1.0
            c_t = E @ coef + np.where(ident_t, 0.0, c_h)
            var_t = np.einsum("ij,jk,ik->i", E, g_inv, E)
            var_t = np.where(ident_t, var_t, float(pooled[1][0, 0]))  # type: ignore[index]
        else:
            c_t = np.full(len(types), float(coef[0]))
            var_t = np.full(len(types), float(g_inv[0, 0]))
        resid_dof = n - full_coef.size
        sigma2 = float(np.sum(wk * r * r) / resid_dof) if resid_dof > 0 else 0.0
        from scipy import stats  # lazily: scipy.stats is slow to import

        z = float(stats.t.ppf(0.5 + float(self.level) / 2, max(resid_dof, 1)))
        cell_type = np.array([types.index(t) for t in labels])
        if name.startswith("homogeneous") and len(types) > 1:
            amp_c, ident_c = np.full(m, float(np.min(amp_t))), np.ones(m, dtype=bool)
            report["note"] = ("the homogeneous law was chosen: the types' stiffnesses are not "
                              "told apart by the cross-validation")
        else:
            amp_c, ident_c = amp_t[cell_type], ident_t[cell_type]
        self.compliance_ = c_t[cell_type]
        self.cell_amplification_ = amp_c
        self.cell_identified_ = ident_c
        self._set_profile(sigma2 * var_t[cell_type], z)
        band = np.array(self.stiffness_profile_["band"])
        first = [int(np.flatnonzero(cell_type == i)[0]) for i in range(len(types))]
        self.types_ = tuple(types)
        self.type_stiffness_ = {t: float(1.0 / c_t[i]) for i, t in enumerate(types)}
        self.type_band_ = {t: [float(band[first[i], 0]), float(band[first[i], 1])]
                           for i, t in enumerate(types)}
        report["identify_tol"] = tol
        report["not_identified_cells"] = [int(j) for j in np.flatnonzero(~ident_c)]
        report["advice"] = (
            "every type is identified by the calibration loads" if not report["not_identified"]
            else f"types {', '.join(report['not_identified'])} are not identified (their cells "
                 "have moment ~0 at every load); they take the homogeneous stiffness. Add a "
                 "pure tip moment (it bends every cell equally) to identify them")
        self.identifiability_ = report
        self.n_parameters_ = int(full_coef.size)
        self.n_effective_parameters_ = float(full_coef.size)
        self.complexity_ = int(full_coef.size)
        self.sigma_ = float(np.sqrt(sigma2))
        self.domain_ = (float(min(np.min(k), 0.0)), float(max(np.max(k), 0.0)))
        self.cv_results_ = {"complexity": np.asarray(names), "mean_cv_error": mean,
                            "std_error": se, "chosen": np.arange(len(names)) == chosen,
                            "fold_errors": err, "scheme": np.asarray(scheme)}
        self.cv_scheme_ = scheme
        shaped = (f", times a shape g with {nshape} odd term(s) beyond kappa" if nshape
                  else "")
        self.selection_ = (
            f"{name} ({coef.size} stiffness(es) for {len(types)} type(s) on {m} cells"
            f"{shaped}) by CV "
            f"({scheme}) + " + ("1-SE rule toward the homogeneous law" if self.one_se else
                                "minimum CV error") if len(names) > 1 else
            f"{name} ({len(types)} type(s) on {m} cells), {scheme}")
        return self

    def _max_shape(self) -> int:
        n = self.max_shape
        if not (isinstance(n, int | np.integer) and not isinstance(n, bool) and 0 <= n <= 6):
            raise ValueError(f"max_shape must be an int in [0, 6] (odd terms of the shape g "
                             f"beyond kappa), got {n!r}")
        return int(n)

    def _shape(self, kappa: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """g(kappa) and g'(kappa), shape (n,) each (g = kappa for a linear law)."""
        a = getattr(self, "shape_coef_", np.empty(0))
        if a.size == 0:
            return kappa, np.ones_like(kappa)
        g = kappa + _shape_basis(kappa, a.size, self.kappa_max_) @ a
        dg = 1.0 + _shape_basis(kappa, a.size, self.kappa_max_, deriv=True) @ a
        return g, dg

    def predict(self, X: Any) -> np.ndarray:
        """Moment ``psi(kappa, s) = g(kappa) / C(s)`` (force x length), shape (n,).

        Parameters
        ----------
        X : array_like of shape (n, 2)
            Curvature (1/length) and arc length (length units); a sample at an interior cell
            edge sees the harmonic mean of the adjacent cells' stiffness.
        """
        kappa, c = self._effective_compliance(X)
        return self._shape(kappa)[0] / c

    def derivative(self, X: Any) -> np.ndarray:
        """Stiffness ``d psi / d kappa = g'(kappa) / C(s)`` (force x length^2), shape (n,)."""
        kappa, c = self._effective_compliance(X)
        return self._shape(kappa)[1] / c

    def to_law(self) -> Any:
        """The forward solvers' law: a :class:`rodlaw.rod.PiecewiseLaw` with a LinearLaw per
        cell (a linear shape), or a :class:`rodlaw.rod.SeparableLaw` of the per-cell stiffness
        (a :class:`rodlaw.rod.PiecewiseField`) times the shape g (a
        :class:`~rodlaw.estimators.law.FittedLaw` on ``[-kmax, kmax]``, linear beyond)."""
        a = getattr(self, "shape_coef_", np.empty(0))
        if a.size == 0:
            return super().to_law()
        from rodlaw.rod import PiecewiseField, SeparableLaw

        from .law import FittedLaw

        kmax = float(self.kappa_max_)
        base = FittedLaw(self._shape, (-kmax, kmax), name="TypedStiffnessEstimator shape g",
                         warn=False)
        return SeparableLaw(PiecewiseField(self.edges_, 1.0 / self.compliance_), base)
