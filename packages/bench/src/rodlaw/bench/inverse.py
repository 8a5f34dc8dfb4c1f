"""Benchmark family ``inverse``: curvature from a measured centerline, per method and rule.

Shapes with a known exact curvature come from the forward rod solver: the paper-like
cantilever (``L = 30``, ``EI = 1.25``, 31 stations, spacing ``h = 1``) under the calibration
load, a tip shear ``(0, 0.004, 0)`` (closed-form elastica), and, in full mode, also under
shear + compression + moment (``(-0.001, 0.003, 0)``, ``(0, 0, 0.01)``; shooting at
``rtol = 1e-12``). Each station but the clamp gets seeded Gaussian noise of standard
deviation ``noise * h`` on every coordinate (as a scene's ``[measurement]``), and
:func:`rodlaw.rod.invert_shape` recovers the curvature with the known tip wrench.

* ``case``: the noise level (``"noise-free"``, ``"noise 1e-4 h"``, ``"noise 1e-3 h"``), so
  each level has its own Pareto front;
* ``method``: the curvature method (``tikhonov``, ``spline``, ``savgol``, ``fd``, ``kalman``,
  ``gdm``);
* ``knob`` / ``value``: ``rule`` = ``reml`` / ``gcv`` / ``lcurve`` / ``discrepancy`` (how the
  regularization of ``tikhonov`` and ``spline`` is chosen; the discrepancy rule is given the
  true noise), ``window`` of ``savgol``, ``order`` of ``fd``, and ``noise`` = ``estimated`` /
  ``given`` for the filters ``kalman`` and ``gdm`` (the noise is estimated from the data by
  maximum likelihood, or the true value is passed). Rules that need the noise are skipped
  (a row says so) on noise-free data.

Error (``error_measure``): the RMS over the stations of ``kappa - kappa_exact``, divided by the
range of the exact curvature (its max minus its min), and then the RMS of that over the noise
draws (shapes x seeds); the note names the worst draw. Time: one inversion of the first shape
and seed (the warm-up call pays the per-grid setups that the regularized methods cache).
"""

from __future__ import annotations

import functools
import logging
import math
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .core import Task, row, skipped
from .rod import Clock, join_notes, sci, timed_quietly

__all__ = ["KNOBS", "NOISE", "SHAPES", "case_name", "curvature_error", "invert", "method_sweep",
           "shape", "tasks"]

log = logging.getLogger("rodlaw.bench")

FAMILY = "inverse"
LENGTH = 30.0
EI = 1.25
STATIONS = 31
SPACING = LENGTH / (STATIONS - 1)
#: The shapes: name -> (tip force, tip moment), global components.
SHAPES: dict[str, tuple[tuple[float, float, float], tuple[float, float, float]]] = {
    "tip shear": ((0.0, 0.004, 0.0), (0.0, 0.0, 0.0)),
    "shear + compression + moment": ((-0.001, 0.003, 0.0), (0.0, 0.0, 0.01)),
}
#: Noise levels (fractions of the station spacing): quick, full.
NOISE = {True: (0.0, 1e-3), False: (0.0, 1e-4, 1e-3)}
#: The knob of each method and its values: quick, full.
KNOBS: dict[str, tuple[str, tuple[Any, ...], tuple[Any, ...]]] = {
    "tikhonov": ("rule", ("reml", "gcv", "lcurve", "discrepancy"),
                 ("reml", "gcv", "lcurve", "discrepancy")),
    "spline": ("rule", ("reml", "gcv", "lcurve", "discrepancy"),
               ("reml", "gcv", "lcurve", "discrepancy")),
    "savgol": ("window", (5, 9, 15), (5, 7, 9, 11, 15, 21)),
    "fd": ("order", (2, 4, 8), (2, 4, 6, 8)),
    "kalman": ("noise", ("estimated", "given"), ("estimated", "given")),
    "gdm": ("noise", ("estimated", "given"), ("estimated", "given")),
}
ERROR_MEASURE = "RMS curvature error / curvature range (RMS over noise draws)"


def case_name(noise: float) -> str:
    """The ``case`` of a noise level (a fraction of the station spacing)."""
    return "noise-free" if noise == 0 else f"noise {sci(noise)} h"


@functools.lru_cache(maxsize=8)
def _forward(name: str) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    from rodlaw.rod import LinearLaw, Rod, solve_forward

    force, moment = SHAPES[name]
    sol = solve_forward(Rod(LENGTH, (LinearLaw(EI), LinearLaw(EI))), force, moment,
                        stations=STATIONS, rtol=1e-12, atol=1e-14)
    for a in (sol.s, sol.positions, sol.curvature):
        a.setflags(write=False)
    return sol.s, sol.positions, sol.curvature[:, 1]


def shape(name: str, noise: float, seed: int) -> dict[str, Any]:
    """A measured shape: exact forward solution plus seeded noise.

    Parameters
    ----------
    name : str
        A key of :data:`SHAPES`.
    noise : float
        Standard deviation of the noise on each coordinate, as a fraction of the station
        spacing (>= 0); the clamp station is exact.
    seed : int
        Seed of the noise: every method sees the same draw, and every noise level the same
        standard-normal draw scaled to its level.

    Returns
    -------
    dict
        ``s`` (n,) arc length, ``points`` (n, 3) noisy centerline (length), ``kappa`` (n,)
        exact curvature about a2 (1/length), ``force`` and ``moment`` (3,), ``sigma`` (the
        noise's standard deviation, length).
    """
    s, pos, kappa = _forward(name)
    points = np.array(pos)
    sigma = noise * SPACING
    if sigma > 0:
        rng = np.random.default_rng([seed, list(SHAPES).index(name)])
        points[1:] += sigma * rng.standard_normal(points[1:].shape)
    force, moment = SHAPES[name]
    return {"s": s, "points": points, "kappa": kappa, "force": force, "moment": moment,
            "sigma": sigma}


def curvature_error(kappa: NDArray[np.float64], exact: NDArray[np.float64]) -> float:
    """RMS of ``kappa - exact`` over the stations over the range of ``exact`` (dimensionless)."""
    return float(np.sqrt(np.mean((np.asarray(kappa) - exact) ** 2)) / np.ptp(exact))


def invert(data: dict[str, Any], method: str, value: Any) -> Any:
    """:func:`rodlaw.rod.invert_shape` of a measured shape with one method and knob value."""
    from rodlaw.rod import invert_shape

    args = (data["points"], data["force"], data["moment"])
    knob = KNOBS[method][0]
    if method in ("kalman", "gdm"):
        if value == "given":
            # invert_shape's own noise= does not reach the filters: pass it to the filter
            from rodlaw.rod.inverse.filtering import curvature_by_filter

            fn = functools.partial(curvature_by_filter, method=method, noise=data["sigma"])
            fn.takes = "points"  # type: ignore[attr-defined]
            return invert_shape(*args, s=data["s"], method=fn)
        return invert_shape(*args, s=data["s"], method=method)
    noise = data["sigma"] if value == "discrepancy" else None
    return invert_shape(*args, s=data["s"], method=method, noise=noise, **{knob: value})


def method_sweep(budget_s: float, *, method: str, values: Sequence[Any],
                 noises: Sequence[float], seeds: int = 1, shapes: Sequence[str] = ("tip shear",),
                 repeats: int = 5) -> list[dict[str, Any]]:
    """Rows of one curvature method: every knob value at every noise level.

    Parameters
    ----------
    budget_s : float
        Wall-time budget (s); points that no longer fit become skipped rows.
    method : str
        A key of :data:`KNOBS`.
    values : sequence
        The knob's values.
    noises : sequence of float
        Noise levels (fractions of the station spacing).
    seeds : int
        Noise draws per shape (noise-free data has one).
    shapes : sequence of str
        Keys of :data:`SHAPES`; the first is the one timed.
    repeats : int
        Timed repeats per point.
    """
    clock = Clock(budget_s)
    knob = KNOBS[method][0]
    points = [(nz, v) for nz in noises for v in values]
    reference = (f"exact curvature of the forward solutions ({', '.join(shapes)}), "
                 f"{STATIONS} stations")
    rows = []
    for i, (nz, v) in enumerate(points):
        cols = {"knob": knob, "value": v, "error_measure": ERROR_MEASURE,
                "reference": reference}
        case = case_name(nz)
        if nz == 0 and v in ("discrepancy", "given"):
            what = "the discrepancy rule" if v == "discrepancy" else "giving the noise"
            rows.append(skipped(FAMILY, method, case, f"{what} needs noise > 0", **cols))
            continue
        if clock.left() <= 0:
            rows.append(skipped(FAMILY, method, case, clock.spent_note(f"{knob}={v}"), **cols))
            continue
        draws = [(name, k) for name in shapes for k in range(seeds if nz > 0 else 1)]
        first = shape(draws[0][0], nz, draws[0][1])
        timing, warned = timed_quietly(lambda d=first, v=v: invert(d, method, v),
                                       repeats=repeats, budget_s=clock.share(len(points) - i))
        errors = [curvature_error(timing.result.planar.kappa, first["kappa"])]
        for name, k in draws[1:]:
            data = shape(name, nz, k)
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                kappa = invert(data, method, v).planar.kappa
            warned += [m for m in (f"{w.category.__name__}: {w.message}" for w in caught)
                       if m not in warned]
            errors.append(curvature_error(kappa, data["kappa"]))
        err = math.sqrt(float(np.mean(np.square(errors))))
        worst = int(np.argmax(errors))
        note = join_notes(
            f"{len(draws)} draw{'s' if len(draws) > 1 else ''}",
            f"worst {errors[worst]:.2e} ({draws[worst][0]}, seed {draws[worst][1]})"
            if len(draws) > 1 else "",
            *(f"warned {w}" for w in warned))
        rows.append(row(FAMILY, method, case, timing=timing, error=err, note=note, **cols))
    return rows


def tasks(quick: bool) -> list[Task]:
    """The ``inverse`` family's tasks: one per curvature method.

    Parameters
    ----------
    quick : bool
        Noise-free and 1e-3 h, one shape and one seed, 3 repeats (under a second in all);
        otherwise noise-free, 1e-4 h and 1e-3 h, both shapes, 5 seeds and 15 repeats.
    """
    noises = NOISE[quick]
    if quick:
        kw: dict[str, Any] = {"seeds": 1, "shapes": ("tip shear",), "repeats": 3}
        budget = 5.0
    else:
        kw = {"seeds": 5, "shapes": tuple(SHAPES), "repeats": 15}
        budget = 30.0
    out = []
    for method, (knob, quick_values, full_values) in KNOBS.items():
        values = quick_values if quick else full_values
        out.append(Task(FAMILY, f"{method} over {knob}", method_sweep,
                        {"method": method, "values": values, "noises": noises, **kw}, budget))
    return out
