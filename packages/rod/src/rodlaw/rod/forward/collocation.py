"""The planar rod by Chebyshev collocation: the second, independent formulation.

The boundary-value problem in the tangent angle theta(s), s in [0, L], uses
the law's moment and stiffness only (never its inverse), so it also solves
laws whose moment is not monotone in curvature::

    d/ds Q(theta') + Fy cos(theta) - Fx sin(theta) = 0,
    theta(0) = 0,   Q(theta'(L)) = M,

which is the Euler-Lagrange equation of the energy
``E = int W(theta') - F . t(theta) ds - M theta(L)``. theta is represented by its
values at N + 1 Chebyshev-Lobatto points and the equations are collocated at
the interior points (boundary conditions replace the end rows); Newton's
method with the exact Jacobian, a backtracking line search on the residual
and, if needed, continuation in the load factor from the straight rod, solves
them. N doubles until the Chebyshev coefficients of theta and of the tangent
``(cos theta, sin theta)`` have decayed below ``tol`` and the positions (the Chebyshev
integral of the tangent) change by at most ``tol * L`` at the next doubling; that change
is the returned solve's error estimate (a measured discretization error, not the tail of
theta alone, which vanishes for a circle however many turns it winds).

A load that asks more moment than the law carries (past its first maximum,
:func:`rodlaw.rod.limit_moment`) raises :class:`MomentLimitError`, a CollocationError that
names the limit, the demanded moment and the load factor reached.

Stability (dead loads): the second variation ``int Q'(kappa) v'^2 + (F . t) v^2 ds``
with ``v(0) = 0`` is positive definite, checked on the collocated operator
(its smallest finite generalized eigenvalue).
"""

from __future__ import annotations

import logging
import math
import warnings
from collections.abc import Callable
from functools import lru_cache
from typing import Any

import numpy as np
import scipy.linalg as sla
from numpy.polynomial import chebyshev as C
from scipy.fft import dct
from scipy.sparse import csc_matrix
from scipy.sparse.linalg import splu

from .._checks import check_scales, vector3
from ..fastlaw import probing
from ..fields import is_field_law
from ..laws import Law
from ..limits import section_limits
from .planar import PlanarSolution, RodWarning

__all__ = ["LIMIT_TOL", "CollocationError", "MomentLimitError", "solve_collocation"]

log = logging.getLogger(__name__)


#: Tip rotation (rad) of the first load step of a continuation, judged by the linear guess.
_STEP_ROTATION = 0.25

#: Largest Newton correction (rad) of a continuation step from its secant prediction.
_CORRECTOR = 0.5


class CollocationError(RuntimeError):
    """The collocation Newton iteration did not converge (or no resolution was fine enough).

    When the continuation in the load factor stalled, ``load_factor`` is the factor it
    reached (else None).
    """

    load_factor: float | None = None


#: A continuation under a tip force that stalls counts as the law's limit (a kink) when the
#: largest |section moment| of its last converged state, relative to that section's limit
#: moment, is at least ``1 - LIMIT_TOL``. Near the fold of the load path the moment of the
#: most loaded section (the clamp) approaches its limit from below; measured within 2e-5 on
#: the cubic law (transverse dead forces 0.004 to 0.02, 1.1 to 7 times its limit over L), so
#: 2% separates it from other stalls with room.
LIMIT_TOL = 0.02


class MomentLimitError(CollocationError):
    """The load asks more moment than the law can carry: past its first maximum (a kink).

    A pure tip moment is exact: every section carries it, so the solve fails when its
    magnitude exceeds the smallest limit moment of its sign over the sections. Under a tip
    force the most loaded section's moment changes with the shape: the continuation in the
    load factor stalled with that section within :data:`LIMIT_TOL` of its limit.

    Attributes
    ----------
    limit_moment : float
        The limit moment of the critical section, signed as the branch (force x length).
    demanded_moment : float
        The moment asked of it (signed): the tip moment, or the largest section moment of the
        last converged state where the continuation stalled.
    load_factor : float
        The load factor (of the full load, 1) the continuation reached.
    s : float or None
        Arc length of the critical section (length units); None: every section (a
        homogeneous law under a pure moment).
    pure : bool
        True for a pure tip moment (the exact case).
    """

    def __init__(self, message: str, *, limit_moment: float, demanded_moment: float,
                 load_factor: float, s: float | None = None, pure: bool = False) -> None:
        super().__init__(message)
        self.limit_moment = float(limit_moment)
        self.demanded_moment = float(demanded_moment)
        self.load_factor = float(load_factor)
        self.s = None if s is None else float(s)
        self.pure = bool(pure)

    def __reduce__(self) -> tuple[Any, ...]:  # picklable with its keyword-only attributes
        return (_rebuild_limit_error, (str(self), self.limit_moment, self.demanded_moment,
                                       self.load_factor, self.s, self.pure))

    def rescaled(self, length_unit: float, moment_unit: float) -> MomentLimitError:
        """The same error with arc lengths times ``length_unit`` and moments times
        ``moment_unit`` (a solve in scaled units, reported in the rod's own)."""
        return MomentLimitError(
            _limit_message(self.limit_moment * moment_unit, self.demanded_moment * moment_unit,
                           self.load_factor, None if self.s is None else self.s * length_unit,
                           self.pure),
            limit_moment=self.limit_moment * moment_unit,
            demanded_moment=self.demanded_moment * moment_unit, load_factor=self.load_factor,
            s=None if self.s is None else self.s * length_unit, pure=self.pure)


def _rebuild_limit_error(message: str, limit: float, demanded: float, lam: float,
                         s: float | None, pure: bool) -> MomentLimitError:
    return MomentLimitError(message, limit_moment=limit, demanded_moment=demanded,
                            load_factor=lam, s=s, pure=pure)


def _limit_message(limit: float, demanded: float, lam: float, s: float | None,
                   pure: bool) -> str:
    where = "every section" if s is None else f"the section at s = {s:.6g}"
    if pure:
        return (f"the tip moment {demanded:.6g} exceeds the law's limit moment {limit:.6g} "
                f"(the first maximum of |Q(kappa)|, carried by {where}); no equilibrium "
                f"exists, and the collocation Newton did not converge (load factor reached "
                f"{lam:.4g} of 1): reduce |M| below {abs(limit):.6g}, or calibrate the law "
                "on curvatures past its maximum if it should carry more")
    return (f"the load asks more moment than the law can carry (a kink): {where} carries "
            f"{demanded:.6g}, within {100 * LIMIT_TOL:g}% of its limit moment {limit:.6g} (the "
            f"first maximum of |Q(kappa)|), where the continuation stalled; the collocation "
            f"Newton did not converge (load factor reached {lam:.4g} of 1): reduce the load to "
            f"about {lam:.3g} of it, or calibrate the law on curvatures past its maximum if it "
            "should carry more")


@lru_cache(maxsize=16)
def chebyshev_lobatto(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Chebyshev-Lobatto points x_j = cos(j pi / n), shape (n + 1,), and the differentiation
    matrix in x, shape (n + 1, n + 1); cached, read-only (the collocation and its exact
    sensitivities share them)."""
    j = np.arange(n + 1)
    x = np.cos(np.pi * j / n)
    c = np.ones(n + 1)
    c[0] = c[-1] = 2.0
    c *= (-1.0) ** j
    dx = x[:, None] - x[None, :]
    d = np.outer(c, 1.0 / c) / (dx + np.eye(n + 1))
    d -= np.diag(d.sum(axis=1))
    x.setflags(write=False)
    d.setflags(write=False)
    return x, d


def _coefficients(values: np.ndarray) -> np.ndarray:
    """Chebyshev coefficients of the interpolant through values at x_j = cos(j pi / n)."""
    n = values.shape[0] - 1
    a = dct(values, type=1, axis=0) / n
    a[0] /= 2
    a[-1] /= 2
    return a


class _System:
    """Residual and Jacobian of the collocated planar rod on n + 1 nodes."""

    def __init__(self, law: Law, length: float, n: int, force: np.ndarray, moment: float,
                 follower: bool) -> None:
        self.law, self.L, self.n = law, length, n
        x, dx = chebyshev_lobatto(n)
        self.x = x
        self.s = 0.5 * length * (1.0 - x)  # increasing from the clamp
        self.D = -(2.0 / length) * dx
        self.force, self.moment, self.follower = force, moment, follower

    def global_force(self, theta: np.ndarray, lam: float) -> tuple[float, float]:
        fx, fy = lam * self.force[0], lam * self.force[1]
        if self.follower:
            c, s = math.cos(theta[-1]), math.sin(theta[-1])
            return c * fx - s * fy, s * fx + c * fy
        return fx, fy

    def residual(self, theta: np.ndarray, lam: float) -> np.ndarray:
        kappa = self.D @ theta
        q = np.asarray(self.law.moment(kappa), dtype=float)
        fx, fy = self.global_force(theta, lam)
        r = self.D @ q + fy * np.cos(theta) - fx * np.sin(theta)
        r[0] = theta[0]
        r[-1] = q[-1] - lam * self.moment
        return r

    def jacobian(self, theta: np.ndarray, lam: float) -> np.ndarray:
        kappa = self.D @ theta
        k = np.asarray(self.law.stiffness(kappa), dtype=float)
        fx, fy = self.global_force(theta, lam)
        c, s = np.cos(theta), np.sin(theta)
        j = self.D @ (k[:, None] * self.D)
        j[np.diag_indices_from(j)] -= fy * s + fx * c
        if self.follower:  # the force turns with theta(L)
            j[:, -1] += fx * c + fy * s
        j[0] = 0.0
        j[0, 0] = 1.0
        j[-1] = k[-1] * self.D[-1]
        return j

    def sections(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Arc length and moment of every node of the state ``theta``, shapes (n + 1,)."""
        return self.s, np.asarray(self.law.moment(self.D @ theta), dtype=float)

    def node_stiffness(self, theta: np.ndarray) -> np.ndarray:
        """The law's stiffness at every node of the state ``theta``, shape (n + 1,)."""
        return np.asarray(self.law.stiffness(self.D @ theta), dtype=float)

    def solve(self, jac: np.ndarray, rhs: np.ndarray) -> np.ndarray:
        """The Newton step: ``jac^-1 rhs`` (dense LU)."""
        return np.linalg.solve(jac, rhs)

    def newton(self, theta: np.ndarray, lam: float, tol: float, maxiter: int = 40,
               min_damping: float = 1e-6) -> tuple[np.ndarray, int, bool]:
        """Damped Newton; converged when the update is at most ``tol`` (relative to
        ``max |theta|`` beyond 1 rad: a rod winding many turns carries the round-off of its
        large angles) and the residual is below ``1e-9`` of the load scale or has stopped
        decreasing (its round-off floor, which grows with the nodes and the angles)."""
        r = self.residual(theta, lam)
        norm = float(np.linalg.norm(r))
        scale = 1.0 + abs(lam) * (abs(self.moment) + self.L * float(np.hypot(*self.force[:2])))
        for it in range(1, maxiter + 1):
            try:
                step = self.solve(self.jacobian(theta, lam), -r)
            except (np.linalg.LinAlgError, RuntimeError):
                return theta, it, False
            small = tol * max(1.0, float(np.max(np.abs(theta))))
            t = 1.0
            while True:
                trial = theta + t * step
                rt = self.residual(trial, lam)
                nt = float(np.linalg.norm(rt))
                if np.isfinite(nt) and (nt < (1 - 1e-4 * t) * norm or nt <= 1e-14 * scale):
                    break
                t *= 0.5
                if t < min_damping:  # no decrease: converged if the update is within tolerance
                    return theta, it, float(np.max(np.abs(step))) <= small
            stalled = nt > 0.5 * norm
            theta, r, norm = trial, rt, nt
            if float(np.max(np.abs(t * step))) <= small and (norm <= 1e-9 * scale or stalled):
                return theta, it, True
        return theta, maxiter, False


def _continuation(sys_: _System, theta: np.ndarray, tol: float, max_steps: int,
                  far: float = math.inf,
                  at_limit: Callable[[float, np.ndarray], CollocationError | None] | None = None
                  ) -> tuple[np.ndarray, int]:
    """Newton at full load from the guess; continuation in the load factor from the straight
    rod if that fails, or if its root lies farther than ``far`` (rad) from the guess (a poor
    guess can lead Newton to an equilibrium that winds loops the load path never reaches;
    the direct root is kept if the continuation fails), or if a section of its root is past
    a maximum of its law (negative stiffness: a falling branch the load path from the
    straight rod reaches only through the law's limit moment, where the continuation stalls
    and the solve reports :class:`MomentLimitError`). ``at_limit(lam, state)``: after
    :data:`_LIMIT_CHECK_AFTER` step cuts in a row, the error to raise at once if the last
    converged state is at the law's limit (the steps would only shrink to the floor there).
    """
    theta1, its, ok = sys_.newton(theta, 1.0, tol)
    total = its
    ok = ok and not _past_a_maximum(sys_, theta1)
    if ok and float(np.max(np.abs(theta1 - theta))) <= far:
        return theta1, total
    # steps that turn the rod by about _STEP_ROTATION (the guess is the linear response),
    # with a secant predictor; a step whose Newton correction exceeds _CORRECTOR may have
    # jumped to another branch and is halved
    lam, steps = 0.0, 0
    step = min(0.25, _STEP_ROTATION / max(float(np.max(np.abs(theta))), 1e-300))
    current, slope = np.zeros_like(theta), np.zeros_like(theta)
    cuts, probed = 0, False
    while lam < 1.0:
        steps += 1
        if at_limit is not None and not probed and not ok and cuts >= _LIMIT_CHECK_AFTER:
            probed = True  # once: another stall cuts on to the floor
            found = at_limit(lam, current)
            if found is not None:
                raise found
        if steps > max_steps or step < 1e-5:
            if ok:
                log.debug("collocation: load path failed at %.4g; the direct root is kept", lam)
                return theta1, total
            exc = CollocationError(
                f"collocation Newton did not converge (load factor reached {lam:.4g} of 1): "
                "the load may exceed what the law can carry (a kink), or the solution winds "
                "more than the resolution allows: raise the node budget max_nodes "
                "(--max-nodes) or reduce the load")
            exc.load_factor = lam
            exc.state = current  # type: ignore[attr-defined]  # the last converged state
            raise exc
        target = min(1.0, lam + step)
        predicted = current + (target - lam) * slope
        cand, its, conv = sys_.newton(predicted, target, tol, maxiter=_STEP_MAXITER,
                                      min_damping=_STEP_DAMPING)
        total += its
        if conv and float(np.max(np.abs(cand - predicted))) <= _CORRECTOR:
            slope = (cand - current) / (target - lam)
            lam, current = target, cand
            step *= 1.6
            cuts = 0
        else:
            step *= 0.5
            cuts += 1
    return current, total


#: Newton iterations of one continuation step: from the secant predictor a step converges
#: in a few; one that needs more is cut (a step near a limit point would otherwise spend the
#: full iteration budget, with line searches, on every cut).
_STEP_MAXITER = 12
#: The smallest line-search damping of a continuation step's Newton: a step that needs a
#: smaller one is cut instead (from a good predictor the full step is taken).
_STEP_DAMPING = 1.0 / 64

#: Step cuts in a row after which the continuation asks whether it stalls at the law's
#: limit moment (:func:`_continuation`'s ``at_limit``).
_LIMIT_CHECK_AFTER = 3


def _limit_probe(sys_: _System, k0: float
                 ) -> Callable[[float, np.ndarray], CollocationError | None]:
    """``at_limit`` of :func:`_continuation`: the :class:`MomentLimitError` of a state at the
    law's limit (:func:`_moment_limit`), else None."""
    def probe(lam: float, state: np.ndarray) -> CollocationError | None:
        return _moment_limit(sys_, lam, state, k0)

    return probe


#: Doublings of the curvature range searched for the law's limit (from 4 times the
#: curvature the largest possible moment gives at the stiffness at zero).
_LIMIT_DOUBLINGS = 8


def _moment_limit(sys_: _System, lam: float | None, state: np.ndarray | None, k0: float
                  ) -> MomentLimitError | None:
    """The :class:`MomentLimitError` a continuation stalled at load factor ``lam`` in the
    converged ``state`` amounts to, or None (another stall). ``k0``: the smallest stiffness at
    zero curvature over s (force x length^2). A pure tip moment is exact: its load factor is
    the one at which the limit is met, ``|limit / M|``."""
    if lam is None or state is None:
        return None
    fx, fy = float(sys_.force[0]), float(sys_.force[1])
    mz, length = float(sys_.moment), float(sys_.L)
    pure = fx == 0.0 and fy == 0.0
    with probing():
        s, q = sys_.sections(state)
        demand = abs(mz) + math.hypot(fx, fy) * length
        scale = 4.0 * demand / k0 if k0 > 0 and math.isfinite(k0) else 1.0
        if not (math.isfinite(scale) and scale > 0):
            return None
        for _ in range(_LIMIT_DOUBLINGS + 1):
            pos, neg = section_limits(sys_.law, s, (-scale, scale))
            if np.isfinite(pos).any() or np.isfinite(neg).any():
                break
            scale *= 2.0
        else:
            return None
    if pure:
        lim = pos if mz > 0 else neg
        if not np.isfinite(lim).any():
            return None
        i = int(np.nanargmin(np.abs(lim)))
        if not abs(mz) > abs(lim[i]):
            return None
        where = None if np.all(lim == lim[i]) else float(s[i])
        lam = abs(float(lim[i]) / mz)  # exact: every section carries the tip moment
        return MomentLimitError(_limit_message(float(lim[i]), mz, lam, where, True),
                                limit_moment=float(lim[i]), demanded_moment=mz,
                                load_factor=lam, s=where, pure=True)
    lim = np.where(q >= 0, pos, neg)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.where(np.isfinite(lim), np.abs(q) / np.abs(lim), 0.0)
    i = int(np.argmax(ratio))
    if not ratio[i] >= 1.0 - LIMIT_TOL:
        return None
    return MomentLimitError(_limit_message(float(lim[i]), float(q[i]), lam, float(s[i]), False),
                            limit_moment=float(lim[i]), demanded_moment=float(q[i]),
                            load_factor=lam, s=float(s[i]))


#: A section is past a maximum of its law where its stiffness is below this fraction of
#: minus the largest stiffness over the nodes (round-off of a stiffness that is ~0 at a peak).
_FALLING_TOL = 1e-9


def _past_a_maximum(sys_: _System, theta: np.ndarray) -> bool:
    """True when a node of the state ``theta`` has a negative stiffness (a falling branch)."""
    with probing():
        k = np.asarray(sys_.node_stiffness(theta), dtype=float)
    if not np.all(np.isfinite(k)):
        return False
    return bool(np.any(k < -_FALLING_TOL * max(float(np.max(np.abs(k))), 1e-300)))


def _stable(sys_: _System, theta: np.ndarray) -> bool:
    """Second variation positive on the collocated operator (dead loads)."""
    return _lowest(sys_, theta) > 0


def _lowest(sys_: _System, theta: np.ndarray) -> float:
    """Smallest real part of the finite eigenvalues of the second variation (-inf if none)."""
    a = -sys_.jacobian(theta, 1.0)
    a[0] = 0.0
    a[0, 0] = 1.0
    b = np.eye(theta.size)
    b[0, 0] = b[-1, -1] = 0.0
    constraints = getattr(sys_, "constraints", None)  # the rows of the element interfaces
    if constraints is not None:
        b[constraints, constraints] = 0.0
    with np.errstate(all="ignore"):
        ev = sla.eigvals(a, b)
    finite = ev[np.isfinite(ev)]
    return float(np.min(finite.real)) if finite.size else -math.inf


def _tail(coefficients: np.ndarray) -> float:
    """Largest of the last eighth (at least 3) of a Chebyshev series' coefficients."""
    n = coefficients.shape[0] - 1
    return float(np.max(np.abs(coefficients[-max(3, n // 8):])))


def _shape(theta: np.ndarray, length: float) -> tuple[np.ndarray, np.ndarray]:
    """Chebyshev coefficients of the tangent (cos, sin of theta) and of the positions."""
    tangent = _coefficients(np.stack([np.cos(theta), np.sin(theta)], axis=1))
    return tangent, C.chebint(tangent, m=1, lbnd=1.0, scl=-0.5 * length, axis=0)


def _position_change(x: np.ndarray, fine: np.ndarray, coarse: np.ndarray) -> float:
    """Largest distance between two Chebyshev position series at the points ``x``."""
    d = C.chebval(x, fine).T - C.chebval(x, coarse).T
    return float(np.max(np.hypot(d[:, 0], d[:, 1])))


def solve_collocation(law: Law, length: float, force: Any, moment_z: float, *,
                      follower: bool = False, tol: float = 1e-11, nodes: int = 32,
                      max_nodes: int = 512, stations: int | np.ndarray = 101,
                      max_steps: int = 200) -> PlanarSolution:
    """Planar equilibrium by Chebyshev collocation (moment and stiffness of the law only).

    The number of Chebyshev intervals doubles from ``nodes`` until the shape is resolved:
    the Chebyshev tails of theta and of the tangent ``(cos theta, sin theta)`` (the
    integrand of the positions, which a rod that winds many turns needs far more intervals
    for than theta itself) are below ``tol``, and the positions move by at most
    ``tol * L`` at the next doubling; that solve is returned, and the change is its error
    estimate: the finer solve, far more accurate when the series converges, measures the
    coarser one's discretization error. At the node budget the finest solve is returned
    with the change from the one before (a bound on its error), or the solve raises.

    A field law (:mod:`rodlaw.rod.fields`) is solved on one Chebyshev element per interval
    between its breaks and ``joints`` (a spline field's knots, where a derivative jumps)
    (:func:`_solve_field`): the elements meet at the jumps, with theta and
    the moment continuous there, so the series converge spectrally on each element and the
    stated error estimate (the change at a doubling of the nodes per element) holds.

    Parameters
    ----------
    law : Law or field law
        Bending law about a2; ``curvature`` is never called, so non-monotone laws work.
    length : float
        Rod length L (> 0).
    force : array_like of shape (2,) or (3,)
        Tip force (x, y); dead (global) or follower (rotates with the tip).
    moment_z : float
        Tip moment about z.
    follower : bool
        Loads rotate with the tip section.
    tol : float
        Target for the Chebyshev tails of theta (rad) and of the tangent, for the Newton
        step, and (times L) for the position change at the last doubling.
    nodes, max_nodes : int
        Initial and largest number of Chebyshev intervals (doubling in between); the node
        budget ``max_nodes`` bounds the cost (dense systems of ``max_nodes + 1`` unknowns).
    stations : int or ndarray
        Output stations (count, equally spaced, or arc lengths).
    max_steps : int
        Largest number of continuation steps in the load factor.

    Returns
    -------
    PlanarSolution
        With ``method="collocation"``, ``nodes``, ``iterations`` and, for dead
        loads, ``stable``; ``error_estimate`` (length units) is the largest position
        change from this solve to the one with twice (or, at the budget, half) the
        intervals, at least the tails times L and ``tol * L``.

    Raises
    ------
    MomentLimitError
        The load asks more moment than the law can carry (a kink; a CollocationError):
        a pure tip moment beyond the law's limit moment, or a continuation that stalled
        with a section within :data:`LIMIT_TOL` of its limit; with the limit, the demanded
        moment and the load factor reached as attributes.
    CollocationError
        Newton or continuation failed, or ``max_nodes`` intervals did not resolve the
        shape (the message says how many turns the rod makes and what to change).
    """
    f = np.zeros(2)
    f[:] = np.asarray(force, dtype=float)[:2]
    L, mz = float(length), float(moment_z)
    if not (np.isfinite(L) and L > 0):
        raise ValueError(f"length must be a finite number > 0, got {length!r}")
    if not (isinstance(nodes, int | np.integer) and nodes >= 8):
        raise ValueError(f"nodes must be an int >= 8, got {nodes!r}")
    if not (isinstance(max_nodes, int | np.integer) and max_nodes >= nodes):
        raise ValueError(f"max_nodes must be an int >= nodes = {nodes}, got {max_nodes!r}")
    if not (np.isfinite(tol) and 0 < tol < 1):
        raise ValueError(f"tol must be in (0, 1), got {tol!r}")
    n = int(nodes)
    if is_field_law(law):
        return _solve_field(law, L, f, mz, follower, tol, n, int(max_nodes), stations,
                            max_steps)
    k0 = float(np.asarray(law.stiffness(np.zeros(1)))[0])
    check_scales(L, {"law": k0}, vector3((f[0], f[1], 0.0), "force"),
                 vector3((0.0, 0.0, mz), "moment_z"))
    sys_ = _System(law, L, n, f, mz, follower)
    # linear (small deflection) guess: Q'(0) theta' = M + Fy (L - s)
    theta = ((mz * sys_.s + f[1] * (L * sys_.s - 0.5 * sys_.s**2)) / k0
             if k0 > 0 and np.isfinite(k0) else np.zeros(n + 1))
    iterations = 0
    # each level: (system, theta, its coefficients, the position series, the tails)
    prev: tuple[_System, np.ndarray, np.ndarray, np.ndarray, float] | None = None
    change = math.inf
    while True:
        try:
            with probing():  # Newton iterates may stray; the law is checked on the result
                theta, its = _continuation(sys_, theta, tol, max_steps,
                                           far=1.0 if prev is None else math.inf,
                                           at_limit=_limit_probe(sys_, k0))
        except MomentLimitError:
            raise
        except CollocationError as exc:
            limit = _moment_limit(sys_, exc.load_factor, getattr(exc, "state", None), k0)
            if limit is None:
                raise
            raise limit from exc
        iterations += its
        a = _coefficients(theta)
        tangent, rc = _shape(theta, L)
        cur = (sys_, theta, a, rc, max(_tail(a), _tail(tangent)))
        if prev is not None:
            change = _position_change(sys_.x, rc, prev[3])
            if prev[4] <= tol and change <= tol * L:
                # the coarser level is resolved: its error is (about) the change, which the
                # finer level, far more accurate for a converging series, has measured
                sys_, theta, a, rc, tail = prev
                break
        if 2 * n > max_nodes:  # the budget: the finest level, checked against the coarser
            sys_, theta, a, rc, tail = cur
            if prev is None:  # no doubling within the budget: compare with half the intervals
                half = _System(law, L, max(n // 2, 4), f, mz, follower)
                with probing():
                    th_half, its = _continuation(half, C.chebval(half.x, a), tol, max_steps)
                iterations += its
                change = _position_change(sys_.x, rc, _shape(th_half, L)[1])
            break
        log.debug("collocation: %d intervals, tail %.3g, position change %.3g (tol %.3g): "
                  "doubling", n, cur[4], change, tol)
        prev = cur
        n *= 2
        sys_ = _System(law, L, n, f, mz, follower)
        theta = C.chebval(sys_.x, a)
    n = sys_.n
    if not (tail <= 100 * tol and change <= 100 * tol * L):
        turns = float(np.max(np.abs(theta)) / (2 * math.pi))
        raise CollocationError(
            f"collocation did not resolve the shape within its node budget (max_nodes = "
            f"{max_nodes} Chebyshev intervals): at {n} intervals the positions still moved by "
            f"{change:.3g} ({change / L:.2g} L) when the intervals were doubled, and the "
            f"Chebyshev tail of the tangent is {tail:.3g} (target {tol:.3g}). The rod turns "
            f"through {turns:.3g} full turns (a shape that winds more needs more intervals): "
            "raise the node budget max_nodes (--max-nodes; the cost grows as its cube), "
            "loosen the tolerance rtol (--rtol), or reduce the load or the length. The "
            "shooting formulation (method 'shooting'; rodlaw rod --method shooting) needs no "
            "nodes but only solves tips that turn less than half a turn")
    with probing():
        stable = None if follower else _stable(sys_, theta)
    if stable is False:
        warnings.warn("the collocation solution is unstable (the second variation of the "
                      "energy is not positive): another equilibrium may be the physical one",
                      RodWarning, stacklevel=2)
    dcoef = C.chebder(a, scl=-2.0 / L)

    def at(sv: np.ndarray) -> np.ndarray:
        xv = 1.0 - 2.0 * sv / L
        pos = np.zeros((sv.size, 3))
        pos[:, :2] = C.chebval(xv, rc).T
        return pos

    s = (np.linspace(0.0, L, stations) if isinstance(stations, int | np.integer)
         else np.asarray(stations, dtype=float))
    xs = 1.0 - 2.0 * s / L
    kappa = C.chebval(xs, dcoef)
    return PlanarSolution(
        s=s, positions=at(s), theta=C.chebval(xs, a), curvature=kappa,
        moment=np.asarray(law.moment(kappa), dtype=float), tip_angle=float(theta[-1]),
        error_estimate=float(max(change, tail * L, tol * L)), stable=stable,
        method="collocation", nodes=n, iterations=iterations, _at=at)


# ----------------------------------------------------------------------------- field laws

#: Chebyshev intervals per element at the first level of a field law's collocation.
_FIELD_FIRST = 8


class _FieldSystem(_System):
    """The collocated planar rod on m Chebyshev elements (one per interval of a field law).

    Unknowns: theta at the n + 1 Lobatto nodes of each element (element k's block is
    ``theta[k (n+1) : (k+1) (n+1)]``, nodes from its start to its end; the interface values
    appear in both neighbours). Each element collocates the equilibrium at its interior
    nodes; its end rows hold the clamp ``theta(0) = 0`` (first element), the continuity of
    the moment at its start (the others), the continuity of theta at its end (all but the
    last) and the tip moment (the last). Each element's law is its interval's (``interval``),
    also at its closing edge.
    """

    def __init__(self, law: Any, length: float, n: int, force: np.ndarray, moment: float,
                 follower: bool, edges: np.ndarray, interval: np.ndarray) -> None:
        self.law, self.L, self.n = law, length, n
        self.force, self.moment, self.follower = force, moment, follower
        self.edges = edges
        m = edges.size - 1
        self.m = m
        x, dx = chebyshev_lobatto(n)
        self.x, self.dx = x, dx
        self.h = np.diff(edges)
        self.scale = -2.0 / self.h  # d/ds = scale d/dx on each element
        self.s = (edges[:-1, None] + 0.5 * self.h[:, None] * (1.0 - x[None, :])).ravel()
        self.elem = np.repeat(interval, n + 1)  # the law's interval of each node
        size = m * (n + 1)
        blk = np.arange(m)[:, None] * (n + 1)
        self._rows = (blk[:, :, None] + np.arange(n + 1)[None, :, None]).repeat(n + 1, axis=2)
        self._cols = np.transpose(self._rows, (0, 2, 1))
        self.first = blk[:, 0]  # row of each element's start node
        self.last = blk[:, 0] + n  # row of its end node
        self.constraints = np.unique(np.concatenate([self.first, self.last]))
        self.size = size

    def solve(self, jac: np.ndarray, rhs: np.ndarray) -> np.ndarray:
        """The Newton step by sparse LU (the elements couple only through their interfaces)."""
        x = splu(csc_matrix(jac)).solve(rhs)
        if not np.all(np.isfinite(x)):
            raise np.linalg.LinAlgError("singular collocation Jacobian")
        return x

    def _kappa(self, th: np.ndarray) -> np.ndarray:
        return (th @ self.dx.T) * self.scale[:, None]

    def node_stiffness(self, theta: np.ndarray) -> np.ndarray:
        """The stiffness at every node (each element's law), shape (m (n + 1),)."""
        kappa = self._kappa(theta.reshape(self.m, self.n + 1)).ravel()
        return np.asarray(self.law.stiffness(kappa, self.s, interval=self.elem), dtype=float)

    def sections(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Arc length and moment of every node (each element's law), shapes (m (n + 1),)."""
        kappa = self._kappa(theta.reshape(self.m, self.n + 1)).ravel()
        return self.s, np.asarray(self.law.moment(kappa, self.s, interval=self.elem),
                                  dtype=float)

    def residual(self, theta: np.ndarray, lam: float) -> np.ndarray:
        m, n = self.m, self.n
        th = theta.reshape(m, n + 1)
        kappa = self._kappa(th)
        q = np.asarray(self.law.moment(kappa.ravel(), self.s, interval=self.elem),
                       dtype=float).reshape(m, n + 1)
        fx, fy = self.global_force(theta, lam)
        r = (q @ self.dx.T) * self.scale[:, None] + fy * np.cos(th) - fx * np.sin(th)
        r[0, 0] = th[0, 0]
        r[1:, 0] = q[1:, 0] - q[:-1, n]
        r[:-1, n] = th[:-1, n] - th[1:, 0]
        r[-1, n] = q[-1, n] - lam * self.moment
        return r.ravel()

    def jacobian(self, theta: np.ndarray, lam: float) -> np.ndarray:
        m, n, dx = self.m, self.n, self.dx
        th = theta.reshape(m, n + 1)
        kappa = self._kappa(th)
        k = np.asarray(self.law.stiffness(kappa.ravel(), self.s, interval=self.elem),
                       dtype=float).reshape(m, n + 1)
        fx, fy = self.global_force(theta, lam)
        c, s = np.cos(theta), np.sin(theta)
        blocks = (dx[None, :, :] * k[:, None, :]) @ dx * (self.scale**2)[:, None, None]
        j = np.zeros((self.size, self.size))
        j[self._rows, self._cols] = blocks
        j[np.diag_indices_from(j)] -= fy * s + fx * c
        if self.follower:
            j[:, -1] += fx * c + fy * s
        j[self.constraints] = 0.0
        j[0, 0] = 1.0
        cols = np.arange(n + 1)
        # moment continuity at the start of elements 1..m-1
        rows = self.first[1:]
        j[rows[:, None], self.first[1:, None] + cols] = ((k[1:, 0] * self.scale[1:])[:, None]
                                                         * dx[0])
        j[rows[:, None], self.first[:-1, None] + cols] = -((k[:-1, n] * self.scale[:-1])[:, None]
                                                           * dx[n])
        # theta continuity at the end of elements 0..m-2
        j[self.last[:-1], self.last[:-1]] = 1.0
        j[self.last[:-1], self.first[1:]] = -1.0
        # the tip moment
        j[-1, self.first[-1] + cols] = k[-1, n] * self.scale[-1] * dx[n]
        return j


def _element_series(values: np.ndarray) -> np.ndarray:
    """Chebyshev coefficients per element: values (m, n+1, ...) -> (n+1, m, ...)."""
    return _coefficients(np.moveaxis(values, 1, 0))


def _element_integral(coef: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Series (n+2, m, ...) of the integral from s = 0 of series ``coef`` (n+1, m, ...) in s.

    Each element's antiderivative starts at its start node (x = 1) and is offset by the
    integral over the elements before it."""
    shape = (1, h.size) + (1,) * (coef.ndim - 2)
    ic = C.chebint(coef, m=1, lbnd=1.0, axis=0) * (-0.5 * h).reshape(shape)
    ends = C.chebval(-1.0, ic)  # (m, ...): each element's integral
    ic[0] += np.concatenate([np.zeros((1, *ends.shape[1:])), np.cumsum(ends, axis=0)[:-1]])
    return ic


def _field_shape(sys_: _FieldSystem, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-element Chebyshev coefficients of the tangent and of the positions."""
    th = theta.reshape(sys_.m, sys_.n + 1)
    tangent = _element_series(np.stack([np.cos(th), np.sin(th)], axis=-1))
    return tangent, _element_integral(tangent, sys_.h)


def _field_change(sys_: _FieldSystem, fine: np.ndarray, coarse: np.ndarray) -> float:
    """Largest distance between two per-element position series at the nodes of ``sys_``."""
    d = np.moveaxis(C.chebval(sys_.x, fine) - C.chebval(sys_.x, coarse), 1, -1)
    return float(np.max(np.hypot(d[..., 0], d[..., 1])))


def _at_stations(coef: np.ndarray, edges: np.ndarray, s: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Per-element series (n+1, m, ...) at arc lengths ``s`` (right-continuous at an edge),
    and the element of each station."""
    m = edges.size - 1
    idx = np.clip(np.searchsorted(edges, s, side="right") - 1, 0, m - 1)
    h = edges[idx + 1] - edges[idx]
    x = 1.0 - 2.0 * (s - edges[idx]) / h
    c = coef[:, idx]  # (n+1, ns, ...)
    if c.ndim == 2:
        return C.chebval(x, c, tensor=False), idx
    flat = c.reshape(c.shape[0], c.shape[1], -1)
    out = np.stack([C.chebval(x, flat[:, :, i], tensor=False) for i in range(flat.shape[2])],
                   axis=-1)
    return out.reshape((s.size, *c.shape[2:])), idx


#: Linear finite elements per collocation element in the stability test of a field law.
_STABILITY_SUBDIVISION = 32


def _stable_field(law: Any, edges: np.ndarray, interval: np.ndarray, a: np.ndarray,
                  dcoef: np.ndarray, force: np.ndarray) -> bool:
    """Second variation ``int Q'(kappa, s) v'^2 + (F . t) v^2 ds`` (``v(0) = 0``) positive
    definite (dead loads), by Sylvester's law of inertia: the pivots of its linear finite-
    element matrix (``_STABILITY_SUBDIVISION`` elements per collocation element, midpoint
    values from the solution's series; a symmetric tridiagonal matrix) are all positive.
    A dense eigenproblem of the collocated operator, as for a homogeneous law, would cost
    seconds for tens of elements."""
    m = edges.size - 1
    u = np.arange(_STABILITY_SUBDIVISION) / _STABILITY_SUBDIVISION
    nodes = np.append((edges[:-1, None] + np.diff(edges)[:, None] * u[None, :]).ravel(),
                      edges[-1])
    mid = 0.5 * (nodes[:-1] + nodes[1:])
    h = np.diff(nodes)
    el = np.repeat(np.arange(m), _STABILITY_SUBDIVISION)
    x = 1.0 - 2.0 * (mid - edges[el]) / (edges[el + 1] - edges[el])
    kappa = C.chebval(x, dcoef[:, el], tensor=False)
    theta = C.chebval(x, a[:, el], tensor=False)
    k = np.asarray(law.stiffness(kappa, mid, interval=interval[el]), dtype=float) / h
    p = 0.5 * h * (force[0] * np.cos(theta) + force[1] * np.sin(theta))
    # unknowns v_1..v_N (v_0 = 0): diag_i = k_{i-1} + k_i + p_{i-1} + p_i (the last without
    # element i), off_i = -k_i
    diag = k + p
    diag[:-1] += k[1:] + p[1:]
    off = -k[1:]
    d = float(diag[0])
    if not d > 0:
        return False
    for di, oi in zip(diag[1:].tolist(), off.tolist(), strict=True):  # the pivots along s
        d = di - oi * oi / d
        if not d > 0:
            return False
    return True


def _solve_field(law: Any, L: float, f: np.ndarray, mz: float, follower: bool, tol: float,
                 nodes: int, max_nodes: int, stations: int | np.ndarray, max_steps: int
                 ) -> PlanarSolution:
    """:func:`solve_collocation` for a field law: one element per interval between breaks
    (and joints: a spline field's knots).

    Each element starts with ``max(8, nodes // m)`` Chebyshev intervals, doubled (on every
    element) until the largest tail over the elements is below ``tol`` and the positions move
    by at most ``tol * L``; the budget is ``max(max_nodes, 16 m)`` intervals in all (two
    levels at least, so that the change is measured).
    """
    if not abs(float(law.length) - L) <= 1e-12 * L:
        raise ValueError(f"law: the field law's length {law.length!r} differs from the rod's "
                         f"length {L!r}; build the law on [0, {L:g}]")
    # elements: between the breaks, and the joints (a spline field's knots), where the law is
    # less smooth in s; each element takes the law of the interval it lies in
    edges = np.array([0.0, *sorted({*law.breaks, *getattr(law, "joints", ())}), L])
    m = edges.size - 1
    law_edges = np.array([0.0, *law.breaks, L])
    interval = np.clip(np.searchsorted(law_edges, 0.5 * (edges[:-1] + edges[1:]),
                                       side="right") - 1, 0, law_edges.size - 2)
    lo, hi = law.stiffness_range()
    check_scales(L, {"law (smallest over s)": float(lo), "law (largest over s)": float(hi)},
                 vector3((f[0], f[1], 0.0), "force"), vector3((0.0, 0.0, mz), "moment_z"))
    budget = max(max_nodes, 2 * _FIELD_FIRST * m)
    n = max(_FIELD_FIRST, nodes // m)
    sys_ = _FieldSystem(law, L, n, f, mz, follower, edges, interval)
    # linear (small deflection) guess: theta' = (M + Fy (L - s)) / Q'(0, s)
    with probing():
        k0 = np.asarray(law.stiffness(np.zeros(sys_.size), sys_.s, interval=sys_.elem),
                        dtype=float)
    if np.all(np.isfinite(k0)) and np.all(k0 > 0):
        rate = ((mz + f[1] * (L - sys_.s)) / k0).reshape(m, n + 1)
        series = _element_integral(_element_series(rate), sys_.h)
        theta = C.chebval(sys_.x, series).ravel()
    else:
        theta = np.zeros(sys_.size)
    iterations = 0
    prev: tuple[_FieldSystem, np.ndarray, np.ndarray, np.ndarray, float] | None = None
    change = math.inf
    while True:
        try:
            with probing():
                theta, its = _continuation(sys_, theta, tol, max_steps,
                                           far=1.0 if prev is None else math.inf,
                                           at_limit=_limit_probe(sys_, float(lo)))
        except MomentLimitError:
            raise
        except CollocationError as exc:
            limit = _moment_limit(sys_, exc.load_factor, getattr(exc, "state", None),
                                  float(lo))
            if limit is None:
                raise
            raise limit from exc
        iterations += its
        a = _element_series(theta.reshape(m, sys_.n + 1))
        tangent, rc = _field_shape(sys_, theta)
        cur = (sys_, theta, a, rc, max(_tail(a), _tail(tangent)))
        if prev is not None:
            change = _field_change(sys_, rc, prev[3])
            if prev[4] <= tol and change <= tol * L:
                sys_, theta, a, rc, tail = prev
                break
            if 2 * m * sys_.n > budget:
                # the budget: the finest level, with twice the change from the coarser one as
                # its error (an unresolved series need not converge monotonically: measured on
                # a PCHIP-tabulated base law, the finest level's error exceeded the change)
                sys_, theta, a, rc, tail = cur
                change *= 2.0
                break
        log.debug("field collocation: %d elements of %d intervals, tail %.3g, position change "
                  "%.3g (tol %.3g): doubling", m, sys_.n, cur[4], change, tol)
        prev = cur
        sys_ = _FieldSystem(law, L, 2 * sys_.n, f, mz, follower, edges, interval)
        theta = C.chebval(sys_.x, a).ravel()
    if not (tail <= 100 * tol and change <= 100 * tol * L):
        turns = float(np.max(np.abs(theta)) / (2 * math.pi))
        raise CollocationError(
            f"collocation did not resolve the shape within its node budget ({budget} Chebyshev "
            f"intervals over {m} elements): at {sys_.n} intervals per element the positions "
            f"still moved by {change:.3g} ({change / L:.2g} L) when the intervals were doubled, "
            f"and the Chebyshev tail of the tangent is {tail:.3g} (target {tol:.3g}). The rod "
            f"turns through {turns:.3g} full turns: raise the node budget max_nodes "
            "(--max-nodes), loosen the tolerance, or reduce the load")
    dcoef = C.chebder(a, axis=0) * (-2.0 / sys_.h)[None, :]
    with probing():
        stable = None if follower else _stable_field(law, edges, interval, a, dcoef, f)
    if stable is False:
        warnings.warn("the collocation solution is unstable (the second variation of the "
                      "energy is not positive): another equilibrium may be the physical one",
                      RodWarning, stacklevel=3)
    def at(sv: np.ndarray) -> np.ndarray:
        pos = np.zeros((sv.size, 3))
        pos[:, :2] = _at_stations(rc, edges, sv)[0]
        return pos

    s = (np.linspace(0.0, L, stations) if isinstance(stations, int | np.integer)
         else np.asarray(stations, dtype=float))
    kappa, idx = _at_stations(dcoef, edges, s)
    idx = interval[idx]
    theta_s = _at_stations(a, edges, s)[0]
    return PlanarSolution(
        s=s, positions=at(s), theta=theta_s, curvature=kappa,
        moment=np.asarray(law.moment(kappa, s, interval=idx), dtype=float),
        tip_angle=float(theta[-1]), error_estimate=float(max(change, tail * L, tol * L)),
        stable=stable, method="collocation", nodes=m * sys_.n, iterations=iterations, _at=at)
