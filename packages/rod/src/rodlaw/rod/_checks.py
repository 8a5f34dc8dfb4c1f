"""Input checks and the warning class shared by the rod modules (forward and inverse).

The 3-vector check is :func:`rodlaw.core.vector3` (public here as ``rodlaw.rod.vector3``),
shared by every rodlaw package.
"""

from __future__ import annotations

import math

import numpy as np

from rodlaw.core import vector3 as vector3  # re-exported: the rod modules' check


class RodWarning(UserWarning):
    """A warning that rodlaw.rod raises on purpose."""


#: Range of lengths and stiffnesses the solvers accept: products such as |F| L^2 / EI stay
#: far from overflow and underflow inside it.
SCALE_RANGE = (1e-100, 1e100)

#: Largest dimensionless loads |F| L^2 / EI and |M| L / EI (the latter is the tip rotation
#: of a pure moment, in rad): far beyond anything a solver resolves, and far from overflow.
LOAD_LIMIT = 1e12


def check_scales(length: float, stiffness: dict[str, float], force: np.ndarray,
                 moment: np.ndarray) -> None:
    """Refuse magnitudes whose products overflow or underflow, before any work.

    Parameters
    ----------
    length : float
        Rod length L.
    stiffness : dict of str to float
        Each law's name and its stiffness at zero curvature (force x length^2); values that
        are not positive (a law that is not stiff at zero) are left to the solvers.
    force, moment : ndarray of shape (3,)
        Tip force and moment (already checked finite).

    Raises
    ------
    ValueError
        Naming the parameter, its value and the valid range.
    """
    lo, hi = SCALE_RANGE
    if not (math.isfinite(length) and lo <= length <= hi):
        raise ValueError(f"length must be a finite number in [{lo:g}, {hi:g}], got {length!r}")
    positive = []
    for name, k in stiffness.items():
        if not math.isfinite(k):
            raise ValueError(f"{name}: the stiffness at zero curvature must be finite, got {k!r}")
        if k > 0:
            if not lo <= k <= hi:
                raise ValueError(f"{name}: the stiffness at zero curvature must lie in "
                                 f"[{lo:g}, {hi:g}], got {k:.6g}")
            positive.append(k)
    if not positive:
        return
    # dimensionless loads in logarithms: the products themselves may overflow
    soft = min(positive)
    for name, value, power in (("force", force, 2), ("moment", moment, 1)):
        big = float(np.max(np.abs(value)))
        if big == 0:
            continue
        size = math.log10(big) + 0.5 * math.log10(float(np.sum((value / big) ** 2)))
        ratio = size + power * math.log10(length) - math.log10(soft)
        if ratio > math.log10(LOAD_LIMIT):
            what = "|F| L^2 / EI" if name == "force" else "|M| L / EI"
            raise ValueError(
                f"{name} is too large for this rod: {what} = 10^{ratio:.1f} (EI = {soft:.3g}, "
                f"the smallest stiffness at zero curvature; L = {length:.3g}) must be at most "
                f"{LOAD_LIMIT:g}; reduce the {name}")
