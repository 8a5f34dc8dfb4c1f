"""The ``rodlaw`` command.

Every command takes ``--json``: stdout then holds exactly one JSON object;
logs and progress go to stderr. Exit codes: 0 success, 1 bad input (the
message names the parameter and its valid range), 2 a solve that did not
converge (the JSON still prints, with ``converged: false``).

Commands: ``rodlaw study``, ``rodlaw lattice``, ``rodlaw rod``, ``rodlaw estimate``,
``rodlaw estimators``, ``rodlaw render`` and ``rodlaw bench`` (exit code 3: an accuracy
worse than the baseline, with ``--check``).
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import re
import sys
from collections.abc import Callable, Sequence
from typing import Any, NoReturn, TextIO

import numpy as np

__all__ = ["main"]

log = logging.getLogger("rodlaw")

EXIT_OK, EXIT_BAD_INPUT, EXIT_NOT_CONVERGED, EXIT_WORSE = 0, 1, 2, 3

# options whose value is a comma-separated vector that may start with '-'
_VECTOR_OPTIONS = ("--force", "--moment", "--tangent")
_NUMBER_LIST = re.compile(r"^-?[0-9.]")


class BadInput(Exception):
    """A command-line value outside its valid range (exit code 1)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise BadInput(f"{self.prog}: {message}")


def _join_negative_vectors(argv: Sequence[str]) -> list[str]:
    """Let ``--force -0.001,0.003,0`` mean ``--force=-0.001,0.003,0``."""
    out: list[str] = []
    i = 0
    while i < len(argv):
        tok = argv[i]
        if tok in _VECTOR_OPTIONS and i + 1 < len(argv) and _NUMBER_LIST.match(argv[i + 1]):
            out.append(f"{tok}={argv[i + 1]}")
            i += 2
            continue
        out.append(tok)
        i += 1
    return out


def _vector(name: str) -> Callable[[str], list[float]]:
    def parse(text: str) -> list[float]:
        parts = [p for p in re.split(r"[,\s]+", text.strip()) if p]
        try:
            values = [float(p) for p in parts]
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{name} must be three numbers x,y,z (e.g. 0,0.004,0), got {text!r}") from None
        if len(values) != 3 or not all(math.isfinite(v) for v in values):
            raise argparse.ArgumentTypeError(
                f"{name} must be three finite numbers x,y,z (e.g. 0,0.004,0), got {text!r}")
        return values
    return parse


def _section(text: str) -> tuple[int, int]:
    m = re.fullmatch(r"\s*(\d+)\s*[xX*,]\s*(\d+)\s*", text)
    if not m:
        raise argparse.ArgumentTypeError(
            f"section must be NYxNZ with integers >= 2 (e.g. 2x2), got {text!r}")
    ny, nz = int(m.group(1)), int(m.group(2))
    if ny < 2 or nz < 2:
        raise argparse.ArgumentTypeError(
            f"section must be NYxNZ with integers >= 2 (e.g. 2x2), got {text!r}")
    return ny, nz


def _int_at_least(name: str, minimum: int) -> Callable[[str], int]:
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{name} must be an integer >= {minimum}, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"{name} must be an integer >= {minimum}, got {value}")
        return value
    return parse


def _positive(name: str) -> Callable[[str], float]:
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number > 0, got {text!r}") from None
        if not (math.isfinite(value) and value > 0):
            raise argparse.ArgumentTypeError(f"{name} must be a finite number > 0, got {text!r}")
        return value
    return parse


def _load_steps(text: str) -> int | str:
    if text == "auto":
        return "auto"
    return _int_at_least("--load-steps", 1)(text)


def _emit(obj: dict[str, Any], as_json: bool, out: TextIO, lines: list[str]) -> None:
    if as_json:
        out.write(json.dumps(obj, default=_jsonable) + "\n")
    else:
        out.write("\n".join(lines) + "\n")


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"not JSON serializable: {type(obj).__name__}")


# ---------------------------------------------------------------------- lattice
def _add_lattice(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "lattice", help="solve one lattice cantilever under a tip load",
        description="Solve a spring-lattice cantilever (clamped at x = 0) under a tip wrench.")
    p.add_argument("--cells", type=_int_at_least("--cells", 1), default=30,
                   help="cubes along the rod (default 30)")
    p.add_argument("--section", type=_section, default=(2, 2),
                   help="nodes across y and z as NYxNZ (default 2x2)")
    p.add_argument("--spacing", type=_positive("--spacing"), default=1.0,
                   help="cube edge length (default 1)")
    p.add_argument("--stiffness", type=_positive("--stiffness"), default=1.0,
                   help="spring constant of every spring (default 1)")
    p.add_argument("--force", type=_vector("--force"), required=True,
                   help="tip force FX,FY,FZ (global components unless --follower)")
    p.add_argument("--moment", type=_vector("--moment"), default=[0.0, 0.0, 0.0],
                   help="tip moment MX,MY,MZ about the tip-face centroid (default 0,0,0)")
    p.add_argument("--follower", action="store_true",
                   help="loads keep their components in the tip frame (default: dead)")
    p.add_argument("--method", choices=("newton", "arc-length", "relaxation"), default="newton")
    p.add_argument("--solver", choices=("banded", "superlu"), default="banded")
    p.add_argument("--rtol", type=_positive("--rtol"), default=None,
                   help="relative force tolerance (default 1e-10)")
    p.add_argument("--max-iter", type=_int_at_least("--max-iter", 1), default=30,
                   help="Newton iterations per load increment (default 30)")
    p.add_argument("--load-steps", type=_load_steps, default="auto",
                   help="'auto' (default: as few as convergence needs) or a number of equal steps")
    p.add_argument("--save", metavar="FILE.npz", default=None,
                   help="write the equilibrium to FILE.npz (whole or not at all)")
    p.set_defaults(run=_run_lattice)


def _run_lattice(args: argparse.Namespace, out: TextIO) -> int:
    from rodlaw.lattice import Lattice, TipLoad, solve_static

    if args.save is not None and not str(args.save).endswith(".npz"):
        raise BadInput(f"--save must name a .npz file, got {args.save!r}")
    lattice = Lattice.cantilever(cells=args.cells, section=args.section, spacing=args.spacing,
                                 stiffness=args.stiffness)
    load = TipLoad(force=args.force, moment=args.moment, follower=args.follower)
    log.info("solving %r under force %s, moment %s (%s)", lattice, args.force, args.moment,
             "follower" if args.follower else "dead")
    eq = solve_static(lattice, load, method=args.method, solver=args.solver, rtol=args.rtol,
                      max_iter=args.max_iter, load_steps=args.load_steps,
                      raise_on_failure=False)
    summary = eq.summary()
    summary["lattice"] = lattice.describe()
    summary["load"] = load.to_dict()
    if args.save is not None:
        summary["saved"] = str(eq.save(args.save))
    tip = eq.tip_displacement
    lines = [
        f"lattice      {lattice!r}",
        f"load         force {args.force}, moment {args.moment}, "
        f"{'follower' if args.follower else 'dead'}",
        f"converged    {eq.converged} (load factor {eq.load_factor:.6g}, "
        f"|R| = {eq.residual:.3g}, tolerance {eq.tolerance:.3g})",
        f"stable       {'not assessed' if eq.stable is None else eq.stable}",
        f"tip          displacement ({tip[0]:.8g}, {tip[1]:.8g}, {tip[2]:.8g})",
        f"effort       {eq.iterations} iterations, {eq.load_steps} load steps, "
        f"{eq.seconds:.3g} s ({eq.method}, {eq.solver})",
    ]
    if args.save is not None:
        lines.append(f"saved        {summary['saved']}")
    if not eq.converged:
        lines.append(f"reason       {eq.info.get('reason')}")
    _emit(summary, args.json, out, lines)
    return EXIT_OK if eq.converged else EXIT_NOT_CONVERGED


# ---------------------------------------------------------------------- rod
def _add_rod(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "rod", help="solve one Kirchhoff rod cantilever (linear laws) under a tip load",
        description="Solve a clamped Kirchhoff rod (linear laws) under a tip wrench, with the "
                    "smallest model the loads need (planar when they lie in a principal plane).")
    p.add_argument("--length", type=_positive("--length"), required=True, help="rod length L")
    p.add_argument("--stiffness", type=_positive("--stiffness"), required=True,
                   help="bending stiffness EI about both principal axes")
    p.add_argument("--torsion", type=_positive("--torsion"), default=None,
                   help="torsional stiffness GJ (default: equal to --stiffness)")
    p.add_argument("--force", type=_vector("--force"), required=True,
                   help="tip force FX,FY,FZ (global components unless --follower)")
    p.add_argument("--moment", type=_vector("--moment"), default=[0.0, 0.0, 0.0],
                   help="tip moment MX,MY,MZ (default 0,0,0)")
    p.add_argument("--follower", action="store_true",
                   help="loads keep their components in the tip frame (default: dead)")
    p.add_argument("--method", choices=("auto", "elastica", "shooting", "collocation"),
                   default="auto", help="formulation (default auto: the cheapest that applies)")
    p.add_argument("--rtol", type=_positive("--rtol"), default=1e-10,
                   help="integrator relative tolerance (default 1e-10)")
    p.add_argument("--stations", type=_int_at_least("--stations", 2), default=101,
                   help="output stations (default 101)")
    p.set_defaults(run=_run_rod)


def _run_rod(args: argparse.Namespace, out: TextIO) -> int:
    import time

    from rodlaw.rod import LinearLaw, Rod, solve_forward

    if not args.rtol < 1:
        raise BadInput(f"--rtol must be in (0, 1), got {args.rtol}")
    bend = LinearLaw(args.stiffness)
    rod = Rod(args.length, bending=(bend, bend),
              torsion=LinearLaw(args.torsion if args.torsion is not None else args.stiffness))
    start = time.perf_counter()
    sol = solve_forward(rod, force=args.force, moment=args.moment, follower=args.follower,
                        method=args.method, rtol=args.rtol, atol=1e-2 * args.rtol,
                        stations=args.stations)
    seconds = time.perf_counter() - start
    tip, rot = sol.tip_position, sol.tip_rotation
    summary = {
        "tip_position": tip, "tip_rotation": rot, "model": sol.model, "method": sol.method,
        "seconds": seconds, "error_estimate": sol.error_estimate, "stable": sol.stable,
        "rod": {"length": args.length, "EI": args.stiffness,
                "GJ": args.torsion if args.torsion is not None else args.stiffness},
        "load": {"force": args.force, "moment": args.moment, "follower": args.follower},
    }
    lines = [
        f"rod          L = {args.length:g}, EI = {args.stiffness:g}, "
        f"GJ = {summary['rod']['GJ']:g}",
        f"load         force {args.force}, moment {args.moment}, "
        f"{'follower' if args.follower else 'dead'}",
        f"model        {sol.model} ({sol.method}), error estimate {sol.error_estimate:.2g}",
        f"stable       {'not assessed' if sol.stable is None else sol.stable}",
        f"tip          position ({tip[0]:.10g}, {tip[1]:.10g}, {tip[2]:.10g})",
        f"tip frame    a3 = ({rot[0, 2]:.8g}, {rot[1, 2]:.8g}, {rot[2, 2]:.8g})",
        f"seconds      {seconds:.3g}",
    ]
    _emit(summary, args.json, out, lines)
    return EXIT_OK


# ---------------------------------------------------------------------- estimators
def _add_estimators(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "estimators", help="list the law estimators (built-in and plugins)",
        description="List the registered law estimators with their source (built-in, or the "
                    "distribution whose 'rodlaw.estimators' entry point brought it) and the "
                    "plugins that failed to load.")
    p.set_defaults(run=_run_estimators)


def _run_estimators(args: argparse.Namespace, out: TextIO) -> int:
    import warnings

    from rodlaw.estimators.registry import (
        ENTRY_POINT_GROUP,
        PluginWarning,
        available,
        load_plugins,
        plugin_errors,
    )

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PluginWarning)  # reported below, once
        load_plugins()
    estimators = [e.to_dict() for e in available()]
    errors = [f.to_dict() for f in plugin_errors()]
    for error in errors:
        print(f"warning: {error['message']}", file=sys.stderr)
    summary = {"estimators": estimators, "errors": errors, "entry_point_group": ENTRY_POINT_GROUP}
    header = {"name": "name", "source": "source", "description": "description"}
    rows = [header, *estimators]
    width = {k: max(len(r[k]) for r in rows) for k in ("name", "source")}
    lines = [f"{r['name']:<{width['name']}}  {r['source']:<{width['source']}}  "
             f"{r['description']}".rstrip() for r in rows]
    lines.append(f"{len(estimators)} estimator{'s' if len(estimators) != 1 else ''}"
                 + (f"; {len(errors)} plugin{'s' if len(errors) != 1 else ''} failed to load "
                    "(see stderr)" if errors else ""))
    _emit(summary, args.json, out, lines)
    return EXIT_OK


# ---------------------------------------------------------------------- estimate
_ESTIMATE_DESCRIPTION = """\
Estimate the bending law q = Q(kappa) of a rod from one measured centerline (e.g. from
molecular dynamics or an experiment) and the tip loads that bent it: the law, its plot and
its parameters.

ASSUMPTION: the shape is loaded only at its tip, by a dead force F and a dead moment M about
the tip point (the last station). The bending moment along the rod then comes from the
moment-arm identity
    q(s) = M + (r(L) - r(s)) x F
with no differentiation. Distributed loads (gravity, contact, drag) violate it and bias the
law without any sign of it in the shape.

The clamp is the first station. The shape is moved into the rod's clamp frame: translated so
that the first station is the origin and, if the tangent there is not +x, rotated by the
smallest rotation that takes it to +x; F and M are given in the file's frame and rotated the
same way. The clamp tangent is estimated from the first stations (the shape is rotated only
if it differs from +x by more than --tangent-tol and the estimate's own uncertainty), unless
--tangent gives it.

Files: CSV (.csv/.txt/.dat) with 3 columns x,y,z, or a header naming x,y,z and optionally s;
NPZ with an array 'points' (n,3) or arrays 'x','y','z', optionally 's'; a VTK polyline
(.vtu/.vtk/.vtp), point data 's' used if present. Without s the chord length is used. At
least 5 stations, clamp first, in order. The shape and loads must be planar.

--estimator auto (the default) fits every built-in estimator and keeps the one with the
fewest coefficients whose cross-validation error is within one standard error of the best.
With --out DIR: law.png, samples.csv and result.json, written whole or not at all."""


def _tangent(text: str) -> list[float] | None:
    if text.strip().lower() == "auto":
        return None
    return _vector("--tangent")(text)


def _angle_tol(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--tangent-tol must be an angle >= 0 in rad, got {text!r}") from None
    if not (math.isfinite(value) and value >= 0):
        raise argparse.ArgumentTypeError(
            f"--tangent-tol must be a finite angle >= 0 in rad, got {text!r}")
    return value


def _nan_if_none(value: float | None) -> float:
    return float("nan") if value is None else value


def _add_estimate(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "estimate", help="a law from your own measured centerline (loaded at its tip only)",
        description=_ESTIMATE_DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--shape", metavar="FILE", required=True,
                   help="measured centerline: .csv/.txt/.dat, .npz, or .vtu/.vtk/.vtp")
    p.add_argument("--force", type=_vector("--force"), required=True,
                   help="dead tip force FX,FY,FZ in the file's frame")
    p.add_argument("--moment", type=_vector("--moment"), default=[0.0, 0.0, 0.0],
                   help="dead tip moment MX,MY,MZ about the tip point (default 0,0,0)")
    p.add_argument("--estimator", default="auto",
                   help="a registered estimator (see 'rodlaw estimators'), or 'auto' (default)")
    p.add_argument("--method", default="tikhonov",
                   help="curvature method of the inverse (default tikhonov; also spline, "
                        "savgol, fd, kalman, gdm)")
    p.add_argument("--tangent", type=_tangent, default=None, metavar="auto|TX,TY,TZ",
                   help="clamp tangent in the file's frame (default auto: estimated)")
    p.add_argument("--tangent-tol", type=_angle_tol, default=1e-4, metavar="RAD",
                   help="an estimated tangent within this angle of +x counts as +x "
                        "(default 1e-4)")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="write law.png, samples.csv and result.json into DIR")
    p.add_argument("--no-render", action="store_true", help="with --out: skip law.png")
    p.set_defaults(run=_run_estimate)


def _run_estimate(args: argparse.Namespace, out: TextIO) -> int:
    from rodlaw.study.estimate import estimate_law, read_shape

    points, s = read_shape(args.shape)
    try:
        res = estimate_law(points, args.force, args.moment, s=s,
                           estimator=None if args.estimator == "auto" else args.estimator,
                           method=args.method, tangent=args.tangent,
                           tangent_tol=args.tangent_tol, out=args.out,
                           render=not args.no_render, source=str(args.shape))
    except ValueError as exc:
        message = str(exc)
        for name, option in (("out ", "--out "), ("tangent ", "--tangent "),
                             ("method ", "--method ")):
            if message.startswith(name):  # name the option the user typed
                message = option + message[len(name):]
        raise BadInput(message) from exc
    par = res["parameters"]
    lines = [
        f"shape        {res['shape']} ({res['n_stations']} stations, L = {res['length']:.6g}, "
        f"s {'from the file' if res['s_source'] == 'given' else 'by chord length'}, "
        f"model {res['model']})",
        f"frame        {res['notes'][0].removeprefix('clamp frame: ')}",
        f"estimator    {res['estimator']} ({res['selection']})",
        f"law          stiffness at zero {res['stiffness_at_zero']:.8g}, law RMS residual "
        f"{res['law_rms_residual']:.3g}",
        f"parameters   {par['chosen']}",
    ]
    for name, cand in res["candidates"].items():
        if "error" in cand:
            lines.append(f"  {name:<12} failed: {cand['error']}")
        else:
            lines.append(f"  {name:<12} stiffness at zero {cand['stiffness_at_zero']:.8g}, "
                         f"RMS residual {cand['law_rms_residual']:.3g}, CV error "
                         f"{_nan_if_none(cand['parameters']['cv_error']):.3g}")
    if "out" in res:
        lines.append(f"wrote        {res['out']} ({', '.join(res['files'])})")
    lines.append("assumption   loaded at the tip only: q(s) = M + (r(L) - r(s)) x F")
    _emit(res, args.json, out, lines)
    return EXIT_OK


# ---------------------------------------------------------------------- render
def _size(text: str) -> tuple[int, int]:
    m = re.fullmatch(r"\s*(\d+)\s*[xX*,]\s*(\d+)\s*", text)
    if not m or not all(16 <= int(v) <= 8192 for v in m.groups()):
        raise argparse.ArgumentTypeError(
            f"--size must be WIDTHxHEIGHT in pixels, 16..8192 each (e.g. 800x600), got {text!r}")
    return int(m.group(1)), int(m.group(2))


def _add_render(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "render", help="render a saved lattice result off screen to a PNG",
        description="Render a saved lattice result (an Equilibrium .npz from 'rodlaw lattice "
                    "--save', or a lattice .vtu) off screen: the deformed springs coloured by a "
                    "field, the undeformed lattice as a ghost, the tip loads as arrows. Large "
                    "lattices are drawn by their outer faces (the output says so).")
    p.add_argument("file", metavar="FILE", help="FILE.npz (a saved Equilibrium) or FILE.vtu")
    p.add_argument("--out", metavar="FILE.png", required=True, help="output PNG")
    p.add_argument("--view", choices=("side", "iso"), default="side",
                   help="side: the bending plane (default); iso: isometric")
    p.add_argument("--size", type=_size, default=(800, 600),
                   help="image WIDTHxHEIGHT in pixels (default 800x600)")
    p.add_argument("--color-by", default="strain",
                   help="spring or node field to colour by (default strain; 'none': one colour)")
    p.add_argument("--no-ghost", action="store_true", help="do not draw the undeformed lattice")
    p.add_argument("--max-springs", type=_int_at_least("--max-springs", 1), default=200_000,
                   help="draw at most this many springs one by one (default 200000)")
    p.add_argument("--title", default=None, help="text at the top of the image")
    p.set_defaults(run=_run_render)


def _run_render(args: argparse.Namespace, out: TextIO) -> int:
    from pathlib import Path

    from rodlaw.viz import render_png

    source = Path(args.file)
    if source.suffix.lower() not in (".npz", ".vtu"):
        raise BadInput(f"FILE must be a .npz (saved Equilibrium) or a .vtu, got {args.file!r}")
    if not source.is_file():
        raise BadInput(f"FILE {args.file!r} does not exist")
    if not str(args.out).lower().endswith(".png"):
        raise BadInput(f"--out must name a .png file, got {args.out!r}")
    color_by = None if args.color_by.lower() == "none" else args.color_by
    try:
        info = render_png(source, args.out, view=args.view, window_size=args.size,
                          color_by=color_by, ghost=not args.no_ghost,
                          max_springs=args.max_springs, title=args.title)
    except ValueError as exc:
        message = str(exc)
        for name, option in (("color_by ", "--color-by "), ("path ", "--out "),
                             ("max_springs ", "--max-springs ")):
            if message.startswith(name):  # name the option the user typed
                message = option + message[len(name):]
        raise BadInput(message) from exc
    info["out"] = info.pop("path")
    info["file"] = str(source)
    lines = [
        f"rendered     {info['out']} ({info['window_size'][0]}x{info['window_size'][1]}, "
        f"{info['view']} view, coloured by {info['color_by']})",
        f"drew         {info['n_springs_drawn']} of {info['n_springs']} springs "
        f"(mode {info['mode']})",
        f"seconds      {info['seconds']:.3g}",
    ]
    if info["note"]:
        lines.insert(2, f"note         {info['note']}")
    _emit(info, args.json, out, lines)
    return EXIT_OK


# ---------------------------------------------------------------------- study
def _add_study(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "study", help="run the validation study (default: the paper's scene)",
        description="Run the validation study of a scene: solve the lattice under the "
                    "calibration loads, invert the measured shapes into moment-curvature "
                    "samples, fit the estimators, predict the lattice under the validation "
                    "loads with the rod model and each law, and compare with the lattice's own "
                    "sections. Writes metrics.json, report.md (open it first), charts, VTK "
                    "files and renders into --out DIR, whole or not at all. Progress goes to "
                    "stderr; --json prints metrics.json alone on stdout.")
    p.add_argument("scene", nargs="?", default="paper", metavar="SCENE",
                   help="a built-in scene name or a scene .toml file (default: paper, the "
                        "paper's case 1 for calibration and case 2 for validation)")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="output folder (default rodlaw-out/<scene name>); an existing one is "
                        "replaced only if it holds a previous study")
    p.add_argument("--no-render", action="store_true",
                   help="skip the lattice renders (VTK files and charts are still written)")
    p.set_defaults(run=_run_study)


def _short_basis(chosen: str) -> str:
    return chosen.split(" by ")[0]


def _pct_or_na(value: float | None) -> str:
    return "n/a" if value is None else f"{100 * value:.4f}%"


def _run_study(args: argparse.Namespace, out: TextIO) -> int:
    from .pipeline import StudyConvergenceError, run_study
    from .scene import load_scene

    def progress(message: str) -> None:
        print(message, file=sys.stderr, flush=True)

    try:  # run_study loads the scene after starting its chart helper (imports overlap)
        result = run_study(args.scene, out=args.out, render=not args.no_render,
                           progress=progress)
    except StudyConvergenceError as exc:
        print(f"error: {exc}", file=sys.stderr)
        if args.json:
            _emit({"converged": False, "error": str(exc),
                   "scene": load_scene(args.scene).to_dict()}, True, out, [])
        return EXIT_NOT_CONVERGED
    scene = result.scene
    m = result.metrics
    ref = m["reference"]
    header = ("estimator", "basis", "EI(0)", "vs EI_int", "val RMS/L", "val max/L",
              "extrapolated")
    rows = [header]
    for name, e in m["estimators"].items():
        vals = e["validation"]
        rms = [v["centerline_rms_error"] for v in vals if v.get("centerline_rms_error")
               is not None]
        mx = [v["centerline_max_error"] for v in vals if v.get("centerline_max_error")
              is not None]
        failed = len(rms) < len(vals)
        rows.append((name, _short_basis(e["chosen"]), f"{e['stiffness_at_zero']:.6g}",
                     f"{100 * e['relative_to_EI_interior']:+.3f}%",
                     "failed" if failed else _pct_or_na(max(rms, default=None)),
                     "failed" if failed else _pct_or_na(max(mx, default=None)),
                     "yes" if any(v.get("extrapolated") for v in vals) else "no"))
    oe = m.get("output_error") or {}
    if oe.get("run"):
        vals = oe["validation"]
        rms = [v["centerline_rms_error"] for v in vals if v.get("centerline_rms_error")
               is not None]
        mx = [v["centerline_max_error"] for v in vals if v.get("centerline_max_error")
              is not None]
        failed = len(rms) < len(vals) or not oe["success"]
        rows.append(("output-error", oe["family"], f"{oe['stiffness_at_zero']:.6g}",
                     f"{100 * oe['relative_to_EI_interior']:+.3f}%",
                     "failed" if failed else _pct_or_na(max(rms, default=None)),
                     "failed" if failed else _pct_or_na(max(mx, default=None)), "no"))
    width = [max(len(r[j]) for r in rows) for j in range(len(header))]
    table = ["  ".join(f"{c:<{width[j]}}" for j, c in enumerate(r)).rstrip() for r in rows]
    best = "; ".join(f"validation load {i + 1}: EI {v['best_uniform']['EI'] or float('nan'):.6g}"
                     f", RMS/L {_pct_or_na(v['best_uniform']['centerline_rms_error'])}"
                     for i, v in enumerate(m["validation"]))
    lines = [
        f"scene        {scene.name} ({scene.source}), model {m['model']} "
        f"({', '.join(m['models'])})",
        f"reference    EI_interior {ref['EI_interior']:.6g}, tip deflection "
        f"{ref['EI_tip_deflection']:.6g}, tip rotation {ref['EI_tip_rotation']:.6g}",
        "",
        *table,
        "(val: the worst over the validation loads of the centerline error over L)",
        f"best uniform {best}",
        f"selected     {m['selected']['estimator']} ({_short_basis(m['selected']['chosen'])})",
        f"seconds      {m['timings']['total']:.2f}",
        f"report       {result.out / 'report.md'}",
    ]
    if not result.converged:
        lines.append("warning      some rod predictions failed (see the report)")
    _emit(m, args.json, out, lines)
    return EXIT_OK if result.converged else EXIT_NOT_CONVERGED


# ---------------------------------------------------------------------- bench
_BENCH_NAMES = ("lattice", "rod", "inverse", "estimators", "study", "stability", "all")


def _add_bench(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "bench", help="speed against accuracy: sweep every method's accuracy knobs",
        description="Sweep each method's accuracy knobs and measure wall time (median of "
                    "repeats, min-max spread) against error (a closed form where one exists, "
                    "else a converged run at the tightest settings); run the peers "
                    "(OpenSeesPy, PyElastica) on the same problems where installed "
                    "(rodlaw-study[peers]). Writes bench.csv, one time-against-error chart "
                    "per family (log-log, Pareto front marked), scaling.png and summary.md "
                    "(the fastest point within each error budget) into --out DIR. The sweeps "
                    "run as Dask tasks: locally by default, on a dask.distributed cluster "
                    "with --scheduler. --quick (under a minute) is compared with the baseline "
                    "shipped with rodlaw: accuracy changes are checked, time changes are "
                    "advisory.")
    p.add_argument("names", nargs="*", default=["all"], metavar="BENCH",
                   help=f"what to run: {', '.join(_BENCH_NAMES)} (default all)")
    p.add_argument("--out", metavar="DIR", default="bench-out",
                   help="output folder (default bench-out)")
    p.add_argument("--quick", action="store_true",
                   help="the short sweeps (under a minute for all; what the tests run)")
    p.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="a dask.distributed scheduler address, e.g. tcp://10.0.0.5:8786 "
                        "(default: run on this machine)")
    p.add_argument("--workers", type=_int_at_least("--workers", 1), default=1,
                   help="local worker processes without --scheduler (default 1: timings "
                        "do not compete for the cores)")
    p.add_argument("--blas-threads", type=_int_at_least("--blas-threads", 0), default=1,
                   help="BLAS threads per task (default 1: reproducible timings on a shared "
                        "machine; 0: as the environment sets them)")
    p.add_argument("--baseline", metavar="CSV", default=None,
                   help="compare with this bench.csv (default with --quick: the baseline "
                        "shipped with rodlaw; 'none' to skip)")
    p.add_argument("--check", action="store_true",
                   help="exit with code 3 if an accuracy is worse than the baseline's")
    p.set_defaults(run=_run_bench)


def _run_bench(args: argparse.Namespace, out: TextIO) -> int:
    from pathlib import Path

    from .bench import default_baseline, run_bench

    bad = [n for n in args.names if n not in _BENCH_NAMES]
    if bad:
        raise BadInput(f"unknown bench {', '.join(map(repr, bad))}; choose from "
                       f"{', '.join(_BENCH_NAMES)}")
    baseline: Path | None
    if args.baseline is None:
        baseline = default_baseline() if args.quick else None
    elif args.baseline.lower() == "none":
        baseline = None
    else:
        baseline = Path(args.baseline)
        if not baseline.is_file():
            raise BadInput(f"--baseline {args.baseline!r}: no such file")
    if baseline is not None and not baseline.is_file():
        log.warning("no baseline at %s: nothing to compare with", baseline)
        baseline = None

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
        from .bench.report import comparison_text

        lines += ["", f"against the baseline {baseline}:", comparison_text(c)]
    doc = {"rows": result.rows, "csv": str(result.csv), "summary": str(result.summary),
           "charts": [str(p) for p in result.charts], "seconds": result.seconds,
           "comparison": c}
    _emit(doc, args.json, out, lines)
    failed = counts.get("failed", 0)
    if failed:
        print(f"warning: {failed} bench task(s) failed (see {result.summary})",
              file=sys.stderr)
    if args.check and c is not None and c["worse"]:
        print(f"error: {len(c['worse'])} accuracy figure(s) worse than the baseline",
              file=sys.stderr)
        return EXIT_WORSE
    return EXIT_OK


# ---------------------------------------------------------------------- main
def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="rodlaw", description=__doc__.split("\n\n")[0] if __doc__ else None)
    parser.add_argument("--version", action="store_true", help="print the version and exit")
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--json", action="store_true",
                        help="print exactly one JSON object on stdout")
    common.add_argument("-v", "--verbose", action="count", default=0,
                        help="log progress to stderr (-vv for debug)")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser)
    sub._parser_class = _Parser  # type: ignore[attr-defined]
    orig = sub.add_parser

    def add_parser(name: str, **kw: Any) -> argparse.ArgumentParser:
        return orig(name, parents=[common], **kw)

    sub.add_parser = add_parser  # type: ignore[method-assign]
    _add_lattice(sub)
    _add_rod(sub)
    _add_estimators(sub)
    _add_estimate(sub)
    _add_render(sub)
    _add_study(sub)
    _add_bench(sub)
    return parser


def main(argv: Sequence[str] | None = None, out: TextIO | None = None) -> int:
    """Run the command line; returns the exit code."""
    out = sys.stdout if out is None else out
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    try:
        args = parser.parse_args(_join_negative_vectors(argv))
    except BadInput as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if args.version:
        from importlib.metadata import version

        out.write(f"rodlaw-study {version('rodlaw-study')}\n")
        return EXIT_OK
    if args.command is None:
        parser.print_help(sys.stderr)
        return EXIT_BAD_INPUT
    level = logging.WARNING - 10 * min(args.verbose, 2)
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("%(name)s: %(message)s"))
    root = logging.getLogger("rodlaw")
    root.addHandler(handler)
    root.setLevel(level)
    try:
        return int(args.run(args, out))
    except (BadInput, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except RuntimeError as exc:  # a rod solve that found no equilibrium
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_NOT_CONVERGED
    finally:
        root.removeHandler(handler)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
