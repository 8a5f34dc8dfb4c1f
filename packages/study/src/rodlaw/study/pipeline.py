"""The validation study: lattice -> measured shapes -> law samples -> laws -> predictions.

:func:`run_study` runs a :class:`~rodlaw.study.scene.Scene` end to end (the paper's study,
DESIGN.md, seed paper sections 3-4):

1. solve the lattice under each calibration load (:func:`rodlaw.lattice.solve_static`);
2. measure its centerline (stations ``s_i = i h``, or every k-th of them with ``[measurement]
   stations``: :meth:`~rodlaw.study.scene.Scene.station_index`), optionally the section
   frames, with the scene's Gaussian noise on each coordinate (seeded; the clamp station is
   exact);
3. invert each measured shape with its known tip loads into moment-curvature samples
   (:func:`rodlaw.rod.invert_shape`);
4. fit every selected estimator on the samples of all calibration loads (cross-validation
   grouped by load case, or in blocks along s for a single load; the one-standard-error rule);
5. for each validation load, solve the lattice, predict its shape with the forward rod model
   and each estimated law (:func:`rodlaw.rod.solve_forward`: planar when the scene is), and
   compare the centerlines at the lattice stations, ``e_i = |c_i - r(s_i)| / L``; the best a
   uniform (linear) law can do is found by a 1-D minimization of the same error over EI;
6. compare the inverse's curvature and moment samples with the lattice's own section-frame
   curvature and section resultants (the ground truth the paper could not show);
7. select one estimator (``metrics["selected"]``, :func:`rodlaw.estimators.select`) among
   the candidates that are not excluded (a failed fit or validation prediction, a stiffness at
   zero <= 0, a law not monotone on its fitted range unless the samples show the kink); each
   candidate says why it was excluded. With three or more calibration loads
   (``MIN_SHAPE_LOADS``) by predicted shape (rule ``"loo-shape-1se"``): each estimator is
   refitted on all loads but one and predicts the held-out calibration centerline with the
   forward rod; the fewest effective parameters within one standard error of the smallest
   mean error wins. With fewer loads by the default rule (``"smallest-cv"``: the smallest
   cross-validation error), which ``selected.by`` names.

Failures are loud, never a silent wrong answer. A calibration shape whose centerline stretches
by more than :data:`MAX_CENTERLINE_STRETCH` of L (the inextensible rod cannot represent it), or
that the inverse cannot invert, raises :class:`CalibrationShapeError`. A validation load whose
lattice equilibrium is unstable (``stable is False``; None, not assessed, is recorded) or
stretched that much is a failed validation: no prediction is compared with it and no
centerline error is reported (null). A rod prediction without a stable equilibrium is a
failed prediction. The study then fails (``converged`` False, ``metrics["failures"]`` says
why), and its outputs are still written; so it does when no estimator is left to select.

The steps are functions over frozen dataclasses: :func:`calibrate` (steps 1-3,
:class:`Calibration`), :func:`fit` (4, :class:`Fits`), :func:`validate` (5, :class:`Validation`),
:func:`ground_truth` (6, :class:`GroundTruth`), and :func:`to_metrics` (the metrics, with the
selection of step 7); :func:`compute_study` runs them all into a :class:`Study` without writing.

Every step is timed (:class:`Timer`). The results go to a folder that is built beside its
final place and renamed into it only when complete (:func:`rodlaw.study.report.write_outputs`).

Heavy modules (scikit-learn, matplotlib, pyvista, meshio) are imported inside the functions
that need them.
"""

from __future__ import annotations

import logging
import math
import os
import time
import warnings
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rodlaw.viz import centerline_error

from .scene import LoadSpec, Scene, SceneError, load_scene

__all__ = ["EXCLUDED_ATOL", "EXCLUDED_MAX_STEPS", "EXCLUDED_METHOD", "EXCLUDED_RTOL",
           "LOO_MIN_CURVATURE_FRACTION", "MAX_CENTERLINE_STRETCH", "OUTPUT_ERROR",
           "OUTPUT_ERROR_FIELD", "PER_AXIS", "ROD_ATOL", "ROD_RTOL", "TWIST_RATE_SPAN",
           "Calibration", "CalibrationShapeError",
           "Fits", "GroundTruth", "Measured", "Study",
           "StudyConvergenceError", "StudyResult", "Timer", "Validation", "calibrate",
           "compute_study", "fit", "ground_truth", "run_study", "select_estimator",
           "to_metrics", "trim_samples", "validate"]

log = logging.getLogger("rodlaw.study")

#: The law checks' thresholds (:func:`rodlaw.estimators.law_check`), re-exported lazily
#: (importing rodlaw.study does not import rodlaw.estimators).
_SERVICE_CONSTANTS = ("KINK_MIN_SPAN", "KINK_MOMENT_TOL", "MIN_RELATIVE_STIFFNESS")
__all__ += _SERVICE_CONSTANTS


def __getattr__(name: str) -> Any:
    if name in _SERVICE_CONSTANTS:
        from rodlaw.estimators import service

        return getattr(service, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

#: Integrator tolerances of the forward rod solves of the validation (the centerline errors
#: measured are ~1e-4 L and larger; the integrator's are below 1e-8 L).
ROD_RTOL, ROD_ATOL = 1e-8, 1e-10
#: The bounded effort of the prediction of a law that the law check excludes from the selection
#: anyway (:func:`rodlaw.estimators.law_check`: not monotone, EI(0) <= 0): the shooting only,
#: at looser tolerances. Such a law's forward solve tends to fail slowly (the integrator working
#: near a vanishing stiffness, ~15 s a load at the tolerances above; the collocation's load
#: continuation of a non-monotone law ~2 s a load); bounded, a non-monotone law fails at once
#: (the shooting needs an invertible law) and the integrator gives up sooner: at most
#: ``EXCLUDED_MAX_STEPS`` steps per output interval (a law whose curvature runs away spent
#: 0.25 s a load on the default 20000; a shape that needs more than 2000 winds about 60 turns).
#: Its row says that it failed, and that the effort was bounded and why (``effort``).
EXCLUDED_METHOD, EXCLUDED_RTOL, EXCLUDED_ATOL = "shooting", 1e-6, 1e-8
EXCLUDED_MAX_STEPS = 2000
#: The name of the output-error law among the selection's candidates (``selected.estimator``
#: may be it; its validation is ``metrics["output_error"]["validation"]``).
OUTPUT_ERROR = "output-error"
#: The name of the per-cell output-error fit among the candidates (``[estimators]
#: output_error_field``; its entry is ``metrics["output_error_field"]``).
OUTPUT_ERROR_FIELD = "output-error-field"
#: The candidate of a 3-D scene with one law per axis, each axis's family chosen by its own
#: cross-validation (:func:`rodlaw.estimators.shared_cv_scores` on that axis's samples, the
#: one-standard-error rule); a candidate like the families, where the axes choose different
#: ones (``metrics["per_axis"]`` says what each axis chose, and why).
PER_AXIS = "per-axis"
#: The selection by leave-one-load-out shape error needs every fitted bending law calibrated
#: without each load in turn: the other loads' largest |curvature| about each fitted axis must
#: reach this fraction of all the loads' (else the selection keeps the default rule and
#: ``selected.rule_note`` names the load that alone calibrates that axis).
LOO_MIN_CURVATURE_FRACTION = 0.01
#: The spread of twist rates (``ptp / max`` of |twist rate| over the twist samples) from
#: which the twist gets a law of each family (3-D, frames); below it, a linear GJ.
TWIST_RATE_SPAN = 0.5
#: ``reference.section_law_curve`` is traced up to this factor times the largest clamp
#: moment a calibration or validation load asks (or to the lattice's first limit point).
SECTION_CURVE_MARGIN = 1.25
#: Relative tolerance of the 1-D search for the best uniform EI.
UNIFORM_XTOL = 1e-6
#: Curvature method of the inverse.
INVERSE_METHOD = "tikhonov"

_AXIS_INDEX = {"bend1": 0, "bend2": 1, "twist": 2}
_PLANE_AXIS = {"xy": "bend2", "xz": "bend1"}


#: Largest relative change of a lattice centerline's length, ``|arc length / L - 1|``, that the
#: inextensible rod model is taken to represent (the paper's case 1: 0.04%). A calibration shape
#: beyond it is refused (:class:`CalibrationShapeError`); a validation load beyond it is a
#: failed validation.
MAX_CENTERLINE_STRETCH = 0.01


class StudyConvergenceError(RuntimeError):
    """The study failed for physical reasons: a lattice solve did not reach equilibrium, or a
    calibration shape cannot be used (nothing is written; ``rodlaw study`` exits 2)."""


class CalibrationShapeError(StudyConvergenceError):
    """A calibration shape the lattice solved but the study cannot use: it lies outside the rod
    model's assumptions (its centerline stretches more than :data:`MAX_CENTERLINE_STRETCH`), or
    the inverse cannot invert it (e.g. the measurement noise is too large)."""


Progress = Callable[[str], None]


@dataclass
class StudyResult:
    """What :func:`run_study` produced.

    Attributes
    ----------
    metrics : dict
        The content of ``metrics.json`` (DESIGN.md schema).
    out : Path
        The output folder (complete).
    scene : Scene
        The scene as run.
    converged : bool
        False when the study failed (``metrics["failures"]`` says why): a validation load whose
        lattice reference is unstable or stretched beyond the rod model, a uniform-law or
        output-error prediction that failed, or no estimator left to select. A failed
        prediction of an estimator that is not selected is recorded, not a failure.
    files : list of str
        Names of the files written into ``out``.
    calibration, validation : list of Equilibrium
        The lattice solutions.
    estimators : dict of str to dict of str to estimator
        Per estimator name, the fitted estimator of each bending axis (``"bend1"``,
        ``"bend2"``).
    predictions : dict of str to list of RodSolution or None
        Per estimator name, the prediction of each validation load (None where it failed).
    study : Study
        Every step's result (:class:`Study`).
    """

    metrics: dict[str, Any]
    out: Path
    scene: Scene
    converged: bool
    files: list[str] = field(default_factory=list)
    calibration: list[Any] = field(default_factory=list, repr=False)
    validation: list[Any] = field(default_factory=list, repr=False)
    estimators: dict[str, dict[str, Any]] = field(default_factory=dict, repr=False)
    predictions: dict[str, list[Any]] = field(default_factory=dict, repr=False)
    study: Any = field(default=None, repr=False)


# ----------------------------------------------------------------------------- helpers
class Timer:
    """Wall time per step (seconds), accumulated: ``with timer("fit"): ...``."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}

    @contextmanager
    def __call__(self, step: str) -> Iterator[None]:
        start = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[step] = self.seconds.get(step, 0.0) + time.perf_counter() - start


def _versions() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    out = {}
    for dist in ("rodlaw-study", "rodlaw-lattice", "rodlaw-rod", "rodlaw-estimators",
                 "rodlaw-viz", "rodlaw-core"):
        try:
            out[dist] = version(dist)
        except PackageNotFoundError:  # pragma: no cover - a source tree
            out[dist] = "unknown"
    return out


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if np.size(x) else float("nan")


def _describe_load(kind: str, i: int, load: LoadSpec) -> str:
    return (f"{kind} load {i + 1} (force {list(load.force)}, moment {list(load.moment)}, "
            f"{'follower' if load.follower else 'dead'})")


def _solve_lattice(lattice: Any, load: LoadSpec, what: str) -> Any:
    from rodlaw.lattice import solve_static

    eq = solve_static(lattice, load.tip_load(), raise_on_failure=False)
    if not eq.converged:
        raise StudyConvergenceError(
            f"the lattice under {what} did not converge (load factor {eq.load_factor:.3g}, "
            f"residual {eq.residual:.3g}, reason: {eq.info.get('reason', 'unknown')}); try a "
            "smaller load or more cells")
    return eq


def _solve_validation_lattice(lattice: Any, load: LoadSpec, what: str) -> Any:
    """A validation load's lattice: load-controlled Newton, else the arc-length method; an
    arc-length path that stops at a limit point below the full load is returned unconverged
    (the load lies beyond the lattice's limit load: :func:`_lattice_limit`, reported as
    ``validation[i].beyond_limit``, not as a failure)."""
    from rodlaw.lattice import solve_static

    eq = solve_static(lattice, load.tip_load(), raise_on_failure=False)
    if eq.converged:
        return eq
    arc = solve_static(lattice, load.tip_load(), method="arc-length", raise_on_failure=False)
    if arc.converged or _lattice_limit(arc) is not None:
        return arc
    return _solve_lattice(lattice, load, what)  # raises, with Newton's reason


def _lattice_limit(eq: Any) -> dict[str, Any] | None:
    """The lattice's limit load where its arc-length path turned back before the full load
    (None: converged, or failed otherwise): the limit points passed (load factors), the
    largest load factor reached and the tip wrench there."""
    points = [float(v) for v in (eq.info.get("limit_points") or [])]
    if eq.converged or not points:
        return None
    top = float(eq.info.get("max_load_factor", max(points)))
    return {"limit_load_factors": points, "max_load_factor": top,
            "note": f"the lattice's load path turns back at {top:.4g} of this load (a limit "
                    "point): no equilibrium under the full load"}


def _centerline_stretch(eq: Any) -> float:
    """``arc length / L - 1`` of the lattice's centerline (the polyline of the layer means)."""
    value = getattr(eq, "centerline_stretch", None)  # rodlaw.lattice's own, where it has one
    if isinstance(value, int | float) and not isinstance(value, bool):
        return float(value)
    s, c = eq.centerline()
    arc = float(np.sum(np.linalg.norm(np.diff(np.asarray(c, dtype=float), axis=0), axis=1)))
    return arc / float(np.asarray(s, dtype=float)[-1]) - 1.0


def _stretch_text(stretch: float) -> str:
    return (f"the lattice's centerline {'stretches' if stretch > 0 else 'shortens'} by "
            f"{100 * abs(stretch):.3g}% of L, more than the {100 * MAX_CENTERLINE_STRETCH:g}% "
            "the inextensible rod model can represent")


def _reference_failure(eq: Any) -> str | None:
    """Why a validation lattice cannot be compared with a rod prediction (None: it can)."""
    why = []
    if eq.stable is False:
        why.append("the lattice's equilibrium under this load is unstable (e.g. past "
                   "buckling): the rod's stable prediction would be compared with another "
                   "equilibrium branch; use a smaller load, or add a small imperfection to it "
                   "(e.g. a transverse force) so that the lattice finds the stable branch")
    stretch = _centerline_stretch(eq)
    if abs(stretch) > MAX_CENTERLINE_STRETCH:
        why.append(f"{_stretch_text(stretch)}; use a smaller load")
    return "; ".join(why) or None


def _lattice_summary(eq: Any) -> dict[str, Any]:
    return {"converged": bool(eq.converged), "stable": eq.stable,
            "iterations": int(eq.iterations), "load_steps": int(eq.load_steps),
            "residual": float(eq.residual),
            "tip_displacement": [float(v) for v in eq.tip_displacement],
            "centerline_stretch": _centerline_stretch(eq)}


# ----------------------------------------------------------------------------- 2-3: measure
@dataclass(frozen=True)
class Measured:
    """A measured calibration shape: stations ``s``, ``points`` (n, 3), ``frames`` (or
    None), and the tip wrench in global components."""

    s: np.ndarray
    points: np.ndarray
    frames: np.ndarray | None
    force: np.ndarray
    moment: np.ndarray


def _measure(eq: Any, load: LoadSpec, scene: Scene, rng: np.random.Generator) -> Measured:
    """The centerline (and frames) as measured, and the tip wrench in global components.

    Only the scene's measured stations (:meth:`Scene.station_index`) are kept.
    """
    idx = scene.station_index()
    s, c = eq.centerline()
    s = np.asarray(s, dtype=float)[idx]
    points = np.array(c, dtype=float)[idx]
    noise = scene.measurement.noise
    if noise > 0:
        points[1:] += rng.normal(0.0, noise, size=points[1:].shape)  # the clamp stays exact
    fr = eq.section_frames() if (scene.measurement.frames or load.follower) else None
    frames = (np.asarray(fr.directors)[idx] if (fr is not None and scene.measurement.frames)
              else None)
    force, moment = np.asarray(load.force, float), np.asarray(load.moment, float)
    if load.follower:  # the known loads are fixed in the tip frame: rotate them with it
        rot = fr.rotations[-1]  # type: ignore[union-attr]
        force, moment = rot @ force, rot @ moment
    return Measured(s, points, frames, force, moment)


def _inverse_hint(scene: Scene) -> str:
    """What to change in the scene when the inverse cannot invert a measured shape."""
    noise = scene.measurement.noise
    idx = scene.station_index()
    h = float(idx[1] - idx[0]) * scene.lattice.spacing
    if noise > 0:
        return (f". The scene's [measurement] noise = {noise:g} per coordinate is "
                f"{noise / h:.3g} times the measured station spacing h = {h:g}: lower "
                "[measurement] noise well below h, or measure fewer, wider-spaced stations "
                "([measurement] stations)")
    if scene.measurement.stations is not None:
        return (". Measure more stations ([measurement] stations, or omit it to measure "
                "every lattice station), or use a smaller calibration load")
    return (". Every lattice station is measured already: the shape turns too sharply "
            "between them; use a smaller calibration load (or more cells)")


def _invert(m: Measured, noise: float) -> Any:
    from rodlaw.rod import invert_shape

    return invert_shape(m.points, force=m.force, moment=m.moment, frames=m.frames, s=m.s,
                        method=INVERSE_METHOD, noise=noise if noise > 0 else None)


# ----------------------------------------------------------------------------- 4: fit
def _fit_axis(name: str, odd: bool, samples: list[Any], options: dict[str, Any] | None = None
              ) -> tuple[Any, dict[str, Any]]:
    """One estimator on one axis (:func:`rodlaw.estimators.fit_named`): (estimator, info)."""
    from rodlaw.estimators import fit_named

    rep = fit_named(name, samples, odd=odd, **(options or {}))
    return rep.estimator, rep.info()


def _is_field(est: Any) -> bool:
    """True for an estimator (or its class) of a law that varies along s: X = (kappa, s)."""
    return tuple(getattr(est, "columns", ())) == ("kappa", "s")


def _field_options(name: str, scene: Scene, length: float) -> dict[str, Any]:
    """The lattice's geometry for an estimator of a law along s (none for the others).

    ``length`` (the lattice length L) and ``n_cells`` (its cells), and ``cell_types`` (the
    scene's sequence, one letter per cell), each where the estimator's factory takes it.
    """
    import inspect

    from rodlaw.estimators.registry import get

    if name == PER_AXIS:  # the families of its axes were fitted with their own options
        return {}
    factory = get(name).factory
    if not _is_field(factory):
        return {}
    try:
        accepted = set(inspect.signature(factory).parameters)
    except (TypeError, ValueError):  # pragma: no cover - no introspectable signature
        accepted = set()
    cell_types = scene.lattice.cell_types
    options = {"length": float(length), "n_cells": int(scene.lattice.cells),
               "cell_types": list(cell_types) if cell_types is not None else None}
    return {k: v for k, v in options.items() if k in accepted and v is not None}


def _to_law(est: Any, name: str) -> Any:
    """The estimator's law; a homogeneous one without its own warnings, named after it."""
    import inspect

    try:
        accepted = set(inspect.signature(est.to_law).parameters)
    except (TypeError, ValueError):  # pragma: no cover - no introspectable signature
        accepted = set()
    kwargs = {k: v for k, v in (("warn", False), ("name", name)) if k in accepted}
    return est.to_law(**kwargs)


def trim_samples(samples: Any, window: tuple[float, float]) -> Any:
    """The samples at ``s_min <= s <= s_max`` (:meth:`Scene.fit_window`: ``[estimators]
    clamp_cells`` and ``tip_cells``)."""
    s_min, s_max = window
    s = np.asarray(samples.s)
    tol = 1e-9 * max(abs(s_max), 1.0)
    keep = (s >= s_min - tol) & (s <= s_max + tol)
    if keep.all():
        return samples
    from dataclasses import replace

    return replace(samples, **{k: np.asarray(getattr(samples, k))[keep]
                               for k in ("s", "kappa", "moment", "weight")})


def _informative(samples: list[tuple[int, Any]]) -> list[tuple[int, Any]]:
    """The (load, samples) of one axis that inform its law: those whose largest |curvature|
    is at least :data:`LOO_MIN_CURVATURE_FRACTION` of the largest over the loads (a load that
    does not bend or twist the rod about that axis gives samples of ~0 moment and curvature:
    no information, and a cross-validation fold of them alone cannot be fitted). Empty: no
    load does."""
    peaks = [float(np.max(np.abs(np.asarray(x.kappa, float)), initial=0.0)) for _, x in samples]
    top = max(peaks, default=0.0)
    if not top > 0:
        return []
    return [x for x, p in zip(samples, peaks, strict=True)
            if p >= LOO_MIN_CURVATURE_FRACTION * top]


def _torsion_gj(samples: list[Any]) -> float | None:
    """GJ of a linear torsion law through the twist samples (None: no twist measured)."""
    if not samples:
        return None
    k = np.concatenate([np.asarray(x.kappa, float) for x in samples])
    q = np.concatenate([np.asarray(x.moment, float) for x in samples])
    w = np.concatenate([np.asarray(x.weight, float) for x in samples])
    den = float(np.sum(w * k * k))
    if den <= 0 or np.ptp(k) <= 1e-12 * max(float(np.max(np.abs(k))), 1e-300) \
            or np.max(np.abs(q)) == 0:
        return None
    gj = float(np.sum(w * k * q) / den)
    return gj if gj > 0 else None


def _output_error_family(scene: Scene, cal: Any, fitted: Mapping[str, Any]) -> str:
    """``[estimators] output_error`` resolved: ``"auto"`` is the odd polynomial of the degree
    the polynomial estimator chose on the primary axis's samples (see
    :class:`~rodlaw.study.scene.Scene`)."""
    if scene.output_error != "auto":
        return scene.output_error
    est = (fitted.get("polynomial") or {}).get(cal.primary)
    degree = int(getattr(est, "complexity_", 1) or 1)  # the chosen degree
    return "linear" if degree <= 1 else "cubic"  # a quintic only where asked for


def _output_error(scene: Scene, cal: Any, family: str) -> tuple[Any, dict[str, Any]]:
    """Output-error estimation of the law ``family`` (``[estimators] output_error``,
    resolved by :func:`_output_error_family`): (fit or None, metrics entry)."""
    measured, plane, reference = cal.measured, cal.plane, cal.reference
    entry: dict[str, Any] = {"family": family, "requested": scene.output_error}
    why = None
    if family == "none":
        why = "not requested ([estimators] output_error = \"none\")"
    elif plane is None:
        why = "output-error estimation runs on planar scenes only"
    elif any(ld.follower for ld in scene.calibration):
        why = "output-error estimation needs dead calibration loads (a follower load is set)"
    if why is not None:
        entry.update({"run": False, "note": why})
        return None, entry
    fit = _fit_output_error(family, measured, cal.inverses)
    if not fit.success and scene.output_error == "auto" and family != "linear":
        entry["note"] = (f"the {family} law chosen by the polynomial's degree did not "
                         f"converge ({fit.message}): the linear law was fitted instead")
        log.warning("output-error estimation: %s", entry["note"])
        family = entry["family"] = "linear"
        fit = _fit_output_error(family, measured, cal.inverses)
    ei0 = float(np.asarray(fit.law.stiffness(np.zeros(1)), dtype=float)[0])
    entry.update({
        "run": True, "params": [float(v) for v in fit.params], "stiffness_at_zero": ei0,
        "relative_to_EI_interior": ei0 / reference["EI_interior"] - 1.0,
        "calibration_centerline_rms_error": float(fit.centerline_rms), "nfev": int(fit.nfev),
        "success": bool(fit.success), "message": str(fit.message),
        "seconds": float(fit.seconds)})
    if not fit.success:
        log.error("output-error estimation (%s) did not converge: %s", family, fit.message)
    return fit, entry


def _fit_output_error(family: str, measured: Sequence[Measured], inverses: Sequence[Any]
                      ) -> Any:
    """:func:`rodlaw.estimators.fit_output_error` on these measured shapes (and the inverse's
    samples of each, its starting point)."""
    from rodlaw.estimators import fit_output_error

    return fit_output_error(family, [(m.s, m.points) for m in measured],
                            [(m.force, m.moment) for m in measured],
                            samples=[inv.planar for inv in inverses])


def _fit_output_error_field(scene: Scene, measured: Sequence[Measured],
                            penalty: float | str = "auto", model: str = "auto") -> Any:
    """:func:`rodlaw.estimators.fit_output_error_field`: one EI per lattice cell fitted to
    these measured centerlines through the forward solver (with a sequence, one EI per letter
    is a candidate too; ``model`` as there)."""
    from rodlaw.estimators import fit_output_error_field

    types = scene.lattice.cell_types
    return fit_output_error_field([(m.s, m.points) for m in measured],
                                  [(m.force, m.moment) for m in measured],
                                  n_cells=int(scene.lattice.cells),
                                  length=float(scene.lattice.cells * scene.lattice.spacing),
                                  penalty=penalty, model=model,
                                  cell_types=list(types) if types is not None else None)


def _output_error_field(scene: Scene, cal: Any) -> tuple[Any, dict[str, Any]]:
    """The per-cell output-error fit (``[estimators] output_error_field``): (fit or None,
    ``metrics["output_error_field"]``). A candidate of the selection by shape, so it runs
    with :data:`rodlaw.estimators.service.MIN_SHAPE_LOADS` or more planar x-y dead loads."""
    from rodlaw.estimators.service import MIN_SHAPE_LOADS

    entry: dict[str, Any] = {"mode": scene.output_error_field}
    n = len(cal.measured)
    why = None
    if scene.output_error_field == "none":
        why = "not requested ([estimators] output_error_field = \"none\")"
    elif cal.plane != "xy":
        why = "the per-cell output-error fit runs on planar x-y scenes only"
    elif any(ld.follower for ld in scene.calibration):
        why = "the per-cell output-error fit needs dead calibration loads (a follower is set)"
    elif n < MIN_SHAPE_LOADS:
        why = (f"a candidate of the selection by predicted shape, which needs "
               f"{MIN_SHAPE_LOADS} or more calibration loads (this scene has {n}): from "
               "fewer, the centerlines do not identify a stiffness per cell")
    if why is not None:
        entry.update({"run": False, "note": why})
        return None, entry
    try:
        fit = _fit_output_error_field(scene, cal.measured)
    except (ValueError, RuntimeError, ArithmeticError) as exc:
        why = f"the fit failed: {type(exc).__name__}: {_short_error(str(exc))}"
        log.error("per-cell output-error fit: %s", why)
        entry.update({"run": False, "note": why})
        return None, entry
    edges = np.asarray(fit.edges, dtype=float)
    profile = {"s": [float(v) for v in 0.5 * (edges[:-1] + edges[1:])],
               "EI": [float(v) for v in fit.stiffness],
               "band": [[float(a), float(b)] for a, b in fit.band],
               "band_kind": "EI exp(-+2 sd(log EI)), Gauss-Newton covariance of the fit"}
    error = _profile_error(profile, cal)
    if error is not None:
        profile["error_vs_reference"] = error
    entry.update({
        "run": True, "stiffness_profile": profile, "model": fit.model,
        "description": {"per-cell": "one EI per cell",
                        "typed": "one EI per letter of the sequence",
                        "typed+clamp": "one EI per letter of the sequence and the clamp cell's "
                                       "own"}[fit.model],
        "penalty": float(fit.penalty),
        "penalty_rule": fit.penalty_rule, "penalty_reason": fit.penalty_reason,
        "effective_parameters": float(fit.effective_parameters),
        "calibration_centerline_rms_error": [float(v) for v in fit.centerline_rms],
        "condition_number": float(fit.condition_number),
        "unidentified_cells": [int(j) for j in fit.unidentified],
        "iterations": int(fit.iterations), "seconds": float(fit.seconds)})
    return fit, entry


# ----------------------------------------------------------------------------- 5: validate
def _predict(rod: Any, load: LoadSpec, s: np.ndarray, bounded: bool = False) -> Any:
    from rodlaw.rod import solve_forward

    if bounded:  # a law excluded anyway: a bounded effort (EXCLUDED_*)
        return solve_forward(rod, force=load.force, moment=load.moment, follower=load.follower,
                             method=EXCLUDED_METHOD, rtol=EXCLUDED_RTOL, atol=EXCLUDED_ATOL,
                             stations=s, max_steps=EXCLUDED_MAX_STEPS)
    return solve_forward(rod, force=load.force, moment=load.moment, follower=load.follower,
                         rtol=ROD_RTOL, atol=ROD_ATOL, stations=s)


def _stable_prediction(rod: Any, load: LoadSpec, s: np.ndarray, bounded: bool = False
                       ) -> tuple[Any, str | None]:
    """The rod's prediction, or (None, why) when it failed or found no stable equilibrium
    (``bounded``: with the bounded effort of a law excluded anyway)."""
    try:
        sol = _predict(rod, load, s, bounded)
    except (RuntimeError, ValueError, ArithmeticError) as exc:
        return None, str(exc)
    if sol.stable is False:
        return None, ("the rod model found no stable equilibrium under this load (the one it "
                      "returned is unstable), so its shape is not a prediction of the lattice")
    return sol, None


def _uniform_rod(length: float, ei: float, ratios: tuple[float, float]) -> Any:
    """Linear laws: EI about a2 (the primary axis of a 3-D rod), ``ratios`` = (EI1 / EI2,
    GJ / EI2) fixed, so one factor scales all three stiffnesses."""
    from rodlaw.rod import LinearLaw, Rod

    return Rod(length=length, bending=(LinearLaw(ratios[0] * ei), LinearLaw(ei)),
               torsion=LinearLaw(ratios[1] * ei))


def _best_uniform(load: LoadSpec, s: np.ndarray, c: np.ndarray, length: float, ei_ref: float,
                  ratios: tuple[float, float]) -> tuple[dict[str, Any], Any]:
    """The uniform (linear) law whose prediction is closest to the lattice: min over one
    factor of (EI1, EI2, GJ) with their ratios fixed (:func:`_uniform_ratios`; planar: EI)."""
    from scipy.optimize import minimize_scalar

    def rms(ei: float) -> float:
        sol, _ = _stable_prediction(_uniform_rod(length, ei, ratios), load, s)
        return float("inf") if sol is None else _rms(
            centerline_error((s, c), sol, length=length)[1])

    res = minimize_scalar(rms, bounds=(0.5 * ei_ref, 2.0 * ei_ref), method="bounded",
                          options={"xatol": UNIFORM_XTOL * ei_ref})
    ei = float(res.x)
    sol, why = _stable_prediction(_uniform_rod(length, ei, ratios), load, s)
    if sol is None:
        raise RuntimeError(f"the best uniform law (EI = {ei:.6g}): {why}")
    e = centerline_error((s, c), sol, length=length)[1]
    return {"EI": ei, "stiffnesses": {"bend1": ratios[0] * ei, "bend2": ei,
                                      "twist": ratios[1] * ei},
            "centerline_rms_error": _rms(e), "centerline_max_error": float(e.max()),
            "evaluations": int(res.nfev)}, sol


def _uniform_ratios(cal: Calibration, gj: float | None) -> tuple[float, float]:
    """(EI1 / EI2, GJ / EI2) of the uniform baselines: the lattice's references (EI about a1
    where the section is not square, GJ under a pure twist), else GJ from the twist samples,
    else 1 (a planar rod uses EI about its own axis and no twist)."""
    ref = cal.reference
    ei = ref["EI_interior"]
    r1 = ref["a1"]["EI_interior"] / ei if isinstance(ref.get("a1"), dict) else 1.0
    axes = ref.get("axes") or {}
    if "twist" in axes:
        r3 = axes["twist"]["EI_interior"] / ei
    else:
        r3 = gj / ei if gj is not None else 1.0
    return float(r1), float(r3)


def _law_checks(laws: dict[str, Any], infos: dict[str, dict[str, Any]],
                samples: dict[str, list[Any]], axes: list[str]) -> dict[str, Any]:
    """Whether a fitted law may be selected (:func:`rodlaw.estimators.law_check` per axis).

    Returns
    -------
    dict
        ``excluded``: the reasons (empty: selectable); ``law_check``: for the metrics,
        ``{"monotone", "not_monotone_at": [lo, hi] | None, "kink_in_data"}`` of each axis
        (the axis's own dict when one axis is fitted).
    """
    from rodlaw.estimators import law_check

    excluded: list[str] = []
    report: dict[str, Any] = {}
    for axis in axes:
        label = f" ({axis})" if len(axes) > 1 else ""
        why, report[axis] = law_check(laws[axis], infos[axis], samples[axis], label)
        excluded += why
    return {"excluded": excluded, "law_check": report[axes[0]] if len(axes) == 1 else report}


def _short_error(text: str, limit: int = 200) -> str:
    """The first ``limit`` characters of an error message (the whole one is recorded too)."""
    text = " ".join(str(text).split())
    return text if len(text) <= limit else text[:limit - 3].rstrip() + "..."


def _extrapolation(sol: Any, est_by_axis: dict[str, Any], planar_axis: str | None
                   ) -> dict[str, Any]:
    """Whether the prediction's curvatures left the laws' fitted ranges, and how far.

    ``extrapolation_beyond``: the largest excursion beyond the fitted range, relative to the
    range's largest magnitude (0 inside).
    """
    out: dict[str, Any] = {"extrapolated": False, "kappa_range": {}, "fitted_range": {},
                           "stations_outside": 0, "extrapolation_beyond": 0.0}
    axes = [planar_axis] if planar_axis else list(est_by_axis)
    for axis in axes:
        est = est_by_axis[axis]
        k = np.asarray(sol.curvature)[:, _AXIS_INDEX[axis]]
        lo, hi = (float(v) for v in np.ravel(est.domain_)[:2])
        slack = 1e-10 * (hi - lo)
        outside = (k < lo - slack) | (k > hi + slack)
        out["kappa_range"][axis] = [float(k.min()), float(k.max())]
        out["fitted_range"][axis] = [lo, hi]
        out["stations_outside"] += int(outside.sum())
        out["extrapolated"] |= bool(outside.any())
        beyond = max(0.0, float(k.max()) - hi, lo - float(k.min())) / max(abs(lo), abs(hi))
        out["extrapolation_beyond"] = max(out["extrapolation_beyond"], beyond)
    return out


# ----------------------------------------------------------------------------- 6: truth
def _ground_truth(sections: list[Any], inverses: list[Any], axes: list[str], cells: int
                  ) -> dict[str, Any]:
    """Inverse samples against the lattice's section-frame curvature and section resultants
    (``sections``: ``(s_mid, curvature, moment_body)`` of each calibration lattice)."""
    from scipy.interpolate import CubicSpline

    margin = max(2, cells // 5)
    inner = slice(margin, cells - margin)
    cases = []
    dk_all: list[np.ndarray] = []
    dq_all: list[np.ndarray] = []
    dk_in: list[np.ndarray] = []
    dq_in: list[np.ndarray] = []
    k_scale = q_scale = 0.0
    for (s_mid, kap, q_lat), inv in zip(sections, inverses, strict=True):
        dk_case, dq_case = [], []
        for axis in axes:
            if axis not in inv.axes:
                continue
            smp = inv.axes[axis]
            j = _AXIS_INDEX[axis]
            k_est = CubicSpline(smp.s, smp.kappa)(s_mid)
            q_est = CubicSpline(smp.s, smp.moment)(s_mid)
            dk_case.append(k_est - kap[:, j])
            dq_case.append(q_est - q_lat[:, j])
            k_scale = max(k_scale, float(np.max(np.abs(kap[:, j]))))
            q_scale = max(q_scale, float(np.max(np.abs(q_lat[:, j]))))
        if not dk_case:
            continue
        dk, dq = np.stack(dk_case, axis=1), np.stack(dq_case, axis=1)
        dk_all.append(dk)
        dq_all.append(dq)
        dk_in.append(dk[inner])
        dq_in.append(dq[inner])
        cases.append({"curvature_rms_error": _rms(dk), "moment_rms_error": _rms(dq),
                      "curvature_rms_error_interior": _rms(dk[inner]),
                      "moment_rms_error_interior": _rms(dq[inner]),
                      "curvature_max_error": float(np.max(np.abs(dk))),
                      "curvature_max_error_at": float(s_mid[int(np.argmax(np.max(np.abs(dk),
                                                                                   axis=1)))])})
    if not cases:
        return {}
    cat = (np.concatenate(dk_all), np.concatenate(dq_all), np.concatenate(dk_in),
           np.concatenate(dq_in))
    return {
        "moment_rms_error": _rms(cat[1]), "curvature_rms_error": _rms(cat[0]),
        "moment_rms_error_interior": _rms(cat[3]), "curvature_rms_error_interior": _rms(cat[2]),
        "relative": {"moment_rms_error": _rms(cat[1]) / q_scale if q_scale else float("nan"),
                     "curvature_rms_error": _rms(cat[0]) / k_scale if k_scale else float("nan")},
        "interior_margin_cells": margin, "axes": axes, "cases": cases,
        "note": ("inverse samples (centerline, tip loads) interpolated to the cut midpoints, "
                 "against the section-frame curvature and the section-resultant moment; "
                 "'interior' leaves out the boundary layers of the clamp and the tip"),
    }


def _section_law_error(est: Any, sections: list[Any], axis: str, cells: int) -> float:
    """RMS of Q(kappa_lattice) - q_lattice over the interior cuts of the calibration lattices."""
    margin = max(2, cells // 5)
    j = _AXIS_INDEX[axis]
    diffs = []
    for s_mid, kap, q in sections:
        k_in, q_in = kap[margin:cells - margin, j], q[margin:cells - margin, j]
        x = (np.column_stack([k_in, np.asarray(s_mid, float)[margin:cells - margin]])
             if _is_field(est) else k_in)  # a law along s at the cuts' own s
        diffs.append(np.asarray(est.predict(x), float) - q_in)
    return _rms(np.concatenate(diffs))


#: A calibration load informs the per-cut section law at a cut where its section-frame
#: curvature there is at least this fraction of the largest over the loads (a load near its
#: curvature's sign change, or near the free end of a tip shear, gives a secant q / kappa of
#: two small numbers; its weight in the least squares is below this fraction squared).
_CUT_INFORMATIVE = 0.1


def _per_cut_axis(sections: list[Any], j: int) -> dict[str, Any]:
    """The section law of every cut about body axis ``j``: the least-squares stiffness
    ``EI_cut = sum_k kappa_k q_k / sum_k kappa_k^2`` over the calibration loads k, the range
    of the informative loads' secants ``q_k / kappa_k`` and the relative misfit of the line."""
    kap = np.stack([np.asarray(k, float)[:, j] for _, k, _ in sections])  # (loads, cuts)
    mom = np.stack([np.asarray(q, float)[:, j] for _, _, q in sections])
    kk = np.sum(kap * kap, axis=0)
    bent = kk > 0.0
    ei = np.full(kap.shape[1], np.nan)
    ei[bent] = np.sum(kap * mom, axis=0)[bent] / kk[bent]
    top = np.max(np.abs(kap), axis=0)
    informative = bent & (np.abs(kap) >= _CUT_INFORMATIVE * top)
    with np.errstate(divide="ignore", invalid="ignore"):
        secant = np.where(informative, mom / np.where(informative, kap, 1.0), np.nan)
        qq = np.sum(mom * mom, axis=0)
        misfit = np.sqrt(np.sum((mom - ei * kap) ** 2, axis=0) / qq)
    lo = np.where(bent, np.nanmin(np.where(informative, secant, np.inf), axis=0), np.nan)
    hi = np.where(bent, np.nanmax(np.where(informative, secant, -np.inf), axis=0), np.nan)
    return {"EI": ei.tolist(), "spread": np.column_stack([lo, hi]).tolist(),
            "relative_residual": np.where(bent & (qq > 0), misfit, np.nan).tolist(),
            "informative_loads": np.sum(informative, axis=0).astype(int).tolist(),
            "kappa": kap.tolist(), "moment": mom.tolist()}


def _section_law_per_cut(sections: list[Any], axes: list[str], primary: str) -> dict[str, Any]:
    """``reference.section_law_per_cut``: the lattice's own section law at each cut (cell
    midpoint), from the section-frame curvature and the section-resultant moment of every
    calibration load (``sections``: ``(s_mid, curvature, moment_body)`` of each); its keys
    ``s``, ``EI``, ... are those of the primary bending axis, ``axes`` holds every fitted
    bending axis where there are more than one."""
    bending = [primary] + [a for a in axes if a not in (primary, "twist")]
    per_axis = {a: _per_cut_axis(sections, _AXIS_INDEX[a]) for a in bending}
    out: dict[str, Any] = {"s": [float(v) for v in sections[0][0]], "axis": primary,
                           **per_axis[primary]}
    if len(per_axis) > 1:
        out["axes"] = per_axis
    out["note"] = (
        "a reference, not the target: per cut, EI is the least-squares slope of the section "
        "moment on the section-frame curvature over the calibration loads (kappa and moment: "
        "one row per load), spread the range of the secants moment / kappa of the loads "
        f"whose curvature there is at least {_CUT_INFORMATIVE:g} of the largest "
        "(informative_loads), relative_residual the misfit of the line, sqrt(sum (q - EI "
        "kappa)^2 / sum q^2). What counts is the centerline prediction: the section-frame "
        "law is not the law that best predicts the centerline (issue 15: the exact per-cut "
        "law of the homogeneous paper lattice predicts its case 2 to 0.105% of L, the best "
        "uniform law to 0.030%)")
    return out


# ----------------------------------------------------------------------------- the steps
@dataclass(frozen=True)
class Calibration:
    """Steps 1-3: the lattice under the calibration loads, measured and inverted.

    Attributes
    ----------
    scene : Scene
    lattice : Lattice
        The built lattice (``length`` its length L).
    reference : dict
        The lattice's bending-stiffness references (``metrics["reference"]``).
    equilibria : tuple of Equilibrium
        One per calibration load.
    measured : tuple of Measured
        The measured centerlines (and frames), one per calibration load.
    inverses : tuple of InverseResult
        The inverse of each measured shape.
    samples : dict of str to list of LawSamples
        Per axis (``"bend1"``, ``"bend2"``, ``"twist"``), the samples of every load that
        informs that axis (:func:`_informative`), trimmed by ``[estimators] clamp_cells``.
    sample_loads : dict of str to tuple of int
        Per axis, the calibration load (0-based) of each entry of ``samples[axis]``.
    fit_axes : tuple of str
        The axes the laws are fitted about (the twist too where measured, 3-D);
        ``primary`` is the bending axis reported.
    plane : str or None
        ``"xy"``/``"xz"`` for a planar scene, None for 3-D.
    """

    scene: Scene
    lattice: Any = field(repr=False)
    length: float
    reference: dict[str, Any]
    equilibria: tuple[Any, ...] = field(repr=False)
    measured: tuple[Measured, ...] = field(repr=False)
    inverses: tuple[Any, ...] = field(repr=False)
    samples: dict[str, list[Any]] = field(repr=False)
    fit_axes: tuple[str, ...]
    primary: str
    plane: str | None
    sample_loads: dict[str, tuple[int, ...]] = field(default_factory=dict, repr=False)

    @property
    def planar_axis(self) -> str | None:
        """The bending axis of a planar scene (None: 3-D)."""
        return _PLANE_AXIS[self.plane] if self.plane else None


@dataclass(frozen=True)
class Fits:
    """Step 4: every estimator fitted to the calibration samples.

    Attributes
    ----------
    calibration : Calibration
    estimators : dict of str to dict of str to estimator
        Per fitted estimator, the fitted regressor of each axis of ``calibration.fit_axes``.
    reports : dict of str to dict of str to FitReport
        Per fitted estimator and axis, its :class:`rodlaw.estimators.FitReport`.
    laws : dict of str to dict of str to Law
        Per fitted estimator and axis, its law (``to_law``).
    failures : dict of str to str
        Per estimator whose fit failed, why.
    checks : dict of str to dict
        Per fitted estimator, ``{"excluded": [...], "law_check": {...}}``
        (:func:`rodlaw.estimators.law_check`).
    output_error : OutputErrorFit or None
        The output-error fit (``[estimators] output_error``); ``output_error_entry`` its
        metrics entry.
    torsion_gj : float or None
        GJ from the twist samples (3-D scenes; None: none measured).
    shape_scores : dict of str to dict or None
        With :data:`rodlaw.estimators.service.MIN_SHAPE_LOADS` or more calibration loads, per
        fitted estimator its leave-one-load-out shape error (:func:`_loo_shape_scores`, the
        ``shape_scores`` of :func:`rodlaw.estimators.select`); None with fewer loads, or when
        ``shape_rule_note`` says why the rule cannot be used (a load that alone calibrates an
        axis).
    cv_scores : dict of str to dict or None
        Where ``shape_scores`` is None: per candidate its cross-validation error on folds shared
        by every candidate (:func:`rodlaw.estimators.shared_cv_scores` on the primary axis's
        samples, the scores of :data:`rodlaw.estimators.SHARED_CV_RULE`); None when the
        samples cannot make those folds (``cv_note`` says why).
    per_axis : dict
        3-D scenes with two or more fitted axes: ``{"axes": {axis: {"estimator", "chosen",
        "score", "why"}}, "candidate": bool, "note"}``, the family each axis chose
        (:data:`PER_AXIS`); empty otherwise.
    """

    calibration: Calibration = field(repr=False)
    estimators: dict[str, dict[str, Any]] = field(repr=False)
    reports: dict[str, dict[str, Any]]
    laws: dict[str, dict[str, Any]] = field(repr=False)
    failures: dict[str, str]
    checks: dict[str, dict[str, Any]]
    output_error: Any = field(repr=False)
    output_error_entry: dict[str, Any]
    torsion_gj: float | None
    shape_scores: dict[str, dict[str, Any]] | None = None
    shape_rule_note: str | None = None
    cv_scores: dict[str, dict[str, Any]] | None = None
    cv_note: str | None = None
    output_error_field: Any = field(default=None, repr=False)
    output_error_field_entry: dict[str, Any] = field(default_factory=dict)
    per_axis: dict[str, Any] = field(default_factory=dict)

    @property
    def names(self) -> list[str]:
        """The fitted estimators, in scene order."""
        return list(self.estimators)


@dataclass(frozen=True)
class Validation:
    """Step 5: the lattice under the validation loads against the rod predictions.

    Attributes
    ----------
    equilibria : tuple of Equilibrium
        One per validation load; ``centerlines`` their ``(s, c)`` (computed once).
    predictions : dict of str to list of RodSolution or None
        Per fitted estimator, its prediction of each load (None where it failed).
    rows : dict of str to list of dict
        Per fitted estimator, its ``validation`` rows of the metrics.
    own_failures : dict of str to list of str
        Per fitted estimator, its own failed predictions (a failed reference is not one).
    baselines : list of dict
        Per load, the ``metrics["validation"]`` entry (lattice, best uniform, homogenized).
    uniform : list of RodSolution or None
        Per load, the best uniform law's prediction.
    output_error_rows : list of dict or None
        The output-error law's validation rows (None: it was not run).
    failures : list of str
        Why the study failed (empty: it did not).
    torsion_note : str or None
    output_error_predictions : list of RodSolution or None
        Per load, the output-error law's prediction (None: not run, or that load failed).
    output_error_field_rows, output_error_field_predictions : list or None
        The same for the per-cell output-error law (``metrics["output_error_field"]``).
    """

    equilibria: tuple[Any, ...] = field(repr=False)
    centerlines: tuple[tuple[np.ndarray, np.ndarray], ...] = field(repr=False)
    predictions: dict[str, list[Any]] = field(repr=False)
    rows: dict[str, list[dict[str, Any]]]
    own_failures: dict[str, list[str]]
    baselines: list[dict[str, Any]]
    uniform: list[Any] = field(repr=False)
    output_error_rows: list[dict[str, Any]] | None
    failures: list[str]
    torsion_note: str | None
    output_error_predictions: list[Any] | None = field(default=None, repr=False)
    output_error_field_rows: list[dict[str, Any]] | None = None
    output_error_field_predictions: list[Any] | None = field(default=None, repr=False)

    def predictions_of(self, name: str) -> list[Any] | None:
        """Per validation load, the rod prediction of candidate ``name`` (an estimator,
        :data:`OUTPUT_ERROR` or :data:`OUTPUT_ERROR_FIELD`; None: no such candidate)."""
        if name == OUTPUT_ERROR:
            return self.output_error_predictions
        if name == OUTPUT_ERROR_FIELD:
            return self.output_error_field_predictions
        return self.predictions.get(name)


@dataclass(frozen=True)
class GroundTruth:
    """Step 6: the inverse's samples against the lattice's sections.

    Attributes
    ----------
    truth : dict
        ``metrics["ground_truth"]``.
    section_law : dict of str to float
        Per fitted estimator, the RMS of ``Q(kappa_lattice) - q_lattice`` over the interior
        cuts of the calibration lattices.
    reference : dict
        Keys added to ``metrics["reference"]``: ``section_law_per_cut``, the lattice's own
        section law at each cut (:func:`_section_law_per_cut`).
    """

    truth: dict[str, Any]
    section_law: dict[str, float]
    reference: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Study:
    """Every step's result and the metrics: what the report, the CLI and the bench read."""

    scene: Scene
    calibration: Calibration = field(repr=False)
    fits: Fits = field(repr=False)
    validation: Validation = field(repr=False)
    ground_truth: GroundTruth = field(repr=False)
    metrics: dict[str, Any] = field(repr=False)


def _quiet(msg: str) -> None:
    log.info("%s", msg)


def calibrate(scene: Scene, *, timer: Timer | None = None, progress: Progress | None = None
              ) -> Calibration:
    """Steps 1-3: solve the lattice under each calibration load, measure and invert it.

    Raises
    ------
    StudyConvergenceError
        A lattice solve did not converge.
    CalibrationShapeError
        A shape stretched beyond :data:`MAX_CENTERLINE_STRETCH`, or one the inverse cannot
        invert.
    SceneError
        No calibration load bends the rod about an axis the scene needs.
    """
    timer, say = timer or Timer(), progress or _quiet
    say(f"[1/6] lattice: {scene.lattice.cells} cells of {scene.lattice.section[0]}x"
        f"{scene.lattice.section[1]}, {len(scene.calibration)} calibration load(s)")
    with timer("lattice"):
        lattice = scene.lattice.build()
        reference = _references(scene, lattice)
        cal_eqs = tuple(_calibration_lattice(lattice, i, ld)
                        for i, ld in enumerate(scene.calibration))
    say(f"[2/6] measuring {len(cal_eqs)} shape(s) (noise {scene.measurement.noise:g}, "
        f"{'with' if scene.measurement.frames else 'no'} section frames) and inverting them")
    rng = np.random.default_rng(scene.measurement.seed)
    with timer("inverse"):
        measured = tuple(_measure(eq, ld, scene, rng) for eq, ld in
                         zip(cal_eqs, scene.calibration, strict=True))
        inverses = tuple(_invert_calibration(scene, i, m) for i, m in enumerate(measured))
    window = scene.fit_window()
    kept = {axis: _informative([(i, trim_samples(inv.axes[axis], window))
                                for i, inv in enumerate(inverses) if axis in inv.axes])
            for axis in ("bend1", "bend2", "twist")}
    samples = {axis: [smp for _, smp in pairs] for axis, pairs in kept.items()}
    fit_axes = _fit_axes(scene, samples)
    planar_axis = _PLANE_AXIS[scene.plane] if scene.plane else None
    primary = planar_axis or ("bend2" if "bend2" in fit_axes else "bend1")
    return Calibration(scene=scene, lattice=lattice, length=float(lattice.length),
                       reference=reference, equilibria=cal_eqs, measured=measured,
                       inverses=inverses, samples=samples, fit_axes=tuple(fit_axes),
                       primary=primary, plane=scene.plane,
                       sample_loads={a: tuple(i for i, _ in pairs) for a, pairs in kept.items()})


def _references(scene: Scene, lattice: Any) -> dict[str, Any]:
    from rodlaw.lattice import stiffness_references

    planar_axis = _PLANE_AXIS[scene.plane] if scene.plane else None
    ref_axis = "a1" if planar_axis == "bend1" else "a2"
    reference: dict[str, Any] = {k: float(v) for k, v in
                                 stiffness_references(lattice, axis=ref_axis).items()}
    reference["axis"] = ref_axis
    if scene.plane is None and scene.lattice.section[0] != scene.lattice.section[1]:
        other = "a1" if ref_axis == "a2" else "a2"
        reference[other] = {k: float(v) for k, v in
                            stiffness_references(lattice, axis=other).items()}
    if scene.plane is None:  # 3-D: each axis's interior section law (the twist's GJ too)
        a1 = reference.get("a1") or {k: v for k, v in reference.items()
                                     if k.startswith("EI_") or k in ("moment", "interior_spread")}
        a2 = {k: v for k, v in reference.items()
              if k.startswith("EI_") or k in ("moment", "interior_spread")}
        a3 = {k: float(v) for k, v in stiffness_references(lattice, axis="a3").items()}
        reference["axes"] = {"bend1": dict(a1), "bend2": a2,
                             "twist": {"EI_interior": a3["GJ_interior"], **a3}}
    if scene.lattice.profile is not None:  # the stiffness factor per cell (DESIGN.md)
        reference["profile"] = list(scene.lattice.profile)
        # the per-cell EI the profile means: the homogeneous lattice's interior section law
        # times the factor (EI_interior above averages the cells of this lattice)
        from rodlaw.lattice import Lattice

        spec = scene.lattice
        plain = Lattice.cantilever(cells=spec.cells, section=spec.section,
                                   spacing=spec.spacing, law=spec.spring_law,
                                   stiffness=(dict(spec.stiffness)
                                              if isinstance(spec.stiffness, Mapping)
                                              else spec.stiffness))
        reference["EI_interior_homogeneous"] = float(
            stiffness_references(plain, axis=ref_axis)["EI_interior"])
    if scene.lattice.cell_types is not None:  # the sequence's letter per cell
        reference["cell_types"] = list(scene.lattice.cell_types)
    if scene.lattice.nonlinear:  # the lattice's own nonlinear law: the ground truth
        reference["section_law_curve"] = _section_law_curve(scene, lattice, ref_axis)
    return reference


def _section_law_curve(scene: Scene, lattice: Any, axis: str) -> dict[str, Any]:
    """``reference.section_law_curve``: the interior section law traced by pure tip moments
    about ``axis`` (:func:`rodlaw.lattice.section_law_curve`) up to
    :data:`SECTION_CURVE_MARGIN` times the largest clamp moment any load of the scene asks
    (``|M| + |F| L``, the small-deflection bound), or to the first limit point. A failed trace
    is recorded with its reason (``kappa`` and ``moment`` then hold what was traced)."""
    from rodlaw.lattice import ConvergenceError, section_law_curve

    j = 2 if axis == "a2" else 1  # the moment's global component
    arm = 1 if axis == "a2" else 2  # the force component that bends about that axis
    length = scene.lattice.length
    top = max(abs(ld.moment[j]) + abs(ld.force[arm]) * length
              for ld in (*scene.calibration, *scene.validation))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            curve = section_law_curve(lattice, axis, moment_max=SECTION_CURVE_MARGIN * top)
        except ConvergenceError as exc:
            part = getattr(exc, "partial", None)
            out = part.to_dict() if part is not None else {"kappa": [], "moment": [],
                                                          "limit_moment": None}
            out["note"] = f"the trace failed: {exc}"
            return out
    out = curve.to_dict()
    out["warnings"] = [f"{w.category.__name__}: {w.message}" for w in caught]
    return out


def _calibration_lattice(lattice: Any, i: int, ld: LoadSpec) -> Any:
    what = _describe_load("calibration", i, ld)
    eq = _solve_lattice(lattice, ld, what)
    stretch = _centerline_stretch(eq)
    if abs(stretch) > MAX_CENTERLINE_STRETCH:
        raise CalibrationShapeError(
            f"{what}: {_stretch_text(stretch)} (the paper's case 1: 0.04%), so the law "
            "fitted to this shape would be wrong and it is not fitted; use a smaller "
            f"calibration load (|centerline stretch| <= {100 * MAX_CENTERLINE_STRETCH:g}% "
            "of L)")
    return eq


def _invert_calibration(scene: Scene, i: int, m: Measured) -> Any:
    try:
        return _invert(m, scene.measurement.noise)
    except ValueError as exc:
        raise CalibrationShapeError(
            f"{_describe_load('calibration', i, scene.calibration[i])}: the lattice "
            f"was solved, but the inverse cannot invert its measured shape: {exc}"
            f"{_inverse_hint(scene)}") from exc


def _fit_axes(scene: Scene, samples: dict[str, list[Any]]) -> list[str]:
    """The axes to fit: the plane's (planar); both bending axes that have samples and the
    twist where a calibration load twisted the rod (3-D: one law per axis, each chosen by
    its own cross-validation)."""
    planar_axis = _PLANE_AXIS[scene.plane] if scene.plane else None
    if planar_axis:
        if not samples[planar_axis]:
            raise SceneError(f"no calibration load bends the rod about "
                             f"{'a2' if planar_axis == 'bend2' else 'a1'}")
        return [planar_axis]
    fit_axes = [a for a in ("bend1", "bend2") if samples[a]]
    missing = [a for a in ("bend1", "bend2") if not samples[a]]
    if missing and scene.lattice.section[0] != scene.lattice.section[1]:
        raise SceneError(
            f"the validation loads are 3-D, but no calibration load bends the rod about "
            f"{', '.join('a1' if a == 'bend1' else 'a2' for a in missing)} and the section "
            f"{scene.lattice.section[0]}x{scene.lattice.section[1]} is not square (so the "
            "law about one axis does not give the other): add such a load or measure "
            "frames")
    if _twist_varies(samples):  # twist rates that vary: a law fitted per family
        fit_axes.append("twist")
    return fit_axes


def _twist_varies(by_axis: dict[str, list[Any]]) -> bool:
    """Whether the twist samples can calibrate a twist law of their own: a twist measured
    (:func:`_torsion_gj`; its moment at least :data:`LOO_MIN_CURVATURE_FRACTION` of the
    bending moments', not the twist that large bending rotations cause) at rates that span at
    least :data:`TWIST_RATE_SPAN` of the largest (a single pure torque twists every section
    alike: one rate, so only GJ is identified and the torsion law is linear,
    ``metrics["torsion"]``)."""
    samples = by_axis["twist"]
    if _torsion_gj(samples) is None:
        return False

    def peak(xs: list[Any]) -> float:
        return max((float(np.max(np.abs(np.asarray(x.moment, float)), initial=0.0))
                    for x in xs), default=0.0)

    if peak(samples) < LOO_MIN_CURVATURE_FRACTION * peak(by_axis["bend1"] + by_axis["bend2"]):
        return False
    k = np.concatenate([np.abs(np.asarray(x.kappa, float))[np.asarray(x.weight, float) > 0]
                        for x in samples])
    return bool(k.size and np.ptp(k) >= TWIST_RATE_SPAN * float(np.max(k)))


def fit(cal: Calibration, scene: Scene, *, timer: Timer | None = None,
        progress: Progress | None = None,
        on_fitted: Callable[[dict[str, dict[str, Any]]], None] | None = None) -> Fits:
    """Step 4: fit every estimator of the scene on the calibration samples.

    A fit that fails is recorded (``Fits.failures``) and left out; the output-error law is
    fitted to the measured shapes, starting from the samples already inverted.
    ``on_fitted`` is called with the fitted estimators (``Fits.estimators``) as soon as they
    are fitted, before the output-error fits and the selection (the study draws the law
    chart meanwhile).

    Raises
    ------
    StudyConvergenceError
        No estimator could be fitted.
    """
    timer, say = timer or Timer(), progress or _quiet
    say(f"[3/6] fitting {len(scene.estimators)} estimator(s): {', '.join(scene.estimators)}")
    with timer("fit"):
        fitted, reports, laws, failures = _fit_estimators(cal, scene)
    if not fitted:
        raise StudyConvergenceError(
            "no estimator could be fitted to the calibration samples: "
            + "; ".join(f"{n}: {why}" for n, why in failures.items())
            + "; use other estimators ([estimators] use), more stations or other calibration "
              "loads")
    if on_fitted is not None:
        on_fitted(fitted)
    checks = {name: _law_checks(laws[name], {a: r.info() for a, r in reports[name].items()},
                                cal.samples, list(cal.fit_axes)) for name in fitted}
    with timer("fit"):
        per_axis = _add_per_axis(cal, fitted, reports, laws, checks)
    with timer("output_error"):
        oe_fit, oe_entry = _output_error(scene, cal, _output_error_family(scene, cal, fitted))
    with timer("output_error_field"):
        oef_fit, oef_entry = _output_error_field(scene, cal)
    gj = _torsion_gj(cal.samples["twist"]) if cal.plane is None else None
    from rodlaw.estimators.service import MIN_SHAPE_LOADS

    shape_scores, shape_note = None, None
    if len(cal.measured) >= MIN_SHAPE_LOADS:
        shape_note = _shape_rule_blocker(cal, scene)
        if shape_note is not None:
            log.warning("%s", shape_note)
    if len(cal.measured) >= MIN_SHAPE_LOADS and shape_note is None:  # by predicted shape
        say(f"[3/6] leave-one-load-out shape errors: {len(fitted)} estimator(s) x "
            f"{len(cal.measured)} held-out calibration load(s)")
        with timer("loo_selection"):
            shape_scores = _loo_shape_scores(cal, scene, fitted, reports, checks, gj,
                                             per_axis.get("families"))
            shape_scores.update(_loo_output_error_laws(cal, scene, oe_fit, oef_fit))
    cv_scores, cv_note = None, None
    if shape_scores is None:  # fewer loads: every candidate on the same law-space folds
        say(f"[3/6] cross-validation on shared folds: {len(fitted)} estimator(s)")
        with timer("cv_selection"):
            cv_scores, cv_note = _shared_cv(cal, reports, checks)
    return Fits(calibration=cal, estimators=fitted, reports=reports, laws=laws,
                failures=failures, checks=checks, output_error=oe_fit,
                output_error_entry=oe_entry, torsion_gj=gj, shape_scores=shape_scores,
                shape_rule_note=shape_note, cv_scores=cv_scores, cv_note=cv_note,
                output_error_field=oef_fit, output_error_field_entry=oef_entry,
                per_axis=per_axis)


def _fit_estimators(cal: Calibration, scene: Scene
                    ) -> tuple[dict[str, dict[str, Any]], dict[str, dict[str, Any]],
                               dict[str, dict[str, Any]], dict[str, str]]:
    """Every estimator of the scene on every fitted axis: (fitted estimators, FitReports,
    laws, failures), the first three by name and axis; a fit that fails is recorded in
    failures (name to why) and left out."""
    from rodlaw.estimators import FitReport

    fitted: dict[str, dict[str, Any]] = {}
    reports: dict[str, dict[str, Any]] = {}
    laws: dict[str, dict[str, Any]] = {}
    failures: dict[str, str] = {}
    for name in scene.estimators:
        try:
            options = _field_options(name, scene, cal.length)
            by_axis = {a: _fit_axis(name, scene.odd, cal.samples[a], options)
                       for a in cal.fit_axes}
            laws_axis = {a: _to_law(est, f"{name} ({a})") for a, (est, _) in by_axis.items()}
        except (ValueError, RuntimeError, ArithmeticError) as exc:
            failures[name] = f"{type(exc).__name__}: {exc}"
            log.error("%s: the fit failed: %s", name, exc)
            continue
        fitted[name] = {a: est for a, (est, _) in by_axis.items()}
        reports[name] = {a: FitReport(name=name, estimator=est, **info)
                         for a, (est, info) in by_axis.items()}
        laws[name] = laws_axis
        for a, (_, info) in by_axis.items():
            log.info("%s (%s): %s", name, a, info["chosen"])
    return fitted, reports, laws, failures


def _add_per_axis(cal: Calibration, fitted: dict[str, dict[str, Any]],
                  reports: dict[str, dict[str, Any]], laws: dict[str, dict[str, Any]],
                  checks: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """The :data:`PER_AXIS` candidate of a 3-D scene (added to ``fitted``, ``reports``,
    ``laws`` and ``checks`` where the axes choose different families): per fitted axis, the
    family of the smallest cross-validation error on folds shared by every family that the
    law check accepts about that axis, within one standard error toward fewer effective
    parameters (:data:`rodlaw.estimators.SHARED_CV_RULE` on that axis's samples). Among the
    homogeneous families: a law along s is a candidate of its own on every axis (its
    law-space error also absorbs the clamp's and the tip's boundary layers, which the
    selection by shape judges)."""
    from rodlaw.estimators import select, shared_cv_scores
    from rodlaw.estimators.service import SHARED_CV_RULE

    homogeneous = [n for n in fitted if not _is_field(fitted[n][cal.primary])]
    if len(cal.fit_axes) < 2 or len(homogeneous) < 2:
        return {}
    axes: dict[str, Any] = {}
    for axis in cal.fit_axes:
        ok = {n: reports[n][axis] for n in homogeneous
              if not _law_checks({axis: laws[n][axis]}, {axis: reports[n][axis].info()},
                                 cal.samples, [axis])["excluded"]}
        why = f"no family passes the law check about {axis}" if not ok else None
        if ok:
            with warnings.catch_warnings(record=True):  # refits on part of the data
                warnings.simplefilter("always")
                try:
                    scores = shared_cv_scores(ok, cal.samples[axis])
                except ValueError as exc:
                    why = f"the cross-validation about {axis} cannot be made: {exc}"
        if why is None:
            sel = select(ok, rule=SHARED_CV_RULE, order=list(ok), shape_scores=scores)
            why = None if sel["estimator"] is not None else f"every family is excluded " \
                f"about {axis}"
        if why is not None:
            log.warning("per-axis laws: %s", why)
            return {"axes": axes, "candidate": False, "note": why}
        name = sel["estimator"]
        axes[axis] = {"estimator": name, "chosen": reports[name][axis].info()["chosen"],
                      "score": sel["score"], "why": sel.get("why")}
    families = {a: e["estimator"] for a, e in axes.items()}
    same = next((n for n in homogeneous if all(
        n == f or _same_law(laws[n][a], laws[f][a], cal.samples[a]) for a, f in families.items())),
        None)  # e.g. a spline of one basis function and a polynomial of degree 1
    if same is not None:
        return {"axes": axes, "candidate": False, "families": None,
                "note": f"the laws chosen per axis are those of {same} on every axis: no other "
                        "candidate"}
    fitted[PER_AXIS] = {a: fitted[n][a] for a, n in families.items()}
    reports[PER_AXIS] = {a: reports[n][a] for a, n in families.items()}
    laws[PER_AXIS] = {a: laws[n][a] for a, n in families.items()}
    checks[PER_AXIS] = _law_checks(laws[PER_AXIS],
                                   {a: r.info() for a, r in reports[PER_AXIS].items()},
                                   cal.samples, list(cal.fit_axes))
    return {"axes": axes, "candidate": True, "families": families,
            "note": "one law per axis: " + ", ".join(f"{a} {n}" for a, n in families.items())}


def _against_curve(law: Any, fitted: Sequence[float], curve: Mapping[str, Any],
                   cal: Calibration) -> dict[str, Any]:
    """An estimator's law against the lattice's ``reference.section_law_curve``
    (:func:`rodlaw.study.section_law.against_curve` on this lattice's cells)."""
    from .section_law import against_curve

    cells = cal.scene.lattice.cells
    return against_curve(law, fitted, curve.get("kappa") or [], curve.get("moment") or [],
                         cells=cells, spacing=cal.scene.lattice.spacing,
                         margin=int(curve.get("margin") or max(2, cells // 5)))


def _stiffness_matrix(cal: Calibration) -> dict[str, Any] | None:
    """``metrics["stiffness_matrix"]``: the 3x3 K at small curvature fitted to the interior
    samples of every calibration load (:func:`rodlaw.estimators.stiffness_matrix_from_inverses`:
    the cells of the reference's interior margin left out at both ends, the clamp's and the
    tip's boundary layers), with its bands and couplings; ``{"note"}`` where it cannot be
    fitted (the message says which direction no load excites). None: planar, or no frames
    measured (no twist, so no 3x3 law)."""
    from rodlaw.estimators import stiffness_matrix_from_inverses

    scene = cal.scene
    if cal.plane is not None or not scene.measurement.frames:
        return None
    h = scene.lattice.spacing
    margin = max(2, scene.lattice.cells // 5)  # as the references' interior cuts
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            fit = stiffness_matrix_from_inverses(
                cal.inverses, s_min=margin * h, s_max=cal.length - margin * h)
    except ValueError as exc:
        return {"K": None, "note": f"not fitted: {exc}"}
    out = fit.to_dict()
    out["s_range"] = [margin * h, cal.length - margin * h]
    out["warnings"] = [str(w.message) for w in caught]
    return out


def _same_law(a: Any, b: Any, samples: list[Any]) -> bool:
    """Two laws of one axis equal to round-off (1e-9 of the moment range) at its samples."""
    k = np.concatenate([np.asarray(x.kappa, dtype=float) for x in samples])
    ma, mb = (np.asarray(law.moment(k), dtype=float) for law in (a, b))
    scale = float(np.max(np.abs(ma), initial=0.0))
    return bool(np.all(np.abs(ma - mb) <= 1e-9 * max(scale, 1e-300)))


def _loo_output_error_laws(cal: Calibration, scene: Scene, oe_fit: Any, oef_fit: Any
                           ) -> dict[str, dict[str, Any]]:
    """The leave-one-load-out shape errors of the output-error laws that were fitted: the
    law family refitted in full, the per-cell field at its chosen penalty (its size)."""
    out: dict[str, dict[str, Any]] = {}
    if oe_fit is not None:
        out[OUTPUT_ERROR] = _loo_refits(
            cal, scene, OUTPUT_ERROR, float(len(oe_fit.params)),
            lambda rest: _fit_output_error(oe_fit.family, [cal.measured[j] for j in rest],
                                           [cal.inverses[j] for j in rest]).law)
    if oef_fit is not None:
        out[OUTPUT_ERROR_FIELD] = _loo_refits(
            cal, scene, OUTPUT_ERROR_FIELD, float(oef_fit.effective_parameters),
            lambda rest: _fit_output_error_field(scene, [cal.measured[j] for j in rest],
                                                 oef_fit.penalty, oef_fit.model).to_law())
    return out


def _shared_cv(cal: Calibration, reports: dict[str, dict[str, Any]],
               checks: dict[str, dict[str, Any]]
               ) -> tuple[dict[str, dict[str, Any]] | None, str | None]:
    """:func:`rodlaw.estimators.shared_cv_scores` of the candidates the law check does not
    exclude, on the primary axis's samples: (scores, None), or (None, why) when the samples
    cannot make the shared folds."""
    from rodlaw.estimators import shared_cv_scores

    scored = {name: by_axis[cal.primary] for name, by_axis in reports.items()
              if not checks[name]["excluded"]}
    with warnings.catch_warnings(record=True) as caught:  # refits on part of the data
        warnings.simplefilter("always")
        try:
            scores = shared_cv_scores(scored, cal.samples[cal.primary])
        except ValueError as exc:
            note = f"the cross-validation on shared folds was not used: {exc}"
            log.warning("%s", note)
            return None, note
    notes: list[str] = []
    _fold_warnings(caught, "refitted on shared folds", notes)
    for entry in scores.values():
        entry["warnings"] = notes
        if entry["excluded"]:
            log.warning("%s", entry["excluded"])
    return scores, None


def _shape_rule_blocker(cal: Calibration, scene: Scene) -> str | None:
    """Why the selection by leave-one-load-out shape error cannot be used (None: it can): a
    calibration load without which a fitted bending law is not calibrated (the other loads'
    largest |curvature| about that axis below :data:`LOO_MIN_CURVATURE_FRACTION` of all the
    loads')."""
    window = scene.fit_window()
    for axis in cal.fit_axes:
        peak = [float(np.max(np.abs(trim_samples(inv.axes[axis], window).kappa), initial=0.0))
                if axis in inv.axes else 0.0 for inv in cal.inverses]
        top = max(peak)
        for k in range(len(peak)):
            rest = max(p for j, p in enumerate(peak) if j != k)
            if not rest >= LOO_MIN_CURVATURE_FRACTION * top:
                return (f"the selection by leave-one-load-out shape error was not used: "
                        f"calibration load {k + 1} alone bends the rod about {axis} (the other "
                        f"loads reach |curvature| <= {rest:.3g}, below "
                        f"{LOO_MIN_CURVATURE_FRACTION:g} of its {peak[k]:.3g}), so leaving it "
                        "out leaves that law uncalibrated; add a second calibration load that "
                        "bends the rod about that axis")
    return None


def _effective_parameters(est: Any, report: Any) -> float:
    """The effective number of parameters of a fitted estimator: its
    ``n_effective_parameters_`` (a law along s), else its coefficient count."""
    n_eff = getattr(est, "n_effective_parameters_", None)
    return float(n_eff) if n_eff is not None else float(report.n_coefficients)


def _loo_shape_scores(cal: Calibration, scene: Scene, fitted: dict[str, dict[str, Any]],
                      reports: dict[str, dict[str, Any]], checks: dict[str, dict[str, Any]],
                      gj: float | None, per_axis: dict[str, str] | None = None
                      ) -> dict[str, dict[str, Any]]:
    """Per fitted estimator, its leave-one-load-out shape error (the selection's score).

    For each calibration load k, the estimator is refitted (same options) on the samples of
    the other loads, and the forward rod with that law predicts load k at its measured
    stations (the validation's solver settings); the error of load k is the RMS of
    ``|c_i - r(s_i)| / L`` over the measured centerline. The score is the mean over k, with
    the standard error of that mean (``std(ddof=1) / sqrt(K)``). A law the law check excludes
    is not scored (it is never selected); a refit or a held-out prediction that fails leaves
    the estimator without a score, with the reason (``excluded``). A refit law that the law
    check excludes is predicted with the bounded effort (:data:`EXCLUDED_METHOD`). rodlaw's
    warnings of the refits and held-out predictions are recorded in the entry (``warnings``),
    not raised: they concern a law fitted to part of the data, not the study's laws.

    Returns
    -------
    dict of str to dict
        ``{"score", "std_error", "effective_parameters", "excluded", "folds", "warnings"}``;
        ``folds`` the error of each held-out load that was predicted, in units of L.
    """
    out: dict[str, dict[str, Any]] = {}
    for name, by_axis in fitted.items():
        eff = _effective_parameters(by_axis[cal.primary], reports[name][cal.primary])
        entry: dict[str, Any] = {"score": None, "std_error": None,
                                 "effective_parameters": eff, "excluded": None, "folds": [],
                                 "warnings": []}
        out[name] = entry
        if checks[name]["excluded"]:
            entry["excluded"] = "not scored: the law check excludes it"
            continue
        families = (per_axis if name == PER_AXIS and per_axis
                    else {a: name for a in cal.fit_axes})  # each axis refitted as chosen
        errors: list[float] = []
        for k, load in enumerate(scene.calibration):
            why = None
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                try:
                    rod, bounded = _held_out_rod(families, k, cal, scene, gj, reports)
                except (ValueError, RuntimeError, ArithmeticError) as exc:
                    why = (f"its refit without calibration load {k + 1} failed: "
                           f"{type(exc).__name__}: {_short_error(str(exc))}")
                else:
                    m = cal.measured[k]
                    sol, err = _stable_prediction(rod, load, m.s, bounded)
                    if sol is None:
                        why = (f"its prediction of calibration load {k + 1} from the other "
                               f"loads failed: {_short_error(str(err))}")
                    else:
                        errors.append(_rms(centerline_error((m.s, m.points), sol,
                                                            length=cal.length)[1]))
            _fold_warnings(caught, f"without calibration load {k + 1}", entry["warnings"])
            if why is not None:
                entry["excluded"] = why
                log.warning("%s: %s", name, why)
                break
            entry["folds"].append(errors[-1])
        if entry["excluded"] is None:
            e = np.asarray(errors, dtype=float)
            entry["score"] = float(e.mean())
            entry["std_error"] = float(e.std(ddof=1) / math.sqrt(e.size))
    return out


def _loo_refits(cal: Calibration, scene: Scene, name: str, effective: float,
                refit: Callable[[list[int]], Any]) -> dict[str, Any]:
    """A law fitted to the centerlines (output-error): its leave-one-load-out shape error (as
    :func:`_loo_shape_scores`), ``refit(rest)`` giving the law refitted through the forward
    solver to the centerlines of the calibration loads ``rest``, load k then predicted."""
    from rodlaw.rod import Rod

    entry: dict[str, Any] = {"score": None, "std_error": None,
                             "effective_parameters": effective,
                             "excluded": None, "folds": [], "warnings": []}
    for k, load in enumerate(scene.calibration):
        rest = [j for j in range(len(cal.measured)) if j != k]
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                law = refit(rest)
            except (ValueError, RuntimeError, ArithmeticError) as exc:
                entry["excluded"] = (f"its refit without calibration load {k + 1} failed: "
                                     f"{type(exc).__name__}: {_short_error(str(exc))}")
                break
            m = cal.measured[k]
            sol, err = _stable_prediction(Rod(length=cal.length, bending=(law, law)),
                                          load, m.s)
        _fold_warnings(caught, f"without calibration load {k + 1}", entry["warnings"])
        if sol is None:
            entry["excluded"] = (f"its prediction of calibration load {k + 1} from the other "
                                 f"loads failed: {_short_error(str(err))}")
            break
        entry["folds"].append(_rms(centerline_error((m.s, m.points), sol,
                                                    length=cal.length)[1]))
    if entry["excluded"] is None:
        e = np.asarray(entry["folds"], dtype=float)
        entry["score"] = float(e.mean())
        entry["std_error"] = float(e.std(ddof=1) / math.sqrt(e.size))
    else:
        log.warning("%s: %s", name, entry["excluded"])
    return entry


def _fold_warnings(caught: list[warnings.WarningMessage], where: str, notes: list[str]
                   ) -> None:
    """rodlaw's warnings of a refit on part of the data (``where``, e.g. "without calibration
    load 2") into ``notes`` (once each); others warned again."""
    for w in caught:
        if getattr(w.category, "__module__", "").startswith("rodlaw"):
            text = f"{where}: {w.category.__name__}: {w.message}"
            if text not in notes:
                notes.append(text)
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)


def _held_out_rod(families: Mapping[str, str], k: int, cal: Calibration, scene: Scene,
                  gj: float | None, reports: Mapping[str, Mapping[str, Any]]
                  ) -> tuple[Any, bool]:
    """The rod of the estimator ``families[axis]`` of each axis refitted without calibration
    load ``k`` at the size it chose on all the loads (``reports``: the full fits;
    :func:`rodlaw.estimators.service.pinned_options`, as the shared law-space folds do: the
    candidate is a family at its size, and a refit on the loads left, e.g. a pure moment
    whose curvature barely varies, cannot choose a size the full data do not support), and
    whether the law check excludes the refitted law (its prediction then gets the bounded
    effort)."""
    from rodlaw.estimators.service import pinned_options
    from rodlaw.rod import LinearLaw, Rod

    window = scene.fit_window()
    samples = {axis: [smp for _, smp in _informative(
        [(j, trim_samples(inv.axes[axis], window)) for j, inv in enumerate(cal.inverses)
         if j != k and axis in inv.axes])] for axis in ("bend1", "bend2", "twist")}
    laws, infos = {}, {}
    for axis in cal.fit_axes:
        if not samples[axis]:
            raise ValueError(f"no other calibration load bends the rod about {axis}")
        name = families[axis]
        pinned = {o: v for o, v in pinned_options(name, reports[name][axis]).items()
                  if o != "odd"}  # odd as in the full fit: the scene's
        est, infos[axis] = _fit_axis(name, scene.odd, samples[axis], pinned)
        laws[axis] = _to_law(est, f"{name} ({axis})")
    bounded = bool(_law_checks(laws, infos, samples, list(cal.fit_axes))["excluded"])
    law1 = laws.get("bend1", laws.get("bend2"))
    law2 = laws.get("bend2", laws.get("bend1"))
    gj_k = (_torsion_gj(samples["twist"]) or gj) if cal.plane is None else gj
    ei0 = infos[cal.primary]["stiffness_at_zero"]
    if gj_k is None:  # as the validation's rods: GJ = the bending stiffness at zero
        gj_k = ei0 if math.isfinite(ei0) and ei0 > 1e-12 else 1e-12
    return Rod(length=cal.length, bending=(law1, law2),
               torsion=laws.get("twist") or LinearLaw(gj_k)), bounded


def validate(fits: Fits, scene: Scene, *, timer: Timer | None = None,
             progress: Progress | None = None,
             on_load: Callable[..., None] | None = None) -> Validation:
    """Step 5: solve the lattice under each validation load and compare the predictions.

    ``on_load`` is called after each validation load ``i`` (0-based) with ``(i, (s, points),
    predictions, best_ei, uniform)``: the lattice's centerline, each estimator's prediction
    (name to solution, None: failed), the best uniform law's EI and its prediction (None:
    failed); the study draws that load's centerline chart meanwhile.

    Raises
    ------
    StudyConvergenceError
        A validation lattice solve did not converge.
    """
    timer, say = timer or Timer(), progress or _quiet
    cal = fits.calibration
    say(f"[4/6] validating on {len(scene.validation)} load(s): lattice and rod predictions")
    with timer("lattice"):
        val_eqs = tuple(_solve_validation_lattice(cal.lattice, ld,
                                                  _describe_load("validation", i, ld))
                        for i, ld in enumerate(scene.validation))
    centerlines = tuple(veq.centerline() for veq in val_eqs)
    names = fits.names
    acc = _Accumulator(names)
    with timer("validate"):
        rods, torsion_note = _rods(fits)
        gj = fits.torsion_gj
        gj_ratio = _uniform_ratios(cal, gj)
        for i, (ld, veq) in enumerate(zip(scene.validation, val_eqs, strict=True)):
            _validate_load(i, ld, veq, centerlines[i], fits, rods, gj_ratio, acc)
            if on_load is not None:
                on_load(i, centerlines[i], {n: p[-1] for n, p in acc.predictions.items()},
                        acc.baselines[-1]["best_uniform"]["EI"], acc.uniform[-1])
        for name in names:
            for row, base in zip(acc.rows[name], acc.baselines, strict=True):
                best = base["best_uniform"]["centerline_rms_error"]
                rms = row["centerline_rms_error"]
                row["ratio_to_best_uniform"] = (rms / best if rms is not None and best
                                                else None)
    oe_rows, oe_sols, oef_rows, oef_sols = None, None, None, None
    if fits.output_error is not None:  # the output-error law against the validation lattices
        with timer("validate"):
            oe_rows, oe_sols = _validate_output_law(fits.output_error.law, OUTPUT_ERROR,
                                                    scene, centerlines, acc, cal.length)
        if not fits.output_error.success:
            acc.failures.append(f"the output-error estimation "
                                f"({fits.output_error_entry['family']}) did not converge: "
                                f"{fits.output_error_entry['message']}")
    if fits.output_error_field is not None:
        with timer("validate"):
            oef_rows, oef_sols = _validate_output_law(
                fits.output_error_field.to_law(), OUTPUT_ERROR_FIELD, scene, centerlines, acc,
                cal.length)
    return Validation(equilibria=val_eqs, centerlines=centerlines, predictions=acc.predictions,
                      rows=acc.rows, own_failures=acc.own_failures, baselines=acc.baselines,
                      uniform=acc.uniform, output_error_rows=oe_rows, failures=acc.failures,
                      torsion_note=torsion_note, output_error_predictions=oe_sols,
                      output_error_field_rows=oef_rows,
                      output_error_field_predictions=oef_sols)


class _Accumulator:
    """The validation's results as they are built, load by load."""

    def __init__(self, names: list[str]) -> None:
        self.predictions: dict[str, list[Any]] = {name: [] for name in names}
        self.rows: dict[str, list[dict[str, Any]]] = {name: [] for name in names}
        self.own_failures: dict[str, list[str]] = {name: [] for name in names}
        self.baselines: list[dict[str, Any]] = []
        self.uniform: list[Any] = []
        self.failures: list[str] = []


def _rods(fits: Fits) -> tuple[dict[str, Any], str | None]:
    """The rod of each fitted estimator, and the note when the torsion law is assumed."""
    from rodlaw.rod import LinearLaw, Rod

    cal = fits.calibration
    gj = fits.torsion_gj
    note = None
    rods = {}
    for name in fits.names:
        by_axis = fits.laws[name]
        law1 = by_axis.get("bend1", by_axis.get("bend2"))
        law2 = by_axis.get("bend2", by_axis.get("bend1"))
        ei0 = fits.reports[name][cal.primary].stiffness_at_zero
        if gj is None and cal.plane is None:
            note = ("no twist was measured in calibration (measure frames under a load that "
                    "twists the rod): the torsion law is taken linear with GJ = the bending "
                    "stiffness at zero; the 3-D predictions rest on that assumption")
        tors = by_axis.get("twist") or LinearLaw(
            gj if gj is not None else (ei0 if math.isfinite(ei0) and ei0 > 1e-12 else 1e-12))
        rods[name] = Rod(length=cal.length, bending=(law1, law2), torsion=tors)
    return rods, note


def _none_errors(why: str) -> dict[str, Any]:
    return {"centerline_rms_error": None, "centerline_max_error": None, "error": why}


def _validate_load(i: int, ld: LoadSpec, veq: Any, sc: tuple[np.ndarray, np.ndarray],
                   fits: Fits, rods: dict[str, Any], gj_ratio: tuple[float, float],
                   acc: _Accumulator) -> None:
    """Validation load ``i``: every estimator's prediction, and the uniform baselines."""
    cal = fits.calibration
    s, c = sc
    ei_h = cal.reference["EI_interior"]
    load_keys = {"force": list(ld.force), "moment": list(ld.moment), "follower": ld.follower}
    entry: dict[str, Any] = {**load_keys, "lattice": _lattice_summary(veq)}
    limit = _lattice_limit(veq)
    entry["beyond_limit"] = None
    if limit is not None:  # no lattice equilibrium: each law must say so too
        _validate_beyond_limit(i, ld, sc[0], fits, rods, acc, entry, load_keys, limit)
        return
    why = _reference_failure(veq)
    entry["failed"] = why
    if why is not None:  # nothing to compare with: no prediction, no error reported
        acc.failures.append(f"validation load {i + 1}: {why}")
        log.error("validation load %d failed: %s", i + 1, why)
        entry.update({"model": None, "best_uniform": {"EI": None, "evaluations": 0,
                                                      **_none_errors(why)},
                      "homogenized": {"EI": ei_h, **_none_errors(why)}})
        acc.baselines.append(entry)
        acc.uniform.append(None)
        for name in fits.names:
            acc.rows[name].append({**load_keys, "converged": False,
                                   "failed": f"the validation failed: {why}",
                                   "error": f"not predicted: {why}",
                                   "centerline_rms_error": None,
                                   "centerline_max_error": None, "tip_error": None})
            acc.predictions[name].append(None)
        return
    tip = veq.section_frames().rotations[-1]  # the lattice's tip section, from the clamp's
    entry["tip_rotation_angle"] = float(np.linalg.norm(_rotation_vector(tip)))
    for name in fits.names:
        row: dict[str, Any] = dict(load_keys)
        excluded = fits.checks[name]["excluded"]
        sol, err = _stable_prediction(rods[name], ld, s, bounded=bool(excluded))
        if excluded:  # predicted all the same, with a bounded effort: the row says so
            row["effort"] = _bounded_effort(excluded)
            if sol is None:
                err = (f"{err} (predicted with the bounded effort of a law excluded from the "
                       f"selection anyway: {EXCLUDED_METHOD} only, rtol {EXCLUDED_RTOL:g}, "
                       f"atol {EXCLUDED_ATOL:g}, at most {EXCLUDED_MAX_STEPS} steps per "
                       "station, no collocation; it is excluded because "
                       f"{_short_error('; '.join(excluded))})")
        if sol is None:
            row.update({"converged": False, "failed": err, "error": err,
                        "centerline_rms_error": None, "centerline_max_error": None,
                        "tip_error": None})
            acc.own_failures[name].append(f"validation load {i + 1} failed: {err}")
            log.error("%s, validation load %d: the rod prediction failed: %s", name, i + 1,
                      err)
        else:
            e = centerline_error((s, c), sol, length=cal.length)[1]
            row.update({"converged": True, "failed": None, "centerline_rms_error": _rms(e),
                        "centerline_max_error": float(e.max()), "tip_error": float(e[-1]),
                        **_tip_rotation_error(sol, tip),
                        "model": sol.model, "method": sol.method, "stable": sol.stable})
            row.update(_extrapolation(sol, fits.estimators[name], cal.planar_axis))
        acc.predictions[name].append(sol)
        acc.rows[name].append(row)
    acc.uniform.append(_baselines(i, ld, s, c, cal, gj_ratio, entry, acc.failures))
    acc.baselines.append(entry)


def _validate_beyond_limit(i: int, ld: LoadSpec, s: np.ndarray, fits: Fits,
                           rods: dict[str, Any], acc: _Accumulator, entry: dict[str, Any],
                           load_keys: dict[str, Any], limit: dict[str, Any]) -> None:
    """Validation load ``i`` lies beyond the lattice's limit load: each law agrees when its
    rod reports that the load asks more moment than the law carries
    (:class:`rodlaw.rod.MomentLimitError`); a law that predicts an equilibrium, or fails
    otherwise, disagrees (its own failure, which excludes it from the selection). No
    centerline error exists on either side; the uniform (linear) laws are not compared."""
    why = "beyond the lattice's limit load (no equilibrium to compare with)"
    entry.update({"failed": None, "model": None,
                  "best_uniform": {"EI": None, "evaluations": 0, **_none_errors(why)},
                  "homogenized": {"EI": float(fits.calibration.reference["EI_interior"]),
                                  **_none_errors(why)}})
    agree: list[str] = []
    for name in fits.names:
        row, ok = _beyond_limit_row(rods[name], ld, s, bool(fits.checks[name]["excluded"]))
        row = {**load_keys, **row}
        if ok:
            agree.append(name)
        else:
            acc.own_failures[name].append(f"validation load {i + 1}: {row['failed']}")
        acc.predictions[name].append(None)
        acc.rows[name].append(row)
    entry["beyond_limit"] = {"lattice": limit, "agree": agree}
    log.info("validation load %d is beyond the lattice's limit load; the laws that say so "
             "too: %s", i + 1, ", ".join(agree) or "none")
    acc.uniform.append(None)
    acc.baselines.append(entry)


def _beyond_limit_row(rod: Any, ld: LoadSpec, s: np.ndarray, bounded: bool
                      ) -> tuple[dict[str, Any], bool]:
    """One law's row for a load beyond the lattice's limit, and whether it agrees (its rod
    reports the law's limit moment exceeded)."""
    from rodlaw.rod import MomentLimitError

    base = {"converged": False, "centerline_rms_error": None, "centerline_max_error": None,
            "tip_error": None}
    try:
        sol = _predict(rod, ld, s, bounded)
    except MomentLimitError as exc:
        return {**base, "beyond_limit": True, "failed": None,
                "limit_moment": exc.limit_moment, "demanded_moment": exc.demanded_moment,
                "load_factor": exc.load_factor,
                "error": f"beyond the law's limit, as the lattice: {_short_error(str(exc))}"
                }, True
    except (RuntimeError, ValueError, ArithmeticError) as exc:
        why = (f"the lattice has no equilibrium (beyond its limit load) and the rod failed "
               f"otherwise, without reaching the law's limit moment: {_short_error(str(exc))}")
        return {**base, "beyond_limit": False, "failed": why, "error": why}, False
    why = ("the rod predicts an equilibrium (its law carries this load) where the lattice has "
           f"none (beyond its limit load){'' if sol.stable is not False else ', unstable'}")
    return {**base, "beyond_limit": False, "failed": why, "error": why}, False


def _selected_tip_rotation(name: str | None, val: Validation) -> None:
    """``validation[i].tip_rotation_error`` (rad) and ``tip_rotation_relative``: the selected
    law's tip section against the lattice's (None where it has no prediction, or no law is
    selected; an output-error law's rows have none)."""
    rows = val.rows.get(name) if name is not None else None
    for i, base in enumerate(val.baselines):
        row = rows[i] if rows is not None else {}
        base["tip_rotation_error"] = row.get("tip_rotation_error")
        base["tip_rotation_relative"] = row.get("tip_rotation_relative")


def _rotation_vector(r: np.ndarray) -> np.ndarray:
    from rodlaw.lattice import rotation_vector

    return np.asarray(rotation_vector(r), dtype=float)


def _tip_rotation_error(sol: Any, tip: np.ndarray) -> dict[str, float]:
    """The rod's tip section against the lattice's: ``tip_rotation_error``, the angle (rad)
    of the rotation between them (each from its clamp frame), and ``tip_rotation_relative``,
    that over the lattice's tip rotation angle. The lattice's tip section also turns by its
    shear angle, which an unshearable rod does not have (a floor of about 1e-3 rad under a
    tip force of the paper's size)."""
    frames = np.asarray(sol.frames, dtype=float)
    rod_tip = frames[-1] @ frames[0].T  # from the rod's clamp frame, as the lattice's
    err = float(np.linalg.norm(_rotation_vector(rod_tip.T @ tip)))
    angle = float(np.linalg.norm(_rotation_vector(tip)))
    return {"tip_rotation_error": err,
            "tip_rotation_relative": err / angle if angle > 0 else math.nan}


def _bounded_effort(excluded: list[str]) -> dict[str, Any]:
    """A validation row's ``effort`` for a law the law check excludes anyway."""
    return {"bounded": True, "method": EXCLUDED_METHOD, "rtol": EXCLUDED_RTOL,
            "atol": EXCLUDED_ATOL, "max_steps": EXCLUDED_MAX_STEPS,
            "why": "the law is excluded from the selection by the law check whatever its "
                   "prediction (" + _short_error("; ".join(excluded)) + ")"}


def _baselines(i: int, ld: LoadSpec, s: np.ndarray, c: np.ndarray, cal: Calibration,
               gj_ratio: tuple[float, float], entry: dict[str, Any], failures: list[str]
               ) -> Any:
    """The best uniform and the homogenized law against load ``i`` (into ``entry``)."""
    ei_h = cal.reference["EI_interior"]
    try:
        base, usol = _best_uniform(ld, s, c, cal.length, ei_h, gj_ratio)
        hsol, herr = _stable_prediction(_uniform_rod(cal.length, ei_h, gj_ratio), ld, s)
        if hsol is None:
            raise RuntimeError(f"the homogenized law (EI_interior): {herr}")
    except (RuntimeError, ValueError) as exc:  # recorded, like a failed prediction
        failures.append(f"validation load {i + 1}: the uniform-law baseline failed: {exc}")
        log.error("validation load %d: the uniform-law baseline failed: %s", i + 1, exc)
        entry.update({"model": None, "best_uniform": {"EI": None, "evaluations": 0,
                                                      **_none_errors(str(exc))},
                      "homogenized": {"EI": ei_h, **_none_errors(str(exc))}})
        return None
    eh = centerline_error((s, c), hsol, length=cal.length)[1]
    entry.update({"model": usol.model, "best_uniform": base,
                  "homogenized": {"EI": ei_h, "centerline_rms_error": _rms(eh),
                                  "centerline_max_error": float(eh.max())}})
    return usol


def _validate_output_law(law: Any, name: str, scene: Scene,
                         centerlines: tuple[tuple[np.ndarray, np.ndarray], ...],
                         acc: _Accumulator, length: float
                         ) -> tuple[list[dict[str, Any]], list[Any]]:
    """An output-error law's prediction of each validation load: (rows, solutions); ``name``
    the candidate's (:data:`OUTPUT_ERROR`, :data:`OUTPUT_ERROR_FIELD`), listed among the laws
    that agree with a load beyond the lattice's limit where its rod reports the limit too."""
    from rodlaw.rod import Rod

    label = f"{name} law"
    rows: list[dict[str, Any]] = []
    sols: list[Any] = []
    for i, (ld, (s, c), base) in enumerate(zip(scene.validation, centerlines, acc.baselines,
                                                strict=True)):
        row: dict[str, Any] = {"force": list(ld.force), "moment": list(ld.moment)}
        if base.get("beyond_limit"):  # no lattice equilibrium: the law must say so too
            beyond, agrees = _beyond_limit_row(Rod(length=length, bending=(law, law)), ld, s,
                                               False)  # a row that disagrees excludes it
            row.update(beyond)
            if agrees:
                base["beyond_limit"]["agree"].append(name)
            sols.append(None)
            rows.append(row)
            continue
        if base["failed"] is not None:
            sols.append(None)
            row.update({"converged": False, "failed": "the validation failed: "
                        + base["failed"], "error": f"not predicted: {base['failed']}",
                        "centerline_rms_error": None, "centerline_max_error": None})
            rows.append(row)
            continue
        sol, err = _stable_prediction(Rod(length=length, bending=(law, law)), ld, s)
        sols.append(sol)
        if sol is None:
            acc.failures.append(f"validation load {i + 1}: the {label}'s prediction failed: "
                                f"{err}")
            row.update({"converged": False, "failed": err, "error": err,
                        "centerline_rms_error": None, "centerline_max_error": None})
            log.error("%s, validation: the rod prediction failed: %s", label, err)
        else:
            e = centerline_error((s, c), sol, length=length)[1]
            best = base["best_uniform"]["centerline_rms_error"]
            row.update({"converged": True, "failed": None, "centerline_rms_error": _rms(e),
                        "centerline_max_error": float(e.max()),
                        "ratio_to_best_uniform": _rms(e) / best if best else None})
        rows.append(row)
    return rows, sols


def ground_truth(cal: Calibration, fits: Fits, *, timer: Timer | None = None,
                 progress: Progress | None = None) -> GroundTruth:
    """Step 6: the inverse's samples and each law against the lattice's own sections
    (section-frame curvature and section resultants, computed once per calibration load), and
    the lattice's section law per cut from them (``reference.section_law_per_cut``, on every
    scene: a few array operations on the sections already computed)."""
    timer, say = timer or Timer(), progress or _quiet
    say("[5/6] ground truth: inverse samples against the lattice's sections")
    with timer("ground_truth"):
        sections = [(*eq.section_curvature(), eq.section_resultants().moment_body)
                    for eq in cal.equilibria]
        cells = cal.scene.lattice.cells
        truth = _ground_truth(sections, list(cal.inverses), list(cal.fit_axes), cells)
        section_law = {name: _section_law_error(fits.estimators[name][cal.primary], sections,
                                                cal.primary, cells)
                       for name in fits.names}
        per_cut = _section_law_per_cut(sections, list(cal.fit_axes), cal.primary)
    return GroundTruth(truth=truth, section_law=section_law,
                       reference={"section_law_per_cut": per_cut})


def select_estimator(fits: Fits, val: Validation) -> dict[str, Any]:
    """``metrics["selected"]`` (:func:`rodlaw.estimators.select` with the study's rule): a
    failed fit or validation prediction, EI(0) <= 0 or a non-monotone law excludes."""
    from rodlaw.estimators import DEFAULT_RULE, select
    from rodlaw.estimators.service import MIN_SHAPE_LOADS, SHAPE_RULE, SHARED_CV_RULE

    cal = fits.calibration
    exclusions = {name: [f"the fit failed: {why}"] for name, why in fits.failures.items()}
    for name in fits.names:
        exclusions[name] = fits.checks[name]["excluded"] + [
            f"its prediction of {_short_error(why)} (the validation rows hold the whole "
            "message)" if len(why) > 200 else f"its prediction of {why}"
            for why in val.own_failures[name]]
    reports: dict[str, Any] = {name: fits.reports[name][cal.primary] for name in fits.names}
    order = list(cal.scene.estimators) + [n for n in fits.names if n == PER_AXIS]
    if fits.output_error is not None and (fits.shape_scores is not None
                                          or fits.cv_scores is not None):
        order.append(OUTPUT_ERROR)  # a candidate of the rules that score every candidate
        oe = fits.output_error_entry
        reports[OUTPUT_ERROR] = {"chosen": f"{oe['family']} (fitted to the centerlines "
                                           "through the forward solver)",
                                 "n_coefficients": len(oe["params"])}
        why = [] if oe["success"] else [f"it did not converge: {oe['message']}"]
        why += [f"its prediction of {row['failed']}" for row in val.output_error_rows or []
                if row.get("failed") and not str(row["failed"]).startswith("the validation")]
        if fits.shape_scores is None:
            why.append("it is fitted to the shapes, not to the samples, so it has no score on "
                       "the shared law-space folds (it is a candidate of the selection by "
                       f"shape, with {MIN_SHAPE_LOADS} or more calibration loads)")
        exclusions[OUTPUT_ERROR] = why
    if fits.output_error_field is not None and fits.shape_scores is not None:
        order.append(OUTPUT_ERROR_FIELD)
        oef = fits.output_error_field_entry
        reports[OUTPUT_ERROR_FIELD] = {
            "chosen": (f"{oef['description']} fitted to the centerlines through the forward "
                       f"solver, penalty {oef['penalty']:.3g} ({oef['penalty_rule']}; "
                       f"{oef['effective_parameters']:.3g} effective parameters)"),
            "n_coefficients": len(oef["stiffness_profile"]["EI"])}
        exclusions[OUTPUT_ERROR_FIELD] = [
            f"its prediction of {row['failed']}" for row in val.output_error_field_rows or []
            if row.get("failed") and not str(row["failed"]).startswith("the validation")]
    oef_note = fits.output_error_field_entry.get("note", "")
    if fits.output_error_field is None and fits.shape_scores is not None \
            and oef_note.startswith("the fit failed"):  # listed with its reason, not dropped
        order.append(OUTPUT_ERROR_FIELD)
        exclusions[OUTPUT_ERROR_FIELD] = [oef_note]
    if fits.shape_scores is not None:  # enough calibration loads: by predicted shape
        selected = select(reports, rule=SHAPE_RULE, exclusions=exclusions,
                          order=order, shape_scores=fits.shape_scores)
    elif fits.cv_scores is not None:  # fewer: every candidate on the same law-space folds
        selected = select(reports, rule=SHARED_CV_RULE, exclusions=exclusions,
                          order=order, shape_scores=fits.cv_scores)
        selected["scheme"] = next(iter(fits.cv_scores.values()), {}).get("scheme")
    else:
        selected = select(reports, rule=DEFAULT_RULE, exclusions=exclusions,
                          order=list(cal.scene.estimators))
    note = fits.shape_rule_note or fits.cv_note
    if note is not None:  # why a rule of more data was not used
        selected["rule_note"] = note
    if selected["estimator"] is None:
        log.error("no estimator selected: every candidate was excluded")
    else:
        for cand in selected["candidates"]:
            if cand["excluded"]:
                log.warning("%s is excluded from the selection: %s", cand["estimator"],
                            cand["excluded"])
    return selected


def _estimator_entry(name: str, fits: Fits, val: Validation, truth: GroundTruth
                     ) -> dict[str, Any]:
    cal = fits.calibration
    info = fits.reports[name][cal.primary].info()
    entry = {k: info[k] for k in ("stiffness_at_zero", "law_rms_residual", "complexity",
                                  "chosen")}
    entry["relative_to_EI_interior"] = (info["stiffness_at_zero"]
                                        / cal.reference["EI_interior"] - 1.0)
    entry.update({k: info[k] for k in ("cv_error", "cv_std_error", "n_coefficients",
                                       "fitted_range", "options", "n_samples")})
    entry["section_law_rms_error"] = truth.section_law[name]
    entry["fitted_axes"] = list(cal.fit_axes)
    if name == PER_AXIS:  # its axes' families, each at its own size
        entry["chosen"] = "; ".join(f"{a}: {e['estimator']}, {e['chosen']}"
                                    for a, e in fits.per_axis["axes"].items())
        entry["families"] = dict(fits.per_axis["families"])
    curve = cal.reference.get("section_law_curve")
    if curve is not None:  # a nonlinear lattice: the law against its own section law
        entry.update(_against_curve(fits.laws[name][cal.primary], info["fitted_range"], curve,
                                    cal))
    if set(fits.reports[name]) == {"bend1", "bend2", "twist"}:  # a 3-D law on every axis
        diag = [fits.reports[name][a].info()["stiffness_at_zero"]
                for a in ("bend1", "bend2", "twist")]
        entry["stiffness_matrix"] = {
            "K": np.diag(diag).tolist(),
            "note": "the estimator's laws at zero curvature, one per axis (no couplings); "
                    "the couplings are fitted in metrics.stiffness_matrix"}
    if len(cal.fit_axes) > 1:
        entry["axes"] = {a: r.info() for a, r in fits.reports[name].items()}
    elif cal.plane is None:  # 3-D with one axis calibrated (square section, checked above)
        other = "bend1" if cal.fit_axes[0] == "bend2" else "bend2"
        entry["axes_note"] = (f"only {cal.fit_axes[0]} was calibrated: the {other} law is the "
                              "same law (square section)")
    entry["law_check"] = fits.checks[name]["law_check"]
    est = fits.estimators[name][cal.primary]
    shapes, shape_result = _shape_identifiability(name, fits)
    profile = _stiffness_profile(est, info["stiffness_at_zero"], cal, shapes=shape_result)
    if profile is not None:
        entry["stiffness_profile"] = profile
    if _is_field(est):
        entry["identifiability"] = dict(getattr(est, "identifiability_", None) or {})
        if shapes is not None:  # what the centerlines themselves determine
            entry["identifiability"]["shapes"] = shapes
        n_eff = getattr(est, "n_effective_parameters_", None)
        entry["n_effective_parameters"] = float(n_eff) if n_eff is not None else None
    if fits.shape_scores is not None:  # the selection's leave-one-load-out shape error
        entry["leave_one_load_out"] = fits.shape_scores[name]
    entry["validation"] = val.rows[name]
    return entry


#: Curvatures per table of a law that is slow to evaluate cell by cell, in the shape
#: identifiability (:func:`rodlaw.estimators.identifiability_from_shapes`, ``tabulate``).
_SHAPE_TABLE = 257


def _shape_identifiability(name: str, fits: Fits) -> tuple[dict[str, Any] | None, Any]:
    """``estimators.<name>.identifiability.shapes``: what the calibration centerlines determine
    of the stiffness field of an estimator of a law along s
    (:func:`rodlaw.estimators.identifiability_from_shapes` at its fitted law, with the measured
    shapes: sigma = max(the scene's noise, the fitted rod's RMS residual on them)).

    Only for an estimator of a law along s on a scene whose lattice varies along s (a
    homogeneous scene's metrics stay as they were). Planar x-y scenes with dead loads; other
    scenes get ``{"run": False, "note": why}``. An estimator that takes the cell types (typed)
    is assessed in its own parameters (one stiffness per type); the others per cell. A law with
    its own fitted law per cell (tensor) is tabulated (``tabulate``: exact when the cells' laws
    are linear or one law times a factor); the advice (candidate extra loads) is computed for
    laws that are then fast to evaluate (``advise="fast"``; a table per cell would cost
    another ~0.15 s per candidate).

    Returns
    -------
    entry : dict or None
    result : ShapeIdentifiability or None
        For the stiffness profile's band (None: not assessed).
    """
    cal = fits.calibration
    scene = cal.scene
    est = fits.estimators[name][cal.primary]
    if scene.lattice.profile is None or not _is_field(est):
        return None, None
    why = None
    if cal.plane != "xy":
        why = ("the shapes' identifiability is assessed on planar x-y scenes only (the "
               "sensitivities of rodlaw.rod.planar_sensitivity); this scene is "
               + ("3-D" if cal.plane is None else f"planar in {cal.plane}"))
    elif any(ld.follower for ld in scene.calibration):
        why = "the shapes' identifiability needs dead calibration loads (a follower load is set)"
    law = fits.laws.get(name, {}).get(cal.primary)
    if why is None and law is None:
        why = "the estimator gave no law"
    if why is None and fits.checks.get(name, {}).get("excluded"):
        # its forward solves would fail slowly (a non-monotone law: ~9 s), for a law that is
        # never selected
        why = "not assessed: the law check excludes this law from the selection"
    if why is not None:
        return {"run": False, "note": why}, None
    from rodlaw.estimators import identifiability_from_shapes

    cells = int(scene.lattice.cells)
    kwargs: dict[str, Any] = {}
    types = scene.lattice.cell_types
    if types is not None and "cell_types" in _field_options(name, scene, cal.length):
        letters = sorted(set(types))
        kwargs["basis"] = np.array([[t == a for a in letters] for t in types], dtype=float)
        kwargs["labels"] = letters
    prof = getattr(est, "stiffness_profile_", None)
    if prof is not None and len(prof["EI"]) == cells:
        kwargs["stiffness"] = np.asarray(prof["EI"], dtype=float)
    try:
        res = identifiability_from_shapes(
            law, [(m.force, m.moment) for m in cal.measured], cal.measured[0].s,
            length=cal.length, noise=float(scene.measurement.noise),
            shapes=[m.points for m in cal.measured], n_cells=cells, tabulate=_SHAPE_TABLE,
            advise="fast", **kwargs)
    except (ValueError, RuntimeError, ArithmeticError) as exc:
        log.warning("%s: the shapes' identifiability could not be assessed: %s", name, exc)
        return {"run": False, "note": f"not assessed: {_short_error(str(exc))}"}, None
    return {"run": True, **res.to_dict()}, res


def _stiffness_profile(est: Any, ei0: float, cal: Calibration, shapes: Any = None
                       ) -> dict[str, Any] | None:
    """``estimators.<name>.stiffness_profile`` (DESIGN.md): EI per cell with its band.

    An estimator of a law along s gives its own (``stiffness_profile_``: the cell midpoints,
    the EI and band of each cell); a homogeneous one its stiffness at zero at every cell of the
    lattice (band ``[EI, EI]``: it has no variation along s), and only on a scene whose lattice
    varies along s (``[lattice] profile`` or ``sequence``), so that a homogeneous scene's
    metrics stay as they were. None: no profile to report.

    ``shapes`` (a :class:`rodlaw.estimators.ShapeIdentifiability` of the estimator, or None):
    the band becomes, per cell, the union of the estimator's own (sample) band and the band
    from the shapes (``band_source`` says which is wider; ``sample_band`` and ``shape_band``
    keep both), and ``identified`` requires both (``identified_from_samples`` the estimator's
    own).
    """
    if _is_field(est):
        prof = getattr(est, "stiffness_profile_", None)
        if prof is None:
            return None
        out = {"s": [float(v) for v in prof["s"]], "EI": [float(v) for v in prof["EI"]],
               "band": [[float(a), float(b)] for a, b in prof["band"]]}
        out.update({k: prof[k] for k in ("identified", "band_kind") if k in prof})
        if shapes is not None and len(shapes.band) == len(out["EI"]):
            _widen_by_shapes(out, shapes)
    elif cal.scene.lattice.profile is None:
        return None
    else:
        cells = cal.scene.lattice.cells
        edges = np.linspace(0.0, cal.length, cells + 1)
        out = {"s": [float(v) for v in 0.5 * (edges[:-1] + edges[1:])],
               "EI": [float(ei0)] * cells, "band": [[float(ei0), float(ei0)]] * cells,
               "band_kind": "a homogeneous law: its stiffness at zero at every cell (no "
                            "variation along s)"}
    error = _profile_error(out, cal)
    if error is not None:
        out["error_vs_reference"] = error
    return out


def _widen_by_shapes(out: dict[str, Any], shapes: Any) -> None:
    """The stiffness profile's band joined with the band from the shapes (in place)."""
    sample = np.asarray(out["band"], dtype=float)
    shape = np.asarray(shapes.band, dtype=float)
    wider = np.log(shape[:, 1] / shape[:, 0]) > np.log(sample[:, 1] / sample[:, 0])
    band = np.column_stack([np.minimum(sample[:, 0], shape[:, 0]),
                            np.maximum(sample[:, 1], shape[:, 1])])
    own = out.get("band_kind", "the estimator's own band")
    n = int(wider.sum())
    out["sample_band"] = out["band"]
    out["shape_band"] = [[float(a), float(b)] for a, b in shape]
    out["band"] = [[float(a), float(b)] for a, b in band]
    out["band_source"] = ["shape" if w else "sample" for w in wider]
    out["band_kind"] = (
        f"per cell the union of the sample band ({own}) and the shape band (linearized "
        f"{100 * shapes.level:.0f}% band of log EI from the calibration centerlines' exact "
        "sensitivities, sigma = max(noise, the fitted rod's RMS residual); "
        "identifiability.shapes): the shape band is the wider in "
        f"{n} of {wider.size} cells")
    if "identified" in out:
        out["identified_from_samples"] = list(out["identified"])
        out["identified"] = [bool(a and b) for a, b in zip(out["identified"],
                                                           shapes.identified, strict=True)]


def _profile_error(profile: dict[str, Any], cal: Calibration) -> dict[str, Any] | None:
    """Per-cell EI against ``EI_interior * profile`` (``reference.profile``): relative RMS over
    all cells and over the interior ones (None: no profile, or not one value per cell)."""
    factors = cal.reference.get("profile")
    ei = np.asarray(profile["EI"], dtype=float)
    if factors is None or ei.size != len(factors):
        return None
    ref = cal.reference.get("EI_interior_homogeneous", cal.reference["EI_interior"]) * \
        np.asarray(factors, dtype=float)
    rel = ei / ref - 1.0
    cells = ei.size
    margin = max(2, cells // 5)
    inner = rel[margin:cells - margin] if cells > 2 * margin else rel
    return {"rms_relative": _rms(rel), "rms_relative_interior": _rms(inner),
            "max_relative": float(np.max(np.abs(rel))), "interior_margin_cells": margin,
            "reference": "reference.EI_interior_homogeneous x reference.profile, per cell"}


def to_metrics(cal: Calibration, fits: Fits, val: Validation, truth: GroundTruth
               ) -> dict[str, Any]:
    """The content of ``metrics.json`` (DESIGN.md schema; ``timings`` filled on writing)."""
    scene = cal.scene
    selected = select_estimator(fits, val)
    _selected_tip_rotation(selected["estimator"], val)
    failures = list(val.failures)
    if selected["estimator"] is None:
        failures.append("every estimator was excluded from the selection (see "
                        "selected.candidates): no law is selected")
    models = sorted({row["model"] for rows in val.rows.values() for row in rows
                     if row.get("model")} | {b["model"] for b in val.baselines if b["model"]})
    oe_entry = dict(fits.output_error_entry)
    oef_entry = dict(fits.output_error_field_entry)
    if val.output_error_field_rows is not None:
        oef_entry["validation"] = val.output_error_field_rows
    if val.output_error_rows is not None:
        oe_entry["validation"] = val.output_error_rows
    gj = fits.torsion_gj
    versions = _versions()
    return {
        "rodlaw_version": versions["rodlaw-study"], "versions": versions,
        "scene": scene.to_dict(), "scene_source": scene.source,
        "model": ("planar" if cal.plane else "3d"), "models": models, "plane": cal.plane,
        "reference": {**cal.reference, **truth.reference},
        "estimators": {name: _estimator_entry(name, fits, val, truth) for name in fits.names},
        "selected": selected,
        "validation": val.baselines,
        "calibration": [{**ld.to_dict(), "lattice": _lattice_summary(eq),
                         "inverse": {"model": inv.model, "method": inv.method,
                                     "stations": int(np.size(inv.s))}}
                        for ld, eq, inv in zip(scene.calibration, cal.equilibria, cal.inverses,
                                               strict=True)],
        "ground_truth": truth.truth,
        "output_error": oe_entry,
        "output_error_field": oef_entry,
        "per_axis": {k: v for k, v in fits.per_axis.items() if k != "families"},
        "stiffness_matrix": _stiffness_matrix(cal),
        "torsion": ({"GJ": gj, "source": "twist samples" if gj is not None else "assumed",
                     "note": val.torsion_note} if cal.plane is None else None),
        "tolerances": {"lattice_rtol": 1e-10, "rod_rtol": ROD_RTOL, "rod_atol": ROD_ATOL,
                       "uniform_xtol": UNIFORM_XTOL, "inverse_method": INVERSE_METHOD,
                       "noise_seed": scene.measurement.seed,
                       "max_centerline_stretch": MAX_CENTERLINE_STRETCH},
        "converged": not failures,
        "failures": failures,
        "timings": {},
    }


def compute_study(scene: Scene, *, timer: Timer | None = None, progress: Progress | None = None,
                  on_fit: Callable[[Calibration, Fits], None] | None = None) -> Study:
    """Steps 1-6 in this process, nothing written (``on_fit`` is called after the fits)."""
    timer = timer or Timer()
    cal = calibrate(scene, timer=timer, progress=progress)
    fits = fit(cal, scene, timer=timer, progress=progress)
    if on_fit is not None:
        on_fit(cal, fits)
    val = validate(fits, scene, timer=timer, progress=progress)
    truth = ground_truth(cal, fits, timer=timer, progress=progress)
    return Study(scene, cal, fits, val, truth, to_metrics(cal, fits, val, truth))


# ----------------------------------------------------------------------------- the study
@contextmanager
def _one_blas_thread() -> Iterator[None]:
    """One BLAS thread while the study computes (:mod:`threadpoolctl`, a dependency of
    scikit-learn): its matrices are tiny, and a threaded BLAS only competes with the chart
    helper process for the cores, its idle threads spinning (the fits took several times longer
    on 2 cores under load). The results are the same."""
    import scipy.linalg  # noqa: F401  (loads scipy's BLAS, so that it is limited too)
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"):
        yield


def _check_out(final: Path) -> None:
    """The output folder, before any work: ValueError naming ``out`` and what to change.

    It must not be the current folder or one of its parents, exist as a file, lie below a file,
    or be an existing folder that does not hold a previous study (it would be replaced); the
    folder it is built in (its nearest existing parent) must be writable.
    """
    from rodlaw.core import check_output

    here = Path.cwd()
    if final == here or final in here.parents:
        raise ValueError(f"out {str(final)!r} is the current folder or one of its parents: it "
                         "would be replaced; give a folder of its own (e.g. rodlaw-out/NAME)")
    check_output(final, name="out", folder=True)  # a file, below a file, not writable
    if final.is_dir() and any(final.iterdir()) and not (final / "metrics.json").is_file():
        raise ValueError(
            f"out {str(final)!r} is a folder that does not hold a previous rodlaw study "
            "(no metrics.json): it would be replaced, so choose another --out or empty it")



def run_study(scene: Scene | str | os.PathLike[str], out: str | os.PathLike[str] | None = None,
              render: bool = True, progress: Progress | None = None) -> StudyResult:
    """Run the validation study of a scene and write its results.

    Parameters
    ----------
    scene : Scene, or a built-in scene name or TOML path (:func:`load_scene`)
    out : path-like, optional
        Output folder (default ``rodlaw-out/<scene name>``). It is built in a temporary folder
        beside it and renamed into place when complete: a failed run leaves a previous result
        untouched. An existing folder is replaced only if it is empty or holds a previous
        study (a ``metrics.json``).
    render : bool
        Render the deformed lattices to PNG (off screen, pyvista). VTK files and charts are
        written either way.
    progress : callable, optional
        Called with a short message at each step (default: log at INFO level).

    Returns
    -------
    StudyResult

    Raises
    ------
    SceneError
        A bad scene, or one the pipeline cannot run (e.g. a law no load calibrates).
    StudyConvergenceError
        A lattice solve did not converge, or no estimator could be fitted (nothing is
        written).
    CalibrationShapeError
        A calibration shape the study cannot use (a :class:`StudyConvergenceError`): its
        centerline stretches by more than :data:`MAX_CENTERLINE_STRETCH` of L, or the inverse
        cannot invert it (nothing is written).
    ValueError
        An unusable ``out`` (checked before any work; the message says what to change).

    Notes
    -----
    Selection (``metrics["selected"]``, :func:`select_estimator`) never picks an estimator
    whose fit or any validation prediction failed, whose stiffness at zero is not positive,
    or whose law is not monotone on its fitted range unless the calibration samples show that
    maximum (a kink); each candidate says why it was excluded. With none left,
    ``selected.estimator`` is None and the study failed (``converged`` False; the outputs are
    still written).
    """
    from .report import StudyOutput

    t_start, timer, say = time.perf_counter(), Timer(), progress or _quiet
    with StudyOutput(render=render) as output:  # the chart helper starts with the study
        scene = scene if isinstance(scene, Scene) else load_scene(scene)
        output.stage(_final_folder(scene, out))  # checked before any work
        with warnings.catch_warnings(record=True) as caught, _one_blas_thread():
            warnings.simplefilter("always")
            cal = calibrate(scene, timer=timer, progress=say)
            fits = fit(cal, scene, timer=timer, progress=say,  # the law chart drawn by the
                       on_fitted=lambda ests: output.law_chart(cal, ests))  # helper meanwhile
            val = validate(fits, scene, timer=timer, progress=say,  # and each centerline
                           on_load=lambda *a: output.centerline_chart(scene.name, *a))
            truth = ground_truth(cal, fits, timer=timer, progress=say)
            metrics = to_metrics(cal, fits, val, truth)
        metrics["warnings"] = _sort_warnings(caught)
        study = Study(scene, cal, fits, val, truth, metrics)
        files, metrics = output.write(study, timer=timer, progress=say, t_start=t_start)
    say(f"done in {time.perf_counter() - t_start:.2f} s: {output.final / 'report.md'}")
    return StudyResult(metrics=metrics, out=output.final, scene=scene,
                       converged=bool(metrics["converged"]), files=files,
                       calibration=list(cal.equilibria), validation=list(val.equilibria),
                       estimators=fits.estimators, predictions=val.predictions, study=study)


def _final_folder(scene: Scene, out: str | os.PathLike[str] | None) -> Path:
    """The absolute output folder, checked (:func:`_check_out`)."""
    final = Path(os.path.abspath(out if out is not None else Path("rodlaw-out") / scene.name))
    _check_out(final)
    return final


def _sort_warnings(caught: list[warnings.WarningMessage]) -> list[str]:
    """rodlaw's own warnings become notes in the metrics; others are warned again."""
    notes: list[str] = []
    for w in caught:
        if getattr(w.category, "__module__", "").startswith("rodlaw"):
            text = f"{w.category.__name__}: {w.message}"
            if text not in notes:
                notes.append(text)
                log.warning("%s", text)
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return notes


