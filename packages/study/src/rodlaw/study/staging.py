"""Staging of the study's output folder: built beside its final place, renamed into it whole.

The folder is built in a temporary sibling (``.<name>.partial-*``) and renamed into place only
when every file is written (:meth:`Staging.commit`), so a failed run leaves a previous result
untouched and no partial folder behind (:meth:`Staging.discard`). The mechanism is rodlaw's one
atomic writer, :class:`rodlaw.core.AtomicFolder`; this module names it for the study.
"""

from __future__ import annotations

from rodlaw.core import AtomicFolder

__all__ = ["Staging"]

#: The study's output folder in the making (:class:`rodlaw.core.AtomicFolder`).
Staging = AtomicFolder
