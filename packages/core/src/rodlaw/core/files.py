"""Files written whole or not at all, and output paths checked before any work.

Every file rodlaw writes goes through :func:`atomic_file` (or :func:`write_text_atomic`): it is
written under a temporary name in its own folder and renamed onto its final name only when
complete, so a failure (an exception, a full disk, Ctrl-C) leaves a previous file untouched and
no partial file behind. A folder of results goes through :class:`AtomicFolder` the same way:
built beside its final place and swapped into it whole.

:func:`check_output` answers, before any work starts, whether an output path can be written: a
file where a folder is needed (or the other way round), a parent that is a file, no permission.

Errors of the file system (:class:`OSError`) pass through unchanged; the caller, who knows
which parameter named the path, words the message.
"""

from __future__ import annotations

import contextlib
import os
import secrets
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from types import TracebackType

__all__ = ["AtomicFolder", "atomic_file", "check_output", "write_text_atomic"]


def _fresh_name(path: Path, tag: str, suffix: str = "") -> Path:
    return path.with_name(f".{path.name}.{tag}-{secrets.token_hex(4)}{suffix}")


def _make_parents(folder: Path) -> list[Path]:
    """Create the missing folders down to ``folder``; return them, outermost first."""
    missing = [p for p in (folder, *folder.parents) if not p.exists()]
    created: list[Path] = []
    try:
        for p in reversed(missing):
            p.mkdir()
            created.append(p)
    except BaseException:
        _remove_folders(created)
        raise
    return created


def _remove_folders(created: list[Path]) -> None:
    for p in reversed(created):
        with contextlib.suppress(OSError):
            p.rmdir()


@contextmanager
def atomic_file(path: str | os.PathLike[str], *, parents: bool = False) -> Iterator[Path]:
    """Yield a new empty temporary file beside ``path``; rename it onto ``path`` on success.

    Parameters
    ----------
    path : path-like
        The file to write. Its folder must exist unless ``parents``.
    parents : bool
        Create the missing folders above ``path`` (removed again if the write fails).

    Yields
    ------
    Path
        The temporary file, in ``path``'s folder, named ``.<name>.tmp-<hex><suffix>``: it keeps
        ``path``'s suffix (in lower case) for writers that pick the format by suffix. It is
        created with mode 0o666 less the umask, as a plain ``open`` would.

    Raises
    ------
    OSError
        The folder cannot be written or the rename fails; nothing is left behind.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "a.txt"
    >>> with atomic_file(out) as tmp:
    ...     _ = tmp.write_text("whole")
    >>> out.read_text()
    'whole'
    """
    p = Path(path)
    created = _make_parents(p.parent) if parents and str(p.parent) else []
    tmp = _fresh_name(p, "tmp", p.suffix.lower())
    try:
        os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
    except BaseException:
        _remove_folders(created)
        raise
    try:
        yield tmp
        os.replace(tmp, p)
    except BaseException:
        tmp.unlink(missing_ok=True)
        _remove_folders(created)
        raise


def write_text_atomic(path: str | os.PathLike[str], text: str, *,
                      parents: bool = False) -> Path:
    """Write ``text`` (UTF-8, newlines as given) to ``path`` through :func:`atomic_file`.

    Parameters
    ----------
    path : path-like
        The file to write.
    text : str
        Its whole content.
    parents : bool
        Create missing folders above ``path``.

    Returns
    -------
    Path
        ``path``.
    """
    p = Path(path)
    with atomic_file(p, parents=parents) as tmp, open(tmp, "w", encoding="utf-8",
                                                     newline="") as fh:
        fh.write(text)
    return p


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


class AtomicFolder:
    """A folder built beside its final place and swapped into it whole.

    The temporary sibling ``.<name>.partial-<hex>`` is created at once (with mode 0o777 less
    the umask); write the files into :attr:`tmp`, then :meth:`commit` renames it onto
    :attr:`final` (a previous folder is moved aside first and deleted only after the swap) or
    :meth:`discard` removes it, leaving a previous folder as it was. Used as a context manager
    it yields :attr:`tmp` and commits on success, discards on any exception.

    Parameters
    ----------
    final : path-like
        The folder to create or replace.
    parents : bool
        Create missing folders above ``final`` (they are not removed again).

    Raises
    ------
    OSError
        The temporary folder cannot be created (the caller words the message).
    """

    def __init__(self, final: str | os.PathLike[str], *, parents: bool = True) -> None:
        self.final = Path(final)
        parent = self.final.parent if str(self.final.parent) else Path(".")
        if parents:
            parent.mkdir(parents=True, exist_ok=True)
        self.tmp = _fresh_name(parent / self.final.name, "partial")
        self.tmp.mkdir(mode=0o777 & ~_umask())
        self._done = False

    def commit(self) -> list[str]:
        """Rename the folder onto :attr:`final`; return the names of its entries, sorted."""
        if self._done:
            raise RuntimeError(f"the folder for {str(self.final)!r} was already committed "
                               "or discarded")
        names = sorted(p.name for p in self.tmp.iterdir())
        old = _fresh_name(self.final, "old") if self.final.exists() else None
        if old is not None:
            os.rename(self.final, old)
        try:
            os.rename(self.tmp, self.final)
        except BaseException:
            if old is not None and not self.final.exists():
                os.rename(old, self.final)
            raise
        self._done = True
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
        return names

    def discard(self) -> None:
        """Remove the temporary folder and everything in it (a failed run)."""
        self._done = True
        shutil.rmtree(self.tmp, ignore_errors=True)

    def __enter__(self) -> Path:
        return self.tmp

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if self._done:
            return
        if kind is not None:
            self.discard()
            return
        try:
            self.commit()
        except BaseException:
            self.discard()
            raise


def _nearest_existing(path: Path) -> Path:
    p = Path(os.path.abspath(path))
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def _can_create_in(folder: Path) -> bool:
    """Whether a file can really be created in ``folder``: a probe file, removed at once.

    ``os.access`` answers yes to root everywhere, also on read-only mounts and in pseudo file
    systems such as /proc, where the write would fail only after the work.
    """
    probe = folder / f".rodlaw-probe-{secrets.token_hex(4)}"
    try:
        os.close(os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600))
    except OSError:
        return False
    with contextlib.suppress(OSError):
        os.unlink(probe)
    return True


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
