"""Benchmark family ``study``: noise and measured stations against validation error and time.

The paper scene (:func:`~rodlaw.study.scene.load_scene` ``("paper")``: 30 cells, L = 30 h,
calibration tip shear 0.004, validation shear + compression + moment) is run with each
estimator alone (``method`` = the estimator's name, ``[estimators] use = [name]``), at each
noise level (``case`` = ``"noise 0"``, ``"noise 1e-2"``, ...: ``[measurement] noise``, the
standard deviation of the noise on each coordinate of each measured station, in lattice
spacings h) and each number of measured stations (``knob = "stations"``, ``[measurement]
stations``: every k-th lattice station, the clamp and the tip included; 31 is all of them).

One row per (estimator, noise, stations):

* time: the whole study in this process (:func:`rodlaw.study.compute_study`: the lattice
  solves, measurement, inverse, fit, the rod predictions of the validation with the best
  uniform law's search, the ground truth), without writing outputs (no report, VTK, charts or
  renders) and without the imports (a warm-up study is run first, once per task); median of
  repeats with the min-max spread; the note gives the step times of the last run;
* error: the validation centerline RMS error over L (the worst validation load; the paper
  scene has one) of the rod with that estimator's law against the lattice, at every lattice
  station. With noise, it is the median over ``seeds`` noise realizations (the timed run is
  the first seed; the others are run untimed), because one realization can be far off (the
  polynomial at noise 3e-2 h with 6 stations: 0.07-0.19% of L for seeds 0-2 and 4, 1.3% for
  seed 3). A realization whose prediction fails is left out and named in the note; if all
  fail, the row is ``status = "failed"``. Full mode: 3 seeds; quick mode: seed 0 only.

Points that would start after the task's time budget is spent are ``status = "skipped"``.
"""

from __future__ import annotations

import logging
import statistics
import time
import warnings
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

from .core import Task, measure, row, skipped
from .estimators import noise_case

__all__ = ["FAMILY", "sweep_study", "tasks"]

log = logging.getLogger("rodlaw.bench")

FAMILY = "study"
SCENE = "paper"
NOISES_FULL = (0.0, 1e-3, 1e-2, 3e-2)
NOISES_QUICK = (0.0, 1e-2)
SEEDS_FULL = (0, 1, 2)
ERROR_MEASURE = "validation centerline RMS |c - r| / L at the lattice stations (worst load)"


def _scene(name: str, estimator: str, noise: float, stations: int, seed: int) -> Any:
    """The built-in scene with one estimator, the noise, the stations and the seed."""
    from rodlaw.study.scene import load_scene

    scene = load_scene(name)
    return replace(scene, estimators=(estimator,),
                   measurement=replace(scene.measurement, noise=noise, stations=stations,
                                       seed=seed))


def _run(scene: Any) -> tuple[dict[str, Any], list[warnings.WarningMessage]]:
    """Steps 1-6 of the study in this process, no outputs: (state, warnings caught)."""
    from rodlaw.study import Timer, compute_study

    timer = Timer()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = compute_study(scene, timer=timer, progress=lambda msg: log.debug("%s", msg))
    return {"scene": scene, "metrics": result.metrics, "timer": timer, "study": result}, \
        list(caught)


def _validation_error(state: dict[str, Any], estimator: str) -> tuple[float | None, str]:
    """The worst validation centerline RMS / L of the estimator (None: a prediction failed)."""
    rows = state["metrics"]["estimators"][estimator]["validation"]
    failed = [r.get("error", "failed") for r in rows if r["centerline_rms_error"] is None]
    if failed:
        return None, str(failed[0])[:300]
    return max(float(r["centerline_rms_error"]) for r in rows), ""


def _note(state: dict[str, Any], estimator: str, caught: Sequence[warnings.WarningMessage],
          extra: Sequence[str]) -> str:
    steps = ", ".join(f"{k} {v:.3f}" for k, v in state["timer"].seconds.items())
    info = state["metrics"]["estimators"][estimator]
    parts = [f"steps (s): {steps}", f"{info['n_samples']} samples",
             f"chosen: {info['chosen']}", *extra]
    texts = []
    for w in caught:
        text = f"{w.category.__name__}: {w.message}"[:200]
        if text not in texts:
            texts.append(text)
    return "; ".join(parts + texts)


def _point(scene_name: str, estimator: str, noise: float, stations: int,
           seeds: Sequence[int], repeats: int, budget_s: float) -> dict[str, Any]:
    """The row of one (estimator, noise, stations): timed study of the first seed + the rest."""
    from rodlaw.study.pipeline import StudyConvergenceError
    from rodlaw.study.scene import SceneError

    case = noise_case(noise)
    common = {"knob": "stations", "value": stations, "error_measure": ERROR_MEASURE,
              "reference": f"the lattice under the validation load(s) of the {scene_name} "
                           "scene"}
    seeds = seeds if noise > 0 else seeds[:1]
    scene = _scene(scene_name, estimator, noise, stations, seeds[0])
    out: list[tuple[dict[str, Any], list[warnings.WarningMessage]]] = []
    try:
        timing = measure(lambda: out.append(_run(scene)), repeats=repeats, budget_s=budget_s,
                         warmup=False)
        errors, extra = [], []
        for seed in seeds:
            state, caught = out[-1] if seed == seeds[0] else _run(
                _scene(scene_name, estimator, noise, stations, seed))
            err, why = _validation_error(state, estimator)
            if err is None:
                extra.append(f"seed {seed}: the prediction failed: {why}")
            else:
                errors.append(err)
    except (SceneError, StudyConvergenceError) as exc:
        return row(FAMILY, estimator, case, status="failed",
                   note=f"{type(exc).__name__}: {exc}"[:500], **common)
    state, caught = out[-1]
    if len(seeds) > 1:
        extra.insert(0, f"median of {len(errors)} noise realization(s) of seeds "
                        f"{', '.join(map(str, seeds))}")
    note = _note(state, estimator, caught, extra)
    if not errors:
        return row(FAMILY, estimator, case, timing=timing, status="failed", note=note, **common)
    return row(FAMILY, estimator, case, timing=timing, error=statistics.median(errors),
               note=note, **common)


def sweep_study(budget_s: float, *, noise: float, stations: Sequence[int],
                estimators: Sequence[str], seeds: Sequence[int], repeats: int,
                scene: str = SCENE) -> list[dict[str, Any]]:
    """Run the study of ``scene`` with each estimator alone at each number of stations.

    Parameters
    ----------
    budget_s : float
        Wall-time budget (s), shared among the points still to run; points that would start
        after it is spent are skipped (a row each, saying so).
    noise : float
        ``[measurement] noise`` (length units: lattice spacings of the paper scene).
    stations : sequence of int
        ``[measurement] stations`` values (:func:`rodlaw.study.scene.station_counts`).
    estimators : sequence of str
        Registry names; each point runs the study with one of them.
    seeds : sequence of int
        Noise seeds: the row's error is the median of their validation errors (only the first
        seed is run with noise 0).
    repeats : int
        Timed studies per point (the first seed).
    scene : str
        A built-in scene name or a TOML path (default the paper scene).

    Returns
    -------
    list of dict
        One row per (stations, estimator), case ``noise_case(noise)``, knob ``"stations"``.
    """
    t0 = time.perf_counter()
    _run(_scene(scene, estimators[0], noise, stations[0], seeds[0]))  # warm-up: imports
    points = [(n, name) for n in stations for name in estimators]
    rows = []
    for i, (n, name) in enumerate(points):
        left = budget_s - (time.perf_counter() - t0)
        if left <= 0:
            rows.append(skipped(FAMILY, name, noise_case(noise),
                                f"not run: the task's time budget of {budget_s:g} s was spent "
                                f"after {i} of {len(points)} points", knob="stations",
                                value=n))
            continue
        rows.append(_point(scene, name, noise, n, seeds, repeats, left / (len(points) - i)))
    return rows


def tasks(quick: bool) -> list[Task]:
    """One task per noise level of the paper scene.

    Parameters
    ----------
    quick : bool
        Noise 0 and 1e-2, all 31 and the fewest (6) stations, one seed, 2 repeats (about
        4 s in all); else four noise levels, every valid number of stations (31, 16, 11, 7,
        6), three seeds, 3 repeats (one to two minutes).
    """
    from rodlaw.study.scene import DEFAULT_ESTIMATORS, load_scene, station_counts

    counts = station_counts(load_scene(SCENE).lattice.cells)
    stations = (counts[0], counts[-1]) if quick else tuple(counts)
    noises = NOISES_QUICK if quick else NOISES_FULL
    seeds = (0,) if quick else SEEDS_FULL
    return [Task(FAMILY, f"{SCENE} scene, {noise_case(noise)}, stations "
                         f"{'/'.join(map(str, stations))}",
                 sweep_study,
                 {"noise": noise, "stations": stations, "estimators": DEFAULT_ESTIMATORS,
                  "seeds": seeds, "repeats": 2 if quick else 3},
                 budget_s=10.0 if quick else 60.0)
            for noise in noises]
