"""rodlaw.core.files: a file or folder is written whole or not at all, whatever fails."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from rodlaw.core import AtomicFolder, atomic_file, write_text_atomic


class Boom(Exception):
    pass


def _entries(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def test_atomic_file_writes_and_keeps_the_suffix(tmp_path: Path) -> None:
    out = tmp_path / "chart.PNG"
    with atomic_file(out) as tmp:
        assert tmp.parent == tmp_path and tmp.suffix == ".png" and tmp.name.startswith(".")
        assert tmp.exists() and not out.exists()  # nothing at the final name until done
        tmp.write_bytes(b"data")
    assert out.read_bytes() == b"data"
    assert _entries(tmp_path) == ["chart.PNG"]


@pytest.mark.parametrize("error", [Boom, KeyboardInterrupt, OSError])
def test_a_failure_leaves_the_previous_file_and_no_temporary(tmp_path: Path,
                                                             error: type[BaseException]) -> None:
    out = tmp_path / "result.json"
    out.write_text("previous")
    with pytest.raises(error), atomic_file(out) as tmp:
        tmp.write_text("half")
        raise error("stop")
    assert out.read_text() == "previous"
    assert _entries(tmp_path) == ["result.json"]


def test_parents_are_created_and_removed_again_on_failure(tmp_path: Path) -> None:
    out = tmp_path / "a" / "b" / "file.txt"
    with pytest.raises(Boom), atomic_file(out, parents=True):
        raise Boom
    assert _entries(tmp_path) == []
    write_text_atomic(out, "x\r\ny", parents=True)
    assert out.read_bytes() == b"x\r\ny"  # newlines as given


def test_a_missing_folder_is_an_os_error_without_parents(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError), atomic_file(tmp_path / "no" / "f.txt"):
        pass
    assert _entries(tmp_path) == []


def test_the_file_mode_follows_the_umask(tmp_path: Path) -> None:
    old = os.umask(0o027)
    try:
        write_text_atomic(tmp_path / "f.txt", "x")
    finally:
        os.umask(old)
    assert (tmp_path / "f.txt").stat().st_mode & 0o777 == 0o640


def test_atomic_folder_replaces_a_previous_folder_whole(tmp_path: Path) -> None:
    final = tmp_path / "out"
    final.mkdir()
    (final / "old.txt").write_text("old")
    with AtomicFolder(final) as tmp:
        (tmp / "new.txt").write_text("new")
        assert _entries(final) == ["old.txt"]  # untouched until the swap
    assert _entries(final) == ["new.txt"]
    assert _entries(tmp_path) == ["out"]  # no temporary or old folder left


@pytest.mark.parametrize("error", [Boom, KeyboardInterrupt])
def test_a_failed_folder_leaves_the_previous_one(tmp_path: Path,
                                                 error: type[BaseException]) -> None:
    final = tmp_path / "out"
    final.mkdir()
    (final / "old.txt").write_text("old")
    with pytest.raises(error), AtomicFolder(final) as tmp:
        (tmp / "new.txt").write_text("new")
        raise error
    assert _entries(final) == ["old.txt"]
    assert _entries(tmp_path) == ["out"]


def test_commit_and_discard_by_hand(tmp_path: Path) -> None:
    folder = AtomicFolder(tmp_path / "deep" / "out")  # parents are created
    (folder.tmp / "b").write_text("")
    (folder.tmp / "a").write_text("")
    assert folder.commit() == ["a", "b"]
    with pytest.raises(RuntimeError, match="already committed"):
        folder.commit()
    other = AtomicFolder(tmp_path / "deep" / "out")
    other.discard()
    assert _entries(tmp_path / "deep") == ["out"]
    assert _entries(tmp_path / "deep" / "out") == ["a", "b"]


def test_a_failed_swap_restores_the_previous_folder(tmp_path: Path,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    final = tmp_path / "out"
    final.mkdir()
    (final / "old.txt").write_text("old")
    folder = AtomicFolder(final)
    real = os.rename

    def fail_second(src: object, dst: object) -> None:
        if Path(os.fspath(src)) == folder.tmp:  # type: ignore[arg-type]
            raise OSError("disk gone")
        real(src, dst)  # type: ignore[arg-type]

    monkeypatch.setattr(os, "rename", fail_second)
    with pytest.raises(OSError, match="disk gone"), folder:
        pass
    monkeypatch.undo()
    assert _entries(final) == ["old.txt"]
    assert _entries(tmp_path) == ["out"]
