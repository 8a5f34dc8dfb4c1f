"""The benchmark's building blocks: tasks, timed measurements, rows.

A benchmark *family* (``lattice``, ``rod``, ``inverse``, ``estimators``, ``study``,
``scaling``, ``peers``) is a module with ``tasks(quick: bool) -> list[Task]``. A
:class:`Task` is a picklable call (a top-level function and keyword arguments) that returns
a list of *rows*, one per measured point, so that a sweep can run the tasks anywhere: in this
process, in local worker processes, or on a dask.distributed cluster (:mod:`.sweep`).

A row is a flat dict with the columns of :data:`COLUMNS` (missing ones are empty):

* ``family``, ``method``, ``case`` (the problem: points of different cases do not compete),
  ``knob`` and ``value`` (the accuracy knob swept and its value, as text);
* ``seconds_median``, ``seconds_min``, ``seconds_max``, ``repeats``: wall time per run
  (:func:`measure`: a warm-up call, then repeats until the count or the time budget is
  reached);
* ``error`` and ``error_measure`` (what the error is, e.g. ``"tip |dr| / L vs closed form"``),
  ``reference`` (what it is measured against);
* ``springs``, ``peak_mb`` (scaling and peers), ``status`` (``"ok"``, ``"skipped"`` or
  ``"failed"``) and ``note`` (why skipped or failed; what was chosen).
"""

from __future__ import annotations

import csv
import io
import logging
import math
import os
import statistics
import time
import traceback
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rodlaw.core import write_text_atomic

__all__ = ["COLUMNS", "Task", "Timing", "blas_threads", "measure", "read_csv", "row", "run_task",
           "skipped", "write_csv_atomic", "write_text_atomic"]

log = logging.getLogger("rodlaw.bench")

#: CSV columns, in order.
COLUMNS = ("family", "method", "case", "knob", "value", "seconds_median", "seconds_min",
           "seconds_max", "repeats", "error", "error_measure", "reference", "springs",
           "peak_mb", "status", "note")
_FLOAT = ("seconds_median", "seconds_min", "seconds_max", "error", "peak_mb")
_INT = ("repeats", "springs")


@dataclass(frozen=True)
class Task:
    """One unit of a sweep: ``fn(**kwargs) -> list of rows``, within ``budget_s`` seconds.

    Attributes
    ----------
    family : str
        The benchmark family (the chart the rows go to).
    name : str
        A short label for progress and errors, e.g. ``"newton tol=1e-8"``.
    fn : callable
        A module-level function (picklable), called with ``budget_s`` and ``**kwargs``.
    kwargs : dict
        Its keyword arguments (picklable).
    budget_s : float
        The wall-time budget of the task in seconds: ``fn`` should stop repeating (and skip
        what would not fit, saying so in a row) when it is spent.
    """

    family: str
    name: str
    fn: Callable[..., list[dict[str, Any]]]
    kwargs: dict[str, Any] = field(default_factory=dict)
    budget_s: float = 30.0


@dataclass(frozen=True)
class Timing:
    """Wall times (s) of the repeats of one measured call, and the last call's result."""

    times: tuple[float, ...]
    result: Any

    @property
    def median(self) -> float:
        return statistics.median(self.times)

    def columns(self) -> dict[str, Any]:
        """The row's time columns."""
        return {"seconds_median": self.median, "seconds_min": min(self.times),
                "seconds_max": max(self.times), "repeats": len(self.times)}


def measure(fn: Callable[[], Any], *, repeats: int = 5, budget_s: float = 10.0,
            warmup: bool = True) -> Timing:
    """Time ``fn()``: one warm-up call (imports, caches, JIT), then up to ``repeats`` calls.

    Repeating stops early when the budget is spent (at least one timed call is always made),
    so a slow point costs about ``budget_s`` rather than ``repeats`` times its duration.

    Parameters
    ----------
    fn : callable
        The work, without arguments.
    repeats : int
        Timed calls wanted (>= 1).
    budget_s : float
        Seconds for the timed calls (the warm-up is not counted).
    warmup : bool
        Make the untimed warm-up call first (default True).
    """
    if repeats < 1:
        raise ValueError(f"repeats must be >= 1, got {repeats}")
    if warmup:
        fn()
    times: list[float] = []
    out: Any = None
    spent = 0.0
    while len(times) < repeats and (not times or spent < budget_s):
        t0 = time.perf_counter()
        out = fn()
        dt = time.perf_counter() - t0
        times.append(dt)
        spent += dt
    return Timing(tuple(times), out)


def row(family: str, method: str, case: str = "", *, timing: Timing | None = None,
        **values: Any) -> dict[str, Any]:
    """A row with the time columns of ``timing`` (if given); unknown columns are an error."""
    unknown = sorted(set(values) - set(COLUMNS))
    if unknown:
        raise ValueError(f"unknown bench columns {unknown}; valid: {', '.join(COLUMNS)}")
    out: dict[str, Any] = {"family": family, "method": method, "case": case, "status": "ok"}
    if timing is not None:
        out.update(timing.columns())
    out.update(values)
    if "value" in out and not isinstance(out["value"], str):
        out["value"] = _fmt(out["value"])
    return out


def skipped(family: str, method: str, case: str, note: str, **values: Any) -> dict[str, Any]:
    """A row saying what was skipped and why (a missing peer, the time budget)."""
    return row(family, method, case, status="skipped", note=note, **values)


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


#: Environment variables that cap the BLAS / OpenMP threads of child processes.
_THREAD_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


@contextmanager
def blas_threads(n: int | None) -> Iterator[None]:
    """Cap BLAS threads at ``n`` in this process (threadpoolctl) and in the child processes it
    starts (environment), then restore; ``None`` leaves them as they are.

    On a shared 2-core machine a threaded BLAS competes with the other core's load and makes
    timings erratic (solves measured 5-100x slower); the bench runs single-threaded by
    default so that its numbers are reproducible.
    """
    if n is None:
        yield
        return
    from threadpoolctl import threadpool_limits  # a dependency of scikit-learn

    saved = {k: os.environ.get(k) for k in _THREAD_VARS}
    os.environ.update({k: str(n) for k in _THREAD_VARS})
    try:
        with threadpool_limits(limits=n):
            yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def run_task(task: Task, threads: int | None = 1) -> list[dict[str, Any]]:
    """Run one task; an exception becomes a ``failed`` row (a sweep never dies of one task).

    ``threads`` caps the BLAS threads while it runs (:func:`blas_threads`; default 1).
    """
    t0 = time.perf_counter()
    try:
        with blas_threads(threads):
            rows = list(task.fn(budget_s=task.budget_s, **task.kwargs))
    except Exception as exc:  # reported in the results, with the traceback logged
        log.warning("bench task %s/%s failed: %s", task.family, task.name, exc)
        log.debug("%s", traceback.format_exc())
        return [row(task.family, task.name, status="failed",
                    note=f"{type(exc).__name__}: {exc}"[:500])]
    spent = time.perf_counter() - t0
    if spent > 2 * task.budget_s + 5:
        log.warning("bench task %s/%s took %.1f s, over its budget of %.1f s",
                    task.family, task.name, spent, task.budget_s)
    for r in rows:
        r.setdefault("family", task.family)
    return rows


# ----------------------------------------------------------------------------- CSV
def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return "nan" if math.isnan(value) else repr(value)
    return str(value)


def write_csv_atomic(path: str | os.PathLike[str], rows: Iterable[Mapping[str, Any]]) -> Path:
    """Write the rows (columns :data:`COLUMNS`) whole or not at all
    (:func:`rodlaw.core.write_text_atomic`; ``write_text_atomic`` is re-exported here)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(COLUMNS)
    for r in rows:
        w.writerow([_cell(r.get(c)) for c in COLUMNS])
    return write_text_atomic(p, buf.getvalue())


def read_csv(path: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """Rows of a bench CSV, numbers parsed (empty cells are None)."""
    with open(path, encoding="utf-8", newline="") as fh:
        reader = csv.DictReader(fh)
        missing = [c for c in ("family", "method", "case", "error") if c not in
                   (reader.fieldnames or [])]
        if missing:
            raise ValueError(f"{path}: not a rodlaw bench CSV (missing columns {missing})")
        rows = []
        for raw in reader:
            r: dict[str, Any] = {}
            for k, v in raw.items():
                if v in ("", None):
                    r[k] = None
                elif k in _FLOAT:
                    r[k] = float(v)
                elif k in _INT:
                    r[k] = int(float(v))
                else:
                    r[k] = v
            rows.append(r)
    return rows


def key(r: Mapping[str, Any]) -> tuple[str, str, str, str, str]:
    """The identity of a row across runs (family, method, case, knob, value)."""
    return tuple(str(r.get(c) or "") for c in ("family", "method", "case", "knob",
                                                 "value"))  # type: ignore[return-value]


def ok_rows(rows: Sequence[Mapping[str, Any]]) -> list[Mapping[str, Any]]:
    """The rows measured (status ok) with a positive time."""
    return [r for r in rows if r.get("status") == "ok"
            and isinstance(r.get("seconds_median"), float | int) and r["seconds_median"] > 0]
