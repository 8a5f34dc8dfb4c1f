"""``rodlaw bench``: the command, found by the ``rodlaw`` CLI through an entry point.

rodlaw-study does not depend on rodlaw-bench: its command line looks up the entry point
``bench`` of the group ``rodlaw.commands`` (declared in this package's pyproject) when the
user types ``rodlaw bench``, and loads this module. A command module provides:

``HELP``, ``DESCRIPTION``
    The one-line help of ``rodlaw --help`` and the description of ``rodlaw bench --help``.
``add_arguments(parser)``
    Adds the command's arguments to its ``argparse`` sub-parser.
``run(args) -> (exit_code, result, lines)``
    Runs the command on the parsed arguments and returns the exit code, the JSON object of the
    result (``--json``) and the lines for people. Bad input raises ``ValueError`` whose message
    starts with the option at fault (exit 1, ``{"error", "parameter"}``); progress and
    warnings go to stderr.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path
from typing import Any

__all__ = ["DESCRIPTION", "EXIT_WORSE", "HELP", "add_arguments", "run"]

log = logging.getLogger("rodlaw.bench")

#: Exit code of ``--check`` when an accuracy is worse than the baseline's.
EXIT_WORSE = 3

HELP = "speed against accuracy: sweep every method's accuracy knobs"
DESCRIPTION = (
    "Sweep each method's accuracy knobs and measure wall time (median of repeats, min-max "
    "spread) against error (a closed form where one exists, else a converged run at the "
    "tightest settings); run the peers (OpenSeesPy, PyElastica) on the same problems where "
    "installed (rodlaw-bench[peers]). Writes bench.csv, one time-against-error chart per "
    "family (log-log, Pareto front marked), scaling.png and summary.md (the fastest point "
    "within each error budget) into --out DIR. The sweeps run as Dask tasks: locally by "
    "default, on a dask.distributed cluster with --scheduler. --quick (under a minute) is "
    "compared with the baseline shipped with rodlaw-bench: accuracy changes are checked, time "
    "changes are advisory.")


def _names() -> tuple[str, ...]:
    from . import BENCHES

    return (*BENCHES, "all")


def _int_at_least(option: str, least: int) -> Any:
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{option} must be an integer >= {least}, got {text!r}") from None
        if value < least:
            raise argparse.ArgumentTypeError(
                f"{option} must be an integer >= {least}, got {value}")
        return value

    return parse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the arguments of ``rodlaw bench`` to its sub-parser.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The ``bench`` sub-parser of the ``rodlaw`` command line.
    """
    parser.add_argument("names", nargs="*", default=["all"], metavar="BENCH",
                        help=f"what to run: {', '.join(_names())} (default all)")
    parser.add_argument("--out", metavar="DIR", default=None,
                        help="output folder (default bench-out; library: rodlaw-out/<name>)")
    parser.add_argument("--quick", action="store_true",
                        help="the short sweeps (under a minute for all; what the tests run)")
    parser.add_argument("--scheduler", metavar="ADDRESS", default=None,
                        help="a dask.distributed scheduler address, e.g. tcp://10.0.0.5:8786 "
                             "(default: run on this machine)")
    parser.add_argument("--workers", type=_int_at_least("--workers", 1), default=None,
                        help="local worker processes without --scheduler (default 1: timings "
                             "do not compete for the cores; library: one per core)")
    parser.add_argument("--blas-threads", type=_int_at_least("--blas-threads", 0), default=1,
                        help="BLAS threads per task (default 1: reproducible timings on a "
                             "shared machine; 0: as the environment sets them)")
    parser.add_argument("--baseline", metavar="CSV", default=None,
                        help="compare with this bench.csv (default with --quick: the baseline "
                             "shipped with rodlaw-bench; 'none' to skip)")
    parser.add_argument("--check", action="store_true",
                        help="exit with code 3 if an accuracy is worse than the baseline's")
    parser.add_argument("--force", action="store_true",
                        help="library: recompute the sequences already finished")


def _baseline(args: argparse.Namespace) -> Path | None:
    from . import default_baseline

    if args.baseline is None:
        baseline = default_baseline() if args.quick else None
    elif args.baseline.lower() == "none":
        return None
    else:
        baseline = Path(args.baseline)
        if not baseline.is_file():
            raise ValueError(f"--baseline {args.baseline!r}: no such file; give an existing "
                             "bench.csv, or 'none'")
    if baseline is not None and not baseline.is_file():
        log.warning("no baseline at %s: nothing to compare with", baseline)
        return None
    return baseline


def run(args: argparse.Namespace) -> tuple[int, dict[str, Any], list[str]]:
    """Run ``rodlaw bench`` on parsed arguments.

    Parameters
    ----------
    args : argparse.Namespace
        The arguments of :func:`add_arguments`.

    Returns
    -------
    exit_code : int
        0, or :data:`EXIT_WORSE` with ``--check`` when an accuracy is worse than the baseline.
    result : dict
        rows, csv, summary, charts, seconds and comparison (the ``--json`` object).
    lines : list of str
        The summary for people.

    Raises
    ------
    ValueError
        An unknown bench name, a missing ``--baseline`` file, an unusable ``--out`` or an
        unreachable ``--scheduler``, all before any work.
    """
    from . import run_bench

    if args.names[:1] == ["library"]:  # rodlaw bench library LIB.toml: rodlaw.bench.library
        from .library import run_command

        return run_command(args)
    args.out = "bench-out" if args.out is None else args.out
    args.workers = 1 if args.workers is None else args.workers
    names = _names()
    bad = [n for n in args.names if n not in names]
    if bad:
        raise ValueError(f"unknown bench {', '.join(map(repr, bad))}; choose from "
                         f"{', '.join(names)}")
    baseline = _baseline(args)

    def progress(message: str) -> None:
        print(message, file=sys.stderr, flush=True)

    result = run_bench(args.names, out=args.out, quick=args.quick, scheduler=args.scheduler,
                       workers=args.workers, baseline=baseline, progress=progress,
                       threads=args.blas_threads or None)
    counts: dict[str, int] = {}
    for r in result.rows:
        counts[str(r.get("status"))] = counts.get(str(r.get("status")), 0) + 1
    lines = [f"rows         {len(result.rows)} ("
             + ", ".join(f"{v} {k}" for k, v in sorted(counts.items())) + ")",
             f"seconds      {result.seconds:.1f}",
             f"csv          {result.csv}",
             f"charts       {', '.join(str(p) for p in result.charts)}",
             f"summary      {result.summary}"]
    c = result.comparison
    if c is not None:
        from .report import comparison_text

        lines += ["", f"against the baseline {baseline}:", comparison_text(c)]
    doc = {"rows": result.rows, "csv": str(result.csv), "summary": str(result.summary),
           "charts": [str(p) for p in result.charts], "seconds": result.seconds,
           "comparison": c}
    failed = counts.get("failed", 0)
    if failed:
        print(f"warning: {failed} bench task(s) failed (see {result.summary})",
              file=sys.stderr)
    if args.check and c is not None and c["worse"]:
        print(f"error: {len(c['worse'])} accuracy figure(s) worse than the baseline",
              file=sys.stderr)
        return EXIT_WORSE, doc, lines
    return 0, doc, lines
