"""The library runner (rodlaw.bench.library): per-sequence files, resume, the command, and a
real dask.distributed LocalCluster (worker processes) that loses a worker mid-run."""

from __future__ import annotations

import copy
import io
import json
import os
import signal
from pathlib import Path
from typing import Any

import pytest

from rodlaw.bench.library import run_library
from rodlaw.study import Library
from rodlaw.study.cli import main

TYPES = {"A": 0.7, "C": 0.9, "G": 1.1, "T": 1.3}
BASE: dict[str, Any] = {
    "name": "small",
    "scene": {"lattice": {"cells": 10},
              "calibration": [{"force": [0.0, 0.004, 0.0]}],
              "validation": [{"force": [-0.001, 0.003, 0.0], "moment": [0.0, 0.0, 0.01]}]},
    "sequences": {"count": 12, "alphabet": "ACGT", "seed": 1, "types": TYPES,
                  "holdout": 0.25},
}
TOML = """name = "small"
[scene.lattice]
cells = 10
[[scene.calibration]]
force = [0.0, 0.004, 0.0]
[[scene.validation]]
force = [-0.001, 0.003, 0.0]
moment = [0.0, 0.0, 0.01]
[sequences]
count = 12
alphabet = "ACGT"
seed = 1
types = {A = 0.7, C = 0.9, G = 1.1, T = 1.3}
holdout = 0.25
"""


def library(count: int = 12) -> Library:
    d = copy.deepcopy(BASE)
    d["sequences"]["count"] = count
    return Library.from_dict(d)


def files(out: Path) -> dict[str, dict[str, Any]]:
    return {p.name: json.loads(p.read_text()) for p in sorted((out / "sequences").glob("*.json"))}


def test_in_process_run_writes_everything_and_resumes(tmp_path: Path) -> None:
    out = tmp_path / "lib"
    lines: list[str] = []
    doc = run_library(library(), out, workers=0, progress=lines.append)
    assert doc["failed"] == [] and doc["converged"] is True
    assert doc["timings"]["ran"] == 12 and doc["timings"]["engine"].startswith("in process")
    assert sum(line.startswith("[") for line in lines) == 12
    first = files(out)
    assert len(first) == 12 and all(r["status"] == "ok" for r in first.values())
    assert "0000-" + library().sequences[0] + ".json" in first
    saved = json.loads((out / "library.json").read_text())
    assert set(saved["types"]) == set("ACGT") and len(saved["holdout"]) == 3
    for key in ("stiffness_at_zero", "band", "n_cells"):
        assert all(key in row for row in saved["types"].values())
    assert (out / "types.png").stat().st_size > 1000 and (out / "report.md").is_file()
    assert saved["pooling"]["model"] in ("types", "clamp", "context")
    assert set(saved["pooling"]["selection"]["models"]) == {"types", "clamp", "context"}
    assert f"Joint model: `{saved['pooling']['model']}`" in (out / "report.md").read_text()
    # a rerun skips every finished sequence and gives the same table
    again = run_library(library(), out, workers=0, progress=lines.append)
    assert again["timings"]["ran"] == 0 and again["timings"]["skipped"] == 12
    assert again["types"] == doc["types"] and files(out) == first
    # a lost (or corrupt) result is recomputed, the rest kept; --force recomputes all
    lost = sorted((out / "sequences").glob("*.json"))
    lost[2].unlink()
    lost[5].write_text("{not json")
    assert run_library(library(), out, workers=0)["timings"]["ran"] == 2
    assert run_library(library(), out, workers=0, force=True)["timings"]["ran"] == 12


def test_failures_are_listed_never_dropped(tmp_path: Path) -> None:
    d = copy.deepcopy(BASE)
    d["sequences"] = {"list": ["ACGTACGTAC"] * 4 + ["AAAAAAAAAA"], "types": TYPES,
                      "holdout": 0.0}
    lib = Library.from_dict(d)
    # a sequence with a letter the ground truth has no factor for fails in its task (the
    # Library dataclass does not re-check what from_dict checked)
    broken = Library(name=lib.name, scene=lib.scene,
                     sequences=(*lib.sequences[:4], "ACGTACGTAX"), types=TYPES, holdout=0.0)
    doc = run_library(broken, tmp_path / "f", workers=0)
    assert [f["index"] for f in doc["failed"]] == [4]
    assert "X" in doc["failed"][0]["reason"] and doc["converged"] is False
    assert files(tmp_path / "f")["0004-ACGTACGTAX.json"]["status"] == "failed"


def test_the_command_bench_library(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    lib = tmp_path / "small.toml"
    lib.write_text(TOML)
    out = io.StringIO()
    code = main(["bench", "library", str(lib), "--out", str(tmp_path / "o"), "--scheduler",
                 "sync", "--json"], out=out)
    err = capsys.readouterr().err
    assert code == 0, err
    doc = json.loads(out.getvalue())
    assert set(doc["types"]) == set("ACGT") and doc["failed"] == []
    assert "[12/12]" in err  # progress on stderr
    out = io.StringIO()
    assert main(["bench", "library", str(lib), "--out", str(tmp_path / "o"), "--scheduler",
                 "sync", "--json"], out=out) == 0
    assert json.loads(out.getvalue())["timings"]["skipped"] == 12
    capsys.readouterr()
    bad = tmp_path / "bad.toml"
    bad.write_text(TOML.replace("holdout = 0.25", "holdout = 2"))
    out = io.StringIO()
    assert main(["bench", "library", str(bad), "--scheduler", "sync", "--json"], out=out) == 1
    assert "[sequences] holdout" in json.loads(out.getvalue())["error"]


def test_the_command_rodlaw_library(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``rodlaw library`` is rodlaw-bench's ``library`` command (entry point of that name)."""
    lib = tmp_path / "small.toml"
    lib.write_text(TOML)
    out = io.StringIO()
    code = main(["library", str(lib), "--out", str(tmp_path / "o"), "--scheduler", "sync",
                 "--json"], out=out)
    assert code == 0, capsys.readouterr().err
    doc = json.loads(out.getvalue())
    assert set(doc["types"]) == set("ACGT") and doc["failed"] == []
    bad = tmp_path / "bad.toml"
    bad.write_text(TOML.replace("holdout = 0.25", "holdout = 2"))
    out = io.StringIO()
    assert main(["library", str(bad), "--scheduler", "sync", "--json"], out=out) == 1
    assert "[sequences] holdout" in json.loads(out.getvalue())["error"]


def test_local_cluster_survives_a_killed_worker(tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    lib = library(count=40)
    out = tmp_path / "k"
    killed: list[int] = []
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=":0") as cluster, \
            distributed.Client(cluster) as client:
        pids = client.run(os.getpid)
        victim = sorted(pids)[0]

        def progress(line: str) -> None:
            # after the third finished sequence, kill one worker process (SIGKILL: no
            # goodbye to the scheduler); its nanny restarts it and Dask reschedules its tasks
            if line.startswith("[3/") and not killed:
                os.kill(pids[victim], signal.SIGKILL)
                killed.append(pids[victim])

        doc = run_library(lib, out, scheduler=client, progress=progress)
        assert killed, "the run ended before a worker could be killed"
        if doc["failed"]:  # tasks past Dask's retries: a rerun resumes them, nothing lost
            before = {k for k, r in files(out).items() if r["status"] == "ok"}
            again = run_library(lib, out, scheduler=client)
            assert again["timings"]["ran"] == len(doc["failed"])
            assert before <= {k for k, r in files(out).items() if r["status"] == "ok"}
            doc = again
    assert doc["failed"] == []
    assert len(files(out)) == 40 and all(r["status"] == "ok" for r in files(out).values())
    assert doc["timings"]["workers"] == 2
    assert set(doc["types"]) == set("ACGT")


def test_scaling_chart(tmp_path: Path) -> None:
    from rodlaw.bench.library import measure_scaling

    rows = measure_scaling(library(count=4), tmp_path, workers=(0,), repeats=2)
    assert [r["workers"] for r in rows] == [0] and rows[0]["total"] > 0
    lo, hi = rows[0]["total_range"]
    assert rows[0]["repeats"] == 2 and lo <= rows[0]["total"] <= hi
    with pytest.raises(ValueError, match="repeats must be an integer >= 1"):
        measure_scaling(library(count=4), tmp_path, workers=(0,), repeats=0)
    assert (tmp_path / "scaling-library.png").stat().st_size > 1000
    assert (tmp_path / "workers-0" / "library.json").is_file()
