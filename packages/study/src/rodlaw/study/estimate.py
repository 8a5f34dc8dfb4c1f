"""A constitutive law from a user's own measured centerline (``rodlaw estimate``).

The shape is a cantilever's centerline, one row per station from the clamp (the first
station) to the free end, e.g. from molecular dynamics or an experiment, together with the
dead tip wrench that loaded it. :func:`read_shape` reads it from a file, :func:`estimate_law`
turns it into moment-curvature samples (:func:`rodlaw.rod.invert_shape`) and fits a law.

The assumption everything rests on
    The shape is loaded **only at its tip**, by a dead force F and a dead moment M about the
    tip point (the last station), both with fixed global components. Equilibrium of the
    part (s, L] then gives the bending moment along the rod from the measured points alone,
    by the moment-arm identity ``q(s) = M + (r(L) - r(s)) x F`` (no differentiation).
    Distributed loads (gravity, contact, a solvent's drag) break it, and the law comes out
    wrong without any warning that could detect it from the shape.

File formats (:func:`read_shape`, which is :func:`rodlaw.viz.read_shape`)
    CSV, NPZ and VTK polylines, as documented in :mod:`rodlaw.viz.shapes`.
    The arc length ``s``, when given, is measured from the first station (an offset is
    removed); without it the arc length is estimated: the shape is inverted once with the
    cumulative chord length, each chord is then taken as a circular arc of the curvature
    found (:func:`arc_length`), and the shape is inverted again with that arc length
    (``s_source`` ``"arc"``; the chord length alone is short by about
    ``sum kappa^2 h^3 / 24``).

Checks (a ``ValueError`` naming the file and the problem)
    Unreadable or empty files, wrong or missing columns, non-numeric values, NaN or
    infinity, fewer than 5 stations, coincident consecutive stations, stations out of order
    (``s`` not strictly increasing, a chord longer than 1.1 times its arc-length step, or
    two consecutive chords turning by more than 90 degrees).

The clamp frame (decided: transform, do not refuse)
    rodlaw's rod is clamped at the origin with tangent +x, while measured shapes rarely are.
    The shape is therefore moved into the clamp frame: translated so that the first station
    is the origin, and, if its clamp tangent is not +x, rotated by the smallest rotation that
    takes that tangent to +x (about the axis ``t x e_x``). **The loads are given in the
    file's frame** and are rotated the same way (F' = R F, M' = R M; the moment is about the
    tip point, which moves with the shape, so the translation does not change it). The
    rotation, the loads in the clamp frame and why (or why not) the shape was rotated are
    reported under ``frame`` and ``notes``.

    The clamp tangent is estimated from the first 9 stations (fewer if there are fewer):
    the stations are written as a graph over the first chord's direction and each transverse
    coordinate is fitted by a least-squares polynomial of degree 5 (at most the stations
    less 2); the tangent is the fit's slope at the clamp. Its uncertainty is 3 standard
    errors of that slope (from the fit residuals: the noise) plus the angle by which the
    tangent moves when the degree is lowered by one (an estimate of the truncation error,
    which dominates on clean or coarse data). Measured on clean shapes of a 30-long rod with
    clamp curvature 0.07: within 4e-5 rad of the true tangent with 31 stations, 3e-6 with
    61; with 31 stations and 3 times that curvature, 6e-4 rad; point noise of standard
    deviation sigma adds about 4 sigma / h rad (h the station spacing). The uncertainty
    exceeded the actual error in every case measured. A rotation of the clamp by 1e-4 rad
    changes the recovered stiffness by about 0.1%, 1e-2 rad by about 6%: where the clamp
    direction is known, pass it (``tangent=``, ``--tangent``) instead.

    With the default ``tangent=None`` ("auto") the shape is rotated only when the estimated
    tangent differs from +x by more than ``max(tangent_tol, its uncertainty)`` (default
    ``tangent_tol`` 1e-4 rad): a rotation the data do not resolve is not applied, so a shape
    already in the clamp frame, clean, noisy or coarse, is left exactly as measured. An
    uncertainty above 1e-3 rad is reported in the notes. An explicit ``tangent`` (the clamp
    tangent in the file's frame) is always used; ``tangent=(1, 0, 0)`` keeps the orientation.

The estimator (decided: the study's service, the study's rule)
    ``estimator=None`` ("auto", the default) fits every built-in estimator
    (:data:`rodlaw.estimators.DEFAULT_CANDIDATES`: "sinusoidal", "polynomial", "spline",
    "ridge"; plugins only by name) through :func:`rodlaw.estimators.fit_named` with its shared
    defaults (odd laws, :data:`rodlaw.estimators.DEFAULT_ODD`), each choosing its own
    complexity by cross-validation over contiguous blocks of stations (one load case), and
    selects one with :func:`rodlaw.estimators.select` and its default rule
    (:data:`rodlaw.estimators.DEFAULT_RULE`), exactly as ``rodlaw study`` does: the same
    samples give the same law from both commands. A candidate whose stiffness at zero is not
    positive or whose law is not monotone on its fitted range (unless the samples show the
    kink) is excluded while another one is fine. ``selected`` holds the rule (``by``) and
    every candidate with its score and why it was excluded; every candidate's numbers are
    under ``candidates``. A name picks that estimator (built-in or plugin; an unknown name
    raises the registry's error, which lists the available ones).

Checks of the answer (decided: fail on a sign error, warn on a poor fit)
    A law must explain the samples it came from, with a positive stiffness:

    * **sign**: if the moment from the loads and the shape's curvature disagree in sign
      (their weighted correlation ``sum w kappa q / sqrt(sum w kappa^2 sum w q^2)`` is <= 0),
      the law would have a negative stiffness: a ``ValueError`` starting with ``force`` says
      to check the sign of the force and moment and that the first row is the clamp;
    * **fit**: a chosen law whose RMS residual exceeds :data:`POOR_FIT` (2%) of the largest
      ``|q|`` of the samples is a :class:`PoorFitWarning` (measured on the paper's case-1
      centerline, 31 stations: 0.04% clean, below 0.3% with point noise up to 0.1% of L,
      0.9% to 8% with 0.3% of L, so the warning also fires on very noisy data; the same rows
      listed tip first: 17% clean, 4% to 36% with noise; a tip moment of 0.03 that the shape
      did not feel: 4% to 8%);
    * **zero**: a law has ``Q(0) = 0``; if the samples reach within 10% of their curvature
      range of zero and a cubic least-squares fit ``q = a + b kappa + ...`` (not held at 0)
      gives ``|a|`` above :data:`ZERO_OFFSET` (5%) of the largest ``|q|``, a
      :class:`PoorFitWarning` says the loads do not match the shape (measured: up to 3% on
      correct loads with noise up to 0.3% of L; 10% for a tip moment of 0.01 the shape did
      not feel, 25% for 0.03);
    * **order**: when that residual exceeds 1% or another check warns, the rows are tried
      in the reverse order with the same estimator; if that leaves a residual below 1% and at
      least 10 times smaller, a ``ValueError``: the file lists the tip first (the first row
      must be the clamp), or the loads are wrong (a wrong tip moment can make the reversed
      rows fit; measured: 40 to 960 times smaller for the reversed case-1 rows with noise up
      to 0.1% of L);
    * **law**: a stiffness at zero <= 0 (or not finite), or a law that is not increasing
      inside the fitted curvature range, is a :class:`PoorFitWarning`; ``estimator="auto"``
      skips such candidates while another one is fine (``candidates[name]["excluded"]``).

    Every warning is also listed under ``warnings`` in the result.

Outputs
    :func:`estimate_law` returns a JSON-ready dict with at least ``estimator``,
    ``stiffness_at_zero`` (dQ/dkappa at kappa = 0, force x length^2), ``parameters``
    (``complexity``, ``chosen``: how, ``coefficients``), ``law_rms_residual`` (the
    weighted RMS of ``q_i - Q(kappa_i)`` with the stations' trapezoidal weights along s,
    force x length), ``n_stations``, ``model`` and ``notes``. With ``out=DIR`` it writes
    ``law.png`` (:func:`rodlaw.viz.law_chart`; skipped with ``render=False``),
    ``samples.csv`` (``s,x,y,z,kappa,moment,weight,moment_fit``, positions in the clamp
    frame) and ``result.json`` (the returned dict) into DIR, whole or not at all: they are
    written into a new folder beside DIR that then replaces it. An existing DIR may only
    hold these files (anything else is refused, never overwritten).
"""

from __future__ import annotations

import io
import logging
import math
import os
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from rodlaw.core import AtomicFolder, check_output, json_ready, json_text
from rodlaw.rod import ClampFrame, clamp_frame
from rodlaw.viz import check_shape, read_shape
from rodlaw.viz.shapes import MAX_MAGNITUDE, MIN_STATIONS

__all__ = [
    "MAX_MAGNITUDE",
    "MIN_STATIONS",
    "NARROW_RANGE",
    "OUTPUT_FILES",
    "POOR_FIT",
    "ZERO_OFFSET",
    "ClampFrame",
    "PoorFitWarning",
    "arc_length",
    "clamp_frame",
    "estimate_law",
    "read_shape",
]

log = logging.getLogger(__name__)

OUTPUT_FILES = ("law.png", "samples.csv", "result.json")
#: A law whose RMS residual exceeds this fraction of the largest |moment| explains the
#: samples poorly (module notes).
POOR_FIT = 0.02
#: A moment at zero curvature (of a cubic fit) above this fraction of the largest |moment|
#: means the loads do not match the shape (module notes).
ZERO_OFFSET = 0.05
_REVERSED_GAIN = 10.0  # the reversed rows must explain the samples this much better,
_REVERSED_GOOD = 0.01  # and this well
_SUSPECT = 0.01  # a relative residual above this (or a defect) tries the rows reversed


class PoorFitWarning(UserWarning):
    """The estimated law explains its samples poorly, or is unphysical (module notes).

    A rodlaw-specific warning (a test suite running with ``filterwarnings = error`` asserts it
    with ``pytest.warns``); the same text is listed under ``warnings`` in the result.
    """


# ============================================================================ reading
# read_shape, check_shape and their limits live in rodlaw.viz.shapes, beside write_vtk
# (re-exported here).


# ============================================================================ clamp frame
# ClampFrame and clamp_frame live in rodlaw.rod, beside invert_shape (re-exported here).


# ============================================================================ estimating
def _relative(residual: float, y: np.ndarray) -> float:
    scale = float(np.max(np.abs(y)))
    return residual / scale if scale > 0 else 0.0


def _summary(rep: Any, X: np.ndarray, y: np.ndarray, source: str, excluded: list[str],
             check: dict[str, Any]) -> dict[str, Any]:
    """A candidate's numbers (a :class:`rodlaw.estimators.FitReport` and its law check)."""
    est = rep.estimator
    r = y - np.asarray(est.predict(X), dtype=float)
    coef = getattr(est, "coef_", None)
    settings = {k: v for k, v in est.get_params().items()
                if v is None or isinstance(v, bool | int | float | str)} if hasattr(
                    est, "get_params") else {}
    return {
        "estimator": rep.name, "source": source,
        "stiffness_at_zero": rep.stiffness_at_zero,
        "law_rms_residual": rep.law_rms_residual,
        "law_relative_residual": _relative(rep.law_rms_residual, y),
        "law_max_residual": float(np.max(np.abs(r))),
        "monotone": bool(check["monotone"] or check["kink_in_data"]),
        "law_check": check,
        "excluded": "; ".join(excluded) or None,
        "parameters": {
            "complexity": rep.complexity,
            "chosen": rep.chosen,
            "coefficients": None if coef is None else np.asarray(coef, dtype=float).tolist(),
            "n_coefficients": rep.n_coefficients,
            "cv_error": rep.cv_error, "cv_std_error": rep.cv_std_error,
            "options": rep.options,
            "settings": settings,
        },
    }


def _defects(c: dict[str, Any]) -> list[str]:
    """What makes a candidate law unphysical (empty if nothing)."""
    out = []
    k0 = c["stiffness_at_zero"]
    if not (math.isfinite(k0) and k0 > 0):
        out.append(f"stiffness at zero {k0:.6g} <= 0" if math.isfinite(k0) else
                   "stiffness at zero not finite")
    if not c["monotone"]:
        out.append("not increasing inside the fitted curvature range")
    return out


def _fit_one(name: str, samples: Any) -> tuple[Any, list[str], dict[str, Any]]:
    """:func:`rodlaw.estimators.fit_named` with the shared defaults, and its law check."""
    from rodlaw.estimators import NotMonotoneWarning, fit_named, law_check

    try:
        rep = fit_named(name, samples)
        with warnings.catch_warnings():  # law_check says it, as an exclusion or a warning
            warnings.simplefilter("ignore", NotMonotoneWarning)
            law = rep.estimator.to_law(warn=False, name=name)
    except (ValueError, RuntimeError, ArithmeticError) as exc:
        raise ValueError(f"estimator {name!r} cannot fit the samples: {exc}") from exc
    excluded, check = law_check(law, rep, samples)
    return rep, excluded, check


def _fit_and_select(names: list[str], samples: Any, label: str, notes: list[str],
                    sources: dict[str, str], given: bool
                    ) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any]]:
    """Fit the candidates and select one (:func:`rodlaw.estimators.select` by the CV error
    on shared folds, :data:`rodlaw.estimators.SHARED_CV_RULE`, as ``rodlaw study`` with fewer
    than three calibration loads; its default rule when the samples cannot make those folds):
    (selected, candidates, fitted estimators)."""
    from rodlaw.estimators import DEFAULT_RULE, from_samples, select

    X, y, _, _, _ = from_samples(samples)
    candidates: dict[str, dict[str, Any]] = {}
    reports: dict[str, Any] = {}
    exclusions: dict[str, list[str]] = {}
    for name in names:
        try:
            rep, excluded, check = _fit_one(name, samples)
        except ValueError as exc:
            if given:
                raise
            candidates[name] = {"error": str(exc)}
            exclusions[name] = [f"the fit failed: {exc}"]
            notes.append(f"{name} left out: {exc}")
            continue
        reports[name], exclusions[name] = rep, excluded
        candidates[name] = _summary(rep, X, y, sources.get(name, "built-in"), excluded, check)
    if not reports:
        raise ValueError(f"{label}: no built-in estimator could fit the samples: "
                         + "; ".join(c["error"] for c in candidates.values()))
    if given:
        name = names[0]
        rep = reports[name]
        selected = {"estimator": name, "chosen": rep.chosen,
                    "by": "the user's choice (estimator given)",
                    "rule": None, "score": candidates[name]["parameters"]["cv_error"],
                    "candidates": [{"estimator": name, "chosen": rep.chosen,
                                    "score": rep.cv_error,
                                    "excluded": candidates[name]["excluded"]}]}
    else:
        selected = _select_shared(reports, exclusions, names, samples, notes)
        if selected is None:
            selected = select(reports, rule=DEFAULT_RULE, exclusions=exclusions, order=names)
        if selected["estimator"] is None:  # every law has a defect: choose among them all
            failed = {n: w for n, w in exclusions.items() if n not in reports}
            fallback = select(reports, rule=DEFAULT_RULE, exclusions=failed, order=names)
            selected = {**fallback, "candidates": selected["candidates"],
                        "note": "every candidate has a defect (see candidates[].excluded): "
                                "the rule chose among all that fitted; the law is unphysical "
                                "(see warnings)"}
    return selected, candidates, {n: r.estimator for n, r in reports.items()}


def _select_shared(reports: dict[str, Any], exclusions: dict[str, list[str]],
                   names: list[str], samples: Any, notes: list[str]) -> dict[str, Any] | None:
    """:data:`rodlaw.estimators.SHARED_CV_RULE` among the candidates not excluded (None: the
    samples cannot make the shared folds; ``notes`` says why)."""
    from rodlaw.estimators import SHARED_CV_RULE, select, shared_cv_scores

    scored = {n: r for n, r in reports.items() if not exclusions.get(n)}
    with warnings.catch_warnings():  # refits on part of the samples: their own warnings
        warnings.simplefilter("ignore")
        try:
            scores = shared_cv_scores(scored, samples)
        except ValueError as exc:
            notes.append(f"the cross-validation on shared folds was not used: {exc}")
            return None
    selected = select(reports, rule=SHARED_CV_RULE, exclusions=exclusions, order=names,
                      shape_scores=scores)
    selected["scheme"] = next(iter(scores.values()), {}).get("scheme")
    return selected


def _model_name(inv: Any) -> str:
    alpha = inv.plane_angle
    if alpha == 0.0:
        return "planar-xy"
    if alpha == math.pi / 2:
        return "planar-xz"
    return "planar"


_FRAMES_HINT = "; 3-D inversion needs frames="
_PLANAR_HINT = ("the shape and the loads must lie in one plane through the clamp tangent: a "
                "centerline alone cannot split 3-D bending and twist")


def _invert(p: np.ndarray, s: np.ndarray | None, f_file: np.ndarray, m_file: np.ndarray,
            method: str, tangent: Any, tangent_tol: float, label: str
            ) -> tuple[ClampFrame, np.ndarray, np.ndarray, np.ndarray, Any]:
    """Clamp frame, points and loads in it, and the inverse (messages for the user)."""
    from rodlaw.rod import invert_shape

    frame = clamp_frame(p, tangent=tangent, tangent_tol=tangent_tol)
    pc = frame.apply(p)
    f, m = frame.rotation @ f_file, frame.rotation @ m_file
    if not np.any(f) and not np.any(m):
        raise ValueError("force and moment are both zero: an unloaded shape carries no moment "
                         "and says nothing about the law")
    try:
        inv = invert_shape(pc, f, m, s=s, method=method)
    except ValueError as exc:
        message = str(exc)
        if message.startswith("method "):  # an unknown curvature method: say only that
            raise ValueError(message.replace(" or a callable f(s, theta) -> kappa", "")
                             ) from None
        planar = _FRAMES_HINT in message
        if planar:  # the inverse's own hint names an option estimate does not have
            message = message.split(_FRAMES_HINT)[0].replace("plane_tol", "the tolerance")
        raise ValueError(f"{label}: cannot invert the shape under force {f_file.tolist()}, "
                         f"moment {m_file.tolist()} (clamp frame: {f.tolist()}, "
                         f"{m.tolist()}): {message}"
                         + (f" ({_PLANAR_HINT})" if planar else "")) from exc
    return frame, pc, f, m, inv


def _sign_agreement(samples: Any) -> float:
    """Weighted correlation of curvature and moment about 0 (NaN if either vanishes)."""
    k, q, w = samples.kappa, samples.moment, samples.weight
    den = math.sqrt(float(np.sum(w * k * k)) * float(np.sum(w * q * q)))
    return float(np.sum(w * k * q)) / den if den > 0 else float("nan")


def _check_sign(samples: Any, label: str) -> float:
    c = _sign_agreement(samples)
    if c <= 0:
        raise ValueError(
            f"force and moment disagree in sign with the shape ({label}): the bending moment "
            f"they give along it, q(s) = M + (r(L) - r(s)) x F, has the opposite sign to its "
            f"curvature (weighted correlation {c:.2f}), so the law would have a negative "
            "stiffness; check the sign of the force and the moment (the loads that bent this "
            "shape, in the file's frame) and that the first row is the clamp")
    return c


def _reversed_fit(p: np.ndarray, s: np.ndarray | None, f_file: np.ndarray,
                  m_file: np.ndarray, method: str, tangent_tol: float, name: str,
                  label: str) -> float | None:
    """Relative residual of the same estimator with the rows reversed (None if it fails)."""
    from rodlaw.estimators import fit_named

    rev_s = None if s is None else s[-1] - s[::-1]
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            *_, inv = _invert(p[::-1].copy(), rev_s, f_file, m_file, method, None,
                              tangent_tol, label)
            if _sign_agreement(inv.planar) <= 0:
                return None
            rep = fit_named(name, inv.planar)
    except (ValueError, RuntimeError, ArithmeticError, np.linalg.LinAlgError):
        return None
    return _relative(rep.law_rms_residual, np.asarray(inv.planar.moment, dtype=float))


def estimate_law(points: Any, force: Any, moment: Any = (0.0, 0.0, 0.0), *, s: Any = None,
                 estimator: str | None = None, method: str = "tikhonov",
                 tangent: Any = None, tangent_tol: float = 1e-4,
                 out: str | os.PathLike[str] | None = None, render: bool = True,
                 source: str | None = None) -> dict[str, Any]:
    """Estimate the bending law ``q = Q(kappa)`` from one measured shape under a tip wrench.

    The shape must be loaded at its tip only: ``q(s) = M + (r(L) - r(s)) x F``.

    Parameters
    ----------
    points : array_like of shape (n, 3), n >= 5
        Measured stations in the file's frame, the clamp first (length units).
    force, moment : array_like of shape (3,)
        Dead tip force and moment about the tip point (the last station), in the same
        frame as ``points`` (force; force x length).
    s : array_like of shape (n,) or None
        Arc length of the stations (strictly increasing; an offset is removed); None: the
        chord length corrected by the curvature (:func:`arc_length`).
    estimator : str or None
        A registered estimator name; None or ``"auto"``: the best built-in (module notes).
    method : str
        Curvature method of :func:`rodlaw.rod.invert_shape` (default ``"tikhonov"``).
    tangent : array_like of shape (3,) or None
        Clamp tangent in the file's frame; None: estimated (see :func:`clamp_frame`).
    tangent_tol : float >= 0
        See :func:`clamp_frame` (rad, default 1e-4).
    out : path-like or None
        Folder for ``law.png``, ``samples.csv`` and ``result.json`` (whole or not at all).
    render : bool
        Draw ``law.png`` (only with ``out``).
    source : str or None
        Name of the input (e.g. the file) for messages and the result.

    Returns
    -------
    dict
        JSON-ready (module notes, Outputs): ``estimator``, ``stiffness_at_zero``,
        ``parameters``, ``law_rms_residual``, ``selected`` (the rule and the candidates),
        ``candidates``, ``notes``, ``warnings``, ...; ``out`` and ``files`` when written.

    Warns
    -----
    PoorFitWarning
        A poor or unphysical law, or samples that identify only ``secant_stiffness``.

    Raises
    ------
    ValueError
        Bad shape, loads or options; a shape or load that is not planar; loads whose moment
        disagrees in sign with the curvature (message starting with ``force``); rows that fit
        far better reversed; an unknown estimator or one that cannot fit; an unusable ``out``.
    """
    start, label = time.perf_counter(), source or "points"
    f_file, m_file = _check_loads(force, moment)
    auto = _is_auto(estimator)
    out_path = _check_out(out) if out is not None else None
    p, s_arr = check_shape(points, s, label)
    names, sources = _candidate_names(None if auto else str(estimator))
    frame, pc, f, m, inv, s_note = _invert_arc(p, s_arr, f_file, m_file, method, tangent,
                                               tangent_tol, label)
    samples, notes = inv.planar, [frame.note]
    agreement = _check_sign(samples, label)
    selected, candidates, fitted = _fit_and_select(names, samples, label, notes, sources,
                                                   given=not auto)
    name, chosen = selected["estimator"], candidates[selected["estimator"]]
    found = _judge(chosen, samples, label)
    if chosen["law_relative_residual"] > _SUSPECT or found:
        _check_order(p, s_arr, f_file, m_file, method, tangent_tol, name, label, chosen)
    for text in found:
        warnings.warn(text, PoorFitWarning, stacklevel=2)
    result = _result(selected, candidates, samples, inv, frame, pc, (f_file, m_file, f, m),
                     notes, found, source, s_note, agreement)
    if out_path is not None:
        shown = fitted if auto else {name: fitted[name]}
        _write_result(out_path, result, samples, pc, shown, name, source, render, start)
    result["seconds"] = time.perf_counter() - start
    log.info("%s: %s, EI(0) %.6g, law RMS residual %.3g (%.3f s)", label, name,
             result["stiffness_at_zero"], result["law_rms_residual"], result["seconds"])
    return json_ready(result)


def _result(selected: dict[str, Any], candidates: dict[str, Any], samples: Any, inv: Any,
            frame: ClampFrame, pc: np.ndarray, loads: tuple[np.ndarray, ...],
            notes: list[str], found: list[str], source: str | None, s_note: str | None,
            agreement: float) -> dict[str, Any]:
    """The result of :func:`estimate_law` (before the files and the time)."""
    f_file, m_file, f, m = loads
    if s_note:
        notes.append(s_note)
    notes.append("the moment comes from the moment-arm identity q(s) = M + (r(L) - r(s)) x F: "
                 "valid only if the shape is loaded at its tip alone, by dead loads")
    name = selected["estimator"]
    chosen = candidates[name]
    narrow = _narrow_range(samples, source or "points")
    return {
        "estimator": name,
        "stiffness_at_zero": chosen["stiffness_at_zero"],
        "parameters": chosen["parameters"],
        "law_rms_residual": chosen["law_rms_residual"],
        "law_relative_residual": chosen["law_relative_residual"],
        "n_stations": int(pc.shape[0]),
        "model": _model_name(inv),
        "notes": notes,
        "warnings": found,
        "shape": source,
        "length": float(inv.s[-1]),
        "s_source": "arc" if s_note else inv.s_source,
        "selection": selected["by"],
        "selected": selected,
        "load": {"force": f_file.tolist(), "moment": m_file.tolist(),
                 "force_clamp_frame": f.tolist(), "moment_clamp_frame": m.tolist(),
                 "follower": False},
        "frame": frame.to_dict(),
        "inverse": {"method": inv.method, "moment_route": inv.moment_route,
                    "plane_angle": inv.plane_angle,
                    "plane_normal": None if inv.plane_normal is None else
                    inv.plane_normal.tolist()},
        "sign_agreement": agreement,
        "identifiable": narrow is None,
        "secant_stiffness": None if narrow is None else narrow[1],
        "curvature_range": [float(samples.kappa.min()), float(samples.kappa.max())],
        "moment_range": [float(samples.moment.min()), float(samples.moment.max())],
        "candidates": candidates,
    }


def _is_auto(estimator: Any) -> bool:
    if estimator is not None and not isinstance(estimator, str):
        raise ValueError(f"estimator must be a registered name or None (auto), got "
                         f"{estimator!r}")
    return estimator is None or estimator == "auto"


def _check_loads(force: Any, moment: Any) -> tuple[np.ndarray, np.ndarray]:
    from rodlaw.rod import vector3

    f_file = vector3(force, "force")
    m_file = vector3(moment, "moment")
    for name_, vec in (("force", f_file), ("moment", m_file)):
        if np.max(np.abs(vec)) > MAX_MAGNITUDE:
            raise ValueError(f"{name_} {vec.tolist()} has a component beyond "
                             f"{MAX_MAGNITUDE:.0e} in magnitude; rescale the loads (and the "
                             "shape) to other units")
    return f_file, m_file


def _candidate_names(estimator: str | None) -> tuple[list[str], dict[str, str]]:
    """The candidates (auto: the shared built-in list) and each one's source."""
    from rodlaw.estimators import DEFAULT_CANDIDATES, available

    if estimator is None:
        built_in = {info.name for info in available() if info.source == "built-in"}
        return [n for n in DEFAULT_CANDIDATES if n in built_in], {}
    from rodlaw.estimators.registry import get

    given = get(estimator)  # UnknownEstimatorError (a ValueError) lists the valid
    return [estimator], {estimator: given.source}


def arc_length(points: np.ndarray, kappa: np.ndarray) -> np.ndarray:
    """Arc length of a curve through ``points`` whose curvature at the points is ``kappa``.

    Each chord ``c`` is taken as a circular arc of the mean curvature ``k`` of its ends:
    ``a = 2 arcsin(k c / 2) / k`` (longer than the chord by about ``k^2 c^3 / 24``).
    """
    chord = np.linalg.norm(np.diff(points, axis=0), axis=1)
    k = 0.5 * np.abs(kappa[1:] + kappa[:-1])
    x = np.clip(0.5 * k * chord, 0.0, 1.0)
    ratio = np.ones_like(x)
    big = x > 1e-8
    ratio[big] = np.arcsin(x[big]) / x[big]
    ratio[~big] = 1.0 + x[~big] ** 2 / 6.0
    return np.concatenate([[0.0], np.cumsum(chord * ratio)])


def _invert_arc(p: np.ndarray, s: np.ndarray | None, f_file: np.ndarray, m_file: np.ndarray,
                method: str, tangent: Any, tangent_tol: float, label: str
                ) -> tuple[ClampFrame, np.ndarray, np.ndarray, np.ndarray, Any, str | None]:
    """:func:`_invert`; without ``s``, again with the arc length from the first inverse's
    curvature (:func:`arc_length`) instead of the chord length. The note says so."""
    frame, pc, f, m, inv = _invert(p, s, f_file, m_file, method, tangent, tangent_tol, label)
    if s is not None or inv.s_source != "chord" or inv.planar is None:
        return frame, pc, f, m, inv, None
    kappa = np.interp(inv.s, inv.planar.s, inv.planar.kappa)
    s_arc = arc_length(pc, kappa)
    frame, pc, f, m, inv = _invert(p, s_arc, f_file, m_file, method, tangent, tangent_tol,
                                   label)
    note = ("no arc length in the input: it is the chord length corrected by the curvature of "
            "a first inversion (each chord a circular arc; the chord length alone is short by "
            "about sum kappa^2 h^3 / 24)")
    return frame, pc, f, m, inv, note


def _check_order(p: np.ndarray, s_arr: np.ndarray | None, f_file: np.ndarray,
                 m_file: np.ndarray, method: str, tangent_tol: float, name: str, label: str,
                 chosen: dict[str, Any]) -> None:
    """Refuse rows that fit far better reversed (the tip listed first)."""
    rel_rev = _reversed_fit(p, s_arr, f_file, m_file, method, tangent_tol, name, label)
    if rel_rev is not None and rel_rev <= _REVERSED_GOOD and \
            rel_rev * _REVERSED_GAIN <= chosen["law_relative_residual"]:
        raise ValueError(
            f"{label}: the rows look listed from the tip, or the loads are not the ones "
            f"that bent this shape: the {name} law leaves an RMS residual of "
            f"{100 * chosen['law_relative_residual']:.3g}% of the largest moment, and only "
            f"{100 * rel_rev:.3g}% with the rows reversed; the first row must be the clamp: "
            "reverse the rows, or if the first row is the clamp, check the force and the "
            "moment")


def _write_result(out_path: Path, result: dict[str, Any], samples: Any, pc: np.ndarray,
                  shown: dict[str, Any], name: str, source: str | None, render: bool,
                  start: float) -> None:
    """``samples.csv``, ``law.png`` (with ``render``) and ``result.json`` into ``out``."""
    est = shown[name]
    fit_q = np.asarray(est.predict(samples.kappa), dtype=float)
    table = np.column_stack([samples.s, pc, samples.kappa, samples.moment, samples.weight,
                             fit_q])
    result["out"] = str(out_path)
    result["files"] = [n for n in OUTPUT_FILES if render or n != "law.png"]
    writers: dict[str, Callable[[Path], None]] = {
        "samples.csv": lambda path: _write_samples(path, table)}
    if render:
        title = f"{Path(source).name if source else 'shape'}: {name} chosen, " \
                f"EI(0) = {result['stiffness_at_zero']:.6g}"
        writers["law.png"] = lambda path: _write_chart(path, samples, shown, title)
    result["seconds"] = time.perf_counter() - start
    writers["result.json"] = lambda path: path.write_text(
        json_text(result, indent=2) + "\n", encoding="utf-8")
    _write_folder(out_path, writers)


def _zero_offset(samples: Any) -> float | None:
    """q at kappa = 0 of a weighted cubic fit over the largest |q| (None: not near 0)."""
    k, q, w = samples.kappa, samples.moment, samples.weight
    span = float(np.max(np.abs(k)))
    top = float(np.max(np.abs(q)))
    if span == 0 or top == 0 or float(np.min(np.abs(k))) > 0.1 * float(np.ptp(k)):
        return None
    a = np.vander(k / span, 4, increasing=True) * np.sqrt(w)[:, None]
    coef, *_ = np.linalg.lstsq(a, q * np.sqrt(w), rcond=None)
    return float(coef[0]) / top


#: A shape whose curvature samples span less than this fraction of their largest magnitude
#: (and do not reach zero) identifies only the secant stiffness q / kappa, not the law.
NARROW_RANGE = 0.2


def _narrow_range(samples: Any, label: str) -> tuple[str, float] | None:
    """A warning and the secant stiffness when the samples cannot identify a law's shape.

    Under a pure tip moment every station has the same curvature: the samples then sit at one
    point of the law, and any curve through it (with Q(0) = 0) fits them. Only the secant
    ``sum(w kappa q) / sum(w kappa^2)`` is identified.
    """
    k, q, w = (np.asarray(a, dtype=float) for a in (samples.kappa, samples.moment,
                                                     samples.weight))
    top = float(np.max(np.abs(k)))
    if top == 0 or (k.min() <= 0 <= k.max()) or float(np.ptp(k)) >= NARROW_RANGE * top:
        return None
    secant = float(np.sum(w * k * q) / np.sum(w * k * k))
    text = (f"{label}: the curvature along the shape spans only {100 * np.ptp(k) / top:.3g}% "
            f"of its magnitude ([{k.min():.4g}, {k.max():.4g}], less than "
            f"{100 * NARROW_RANGE:g}%: nearly constant, as under a pure tip moment), so the "
            f"samples identify only the secant stiffness q/kappa = {secant:.6g}, not the law's "
            "slope nor its stiffness at zero, which are extrapolations; add a shape under a "
            "tip force (its moment runs to zero at the tip) to identify the law")
    return text, secant


def _judge(chosen: dict[str, Any], samples: Any, label: str) -> list[str]:
    """Warnings about the chosen law (module notes: checks of the answer)."""
    found = []
    name = chosen["estimator"]
    rel = chosen["law_relative_residual"]
    narrow = _narrow_range(samples, label)
    if narrow is not None:
        found.append(narrow[0])
    offset = _zero_offset(samples)
    if offset is not None and abs(offset) > ZERO_OFFSET:
        found.append(
            f"{label}: the moment does not vanish where the curvature does: a cubic fit of "
            f"the samples gives {100 * offset:+.3g}% of the largest moment at kappa = 0 (more "
            f"than {100 * ZERO_OFFSET:g}%), while a law has Q(0) = 0: check the moment (a tip "
            "moment the shape did not feel?) and the force")
    if rel > POOR_FIT:
        found.append(
            f"{label}: the {name} law explains the samples poorly: its RMS residual is "
            f"{100 * rel:.3g}% of the largest moment (more than {100 * POOR_FIT:g}%): are the "
            "force and moment the loads that bent this shape (in the file's frame, about the "
            "tip point)? is the first row the clamp? is the shape loaded at its tip only? (very "
            "noisy shapes also fit poorly)")
    kappa = samples.kappa
    for defect in _defects(chosen):
        hint = ("the samples' curvature range [{:.3g}, {:.3g}] {}".format(
            float(kappa.min()), float(kappa.max()),
            "does not reach 0, so the stiffness at zero is an extrapolation" if
            kappa.min() > 0 or kappa.max() < 0 else "includes 0"))
        found.append(f"{label}: the {name} law is unphysical: {defect} ({hint}); try another "
                     "estimator, or a smoother curvature method")
    return found


# ============================================================================ writing
def _check_out(out: str | os.PathLike[str]) -> Path:
    path = Path(out)
    if not path.name or path.name in (".", ".."):
        raise ValueError(f"out must name a folder to create or replace, got {str(out)!r}")
    if path.exists() and not path.is_dir():
        raise ValueError(f"out {str(path)!r} exists and is not a folder")
    check_output(path, name="out", folder=True)
    if path.is_dir():
        foreign = sorted(p.name for p in path.iterdir() if p.name not in OUTPUT_FILES)
        if foreign:
            raise ValueError(f"out {str(path)!r} holds files that rodlaw estimate did not write "
                             f"({', '.join(foreign[:3])}{', ...' if len(foreign) > 3 else ''}); "
                             "choose a new or empty folder")
    return path


def _write_samples(path: Path, table: np.ndarray) -> None:
    buf = io.StringIO()
    buf.write("s,x,y,z,kappa,moment,weight,moment_fit\n")
    np.savetxt(buf, table, delimiter=",", fmt="%.17g")
    path.write_text(buf.getvalue(), encoding="utf-8")


def _write_chart(path: Path, samples: Any, estimators: dict[str, Any], title: str) -> None:
    from rodlaw.viz import law_chart

    law_chart({"measured shape": samples}, estimators, path=path, title=title)


def _write_folder(out: Path, writers: dict[str, Callable[[Path], None]]) -> None:
    """Write every file into a new folder beside ``out``, then swap it in (whole or nothing)."""
    parent = out.parent if str(out.parent) else Path(".")
    try:
        folder = AtomicFolder(out)
    except OSError as exc:
        raise ValueError(f"out {str(out)!r}: cannot write into {str(parent)!r} "
                         f"({exc.strerror or exc})") from None
    try:
        with folder as tmp:
            for name, write in writers.items():
                write(tmp / name)
    except OSError as exc:
        raise ValueError(f"out {str(out)!r}: cannot write the results "
                         f"({exc.strerror or exc})") from exc
    log.info("wrote %s (%s)", out, ", ".join(writers))

