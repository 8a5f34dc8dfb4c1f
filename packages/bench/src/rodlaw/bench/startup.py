"""Benchmark of ``rodlaw study`` on the paper scene, cold start included.

Cases (wall time of a fresh ``rodlaw study`` process, median of repeats, spread min-max):

* ``--no-render`` (target <= 3 s): VTK files and the two charts (drawn by the chart helper
  process that imports matplotlib while the study computes);
* the same with the charts drawn in the study's own process (``RODLAW_CHARTS_IN_PROCESS=1``),
  to show what the helper saves;
* with renders (target <= 15 s): also the off-screen pyvista renders of both lattices;
* the import floor: a process that only imports what ``rodlaw study --no-render`` must import
  in its main process (the CLI, rodlaw.lattice, rodlaw.rod, rodlaw.estimators with
  scikit-learn and scipy.stats, scipy.optimize, meshio via rodlaw.viz.export).

The cold start depends on the environment's byte-code caches: ``make env`` compiles them at
install time (uv does not by default, and where PYTHONDONTWRITEBYTECODE is set every start
would recompile numpy, scipy and scikit-learn, about 2 s more here). ``bytecode_compiled`` in
the output says whether they were present.

Also recorded: the in-process step timings and the accuracy numbers of the last run (from its
metrics.json), and the largest imports of one run by ``python -X importtime``.

Usage::

    .venv/bin/python -m rodlaw.bench.startup [--quick] [--repeats N] [--out DIR]

Writes DIR/study.json (default bench-out/) atomically, the runs' folders under DIR/study/, and
prints a table.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from .core import write_text_atomic

TARGET_NO_RENDER_S = 3.0
TARGET_RENDER_S = 15.0
RODLAW = Path(sys.executable).with_name("rodlaw")
IMPORT_FLOOR = ("import rodlaw.study.cli, rodlaw.lattice, rodlaw.rod, rodlaw.estimators, "
                "scipy.optimize, rodlaw.viz.export")


def wall(cmd: list[str], env: dict[str, str] | None = None) -> float:
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    seconds = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited {proc.returncode}:\n{proc.stderr[-2000:]}")
    return seconds


def case(name: str, times: list[float], target: float | None, **extra: Any) -> dict[str, Any]:
    med = statistics.median(times)
    return {"case": name, "median_s": med, "min_s": min(times), "max_s": max(times),
            "repeats": len(times), "target_s": target,
            "meets_target": None if target is None else med <= target, **extra}


def import_profile(out: Path, top: int = 12) -> list[dict[str, Any]]:
    """The largest cumulative imports of the top-level packages in one --no-render run."""
    proc = subprocess.run([sys.executable, "-X", "importtime", "-m", "rodlaw.study", "study",
                           "--no-render", "--out", str(out)], capture_output=True, text=True)
    rows = []
    for line in proc.stderr.splitlines():
        m = re.match(r"import time:\s+(\d+) \|\s+(\d+) \|( *)(\S+)", line)
        if m and len(m.group(3)) <= 1:  # imported by the program itself, not by a package
            rows.append({"module": m.group(4), "cumulative_s": int(m.group(2)) / 1e6})
    rows.sort(key=lambda r: -r["cumulative_s"])
    return rows[:top]


def bytecode_compiled() -> bool:
    """Whether the heaviest imports (scipy.stats, scikit-learn, rodlaw) have cached byte code."""
    code = ("import importlib.util as u, os, sys\n"
            "names = ['scipy.stats._stats_py', 'sklearn.base', 'rodlaw.study.pipeline']\n"
            "ok = all(os.path.exists(u.cache_from_source(u.find_spec(n).origin)) for n in names)\n"
            "sys.exit(0 if ok else 1)")
    return subprocess.run([sys.executable, "-c", code]).returncode == 0


def run(repeats: int, folder: Path) -> dict[str, Any]:
    folder.mkdir(parents=True, exist_ok=True)
    base = [str(RODLAW), "study", "paper"]
    no_render = folder / "paper-no-render"
    rendered = folder / "paper-render"
    in_process = folder / "paper-in-process"
    env_in = {**os.environ, "RODLAW_CHARTS_IN_PROCESS": "1"}
    env = {k: v for k, v in os.environ.items() if k != "RODLAW_CHARTS_IN_PROCESS"}
    results = []
    wall([*base, "--no-render", "--out", str(no_render)], env)  # warm the OS file cache
    t_nr, t_in, t_r, t_imp = [], [], [], []
    for _ in range(repeats):
        t_nr.append(wall([*base, "--no-render", "--out", str(no_render)], env))
        t_in.append(wall([*base, "--no-render", "--out", str(in_process)], env_in))
        t_imp.append(wall([sys.executable, "-c", IMPORT_FLOOR], env))
    for _ in range(max(3, repeats // 2)):
        t_r.append(wall([*base, "--out", str(rendered)], env))
    metrics = json.loads((no_render / "metrics.json").read_text())
    results.append(case("rodlaw study --no-render (cold start)", t_nr, TARGET_NO_RENDER_S))
    results.append(case("rodlaw study --no-render, charts in the same process", t_in, None))
    results.append(case("rodlaw study with renders (cold start)", t_r, TARGET_RENDER_S))
    results.append(case("import floor of the main process", t_imp, None, code=IMPORT_FLOOR))
    ei = metrics["reference"]["EI_interior"]
    accuracy = {name: {"stiffness_at_zero": e["stiffness_at_zero"],
                       "relative_to_EI_interior": e["stiffness_at_zero"] / ei - 1,
                       "centerline_rms_error": e["validation"][0]["centerline_rms_error"],
                       "centerline_max_error": e["validation"][0]["centerline_max_error"]}
                for name, e in metrics["estimators"].items()}
    return {
        "repeats": repeats, "python": sys.version.split()[0], "cpu_count": os.cpu_count(),
        "bytecode_compiled": bytecode_compiled(),
        "results": results, "step_timings_last_run": metrics["timings"],
        "charts_helper": metrics.get("charts"), "accuracy": accuracy,
        "best_uniform": metrics["validation"][0]["best_uniform"],
        "imports": import_profile(folder / "paper-importtime"),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m rodlaw.bench.startup",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="3 repeats instead of 5")
    ap.add_argument("--repeats", type=int, default=None, help="repeats of each case")
    ap.add_argument("--out", default="bench-out", help="output folder (default bench-out)")
    args = ap.parse_args(argv)
    repeats = args.repeats or (3 if args.quick else 5)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    runs = out / "study"
    report = run(repeats, runs)
    print(f"rodlaw study, paper scene ({report['cpu_count']} CPUs, Python {report['python']}, "
          "byte code " + ("compiled)" if report["bytecode_compiled"]
                          else "NOT compiled: run make env)"))
    print(f"{'case':56s} {'median s':>9s} {'min-max s':>15s} {'target':>7s}")
    for r in report["results"]:
        target = "" if r["target_s"] is None else (
            f"{r['target_s']:g} {'ok' if r['meets_target'] else 'MISS'}")
        print(f"{r['case']:56s} {r['median_s']:9.2f} {r['min_s']:7.2f}-{r['max_s']:<7.2f} "
              f"{target:>7s}")
    steps = ", ".join(f"{k} {v:.2f}" for k, v in report["step_timings_last_run"].items())
    print(f"in-process steps of the last --no-render run (s): {steps}")
    print("largest imports (s): " + ", ".join(f"{r['module']} {r['cumulative_s']:.2f}"
                                               for r in report["imports"][:6]))
    for name, a in report["accuracy"].items():
        print(f"  {name:12s} EI(0) {a['relative_to_EI_interior']:+.3%} of EI_interior, "
              f"validation RMS {a['centerline_rms_error']:.2e} L")
    path = out / "study.json"
    write_text_atomic(path, json.dumps(report, indent=1))
    shutil.rmtree(runs / "paper-importtime", ignore_errors=True)
    print(f"wrote {path} (runs in {runs})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
