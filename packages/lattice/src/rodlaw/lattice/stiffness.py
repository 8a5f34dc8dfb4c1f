"""Bending- and torsional-stiffness references of a cantilever lattice (reported, never assumed).

Under a small pure tip moment about a principal axis (a1, a2: bending; a3: torsion):

- ``EI_interior`` (``GJ_interior`` about a3): section moment over section-frame curvature
  (twist rate), averaged over the cuts away from the clamp and the tip (the homogenized
  stiffness);
- ``EI_tip_deflection = M L^2 / (2 delta)``, delta the tip deflection (bending only);
- ``EI_tip_rotation = M L / theta`` (``GJ_tip_rotation``), theta the rotation of the tip frame.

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

# body axis index, global axis of the lever arm (bending) or -1 (torsion), moment direction
_AXES = {"a1": (0, 2, 1), "a2": (1, 1, 2), "a3": (2, -1, 0)}


def stiffness_references(
    lattice: Lattice,
    axis: str = "a2",
    rotation: float = 1e-4,
    margin: int | None = None,
    **solve_kw: Any,
) -> dict[str, float]:
    """Bending stiffness of a cantilever three ways, or its torsional stiffness two ways.

    Parameters
    ----------
    lattice : Lattice
        A cantilever (``Lattice.cantilever``).
    axis : {"a2", "a1", "a3"}
        Bending about a2 (moment along +z, the in-plane case) or a1 (moment along +y), or
        twisting about a3 (moment along +x).
    rotation : float
        Target tip rotation (rad) that sets the small moment
        ``M = rotation * EI_guess / L`` (the linear regime), > 0.
    margin : int, optional
        Cuts excluded at each end from the interior average (default
        ``max(2, cells // 5)``).
    **solve_kw
        Passed to :func:`solve_static`.

    Returns
    -------
    dict
        About a1 or a2: ``EI_interior``, ``EI_tip_deflection``, ``EI_tip_rotation``
        (moment x length units), ``moment`` (the tip moment applied), ``interior_spread``
        (max relative deviation of the per-cut ratio over the interior cuts). About a3:
        ``GJ_interior`` (section twisting moment over section-frame twist rate, the body
        component about a3, mean over the interior cuts), ``GJ_tip_rotation``
        (``M L / theta``, theta the tip frame's rotation angle), ``moment``,
        ``interior_spread`` (a pure twist has no tip deflection).
    """
    if axis not in _AXES:
        raise ValueError(f"axis must be 'a1', 'a2' or 'a3', got {axis!r}")
    if not (isinstance(rotation, int | float) and np.isfinite(rotation) and 0 < rotation <= 1):
        raise ValueError(f"rotation must be a small tip rotation in (0, 1] rad (the linear "
                         f"regime; e.g. 1e-4), got {rotation!r}")
    if lattice.cells is None or lattice.section is None:
        raise ValueError("stiffness_references needs a cantilever lattice")
    cells = lattice.cells
    if margin is None:
        margin = max(2, cells // 5)
    if cells - 2 * margin < 1:
        raise ValueError(f"cells={cells} is too short for margin={margin} at both ends "
                         f"(need cells >= {2 * margin + 1})")
    body, arm, direction = _AXES[axis]
    length = float(lattice.length)  # type: ignore[arg-type]
    # a rough guess of EI (GJ: the polar sum) only sets the size of the moment
    section = lattice.nodes[lattice.layers[1]]  # type: ignore[index]
    lever = section[:, arm] if arm >= 0 else np.linalg.norm(section[:, 1:], axis=1)
    ei_guess = float(np.mean(lattice.stiffness)) * float(np.sum(lever**2)) * lattice.spacing
    m = rotation * max(ei_guess, 1e-12) / length
    moment = np.zeros(3)
    moment[direction] = m
    eq = solve_static(lattice, TipLoad(moment=moment), **solve_kw)
    _, kappa = eq.section_curvature()
    res = eq.section_resultants()
    inner = slice(margin, cells - margin)
    ratio = res.moment_body[inner, body] / kappa[inner, body]
    ei_interior = float(np.mean(ratio))
    theta = float(np.linalg.norm(rotation_vector(eq.section_frames().rotations[-1])))
    spread = float(np.max(np.abs(ratio / ei_interior - 1.0)))
    if axis == "a3":
        return {"GJ_interior": ei_interior, "GJ_tip_rotation": m * length / theta,
                "moment": m, "interior_spread": spread}
    tip = eq.tip_displacement
    delta = abs(tip[1] if axis == "a2" else tip[2])
    return {
        "EI_interior": ei_interior,
        "EI_tip_deflection": float(m * length**2 / (2.0 * delta)),
        "EI_tip_rotation": m * length / theta,
        "moment": m,
        "interior_spread": spread,
    }
