"""Sweeps as Dask tasks: in this process, in local worker processes, or on a cluster.

:func:`run_sweep` turns each :class:`~rodlaw.bench.core.Task` into one Dask task
(``dask.delayed(run_task)(task)``) and computes them:

* ``scheduler=None, workers=1`` (the default): Dask's synchronous scheduler in this process,
  one task at a time, so that the timings do not compete for the cores;
* ``scheduler=None, workers=N > 1``: Dask's local process pool with N workers (for sweeps
  whose results are accuracies rather than times, e.g. stability maps);
* ``scheduler="tcp://host:port"`` (or a ``distributed.Client``): the tasks are submitted to
  that dask.distributed cluster and gathered as they complete.

The result is the rows of every task in the order of the tasks, whatever order they ran in,
so a sweep's rows are the same on any engine (tested on a LocalCluster against the serial
run). Progress goes to ``progress`` (default: the logger), one line per finished task.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from typing import Any

from .core import Task, run_task

__all__ = ["run_sweep"]

log = logging.getLogger("rodlaw.bench")

Progress = Callable[[str], None]


def _say(progress: Progress | None) -> Progress:
    return progress or (lambda msg: log.info("%s", msg))


def run_sweep(tasks: Sequence[Task], *, scheduler: Any = None, workers: int = 1,
              progress: Progress | None = None, threads: int | None = 1,
              connect_timeout: float = 10.0) -> list[dict[str, Any]]:
    """Run the tasks as Dask tasks and return their rows, in task order.

    Parameters
    ----------
    tasks : sequence of Task
    scheduler : str or distributed.Client, optional
        Address of a dask.distributed scheduler (``"tcp://10.0.0.5:8786"``) or a client. By
        default the tasks run on this machine with no setup.
    workers : int
        Local worker processes (default 1: the synchronous scheduler, best for timings).
        Ignored with ``scheduler``.
    progress : callable, optional
        Called with one line per finished task (``"[3/12] rod: shooting rtol sweep (1.2 s)"``).
    threads : int or None
        BLAS threads of each task (:func:`~.core.blas_threads`; default 1, None: unchanged).
    connect_timeout : float
        Seconds to wait for the scheduler at an address (default 10; dask's own default is
        30).

    Raises
    ------
    ValueError
        ``workers`` below 1, a scheduler that is neither an address nor a client, or an
        address where no scheduler answers within ``connect_timeout`` (the message starts
        with ``scheduler`` and says what to change).
    ImportError
        ``scheduler`` given but dask.distributed is not installed (it is a dependency of
        rodlaw-bench, so this means a broken environment).
    """
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    say = _say(progress)
    tasks = list(tasks)
    if not tasks:
        return []
    if not (isinstance(connect_timeout, int | float) and connect_timeout > 0):
        raise ValueError(f"connect_timeout must be a number of seconds > 0, got "
                         f"{connect_timeout!r}")
    if scheduler is not None:
        return _distributed(tasks, scheduler, say, threads, connect_timeout)
    return _local(tasks, workers, say, threads)


def _line(done: int, total: int, task: Task, seconds: float, rows: list[dict[str, Any]]
          ) -> str:
    bad = sum(r.get("status") == "failed" for r in rows)
    skip = sum(r.get("status") == "skipped" for r in rows)
    extra = "".join([f", {bad} failed" if bad else "", f", {skip} skipped" if skip else ""])
    return f"[{done}/{total}] {task.family}: {task.name} ({seconds:.1f} s{extra})"


def _local(tasks: list[Task], workers: int, say: Progress, threads: int | None
           ) -> list[dict[str, Any]]:
    import dask
    from dask.callbacks import Callback

    total = len(tasks)
    names = {}
    delayed = []
    for i, task in enumerate(tasks):
        d = dask.delayed(run_task, pure=False, name=f"rodlaw-bench-{i}")(task, threads)
        names[d.key] = task
        delayed.append(d)
    started: dict[Any, float] = {}
    finished = [0]

    def pretask(key: Any, dsk: Any, state: Any) -> None:
        started[key] = time.perf_counter()

    def posttask(key: Any, result: Any, dsk: Any, state: Any, worker_id: Any) -> None:
        task = names.get(key)
        if task is None:
            return
        finished[0] += 1
        seconds = time.perf_counter() - started.get(key, time.perf_counter())
        say(_line(finished[0], total, task, seconds, result))

    scheduler = "sync" if workers == 1 else "processes"
    kwargs: dict[str, Any] = {} if workers == 1 else {"num_workers": workers}
    # with processes, the callbacks run in this process as results arrive
    with Callback(pretask=pretask, posttask=posttask):
        results = dask.compute(*delayed, scheduler=scheduler, **kwargs)
    return [r for rows in results for r in rows]


def _connect(address: str, timeout: float) -> Any:
    """A client of the scheduler at ``address``; ValueError if none answers in time.

    The handshake runs in a daemon thread with a hard deadline of ``timeout`` plus 5 s:
    something that accepts the connection but is not a dask scheduler (a web server) may
    never answer it, or send bytes that dask reads as a frame of exabytes (MemoryError).
    """
    import threading

    from distributed import Client

    box: dict[str, Any] = {}

    def connect() -> None:
        try:
            box["client"] = Client(address, timeout=timeout)
        except BaseException as exc:  # reported below, in the caller's thread
            box["error"] = exc

    thread = threading.Thread(target=connect, name="rodlaw-connect", daemon=True)
    thread.start()
    thread.join(timeout + 5.0)
    hint = ("check the address (e.g. tcp://10.0.0.5:8786) and that a dask.distributed "
            "scheduler is running there, or run without a scheduler (omit --scheduler: on "
            "this machine)")
    if thread.is_alive():
        raise ValueError(f"scheduler {address!r}: something answers there but completed no "
                         f"dask handshake within {timeout + 5.0:g} s (not a dask.distributed "
                         f"scheduler?); {hint}")
    exc = box.get("error")
    if isinstance(exc, MemoryError):
        raise ValueError(f"scheduler {address!r}: what answers there does not speak dask's "
                         f"protocol (its reply reads as an impossible frame size); {hint}"
                         ) from None
    if isinstance(exc, OSError | TimeoutError | ValueError | TypeError):
        raise ValueError(f"scheduler {address!r}: cannot reach a dask.distributed scheduler "
                         f"there within {timeout:g} s ({exc}); {hint}") from None
    if exc is not None:
        raise exc
    return box["client"]


def _distributed(tasks: list[Task], scheduler: Any, say: Progress, threads: int | None,
                 connect_timeout: float = 10.0) -> list[dict[str, Any]]:
    from distributed import Client, as_completed

    own = False
    if isinstance(scheduler, Client):
        client = scheduler
    elif isinstance(scheduler, str):
        client = _connect(scheduler, connect_timeout)
        own = True
    else:
        raise ValueError("scheduler must be the address of a dask.distributed scheduler "
                         f"(e.g. 'tcp://127.0.0.1:8786') or a Client, got {scheduler!r}")
    try:
        t0 = time.perf_counter()
        futures = [client.submit(run_task, task, threads, pure=False, key=f"rodlaw-bench-{i}")
                   for i, task in enumerate(tasks)]
        index = {f.key: i for i, f in enumerate(futures)}
        results: list[list[dict[str, Any]] | None] = [None] * len(tasks)
        for done, (fut, rows) in enumerate(as_completed(futures, with_results=True), 1):
            i = index[fut.key]
            results[i] = rows
            say(_line(done, len(tasks), tasks[i], time.perf_counter() - t0, rows))
    finally:
        if own:
            client.close()
    return [r for rows in results if rows is not None for r in rows]
