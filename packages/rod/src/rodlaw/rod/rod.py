"""The rod: length and one constitutive law per principal axis; the forward solve front door."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .laws import Law, LinearLaw, check_law
from .planar import PlanarSolution, solve_planar

__all__ = ["Rod", "RodSolution", "solve_forward"]


def _vector3(value: Any, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be 3 finite numbers (x, y, z), got {value!r}")
    return arr


@dataclass(frozen=True)
class Rod:
    """A straight, naturally unstressed Kirchhoff rod clamped at the origin with tangent +x.

    Parameters
    ----------
    length : float
        Length L (> 0).
    bending : (Law, Law)
        Laws about a1 (+y at rest) and a2 (+z at rest).
    torsion : Law
        Law about a3 (the tangent).
    """

    length: float
    bending: tuple[Law, Law] = field(default=(LinearLaw(1.0), LinearLaw(1.0)))
    torsion: Law = field(default=LinearLaw(1.0))

    def __post_init__(self) -> None:
        if not (np.isfinite(self.length) and self.length > 0):
            raise ValueError(f"length must be a finite number > 0, got {self.length!r}")
        if len(self.bending) != 2:
            raise ValueError("bending must be two laws: (about a1, about a2)")
        check_law(self.bending[0], "bending[0] (about a1)")
        check_law(self.bending[1], "bending[1] (about a2)")
        check_law(self.torsion, "torsion (about a3)")


@dataclass
class RodSolution:
    """A forward solution.

    Attributes
    ----------
    s : ndarray of shape (n,)
    positions : ndarray of shape (n, 3)
    frames : ndarray of shape (n, 3, 3)
        Columns a1, a2, a3 (global components).
    tip_position : ndarray of shape (3,)
    moment, curvature : ndarray of shape (n, 3)
        Body components on (a1, a2, a3).
    model : str
        ``"planar-xy"`` (the model used).
    error_estimate : float
    """

    s: np.ndarray
    positions: np.ndarray
    frames: np.ndarray
    tip_position: np.ndarray
    moment: np.ndarray
    curvature: np.ndarray
    model: str
    error_estimate: float
    planar: PlanarSolution | None = None


def solve_forward(rod: Rod, force: Any = (0, 0, 0), moment: Any = (0, 0, 0),
                  follower: bool = False, *, rtol: float = 1e-10, atol: float = 1e-12,
                  stations: int | np.ndarray = 101) -> RodSolution:
    """Shape of the rod under a tip wrench (planar loads in the x-y plane so far).

    Loads in the x-y plane (Fz = 0, Mx = My = 0) use the planar model about a2.
    Other loads need the 3-D model, which is not implemented yet: they raise
    NotImplementedError rather than return a wrong answer.
    """
    f = _vector3(force, "force")
    m = _vector3(moment, "moment")
    if f[2] != 0 or m[0] != 0 or m[1] != 0:
        raise NotImplementedError(
            "only loads in the x-y plane (force z = 0, moment x = y = 0) are supported so far: "
            "the 3-D rod solver is not implemented yet")
    sol = solve_planar(rod.bending[1], rod.length, f, float(m[2]), follower=follower, rtol=rtol,
                       atol=atol, stations=stations)
    n = sol.s.size
    c, s = np.cos(sol.theta), np.sin(sol.theta)
    frames = np.zeros((n, 3, 3))
    frames[:, :, 0] = np.stack([-s, c, np.zeros(n)], axis=1)  # a1
    frames[:, 2, 1] = 1.0  # a2 = z
    frames[:, :, 2] = np.stack([c, s, np.zeros(n)], axis=1)  # a3 = tangent
    mom = np.zeros((n, 3))
    mom[:, 1] = sol.moment
    kap = np.zeros((n, 3))
    kap[:, 1] = sol.curvature
    return RodSolution(s=sol.s, positions=sol.positions, frames=frames,
                       tip_position=sol.positions[-1].copy(), moment=mom, curvature=kap,
                       model="planar-xy", error_estimate=sol.error_estimate, planar=sol)
