"""PyElastica peer of rodlaw's rod benchmark: damped Cosserat-rod dynamics to static equilibrium.

A user who wants the static shape of a cantilever under a tip load and does not
use rodlaw's rod solver would likely pick PyElastica (``pip install pyelastica``,
``import elastica``): it integrates the *dynamics* of a discrete Cosserat rod
(extensible, shearable) and the static answer is where the damped motion comes
to rest. This module sets up the paper-like cantilever with PyElastica's
documented 1.0 API (``CosseratRod.straight_rod``, ``OneEndFixedBC``,
``EndpointForces``, ``AnalyticalLinearDamper``, ``PositionVerlet`` stepped by
hand with ``stepper.step(simulator, time, dt)``) and records how fast the tip
approaches the closed-form elastica (:func:`rodlaw.rod.elastica.elastica_tip`).

Problem and numbers
-------------------
Length ``L = 30``, bending stiffness ``EI = 1.25`` about both axes, clamped at
``s = 0`` (origin, tangent +x, director ``d1 = +y``, ``d2 = +z``, ``d3 = +x``, as
rodlaw's ``a1, a2, a3``), dead tip force ``(0, 0.004, 0)`` (``alpha = P L^2 / EI
= 2.88``), no gravity.

PyElastica's rod has a solid circular section of radius ``r``: ``I = pi r^4 / 4``,
``A = pi r^2``, bending ``E I``, extension ``E A``, shear ``(27/28) G A``. We fix
``E = EI / I`` so the bending stiffness is exactly ``EI`` and take ``G = E / 3``
(PyElastica's default, Poisson ratio 1/2). Then ``EA = 4 EI / r^2`` and the
rod is nearly inextensible and unshearable when ``r << L``: the relative
compliances are ``EI / (EA L^2) = (r / 2L)^2`` and ``EI / (alpha_c G A L^2)``,
both ``O((r / L)^2)``. The default ``r = L / 150 = 0.2`` (``E = 994.7``,
``EA = 125.0``, ``alpha_c G A = 40.2``) moves the tip by about ``1e-4 L``
(measured: ``1.3e-4 L`` between ``r = 0.15`` and ``r = 0.3``, which scales as
``r^2``), a tenth of the tighter tolerance ``1e-3 L``. Thicker rods settle in
fewer steps (the step count grows like ``1 / r``) but are more shearable. The
density is ``1`` (the static answer does not depend on it; only the time scale
does, and the number of steps does not).

Time step and damping
---------------------
``PositionVerlet`` is stable for ``omega_max dt < 2``. The stiffest modes of the
discrete rod are (a) the axial zig-zag of the nodes, ``omega_ax = 2 c / dx``
with ``c = sqrt(E / rho)``, and (b) the zig-zag rotation of the elements
against shear and bending, ``omega_rot^2 = 4 alpha_c G / (rho r^2)
+ 4 E / (rho dx^2)`` (element rotary inertia ``rho I dx``). The estimate is
tight: ``0.95 * 2 / omega_max`` ran stably at 20, 50 and 200 elements and
``0.98`` blew up within 200 steps at 50 and 200. The default is
``dt = 0.9 * 2 / omega_max``.

``AnalyticalLinearDamper`` with ``uniform_damping_constant = gamma`` multiplies
the velocities by ``exp(-gamma dt)`` each step: mass-proportional damping, so
mode ``i`` has damping ratio ``gamma / (2 omega_i)``. Every underdamped mode
decays like ``exp(-gamma t / 2)`` and the overdamped first mode like
``exp(-(gamma/2 - sqrt(gamma^2/4 - omega_1^2)) t)``: the fastest overall decay
is at ``gamma = 2 omega_1`` (critical damping of the first bending mode, rate
``omega_1``), where ``omega_1 = 1.8751^2 sqrt(EI / (rho A L^4))`` is the first
cantilever frequency of the unloaded rod. The tip load stiffens the first mode
of the bent rod, so critical damping of the *loaded* rod is a little higher:
a sweep of ``gamma / omega_1`` over 1, 1.5, 2, 2.25, 2.5, 2.75, 3, 4 (50
elements) came to rest within ``1e-4 L`` of the final tip at ``omega_1 t`` =
16.2, 11.8, 8.9, 7.6, 7.9, 9.1, 11.1, 17.1, and within ``1e-6 L`` fastest at
2.5 (11.0, against 12.8 at 2 and 11.6 at 2.25); 100 elements gave the same
ordering. The default is ``gamma = 2.5 omega_1``. The load is applied as a
step (``ramp_up_time = dt``).

Accuracy limit of the peer
--------------------------
``OneEndFixedBC`` fixes the position of node 0 and the directors of element 0:
the whole first element is clamped, so the discrete rod has no curvature over
about half an element at the root, where the moment is largest. The static tip
error is first order in ``dx``: about ``0.665 / n`` of ``L`` for this load,
less ``~8e-5 L`` from extension and shear at the default radius (measured
``1.327e-2 L`` at 50 elements, ``6.59e-3 L`` at 100, ``3.26e-3 L`` at 200,
``7.4e-4 L`` at 800). A tip error of ``1e-3 L`` thus needs about 700 elements
or more; at 800 the run settled below it after about 77 s of stepping on the
development machine (475 000 steps, about 160 us per step).

Usage::

    .venv/bin/python -m rodlaw.bench.elastica [--n 50 100 200] [--cap 60] [--json FILE]

prints the sweep table (``scripts/install-peers.sh`` calls :func:`elastica_cantilever` once to
compile the numba kernels). ``rodlaw bench rod`` uses it through
:func:`rodlaw.bench.rod.peer_tasks`. PyElastica is imported only when a rod is
built or stepped (it is an optional dependency: ``pip install 'rodlaw-bench[peers]'``);
:func:`available` says whether it can be.
"""

from __future__ import annotations

import argparse
import importlib.util
import logging
import math
import time
from collections.abc import Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rodlaw.core import json_ready, json_text, vector3, write_text_atomic
from rodlaw.rod import elastica_tip

__all__ = [
    "DEFAULT_RADIUS_FRACTION",
    "available",
    "compare_with_rodlaw",
    "elastica_cantilever",
    "jsonable",
    "main",
    "reference_tip",
    "rod_parameters",
    "sweep",
]

log = logging.getLogger(__name__)

#: Default rod radius as a fraction of the length (slenderness ``L / r = 150``).
DEFAULT_RADIUS_FRACTION = 1.0 / 150.0
#: PyElastica's shear correction factor ``alpha_c`` (Kaneko, Poisson ratio 1/2).
_ALPHA_C = 27.0 / 28.0
#: First cantilever eigenvalue ``beta_1 L``.
_BETA1 = 1.8751040687119611


def available() -> bool:
    """Whether PyElastica can be imported here (installed, and its numba stack loads).

    Importing it takes about a second (numba, llvmlite), paid once per process.
    """
    if importlib.util.find_spec("elastica") is None:
        return False
    try:
        import elastica  # noqa: F401
    except ImportError as exc:  # e.g. a numba that does not match numpy
        log.info("pyelastica is installed but does not import: %s", exc)
        return False
    return True


def _positive(name: str, value: float) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}") from exc
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name} must be finite and > 0, got {value!r}")
    return value


def _force3(force: ArrayLike) -> NDArray[np.float64]:
    return vector3(force, "force")


def reference_tip(length: float, EI: float, force: ArrayLike) -> NDArray[np.float64]:
    """Closed-form tip position of the clamped cantilever under a dead tip force.

    The section is isotropic (``EI`` about both axes), so the problem is
    symmetric about the x axis: the planar elastica of
    :func:`rodlaw.rod.elastica.elastica_tip` with the transverse force
    ``sqrt(Fy^2 + Fz^2)`` is rotated about x into the plane of the force.

    Parameters
    ----------
    length : float
        Rod length ``L`` (length), > 0.
    EI : float
        Bending stiffness (force x length^2), > 0.
    force : array_like, shape (3,)
        Dead tip force (force), global components.

    Returns
    -------
    ndarray, shape (3,)
        Tip position (length).
    """
    length = _positive("length", length)
    EI = _positive("EI", EI)
    f = _force3(force)
    ft = math.hypot(f[1], f[2])
    x, y = elastica_tip(length, EI, (float(f[0]), ft))["tip"]
    if ft == 0.0:
        return np.array([x, 0.0, 0.0])
    return np.array([x, y * f[1] / ft, y * f[2] / ft])


def rod_parameters(
    n_elements: int,
    *,
    length: float = 30.0,
    EI: float = 1.25,
    radius: float | None = None,
    density: float = 1.0,
) -> dict[str, float]:
    """Section, material, frequency and stable-step numbers of the PyElastica rod.

    Parameters
    ----------
    n_elements : int
        Number of rod elements, >= 2.
    length : float, optional
        Rod length ``L`` (length), > 0.
    EI : float, optional
        Bending stiffness about both section axes (force x length^2), > 0.
    radius : float, optional
        Section radius (length), > 0; default ``L / 150``.
    density : float, optional
        Mass density (mass / length^3), > 0.

    Returns
    -------
    dict
        ``radius``, ``youngs_modulus`` (``EI / I``), ``shear_modulus`` (``E / 3``),
        ``density``, ``EA`` and ``GA_shear`` (``alpha_c G A``) (force),
        ``omega1`` (first bending frequency of the unloaded cantilever, 1/time),
        ``omega_max`` (estimated highest discrete frequency, 1/time) and
        ``dt_stable`` (``2 / omega_max``, time).
    """
    if isinstance(n_elements, bool) or not isinstance(n_elements, (int, np.integer)):
        raise ValueError(f"n_elements must be an integer >= 2, got {n_elements!r}")
    if n_elements < 2:
        raise ValueError(f"n_elements must be an integer >= 2, got {n_elements!r}")
    length = _positive("length", length)
    EI = _positive("EI", EI)
    r = _positive("radius", length * DEFAULT_RADIUS_FRACTION if radius is None else radius)
    rho = _positive("density", density)
    area = math.pi * r * r
    inertia = math.pi * r**4 / 4.0
    E = EI / inertia
    G = E / 3.0
    dx = length / n_elements
    omega_ax = 2.0 * math.sqrt(E / rho) / dx
    omega_rot = math.sqrt(4.0 * _ALPHA_C * G / (rho * r * r) + 4.0 * E / (rho * dx * dx))
    omega_max = max(omega_ax, omega_rot)
    return {
        "radius": r,
        "youngs_modulus": E,
        "shear_modulus": G,
        "density": rho,
        "EA": E * area,
        "GA_shear": _ALPHA_C * G * area,
        "omega1": _BETA1**2 * math.sqrt(EI / (rho * area * length**4)),
        "omega_max": omega_max,
        "dt_stable": 2.0 / omega_max,
    }


def _build(
    n_elements: int, length: float, par: dict[str, float], force: NDArray[np.float64],
    damping: float, dt: float,
) -> tuple[Any, Any, Any]:
    """PyElastica simulator, rod and stepper (finalized, at rest, straight along +x)."""
    import elastica as ea

    class _Cantilever(ea.BaseSystemCollection, ea.Constraints, ea.Forcing, ea.Damping):
        pass

    sim = _Cantilever()
    rod = ea.CosseratRod.straight_rod(
        n_elements,
        np.zeros(3),  # start: the clamp at the origin
        np.array([1.0, 0.0, 0.0]),  # direction d3 = +x
        np.array([0.0, 1.0, 0.0]),  # normal d1 = +y (so d2 = d3 x d1 = +z)
        length,
        par["radius"],
        par["density"],
        youngs_modulus=par["youngs_modulus"],
        shear_modulus=par["shear_modulus"],
    )
    sim.append(rod)
    sim.constrain(rod).using(
        ea.OneEndFixedBC, constrained_position_idx=(0,), constrained_director_idx=(0,)
    )
    sim.add_forcing_to(rod).using(
        ea.EndpointForces, np.zeros(3), force.copy(), ramp_up_time=dt  # a step load
    )
    sim.dampen(rod).using(ea.AnalyticalLinearDamper, uniform_damping_constant=damping,
                          time_step=dt)
    sim.finalize()
    return sim, rod, ea.PositionVerlet()


def _warm_up() -> float:
    """Compile PyElastica's numba kernels on a tiny rod; return the time taken (s)."""
    t0 = time.perf_counter()
    par = rod_parameters(4, length=1.0, EI=1.0, radius=0.05)
    dt = 0.5 * par["dt_stable"]
    sim, _, stepper = _build(4, 1.0, par, np.array([0.0, 1e-3, 0.0]), 2 * par["omega1"], dt)
    t = np.float64(0.0)
    for _ in range(3):
        t = stepper.step(sim, t, dt)
    return time.perf_counter() - t0


def _sane(rod: Any, length: float) -> bool:
    """False once the motion has run away (non-finite, or stretched by > 10 %)."""
    pos = rod.position_collection
    if not np.all(np.isfinite(pos)):
        return False
    return bool(np.max(np.abs(rod.dilatation - 1.0)) < 0.1
                and np.max(np.linalg.norm(pos, axis=0)) < 1.5 * length)


def _settled_index(errors: NDArray[np.float64], tol: float) -> int | None:
    """Index of the first sample from which all later errors are < tol (None if none)."""
    above = np.flatnonzero(errors >= tol)
    if above.size == 0:
        return 0 if errors.size else None
    i = int(above[-1]) + 1
    return i if i < errors.size else None


def _first_index(errors: NDArray[np.float64], tol: float) -> int | None:
    below = np.flatnonzero(errors < tol)
    return int(below[0]) if below.size else None


def elastica_cantilever(
    n_elements: int,
    *,
    length: float = 30.0,
    EI: float = 1.25,
    force: ArrayLike = (0.0, 0.004, 0.0),
    radius: float | None = None,
    density: float = 1.0,
    damping: float | None = None,
    dt: float | None = None,
    t_final: float | None = None,
    wall_limit: float | None = None,
    tol: float | None = None,
    tolerances: Sequence[float] = (1e-2, 1e-3),
    stationary_tol: float | None = 1e-6,
    check_every: int = 200,
    reference: ArrayLike | None = None,
    warm_up: bool = True,
) -> dict[str, Any]:
    """Run the damped PyElastica cantilever towards static equilibrium and time it.

    Every ``check_every`` steps the tip is sampled and its error
    ``|tip - reference| / L`` recorded. The run stops at the first of: ``t_final``
    simulated time; ``wall_limit`` seconds of stepping; the error having stayed
    below ``tol`` for half a period ``pi / omega_1`` of the first mode (if
    ``tol`` is given); the tip having moved less than ``stationary_tol * L``
    over that same window (it has come to rest at the discrete equilibrium, so
    further steps cannot change the error); non-finite or runaway motion
    (``"unstable"``).

    Parameters
    ----------
    n_elements : int
        Number of rod elements, >= 2.
    length : float, optional
        Rod length ``L`` (length), > 0.
    EI : float, optional
        Bending stiffness about both section axes (force x length^2), > 0.
    force : array_like, shape (3,), optional
        Dead tip force (force), global components.
    radius, density : float, optional
        Section radius (length; default ``L / 150``) and density (mass / length^3);
        see :func:`rod_parameters`.
    damping : float, optional
        ``uniform_damping_constant`` of ``AnalyticalLinearDamper`` (1/time), > 0;
        default ``2.5 omega_1`` (about critical damping of the first bending mode
        of the loaded rod; see the module notes).
    dt : float, optional
        Time step (time), > 0; default ``0.9 * 2 / omega_max``. A warning is
        logged above the stability estimate ``2 / omega_max``.
    t_final : float, optional
        Largest simulated time (time), > 0; default ``30 / omega_1``.
    wall_limit : float, optional
        Largest wall-clock time of the stepping loop (s), > 0; default none.
    tol : float, optional
        Stop once the error stayed below ``tol`` (fraction of ``L``) for
        ``pi / omega_1``; default: do not stop on the error.
    tolerances : sequence of float, optional
        Error levels (fractions of ``L``) whose crossing times are reported.
    stationary_tol : float or None, optional
        Stop once the tip moved less than ``stationary_tol * L`` over
        ``pi / omega_1``; None disables it.
    check_every : int, optional
        Steps between samples, >= 1.
    reference : array_like, shape (3,), optional
        Reference tip position (length); default :func:`reference_tip`.
    warm_up : bool, optional
        Compile the numba kernels on a tiny rod first (not timed, reported
        as ``warm_up_time``); otherwise the first steps include compilation.

    Returns
    -------
    dict
        ``n_elements``; ``params`` (dict: the numbers of :func:`rod_parameters`
        plus ``dt``, ``damping``, ``t_final``); ``reference`` (3,) and
        ``alpha`` (``|F| L^2 / EI``); ``history_wall`` (k,) wall-clock seconds
        since the loop started, ``history_time`` (k,) simulated time,
        ``history_steps`` (k,) steps, ``history_tip`` (k, 3) tip positions,
        ``history_error`` (k,) errors (fraction of ``L``), sampled every
        ``check_every`` steps; ``tip`` (3,) and ``error`` at the end;
        ``wall_time`` (s, stepping loop only), ``setup_time`` (s, building and
        finalizing the simulator), ``warm_up_time`` (s or None; includes
        importing ``elastica`` if it was not imported yet); ``steps``;
        ``sim_time``; ``stop`` (``"tol"``, ``"stationary"``, ``"t_final"``,
        ``"wall_limit"`` or ``"unstable"``); ``time_to_tol`` and
        ``steps_to_tol`` (dict tol -> wall seconds / steps at the first sample
        from which the error stays below tol to the end of the run, None if it
        does not end below); ``first_below`` (dict tol -> wall seconds at the
        first sample below tol, a transient crossing included, or None).

    Raises
    ------
    ValueError
        For invalid inputs (the message names the parameter and its range).
    ImportError
        If PyElastica (``elastica``) is not installed.
    """
    par = rod_parameters(n_elements, length=length, EI=EI, radius=radius, density=density)
    f = _force3(force)
    damping = 2.5 * par["omega1"] if damping is None else _positive("damping", damping)
    dt = 0.9 * par["dt_stable"] if dt is None else _positive("dt", dt)
    if dt > par["dt_stable"]:
        log.warning("dt = %.3g exceeds the stability estimate %.3g", dt, par["dt_stable"])
    t_final = 30.0 / par["omega1"] if t_final is None else _positive("t_final", t_final)
    wall_limit = math.inf if wall_limit is None else _positive("wall_limit", wall_limit)
    if tol is not None:
        tol = _positive("tol", tol)
    if stationary_tol is not None:
        stationary_tol = _positive("stationary_tol", stationary_tol)
    tols = [_positive("tolerances", t) for t in tolerances]
    if isinstance(check_every, bool) or not isinstance(check_every, (int, np.integer)) \
            or check_every < 1:
        raise ValueError(f"check_every must be an integer >= 1, got {check_every!r}")
    ref = reference_tip(length, EI, f) if reference is None else vector3(reference, "reference")

    warm = _warm_up() if warm_up else None
    t0 = time.perf_counter()
    sim, rod, stepper = _build(n_elements, length, par, f, damping, dt)
    setup = time.perf_counter() - t0

    n_total = max(1, math.ceil(t_final / dt))
    window = max(1, math.ceil(math.pi / par["omega1"] / dt / check_every))  # samples
    walls: list[float] = []
    times: list[float] = []
    steps: list[int] = []
    tips: list[NDArray[np.float64]] = []
    errs: list[float] = []
    stop = "t_final"
    t = np.float64(0.0)
    k = 0
    t0 = time.perf_counter()
    while k < n_total:
        for _ in range(min(check_every, n_total - k)):
            t = stepper.step(sim, t, dt)
        k = min(k + check_every, n_total)
        tip = rod.position_collection[:, -1].copy()
        err = float(np.linalg.norm(tip - ref)) / length
        walls.append(time.perf_counter() - t0)
        times.append(float(t))
        steps.append(k)
        tips.append(tip)
        errs.append(err)
        if not _sane(rod, length):
            stop = "unstable"
            break
        if len(errs) > window:
            if tol is not None and max(errs[-window - 1:]) < tol:
                stop = "tol"
                break
            if stationary_tol is not None:
                recent = np.asarray(tips[-window - 1:])
                if float(np.max(np.ptp(recent, axis=0))) < stationary_tol * length:
                    stop = "stationary"
                    break
        if walls[-1] > wall_limit:
            stop = "wall_limit"
            break
    wall = time.perf_counter() - t0

    e = np.asarray(errs)
    w = np.asarray(walls)
    settled = {tl: _settled_index(e, tl) for tl in tols}
    first = {tl: _first_index(e, tl) for tl in tols}
    if stop == "unstable":
        settled = dict.fromkeys(tols)
    return {
        "n_elements": int(n_elements),
        "params": {**par, "dt": dt, "damping": damping, "t_final": t_final},
        "reference": ref,
        "alpha": float(np.linalg.norm(f)) * length**2 / EI,
        "history_wall": w,
        "history_time": np.asarray(times),
        "history_steps": np.asarray(steps),
        "history_tip": np.asarray(tips).reshape(-1, 3),
        "history_error": e,
        "tip": tips[-1],
        "error": errs[-1],
        "wall_time": wall,
        "setup_time": setup,
        "warm_up_time": warm,
        "steps": k,
        "sim_time": float(t),
        "stop": stop,
        "time_to_tol": {tl: None if i is None else float(w[i]) for tl, i in settled.items()},
        "steps_to_tol": {tl: None if i is None else int(steps[i]) for tl, i in settled.items()},
        "first_below": {tl: None if i is None else float(w[i]) for tl, i in first.items()},
    }


def _fmt(x: float | None) -> str:
    return "never" if x is None else f"{x:.2f}"


def jsonable(res: dict[str, Any], *, history: bool = True) -> dict[str, Any]:
    """A result of :func:`elastica_cantilever` as plain JSON types.

    Parameters
    ----------
    res : dict
        As returned by :func:`elastica_cantilever`.
    history : bool, optional
        Keep the ``history_*`` arrays (as lists); otherwise drop them.

    Returns
    -------
    dict
        Arrays as lists, tolerance keys as strings (``"0.01"``), non-finite numbers as None
        (:func:`rodlaw.core.json_ready`).
    """
    return json_ready({key: val for key, val in res.items()
                       if history or not key.startswith("history_")})


def sweep(
    ns: Sequence[int], *, cap: float = 60.0, tolerances: Sequence[float] = (1e-2, 1e-3),
    **kwargs: Any,
) -> list[dict[str, Any]]:
    """Run :func:`elastica_cantilever` for several resolutions under a total wall-clock cap.

    Parameters
    ----------
    ns : sequence of int
        Numbers of elements, run in this order.
    cap : float, optional
        Total wall-clock budget of the stepping loops (s), > 0: each run gets an
        equal share of what is left.
    tolerances : sequence of float, optional
        Passed on (fractions of ``L``).
    **kwargs
        Further keyword arguments of :func:`elastica_cantilever`.

    Returns
    -------
    list of dict
        One result per resolution; only the first run warms numba up.
    """
    budget = _positive("cap", cap)
    rows = []
    for i, n in enumerate(ns):
        share = budget / (len(ns) - i)
        res = elastica_cantilever(n, wall_limit=share, tolerances=tolerances,
                                  warm_up=(i == 0), **kwargs)
        budget = max(budget - res["wall_time"], 1e-3)
        rows.append(res)
    return rows


def _table(rows: Sequence[dict[str, Any]], tols: Sequence[float]) -> str:
    head = (f"{'n':>5} {'dt':>9} {'steps':>8} {'wall s':>7} {'stop':>10} {'final err/L':>12} "
            + " ".join(f"{f't({t:.0e}L) s':>11}" for t in tols) + f" {'us/step':>8}")
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(
            f"{r['n_elements']:>5} {r['params']['dt']:>9.3g} {r['steps']:>8} "
            f"{r['wall_time']:>7.2f} {r['stop']:>10} {r['error']:>12.3e} "
            + " ".join(f"{_fmt(r['time_to_tol'][t]):>11}" for t in tols)
            + f" {1e6 * r['wall_time'] / max(r['steps'], 1):>8.1f}"
        )
    lines.append("t(tol): wall-clock s of the stepping loop until the tip error stays below tol.")
    return "\n".join(lines)


def _time_rodlaw(method: str, rtol: float, repeats: int) -> dict[str, Any]:
    """Median wall time and tip error of rodlaw's solve_forward on the same cantilever."""
    from rodlaw.rod import LinearLaw, Rod, solve_forward

    length, EI, force = 30.0, 1.25, (0.0, 0.004, 0.0)
    rod = Rod(length, (LinearLaw(EI), LinearLaw(EI)))
    ref = reference_tip(length, EI, force)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        sol = solve_forward(rod, force=force, method=method, rtol=rtol, stations=31)
        times.append(time.perf_counter() - t0)
    err = float(np.linalg.norm(np.asarray(sol.tip_position) - ref)) / length
    return {"method": method, "rtol": rtol, "median_s": float(np.median(times)),
            "min_s": float(np.min(times)), "max_s": float(np.max(times)),
            "repeats": repeats, "tip_error_over_L": err}


def compare_with_rodlaw(quick: bool = False) -> dict[str, Any]:
    """PyElastica's wall time to a tip error of 1e-2 L and 1e-3 L against rodlaw's.

    Parameters
    ----------
    quick : bool, optional
        100 elements only under a 20 s cap and 7 rodlaw repeats; otherwise 50,
        100 and 200 elements under 60 s and 21 repeats.

    Returns
    -------
    dict
        ``peer`` (list of :func:`jsonable` results without histories),
        ``rodlaw`` (list of dicts: method, rtol, median/min/max s, tip error / L),
        ``ratio`` (dict tol -> dict method -> the peer's best settled time over
        the fastest rodlaw run of that method at least that accurate; None
        where the peer never settled below tol) and ``summary`` (text).
        ``"auto"`` is rodlaw's closed-form elastica path, ``"shooting"`` its
        general solver.
    """
    tols = (1e-2, 1e-3)
    ns, cap, repeats = ((100,), 20.0, 7) if quick else ((50, 100, 200), 60.0, 21)
    peer_rows = sweep(ns, cap=cap, tolerances=tols)
    rodlaw_rows = [_time_rodlaw(m, rt, repeats)
                   for m, rt in (("auto", 1e-10), ("shooting", 1e-4), ("shooting", 1e-10))]
    ratio: dict[str, dict[str, float] | None] = {}
    lines = [_table(peer_rows, tols)]
    for tl in tols:
        best = [(r["time_to_tol"][tl], r["n_elements"]) for r in peer_rows
                if r["time_to_tol"][tl] is not None]
        if not best:
            ratio[str(tl)] = None
            lines.append(f"tip error {tl:g} L: PyElastica never settled below it "
                         f"({', '.join(str(n) for n in ns)} elements, {cap:g} s cap)")
            continue
        t_peer, n_peer = min(best)
        ratio[str(tl)] = {}
        for method in ("auto", "shooting"):
            fast = [r for r in rodlaw_rows
                    if r["method"] == method and r["tip_error_over_L"] < tl]
            if not fast:
                continue
            ours = min(fast, key=lambda r: r["median_s"])
            ratio[str(tl)][method] = t_peer / ours["median_s"]
            lines.append(f"tip error {tl:g} L: PyElastica {t_peer:.2f} s ({n_peer} elements), "
                         f"rodlaw {method} {ours['median_s'] * 1e3:.2f} ms (rtol "
                         f"{ours['rtol']:g}): ratio {ratio[str(tl)][method]:.0f}")
    return {"peer": [jsonable(r, history=False) for r in peer_rows], "rodlaw": rodlaw_rows,
            "ratio": ratio, "summary": "\n".join(lines)}


def main(argv: Sequence[str] | None = None) -> int:
    """Sweep resolutions under a total wall-clock cap and print a table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, nargs="+", default=[50, 100, 200],
                    help="numbers of elements (default 50 100 200)")
    ap.add_argument("--cap", type=float, default=60.0,
                    help="total wall-clock cap of the stepping loops in s (default 60)")
    ap.add_argument("--json", type=Path, default=None, help="write the results to this file")
    args = ap.parse_args(argv)

    t0 = time.perf_counter()
    import elastica  # noqa: F401  (timed import)

    t_import = time.perf_counter() - t0
    print(f"PyElastica {metadata.version('pyelastica')} (import {t_import:.2f} s)")
    tols = (1e-2, 1e-3)
    rows = sweep(args.n, cap=args.cap, tolerances=tols)
    print(f"numba warm-up (compile, or load the cache): {rows[0]['warm_up_time']:.2f} s")
    ref = rows[0]["reference"]
    print(f"L = 30, EI = 1.25, F = (0, 0.004, 0), alpha = {rows[0]['alpha']:.3g}, "
          f"closed-form tip = ({ref[0]:.6f}, {ref[1]:.6f}, {ref[2]:.6f})")
    print(_table(rows, tols))
    if args.json is not None:
        write_text_atomic(args.json, json_text([jsonable(r) for r in rows], indent=1),
                          parents=True)
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
