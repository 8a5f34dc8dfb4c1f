"""Benchmark of the off-screen renders: the paper's lattice and a 498,000-spring lattice.

Cases (wall time of ``render_png`` / ``render_gif``, median of repeats, spread min-max):

* import: ``import rodlaw.viz`` (light) and the first use's ``import pyvista.plotting``;
* first render: the 30-cell case-1 lattice to an 800x600 PNG right after the import (it also
  creates the EGL context and compiles the shaders);
* 30 cells: the same render repeated (target <= 1 s), and a 13-frame load-path GIF;
* 498k springs: ``Lattice.cantilever(1000, (8, 8))`` bent into a circular arc (60 degrees at
  the tip, plane sections rotating rigidly: a synthetic state, no solve) rendered to an
  800x600 PNG with the default ``max_springs`` (its outer faces are drawn; target <= 10 s);
  the same from its saved ``.npz`` (what ``rodlaw render`` does); and, for comparison,
  every spring drawn (``max_springs`` above the count).

Usage::

    .venv/bin/python -m rodlaw.bench.renders [--quick] [--out DIR]

Writes DIR/viz.json (default bench-out/) atomically, the images under DIR/viz/, and prints a
table.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from .core import write_text_atomic

TARGET_SMALL_S = 1.0
TARGET_LARGE_S = 10.0


def timed(fn: Callable[[], dict[str, Any]], repeats: int) -> tuple[list[float], dict[str, Any]]:
    times: list[float] = []
    info: dict[str, Any] = {}
    for _ in range(repeats):
        t0 = time.perf_counter()
        info = fn()
        times.append(time.perf_counter() - t0)
    return times, info


def row(name: str, times: list[float], info: dict[str, Any], target: float | None,
        **extra: Any) -> dict[str, Any]:
    med = statistics.median(times)
    return {"case": name, "median_s": med, "min_s": min(times), "max_s": max(times),
            "repeats": len(times), "mode": info.get("mode"),
            "n_springs": info.get("n_springs"), "n_springs_drawn": info.get("n_springs_drawn"),
            "target_s": target, "meets_target": None if target is None else med <= target,
            **extra}


def bent_cantilever(cells: int, section: tuple[int, int], tip_angle: float) -> Any:
    """A cantilever bent into a circular arc about z (a synthetic state, not a solve)."""
    from rodlaw.lattice import Equilibrium, Lattice, TipLoad

    lat = Lattice.cantilever(cells=cells, section=section)
    x, y, z = lat.nodes.T
    k = tip_angle / float(lat.length)  # curvature of the arc
    th = k * x
    pos = np.column_stack([np.sin(th) / k - y * np.sin(th), (1 - np.cos(th)) / k
                           + y * np.cos(th), z])
    return Equilibrium(lattice=lat, loads=[TipLoad(force=(0.0, 1e-3, 0.0))], positions=pos,
                       load_factor=1.0, converged=True, stable=None, iterations=0,
                       residual=0.0, tolerance=0.0, residual_history=np.zeros(1),
                       path_factors=np.array([0.0, 1.0]),
                       path_positions=np.stack([lat.nodes, pos]), method="synthetic")


def run(repeats: int, large_repeats: int, folder: Path) -> dict[str, Any]:
    folder.mkdir(parents=True, exist_ok=True)
    rows: list[dict[str, Any]] = []

    t0 = time.perf_counter()
    importlib.import_module("rodlaw.viz")
    light_s = time.perf_counter() - t0
    from rodlaw.lattice import Equilibrium, Lattice, TipLoad, solve_static
    from rodlaw.rod import LinearLaw, Rod, solve_forward
    from rodlaw.viz import render_gif, render_png
    from rodlaw.viz.render import offscreen_pyvista

    t0 = time.perf_counter()
    offscreen_pyvista()
    import pyvista.plotting  # what the first render would import

    heavy_s = time.perf_counter() - t0
    rows.append({"case": "import rodlaw.viz", "median_s": light_s, "min_s": light_s,
                 "max_s": light_s, "repeats": 1, "target_s": None, "meets_target": None})
    rows.append({"case": "import pyvista.plotting (first use)", "median_s": heavy_s,
                 "min_s": heavy_s, "max_s": heavy_s, "repeats": 1, "target_s": None,
                 "meets_target": None})

    lat = Lattice.cantilever(cells=30, section=(2, 2))
    eq = solve_static(lat, TipLoad(force=(0.0, 0.004, 0.0)))
    rod = Rod(length=30.0, bending=(LinearLaw(1.25), LinearLaw(1.25)), torsion=LinearLaw(1.0))
    sol = solve_forward(rod, force=(0.0, 0.004, 0.0))

    def small() -> dict[str, Any]:
        return render_png(eq, folder / "case1.png", rod=sol, title="case 1")

    times, info = timed(small, 1)
    rows.append(row("30 cells, first render (EGL context)", times, info, None))
    times, info = timed(small, repeats)
    rows.append(row("30 cells -> 800x600 PNG", times, info, TARGET_SMALL_S))
    path_eq = solve_static(lat, TipLoad(force=(0.0, 0.004, 0.0)), load_steps=12)
    times, info = timed(lambda: render_gif(path_eq, folder / "case1.gif"),
                        max(1, repeats // 3))
    rows.append(row(f"30 cells -> {info['n_frames']}-frame 640x480 GIF", times, info, None,
                    n_frames=info["n_frames"]))

    t0 = time.perf_counter()
    big = bent_cantilever(1000, (8, 8), np.pi / 3)
    build_s = time.perf_counter() - t0
    times, info = timed(lambda: render_png(big, folder / "large.png"), large_repeats)
    rows.append(row(f"{big.lattice.n_springs} springs -> 800x600 PNG", times, info,
                    TARGET_LARGE_S, build_s=build_s, note=info["note"]))
    npz = big.save(folder / "large.npz")

    def from_file() -> dict[str, Any]:
        return render_png(Equilibrium.load(npz), folder / "large-npz.png")

    times, info = timed(from_file, large_repeats)
    rows.append(row(f"{big.lattice.n_springs} springs from .npz (load + render)", times, info,
                    TARGET_LARGE_S))
    npz.unlink()
    times, info = timed(lambda: render_png(big, folder / "large-all.png",
                                           max_springs=10**7), large_repeats)
    rows.append(row(f"{big.lattice.n_springs} springs, every spring drawn", times, info, None))
    return {"repeats": repeats, "large_repeats": large_repeats, "window_size": [800, 600],
            "python": sys.version.split()[0], "pyvista": pyvista.__version__,
            "vtk_window": os.environ.get("VTK_DEFAULT_OPENGL_WINDOW"),
            "cpu_count": os.cpu_count(), "results": rows}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m rodlaw.bench.renders",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="3 repeats (1 of the large lattice)")
    ap.add_argument("--out", default="bench-out", help="output folder (default bench-out)")
    args = ap.parse_args(argv)
    out = Path(args.out)
    report = run(3 if args.quick else 11, 1 if args.quick else 3, out / "viz")
    print(f"off-screen renders ({report['vtk_window']}, pyvista {report['pyvista']}), "
          f"median of repeats [min-max]")
    print(f"{'case':52s} {'median s':>9s} {'min-max s':>15s} {'drawn':>8s} {'mode':>9s} "
          f"{'target':>7s}")
    for r in report["results"]:
        spread = f"{r['min_s']:.3f}-{r['max_s']:.3f}"
        drawn = "" if r.get("n_springs_drawn") is None else str(r["n_springs_drawn"])
        target = "" if r["target_s"] is None else (
            f"{'ok' if r['meets_target'] else 'MISSED'} {r['target_s']:g}")
        print(f"{r['case']:52s} {r['median_s']:9.3f} {spread:>15s} {drawn:>8s} "
              f"{r.get('mode') or '':>9s} {target:>7s}")
    path = out / "viz.json"
    write_text_atomic(path, json.dumps(report, indent=1))
    print(f"wrote {path} (images in {out / 'viz'})")
    missed = [r["case"] for r in report["results"] if r["meets_target"] is False]
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main())
