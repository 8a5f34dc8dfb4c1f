"""Benchmark family ``fields``: laws that vary along s, time against per-cell and shape error.

The problem (issue 15's random two-type lattice): ``Lattice.cantilever(30, (2, 2))`` (L = 30
h, h = 1) whose cells are 0.7x or 1.3x stiff (``profile = numpy.random.default_rng(7).choice(
[0.7, 1.3], 30)``), calibrated under three dead tip loads (a tip shear ``(0, 0.004, 0)``; a
pure moment ``(0, 0, 0.05)``; a force ``(-0.001, 0.002, 0)`` with a moment ``(0, 0, -0.02)``)
and validated under the force ``(-0.001, 0.003, 0)`` with the moment ``(0, 0, 0.01)`` (the
paper's case 2). Each lattice is solved once per process and profile (cached: every knob
setting, method and noise draw reuses the solves). The measured centerlines are the lattice's
(31 stations), with seeded Gaussian noise of ``noise x h`` per coordinate at every station but
the clamp (a standard normal per seed and load scaled to the level: common random numbers).

*Methods* (``method`` = the name; the estimators of :data:`rodlaw.estimators.FIELD_CANDIDATES`
and the per-cell output-error fit):

* ``"stiffness-field"``, ``"typed"``, ``"tensor"``: the measured shapes are inverted
  (:func:`rodlaw.rod.invert_shape`, curvature method ``tikhonov`` with the noise level given,
  as in the study) and the estimator is fitted to the samples of all loads
  (:func:`rodlaw.estimators.fit_named` with the lattice's ``length`` and ``n_cells``). The
  typed estimator is given the cells' two types as labels (as a ``sequence`` scene gives
  them), never their stiffnesses.
* ``"output-error field"``: :func:`rodlaw.estimators.fit_output_error_field` on the measured
  centerlines and their loads (30 cells).

Knobs (``knob`` / ``value``; ``"CV"`` / ``"auto"`` is the estimator's own selection):
stiffness-field ``alpha`` (relative roughness penalty), typed ``one_se`` (the 1-SE rule toward
the homogeneous law, or the smallest CV error), tensor ``n_s`` (s-basis size, ``n_kappa = 1``),
output-error ``penalty`` (the roughness weight lambda) and, in the full sweep, ``tol`` (the
forward solver's tolerance, penalty ``"auto"``).

Rows. Per point two rows with the same method, knob, value and time (the estimation from the
measured centerlines: inverse and fit, or the output-error fit; median of repeats after a
warm-up, min-max spread; the forward prediction is not timed):

* case ``"<contrast>, <n> loads, noise <level> h (per-cell EI)"``: the RMS over the interior
  cells (``max(2, cells // 5)`` cells dropped at each end, as
  :func:`rodlaw.lattice.stiffness_references` does) of ``EI_j / (EI_interior x profile_j) - 1``,
  ``EI_interior`` the homogeneous lattice's interior section law (1.25 here);
* case ``"... (validation)"``: the validation centerline RMS ``sqrt(mean |r(s_i) - c_i|^2) / L``
  at the 31 lattice stations, forward rod with the fitted law (a law that
  :func:`rodlaw.estimators.law_check` excludes is predicted with the study's bounded effort).

The note says what was chosen, the per-cell verdict and the validation verdict
(:func:`verdicts`): the *stated criteria* of the stability map. Validation: ``pass`` when at
most :data:`VALIDATION_LIMIT` (0.1 % of L), ``fail`` above, ``loud`` when the method raised a
clear error (its fit or its prediction). Per-cell EI: ``pass`` within :data:`PER_CELL_LIMIT`
(3 % RMS); above it ``flagged`` when the method says so (interior cells listed as not
identified) or when the *shapes band* covers the reference at least at :data:`BAND_COVERAGE`
of the interior cells, else ``silent`` (it claims a precision it does not have); ``loud`` when
it raised. The method's own band is not trusted for the verdict (it is a sample-space band:
it can look precise and miss the reference); the shapes band (:func:`shape_band`) is what the
measured centerlines determine of the field at the fitted law:
:func:`rodlaw.estimators.identifiability_from_shapes` with the calibration loads, stations and
measured shapes, ``noise`` the bench's (sigma = max(noise, the fitted rod's RMS residual on
those shapes)), one parameter per cell (the typed law: one per type), a law with a table per
cell tabulated, no candidate-load advice; none for a law that
:func:`rodlaw.estimators.law_check` excludes (not a law to linearize at). The note gives the
coverage of both bands (the own band's and the shapes band's); the shapes band is computed
after the timed estimation (about 10-70 ms a law), outside the time columns.

The stability map of the same methods (:func:`stability_tasks`, family ``stability``, case
prefix :data:`rodlaw.bench.stability.FIELD_CASE_PREFIX`) varies one condition at a time from the
base (noise 0, three loads, 0.7/1.3): the noise (0 .. 1e-2 h), the number of calibration loads
(1: the tip shear; 2: and the pure moment; 3) and the profile contrast (0.9/1.1 .. 0.3/1.7);
:mod:`.stability` draws it (``stability-fields.png``, ``stability-fields.csv``).
"""

from __future__ import annotations

import logging
import math
import statistics
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .core import Task, Timing, measure, row, skipped
from .rod import Clock, join_notes, sci

__all__ = ["BAND_COVERAGE", "CALIBRATION", "CONTRASTS", "FAMILY", "METHODS", "PER_CELL_LIMIT",
           "VALIDATION", "VALIDATION_LIMIT", "FieldEstimate", "FieldProblem", "estimate",
           "evaluate", "map_method", "measured_shapes", "problem", "shape_band",
           "stability_tasks", "sweep_method", "sweep_stability", "tasks", "verdicts"]

log = logging.getLogger("rodlaw.bench")

FAMILY = "fields"
CELLS, SECTION = 30, (2, 2)
#: The two stiffness factors of the cells and the seed of their i.i.d. choice.
FACTORS, PROFILE_SEED = (0.7, 1.3), 7
#: Calibration loads (force, moment), dead, global components: the first n are used.
CALIBRATION: tuple[tuple[tuple[float, float, float], tuple[float, float, float]], ...] = (
    ((0.0, 0.004, 0.0), (0.0, 0.0, 0.0)),
    ((0.0, 0.0, 0.0), (0.0, 0.0, 0.05)),
    ((-0.001, 0.002, 0.0), (0.0, 0.0, -0.02)),
)
VALIDATION = ((-0.001, 0.003, 0.0), (0.0, 0.0, 0.01))
#: The stated criteria: validation RMS / L, per-cell interior RMS relative, band coverage.
VALIDATION_LIMIT, PER_CELL_LIMIT, BAND_COVERAGE = 1e-3, 0.03, 0.8
#: Curvature method of the inverse (the study's).
INVERSE_METHOD = "tikhonov"
#: Curvatures per table of a cell's law that is not linear (tensor) in the shapes band
#: (``tabulate`` of :func:`rodlaw.estimators.identifiability_from_shapes`, as the study's).
SHAPE_TABLE = 257
#: Method -> (knob, full values, quick values); None is the method's own selection.
METHODS: dict[str, tuple[str, tuple[Any, ...], tuple[Any, ...]]] = {
    "stiffness-field": ("alpha", (1e2, 1.0, 1e-2, 1e-4, 1e-6, 1e-8, None), (1e-2, None)),
    "typed": ("one_se", (True, False), (True,)),
    "tensor": ("n_s", (1, 2, 4, 8, 16, None), (4, None)),
    "output-error field": ("penalty", (1e-3, 1e-5, 1e-7, 1e-9, "auto"), (1e-5,)),
}
#: The full sweep's second knob of the output-error fit (at penalty "auto").
OE_TOLS = (1e-6, 1e-8, 1e-11)
NOISES: dict[bool, tuple[float, ...]] = {True: (0.0,), False: (0.0, 1e-3)}
#: The stability map's conditions (quick, full).
MAP_NOISES: dict[bool, tuple[float, ...]] = {True: (0.0, 1e-3, 1e-2),
                                             False: (0.0, 1e-4, 1e-3, 3e-3, 1e-2, 3e-2, 1e-1)}
#: The quick map's penalty of the output-error fit.
QUICK_OE_PENALTY = 1e-5
MAP_LOADS: dict[bool, tuple[int, ...]] = {True: (1, 3), False: (1, 2, 3)}
CONTRASTS: dict[bool, tuple[tuple[float, float], ...]] = {
    True: ((0.9, 1.1), (0.3, 1.7)),
    False: ((0.9, 1.1), (0.7, 1.3), (0.5, 1.5), (0.3, 1.7))}
MAP_SEEDS: dict[bool, tuple[int, ...]] = {True: (0,), False: (0, 1, 2)}

#: Short (they are the chart's axis label); the references say exactly what they measure.
PER_CELL_MEASURE = "per-cell EI: interior RMS rel. error"
VALIDATION_MEASURE = "validation RMS / L"
PER_CELL_REFERENCE = ("per cell j of the interior (max(2, cells // 5) cells dropped at each "
                      "end): EI_j / (EI_interior x profile_j) - 1, EI_interior of the "
                      "homogeneous lattice (rodlaw.lattice.stiffness_references, a2)")
VALIDATION_REFERENCE = (f"centerline RMS |r(s_i) - c_i| / L at the lattice stations against "
                        f"the two-type lattice under force {list(VALIDATION[0])}, moment "
                        f"{list(VALIDATION[1])}")
_FAILURES = (RuntimeError, ValueError, ArithmeticError, np.linalg.LinAlgError)


# ----------------------------------------------------------------------------- the problem
@dataclass(frozen=True)
class FieldProblem:
    """A solved two-type lattice: its calibration and validation centerlines and references.

    Attributes
    ----------
    cells : int
        Cells of the lattice (m).
    factors : tuple of float
        The two stiffness factors.
    profile : ndarray of shape (m,)
        The stiffness factor of each cell, clamp first.
    labels : tuple of str
        ``"a"`` (the first factor) or ``"b"`` per cell: the types the typed estimator sees.
    s : ndarray of shape (m + 1,)
        Stations of every centerline (length units).
    calibration : tuple of ndarray of shape (m + 1, 3)
        The exact centerline under each load of :data:`CALIBRATION`.
    val_points : ndarray of shape (m + 1, 3)
        The centerline under :data:`VALIDATION`.
    ei_interior : float
        The homogeneous lattice's interior section law (force x length^2).
    length, spacing : float
    """

    cells: int
    factors: tuple[float, float]
    profile: NDArray[np.float64]
    labels: tuple[str, ...]
    s: NDArray[np.float64]
    calibration: tuple[NDArray[np.float64], ...]
    val_points: NDArray[np.float64]
    ei_interior: float
    length: float
    spacing: float

    @property
    def reference(self) -> NDArray[np.float64]:
        """``EI_interior x profile``, shape (m,)."""
        return self.ei_interior * self.profile

    @property
    def margin(self) -> int:
        """Cells left out at each end of the interior (``max(2, cells // 5)``)."""
        return max(2, self.cells // 5)

    def contrast(self) -> str:
        """``"0.7/1.3"``."""
        return f"{self.factors[0]:g}/{self.factors[1]:g}"


@lru_cache(maxsize=1)
def _ei_interior(cells: int) -> float:
    from rodlaw.lattice import Lattice, stiffness_references

    return float(stiffness_references(Lattice.cantilever(cells, SECTION),
                                      axis="a2")["EI_interior"])


@lru_cache(maxsize=8)
def problem(cells: int = CELLS, factors: tuple[float, float] = FACTORS,
            seed: int = PROFILE_SEED) -> FieldProblem:
    """The solved two-type lattice (cached per ``cells``, ``factors`` and ``seed``).

    Parameters
    ----------
    cells : int
        Cells (>= 5; 30 in the bench, 10-12 in the tests).
    factors : (float, float)
        The two stiffness factors > 0 (the cells' i.i.d. choice).
    seed : int
        Seed of ``numpy.random.default_rng(seed).choice(factors, cells)``.

    Raises
    ------
    RuntimeError
        A lattice solve did not converge.
    """
    from rodlaw.lattice import Lattice, TipLoad, solve_static

    lo, hi = (float(f) for f in factors)
    if not (0 < lo < hi):
        raise ValueError(f"factors must be two numbers 0 < low < high, got {factors!r}")
    profile = np.random.default_rng(seed).choice([lo, hi], cells)
    labels = tuple("a" if f == lo else "b" for f in profile)
    lattice = Lattice.cantilever(cells=cells, section=SECTION, profile=profile)
    shapes = []
    for force, moment in (*CALIBRATION, VALIDATION):
        eq = solve_static(lattice, TipLoad(force=force, moment=moment), raise_on_failure=False)
        if not eq.converged:
            raise RuntimeError(f"the {lo:g}/{hi:g} lattice of {cells} cells under force "
                               f"{list(force)}, moment {list(moment)} did not converge "
                               f"(residual {eq.residual:.3g})")
        s, c = (np.asarray(a, dtype=float) for a in eq.centerline())
        for a in (s, c):
            a.setflags(write=False)
        shapes.append((s, c))
    profile.setflags(write=False)
    return FieldProblem(cells=cells, factors=(lo, hi), profile=profile, labels=labels,
                        s=shapes[0][0], calibration=tuple(c for _, c in shapes[:-1]),
                        val_points=shapes[-1][1], ei_interior=_ei_interior(cells),
                        length=float(lattice.length), spacing=float(lattice.spacing))


def measured_shapes(p: FieldProblem, n_loads: int, noise: float, seed: int = 0
                    ) -> list[tuple[NDArray[np.float64], NDArray[np.float64]]]:
    """The first ``n_loads`` calibration centerlines as measured: ``[(s, points), ...]``.

    Parameters
    ----------
    p : FieldProblem
    n_loads : int in 1..3
    noise : float >= 0
        Standard deviation per coordinate, in lattice spacings (the clamp stays exact).
    seed : int
        Seed of the standard-normal draw (the same for every level and method).
    """
    if not (1 <= n_loads <= len(CALIBRATION)):
        raise ValueError(f"n_loads must be in 1..{len(CALIBRATION)}, got {n_loads}")
    if not (noise >= 0 and math.isfinite(noise)):
        raise ValueError(f"noise must be a finite number >= 0, got {noise!r}")
    out = []
    for k in range(n_loads):
        points = np.array(p.calibration[k])
        if noise > 0:
            z = np.random.default_rng([15, seed, k]).standard_normal(points[1:].shape)
            points[1:] += noise * p.spacing * z
        out.append((p.s, points))
    return out


# ----------------------------------------------------------------------------- the methods
@dataclass(frozen=True)
class FieldEstimate:
    """A fitted field: per-cell EI and band, its law, what it says of itself.

    Attributes
    ----------
    stiffness : ndarray of shape (m,)
        EI per cell (force x length^2).
    band : ndarray of shape (m, 2)
        (low, high) per cell.
    law : Law
        For the forward rod.
    not_identified : tuple of int
        Cells the method says the data do not identify.
    excluded : tuple of str
        Why :func:`rodlaw.estimators.law_check` excludes the law (empty: it does not).
    chosen : str
        What the method chose (penalty, size).
    cell_types : tuple of str or None
        The type label per cell the method was given (typed): its shapes band is then in its
        own parameters, one stiffness per type. None: one parameter per cell.
    """

    stiffness: NDArray[np.float64]
    band: NDArray[np.float64]
    law: Any
    not_identified: tuple[int, ...]
    excluded: tuple[str, ...]
    chosen: str
    cell_types: tuple[str, ...] | None = None


def _option(method: str, knob: str, value: Any) -> dict[str, Any]:
    if value is None or value == "auto":
        return {}
    if method == "tensor" and knob == "n_s":
        return {"n_s": int(value), "n_kappa": 1}
    return {knob: value}


def estimate(method: str, p: FieldProblem,
             shapes: Sequence[tuple[NDArray[np.float64], NDArray[np.float64]]],
             noise: float = 0.0, knob: str | None = None, value: Any = None) -> FieldEstimate:
    """Fit one method to measured centerlines of the first ``len(shapes)`` calibration loads.

    Parameters
    ----------
    method : str
        A key of :data:`METHODS`.
    p : FieldProblem
    shapes : sequence of (s, points)
        :func:`measured_shapes`.
    noise : float
        The noise level (lattice spacings), given to the inverse.
    knob, value : optional
        The method's knob and its value (None or ``"auto"``: its own selection).

    Raises
    ------
    ValueError, RuntimeError, ArithmeticError
        The method refused or failed (a loud failure).
    """
    loads = CALIBRATION[:len(shapes)]
    opts = _option(method, knob or "", value)
    if method == "output-error field":
        from rodlaw.estimators import fit_output_error_field

        fit = fit_output_error_field(list(shapes), list(loads), n_cells=p.cells,
                                     length=p.length, **opts)
        chosen = f"penalty {fit.penalty:.3g} ({fit.penalty_rule})"
        if "tol" in opts:
            chosen += f", tol {opts['tol']:g}"
        return FieldEstimate(np.asarray(fit.stiffness, float), np.asarray(fit.band, float),
                             fit.to_law(), tuple(int(j) for j in fit.unidentified), (), chosen)
    if method not in METHODS:
        raise ValueError(f"method {method!r}: choose from {', '.join(METHODS)}")
    from rodlaw.estimators import fit_named, law_check
    from rodlaw.rod import invert_shape

    samples = [invert_shape(pts, force=f, moment=m, s=s, method=INVERSE_METHOD,
                            noise=noise * p.spacing if noise > 0 else None).planar
               for (s, pts), (f, m) in zip(shapes, loads, strict=True)]
    geometry: dict[str, Any] = {"length": p.length, "n_cells": p.cells}
    if method == "typed":
        geometry["cell_types"] = list(p.labels)
    rep = fit_named(method, samples, **geometry, **opts)
    est = rep.estimator
    prof = est.stiffness_profile_
    law = est.to_law()
    excluded, _ = law_check(law, rep, samples)
    ident = getattr(est, "identifiability_", {}) or {}
    unid = ident.get("not_identified_cells", ident.get("not_identified", ()))
    return FieldEstimate(np.asarray(prof["EI"], float), np.asarray(prof["band"], float), law,
                         tuple(int(j) for j in unid), tuple(excluded),
                         rep.chosen.split(" by ")[0][:160],
                         cell_types=p.labels if method == "typed" else None)


def _validation_error(p: FieldProblem, est: FieldEstimate) -> float:
    """Centerline RMS / L of the forward rod with the fitted law under :data:`VALIDATION`."""
    from rodlaw.rod import LinearLaw, Rod, solve_forward
    from rodlaw.study.pipeline import (
        EXCLUDED_ATOL,
        EXCLUDED_METHOD,
        EXCLUDED_RTOL,
        ROD_ATOL,
        ROD_RTOL,
    )
    from rodlaw.viz import centerline_error

    rod = Rod(length=p.length, bending=(est.law, est.law), torsion=LinearLaw(1.0))
    effort: dict[str, Any] = ({"method": EXCLUDED_METHOD, "rtol": EXCLUDED_RTOL,
                               "atol": EXCLUDED_ATOL} if est.excluded else
                              {"rtol": ROD_RTOL, "atol": ROD_ATOL})
    sol = solve_forward(rod, force=VALIDATION[0], moment=VALIDATION[1], stations=p.s, **effort)
    if sol.stable is False:
        raise RuntimeError("the rod model found no stable equilibrium under the validation "
                           "load")
    d = centerline_error((p.s, p.val_points), sol, length=p.length)[1]
    return float(np.sqrt(np.mean(d * d)))


def shape_band(p: FieldProblem, est: FieldEstimate,
               shapes: Sequence[tuple[NDArray[np.float64], NDArray[np.float64]]],
               noise: float = 0.0) -> Any:
    """What the measured centerlines determine of the fitted field: its shapes band.

    :func:`rodlaw.estimators.identifiability_from_shapes` at the fitted law ``est.law``,
    with the first ``len(shapes)`` loads of :data:`CALIBRATION`, the stations and the
    measured centerlines ``shapes``, the noise per coordinate ``noise x h`` (sigma = max(noise,
    the fitted rod's RMS residual on the shapes)), the band centred on ``est.stiffness``; one
    parameter per cell, or per type when ``est.cell_types`` is set (an indicator basis, as
    the study's :func:`rodlaw.study.run_study` does); a cell's law that is not linear
    tabulated on :data:`SHAPE_TABLE` curvatures; no candidate-load advice.

    Parameters
    ----------
    p : FieldProblem
    est : FieldEstimate
    shapes : sequence of (s, points)
        The measured centerlines the method was fitted to (:func:`measured_shapes`), points
        of shape (m + 1, 3).
    noise : float
        The bench's noise level (lattice spacings).

    Returns
    -------
    rodlaw.estimators.ShapeIdentifiability
        ``band`` of shape (m, 2) (force x length^2), ``identified``, ``sigma``.

    Raises
    ------
    ValueError, RuntimeError, ArithmeticError
        The law is not constant along s on each cell, or a solve failed.
    """
    from rodlaw.estimators import identifiability_from_shapes

    kwargs: dict[str, Any] = {}
    if est.cell_types is not None:
        letters = sorted(set(est.cell_types))
        kwargs["basis"] = np.array([[t == a for a in letters] for t in est.cell_types],
                                   dtype=float)
        kwargs["labels"] = letters
    return identifiability_from_shapes(
        est.law, list(CALIBRATION[:len(shapes)]), shapes[0][0], length=p.length,
        noise=noise * p.spacing, shapes=[points for _, points in shapes], n_cells=p.cells,
        stiffness=est.stiffness, candidate_loads=(), tabulate=SHAPE_TABLE, **kwargs)


def _coverage(band: NDArray[np.float64], ref: NDArray[np.float64]) -> float:
    """Fraction of the cells whose reference lies in ``band`` (shape (n, 2))."""
    return float(np.mean((band[:, 0] <= ref) & (ref <= band[:, 1])))


def evaluate(p: FieldProblem, est: FieldEstimate,
             shapes: Sequence[tuple[NDArray[np.float64], NDArray[np.float64]]],
             noise: float = 0.0) -> dict[str, Any]:
    """Per-cell error, band coverages, flags and the validation error of a fitted field.

    Parameters
    ----------
    p : FieldProblem
    est : FieldEstimate
        Fitted to ``shapes``.
    shapes : sequence of (s, points)
        The measured centerlines it was fitted to (for its shapes band, :func:`shape_band`).
    noise : float
        Their noise level (lattice spacings).

    Returns
    -------
    dict
        ``per_cell_error`` (interior RMS relative), ``coverage`` (fraction of interior cells
        whose reference lies in the method's own band), ``shape_coverage`` (the same for the
        shapes band; None if it could not be computed, ``shape_failure`` then says why),
        ``shape_band_factor`` (median over the interior cells of the shapes band's ``hi /
        EI``; no shapes band for a law that :func:`rodlaw.estimators.law_check` excludes),
        ``flagged_cells`` (interior cells said not identified), ``validation_error`` (None if
        the prediction failed) and ``validation_failure`` (why, or None). The per-cell
        verdict takes ``shape_coverage`` (:func:`verdicts`).
    """
    ref = p.reference
    if est.stiffness.shape != ref.shape:
        raise ValueError(f"the fitted field has {est.stiffness.size} cells, the lattice "
                         f"{ref.size}")
    lo, hi = p.margin, p.cells - p.margin
    rel = est.stiffness[lo:hi] / ref[lo:hi] - 1.0
    out: dict[str, Any] = {
        "per_cell_error": float(np.sqrt(np.mean(rel * rel))),
        "coverage": _coverage(est.band[lo:hi], ref[lo:hi]),
        "shape_coverage": None, "shape_band_factor": None, "shape_failure": None,
        "flagged_cells": [j for j in est.not_identified if lo <= j < hi],
        "validation_error": None, "validation_failure": None}
    if est.excluded:  # no linearization at a law that is not one (and its solves crawl)
        out["shape_failure"] = "the law check excludes the law"
    else:
        try:
            band = np.asarray(shape_band(p, est, shapes, noise).band, dtype=float)[lo:hi]
            out["shape_coverage"] = _coverage(band, ref[lo:hi])
            out["shape_band_factor"] = float(np.median(band[:, 1] / est.stiffness[lo:hi]))
        except _FAILURES as exc:
            out["shape_failure"] = _why(exc)
    try:
        out["validation_error"] = _validation_error(p, est)
    except _FAILURES as exc:
        out["validation_failure"] = _why(exc)
    return out


def verdicts(per_cell_error: float | None, coverage: float | None,
             flagged_cells: Sequence[int], validation_error: float | None,
             raised: bool = False) -> tuple[str, str]:
    """The map's verdicts (module notes): (per-cell, validation).

    Per-cell: ``"pass"`` (error <= :data:`PER_CELL_LIMIT`), ``"flagged"`` (above, but interior
    cells are said not identified or the band covers the reference at >= :data:`BAND_COVERAGE`
    of the interior cells), ``"silent"`` (above, and neither), ``"loud"`` (the method raised).
    ``coverage`` is that of the band judged: the bench passes the shapes band's
    (``evaluate(...)["shape_coverage"]``, None when it could not be computed), never the
    method's own.
    Validation: ``"pass"`` (<= :data:`VALIDATION_LIMIT`), ``"fail"``, or ``"loud"`` (raised, or
    the prediction failed: ``validation_error`` None).
    """
    if raised or per_cell_error is None:
        cell = "loud"
    elif per_cell_error <= PER_CELL_LIMIT:
        cell = "pass"
    elif flagged_cells or (coverage is not None and coverage >= BAND_COVERAGE):
        cell = "flagged"
    else:
        cell = "silent"
    if raised or validation_error is None:
        val = "loud"
    else:
        val = "pass" if validation_error <= VALIDATION_LIMIT else "fail"
    return cell, val


def _why(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}"[:300]


def _level(noise: float) -> str:
    return "0" if noise == 0 else sci(noise)


def _case(p: FieldProblem, n_loads: int, noise: float, validation: bool) -> str:
    return (f"{p.contrast()}, {n_loads} loads, noise {_level(noise)} h"
            + (" (validation)" if validation else " (per-cell EI)"))


def _warned(caught: Sequence[warnings.WarningMessage]) -> list[str]:
    return list(dict.fromkeys(f"{w.category.__name__}: {w.message}"[:160] for w in caught))


def _coverage_note(own: float | None, shape: float | None, factor: float | None,
                   failure: str | None) -> str:
    """What both bands cover of the interior cells' reference."""
    shapes = ("shapes band not computed" + (f": {failure}" if failure else "")
              if shape is None else f"shapes band (median factor {factor:.3g}) {shape:.0%}")
    own_text = "-" if own is None else f"{own:.0%}"
    return f"band coverage of interior cells: own band {own_text}, {shapes}"


def _detail(ev: dict[str, Any], est: FieldEstimate) -> str:
    parts = [_coverage_note(ev["coverage"], ev["shape_coverage"], ev["shape_band_factor"],
                            ev["shape_failure"])]
    if est.not_identified:
        parts.append(f"not identified: cells {list(est.not_identified)[:12]}")
    if est.excluded:
        parts.append("law check excludes it: " + "; ".join(est.excluded)[:200])
    if ev["validation_failure"]:
        parts.append(f"the prediction failed: {ev['validation_failure']}")
    return join_notes(*parts)


# ----------------------------------------------------------------------------- the knob sweep
def _point(method: str, knob: str, value: Any, noise: float, p: FieldProblem, n_loads: int,
           repeats: int, budget_s: float, warmup: bool) -> list[dict[str, Any]]:
    label = "CV" if value is None else value
    common = {"knob": knob, "value": label}
    shapes = measured_shapes(p, n_loads, noise)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            timing: Timing = measure(lambda: estimate(method, p, shapes, noise, knob, value),
                                     repeats=repeats, budget_s=budget_s, warmup=warmup)
        except _FAILURES as exc:
            note = f"verdict: loud; the estimation failed: {_why(exc)}"
            return [row(FAMILY, method, _case(p, n_loads, noise, v), status="failed",
                        note=note, **common) for v in (False, True)]
        est: FieldEstimate = timing.result
        ev = evaluate(p, est, shapes, noise)
    cell, val = verdicts(ev["per_cell_error"], ev["shape_coverage"], ev["flagged_cells"],
                         ev["validation_error"])
    note = join_notes(f"verdicts: per-cell {cell}, validation {val}", f"chosen: {est.chosen}",
                      _detail(ev, est), "time: inverse + fit (output-error: the fit) from the "
                      "measured centerlines", *_warned(caught))
    out = [row(FAMILY, method, _case(p, n_loads, noise, False), timing=timing,
               error=ev["per_cell_error"], error_measure=PER_CELL_MEASURE,
               reference=PER_CELL_REFERENCE, note=note, **common)]
    vcols: dict[str, Any] = {"error_measure": VALIDATION_MEASURE,
                             "reference": VALIDATION_REFERENCE, "note": note}
    if ev["validation_error"] is None:
        vcols["status"] = "failed"
    else:
        vcols["error"] = ev["validation_error"]
    out.append(row(FAMILY, method, _case(p, n_loads, noise, True), timing=timing, **common,
                   **vcols))
    return out


def sweep_method(budget_s: float, *, method: str, knob: str, values: Sequence[Any],
                 noises: Sequence[float], repeats: int, cells: int = CELLS,
                 n_loads: int = len(CALIBRATION)) -> list[dict[str, Any]]:
    """One method at each value of its knob and each noise level: two rows per point.

    Parameters
    ----------
    budget_s : float
        Wall-time budget (s), shared among the points still to run; points that would start
        after it is spent give skipped rows.
    method : str
        A key of :data:`METHODS`.
    knob : str
        The knob swept (``alpha``, ``one_se``, ``n_s``, ``penalty``, ``tol``).
    values : sequence
        Its values (None: the method's own selection, labelled ``"CV"``).
    noises : sequence of float
        Noise levels (lattice spacings).
    repeats : int
        Timed estimations per point (after a warm-up; the output-error fit warms up once).
    cells, n_loads : int
        The lattice's cells and the calibration loads used.
    """
    from threadpoolctl import threadpool_limits  # a dependency of scikit-learn

    clock = Clock(budget_s)
    p = problem(cells)  # the lattice solves are not part of any point's share
    points = [(nz, v) for nz in noises for v in values]
    rows: list[dict[str, Any]] = []
    with threadpool_limits(limits=1, user_api="blas"):
        for i, (noise, value) in enumerate(points):
            if clock.left() <= 0:
                note = clock.spent_note(f"{knob}={value}, noise {_level(noise)} h")
                rows += [skipped(FAMILY, method, _case(p, n_loads, noise, v), note, knob=knob,
                                 value="CV" if value is None else value)
                         for v in (False, True)]
                continue
            warm = method != "output-error field" or i == 0
            rows += _point(method, knob, value, noise, p, n_loads, repeats,
                           clock.share(len(points) - i), warm)
    return rows


def tasks(quick: bool) -> list[Task]:
    """One task per method and knob.

    Parameters
    ----------
    quick : bool
        Noise 0, one or two knob values per method, 1 repeat (about 5 s in all); else the
        full grids, noise 0 and 1e-3 h, 5 repeats (the output-error fit 3) and the
        output-error fit's ``tol``.
    """
    noises = NOISES[quick]
    out = []
    for method, (knob, full, short) in METHODS.items():
        oe = method == "output-error field"
        reps = 1 if quick else (3 if oe else 5)
        values = short if quick else full
        out.append(Task(FAMILY, f"{method} {knob} sweep", sweep_method,
                        {"method": method, "knob": knob, "values": values, "noises": noises,
                         "repeats": reps}, budget_s=15.0 if quick else 240.0))
    if not quick:
        out.append(Task(FAMILY, "output-error field tol sweep", sweep_method,
                        {"method": "output-error field", "knob": "tol", "values": OE_TOLS,
                         "noises": noises, "repeats": 3}, budget_s=240.0))
    return out


# ----------------------------------------------------------------------------- the stability map
def map_method(method: str) -> str:
    """The stability map's label of a method: ``"field: stiffness-field"``."""
    return f"field: {method}"


@dataclass(frozen=True)
class _MapResult:
    """The outcome of one condition of the map (before it is labelled with a dimension)."""

    timing: Timing | None
    per_cell_error: float | None
    validation_error: float | None
    verdicts: tuple[str, str]
    note: str


def _map_result(method: str, p: FieldProblem, n_loads: int, noise: float,
                seeds: Sequence[int], knob: str | None, value: Any) -> _MapResult:
    from .stability import run_seeds

    seeds = seeds if noise > 0 else seeds[:1]
    per_cell: dict[int, float] = {}
    vals: dict[int, float] = {}
    coverage: dict[int, float] = {}
    shape_coverage: dict[int, float] = {}
    shape_factor: dict[int, float] = {}
    shape_failure: dict[int, str] = {}
    flagged: list[int] = []
    failed_prediction: dict[int, str] = {}
    chosen: list[str] = []

    data = {seed: measured_shapes(p, n_loads, noise, seed) for seed in seeds}  # not timed

    def run(seed: int) -> FieldEstimate:
        return estimate(method, p, data[seed], noise, knob, value)

    def judge(seed: int, est: FieldEstimate) -> None:
        ev = evaluate(p, est, data[seed], noise)
        chosen.append(est.chosen)
        per_cell[seed], coverage[seed] = ev["per_cell_error"], ev["coverage"]
        if ev["shape_coverage"] is None:
            shape_failure[seed] = ev["shape_failure"]
        else:
            shape_coverage[seed] = ev["shape_coverage"]
            shape_factor[seed] = ev["shape_band_factor"]
        flagged.extend(ev["flagged_cells"])
        if ev["validation_error"] is None:
            failed_prediction[seed] = ev["validation_failure"]
        else:
            vals[seed] = ev["validation_error"]

    timing, raised, caught = run_seeds(seeds, run, judge)
    cell_err = statistics.median(per_cell.values()) if per_cell else None
    cov = statistics.median(coverage.values()) if coverage else None
    shape_cov = statistics.median(shape_coverage.values()) if shape_coverage else None
    factor = statistics.median(shape_factor.values()) if shape_factor else None
    val_err = statistics.median(vals.values()) if vals and not failed_prediction else None
    cell_v, val_v = verdicts(cell_err, shape_cov, sorted(set(flagged)), val_err,
                             raised=bool(raised))
    parts = [f"verdicts: per-cell {cell_v}, validation {val_v}"]
    if len(seeds) > 1:
        parts.append(f"median of {len(seeds)} seeds")
    parts += [f"seed {s} raised: {why}" for s, why in raised.items()]
    parts += [f"seed {s}: the prediction failed: {why}" for s, why in failed_prediction.items()]
    if per_cell:
        parts.append(_coverage_note(cov, shape_cov, factor,
                                    next(iter(shape_failure.values()), None)))
    if flagged:
        parts.append(f"not identified (interior): cells {sorted(set(flagged))[:12]}")
    if chosen:
        parts.append("chosen: " + ", ".join(dict.fromkeys(chosen))[:200])
    return _MapResult(timing, cell_err, val_err, (cell_v, val_v),
                      join_notes(*parts, *_warned(caught)))


def _map_rows(method: str, p: FieldProblem, n_loads: int, noise: float, res: _MapResult,
              dimension: str, value: str) -> list[dict[str, Any]]:
    from .stability import field_case

    common = {"knob": dimension, "value": value, "note": res.note}
    conditions = f"{p.contrast()}, {n_loads} loads, noise {_level(noise)} h"
    out = []
    for validation, err, verdict in ((False, res.per_cell_error, res.verdicts[0]),
                                     (True, res.validation_error, res.verdicts[1])):
        cols: dict[str, Any] = {
            "error_measure": VALIDATION_MEASURE if validation else PER_CELL_MEASURE,
            "reference": VALIDATION_REFERENCE if validation else PER_CELL_REFERENCE,
            "status": "failed" if verdict == "loud" else "ok"}
        if err is not None:
            cols["error"] = float(err)
        case = field_case(dimension, value, conditions, validation)
        out.append(row("stability", map_method(method), case, timing=res.timing, **common,
                       **cols))
    return out


def sweep_stability(budget_s: float, *, method: str, noises: Sequence[float],
                    loads: Sequence[int], contrasts: Sequence[tuple[float, float]],
                    seeds: Sequence[int], cells: int = CELLS, knob: str | None = None,
                    value: Any = None) -> list[dict[str, Any]]:
    """The stability map's rows of one method: noise, then loads, then contrast.

    Each dimension is varied from the base (noise 0, three loads, 0.7/1.3); the base point
    is computed once and appears in each dimension. Two rows per point (per-cell EI,
    validation), family ``stability``, ``knob`` the dimension (``noise``, ``loads``,
    ``contrast``), ``value`` its value, the verdicts first in the note.

    Parameters
    ----------
    budget_s : float
        Wall-time budget (s); points that would start after it is spent are skipped.
    method : str
        A key of :data:`METHODS`.
    noises, loads, contrasts : sequences
        The noise levels (h), numbers of calibration loads, and factor pairs.
    seeds : sequence of int
        Noise seeds (noise 0 uses the first); errors are medians over them.
    cells : int
        Cells of the lattices.
    knob, value : optional
        A setting of the method's knob (default: its own selection).
    """
    from threadpoolctl import threadpool_limits

    from .stability import field_case

    clock = Clock(budget_s)
    n_all = len(CALIBRATION)
    plan: list[tuple[str, str, tuple[float, float], int, float]] = []
    plan += [("noise", _level(nz), FACTORS, n_all, nz) for nz in noises]
    plan += [("loads", str(n), FACTORS, n, 0.0) for n in loads]
    plan += [("contrast", f"{a:g}/{b:g}", (a, b), n_all, 0.0) for a, b in contrasts]
    rows: list[dict[str, Any]] = []
    done: dict[tuple[tuple[float, float], int, float], _MapResult] = {}
    with threadpool_limits(limits=1, user_api="blas"):
        for dimension, label, factors, n_loads, noise in plan:
            try:
                p = problem(cells, factors)
            except _FAILURES as exc:
                note = f"verdict: loud; the lattice: {_why(exc)}"
                rows += [row("stability", map_method(method),
                             field_case(dimension, label, "", v), knob=dimension, value=label,
                             status="failed", note=note) for v in (False, True)]
                continue
            key = (p.factors, n_loads, noise)
            if key not in done and clock.left() <= 0:
                note = clock.spent_note(f"{dimension} {label}")
                rows += [skipped("stability", map_method(method),
                                 field_case(dimension, label, "", v), note, knob=dimension,
                                 value=label) for v in (False, True)]
                continue
            if key not in done:
                done[key] = _map_result(method, p, n_loads, noise, seeds, knob, value)
            rows += _map_rows(method, p, n_loads, noise, done[key], dimension, label)
    return rows


def stability_tasks(quick: bool) -> list[Task]:
    """The stability map's tasks of the methods along s: one per method.

    Parameters
    ----------
    quick : bool
        Noise 0, 1e-3, 1e-2 h; 1 and 3 loads; contrasts 0.9/1.1 and 0.3/1.7; one seed; the
        output-error fit at the given penalty :data:`QUICK_OE_PENALTY` (its automatic choice
        costs 1-5 s a fit); about 5 s in all. Else noise 0 .. 1e-1 h (:data:`MAP_NOISES`); 1,
        2, 3 loads; contrasts 0.9/1.1 .. 0.3/1.7; three seeds; every method's own selection.
    """
    kwargs = {"noises": MAP_NOISES[quick], "loads": MAP_LOADS[quick],
              "contrasts": CONTRASTS[quick], "seeds": MAP_SEEDS[quick]}
    quick_oe = {"knob": "penalty", "value": QUICK_OE_PENALTY} if quick else {}
    return [Task("stability", map_method(m), sweep_stability,
                 {"method": m, **kwargs, **(quick_oe if m == "output-error field" else {})},
                 budget_s=20.0 if quick else 300.0) for m in METHODS]
