"""Strict JSON: the one sanitizer behind every JSON document rodlaw writes.

:func:`json_ready` makes a JSON-ready copy of nested results (``--json`` on stdout,
``result.json``, ``metrics.json``, the bench's JSON): numpy scalars and arrays become Python
numbers and lists, paths become strings, and non-finite floats (NaN, +-infinity, which JSON does
not have) become ``null``, recursively. :func:`json_text` dumps the result with
``allow_nan=False``, so a non-finite number that slipped through is an error here rather than
invalid JSON downstream. A file format of rodlaw's own that stores NaN on purpose (the lattice's
``.npz`` metadata) passes ``finite=False`` and keeps them.
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np

__all__ = ["json_ready", "json_text"]


def json_ready(obj: Any, *, finite: bool = True) -> Any:
    """A JSON-ready copy of ``obj``, with every non-finite float replaced by None.

    Parameters
    ----------
    obj : Any
        Nested dicts, lists and tuples of numbers, strings, booleans, None, numpy scalars and
        arrays, and paths. Other objects become their ``str``.
    finite : bool
        Replace NaN and +-infinity by None (strict JSON). False keeps them, for a format that
        reads them back with :func:`json.loads` (which accepts ``NaN`` and ``Infinity``).

    Returns
    -------
    Any
        Dicts (with string keys), lists, ``int``, ``float``, ``str``, ``bool`` and None only.

    Examples
    --------
    >>> json_ready({"a": np.float64(1.5), "b": [np.nan, np.int64(2)], 3: np.ones(2)})
    {'a': 1.5, 'b': [None, 2], '3': [1.0, 1.0]}
    """
    if isinstance(obj, dict):
        return {str(k): json_ready(v, finite=finite) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_ready(v, finite=finite) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_ready(obj.tolist(), finite=finite)
    if isinstance(obj, np.generic):
        return json_ready(obj.item(), finite=finite)
    if isinstance(obj, bool | int | str) or obj is None:
        return obj
    if isinstance(obj, float):
        return obj if (math.isfinite(obj) or not finite) else None
    if isinstance(obj, complex):
        return json_ready([obj.real, obj.imag], finite=finite)
    return str(obj)  # paths (PurePath) and anything else: its text


def json_text(obj: Any, *, indent: int | None = None) -> str:
    """Strict JSON (no NaN or Infinity) of ``json_ready(obj)``.

    Parameters
    ----------
    obj : Any
        See :func:`json_ready`.
    indent : int or None
        As :func:`json.dumps`.

    Returns
    -------
    str
        One JSON document, without a trailing newline.
    """
    return json.dumps(json_ready(obj), indent=indent, allow_nan=False)
