"""Input checks every rodlaw package applies the same way.

:func:`vector3` is the check of every force, moment, point or direction argument: one message,
whichever package raises it (lattice, rod, the study's scene file, the command line).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

__all__ = ["vector3"]


def vector3(value: object, name: str, *, max_norm: float | None = None,
            why: str = "", error: type[ValueError] = ValueError) -> np.ndarray:
    """``value`` as a finite float array of shape (3,), or an error naming ``name``.

    Parameters
    ----------
    value : array-like of 3 numbers
        Booleans and strings are refused (``[true, 0, 0]`` in a scene file is a typo, not 1).
    name : str
        The parameter's name, which starts the message.
    max_norm : float, optional
        Largest accepted Euclidean norm (computed without overflow for components near 1e308).
    why : str
        Said after the norm limit in the message, e.g. ``"larger loads overflow the solve"``.
    error : subclass of ValueError
        The exception raised (e.g. a scene's ``SceneError``).

    Returns
    -------
    ndarray of shape (3,)
        A new float array.

    Raises
    ------
    ValueError (or ``error``)
        Not 3 numbers, not finite, or beyond ``max_norm``.

    Examples
    --------
    >>> vector3((0, 1, 2), "force")
    array([0., 1., 2.])
    >>> vector3((0, 1), "force")
    Traceback (most recent call last):
    ...
    ValueError: force must be 3 finite numbers (x, y, z), got (0, 1)
    """
    def bad() -> ValueError:  # the message (with the value's repr) only on failure
        return error(f"{name} must be 3 finite numbers (x, y, z), got {value!r}")

    if isinstance(value, str | bytes) or (
            isinstance(value, Sequence) and any(isinstance(v, bool | str | bytes)
                                                for v in value)):
        raise bad()
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise bad() from None
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise bad()
    if max_norm is not None:
        size = math.hypot(*arr.tolist())
        if not size <= max_norm:
            because = f" ({why})" if why else ""
            raise error(f"{name} must have magnitude at most {max_norm:g}{because}, got "
                        f"|{name}| = {size:.3g}")
    return arr
