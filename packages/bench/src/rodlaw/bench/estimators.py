"""Benchmark family ``estimators``: estimator x complexity x noise, fit time against error.

The problem (one for every point, so that the points compare): a rod of length L = 1 with the
softening law ``Q(kappa) = EI k0 tanh(kappa / k0)`` (EI = 1, k0 = 1 / L) is solved forward under
four tip shears ``Fy = 0.175 .. 0.7`` (EI / L^2); its curvatures at 25 stations each are the
samples' curvatures (100 samples, 0 <= kappa <= 0.82 / L, grouped by load case), and the
samples' moments are the *true law's* moments there plus Gaussian noise of standard deviation
``noise x`` the samples' moment range. The noise is one fixed draw scaled by the level (common
random numbers: the levels differ only in scale), so the error of a linear fit at a fixed
complexity moves smoothly with the level. These are direct samples of a known law, not
inverted shapes (the ``inverse`` family benchmarks the inverse), so the law error is the
estimator's alone.

For each built-in estimator (``method`` = its registry name) the sweep fits at each value of
its complexity parameter without cross-validation (``knob`` = the parameter: ``n_terms``,
``degree``, ``n_knots`` (the spline's basis size is in the note) or ``alpha``), plus one point
with the model selection of the study (``value = "CV"``: grouped CV over its default grid and
the one-standard-error rule; the note says what it chose). All fits use ``odd = True``, as
the study does. Per point, two rows with the same method, knob and value:

* case ``"noise <level>"`` (e.g. ``"noise 0"``, ``"noise 1e-3"``): the fit time (``fit`` of
  the 100 samples; median of repeats after a warm-up, min-max spread) and the law error
  ``max |Q_fit - Q| / (moment range)`` on 401 points of the sampled curvature range;
* case ``"noise <level> (validation)"``: the same fit time (the x of the chart: the forward
  solve is not timed) and the centerline RMS error ``sqrt(mean |r_fit(s) - r(s)|^2) / L`` at 51
  stations of the forward rod with the fitted law against the rod with the true law, under a
  load the fit has not seen (tip force (-0.1, 0.4, 0), tip moment (0, 0, 0.2), curvatures
  0.20-0.71 / L: inside the calibrated range). One forward solve per point.

A point whose fit raises, or whose law cannot be used by the forward solver (e.g. a law that
stops increasing at the end of its range: ``n_terms = 1``), gives ``status = "failed"`` rows
with the reason in the note (the quick sweep has none). Points that do not fit in the task's
time budget give ``status = "skipped"`` rows saying so.
"""

from __future__ import annotations

import logging
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from rodlaw.viz.shapes import centerline_error

from .core import Task, Timing, measure, row, skipped

__all__ = ["FAMILY", "SofteningLaw", "noise_case", "sweep_estimator", "tasks"]

log = logging.getLogger("rodlaw.bench")

FAMILY = "estimators"
#: The true law and the rod (nondimensional: EI = 1, L = 1).
EI, K0, LENGTH = 1.0, 1.0, 1.0
#: Calibration tip shears Fy (EI / L^2) and stations per load case.
SHEARS = (0.175, 0.35, 0.525, 0.7)
STATIONS = 25
#: The validation load (tip force and moment, global components) and its stations.
VALIDATION_FORCE = (-0.1, 0.4, 0.0)
VALIDATION_MOMENT = (0.0, 0.0, 0.2)
VALIDATION_STATIONS = 51
#: Points of the law-error grid on the sampled curvature range.
GRID_POINTS = 401
#: Seed of the noise draw.
SEED = 0
#: Forward-solve tolerances.
ROD_RTOL, ROD_ATOL = 1e-8, 1e-10

#: Per estimator: its complexity parameter and the values swept (full, quick).
SWEEPS: dict[str, tuple[str, tuple[Any, ...], tuple[Any, ...]]] = {
    "sinusoidal": ("n_terms", tuple(range(1, 11)), (2, 4, 8)),
    "polynomial": ("degree", (1, 3, 5, 7, 9), (3, 5, 9)),
    "spline": ("n_knots", (3, 5, 7, 9, 11, 13, 15), (5, 9, 13)),
    "ridge": ("alpha", tuple(float(10.0 ** -e) for e in range(0, 13, 2)), (1e-2, 1e-6, 1e-12)),
}
NOISES_FULL = (0.0, 1e-4, 1e-3, 1e-2)
NOISES_QUICK = (0.0, 1e-2)

LAW_MEASURE = "max |Q_fit - Q| / moment range (401 points on the sampled range)"
VALIDATION_MEASURE = (f"centerline RMS |r_fit - r| / L ({VALIDATION_STATIONS} stations), "
                      "fitted law against the true law")
REFERENCE = (f"true law Q = EI k0 tanh(kappa / k0), EI = {EI:g}, k0 = {K0:g} / L: direct "
             f"samples (moment + noise x range) at the curvatures of the true rod under "
             f"{len(SHEARS)} tip shears, {STATIONS} stations each")
VALIDATION_REFERENCE = (f"forward rod with the true law under force {list(VALIDATION_FORCE)}, "
                        f"moment {list(VALIDATION_MOMENT)}")


@dataclass(frozen=True)
class SofteningLaw:
    """``Q(kappa) = EI k0 tanh(kappa / k0)``: stiffness EI at zero, moment saturating at EI k0.

    Parameters
    ----------
    EI : float
        Stiffness at zero curvature (force x length^2).
    k0 : float
        Curvature scale of the softening (1/length).
    """

    EI: float
    k0: float

    def moment(self, kappa: Any) -> np.ndarray:
        """Q(kappa) (force x length), same shape as kappa."""
        return self.EI * self.k0 * np.tanh(np.asarray(kappa, dtype=float) / self.k0)

    def stiffness(self, kappa: Any) -> np.ndarray:
        """dQ/dkappa (force x length^2), same shape as kappa."""
        return self.EI / np.cosh(np.asarray(kappa, dtype=float) / self.k0) ** 2

    def curvature(self, moment: Any) -> np.ndarray:
        """kappa(Q) for ``|Q| < EI k0`` (NaN beyond the saturation), same shape as moment."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return self.k0 * np.arctanh(np.asarray(moment, dtype=float) / (self.EI * self.k0))


@dataclass(frozen=True)
class _Problem:
    """The samples and references of the sweep (built once per process)."""

    kappa: np.ndarray  # (n,) sample curvatures, 1/length
    moment: np.ndarray  # (n,) the true law's moments there
    groups: np.ndarray  # (n,) load case of each sample
    s: np.ndarray  # (n,) arc length of each sample
    z: np.ndarray  # (n,) the standard normal draw of the noise
    grid: np.ndarray  # (GRID_POINTS,) curvatures of the law error
    grid_moment: np.ndarray  # (GRID_POINTS,) the true law there
    scale: float  # the moment range of the grid (force x length)
    val_s: np.ndarray  # (VALIDATION_STATIONS,) stations of the validation
    val_positions: np.ndarray  # (VALIDATION_STATIONS, 3) the true rod's centerline

    def moments(self, noise: float) -> np.ndarray:
        """The sample moments at a noise level (relative to their range), shape (n,)."""
        return self.moment + noise * float(np.ptp(self.moment)) * self.z


def _rod(law: Any) -> Any:
    from rodlaw.rod import LinearLaw, Rod

    return Rod(length=LENGTH, bending=(law, law), torsion=LinearLaw(EI))


def _validation_positions(law: Any, s: np.ndarray) -> np.ndarray:
    """The forward rod's centerline under the validation load, shape (len(s), 3)."""
    from rodlaw.rod import solve_forward

    sol = solve_forward(_rod(law), force=VALIDATION_FORCE, moment=VALIDATION_MOMENT,
                        rtol=ROD_RTOL, atol=ROD_ATOL, stations=s)
    return np.asarray(sol.positions, dtype=float)


@lru_cache(maxsize=1)
def _problem() -> _Problem:
    from rodlaw.rod import solve_forward

    law = SofteningLaw(EI, K0)
    rod = _rod(law)
    sols = [solve_forward(rod, force=(0.0, f, 0.0), rtol=ROD_RTOL, atol=ROD_ATOL,
                          stations=STATIONS) for f in SHEARS]
    kappa = np.concatenate([np.asarray(sol.curvature)[:, 1] for sol in sols])  # about a2
    s = np.concatenate([np.asarray(sol.s, dtype=float) for sol in sols])
    groups = np.repeat(np.arange(len(SHEARS)), STATIONS)
    z = np.random.default_rng(SEED).standard_normal(kappa.size)
    grid = np.linspace(0.0, float(kappa.max()), GRID_POINTS)
    grid_moment = law.moment(grid)
    val_s = np.linspace(0.0, LENGTH, VALIDATION_STATIONS)
    return _Problem(kappa=kappa, moment=law.moment(kappa), groups=groups, s=s, z=z, grid=grid,
                    grid_moment=grid_moment, scale=float(np.ptp(grid_moment)), val_s=val_s,
                    val_positions=_validation_positions(law, val_s))


def noise_case(noise: float) -> str:
    """The case label of a noise level: ``"noise 0"``, ``"noise 1e-3"``, ``"noise 3e-2"``."""
    if noise == 0:
        return "noise 0"
    mantissa, exponent = f"{noise:.0e}".split("e")
    return f"noise {mantissa}e{int(exponent)}"


def _warning_note(caught: Sequence[warnings.WarningMessage]) -> str:
    seen: list[str] = []
    for w in caught:
        text = f"{w.category.__name__}: {w.message}"[:200]
        if text not in seen:
            seen.append(text)
    return "; ".join(seen)


def _join(*parts: str) -> str:
    return "; ".join(p for p in parts if p)


def _point(problem: _Problem, estimator: str, param: str, value: Any, noise: float,
           repeats: int, budget_s: float) -> list[dict[str, Any]]:
    """The two rows (law, validation) of one fit."""
    from rodlaw.estimators import create

    case = noise_case(noise)
    label = "CV" if value is None else value
    common = {"knob": param, "value": label}
    y = problem.moments(noise)
    fixed = {} if value is None else {param: value}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        est = create(estimator, odd=True, **fixed)

        def fit() -> Any:
            return est.fit(problem.kappa, y, groups=problem.groups, s=problem.s)

        try:
            timing: Timing = measure(fit, repeats=repeats, budget_s=budget_s)
        except ValueError as exc:  # e.g. a rank-deficient design
            note = f"the fit failed: {exc}"[:500]
            return [row(FAMILY, estimator, c, status="failed", note=note, **common)
                    for c in (case, f"{case} (validation)")]
        chosen = (str(est.selection_) if value is None else
                  f"complexity {float(est.complexity_):.6g}, {est.n_parameters_} parameters")
        law_error = float(np.max(np.abs(est.predict(problem.grid) - problem.grid_moment))
                          / problem.scale)
        law_note = _join(chosen, _warning_note(caught))
        try:
            fitted = est.to_law(warn=False, name=f"{estimator} ({param}={label})")
            positions = _validation_positions(fitted, problem.val_s)
        except (RuntimeError, ValueError) as exc:  # the solver cannot use this law
            val = row(FAMILY, estimator, f"{case} (validation)", timing=timing, status="failed",
                      note=_join(f"the forward solve failed: {exc}"[:400], chosen),
                      error_measure=VALIDATION_MEASURE, reference=VALIDATION_REFERENCE,
                      **common)
        else:
            d = centerline_error((problem.val_s, problem.val_positions),
                                 (problem.val_s, positions), length=LENGTH)[1]
            val = row(FAMILY, estimator, f"{case} (validation)", timing=timing,
                      error=float(np.sqrt(np.mean(d * d))), error_measure=VALIDATION_MEASURE,
                      reference=VALIDATION_REFERENCE,
                      note=_join("time: the fit's", chosen, _warning_note(caught)), **common)
    law = row(FAMILY, estimator, case, timing=timing, error=law_error, error_measure=LAW_MEASURE,
              reference=REFERENCE, note=law_note, **common)
    return [law, val]


def sweep_estimator(budget_s: float, *, estimator: str, param: str, values: Sequence[Any],
                    noises: Sequence[float], repeats: int) -> list[dict[str, Any]]:
    """Fit one estimator at each complexity value and with CV, at each noise level.

    Parameters
    ----------
    budget_s : float
        Wall-time budget of the sweep (s): it is shared among the points still to run, and the
        points that would start after it is spent are skipped (a row each, saying so).
    estimator : str
        Registry name of the estimator.
    param : str
        Its complexity parameter (``n_terms``, ``degree``, ``n_knots``, ``alpha``).
    values : sequence
        The fixed values of ``param`` (a CV point is added after them).
    noises : sequence of float
        Noise levels, relative to the samples' moment range.
    repeats : int
        Timed fits per point (after a warm-up fit).

    Returns
    -------
    list of dict
        Two rows per point (cases ``"noise <level>"`` and ``"noise <level> (validation)"``).
    """
    t0 = time.perf_counter()
    problem = _problem()
    points = [(noise, value) for noise in noises for value in (*values, None)]
    rows: list[dict[str, Any]] = []
    for i, (noise, value) in enumerate(points):
        left = budget_s - (time.perf_counter() - t0)
        if left <= 0:
            case = noise_case(noise)
            note = (f"not run: the task's time budget of {budget_s:g} s was spent after "
                    f"{i} of {len(points)} points")
            for c in (case, f"{case} (validation)"):
                rows.append(skipped(FAMILY, estimator, c, note, knob=param,
                                    value="CV" if value is None else value))
            continue
        rows += _point(problem, estimator, param, value, noise, repeats,
                       budget_s=left / (len(points) - i))
    log.debug("estimators bench: %s, %d points in %.2f s", estimator, len(points),
              time.perf_counter() - t0)
    return rows


def tasks(quick: bool) -> list[Task]:
    """One task per built-in estimator: its complexity sweep and CV at each noise level.

    Parameters
    ----------
    quick : bool
        Three values per estimator, noise 0 and 1e-2, 3 repeats (about 1-2 s in all); else
        the full grids, four noise levels, 9 repeats.
    """
    noises = NOISES_QUICK if quick else NOISES_FULL
    out = []
    for name, (param, full, short) in SWEEPS.items():
        values = short if quick else full
        out.append(Task(FAMILY, f"{name} {param} sweep + CV, {len(noises)} noise levels",
                        sweep_estimator,
                        {"estimator": name, "param": param, "values": values,
                         "noises": noises, "repeats": 3 if quick else 9},
                        budget_s=10.0 if quick else 60.0))
    return out
