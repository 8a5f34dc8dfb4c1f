"""Bending-stiffness references of a cantilever lattice (reported, never assumed).

Under a small pure tip moment about a principal axis:

- ``EI_interior``: section moment over section-frame curvature, averaged over
  the cuts away from the clamp and the tip (the homogenized bending stiffness);
- ``EI_tip_deflection = M L^2 / (2 delta)``, delta the tip deflection;
- ``EI_tip_rotation = M L / theta``, theta the rotation of the tip frame.

They differ because the clamp is a boundary layer (DESIGN.md).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .geometry import Lattice
from .loads import TipLoad
from .rotations import rotation_vector
from .solve import solve_static

__all__ = ["stiffness_references"]

_AXES = {"a1": (0, 2), "a2": (1, 1)}  # body axis index, global axis of the lever arm


def stiffness_references(
    lattice: Lattice,
    axis: str = "a2",
    rotation: float = 1e-4,
    margin: int | None = None,
    **solve_kw: Any,
) -> dict[str, float]:
    """Bending stiffness of a cantilever three ways.

    Parameters
    ----------
    lattice : Lattice
        A cantilever (``Lattice.cantilever``).
    axis : {"a2", "a1"}
        Bending about a2 (moment along +z, the in-plane case) or a1 (moment along +y).
    rotation : float
        Target tip rotation (rad) that sets the small moment
        ``M = rotation * EI_guess / L`` (the linear regime).
    margin : int, optional
        Cuts excluded at each end from the interior average (default
        ``max(2, cells // 5)``).
    **solve_kw
        Passed to :func:`solve_static`.

    Returns
    -------
    dict
        ``EI_interior``, ``EI_tip_deflection``, ``EI_tip_rotation``, ``moment``,
        ``interior_spread`` (max relative deviation over the interior cuts).
    """
    if axis not in _AXES:
        raise ValueError(f"axis must be 'a1' or 'a2', got {axis!r}")
    if lattice.cells is None or lattice.section is None:
        raise ValueError("stiffness_references needs a cantilever lattice")
    cells = lattice.cells
    if margin is None:
        margin = max(2, cells // 5)
    if cells - 2 * margin < 1:
        raise ValueError(f"cells={cells} is too short for margin={margin} at both ends "
                         f"(need cells >= {2 * margin + 1})")
    body, arm = _AXES[axis]
    length = float(lattice.length)  # type: ignore[arg-type]
    # a rough guess of EI only sets the size of the moment
    lever = lattice.nodes[lattice.layers[1]][:, arm]  # type: ignore[index]
    ei_guess = float(np.mean(lattice.stiffness)) * float(np.sum(lever**2)) * lattice.spacing
    m = rotation * max(ei_guess, 1e-12) / length
    moment = np.zeros(3)
    moment[2 if axis == "a2" else 1] = m
    eq = solve_static(lattice, TipLoad(moment=moment), **solve_kw)
    _, kappa = eq.section_curvature()
    res = eq.section_resultants()
    inner = slice(margin, cells - margin)
    ratio = res.moment_body[inner, body] / kappa[inner, body]
    ei_interior = float(np.mean(ratio))
    tip = eq.tip_displacement
    delta = abs(tip[1] if axis == "a2" else tip[2])
    theta = float(np.linalg.norm(rotation_vector(eq.section_frames().rotations[-1])))
    return {
        "EI_interior": ei_interior,
        "EI_tip_deflection": float(m * length**2 / (2.0 * delta)),
        "EI_tip_rotation": m * length / theta,
        "moment": m,
        "interior_spread": float(np.max(np.abs(ratio / ei_interior - 1.0))),
    }
