"""Benchmark family ``rod``: the forward rod solvers, and the PyElastica peer (``peers``).

The problem is the paper-like cantilever: length ``L = 30``, bending stiffness ``EI = 1.25``
about both axes, clamped at the origin with tangent +x, dead tip force ``(0, 0.004, 0)``
(``alpha = |F| L^2 / EI = 2.88``, a tip deflection of 0.59 L). Two cases (``case``):

``"linear law, alpha=2.88"``
    ``Q = EI kappa``: the closed-form (elliptic-integral) elastica is the reference
    (:func:`rodlaw.rod.elastica.elastica_tip`). Series (``method``): ``"elastica closed
    form"`` (``solve_forward(method="elastica")``, no knob), ``"shooting planar"`` and
    ``"shooting 3-D"`` (the 3-D solver :func:`rodlaw.rod.solve_spatial` called directly on the
    same planar load, which :func:`~rodlaw.rod.solve_forward` would reduce to the planar
    model) over ``rtol`` (``atol = 1e-2 rtol``), ``"shooting 3-D, oblique plane"`` (the same
    force turned 0.7 rad about x, out of both principal planes, so ``solve_forward`` itself
    picks the 3-D model; the reference is the closed form turned likewise), and
    ``"collocation"`` (:func:`rodlaw.rod.solve_collocation`, the energy / boundary-value
    formulation) over its Chebyshev-tail target ``tol``, starting from 8 Chebyshev intervals
    so that the doubling the target asks for shows.
    ``"shooting planar, per-cell law"``: the same rod written as a per-cell law
    (:class:`rodlaw.rod.PiecewiseLaw` of 30 equal cells, each ``LinearLaw(EI)``), so the
    closed form is still its reference; the planar shooting integrates it cell by cell (no
    step straddles a cell edge): its time against ``"shooting planar"`` is the cost of a law
    that varies along s.
``"cubic law, alpha=2.88"``
    ``Q = EI kappa + c kappa^3`` (``c = 2``, a stiffening law, :class:`CubicLaw`): no closed
    form, so each formulation is measured against the *other* at its tightest setting
    (shooting against collocation at ``tol = 1e-14``, collocation against planar shooting at
    ``rtol = 1e-13``; the two references agree to about 1e-13 L), as ``reference`` says.

Error (``error_measure``): the tip position error ``|r(L) - r_ref(L)| / L``. Time: one solve
with 101 output stations (:func:`~.core.measure`: a warm-up, then the median of repeats).

The ``peers`` family (:func:`peer_tasks`) times PyElastica's damped Cosserat dynamics
(:mod:`.elastica`) on the linear case until its tip stays within 1e-2 L of the closed form,
against rodlaw's shooting at the loosest ``rtol`` that is as accurate and at its defaults.
"""

from __future__ import annotations

import logging
import math
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .core import Task, Timing, measure, row, skipped

__all__ = ["CASES", "SERIES", "Clock", "CubicLaw", "join_notes", "peer", "peer_tasks",
           "reference", "sci", "series", "tasks", "timed_quietly"]

log = logging.getLogger("rodlaw.bench")

FAMILY = "rod"
PEERS = "peers"
LENGTH = 30.0
EI = 1.25
GJ = 1.0
FORCE = (0.0, 0.004, 0.0)
CUBIC = 2.0
#: Angle (rad) about x by which the oblique-plane series turns the force.
OBLIQUE = 0.7
#: First Chebyshev resolution of the collocation series (its smallest).
COLLOCATION_NODES = 8
#: Cells of the per-cell law series (one interval each, the integrator restarts at each edge).
CELLS = 30
ALPHA = math.hypot(*FORCE) * LENGTH**2 / EI
CASES = {"linear": f"linear law, alpha={ALPHA:.3g}", "cubic": f"cubic law, alpha={ALPHA:.3g}"}
TIP_ERROR = "tip |dr| / L"
#: Tightest settings: the references of the cubic case.
REF_RTOL, REF_TOL = 1e-13, 1e-14
#: The peer's accuracy target (fraction of L).
PEER_TOL = 1e-2
PEER_NOTE = "pyelastica not installed: pip install 'rodlaw-bench[peers]'"


@dataclass(frozen=True)
class CubicLaw:
    """A stiffening bending law ``Q(kappa) = ei kappa + c kappa^3`` (a user's nonlinear law).

    Attributes
    ----------
    ei : float
        Stiffness at zero curvature (force x length^2), > 0.
    c : float
        Cubic coefficient (force x length^4), >= 0.
    """

    ei: float = EI
    c: float = CUBIC

    def moment(self, kappa: ArrayLike) -> NDArray[np.float64]:
        """Bending moment (force x length) at curvature ``kappa`` (1/length), same shape."""
        k = np.asarray(kappa, dtype=float)
        return self.ei * k + self.c * k**3

    def stiffness(self, kappa: ArrayLike) -> NDArray[np.float64]:
        """Tangent stiffness ``dQ/dkappa`` (force x length^2), same shape as ``kappa``."""
        k = np.asarray(kappa, dtype=float)
        return self.ei + 3.0 * self.c * k**2

    def curvature(self, moment: ArrayLike) -> NDArray[np.float64]:
        """The inverse law (1/length), by Newton's method on all entries at once.

        ``Q`` is odd and convex for ``kappa > 0``, so Newton from the linear guess
        ``moment / ei`` (which overshoots) decreases monotonically to the root.
        """
        q = np.asarray(moment, dtype=float)
        k = q / self.ei
        for _ in range(60):
            step = (self.moment(k) - q) / self.stiffness(k)
            k = k - step
            if np.all(np.abs(step) <= 4 * np.finfo(float).eps * (1.0 + np.abs(k))):
                break
        return k


# ----------------------------------------------------------------------------- helpers
class Clock:
    """A task's wall-time budget: what is left, and a fair share of it per remaining point.

    Parameters
    ----------
    budget_s : float
        The task's budget (s).
    """

    def __init__(self, budget_s: float) -> None:
        self.budget_s = float(budget_s)
        self.t0 = time.perf_counter()

    def left(self) -> float:
        """Seconds left (negative once overspent)."""
        return self.budget_s - (time.perf_counter() - self.t0)

    def share(self, points_left: int) -> float:
        """Seconds for the timed repeats of the next point (>= 0)."""
        return max(self.left(), 0.0) / max(points_left, 1)

    def spent_note(self, what: str) -> str:
        """The note of a point skipped for lack of time."""
        return (f"time budget of {self.budget_s:g} s spent before {what}; raise the task's "
                "budget or run fewer points")


def timed_quietly(fn: Callable[[], Any], *, repeats: int, budget_s: float
                  ) -> tuple[Timing, list[str]]:
    """:func:`~.core.measure` ``fn`` with its warnings recorded, not raised or printed.

    Returns
    -------
    Timing, list of str
        The timing and the distinct warning messages (for the row's note).
    """
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        timing = measure(fn, repeats=repeats, budget_s=budget_s)
    return timing, list(dict.fromkeys(f"{w.category.__name__}: {w.message}" for w in caught))


def sci(x: float) -> str:
    """A knob value as text in short scientific notation: ``1e-8``, ``2.5e-4``."""
    return np.format_float_scientific(float(x), trim="-", exp_digits=1)


def join_notes(*parts: str) -> str:
    """Non-empty parts joined by ``"; "``."""
    return "; ".join(p for p in parts if p)


def _rod(case: str) -> Any:
    from rodlaw.rod import LinearLaw, Rod

    law = LinearLaw(EI) if case == "linear" else CubicLaw()
    return Rod(LENGTH, (law, law), LinearLaw(GJ))


def _oblique_force() -> NDArray[np.float64]:
    p = math.hypot(*FORCE)
    return np.array([0.0, p * math.cos(OBLIQUE), p * math.sin(OBLIQUE)])


# ----------------------------------------------------------------------------- solvers
#: The series of each case: method -> (knob, what the knob is).
SERIES = {
    "elastica closed form": ("", ""),
    "shooting planar": ("rtol", "atol = 1e-2 rtol"),
    "shooting 3-D": ("rtol", "atol = 1e-2 rtol; solve_spatial on the planar load"),
    "shooting 3-D, oblique plane": ("rtol", "atol = 1e-2 rtol; force turned "
                                    f"{OBLIQUE:g} rad about x, model chosen by solve_forward"),
    "collocation": ("tol", f"Chebyshev tail target (rad), from {COLLOCATION_NODES} intervals "
                           "doubled until met"),
    "shooting planar, per-cell law": ("rtol", f"atol = 1e-2 rtol; the same rod as a PiecewiseLaw "
                                      f"of {CELLS} cells (LinearLaw(EI) each), integrated "
                                      "cell by cell"),
}


def _solve(case: str, method: str, value: float | None) -> tuple[Any, NDArray[np.float64]]:
    """One forward solve of a series: the solver's solution and its tip (length, shape (3,))."""
    from rodlaw.rod import solve_collocation, solve_forward, solve_spatial

    rod = _rod(case)
    law = rod.bending[1]
    if method == "elastica closed form":
        sol = solve_forward(rod, FORCE, method="elastica")
        return sol, sol.tip_position
    if method == "collocation":
        assert value is not None
        sol = solve_collocation(law, LENGTH, FORCE, 0.0, nodes=COLLOCATION_NODES, tol=value)
        return sol, sol.positions[-1]
    assert value is not None
    if method == "shooting planar":
        sol = solve_forward(rod, FORCE, method="shooting", rtol=value, atol=1e-2 * value)
        return sol, sol.tip_position
    if method == "shooting 3-D":
        sol = solve_spatial((rod.bending[0], rod.bending[1], rod.torsion), LENGTH, FORCE,
                            (0.0, 0.0, 0.0), rtol=value, atol=1e-2 * value)
        return sol, sol.tip_position
    if method == "shooting 3-D, oblique plane":
        sol = solve_forward(rod, _oblique_force(), method="shooting", rtol=value,
                            atol=1e-2 * value)
        return sol, sol.tip_position
    if method == "shooting planar, per-cell law":
        from rodlaw.rod import PiecewiseLaw, Rod

        cells = PiecewiseLaw.cells([law] * CELLS, LENGTH)
        sol = solve_forward(Rod(LENGTH, (cells, cells), rod.torsion), FORCE, method="shooting",
                            rtol=value, atol=1e-2 * value)
        return sol, sol.tip_position
    raise ValueError(f"unknown rod series {method!r}; valid: {', '.join(SERIES)}")


def reference(case: str, method: str) -> tuple[NDArray[np.float64], str]:
    """The reference tip (length, shape (3,)) of a series and its description."""
    from .elastica import reference_tip

    if case == "linear":
        if method == "shooting 3-D, oblique plane":
            return (reference_tip(LENGTH, EI, _oblique_force()),
                    f"closed-form elastica (elliptic integrals) turned {OBLIQUE:g} rad about x")
        return reference_tip(LENGTH, EI, FORCE), "closed-form elastica (elliptic integrals)"
    if method == "collocation":
        _, tip = _solve(case, "shooting planar", REF_RTOL)
        return tip, f"planar shooting at rtol {REF_RTOL:g} (the other formulation)"
    sol, tip = _solve(case, "collocation", REF_TOL)
    return tip, (f"collocation at tol {REF_TOL:g}, {sol.nodes} Chebyshev intervals "
                 "(the other formulation)")


def _solution_note(method: str, sol: Any) -> str:
    est = float(getattr(sol, "error_estimate", 0.0)) / LENGTH
    if method == "collocation":
        return f"{sol.nodes} Chebyshev intervals used; solver's estimate {est:.1e} L"
    if method == "elastica closed form":
        return ""
    model = getattr(sol, "model", "3d")
    return f"model {model}; solver's estimate {est:.1e} L"


def series(budget_s: float, *, case: str, method: str, values: Sequence[float] = (),
           repeats: int = 5) -> list[dict[str, Any]]:
    """Rows of one series of a case: time and tip error per knob value.

    Parameters
    ----------
    budget_s : float
        Wall-time budget (s); points that no longer fit become skipped rows.
    case : {"linear", "cubic"}
    method : str
        A key of :data:`SERIES`.
    values : sequence of float
        The knob's values (``rtol`` or ``tol``), loosest first; ignored by the closed form.
    repeats : int
        Timed repeats per point.
    """
    clock = Clock(budget_s)
    knob, knob_note = SERIES[method]
    label = CASES[case]
    ref, ref_text = reference(case, method)
    points: list[float | None] = list(values) if knob else [None]
    rows = []
    for i, v in enumerate(points):
        cols = {"knob": knob, "value": "" if v is None else sci(v), "error_measure": TIP_ERROR,
                "reference": ref_text}
        if clock.left() <= 0:
            what = "this point" if v is None else f"{knob}={sci(v)}"
            rows.append(skipped(FAMILY, method, label, clock.spent_note(what), **cols))
            continue
        timing, warned = timed_quietly(lambda v=v: _solve(case, method, v), repeats=repeats,
                                       budget_s=clock.share(len(points) - i))
        sol, tip = timing.result
        err = float(np.linalg.norm(np.asarray(tip, dtype=float) - ref)) / LENGTH
        rows.append(row(FAMILY, method, label, timing=timing, error=err,
                        note=join_notes(knob_note, _solution_note(method, sol),
                                        *(f"warned {w}" for w in warned)), **cols))
    return rows


def tasks(quick: bool) -> list[Task]:
    """The ``rod`` family's tasks: every series of both cases.

    Parameters
    ----------
    quick : bool
        Four rtol and three tol values with 3 repeats (about a second in all), instead of
        every decade from 1e-3 to 1e-13 with 21 repeats (10-20 s).
    """
    if quick:
        rtols: tuple[float, ...] = (1e-4, 1e-7, 1e-10, 1e-13)
        tols: tuple[float, ...] = (1e-3, 1e-7, 1e-11)
        repeats, budget = 3, 5.0
    else:
        rtols = tuple(10.0**-k for k in range(3, 14))
        tols = tuple(10.0**-k for k in range(3, 14, 2))
        repeats, budget = 21, 30.0
    out = []
    for case, methods in (("linear", tuple(SERIES)), ("cubic", ("shooting planar",
                                                                "shooting 3-D", "collocation"))):
        for method in methods:
            knob = SERIES[method][0]
            values = {"rtol": rtols, "tol": tols}.get(knob, ())
            name = f"{CASES[case]}: {method}" + (f" {knob} sweep" if knob else "")
            kwargs = {"case": case, "method": method, "values": values, "repeats": repeats}
            out.append(Task(FAMILY, name, series, kwargs, budget))
    return out


# ----------------------------------------------------------------------------- the peer
def _rodlaw_point(method: str, rtol: float, repeats: int, budget_s: float, ref: NDArray[Any]
                  ) -> tuple[Timing, float]:
    from rodlaw.rod import solve_forward

    rod = _rod("linear")
    timing, _ = timed_quietly(
        lambda: solve_forward(rod, FORCE, method=method, rtol=rtol, atol=1e-2 * rtol),
        repeats=repeats, budget_s=budget_s)
    return timing, float(np.linalg.norm(timing.result.tip_position - ref)) / LENGTH


def _matched_rtol(ref: NDArray[Any], tol: float) -> tuple[float, float]:
    """The loosest rtol (decades from 1e-2) whose shooting tip is within ``tol`` L."""
    from rodlaw.rod import solve_forward

    rod = _rod("linear")
    err = math.inf
    for k in range(2, 13):
        rtol = 10.0**-k
        tip = solve_forward(rod, FORCE, method="shooting", rtol=rtol, atol=1e-2 * rtol
                            ).tip_position
        err = float(np.linalg.norm(tip - ref)) / LENGTH
        if err < tol:
            return rtol, err
    raise RuntimeError(f"rodlaw's shooting did not reach {tol:g} L down to rtol 1e-12 "
                       f"(error {err:.2e} L)")


def peer(budget_s: float, *, elements: Sequence[int] = (100,), radius: float | None = None,
         repeats: int = 5, max_warm_up_s: float | None = None) -> list[dict[str, Any]]:
    """PyElastica against rodlaw on the linear case, to a tip error of 1e-2 L.

    Parameters
    ----------
    budget_s : float
        Wall-time budget (s) of the whole task; each PyElastica run's stepping is capped at
        an equal share of what is left.
    elements : sequence of int
        Numbers of PyElastica elements, one run each.
    radius : float, optional
        PyElastica's section radius (length); default ``L / 150``.
    repeats : int
        Timed repeats of the rodlaw solves (a PyElastica run is not repeated).
    max_warm_up_s : float, optional
        Skip the peer (a row says why) if importing PyElastica and its numba warm-up take
        longer than this (a cold numba cache compiles for about 12 s).

    Returns
    -------
    list of dict
        Rows ``"pyelastica"`` (knob ``elements``), ``"rodlaw"`` (knob ``rtol``: the loosest
        that is as accurate as 1e-2 L, and the default 1e-10, shooting both) and
        ``"rodlaw closed form"`` (``solve_forward``'s default path for this load), all with
        case :data:`CASES` ``["linear"]``; or one skipped row if PyElastica is missing.
    """
    from . import elastica as peer_mod

    clock = Clock(budget_s)
    label = CASES["linear"]
    t0 = time.perf_counter()
    if not peer_mod.available():
        return [skipped(PEERS, "pyelastica", label, PEER_NOTE)]
    t_import = time.perf_counter() - t0
    ref = peer_mod.reference_tip(LENGTH, EI, FORCE)
    common = {"error_measure": TIP_ERROR, "reference": "closed-form elastica (elliptic integrals)"}
    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        t_warm = peer_mod._warm_up()
    if max_warm_up_s is not None and t_import + t_warm > max_warm_up_s:
        return [skipped(PEERS, "pyelastica", label,
                        f"importing PyElastica and its numba warm-up took {t_import + t_warm:.1f}"
                        f" s (over {max_warm_up_s:g} s: numba's cache was cold; "
                        "scripts/install-peers.sh warms it), so the quick run skips the peer",
                        knob="elements", **common)]

    rtol, _ = _matched_rtol(ref, PEER_TOL)
    ours = []
    for method, rt, kind in (("shooting", rtol, f"loosest rtol within {PEER_TOL:g} L"),
                             ("shooting", 1e-10, "default rtol"),
                             ("auto", 1e-10, "solve_forward's default: closed form")):
        timing, err = _rodlaw_point(method, rt, repeats, min(1.0, 0.05 * clock.left()), ref)
        ours.append((method, rt, kind, timing, err))
    t_match = ours[0][3].median

    rows = []
    for i, n in enumerate(elements):
        cap = clock.share(len(elements) - i)
        if cap <= 0:
            rows.append(skipped(PEERS, "pyelastica", label, clock.spent_note(f"{n} elements"),
                                knob="elements", value=n, **common))
            continue
        with warnings.catch_warnings(record=True):
            warnings.simplefilter("always")
            res = peer_mod.elastica_cantilever(n, radius=radius, tol=PEER_TOL,
                                               tolerances=(PEER_TOL,), wall_limit=cap,
                                               warm_up=False, reference=ref)
        rows.append(_peer_row(res, label, common, t_import, t_warm, t_match, rtol))
    best = [r["seconds_median"] for r in rows if r["status"] == "ok" and r["error"] <= PEER_TOL]
    for method, rt, kind, timing, err in ours:
        name = "rodlaw closed form" if method == "auto" else "rodlaw"
        ratio = (f"pyelastica's fastest run within {PEER_TOL:g} L took "
                 f"{min(best) / timing.median:.0f}x as long" if best
                 else f"pyelastica did not get within {PEER_TOL:g} L")
        closed = method == "auto"
        rows.append(row(PEERS, name, label, timing=timing, knob="" if closed else "rtol",
                        value="" if closed else sci(rt), error=err,
                        note=join_notes(kind, "" if closed else "atol = 1e-2 rtol", ratio),
                        **common))
    return rows


def _peer_row(res: dict[str, Any], label: str, common: dict[str, str], t_import: float,
              t_warm: float, t_match: float, rtol: float) -> dict[str, Any]:
    """The row of one PyElastica run (time to stay within the target, or to come to rest)."""
    n = res["n_elements"]
    par = res["params"]
    settled = res["time_to_tol"][PEER_TOL]
    err = float(res["error"])
    # the clamp error is first order (~0.67 / n of L): the elements and time 1e-3 L needs
    n_needed = math.ceil(n * err / 1e-3)
    base = (f"{n} elements, radius {par['radius']:.3g} (L/{LENGTH / par['radius']:.0f}), dt "
            f"{par['dt']:.3g}, {res['steps']} steps, stop {res['stop']}; one run, not repeated"
            f"; not counted: import {t_import:.2f} s, numba warm-up {t_warm:.2f} s")
    if res["stop"] in ("wall_limit", "unstable"):
        return skipped(PEERS, "pyelastica", label,
                       join_notes(f"the run stopped ({res['stop']}) at tip error {err:.2e} L "
                                  f"before staying within {PEER_TOL:g} L", base),
                       knob="elements", value=n, **common)
    if settled is None:  # came to rest outside the target
        seconds = res["wall_time"] + res["setup_time"]
        what = (f"came to rest at {err:.2e} L, outside {PEER_TOL:g} L (first-order clamp "
                "error); time = stepping until at rest + setup")
    else:
        seconds = settled + res["setup_time"]
        what = (f"time = stepping until the tip stays within {PEER_TOL:g} L + setup; "
                f"{seconds / t_match:.0f}x rodlaw's shooting at rtol {sci(rtol)} "
                f"({1e3 * t_match:.2f} ms)")
    reach = (f"1e-3 L is not attempted: the clamp (OneEndFixedBC fixes the first element) "
             f"makes the tip error first order in 1/n, so it needs about {n_needed} elements "
             f"and, as steps and work per step both grow like n, about "
             f"{seconds * (n_needed / n) ** 2:.0f} s by this run")
    return row(PEERS, "pyelastica", label, timing=Timing((seconds,), None), knob="elements",
               value=n, error=err, note=join_notes(what, base, reach), **common)


def peer_tasks(quick: bool) -> list[Task]:
    """The ``peers`` family's rod task: PyElastica against rodlaw (:func:`peer`).

    Parameters
    ----------
    quick : bool
        100 elements of a thick rod (radius 0.6 = L/50: about 6 times fewer steps; its
        extension and shear move the tip by ~7e-4 L), about 2 s with numba's cache warm and
        skipped if importing and warming up take over 3 s; otherwise 50, 100 and 200
        elements of the benchmark's rod (L/150) under a 2-minute budget.
    """
    if quick:
        kwargs: dict[str, Any] = {"elements": (100,), "radius": 0.6, "repeats": 5,
                                  "max_warm_up_s": 3.0}
        budget = 8.0
    else:
        kwargs = {"elements": (50, 100, 200), "radius": None, "repeats": 21}
        budget = 120.0
    return [Task(PEERS, "pyelastica vs rodlaw: cantilever to 1e-2 L", peer, kwargs, budget)]
