"""The 3x3 stiffness matrix of a rod at small curvature, ``q = K kappa``, with its bands.

At small curvature a Kirchhoff rod's law is linear, ``q = K kappa``: body moment
``q = (q1, q2, q3)`` (force x length) against body curvature ``kappa = (kappa1, kappa2,
kappa3)`` (1 / length; kappa3 the twist rate), with ``K`` a 3x3 matrix (force x length^2). Its
diagonal holds the two bending stiffnesses and the torsional stiffness (``EI1``, ``EI2``,
``GJ``); the off-diagonal entries are the couplings (bend-bend and bend-twist) that a
symmetric, untwisted section does not have. :func:`fit_stiffness_matrix` fits ``K`` to the
samples of :func:`rodlaw.rod.invert_shape` (``InverseResult.curvature`` and ``.moment``) and
says how well it is determined; :func:`stiffness_matrix_from_inverses` does it for a list of
inverse results, one per load case.

Method
------
``K`` is **symmetric** by default (Maxwell-Betti: an elastic rod has a stored energy
``kappa^T K kappa / 2``), 6 unknowns ``K11, K22, K33, K12, K13, K23``; ``symmetric=False`` fits
all 9. Writing ``K = sum_p theta_p E_p`` over a basis of 3x3 matrices, each sample gives three
rows (its three moment components) of a linear least-squares problem in ``theta``; rows are
weighted by ``sample_weight`` (all three rows of a sample alike) and solved by SVD
(``numpy.linalg.lstsq``).

- **Linear range.** ``max_curvature`` keeps only the samples with ``|kappa| <= max_curvature``
  (Euclidean norm): the knob that keeps the fit to the small-curvature range where the law is
  linear. The result says how many samples were used (``n_samples``).
- **Identifiability.** ``S = sum_n w_n kappa_n kappa_n^T / sum_n w_n`` (3x3, 1 / length^2) is
  the second-moment matrix of the weighted curvature design. When it is singular or its
  condition number exceeds ``max_condition`` (default :data:`MAX_DESIGN_CONDITION` = 1e8: the
  RMS curvature along the least-excited direction below 1e-4 of the best-excited one), some
  direction of curvature is not excited by the loads and the entries of ``K`` that act on it
  are not determined: the fit refuses with a :class:`ValueError` that names the direction
  (a1 / a2 bending, a3 twist, or a combination) and the load that would excite it.
- **Bands.** Samples of one load case (one shape) are strongly correlated: their errors come
  from the same solve, the same measured shape and the same curvature estimate, and they vary
  smoothly along s. The per-sample OLS covariance ``sigma^2 (A^T W A)^-1`` treats them as
  independent and is far too narrow then. With ``groups`` (one label per sample, the load case)
  and at least :data:`MIN_JACKKNIFE_GROUPS` = 3 groups, the standard errors come from the
  **delete-one-group jackknife** of ``K`` (``band_kind = "jackknife"``, ``t`` with ``G - 1``
  degrees of freedom); otherwise from the OLS covariance with the residual variance
  (``band_kind = "ols"``, ``3 n - p`` degrees of freedom). ``band = K -+ t std_error`` with
  ``t`` the Student quantile at ``level``. When deleting some group leaves a direction
  unexcited (each direction must be excited by at least two load cases), the jackknife is not
  defined: the fit falls back to OLS, says why in ``band_note`` and issues an
  :class:`~rodlaw.estimators.EstimatorWarning`.
- **Couplings.** ``c_ij = K_ij / sqrt(K_ii K_jj)`` (dimensionless) for ``i != j``; the
  diagonal of ``couplings`` is 1.0 by definition (the normalized matrix
  ``D^-1/2 K D^-1/2``, ``D = diag(K)``), with a zero-width band. Their bands come from the
  jackknife replicates of ``c`` when the jackknife is used, else from the delta method on the
  OLS covariance.

The bands cover the scatter of the samples about the linear law, not a bias: noise in the
curvature (the double differentiation of a noisy shape) attenuates ``K`` (errors in
variables), and samples beyond the linear range bend it; trim with ``max_curvature`` and leave
out the clamp's boundary layer (``s_min`` of :func:`stiffness_matrix_from_inverses`).

Examples
--------
>>> import numpy as np
>>> from rodlaw.estimators import fit_stiffness_matrix
>>> K = np.array([[1.2, 0.01, 0.0], [0.01, 2.1, 0.0], [0.0, 0.0, 0.9]])
>>> kappa = 1e-3 * np.random.default_rng(0).normal(size=(12, 3))
>>> fit = fit_stiffness_matrix(kappa, kappa @ K.T)     # q_n = K kappa_n
>>> bool(np.allclose(fit.K, K, rtol=0.0, atol=1e-12)), fit.band_kind, fit.n_samples
(True, 'ols', 12)
>>> round(float(fit.couplings[0, 1]), 6)
0.006299
"""

from __future__ import annotations

import logging
import math
import numbers
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import stats

from .warnings import EstimatorWarning

__all__ = ["MAX_DESIGN_CONDITION", "MIN_JACKKNIFE_GROUPS", "StiffnessMatrixFit",
           "fit_stiffness_matrix", "stiffness_matrix_from_inverses"]

log = logging.getLogger("rodlaw.estimators")

#: Largest condition number of the curvature design's second-moment matrix that is fitted.
MAX_DESIGN_CONDITION = 1e8
#: Fewest load cases (groups) for a delete-one-group jackknife band.
MIN_JACKKNIFE_GROUPS = 3

_AXES = ("a1", "a2", "a3")
_AXIS_TEXT = {"a1": "a1 (bending about a1)", "a2": "a2 (bending about a2)",
              "a3": "a3 (twist)"}
_AXIS_LOAD = {
    "a1": "a tip moment about a1 (global y at rest) or a tip force along global z",
    "a2": "a tip moment about a2 (global z at rest) or a tip force along global y",
    "a3": "a twisting moment (a tip moment about the rod axis, global x at rest)",
}
#: A weakest direction is named as one axis when that axis carries this much of it.
_ONE_AXIS = 0.95
#: Axes with at least this share of the weakest direction are named in the advice.
_SOME_AXIS = 0.3


def _basis(symmetric: bool) -> tuple[np.ndarray, tuple[str, ...]]:
    """The matrices E_p (p, 3, 3) with ``K = sum_p theta_p E_p``, and the names of theta."""
    if symmetric:
        pairs = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))
    else:
        pairs = tuple((i, j) for i in range(3) for j in range(3))
    e = np.zeros((len(pairs), 3, 3))
    for p, (i, j) in enumerate(pairs):
        e[p, i, j] = e[p, j, i] = 1.0
        if not symmetric and i != j:
            e[p, j, i] = 0.0
    return e, tuple(f"K{i + 1}{j + 1}" for i, j in pairs)


# ----------------------------------------------------------------------------- the result


@dataclass(frozen=True)
class StiffnessMatrixFit:
    """The stiffness matrix fitted by :func:`fit_stiffness_matrix` (see the module notes).

    Attributes
    ----------
    K : ndarray of shape (3, 3)
        Stiffness matrix, ``q = K kappa`` (force x length^2). Rows: moment components
        (q1, q2, q3); columns: curvature components (kappa1, kappa2, kappa3).
    band : ndarray of shape (3, 3, 2)
        ``K -+ t std_error`` at ``level`` (force x length^2): ``band[i, j] = (lo, hi)``.
    std_error : ndarray of shape (3, 3)
        Standard error of each entry (force x length^2); ``band_kind`` says which.
    couplings : ndarray of shape (3, 3)
        ``K_ij / sqrt(K_ii K_jj)`` (dimensionless); the diagonal is 1.0 by definition.
    coupling_band : ndarray of shape (3, 3, 2)
        Band of each coupling at ``level``; ``(1.0, 1.0)`` on the diagonal.
    coupling_std_error : ndarray of shape (3, 3)
        Standard error of each coupling (0 on the diagonal).
    n_samples : int
        Samples used (positive weight and ``|kappa| <= max_curvature``).
    n_samples_given : int
        Samples passed in.
    n_groups : int or None
        Load cases (distinct group labels) among the samples used; None without ``groups``.
    band_kind : {"jackknife", "ols"}
        Where the standard errors come from: the delete-one-group jackknife, or the OLS
        covariance with the residual variance (optimistic when samples of one load case
        are correlated).
    band_note : str
        Why ``band_kind`` was chosen, in a sentence.
    dof : int
        Degrees of freedom of the Student quantile (``G - 1`` or ``3 n - p``).
    condition_number : float
        Of the weighted curvature design's 3x3 second-moment matrix (samples used).
    max_condition : float
        The limit it was checked against.
    residual_rms : float
        Weighted RMS of the moment residual ``q - K kappa`` per component (force x length).
    symmetric : bool
        Whether ``K`` was constrained symmetric (6 unknowns) or general (9).
    max_curvature : float or None
        The curvature bound used (1 / length); None: all samples.
    level : float
        Band level.
    names : tuple of str
        The unknowns, in the order of ``covariance`` (``"K11", "K22", ...``).
    covariance : ndarray of shape (p, p)
        Covariance of the unknowns the bands come from ((force x length^2)^2).
    """

    K: np.ndarray
    band: np.ndarray
    std_error: np.ndarray
    couplings: np.ndarray
    coupling_band: np.ndarray
    coupling_std_error: np.ndarray
    n_samples: int
    n_samples_given: int
    n_groups: int | None
    band_kind: str
    band_note: str
    dof: int
    condition_number: float
    max_condition: float
    residual_rms: float
    symmetric: bool
    max_curvature: float | None
    level: float
    names: tuple[str, ...]
    covariance: np.ndarray = field(repr=False)

    def to_dict(self) -> dict[str, Any]:
        """The ``estimators.<name>.stiffness_matrix`` entry of metrics.json (DESIGN.md).

        Returns
        -------
        dict
            ``{"K": 3x3, "band": 3x3x2, "std_error": 3x3, "couplings": 3x3,
            "coupling_band": 3x3x2, "n_samples", "n_samples_given", "n_groups",
            "band_kind", "band_note", "dof", "condition_number", "max_condition",
            "residual_rms", "symmetric", "max_curvature", "level"}``: nested lists of plain
            floats and plain scalars.
        """
        return {
            "K": self.K.tolist(),
            "band": self.band.tolist(),
            "std_error": self.std_error.tolist(),
            "couplings": self.couplings.tolist(),
            "coupling_band": self.coupling_band.tolist(),
            "n_samples": int(self.n_samples),
            "n_samples_given": int(self.n_samples_given),
            "n_groups": None if self.n_groups is None else int(self.n_groups),
            "band_kind": self.band_kind,
            "band_note": self.band_note,
            "dof": int(self.dof),
            "condition_number": float(self.condition_number),
            "max_condition": float(self.max_condition),
            "residual_rms": float(self.residual_rms),
            "symmetric": bool(self.symmetric),
            "max_curvature": None if self.max_curvature is None else float(self.max_curvature),
            "level": float(self.level),
        }


# ----------------------------------------------------------------------------- validation


def _samples(value: Any, name: str) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an array of numbers of shape (n, 3), got "
                         f"{type(value).__name__}") from None
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"{name} must have shape (n, 3) (one row per sample: components 1, "
                         f"2, 3 in the body frame), got shape {a.shape}")
    bad = ~np.isfinite(a).all(axis=1)
    if bad.any():
        raise ValueError(f"{name} has {int(bad.sum())} sample(s) with non-finite values "
                         f"(first at row {int(np.argmax(bad))}): remove them or replace them "
                         "with measured values")
    return a


def _weights(value: Any, n: int) -> np.ndarray:
    if value is None:
        return np.ones(n)
    try:
        w = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError("sample_weight must be an array of numbers of shape (n,)") from None
    if w.shape != (n,):
        raise ValueError(f"sample_weight must have shape ({n},) (one weight per sample), got "
                         f"shape {w.shape}")
    if not np.isfinite(w).all():
        raise ValueError("sample_weight must be finite")
    if (w < 0).any():
        raise ValueError(f"sample_weight must be >= 0 (0 leaves a sample out), got "
                         f"{float(w.min()):g} at sample {int(np.argmin(w))}")
    return w


def _group_index(value: Any, n: int) -> np.ndarray | None:
    if value is None:
        return None
    g = np.asarray(value)
    if g.ndim != 1 or g.shape[0] != n:
        raise ValueError(f"groups must have shape ({n},) (one load-case label per sample), "
                         f"got shape {g.shape}")
    try:
        _, index = np.unique(g, return_inverse=True)
    except TypeError:
        raise ValueError("groups must hold labels of one sortable type (e.g. the load "
                         "index)") from None
    return np.asarray(index).reshape(n)


def _positive(value: Any, name: str, allow_none: bool = True) -> float | None:
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or \
            not math.isfinite(float(value)) or float(value) <= 0:
        raise ValueError(f"{name} must be a finite number > 0{' or None' if allow_none else ''}"
                         f", got {value!r}")
    return float(value)


# ----------------------------------------------------------------------------- the fit


def _second_moment(kappa: np.ndarray, w: np.ndarray) -> np.ndarray:
    """``sum_n w_n kappa_n kappa_n^T / sum_n w_n`` (3, 3)."""
    return np.einsum("n,ni,nj->ij", w, kappa, kappa) / w.sum()


def _condition(moment2: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Condition number, eigenvalues (ascending) and eigenvectors of a second-moment matrix."""
    lam, vec = np.linalg.eigh(moment2)
    top = float(lam[-1])
    if top <= 0 or lam[0] <= 3 * np.finfo(float).eps * top:
        return math.inf, lam, vec
    return top / float(lam[0]), lam, vec


def _direction_text(v: np.ndarray) -> tuple[str, list[str]]:
    """A unit curvature direction in words, and the axes it involves."""
    share = v**2
    if share.max() >= _ONE_AXIS:
        axis = _AXES[int(np.argmax(share))]
        return _AXIS_TEXT[axis], [axis]
    v = v if v[np.argmax(np.abs(v))] > 0 else -v
    terms = [f"{'-' if c < 0 else '+'} {abs(c):.2f} {a}" for c, a in zip(v, _AXES, strict=True)
             if c * c >= 0.01]
    text = " ".join(terms).lstrip("+ ")
    return f"the combination {text} of the axes", [a for c, a in zip(v, _AXES, strict=True)
                                                    if c * c >= _SOME_AXIS]


def _unexcited(cond: float, lam: np.ndarray, vec: np.ndarray, limit: float) -> str:
    """The identifiability error message: the direction not excited and the load that would."""
    if lam[-1] <= 0:
        return ("curvature is zero at every sample used: no direction of curvature is excited, "
                "so K is not determined; fit samples of loaded shapes")
    text, axes = _direction_text(vec[:, 0])
    weak, strong = math.sqrt(max(float(lam[0]), 0.0)), math.sqrt(float(lam[-1]))
    if len(axes) == 1:
        advice = f"add a load case with {_AXIS_LOAD[axes[0]]}"
    else:
        advice = ("add load cases that excite " + " and ".join(axes) + " independently ("
                  + "; ".join(_AXIS_LOAD[a] for a in axes) + "), not always in the same "
                  "proportion")
    return (f"curvature samples do not excite {text}: the weighted curvature design's "
            f"second-moment matrix has condition number {cond:.3g} > max_condition = "
            f"{limit:.3g} (RMS curvature {weak:.3g} along that direction against {strong:.3g} "
            f"along the best-excited one), so the entries of K acting on it are not determined;"
            f" {advice}")


def _solve(kappa: np.ndarray, q: np.ndarray, w: np.ndarray, e: np.ndarray
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Weighted least squares: theta (p,), the weighted design (3n, p) and residual (n, 3)."""
    design = np.einsum("pij,nj->nip", e, kappa)  # (n, 3, p): row i of sample n
    root = np.sqrt(w)
    a = (design * root[:, None, None]).reshape(-1, e.shape[0])
    b = (q * root[:, None]).reshape(-1)
    theta = np.linalg.lstsq(a, b, rcond=None)[0]
    resid = q - np.einsum("nip,p->ni", design, theta)
    return theta, a, resid


def _couplings(k: np.ndarray) -> np.ndarray:
    """``K_ij / sqrt(K_ii K_jj)`` of one or many matrices (..., 3, 3); diagonal 1."""
    d = np.sqrt(np.einsum("...ii->...i", k))
    c = k / (d[..., :, None] * d[..., None, :])
    idx = np.arange(3)
    c[..., idx, idx] = 1.0
    return c


def _coupling_gradient(k: np.ndarray, e: np.ndarray) -> np.ndarray:
    """``d c_ij / d theta_p`` (3, 3, p) for the delta method."""
    diag = np.diag(k)
    c = _couplings(k)
    dk = np.moveaxis(e, 0, -1)  # (3, 3, p): d K_ij / d theta_p
    dii = np.einsum("iip->ip", dk)  # d K_ii / d theta_p
    grad = (dk / np.sqrt(np.outer(diag, diag))[:, :, None]
            - (c / (2 * diag[:, None]))[:, :, None] * dii[:, None, :]
            - (c / (2 * diag[None, :]))[:, :, None] * dii[None, :, :])
    idx = np.arange(3)
    grad[idx, idx, :] = 0.0
    return grad


def _entry_variance(e: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """Variance of each entry of ``K = sum_p theta_p E_p`` (3, 3)."""
    return np.maximum(np.einsum("pij,pq,qij->ij", e, cov, e), 0.0)


def fit_stiffness_matrix(curvature: Any, moment: Any, *, groups: Any = None,
                         sample_weight: Any = None, max_curvature: float | None = None,
                         symmetric: bool = True, level: float = 0.95,
                         max_condition: float = MAX_DESIGN_CONDITION) -> StiffnessMatrixFit:
    """Fit the stiffness matrix ``K`` of ``q = K kappa`` at small curvature, with bands.

    Parameters
    ----------
    curvature : array_like of shape (n, 3)
        Body curvature (kappa1, kappa2, kappa3) of each sample (1 / length), e.g.
        ``InverseResult.curvature``.
    moment : array_like of shape (n, 3)
        Body moment (q1, q2, q3) of each sample (force x length), e.g.
        ``InverseResult.moment``.
    groups : array_like of shape (n,) or None
        Load-case label of each sample. With at least :data:`MIN_JACKKNIFE_GROUPS` groups
        among the samples used, the bands come from the delete-one-group jackknife; else
        (or None) from the OLS covariance, which is too narrow when the samples of one load
        case are correlated (as those of one measured shape are).
    sample_weight : array_like of shape (n,) or None
        Non-negative weight of each sample (all three of its moment rows); 0 leaves it out.
        Default: 1.
    max_curvature : float > 0 or None
        Keep only the samples with ``|kappa| <= max_curvature`` (Euclidean norm, 1 / length):
        the knob that keeps the fit to the linear, small-curvature range. Default: all
        samples. ``n_samples`` of the result says how many were used.
    symmetric : bool
        Constrain ``K`` symmetric (default; 6 unknowns, Maxwell-Betti for an elastic rod) or
        fit a general ``K`` (9 unknowns).
    level : float in (0, 1)
        Level of the bands (Student t).
    max_condition : float, finite, > 1
        Largest condition number of the weighted curvature design's 3x3 second-moment
        matrix that is fitted (default :data:`MAX_DESIGN_CONDITION`).

    Returns
    -------
    StiffnessMatrixFit

    Raises
    ------
    ValueError
        Shapes that do not match, non-finite samples, negative or non-finite weights, bad
        ``max_curvature`` / ``level`` / ``max_condition``, fewer samples used than unknowns
        (6 or 9), a curvature design that does not excite some direction (the message names
        it, a1 / a2 bending or a3 twist, and the load that would excite it), or a fitted
        ``K`` whose diagonal is not positive.
    """
    kappa = _samples(curvature, "curvature")
    q = _samples(moment, "moment")
    if q.shape != kappa.shape:
        raise ValueError(f"moment must have the shape of curvature {kappa.shape} (one row per "
                         f"sample), got {q.shape}")
    n_given = kappa.shape[0]
    w = _weights(sample_weight, n_given)
    group = _group_index(groups, n_given)
    bound = _positive(max_curvature, "max_curvature")
    if isinstance(level, bool) or not isinstance(level, numbers.Real) or not 0 < level < 1:
        raise ValueError(f"level must be in (0, 1), got {level!r}")
    if isinstance(max_condition, bool) or not isinstance(max_condition, numbers.Real) or \
            not 1 < max_condition < math.inf:
        raise ValueError(f"max_condition must be a finite number > 1 (default "
                         f"{MAX_DESIGN_CONDITION:g}), got {max_condition!r}")
    if not isinstance(symmetric, bool | np.bool_):
        raise ValueError(f"symmetric must be True or False, got {symmetric!r}")
    symmetric = bool(symmetric)
    e, names = _basis(symmetric)
    p = e.shape[0]

    keep = w > 0
    if bound is not None:
        keep &= np.linalg.norm(kappa, axis=1) <= bound
    n_used = int(keep.sum())
    what = "symmetric" if symmetric else "general"
    if n_used < p:
        where = (f"{n_used} of {n_given} samples have positive weight and |kappa| <= "
                 f"max_curvature = {bound:g}" if bound is not None else
                 f"{n_used} of {n_given} samples have positive weight")
        fix = ("raise max_curvature or add samples" if bound is not None else
               "add samples (more stations or load cases)")
        raise ValueError(f"too few samples: {where}, fewer than the {p} unknowns of a {what} "
                         f"K; {fix}")
    kappa, q, w = kappa[keep], q[keep], w[keep]
    group = None if group is None else np.unique(group[keep], return_inverse=True)[1].ravel()

    cond, lam, vec = _condition(_second_moment(kappa, w))
    if cond > max_condition:
        raise ValueError(_unexcited(cond, lam, vec, float(max_condition)))

    theta, a, resid = _solve(kappa, q, w, e)
    k = np.einsum("p,pij->ij", theta, e)
    diag = np.diag(k)
    if (diag <= 0).any():
        bad = ", ".join(f"K{i + 1}{i + 1} = {diag[i]:.4g}" for i in np.flatnonzero(diag <= 0))
        raise ValueError(f"the fitted K has a diagonal that is not positive ({bad}): an elastic "
                         "rod's stiffness is positive. Check that curvature and moment are in "
                         "the same body frame with the same sign convention (q = K kappa), "
                         "and keep the fit to the linear range (max_curvature)")

    residual_rms = float(np.sqrt(np.sum(w[:, None] * resid**2) / (3 * w.sum())))
    n_groups = None if group is None else int(group.max()) + 1
    jack = None
    if n_groups is None:
        note = ("OLS covariance from the residual variance: no groups given (samples assumed "
                f"independent; pass the load case of each sample as groups, >= "
                f"{MIN_JACKKNIFE_GROUPS} of them, for a jackknife band)")
    elif n_groups < MIN_JACKKNIFE_GROUPS:
        note = (f"OLS covariance from the residual variance: {n_groups} group(s), fewer than "
                f"the {MIN_JACKKNIFE_GROUPS} a jackknife needs (samples assumed independent; "
                "too narrow when the samples of one load case are correlated)")
    else:
        jack, note = _jackknife(kappa, q, w, group, e, float(max_condition))

    if jack is not None:
        replicates = jack
        mean = replicates.mean(axis=0)
        dev = replicates - mean
        cov = (n_groups - 1) / n_groups * dev.T @ dev  # type: ignore[operator]
        dof = n_groups - 1  # type: ignore[operator]
        kind = "jackknife"
    else:
        dof = 3 * n_used - p
        sigma2 = float(np.sum(w[:, None] * resid**2)) / dof
        _, sv, vt = np.linalg.svd(a, full_matrices=False)
        cov = sigma2 * (vt.T / sv**2) @ vt
        kind = "ols"
    t = float(stats.t.ppf(0.5 + level / 2, dof))
    se = np.sqrt(_entry_variance(e, cov))
    band = k[..., None] + np.array([-1.0, 1.0]) * (t * se)[..., None]

    c = _couplings(k)
    k_reps = None if jack is None else np.einsum("gp,pij->gij", jack, e)
    if k_reps is not None and (np.einsum("gii->gi", k_reps) > 0).all():
        c_reps = _couplings(k_reps)
        c_dev = c_reps - c_reps.mean(axis=0)
        c_se = np.sqrt((n_groups - 1) / n_groups * np.sum(c_dev**2, axis=0))  # type: ignore[operator]
    else:
        grad = _coupling_gradient(k, e)
        c_se = np.sqrt(np.maximum(np.einsum("ijp,pq,ijq->ij", grad, cov, grad), 0.0))
    c_se[np.arange(3), np.arange(3)] = 0.0
    c_band = c[..., None] + np.array([-1.0, 1.0]) * (t * c_se)[..., None]

    log.info("stiffness matrix (%s, %d samples, %s band): diag %s, condition %.3g",
             what, n_used, kind, np.array2string(diag, precision=4), cond)
    return StiffnessMatrixFit(
        K=k, band=band, std_error=se, couplings=c, coupling_band=c_band,
        coupling_std_error=c_se, n_samples=n_used, n_samples_given=n_given,
        n_groups=n_groups, band_kind=kind, band_note=note, dof=int(dof),
        condition_number=float(cond), max_condition=float(max_condition),
        residual_rms=residual_rms, symmetric=symmetric, max_curvature=bound,
        level=float(level), names=names, covariance=cov)


def _jackknife(kappa: np.ndarray, q: np.ndarray, w: np.ndarray, group: np.ndarray,
               e: np.ndarray, limit: float) -> tuple[np.ndarray | None, str]:
    """Delete-one-group replicates of theta (G, p), or None and why not."""
    n_groups = int(group.max()) + 1
    p = e.shape[0]
    onehot = np.zeros((kappa.shape[0], n_groups))
    onehot[np.arange(kappa.shape[0]), group] = 1.0
    per_group = np.einsum("n,ng,ni,nj->gij", w, onehot, kappa, kappa)  # (G, 3, 3)
    left = per_group.sum(axis=0) - per_group  # the design without group g
    counts = np.bincount(group, minlength=n_groups)
    for g in range(n_groups):
        n_left = int(kappa.shape[0] - counts[g])
        why = None
        if n_left < p:
            why = f"only {n_left} samples remain, fewer than the {p} unknowns"
        else:
            cond, _, vec = _condition(left[g] / w[group != g].sum())
            if cond > limit:
                text, _ = _direction_text(vec[:, 0])
                why = (f"the remaining load cases do not excite {text} (condition number "
                       f"{cond:.3g} > {limit:.3g}); each direction must be excited by at least "
                       "two load cases")
        if why is not None:
            note = (f"OLS covariance from the residual variance (samples assumed independent, "
                    f"too narrow when the samples of one load case are correlated): the "
                    f"delete-one-group jackknife is not defined, because without load case "
                    f"{g} {why}")
            warnings.warn(f"fit_stiffness_matrix: {note}; add load cases so that each "
                          "direction of curvature is excited by at least two of them",
                          EstimatorWarning, stacklevel=3)
            return None, note
    reps = np.stack([_solve(kappa[group != g], q[group != g], w[group != g], e)[0]
                     for g in range(n_groups)])
    note = (f"delete-one-group jackknife over {n_groups} load cases (groups), Student t with "
            f"{n_groups - 1} degrees of freedom")
    return reps, note


# ----------------------------------------------------------------------------- inverses


def stiffness_matrix_from_inverses(inverses: Sequence[Any], *,
                                   max_curvature: float | None = None, s_min: float = 0.0,
                                   s_max: float | None = None, **kw: Any
                                   ) -> StiffnessMatrixFit:
    """:func:`fit_stiffness_matrix` over the samples of several shapes, one per load case.

    Parameters
    ----------
    inverses : sequence of InverseResult-like
        Objects with ``curvature`` (n_k, 3) (1 / length), ``moment`` (n_k, 3) (force x
        length) and ``s`` (n_k,) (length units), e.g. :func:`rodlaw.rod.invert_shape`
        results with ``frames=`` (the twist is measured only with frames). Each is one load
        case: ``groups`` is the index in this sequence.
    max_curvature : float > 0 or None
        As in :func:`fit_stiffness_matrix` (the linear range).
    s_min : float >= 0
        Stations with ``s < s_min`` are left out (the clamp's boundary layer: pass the clamp
        cells times the spacing), with a tolerance of 1e-9 ``max(s_min, 1)``.
    s_max : float or None
        Stations with ``s > s_max`` are left out too (the tip's boundary layer, where the
        lattice's tip wrench is spread over the face); None: none.
    **kw
        Passed to :func:`fit_stiffness_matrix` (``symmetric``, ``level``,
        ``max_condition``, and ``sample_weight`` as a sequence of one (n_k,) array per
        inverse, trimmed with the stations). ``groups`` is set here.

    Returns
    -------
    StiffnessMatrixFit

    Raises
    ------
    ValueError
        An empty sequence, an inverse without the three arrays or with mismatched lengths,
        a bad ``s_min`` / ``s_max``, ``groups`` in ``kw``, or any error of
        :func:`fit_stiffness_matrix` (a missing twist says to measure frames when some
        inverse was computed without them).
    """
    if "groups" in kw:
        raise ValueError("groups is set by stiffness_matrix_from_inverses (the index of each "
                         "inverse): do not pass it, or call fit_stiffness_matrix directly")
    items = list(inverses)
    if not items:
        raise ValueError("inverses must hold at least one inverse result (one per load case)")
    if isinstance(s_min, bool) or not isinstance(s_min, numbers.Real) or \
            not math.isfinite(float(s_min)) or s_min < 0:
        raise ValueError(f"s_min must be a finite number >= 0 (length units), got {s_min!r}")
    if s_max is not None and (isinstance(s_max, bool) or not isinstance(s_max, numbers.Real)
                              or not math.isfinite(float(s_max)) or s_max <= s_min):
        raise ValueError(f"s_max must be None or a finite number > s_min = {s_min:g}, got "
                         f"{s_max!r}")
    weights = kw.pop("sample_weight", None)
    if weights is not None and len(weights) != len(items):
        raise ValueError(f"sample_weight must hold one array per inverse ({len(items)}), got "
                         f"{len(weights)}")
    lo = float(s_min) - 1e-9 * max(float(s_min), 1.0)
    hi = math.inf if s_max is None else float(s_max) + 1e-9 * max(float(s_max), 1.0)
    kappas, moments, groups, ws = [], [], [], []
    no_frames = []
    for i, inv in enumerate(items):
        try:
            kap = np.asarray(inv.curvature, dtype=float)
            mom = np.asarray(inv.moment, dtype=float)
            s = np.asarray(inv.s, dtype=float)
        except AttributeError as exc:
            raise ValueError(f"inverses[{i}] must have curvature (n, 3), moment (n, 3) and s "
                             f"(n,) (an InverseResult), but {exc}") from None
        if kap.ndim != 2 or kap.shape[1] != 3 or mom.shape != kap.shape or \
                s.shape != (kap.shape[0],):
            raise ValueError(f"inverses[{i}]: curvature {kap.shape}, moment {mom.shape} and s "
                             f"{s.shape} must be (n, 3), (n, 3) and (n,)")
        keep = (s >= lo) & (s <= hi)
        kappas.append(kap[keep])
        moments.append(mom[keep])
        groups.append(np.full(int(keep.sum()), i))
        if weights is not None:
            wi = np.asarray(weights[i], dtype=float)
            if wi.shape != s.shape:
                raise ValueError(f"sample_weight[{i}] must have shape {s.shape} (one weight per "
                                 f"station of inverses[{i}]), got {wi.shape}")
            ws.append(wi[keep])
        if getattr(inv, "model", "frames") != "frames":
            no_frames.append(i)
    try:
        return fit_stiffness_matrix(np.concatenate(kappas), np.concatenate(moments),
                                    groups=np.concatenate(groups),
                                    sample_weight=np.concatenate(ws) if ws else None,
                                    max_curvature=max_curvature, **kw)
    except ValueError as exc:
        if no_frames and "do not excite" in str(exc):
            raise ValueError(f"{exc}. Inverses {no_frames} were computed without section "
                             "frames, so their twist (and the bending axis they do not bend "
                             "about) was not measured: pass frames= to invert_shape") from exc
        raise
