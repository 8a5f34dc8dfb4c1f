"""Output helpers shared by the study package: strict JSON and output-path checks.

:func:`json_ready` is the one sanitizer for everything rodlaw writes as JSON (``--json`` on
stdout, ``result.json``, ``metrics.json``): numpy scalars and arrays become Python numbers and
lists, paths become strings, and non-finite floats (NaN, +-infinity, which JSON does not have)
become ``null``, recursively. :func:`json_text` dumps the result with ``allow_nan=False``, so a
non-finite number that slipped through is an error here rather than invalid JSON downstream.

:func:`check_output` checks an output path before any work starts: a file where a folder is
needed (or the other way round), a parent that is a file, no permission to write where the
output would be created.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
from pathlib import Path, PurePath
from typing import Any

import numpy as np

__all__ = ["check_output", "json_ready", "json_text"]


def json_ready(obj: Any) -> Any:
    """A JSON-ready copy of ``obj``, with every non-finite float replaced by None.

    Parameters
    ----------
    obj : Any
        Nested dicts, lists and tuples of numbers, strings, booleans, None, numpy scalars and
        arrays, and paths. Other objects become their ``str``.

    Returns
    -------
    Any
        Dicts (with string keys), lists, ``int``, ``float`` (finite), ``str``, ``bool`` and
        None only.
    """
    if isinstance(obj, dict):
        return {str(k): json_ready(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_ready(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_ready(obj.tolist())
    if isinstance(obj, np.generic):
        return json_ready(obj.item())
    if isinstance(obj, bool) or obj is None or isinstance(obj, str):
        return obj
    if isinstance(obj, int):
        return obj
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, complex):
        return json_ready([obj.real, obj.imag])
    if isinstance(obj, PurePath):
        return str(obj)
    return str(obj)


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


def _nearest_existing(path: Path) -> Path:
    p = Path(os.path.abspath(path))
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def check_output(path: str | os.PathLike[str], *, name: str, folder: bool,
                 into: bool = False) -> Path:
    """Check, before any work, that ``path`` can be written; return it as a Path.

    Parameters
    ----------
    path : path-like
        The output file or folder.
    name : str
        The parameter's name in messages (e.g. ``"out"``); the message starts with it.
    folder : bool
        True if ``path`` is a folder (created, or replaced whole beside itself), False if a
        file (written beside itself and renamed into place).
    into : bool
        With ``folder``: files are written into an existing folder (it must be writable);
        otherwise a folder is replaced from beside itself (its parent must be writable).

    Returns
    -------
    Path

    Raises
    ------
    ValueError
        ``path`` is empty, exists as the wrong kind (a file where a folder is needed or a
        folder where a file is), lies below a file, or the folder it would be written in is
        not writable. The message starts with ``name`` and says what to change.
    """
    text = os.fspath(path)
    if not str(text).strip():
        raise ValueError(f"{name} must name a {'folder' if folder else 'file'}, got an empty "
                         "path")
    p = Path(text)
    kind = "folder" if folder else "file"
    if folder and p.exists() and not p.is_dir():
        raise ValueError(f"{name} {text!r} exists and is a file, not a folder: choose a folder "
                         "name (new, or one rodlaw wrote before)")
    if not folder and p.is_dir():
        raise ValueError(f"{name} {text!r} is a folder; name a file inside it instead")
    anc = _nearest_existing(p.parent)
    if not anc.is_dir():
        raise ValueError(f"{name} {text!r}: {str(anc)!r} is a file, so the {kind} cannot be "
                         "created below it; choose another location")
    target = p if (folder and into and p.is_dir()) else anc
    if not os.access(target, os.W_OK | os.X_OK) or not _can_create_in(target):
        raise ValueError(f"{name} {text!r}: no permission to write in {str(target)!r}; choose "
                         "a writable location")
    return p


def _can_create_in(folder: Path) -> bool:
    """Whether a file can really be created in ``folder``: a probe file, removed at once.

    ``os.access`` answers yes to root everywhere, also on read-only mounts and in pseudo file
    systems such as /proc, where the write would fail only after the work.
    """
    try:
        fd, probe = tempfile.mkstemp(prefix=".rodlaw-probe-", dir=folder)
    except OSError:
        return False
    os.close(fd)
    with contextlib.suppress(OSError):
        os.unlink(probe)
    return True
