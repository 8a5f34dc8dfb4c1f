"""Benchmark families ``lattice`` (rodlaw's static solver) and ``peers`` (OpenSeesPy).

``lattice``: speed against accuracy of :func:`rodlaw.lattice.solve_static` on cantilevers
under a dead tip shear along +y, sweeping

* the Newton tolerance ``rtol`` with each linear solver (series ``"newton banded"``,
  ``"newton superlu"``, ``"newton spsolve"`` (SciPy's ``spsolve`` through
  :class:`rodlaw.lattice.CallableSolver`), ``"newton cg (jacobi)"`` (Jacobi-preconditioned
  conjugate gradients to 1e-12, an inexact Newton));
* the load-step policy at the default tolerance: ``"newton fixed steps"`` (knob
  ``load_steps``), ``"newton adaptive steps"`` (knob ``initial``: the first increment of
  :class:`rodlaw.lattice.LoadStepping`; ``initial = 1`` is ``load_steps="auto"``) and
  ``"arc-length"`` (knob ``initial`` of :class:`rodlaw.lattice.ArcLength`);
* dynamic relaxation: ``"dynamic relaxation (kinetic)"`` and ``"... (viscous 0.003)"`` with
  knob ``rtol``, and ``"dynamic relaxation, step budget"`` with knob ``max_iter`` (the run
  stopped after that many pseudo-time steps, converged or not: its error is that of the
  state reached).

The problems (``case``) are the paper's 30-cell 2x2 cantilever under the tip shear 0.004
(quick and full), and in full mode 100 cells of 4x4 and of 8x8 nodes bent by about 5% of
their length. The error is ``|tip - tip_ref| / L`` (tip: the mean displacement of the
tip-face nodes) where ``tip_ref`` is a converged run at the tightest settings: Newton, banded
solver, 7 equal load steps (a load path no swept point takes), ``rtol = 1e-14``
(the force tolerance is then the residual's round-off floor). Each point is timed by
:func:`~rodlaw.bench.core.measure` within its share of the task's budget; a point
that would not fit (the previous point of its series already took longer than what is left)
is a ``skipped`` row saying so.

``peers``: OpenSeesPy (:mod:`.opensees`: ``corotTruss`` springs, Newton, 10 load steps,
``NormDispIncr`` 1e-12, UmfPack) and rodlaw (defaults) on identical lattices and loads, each
solve in a fresh process (peak memory of the solves, as in :mod:`.scaling`), on every size
that fits the task's budget (quick: the paper's lattice only). Rows ``"rodlaw"`` and
``"openseespy"`` share the ``case`` (``"540 springs (30x2x2)"``); the error of both is the tip
difference to rodlaw at ``rtol = 1e-14``, over L; the peer row's ``note`` has the time ratio
(``"openseespy / rodlaw = 25x"``, OpenSees' analysis time alone, its model building left
out). Without openseespy the family is one ``skipped`` row saying how to install it.
"""

from __future__ import annotations

import functools
import logging
import math
import subprocess
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from . import opensees
from .core import Task, measure, row, skipped
from .scaling import max_rss_mb, reset_peak_rss, run_child, warm_up_lattice

__all__ = ["PROBLEMS", "peer_tasks", "reference_tip", "tasks"]

log = logging.getLogger("rodlaw.bench")

FAMILY = "lattice"
PEER_FAMILY = "peers"

#: The problems: cells, nodes across the section, dead tip shear along +y.
PROBLEMS: dict[str, dict[str, Any]] = {
    "paper": {"cells": 30, "section": (2, 2), "shear": 0.004},
    "100x4x4": {"cells": 100, "section": (4, 4), "shear": 5.3055e-4},
    "100x8x8": {"cells": 100, "section": (8, 8), "shear": 0.0106},
}
#: The reference run of the ``lattice`` family (solve_static keywords).
REFERENCE = {"rtol": 1e-14, "load_steps": 7, "solver": "banded"}
REFERENCE_TEXT = ("newton banded, 7 equal load steps, rtol 1e-14 (the round-off floor of "
                  "the residual)")
ERROR_MEASURE = "tip |dr| / L vs reference"
#: OpenSees settings of the peer runs.
PEER_SETTINGS = {"steps": 10, "tol": 1e-12, "test": "NormDispIncr", "system": "UmfPack"}
PEER_INSTALL = "openseespy not installed: pip install 'rodlaw-bench[peers]'"

_RTOLS_FULL = (1e-1, 1e-2, 1e-3, 1e-4, 1e-6, 1e-8, 1e-10, 1e-12, 1e-13, 1e-14)
_RTOLS_QUICK = (1e-1, 1e-2, 1e-4, 1e-6, 1e-8, 1e-10, 1e-12, 1e-13)


# ----------------------------------------------------------------------------- task lists
def tasks(quick: bool) -> list[Task]:
    """The tasks of the ``lattice`` family.

    Parameters
    ----------
    quick : bool
        The paper's problem only, few points and repeats (about 2-3 s on 2 cores); otherwise
        three problems and finer sweeps (a few minutes).
    """
    out: list[Task] = []
    problems = ("paper",) if quick else ("paper", "100x4x4", "100x8x8")
    for name in problems:
        out.extend(_problem_tasks(name, quick))
    return out


def _problem_tasks(name: str, quick: bool) -> list[Task]:
    big = name == "100x8x8"
    reps = 3 if quick else (3 if big else 7)
    rtols = _RTOLS_QUICK if quick else _RTOLS_FULL
    solvers: dict[str, Sequence[float]]
    if quick:
        solvers = {"superlu": (1e-4, 1e-10), "spsolve": (1e-10,), "cg": (1e-10,)}
    elif big:
        solvers = {"superlu": (1e-4, 1e-8, 1e-12)}
    else:
        solvers = {"superlu": (1e-2, 1e-4, 1e-6, 1e-8, 1e-10, 1e-12),
                   "spsolve": (1e-4, 1e-8, 1e-12), "cg": (1e-4, 1e-8, 1e-12)}
    banded = (1e-2, 1e-4, 1e-8, 1e-12) if big else rtols
    tol_points = [_point("newton banded", "rtol", r, {"rtol": r}) for r in banded]
    for solver, values in solvers.items():
        tol_points += [_point(f"newton {_SOLVER_LABELS[solver]}", "rtol", r,
                              {"rtol": r, "solver": solver}) for r in values]
    budget = 3.0 if quick else (90.0 if big else 60.0)
    out = [Task(FAMILY, f"newton rtol x linear solver ({name})", _sweep,
                {"problem": name, "points": tol_points, "repeats": reps}, budget_s=budget)]
    if big:
        return out

    steps = (1, 2, 5, 10) if quick else (1, 2, 5, 10, 20, 40)
    step_points = [_point("newton fixed steps", "load_steps", n, {"load_steps": n})
                   for n in steps]
    step_points += [_point("newton adaptive steps", "initial", h, {"adaptive": h})
                    for h in ((1.0, 0.25) if quick else (1.0, 0.5, 0.25, 0.1))]
    step_points += [_point("arc-length", "initial", h, {"arc": h})
                    for h in ((0.1,) if quick else (0.05, 0.1, 0.25, 0.5))]
    out.append(Task(FAMILY, f"load-step policy ({name})", _sweep,
                    {"problem": name, "points": step_points, "repeats": reps},
                    budget_s=2.0 if quick else 40.0))

    if name == "paper":
        dr_rtols = (1e-3, 1e-4) if quick else (1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-8)
        dr = [_point("dynamic relaxation (kinetic)", "rtol", r,
                     {"rtol": r, "relaxation": {"damping": "kinetic"}}, repeats=1,
                     warmup=False) for r in dr_rtols]
        if not quick:
            dr += [_point("dynamic relaxation (viscous 0.003)", "rtol", r,
                          {"rtol": r, "relaxation": {"damping": "viscous",
                                                     "viscosity": 0.003}},
                          repeats=1, warmup=False) for r in (1e-2, 1e-3, 1e-4)]
        out.append(Task(FAMILY, f"newton vs dynamic relaxation ({name})", _sweep,
                        {"problem": name, "points": dr, "repeats": 3},
                        budget_s=3.0 if quick else 60.0))
    else:  # slender: relaxation needs far more steps than a budget holds; sweep the steps
        dr = [_point("dynamic relaxation, step budget", "max_iter", n,
                     {"rtol": 1e-10, "relaxation": {"damping": "kinetic", "max_iter": n}},
                     repeats=1, warmup=False) for n in (1_000, 3_000, 10_000, 30_000)]
        out.append(Task(FAMILY, f"newton vs dynamic relaxation ({name})", _sweep,
                        {"problem": name, "points": dr, "repeats": 1}, budget_s=60.0))
    return out


def _point(method: str, knob: str, value: Any, solve: Mapping[str, Any], *,
           repeats: int | None = None, warmup: bool = True) -> dict[str, Any]:
    """One point of a sweep (picklable): the series, the knob and its value, the solve's keywords.

    ``solve`` holds :func:`solve_static` keywords in picklable form: ``solver`` a name of
    :data:`_SOLVER_LABELS`, ``adaptive`` an initial step of LoadStepping, ``arc`` an initial
    step of ArcLength, ``relaxation`` the RelaxationOptions fields.
    """
    return {"method": method, "knob": knob, "value": value, "solve": dict(solve),
            "repeats": repeats, "warmup": warmup}


# ----------------------------------------------------------------------------- solves
_SOLVER_LABELS = {"banded": "banded", "superlu": "superlu", "spsolve": "spsolve",
                  "cg": "cg (jacobi)"}


def jacobi_cg(matrix: Any, rhs: np.ndarray) -> np.ndarray:
    """Jacobi-preconditioned conjugate gradients to relative residual 1e-12 (SciPy's ``cg``).

    Parameters
    ----------
    matrix : scipy.sparse matrix of shape (n, n)
        The (symmetric positive definite) tangent.
    rhs : ndarray of shape (n,)

    Returns
    -------
    ndarray of shape (n,)
        The approximate solution (after at most ``20 n`` iterations).
    """
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    diag = matrix.diagonal()
    precond = sp.diags(1.0 / np.where(diag != 0, diag, 1.0))
    x, _info = spla.cg(matrix, rhs, rtol=1e-12, maxiter=20 * rhs.shape[0], M=precond)
    return np.asarray(x)


def _linear_solver(name: str) -> Any:
    from rodlaw.lattice import CallableSolver

    if name in ("banded", "superlu"):
        return name
    if name == "spsolve":
        import scipy.sparse.linalg as spla

        return CallableSolver(spla.spsolve, "spsolve")
    if name == "cg":
        return CallableSolver(jacobi_cg, "cg (jacobi)")
    raise ValueError(f"unknown linear solver {name!r}; valid: {', '.join(_SOLVER_LABELS)}")


def solve_options(spec: Mapping[str, Any]) -> dict[str, Any]:
    """:func:`rodlaw.lattice.solve_static` keywords from a point's picklable ``solve`` spec."""
    from rodlaw.lattice import ArcLength, LoadStepping, RelaxationOptions

    kw = dict(spec)
    if "solver" in kw:
        kw["solver"] = _linear_solver(kw["solver"])
    if "adaptive" in kw:
        kw["load_steps"] = LoadStepping(initial=float(kw.pop("adaptive")))
    if "arc" in kw:
        kw["method"] = "arc-length"
        kw["arc"] = ArcLength(initial=float(kw.pop("arc")))
    if "relaxation" in kw:
        kw["method"] = "relaxation"
        kw["relaxation"] = RelaxationOptions(**kw["relaxation"])
    return kw


@functools.lru_cache(maxsize=8)
def _lattice(cells: int, section: tuple[int, int], shear: float) -> tuple[Any, Any]:
    from rodlaw.lattice import Lattice, TipLoad

    return Lattice.cantilever(cells, section), TipLoad(force=(0.0, shear, 0.0))


def _setup(problem: str) -> tuple[Any, Any, str]:
    spec = PROBLEMS[problem]
    lat, load = _lattice(int(spec["cells"]), tuple(spec["section"]), float(spec["shear"]))
    ny, nz = spec["section"]
    case = f"{spec['cells']}x{ny}x{nz} ({lat.n_springs:,} springs), tip shear {spec['shear']:g}"
    return lat, load, case


@functools.lru_cache(maxsize=8)
def reference_tip(problem: str) -> tuple[float, float, float]:
    """Tip displacement (lattice units, shape (3,)) of the reference run of a problem.

    Newton, banded solver, 7 equal load steps, ``rtol = 1e-14`` (:data:`REFERENCE`); cached
    per process.

    Raises
    ------
    rodlaw.lattice.ConvergenceError
        The reference run did not converge.
    """
    from rodlaw.lattice import solve_static

    lat, load, _ = _setup(problem)
    eq = solve_static(lat, load, **REFERENCE)
    return tuple(float(c) for c in eq.tip_displacement)  # type: ignore[return-value]


# ----------------------------------------------------------------------------- the sweep
def _sweep(budget_s: float, problem: str, points: Sequence[Mapping[str, Any]],
           repeats: int) -> list[dict[str, Any]]:
    """Time each point's solve of the problem and its tip error against the reference."""
    from rodlaw.lattice import solve_static

    t0 = time.perf_counter()
    lat, load, case = _setup(problem)
    ref = np.asarray(reference_tip(problem))
    rows: list[dict[str, Any]] = []
    last: dict[str, float] = {}
    for i, p in enumerate(points):
        method, knob, value = p["method"], p["knob"], p["value"]
        left = budget_s - (time.perf_counter() - t0)
        prev = last.get(method)
        if left <= 0 or (prev is not None and prev > left):
            why = (f"the previous point of the series took {prev:.3g} s" if prev is not None
                   else "the budget is spent")
            rows.append(skipped(FAMILY, method, case,
                                f"skipped: {why}, {max(left, 0.0):.3g} s of the task's "
                                f"{budget_s:g} s budget left", knob=knob, value=value,
                                springs=lat.n_springs))
            continue
        share = left / (len(points) - i)
        try:
            kw = solve_options(p["solve"])

            def solve(kw: dict[str, Any] = kw) -> Any:
                return solve_static(lat, load, raise_on_failure=False, **kw)

            timing = measure(solve, repeats=int(p.get("repeats") or repeats),
                             budget_s=share, warmup=bool(p.get("warmup", True)))
        except Exception as exc:  # one bad point must not lose the sweep
            log.warning("lattice bench %s %s=%s failed: %s", method, knob, value, exc)
            rows.append(row(FAMILY, method, case, knob=knob, value=value, status="failed",
                            springs=lat.n_springs, note=f"{type(exc).__name__}: {exc}"[:300]))
            continue
        last[method] = timing.median
        rows.append(_point_row(timing, method, case, knob, value, lat, ref))
    return rows


def _point_row(timing: Any, method: str, case: str, knob: str, value: Any, lat: Any,
               ref: np.ndarray) -> dict[str, Any]:
    eq = timing.result
    err = float(np.linalg.norm(eq.tip_displacement - ref) / lat.length)
    if eq.method == "relaxation":
        note = f"{eq.iterations} relaxation steps, |R| {eq.residual:.1e}"
    else:
        note = f"{eq.iterations} iterations, {eq.load_steps} load step(s), |R| {eq.residual:.1e}"
    if not eq.converged:
        reason = str(eq.info.get("reason", ""))
        note = (f"stopped at max_iter (not converged); {note}" if "relaxation steps" in reason
                else f"not converged: {reason[:120]}; {note}")
    return row(FAMILY, method, case, timing=timing, knob=knob, value=value,
               error=err if math.isfinite(err) else math.nan, error_measure=ERROR_MEASURE,
               reference=REFERENCE_TEXT, springs=lat.n_springs,
               status="ok" if math.isfinite(err) else "failed", note=note)


# ----------------------------------------------------------------------------- peers
def peer_tasks(quick: bool) -> list[Task]:
    """The tasks of the ``peers`` family: OpenSeesPy and rodlaw on the same lattices.

    Parameters
    ----------
    quick : bool
        The paper's lattice only (a few seconds); otherwise also 100 cells of 4x4 and 8x8
        (49,800 springs: about a minute of OpenSees), within 150 s.
    """
    problems = ["paper"] if quick else ["paper", "100x4x4", "100x8x8"]
    return [Task(PEER_FAMILY, "openseespy vs rodlaw, " + ", ".join(problems), _peer_sweep,
                 {"problems": problems, "repeats": 3 if quick else 5},
                 budget_s=8.0 if quick else 150.0)]


def _peer_case(problem: str) -> tuple[str, Any]:
    spec = PROBLEMS[problem]
    lat, _load = _lattice(int(spec["cells"]), tuple(spec["section"]), float(spec["shear"]))
    ny, nz = spec["section"]
    return f"{lat.n_springs:,} springs ({spec['cells']}x{ny}x{nz})", lat


def _peer_sweep(budget_s: float, problems: Sequence[str], repeats: int
                ) -> list[dict[str, Any]]:
    t0 = time.perf_counter()
    if not opensees.installed():  # not imported here: OpenSees prints to stdout at exit
        return [skipped(PEER_FAMILY, "openseespy", "", PEER_INSTALL)]
    rows: list[dict[str, Any]] = []
    history: list[tuple[int, float, float]] = []  # springs, rodlaw s, openseespy s
    for i, problem in enumerate(problems):
        case, lat = _peer_case(problem)
        spec = {**PROBLEMS[problem], "section": list(PROBLEMS[problem]["section"]),
                "repeats": repeats}

        def left() -> float:
            return budget_s - (time.perf_counter() - t0)

        share = left() / (len(problems) - i)
        try:
            mine = run_child(f"{__name__}:_rodlaw_child", {**spec, "budget_s": share / 4},
                             timeout=max(left(), 1.0))
        except subprocess.TimeoutExpired:
            rows.append(skipped(PEER_FAMILY, "rodlaw", case, "did not finish within the "
                                "budget (killed)", springs=lat.n_springs))
            break
        ref = np.asarray(mine["tip_ref"])
        t_mine = float(np.median(mine["times"]))
        rows.append(row(PEER_FAMILY, "rodlaw", case, knob="settings",
                        value="newton banded, rtol 1e-10", **_time_columns(mine["times"]),
                        error=float(np.linalg.norm(np.asarray(mine["tip"]) - ref)
                                    / lat.length),
                        error_measure="tip |dr| / L vs rodlaw rtol 1e-14",
                        reference="rodlaw newton banded, rtol 1e-14", springs=lat.n_springs,
                        peak_mb=mine["peak_mb"], note=f"{mine['iterations']} iterations"))
        estimate = _peer_estimate(history, lat.n_springs, t_mine)
        if estimate is not None and estimate > left():
            rows.append(skipped(PEER_FAMILY, "openseespy", case,
                                f"estimated {estimate:.3g} s (scaled from the smaller sizes), "
                                f"{max(left(), 0.0):.3g} s of the task's {budget_s:g} s budget "
                                "left", springs=lat.n_springs))
            continue
        try:
            peer = run_child(f"{__name__}:_opensees_child",
                             {**spec, "budget_s": max(left() - (estimate or 0.0), 0.0)
                              / (len(problems) - i)},
                             timeout=max(left(), 1.0))
        except subprocess.TimeoutExpired:
            rows.append(skipped(PEER_FAMILY, "openseespy", case,
                                f"did not finish in the {budget_s:g} s budget (killed)",
                                springs=lat.n_springs))
            continue
        except RuntimeError as exc:
            if "ImportError" not in str(exc):
                raise
            rows.append(skipped(PEER_FAMILY, "openseespy", case,
                                f"{PEER_INSTALL} (it is installed but does not import: its "
                                "shared libraries, Debian's libblas3 and liblapack3, may be "
                                f"missing) - {str(exc)[-160:]}", springs=lat.n_springs))
            break
        t_peer = float(np.median(peer["times"]))
        history.append((lat.n_springs, t_mine, t_peer))
        rows.append(row(PEER_FAMILY, "openseespy", case, knob="settings",
                        value=(f"corotTruss, Newton, {PEER_SETTINGS['steps']} load steps, "
                               f"{PEER_SETTINGS['test']} {PEER_SETTINGS['tol']:g}, "
                               f"{PEER_SETTINGS['system']}"),
                        **_time_columns(peer["times"]),
                        error=float(np.linalg.norm(np.asarray(peer["tip"]) - ref) / lat.length),
                        error_measure="tip |dr| / L vs rodlaw rtol 1e-14",
                        reference="rodlaw newton banded, rtol 1e-14", springs=lat.n_springs,
                        peak_mb=peer["peak_mb"],
                        note=(f"openseespy / rodlaw = {t_peer / t_mine:.0f}x (OpenSees analysis "
                              f"time only, model building excluded; openseespy "
                              f"{peer['version']})")))
    return rows


def _time_columns(times: Sequence[float]) -> dict[str, Any]:
    return {"seconds_median": float(np.median(times)), "seconds_min": float(min(times)),
            "seconds_max": float(max(times)), "repeats": len(times)}


def _peer_estimate(history: Sequence[tuple[int, float, float]], springs: int,
                   t_rodlaw: float) -> float | None:
    """OpenSees seconds at ``springs``: a power law of the sizes measured (>= 2), else rodlaw's
    growth from the last size (OpenSees has grown at least as fast in every run)."""
    if not history:
        return None
    n_last, r_last, p_last = history[-1]
    if len(history) >= 2:
        n = np.log([h[0] for h in history])
        slope = float(np.polyfit(n, np.log([h[2] for h in history]), 1)[0])
        return p_last * (springs / n_last) ** max(slope, 1.0)
    return p_last * max(t_rodlaw / r_last, springs / n_last)


def _rodlaw_child(spec: Mapping[str, Any]) -> dict[str, Any]:
    """In a child: time rodlaw's default solve, its peak memory, and a tight reference tip."""
    from rodlaw.lattice import Lattice, TipLoad, solve_static

    lat = Lattice.cantilever(int(spec["cells"]), tuple(spec["section"]))
    load = TipLoad(force=(0.0, float(spec["shear"]), 0.0))
    warm_up_lattice()
    solve_static(lat, load)
    reset_peak_rss()
    before = max_rss_mb()
    timing = measure(lambda: solve_static(lat, load), repeats=int(spec["repeats"]),
                     budget_s=float(spec["budget_s"]), warmup=False)
    peak = max_rss_mb() - before
    eq = timing.result
    ref = solve_static(lat, load, rtol=1e-14)
    return {"times": list(timing.times), "tip": eq.tip_displacement.tolist(),
            "tip_ref": ref.tip_displacement.tolist(), "peak_mb": peak,
            "iterations": int(eq.iterations)}


def _opensees_child(spec: Mapping[str, Any]) -> dict[str, Any]:
    """In a child: solve with OpenSeesPy until the repeats or the budget; analysis times, peak."""
    cells, section = int(spec["cells"]), (int(spec["section"][0]), int(spec["section"][1]))
    force = (0.0, float(spec["shear"]), 0.0)
    if not opensees.available():  # the import (and its shared libraries), before measuring
        raise ImportError("openseespy does not import (see the debug log)")
    reset_peak_rss()
    before = max_rss_mb()
    times: list[float] = []
    res: dict[str, Any] = {}
    spent, last, t0 = 0.0, 0.0, time.perf_counter()
    # a repeat starts only if one more (as long as the last) fits the budget: a killed child
    # loses every repeat
    while len(times) < int(spec["repeats"]) and (
            not times or spent + last <= float(spec["budget_s"])):
        t1 = time.perf_counter()
        res = opensees.solve_opensees(cells, section, force, **PEER_SETTINGS)
        times.append(float(res["seconds"]))
        last = time.perf_counter() - t1
        spent = time.perf_counter() - t0
    return {"times": times, "tip": list(res["tip_displacement"]),
            "peak_mb": max_rss_mb() - before, "version": res["opensees_version"]}
