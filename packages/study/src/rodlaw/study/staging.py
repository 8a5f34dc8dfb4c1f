"""Staging of the study's output folder: built beside its final place, renamed into it whole.

The folder is built in a temporary sibling (``.<name>.partial-*``) and renamed into place only
when every file is written (:meth:`Staging.commit`), so a failed run leaves a previous result
untouched and no partial folder behind (:meth:`Staging.discard`).
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

__all__ = ["Staging"]


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _swap_into_place(tmp: Path, final: Path) -> None:
    """Rename the finished folder onto ``final`` (moving a previous one aside first)."""
    if final.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{final.name}.old-", dir=final.parent))
        old.rmdir()
        os.rename(final, old)
        try:
            os.rename(tmp, final)
        except BaseException:
            os.rename(old, final)
            raise
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.rename(tmp, final)


class Staging:
    """The temporary folder beside ``final`` that becomes ``final`` when complete.

    Parameters
    ----------
    final : Path
        The output folder; its parent is created if needed.
    """

    def __init__(self, final: Path) -> None:
        self.final = Path(final)
        parent = self.final.parent if str(self.final.parent) else Path(".")
        parent.mkdir(parents=True, exist_ok=True)
        self.tmp = Path(tempfile.mkdtemp(prefix=f".{self.final.name}.partial-", dir=parent))
        os.chmod(self.tmp, 0o777 & ~_umask())  # mkdtemp makes it private

    def commit(self) -> list[str]:
        """Rename the folder onto ``final``; returns the names of its files."""
        files = sorted(p.name for p in self.tmp.iterdir())
        _swap_into_place(self.tmp, self.final)
        return files

    def discard(self) -> None:
        """Remove the temporary folder (a failed run)."""
        shutil.rmtree(self.tmp, ignore_errors=True)
