"""TypedStiffnessEstimator: cells labelled by type (a sequence), one stiffness per type.

cgDNA's idea: the stiffness of a cell depends only on its type (its letter of a sequence), so
the law ``psi(kappa, s) = EI_{type(s)} kappa`` has one parameter per type, pooled over all the
cells of that type, and is identifiable from far fewer loads than a free per-cell field (a
single load case identifies every type that occurs where the moment is not ~0). It is fitted in
the compliances ``C_t = 1 / EI_t`` as ``kappa = C(s) q`` by weighted least squares (errors in
variables; a station at an interior cell edge sees the two adjacent cells:
:func:`rodlaw.estimators.cells.moment_design`).

Two candidates are compared by cross-validation grouped by load case (contiguous blocks along s
for one load case) with the one-standard-error rule toward the simpler: one stiffness for the
whole rod (homogeneous), then one per type. With ``cell_types=None`` (or one label) only the
homogeneous law is fitted. A type that is not identified (every cell of it has moment ~0 at
every load) takes the homogeneous (pooled) stiffness and a wide band. The band is the
least-squares covariance of the compliances, Student t, mapped to EI on a log scale.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from .base import rounding_floor
from .cells import CellFieldEstimator, cell_weights, identifiability, moment_design
from .selection import fold_summary, make_folds, one_se_rule

__all__ = ["TypedStiffnessEstimator"]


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

    Attributes
    ----------
    types_ : tuple of str
        The distinct labels, in order of first appearance.
    type_stiffness_ : dict of str to float
        EI per type (force x length^2) of the chosen model (all equal if homogeneous).
    type_band_ : dict of str to [lo, hi]
    edges_, compliance_, stiffness_profile_, n_effective_parameters_, n_parameters_,
    complexity_, selection_, identifiability_, cv_results_, domain_ :
        As for :class:`~rodlaw.estimators.stiffness_field.StiffnessFieldEstimator`
        (``identifiability_["not_identified"]`` lists types, ``not_identified_cells`` cells).
    """

    _band_kind = "least-squares covariance of the compliance, Student t, log scale"

    def __init__(self, cell_types: Sequence[str] | None = None, n_cells: int | None = None,
                 length: float | None = None, cv: Any = 5, one_se: bool = True,
                 identify_tol: float = 0.05, level: float = 0.95) -> None:
        self.cell_types = cell_types
        self.n_cells = n_cells
        self.length = length
        self.cv = cv
        self.one_se = one_se
        self.identify_tol = identify_tol
        self.level = level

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
                ei_eff = 1.0 / (Hk @ (maps[name] @ full[0])) if full else None
                for f, (train, test) in enumerate(folds.splits):
                    fit = _lstsq(D[train], k[train], wk[train])
                    if fit is None or ei_eff is None or not np.all(fit[0] > 0):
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
        if fits[name] is None or not np.all(fits[name][0] > 0):  # type: ignore[index]
            name = "homogeneous"
        coef, g_inv = fits[name]  # type: ignore[misc]
        D = designs[name]
        if name == "typed":
            c_h = float(fits["homogeneous"][0][0])  # type: ignore[index]
            E = np.zeros((len(types), coef.size))
            E[np.flatnonzero(ident_t), np.arange(coef.size)] = 1.0
            c_t = E @ coef + np.where(ident_t, 0.0, c_h)
            var_t = np.einsum("ij,jk,ik->i", E, g_inv, E)
            var_t = np.where(ident_t, var_t, float(fits["homogeneous"][1][0, 0]))  # type: ignore
        else:
            c_t = np.full(len(types), float(coef[0]))
            var_t = np.full(len(types), float(g_inv[0, 0]))
        r = k - D @ coef
        resid_dof = n - coef.size
        sigma2 = float(np.sum(wk * r * r) / resid_dof) if resid_dof > 0 else 0.0
        from scipy import stats  # lazily: scipy.stats is slow to import

        z = float(stats.t.ppf(0.5 + float(self.level) / 2, max(resid_dof, 1)))
        cell_type = np.array([types.index(t) for t in labels])
        if name == "homogeneous" and len(types) > 1:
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
        self.n_parameters_ = int(coef.size)
        self.n_effective_parameters_ = float(coef.size)
        self.complexity_ = int(coef.size)
        self.sigma_ = float(np.sqrt(sigma2))
        self.domain_ = (float(min(np.min(k), 0.0)), float(max(np.max(k), 0.0)))
        self.cv_results_ = {"complexity": np.asarray(names), "mean_cv_error": mean,
                            "std_error": se, "chosen": np.arange(len(names)) == chosen,
                            "fold_errors": err, "scheme": np.asarray(scheme)}
        self.cv_scheme_ = scheme
        self.selection_ = (
            f"{name} ({coef.size} stiffness(es) for {len(types)} type(s) on {m} cells) by CV "
            f"({scheme}) + " + ("1-SE rule toward the homogeneous law" if self.one_se else
                                "minimum CV error") if len(names) > 1 else
            f"{name} ({len(types)} type(s) on {m} cells), {scheme}")
        return self
