"""rodlaw-core: what every rodlaw package shares, implemented once.

- :mod:`rodlaw.core.files`: files and folders written whole or not at all
  (:func:`atomic_file`, :func:`write_text_atomic`, :class:`AtomicFolder`) and output paths
  checked before any work (:func:`check_output`);
- :mod:`rodlaw.core.jsonio`: strict JSON (:func:`json_ready`, :func:`json_text`);
- :mod:`rodlaw.core.checks`: the finite 3-vector check (:func:`vector3`).

It imports numpy only and no other rodlaw package.
"""

from __future__ import annotations

from .checks import vector3
from .files import AtomicFolder, atomic_file, check_output, write_text_atomic
from .jsonio import json_ready, json_text

__all__ = ["AtomicFolder", "atomic_file", "check_output", "json_ready", "json_text", "vector3",
           "write_text_atomic"]
