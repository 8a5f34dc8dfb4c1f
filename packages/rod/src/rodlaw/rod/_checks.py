"""Input checks shared by the rod modules."""

from __future__ import annotations

from typing import Any

import numpy as np


def vector3(value: Any, name: str) -> np.ndarray:
    """``value`` as a float array of shape (3,); ValueError naming ``name`` otherwise.

    The check every rodlaw function taking a force, moment or point applies (public as
    ``rodlaw.rod.vector3`` so that the other packages give the same message).
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be 3 finite numbers (x, y, z), got {value!r}") from None
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be 3 finite numbers (x, y, z), got {value!r}")
    return arr
