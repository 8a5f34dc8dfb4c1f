"""Input validation shared by the lattice modules (private)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


def vector3(value: object, name: str) -> np.ndarray:
    """Return ``value`` as a finite float array of shape (3,), or raise ValueError naming it."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be 3 finite numbers (x, y, z), got {value!r}") from exc
    if arr.shape != (3,):
        raise ValueError(f"{name} must be 3 finite numbers (x, y, z), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    return arr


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


def unit_interval(value: object, name: str) -> float:
    """Return ``value`` as a float in (0, 1)."""
    x = positive_float(value, name)
    if not x < 1.0:
        raise ValueError(f"{name} must lie in (0, 1), got {value!r}")
    return x


def section_shape(value: object) -> tuple[int, int]:
    """Validate a cross-section given as (ny, nz) nodes across."""
    if isinstance(value, str) or not isinstance(value, Sequence) or len(value) != 2:
        raise ValueError(f"section must be (ny, nz), two integers >= 2, got {value!r}")
    ny = positive_int(value[0], "section[0] (ny, nodes across y)", 2)
    nz = positive_int(value[1], "section[1] (nz, nodes across z)", 2)
    return ny, nz
