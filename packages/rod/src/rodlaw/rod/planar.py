"""The planar static Kirchhoff rod: the paper's state-space form, integrated from the free end.

Bending in the x-y plane about a2 (DESIGN.md signs): tangent angle theta(s)
from +x, ``kappa2 = dtheta/ds``, body components ``f1 = f . a1``, ``f3 = f . a3``
of the internal force and ``q2`` of the moment. With ``s' = L - s`` the state
``x = (q2, f1, f3)`` and input ``u = kappa2 = Q^{-1}(q2)`` obey

    dq2/ds' = f1,   df1/ds' = u f3,   df3/ds' = -u f1,   dtheta/ds' = -u,

with the position integrated alongside. Follower tip loads fix the body
components at the tip, so one integration gives the curvature and the clamp
fixes the absolute angle. Dead tip loads fix the global components: the tip
angle is found by shooting on ``theta(0) = 0`` (a scan for sign changes, then
Brent in each bracket). Where several tip angles satisfy the clamp, the stable
one (no conjugate point along the rod) is returned and the others are listed
in a warning.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from .laws import Law

__all__ = ["PlanarSolution", "RodWarning", "solve_planar"]


class RodWarning(UserWarning):
    """A warning that rodlaw.rod raises on purpose."""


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
        Tangent angle from +x.
    curvature, moment : ndarray of shape (n,)
        kappa2 and q2.
    tip_angle : float
    other_tip_angles : list of float
        Further tip angles that satisfy the clamp (unstable or not chosen).
    error_estimate : float
        Clamp-angle residual of the returned solution plus the integrator's tolerance.
    """

    s: np.ndarray
    positions: np.ndarray
    theta: np.ndarray
    curvature: np.ndarray
    moment: np.ndarray
    tip_angle: float
    other_tip_angles: list[float] = field(default_factory=list)
    error_estimate: float = 0.0
    dense: Any = None


def _integrate(law: Law, length: float, tip_angle: float, force: np.ndarray, moment_z: float,
               follower: bool, rtol: float, atol: float, dense: bool = False) -> Any:
    fx, fy = float(force[0]), float(force[1])
    if follower:  # components in the tip frame: at rest a1 = +y, a3 = +x
        f1, f3 = fy, fx
    else:
        c, s = math.cos(tip_angle), math.sin(tip_angle)
        f1, f3 = -s * fx + c * fy, c * fx + s * fy

    def rhs(_sp: float, y: np.ndarray) -> list[float]:
        u = float(law.curvature(y[0]))
        return [y[1], u * y[2], -u * y[1], -u, -math.cos(y[3]), -math.sin(y[3])]

    y0 = [moment_z, f1, f3, tip_angle, 0.0, 0.0]
    return solve_ivp(rhs, (0.0, length), y0, method="DOP853", rtol=rtol, atol=atol,
                     dense_output=dense)


def solve_planar(law: Law, length: float, force: np.ndarray, moment_z: float, *,
                 follower: bool = False, rtol: float = 1e-10, atol: float = 1e-12,
                 stations: int | np.ndarray = 101, scan: int = 24) -> PlanarSolution:
    """Planar equilibrium under a tip force (Fx, Fy) and a tip moment Mz.

    Parameters
    ----------
    law : Law
        Bending law about a2 (must be invertible: curvature(moment)).
    length : float
    force : ndarray of shape (3,)
        Tip force; only x and y are used (dead: global; follower: reference-frame
        components that rotate with the tip).
    moment_z : float
        Tip moment about z.
    follower : bool
    rtol, atol : float
        Integrator tolerances.
    stations : int or ndarray
        Number of equally spaced output stations, or the arc lengths themselves.
    scan : int
        Tip angles sampled in (-pi, pi] to bracket the shooting roots (dead loads).
    """
    law.curvature(np.zeros(1))  # refuses a non-invertible law up front
    if follower:
        tip = 0.0
        others: list[float] = []
        sol = _integrate(law, length, 0.0, force, moment_z, True, rtol, atol)
        tip = -float(sol.y[3, -1])
        residual = 0.0
    else:
        def g(t: float) -> float:
            return float(_integrate(law, length, t, force, moment_z, False, rtol, atol).y[3, -1])

        grid = np.linspace(-math.pi, math.pi, scan + 1)
        vals = np.array([g(t) for t in grid])
        roots = []
        for i in range(scan):
            a, b, ga, gb = grid[i], grid[i + 1], vals[i], vals[i + 1]
            if ga == 0:
                roots.append(float(a))
            elif ga * gb < 0:
                roots.append(float(brentq(g, a, b, xtol=1e-14, rtol=4 * np.finfo(float).eps)))
        if not roots:
            raise RuntimeError(
                "shooting found no tip angle in (-pi, pi] that satisfies the clamp; the load "
                "may wind the rod more than half a turn: use the energy formulation")
        stable = [r for r in roots if _stable(law, length, r, force, moment_z, rtol, atol)]
        pick = stable if stable else roots
        tip = min(pick, key=abs)
        others = [r for r in roots if r != tip]
        if others:
            warnings.warn(
                f"several tip angles satisfy the clamp: returned {tip:.6g} rad"
                f"{' (stable)' if stable else ' (NO stable one found)'}, others "
                f"{[round(r, 6) for r in others]}", RodWarning, stacklevel=2)
        residual = abs(g(tip))
    sol = _integrate(law, length, tip, force, moment_z, follower, rtol, atol, dense=True)
    s = (np.linspace(0.0, length, stations) if isinstance(stations, int | np.integer)
         else np.asarray(stations, dtype=float))
    y = sol.sol(length - s)
    theta0 = float(sol.sol(length)[3])  # zero up to the shooting residual
    pos = np.zeros((s.size, 3))
    clamp = sol.sol(length)
    pos[:, 0] = y[4] - clamp[4]
    pos[:, 1] = y[5] - clamp[5]
    if follower:  # rotate so that the clamp tangent is +x
        c, sn = math.cos(-theta0), math.sin(-theta0)
        pos[:, :2] = pos[:, :2] @ np.array([[c, sn], [-sn, c]])
    theta = y[3] - (theta0 if follower else 0.0)
    q = y[0]
    return PlanarSolution(s=s, positions=pos, theta=theta, curvature=np.asarray(law.curvature(q)),
                          moment=q, tip_angle=float(tip - (theta0 if follower else 0.0)),
                          other_tip_angles=others, error_estimate=float(residual + rtol * length),
                          dense=sol)


def _stable(law: Law, length: float, tip: float, force: np.ndarray, moment_z: float,
            rtol: float, atol: float) -> bool:
    """No conjugate point: the tip-angle variation of theta(s) keeps its sign along the rod."""
    h = 1e-6
    s = np.linspace(0.0, length, 201)
    lo = _integrate(law, length, tip - h, force, moment_z, False, rtol, atol, dense=True)
    hi = _integrate(law, length, tip + h, force, moment_z, False, rtol, atol, dense=True)
    d = (hi.sol(s)[3] - lo.sol(s)[3]) / (2 * h)  # d theta(s') / d theta_L, d = 1 at the tip
    return bool(np.all(d > 0))
