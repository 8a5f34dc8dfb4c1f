"""Benchmark family ``stability``: a stability map, noise x method -> law and validation error.

The problem is the paper's (``scenes/paper.toml``): the lattice
``Lattice.cantilever(30, (2, 2))`` (L = 30 h, h = 1), calibrated under a tip shear
``(0, 0.004, 0)`` and validated under the force ``(-0.001, 0.003, 0)`` with the moment
``(0, 0, 0.01)``. Both lattices are solved once per process (cached). The calibration
centerline (:meth:`~rodlaw.lattice.Equilibrium.centerline`, 31 stations) is measured with
seeded Gaussian noise of standard deviation ``noise x h`` on each coordinate of every station
but the clamp (exact); the draw is a standard normal per seed scaled to the level (common
random numbers: every method and level sees the same draw). Noise levels: 0, 1e-4, 1e-3,
3e-3 and 1e-2 h (quick: 0, 1e-3, 1e-2 h).

*Methods* (the rows of the map; ``method`` is the label):

* ``"<curvature> + polynomial"``: :func:`rodlaw.rod.invert_shape` with the curvature method
  ``tikhonov``, ``spline``, ``savgol``, ``fd`` or ``kalman`` (quick: tikhonov, savgol, fd; each
  with its default rule / knob), then ``create("polynomial", odd=True)`` (degree by grouped
  CV and the one-standard-error rule, as in the study) fitted to the samples;
* ``"<curvature> + polynomial EIV"``: the same with the errors-in-variables option
  ``create("polynomial", odd=True, regress="curvature")``;
* ``"output-error cubic"``: :func:`rodlaw.estimators.fit_output_error` ``("cubic", shapes=[(s,
  points)], loads=[(force, moment)])``, which fits the law to the measured shape itself (no
  curvature method).

The two variants are used when the installed :mod:`rodlaw.estimators` has them; otherwise each
of their methods gives one ``status = "skipped"`` row (no case) saying "not available yet".

Rows. Per (method, noise level) two rows, with ``knob = "noise"`` and ``value`` the level in h
(``"0"``, ``"1e-3"``, ...):

* case ``"noise <level> h"``: the *law error* ``|EI(0) / EI_interior - 1|``, EI(0) the
  estimated law's stiffness at zero curvature and ``EI_interior`` the lattice's homogenized
  bending stiffness (:func:`rodlaw.lattice.stiffness_references`, about a2: 1.25 here);
* case ``"noise <level> h (validation)"``: the *validation error*, the centerline RMS
  ``sqrt(mean |r(s_i) - c_i|^2) / L`` at the 31 lattice stations of the forward rod
  (:func:`rodlaw.rod.solve_forward`, ``Rod(length=30, bending=(law, law))``, torsion linear
  with GJ = EI(0): the load is planar) against the validation lattice's centerline.

Both rows carry the same time: the estimation (the inverse and the fit, or the output-error
fit) of the first seed, median of repeats after a warm-up (none for the output-error fit,
which is slow), min-max spread; the forward prediction is not timed. With noise the error is
the median over the seeds (full mode: 5; quick mode: 1), and the note gives the min-max over
them. A seed whose estimation or prediction fails makes the row ``status = "failed"`` (a loud
failure: the map marks the cell), the reason and the failing seeds in the note; the error is
then the median of the seeds that did not fail (empty if none). Points that would start after
the task's time budget is spent are ``status = "skipped"``. The sweep runs with BLAS limited
to one thread (:mod:`threadpoolctl`): its matrices are tiny, and a threaded BLAS on a loaded
machine made the fits 10-15x slower (oversubscription), not faster.

:func:`chart` draws the map (two heat maps side by side, log colour scale, values in the
cells, failed cells hatched); :func:`write_map_csv` writes it as ``stability.csv`` (one line
per method and noise level); :func:`summary_lines` gives the summary's table.

*Laws along s* (:mod:`.fields`: the stiffness-field, typed and tensor estimators and the
per-cell output-error fit, on the random two-type lattice of issue 15) have a map of their
own: rows of this family whose case starts with :data:`FIELD_CASE_PREFIX`, ``knob`` the
condition varied (``noise``, ``loads``, ``contrast``) and a verdict per cell of the map by the
stated criteria of :func:`rodlaw.bench.fields.verdicts` (validation <= 0.1 % of L, or loud: the
method raised a clear error). :func:`field_chart` draws it (``stability-fields.png``: per-cell
EI error and validation error, one panel per condition, the verdict in each cell),
:func:`write_field_map_csv` writes ``stability-fields.csv`` and :func:`field_summary_lines` the
summary's table. The homogeneous map above leaves these rows out.
"""

from __future__ import annotations

import csv
import io
import logging
import math
import os
import statistics
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from .core import Task, Timing, measure, row, skipped, write_text_atomic
from .rod import Clock, join_notes, sci

__all__ = ["CURVATURES", "FAMILY", "FIELD_CASE_PREFIX", "NOISES", "chart", "estimate",
           "field_case", "field_chart", "field_map", "field_summary_lines", "is_field_row",
           "map_cells", "noise_case", "run_seeds", "summary_lines", "sweep_method", "tasks",
           "variant_missing", "write_field_map_csv", "write_map_csv"]

log = logging.getLogger("rodlaw.bench")

FAMILY = "stability"
CELLS, SECTION = 30, (2, 2)
CAL_FORCE, CAL_MOMENT = (0.0, 0.004, 0.0), (0.0, 0.0, 0.0)
VAL_FORCE, VAL_MOMENT = (-0.001, 0.003, 0.0), (0.0, 0.0, 0.01)
#: Noise levels (standard deviation per coordinate, in lattice spacings): quick, full.
NOISES: dict[bool, tuple[float, ...]] = {True: (0.0, 1e-3, 1e-2),
                                         False: (0.0, 1e-4, 1e-3, 3e-3, 1e-2)}
#: Curvature methods of :func:`rodlaw.rod.invert_shape`: quick, full.
CURVATURES: dict[bool, tuple[str, ...]] = {True: ("tikhonov", "savgol", "fd"),
                                           False: ("tikhonov", "spline", "savgol", "fd",
                                                   "kalman")}
SEEDS: dict[bool, tuple[int, ...]] = {True: (0,), False: (0, 1, 2, 3, 4)}
#: The law family of the output-error fit.
OUTPUT_ERROR_LAW = "cubic"
#: Forward-solve tolerances (those of the study).
ROD_RTOL, ROD_ATOL = 1e-8, 1e-10
#: Estimators: key -> (label suffix, description).
ESTIMATORS = {"polynomial": "polynomial", "eiv": "polynomial EIV",
              "output-error": f"output-error {OUTPUT_ERROR_LAW}"}

LAW_MEASURE = "|EI(0) / EI_interior - 1| (median over seeds)"
VALIDATION_MEASURE = ("validation centerline RMS |r - c| / L at the 31 lattice stations "
                      "(median over seeds)")
LAW_REFERENCE = "EI_interior of rodlaw.lattice.stiffness_references (a2) of the paper lattice"
VALIDATION_REFERENCE = (f"the paper lattice under force {list(VAL_FORCE)}, moment "
                        f"{list(VAL_MOMENT)}")
_FAILURES = (RuntimeError, ValueError, ArithmeticError, np.linalg.LinAlgError)
_T = TypeVar("_T")


def noise_case(noise: float, validation: bool = False) -> str:
    """The case of a noise level: ``"noise 0 h"``, ``"noise 1e-3 h (validation)"``."""
    return f"noise {_level(noise)} h" + (" (validation)" if validation else "")


def _level(noise: float) -> str:
    return "0" if noise == 0 else sci(noise)


def method_label(curvature: str | None, estimator: str) -> str:
    """The ``method`` of a row: ``"fd + polynomial"``, ``"output-error cubic"``."""
    return ESTIMATORS[estimator] if curvature is None else \
        f"{curvature} + {ESTIMATORS[estimator]}"


# ----------------------------------------------------------------------------- the problem
@dataclass(frozen=True)
class _Problem:
    """The two solved lattices and the stiffness reference (built once per process)."""

    s: NDArray[np.float64]  # (31,) stations of the calibration centerline
    points: NDArray[np.float64]  # (31, 3) its exact centerline
    val_s: NDArray[np.float64]  # (31,) stations of the validation centerline
    val_points: NDArray[np.float64]  # (31, 3) the validation lattice's centerline
    ei_interior: float
    spacing: float
    length: float


@lru_cache(maxsize=1)
def _problem() -> _Problem:
    from rodlaw.lattice import Lattice, TipLoad, solve_static, stiffness_references

    lattice = Lattice.cantilever(CELLS, SECTION)
    ref = stiffness_references(lattice, axis="a2")
    solved = []
    for force, moment in ((CAL_FORCE, CAL_MOMENT), (VAL_FORCE, VAL_MOMENT)):
        eq = solve_static(lattice, TipLoad(force=force, moment=moment), raise_on_failure=False)
        if not eq.converged:
            raise RuntimeError(f"the paper lattice under force {force}, moment {moment} did "
                               f"not converge (residual {eq.residual:.3g})")
        s, c = eq.centerline()
        s, c = np.asarray(s, dtype=float), np.asarray(c, dtype=float)
        s.setflags(write=False)
        c.setflags(write=False)
        solved.append((s, c))
    return _Problem(s=solved[0][0], points=solved[0][1], val_s=solved[1][0],
                    val_points=solved[1][1], ei_interior=float(ref["EI_interior"]),
                    spacing=float(lattice.spacing), length=float(lattice.length))


@lru_cache(maxsize=16)
def _draw(seed: int, shape: tuple[int, int]) -> NDArray[np.float64]:
    z = np.random.default_rng([8, seed]).standard_normal(shape)
    z.setflags(write=False)
    return z


def measured(noise: float, seed: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The calibration centerline as measured: ``(s, points)``, noise ``noise x h``, clamp exact.

    Parameters
    ----------
    noise : float
        Standard deviation of the noise on each coordinate, in lattice spacings (>= 0).
    seed : int
        Seed of the standard-normal draw (the same for every level and method).
    """
    p = _problem()
    points = np.array(p.points)
    if noise > 0:
        points[1:] += noise * p.spacing * _draw(seed, points[1:].shape)
    return p.s, points


# ----------------------------------------------------------------------------- the methods
def variant_missing(estimator: str) -> str | None:
    """Why an estimator variant cannot be used (None: it can).

    ``"eiv"`` needs ``create("polynomial", odd=True, regress="curvature")`` to be accepted,
    ``"output-error"`` needs :func:`rodlaw.estimators.fit_output_error`.
    """
    if estimator == "polynomial":
        return None
    import rodlaw.estimators as estimators

    if estimator == "eiv":
        try:
            estimators.create("polynomial", odd=True, regress="curvature")
        except (TypeError, ValueError) as exc:
            return ("not available yet: create('polynomial', odd=True, regress='curvature') "
                    f"is not accepted ({type(exc).__name__}: {str(exc)[:160]})")
        return None
    if estimator == "output-error":
        if not callable(getattr(estimators, "fit_output_error", None)):
            return "not available yet: rodlaw.estimators has no fit_output_error"
        return None
    raise ValueError(f"unknown estimator {estimator!r}; choose from {', '.join(ESTIMATORS)}")


@dataclass(frozen=True)
class Estimate:
    """An estimated law: the rodlaw Law, its stiffness at zero and what was chosen."""

    law: Any
    ei0: float
    chosen: str


class EstimationFailed(RuntimeError):
    """The estimation ran but did not succeed (e.g. an output-error fit that did not converge)."""


def estimate(curvature: str | None, estimator: str, s: NDArray[np.float64],
             points: NDArray[np.float64]) -> Estimate:
    """Estimate the bending law from one measured calibration shape.

    Parameters
    ----------
    curvature : str or None
        The curvature method of :func:`rodlaw.rod.invert_shape` (None for the output-error
        fit).
    estimator : {"polynomial", "eiv", "output-error"}
    s, points : ndarray
        Stations (n,) and measured centerline (n, 3).

    Raises
    ------
    EstimationFailed, ValueError, RuntimeError
        The estimation failed.
    """
    from rodlaw.estimators import stiffness_at_zero

    if estimator == "output-error":
        from rodlaw.estimators import fit_output_error  # type: ignore[attr-defined]

        fit = fit_output_error(OUTPUT_ERROR_LAW, shapes=[(s, points)],
                               loads=[(CAL_FORCE, CAL_MOMENT)])
        if not fit.success:
            raise EstimationFailed(f"the output-error fit did not succeed: {fit.message}")
        params = np.ravel(np.asarray(getattr(fit, "params", ()), dtype=float))
        chosen = "params [" + ", ".join(f"{v:.6g}" for v in params) + "]"
        return Estimate(fit.law, stiffness_at_zero(fit.law), chosen)
    from rodlaw.estimators import fit_named
    from rodlaw.rod import invert_shape

    inv = invert_shape(points, force=CAL_FORCE, moment=CAL_MOMENT, s=s, method=curvature)
    extra = {"regress": "curvature"} if estimator == "eiv" else {}
    rep = fit_named("polynomial", [inv.planar], odd=True, **extra)  # the shared service
    law = rep.estimator.to_law(warn=False, name=method_label(curvature, estimator))
    return Estimate(law, stiffness_at_zero(law), rep.chosen.split(" (")[0])


def predict(law: Any, ei0: float) -> float:
    """The validation error of a law: centerline RMS / L at the validation lattice's stations."""
    from rodlaw.rod import LinearLaw, Rod, solve_forward

    p = _problem()
    rod = Rod(length=p.length, bending=(law, law), torsion=LinearLaw(max(ei0, 1e-12)))
    sol = solve_forward(rod, force=VAL_FORCE, moment=VAL_MOMENT, stations=p.val_s,
                        rtol=ROD_RTOL, atol=ROD_ATOL)
    from rodlaw.viz.shapes import centerline_error

    d = centerline_error((p.val_s, p.val_points), sol, length=p.length)[1]
    return float(np.sqrt(np.mean(d * d)))


# ----------------------------------------------------------------------------- the sweep
def _why(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}"[:300]


def _warned(caught: Sequence[warnings.WarningMessage]) -> list[str]:
    return list(dict.fromkeys(f"{w.category.__name__}: {w.message}"[:200] for w in caught))


def _aggregate(values: dict[int, float], failures: dict[int, str], seeds: Sequence[int]
               ) -> tuple[float | None, str, str]:
    """(median error or None, status, note) of one metric over the seeds."""
    err = statistics.median(values.values()) if values else None
    parts = []
    if len(seeds) > 1:
        parts.append(f"median of {len(values)} of {len(seeds)} seeds")
        if len(values) > 1:
            parts.append(f"spread {min(values.values()):.3g}-{max(values.values()):.3g}")
    for seed, why in failures.items():
        parts.append(f"seed {seed} failed: {why}")
    status = "failed" if failures else "ok"
    return err, status, join_notes(*parts)


def run_seeds(seeds: Sequence[int], estimate: Callable[[int], _T],
              judge: Callable[[int, _T], None], *, repeats: int = 1, budget_s: float = 0.0,
              warmup: bool = False
              ) -> tuple[Timing | None, dict[int, str], list[warnings.WarningMessage]]:
    """Estimate once per noise seed, the first timed, and judge each estimate.

    Every warning raised meanwhile is recorded (``"always"``), none is shown.

    Parameters
    ----------
    seeds : sequence of int
        The noise seeds, in order.
    estimate : callable seed -> estimate
        The estimation from the measurement of that seed. The first seed's is timed with
        :func:`rodlaw.bench.core.measure` (``repeats``, ``budget_s`` in s, ``warmup``).
    judge : callable (seed, estimate) -> None
        Records what the estimate is worth (not timed; it may catch its own failures).

    Returns
    -------
    timing : Timing or None
        Of the first seed's estimation (None: it failed).
    raised : dict
        Seed -> ``"Type: message"`` of an estimation that raised a failure (RuntimeError,
        ValueError, ArithmeticError, LinAlgError); that seed is not judged.
    caught : list of warnings.WarningMessage
        Every warning of the estimations and judgements.
    """
    timing: Timing | None = None
    raised: dict[int, str] = {}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for k, seed in enumerate(seeds):
            try:
                if k == 0:
                    timing = measure(lambda seed=seed: estimate(seed), repeats=repeats,
                                     budget_s=budget_s, warmup=warmup)
                    result: _T = timing.result
                else:
                    result = estimate(seed)
            except _FAILURES as exc:
                raised[seed] = _why(exc)
                continue
            judge(seed, result)
    return timing, raised, list(caught)


def _point(curvature: str | None, estimator: str, noise: float, seeds: Sequence[int],
           repeats: int, budget_s: float) -> list[dict[str, Any]]:
    """The two rows (law, validation) of one method at one noise level."""
    p = _problem()
    method = method_label(curvature, estimator)
    seeds = seeds if noise > 0 else seeds[:1]
    laws: dict[int, float] = {}
    vals: dict[int, float] = {}
    val_fail: dict[int, str] = {}
    chosen: list[str] = []

    data = {seed: measured(noise, seed) for seed in seeds}  # outside the timed estimation

    def run(seed: int) -> Estimate:
        return estimate(curvature, estimator, *data[seed])

    def judge(seed: int, est: Estimate) -> None:
        laws[seed] = abs(est.ei0 / p.ei_interior - 1.0)
        chosen.append(est.chosen)
        try:
            vals[seed] = predict(est.law, est.ei0)
        except _FAILURES as exc:
            val_fail[seed] = f"the prediction failed: {_why(exc)}"

    timing, raised, caught = run_seeds(seeds, run, judge, repeats=repeats, budget_s=budget_s,
                                       warmup=estimator != "output-error")
    law_fail = {seed: f"the estimation failed: {why}" for seed, why in raised.items()}
    val_fail = {seed: law_fail.get(seed) or val_fail[seed] for seed in seeds
                if seed in law_fail or seed in val_fail}
    warned = _warned(caught)
    picked = "chosen: " + ", ".join(dict.fromkeys(chosen)) if chosen else ""
    time_note = "time: the estimation of the first seed"
    common = {"knob": "noise", "value": _level(noise)}
    out = []
    for (values, fails, validation) in ((laws, law_fail, False), (vals, val_fail, True)):
        err, status, note = _aggregate(values, fails, seeds)
        measure_ = VALIDATION_MEASURE if validation else LAW_MEASURE
        ref = VALIDATION_REFERENCE if validation else LAW_REFERENCE
        cols: dict[str, Any] = {"error_measure": measure_, "reference": ref, "status": status,
                                "note": join_notes(note, picked, time_note, *warned)}
        if err is not None:
            cols["error"] = float(err)
        out.append(row(FAMILY, method, noise_case(noise, validation), timing=timing,
                       **common, **cols))
    return out


def sweep_method(budget_s: float, *, curvature: str | None, estimator: str,
                 noises: Sequence[float], seeds: Sequence[int], repeats: int
                 ) -> list[dict[str, Any]]:
    """The rows of one method (a row of the map) at every noise level.

    Parameters
    ----------
    budget_s : float
        Wall-time budget (s), shared among the noise levels still to run; levels that would
        start after it is spent give skipped rows.
    curvature : str or None
        Curvature method of the inverse (None: the output-error fit).
    estimator : {"polynomial", "eiv", "output-error"}
    noises : sequence of float
        Noise levels (lattice spacings).
    seeds : sequence of int
        Noise seeds (noise 0 uses the first only); errors are medians over them.
    repeats : int
        Timed estimations per level (the first seed).

    Returns
    -------
    list of dict
        Two rows per noise level (law, validation), or one skipped row (no case) if the
        estimator variant is not available.
    """
    from threadpoolctl import threadpool_limits  # a dependency of scikit-learn

    method = method_label(curvature, estimator)
    missing = variant_missing(estimator)
    if missing is not None:
        log.info("bench stability: %s skipped: %s", method, missing)
        return [skipped(FAMILY, method, "", missing)]
    with threadpool_limits(limits=1, user_api="blas"):
        return _sweep(method, curvature, estimator, noises, seeds, repeats, budget_s)


def _sweep(method: str, curvature: str | None, estimator: str, noises: Sequence[float],
           seeds: Sequence[int], repeats: int, budget_s: float) -> list[dict[str, Any]]:
    clock = Clock(budget_s)
    _problem()  # the lattice solves are not part of any point's budget share
    rows: list[dict[str, Any]] = []
    for i, noise in enumerate(noises):
        if clock.left() <= 0:
            note = clock.spent_note(f"noise {_level(noise)} h")
            rows += [skipped(FAMILY, method, noise_case(noise, v), note, knob="noise",
                             value=_level(noise)) for v in (False, True)]
            continue
        rows += _point(curvature, estimator, noise, seeds, repeats,
                       clock.share(len(noises) - i))
    return rows


def tasks(quick: bool) -> list[Task]:
    """One task per method (a row of the map).

    Parameters
    ----------
    quick : bool
        Curvature methods tikhonov, savgol and fd, noise 0, 1e-3 and 1e-2 h, one seed, 2
        repeats (about 3 s in all); otherwise five curvature methods, five noise levels, five
        seeds, 3 repeats (the output-error fit: 1 repeat quick, 2 full).
    """
    common = {"noises": NOISES[quick], "seeds": SEEDS[quick], "repeats": 2 if quick else 3}
    budget = 4.0 if quick else 60.0
    methods: list[tuple[str | None, str]] = [
        *((c, "polynomial") for c in CURVATURES[quick]),
        *((c, "eiv") for c in CURVATURES[quick]),
        (None, "output-error"),
    ]
    # the output-error fit is slow (hundreds of forward solves): fewer repeats
    slow = {"repeats": 1 if quick else 2}
    return [Task(FAMILY, method_label(c, e), sweep_method,
                 {"curvature": c, "estimator": e, **common,
                  **(slow if e == "output-error" else {})}, budget_s=budget)
            for c, e in methods]


# ----------------------------------------------------------------------------- the map
@dataclass(frozen=True)
class Cell:
    """One cell of the map: the error (None if none), the status and the note."""

    error: float | None
    status: str
    note: str


def _noise_of(r: Mapping[str, Any]) -> float | None:
    try:
        return float(str(r.get("value")))
    except ValueError:
        return None


def map_cells(rows: Sequence[Mapping[str, Any]]
              ) -> tuple[list[str], list[float], dict[tuple[str, float, str], Cell],
                         dict[str, str]]:
    """The map of the family's rows.

    Returns
    -------
    methods : list of str
        In the order of the rows.
    noises : list of float
        Sorted.
    cells : dict
        ``(method, noise, "law" | "validation") -> Cell``.
    unavailable : dict
        ``method -> note`` of the methods skipped as a whole (no case).
    """
    here = [r for r in rows if r.get("family", FAMILY) == FAMILY and not is_field_row(r)]
    methods = list(dict.fromkeys(str(r["method"]) for r in here))
    cells: dict[tuple[str, float, str], Cell] = {}
    unavailable: dict[str, str] = {}
    for r in here:
        method = str(r["method"])
        noise = _noise_of(r) if r.get("knob") == "noise" else None
        if noise is None:
            if r.get("status") != "ok":
                unavailable[method] = str(r.get("note") or r.get("status"))
            continue
        metric = "validation" if str(r.get("case", "")).endswith("(validation)") else "law"
        err = r.get("error")
        ok = isinstance(err, float | int) and math.isfinite(float(err))
        cells[(method, noise, metric)] = Cell(float(err) if ok else None,  # type: ignore[arg-type]
                                              str(r.get("status") or "ok"),
                                              str(r.get("note") or ""))
    noises = sorted({k[1] for k in cells})
    return methods, noises, cells, unavailable


def write_map_csv(rows: Sequence[Mapping[str, Any]], path: str | os.PathLike[str]) -> Path:
    """Write the map as CSV (atomically): one line per method and noise level.

    Columns: ``method``, ``noise`` (lattice spacings), ``law_error``, ``validation_error``
    (empty when not measured), ``law_status``, ``validation_status`` (``ok``, ``failed``,
    ``skipped``). Methods not available give one line with empty noise and their status.
    """
    methods, noises, cells, unavailable = map_cells(rows)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(("method", "noise", "law_error", "validation_error", "law_status",
                "validation_status"))
    for m in methods:
        if m in unavailable and not any(k[0] == m for k in cells):
            w.writerow((m, "", "", "", "skipped", "skipped"))
            continue
        for nz in noises:
            law, val = cells.get((m, nz, "law")), cells.get((m, nz, "validation"))
            if law is None and val is None:
                continue
            w.writerow((m, repr(nz), *("" if c is None or c.error is None else repr(c.error)
                                       for c in (law, val)),
                        *("" if c is None else c.status for c in (law, val))))
    p = write_text_atomic(path, buf.getvalue())
    log.info("wrote %s", p)
    return p


def _fmt(x: float) -> str:
    return f"{x:.2g}" if 1e-2 <= abs(x) < 1e3 or x == 0 else f"{x:.1e}".replace("e-0", "e-")


def chart(rows: Sequence[Mapping[str, Any]], path: str | os.PathLike[str], *,
          title: str | None = "stability map: noise x method") -> Path:
    """Two heat maps side by side, law error and validation error, methods x noise levels.

    Log colour scale (one per panel), the value written in each cell; a failed cell is
    hatched and says "failed" (with the median of the seeds that did not fail, if any); a
    skipped cell (an unavailable variant, the time budget) is grey and says why in short. The
    file is written atomically (a temporary file, then a rename).

    Parameters
    ----------
    rows : sequence of mapping
        Rows of the ``stability`` family (others are ignored).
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
        No row of the family, or an unsupported extension.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.colors import LogNorm
    from matplotlib.figure import Figure
    from matplotlib.patches import Rectangle

    from rodlaw.viz import save_figure

    p = _chart_path(path)
    methods, noises, cells, unavailable = map_cells(rows)
    if not methods:
        raise ValueError("no stability row to chart")
    n_m, n_n = len(methods), max(len(noises), 1)
    fig = Figure(figsize=(4.0 + 1.25 * n_n * 2, 1.2 + 0.42 * n_m), dpi=150,
                 layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 2, sharey=True)
    cmap_name = "viridis"
    panels = (("law", "law error |EI(0) / EI_interior - 1|"),
              ("validation", "validation error: centerline RMS / L"))
    for ax, (metric, label) in zip(axes, panels, strict=True):
        grid = np.full((n_m, n_n), np.nan)
        for (m, nz, met), c in cells.items():
            if met == metric and c.status == "ok" and c.error is not None:
                grid[methods.index(m), noises.index(nz)] = c.error
        positive = grid[np.isfinite(grid) & (grid > 0)]
        lo = float(positive.min()) if positive.size else 1e-6
        hi = float(positive.max()) if positive.size else 1.0
        if hi <= lo:
            lo, hi = lo / 10, hi * 10
        norm = LogNorm(vmin=lo, vmax=hi)
        shown = np.ma.masked_invalid(np.clip(grid, lo, None))
        cmap = _cmap(cmap_name)
        im = ax.imshow(shown, cmap=cmap, norm=norm, aspect="auto", interpolation="nearest")
        fig.colorbar(im, ax=ax, shrink=0.9, pad=0.02)
        for i, m in enumerate(methods):
            for j, nz in enumerate(noises):
                c = cells.get((m, nz, metric))
                if c is None or c.status == "skipped":
                    ax.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1, facecolor="0.9",
                                           edgecolor="white", lw=1))
                    text = "n/a" if m in unavailable or c is None else "skipped"
                    ax.text(j, i, text, ha="center", va="center", fontsize=7, color="0.45")
                elif c.status != "ok":
                    ax.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1, facecolor="white",
                                           edgecolor="#D55E00", hatch="///", lw=0.8))
                    text = "failed" + (f"\n({_fmt(c.error)})" if c.error is not None else "")
                    ax.text(j, i, text, ha="center", va="center", fontsize=7,
                            color="#D55E00", fontweight="bold")
                elif c.error is not None:
                    ax.text(j, i, _fmt(c.error), ha="center", va="center", fontsize=7,
                            color=_text_color(cmap, norm, max(c.error, lo)))
        ax.set_xticks(range(n_n), [_level(nz) for nz in noises] or [""])
        ax.set_yticks(range(n_m), methods)
        ax.set_xlabel("noise (std per coordinate, lattice spacings h)")
        ax.set_title(label, fontsize=9)
        ax.tick_params(labelsize=8, length=0)
        for side in ax.spines.values():
            side.set_visible(False)
    if unavailable:
        fig.text(0.01, 0.002, "n/a: " + "; ".join(sorted(set(unavailable.values())))[:180],
                 fontsize=6, color="0.4")
    if title:
        fig.suptitle(title, fontsize=10)
    return save_figure(fig, p, dpi=fig.dpi)


def _chart_path(path: str | os.PathLike[str]) -> Path:
    """``path`` as a Path, checked to end in .png, .svg or .pdf (a ValueError otherwise)."""
    p = Path(path)
    if p.suffix.lower() not in (".png", ".svg", ".pdf"):
        raise ValueError(f"path {str(p)!r}: use a .png, .svg or .pdf file")
    return p


def _text_color(cmap: Callable[[Any], Any], norm: Callable[[float], Any], value: float) -> str:
    """``"white"`` on a dark cell colour (luma < 0.55), else ``"black"``."""
    rgba = cmap(norm(value))
    dark = 0.299 * rgba[0] + 0.587 * rgba[1] + 0.114 * rgba[2] < 0.55
    return "white" if dark else "black"


def _cmap(name: str) -> Callable[[Any], Any]:
    from matplotlib import colormaps

    return colormaps[name].with_extremes(bad="0.9")  # type: ignore[no-any-return]


def _cell_text(error: float | None, mark: str, *, skipped: bool, mark_first: bool) -> str:
    """A summary table's cell: ``"-"`` when skipped, else the error (2 significant digits) and
    the mark (either may be empty), the mark first or last, separated by a space."""
    if skipped:
        return "-"
    parts = ["" if error is None else f"{error:.2g}", mark]
    return " ".join(x for x in (parts[::-1] if mark_first else parts) if x)


def summary_lines(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """The summary's table: per method and noise level, ``law error / validation error``."""
    methods, noises, cells, unavailable = map_cells(rows)
    if not noises:
        return []

    def text(c: Cell | None) -> str:
        if c is None:
            return "-"
        return _cell_text(c.error, "" if c.status == "ok" else "**failed**",
                          skipped=c.status == "skipped", mark_first=True)

    lines = ["Law error |EI(0)/EI_interior - 1| / validation centerline RMS / L, per method "
             "(rows) and noise in h (columns); also in `stability.csv` and `stability.png`:",
             "", "| method | " + " | ".join(_level(nz) for nz in noises) + " |",
             "|---|" + "---|" * len(noises)]
    for m in methods:
        if m in unavailable and not any(k[0] == m for k in cells):
            lines.append(f"| {m} | " + " | ".join("n/a" for _ in noises) + " |")
            continue
        lines.append(f"| {m} | " + " | ".join(
            f"{text(cells.get((m, nz, 'law')))} / {text(cells.get((m, nz, 'validation')))}"
            for nz in noises) + " |")
    return [*lines, ""]


# ----------------------------------------------------------------------------- laws along s
#: The case of every row of the map of laws along s (:mod:`.fields`) starts with this.
FIELD_CASE_PREFIX = "fields: "
#: The conditions of that map, in the order of its panels.
FIELD_DIMENSIONS = ("noise", "loads", "contrast")


def field_case(dimension: str, value: str, conditions: str, validation: bool) -> str:
    """The case of a row of the map of laws along s.

    ``"fields: noise 1e-3 (0.7/1.3, 3 loads, noise 1e-3 h) (validation)"``; the suffix is
    ``" (per-cell EI)"`` for the per-cell row.
    """
    where = f" ({conditions})" if conditions else ""
    return (f"{FIELD_CASE_PREFIX}{dimension} {value}{where}"
            + (" (validation)" if validation else " (per-cell EI)"))


def is_field_row(r: Mapping[str, Any]) -> bool:
    """True for a row of the map of laws along s (its case starts with the prefix)."""
    return str(r.get("case") or "").startswith(FIELD_CASE_PREFIX)


@dataclass(frozen=True)
class FieldCell:
    """One cell of the map of laws along s: error (None if none), verdict, status, note."""

    error: float | None
    verdict: str
    status: str
    note: str


def _verdict(r: Mapping[str, Any], validation: bool) -> str:
    """The verdict of a row: from its note (``"verdicts: per-cell X, validation Y"``)."""
    note = str(r.get("note") or "")
    if r.get("status") == "skipped":
        return "skipped"
    marker = "verdicts: per-cell "
    if marker in note:
        cell, _, rest = note.split(marker, 1)[1].partition(", validation ")
        val = rest.split(";", 1)[0].strip()
        return val if validation else cell.strip()
    return "loud" if r.get("status") == "failed" else "unknown"


def field_map(rows: Sequence[Mapping[str, Any]]
              ) -> tuple[list[str], dict[str, list[str]],
                         dict[tuple[str, str, str, str], FieldCell]]:
    """The map of laws along s of the family's rows.

    Returns
    -------
    methods : list of str
        In the order of the rows.
    values : dict
        Per dimension (``noise``, ``loads``, ``contrast``), its values in the order of the rows.
    cells : dict
        ``(method, dimension, value, "per-cell" | "validation") -> FieldCell``.
    """
    here = [r for r in rows if r.get("family", FAMILY) == FAMILY and is_field_row(r)]
    methods = list(dict.fromkeys(str(r["method"]) for r in here))
    values: dict[str, list[str]] = {d: [] for d in FIELD_DIMENSIONS}
    cells: dict[tuple[str, str, str, str], FieldCell] = {}
    for r in here:
        dim, value = str(r.get("knob") or ""), str(r.get("value") or "")
        if dim not in values:
            continue
        if value not in values[dim]:
            values[dim].append(value)
        validation = str(r.get("case", "")).endswith("(validation)")
        err = r.get("error")
        ok = isinstance(err, float | int) and math.isfinite(float(err))
        cells[(str(r["method"]), dim, value, "validation" if validation else "per-cell")] = \
            FieldCell(float(err) if ok else None,  # type: ignore[arg-type]
                      _verdict(r, validation), str(r.get("status") or "ok"),
                      str(r.get("note") or ""))
    return methods, values, cells


def write_field_map_csv(rows: Sequence[Mapping[str, Any]], path: str | os.PathLike[str]
                        ) -> Path:
    """Write the map of laws along s as CSV (atomically): one line per method and condition.

    Columns: ``method``, ``dimension`` (noise, loads, contrast), ``value``,
    ``per_cell_error``, ``per_cell_verdict``, ``validation_error``, ``validation_verdict``
    (verdicts of :func:`rodlaw.bench.fields.verdicts`; ``skipped`` for the time budget).
    """
    methods, values, cells = field_map(rows)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(("method", "dimension", "value", "per_cell_error", "per_cell_verdict",
                "validation_error", "validation_verdict"))
    for m in methods:
        for dim in FIELD_DIMENSIONS:
            for v in values[dim]:
                pc, val = cells.get((m, dim, v, "per-cell")), cells.get((m, dim, v, "validation"))
                if pc is None and val is None:
                    continue
                out: list[str] = [m, dim, v]
                for c in (pc, val):
                    out += ["" if c is None or c.error is None else repr(c.error),
                            "" if c is None else c.verdict]
                w.writerow(out)
    p = write_text_atomic(path, buf.getvalue())
    log.info("wrote %s", p)
    return p


def field_chart(rows: Sequence[Mapping[str, Any]], path: str | os.PathLike[str], *,
                title: str | None = "where the laws along s break: noise, loads, contrast"
                ) -> Path:
    """The map of laws along s: per-cell EI error (top) and validation error (bottom), one
    panel per condition (noise, number of calibration loads, profile contrast), methods as
    rows; log colour scale, the value and the verdict in each cell (a failed criterion is
    outlined, a loud failure hatched, a skipped cell grey). Written atomically.

    Raises
    ------
    ValueError
        No row of that map, or an unsupported extension.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.colors import LogNorm
    from matplotlib.figure import Figure
    from matplotlib.patches import Rectangle

    from rodlaw.viz import save_figure

    p = _chart_path(path)
    methods, values, cells = field_map(rows)
    if not methods:
        raise ValueError("no row of the map of laws along s to chart")
    dims = [d for d in FIELD_DIMENSIONS if values[d]]
    widths = [max(len(values[d]), 1) for d in dims]
    fig = Figure(figsize=(3.0 + 1.1 * sum(widths), 2.0 + 0.9 * len(methods)), dpi=150,
                 layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, len(dims), squeeze=False, sharey=True,
                        gridspec_kw={"width_ratios": widths})
    metrics = (("per-cell", "per-cell EI: interior RMS relative"),
               ("validation", "validation centerline RMS / L"))
    cmap = _cmap("viridis")
    labels = {"noise": "noise (h)", "loads": "calibration loads",
              "contrast": "profile contrast"}
    for row_i, (metric, label) in enumerate(metrics):
        errs = [c.error for k, c in cells.items() if k[3] == metric and c.error is not None
                and c.error > 0]
        lo = min(errs) if errs else 1e-6
        hi = max(errs) if errs else 1.0
        if hi <= lo:
            lo, hi = lo / 10, hi * 10
        norm = LogNorm(vmin=lo, vmax=hi)
        for col, dim in enumerate(dims):
            ax = axes[row_i][col]
            vals = values[dim]
            grid = np.full((len(methods), len(vals)), np.nan)
            for i, m in enumerate(methods):
                for j, v in enumerate(vals):
                    c = cells.get((m, dim, v, metric))
                    if c is not None and c.error is not None and c.verdict != "skipped":
                        grid[i, j] = max(c.error, lo)
            im = ax.imshow(np.ma.masked_invalid(grid), cmap=cmap, norm=norm, aspect="auto",
                           interpolation="nearest")
            for i, m in enumerate(methods):
                for j, v in enumerate(vals):
                    c = cells.get((m, dim, v, metric))
                    if c is None or c.verdict == "skipped":
                        ax.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1, facecolor="0.9",
                                               edgecolor="white", lw=1))
                        ax.text(j, i, "skipped", ha="center", va="center", fontsize=6,
                                color="0.45")
                        continue
                    if c.verdict == "loud":
                        ax.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1, facecolor="white",
                                               edgecolor="#0072B2", hatch="///", lw=0.8))
                    elif c.verdict in ("fail", "silent"):
                        ax.add_patch(Rectangle((j - 0.45, i - 0.45), 0.9, 0.9, fill=False,
                                               edgecolor="#D55E00", lw=2.0))
                    value = "" if c.error is None else _fmt(c.error)
                    if c.verdict == "loud":
                        color = "#0072B2"
                    elif c.error is None:
                        color = "black"
                    else:
                        color = _text_color(cmap, norm, max(c.error, lo))
                    ax.text(j, i, f"{value}\n{c.verdict}".strip(), ha="center", va="center",
                            fontsize=6, color=color,
                            fontweight="bold" if c.verdict != "pass" else "normal")
            ax.set_xticks(range(len(vals)), vals)
            ax.set_yticks(range(len(methods)), methods)
            ax.tick_params(labelsize=7, length=0)
            if row_i == 1:
                ax.set_xlabel(labels[dim], fontsize=8)
            ax.set_title(f"{label}: {dim}", fontsize=8)
            for side in ax.spines.values():
                side.set_visible(False)
        fig.colorbar(im, ax=list(axes[row_i]), shrink=0.9, pad=0.01)
    fig.supxlabel("verdicts: validation pass <= 0.1% of L, fail above, loud = a clear error; "
                  "per-cell pass <= 3% RMS, flagged = above but said (cells not identified or "
                  "a band covering the reference), silent = above and not said", fontsize=6,
                  color="0.3")
    if title:
        fig.suptitle(title, fontsize=10)
    return save_figure(fig, p, dpi=fig.dpi)


def field_summary_lines(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """The summary's table of the map of laws along s: per method and condition,
    ``per-cell error (verdict) / validation error (verdict)``."""
    methods, values, cells = field_map(rows)
    if not methods:
        return []

    def text(c: FieldCell | None) -> str:
        if c is None:
            return "-"
        return _cell_text(c.error, c.verdict if c.verdict == "pass" else f"**{c.verdict}**",
                          skipped=c.verdict == "skipped", mark_first=False)

    lines = ["Laws along s (two-type lattice; per-cell EI interior RMS relative / validation "
             "centerline RMS / L, each with its verdict: validation pass <= 0.1% of L, fail "
             "above, loud = a clear error; per-cell pass <= 3%, flagged = above but said, "
             "silent = above and not said); also in `stability-fields.csv` and "
             "`stability-fields.png`:", ""]
    for dim in FIELD_DIMENSIONS:
        if not values[dim]:
            continue
        lines += [f"| method \\ {dim} | " + " | ".join(values[dim]) + " |",
                  "|---|" + "---|" * len(values[dim])]
        for m in methods:
            lines.append(f"| {m} | " + " | ".join(
                f"{text(cells.get((m, dim, v, 'per-cell')))} / "
                f"{text(cells.get((m, dim, v, 'validation')))}" for v in values[dim]) + " |")
        lines.append("")
    return lines
