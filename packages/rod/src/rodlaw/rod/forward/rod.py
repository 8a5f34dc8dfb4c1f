"""The rod: length and one constitutive law per principal axis; the forward solve front door."""

from __future__ import annotations

import logging
import math
import warnings
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from .._checks import SCALE_RANGE, check_scales, vector3
from ..fields import is_field_law
from ..laws import Law, LinearLaw, NotInvertibleError, TabulatedLaw, check_law
from .collocation import CollocationError, MomentLimitError, solve_collocation
from .elastica import elastica_shape, elastica_tip
from .planar import (
    MAX_STEPS,
    PlanarSolution,
    ShootingError,
    check_invertible,
    solve_planar,
    zero_stiffness,
)

__all__ = ["Rod", "RodSolution", "planar_model", "solve_forward"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Rod:
    """A straight, naturally unstressed Kirchhoff rod clamped at the origin with tangent +x.

    Parameters
    ----------
    length : float
        Length L, in [1e-100, 1e100].
    bending : (Law, Law)
        Laws about a1 (+y at rest) and a2 (+z at rest).
    torsion : Law
        Law about a3 (the tangent).

    Each law may be homogeneous or a field law psi(kappa, s) (:mod:`rodlaw.rod.fields`)
    whose ``length`` must equal ``length`` (to 1e-12 relative).
    """

    length: float
    bending: tuple[Law, Law] = field(default=(LinearLaw(1.0), LinearLaw(1.0)))
    torsion: Law = field(default=LinearLaw(1.0))

    def __post_init__(self) -> None:
        lo, hi = SCALE_RANGE
        if not (np.isfinite(self.length) and lo <= self.length <= hi):
            raise ValueError(f"length must be a finite number in [{lo:g}, {hi:g}], got "
                             f"{self.length!r}")
        if len(self.bending) != 2:
            raise ValueError("bending must be two laws: (about a1, about a2)")
        check_law(self.bending[0], "bending[0] (about a1)", self.length)
        check_law(self.bending[1], "bending[1] (about a2)", self.length)
        check_law(self.torsion, "torsion (about a3)", self.length)


@dataclass
class RodSolution:
    """A forward solution of the rod under a tip wrench.

    Attributes
    ----------
    s : ndarray of shape (n,)
        Arc length of the stations from the clamp (length units).
    positions : ndarray of shape (n, 3)
        Centerline (global, clamp at the origin).
    frames : ndarray of shape (n, 3, 3)
        Section frames: columns a1, a2, a3 (global components).
    tip_position : ndarray of shape (3,)
    tip_rotation : ndarray of shape (3, 3)
        The tip frame (``frames[-1]``).
    moment, curvature : ndarray of shape (n, 3)
        Body components on (a1, a2, a3) (force x length; 1/length).
    model : str
        ``"planar-xy"`` (bending about a2), ``"planar-xz"`` (about a1) or ``"3d"``.
    method : str
        ``"elastica"`` (closed form), ``"shooting"`` or ``"collocation"``.
    error_estimate : float
        The solver's own error estimate of the positions (length units).
    stable : bool or None
        Stability of the returned equilibrium where the solver decides it
        (planar and 3-D dead loads without a 3-D tip moment); None: not assessed.
    converged : bool
        True: a returned solution is a converged equilibrium whose numbers are all
        finite (a solve that finds none raises RuntimeError instead).
    planar : PlanarSolution or None
        The planar solution (planar models), in its own plane's coordinates.
    detail : SpatialSolution or None
        The 3-D solution (3-D model).
    """

    s: np.ndarray
    positions: np.ndarray
    frames: np.ndarray
    tip_position: np.ndarray
    tip_rotation: np.ndarray
    moment: np.ndarray
    curvature: np.ndarray
    model: str
    method: str
    error_estimate: float
    stable: bool | None = None
    planar: PlanarSolution | None = None
    detail: Any = None
    converged: bool = True


class _Reflected:
    """The planar law of the x-z plane: ``Q~(k) = -Q1(-k)`` (bending about a1, kappa1 = -theta')."""

    def __init__(self, law: Law) -> None:
        self.law = law

    def moment(self, kappa: Any) -> Any:
        return -np.asarray(self.law.moment(-np.asarray(kappa, dtype=float)))

    def stiffness(self, kappa: Any) -> Any:
        return np.asarray(self.law.stiffness(-np.asarray(kappa, dtype=float)))

    def curvature(self, moment: Any) -> Any:
        return -np.asarray(self.law.curvature(-np.asarray(moment, dtype=float)))


def _reflect_section(law: Law) -> Law:
    """A section law of a field law reflected as :class:`_Reflected` does (fast paths kept: a
    linear law is its own reflection; a table's reflection is the reflected table)."""
    if type(law) is LinearLaw:
        return law
    if type(law) is TabulatedLaw:
        return TabulatedLaw(-law.kappa_table[::-1], -law.moment_table[::-1])
    return _Reflected(law)


def _reflected(law: Any) -> Any:
    """The planar law of the x-z plane of ``law`` (homogeneous or field law)."""
    if is_field_law(law):
        return law.map_sections(_reflect_section)
    return _Reflected(law)


METHODS = ("auto", "elastica", "shooting", "collocation")

#: The closed form's error estimate over L: measured at most 1.1e-13 against collocation at
#: tol 1e-14 (alpha from 1e-2 to 100, 15 force directions; the error grows towards alpha =
#: 100, where the elliptic modulus nears 1); below alpha = 1e-2 the series is exact to
#: round-off.
_ELASTICA_ERROR = 1e-12


def planar_model(force: np.ndarray, moment: np.ndarray) -> str:
    """The smallest model the tip wrench needs: ``"planar-xy"``, ``"planar-xz"`` or ``"3d"``."""
    if force[2] == 0 and moment[0] == 0 and moment[1] == 0:
        return "planar-xy"
    if force[1] == 0 and moment[0] == 0 and moment[2] == 0:
        return "planar-xz"
    return "3d"


def _stations(stations: Any, length: float) -> np.ndarray:
    if isinstance(stations, int | np.integer) and not isinstance(stations, bool):
        if stations < 2:
            raise ValueError(f"stations must be >= 2, got {stations}")
        return np.linspace(0.0, length, int(stations))
    s = np.asarray(stations, dtype=float)
    if s.ndim != 1 or s.size < 2 or not np.all(np.isfinite(s)):
        raise ValueError("stations must be an int >= 2 or a 1-D array of >= 2 finite arc lengths")
    if np.any(np.diff(s) <= 0) or s[0] < 0 or s[-1] > length:
        raise ValueError(f"station arc lengths must be strictly increasing within [0, {length:g}]")
    return s


def _planar_elastica(law: Law, length: float, f2: np.ndarray, s: np.ndarray
                     ) -> PlanarSolution | None:
    """The closed form where it applies (linear law, dead force, no moment), else None."""
    try:
        x, y, theta = elastica_shape(length, float(law.EI), (float(f2[0]), float(f2[1])), s)
        tip = elastica_tip(length, float(law.EI), (float(f2[0]), float(f2[1])))
    except ValueError:
        return None
    pos = np.stack([x, y, np.zeros_like(x)], axis=1)
    pos[s == 0] = 0.0  # the clamp exactly (the closed form leaves roundoff there)
    theta = np.where(s == 0, 0.0, theta)
    tx, ty = tip["tip"]
    q = (tx - x) * f2[1] - (ty - y) * f2[0]
    return PlanarSolution(s=s, positions=pos, theta=theta, curvature=q / law.EI, moment=q,
                          tip_angle=float(tip["tip_angle"]),
                          error_estimate=_ELASTICA_ERROR * length,
                          stable=True, method="elastica",
                          _at=lambda sv: np.stack([*elastica_shape(
                              length, float(law.EI), (float(f2[0]), float(f2[1])), sv)[:2],
                              np.zeros(np.size(sv))], axis=1))


def solve_forward(rod: Rod, force: Any = (0, 0, 0), moment: Any = (0, 0, 0),
                  follower: bool = False, *, method: str = "auto", rtol: float = 1e-10,
                  atol: float = 1e-12, stations: int | np.ndarray = 101,
                  max_nodes: int = 512, max_steps: int = MAX_STEPS) -> RodSolution:
    """Shape of the clamped rod under a tip wrench, with the smallest model the loads need.

    Loads in the x-y plane (Fz = Mx = My = 0) use the planar model about a2,
    loads in the x-z plane (Fy = Mx = Mz = 0) the planar model about a1,
    anything else the 3-D model. ``result.model`` and ``result.method`` say
    which was used.

    Parameters
    ----------
    rod : Rod
    force, moment : array_like of shape (3,)
        Tip force and moment: global components for dead loads; for follower
        loads the components at rest, rotating with the tip section.
    follower : bool
        Loads rotate with the tip section (no shooting needed).
    method : {"auto", "elastica", "shooting", "collocation"}
        ``"auto"``: the closed-form elastica for a linear law under a dead
        planar force without moment (unless it compresses the rod past the
        first buckling load, where several equilibria exist), else shooting;
        collocation for a planar law that is not invertible. ``"collocation"`` is planar only;
        ``"elastica"`` raises where the closed form does not apply. A field law (varying
        along s, :mod:`rodlaw.rod.fields`) is never solved by the closed form (it is for a
        homogeneous linear law only): shooting interval by interval, or collocation with
        element boundaries at its breaks.
    rtol, atol : float
        Integrator tolerances (collocation: Chebyshev tail ``0.1 * rtol``). A rod
        of length outside [1, 1024] or stiffness at zero curvature outside
        [2^-10, 2^10] is solved in units of powers of two near L and EI (exactly
        scaled, then scaled back); ``atol`` then applies in those units.
    stations : int or ndarray
        Number of equally spaced stations, or their arc lengths (strictly
        increasing in [0, L]).
    max_nodes : int
        Node budget of the collocation formulation: the largest number of
        Chebyshev intervals (>= 8; cost grows as its cube). A shape that winds
        many turns needs many intervals.
    max_steps : int, default 20000
        Step budget of the planar shooting's integrator (LSODA's steps per output interval,
        >= 100; :data:`rodlaw.rod.forward.planar.MAX_STEPS`). A shape that winds many turns
        needs many; a law whose curvature runs away on the loads' moment range exhausts any
        budget, so a smaller one fails sooner (the 3-D shooting has its own budget).

    Returns
    -------
    RodSolution
        Every number in it is finite; ``converged`` is True and ``stable`` says
        whether the equilibrium is stable (None: not assessed).

    Raises
    ------
    ValueError
        Bad input, named with its valid range, before any work: also a length
        or stiffness outside [1e-100, 1e100] or a load whose dimensionless size
        (``|F| L^2 / EI``, ``|M| L / EI``) exceeds 1e12.
    RuntimeError
        No equilibrium found (:class:`~rodlaw.rod.forward.planar.ShootingError`,
        :class:`~rodlaw.rod.forward.collocation.CollocationError`, or the 3-D shooting's
        RuntimeError); the message says what to change. A planar load that asks more moment
        than the law can carry (past its first maximum: a kink) raises
        :class:`~rodlaw.rod.forward.collocation.MomentLimitError` (a CollocationError with
        ``limit_moment``, ``demanded_moment``, ``load_factor`` and ``s``).
    """
    f = vector3(force, "force")
    m = vector3(moment, "moment")
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    for name, v in (("rtol", rtol), ("atol", atol)):
        if not (np.isfinite(v) and 0 < v < 1):
            raise ValueError(f"{name} must be in (0, 1), got {v!r}")
    if not (isinstance(max_nodes, int | np.integer) and not isinstance(max_nodes, bool)
            and max_nodes >= 8):
        raise ValueError(f"max_nodes must be an int >= 8, got {max_nodes!r}")
    if not (isinstance(max_steps, int | np.integer) and not isinstance(max_steps, bool)
            and max_steps >= 100):
        raise ValueError(f"max_steps must be an int >= 100, got {max_steps!r}")
    L = float(rod.length)
    zero = _zero_stiffness(rod)
    check_scales(L, zero, f, m)
    s = _stations(stations, L)
    e0 = max((k for k in zero.values() if k > 0), default=1.0)
    (llo, lhi), (elo, ehi) = _NATIVE_LENGTH, _NATIVE_STIFFNESS
    if not (llo <= L <= lhi and elo <= e0 <= ehi):
        # the solvers' safeguards assume moderate scales: solve in units of powers of two
        # near L and EI (an exact scaling), then scale back
        lref, eref = 2.0 ** math.floor(math.log2(L)), 2.0 ** round(math.log2(e0))
        unit = Rod(L / lref, bending=(_scaled_law(rod.bending[0], lref, eref),
                                      _scaled_law(rod.bending[1], lref, eref)),
                   torsion=_scaled_law(rod.torsion, lref, eref))
        try:
            sol = _forward(unit, f * (lref * lref / eref), m * (lref / eref), follower, method,
                           rtol, atol, s / lref, max_nodes, int(max_steps))
        except MomentLimitError as exc:  # its numbers in the rod's own units
            raise exc.rescaled(lref, eref / lref) from exc
        return _unscaled(sol, lref, eref)
    return _forward(rod, f, m, follower, method, rtol, atol, s, max_nodes, int(max_steps))


def _forward(rod: Rod, f: np.ndarray, m: np.ndarray, follower: bool, method: str, rtol: float,
             atol: float, s: np.ndarray, max_nodes: int, max_steps: int = MAX_STEPS
             ) -> RodSolution:
    """:func:`solve_forward` on checked inputs, in the rod's units."""
    L = float(rod.length)
    auto = method == "auto"
    model = planar_model(f, m)
    if model == "3d":
        if method in ("elastica", "collocation"):
            raise ValueError(f"method={method!r} is planar only; these loads need the 3-D model "
                             "(method='shooting' or 'auto')")
        return _finite(_solve_3d(rod, f, m, follower, rtol, atol, s))
    if model == "planar-xy":
        law, f2, mp = rod.bending[1], np.array([f[0], f[1]]), float(m[2])
    else:  # x-z plane: planar coordinates (x, z), out-of-plane axis x cross z = -y
        law, f2, mp = _reflected(rod.bending[0]), np.array([f[0], f[2]]), -float(m[1])
    sol = None
    base = rod.bending[1 if model == "planar-xy" else 0]
    closed = isinstance(base, LinearLaw) and not follower and mp == 0.0
    # the closed form gives the fundamental branch; under compression past the first buckling
    # load other equilibria exist, and the shooting finds and reports them all
    unique = f2[0] >= 0 or math.hypot(*f2) < math.pi**2 * base.EI / (4 * L**2) if closed else False
    if (method == "auto" and closed and unique) or (method == "elastica" and closed):
        sol = _planar_elastica(base, L, f2, s)
    if sol is None and method == "elastica":
        raise ValueError("method='elastica' (the closed form) needs a linear law and a dead "
                         "tip force without tip moment, in a principal plane, on the "
                         "fundamental branch (alpha = |F| L^2 / EI <= 100); for other loads "
                         "use method='auto' or method='shooting'")
    if sol is None and method == "auto":
        try:
            check_invertible(law)
        except NotInvertibleError:
            log.info("the bending law is not invertible: using the collocation formulation")
            method = "collocation"
        else:
            method = "shooting"
    if sol is None and method == "collocation":
        sol = solve_collocation(law, L, f2, mp, follower=follower, tol=0.1 * rtol,
                                nodes=min(32, max_nodes), max_nodes=max_nodes, stations=s)
    elif sol is None and not auto:
        sol = solve_planar(law, L, np.array([f2[0], f2[1], 0.0]), mp, follower=follower,
                           rtol=rtol, atol=atol, stations=s, max_steps=max_steps)
    elif sol is None:
        sol = _auto_planar(law, L, f2, mp, follower, rtol, atol, s, max_nodes, max_steps)
    return _finite(_embed(sol, model))


def _auto_planar(law: Law, L: float, f2: np.ndarray, mp: float, follower: bool, rtol: float,
                 atol: float, s: np.ndarray, max_nodes: int, max_steps: int = MAX_STEPS
                 ) -> PlanarSolution:
    """Shooting, and the collocation formulation where the shooting fails or finds no stable
    root (a rod that winds more than half a turn, a law whose inverse runs away or does not
    exist for the moments the load demands, a large dead force whose stable root the scan of
    tip angles misses); the warnings of the
    formulation whose answer is returned are re-issued."""
    def collocation() -> tuple[PlanarSolution, list[warnings.WarningMessage]]:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            out = solve_collocation(law, L, f2, mp, follower=follower, tol=0.1 * rtol,
                                    nodes=min(32, max_nodes), max_nodes=max_nodes, stations=s)
        return out, caught

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            sol = solve_planar(law, L, np.array([f2[0], f2[1], 0.0]), mp, follower=follower,
                               rtol=rtol, atol=atol, stations=s, max_steps=max_steps)
        except (ShootingError, NotInvertibleError) as exc:  # the latter: the moments the
            failure: Exception | None = exc               # load demands pass the law's peak
        else:
            failure = None
    if failure is not None:
        log.info("shooting failed (%s): trying the collocation formulation", failure)
        try:
            sol, caught = collocation()
        except MomentLimitError:  # the law's limit: the typed error as it is
            raise
        except CollocationError as exc:
            raise CollocationError(f"no equilibrium found: shooting failed ({failure}), and so "
                                   f"did the collocation formulation ({exc})") from exc
    elif sol.stable is False:
        log.info("shooting found no stable equilibrium: trying the collocation formulation")
        try:
            other, other_caught = collocation()
        except CollocationError as exc:
            log.info("collocation failed too (%s): the shooting's root is returned", exc)
        else:
            if other.stable:
                sol, caught = other, other_caught
    for w in caught:
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return sol


#: Lengths and stiffnesses at zero curvature the solvers take as they are (their absolute
#: safeguards and tolerances assume moderate scales); outside, solve_forward solves the
#: exactly scaled problem (units: powers of two near L and EI) and scales the result back.
_NATIVE_LENGTH = (1.0, 2.0**10)
_NATIVE_STIFFNESS = (2.0**-10, 2.0**10)


class _ScaledLaw:
    """``law`` in units ``lref`` (length) and ``eref`` (stiffness): ``kappa~ = kappa lref``,
    ``Q~ = Q lref / eref``."""

    def __init__(self, law: Law, lref: float, eref: float) -> None:
        self.law, self.lref, self.eref = law, lref, eref
        if hasattr(law, "breakpoints"):
            self.breakpoints = tuple(float(b) * lref for b in law.breakpoints)

    def moment(self, kappa: Any) -> Any:
        k = np.asarray(kappa, dtype=float) / self.lref
        return np.asarray(self.law.moment(k), dtype=float) * (self.lref / self.eref)

    def stiffness(self, kappa: Any) -> Any:
        k = np.asarray(kappa, dtype=float) / self.lref
        return np.asarray(self.law.stiffness(k), dtype=float) / self.eref

    def curvature(self, moment: Any) -> Any:
        q = np.asarray(moment, dtype=float) * (self.eref / self.lref)
        return np.asarray(self.law.curvature(q), dtype=float) * self.lref


def _scaled_law(law: Law, lref: float, eref: float) -> Law:
    """``law`` in units of ``lref`` and ``eref`` (the fast paths of the solvers kept)."""
    if is_field_law(law):  # each section law scaled, arc lengths in units of lref
        return law.map_sections(  # type: ignore[attr-defined]
            lambda section: _scaled_law(section, lref, eref), lref)
    if type(law) is LinearLaw:
        return LinearLaw(law.EI / eref)
    if type(law) is TabulatedLaw:
        return TabulatedLaw(law.kappa_table * lref, law.moment_table * (lref / eref))
    return _ScaledLaw(law, lref, eref)


def _unscaled(sol: RodSolution, lref: float, eref: float) -> RodSolution:
    """A solution of the scaled problem in the rod's own units."""
    mscale = eref / lref
    planar, detail = sol.planar, sol.detail
    if planar is not None:
        at = planar._at
        planar = replace(planar, s=planar.s * lref, positions=planar.positions * lref,
                         curvature=planar.curvature / lref, moment=planar.moment * mscale,
                         error_estimate=planar.error_estimate * lref,
                         _at=lambda sv: at(np.asarray(sv, dtype=float) / lref) * lref)
    if detail is not None:
        sample = detail._sampler

        def sampler(sv: np.ndarray) -> dict[str, np.ndarray]:
            out = dict(sample(np.asarray(sv, dtype=float) / lref))
            out.update(s=out["s"] * lref, positions=out["positions"] * lref,
                       moment=out["moment"] * mscale, curvature=out["curvature"] / lref)
            return out

        detail = replace(detail, s=detail.s * lref, positions=detail.positions * lref,
                         moment=detail.moment * mscale, curvature=detail.curvature / lref,
                         tip_position=detail.tip_position * lref,
                         tip_force=detail.tip_force * (eref / lref**2),
                         tip_moment=detail.tip_moment * mscale,
                         error_estimate=detail.error_estimate * lref, _sampler=sampler,
                         _length=detail._length * lref)
    return replace(sol, s=sol.s * lref, positions=sol.positions * lref,
                   tip_position=sol.tip_position * lref, moment=sol.moment * mscale,
                   curvature=sol.curvature / lref, error_estimate=sol.error_estimate * lref,
                   planar=planar, detail=detail)


def _zero_stiffness(rod: Rod) -> dict[str, float]:
    """Each law's stiffness at zero curvature, by the name :class:`Rod` gives it."""
    out = {}
    for name, law in (("bending[0] (about a1)", rod.bending[0]),
                      ("bending[1] (about a2)", rod.bending[1]),
                      ("torsion (about a3)", rod.torsion)):
        out.update(zero_stiffness(law, name))  # a field law: its smallest and largest over s
    return out


def _finite(sol: RodSolution) -> RodSolution:
    """``sol`` if every number in it is finite; RuntimeError saying where otherwise."""
    bad = [name for name in ("s", "positions", "frames", "tip_position", "tip_rotation",
                             "moment", "curvature", "error_estimate")
           if not np.all(np.isfinite(np.asarray(getattr(sol, name), dtype=float)))]
    if bad:
        raise RuntimeError(
            f"the {sol.method} solve returned non-finite numbers ({', '.join(bad)}): no "
            "trustworthy equilibrium was found; reduce the load, or try another method")
    return sol


def _embed(sol: PlanarSolution, model: str) -> RodSolution:
    """A planar solution placed in 3-D with frames and body components."""
    n = sol.s.size
    c, sn = np.cos(sol.theta), np.sin(sol.theta)
    frames = np.zeros((n, 3, 3))
    pos = np.zeros((n, 3))
    mom = np.zeros((n, 3))
    kap = np.zeros((n, 3))
    if model == "planar-xy":
        pos[:, :2] = sol.positions[:, :2]
        frames[:, 0, 0], frames[:, 1, 0] = -sn, c  # a1
        frames[:, 2, 1] = 1.0  # a2 = z
        frames[:, 0, 2], frames[:, 1, 2] = c, sn  # a3
        mom[:, 1], kap[:, 1] = sol.moment, sol.curvature
    else:  # planar (x, y') = global (x, z); a1 = +y, a2 = a3 x a1, kappa1 = -theta', q1 = -q
        pos[:, 0], pos[:, 2] = sol.positions[:, 0], sol.positions[:, 1]
        frames[:, 1, 0] = 1.0
        frames[:, 0, 1], frames[:, 2, 1] = -sn, c
        frames[:, 0, 2], frames[:, 2, 2] = c, sn
        mom[:, 0], kap[:, 0] = -sol.moment, -sol.curvature
    return RodSolution(s=sol.s, positions=pos, frames=frames, tip_position=pos[-1].copy(),
                       tip_rotation=frames[-1].copy(), moment=mom, curvature=kap, model=model,
                       method=sol.method, error_estimate=sol.error_estimate, stable=sol.stable,
                       planar=sol)


def _solve_3d(rod: Rod, f: np.ndarray, m: np.ndarray, follower: bool, rtol: float,
              atol: float, s: np.ndarray) -> RodSolution:
    from .spatial import solve_spatial

    laws = (rod.bending[0], rod.bending[1], rod.torsion)
    sol = solve_spatial(laws, rod.length, f, m, follower=follower, rtol=rtol, atol=atol,
                        stations=s)
    return RodSolution(s=sol.s, positions=sol.positions, frames=sol.frames,
                       tip_position=sol.positions[-1].copy(), tip_rotation=sol.frames[-1].copy(),
                       moment=sol.moment, curvature=sol.curvature, model="3d", method="shooting",
                       error_estimate=float(sol.error_estimate), stable=sol.stable, detail=sol)
