"""Benchmark of the rod solvers: speed against accuracy, forward and inverse, and the peer.

Cases (median of repeats, spread min-max):

* planar forward, general (non closed-form) law, shooting and collocation, over
  the accuracy knob (rtol / Chebyshev tail), error of the tip against a
  reference solved at the tightest tolerance by the *other* formulation;
* planar forward, linear law: the closed-form elastica fast path and the shooting
  against the elliptic-integral tip;
* 3-D forward (dead tip force and moment out of every principal plane);
* inverse on 31 stations (curvature and moment samples), per curvature method;
* PyElastica (damped Cosserat dynamics to equilibrium) on the paper-like cantilever
  where it is installed: the wall time it needs for a tip error of 1e-2 L, and
  rodlaw's time to the same accuracy (the ratio is printed).

Usage::

    .venv/bin/python benchmarks/bench_rod.py [--quick] [--out DIR] [--no-peer]

Writes DIR/rod.json (default bench-out/) and prints a table.
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path
from typing import Any

import numpy as np
from _common import timed, write_json_atomic

from rodlaw.rod import LinearLaw, Rod, solve_forward
from rodlaw.rod.elastica import elastica_tip
from rodlaw.study.bench.rod import CubicLaw  # Q = EI k + c k^3, a user's nonlinear law

L, EI, GJ = 30.0, 1.25, 1.0
FORCE = (0.0, 0.004, 0.0)


def spread(ts: list[float]) -> str:
    return f"{1e3 * statistics.median(ts):8.2f} ms [{1e3 * min(ts):.2f}-{1e3 * max(ts):.2f}]"


def planar_general(repeats: int) -> list[dict[str, Any]]:
    law = CubicLaw()
    rod = Rod(L, (law, law))
    refs = {m: solve_forward(rod, force=FORCE, method=m, rtol=1e-13, atol=1e-15).tip_position
            for m in ("shooting", "collocation")}
    rows = []
    for method, other in (("shooting", "collocation"), ("collocation", "shooting")):
        for rtol in (1e-6, 1e-8, 1e-10, 1e-12):
            times, sol = timed(lambda m=method, r=rtol: solve_forward(
                rod, force=FORCE, method=m, rtol=r, atol=r * 1e-2), repeats)
            err = float(np.linalg.norm(sol.tip_position - refs[other]) / L)
            rows.append({"case": "planar, cubic law", "method": method, "rtol": rtol,
                         "times": times, "tip_error_over_L": err,
                         "error_estimate_over_L": sol.error_estimate / L})
    return rows


def planar_linear(repeats: int) -> list[dict[str, Any]]:
    rod = Rod(L, (LinearLaw(EI), LinearLaw(EI)))
    ref = elastica_tip(L, EI, FORCE[:2])["tip"]
    rows = []
    for method in ("elastica", "shooting", "collocation"):
        times, sol = timed(lambda m=method: solve_forward(rod, force=FORCE, method=m), repeats)
        rows.append({"case": "planar, linear law", "method": method, "rtol": 1e-10,
                     "times": times,
                     "tip_error_over_L": float(np.linalg.norm(sol.tip_position[:2] - ref) / L)})
    return rows


def spatial(repeats: int) -> list[dict[str, Any]]:
    rows = []
    force, moment = (0.0, 0.004, 0.003), (0.002, 0.0, 0.001)
    for name, laws in (("3-D, linear laws", (LinearLaw(EI), LinearLaw(EI), LinearLaw(GJ))),
                       ("3-D, cubic laws", (CubicLaw(), CubicLaw(), LinearLaw(GJ)))):
        rod = Rod(L, laws[:2], laws[2])
        ref = solve_forward(rod, force=force, moment=moment, rtol=1e-13, atol=1e-15)
        for rtol in (1e-6, 1e-8, 1e-10):
            times, sol = timed(lambda r=rtol, rd=rod: solve_forward(
                rd, force=force, moment=moment, rtol=r, atol=r * 1e-2), repeats)
            rows.append({"case": name, "method": sol.method, "rtol": rtol, "times": times,
                         "tip_error_over_L": float(np.linalg.norm(
                             sol.tip_position - ref.tip_position) / L)})
    return rows


def inverse(repeats: int) -> list[dict[str, Any]]:
    from rodlaw.rod import invert_shape
    from rodlaw.rod.curvature import METHODS

    sol = solve_forward(Rod(L, (LinearLaw(EI), LinearLaw(EI))), force=FORCE, stations=31)
    exact = sol.curvature[:, 1]
    rows = []
    rng = np.random.default_rng(0)
    for noise in (0.0, 1e-4, 1e-3):
        pts = sol.positions + noise * rng.standard_normal(sol.positions.shape) * (noise > 0)
        pts[0] = 0.0
        for method in (*METHODS, "kalman", "gdm"):
            times, inv = timed(lambda m=method, p=pts: invert_shape(
                p, FORCE, (0, 0, 0), s=sol.s, method=m), repeats)
            err = float(np.sqrt(np.mean((inv.planar.kappa - exact) ** 2)))
            rows.append({"case": f"inverse 31 stations, noise {noise:g}", "method": method,
                         "times": times, "kappa_rms_error": err})
    return rows


def peer(quick: bool) -> dict[str, Any] | None:
    from rodlaw.study.bench import elastica

    if not elastica.available():
        return None
    return elastica.compare_with_rodlaw(quick=quick)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats, a short peer run")
    ap.add_argument("--out", default="bench-out", help="output folder (default bench-out)")
    ap.add_argument("--no-peer", action="store_true", help="skip PyElastica")
    args = ap.parse_args(argv)
    reps = 5 if args.quick else 21
    rows = planar_general(reps) + planar_linear(reps) + spatial(max(3, reps // 2))
    rows += inverse(3 * reps)
    result: dict[str, Any] = {"rows": rows}
    print(f"{'case':38s} {'method':22s} {'rtol':>7s}  {'median [min-max]':28s} error")
    for r in rows:
        err = r.get("tip_error_over_L", r.get("kappa_rms_error"))
        unit = "tip/L" if "tip_error_over_L" in r else "kappa rms"
        rt = f"{r['rtol']:.0e}" if "rtol" in r else ""
        print(f"{r['case']:38s} {r['method']:22s} {rt:>7s}  {spread(r['times']):28s} "
              f"{err:.2e} {unit}")
    if not args.no_peer:
        cmp_ = peer(args.quick)
        result["peer"] = cmp_
        if cmp_ is None:
            print("PyElastica not installed: peer comparison skipped")
        else:
            print(cmp_.get("summary", ""))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / "rod.json", result, default=float)
    try:  # speed-versus-accuracy charts next to the JSON (forward tip error, inverse curvature)
        from rodlaw.viz import speed_accuracy_chart
    except ImportError as exc:
        print(f"rodlaw.viz not importable ({exc}): no chart written")
    else:
        speed_accuracy_chart([r for r in rows if "tip_error_over_L" in r],
                             error_key="tip_error_over_L", group_key="case", annotate_key="rtol",
                             ylabel="tip error / L", title="rod forward solvers",
                             path=out / "rod.png")
        speed_accuracy_chart([r for r in rows if "kappa_rms_error" in r],
                             error_key="kappa_rms_error", group_key="case",
                             ylabel="curvature RMS error (1/length)",
                             title="inverse: curvature from 31 stations",
                             path=out / "rod-inverse.png")
        print(f"wrote {out / 'rod.png'} and {out / 'rod-inverse.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
