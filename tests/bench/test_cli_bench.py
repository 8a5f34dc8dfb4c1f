"""``rodlaw bench`` through the ``rodlaw`` command line: bad input is one strict-JSON exit 1.

The command is rodlaw-bench's (:mod:`rodlaw.bench.cli`), found by rodlaw-study's command line
through the entry point ``bench`` of the group ``rodlaw.commands``. These are the bench rows of
the CLI contract (tests/study/test_cli_errors.py holds the other commands'): the parameter at
fault as the user spells it, nothing written, no traceback, nothing computed before the check.
"""

from __future__ import annotations

import io
import json
import time
from pathlib import Path
from typing import Any

import pytest

from rodlaw.study.cli import main


def strict_json(text: str) -> dict[str, Any]:
    """The one JSON object of ``text`` (one line, strict: NaN/Infinity are errors)."""
    assert text.endswith("\n") and text.count("\n") == 1, text

    def no_constants(name: str) -> Any:
        raise ValueError(f"not strict JSON: {name}")

    obj = json.loads(text, parse_constant=no_constants)
    assert isinstance(obj, dict)
    return obj


def run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    out = io.StringIO()
    code = main(argv, out=out)
    cap = capsys.readouterr()
    assert cap.out == ""  # nothing but ``out`` gets the result
    return code, out.getvalue(), cap.err


def test_the_entry_point_is_the_command_module() -> None:
    from importlib.metadata import entry_points

    import rodlaw.bench.cli

    (ep,) = entry_points(group="rodlaw.commands", name="bench")
    assert ep.load() is rodlaw.bench.cli
    for name in ("HELP", "DESCRIPTION", "add_arguments", "run"):
        assert hasattr(rodlaw.bench.cli, name)


# (argv with {afile}/{dir} placeholders, parameter, a word of the message)
BAD = [
    (["bench", "everything", "--quick"], "BENCH", "everything"),
    (["bench", "rod", "--quick", "--out", "{afile}"], "--out", "not a folder"),
    (["bench", "rod", "--quick", "--out", "{afile}/deeper"], "--out", "is a file"),
    (["bench", "rod", "--quick", "--workers", "0"], "--workers", ">= 1"),
    (["bench", "rod", "--quick", "--blas-threads", "x"], "--blas-threads", "integer"),
    (["bench", "rod", "--quick", "--baseline", "{dir}/none.csv"], "--baseline",
     "no such file"),
    (["bench", "rod", "--frobnicate"], "--frobnicate", "unrecognized"),
]


@pytest.mark.parametrize(("argv", "parameter", "word"), BAD,
                         ids=[" ".join(c[0])[:60] for c in BAD])
def test_bad_bench_input_is_one_json_object_and_exit_1(
        argv: list[str], parameter: str, word: str, tmp_path_factory: pytest.TempPathFactory,
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    files = tmp_path_factory.mktemp("bench_cli")
    (files / "afile").write_text("a file, not a folder")
    args = [a.replace("{afile}", str(files / "afile")).replace("{dir}", str(files))
            for a in argv]
    monkeypatch.chdir(tmp_path)
    code, text, err = run([*args, "--json"], capsys)
    obj = strict_json(text)
    assert code == 1 and "Traceback" not in err, err
    assert set(obj) == {"error", "parameter"} and obj["parameter"] == parameter, obj
    assert word.lower() in obj["error"].lower(), obj
    assert f"error: {obj['error']}" in err
    code, text, err = run(args, capsys)  # without --json: nothing on stdout, one error line
    assert code == 1 and text == "" and "Traceback" not in err
    assert err.strip().splitlines()[-1].startswith("error: ")
    assert not any(tmp_path.iterdir())  # nothing written by a refused command


def test_unwritable_out_is_refused_before_the_work(tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    import rodlaw.bench
    from rodlaw.core import files as _output

    calls: list[int] = []
    monkeypatch.setattr(rodlaw.bench, "bench_tasks", lambda *a, **k: calls.append(1) or [])
    monkeypatch.setattr(_output.os, "access", lambda path, mode: False)  # a read-only folder
    code, text, _ = run(["bench", "rod", "--quick", "--out", str(tmp_path / "ro"), "--json"],
                        capsys)
    obj = strict_json(text)
    assert code == 1 and obj["parameter"] == "--out" and "no permission" in obj["error"]
    assert calls == [] and not any(tmp_path.iterdir())


def test_unreachable_scheduler_is_a_quick_one_line_error(monkeypatch: pytest.MonkeyPatch,
                                                        capsys: pytest.CaptureFixture[str],
                                                        tmp_path: Path) -> None:
    from rodlaw.bench import sweep

    connect = sweep._connect
    monkeypatch.setattr(sweep, "_connect", lambda address, timeout: connect(address, 0.5))
    start = time.perf_counter()
    code, text, err = run(["bench", "rod", "--quick", "--out", str(tmp_path / "b"),
                           "--scheduler", "tcp://127.0.0.1:1", "--json"], capsys)
    obj = strict_json(text)
    assert code == 1 and obj["parameter"] == "--scheduler"
    assert "omit" in obj["error"] or "without a scheduler" in obj["error"]
    assert time.perf_counter() - start < 20 and "Traceback" not in err
    assert not (tmp_path / "b").exists()


def test_help_comes_from_the_bench_package(capsys: pytest.CaptureFixture[str]) -> None:
    from rodlaw.bench.cli import DESCRIPTION

    code, text, _ = run(["bench", "--help", "--json"], capsys)
    help_text = " ".join(strict_json(text)["help"].split())
    assert code == 0 and "--scheduler" in help_text and "--check" in help_text
    assert " ".join(DESCRIPTION.split()[:8]) in help_text


def _server(reply: bytes) -> tuple[str, object]:
    """A local TCP server that accepts, optionally sends ``reply``, and then stays silent."""
    import socket
    import threading

    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(4)
    conns: list[socket.socket] = []

    def serve() -> None:
        while True:
            try:
                conn, _ = srv.accept()
            except OSError:
                return
            conns.append(conn)
            if reply:
                conn.sendall(reply)

    threading.Thread(target=serve, daemon=True).start()
    return f"tcp://127.0.0.1:{srv.getsockname()[1]}", srv


@pytest.mark.parametrize("reply", [b"", b"SSH-2.0-OpenSSH_9.2\r\n" + b"\xff" * 64])
def test_something_that_is_not_a_scheduler_is_a_quick_clear_error(reply: bytes) -> None:
    """A server that accepts but never completes dask's handshake (a web server waiting for a
    request) once hung the bench for ten minutes; garbage once read as an exabyte frame."""
    from rodlaw.bench.sweep import _connect

    address, srv = _server(reply)
    try:
        with pytest.raises(ValueError, match="scheduler") as info:
            _connect(address, timeout=0.5)
        assert "check the address" in str(info.value)
    finally:
        srv.close()
