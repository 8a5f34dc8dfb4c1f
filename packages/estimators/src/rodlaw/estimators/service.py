"""One fit-and-select service: the same samples give the same law from every command.

``rodlaw study``, ``rodlaw estimate`` and ``rodlaw bench`` all fit a law through
:func:`fit_named` and pick one through :func:`select`, with the defaults written here once:

* :data:`DEFAULT_ODD` -- odd laws ``Q(-kappa) = -Q(kappa)`` for the estimators whose factory
  takes ``odd`` (a section symmetric about its principal planes);
* :data:`DEFAULT_CANDIDATES` -- the built-in estimators, in this order;
* :data:`DEFAULT_RULE` -- the selection rule (:data:`RULES` lists them, each with the words
  written as ``selected.by``); :data:`SHAPE_RULE` (``"loo-shape-1se"``) selects by
  leave-one-load-out shape error, given per-candidate ``shape_scores`` (the study computes
  them with :data:`MIN_SHAPE_LOADS` or more calibration loads, and uses the default rule
  with fewer).

A candidate is excluded from the selection (``candidates[].excluded`` says why) when its fit
failed, its stiffness at zero is not positive, or its law is not monotone on its fitted range
unless the samples show that maximum (a kink, :func:`law_check`); a caller may add its own
reasons (e.g. a failed validation prediction).
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

__all__ = ["DEFAULT_CANDIDATES", "DEFAULT_ODD", "DEFAULT_RULE", "FIELD_CANDIDATES",
           "KINK_MIN_SPAN", "KINK_MOMENT_TOL", "MIN_RELATIVE_STIFFNESS", "MIN_SHAPE_LOADS",
           "RULES", "SCENE_CANDIDATES", "SHAPE_RULE", "SHARED_CV_BLOCKS", "SHARED_CV_RULE",
           "FitReport", "fit_named", "law_check", "pinned_options", "select",
           "shared_cv_scores",
           "stiffness_at_zero"]

#: Fit odd laws by default (the lattice's section is symmetric about both principal planes).
DEFAULT_ODD = True
#: The candidates of an automatic choice, in order (the built-in estimators).
DEFAULT_CANDIDATES = ("sinusoidal", "polynomial", "spline", "ridge")
#: The built-in estimators of laws that vary along s, psi(kappa, s) (X = (kappa, s)). They
#: need the arc length of each sample, so ``rodlaw estimate`` (one shape, a homogeneous law)
#: keeps :data:`DEFAULT_CANDIDATES`; a scene's default is :data:`SCENE_CANDIDATES`.
FIELD_CANDIDATES = ("stiffness-field", "typed", "tensor")
#: A scene's default candidates: the homogeneous four and the laws along s that need no cell
#: types ("typed" is added where the scene's lattice has a sequence).
SCENE_CANDIDATES = (*DEFAULT_CANDIDATES, "stiffness-field", "tensor")
#: Selection rules: name -> the words written as ``selected.by``.
RULES = {
    "smallest-cv": "smallest cross-validation error of its chosen basis (calibration data "
                   "only)",
    "fewest-within-1se": "fewest coefficients among the candidates whose cross-validation "
                         "error is within one standard error of the smallest (calibration "
                         "data only)",
    "loo-shape-1se": "fewest effective parameters among the candidates whose leave-one-load-out "
                     "shape error (refit on the other calibration loads, the held-out "
                     "calibration centerline predicted by the forward rod, RMS error / L at "
                     "the measured stations, mean over the held-out loads) is within one "
                     "standard error of the smallest",
    "shared-cv-1se": "fewest effective parameters among the candidates whose cross-validation "
                     "error on shared folds (the same folds for every candidate, homogeneous "
                     "or along s: each calibration load held out in turn with two loads, "
                     "contiguous blocks of samples along s with one; each candidate refitted "
                     "on the rest at the size it chose on all the samples (its number of "
                     "terms, knots, penalty or basis held, its coefficients refitted); every "
                     "held-out sample scored, extrapolation included; weighted RMS moment "
                     "error relative to the RMS moment, mean over the folds) is within one "
                     "standard error of the smallest",
}
#: The rule that selects by predicted shape (it needs per-candidate ``shape_scores``), and the
#: fewest calibration loads it is used with (one held out, at least two left to fit on).
SHAPE_RULE, MIN_SHAPE_LOADS = "loo-shape-1se", 3
#: The rule of fewer calibration loads (:func:`shared_cv_scores` gives its scores), and the
#: number of contiguous blocks along s it holds out in turn with a single load.
SHARED_CV_RULE, SHARED_CV_BLOCKS = "shared-cv-1se", 5
_SCORED_RULES = {SHAPE_RULE: "leave-one-load-out shape error",
                 SHARED_CV_RULE: "cross-validation error on shared folds"}
#: The rule every command uses unless told otherwise.
DEFAULT_RULE = "smallest-cv"
_FALLBACK_BY = "smallest law RMS residual on the calibration samples (no CV error available)"

#: A law's stiffness counts as not positive where it is below this fraction of its largest
#: stiffness on the fitted range (e.g. a sine's zero slope at a quarter period, 1e-17).
MIN_RELATIVE_STIFFNESS = 1e-6
#: A law that is not monotone on its fitted range is accepted (a kink) only when the samples
#: show its maximum: past the curvature where its stiffness first vanishes, the samples must
#: span at least this fraction of that side's curvature range ...
KINK_MIN_SPAN = 0.1
#: ... and none of their moments may exceed the law's maximum by more than this many law RMS
#: residuals.
KINK_MOMENT_TOL = 3.0


@dataclass(frozen=True)
class FitReport:
    """One estimator fitted to law samples.

    Attributes
    ----------
    name : str
        The registered estimator name.
    estimator : object
        The fitted scikit-learn regressor.
    stiffness_at_zero : float
        ``dQ/dkappa`` at ``kappa = 0`` (force x length^2).
    law_rms_residual : float
        Weighted RMS of ``Q(kappa) - q`` over the samples (force x length).
    cv_error, cv_std_error : float
        Mean cross-validation error of the chosen basis and its standard error (NaN: none).
    n_coefficients : int
        Number of fitted coefficients.
    complexity : object
        The chosen complexity (e.g. ``n_terms``; ridge: its effective degrees of freedom).
    chosen : str
        The chosen basis, in words (how it was chosen).
    fitted_range : list of float
        ``[kappa_lo, kappa_hi]`` of the fit.
    options : dict
        Options passed to the estimator's factory (e.g. ``{"odd": True}``).
    n_samples : int
    """

    name: str
    estimator: Any = field(repr=False)
    stiffness_at_zero: float
    law_rms_residual: float
    cv_error: float
    cv_std_error: float
    n_coefficients: int
    complexity: Any
    chosen: str
    fitted_range: list[float]
    options: dict[str, Any]
    n_samples: int

    def info(self) -> dict[str, Any]:
        """The JSON-ready fields (everything but the fitted estimator)."""
        return {"stiffness_at_zero": self.stiffness_at_zero,
                "law_rms_residual": self.law_rms_residual, "complexity": self.complexity,
                "chosen": self.chosen, "cv_error": self.cv_error,
                "cv_std_error": self.cv_std_error, "n_coefficients": self.n_coefficients,
                "fitted_range": list(self.fitted_range), "options": dict(self.options),
                "n_samples": self.n_samples}

    def with_info(self, info: Mapping[str, Any]) -> FitReport:
        """A copy with the fields of ``info`` (as :meth:`info` gives them) replaced."""
        known = {k: v for k, v in info.items() if k in self.info()}
        return replace(self, **known)


def stiffness_at_zero(est: Any) -> float:
    """``dQ/dkappa`` at ``kappa = 0`` of a fitted estimator or a law.

    A law's ``stiffness``; an estimator's ``derivative`` where it has one, else a central
    difference of its ``predict`` over ``1e-6`` of its fitted range. An estimator of a law that
    varies along s (with ``stiffness_profile_``) gives its own ``stiffness_at_zero()``: the
    median of the per-cell EI over the identified cells.
    """
    if hasattr(est, "stiffness_profile_") and callable(getattr(est, "stiffness_at_zero", None)):
        return float(est.stiffness_at_zero())
    zero = np.zeros(1)
    if callable(getattr(est, "stiffness", None)) and not hasattr(est, "predict"):
        return float(np.asarray(est.stiffness(zero), dtype=float).reshape(-1)[0])
    if callable(getattr(est, "derivative", None)):
        return float(np.asarray(est.derivative(zero), dtype=float).reshape(-1)[0])
    h = 1e-6 * max(float(np.ptp(getattr(est, "domain_", (-1.0, 1.0)))), 1e-12)
    q = np.asarray(est.predict(np.array([-h, h])), dtype=float).reshape(-1)
    return float((q[1] - q[0]) / (2 * h))


def _factory_options(name: str, odd: bool, options: dict[str, Any]) -> dict[str, Any]:
    from .registry import get

    params = dict(options)
    if odd and "odd" not in params:
        try:
            accepted = inspect.signature(get(name).factory).parameters
        except (TypeError, ValueError):  # pragma: no cover - no introspectable signature
            accepted = {}  # type: ignore[assignment]
        if "odd" in accepted:
            params["odd"] = True
    return params


def _cv_of(est: Any) -> tuple[float, float]:
    """Mean CV error and its standard error at the chosen complexity (NaN if unknown)."""
    res = getattr(est, "cv_results_", None)
    try:
        chosen = np.asarray(res["chosen"], dtype=bool)  # type: ignore[index]
        mean = np.asarray(res["mean_cv_error"], dtype=float)[chosen]  # type: ignore[index]
        se = np.asarray(res.get("std_error", np.full(chosen.shape, np.nan)),  # type: ignore
                        dtype=float)[chosen]
        value = float(mean[0])
    except (TypeError, KeyError, IndexError, ValueError, AttributeError):
        return float("nan"), float("nan")
    return (value if math.isfinite(value) else float("nan")), float(se[0])


def _n_coef(est: Any) -> int:
    n = getattr(est, "n_parameters_", None)
    if n is None:
        n = np.size(getattr(est, "coef_", ()))
    return int(n)


def fit_named(name: str, samples: Any, *, odd: bool = DEFAULT_ODD, **options: Any
              ) -> FitReport:
    """Create the registered estimator ``name`` and fit it to law samples.

    Parameters
    ----------
    name : str
        A registered estimator (:func:`rodlaw.estimators.available`).
    samples : LawSamples or sequence of LawSamples
        One per load case (cross-validation is grouped by load case, or in blocks along s for
        one load case).
    odd : bool
        Fit an odd law where the estimator's factory takes ``odd`` (default
        :data:`DEFAULT_ODD`).
    **options
        Further options of the estimator's factory.

    Returns
    -------
    FitReport

    Raises
    ------
    UnknownEstimatorError
        ``name`` is not registered (the message lists the valid names).
    ValueError, RuntimeError, ArithmeticError
        The estimator cannot fit the samples.
    """
    from .base import from_samples
    from .registry import create

    params = _factory_options(name, odd, options)
    est = create(name, **params)
    X, y, w, groups, s = from_samples(samples)
    if tuple(getattr(est, "columns", ())) == ("kappa", "s"):  # a law that varies along s
        X = np.column_stack([X, s])
    est.fit(X, y, sample_weight=w, groups=groups, s=s)
    res = np.asarray(est.predict(X), dtype=float) - y
    mean, se = _cv_of(est)
    complexity = getattr(est, "complexity_", None)
    if isinstance(complexity, np.generic):
        complexity = complexity.item()
    domain = getattr(est, "domain_", (float(np.min(X)), float(np.max(X))))
    return FitReport(
        name=name, estimator=est, stiffness_at_zero=stiffness_at_zero(est),
        law_rms_residual=float(np.sqrt(np.sum(w * res * res) / np.sum(w))),
        cv_error=mean, cv_std_error=se, n_coefficients=_n_coef(est), complexity=complexity,
        chosen=str(getattr(est, "selection_", None) or f"complexity={complexity}"),
        fitted_range=[float(v) for v in np.ravel(domain)[:2]], options=params,
        n_samples=int(np.size(y)))


# ----------------------------------------------------------------------------- law checks
def law_check(law: Any, report: FitReport | Mapping[str, Any], samples: Any, label: str = ""
              ) -> tuple[list[str], dict[str, Any]]:
    """Whether a fitted law may be selected: a positive stiffness at zero, and monotone on its
    fitted range unless the samples show its maximum (a kink). A law along s (``homogeneous``
    False) needs a positive stiffness at zero in every interval, and each interval's law
    monotone on its fitted range unless the samples show its maximum
    (:func:`_field_law_check`).

    Parameters
    ----------
    law : Law
        The fitted law (``domain``, ``moment``, ``stiffness``), e.g. ``estimator.to_law()``.
    report : FitReport or mapping
        Its fit (``stiffness_at_zero``, ``law_rms_residual``).
    samples : LawSamples or sequence of LawSamples
        The samples it was fitted to.
    label : str
        Appended to the reasons (e.g. ``" (bend1)"``).

    Returns
    -------
    excluded : list of str
        Why it may not be selected (empty: it may).
    check : dict
        ``{"monotone", "not_monotone_at": [[lo, hi], ...] | None, "kink_in_data"}`` (a law
        along s: ``not_monotone_at`` None, and ``not_monotone_cells``, the intervals whose law
        is not monotone, where there are any).
    """
    from .base import from_samples

    info = report.info() if isinstance(report, FitReport) else report
    excluded: list[str] = []
    ei0 = info["stiffness_at_zero"]
    if not (math.isfinite(ei0) and ei0 > 0):
        excluded.append(f"its stiffness at zero curvature{label} is EI(0) = {ei0:.4g} <= 0 "
                        "(a law must resist bending: moment and curvature of one sign)")
    if getattr(law, "homogeneous", True) is False:  # a law along s: each cell's law
        why, entry = _field_law_check(law, label, samples, info["law_rms_residual"])
        return excluded + why, entry
    lo, hi = law.domain
    k = np.linspace(lo, hi, 1025)
    q, dq = (np.asarray(law.moment(k), dtype=float), np.asarray(law.stiffness(k), float))
    floor = MIN_RELATIVE_STIFFNESS * float(np.max(np.abs(dq)))
    bad = ~(dq > floor)
    bad[1:] |= ~(np.diff(q) > 0)
    entry: dict[str, Any] = {"monotone": not bool(bad.any()), "not_monotone_at": None,
                             "kink_in_data": None}
    if bad.any():
        runs = _runs(k, bad)
        entry["not_monotone_at"] = runs
        X, y, _, _, _ = from_samples(samples)
        X = np.asarray(X, dtype=float)
        kappa, moment = _mirrored(k, q, X[:, 0] if X.ndim > 1 else X,
                                  np.asarray(y, dtype=float))
        shown = _kink_in_data(law, k, bad, kappa, moment, info["law_rms_residual"])
        entry["kink_in_data"] = shown
        if not shown:
            where = " and ".join(f"[{a:.4g}, {b:.4g}]" for a, b in runs[:3]) + (
                f" and {len(runs) - 3} more" if len(runs) > 3 else "")
            excluded.append(
                f"it is not monotone inside its fitted range{label} [{lo:.4g}, {hi:.4g}] "
                f"(stiffness <= 0 or the moment decreasing at kappa in {where}), and no "
                "calibration load reached that maximum of the law (the samples do not "
                "show a kink there)")
    return excluded, entry


def _field_law_check(law: Any, label: str, samples: Any, residual: float
                     ) -> tuple[list[str], dict[str, Any]]:
    """Why a law along s (``pieces()``: a homogeneous law and factor > 0 per interval) may not
    be selected, and its check entry.

    Each interval's law must have a positive stiffness at zero curvature, and be monotone on
    its law's fitted range (``domain``; at zero curvature when it has none) unless the samples
    show its maximum (a kink): on each side where the interval's law first stops increasing
    (at ``k*``, its largest moment magnitude before ``Q*``), the samples pooled over s must
    reach past ``k*`` by :data:`KINK_MIN_SPAN` of that side's curvature range (a calibration
    load bent the rod past the kink's curvature), and the interval's own samples beyond ``k*``
    must stay at or below ``Q*`` (within :data:`KINK_MOMENT_TOL` law RMS residuals and one
    grid step of the law). Pooling the curvatures over s lets a law whose sections kink at
    one curvature (e.g. a homogeneous shape times a stiffness field) be shown by the most
    loaded sections: a section near a free tip carries a small moment at every load.
    """
    from .base import from_samples

    pieces = law.pieces()
    X, y, _, _, s = from_samples(samples)
    X = np.asarray(X, dtype=float)
    kappa = X[:, 0] if X.ndim > 1 else X
    y = np.asarray(y, dtype=float)
    starts = np.array([float(p.start) for p in pieces])
    cell = np.clip(np.searchsorted(starts, np.asarray(s, dtype=float), side="right") - 1, 0,
                   len(pieces) - 1)
    res = float(residual) if math.isfinite(residual) else 0.0
    stiff_bad: list[int] = []
    kinked: list[int] = []
    not_shown: list[int] = []
    for i, piece in enumerate(pieces):
        lo, hi = getattr(piece.law, "domain", (0.0, 0.0))
        factor = piece.factor
        c = float(factor(0.5 * (piece.start + piece.end)) if callable(factor) else factor)
        zero = np.zeros(1)
        if not float(np.asarray(piece.law.stiffness(zero), dtype=float)[0]) > 0:
            stiff_bad.append(i)
            continue
        if not hi > lo:
            continue
        k = np.linspace(lo, hi, 257)
        q = c * np.asarray(piece.law.moment(k), dtype=float)
        dq = c * np.asarray(piece.law.stiffness(k), dtype=float)
        floor = MIN_RELATIVE_STIFFNESS * float(np.max(np.abs(dq)))
        bad = ~(dq > floor)
        bad[1:] |= ~(np.diff(q) > 0)
        if not bad.any():
            continue
        kinked.append(i)
        step = float(np.max(np.abs(dq))) * float(k[1] - k[0])
        kk, yy = _mirrored(k, q, kappa, y)
        own = np.tile(cell == i, kk.size // kappa.size)
        if not _kink_shown(k, q, bad, kk, yy, own, KINK_MOMENT_TOL * res + step):
            not_shown.append(i)
    why: list[str] = []
    if stiff_bad:
        why.append(f"its stiffness{label} at zero curvature is not positive in interval(s) "
                   f"{stiff_bad[:8]} of the field (a law must resist bending in every cell)")
    if not_shown:
        why.append(f"its stiffness{label} is not positive on the fitted range in interval(s) "
                   f"{not_shown[:8]} of the field (a law must resist bending in every cell), "
                   "and no calibration load reached that maximum of the law (the samples do "
                   "not show a kink there)")
    entry = {"monotone": not kinked and not stiff_bad, "not_monotone_at": None,
             "kink_in_data": None if not kinked else not not_shown}
    if kinked:
        entry["not_monotone_cells"] = kinked
    return why, entry


def _mirrored(k: np.ndarray, q: np.ndarray, kappa: np.ndarray, moment: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
    """The samples and, for an odd law (``Q(-k) = -Q(k)`` on the symmetric grid ``k`` to
    1e-9 of its moment range), their mirror images ``(-kappa, -moment)``: an odd fit (the
    default) to samples of one sign has the mirror of their kink on the other side."""
    if not (k.size and math.isclose(k[0], -k[-1], rel_tol=1e-12)):
        return kappa, moment
    if float(np.max(np.abs(q + q[::-1]))) > 1e-9 * max(float(np.ptp(q)), 1e-300):
        return kappa, moment
    return np.concatenate([kappa, -kappa]), np.concatenate([moment, -moment])


def _kink_shown(k: np.ndarray, q: np.ndarray, bad: np.ndarray, kappa: np.ndarray,
                moment: np.ndarray, own: np.ndarray, tol: float) -> bool:
    """One interval's kink shown by the samples (see :func:`_field_law_check`): ``k``, ``q``,
    ``bad`` its grid; ``kappa``, ``moment`` all samples, ``own`` those of the interval."""
    for sign in (1.0, -1.0):
        peak = _side_peak(k, q, bad, sign)
        if peak is None:
            continue
        k_star, q_star = peak
        far = float(np.max(sign * kappa)) if kappa.size else 0.0
        if far <= 0 or far - sign * k_star < KINK_MIN_SPAN * far:
            return False
        beyond = own & (sign * kappa >= sign * k_star)
        if beyond.any() and float(np.max(sign * moment[beyond])) > q_star + tol:
            return False
    return True


def _side_peak(k: np.ndarray, q: np.ndarray, bad: np.ndarray, sign: float
               ) -> tuple[float, float] | None:
    """On the side ``sign`` of zero of the grid ``k`` (law moments ``q``), the first grid
    point ``k*`` where the law stops increasing (``bad``) and its largest moment magnitude up
    to there ``Q*``; None: monotone on that side."""
    side = bad & (sign * k > 0)
    if not side.any():
        return None
    k_star = float(k[side][np.argmin(sign * k[side])])
    before = (sign * k >= 0) & (sign * k <= sign * k_star)
    return k_star, float(np.max(sign * q[before]))


def _runs(k: np.ndarray, bad: np.ndarray) -> list[list[float]]:
    """The intervals ``[k_first, k_last]`` of the runs of consecutive True in ``bad``."""
    edges = np.diff(np.concatenate([[0], bad.astype(np.int8), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    return [[float(k[a]), float(k[b])] for a, b in zip(starts, stops, strict=True)]


def _kink_in_data(law: Any, k: np.ndarray, bad: np.ndarray, kappa: np.ndarray,
                  moment: np.ndarray, residual: float) -> bool:
    """True when the samples show the law's loss of monotonicity on each side.

    On each side of zero where the law stops increasing (first at the grid point ``k*``; its
    largest moment magnitude up to there ``Q*``), the samples beyond ``k*`` must span at least
    :data:`KINK_MIN_SPAN` of that side's curvature range and stay at or below ``Q*`` (within
    :data:`KINK_MOMENT_TOL` law RMS residuals, and the law's change over one grid step). An
    odd law is judged on the samples and their mirror images (:func:`_mirrored`).
    """
    step = float(np.max(np.abs(law.stiffness(k)))) * float(k[1] - k[0])  # grid resolution
    tol = KINK_MOMENT_TOL * float(residual if math.isfinite(residual) else 0.0) + step
    q = np.asarray(law.moment(k), dtype=float)
    for sign in (1.0, -1.0):
        peak = _side_peak(k, q, bad, sign)
        if peak is None:
            continue
        k_star, q_star = peak
        beyond = sign * kappa >= sign * k_star
        far = float(np.max(sign * kappa)) if kappa.size else 0.0
        if not beyond.any() or far <= 0 or far - sign * k_star < KINK_MIN_SPAN * far:
            return False
        if float(np.max(sign * moment[beyond])) > q_star + tol:
            return False
    return True


# ----------------------------------------------------------------------------- selection
def _finite_or_none(value: Any) -> float | None:
    return float(value) if value is not None and math.isfinite(value) else None


def _field(rep: FitReport | Mapping[str, Any], key: str) -> Any:
    return rep.info()[key] if isinstance(rep, FitReport) else rep.get(key)


def select(reports: Mapping[str, FitReport | Mapping[str, Any] | None], *,
           rule: str = DEFAULT_RULE, exclusions: Mapping[str, Sequence[str]] | None = None,
           order: Sequence[str] | None = None,
           shape_scores: Mapping[str, Mapping[str, Any]] | None = None) -> dict[str, Any]:
    """Select one estimator among fitted candidates.

    Parameters
    ----------
    reports : mapping of str to FitReport (or its :meth:`FitReport.info` dict) or None
        Per candidate, its fit (None: the fit failed; give the reason in ``exclusions``).
    rule : str
        A key of :data:`RULES` (default :data:`DEFAULT_RULE`). Without any finite CV error
        among the eligible candidates, the smallest law RMS residual decides.
    exclusions : mapping of str to list of str, optional
        Per candidate, why it may not be selected (e.g. :func:`law_check`'s reasons).
    order : sequence of str, optional
        The candidates' order (default: that of ``reports`` then ``exclusions``).
    shape_scores : mapping of str to mapping, optional
        Needed by :data:`SHAPE_RULE` (and used by it only): per candidate ``{"score",
        "std_error", "effective_parameters", "excluded"}``, its leave-one-load-out shape error
        (RMS centerline error / L, mean over the held-out loads; None: not scored), the
        standard error of that mean, its effective number of parameters, and why it has no
        score (None: it has one).

    Returns
    -------
    dict
        ``{"estimator", "chosen", "by", "rule", "score", "candidates": [{"estimator",
        "chosen", "score", "excluded"}]}``; ``estimator`` is None (``chosen`` ``"none"``) when
        every candidate is excluded. With :data:`SHAPE_RULE` each candidate also has
        ``score_std_error``, ``effective_parameters`` and ``within_one_se``, and the result
        ``why`` (why the winner won, in words).

    Raises
    ------
    ValueError
        An unknown ``rule`` (the message lists the valid ones), or :data:`SHAPE_RULE` without
        ``shape_scores``.
    """
    if rule not in RULES:
        raise ValueError(f"rule must be one of {sorted(RULES)}, got {rule!r}")
    exclusions = exclusions or {}
    names = list(order) if order is not None else list(
        dict.fromkeys([*reports, *exclusions]))
    if rule in _SCORED_RULES:
        if shape_scores is None:
            raise ValueError(f"rule {rule!r} needs shape_scores (per candidate its "
                             f"{_SCORED_RULES[rule]}); give them, or use rule "
                             f"{DEFAULT_RULE!r}")
        return _select_by_shape(reports, exclusions, names, shape_scores, rule)
    eligible = [n for n in names if reports.get(n) is not None and not exclusions.get(n)]
    use_cv = any(_finite_or_none(_field(reports[n], "cv_error")) is not None  # type: ignore
                 for n in eligible)
    key, by = ("cv_error", RULES[rule]) if use_cv else ("law_rms_residual", _FALLBACK_BY)
    candidates = []
    for n in names:
        rep = reports.get(n)
        score = _finite_or_none(_field(rep, key)) if rep is not None else None
        why = list(exclusions.get(n, []))
        if rep is None and not why:
            why.append("not fitted")
        if rep is not None and not why and score is None:
            why.append(f"no {'cross-validation error' if use_cv else 'law RMS residual'} "
                       "(the selection rule needs one)")
        candidates.append({"estimator": n, "chosen": _field(rep, "chosen") if rep is not None
                           else None, "score": score, "excluded": "; ".join(why) or None})
    ok = [c for c in candidates if c["excluded"] is None]
    if not ok:
        return {"estimator": None, "chosen": "none", "by": by, "rule": rule, "score": None,
                "candidates": candidates,
                "note": "every candidate was excluded (see candidates[].excluded)"}
    best = min(ok, key=lambda c: c["score"])
    if use_cv and rule == "fewest-within-1se":
        se = _finite_or_none(_field(reports[best["estimator"]], "cv_std_error")) or 0.0
        within = [c for c in ok if c["score"] <= best["score"] + se]
        best = min(within, key=lambda c: (_field(reports[c["estimator"]], "n_coefficients"),
                                          c["score"]))
    return {"estimator": best["estimator"], "chosen": best["chosen"], "by": by, "rule": rule,
            "score": best["score"], "candidates": candidates}


def _select_by_shape(reports: Mapping[str, FitReport | Mapping[str, Any] | None],
                     exclusions: Mapping[str, Sequence[str]], names: list[str],
                     scores: Mapping[str, Mapping[str, Any]], rule: str = SHAPE_RULE
                     ) -> dict[str, Any]:
    """:data:`SHAPE_RULE` or :data:`SHARED_CV_RULE`: the fewest effective parameters within
    one standard error (that of the best candidate's mean) of the smallest score (the
    leave-one-load-out shape error, or the CV error on shared folds); ties by score."""
    what = _SCORED_RULES[rule]
    unit = " of L" if rule == SHAPE_RULE else ""
    candidates = []
    for n in names:
        rep, sc = reports.get(n), dict(scores.get(n) or {})
        why = list(exclusions.get(n, []))
        if rep is None and not why:
            why.append("not fitted")
        score = _finite_or_none(sc.get("score"))
        if not why and sc.get("excluded"):
            why.append(str(sc["excluded"]))
        if not why and score is None:
            why.append(f"no {what} (the selection rule needs one)")
        candidates.append({"estimator": n, "chosen": _field(rep, "chosen") if rep is not None
                           else None, "score": score,
                           "score_std_error": _finite_or_none(sc.get("std_error")),
                           "effective_parameters": _finite_or_none(
                               sc.get("effective_parameters")),
                           "excluded": "; ".join(why) or None, "within_one_se": False})
    by = RULES[rule]
    ok = [c for c in candidates if c["excluded"] is None]
    if not ok:
        return {"estimator": None, "chosen": "none", "by": by, "rule": rule,
                "score": None, "candidates": candidates,
                "note": "every candidate was excluded (see candidates[].excluded)"}
    best = min(ok, key=lambda c: c["score"])
    threshold = best["score"] + (best["score_std_error"] or 0.0)
    within = [c for c in ok if c["score"] <= threshold]
    for c in within:
        c["within_one_se"] = True
    inf = float("inf")

    def size(c: dict[str, Any]) -> float:
        return inf if c["effective_parameters"] is None else c["effective_parameters"]

    win = min(within, key=lambda c: (size(c), c["score"]))
    others = [c["estimator"] for c in within if c is not win]
    why = (f"{win['estimator']} has {_count(win['effective_parameters'])} effective "
           f"parameters, the fewest among the {len(within)} candidate(s) whose "
           f"{what} is within one standard error of the smallest "
           f"({best['estimator']}: {best['score']:.4g} + {best['score_std_error'] or 0.0:.3g}"
           f" = {threshold:.4g}{unit})"
           + (f"; also within: {', '.join(others)}" if others else "")
           + f"; its own error is {win['score']:.4g}{unit}")
    return {"estimator": win["estimator"], "chosen": win["chosen"], "by": by,
            "rule": rule, "score": win["score"], "why": why, "candidates": candidates}


def shared_cv_scores(reports: Mapping[str, FitReport | None], samples: Any, *,
                     blocks: int = SHARED_CV_BLOCKS) -> dict[str, dict[str, Any]]:
    """Per candidate, its cross-validation error on folds shared by every candidate.

    The scores of :data:`SHARED_CV_RULE`, the rule of fewer than :data:`MIN_SHAPE_LOADS`
    calibration loads: each estimator's own CV is not comparable across families (its folds
    and its scoring of extrapolated samples differ), so every candidate is refitted on the
    same training folds and scored on the same held-out samples. With two or more load cases
    each is held out in turn; with one, ``blocks`` contiguous blocks of its samples along s.
    A candidate is a family at the size it chose on all the samples (:func:`pinned_options`:
    its number of terms, knots, penalty or tensor basis held; a plugin's own selection runs
    again), so each refit changes only coefficients: a training fold of one load whose
    curvature barely varies (a pure moment) cannot make a family pick a size that the full
    data do not support. Every held-out sample is scored, extrapolation included (the
    question is how well the law predicts what it did not see). The fold error is the
    weighted RMS of the predicted moment's error, relative to the weighted RMS moment of all
    samples.

    Parameters
    ----------
    reports : mapping of str to FitReport or None
        Each candidate fitted to all ``samples`` (:func:`fit_named`); None: its fit failed (not
        scored).
    samples : LawSamples or sequence of LawSamples
        The samples the reports were fitted to, one per load case.
    blocks : int
        Blocks along s with a single load case (>= 2, default :data:`SHARED_CV_BLOCKS`).

    Returns
    -------
    dict of str to dict
        ``{"score", "std_error", "effective_parameters", "excluded", "folds", "scheme"}``:
        the mean fold error and its standard error (``std(ddof=1) / sqrt(K)``), the effective
        number of parameters of the full fit (``n_effective_parameters_``, else its
        coefficient count), why it has no score (None: it has one), each fold's error, and
        the folds in words.

    Raises
    ------
    ValueError
        ``blocks`` is not an integer >= 2, or fewer samples than folds.
    """
    from .base import from_samples
    from .registry import create

    if isinstance(blocks, bool) or not isinstance(blocks, int) or blocks < 2:
        raise ValueError(f"blocks must be an integer >= 2, got {blocks!r}")
    X, y, w, groups, s = from_samples(samples)
    if np.unique(groups).size >= 2:
        tests = [np.flatnonzero(groups == g) for g in np.unique(groups)]
        scheme = f"each of the {len(tests)} load cases held out in turn"
    else:
        if y.size < 2 * blocks:
            raise ValueError(f"{y.size} samples cannot make {blocks} blocks along s of at "
                             "least 2 samples each; give more stations or fewer blocks")
        tests = np.array_split(np.argsort(s, kind="stable"), blocks)
        scheme = f"{blocks} contiguous blocks of samples along s held out in turn (one load)"
    q_scale = float(np.sqrt(np.sum(w * y * y) / np.sum(w)))
    out: dict[str, dict[str, Any]] = {}
    for name, rep in reports.items():
        entry: dict[str, Any] = {"score": None, "std_error": None, "effective_parameters": None,
                                 "excluded": None, "folds": [], "scheme": scheme}
        out[name] = entry
        if rep is None:
            entry["excluded"] = "not fitted"
            continue
        n_eff = getattr(rep.estimator, "n_effective_parameters_", None)
        entry["effective_parameters"] = float(n_eff if n_eff is not None
                                              else rep.n_coefficients)
        field_law = tuple(getattr(rep.estimator, "columns", ())) == ("kappa", "s")
        XX = np.column_stack([X, s]) if field_law else X
        for k, test in enumerate(tests):
            train = np.setdiff1d(np.arange(y.size), test, assume_unique=True)
            est = create(name, **pinned_options(name, rep))
            try:
                est.fit(XX[train], y[train], sample_weight=w[train], groups=groups[train],
                        s=s[train])
                pred = np.asarray(est.predict(XX[test]), dtype=float)
            except (ValueError, RuntimeError, ArithmeticError) as exc:
                entry["excluded"] = (f"its refit without fold {k + 1} ({scheme}) failed: "
                                     f"{type(exc).__name__}: {str(exc)[:200]}")
                break
            wt = w[test]
            err = float(np.sqrt(np.sum(wt * (pred - y[test]) ** 2) / np.sum(wt))) / q_scale
            if not math.isfinite(err):
                entry["excluded"] = f"its prediction of fold {k + 1} ({scheme}) is not finite"
                break
            entry["folds"].append(err)
        if entry["excluded"] is None:
            e = np.asarray(entry["folds"], dtype=float)
            entry["score"] = float(e.mean())
            entry["std_error"] = float(e.std(ddof=1) / math.sqrt(e.size))
    return out


def pinned_options(name: str, report: FitReport) -> dict[str, Any]:
    """The factory options of ``name`` that refit its fitted estimator at the size it chose.

    The fitted size of each built-in family: sinusoidal ``n_terms``, polynomial ``degree``,
    spline ``degree`` and ``n_knots``, ridge and stiffness-field ``alpha`` (stiffness-field
    also ``cubic=False`` when the cubic correction was not kept), tensor ``n_s`` and
    ``n_kappa``; typed has no size. Options the factory does not take are left out (a plugin
    keeps its own selection).

    Parameters
    ----------
    name : str
        The registered estimator name.
    report : FitReport
        Its fit on all the samples.

    Returns
    -------
    dict
        ``report.options`` with the size options added.
    """
    from .registry import get

    est = report.estimator
    size: dict[str, Any] = {}
    if hasattr(est, "n_s_") and hasattr(est, "n_kappa_"):
        size = {"n_s": int(est.n_s_), "n_kappa": int(est.n_kappa_)}
    elif hasattr(est, "knots_") and hasattr(est, "degree_"):
        size = {"degree": int(est.degree_), "n_knots": int(est.n_knots_)}
    elif hasattr(est, "alpha_"):
        size = {"alpha": float(est.alpha_)}
        if getattr(est, "cubic_", 0.0) is None:
            size["cubic"] = False
    elif getattr(type(est), "_complexity_name", None) and hasattr(est, "complexity_"):
        size = {type(est)._complexity_name: est.complexity_}
    try:
        accepted = set(inspect.signature(get(name).factory).parameters)
    except (TypeError, ValueError):  # pragma: no cover - no introspectable signature
        accepted = set()
    return {**report.options, **{k: v for k, v in size.items() if k in accepted}}


def _count(value: float | None) -> str:
    return "an unknown number of" if value is None else f"{value:.3g}"
