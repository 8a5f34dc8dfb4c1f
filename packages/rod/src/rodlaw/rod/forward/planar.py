"""The planar static Kirchhoff rod: the paper's state-space form, integrated from the free end.

Bending in the x-y plane about a2 (DESIGN.md signs): tangent angle theta(s)
from +x, ``kappa2 = dtheta/ds``, body components ``f1 = f . a1``, ``f3 = f . a3``
of the internal force and ``q2`` of the moment. With ``s' = L - s`` the state
``x = (q2, f1, f3)`` and input ``u = kappa2 = Q^{-1}(q2)`` obey

    dq2/ds' = f1,   df1/ds' = u f3,   df3/ds' = -u f1,   dtheta/ds' = -u,

with the position integrated alongside. Under tip loads only the internal
force is the constant global tip force, so ``(f1, f3)`` is that force rotated
into the section frame: ``f1 = -sin(theta) Fx + cos(theta) Fy``. The shooting
therefore integrates the two-state system ``(q2, theta)`` (and its variation
with respect to the tip angle, for Newton steps and the stability test);
positions come from the final pass.

Follower tip loads fix the body components at the tip, so one integration
gives the curvature and the clamp fixes the absolute angle. Dead tip loads fix
the global components: the tip angle is found by shooting on ``theta(0) = 0``
(a coarse scan of tip angles in (-pi, pi] for sign changes, then a safeguarded
Newton-secant refinement in each bracket). Where several tip angles satisfy the
clamp, the stable one (no conjugate point along the rod: the tip-angle
variation of theta keeps its sign) is returned and the others are listed in a
warning.

Speed: the integrations use LSODA through :func:`scipy.integrate.odeint`
(compiled step control, a Python right-hand side in plain floats); a general
law's inverse is tabulated once per solve on the moment range the loads can
reach, ``|q| <= |M| + |F| L`` (:mod:`rodlaw.rod.fastlaw`).

A law that varies along s (:mod:`rodlaw.rod.fields`) is integrated interval by interval
(:func:`odeint_pieces`), so no step straddles a jump: by Gragg-Bulirsch-Stoer extrapolation
in pure floats (:func:`_extrapolate`; a restart costs nothing, where LSODA restarts from order
1 and a tiny step at each break), LSODA taking over a piece the extrapolation gives up on.
The scan of tip angles integrates all of them as one system (a homogeneous law's with LSODA
and at most ``_SCAN_STEPS`` steps, else one by one; only the signs are used, so the roots,
refined one by one, are the same).
"""

from __future__ import annotations

import logging
import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.integrate import ODEintWarning, odeint

from .._checks import RodWarning, check_scales, vector3
from ..fastlaw import PieceInverse, field_inverse, probing
from ..fields import is_field_law
from ..laws import Law, LinearLaw

__all__ = ["MAX_STEPS", "PlanarSolution", "RodWarning", "ShootingError", "solve_planar"]

log = logging.getLogger(__name__)

#: The default step budget of the planar integrations (LSODA's ``mxstep``).
MAX_STEPS = 20000


class ShootingError(RuntimeError):
    """The shooting method found no admissible tip rotation, or its integration failed."""


@dataclass
class PlanarSolution:
    """A planar equilibrium of the rod (all arrays over the stations ``s``).

    Attributes
    ----------
    s : ndarray of shape (n,)
        Arc length from the clamp.
    positions : ndarray of shape (n, 3)
        Centerline (z = 0).
    theta : ndarray of shape (n,)
        Tangent angle from +x (rad).
    curvature, moment : ndarray of shape (n,)
        kappa2 (1/length) and q2 (force x length).
    tip_angle : float
        theta(L) (rad).
    other_tip_angles : list of float
        Further tip angles that satisfy the clamp (unstable or not chosen).
    error_estimate : float
        Shooting: the clamp-angle residual plus the clamp angle's integration error (the
        final pass against the same pass at 10x looser tolerances), over the slope of the
        clamp angle in the tip angle, times ``int |dtheta(s) / dtip| ds`` (dead loads; L for
        follower loads); plus the inverse
        table's curvature error times L^2; plus the integration error of the positions
        (their largest difference between the two passes, at least rtol x L). Collocation:
        the position change at the last doubling of the Chebyshev intervals. Length units.
    stable : bool or None
        No conjugate point along the rod (dead loads); None for follower loads.
    integrations : int
        Number of integrations the solve used (shooting).
    method : str
        ``"shooting"`` or ``"collocation"``.
    nodes, iterations : int
        Collocation only: Chebyshev nodes and Newton iterations used.
    """

    s: np.ndarray
    positions: np.ndarray
    theta: np.ndarray
    curvature: np.ndarray
    moment: np.ndarray
    tip_angle: float
    other_tip_angles: list[float] = field(default_factory=list)
    error_estimate: float = 0.0
    stable: bool | None = None
    integrations: int = 0
    method: str = "shooting"
    nodes: int = 0
    iterations: int = 0
    _at: Any = None

    def positions_at(self, s: Any) -> np.ndarray:
        """Centerline at arc lengths ``s`` (array_like in [0, L]), shape (m, 3).

        Shooting integrates the solved equilibrium again from the tip to the
        requested stations at the solve's tolerances; collocation evaluates its
        Chebyshev series. Either is a continuous, error-controlled output.
        """
        s = np.atleast_1d(np.asarray(s, dtype=float))
        return self._at(s)


def _place(y: np.ndarray, shift: tuple[float, float, float]) -> np.ndarray:
    """Shift and rotate raw (x, y) so the clamp is at the origin with tangent +x."""
    theta0, x0, y0 = shift
    c, sn = math.cos(theta0), math.sin(theta0)
    dx, dy = y[2] - x0, y[3] - y0
    pos = np.zeros((np.shape(y)[1], 3))
    pos[:, 0] = c * dx + sn * dy
    pos[:, 1] = -sn * dx + c * dy
    return pos


def _odeint(rhs: Callable, y0: list[float], grid: np.ndarray, rtol: float, atol: float,
            explain: Callable[[], str | None] | None = None, max_steps: int = MAX_STEPS
            ) -> np.ndarray:
    """LSODA on ``grid`` (at most ``max_steps`` steps per output interval); a failure raises
    :class:`ShootingError` saying what to change.

    ``explain`` returns a diagnosis of the failure (or None for the generic advice).
    """
    with warnings.catch_warnings():  # the failure is reported below, as an error
        warnings.simplefilter("ignore", ODEintWarning)
        y, info = odeint(rhs, y0, grid, rtol=rtol, atol=atol, tfirst=True, full_output=True,
                         mxstep=max_steps)
    if info["message"] != "Integration successful.":
        why = explain() if explain is not None else None
        raise ShootingError(
            f"the rod integration failed ({info['message'].strip()}): "
            + (why or "loosen rtol/atol or check that the law is finite on the loads' moment "
               "range"))
    return y


def _field_flattening(law: Any, qmax: float) -> str | None:
    """:func:`_flattening` for each distinct section law of a field law (or the law itself)."""
    if not is_field_law(law):
        return _flattening(law, qmax)
    seen: set[int] = set()
    for p in law.pieces():
        if id(p.law) in seen:
            continue
        seen.add(id(p.law))
        why = _flattening(p.law, qmax / float(p.factor_range[0]))
        if why is not None:
            return f"on s in [{p.start:.4g}, {p.end:.4g}]: {why}"
    return None


def check_invertible(law: Any) -> None:
    """Refuse a law (homogeneous or field) whose curvature(moment) does not exist, up front."""
    if is_field_law(law):
        for p in law.pieces():
            p.law.curvature(np.zeros(1))
    else:
        law.curvature(np.zeros(1))


def zero_stiffness(law: Any, name: str) -> dict[str, float]:
    """The stiffness at zero curvature by name, for :func:`check_scales` (a field law: its
    smallest and largest over s)."""
    with probing():
        if is_field_law(law):
            lo, hi = law.stiffness_range()
            return {f"{name} (smallest over s)": float(lo), f"{name} (largest over s)": float(hi)}
        return {name: float(np.asarray(law.stiffness(np.zeros(1)), dtype=float).ravel()[0])}


def curvature_scale(law: Any, qmax: float) -> float:
    """Largest |curvature| the moments ``+-qmax`` give (over the sections of a field law)."""
    laws = ([(p.law, qmax / float(p.factor_range[0])) for p in law.pieces()]
            if is_field_law(law) else [(law, qmax)])
    out = 1e-300
    with probing():
        for lw, q in laws:
            k = np.asarray(lw.curvature(np.array([-q, q])), dtype=float)
            out = max(out, float(np.max(np.abs(k))))
    return out


#: Largest LSODA steps of the scan's system of all tip angles (homogeneous laws), measured
#: at most 213 where every angle integrates; beyond, the angles go one by one.
_SCAN_STEPS = 300
#: Step numbers of the modified midpoint rule in the extrapolation (Deuflhard's sequence).
_STEPS = (2, 4, 6, 8, 10, 12, 14, 16)
#: Extrapolation columns needed before a step is accepted (the error estimate is the
#: difference of the last two columns: from 3 rows on it is reliable).
_MIN_COLUMN = 2
#: Largest steps per piece of the extrapolation integrator before it hands the piece to LSODA.
_MAX_STEPS = 2000


class _StepFailure(ArithmeticError):
    """The extrapolation integrator gave up on a piece (LSODA takes it over)."""


def _midpoint(rhs: Callable, t: float, y: list[float], f0: list[float], s: float, n: int
              ) -> list[float]:
    """Gragg's modified midpoint rule: ``n`` substeps of ``s`` from ``(t, y)``, ``f0 =
    rhs(t, y)``."""
    s2 = 2.0 * s
    zp = y
    z = [a + s * b for a, b in zip(y, f0, strict=True)]
    for i in range(1, n):
        f = rhs(t + i * s, z)
        zp, z = z, [a + s2 * b for a, b in zip(zp, f, strict=True)]
    f = rhs(t + n * s, z)
    return [0.5 * (a + b + s * c) for a, b, c in zip(z, zp, f, strict=True)]


def _midpoint4(rhs: Callable, t: float, y: list[float], f0: list[float], s: float, n: int
               ) -> list[float]:
    """:func:`_midpoint` for a state of 4 floats, unrolled (the shooting's hot loop)."""
    s2 = 2.0 * s
    p0, p1, p2, p3 = y
    a, b, c, d = f0
    z0, z1, z2, z3 = p0 + s * a, p1 + s * b, p2 + s * c, p3 + s * d
    for i in range(1, n):
        a, b, c, d = rhs(t + i * s, [z0, z1, z2, z3])
        p0, p1, p2, p3, z0, z1, z2, z3 = (z0, z1, z2, z3, p0 + s2 * a, p1 + s2 * b,
                                          p2 + s2 * c, p3 + s2 * d)
    a, b, c, d = rhs(t + n * s, [z0, z1, z2, z3])
    return [0.5 * (z0 + p0 + s * a), 0.5 * (z1 + p1 + s * b), 0.5 * (z2 + p2 + s * c),
            0.5 * (z3 + p3 + s * d)]


def _extrapolate(rhs: Callable, t0: float, t1: float, y0: list[float], targets: list[float],
                 rtol: float, atol: float, h: float) -> tuple[list[list[float]], float]:
    """Gragg-Bulirsch-Stoer extrapolation from ``t0`` to ``t1`` in pure floats.

    Each step of length H applies the modified midpoint rule with ``n = 2, 4, 6, ...``
    substeps and extrapolates the results in ``(H / n)^2`` (Aitken-Neville); it is accepted
    when the last two extrapolated columns differ by at most ``atol + rtol |y|`` in every
    component (the error of the lower-order one: the higher-order one is kept). Steps end
    exactly at each target and at ``t1`` (no interpolation; nothing is evaluated beyond
    ``t1``). Returns the states at ``targets`` (increasing, in ``(t0, t1]``) and at ``t1``,
    and the last step size (the next piece's first trial).
    """
    out: list[list[float]] = []
    stops = [*targets, t1] if not targets or targets[-1] < t1 else list(targets)
    t, y = t0, list(y0)
    midpoint = _midpoint4 if len(y) == 4 else _midpoint
    steps = 0
    for stop in stops:
        while t < stop:
            last = stop - t <= h * (1.0 + 1e-9)
            hh = stop - t if last else h
            f0 = rhs(t, y)
            rows: list[list[list[float]]] = []
            accepted = None
            for j, n in enumerate(_STEPS):
                s = hh / n
                row = [midpoint(rhs, t, y, f0, s, n)]
                for k in range(1, j + 1):
                    r = 1.0 / ((n / _STEPS[j - k]) ** 2 - 1.0)
                    row.append([a + (a - b) * r
                                for a, b in zip(row[k - 1], rows[j - 1][k - 1], strict=True)])
                rows.append(row)
                if j >= _MIN_COLUMN:
                    err = 0.0
                    for a, b, c in zip(row[j], row[j - 1], y, strict=True):
                        e = abs(a - b) / (atol + rtol * max(abs(a), abs(c)))
                        if not e <= err:  # also catches NaN
                            err = e if e == e else math.inf
                    if err <= 1.0:
                        accepted = (row[j], err, j)
                        break
            steps += 1
            if steps > _MAX_STEPS:
                raise _StepFailure("too many steps")
            if accepted is None:
                h = 0.25 * hh
                if h <= 1e-12 * max(1.0, abs(t)):
                    raise _StepFailure("step size underflow")
                continue
            y, err, j = accepted
            t = stop if last else t + hh
            grow = 4.0 if err == 0.0 else min(4.0, max(0.25, 0.9 * err ** (-1.0 / (2 * j + 1))))
            h = hh * grow if j < len(_STEPS) - 2 else 0.7 * hh
        out.append(y)
    return out, h


def _extrapolate_array(rhs: Callable, t0: float, t1: float, y0: np.ndarray, rtol: float,
                       atol: float, h: float) -> tuple[np.ndarray, float]:
    """:func:`_extrapolate` for a state array (a system of many independent rods, e.g. the
    scan of tip angles), without output points: the state at ``t1`` and the last step."""
    t, y = t0, np.asarray(y0, dtype=float)
    steps = 0
    while t < t1:
        last = t1 - t <= h * (1.0 + 1e-9)
        hh = t1 - t if last else h
        f0 = np.asarray(rhs(t, y), dtype=float)
        rows: list[list[np.ndarray]] = []
        accepted = None
        with np.errstate(all="ignore"):
            for j, n in enumerate(_STEPS):
                s = hh / n
                zp, z = y, y + s * f0
                for i in range(1, n):
                    zp, z = z, zp + (2.0 * s) * np.asarray(rhs(t + i * s, z), dtype=float)
                row = [0.5 * (z + zp + s * np.asarray(rhs(t + hh, z), dtype=float))]
                for k in range(1, j + 1):
                    a = row[k - 1]
                    row.append(a + (a - rows[j - 1][k - 1]) / ((n / _STEPS[j - k]) ** 2 - 1.0))
                rows.append(row)
                if j >= _MIN_COLUMN:
                    e = np.abs(row[j] - row[j - 1]) / (atol + rtol * np.maximum(np.abs(row[j]),
                                                                                 np.abs(y)))
                    err = float(np.max(e)) if np.all(np.isfinite(e)) else math.inf
                    if err <= 1.0:
                        accepted = (row[j], err, j)
                        break
        steps += 1
        if steps > _MAX_STEPS:
            raise _StepFailure("too many steps")
        if accepted is None:
            h = 0.25 * hh
            if h <= 1e-12 * max(1.0, abs(t)):
                raise _StepFailure("step size underflow")
            continue
        y, err, j = accepted
        t = t1 if last else t + hh
        grow = 4.0 if err == 0.0 else min(4.0, max(0.25, 0.9 * err ** (-1.0 / (2 * j + 1))))
        h = hh * grow if j < len(_STEPS) - 2 else 0.7 * hh
    return y, h


def _pieces_extrapolated(bound: Callable[[PieceInverse], Callable], pieces: list[PieceInverse],
                         y0: list[float], grid: np.ndarray, rtol: float, atol: float,
                         lsoda: Callable[[PieceInverse, list[float], list[float]], np.ndarray]
                         ) -> np.ndarray:
    """States on ``grid`` integrated piece by piece with :func:`_extrapolate` (a piece it
    gives up on is integrated by ``lsoda(piece, y, times)``, which reports failures)."""
    out = np.full((grid.size, len(y0)), np.nan)
    out[0] = y0
    y = [float(v) for v in y0]
    gl = grid.tolist()
    lo = np.searchsorted(grid, [p.lo for p in pieces], side="right").tolist()
    hi = np.searchsorted(grid, [p.hi for p in pieces], side="right").tolist()
    lo[0], hi[-1] = 1, grid.size
    h = min(p.hi - p.lo for p in pieces)
    vector = len(y0) > 8 and grid.size == 2  # a system of many rods, ends only
    for p, a, b in zip(pieces, lo, hi, strict=True):
        targets = [min(v, p.hi) for v in gl[a:b]]
        try:
            if vector:
                end, h = _extrapolate_array(bound(p), p.lo, p.hi, np.asarray(y), rtol, atol,
                                            min(h, p.hi - p.lo))
                ys = [end.tolist()]
            else:
                ys, h = _extrapolate(bound(p), p.lo, p.hi, y, targets, rtol, atol,
                                     min(h, p.hi - p.lo))
        except _StepFailure:
            log.debug("extrapolation gave up on [%g, %g]: LSODA", p.lo, p.hi)
            times = [p.lo, *targets]
            if times[-1] < p.hi:
                times.append(p.hi)
            arr = lsoda(p, y, times)
            ys = arr[1:].tolist()
            h = min(p.hi - p.lo for p in pieces)
        if b > a:
            out[a:b] = ys[:b - a]
        y = list(ys[-1])
    return out


def odeint_pieces(make_rhs: Callable[[PieceInverse], Callable], pieces: list[PieceInverse],
                  y0: list[float], grid: np.ndarray, rtol: float, atol: float,
                  explain: Callable[[], str | None] | None = None, critical: bool = False,
                  extrapolate: bool = False, max_steps: int = MAX_STEPS) -> np.ndarray:
    """:func:`_odeint` on ``grid`` (increasing, from ``pieces[0].lo``), piece by piece.

    Each piece of the law is integrated by its own call (the integrator restarts at every
    break, so no step straddles a jump), from the state the previous piece reached; a law
    that is a single constant piece is one call, exactly as a homogeneous law. With
    ``critical`` (a field law) every piece, even a single one, is integrated with its end as
    LSODA's critical point, so the law is never evaluated beyond its interval.

    With ``extrapolate`` (a field law of several pieces, a right-hand side of a few plain
    floats) the pieces are integrated by Gragg-Bulirsch-Stoer extrapolation in pure Python
    (:func:`_extrapolate`, the same local error test ``atol + rtol |y|`` in every component,
    steps ending at every output point and break): LSODA's restart at each break, from order 1
    and a tiny step, costs more than the whole piece. A piece it gives up on (a step size
    underflow or more than 2000 steps: a stiff or runaway piece) is handed to LSODA, whose
    failure is reported as before. LSODA takes at most ``max_steps`` steps per output interval.
    """
    def bound(p: PieceInverse) -> Callable:
        rhs = make_rhs(p)
        if p.track is None:
            return rhs
        track = p.track

        def tracked(sp: float, y: np.ndarray) -> list[float]:
            track[0] = sp
            return rhs(sp, y)

        return tracked

    if len(pieces) == 1 and not critical:
        return _odeint(bound(pieces[0]), y0, grid, rtol, atol, explain, max_steps)

    def lsoda(p: PieceInverse, y: list[float], times: list[float]) -> np.ndarray:
        # tcrit: LSODA never steps past the piece's end (it would otherwise overshoot and
        # interpolate back, evaluating this piece's law beyond its interval)
        with warnings.catch_warnings():  # failures are reported below, as errors
            warnings.simplefilter("ignore", ODEintWarning)
            ys, info = odeint(bound(p), y, times, rtol=rtol, atol=atol, tfirst=True,
                              full_output=True, mxstep=max_steps, tcrit=[p.hi])
        if info["message"] != "Integration successful.":
            why = explain() if explain is not None else None
            raise ShootingError(
                f"the rod integration failed ({info['message'].strip()}) on s in "
                f"[{grid[-1] - p.hi:.6g}, {grid[-1] - p.lo:.6g}]: "
                + (why or "loosen rtol/atol or check that the law is finite on the loads' "
                   "moment range"))
        return ys

    if extrapolate:
        return _pieces_extrapolated(bound, pieces, y0, grid, rtol, atol, lsoda)
    out = np.full((grid.size, len(y0)), np.nan)
    out[0] = y0
    y = list(y0)
    # grid points within (lo, hi] of each piece (the first: [lo, hi] after the initial point;
    # the last: everything beyond lo), so that every point is filled exactly once
    lo = np.searchsorted(grid, [p.lo for p in pieces], side="right").tolist()
    hi = np.searchsorted(grid, [p.hi for p in pieces], side="right").tolist()
    lo[0], hi[-1] = 1, grid.size
    for p, a, b in zip(pieces, lo, hi, strict=True):
        times = [p.lo, *grid[a:b].tolist()]
        if times[-1] < p.hi:
            times.append(p.hi)
        ys = lsoda(p, y, times)
        out[a:b] = ys[1:1 + b - a]
        y = ys[-1].tolist()
    return out


def _flattening(law: Law, qmax: float, ratio: float = 1e-2) -> str | None:
    """Where the law's stiffness nearly vanishes on the moment range ``|q| <= qmax``, say so.

    A law that flattens (dQ/dkappa -> 0, e.g. a fit that saturates) has a curvature
    ``Q^{-1}(q)`` that runs away near that moment: the initial-value integration then
    stalls (LSODA's "excess work"). Returns None when the smallest stiffness on the range is
    above ``ratio`` times the stiffness at zero curvature.
    """
    with probing():
        try:
            q = np.linspace(-qmax, qmax, 1025)  # uniform in moment: where the loads reach
            k = np.asarray(law.curvature(q), dtype=float)
            klo, khi = float(k[0]), float(k[-1])
            stiff = np.asarray(law.stiffness(k), dtype=float)
            s0 = abs(float(np.asarray(law.stiffness(np.zeros(1)), dtype=float)[0]))
        except (ValueError, ArithmeticError):
            return None
    if not (np.all(np.isfinite(stiff)) and np.isfinite(s0) and s0 > 0):
        return None
    soft = np.flatnonzero(stiff <= ratio * s0)
    if soft.size == 0:
        return None
    i = int(soft[np.argmin(np.abs(k[soft]))])  # where the flattening starts
    qi = float(q[i])
    return (f"the law's stiffness nearly vanishes on the moment range the loads reach "
            f"(|q| <= {qmax:.3g}): dQ/dkappa = {stiff[i]:.3g} (below {ratio:g} of its "
            f"{s0:.3g} at zero curvature) from curvature {k[i]:.4g} (moment {qi:.4g}) on, "
            f"down to {float(stiff.min()):.3g}, so the curvature Q^-1(q) runs away there. "
            "Use method='collocation', a law whose stiffness stays positive on curvatures "
            f"[{klo:.3g}, {khi:.3g}] (e.g. a fit constrained to a positive stiffness or "
            "extended linearly beyond its data), or smaller loads")


def _compliances(law: Any, pieces: list[PieceInverse]) -> dict[int, float]:
    """``1 / EI`` of each piece (by id) whose section law is a :class:`LinearLaw` with a
    constant factor: the scan's system of all tip angles then takes its curvatures as one
    product instead of one call per angle (the same ``q / EI``)."""
    if not is_field_law(law):
        return {id(pieces[0]): 1.0 / float(law.EI)} if type(law) is LinearLaw else {}
    sections = list(reversed(law.pieces()))  # the fast pieces run from the tip
    if len(sections) != len(pieces):
        return {}
    return {id(p): 1.0 / (float(sec.law.EI) * float(sec.factor))
            for p, sec in zip(pieces, sections, strict=True)
            if type(sec.law) is LinearLaw and not callable(sec.factor)}


def _tip_components(tip_angle: float, fx: float, fy: float) -> tuple[float, float]:
    """Global force rotated by -tip_angle (the frame in which the tip angle is 0)."""
    c, s = math.cos(tip_angle), math.sin(tip_angle)
    return c * fx + s * fy, -s * fx + c * fy


def solve_planar(law: Law, length: float, force: np.ndarray, moment_z: float, *,
                 follower: bool = False, rtol: float = 1e-10, atol: float = 1e-12,
                 stations: int | np.ndarray = 101, scan: int = 24,
                 max_steps: int = MAX_STEPS) -> PlanarSolution:
    """Planar equilibrium under a tip force (Fx, Fy) and a tip moment Mz.

    Parameters
    ----------
    law : Law or field law
        Bending law about a2 (must be invertible: curvature(moment)); a field law
        (:mod:`rodlaw.rod.fields`, length L) is integrated interval by interval, the
        integrator restarted at each break.
    length : float
        Rod length L (> 0).
    force : ndarray of shape (3,)
        Tip force; only x and y are used (dead: global; follower: reference-frame
        components that rotate with the tip).
    moment_z : float
        Tip moment about z.
    follower : bool
        Loads rotate with the tip section.
    rtol, atol : float
        Integrator tolerances (LSODA); the inverse table is built to ``atol``
        relative to the curvature scale.
    stations : int or ndarray
        Number of equally spaced output stations, or the arc lengths themselves.
    scan : int
        Tip angles sampled in (-pi, pi] to bracket the shooting roots (dead loads).
    max_steps : int, default :data:`MAX_STEPS`
        Step budget of the integrator (LSODA's steps per output interval). A shape that
        winds many turns needs many; a law whose curvature runs away on the loads' moment
        range exhausts any budget (a :class:`ShootingError` that says so), so a smaller one
        fails sooner.

    Raises
    ------
    NotInvertibleError
        The law is not monotone (use the collocation formulation).
    ShootingError
        No tip angle satisfies the clamp, or the integration failed.
    """
    field = is_field_law(law)
    check_invertible(law)  # refuses a non-invertible law up front
    L = float(length)
    if field and not abs(float(law.length) - L) <= 1e-12 * L:
        raise ValueError(f"law: the field law's length {law.length!r} differs from the rod's "
                         f"length {L!r}; build the law on [0, {L:g}]")
    fx, fy, mz = float(force[0]), float(force[1]), float(moment_z)
    check_scales(L, zero_stiffness(law, "law"), vector3((fx, fy, 0.0), "force"),
                 vector3((0.0, 0.0, mz), "moment_z"))
    qmax = 1.05 * (abs(mz) + math.hypot(fx, fy) * L) + 1e-12
    kscale = curvature_scale(law, qmax)
    fast = field_inverse(law, L, qmax, max(atol, rtol * kscale))
    pieces, table_err = fast.pieces, fast.error
    compliance = _compliances(law, pieces)
    count = [0]

    def explain() -> str | None:
        return _field_flattening(law, qmax)

    def shoot_rhs(gx: float, gy: float) -> Callable[[PieceInverse], Callable]:
        def make(p: PieceInverse) -> Callable:
            inv = p.kappa_d

            def rhs(_sp: float, y: np.ndarray) -> list[float]:
                th = y[1]
                u, du = inv(y[0])
                c, s = math.cos(th), math.sin(th)
                return [-s * gx + c * gy, -u, -(c * gx + s * gy) * y[3], -du * y[2]]

            return rhs

        return make

    def shoot(t: float, grid: np.ndarray, tol: float) -> np.ndarray:
        """Integrate (q, theta, dq/dtL, dtheta/dtL) from the tip with tip angle t."""
        count[0] += 1
        # In the frame where the tip angle is zero the global force is rotated by -t.
        gx, gy = (fx, fy) if follower else _tip_components(t, fx, fy)
        y = odeint_pieces(shoot_rhs(gx, gy), pieces, [mz, 0.0, 0.0, 1.0], grid,
                          tol, tol * 1e-2, explain, field, extrapolate=field,
                          max_steps=max_steps)
        y[:, 1] += t  # the tip-angle-zero frame back to the global one
        return y

    ends = np.array([0.0, L])
    others: list[float] = []
    stable: bool | None = None
    if follower:
        tip, residual, slope, reach = 0.0, 0.0, 1.0, L
    else:
        def g(t: float, tol: float = rtol) -> tuple[float, float]:
            y = shoot(t, ends, tol)[-1]
            return float(y[1]), float(y[3])  # clamp angle and its derivative

        def scan_rhs(gx: float, gy: float) -> Callable[[PieceInverse], Callable]:
            def make(p: PieceInverse) -> Callable:
                inv = p.kappa_d

                def rhs(_sp: float, y: np.ndarray) -> list[float]:
                    c, s = math.cos(y[1]), math.sin(y[1])
                    return [-s * gx + c * gy, -inv(y[0])[0]]

                return rhs

            return make

        def clamp_angle(t: float) -> float:
            gx, gy = _tip_components(t, fx, fy)
            y = odeint_pieces(scan_rhs(gx, gy), pieces, [mz, 0.0], ends, 1e-6, 1e-8, explain,
                              max_steps=max_steps)
            return float(y[-1, 1]) + t

        def clamp_angles(ts: np.ndarray) -> np.ndarray:
            """Clamp angles of the tip angles ``ts``, all at once: one integration (per
            interval of a field law) of the system of all tip angles. Only their signs are
            used (to bracket the roots, which are then refined one by one at ``rtol``). A
            homogeneous law's system gets at most ``_SCAN_STEPS`` steps (a runaway angle
            would make every angle pay for its ``max_steps``): beyond, the angles are
            integrated one by one, as the system's failure is reported then."""
            c0, s0 = np.cos(ts), np.sin(ts)
            gx, gy = c0 * fx + s0 * fy, -s0 * fx + c0 * fy
            k = ts.size

            def make(p: PieceInverse) -> Callable:
                kap = p.kappa
                c = compliance.get(id(p))

                def rhs(_sp: float, y: np.ndarray) -> np.ndarray:
                    th = y[k:]
                    u = (y[:k] * c if c is not None
                         else np.array([kap(v) for v in y[:k].tolist()]))
                    return np.concatenate([-np.sin(th) * gx + np.cos(th) * gy, -u])

                return rhs

            y0 = [mz] * k + [0.0] * k
            if not field:
                with warnings.catch_warnings():  # a failure falls back to one by one
                    warnings.simplefilter("ignore", ODEintWarning)
                    ys, info = odeint(make(pieces[0]), y0, ends, rtol=1e-6, atol=1e-8,
                                      tfirst=True, full_output=True, mxstep=_SCAN_STEPS)
                if info["message"] == "Integration successful.":
                    return ys[-1, k:] + ts
                return np.array([clamp_angle(t) for t in ts])
            y = odeint_pieces(make, pieces, y0, ends, 1e-6, 1e-8, explain, True,
                              extrapolate=True, max_steps=max_steps)
            return y[-1, k:] + ts

        # scan the tip angles; where it finds no stable root (two close roots between samples
        # cancel their sign changes), scan again at doubled density, up to 8x
        fine = np.linspace(0.0, L, 201)
        stab: dict[float, bool] = {}
        reaches: dict[float, float] = {}  # int |d theta(s) / d tip angle| ds of each root
        n_scan = scan
        grid = np.linspace(-math.pi, math.pi, n_scan + 1)
        vals = clamp_angles(grid)
        count[0] += grid.size
        while True:
            found = sorted(stab)
            for i in range(n_scan):
                a, b, ga, gb = grid[i], grid[i + 1], vals[i], vals[i + 1]
                if any(a <= r <= b for r in found):
                    continue
                if ga == 0:
                    root = float(a)
                elif ga * gb < 0:
                    root = _refine(g, float(a), float(b), rtol)
                else:
                    continue
                v = shoot(root, fine, rtol)[:, 3]
                stab[root] = bool(np.all(v[1:] > 0))
                reaches[root] = float(np.sum(0.5 * (np.abs(v[1:]) + np.abs(v[:-1]))
                                             * np.diff(fine)))
            if any(stab.values()) or n_scan >= 8 * scan:
                break
            log.debug("shooting: no stable tip angle among %d scanned: scanning %d",
                      n_scan, 2 * n_scan)
            mid = 0.5 * (grid[:-1] + grid[1:])
            new = clamp_angles(mid)
            count[0] += mid.size
            grid = np.insert(grid, np.arange(1, grid.size), mid)
            vals = np.insert(vals, np.arange(1, vals.size), new)
            n_scan *= 2
        roots = sorted(stab)
        if not roots:
            why = explain()
            raise ShootingError(
                "shooting found no tip angle in (-pi, pi] that satisfies the clamp (scanned "
                f"{n_scan + 1} tip angles); the load may wind the rod more than half a turn: "
                "use the collocation formulation (method='collocation'; rodlaw rod --method "
                "collocation)" + (f". Likely cause: {why}" if why else ""))
        pick = [r for r in roots if stab[r]] or roots
        tip = min(pick, key=abs)
        stable = stab[tip]
        others = [r for r in roots if r != tip]
        if others:
            warnings.warn(
                f"several tip angles satisfy the clamp: returned {tip:.6g} rad"
                f"{' (stable)' if stable else ' (NO stable one found)'}, others "
                f"{[round(r, 6) for r in others]}", RodWarning, stacklevel=2)
        residual, slope = g(tip)
        residual, reach = abs(residual), reaches[tip]
    # Final pass: (q, theta, x, y) in the tip-angle-zero frame, at the stations and the clamp.
    gx, gy = (fx, fy) if follower else _tip_components(tip, fx, fy)

    def make_rhs(p: PieceInverse) -> Callable:
        inv = p.kappa_d

        def rhs(_sp: float, y: np.ndarray) -> list[float]:
            th = y[1]
            u = inv(y[0])[0]
            c, s = math.cos(th), math.sin(th)
            return [-s * gx + c * gy, -u, -c, -s]

        return rhs

    def final(sp: np.ndarray, rt: float = rtol, at: float = atol) -> np.ndarray:
        """States (4, m) at s' values ``sp`` (any order), integrated from the tip."""
        order = np.argsort(sp)
        grid = np.concatenate([[0.0], sp[order]])
        y = odeint_pieces(make_rhs, pieces, [mz, 0.0, 0.0, 0.0], grid, rt, at, explain,
                          field, extrapolate=field, max_steps=max_steps)[1:]
        out = np.empty((4, sp.size))
        out[:, order] = y.T
        return out

    s = (np.linspace(0.0, L, stations) if isinstance(stations, int | np.integer)
         else np.asarray(stations, dtype=float))
    sp_all = np.concatenate([L - s, [L]])
    ys = final(sp_all)
    # integration error: the same pass at 10x looser tolerances (cheap; its difference from
    # this pass bounds this pass's error when the error grows with the tolerance)
    loose = final(sp_all, min(10.0 * rtol, 1e-2), 10.0 * atol)
    count[0] += 2
    integration = float(np.max(np.hypot(loose[2] - ys[2], loose[3] - ys[3])))
    y, clamp = ys[:, :-1], ys[:, -1]
    theta_clamp = float(clamp[1]) + tip  # global clamp angle: 0 for dead loads up to residual
    # The clamp angle's error (its integration error, the difference of the two passes; the
    # clamp residual, and for dead loads the final pass's own clamp angle, whose steps differ
    # from the shooting's) shifts the root by that angle over the slope of the clamp angle in
    # the tip angle, which turns the rod at s by the variation dtheta(s)/dtip times that shift:
    # the positions move by up to the shift times int |dtheta/dtip| ds (dead loads). For
    # follower loads it turns the rigid rotation that puts the clamp at rest: up to L times.
    angle = (abs(float(loose[1, -1] - ys[1, -1]))
             + max(residual, 0.0 if follower else abs(theta_clamp)))
    turn = angle * reach / abs(slope) if slope != 0 else math.inf
    # rotate the tip-angle-zero frame by `tip`, then (follower) by -theta_clamp so that the
    # clamp tangent is +x; translate so that the clamp is at the origin
    rot = tip - (theta_clamp if follower else 0.0)
    shift = (-rot, float(clamp[2]), float(clamp[3]))
    q = y[0]
    theta = y[1] + rot
    return PlanarSolution(
        s=s, positions=_place(y, shift), theta=theta,
        curvature=np.asarray(law.curvature(q, s) if field else law.curvature(q), dtype=float),
        moment=q, tip_angle=float(rot),
        other_tip_angles=others,
        error_estimate=float(turn + table_err * L * L + max(rtol * L, integration)),
        stable=stable,
        integrations=count[0], _at=lambda sv: _place(final(L - sv), shift))


def _refine(g: Callable[[float], tuple[float, float]], a: float, b: float, tol: float
            ) -> float:
    """Root of g in [a, b] (g(a) g(b) < 0): Newton steps from the variational derivative,
    kept inside the shrinking bracket (bisection when a step leaves it); stops after the
    Newton step from a point where ``|g| <= tol``."""
    ga = g(a)[0]
    x = 0.5 * (a + b)
    for _ in range(60):
        gx, dg = g(x)
        if gx == 0:
            return x
        if (gx < 0) == (ga < 0):
            a, ga = x, gx
        else:
            b = x
        step = gx / dg if dg != 0 else math.inf
        nx = x - step
        if not (min(a, b) < nx < max(a, b)):
            nx = 0.5 * (a + b)
        elif abs(gx) <= tol:
            return nx
        if abs(nx - x) <= 1e-14 * max(1.0, abs(x)) or abs(b - a) <= 1e-15:
            return nx
        x = nx
    return x
