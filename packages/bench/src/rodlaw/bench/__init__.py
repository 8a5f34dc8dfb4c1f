"""``rodlaw bench``: speed against accuracy for every method, charts against peers, sweeps on Dask.

Each benchmark *family* sweeps the accuracy knobs of a group of methods and measures wall
time (median of repeats, min-max spread) against error (a closed form where one exists,
else a converged run at the tightest settings). The rows of all families go to one CSV; each
family gets a time-against-error chart (log-log, Pareto front marked) and the Markdown
summary names the fastest point that meets a few error budgets. A baseline of the quick run
is shipped with the package: accuracy changes against it are checked, time changes are
printed as advisory (machines differ). ``rodlaw bench`` (:mod:`.cli`) is this package's
command; the ``rodlaw`` command line of rodlaw-study finds it through the entry point ``bench``
of the group ``rodlaw.commands``.

>>> from rodlaw.bench import run_bench
>>> result = run_bench(["rod"], out="bench-out/rod", quick=True)   # doctest: +SKIP
>>> result.csv, result.summary                                      # doctest: +SKIP

The families and what they sweep (modules of this package):

``lattice``
    Newton tolerance, load-step policy, Newton against dynamic relaxation, linear solvers
    (:mod:`.lattice`); the solve time and peak memory against the number of springs with the
    fitted exponents (:mod:`.scaling`); OpenSeesPy on the same lattices (``peers``).
``rod``
    rtol, planar against 3-D, shooting against collocation against the closed form
    (:mod:`.rod`); PyElastica on the same cantilever (``peers``).
``inverse``
    Each curvature method and regularization rule at several noise levels (:mod:`.inverse`).
``estimators``
    Estimator x complexity x noise: fit time against law error and validation error.
``study``
    Noise level and number of measured stations against validation error and total time.
``stability``
    The stability map: noise level x method (curvature method x estimator, and the
    errors-in-variables and output-error variants) -> law error and validation error
    (:mod:`.stability`: ``stability.png``, ``stability.csv``); and where each law along s
    breaks: noise, number of calibration loads, profile contrast -> per-cell EI error and
    validation error with a pass/fail verdict (``stability-fields.png``,
    ``stability-fields.csv``).
``fields``
    Laws along s (the stiffness-field, typed and tensor estimators, the per-cell output-error
    fit) on a random two-type lattice: time against per-cell EI error and against validation
    error, over each method's accuracy knob (:mod:`.fields`).
``nonlinear``
    Nonlinear laws (every built-in family on the ``stiffening`` and ``kink`` scenes of issue
    16): time against the law's error against the lattice's own section law and against its
    limit moment, over each family's knob, and a stability map with verdicts (noise; a pure
    tip moment past the kink's limit) (:mod:`.nonlinear`: ``nonlinear.png``).

Two scripts measure what is not a sweep: ``python -m rodlaw.bench.startup`` (the cold start
of ``rodlaw study``) and ``python -m rodlaw.bench.renders`` (the off-screen renders).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .core import Task

__all__ = ["BENCHES", "BenchResult", "bench_tasks", "run_bench"]

#: What each name on the command line runs: (module, function) pairs of task lists.
BENCHES: dict[str, tuple[tuple[str, str], ...]] = {
    "lattice": (("lattice", "tasks"), ("scaling", "tasks"), ("lattice", "peer_tasks")),
    "rod": (("rod", "tasks"), ("rod", "peer_tasks")),
    "inverse": (("inverse", "tasks"),),
    "estimators": (("estimators", "tasks"),),
    "study": (("study", "tasks"),),
    "stability": (("stability", "tasks"), ("fields", "stability_tasks")),
    "fields": (("fields", "tasks"),),
    "nonlinear": (("nonlinear", "tasks"),),
}


@dataclass
class BenchResult:
    """What :func:`run_bench` wrote and found.

    Attributes
    ----------
    rows : list of dict
        Every measured (or skipped, or failed) point; the CSV's content.
    out : Path
        The output folder.
    csv, summary : Path
        ``bench.csv`` and ``summary.md`` in ``out``.
    charts : list of Path
        One PNG per family that has measured points.
    comparison : dict or None
        The change against the baseline (:func:`.report.compare`), if one was given.
    seconds : float
        Wall time of the whole run.
    """

    rows: list[dict[str, Any]]
    out: Path
    csv: Path
    summary: Path
    charts: list[Path] = field(default_factory=list)
    comparison: dict[str, Any] | None = None
    seconds: float = 0.0


def bench_tasks(names: Sequence[str], quick: bool) -> list[Task]:
    """The tasks of the named benches (``"all"`` for every one), in a stable order.

    Raises
    ------
    ValueError
        An unknown name (the message lists the valid ones).
    """
    names = list(names) or ["all"]
    valid = [*BENCHES, "all"]
    unknown = [n for n in names if n not in valid]
    if unknown:
        raise ValueError(f"unknown bench {', '.join(map(repr, unknown))}; choose from "
                         f"{', '.join(valid)}")
    chosen = list(BENCHES) if "all" in names else list(dict.fromkeys(names))
    tasks: list[Task] = []
    for name in chosen:
        for module, fn in BENCHES[name]:
            mod = importlib.import_module(f"{__name__}.{module}")
            tasks.extend(getattr(mod, fn)(quick))
    return tasks


def run_bench(names: Sequence[str] = ("all",), out: str | Path = "bench-out",
              quick: bool = False, *, scheduler: Any = None, workers: int = 1,
              baseline: str | Path | None = None, progress: Callable[[str], None] | None = None,
              threads: int | None = 1, connect_timeout: float = 10.0) -> BenchResult:
    """Run benches, write ``bench.csv``, one chart per family and ``summary.md`` into ``out``.

    Parameters
    ----------
    names : sequence of str
        Bench names (:data:`BENCHES`) or ``"all"``.
    out : path-like
        Output folder (created; files in it are replaced atomically, one by one). Checked
        before any work: not a file, not below a file, writable.
    quick : bool
        The short sweeps (under a minute for all of them; what the test suite runs).
    scheduler : str or distributed.Client, optional
        Run the sweep on this dask.distributed cluster (:func:`.sweep.run_sweep`).
    workers : int
        Local worker processes when no scheduler is given (default 1: timings do not
        compete for the cores).
    baseline : path-like, optional
        A previous ``bench.csv`` to compare with (accuracy checked, time advisory).
    progress : callable, optional
        Receives one line per finished task.
    threads : int or None
        BLAS threads per task (default 1: reproducible timings on a shared machine; None:
        as the environment sets them).
    connect_timeout : float
        Seconds to wait for the ``scheduler`` (default 10).

    Raises
    ------
    ValueError
        An unknown bench name, an unusable ``out`` (message starting with ``out``), or a
        scheduler that cannot be reached (starting with ``scheduler``), all before any work.
    """
    import time

    from rodlaw.core import check_output

    from .report import compare, write_report
    from .sweep import run_sweep

    t0 = time.perf_counter()
    check_output(out, name="out", folder=True, into=True)
    tasks = bench_tasks(names, quick)
    rows = run_sweep(tasks, scheduler=scheduler, workers=workers, progress=progress,
                     threads=threads, connect_timeout=connect_timeout)
    comparison = None
    if baseline is not None:
        from .core import read_csv

        comparison = compare(rows, read_csv(baseline))
    seconds = time.perf_counter() - t0
    return write_report(rows, Path(out), quick=quick, comparison=comparison, seconds=seconds)


def default_baseline() -> Path:
    """The baseline shipped with the package: the quick run of every bench."""
    return Path(__file__).with_name("baseline-quick.csv")
