"""Benchmark family ``nonlinear``: nonlinear laws, time against law error and a stability map.

The problems are the built-in nonlinear scenes of issue 16 (``scenes/stiffening.toml``,
``scenes/softening.toml`` and ``scenes/kink.toml``: 30 cells of 2x2, L = 30 h, h = 1, cubic
springs; quick: the same scenes on :data:`QUICK_CELLS` cells). Each scene is calibrated once per
process and size (:func:`rodlaw.study.pipeline.calibrate` with the scene's measurement noise set
to 0: cached, so every knob setting, method and noise draw reuses its lattice solves and its
ground truth). The ground truth is the lattice's own interior section law traced by tip moments
(``reference.section_law_curve``: kappa, moment, ``limit_moment``; on ``kink`` the limit M* of
about 0.0744).

The measured centerlines are the scene's calibration centerlines (every station) with noise
drawn as a scene's ``[measurement]`` draws it: ``numpy.random.default_rng(seed)``, one
``normal(0, noise x h)`` per coordinate of every station but the clamp, load after load
(so a noise level here is what ``calibrate`` gives for ``[measurement] noise = level x h,
seed = seed``). The inverse is the study's (:func:`rodlaw.rod.invert_shape`, curvature method
``tikhonov``, the noise level given).

*Methods* (``method``): the six built-in families, each fitted as the study fits it
(:func:`rodlaw.estimators.fit_named`, ``odd=True``; the laws along s, ``stiffness-field``
and ``tensor``, take X = (kappa, s) with the lattice's ``length`` and ``n_cells``). Knobs
(``knob`` / ``value``; ``"CV"`` is the family's own cross-validated choice, the other values
fix the size as :func:`rodlaw.estimators.service.pinned_options` names it): sinusoidal
``n_terms``, polynomial ``degree`` (1, 3, 5), spline ``n_knots``, ridge ``alpha``,
stiffness-field ``alpha``, tensor ``n_kappa`` (its ``n_s`` by CV).

Errors (the study's, :func:`rodlaw.study.section_law.against_curve`):

* ``law_error_vs_curve``: RMS over the curve's points inside the law's fitted curvature range
  of (law moment - curve moment), over the curve's moment range there (a law along s: its
  mean over the interior cells, the curve's cuts);
* on ``kink`` also the limit error ``|limit_moment / M* - 1|``, ``limit_moment`` the law's
  first maximum on its fitted range widened to where a kink just beyond the data continues it
  (:func:`rodlaw.study.section_law.kink_range`). A law with no maximum in reach has no such
  error: its row is ``status = "failed"`` with an empty error and the verdict ``fail`` (the
  kink is not represented).

Time: the estimation from the measured centerlines (inverse of every load and the fit), median
of repeats after a warm-up, min-max spread (:func:`rodlaw.bench.core.measure`); the error
evaluation and the forward rod are not timed.

*Verdicts* (:func:`law_verdict`, :func:`extrapolation_verdict`; first in every note). The law:
**pass** when ``law_error_vs_curve`` <= :data:`LAW_LIMIT` (0.5 %, ``stiffening`` and
``softening``) or the limit moment is within :data:`LIMIT_LIMIT` (2 %) of M* (``kink``),
**fail** above (or no limit in reach), **loud** when the fit raised. Extrapolation past the
limit (``kink``): the rod (:func:`rodlaw.rod.solve_forward`, the study's tolerances, the study's
bounded effort for a law that :func:`rodlaw.estimators.law_check` excludes) under a pure tip
moment :data:`EXTRAPOLATION_FACTOR` x M* (2 % past the lattice's limit, where the lattice has no
equilibrium): **pass** when it raises :class:`rodlaw.rod.MomentLimitError` (the law reports its
limit), **fail** when it returns a shape (it silently carries a load the lattice cannot),
**loud** for another clear error.

Rows (family ``nonlinear``):

* the knob sweep (noise 0): cases ``"<scene> (law vs curve)"`` and ``"kink (limit moment)"``;
* the stability map (:func:`map_tasks`): knob ``noise``, value the level in h, cases
  ``"map: <scene>, noise <level> h (law vs curve | limit moment)"``, the error the median over
  the seeds (the limit error only where every seed's law has a limit in reach: else none, the
  verdict fail, each seed's verdict in the note; a seed whose fit raised makes it loud); and
  per family one row of case :data:`EXTRAPOLATION_CASE` (knob
  ``extrapolation``): error ``|reported limit / M* - 1|`` where the rod reports it (pass),
  else ``status = "failed"`` with the verdict and the reason in the note.

:func:`chart` draws ``nonlinear.png`` (time against law error of the sweep, one series per
family, a panel per case) and :func:`summary_lines` the summary's tables.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import statistics
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .core import Task, Timing, measure, ok_rows, row, skipped
from .rod import Clock, join_notes, sci

__all__ = [
    "EXTRAPOLATION_CASE",
    "EXTRAPOLATION_FACTOR",
    "FAMILY",
    "KINK_SCENES",
    "LAW_LIMIT",
    "LIMIT_LIMIT",
    "MAP_NOISES",
    "METHODS",
    "QUICK_CELLS",
    "SCENES",
    "NonlinearEstimate",
    "NonlinearProblem",
    "chart",
    "estimate",
    "evaluate",
    "extrapolate",
    "extrapolation_verdict",
    "law_verdict",
    "map_tasks",
    "measured_shapes",
    "problem",
    "summary_lines",
    "sweep_map",
    "sweep_method",
    "tasks",
]

log = logging.getLogger("rodlaw.bench")

FAMILY = "nonlinear"
#: The built-in nonlinear scenes: (stiffening, softening: scored by the law error; kink: by
#: the limit).
SCENES = ("stiffening", "softening", "kink")
#: The scenes whose loads reach the lattice's limit moment (scored by it; softening's limit
#: lies beyond every load, so its laws are scored by the law error alone).
KINK_SCENES = ("kink",)
#: Cells of the quick variant's lattices (the full run: the scenes' own 30).
QUICK_CELLS = 12
#: The stated criteria: law_error_vs_curve (stiffening, softening), |limit / M* - 1| (kink).
LAW_LIMIT, LIMIT_LIMIT = 5e-3, 0.02
#: The extrapolation load: a pure tip moment this factor times the lattice's limit moment.
EXTRAPOLATION_FACTOR = 1.02
#: Method -> (knob, full values, quick values); None is the family's own choice ("CV").
METHODS: dict[str, tuple[str, tuple[Any, ...], tuple[Any, ...]]] = {
    "sinusoidal": ("n_terms", (None, 1, 2, 3), (None,)),
    "polynomial": ("degree", (None, 1, 3, 5), (None, 1)),
    "spline": ("n_knots", (None, 3, 5, 9), (None,)),
    "ridge": ("alpha", (None, 1e-6, 1e-3, 1.0), (None,)),
    "stiffness-field": ("alpha", (None, 1.0, 1e2), (None,)),
    "tensor": ("n_kappa", (None, 1, 2, 3), (None,)),
}
#: Families whose law varies along s (X = (kappa, s), given length and n_cells).
FIELD_METHODS = ("stiffness-field", "tensor")
#: The stability map's noise levels (h) and seeds: quick, full.
MAP_NOISES: dict[bool, tuple[float, ...]] = {True: (0.0, 1e-3), False: (0.0, 1e-4, 1e-3, 3e-3)}
MAP_SEEDS: dict[bool, tuple[int, ...]] = {True: (0,), False: (0, 1, 2)}
#: The case of the map's extrapolation rows.
EXTRAPOLATION_CASE = f"map: kink, pure tip moment {EXTRAPOLATION_FACTOR:g} M* (extrapolation)"

LAW_MEASURE = "law_error_vs_curve: RMS(law - curve) / moment range"
LIMIT_MEASURE = "|limit_moment / lattice limit - 1|"
EXTRAPOLATION_MEASURE = "|rod's reported limit / lattice limit - 1|"
LAW_REFERENCE = ("the lattice's interior section law traced by tip moments "
                 "(reference.section_law_curve), over the law's fitted curvature range")
LIMIT_REFERENCE = "reference.section_law_curve.limit_moment of the kink lattice"
EXTRAPOLATION_REFERENCE = (f"the kink lattice has no equilibrium under a pure tip moment "
                           f"{EXTRAPOLATION_FACTOR:g} x its limit moment")
_FAILURES = (RuntimeError, ValueError, ArithmeticError, np.linalg.LinAlgError)


# ----------------------------------------------------------------------------- the problem
@dataclass(frozen=True)
class NonlinearProblem:
    """A calibrated nonlinear scene: its exact centerlines, loads and ground-truth curve.

    Attributes
    ----------
    scene : str
        The built-in scene's name.
    cells : int
        Cells of the lattice (m).
    s : ndarray of shape (n,)
        Measured stations of every centerline (length units).
    calibration : tuple of ndarray of shape (n, 3)
        The noise-free centerline under each calibration load.
    loads : tuple of (ndarray, ndarray)
        Each calibration load's tip force and moment (global components).
    curve_kappa, curve_moment : ndarray
        The lattice's interior section law (1 / length, force x length).
    limit_moment : float or None
        Its limit moment M* (force x length) on a scene of :data:`KINK_SCENES`, whose loads
        reach it; None elsewhere (monotone up to the traced range, or, on ``softening``, a
        limit beyond every load, not scored).
    margin : int
        The curve's interior margin (cells left out at each end).
    length, spacing : float
    window : (float, float)
        The scene's fit window (:meth:`rodlaw.study.Scene.fit_window`, length units): the
        samples within ``[estimators] clamp_cells`` of the clamp and ``tip_cells`` of the tip
        (the boundary layers) are left out of the fits, as the study does.
    """

    scene: str
    cells: int
    s: NDArray[np.float64]
    calibration: tuple[NDArray[np.float64], ...]
    loads: tuple[tuple[NDArray[np.float64], NDArray[np.float64]], ...]
    curve_kappa: NDArray[np.float64]
    curve_moment: NDArray[np.float64]
    limit_moment: float | None
    margin: int
    length: float
    spacing: float
    window: tuple[float, float] = (0.0, float("inf"))


def _scene(name: str, cells: int | None) -> Any:
    from rodlaw.study import load_scene

    scene = load_scene(name)
    lattice = scene.lattice if cells is None else dataclasses.replace(scene.lattice,
                                                                      cells=int(cells))
    return dataclasses.replace(scene, lattice=lattice, measurement=dataclasses.replace(
        scene.measurement, noise=0.0))


@lru_cache(maxsize=4)
def problem(scene: str, cells: int | None = None) -> NonlinearProblem:
    """The calibrated scene (cached per ``scene`` and ``cells``).

    Parameters
    ----------
    scene : str
        ``"stiffening"``, ``"softening"`` or ``"kink"`` (:data:`SCENES`).
    cells : int, optional
        Cells of the lattice (default: the scene's, 30).

    Raises
    ------
    RuntimeError
        A lattice solve did not converge, the section-law trace failed, or the kink scene's
        lattice has no limit moment in the traced range.
    """
    from rodlaw.study.pipeline import calibrate

    if scene not in SCENES:
        raise ValueError(f"scene must be one of {', '.join(SCENES)}, got {scene!r}")
    sc = _scene(scene, cells)
    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        cal = calibrate(sc)
    curve = cal.reference.get("section_law_curve") or {}
    k = np.asarray(curve.get("kappa") or [], dtype=float)
    m = np.asarray(curve.get("moment") or [], dtype=float)
    if k.size < 2:
        raise RuntimeError(f"the {scene} lattice's section law could not be traced: "
                           f"{curve.get('note') or 'no curve'}")
    limit = curve.get("limit_moment")
    if scene in KINK_SCENES and limit is None:
        raise RuntimeError("the kink lattice has no limit moment in the traced range")
    arrays = [np.asarray(x.points, dtype=float) for x in cal.measured]
    loads = tuple((np.asarray(x.force, dtype=float), np.asarray(x.moment, dtype=float))
                  for x in cal.measured)
    s = np.asarray(cal.measured[0].s, dtype=float)
    for a in (s, k, m, *arrays, *(v for ld in loads for v in ld)):
        a.setflags(write=False)
    return NonlinearProblem(
        scene=scene, cells=int(sc.lattice.cells), s=s, calibration=tuple(arrays), loads=loads,
        curve_kappa=k, curve_moment=m,
        limit_moment=float(limit) if (limit is not None and scene in KINK_SCENES) else None,
        margin=int(curve.get("margin") or max(2, sc.lattice.cells // 5)),
        length=float(cal.length), spacing=float(sc.lattice.spacing),
        window=sc.fit_window())


def measured_shapes(p: NonlinearProblem, noise: float, seed: int = 0
                    ) -> list[NDArray[np.float64]]:
    """The calibration centerlines as measured, drawn as a scene's ``[measurement]`` draws.

    Parameters
    ----------
    p : NonlinearProblem
    noise : float >= 0
        Standard deviation per coordinate, in lattice spacings (the clamp stays exact).
    seed : int
        The ``[measurement] seed``: ``numpy.random.default_rng(seed)``, one draw per load in
        order.

    Returns
    -------
    list of ndarray of shape (n, 3)
        One per calibration load (stations ``p.s``).
    """
    if not (noise >= 0 and math.isfinite(noise)):
        raise ValueError(f"noise must be a finite number >= 0, got {noise!r}")
    rng = np.random.default_rng(seed)
    out = []
    for c in p.calibration:
        points = np.array(c)
        if noise > 0:
            points[1:] += rng.normal(0.0, noise * p.spacing, size=points[1:].shape)
        out.append(points)
    return out


# ----------------------------------------------------------------------------- the methods
@dataclass(frozen=True)
class NonlinearEstimate:
    """A fitted law and what the fit says of itself.

    Attributes
    ----------
    law : Law
        ``estimator.to_law()`` (for the forward rod).
    fitted_range : (float, float)
        The fit's curvature range (1 / length).
    stiffness_at_zero : float
        dQ/dkappa at 0 (force x length^2).
    excluded : tuple of str
        Why :func:`rodlaw.estimators.law_check` excludes the law (empty: it does not).
    chosen : str
        What the family chose (its size), without the rule.
    """

    law: Any
    fitted_range: tuple[float, float]
    stiffness_at_zero: float
    excluded: tuple[str, ...]
    chosen: str


def _options(method: str, knob: str, value: Any, p: NonlinearProblem) -> dict[str, Any]:
    opts: dict[str, Any] = {}
    if value is not None:
        opts[knob] = int(value) if knob in ("n_terms", "degree", "n_knots", "n_kappa") \
            else float(value)
    if method in FIELD_METHODS:
        opts.update(length=p.length, n_cells=p.cells)
    return opts


def estimate(method: str, p: NonlinearProblem, shapes: Sequence[NDArray[np.float64]],
             noise: float = 0.0, knob: str | None = None, value: Any = None
             ) -> NonlinearEstimate:
    """Invert the measured centerlines and fit one family (the timed estimation).

    Parameters
    ----------
    method : str
        A key of :data:`METHODS`.
    p : NonlinearProblem
    shapes : sequence of ndarray of shape (n, 3)
        :func:`measured_shapes`, one per calibration load.
    noise : float
        Their noise level (lattice spacings), given to the inverse.
    knob, value : optional
        The family's knob and its value (None: its own cross-validated choice).

    Raises
    ------
    ValueError, RuntimeError, ArithmeticError
        The inverse or the fit failed (a loud failure).
    """
    if method not in METHODS:
        raise ValueError(f"method {method!r}: choose from {', '.join(METHODS)}")
    from rodlaw.estimators import fit_named, law_check
    from rodlaw.rod import invert_shape
    from rodlaw.study.pipeline import INVERSE_METHOD, trim_samples

    samples = [trim_samples(invert_shape(pts, force=f, moment=m, s=p.s,
                                           method=INVERSE_METHOD,
                                           noise=noise * p.spacing if noise > 0 else None
                                          ).planar, p.window)
               for pts, (f, m) in zip(shapes, p.loads, strict=True)]
    rep = fit_named(method, samples, odd=True, **_options(method, knob or "", value, p))
    info = rep.info()
    law = rep.estimator.to_law()
    excluded, _ = law_check(law, rep, samples)
    lo, hi = info["fitted_range"]
    return NonlinearEstimate(law=law, fitted_range=(float(lo), float(hi)),
                             stiffness_at_zero=float(info["stiffness_at_zero"]),
                             excluded=tuple(excluded),
                             chosen=str(info["chosen"]).split(" by ")[0][:160])


def evaluate(p: NonlinearProblem, est: NonlinearEstimate) -> dict[str, Any]:
    """The law's errors against the lattice's curve
    (:func:`rodlaw.study.section_law.against_curve`).

    Returns
    -------
    dict
        ``law_error`` (``law_error_vs_curve``), ``limit_moment`` (force x length or None),
        ``limit_error`` (``|limit_moment / M* - 1|``; None without a lattice limit or a law
        limit) and ``verdict`` (:func:`law_verdict`).
    """
    from rodlaw.study.section_law import against_curve

    ev = against_curve(est.law, est.fitted_range, p.curve_kappa, p.curve_moment,
                       cells=p.cells, spacing=p.spacing, margin=p.margin)
    lm = ev["limit_moment"]
    limit_error = (abs(lm / p.limit_moment - 1.0)
                   if (lm is not None and p.limit_moment is not None) else None)
    out = {"law_error": ev["law_error_vs_curve"], "limit_moment": lm,
           "limit_error": limit_error}
    out["verdict"] = law_verdict(p.scene, out["law_error"], limit_error)
    return out


def law_verdict(scene: str, law_error: float | None, limit_error: float | None,
                raised: bool = False) -> str:
    """The law's verdict (module notes): ``pass``, ``fail`` or ``loud`` (the fit raised).

    ``stiffening``, ``softening``: pass when ``law_error`` <= :data:`LAW_LIMIT`; ``kink``: pass when
    ``limit_error`` <= :data:`LIMIT_LIMIT` (None: no limit in reach, fail).
    """
    if raised:
        return "loud"
    err = limit_error if scene == "kink" else law_error
    bound = LIMIT_LIMIT if scene == "kink" else LAW_LIMIT
    return "pass" if (err is not None and math.isfinite(err) and err <= bound) else "fail"


def extrapolation_verdict(outcome: str) -> str:
    """``"limit"`` (MomentLimitError) -> pass, ``"shape"`` -> fail, anything else -> loud."""
    return {"limit": "pass", "shape": "fail"}.get(outcome, "loud")


def extrapolate(p: NonlinearProblem, est: NonlinearEstimate) -> dict[str, Any]:
    """The rod with the law under a pure tip moment :data:`EXTRAPOLATION_FACTOR` x M*.

    The study's forward effort (``rtol``/``atol`` of :mod:`rodlaw.study.pipeline`; its
    bounded effort for a law that :func:`rodlaw.estimators.law_check` excludes).

    Returns
    -------
    dict
        ``outcome`` (``"limit"``: :class:`rodlaw.rod.MomentLimitError`; ``"shape"``: a
        solution was returned; ``"error"``: another failure), ``verdict``
        (:func:`extrapolation_verdict`), ``reported_limit`` (the rod's limit moment, force x
        length, or None), ``error`` (``|reported / M* - 1|`` or None) and ``detail``.

    Raises
    ------
    ValueError
        The problem has no limit moment (not the kink scene).
    """
    from rodlaw.rod import LinearLaw, MomentLimitError, Rod, solve_forward
    from rodlaw.study.pipeline import (
        EXCLUDED_ATOL,
        EXCLUDED_MAX_STEPS,
        EXCLUDED_METHOD,
        EXCLUDED_RTOL,
        ROD_ATOL,
        ROD_RTOL,
    )

    if p.limit_moment is None:
        raise ValueError(f"the {p.scene} lattice has no limit moment to extrapolate past")
    gj = est.stiffness_at_zero if (math.isfinite(est.stiffness_at_zero)
                                   and est.stiffness_at_zero > 0) else 1.0
    rod = Rod(length=p.length, bending=(est.law, est.law), torsion=LinearLaw(gj))
    effort: dict[str, Any] = (
        {"method": EXCLUDED_METHOD, "rtol": EXCLUDED_RTOL, "atol": EXCLUDED_ATOL,
         "max_steps": EXCLUDED_MAX_STEPS} if est.excluded else {"rtol": ROD_RTOL,
                                                                "atol": ROD_ATOL})
    demand = EXTRAPOLATION_FACTOR * p.limit_moment
    out: dict[str, Any] = {"reported_limit": None, "error": None}
    try:
        sol = solve_forward(rod, force=(0.0, 0.0, 0.0), moment=(0.0, 0.0, demand),
                            stations=p.s, **effort)
    except MomentLimitError as exc:
        lim = abs(float(exc.limit_moment))
        out.update(outcome="limit", reported_limit=lim, error=abs(lim / p.limit_moment - 1.0),
                   detail=f"the rod reports the law's limit moment {lim:.4g} exceeded "
                          f"({lim / p.limit_moment:.4f} M*)")
    except _FAILURES as exc:
        out.update(outcome="error", detail=f"the rod failed otherwise: {_why(exc)}")
    else:
        tip = float(np.linalg.norm(np.asarray(sol.tip_position, float)))
        out.update(outcome="shape", detail=(
            f"the rod returned a shape (stable {sol.stable}, model {sol.model}, |tip| "
            f"{tip:.3g}): its law carries {EXTRAPOLATION_FACTOR:g} M*, which the lattice "
            "cannot"))
    if est.excluded:
        out["detail"] += " (bounded effort: the law check excludes the law)"
    out["verdict"] = extrapolation_verdict(out["outcome"])
    return out


def _why(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}"[:300]


def _level(noise: float) -> str:
    return "0" if noise == 0 else sci(noise)


def _warned(caught: Sequence[warnings.WarningMessage]) -> list[str]:
    return list(dict.fromkeys(f"{w.category.__name__}: {w.message}"[:160] for w in caught))


def _label(value: Any) -> str:
    return "CV" if value is None else f"{value:g}" if isinstance(value, float) else str(value)


# ----------------------------------------------------------------------------- the knob sweep
def _error_rows(p: NonlinearProblem, method: str, timing: Timing | None, ev: dict[str, Any],
                note: str, case_prefix: str, **common: Any) -> list[dict[str, Any]]:
    """The law-vs-curve row and, on kink, the limit-moment row of one estimate."""
    law = {"error_measure": LAW_MEASURE, "reference": LAW_REFERENCE, "note": note}
    if ev.get("law_error") is None:
        law["status"] = "failed"
    else:
        law["error"] = float(ev["law_error"])
    out = [row(FAMILY, method, f"{case_prefix} (law vs curve)", timing=timing, **common,
               **law)]
    if p.limit_moment is not None:
        lim: dict[str, Any] = {"error_measure": LIMIT_MEASURE, "reference": LIMIT_REFERENCE,
                               "note": note}
        if ev.get("limit_error") is None:
            lim["status"] = "failed"
        else:
            lim["error"] = float(ev["limit_error"])
        out.append(row(FAMILY, method, f"{case_prefix} (limit moment)", timing=timing,
                       **common, **lim))
    return out


def _failed_rows(p: NonlinearProblem, method: str, case_prefix: str, note: str,
                 **common: Any) -> list[dict[str, Any]]:
    cases = ["(law vs curve)"] + (["(limit moment)"] if p.limit_moment is not None else [])
    return [row(FAMILY, method, f"{case_prefix} {c}", status="failed", note=note, **common)
            for c in cases]


def _law_text(p: NonlinearProblem, ev: Mapping[str, Any]) -> str:
    parts = [f"law_error_vs_curve {_fmt(ev.get('law_error'))}"]
    if p.limit_moment is not None:
        lm = ev.get("limit_moment")
        parts.append("no limit moment in reach (the kink is not represented)" if lm is None
                     else f"limit moment {lm:.4g} ({lm / p.limit_moment:.4f} M*)")
    return ", ".join(parts)


def _fmt(x: Any) -> str:
    return "-" if x is None else f"{float(x):.3g}"


def _point(method: str, knob: str, value: Any, p: NonlinearProblem, repeats: int,
           budget_s: float, extrapolation: bool) -> list[dict[str, Any]]:
    common = {"knob": knob, "value": _label(value)}
    shapes = measured_shapes(p, 0.0)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            timing = measure(lambda: estimate(method, p, shapes, 0.0, knob, value),
                             repeats=repeats, budget_s=budget_s)
        except _FAILURES as exc:
            return _failed_rows(p, method, p.scene, f"verdict: loud; the fit failed: "
                                                    f"{_why(exc)}", **common)
        est: NonlinearEstimate = timing.result
        ev = evaluate(p, est)
        ext = extrapolate(p, est) if (extrapolation and p.limit_moment is not None) else None
    verdicts = f"verdict: {ev['verdict']}" + (
        f"; extrapolation past the limit: {ext['verdict']}" if ext else "")
    note = join_notes(verdicts, f"chosen: {est.chosen}", _law_text(p, ev),
                      ext["detail"] if ext else "",
                      ("law check excludes it: " + "; ".join(est.excluded))[:200]
                      if est.excluded else "",
                      "time: inverse + fit from the measured centerlines", *_warned(caught))
    return _error_rows(p, method, timing, ev, note, p.scene, **common)


def sweep_method(budget_s: float, *, method: str, knob: str, values: Sequence[Any],
                 scenes: Sequence[str] = SCENES, repeats: int = 5, cells: int | None = None,
                 extrapolation: bool = True) -> list[dict[str, Any]]:
    """One family at each value of its knob on each scene, noise 0.

    Parameters
    ----------
    budget_s : float
        Wall-time budget (s), shared among the points still to run; points that would start
        after it is spent give skipped rows.
    method : str
        A key of :data:`METHODS`.
    knob : str
        Its knob (:data:`METHODS`).
    values : sequence
        The knob's values (None: the family's own choice, labelled ``"CV"``).
    scenes : sequence of str
        Scenes of :data:`SCENES`.
    repeats : int
        Timed estimations per point (after a warm-up).
    cells : int, optional
        Cells of the lattices (default the scenes' 30).
    extrapolation : bool
        On kink, also predict the pure tip moment past the limit (its verdict in the note;
        not timed).
    """
    from threadpoolctl import threadpool_limits  # a dependency of scikit-learn

    clock = Clock(budget_s)
    probs = [problem(sc, cells) for sc in scenes]  # the solves are not part of any share
    points = [(p, v) for p in probs for v in values]
    rows: list[dict[str, Any]] = []
    with threadpool_limits(limits=1, user_api="blas"):
        for i, (p, value) in enumerate(points):
            if clock.left() <= 0:
                note = clock.spent_note(f"{knob}={_label(value)} on {p.scene}")
                rows += [skipped(FAMILY, method, f"{p.scene} {c}", note, knob=knob,
                                 value=_label(value))
                         for c in ["(law vs curve)"]
                         + (["(limit moment)"] if p.limit_moment is not None else [])]
                continue
            rows += _point(method, knob, value, p, repeats, clock.share(len(points) - i),
                           extrapolation)
    return rows


def tasks(quick: bool) -> list[Task]:
    """The knob sweeps (one task per family) and the stability map (:func:`map_tasks`).

    Parameters
    ----------
    quick : bool
        :data:`QUICK_CELLS` cells, each family's own choice only (polynomial also degree 1),
        1 repeat, the extrapolation in the map only; else the scenes' 30 cells, the full
        knob grids of :data:`METHODS`, 5 repeats, the extrapolation verdict of every point.
    """
    cells = QUICK_CELLS if quick else None
    out = [Task(FAMILY, f"{method} {knob} sweep", sweep_method,
                {"method": method, "knob": knob, "values": short if quick else full,
                 "repeats": 1 if quick else 5, "cells": cells, "extrapolation": not quick},
                budget_s=15.0 if quick else 240.0)
           for method, (knob, full, short) in METHODS.items()]
    return out + map_tasks(quick)


# ----------------------------------------------------------------------------- the stability map
def _map_point(method: str, p: NonlinearProblem, noise: float, seeds: Sequence[int],
               extrapolation: bool) -> list[dict[str, Any]]:
    from .stability import run_seeds

    seeds = list(seeds) if noise > 0 else list(seeds[:1])
    data = {seed: measured_shapes(p, noise, seed) for seed in seeds}  # not timed
    evs: dict[int, dict[str, Any]] = {}
    ests: dict[int, NonlinearEstimate] = {}

    def run(seed: int) -> NonlinearEstimate:
        return estimate(method, p, data[seed], noise)

    def judge(seed: int, est: NonlinearEstimate) -> None:
        ests[seed], evs[seed] = est, evaluate(p, est)

    timing, raised, caught = run_seeds(seeds, run, judge)
    common = {"knob": "noise", "value": _level(noise)}
    prefix = f"map: {p.scene}, noise {_level(noise)} h"
    if not evs:
        note = join_notes("verdict: loud; the fit raised",
                          *[f"seed {s}: {why}" for s, why in raised.items()])
        return _failed_rows(p, method, prefix, note, **common)

    def median(key: str) -> float | None:
        vals = [ev[key] for ev in evs.values() if ev[key] is not None]
        return statistics.median(vals) if len(vals) == len(evs) else None

    ev = {"law_error": median("law_error"), "limit_error": median("limit_error"),
          "limit_moment": median("limit_moment")}
    verdict = law_verdict(p.scene, ev["law_error"], ev["limit_error"], raised=bool(raised))
    per_seed = [f"seed {s}: {evs[s]['verdict']}" for s in evs] if len(seeds) > 1 else []
    note = join_notes(f"verdict: {verdict}", f"median of {len(seeds)} seeds"
                      if len(seeds) > 1 else "", _law_text(p, ev), ", ".join(per_seed),
                      *[f"seed {s} raised: {why}" for s, why in raised.items()],
                      "chosen: " + ", ".join(dict.fromkeys(e.chosen for e in ests.values())),
                      *_warned(caught))
    rows = _error_rows(p, method, timing, ev, note, prefix, **common)
    if extrapolation and p.limit_moment is not None and noise == 0:
        rows.append(_extrapolation_row(method, p, ests[seeds[0]], timing))
    return rows


def _extrapolation_row(method: str, p: NonlinearProblem, est: NonlinearEstimate,
                       timing: Timing | None) -> dict[str, Any]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ext = extrapolate(p, est)
    note = join_notes(f"verdict: {ext['verdict']}", ext["detail"], f"chosen: {est.chosen}",
                      "time: the estimation (inverse + fit), not the prediction",
                      *_warned(caught))
    cols: dict[str, Any] = {"error_measure": EXTRAPOLATION_MEASURE,
                            "reference": EXTRAPOLATION_REFERENCE, "note": note}
    if ext["verdict"] == "pass":
        cols["error"] = float(ext["error"])
    else:
        cols["status"] = "failed"
    return row(FAMILY, method, EXTRAPOLATION_CASE, timing=timing, knob="extrapolation",
               value=f"{EXTRAPOLATION_FACTOR:g} M*", **cols)


def sweep_map(budget_s: float, *, method: str, noises: Sequence[float], seeds: Sequence[int],
              scenes: Sequence[str] = SCENES, cells: int | None = None,
              extrapolation: bool = True) -> list[dict[str, Any]]:
    """The stability map's rows of one family: each scene at each noise level.

    Parameters
    ----------
    budget_s : float
        Wall-time budget (s); points that would start after it is spent are skipped.
    method : str
        A key of :data:`METHODS` (at its own cross-validated choice).
    noises : sequence of float
        Noise levels (lattice spacings).
    seeds : sequence of int
        Noise seeds (noise 0 uses the first); errors are medians over them.
    scenes : sequence of str
    cells : int, optional
        Cells of the lattices (default the scenes' 30).
    extrapolation : bool
        Add the row of the pure tip moment past the kink's limit (noise 0).
    """
    from threadpoolctl import threadpool_limits

    clock = Clock(budget_s)
    probs = [problem(sc, cells) for sc in scenes]
    rows: list[dict[str, Any]] = []
    with threadpool_limits(limits=1, user_api="blas"):
        for p in probs:
            for noise in noises:
                if clock.left() <= 0:
                    note = clock.spent_note(f"{p.scene} at noise {_level(noise)} h")
                    rows.append(skipped(FAMILY, method, f"map: {p.scene}, noise "
                                        f"{_level(noise)} h", note, knob="noise",
                                        value=_level(noise)))
                    continue
                rows += _map_point(method, p, noise, seeds, extrapolation)
    return rows


def map_tasks(quick: bool) -> list[Task]:
    """The stability map's tasks: one per family.

    Parameters
    ----------
    quick : bool
        :data:`QUICK_CELLS` cells, noise 0 and 1e-3 h, one seed; else the scenes' 30 cells,
        noise 0, 1e-4, 1e-3, 3e-3 h (:data:`MAP_NOISES`), three seeds.
    """
    return [Task(FAMILY, f"{m} stability map", sweep_map,
                 {"method": m, "noises": MAP_NOISES[quick], "seeds": MAP_SEEDS[quick],
                  "cells": QUICK_CELLS if quick else None},
                 budget_s=20.0 if quick else 300.0) for m in METHODS]


# ----------------------------------------------------------------------------- outputs
def _is_map(r: Mapping[str, Any]) -> bool:
    return str(r.get("case") or "").startswith("map: ")


def _verdict(r: Mapping[str, Any] | None) -> str:
    note = str((r or {}).get("note") or "")
    if note.startswith("verdict: "):
        return note[len("verdict: "):].split(";")[0].strip()
    return "" if r is None else str(r.get("status") or "")


def chart(rows: Sequence[Mapping[str, Any]], path: str | Path) -> Path:
    """``nonlinear.png``: time against error of the knob sweep, one series per family.

    One panel per case (``stiffening``/``softening``/``kink`` law vs curve, ``kink`` limit
    moment), log-log, the knob value at each point, the Pareto front marked
    (:func:`rodlaw.viz.speed_accuracy_chart`); the map's rows are left out (they are in the
    summary).
    """
    from rodlaw.viz import speed_accuracy_chart

    measured = [r for r in ok_rows(rows) if not _is_map(r) and r.get("error") is not None
                and math.isfinite(float(r["error"])) and float(r["error"]) > 0]
    fig = speed_accuracy_chart(
        measured, error_key="error", time_key=("seconds_median", "seconds_min", "seconds_max"),
        label_key="method", group_key="case", annotate_key="value", path=path,
        title="rodlaw bench: nonlinear (stiffening, kink)",
        ylabel="law_error_vs_curve; |limit / M* - 1|")
    fig.clear()
    return Path(path)


def summary_lines(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """The summary's tables: the sweep (time, errors, verdicts) and the stability map."""
    sweep = [r for r in rows if not _is_map(r) and r.get("value") is not None]
    lines: list[str] = []
    keys = list(dict.fromkeys((str(r["method"]), str(r.get("knob")), str(r.get("value")))
                              for r in sweep))
    if keys:
        lines += ["Knob sweep, noise 0 (time: inverse + fit, median [min-max, n]; verdicts: "
                  f"stiffening and softening law error <= {LAW_LIMIT:.1%}, kink limit within "
                  f"{LIMIT_LIMIT:.0%}; extrapolation past the limit: pass = the rod reports "
                  "the law's limit):", "",
                  "| family | knob | stiffening: time | law error | verdict | softening: time "
                  "| law error | verdict | kink: time | law error | limit error | verdict |",
                  "|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for method, knob, value in keys:
            here = {str(r["case"]): r for r in sweep
                    if (str(r["method"]), str(r.get("knob")), str(r.get("value")))
                    == (method, knob, value)}
            st, so, kl, km = (here.get(c) for c in (
                "stiffening (law vs curve)", "softening (law vs curve)", "kink (law vs curve)",
                "kink (limit moment)"))
            lines.append(f"| {method} | {knob}={value} | {_time(st)} | {_err(st)} | "
                         f"{_verdict(st)} | {_time(so)} | {_err(so)} | {_verdict(so)} | "
                         f"{_time(kl)} | {_err(kl)} | {_err(km)} | {_verdict(km)} |")
        lines.append("")
    grid = [r for r in rows if _is_map(r) and r.get("knob") == "noise"]
    if grid:
        levels = list(dict.fromkeys(str(r["value"]) for r in grid))
        scenes = [s for s in SCENES if any(str(r["case"]).startswith(f"map: {s},")
                                           for r in grid)]
        head = [f"{s} {lv}" for s in scenes for lv in levels]
        lines += ["Stability map (verdict and error per scene and noise level in h: "
                  "stiffening and softening law_error_vs_curve, kink |limit / M* - 1|; "
                  "extrapolation: a "
                  f"pure tip moment {EXTRAPOLATION_FACTOR:g} M*):", "",
                  "| family | " + " | ".join(head) + " | extrapolation |",
                  "|---|" + "---|" * (len(head) + 1)]
        for method in dict.fromkeys(str(r["method"]) for r in grid):
            cells = []
            for s in scenes:
                what = "(limit moment)" if s == "kink" else "(law vs curve)"
                for lv in levels:
                    r = next((x for x in grid if x["method"] == method and x["value"] == lv
                              and str(x["case"]).startswith(f"map: {s},")
                              and str(x["case"]).endswith(what)), None)
                    cells.append(f"{_verdict(r)} {_err(r)}".strip() if r else "")
            ext = next((x for x in rows if x["method"] == method
                        and x.get("case") == EXTRAPOLATION_CASE), None)
            cells.append(_verdict(ext) if ext else "")
            lines.append(f"| {method} | " + " | ".join(cells) + " |")
        lines.append("")
    return lines


def _time(r: Mapping[str, Any] | None) -> str:
    if r is None or not isinstance(r.get("seconds_median"), float | int):
        return ""
    return (f"{r['seconds_median']:.3g} s [{r['seconds_min']:.3g}-{r['seconds_max']:.3g}, "
            f"n={r['repeats']}]")


def _err(r: Mapping[str, Any] | None) -> str:
    if r is None:
        return ""
    e = r.get("error")
    return "-" if e is None or (isinstance(e, float) and math.isnan(e)) else f"{float(e):.3g}"
