"""Sweeps as Dask tasks: the same rows in the same order on every engine (the synchronous
scheduler, local worker processes, a dask.distributed LocalCluster); failures become rows."""

from __future__ import annotations

import math
import sys
from typing import Any

import cloudpickle
import pytest

from rodlaw.bench.core import Task, measure, row
from rodlaw.bench.sweep import run_sweep

# the workers cannot import this test module by name: ship its functions by value
cloudpickle.register_pickle_by_value(sys.modules[__name__])


def newton_sqrt(budget_s: float, x: float, iterations: int) -> list[dict[str, Any]]:
    """A deterministic accuracy knob: Newton's iteration for sqrt(x) from x."""

    def run() -> float:
        r = x
        for _ in range(iterations):
            r = 0.5 * (r + x / r)
        return r

    t = measure(run, repeats=3, budget_s=budget_s)
    return [row("toy", "newton", f"x={x:g}", timing=t, knob="iterations", value=iterations,
                error=abs(t.result - math.sqrt(x)) / math.sqrt(x),
                error_measure="relative error", reference="math.sqrt")]


def broken(budget_s: float) -> list[dict[str, Any]]:
    raise RuntimeError("this task always fails")


TASKS = [Task("toy", f"x={x} n={n}", newton_sqrt, {"x": x, "iterations": n}, 1.0)
         for x in (2.0, 10.0) for n in (1, 3, 6)]


def untimed(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [{k: v for k, v in r.items() if not k.startswith("seconds_")} for r in rows]


def test_serial_rows_in_task_order_with_progress() -> None:
    lines: list[str] = []
    rows = run_sweep(TASKS, progress=lines.append)
    assert [r["case"] for r in rows] == [f"x={x:g}" for x in (2.0, 10.0) for _ in range(3)]
    assert [r["value"] for r in rows] == ["1", "3", "6"] * 2
    # one line per task (in the order they finished, which the scheduler chooses)
    assert sorted(line.split("] ")[0] for line in lines) == sorted(f"[{i}/6" for i in
                                                                  range(1, 7))
    assert {line.split(": ")[1].split(" (")[0] for line in lines} == {t.name for t in TASKS}
    errs = [r["error"] for r in rows[:3]]
    assert errs[0] > errs[1] > errs[2] and errs[2] < 1e-15  # Newton converges quadratically
    assert all(r["seconds_min"] <= r["seconds_median"] <= r["seconds_max"] for r in rows)


def test_a_failing_task_is_a_row_not_a_crash() -> None:
    rows = run_sweep([TASKS[0], Task("toy", "broken", broken, {}, 1.0)])
    assert rows[0]["status"] == "ok"
    assert rows[1]["status"] == "failed" and "always fails" in rows[1]["note"]


def test_local_processes_equal_serial() -> None:
    serial = run_sweep(TASKS)
    parallel = run_sweep(TASKS, workers=2)
    assert untimed(parallel) == untimed(serial)


def test_local_cluster_equals_serial() -> None:
    distributed = pytest.importorskip("distributed")
    serial = run_sweep(TASKS)
    lines: list[str] = []
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        remote = run_sweep(TASKS, scheduler=client, progress=lines.append)
        by_address = run_sweep(TASKS[:2], scheduler=cluster.scheduler_address)
    assert untimed(remote) == untimed(serial)
    assert untimed(by_address) == untimed(serial[:2])
    assert len(lines) == len(TASKS)


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="workers must be an integer >= 1"):
        run_sweep(TASKS, workers=0)
    with pytest.raises(ValueError, match=r"address of a dask\.distributed scheduler"):
        run_sweep(TASKS, scheduler=42)
    with pytest.raises(ValueError, match="repeats must be >= 1"):
        measure(lambda: None, repeats=0)
    with pytest.raises(ValueError, match="unknown bench columns"):
        row("toy", "m", speed=1.0)


def blas_env(budget_s: float) -> list[dict[str, Any]]:
    import os

    from threadpoolctl import threadpool_info

    threads = sorted({i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"})
    return [row("toy", "env", note=f"{os.environ.get('OPENBLAS_NUM_THREADS')} {threads}")]


def test_tasks_run_with_one_blas_thread_by_default() -> None:
    import os

    before = os.environ.get("OPENBLAS_NUM_THREADS")
    (r,) = run_sweep([Task("toy", "env", blas_env, {}, 1.0)])
    assert r["note"] == "1 [1]"  # in this process (threadpoolctl) and for its children (env)
    assert os.environ.get("OPENBLAS_NUM_THREADS") == before  # restored
    (r,) = run_sweep([Task("toy", "env", blas_env, {}, 1.0)], threads=None)
    assert r["note"].split()[0] == str(before)
