"""Benchmark of the lattice static solver: speed, memory, and speed against accuracy.

Each case runs in its own process (so the peak resident set is that case's own,
sparse factorizations included); times are the median of repeats with the
spread (min-max) shown. Where OpenSeesPy is installed, the same lattice and load
are solved with it (corotTruss, UmfPack, Newton, load control) and the ratio is
printed.

Usage::

    .venv/bin/python benchmarks/bench_lattice.py [--quick] [--out DIR] [--peers-full]

Writes DIR/lattice.json (default bench-out/) and prints a table.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent

# name, cells, section, tip force along y (about 5% of the length for the big ones),
# repeats (full, quick), targets
CASES: list[dict[str, Any]] = [
    {"name": "paper case 1 (30x2x2)", "cells": 30, "section": [2, 2], "force": 0.004,
     "repeats": (21, 7), "target_s": 0.020},
    {"name": "100 cells 4x4", "cells": 100, "section": [4, 4], "force": 5.3055e-4,
     "repeats": (7, 3), "target_s": None},
    {"name": "100 cells 8x8", "cells": 100, "section": [8, 8], "force": 0.0106,
     "repeats": (7, 3), "target_s": 1.5},
    {"name": "1000 cells 8x8", "cells": 1000, "section": [8, 8], "force": 1.06e-4,
     "repeats": (3, 0), "target_s": 30.0, "target_rss_gb": 4.0},
]
RTOLS = [1e-4, 1e-6, 1e-8, 1e-10, 1e-12]


def _child(spec: dict[str, Any]) -> dict[str, Any]:
    """Runs in a fresh process: solve `repeats` times, report times, tip, RSS."""
    import numpy as np

    from rodlaw.lattice import Lattice, TipLoad, solve_static

    lat = Lattice.cantilever(spec["cells"], tuple(spec["section"]))
    load = TipLoad(force=(0.0, spec["force"], 0.0))
    out: dict[str, Any] = {"n_springs": lat.n_springs, "n_dof": lat.n_free}
    times, eq = [], None
    for _ in range(spec["repeats"]):
        t0 = time.perf_counter()
        eq = solve_static(lat, load, rtol=spec.get("rtol"), solver=spec.get("solver", "banded"))
        times.append(time.perf_counter() - t0)
    assert eq is not None
    out.update(times=times, tip=eq.tip_displacement.tolist(), iterations=eq.iterations,
               load_steps=eq.load_steps, converged=eq.converged, stable=eq.stable,
               residual=eq.residual, deflection_ratio=float(eq.tip_displacement[1]
                                                            / lat.length))
    if spec.get("peer"):
        from rodlaw.study.bench import opensees as opensees_peer

        if opensees_peer.available():
            ptimes, res = [], None
            for _ in range(spec.get("peer_repeats", 1)):
                res = opensees_peer.solve_opensees(spec["cells"], tuple(spec["section"]),
                                                   (0.0, spec["force"], 0.0), steps=10,
                                                   tol=1e-12)
                ptimes.append(res["seconds"])
            out["peer"] = {"times": ptimes, "tip": list(res["tip_displacement"]),
                           "tip_rel_diff": float(np.linalg.norm(
                               np.asarray(res["tip_displacement"]) - eq.tip_displacement)
                               / np.linalg.norm(eq.tip_displacement))}
    out["max_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return out


def run_case(spec: dict[str, Any]) -> dict[str, Any]:
    with tempfile.NamedTemporaryFile("r", suffix=".json", delete=False) as fh:
        path = fh.name
    code = (f"import json,sys; sys.path.insert(0, {str(ROOT / 'benchmarks')!r}); "
            f"import bench_lattice as b; json.dump(b._child(json.loads({json.dumps(spec)!r})), "
            f"open({path!r}, 'w'))")
    env = {**os.environ, "PYTHONHASHSEED": "0"}
    subprocess.run([sys.executable, "-c", code], check=True, env=env)
    with open(path) as fh:
        result = json.load(fh)
    os.unlink(path)
    return result


def spread(ts: list[float]) -> str:
    return f"{statistics.median(ts):.4g} s [{min(ts):.4g}-{max(ts):.4g}, n={len(ts)}]"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats, no 1000-cell case")
    ap.add_argument("--out", default="bench-out", help="output folder (default bench-out)")
    ap.add_argument("--peers-full", action="store_true",
                    help="also time OpenSeesPy on 100 cells of 8x8 (about a minute)")
    args = ap.parse_args(argv)
    idx = 1 if args.quick else 0
    report: dict[str, Any] = {"cases": [], "accuracy": []}

    print("== speed: tip force along y, default tolerances (rtol 1e-10)")
    for case in CASES:
        reps = case["repeats"][idx]
        if reps == 0:
            continue
        peer = case["cells"] <= 100 and (case["section"] != [8, 8] or args.peers_full)
        spec = {**case, "repeats": reps, "peer": peer, "peer_repeats": 1 if reps < 5 else 3}
        res = run_case(spec)
        res["name"] = case["name"]
        res["median_s"] = statistics.median(res["times"])
        line = (f"{case['name']:<24} {res['n_springs']:>7} springs {res['n_dof']:>7} dof  "
                f"{spread(res['times'])}  it={res['iterations']} steps={res['load_steps']} "
                f"defl/L={res['deflection_ratio']:.3f}  peak RSS {res['max_rss_mb']:.0f} MB")
        if case.get("target_s"):
            ok = res["median_s"] <= case["target_s"]
            line += f"  target <= {case['target_s']} s: {'met' if ok else 'MISSED'}"
        if case.get("target_rss_gb"):
            ok = res["max_rss_mb"] / 1024 <= case["target_rss_gb"]
            line += f", <= {case['target_rss_gb']} GB: {'met' if ok else 'MISSED'}"
        if "peer" in res:
            ratio = statistics.median(res["peer"]["times"]) / res["median_s"]
            line += (f"\n{'':<24} OpenSeesPy {spread(res['peer']['times'])}: rodlaw is "
                     f"{ratio:.1f}x faster; tips agree to {res['peer']['tip_rel_diff']:.1e}")
            res["peer_ratio"] = ratio
        print(line, flush=True)
        report["cases"].append(res)

    print("== speed against accuracy: rtol sweep (error of the tip against rtol=1e-13)")
    for case in (CASES[0], CASES[2]):
        reps = max(3, case["repeats"][idx] // 2)
        ref = run_case({**case, "repeats": 1, "rtol": 1e-13})
        for solver in ("banded", "superlu"):
            for rtol in RTOLS:
                if solver == "superlu" and rtol not in (1e-6, 1e-10):
                    continue
                res = run_case({**case, "repeats": reps, "rtol": rtol, "solver": solver})
                err = (sum((a - b) ** 2 for a, b in zip(res["tip"], ref["tip"], strict=True))
                       ** 0.5 / sum(b * b for b in ref["tip"]) ** 0.5)
                row = {"case": case["name"], "solver": solver, "rtol": rtol,
                       "median_s": statistics.median(res["times"]), "times": res["times"],
                       "tip_rel_error": err, "iterations": res["iterations"]}
                report["accuracy"].append(row)
                print(f"{case['name']:<24} {solver:<8} rtol={rtol:<7.0e} {spread(res['times'])}"
                      f"  tip error {err:.1e}  it={res['iterations']}", flush=True)

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "lattice.json").write_text(json.dumps(report, indent=1))
    print(f"wrote {out / 'lattice.json'}")
    try:  # speed-versus-accuracy chart of the rtol sweep next to the JSON
        from rodlaw.viz import speed_accuracy_chart
    except ImportError as exc:
        print(f"rodlaw.viz not importable ({exc}): no chart written")
    else:
        speed_accuracy_chart(report["accuracy"], error_key="tip_rel_error", label_key="solver",
                             group_key="case", annotate_key="rtol",
                             ylabel="tip error (relative to rtol=1e-13)",
                             title="lattice static solve: rtol sweep", path=out / "lattice.png")
        print(f"wrote {out / 'lattice.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
