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
7. select one estimator (``metrics["selected"]``): the smallest cross-validation error among
   the candidates that are not excluded (a failed fit or validation prediction, a stiffness at
   zero <= 0, a law not monotone on its fitted range unless the samples show the kink); each
   candidate says why it was excluded.

Failures are loud, never a silent wrong answer. A calibration shape whose centerline stretches
by more than :data:`MAX_CENTERLINE_STRETCH` of L (the inextensible rod cannot represent it), or
that the inverse cannot invert, raises :class:`CalibrationShapeError`. A validation load whose
lattice equilibrium is unstable (``stable is False``; None, not assessed, is recorded) or
stretched that much is a failed validation: no prediction is compared with it and no
centerline error is reported (null). A rod prediction without a stable equilibrium is a
failed prediction. The study then fails (``converged`` False, ``metrics["failures"]`` says
why), and its outputs are still written; so it does when no estimator is left to select.

Every step is timed. The results go to a folder that is built beside its final place and
renamed into it only when complete (:func:`rodlaw.study.report.write_outputs`).

Heavy modules (scikit-learn, matplotlib, pyvista, meshio) are imported inside the functions
that need them.
"""

from __future__ import annotations

import inspect
import logging
import math
import os
import time
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .scene import LoadSpec, Scene, SceneError, load_scene

__all__ = ["KINK_MIN_SPAN", "KINK_MOMENT_TOL", "MAX_CENTERLINE_STRETCH", "MIN_RELATIVE_STIFFNESS",
           "ROD_ATOL", "ROD_RTOL", "CalibrationShapeError", "StudyConvergenceError",
           "StudyResult", "run_study"]

log = logging.getLogger("rodlaw.study")

#: Integrator tolerances of the forward rod solves of the validation (the centerline errors
#: measured are ~1e-4 L and larger; the integrator's are below 1e-8 L).
ROD_RTOL, ROD_ATOL = 1e-8, 1e-10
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
#: A law's stiffness counts as not positive where it is below this fraction of its largest
#: stiffness on the fitted range (e.g. a sine's zero slope at a quarter period, 1e-17).
MIN_RELATIVE_STIFFNESS = 1e-6
#: A law that is not monotone on its fitted range is accepted (a kink) only when the
#: calibration samples show its maximum: past the curvature where its stiffness first vanishes,
#: the samples must span at least this fraction of that side's curvature range ...
KINK_MIN_SPAN = 0.1
#: ... and none of their moments may exceed the law's maximum by more than this many law RMS
#: residuals.
KINK_MOMENT_TOL = 3.0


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


# ----------------------------------------------------------------------------- helpers
class _Timer:
    """Wall time per step (seconds), accumulated."""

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
                 "rodlaw-viz"):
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
class _Measured:
    s: np.ndarray
    points: np.ndarray
    frames: np.ndarray | None
    force: np.ndarray
    moment: np.ndarray


def _measure(eq: Any, load: LoadSpec, scene: Scene, rng: np.random.Generator) -> _Measured:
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
    return _Measured(s, points, frames, force, moment)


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


def _invert(m: _Measured, noise: float) -> Any:
    from rodlaw.rod import invert_shape

    return invert_shape(m.points, force=m.force, moment=m.moment, frames=m.frames, s=m.s,
                        method=INVERSE_METHOD, noise=noise if noise > 0 else None)


# ----------------------------------------------------------------------------- 4: fit
def _create(name: str, odd: bool) -> tuple[Any, dict[str, Any]]:
    from rodlaw.estimators.registry import create, get

    params: dict[str, Any] = {}
    if odd:
        try:
            accepted = inspect.signature(get(name).factory).parameters
        except (TypeError, ValueError):  # pragma: no cover - no introspectable signature
            accepted = {}
        if "odd" in accepted:
            params["odd"] = True
    return create(name, **params), params


def _fit_axis(name: str, odd: bool, samples: list[Any]) -> tuple[Any, dict[str, Any]]:
    from rodlaw.estimators import from_samples

    est, params = _create(name, odd)
    X, y, w, groups, s = from_samples(samples)
    est.fit(X, y, sample_weight=w, groups=groups, s=s)
    res = np.asarray(est.predict(X), dtype=float) - y
    cv = getattr(est, "cv_results_", {})
    mean = np.asarray(cv.get("mean_cv_error", [np.nan]), dtype=float)
    chosen = np.asarray(cv.get("chosen", np.zeros(mean.shape, bool)), dtype=bool)
    cv_error = float(mean[chosen][0]) if chosen.any() and np.isfinite(mean[chosen][0]) \
        else float("nan")
    complexity = est.complexity_
    info = {
        "stiffness_at_zero": float(np.asarray(est.derivative(np.zeros(1)))[0]),
        "law_rms_residual": float(np.sqrt(np.sum(w * res * res) / np.sum(w))),
        "complexity": complexity.item() if isinstance(complexity, np.generic) else complexity,
        "chosen": str(getattr(est, "selection_", f"complexity={complexity}")),
        "cv_error": cv_error,
        "fitted_range": [float(v) for v in np.ravel(est.domain_)[:2]],
        "options": params,
        "n_samples": int(np.size(y)),
    }
    return est, info


def _trim(samples: Any, s_min: float) -> Any:
    """The samples at ``s >= s_min`` (``[estimators] clamp_cells``)."""
    if s_min <= 0:
        return samples
    from dataclasses import replace

    keep = np.asarray(samples.s) >= s_min - 1e-9 * max(s_min, 1.0)
    return replace(samples, **{k: np.asarray(getattr(samples, k))[keep]
                               for k in ("s", "kappa", "moment", "weight")})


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


def _output_error(scene: Scene, measured: list[Any], plane: str | None,
                  reference: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
    """Output-error estimation (``[estimators] output_error``): (fit or None, metrics entry)."""
    family = scene.output_error
    entry: dict[str, Any] = {"family": family}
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
    from rodlaw.estimators import fit_output_error

    fit = fit_output_error(family, [(m.s, m.points) for m in measured],
                           [(m.force, m.moment) for m in measured])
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


# ----------------------------------------------------------------------------- 5: validate
def _centerline_errors(c: np.ndarray, r: np.ndarray, length: float) -> np.ndarray:
    return np.linalg.norm(c - r, axis=1) / length


def _predict(rod: Any, load: LoadSpec, s: np.ndarray) -> Any:
    from rodlaw.rod import solve_forward

    return solve_forward(rod, force=load.force, moment=load.moment, follower=load.follower,
                         rtol=ROD_RTOL, atol=ROD_ATOL, stations=s)


def _stable_prediction(rod: Any, load: LoadSpec, s: np.ndarray) -> tuple[Any, str | None]:
    """The rod's prediction, or (None, why) when it failed or found no stable equilibrium."""
    try:
        sol = _predict(rod, load, s)
    except (RuntimeError, ValueError, ArithmeticError) as exc:
        return None, str(exc)
    if sol.stable is False:
        return None, ("the rod model found no stable equilibrium under this load (the one it "
                      "returned is unstable), so its shape is not a prediction of the lattice")
    return sol, None


def _uniform_rod(length: float, ei: float, gj: float) -> Any:
    from rodlaw.rod import LinearLaw, Rod

    return Rod(length=length, bending=(LinearLaw(ei), LinearLaw(ei)), torsion=LinearLaw(gj))


def _best_uniform(load: LoadSpec, s: np.ndarray, c: np.ndarray, length: float, ei_ref: float,
                  gj_ratio: float) -> tuple[dict[str, Any], Any]:
    """The uniform (linear) law whose prediction is closest to the lattice: min over EI."""
    from scipy.optimize import minimize_scalar

    def rms(ei: float) -> float:
        sol, _ = _stable_prediction(_uniform_rod(length, ei, gj_ratio * ei), load, s)
        return float("inf") if sol is None else _rms(_centerline_errors(c, sol.positions,
                                                                         length))

    res = minimize_scalar(rms, bounds=(0.5 * ei_ref, 2.0 * ei_ref), method="bounded",
                          options={"xatol": UNIFORM_XTOL * ei_ref})
    ei = float(res.x)
    sol, why = _stable_prediction(_uniform_rod(length, ei, gj_ratio * ei), load, s)
    if sol is None:
        raise RuntimeError(f"the best uniform law (EI = {ei:.6g}): {why}")
    e = _centerline_errors(c, sol.positions, length)
    return {"EI": ei, "centerline_rms_error": _rms(e), "centerline_max_error": float(e.max()),
            "evaluations": int(res.nfev)}, sol


def _law_checks(laws: dict[str, Any], infos: dict[str, dict[str, Any]],
                samples: dict[str, list[Any]], axes: list[str]) -> dict[str, Any]:
    """Whether a fitted law may be selected: a positive stiffness at zero, and monotone on its
    fitted range unless the calibration samples show its maximum (a kink).

    Returns
    -------
    dict
        ``excluded``: the reasons (empty: selectable); ``law_check``: for the metrics,
        ``{"monotone", "not_monotone_at": [lo, hi] | None, "kink_in_data"}`` of each axis
        (the axis's own dict when one axis is fitted).
    """
    from rodlaw.estimators import from_samples

    excluded: list[str] = []
    report: dict[str, Any] = {}
    for axis in axes:
        law, info = laws[axis], infos[axis]
        label = f" ({axis})" if len(axes) > 1 else ""
        ei0 = info["stiffness_at_zero"]
        if not (math.isfinite(ei0) and ei0 > 0):
            excluded.append(f"its stiffness at zero curvature{label} is EI(0) = {ei0:.4g} <= 0 "
                            "(a law must resist bending: moment and curvature of one sign)")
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
            X, y, _, _, _ = from_samples(samples[axis])
            X = np.asarray(X, dtype=float)
            shown = _kink_in_data(law, k, bad, X[:, 0] if X.ndim > 1 else X,
                                  np.asarray(y, dtype=float), info["law_rms_residual"])
            entry["kink_in_data"] = shown
            if not shown:
                where = " and ".join(f"[{a:.4g}, {b:.4g}]" for a, b in runs[:3]) + (
                    f" and {len(runs) - 3} more" if len(runs) > 3 else "")
                excluded.append(
                    f"it is not monotone inside its fitted range{label} [{lo:.4g}, {hi:.4g}] "
                    f"(stiffness <= 0 or the moment decreasing at kappa in {where}), and no "
                    "calibration load reached that maximum of the law (the samples do not "
                    "show a kink there)")
        report[axis] = entry
    return {"excluded": excluded, "law_check": report[axes[0]] if len(axes) == 1 else report}


def _runs(k: np.ndarray, bad: np.ndarray) -> list[list[float]]:
    """The intervals ``[k_first, k_last]`` of the runs of consecutive True in ``bad``."""
    edges = np.diff(np.concatenate([[0], bad.astype(np.int8), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    return [[float(k[a]), float(k[b])] for a, b in zip(starts, stops, strict=True)]


def _short_error(text: str, limit: int = 200) -> str:
    """The first ``limit`` characters of an error message (the whole one is recorded too)."""
    text = " ".join(str(text).split())
    return text if len(text) <= limit else text[:limit - 3].rstrip() + "..."


def _kink_in_data(law: Any, k: np.ndarray, bad: np.ndarray, kappa: np.ndarray,
                  moment: np.ndarray, residual: float) -> bool:
    """True when the calibration samples show the law's loss of monotonicity on each side.

    On each side of zero where the law stops increasing (first at the grid point ``k*``; its
    largest moment magnitude up to there ``Q*``), the samples beyond ``k*`` must span at least
    :data:`KINK_MIN_SPAN` of that side's curvature range and stay at or below ``Q*`` (within
    :data:`KINK_MOMENT_TOL` law RMS residuals, and the law's change over one grid step): a load
    that reached the maximum. A law that only turns down at the ends of the data, or wiggles
    inside them while the samples keep rising, fails this.
    """
    step = float(np.max(np.abs(law.stiffness(k)))) * float(k[1] - k[0])  # grid resolution
    tol = KINK_MOMENT_TOL * float(residual if math.isfinite(residual) else 0.0) + step
    for sign in (1.0, -1.0):
        side = bad & (sign * k > 0)
        if not side.any():
            continue
        k_star = float(k[side][np.argmin(sign * k[side])])
        before = (sign * k >= 0) & (sign * k <= sign * k_star)
        q_star = float(np.max(sign * np.asarray(law.moment(k[before]), dtype=float)))  # |peak|
        beyond = sign * kappa >= sign * k_star
        far = float(np.max(sign * kappa)) if kappa.size else 0.0
        if not beyond.any() or far <= 0 or far - sign * k_star < KINK_MIN_SPAN * far:
            return False
        if float(np.max(sign * moment[beyond])) > q_star + tol:
            return False
    return True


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
def _ground_truth(eqs: list[Any], inverses: list[Any], axes: list[str], cells: int
                  ) -> dict[str, Any]:
    """Inverse samples against the lattice's section-frame curvature and section resultants."""
    from scipy.interpolate import CubicSpline

    margin = max(2, cells // 5)
    inner = slice(margin, cells - margin)
    cases = []
    dk_all: list[np.ndarray] = []
    dq_all: list[np.ndarray] = []
    dk_in: list[np.ndarray] = []
    dq_in: list[np.ndarray] = []
    k_scale = q_scale = 0.0
    for eq, inv in zip(eqs, inverses, strict=True):
        s_mid, kap = eq.section_curvature()
        q_lat = eq.section_resultants().moment_body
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


def _section_law_error(est: Any, eqs: list[Any], axis: str, cells: int) -> float:
    """RMS of Q(kappa_lattice) - q_lattice over the interior cuts of the calibration lattices."""
    margin = max(2, cells // 5)
    j = _AXIS_INDEX[axis]
    diffs = []
    for eq in eqs:
        _, kap = eq.section_curvature()
        q = eq.section_resultants().moment_body
        k_in, q_in = kap[margin:cells - margin, j], q[margin:cells - margin, j]
        diffs.append(np.asarray(est.predict(k_in), float) - q_in)
    return _rms(np.concatenate(diffs))


# ----------------------------------------------------------------------------- the study
def _check_out(final: Path) -> None:
    """The output folder, before any work: ValueError naming ``out`` and what to change.

    It must not be the current folder or one of its parents, exist as a file, lie below a file,
    or be an existing folder that does not hold a previous study (it would be replaced); the
    folder it is built in (its nearest existing parent) must be writable.
    """
    from ._output import check_output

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
    Selection (``metrics["selected"]``) never picks an estimator whose fit or any validation
    prediction failed, whose stiffness at zero is not positive, or whose law is not monotone
    on its fitted range unless the calibration samples show that maximum (a kink); each
    candidate says why it was excluded. With none left, ``selected.estimator`` is None and the
    study failed (``converged`` False; the outputs are still written).
    """
    from .report import ChartWorker, Staging, law_job, write_outputs

    t_start = time.perf_counter()
    charts = ChartWorker()  # imports matplotlib in a helper process while the study computes
    try:
        if not isinstance(scene, Scene):
            scene = load_scene(scene)
        final = Path(os.path.abspath(out if out is not None else
                                     Path("rodlaw-out") / scene.name))
        _check_out(final)
        say = progress or (lambda msg: log.info("%s", msg))
        timer = _Timer()
        staging = Staging(final)
        try:
            def fitted(partial: dict[str, Any]) -> None:  # the law chart, while validating
                if charts.info["process"]:
                    charts.submit([law_job(partial, staging.tmp)])
                    partial["law_chart_submitted"] = True

            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                state = _compute(scene, timer, say, on_fit=fitted)
            state["metrics"]["warnings"] = _sort_warnings(caught)
        except BaseException:
            staging.discard()
            raise
        files, metrics = write_outputs(state, staging, render=render, timer=timer,
                                       progress=say, t_start=t_start, charts=charts)
    finally:
        charts.close()
    say(f"done in {time.perf_counter() - t_start:.2f} s: {final / 'report.md'}")
    return StudyResult(metrics=metrics, out=final, scene=scene,
                       converged=bool(metrics["converged"]), files=files,
                       calibration=state["calibration"], validation=state["validation"],
                       estimators=state["estimators"], predictions=state["predictions"])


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


def _compute(scene: Scene, timer: _Timer, say: Progress,
             on_fit: Callable[[dict[str, Any]], None] | None = None) -> dict[str, Any]:
    """Steps 1-6; ``on_fit`` gets the partial state (scene, inverses, estimators, primary)."""
    from rodlaw.lattice import stiffness_references

    n_cal, n_val = len(scene.calibration), len(scene.validation)
    plane = scene.plane
    planar_axis = _PLANE_AXIS[plane] if plane else None
    ref_axis = "a1" if planar_axis == "bend1" else "a2"

    # 1. the lattice under the calibration loads, and its stiffness references
    say(f"[1/6] lattice: {scene.lattice.cells} cells of {scene.lattice.section[0]}x"
        f"{scene.lattice.section[1]}, {n_cal} calibration load(s)")
    with timer("lattice"):
        lattice = scene.lattice.build()
        length = float(lattice.length)
        reference = {k: float(v) for k, v in stiffness_references(lattice, axis=ref_axis).items()}
        reference["axis"] = ref_axis
        if plane is None and scene.lattice.section[0] != scene.lattice.section[1]:
            other = "a1" if ref_axis == "a2" else "a2"
            reference[other] = {k: float(v) for k, v in
                                stiffness_references(lattice, axis=other).items()}
        cal_eqs = []
        for i, ld in enumerate(scene.calibration):
            what = _describe_load("calibration", i, ld)
            eq = _solve_lattice(lattice, ld, what)
            stretch = _centerline_stretch(eq)
            if abs(stretch) > MAX_CENTERLINE_STRETCH:
                raise CalibrationShapeError(
                    f"{what}: {_stretch_text(stretch)} (the paper's case 1: 0.04%), so the law "
                    "fitted to this shape would be wrong and it is not fitted; use a smaller "
                    f"calibration load (|centerline stretch| <= {100 * MAX_CENTERLINE_STRETCH:g}% "
                    "of L)")
            cal_eqs.append(eq)

    # 2-3. measure and invert
    say(f"[2/6] measuring {n_cal} shape(s) (noise {scene.measurement.noise:g}, "
        f"{'with' if scene.measurement.frames else 'no'} section frames) and inverting them")
    rng = np.random.default_rng(scene.measurement.seed)
    with timer("inverse"):
        measured = [_measure(eq, ld, scene, rng) for eq, ld in
                    zip(cal_eqs, scene.calibration, strict=True)]
        inverses = []
        for i, m in enumerate(measured):
            try:
                inverses.append(_invert(m, scene.measurement.noise))
            except ValueError as exc:
                raise CalibrationShapeError(
                    f"{_describe_load('calibration', i, scene.calibration[i])}: the lattice "
                    f"was solved, but the inverse cannot invert its measured shape: {exc}"
                    f"{_inverse_hint(scene)}") from exc

    # which laws: the plane's bending axis (planar), both bending axes and torsion (3-D)
    s_min = scene.clamp_cells * scene.lattice.spacing
    samples = {axis: [_trim(inv.axes[axis], s_min) for inv in inverses if axis in inv.axes]
               for axis in ("bend1", "bend2", "twist")}
    square = scene.lattice.section[0] == scene.lattice.section[1]
    if planar_axis:
        fit_axes = [planar_axis]
        if not samples[planar_axis]:
            raise SceneError(f"no calibration load bends the rod about "
                             f"{'a2' if planar_axis == 'bend2' else 'a1'}")
    else:
        fit_axes = [a for a in ("bend1", "bend2") if samples[a]]
        missing = [a for a in ("bend1", "bend2") if not samples[a]]
        if missing and not square:
            raise SceneError(
                f"the validation loads are 3-D, but no calibration load bends the rod about "
                f"{', '.join('a1' if a == 'bend1' else 'a2' for a in missing)} and the section "
                f"{scene.lattice.section[0]}x{scene.lattice.section[1]} is not square (so the "
                "law about one axis does not give the other): add such a load or measure "
                "frames")

    # 4. fit every estimator (a fit that fails is recorded and left out of the study)
    say(f"[3/6] fitting {len(scene.estimators)} estimator(s): {', '.join(scene.estimators)}")
    fitted: dict[str, dict[str, Any]] = {}
    infos: dict[str, dict[str, dict[str, Any]]] = {}
    bend_laws: dict[str, dict[str, Any]] = {}
    fit_failures: dict[str, str] = {}
    with timer("fit"):
        for name in scene.estimators:
            try:
                by_axis, info_axis = {}, {}
                for axis in fit_axes:
                    by_axis[axis], info_axis[axis] = _fit_axis(name, scene.odd, samples[axis])
                laws_axis = {a: by_axis[a].to_law(warn=False, name=f"{name} ({a})")
                             for a in fit_axes}
            except (ValueError, RuntimeError, ArithmeticError) as exc:
                fit_failures[name] = f"{type(exc).__name__}: {exc}"
                log.error("%s: the fit failed: %s", name, exc)
                continue
            fitted[name], infos[name], bend_laws[name] = by_axis, info_axis, laws_axis
            for axis in fit_axes:
                log.info("%s (%s): %s", name, axis, info_axis[axis]["chosen"])
    if not fitted:
        raise StudyConvergenceError(
            "no estimator could be fitted to the calibration samples: "
            + "; ".join(f"{n}: {why}" for n, why in fit_failures.items())
            + "; use other estimators ([estimators] use), more stations or other calibration "
              "loads")
    names = list(fitted)
    checks = {name: _law_checks(bend_laws[name], infos[name], samples, fit_axes)
              for name in names}
    primary = planar_axis or ("bend2" if "bend2" in fit_axes else "bend1")
    with timer("output_error"):
        oe_fit, oe_entry = _output_error(scene, measured, plane, reference)
    gj = _torsion_gj(samples["twist"]) if plane is None else None
    partial: dict[str, Any] = {"scene": scene, "inverses": inverses, "estimators": fitted,
                               "primary": primary}
    if on_fit is not None:
        on_fit(partial)

    # 5. validate
    say(f"[4/6] validating on {n_val} load(s): lattice and rod predictions")
    val_eqs = []
    with timer("lattice"):
        for i, ld in enumerate(scene.validation):
            val_eqs.append(_solve_lattice(lattice, ld, _describe_load("validation", i, ld)))
    predictions: dict[str, list[Any]] = {name: [] for name in names}
    val_rows: dict[str, list[dict[str, Any]]] = {name: [] for name in names}
    #: per estimator, its own failed predictions (a failed validation reference is not one)
    own_failures: dict[str, list[str]] = {name: [] for name in names}
    baselines: list[dict[str, Any]] = []
    uniform_sols: list[Any] = []
    failures: list[str] = []  # why the study failed (empty: it did not)
    torsion_note = None
    with timer("validate"):
        from rodlaw.rod import LinearLaw, Rod

        laws = {}
        for name in names:
            by_axis = bend_laws[name]
            law1 = by_axis.get("bend1", by_axis.get("bend2"))
            law2 = by_axis.get("bend2", by_axis.get("bend1"))
            ei0 = infos[name][primary]["stiffness_at_zero"]
            if gj is None and plane is None:
                torsion_note = ("no twist was measured in calibration (measure frames under a "
                                "load that twists the rod): the torsion law is taken linear "
                                "with GJ = the bending stiffness at zero; the 3-D predictions "
                                "rest on that assumption")
            tors = LinearLaw(gj if gj is not None else
                             (ei0 if math.isfinite(ei0) and ei0 > 1e-12 else 1e-12))
            laws[name] = Rod(length=length, bending=(law1, law2), torsion=tors)
        gj_ratio = (gj / reference["EI_interior"]) if gj is not None else 1.0
        ei_h = reference["EI_interior"]
        for i, (ld, veq) in enumerate(zip(scene.validation, val_eqs, strict=True)):
            s, c = veq.centerline()
            load_keys = {"force": list(ld.force), "moment": list(ld.moment),
                         "follower": ld.follower}
            entry: dict[str, Any] = {**load_keys, "lattice": _lattice_summary(veq)}
            why = _reference_failure(veq)
            entry["failed"] = why
            if why is not None:  # nothing to compare with: no prediction, no error reported
                failures.append(f"validation load {i + 1}: {why}")
                log.error("validation load %d failed: %s", i + 1, why)
                none = {"centerline_rms_error": None, "centerline_max_error": None,
                        "error": why}
                entry.update({"model": None, "best_uniform": {"EI": None, "evaluations": 0,
                                                              **none},
                              "homogenized": {"EI": ei_h, **none}})
                baselines.append(entry)
                uniform_sols.append(None)
                for name in names:
                    val_rows[name].append({**load_keys, "converged": False,
                                           "failed": f"the validation failed: {why}",
                                           "error": f"not predicted: {why}",
                                           "centerline_rms_error": None,
                                           "centerline_max_error": None, "tip_error": None})
                    predictions[name].append(None)
                continue
            for name in names:
                row: dict[str, Any] = dict(load_keys)
                sol, err = _stable_prediction(laws[name], ld, s)
                if sol is None:
                    row.update({"converged": False, "failed": err, "error": err,
                                "centerline_rms_error": None, "centerline_max_error": None,
                                "tip_error": None})
                    own_failures[name].append(f"validation load {i + 1} failed: {err}")
                    log.error("%s, validation load %d: the rod prediction failed: %s", name,
                              i + 1, err)
                else:
                    e = _centerline_errors(c, sol.positions, length)
                    row.update({"converged": True, "failed": None,
                                "centerline_rms_error": _rms(e),
                                "centerline_max_error": float(e.max()),
                                "tip_error": float(e[-1]), "model": sol.model,
                                "method": sol.method, "stable": sol.stable})
                    row.update(_extrapolation(sol, fitted[name], planar_axis))
                predictions[name].append(sol)
                val_rows[name].append(row)
            try:
                base, usol = _best_uniform(ld, s, c, length, ei_h, gj_ratio)
                hsol, herr = _stable_prediction(_uniform_rod(length, ei_h, gj_ratio * ei_h),
                                                ld, s)
                if hsol is None:
                    raise RuntimeError(f"the homogenized law (EI_interior): {herr}")
            except (RuntimeError, ValueError) as exc:  # recorded, like a failed prediction
                failures.append(f"validation load {i + 1}: the uniform-law baseline failed: "
                                f"{exc}")
                log.error("validation load %d: the uniform-law baseline failed: %s", i + 1, exc)
                usol = None
                none = {"centerline_rms_error": None, "centerline_max_error": None,
                        "error": str(exc)}
                entry.update({"model": None, "best_uniform": {"EI": None, "evaluations": 0,
                                                              **none},
                              "homogenized": {"EI": ei_h, **none}})
            else:
                eh = _centerline_errors(c, hsol.positions, length)
                entry.update({"model": usol.model, "best_uniform": base,
                              "homogenized": {"EI": ei_h, "centerline_rms_error": _rms(eh),
                                              "centerline_max_error": float(eh.max())}})
            baselines.append(entry)
            uniform_sols.append(usol)
        for name in names:
            for row, base in zip(val_rows[name], baselines, strict=True):
                best = base["best_uniform"]["centerline_rms_error"]
                rms = row["centerline_rms_error"]
                row["ratio_to_best_uniform"] = (rms / best if rms is not None and best
                                                else None)

    if oe_fit is not None:  # the output-error law against the validation lattices
        rows: list[dict[str, Any]] = []
        with timer("validate"):
            for i, (ld, veq, base) in enumerate(zip(scene.validation, val_eqs, baselines,
                                                    strict=True)):
                s, c = veq.centerline()
                row = {"force": list(ld.force), "moment": list(ld.moment)}
                if base["failed"] is not None:
                    row.update({"converged": False, "failed": "the validation failed: "
                                + base["failed"], "error": f"not predicted: {base['failed']}",
                                "centerline_rms_error": None, "centerline_max_error": None})
                    rows.append(row)
                    continue
                sol, err = _stable_prediction(Rod(length=length,
                                                  bending=(oe_fit.law, oe_fit.law)), ld, s)
                if sol is None:
                    failures.append(f"validation load {i + 1}: the output-error law's "
                                    f"prediction failed: {err}")
                    row.update({"converged": False, "failed": err, "error": err,
                                "centerline_rms_error": None, "centerline_max_error": None})
                    log.error("output-error law, validation: the rod prediction failed: %s",
                              err)
                else:
                    e = _centerline_errors(c, sol.positions, length)
                    best = base["best_uniform"]["centerline_rms_error"]
                    row.update({"converged": True, "failed": None,
                                "centerline_rms_error": _rms(e),
                                "centerline_max_error": float(e.max()),
                                "ratio_to_best_uniform": _rms(e) / best if best else None})
                rows.append(row)
        oe_entry["validation"] = rows
        if not oe_fit.success:
            failures.append(f"the output-error estimation ({oe_entry['family']}) did not "
                            f"converge: {oe_entry['message']}")

    # 6. ground truth
    say("[5/6] ground truth: inverse samples against the lattice's sections")
    with timer("ground_truth"):
        truth = _ground_truth(cal_eqs, inverses, fit_axes, scene.lattice.cells)
        section_law = {name: _section_law_error(fitted[name][primary], cal_eqs, primary,
                                                scene.lattice.cells)
                       for name in names}

    models = sorted({row["model"] for rows in val_rows.values() for row in rows
                     if row.get("model")} | {b["model"] for b in baselines if b["model"]})
    est_metrics: dict[str, Any] = {}
    for name in names:
        info = infos[name][primary]
        entry = {k: info[k] for k in ("stiffness_at_zero", "law_rms_residual", "complexity",
                                      "chosen")}
        entry["relative_to_EI_interior"] = (info["stiffness_at_zero"]
                                            / reference["EI_interior"] - 1.0)
        entry.update({k: info[k] for k in ("cv_error", "fitted_range", "options",
                                           "n_samples")})
        entry["section_law_rms_error"] = section_law[name]
        entry["fitted_axes"] = list(fit_axes)
        if len(fit_axes) > 1:
            entry["axes"] = infos[name]
        elif plane is None:  # 3-D with one axis calibrated (square section, checked above)
            other = "bend1" if fit_axes[0] == "bend2" else "bend2"
            entry["axes_note"] = (f"only {fit_axes[0]} was calibrated: the {other} law is the "
                                  "same law (square section)")
        entry["law_check"] = checks[name]["law_check"]
        entry["validation"] = val_rows[name]
        est_metrics[name] = entry
    exclusions = {name: [f"the fit failed: {why}"] for name, why in fit_failures.items()}
    for name in names:
        exclusions[name] = checks[name]["excluded"] + [
            f"its prediction of {_short_error(why)} (the validation rows hold the whole "
            "message)" if len(why) > 200 else f"its prediction of {why}"
            for why in own_failures[name]]
    selected = _select(est_metrics, exclusions, list(scene.estimators))
    if selected["estimator"] is None:
        failures.append("every estimator was excluded from the selection (see "
                        "selected.candidates): no law is selected")
        log.error("no estimator selected: every candidate was excluded")
    else:
        for cand in selected["candidates"]:
            if cand["excluded"]:
                log.warning("%s is excluded from the selection: %s", cand["estimator"],
                            cand["excluded"])
    converged = not failures
    metrics: dict[str, Any] = {
        "rodlaw_version": _versions()["rodlaw-study"],
        "versions": _versions(),
        "scene": scene.to_dict(),
        "scene_source": scene.source,
        "model": ("planar" if plane else "3d"),
        "models": models,
        "plane": plane,
        "reference": reference,
        "estimators": est_metrics,
        "selected": selected,
        "validation": baselines,
        "calibration": [{**ld.to_dict(), "lattice": _lattice_summary(eq),
                         "inverse": {"model": inv.model, "method": inv.method,
                                     "stations": int(np.size(inv.s))}}
                        for ld, eq, inv in zip(scene.calibration, cal_eqs, inverses,
                                               strict=True)],
        "ground_truth": truth,
        "output_error": oe_entry,
        "torsion": ({"GJ": gj, "source": "twist samples" if gj is not None else "assumed",
                     "note": torsion_note} if plane is None else None),
        "tolerances": {"lattice_rtol": 1e-10, "rod_rtol": ROD_RTOL, "rod_atol": ROD_ATOL,
                       "uniform_xtol": UNIFORM_XTOL, "inverse_method": INVERSE_METHOD,
                       "noise_seed": scene.measurement.seed,
                       "max_centerline_stretch": MAX_CENTERLINE_STRETCH},
        "converged": converged,
        "failures": failures,
        "timings": {},
    }
    return {"scene": scene, "metrics": metrics, "lattice": lattice, "calibration": cal_eqs,
            "validation": val_eqs, "inverses": inverses, "measured": measured,
            "estimators": fitted, "predictions": predictions, "uniform": uniform_sols,
            "fit_axes": fit_axes, "primary": primary, "timer": timer,
            "law_chart_submitted": bool(partial.get("law_chart_submitted"))}


def _select(est_metrics: dict[str, Any], exclusions: dict[str, list[str]],
            order: list[str]) -> dict[str, Any]:
    """The estimator whose chosen basis has the smallest grouped-CV error (calibration only),
    among those not excluded.

    Parameters
    ----------
    est_metrics : dict
        The ``estimators`` entry of the metrics (fitted estimators only).
    exclusions : dict of str to list of str
        Per estimator (fitted or not), why it may not be selected (empty: it may).
    order : list of str
        The scene's estimators, in order (the candidates' order).

    Returns
    -------
    dict
        ``{"estimator", "chosen", "by", "score", "candidates": [{"estimator", "chosen",
        "score", "excluded"}]}``; ``estimator`` is None (and ``chosen`` ``"none"``) when every
        candidate is excluded.
    """
    eligible = [n for n in order if n in est_metrics and not exclusions.get(n)]
    use_cv = any(_finite_or_none(est_metrics[n]["cv_error"]) is not None for n in eligible)
    if use_cv:
        by = "smallest cross-validation error of its chosen basis (calibration data only)"
        key = "cv_error"
    else:
        by = "smallest law RMS residual on the calibration samples (no CV error available)"
        key = "law_rms_residual"
    candidates = []
    for n in order:
        e = est_metrics.get(n)
        score = _finite_or_none(e[key]) if e is not None else None
        why = list(exclusions.get(n, []))
        if e is not None and not why and score is None:
            why.append(f"no {'cross-validation error' if use_cv else 'law RMS residual'} "
                       "(the selection rule needs one)")
        candidates.append({"estimator": n, "chosen": e["chosen"] if e is not None else None,
                           "score": score, "excluded": "; ".join(why) or None})
    ok = [c for c in candidates if c["excluded"] is None]
    if not ok:
        return {"estimator": None, "chosen": "none", "by": by, "score": None,
                "candidates": candidates,
                "note": "every candidate was excluded (see candidates[].excluded)"}
    best = min(ok, key=lambda c: c["score"])
    return {"estimator": best["estimator"], "chosen": best["chosen"], "by": by,
            "score": best["score"], "candidates": candidates}


def _finite_or_none(value: Any) -> float | None:
    return float(value) if value is not None and math.isfinite(value) else None
