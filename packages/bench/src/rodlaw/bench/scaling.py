"""Benchmark family ``scaling``: lattice solve time and peak memory against the number of springs.

The problem is a cantilever of square section (8x8 nodes by default) lengthened until it has
about 10^3, 3 10^3, ... 10^6 springs (quick mode: 10^3 to 10^4), under a dead tip shear along
+y that would bend it by 5% of its length by Euler-Bernoulli theory (``F = 3 * 0.05 * EI /
L^2`` with the section's interior bending stiffness ``EI`` measured once by
:func:`rodlaw.lattice.stiffness_references` on a 20-cell lattice of the same section; the
shortest lattices, a few cells long, bend more because of shear: the ``note`` gives the
deflection reached). Each size is solved with the default settings (Newton, banded Cholesky,
adaptive load steps, rtol 1e-10) in a fresh Python process, so that its peak resident set
is that solve's own:

* the child imports rodlaw.lattice, builds the lattice and the load, solves a 2-cell lattice
  once (lazy imports, BLAS buffers) and, where a solve is quick, the lattice itself once
  (untimed); then it returns freed heap memory to the system, resets the kernel's
  high-water mark of its resident set (``/proc/self/clear_refs``, Linux) and reads the peak
  (``VmHWM``, else ``ru_maxrss``: see :func:`max_rss_mb`); after the timed solves it reads
  the peak again. ``peak_mb`` is the difference: the memory the solve added at its peak
  (assembly, factorization, result), in MB (2^20 bytes), without the interpreter, the
  imports and the lattice. Where the mark cannot be reset the difference is taken against
  the peak after the imports, and the row's ``note`` says so;
* the time columns are those of :func:`~rodlaw.bench.core.measure` in the child
  (repeats within the size's share of the time budget).

Rows have ``springs``, ``peak_mb`` and the time columns; ``error`` is left empty (the solves
are converged to the default tolerance; the ``note`` gives the iterations, the load steps, the
tip deflection and the force residual). A size that would not fit the rest of the task's
budget (its time estimated from the sizes measured before it with the fitted exponent, see
:func:`fit_exponent`) is a ``skipped`` row saying so; a child is also killed when it overruns
the budget.

:func:`fit_exponent` fits ``time ~ c N^p`` and ``peak_mb ~ c N^q`` by least squares in log-log;
:func:`chart` draws both against N with the fitted exponents in the legend.

The subprocess protocol (:func:`run_child`) is shared with the ``peers`` family
(:mod:`.lattice`).
"""

from __future__ import annotations

import contextlib
import importlib
import json
import logging
import math
import os
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .core import Task, row, skipped

__all__ = ["FULL_SPRINGS", "QUICK_SPRINGS", "chart", "fit_exponent", "run_child", "tasks"]

log = logging.getLogger("rodlaw.bench")

FAMILY = "scaling"
#: Target spring counts (the lattice has the nearest whole number of cells).
QUICK_SPRINGS = (1_000, 3_000, 10_000)
FULL_SPRINGS = (1_000, 3_000, 10_000, 30_000, 100_000, 300_000, 1_000_000)
#: Nodes across the section of every size.
SECTION = (8, 8)
#: Tip deflection of the linear (Euler-Bernoulli) estimate, as a fraction of the length.
BEND = 0.05
#: Seconds to start a child process and import rodlaw.lattice in it (a floor of the estimate).
_STARTUP_S = 0.6
_MARK = "RODLAW-BENCH-CHILD-RESULT "


def tasks(quick: bool) -> list[Task]:
    """The tasks of the ``scaling`` family: one sweep over the sizes, in ascending order.

    Parameters
    ----------
    quick : bool
        10^3 to 10^4 springs within 8 s (about 2 s on 2 cores); otherwise 10^3 to 10^6
        springs within 240 s.
    """
    springs = QUICK_SPRINGS if quick else FULL_SPRINGS
    return [Task(FAMILY, f"solve time and peak memory, {springs[0]:,} to {springs[-1]:,} springs",
                 _scaling_sweep, {"springs": list(springs), "section": list(SECTION),
                                  "bend": BEND, "repeats": 3 if quick else 5},
                 budget_s=8.0 if quick else 240.0)]


# ----------------------------------------------------------------------------- sizes and load
def cells_for(springs: int, section: Sequence[int] = SECTION) -> int:
    """The number of cells whose cantilever of this section has about ``springs`` springs.

    The spring count of :meth:`rodlaw.lattice.Lattice.cantilever` is affine in the number of
    cells (the clamped layer carries none); the nearest whole number >= 1 is returned.
    """
    from rodlaw.lattice import Lattice

    sec = (int(section[0]), int(section[1]))
    one, two = (Lattice.cantilever(n, sec).n_springs for n in (1, 2))
    per_cell, offset = two - one, one - (two - one)
    return max(1, round((springs - offset) / per_cell))


def bend_force(cells: int, section: Sequence[int] = SECTION, bend: float = BEND,
               ei: float | None = None) -> float:
    """Tip shear (lattice force units) deflecting the cantilever by ``bend * L`` (linear estimate).

    ``F = 3 bend EI / L^2`` with ``L = cells`` (unit spacing) and ``EI`` the interior section
    stiffness of the section (measured on a 20-cell lattice unless given).
    """
    if ei is None:
        ei = section_stiffness(tuple(int(n) for n in section))  # type: ignore[arg-type]
    return 3.0 * bend * ei / float(cells) ** 2


def section_stiffness(section: tuple[int, int]) -> float:
    """Interior bending stiffness EI about a2 of a section (20-cell lattice, small moment)."""
    from rodlaw.lattice import Lattice, stiffness_references

    return float(stiffness_references(Lattice.cantilever(20, section))["EI_interior"])


# ----------------------------------------------------------------------------- child processes
def run_child(target: str, spec: Mapping[str, Any], timeout: float) -> dict[str, Any]:
    """Run ``module:function(spec)`` in a fresh Python process and return its result.

    Parameters
    ----------
    target : str
        ``"package.module:function"``; the function takes the spec (a dict) and returns a
        JSON-serializable dict.
    spec : mapping
        JSON-serializable arguments.
    timeout : float
        Seconds before the child is killed.

    Returns
    -------
    dict
        The function's result.

    Raises
    ------
    subprocess.TimeoutExpired
        The child overran ``timeout`` (it has been killed).
    RuntimeError
        The child failed (the message ends with its stderr) or returned no result.
    """
    code = "from rodlaw.bench.scaling import _child_main; _child_main()"
    env = {**os.environ, "PYTHONHASHSEED": "0"}
    proc = subprocess.run([sys.executable, "-c", code, target, json.dumps(dict(spec))],
                          capture_output=True, text=True, timeout=max(timeout, 1.0), env=env,
                          check=False)
    if proc.returncode != 0:
        raise RuntimeError(f"child {target} exited with {proc.returncode}: "
                           f"{proc.stderr.strip()[-800:]}")
    for line in reversed(proc.stdout.splitlines()):
        if line.startswith(_MARK):
            return dict(json.loads(line[len(_MARK):]))
    raise RuntimeError(f"child {target} returned no result (stdout: {proc.stdout[-300:]!r})")


def _child_main() -> None:
    """Entry point of a child process: ``argv = [-c, target, spec_json]``."""
    target, spec = sys.argv[1], json.loads(sys.argv[2])
    module, _, name = target.partition(":")
    result = getattr(importlib.import_module(module), name)(spec)
    sys.stdout.write(_MARK + json.dumps(result) + "\n")
    sys.stdout.flush()


def reset_peak_rss() -> bool:
    """Reset this process's resident-set high-water mark (Linux); False where not possible.

    Garbage is collected and freed heap memory returned to the system first (glibc's
    ``malloc_trim``, where there is one), so that what a later peak adds is new memory rather
    than pages freed earlier and still resident.
    """
    import gc

    gc.collect()
    with contextlib.suppress(OSError, AttributeError):
        import ctypes

        ctypes.CDLL("libc.so.6").malloc_trim(0)
    try:
        with open("/proc/self/clear_refs", "w", encoding="ascii") as fh:
            fh.write("5")
    except OSError:
        return False
    return True


def max_rss_mb() -> float:
    """Peak resident set of this process in MB (2^20 bytes).

    ``VmHWM`` of ``/proc/self/status`` where there is one (Linux: the mark that
    :func:`reset_peak_rss` resets), else ``ru_maxrss`` (KB on Linux, bytes on macOS). On
    Linux ``ru_maxrss`` also keeps the resident set of the process a child was forked from
    (its pages before ``exec``), so it cannot measure a small child.
    """
    with contextlib.suppress(OSError, ValueError):
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return float(line.split()[1]) / 1024.0
    import resource

    peak = float(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
    return peak / 2**20 if sys.platform == "darwin" else peak / 1024.0


def warm_up_lattice() -> None:
    """Solve a 2-cell lattice once, so that lazy imports and BLAS buffers precede a measurement."""
    from rodlaw.lattice import Lattice, TipLoad, solve_static

    solve_static(Lattice.cantilever(2, (2, 2)), TipLoad(force=(0.0, 1e-3, 0.0)))


def _solve_child(spec: Mapping[str, Any]) -> dict[str, Any]:
    """In a child: build the lattice, time its solve, measure the solve's peak memory.

    ``spec``: ``cells``, ``section``, ``force`` (tip shear along +y), ``repeats``,
    ``budget_s`` (for the timed repeats) and ``warmup`` (solve the lattice itself once
    before the measurement; a 2-cell lattice is always solved first).
    """
    from rodlaw.lattice import Lattice, TipLoad, solve_static

    from .core import measure

    lat = Lattice.cantilever(int(spec["cells"]), tuple(spec["section"]))
    load = TipLoad(force=(0.0, float(spec["force"]), 0.0))
    warm_up_lattice()
    if spec["warmup"]:
        solve_static(lat, load)
    reset = reset_peak_rss()
    before = max_rss_mb()
    timing = measure(lambda: solve_static(lat, load), repeats=int(spec["repeats"]),
                     budget_s=float(spec["budget_s"]), warmup=False)
    after = max_rss_mb()
    eq = timing.result
    return {"times": list(timing.times), "springs": int(lat.n_springs), "dof": int(lat.n_free),
            "peak_mb": after - before, "process_peak_mb": after, "baseline_mb": before,
            "reset": reset, "converged": bool(eq.converged), "iterations": int(eq.iterations),
            "load_steps": int(eq.load_steps), "residual": float(eq.residual),
            "deflection": float(eq.tip_displacement[1] / lat.length)}


# ----------------------------------------------------------------------------- the sweep
def _scaling_sweep(budget_s: float, springs: Sequence[int], section: Sequence[int],
                   bend: float, repeats: int) -> list[dict[str, Any]]:
    t0 = time.perf_counter()
    sec = (int(section[0]), int(section[1]))
    ei = section_stiffness(sec)
    rows: list[dict[str, Any]] = []
    measured: list[dict[str, Any]] = []
    sizes = sorted(int(n) for n in springs)
    for i, target in enumerate(sizes):
        cells = cells_for(target, sec)
        force = bend_force(cells, sec, bend, ei)
        case = f"{sec[0]}x{sec[1]} section, tip shear for a {bend:.0%} bend"
        left = budget_s - (time.perf_counter() - t0)
        estimate, how = _estimate(measured, target)
        if left <= 0 or (estimate is not None and estimate + _STARTUP_S > left):
            why = (f"estimated {estimate:.3g} s for one solve ({how})" if estimate is not None
                   else "no time")
            rows.append(skipped(FAMILY, "newton banded", case,
                                f"~{target:,} springs ({cells} cells) skipped: {why}, "
                                f"{max(left, 0.0):.3g} s of the task's {budget_s:g} s budget "
                                "left", knob="springs", value=f"{target:,}", springs=target))
            continue
        quick_solve = estimate is None or estimate < 1.0
        share = max(left - _STARTUP_S * (len(sizes) - i), 0.0) / (len(sizes) - i)
        # measure() starts another repeat while its budget is not spent: leave room for one
        spec = {"cells": cells, "section": list(sec), "force": force, "repeats": repeats,
                "budget_s": max(min(share, 30.0) - (estimate or 0.0), 0.0),
                "warmup": quick_solve}
        log.debug("scaling: %d springs (%d cells), %.3g s of budget left", target, cells, left)
        try:
            res = run_child(f"{__name__}:_solve_child", spec, timeout=left)
        except subprocess.TimeoutExpired:
            rows.append(skipped(FAMILY, "newton banded", case,
                                f"~{target:,} springs ({cells} cells): the solve did not finish "
                                f"in the {left:.3g} s left of the budget (killed)",
                                knob="springs", value=f"{target:,}", springs=target))
            continue
        measured.append({"springs": res["springs"], "seconds_median": float(np.median(
            res["times"]))})
        rows.append(_row(res, case, cells, target))
    return rows


def _row(res: Mapping[str, Any], case: str, cells: int, target: int) -> dict[str, Any]:
    times = res["times"]
    mem = ("peak added by the solve (high-water mark reset before it)" if res["reset"]
           else "peak over the process's peak before the solve (mark not resettable)")
    note = (f"{cells} cells, {res['dof']:,} dof; {res['iterations']} iterations, "
            f"{res['load_steps']} load step(s), tip deflection {res['deflection']:.3f} L, "
            f"|R| {res['residual']:.1e}; memory: {mem}, process peak "
            f"{res['process_peak_mb']:.0f} MB")
    if not res["converged"]:
        note = "NOT converged; " + note
    return row(FAMILY, "newton banded", case, knob="springs", value=f"{target:,}",
               seconds_median=float(np.median(times)), seconds_min=float(min(times)),
               seconds_max=float(max(times)), repeats=len(times), springs=int(res["springs"]),
               peak_mb=float(res["peak_mb"]), status="ok" if res["converged"] else "failed",
               note=note)


def _estimate(measured: Sequence[Mapping[str, Any]], springs: int) -> tuple[float | None, str]:
    """Median time (s) of one solve at ``springs``, extrapolated from the sizes measured."""
    if not measured:
        return None, ""
    last = measured[-1]
    if len(measured) >= 2:
        p = fit_exponent(measured)["time_exponent"]
        how = f"fitted exponent {p:.2f} over {len(measured)} sizes"
    else:
        p, how = 1.0, "linear from one size"
    if not math.isfinite(p):
        p, how = 1.0, "linear"
    p = max(p, 1.0)  # a solve is at least linear in the springs; small sizes flatter it
    return float(last["seconds_median"] * (springs / last["springs"]) ** p), how


# ----------------------------------------------------------------------------- fit and chart
def _usable(rows: Sequence[Mapping[str, Any]], key: str, min_springs: int
            ) -> tuple[np.ndarray, np.ndarray]:
    n, y = [], []
    for r in rows:
        if r.get("status", "ok") != "ok":
            continue
        s, v = r.get("springs"), r.get(key)
        if (isinstance(s, int | float) and isinstance(v, int | float) and s >= max(min_springs, 1)
                and math.isfinite(v) and v > 0):
            n.append(float(s))
            y.append(float(v))
    return np.asarray(n), np.asarray(y)


def fit_exponent(rows: Sequence[Mapping[str, Any]], min_springs: int = 0) -> dict[str, Any]:
    """Least-squares power laws of time and peak memory against the number of springs.

    Fits ``log t = log c + p log N`` (``t`` the median time ``seconds_median``, s) and
    ``log m = log c_m + q log N`` (``m`` = ``peak_mb``, MB) over the rows with status ok (or
    none), a positive ``springs`` N >= ``min_springs`` and a positive finite value.

    Parameters
    ----------
    rows : sequence of mapping
        Bench rows (``springs``, ``seconds_median``, ``peak_mb``, ``status``).
    min_springs : int
        Leave out smaller lattices (whose time is mostly fixed overhead).

    Returns
    -------
    dict
        ``time_exponent`` p, ``time_prefactor`` c (s), ``memory_exponent`` q,
        ``memory_prefactor`` c_m (MB), ``time_points`` and ``memory_points`` (rows used). An
        exponent is NaN where fewer than two distinct sizes are usable.
    """
    out: dict[str, Any] = {}
    for name, key in (("time", "seconds_median"), ("memory", "peak_mb")):
        n, y = _usable(rows, key, min_springs)
        out[f"{name}_points"] = int(n.size)
        if np.unique(n).size < 2:
            out[f"{name}_exponent"] = math.nan
            out[f"{name}_prefactor"] = math.nan
            continue
        slope, intercept = np.polyfit(np.log(n), np.log(y), 1)
        out[f"{name}_exponent"] = float(slope)
        out[f"{name}_prefactor"] = float(np.exp(intercept))
    return out


def chart(rows: Sequence[Mapping[str, Any]], path: str | os.PathLike[str], *,
          title: str | None = "lattice solve: time and peak memory against springs") -> Path:
    """Log-log chart of solve time and peak memory against springs, fitted exponents in the legend.

    Left panel: median time (s) with min-max bars; right panel: ``peak_mb``. Each has the
    least-squares power law of :func:`fit_exponent` as a dashed line. Skipped sizes are listed
    under the panels. The file is written atomically (a temporary file, then a rename).

    Parameters
    ----------
    rows : sequence of mapping
        Rows of the ``scaling`` family (others are ignored if they carry no ``springs``).
    path : path-like
        ``.png``, ``.svg`` or ``.pdf``; its folder must exist.
    title : str, optional

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ValueError
        No row with springs and a positive time, or an unsupported extension.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    p = Path(path)
    if p.suffix.lower() not in (".png", ".svg", ".pdf"):
        raise ValueError(f"path {str(p)!r}: use a .png, .svg or .pdf file")
    ok = [r for r in rows if r.get("status", "ok") == "ok" and r.get("springs")]
    timed = [r for r in ok if isinstance(r.get("seconds_median"), int | float)
             and math.isfinite(r["seconds_median"]) and r["seconds_median"] > 0]
    if not timed:
        raise ValueError("no scaling row with springs and a positive time to chart")
    fit = fit_exponent(ok)
    fig = Figure(figsize=(10.0, 4.2), dpi=150, layout="constrained")
    FigureCanvasAgg(fig)
    ax_t, ax_m = fig.subplots(1, 2)
    lo = np.array([float(r.get("seconds_min") or r["seconds_median"]) for r in timed])
    hi = np.array([float(r.get("seconds_max") or r["seconds_median"]) for r in timed])
    med = np.array([float(r["seconds_median"]) for r in timed])
    ns = np.array([float(r["springs"]) for r in timed])
    ax_t.errorbar(ns, med, yerr=np.vstack([med - lo, hi - med]), fmt="o", color="#0072B2",
                  ms=5, capsize=2.5, label="median, bars min-max")
    _fit_line(ax_t, ns, fit["time_exponent"], fit["time_prefactor"], "#0072B2", "time")
    ax_t.set_ylabel("solve time (s)")
    n_m, m = _usable(ok, "peak_mb", 0)
    if n_m.size:
        ax_m.plot(n_m, m, "s", color="#D55E00", ms=5, label="peak of the solve")
        _fit_line(ax_m, n_m, fit["memory_exponent"], fit["memory_prefactor"], "#D55E00",
                  "memory")
    ax_m.set_ylabel("peak memory of the solve (MB)")
    for ax in (ax_t, ax_m):
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("springs")
        ax.grid(True, which="major", color="0.88", linewidth=0.8)
        ax.set_axisbelow(True)
        for side in ("top", "right"):
            ax.spines[side].set_visible(False)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8, loc="upper left")
    gone = [str(r.get("value") or r.get("springs")) for r in rows
            if r.get("status") == "skipped" and r.get("springs")]
    if gone:
        fig.text(0.01, 0.005, f"skipped (time budget): {', '.join(gone)} springs", fontsize=7,
                 color="0.4")
    if title:
        fig.suptitle(title, fontsize=10)
    from rodlaw.viz import save_figure

    return save_figure(fig, p, dpi=fig.dpi)


def _fit_line(ax: Any, n: np.ndarray, exponent: float, prefactor: float, colour: str,
              what: str) -> None:
    if not (math.isfinite(exponent) and math.isfinite(prefactor)):
        return
    x = np.geomspace(n.min(), n.max(), 50)
    ax.plot(x, prefactor * x**exponent, "--", color=colour, lw=1.0,
            label=f"{what} $\\propto N^{{{exponent:.2f}}}$ (least squares)")
