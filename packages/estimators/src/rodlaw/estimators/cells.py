"""Shared machinery of the estimators of laws that vary along s, psi(kappa, s) (per-cell fields).

The rod ``[0, L]`` is divided into ``m`` equal cells; the law of cell ``j`` is linear,
``psi(kappa, s) = EI_j kappa``, written through its compliance ``C_j = 1 / EI_j``. The
estimators fit the curvature on the moment (``kappa = C(s) q``): the inverse rod problem gives a
nearly noise-free moment and a curvature that carries the noise of a double differentiation, so
the noise is in the regressand where least squares expects it (errors in variables, as
``regress="curvature"`` of the homogeneous estimators), and the design is linear in the
compliances.

Samples at a cell edge
----------------------
Lattice stations sit at the cell edges ``s = 0, h, 2h, ..., L``. A curvature measured at an
interior edge is a turning angle: the hat-weighted mean of ``q(s) C(s)`` over the two
half-cells around it. At a constant moment that is the **mean compliance of the two adjacent
cells**, ``kappa = q (C_left + C_right) / 2``, i.e. the **harmonic mean** of their stiffnesses,
``EI_edge = 2 / (1 / EI_left + 1 / EI_right)`` (:func:`cell_weights`, rows sum to 1); the fits use
the moment's variation between neighbouring stations as well (:func:`moment_design`). A sample
strictly inside a cell measures that cell; ``s = 0`` measures the first cell and ``s = L`` the
last. "At an edge" means within :data:`EDGE_TOL` of the cell length. ``predict`` applies the
harmonic-mean rule (it sees one sample, no neighbours), so at an interior station it differs from
the forward law of :meth:`CellFieldEstimator.to_law` (right-continuous at a break, as every field
law of rodlaw.rod) by design; inside a cell the two agree exactly.

Identifiability
---------------
For the weighted design ``A`` (``A_ij = q_i H_ij``, ``G = A^T W A``), the noise amplification of
cell (or type) ``j`` is ``a_j = sqrt((G^-1)_jj lambda_max(G))``: its standard error in units of
the standard error of the best-determined combination of parameters. ``a_j`` grows as
``q_max / q_j``: a cell whose moment is ~0 at every load (near a free end under a tip force,
at an inflection point) is not identified. A cell is *identified* when
``a_j <= 1 / identify_tol`` (default ``identify_tol = 0.05``: information at least
``identify_tol^2`` of the best). The estimators never fit the cells that are not identified to
their own samples: they are filled from the identified neighbours (see each estimator), and
their band is widened to at least ``EI / (1 + identify_tol a_j) .. EI (1 + identify_tol a_j)``
(factor at least 2; :data:`MAX_BAND_FACTOR` for cells with no information at all).
"""

from __future__ import annotations

import logging
import math
import numbers
from typing import Any, ClassVar

import numpy as np
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.utils.validation import _check_sample_weight, check_is_fitted, validate_data

__all__ = ["EDGE_TOL", "MAX_BAND_FACTOR", "MAX_CELLS", "CellFieldEstimator", "cell_weights",
           "identifiability", "log_band", "moment_design"]

log = logging.getLogger("rodlaw.estimators")

#: A sample is at a cell edge when within this fraction of the cell length of it (the arc
#: lengths the inverse reconstructs from a deformed centerline differ from the material
#: stations by the chord error, ~1e-3 of a cell).
EDGE_TOL = 0.05
#: Band factor (EI_hi / EI) of a cell the data say nothing about.
MAX_BAND_FACTOR = 1e6
#: Largest number of cells inferred from the samples' distinct arc lengths.
MAX_CELLS = 500
_RANK_RTOL = 1e-12


def cell_weights(s: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Which cells each sample measures: the compliance weights of the samples, rows sum to 1.

    Parameters
    ----------
    s : ndarray of shape (n,)
        Arc lengths (length units) in ``[0, L]``.
    edges : ndarray of shape (m + 1,)
        Equally spaced cell edges ``0 .. L``.

    Returns
    -------
    ndarray of shape (n, m)
        1 in the sample's cell; 1/2 and 1/2 in the two cells adjacent to an interior edge
        (within :data:`EDGE_TOL` of the cell length); ``s = 0`` and ``s = L`` see the end cells.
    """
    m = edges.size - 1
    h = float(edges[-1] - edges[0]) / m
    n = s.size
    t = (s - edges[0]) / h
    nearest = np.rint(t)
    at_edge = (np.abs(t - nearest) <= EDGE_TOL) & (nearest >= 1) & (nearest <= m - 1)
    cell = np.clip(np.floor(t + EDGE_TOL), 0, m - 1).astype(np.intp)
    H = np.zeros((n, m))
    rows = np.arange(n)
    H[rows[~at_edge], cell[~at_edge]] = 1.0
    e = nearest[at_edge].astype(np.intp)
    H[rows[at_edge], e - 1] = 0.5
    H[rows[at_edge], e] = 0.5
    return H


def moment_design(s: np.ndarray, q: np.ndarray, groups: np.ndarray | None,
                  edges: np.ndarray) -> np.ndarray:
    """Design of ``kappa = A C``: what each sample's curvature measures of the cell compliances.

    A station's curvature from a centerline is a turning angle: the hat-weighted mean of
    ``q(s) C(s)`` over the two half-cells around it. With the moment linear between the
    neighbouring stations of the same load case, the station at an interior edge sees
    ``C_left (q_prev / 6 + q / 3) + C_right (q / 3 + q_next / 6)`` (``q/2 + q/2`` when the
    moment is constant); without a neighbour at one cell length (generic samples) it is
    ``q H`` (:func:`cell_weights`).

    Parameters
    ----------
    s, q : ndarray of shape (n,)
        Arc lengths (length units) and moments (force x length).
    groups : ndarray of shape (n,) or None
        Load case of each sample (neighbours are taken within a load case).
    edges : ndarray of shape (m + 1,)

    Returns
    -------
    ndarray of shape (n, m)
    """
    H = cell_weights(s, edges)
    A = q[:, None] * H
    m = edges.size - 1
    if m < 2:
        return A
    h = float(edges[-1] - edges[0]) / m
    g = np.zeros(s.size) if groups is None else np.unique(groups, return_inverse=True)[1]
    order = np.lexsort((s, g))
    so, go, qo = s[order], g[order], q[order]
    near = (go[1:] == go[:-1]) & (np.abs(np.diff(so) - h) <= 2 * EDGE_TOL * h)
    q_prev, q_next = qo.copy(), qo.copy()
    q_prev[1:] = np.where(near, qo[:-1], qo[1:])
    q_next[:-1] = np.where(near, qo[1:], qo[:-1])
    back = np.empty_like(order)
    back[order] = np.arange(order.size)
    q_prev, q_next = q_prev[back], q_next[back]
    t = s / h
    e = np.rint(t).astype(np.intp)
    at_edge = (np.abs(t - e) <= EDGE_TOL) & (e >= 1) & (e <= m - 1)
    rows = np.flatnonzero(at_edge)
    A[rows, e[rows] - 1] = q_prev[rows] / 6 + q[rows] / 3
    A[rows, e[rows]] = q[rows] / 3 + q_next[rows] / 6
    return A


def identifiability(A: np.ndarray, w: np.ndarray, identify_tol: float, labels: list[str]
                    ) -> tuple[dict[str, Any], np.ndarray, np.ndarray]:
    """Numerical rank, condition number and the parameters that are not identified.

    Parameters
    ----------
    A : ndarray of shape (n, p)
        Design (``kappa ~ A c``), before any penalty.
    w : ndarray of shape (n,)
        Sample weights.
    identify_tol : float
        A parameter is identified when its noise amplification is at most ``1 / identify_tol``.
    labels : list of str
        A name per parameter (for the report).

    Returns
    -------
    report : dict
        ``rank``, ``n_parameters``, ``condition_number`` (of ``sqrt(W) A``; ``inf`` when rank
        deficient), ``amplification`` (per parameter), ``not_identified`` (labels).
    amplification : ndarray of shape (p,)
    identified : ndarray of bool, shape (p,)
    """
    sw = np.sqrt(w)[:, None] * A
    G = sw.T @ sw
    ev, V = np.linalg.eigh(G)
    ev_max = float(ev[-1]) if ev.size else 0.0
    floor = _RANK_RTOL * ev_max * max(A.shape)
    good = ev > floor
    rank = int(good.sum())
    cond = math.sqrt(ev_max / float(ev[0])) if ev.size and ev[0] > floor else math.inf
    with np.errstate(divide="ignore"):
        inv = np.where(good, ev_max / np.where(good, ev, 1.0), 0.0)
    amp2 = (V * V) @ inv
    # a parameter is not identified when most of it lies in the null space (squared
    # projection above 1/2: a cell without samples, a tip cell whose moment vanishes); a null
    # direction spread thinly over many cells (e.g. the alternation of cells that the
    # stations do not separate) is left to the estimators' penalties, not declared for each
    in_null = ((V[:, ~good] ** 2).sum(axis=1) > 0.5) if (~good).any() \
        else np.zeros(A.shape[1], dtype=bool)
    amp = np.where(in_null | (ev_max <= 0), np.inf, np.sqrt(amp2))
    identified = amp <= 1.0 / identify_tol
    report = {"rank": rank, "n_parameters": int(A.shape[1]), "condition_number": cond,
              "amplification": [float(a) for a in amp],
              "not_identified": [lab for lab, ok in zip(labels, identified, strict=True)
                                 if not ok]}
    return report, amp, identified


def log_band(c: np.ndarray, var_c: np.ndarray, z: float, amp: np.ndarray,
             identified: np.ndarray, identify_tol: float) -> np.ndarray:
    """Band of the stiffness ``EI = 1 / C`` from the compliance and its variance (log scale).

    Parameters
    ----------
    c, var_c : ndarray of shape (m,)
        Compliance per cell and its variance.
    z : float
        Quantile of the band (e.g. Student t at 97.5%).
    amp, identified : ndarray of shape (m,)
        Noise amplification and identification of each cell.
    identify_tol : float

    Returns
    -------
    ndarray of shape (m, 2)
        ``[lo, hi]`` of EI per cell: ``EI exp(-+ z sd(C)/C)``, widened for the cells that are
        not identified to at least the factor ``1 + identify_tol a_j`` (capped at
        :data:`MAX_BAND_FACTOR`).
    """
    ei = 1.0 / c
    half = z * np.sqrt(np.maximum(var_c, 0.0)) / np.abs(c)
    wide = np.log(np.minimum(1.0 + identify_tol * np.where(np.isfinite(amp), amp, np.inf),
                             MAX_BAND_FACTOR))
    half = np.where(identified, half, np.maximum(half, wide))
    half = np.minimum(half, math.log(MAX_BAND_FACTOR))
    return np.column_stack([ei * np.exp(-half), ei * np.exp(half)])


class CellFieldEstimator(RegressorMixin, BaseEstimator):
    """Base of the per-cell field estimators: X = (kappa, s), a linear law per cell.

    Subclasses implement ``_fit_cells(q, kappa, w, H, groups, s)`` returning the compliance per
    cell and set the fitted attributes (see :class:`~rodlaw.estimators.stiffness_field.
    StiffnessFieldEstimator`). This base holds validation, the cell geometry, ``predict``,
    ``derivative``, ``stiffness_profile_`` and ``to_law``.

    X of shape (n, 2) holds the curvature (1/length) and the arc length (length units) of each
    sample (:attr:`columns`); X of shape (n,) or (n, 1) is the curvature alone (one cell: a
    homogeneous linear law). Other widths are a ValueError.
    """

    #: The columns of X.
    columns = ("kappa", "s")
    #: scikit-learn estimator checks that do not apply (check name -> why): they feed X of other
    #: widths than (kappa, s), negative arc lengths, or random moments of either sign (no
    #: positive stiffness); pass them as ``expected_failed_checks``.
    sklearn_not_applicable: ClassVar[dict[str, str]] = {
        name: "generic data: X must be (kappa, s) with s >= 0 and a positive stiffness"
        for name in (
            "check_dict_unchanged", "check_dont_overwrite_parameters", "check_dtype_object",
            "check_estimators_dtypes", "check_estimators_fit_returns_self",
            "check_estimators_nan_inf", "check_estimators_overwrite_params",
            "check_estimators_pickle", "check_f_contiguous_array_estimator",
            "check_fit2d_predict1d", "check_fit_idempotent", "check_fit_score_takes_y",
            "check_methods_sample_order_invariance", "check_methods_subset_invariance",
            "check_n_features_in", "check_n_features_in_after_fitting",
            "check_pipeline_consistency", "check_positive_only_tag_during_fit",
            "check_readonly_memmap_input", "check_regressor_data_not_an_array",
            "check_regressors_int", "check_regressors_no_decision_function",
            "check_regressors_train", "check_sample_weights_list", "check_supervised_y_2d",
            "check_sample_weight_equivalence_on_dense_data")}

    # -- validation ---------------------------------------------------------------
    def _check_common(self) -> None:
        if self.n_cells is not None and not (isinstance(self.n_cells, numbers.Integral)
                                             and not isinstance(self.n_cells, bool)
                                             and 1 <= self.n_cells <= 100_000):
            raise ValueError(f"n_cells must be None (inferred) or an integer >= 1, got "
                             f"{self.n_cells!r}")
        if self.length is not None and not (isinstance(self.length, numbers.Real)
                                            and math.isfinite(self.length) and self.length > 0):
            raise ValueError(f"length must be None (the largest s) or a finite number > 0, "
                             f"got {self.length!r}")
        tol = self.identify_tol
        if not (isinstance(tol, numbers.Real) and 0 < tol < 1):
            raise ValueError(f"identify_tol must be a number in (0, 1), got {tol!r}")
        if not (isinstance(self.level, numbers.Real) and 0 < self.level < 1):
            raise ValueError(f"level must be a number in (0, 1), got {self.level!r}")

    def _split(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        if X.shape[1] == 1:
            return X[:, 0], None
        if X.shape[1] != 2:
            raise ValueError(f"{type(self).__name__} takes X of shape (n, 2), columns "
                             f"{self.columns} (curvature, arc length), or the curvature alone "
                             f"(n,) or (n, 1); got {X.shape[1]} columns")
        return X[:, 0], X[:, 1]

    def _geometry(self, s: np.ndarray | None, m: int | None = None,
                  groups: np.ndarray | None = None) -> tuple[np.ndarray, int]:
        if s is None:
            length = float(self.length) if self.length is not None else 1.0
            return np.array([0.0, length]), 1
        if np.min(s) < 0:
            raise ValueError(f"s (column 1 of X) must be arc lengths >= 0 from the clamp, got "
                             f"a minimum of {np.min(s):.6g}")
        length = float(self.length) if self.length is not None else float(np.max(s))
        if not length > 0:
            raise ValueError("the rod length is 0 (every s is 0): give length= or samples "
                             "along s")
        if np.max(s) > length * (1 + 1e-9):
            raise ValueError(f"s (column 1 of X) must lie in [0, length] = [0, {length:g}], got "
                             f"a maximum of {np.max(s):.6g}; raise length")
        m = self.n_cells if m is None else m
        if m is None:  # stations per load case - 1 (their reconstructed s differ slightly)
            if groups is not None:
                _, counts = np.unique(groups, return_counts=True)
                distinct = int(counts.max())
            else:
                distinct = np.unique(np.round(s / length, 9)).size
            m = max(distinct - 1, 1)
            if m > MAX_CELLS:
                raise ValueError(f"{distinct} distinct arc lengths would infer {m} cells (more "
                                 f"than {MAX_CELLS}); give n_cells")
        return np.linspace(0.0, length, int(m) + 1), int(m)

    def _validate_fit(self, X: Any, y: Any, sample_weight: Any, groups: Any, s: Any
                      ) -> tuple[np.ndarray, ...]:
        self._check_common()
        arr = np.asarray(X) if not hasattr(X, "shape") else X
        if getattr(arr, "ndim", 2) == 1:
            X = np.asarray(arr).reshape(-1, 1)
        X, y = validate_data(self, X, y, dtype=np.float64, y_numeric=True,
                             ensure_min_samples=2, ensure_all_finite=True)
        w = _check_sample_weight(sample_weight, X, dtype=np.float64, ensure_non_negative=True,
                                 allow_all_zero_weights=True)
        if not np.all(np.isfinite(w)):
            raise ValueError("sample_weight must be finite (no NaN or infinity)")
        if not np.any(w > 0):
            raise ValueError("sample_weight must have at least one positive weight: all "
                             "weights are zero")
        if X.shape[1] == 1 and s is not None and np.ptp(np.asarray(s, dtype=float)) > 0:
            raise ValueError(f"{type(self).__name__}: X holds the curvature alone but s varies; "
                             "pass X = np.column_stack([kappa, s]) (columns (kappa, s)) to fit "
                             "a law along s")
        n = X.shape[0]
        g = None
        if groups is not None:
            g = np.asarray(groups)
            if g.shape != (n,):
                raise ValueError(f"groups must have shape ({n},), got {g.shape}")
        return X, y, w, g

    def _validate_predict(self, X: Any) -> tuple[np.ndarray, np.ndarray | None]:
        check_is_fitted(self, "compliance_")
        arr = np.asarray(X) if not hasattr(X, "shape") else X
        if getattr(arr, "ndim", 2) == 1 and self.n_features_in_ == 1:
            X = np.asarray(arr).reshape(-1, 1)
        Xv = validate_data(self, X, dtype=np.float64, reset=False, ensure_all_finite=True)
        kappa, s = self._split(Xv)
        if s is not None:
            length = float(self.edges_[-1])
            if np.min(s) < -1e-9 * length or np.max(s) > length * (1 + 1e-9):
                raise ValueError(f"s (column 1 of X) must lie in [0, L] = [0, {length:g}] (the "
                                 f"fitted rod), got [{np.min(s):.6g}, {np.max(s):.6g}]")
            s = np.clip(s, 0.0, length)
        return kappa, s

    def _weights(self, s: np.ndarray | None, n: int) -> np.ndarray:
        if s is None:
            return np.ones((n, 1)) if self.edges_.size == 2 else np.full(
                (n, self.edges_.size - 1), 1.0 / (self.edges_.size - 1))
        return cell_weights(s, self.edges_)

    # -- use -------------------------------------------------------------------------
    def _effective_compliance(self, X: Any) -> tuple[np.ndarray, np.ndarray]:
        kappa, s = self._validate_predict(X)
        return kappa, self._weights(s, kappa.size) @ self.compliance_

    def predict(self, X: Any) -> np.ndarray:
        """Moment ``psi(kappa, s)`` (force x length), shape (n,).

        Parameters
        ----------
        X : array_like of shape (n, 2)
            Curvature (1/length) and arc length (length units); a sample at an interior cell
            edge sees the harmonic mean of the adjacent cells' stiffness (module notes).
        """
        kappa, c = self._effective_compliance(X)
        return kappa / c

    def derivative(self, X: Any) -> np.ndarray:
        """Stiffness ``d psi / d kappa`` (force x length^2) at X of shape (n, 2), shape (n,)."""
        _, c = self._effective_compliance(X)
        return 1.0 / c

    def _set_profile(self, var_c: np.ndarray, z: float, spread: np.ndarray | None = None
                     ) -> None:
        e = self.edges_
        band = log_band(self.compliance_, var_c, z, self.cell_amplification_,
                        self.cell_identified_, float(self.identify_tol))
        if spread is not None:  # (m, 2): the range of the fits the CV cannot tell apart
            band = np.column_stack([np.minimum(band[:, 0], spread[:, 0]),
                                    np.maximum(band[:, 1], spread[:, 1])])
        self.stiffness_profile_ = {
            "s": [float(v) for v in 0.5 * (e[:-1] + e[1:])],
            "EI": [float(v) for v in 1.0 / self.compliance_],
            "band": [[float(a), float(b)] for a, b in band],
            "identified": [bool(v) for v in self.cell_identified_],
            "band_kind": self._band_kind,
        }

    def stiffness_at_zero(self) -> float:
        """One number for the whole rod: the median of the per-cell EI over the identified cells
        (force x length^2; all cells if none is identified)."""
        check_is_fitted(self, "compliance_")
        ei = 1.0 / self.compliance_
        ok = self.cell_identified_
        return float(np.median(ei[ok] if ok.any() else ei))

    def to_law(self) -> Any:
        """The forward solvers' law: :class:`rodlaw.rod.PiecewiseLaw` with a LinearLaw per cell.

        Right-continuous at a break (the rodlaw.rod convention); inside each cell it equals
        :meth:`predict`.
        """
        check_is_fitted(self, "compliance_")
        from rodlaw.rod import PiecewiseLaw

        return PiecewiseLaw.linear(self.edges_, 1.0 / self.compliance_)
