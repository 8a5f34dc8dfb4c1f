"""Output paths are checked by really creating a file, not by permission bits alone: root
passes ``os.access`` everywhere, also where a write fails (pseudo file systems, read-only
mounts), and the failure must come before the work, naming the option."""

from __future__ import annotations

import io
import json
from pathlib import Path

import pytest

from rodlaw.core import check_output
from rodlaw.study.cli import main

PROC = Path("/proc")
needs_proc = pytest.mark.skipif(not (PROC / "self").exists(), reason="needs Linux's /proc")


@needs_proc
@pytest.mark.parametrize("folder", [True, False])
def test_a_pseudo_file_system_is_not_writable(folder: bool) -> None:
    with pytest.raises(ValueError, match="no permission to write in '/proc'"):
        check_output(PROC / "rodlaw-out", name="--out", folder=folder)


def test_a_writable_folder_passes_and_the_probe_is_removed(tmp_path: Path) -> None:
    assert check_output(tmp_path / "out", name="--out", folder=True) == tmp_path / "out"
    assert list(tmp_path.iterdir()) == []


def test_the_probe_failing_is_refused(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import os

    real_open = os.open

    def refuse(path: object, *args: object, **kwargs: object) -> int:
        if ".rodlaw-probe-" in os.fspath(path):  # type: ignore[arg-type]
            raise PermissionError("read-only file system")
        return real_open(path, *args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(os, "open", refuse)
    with pytest.raises(ValueError, match="choose a writable location"):
        check_output(tmp_path / "x.npz", name="--save", folder=False)


@needs_proc
@pytest.mark.parametrize("argv", [
    ["study", "--out", "/proc/rodlaw-study", "--no-render"],
    ["lattice", "--force", "0,0.004,0", "--save", "/proc/rodlaw.npz"],
])
def test_the_cli_refuses_before_work(argv: list[str], capsys: pytest.CaptureFixture[str]
                                     ) -> None:
    buf = io.StringIO()
    assert main([*argv, "--json"], out=buf) == 1
    obj = json.loads(buf.getvalue())
    assert obj["parameter"] in ("--out", "--save") and "/proc" in obj["error"]
