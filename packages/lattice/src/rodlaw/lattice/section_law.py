"""The interior section law of a cantilever lattice, traced by pure tip moments.

A dead pure tip moment ``M`` about a principal axis loads every section of a cantilever with
the same moment ``M`` (DESIGN.md: ``q(s) = M`` when the tip force is zero), so one
continuation path of tip moments ``lam * moment_max`` traces the section law
``M(kappa)`` of every cut at once. :func:`section_law_curve` follows that path by arc length
(evenly spaced converged states), and at each state takes the section moment (the tip moment,
exactly) against the mean section-frame curvature over the interior cuts (away from the clamp
and the tip, as :func:`~rodlaw.lattice.stiffness_references` does for its ``EI_interior``).

A softening lattice has a limit point: the section law peaks, the tangent stiffness vanishes,
and past the peak one cut runs on while the others unload (the lattice localizes). The curve
stops at the first limit point and reports the peak (``limit_moment``, ``limit_curvature``);
the falling branch is not the interior law and is not reported.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ._checks import magnitude_range, positive_float, positive_int
from .assembly import Assembler
from .continuation import ArcLength
from .errors import ConvergenceError
from .geometry import Lattice
from .linsolve import resolve_solver
from .loads import LoadModel, TipLoad
from .newton import NewtonOptions, newton
from .sections import section_curvature, section_resultants
from .solve import solve_static

__all__ = ["LIMIT_RTOL", "LOCALIZATION_SPREAD", "STEPS_PAST_LIMIT", "SectionLawCurve",
           "section_law_curve"]

log = logging.getLogger("rodlaw.lattice")

#: body axis index and global direction of the dead tip moment, per axis
_AXES = {"a1": (0, 1), "a2": (1, 2), "a3": (2, 0)}

#: A curve is ``localized`` when, over the :data:`STEPS_PAST_LIMIT` path increments past its
#: limit point, one cut's curvature has grown relative to the interior mean's by more than
#: this fraction of its value at the peak (``max_c (kappa_c / kappa_c,peak) - mean /
#: mean_peak``): one cut runs on while the interior unloads. (On the rising branch all cuts
#: load together: the ratio differences stay below 1e-3.)
LOCALIZATION_SPREAD = 0.01

#: Arc-length increments followed past the limit point to see whether the lattice localizes.
STEPS_PAST_LIMIT = 3

#: The limit moment is bracketed to this relative width (a converged equilibrium at the lower
#: end, Newton failing at the upper end).
LIMIT_RTOL = 1e-5

#: Solver options that section_law_curve sets itself.
_OWN_OPTIONS = ("method", "arc", "raise_on_failure")


@dataclass(frozen=True)
class SectionLawCurve:
    """The interior section law ``moment(kappa)`` of a cantilever lattice.

    Attributes
    ----------
    kappa : ndarray of shape (n,)
        Mean section-frame curvature (twist rate about a3) over the interior cuts, body
        component about ``axis`` (1 / length), from 0.
    moment : ndarray of shape (n,)
        Section moment about ``axis`` (the dead tip moment, equal at every cut), from 0.
    moment_resultant : ndarray of shape (n,)
        The same from the springs crossing the interior cuts
        (:func:`~rodlaw.lattice.section_resultants`, body component, mean over the cuts):
        equal to ``moment`` to the equilibrium's tolerance, a check.
    spread : ndarray of shape (n,)
        Max relative deviation ``|kappa_i / kappa - 1|`` over the interior cuts (0 at rest).
    max_strain : ndarray of shape (n,)
        Largest spring strain ``|l / l0 - 1|`` of the lattice at each point.
    large_strain : ndarray of bool, shape (n,)
        Whether a spring is strained beyond its strain limit at that point (its law's
        ``strain_range``, or ``strain_limit=`` if given): beyond, the law is extrapolated.
    load_factor : ndarray of shape (n,)
        ``moment / moment_max`` of each point.
    limit_moment : float or None
        The peak moment of the first limit point (None if none up to ``moment_max``): the
        largest moment at which Newton, started from the path's highest state, still finds
        an equilibrium next to it, bracketed to :data:`LIMIT_RTOL` (relative). It is a
        converged equilibrium's moment, so a lower bound of the true peak.
    limit_curvature : float or None
        The interior curvature of that equilibrium (the section law is flat at its top, so
        this is known only to about ``sqrt(LIMIT_RTOL)`` relative).
    localized : bool
        True when, past the limit point, one cut runs on while the interior unloads (its
        curvature grows relative to the interior mean by more than
        :data:`LOCALIZATION_SPREAD` over :data:`STEPS_PAST_LIMIT` path increments); False
        without a limit point.
    localized_cut : int or None
        That cut (0 at the clamp; it may lie in the clamp's boundary layer, outside the
        interior), or None.
    axis : str
        ``"a1"``, ``"a2"`` (bending) or ``"a3"`` (twist).
    margin : int
        Cuts excluded at each end from the interior (cuts ``margin .. cells - margin - 1``).
    moment_max : float
        The largest tip moment asked for.
    note : str
        What was traced, in words.
    """

    kappa: np.ndarray
    moment: np.ndarray
    moment_resultant: np.ndarray
    spread: np.ndarray
    max_strain: np.ndarray
    large_strain: np.ndarray
    load_factor: np.ndarray
    limit_moment: float | None
    limit_curvature: float | None
    localized: bool
    localized_cut: int | None
    axis: str
    margin: int
    moment_max: float
    note: str

    def tangent(self) -> np.ndarray:
        """Tangent stiffness ``d moment / d kappa`` at each point, shape (n,) (finite differences,
        second order on the uneven grid; one-sided at the ends)."""
        if self.kappa.size < 3:
            return np.full(self.kappa.shape, self.moment[-1] / self.kappa[-1])
        return np.gradient(self.moment, self.kappa, edge_order=2)

    def to_dict(self) -> dict[str, Any]:
        """DESIGN.md's ``reference.section_law_curve``: ``{"kappa": [...], "moment": [...],
        "limit_moment": null | m, ...}`` (strict JSON: finite numbers, None for none)."""
        return {
            "kappa": self.kappa.tolist(),
            "moment": self.moment.tolist(),
            "moment_resultant": self.moment_resultant.tolist(),
            "spread": self.spread.tolist(),
            "max_strain": self.max_strain.tolist(),
            "large_strain": self.large_strain.tolist(),
            "limit_moment": self.limit_moment,
            "limit_curvature": self.limit_curvature,
            "localized": self.localized,
            "localized_cut": self.localized_cut,
            "axis": self.axis,
            "margin": self.margin,
            "moment_max": self.moment_max,
            "note": self.note,
        }


def section_law_curve(
    lattice: Lattice,
    axis: str = "a2",
    *,
    moment_max: float,
    n_points: int = 30,
    margin: int | None = None,
    **solve_kw: Any,
) -> SectionLawCurve:
    """Trace the interior section law of a cantilever by a sweep of pure dead tip moments.

    One arc-length path (:func:`~rodlaw.lattice.solve_static`, ``method="arc-length"``,
    with the arc length capped so that its converged states are about evenly spaced) of the
    tip moment ``lam * moment_max`` about ``axis``, ``lam`` from 0 to 1, stopped at the first
    limit point. The path is retraced with a shorter arc length when it ends (at a limit
    point) before ``n_points`` states.

    Parameters
    ----------
    lattice : Lattice
        A cantilever (``Lattice.cantilever``), any spring law (``FamilySprings`` too).
    axis : {"a2", "a1", "a3"}
        The moment's axis: a2 (moment along +z, the in-plane bending case), a1 (along +y) or
        a3 (along +x: twist).
    moment_max : float
        Largest tip moment, > 0 and at most 1e100 (lattice units of force x length).
    n_points : int
        About how many points to trace up to the end (``moment_max`` or the limit point),
        an integer in [3, 1000]; the path may give somewhat more.
    margin : int, optional
        Cuts excluded at each end from the interior mean (default ``max(2, cells // 5)``);
        ``cells >= 2 margin + 1``.
    **solve_kw
        Passed to :func:`~rodlaw.lattice.solve_static` (``rtol``, ``solver``, ``max_iter``,
        ``strain_limit``...), except ``method``, ``arc`` and ``raise_on_failure``, which this
        function sets.

    Returns
    -------
    SectionLawCurve
        ``n`` points (``n >= 2``) from 0 up to ``moment_max`` or the first limit point.

    Raises
    ------
    ValueError
        Bad parameters (named, with their valid range).
    ConvergenceError
        The path failed before ``moment_max`` without passing a limit point (its ``partial``
        is the curve traced so far).

    Warns
    -----
    LargeStrainWarning
        When the path reaches ``moment_max`` with springs strained beyond their law's
        ``strain_range`` (see ``max_strain``).

    Examples
    --------
    >>> from rodlaw.lattice import Lattice, section_law_curve
    >>> curve = section_law_curve(Lattice.cantilever(cells=10), moment_max=0.01, n_points=5)
    >>> curve.limit_moment is None, round(float(curve.moment[-1]), 6)
    (True, 0.01)
    """
    if not isinstance(lattice, Lattice):
        raise TypeError(f"lattice must be a Lattice (e.g. Lattice.cantilever(cells=30)), got "
                        f"{type(lattice).__name__}")
    if lattice.cells is None or lattice.section is None:
        raise ValueError("section_law_curve needs a cantilever lattice (Lattice.cantilever)")
    if axis not in _AXES:
        raise ValueError(f"axis must be 'a1', 'a2' or 'a3', got {axis!r}")
    m_max = magnitude_range(positive_float(moment_max, "moment_max"), "moment_max")
    n_points = positive_int(n_points, "n_points", 3)
    if n_points > 1000:
        raise ValueError(f"n_points must be an integer in [3, 1000], got {n_points}")
    cells = lattice.cells
    if margin is None:
        margin = max(2, cells // 5)
    margin = positive_int(margin, "margin", 0)
    if cells - 2 * margin < 1:
        raise ValueError(f"cells={cells} is too short for margin={margin} at both ends "
                         f"(need cells >= {2 * margin + 1})")
    clash = sorted(set(solve_kw) & set(_OWN_OPTIONS))
    if clash:
        raise ValueError(f"section_law_curve sets {clash} itself (an arc-length path stopped at "
                         "the first limit point); pass only other solve_static options")
    body, direction = _AXES[axis]
    moment = np.zeros(3)
    moment[direction] = m_max
    load = TipLoad(moment=moment)

    initial = 1.0 / (n_points - 1)
    trace = _trace(lattice, load, body, margin, initial, n_points, solve_kw)
    rising = trace["rising"]
    if trace["limit"] is not None and rising < 0.75 * n_points:
        # the limit came early: retrace with an arc length scaled to reach it in n_points
        initial *= max(rising - 1, 1) / (n_points - 1)
        log.info("section law: limit point after %d points; retracing with initial=%.3g",
                 rising, initial)
        trace = _trace(lattice, load, body, margin, initial, n_points, solve_kw)
    if trace["limit"] is not None:
        trace["limit"] = _refine_peak(lattice, load, body, margin, trace, solve_kw)
    return _curve(trace, axis, margin, m_max, cells)


def _trace(lattice: Lattice, load: TipLoad, body: int, margin: int, initial: float,
           n_points: int, solve_kw: dict[str, Any]) -> dict[str, Any]:
    """One capped arc-length path and its interior curvature, spread and strain per state."""
    arc = ArcLength(initial=initial, max_length_ratio=1.0, stop_at_limit=True,
                    steps_past_limit=STEPS_PAST_LIMIT, max_steps=max(500, 20 * n_points))
    eq = solve_static(lattice, load, method="arc-length", arc=arc, raise_on_failure=False,
                      **solve_kw)
    factors = np.asarray(eq.path_factors, dtype=float)
    positions = np.asarray(eq.path_positions, dtype=float)
    cells = int(lattice.cells)  # type: ignore[arg-type]
    inner = slice(margin, cells - margin)
    kappa = np.empty(factors.size)
    per_cut = np.empty((factors.size, cells))
    spread = np.zeros(factors.size)
    strain = np.empty(factors.size)
    over = np.zeros(factors.size, dtype=bool)
    limit = solve_kw.get("strain_limit")
    limits = lattice.strain_ranges if limit is None else np.full(lattice.n_springs, float(limit))
    moment_check = np.empty(factors.size)
    springs, l0 = lattice.springs, lattice.rest_length
    for i, x in enumerate(positions):  # one vectorized evaluation per path state
        _, k = section_curvature(lattice, x)
        per_cut[i] = k[:, body]
        cut = k[inner, body]
        kappa[i] = float(np.mean(cut))
        if kappa[i] != 0.0:
            spread[i] = float(np.max(np.abs(cut / kappa[i] - 1.0)))
        stretch = np.linalg.norm(x[springs[:, 1]] - x[springs[:, 0]], axis=1) / l0
        strain[i] = float(np.max(np.abs(stretch - 1.0)))
        over[i] = bool(np.any(np.abs(stretch - 1.0) > limits))
        tension = lattice.stiffness * l0 * lattice.spring_law.tension(stretch)
        moment_check[i] = float(np.mean(section_resultants(lattice, x, tension).moment_body[
            inner, body]))
    stopped = bool(eq.info.get("stopped_at_limit", False))
    if stopped:
        peak = int(np.argmax(factors))
        rising = peak + 1
    else:
        rising = factors.size
    return {"eq": eq, "factors": factors, "positions": positions, "kappa": kappa,
            "per_cut": per_cut, "spread": spread, "strain": strain, "over": over,
            "moment_check": moment_check,
            "limit": _peak(factors, positions, kappa) if stopped else None, "rising": rising,
            "stopped": stopped}


def _peak(factors: np.ndarray, positions: np.ndarray,
          kappa: np.ndarray) -> tuple[float, float]:
    """Load factor and curvature at the top of the path: a parabola in the path length
    through the highest converged point and its neighbours (error O(step^3))."""
    k = int(np.argmax(factors))
    if k == 0 or k == factors.size - 1:
        return float(factors[k]), float(kappa[k])
    step = np.linalg.norm((positions[1:] - positions[:-1]).reshape(factors.size - 1, -1), axis=1)
    t = np.concatenate([[0.0], np.cumsum(step)])[k - 1:k + 2]
    lam = np.polyfit(t - t[1], factors[k - 1:k + 2], 2)
    if not lam[0] < 0:  # not a maximum: keep the highest converged point
        return float(factors[k]), float(kappa[k])
    t_top = float(np.clip(-lam[1] / (2 * lam[0]), t[0] - t[1], t[2] - t[1]))
    lam_top = max(float(np.polyval(lam, t_top)), float(factors[k]))
    kap = np.polyfit(t - t[1], kappa[k - 1:k + 2], 2)
    return lam_top, float(np.polyval(kap, t_top))


def _refine_peak(lattice: Lattice, load: TipLoad, body: int, margin: int,
                 trace: dict[str, Any], solve_kw: dict[str, Any]) -> tuple[float, float]:
    """Bracket the top of the path by Newton solves at fixed load factors.

    From the highest converged state, Newton at a load factor below the fold converges to an
    equilibrium next to it; above the fold there is none. Bisection between the highest
    converged factor and the path's parabolic estimate (widened) narrows the fold to
    :data:`LIMIT_RTOL`; only converged states next to the path (within a few of its largest
    steps) count.
    """
    factors, positions = trace["factors"], trace["positions"]
    k = int(np.argmax(factors))
    asm = Assembler(lattice, LoadModel(lattice, load), ordering=solve_kw.get("ordering", "auto"))
    atol = solve_kw.get("atol")
    if atol is None:
        atol = 1e-14 * float(np.min(lattice.stiffness * lattice.rest_length))
    opts = NewtonOptions(rtol=solve_kw.get("rtol") or 1e-10, atol=atol,
                         max_iter=solve_kw.get("max_iter", 30),
                         line_search=solve_kw.get("line_search", "auto"))
    solver = resolve_solver(solve_kw.get("solver", "banded"))
    u_lo = asm.free_vector(positions[k] - lattice.nodes)
    # "next to the path": within a few of its largest steps (not a jump to another branch)
    step = float(np.max(np.abs(np.diff(positions[:k + 1], axis=0)))) if k > 0 else math.inf
    lo = float(factors[k])
    est, _ = trace["limit"]
    width = max(2.0 * (est - lo), 4.0 * LIMIT_RTOL * lo)

    def solved(lam: float) -> np.ndarray | None:
        res = newton(asm, lam, u_lo, solver, opts)
        near = res.converged and float(np.max(np.abs(res.u - u_lo))) <= 3.0 * step
        return res.u if near else None

    with np.errstate(over="ignore", invalid="ignore", divide="ignore", under="ignore"):
        for _ in range(20):  # an upper end where Newton fails: widen while it converges
            hi = lo + width
            u_hi = solved(hi)
            if u_hi is None:
                break
            lo, u_lo, width = hi, u_hi, 2.0 * width
        for _ in range(60):
            if hi - lo <= LIMIT_RTOL * lo:
                break
            mid = 0.5 * (lo + hi)
            u_mid = solved(mid)
            if u_mid is None:
                hi = mid
            else:
                lo, u_lo = mid, u_mid
    x = asm.full_positions(u_lo)
    cells = int(lattice.cells)  # type: ignore[arg-type]
    kappa = float(np.mean(section_curvature(lattice, x)[1][margin:cells - margin, body]))
    log.info("section law: limit load factor bracketed in [%.8g, %.8g]", lo, hi)
    return lo, kappa


def _curve(trace: dict[str, Any], axis: str, margin: int, m_max: float,
           cells: int) -> SectionLawCurve:
    eq = trace["eq"]
    n = trace["rising"]
    factors = trace["factors"][:n]
    kappa = trace["kappa"][:n]
    what = "twist rate" if axis == "a3" else "curvature"
    where = (f"interior section law about {axis}: the section moment (the dead tip moment, "
             f"the same at every cut) against the mean section-frame {what} over cuts {margin}.."
             f"{cells - margin - 1}, traced by one arc-length path of pure tip moments")
    limit_moment = limit_curvature = localized_cut = None
    localized = False
    if trace["stopped"]:
        lam_top, kappa_top = trace["limit"]
        limit_moment, limit_curvature = lam_top * m_max, kappa_top
        per_cut, mean = trace["per_cut"], trace["kappa"]
        top = n - 1  # the highest converged state
        run = 0.0
        if per_cut.shape[0] > n and mean[top] != 0:
            with np.errstate(divide="ignore", invalid="ignore"):
                rel = per_cut[n:] / per_cut[top] - (mean[n:] / mean[top])[:, None]
            rel = np.where(np.isfinite(rel), rel, 0.0)
            run = float(np.max(rel))
            c = int(np.unravel_index(int(np.argmax(rel)), rel.shape)[1])
            localized = run > LOCALIZATION_SPREAD
            localized_cut = c if localized else None
        if localized:
            where_cut = ("in the clamp's boundary layer" if localized_cut < margin else
                         "in the tip's boundary layer" if localized_cut >= cells - margin
                         else "in the interior")
            past = (f"Past the peak the lattice localizes: cut {localized_cut} ({where_cut}) "
                    f"runs on (its curvature grows {run:.3g} relative to the interior mean's "
                    f"over {per_cut.shape[0] - n} increments) while the interior unloads, so the "
                    "falling branch is not reported.")
        else:
            past = (f"Past the peak no cut runs away yet (largest relative growth {run:.3g}); "
                    "the falling branch is not reported.")
        note = (f"{where} from 0 up to the first limit point, at moment {limit_moment:.6g} "
                f"({what} {limit_curvature:.6g}; moment_max {m_max:.6g} is beyond it). {past}")
    elif eq.converged:
        note = f"{where} from 0 to moment_max {m_max:.6g}; no limit point up to moment_max."
    else:
        note = f"{where}: the path failed at moment {factors[-1] * m_max:.6g}."
    big = trace["over"][:n]
    if np.any(big):
        note += (f" Springs are strained beyond their strain limit from moment "
                 f"{factors[int(np.argmax(big))] * m_max:.6g} on (large_strain): there the "
                 "curve rests on the spring laws' extrapolation.")
    curve = SectionLawCurve(
        kappa=kappa, moment=factors * m_max, moment_resultant=trace["moment_check"][:n],
        spread=trace["spread"][:n],
        max_strain=trace["strain"][:n], large_strain=trace["over"][:n], load_factor=factors,
        limit_moment=limit_moment,
        limit_curvature=limit_curvature, localized=localized, localized_cut=localized_cut,
        axis=axis, margin=margin,
        moment_max=m_max, note=note)
    if not (eq.converged or trace["stopped"]):
        raise ConvergenceError(
            f"section_law_curve: the moment path failed before moment_max without a limit "
            f"point ({eq.info.get('reason')}); the curve up to moment "
            f"{factors[-1] * m_max:.6g} is in .partial",
            positions=eq.positions, load_factor=float(eq.load_factor), residual=eq.residual,
            partial=curve)
    if not math.isfinite(float(np.max(np.abs(kappa)))):  # pragma: no cover - solver guards
        raise ValueError("section_law_curve: non-finite curvature on the path")
    return curve
