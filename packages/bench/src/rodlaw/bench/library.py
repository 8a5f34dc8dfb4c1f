"""``rodlaw library``: a sequence library's studies as Dask tasks, pooled per letter.

The computation is rodlaw-study's (:mod:`rodlaw.study.library`, no Dask there); this module
runs it: one task per sequence (:func:`rodlaw.study.library.run_sequence`) on

* ``scheduler=None, workers=None`` (the default): a ``distributed.LocalCluster`` with one
  single-threaded worker process per core of this machine;
* ``scheduler=None, workers=N >= 1``: a LocalCluster of N worker processes;
* ``scheduler=None, workers=0`` (or ``scheduler="sync"``): synchronously in this process
  (tests, debugging);
* ``scheduler="tcp://host:port"`` (or a ``distributed.Client``): that cluster.

Work survives: every finished sequence is written atomically to
``OUT/sequences/<index>-<sequence>.json`` as it arrives; a rerun skips the finished ones
whose inputs are unchanged (unless ``force``); a lost worker's tasks are rescheduled by Dask,
and a task that still fails (or a sequence whose study fails) is listed in
``library.json["failed"]`` with its reason and retried by the next run. Then the training
sequences are pooled (:func:`rodlaw.study.library.pool_joint`), the held-out ones predicted
with the pooled law, and ``library.json``, ``types.png`` and ``report.md`` written into OUT.

The command: ``rodlaw bench library LIB.toml [--out DIR] [--scheduler ADDR] [--workers N]
[--force] [--json]`` (the ``rodlaw`` command line of rodlaw-study finds only its ``bench``
entry point; this module is also registered as the entry point ``library`` of the group
``rodlaw.commands`` for a ``rodlaw library`` once rodlaw-study looks commands up by name).
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import statistics
import sys
import time
import uuid
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

__all__ = ["DESCRIPTION", "HELP", "add_arguments", "measure_scaling", "run", "run_command",
           "run_library"]

log = logging.getLogger("rodlaw.bench")

Progress = Callable[[str], None]

#: The issue's accuracy target of a held-out prediction: centerline RMS error <= 0.05 % of L.
HOLDOUT_TARGET = 5e-4

#: Dask settings of the LocalCluster this module starts: the workers' statistical profiler
#: (a stack sample every 10 ms) and the 20 ms event-loop tick compete with ~50 ms tasks for
#: the GIL; measured on 2 cores, the median task cost in a worker was 2-3x the in-process one
#: with them and near it without.
_QUIET_WORKERS = {"distributed.worker.profile.enabled": False,
                  "distributed.admin.tick.interval": "1000ms",
                  "distributed.admin.system-monitor.interval": "5000ms",
                  "distributed.worker.memory.monitor-interval": "1000ms"}

HELP = "a sequence library: per-letter laws pooled over many sequences, on Dask"
DESCRIPTION = (
    "Run every sequence of a library (a base scene and many sequences, DESIGN.md 'Sequence "
    "libraries') as a Dask task (a LocalCluster sized to the machine by default, a cluster "
    "with --scheduler), pool the training sequences' typed fits into one stiffness per letter "
    "with jackknife bands, predict the held-out sequences with it, and write library.json, "
    "types.png, report.md and sequences/<index>-<sequence>.json into --out DIR. Finished "
    "sequences are kept: a rerun skips them unless --force.")


# ----------------------------------------------------------------------------- the runner
def _task(spec: Mapping[str, Any], index: int, sequence: str) -> dict[str, Any]:
    """A sequence's study with one BLAS thread (the worker's cores are its tasks')."""
    from threadpoolctl import threadpool_limits

    from rodlaw.study.library import run_sequence

    with threadpool_limits(1):
        return run_sequence(spec, index, sequence)


def _read_done(path: Path, key: str) -> dict[str, Any] | None:
    try:
        rec = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if isinstance(rec, dict) and rec.get("status") == "ok" and rec.get("key") == key:
        return rec
    return None


def _write(path: Path, rec: Mapping[str, Any]) -> None:
    from rodlaw.core import json_text, write_text_atomic

    write_text_atomic(path, json_text(rec) + "\n")


def _failed(index: int, sequence: str, key: str, reason: str) -> dict[str, Any]:
    return {"index": index, "sequence": sequence, "key": key, "status": "failed",
            "reason": reason, "seconds": None, "steps": {}}


def _run_pending(spec: dict[str, Any], pending: list[tuple[int, str]], folder: Path,
                 names: dict[int, str], *, scheduler: Any, workers: int | None,
                 say: Progress, connect_timeout: float) -> tuple[dict[int, dict[str, Any]],
                                                                  dict[str, Any]]:
    """Run the pending sequences; write each record as it arrives. Returns (records by index,
    engine facts)."""
    from rodlaw.study.library import task_key

    out: dict[int, dict[str, Any]] = {}
    total = len(pending)
    t0 = time.perf_counter()

    def done(i: int, seq: str, rec: dict[str, Any]) -> None:
        out[i] = rec
        _write(folder / names[i], rec)
        bad = sum(r["status"] != "ok" for r in out.values())
        filled = round(20 * len(out) / max(total, 1))
        say(f"[{len(out)}/{total}] {'#' * filled}{'.' * (20 - filled)} {i} "
            f"{seq[:24]}{'...' if len(seq) > 24 else ''} "
            f"{rec['status']} ({time.perf_counter() - t0:.1f} s"
            f"{f', {bad} failed' if bad else ''})")

    if scheduler == "sync" or (scheduler is None and workers == 0):
        for i, seq in pending:
            done(i, seq, _task(spec, i, seq))
        return out, {"engine": "in process (synchronous)", "workers": 0}
    from distributed import Client, LocalCluster, as_completed

    cluster = None
    own = False
    if scheduler is None:
        n = workers if workers is not None else (os.cpu_count() or 1)
        import dask

        with dask.config.set(_QUIET_WORKERS):  # the workers take the config at spawn
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                   dashboard_address=":0")
        client = Client(cluster)
        own = True
        engine = f"LocalCluster, {n} worker process(es) x 1 thread"
    elif isinstance(scheduler, Client):
        client = scheduler
        engine = f"dask.distributed client {client.scheduler.address}"
    elif isinstance(scheduler, str):
        client = _connect(scheduler, connect_timeout)
        own = True
        engine = f"dask.distributed scheduler {scheduler}"
    else:
        raise ValueError("scheduler must be a dask.distributed address (e.g. "
                         "'tcp://127.0.0.1:8786'), 'sync', or a Client, got "
                         f"{scheduler!r}")
    facts: dict[str, Any] = {"engine": engine}
    try:
        facts["workers"] = len(client.scheduler_info(n_workers=-1).get("workers", {}))
        futures = {}
        run = uuid.uuid4().hex[:8]  # a rerun on the same cluster never meets an old key
        for i, seq in pending:
            fut = client.submit(_task, spec, i, seq, pure=False,
                                key=f"rodlaw-library-{i}-{task_key(spec, seq)}-{run}")
            futures[fut.key] = (fut, i, seq)
        for fut in as_completed([f for f, _, _ in futures.values()]):
            _, i, seq = futures[fut.key]
            try:
                rec = fut.result()
            except Exception as exc:  # a lost worker past Dask's retries, or a crash
                rec = _failed(i, seq, task_key(spec, seq), f"{type(exc).__name__}: {exc}")
            done(i, seq, rec)
        facts["worker_memory_mb"] = _worker_memory(client)
    finally:
        if own:
            client.close()
            if cluster is not None:
                cluster.close()
    return out, facts


def _connect(address: str, timeout: float) -> Any:
    """A client of the scheduler at ``address``; ValueError (naming --scheduler) if none
    answers within ``timeout`` seconds (as :func:`rodlaw.bench.sweep.run_sweep` does)."""
    from distributed import Client

    try:
        return Client(address, timeout=timeout)
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        raise ValueError(f"scheduler {address!r}: cannot reach a dask.distributed scheduler "
                         f"there within {timeout:g} s ({exc}); check the address (e.g. "
                         "tcp://10.0.0.5:8786), or omit --scheduler to run on this machine"
                         ) from None


def _rss_mb() -> float:
    import psutil

    return float(psutil.Process().memory_info().rss / 2**20)


def _worker_memory(client: Any) -> dict[str, float]:
    """Resident memory of each worker process (MB), at the end of the run."""
    try:
        return {str(k): float(v) for k, v in client.run(_rss_mb).items()}
    except Exception as exc:  # memory is a report, never a failure
        log.debug("worker memory: %s", exc)
        return {}


def run_library(library: Any, out: str | os.PathLike[str] | None = None, *,
                scheduler: Any = None, workers: int | None = None, force: bool = False,
                progress: Progress | None = None, connect_timeout: float = 10.0
                ) -> dict[str, Any]:
    """Run a library and write its results; return the ``library.json`` object.

    Parameters
    ----------
    library : rodlaw.study.library.Library or path-like
        The library, or its TOML file.
    out : path-like, optional
        Output folder (default ``rodlaw-out/<name>``); created if missing, reused on reruns.
    scheduler : str or distributed.Client, optional
        None (this machine, see ``workers``), ``"sync"`` (in this process), a scheduler
        address or a client.
    workers : int, optional
        Local worker processes without ``scheduler``: None (default) one per core, 0 in
        process.
    force : bool
        Recompute finished sequences too.
    progress : callable, optional
        Called with one line per finished sequence (default: the logger).
    connect_timeout : float
        Seconds to wait for a scheduler at an address.

    Returns
    -------
    dict
        ``library``, ``types`` (per letter: stiffness_at_zero, band, n_cells, the truth and
        the errors; :func:`rodlaw.study.library.pool_joint`), ``types_average`` and
        ``types_samples`` (the other two poolings, for comparison),
        ``holdout``, ``sequences``, ``failed``, ``timings``, ``files``.

    Raises
    ------
    ValueError
        A bad ``workers``, an unusable ``out``, or an unreachable ``scheduler``, before any
        work (the message starts with the parameter). No sequence finished: ValueError too.
    """
    from rodlaw.core import json_text, write_text_atomic
    from rodlaw.study.library import (
        Library,
        load_library,
        pool_fits,
        pool_joint,
        pool_types,
        predict_holdout,
        reference_stiffness,
        sequence_file_name,
        task_key,
        truth_table,
    )

    t_start = time.perf_counter()
    say = progress or (lambda msg: log.info("%s", msg))
    lib = library if isinstance(library, Library) else load_library(library)
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or workers < 0):
        raise ValueError(f"workers must be an integer >= 0 (0: in this process), got "
                         f"{workers!r}")
    root = Path(out) if out is not None else Path("rodlaw-out") / lib.name
    folder = root / "sequences"
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ValueError(f"out {os.fspath(root)!r}: cannot create the output folder ({exc})"
                         ) from None
    spec = lib.task_spec()
    names = {i: sequence_file_name(i, s) for i, s in enumerate(lib.sequences)}
    records: dict[int, dict[str, Any]] = {}
    pending: list[tuple[int, str]] = []
    for i, seq in enumerate(lib.sequences):
        rec = None if force else _read_done(folder / names[i], task_key(spec, seq))
        if rec is not None:
            records[i] = rec
        else:
            pending.append((i, seq))
    say(f"library {lib.name}: {len(lib.sequences)} sequences, {len(records)} finished "
        f"already, {len(pending)} to run")
    t_run = time.perf_counter()
    facts: dict[str, Any] = {"engine": None, "workers": None}
    if pending:
        new, facts = _run_pending(spec, pending, folder, names, scheduler=scheduler,
                                  workers=workers, say=say, connect_timeout=connect_timeout)
        records.update(new)
    t_tasks = time.perf_counter() - t_run
    train, test = lib.split()
    ok = {i: r for i, r in records.items() if r.get("status") == "ok"}
    failed = [{"index": i, "sequence": r["sequence"], "reason": r.get("reason")}
              for i, r in sorted(records.items()) if r.get("status") != "ok"]
    train_ok = [ok[i] for i in train if i in ok]
    if not train_ok:
        raise ValueError(f"library {lib.name}: no training sequence finished ({len(failed)} "
                         f"failed; first: {failed[0]['reason'] if failed else 'none'})")
    t = time.perf_counter()
    average = pool_fits(train_ok)
    pooled = pool_joint(train_ok, length=lib.length, start=average)
    est = spec["scene"].get("estimators", {})
    samples = pool_types([r["samples"] for r in train_ok],
                         [r.get("cell_types") or r["sequence"] for r in train_ok],
                         length=lib.length, clamp_cells=est.get("clamp_cells", 0),
                         tip_cells=est.get("tip_cells", 0))
    ei_ref = reference_stiffness(spec)
    t_pool = time.perf_counter() - t
    t = time.perf_counter()
    holdout = []
    for i in test:
        if i not in ok:
            continue
        try:
            rows = predict_holdout(pooled, ok[i], spec)
        except ValueError as exc:
            rows = [{"error": str(exc), "centerline_rms_error": None}]
        holdout.append({"index": i, "sequence": lib.sequences[i], "validation": rows})
    t_holdout = time.perf_counter() - t
    costs = [float(r["seconds"]) for r in records.values() if r.get("seconds") is not None]
    ran = {j for j, _ in pending}
    fresh = [float(r["seconds"]) for i, r in records.items()
             if r.get("seconds") is not None and i in ran]
    errors = [v["centerline_rms_error"] for h in holdout for v in h["validation"]
              if v.get("centerline_rms_error") is not None]
    doc: dict[str, Any] = {
        "library": lib.to_dict(),
        "types": truth_table(pooled, lib.types, ei_ref),
        "terms": pooled.terms,
        "pooling": {"method": pooled.method, "n_sequences": pooled.n_sequences,
                    "level": pooled.level, "model": pooled.model,
                    "selection": pooled.selection,
                    "reference_EI_interior_homogeneous": ei_ref,
                    "ratio": "EI / geometric mean of the letters' EI, against the factors' "
                             "factor / geometric mean"},
        "types_average": {"method": average.method,
                          "types": truth_table(average, lib.types, ei_ref)},
        "types_samples": {"method": samples.method,
                          "types": truth_table(samples, lib.types, ei_ref)},
        "holdout": holdout,
        "holdout_summary": {
            "count": len(holdout),
            "centerline_rms_error_median": statistics.median(errors) if errors else None,
            "centerline_rms_error_max": max(errors) if errors else None,
            "target": HOLDOUT_TARGET,
            "within_target": sum(e <= HOLDOUT_TARGET for e in errors)},
        "sequences": [_summary(i, r, names[i], i in test) for i, r in sorted(records.items())],
        "failed": failed,
        "fit_failed": [{"index": i, "sequence": r["sequence"], "reason": r.get("fit_error")}
                       for i, r in sorted(records.items())
                       if r.get("status") == "ok" and not r.get("fit")],
        "converged": not failed,
        "timings": {"total": None, "tasks_wall": t_tasks, "pool": t_pool,
                    "holdout": t_holdout, "task_median": statistics.median(costs)
                    if costs else None, "task_median_this_run": statistics.median(fresh)
                    if fresh else None, "task_sum": sum(costs), "ran": len(pending),
                    "skipped": len(lib.sequences) - len(pending), **facts},
    }
    doc["files"] = {"library": str(root / "library.json"), "chart": str(root / "types.png"),
                    "report": str(root / "report.md"), "sequences": str(folder)}
    try:
        _chart(doc, root / "types.png")
    except Exception as exc:  # a chart is a report, never a failure of the library
        log.warning("types.png not drawn: %s", exc)
        doc["files"]["chart"] = None
    doc["timings"]["total"] = time.perf_counter() - t_start
    write_text_atomic(root / "report.md", _report(doc))
    write_text_atomic(root / "library.json", json_text(doc, indent=1) + "\n")
    return doc


def measure_scaling(library: Any, out: str | os.PathLike[str], *,
                    workers: tuple[int, ...] = (1, 2), repeats: int = 1,
                    progress: Progress | None = None) -> list[dict[str, Any]]:
    """Run a library ``repeats`` times per local worker count (``force``) and chart wall
    time and memory.

    Parameters
    ----------
    library : Library or path-like
    out : path-like
        Folder: the runs in ``workers-<n>/`` (the last repeat's results) and the chart
        ``scaling-library.png`` (medians, min-max bars).
    workers : tuple of int
        Local worker counts (0: in process).
    repeats : int >= 1
        Runs per count (each recomputes every sequence).
    progress : callable, optional

    Returns
    -------
    list of dict
        Per count: ``workers``, ``repeats``; medians ``total``, ``tasks_wall``, ``pool``,
        ``task_median`` (s) with ``total_range`` and ``tasks_wall_range`` ([min, max]);
        ``worker_memory_mb`` (MB per worker, the largest over the runs).
    """
    if isinstance(repeats, bool) or not isinstance(repeats, int) or repeats < 1:
        raise ValueError(f"repeats must be an integer >= 1, got {repeats!r}")
    root = Path(out)
    rows = []
    for n in workers:
        runs = [run_library(library, root / f"workers-{n}", workers=n, force=True,
                            progress=progress)["timings"] for _ in range(repeats)]
        mem = [v for tm in runs for v in (tm.get("worker_memory_mb") or {}).values()]
        row: dict[str, Any] = {"workers": n, "repeats": repeats,
                               "worker_memory_mb": max(mem) if mem else None}
        for key in ("total", "tasks_wall", "pool", "task_median"):
            row[key] = statistics.median(tm[key] for tm in runs)
        for key in ("total", "tasks_wall"):
            row[f"{key}_range"] = [min(tm[key] for tm in runs), max(tm[key] for tm in runs)]
        rows.append(row)
    _scaling_chart(rows, root / "scaling-library.png")
    return rows


def _scaling_chart(rows: Sequence[Mapping[str, Any]], path: Path) -> None:
    """``scaling-library.png``: median wall time (min-max bars) against the workers."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from rodlaw.viz import save_figure

    fig, ax = plt.subplots(figsize=(5, 3.5))
    try:
        x = [r["workers"] for r in rows]
        for key, fmt, label in (("total", "o-", "total"), ("tasks_wall", "s--",
                                                           "tasks (wall)")):
            y = [r[key] for r in rows]
            err = [[v - r[f"{key}_range"][0] for v, r in zip(y, rows, strict=True)],
                   [r[f"{key}_range"][1] - v for v, r in zip(y, rows, strict=True)]]
            ax.errorbar(x, y, yerr=err, fmt=fmt, capsize=4,
                        label=f"{label}, median of {rows[0]['repeats']}")
        ax.set_xticks(x)
        ax.set_xlabel("local worker processes")
        ax.set_ylabel("seconds")
        ax.set_ylim(bottom=0)
        for r in rows:
            if r["worker_memory_mb"]:
                ax.annotate(f"{r['worker_memory_mb']:.0f} MB/worker",
                            (r["workers"], r["total"]), textcoords="offset points",
                            xytext=(4, 6), fontsize=8)
        ax.legend()
        fig.tight_layout()
        save_figure(fig, path, dpi=100)
    finally:
        plt.close(fig)


def _summary(i: int, r: Mapping[str, Any], name: str, held_out: bool) -> dict[str, Any]:
    fit = r.get("fit") or {}
    return {"index": i, "sequence": r["sequence"], "status": r.get("status"),
            "held_out": held_out, "file": f"sequences/{name}", "seconds": r.get("seconds"),
            "reason": r.get("reason"),
            "types": {k: v["stiffness"] for k, v in (fit.get("types") or {}).items()},
            "fit_centerline_rms": fit.get("centerline_rms")}


def _chart(doc: Mapping[str, Any], path: Path) -> None:
    """The pooled EI per letter with its band, against the true factor x EI_interior."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from rodlaw.viz import save_figure

    rows = [(k, v) for k, v in sorted(doc["types"].items())
            if v.get("stiffness_at_zero") is not None]
    fig, ax = plt.subplots(figsize=(6, 4))
    try:
        x = range(len(rows))
        ei = [v["stiffness_at_zero"] for _, v in rows]
        lo = [v["stiffness_at_zero"] - (v["band"][0] or v["stiffness_at_zero"]) for _, v in rows]
        hi = [(v["band"][1] or v["stiffness_at_zero"]) - v["stiffness_at_zero"]
              for _, v in rows]
        ax.errorbar(x, ei, yerr=[lo, hi], fmt="o", capsize=6,
                    label=f"pooled ({100 * doc['pooling']['level']:g}% jackknife band)")
        ax.plot(x, [v["true_stiffness"] for _, v in rows], "k_", markersize=24,
                label="truth: factor x EI_interior")
        ax.set_xticks(list(x), [k for k, _ in rows])
        ax.set_xlabel("step (letter pair)" if doc["library"].get("steps") == "dinucleotide"
                      else "letter")
        ax.set_ylabel("EI (force x length$^2$)")
        ax.set_title(f"{doc['library']['name']}: {doc['pooling']['n_sequences']} sequences "
                     "pooled")
        ax.legend()
        fig.tight_layout()
        save_figure(fig, path, dpi=100)
    finally:
        plt.close(fig)


def _fmt(v: Any, spec: str = ".4g") -> str:
    return "-" if v is None else format(v, spec)


def _report(doc: Mapping[str, Any]) -> str:
    lib, tm = doc["library"], doc["timings"]
    hs = doc["holdout_summary"]
    kind = "step" if lib.get("steps") == "dinucleotide" else "letter"
    per = ("; one type per cell: the letter pair of its faces (dinucleotide steps)"
           if kind == "step" else "")
    lines = [f"# Sequence library `{lib['name']}`", "",
             f"{lib['count']} sequences of {lib['cells']} cells ({lib['origin']}{per}); "
             f"{lib['train']} pooled, {lib['test']} held out (holdout = {lib['holdout']:g}, "
             f"seed {lib['seed']}); {len(doc['failed'])} failed.", "",
             f"Pooling: {doc['pooling']['method']}.", "",
             f"| {kind} | EI pooled | band | true EI | ratio | true ratio | ratio error | "
             "cells | sequences |", "|---|---|---|---|---|---|---|---|---|"]
    for k, v in sorted(doc["types"].items()):
        band = v.get("band") or [None, None]
        lines.append(f"| {k} | {_fmt(v['stiffness_at_zero'])} | [{_fmt(band[0])}, "
                     f"{_fmt(band[1])}] | {_fmt(v['true_stiffness'])} | {_fmt(v['ratio'])} | "
                     f"{_fmt(v['true_ratio'])} | "
                     f"{_fmt(None if v['ratio_error'] is None else 100 * v['ratio_error'], '.3f')}"
                     f"% | {v['n_cells']} | {v['n_sequences']} |")
    sample_errors = ", ".join(
        f"{k} {_fmt(None if v['ratio_error'] is None else 100 * v['ratio_error'], '.2f')}%"
        for k, v in sorted(doc["types_samples"]["types"].items()))
    average_errors = ", ".join(
        f"{k} {_fmt(None if v['ratio_error'] is None else 100 * v['ratio_error'], '.2f')}%"
        for k, v in sorted(doc["types_average"]["types"].items()))
    lines += _terms_lines(doc)
    lines += ["", "For comparison, the ratio errors of the precision-weighted average of the "
              f"sequences' own fits: {average_errors}; of the sample-based pooling (one "
              f"least-squares fit of the inverse's samples): {sample_errors}.", "",
              f"Held out: {hs['count']} sequences predicted with the pooled law; centerline "
              f"RMS error / L median {_fmt(hs['centerline_rms_error_median'])}, max "
              f"{_fmt(hs['centerline_rms_error_max'])}; {hs['within_target']} of {hs['count']} "
              f"within {hs['target']:g} L.", "",
              f"Timings: total {_fmt(tm['total'], '.1f')} s, tasks {_fmt(tm['tasks_wall'], '.1f')}"
              f" s wall ({tm['ran']} run, {tm['skipped']} skipped), task median "
              f"{_fmt(tm['task_median'], '.3f')} s; engine: {tm.get('engine')}.", ""]
    if doc["failed"]:
        lines += ["## Failed", ""] + [f"- {f['index']} `{f['sequence']}`: {f['reason']}"
                                      for f in doc["failed"]] + [""]
    if doc.get("fit_failed"):
        lines += ["## Own fit failed (the shapes are pooled)", "",
                  "The sequence's own typed fit (a diagnostic, and the average pooling's "
                  "input) did not converge; its lattice solved and its shapes enter the joint "
                  "fit.", ""] + [f"- {f['index']} `{f['sequence']}`: {f['reason']}"
                                 for f in doc["fit_failed"]] + [""]
    lines += ["![pooled stiffness per letter](types.png)", ""]
    return "\n".join(lines)


def _terms_lines(doc: Mapping[str, Any]) -> list[str]:
    """The joint model's choice and its other factors (clamp, interfaces) for the report."""
    pooling, terms = doc["pooling"], doc.get("terms") or {}
    models = (pooling.get("selection") or {}).get("models") or {}
    lines = ["", f"Joint model: `{pooling.get('model', 'types')}`"
             + (" (leave-one-sequence-out calibration misfit, RMS / L: "
                + ", ".join(f"{k} {_fmt(v['rms'], '.3g')} with {v['parameters']} parameters"
                            for k, v in models.items()) + "; the fewest parameters within one "
                "paired standard error of the best)" if models else "") + "."]
    rows = ([("clamp cell", terms["clamp"])] if terms.get("clamp") else []) + sorted(
        (f"interface {k}", v) for k, v in (terms.get("context") or {}).items())
    if rows:
        lines += ["", "| factor | value | band | sequences |", "|---|---|---|---|"]
        lines += [f"| {k} | {_fmt(v['factor'], '.5f')} | [{_fmt(v['band'][0], '.5f')}, "
                  f"{_fmt(v['band'][1], '.5f')}] | {v['n_sequences']} |" for k, v in rows]
    return lines


# ----------------------------------------------------------------------------- the command
def _workers_arg(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--workers must be an integer >= 0, got {text!r}"
                                         ) from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"--workers must be an integer >= 0, got {value}")
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the arguments of ``rodlaw library`` to its sub-parser.

    Parameters
    ----------
    parser : argparse.ArgumentParser
    """
    parser.add_argument("library", metavar="LIBRARY", help="the library file (TOML)")
    parser.add_argument("--out", metavar="DIR", default=None,
                        help="output folder (default rodlaw-out/<name>)")
    parser.add_argument("--scheduler", metavar="ADDRESS", default=None,
                        help="a dask.distributed scheduler address, or 'sync' (in process); "
                             "default: a LocalCluster on this machine")
    parser.add_argument("--workers", type=_workers_arg, default=None,
                        help="local worker processes (default: one per core; 0: in process)")
    parser.add_argument("--force", action="store_true",
                        help="recompute the sequences already finished")


def _stderr(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def _lines(doc: Mapping[str, Any]) -> list[str]:
    tm, hs = doc["timings"], doc["holdout_summary"]
    lines = [f"library      {doc['library']['name']} ({doc['library']['count']} sequences)"]
    for k, v in sorted(doc["types"].items()):
        band = v.get("band") or [None, None]
        err = None if v["ratio_error"] is None else 100 * v["ratio_error"]
        lines.append(f"type {k}       EI {_fmt(v['stiffness_at_zero'])} [{_fmt(band[0])}, "
                     f"{_fmt(band[1])}]  true {_fmt(v['true_stiffness'])}  ratio error "
                     f"{_fmt(err, '.3f')}%")
    lines += [f"held out     {hs['count']}: RMS/L median "
              f"{_fmt(hs['centerline_rms_error_median'])}, max "
              f"{_fmt(hs['centerline_rms_error_max'])}",
              f"failed       {len(doc['failed'])}",
              f"seconds      {tm['total']:.1f} (task median {_fmt(tm['task_median'], '.3f')})",
              f"report       {doc['files']['report']}"]
    return lines


def run(args: argparse.Namespace, *, label: str = "LIBRARY"
        ) -> tuple[int, dict[str, Any], list[str]]:
    """Run ``rodlaw library`` on parsed arguments (:func:`add_arguments`).

    Parameters
    ----------
    args : argparse.Namespace
    label : str
        How a bad library's message names the argument (``LIBRARY``; ``BENCH`` under
        ``rodlaw bench library``).

    Returns
    -------
    exit_code, result, lines
        0 when every sequence finished, 2 when some failed (they are listed in
        ``result["failed"]``); the ``library.json`` object; the lines for people.

    Raises
    ------
    ValueError
        A bad library (the message names the key), ``--out`` or ``--scheduler``.
    """
    from rodlaw.study.library import LibraryError

    try:
        doc = run_library(args.library, args.out, scheduler=args.scheduler,
                          workers=args.workers, force=args.force, progress=_stderr)
    except LibraryError as exc:  # the message starts with the positional's name
        raise ValueError(f"{label}: {exc}") from None
    return (2 if doc["failed"] else 0), doc, _lines(doc)


def run_command(args: argparse.Namespace) -> tuple[int, dict[str, Any], list[str]]:
    """``rodlaw bench library LIB.toml ...``: :func:`run` on the bench's parsed arguments
    (``names = ["library", LIB.toml]``; ``--workers`` there is >= 1, ``--scheduler sync``
    runs in process)."""
    if len(args.names) != 2:
        raise ValueError("BENCH: rodlaw bench library takes one library file: rodlaw bench "
                         "library LIB.toml [--out DIR] [--scheduler ADDR] [--workers N] "
                         "[--force]")
    ns = argparse.Namespace(library=args.names[1], out=getattr(args, "out", None),
                            scheduler=getattr(args, "scheduler", None),
                            workers=getattr(args, "workers", None),
                            force=bool(getattr(args, "force", False)))
    return run(ns, label="BENCH")
