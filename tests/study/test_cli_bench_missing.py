"""rodlaw-study without rodlaw-bench: ``rodlaw bench`` is a one-line exit 1 saying what to install.

rodlaw-study declares neither rodlaw-bench nor dask: the command line finds ``rodlaw bench``
through the entry point ``bench`` of the group ``rodlaw.commands``. The lookup is made to
return nothing here, so these tests hold whether or not rodlaw-bench is installed.
"""

from __future__ import annotations

import importlib.metadata
import io
import json
import re
import tomllib
from pathlib import Path
from typing import Any

import pytest

from rodlaw.study.cli import build_parser, main

PYPROJECT = Path(__file__).resolve().parents[2] / "packages" / "study" / "pyproject.toml"


@pytest.fixture
def no_bench(monkeypatch: pytest.MonkeyPatch) -> list[dict[str, Any]]:
    """Entry-point lookups find nothing in ``rodlaw.commands``; returns the lookups made."""
    real = importlib.metadata.entry_points
    calls: list[dict[str, Any]] = []

    def entry_points(**params: Any) -> Any:
        calls.append(params)
        if params.get("group") == "rodlaw.commands":
            return importlib.metadata.EntryPoints(())
        return real(**params)

    monkeypatch.setattr(importlib.metadata, "entry_points", entry_points)
    return calls


@pytest.mark.parametrize("argv", [["bench"], ["bench", "rod", "--quick", "--out", "b"],
                                  ["bench", "--help"]])
def test_bench_without_rodlaw_bench_is_one_line_exit_1(
        argv: list[str], no_bench: list[dict[str, Any]], tmp_path: Path,
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.chdir(tmp_path)
    out = io.StringIO()
    assert main(argv, out=out) == 1
    err = capsys.readouterr().err
    assert out.getvalue() == "" and "Traceback" not in err
    assert err.count("\n") == 1 and err.startswith("error: ")  # exactly one line
    assert "pip install rodlaw-bench" in err
    assert any(c.get("group") == "rodlaw.commands" for c in no_bench)
    assert not any(tmp_path.iterdir())


def test_bench_without_rodlaw_bench_under_json(no_bench: list[dict[str, Any]],
                                               capsys: pytest.CaptureFixture[str]) -> None:
    out = io.StringIO()
    assert main(["bench", "rod", "--quick", "--json"], out=out) == 1
    text = out.getvalue()
    assert text.endswith("\n") and text.count("\n") == 1
    obj = json.loads(text)
    assert set(obj) == {"error", "parameter"} and obj["parameter"] == "COMMAND"
    assert "rodlaw-bench" in obj["error"]
    assert capsys.readouterr().err == f"error: {obj['error']}\n"


def test_other_commands_do_not_look_up_the_bench(no_bench: list[dict[str, Any]],
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    out = io.StringIO()
    assert main(["rod", "--length", "10", "--stiffness", "2", "--force", "0,0.001,0",
                 "--json"], out=out) == 0
    assert json.loads(out.getvalue())["converged"] is True
    assert not any(c.get("group") == "rodlaw.commands" for c in no_bench)
    assert "bench" in build_parser().format_help()  # still listed


def test_study_declares_neither_dask_nor_the_bench() -> None:
    project = tomllib.loads(PYPROJECT.read_text(encoding="utf-8"))["project"]
    declared = list(project.get("dependencies", []))
    for extra in project.get("optional-dependencies", {}).values():
        declared += extra
    names = {re.split(r"[\s\[<>=!~;]", d.strip(), maxsplit=1)[0].lower() for d in declared}
    assert names, "no dependencies parsed"
    assert {"numpy", "rodlaw-lattice", "rodlaw-rod"} <= names  # the parse sees real names
    assert not names & {"dask", "distributed", "rodlaw-bench"}, names


def test_the_old_bench_name_forwards_or_says_what_to_install(
        monkeypatch: pytest.MonkeyPatch) -> None:
    import types

    import rodlaw.study.bench as old  # importing the old name needs nothing

    def missing(name: str) -> Any:
        raise ModuleNotFoundError(f"No module named {name!r}", name=name)

    monkeypatch.setattr(old, "importlib", types.SimpleNamespace(import_module=missing))
    with pytest.raises(ModuleNotFoundError, match="pip install rodlaw-bench"):
        old.run_bench  # noqa: B018
    with pytest.raises(ImportError, match="pip install rodlaw-bench"):
        exec("from rodlaw.study.bench import BENCHES", {})
    monkeypatch.undo()
    bench = pytest.importorskip("rodlaw.bench")  # forwarded where rodlaw-bench is installed
    assert old.run_bench is bench.run_bench and old.BENCHES is bench.BENCHES
