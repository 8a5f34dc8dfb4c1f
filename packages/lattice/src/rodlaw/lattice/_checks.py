"""Input validation shared by the lattice modules (private).

The 3-vector check is :func:`rodlaw.core.vector3`, shared by every rodlaw package.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from rodlaw.core import vector3

#: Largest magnitude of any input the solve multiplies and squares: node coordinates, spacing,
#: stiffness, stiffness x rest length (the force that stretches a spring by 100 %), and tip
#: forces and moments. The solve forms norms (sums of squares over up to ~1e8 degrees of
#: freedom) and products of these numbers; float64 spans about 1e-308 to 1e308, so inputs
#: within [MIN_MAGNITUDE, MAX_MAGNITUDE] keep every such product and sum of squares finite and
#: nonzero with a wide margin. Outside that range the arithmetic would overflow (or underflow)
#: and the result hold infinities, NaN or a "converged" state where nothing was solved.
MAX_MAGNITUDE = 1e100
#: Smallest magnitude of the inputs above that must be nonzero (see :data:`MAX_MAGNITUDE`).
MIN_MAGNITUDE = 1e-100


def load_vector3(value: object, name: str) -> np.ndarray:
    """A finite 3-vector whose magnitude is at most :data:`MAX_MAGNITUDE`, or ValueError."""
    return vector3(value, name, max_norm=MAX_MAGNITUDE,
                   why="larger loads overflow the solve's norms and products")


def magnitude_range(value: float, name: str, what: str = "") -> float:
    """Check ``MIN_MAGNITUDE <= value <= MAX_MAGNITUDE`` for a positive number, or ValueError."""
    if not MIN_MAGNITUDE <= value <= MAX_MAGNITUDE:
        raise ValueError(
            f"{name}{what} must lie in [{MIN_MAGNITUDE:g}, {MAX_MAGNITUDE:g}] (beyond, the "
            f"solve's products and sums of squares overflow or underflow), got {value:.3g}")
    return value


def positive_int(value: object, name: str, minimum: int) -> int:
    """Return ``value`` as an int >= ``minimum``, or raise ValueError naming the valid range."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    if value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value}")
    return int(value)


def positive_float(value: object, name: str, *, allow_zero: bool = False) -> float:
    """Return ``value`` as a finite float > 0 (or >= 0), or raise ValueError."""
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}") from exc
    if not math.isfinite(x) or x < 0 or (x == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be a finite number {bound}, got {value!r}")
    return x


def unit_interval(value: object, name: str, hint: str = "", why: str = "") -> float:
    """Return ``value`` as a float in the open interval (0, 1), or ValueError naming it."""
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        x = math.nan
    if not 0.0 < x < 1.0:
        raise ValueError(f"{name} must lie in (0, 1){hint}, got {value!r}{why}")
    return x


#: Why a relative force tolerance must lie in (0, 1) (appended to the error message).
RTOL_WHY = (": the solve converges when |R| <= atol + rtol |f_ext| (atol >= 0 absolute, rtol "
            "relative), and rtol >= 1 would pass the unloaded state off as the equilibrium of "
            "any load")


def rtol_value(value: object, example: str = "1e-10") -> float:
    """A relative force tolerance in (0, 1), or ValueError naming rtol, --rtol and the range."""
    return unit_interval(value, "rtol", f" (--rtol; e.g. {example})", RTOL_WHY)


def section_shape(value: object) -> tuple[int, int]:
    """Validate a cross-section given as (ny, nz) nodes across."""
    if isinstance(value, str) or not isinstance(value, Sequence) or len(value) != 2:
        raise ValueError(f"section must be (ny, nz), two integers >= 2, got {value!r}")
    ny = positive_int(value[0], "section[0] (ny, nodes across y)", 2)
    nz = positive_int(value[1], "section[1] (nz, nodes across z)", 2)
    return ny, nz
