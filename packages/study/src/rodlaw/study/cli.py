"""The ``rodlaw`` command.

Every command takes ``--json``: stdout then holds exactly one strict-JSON object (no NaN or
Infinity) and nothing else, on every exit; logs, warnings and progress go to stderr. Exit
codes:

* 0 success (the result);
* 1 bad input: ``{"error": "...", "parameter": "--force"}`` (``parameter`` is the option or
  positional argument at fault, or null), one line ``error: ...`` on stderr;
* 2 a solve or a study that did not converge, or an unexpected failure:
  ``{"converged": false, "error": "...", ...}`` with what was computed;
* 3 ``rodlaw bench --check``: an accuracy worse than the baseline;
* 130 interrupted (Ctrl-C): ``{"error": "interrupted", "parameter": null, "interrupted": true}``.

Under ``--json`` the command's own file descriptor 1 is pointed at stderr while it runs, so
that nothing a library writes (Fortran's LAPACK messages, C code) can reach stdout; the JSON
object is written to the real stdout at the end. Output paths are checked before any work.
No failure prints a traceback unless ``-vv`` is given.

Commands: ``rodlaw study``, ``rodlaw lattice``, ``rodlaw rod``, ``rodlaw estimate``,
``rodlaw estimators``, ``rodlaw render`` and ``rodlaw bench``.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import math
import os
import re
import sys
import traceback
import warnings
from collections.abc import Callable, Iterator, Sequence
from typing import Any, NoReturn, TextIO

from rodlaw.core import check_output, json_text

__all__ = ["main"]

log = logging.getLogger("rodlaw")

EXIT_OK, EXIT_BAD_INPUT, EXIT_NOT_CONVERGED, EXIT_WORSE = 0, 1, 2, 3
EXIT_INTERRUPTED = 130

# options whose value is a comma-separated vector that may start with '-'
_VECTOR_OPTIONS = ("--force", "--moment", "--tangent")
_NUMBER_LIST = re.compile(r"^-?[0-9.]")
#: Largest magnitude of a number typed on the command line, and smallest positive one: beyond
#: them squares and products of the solvers overflow or underflow in double precision.
_LARGEST, _SMALLEST = 1e100, 1e-100
#: The tightest relative tolerance typed: a few units of double precision's round-off.
_TIGHTEST = 1e-15


class BadInput(Exception):
    """A command-line value outside its valid range (exit code 1).

    Parameters
    ----------
    message : str
        What is wrong and what to change.
    parameter : str or None
        The option (``"--force"``) or positional argument (``"FILE"``) at fault, if one is.
    """

    def __init__(self, message: str, parameter: str | None = None) -> None:
        super().__init__(message)
        self.parameter = parameter


class _ParserExit(Exception):
    """argparse wanted to exit (``--help``): status and the text it printed."""

    def __init__(self, status: int, text: str) -> None:
        super().__init__(text)
        self.status = status
        self.text = text


def _argparse_parameter(message: str) -> str | None:
    """The option an argparse error message is about."""
    for pattern in (r"argument ([^\s:]+)", r"arguments are required: ([^\s,]+)",
                    r"unrecognized arguments: (\S+)", r"ambiguous option: ([^\s=]+)",
                    r"one of the arguments ([^\s,]+)"):
        m = re.search(pattern, message)
        if m:
            name = m.group(1).split("/")[0].split("=")[0]
            return "COMMAND" if name == "command" else name
    return None


class _Parser(argparse.ArgumentParser):
    capture_help = False  # under --json: help into the JSON object, not onto stdout

    def error(self, message: str) -> NoReturn:
        raise BadInput(f"{self.prog}: {message}", _argparse_parameter(message))

    def exit(self, status: int = 0, message: str | None = None) -> NoReturn:
        if not _Parser.capture_help:
            super().exit(status, message)
        raise _ParserExit(status, message or "")

    def print_help(self, file: TextIO | None = None) -> None:
        if _Parser.capture_help and file is None:
            raise _ParserExit(0, self.format_help())
        super().print_help(file)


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
        if any(abs(v) > _LARGEST or 0 < abs(v) < _SMALLEST for v in values):
            raise argparse.ArgumentTypeError(
                f"{name} must be three numbers, each 0 or of magnitude in [{_SMALLEST:.0e}, "
                f"{_LARGEST:.0e}] (beyond them the solvers' products overflow or underflow; "
                f"rescale the units), got {text!r}")
        return values
    return parse


def _section(text: str) -> tuple[int, int]:
    m = re.fullmatch(r"\s*(\d+)\s*[xX*,]\s*(\d+)\s*", text)
    if not m:
        raise argparse.ArgumentTypeError(
            f"--section must be NYxNZ with integers >= 2 (e.g. 2x2), got {text!r}")
    ny, nz = int(m.group(1)), int(m.group(2))
    if ny < 2 or nz < 2:
        raise argparse.ArgumentTypeError(
            f"--section must be NYxNZ with integers >= 2 (e.g. 2x2), got {text!r}")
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
        if not (math.isfinite(value) and _SMALLEST <= value <= _LARGEST):
            raise argparse.ArgumentTypeError(
                f"{name} must be a finite number in [{_SMALLEST:.0e}, {_LARGEST:.0e}] (> 0; "
                f"beyond that range the solvers overflow: rescale the units), got {text!r}")
        return value
    return parse


def _fraction(name: str) -> Callable[[str], float]:
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{name} must be a number in (0, 1), got {text!r}") from None
        if not (math.isfinite(value) and _TIGHTEST <= value < 1):
            raise argparse.ArgumentTypeError(
                f"{name} must be a relative tolerance in [{_TIGHTEST:g}, 1), e.g. 1e-10 "
                f"(below {_TIGHTEST:g} it asks for more than double precision holds), "
                f"got {text!r}")
        return value
    return parse


def _load_steps(text: str) -> int | str:
    if text == "auto":
        return "auto"
    return _int_at_least("--load-steps", 1)(text)


class _Sink:
    """What a command prints: the JSON object and the lines for people."""

    def __init__(self) -> None:
        self.obj: dict[str, Any] | None = None
        self.lines: list[str] = []


def _emit(obj: dict[str, Any], as_json: bool, out: _Sink, lines: list[str]) -> None:
    """Hand the command's result to :func:`main`, which prints it once at the end."""
    out.obj, out.lines = obj, lines


def _output_file(path: str, option: str, suffix: str, *, exact: bool = False) -> str:
    """Check an output file before any work (BadInput naming ``option``).

    ``exact``: the suffix must match in case too (as the writer requires).
    """
    if not (path if exact else path.lower()).endswith(suffix):
        raise BadInput(f"{option} must name a {suffix} file, got {path!r}", option)
    try:
        check_output(path, name=option, folder=False)
    except ValueError as exc:
        raise BadInput(str(exc), option) from None
    return path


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
    p.add_argument("--rtol", type=_fraction("--rtol"), default=None,
                   help="relative force tolerance in (0, 1) (default 1e-10)")
    p.add_argument("--max-iter", type=_int_at_least("--max-iter", 1), default=30,
                   help="Newton iterations per load increment (default 30)")
    p.add_argument("--load-steps", type=_load_steps, default="auto",
                   help="'auto' (default: as few as convergence needs) or a number of equal steps")
    p.add_argument("--save", metavar="FILE.npz", default=None,
                   help="write the equilibrium to FILE.npz (whole or not at all)")
    p.set_defaults(run=_run_lattice)


def _run_lattice(args: argparse.Namespace, out: _Sink) -> int:
    from rodlaw.lattice import Lattice, TipLoad, solve_static

    if args.save is not None:
        _output_file(str(args.save), "--save", ".npz", exact=True)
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
    if not eq.converged:
        summary["converged"] = False
        summary.setdefault("error", f"the lattice solve did not converge: "
                                    f"{eq.info.get('reason') or 'no reason given'}")
    if args.save is not None:
        try:
            summary["saved"] = str(eq.save(args.save))
        except OSError as exc:
            raise BadInput(f"--save {args.save!r}: cannot write it ({exc.strerror or exc})",
                           "--save") from None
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
    p.add_argument("--rtol", type=_fraction("--rtol"), default=1e-10,
                   help="integrator relative tolerance in (0, 1) (default 1e-10)")
    p.add_argument("--stations", type=_int_at_least("--stations", 2), default=101,
                   help="output stations (default 101)")
    p.add_argument("--max-nodes", type=_int_at_least("--max-nodes", 8), default=512,
                   help="collocation's node budget: the most intervals it may refine to "
                        "(default 512)")
    p.set_defaults(run=_run_rod)


def _dimensionless_loads(args: argparse.Namespace) -> None:
    """Refuse loads whose dimensionless size |F| L^2 / EI or |M| L / EI overflows."""
    stiff = min(args.stiffness, args.torsion or args.stiffness)
    f = max(abs(v) for v in args.force)
    m = max(abs(v) for v in args.moment)
    for value, what, option in ((f, "|F| L^2 / EI", "--force"), (m, "|M| L / EI", "--moment")):
        if value == 0:
            continue
        power = 2 if option == "--force" else 1
        size = math.log10(value) + power * math.log10(args.length) - math.log10(stiff)
        if size > math.log10(_LARGEST):
            raise BadInput(f"{option} is too large for --length {args.length:g} and --stiffness "
                           f"{stiff:g}: the dimensionless load {what} = 1e{size:.0f} exceeds "
                           f"{_LARGEST:.0e}; reduce {option} or --length", option)


def _run_rod(args: argparse.Namespace, out: _Sink) -> int:
    import time

    from rodlaw.rod import LinearLaw, Rod, solve_forward

    _dimensionless_loads(args)
    gj = args.torsion if args.torsion is not None else args.stiffness
    bend = LinearLaw(args.stiffness)
    rod = Rod(args.length, bending=(bend, bend), torsion=LinearLaw(gj))
    given = {"rod": {"length": args.length, "EI": args.stiffness, "GJ": gj},
             "load": {"force": args.force, "moment": args.moment, "follower": args.follower},
             "method": args.method}
    start = time.perf_counter()
    try:
        sol = solve_forward(rod, force=args.force, moment=args.moment, follower=args.follower,
                            method=args.method, rtol=args.rtol, atol=1e-2 * args.rtol,
                            stations=args.stations, max_nodes=args.max_nodes)
    except RuntimeError as exc:  # ShootingError, CollocationError: no equilibrium found
        reason = _cli_wording(str(exc), "rod")
        _emit({"converged": False, "error": reason, **given,
               "seconds": time.perf_counter() - start}, args.json, out,
              ["converged    False", f"reason       {reason}"])
        return EXIT_NOT_CONVERGED
    seconds = time.perf_counter() - start
    tip, rot = sol.tip_position, sol.tip_rotation
    summary = {
        "converged": True,
        "tip_position": tip, "tip_rotation": rot, "model": sol.model, "method": sol.method,
        "seconds": seconds, "error_estimate": sol.error_estimate, "stable": sol.stable,
        **given,
    }
    summary["method"] = sol.method
    estimate = ("n/a" if sol.error_estimate is None else f"{sol.error_estimate:.2g}")
    lines = [
        f"rod          L = {args.length:g}, EI = {args.stiffness:g}, GJ = {gj:g}",
        f"load         force {args.force}, moment {args.moment}, "
        f"{'follower' if args.follower else 'dead'}",
        f"model        {sol.model} ({sol.method}), error estimate {estimate}",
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


def _run_estimators(args: argparse.Namespace, out: _Sink) -> int:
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
(.vtu/.vtk/.vtp), point data 's' used if present. Without s the arc length is estimated
(the chord lengths corrected by the curvature). At least 5 stations, clamp first, in order.
The shape and loads must be planar. A study's shape-calibration-<i>.csv reads as is.

--estimator auto (the default) fits every built-in estimator and selects one exactly as
`rodlaw study` does (rodlaw.estimators.select, its default rule: the smallest
cross-validation error of the estimators not excluded); the result names the rule.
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
    p.add_argument("--shape", metavar="FILE", default=None,
                   help="measured centerline: .csv/.txt/.dat, .npz, or .vtu/.vtk/.vtp")
    p.add_argument("--types", metavar="FILE", default=None,
                   help="instead of --shape: a pooled per-letter law (a library.json of "
                        "'rodlaw library'), with --sequence: predict that sequence's shape")
    p.add_argument("--sequence", default=None,
                   help="with --types: one letter per cell, clamp first")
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


def _run_predict_sequence(args: argparse.Namespace, out: _Sink) -> int:
    """``rodlaw estimate --types library.json --sequence SEQ --force ...``: the sequence's
    shape with the pooled per-letter law (:func:`rodlaw.study.library.predict_sequence`)."""
    import json
    from pathlib import Path

    import numpy as np

    if args.types is None or args.sequence is None or args.shape is not None:
        raise BadInput("--types and --sequence go together, without --shape (predict a "
                       "sequence with a pooled law)", "--types" if args.types is None
                       else "--sequence" if args.sequence is None else "--shape")
    try:
        doc = json.loads(Path(args.types).read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise BadInput(f"--types {args.types}: cannot read a JSON document ({exc})",
                       "--types") from None
    from rodlaw.study.library import predict_sequence

    try:
        sol = predict_sequence(doc, args.sequence, args.force, args.moment)
    except ValueError as exc:
        raise BadInput(f"--sequence/--types: {exc}", "--sequence") from None
    except (RuntimeError, ArithmeticError) as exc:
        raise BadInput(f"the rod could not predict this load: {exc}", "--force") from None
    s, pts = np.asarray(sol.s, dtype=float), np.asarray(sol.positions, dtype=float)
    res = {"sequence": args.sequence, "types": str(args.types), "force": list(args.force),
           "moment": list(args.moment), "model": sol.model, "s": s.tolist(),
           "positions": pts.tolist(), "tip_position": pts[-1].tolist()}
    if args.out is not None:
        from rodlaw.core import atomic_file

        try:
            check_output(args.out, name="--out", folder=True)
        except ValueError as exc:
            raise BadInput(str(exc), "--out") from None
        folder = Path(args.out)
        folder.mkdir(parents=True, exist_ok=True)
        with atomic_file(folder / "prediction.csv") as tmp:
            np.savetxt(tmp, np.column_stack([s, pts]), delimiter=",", header="s,x,y,z",
                       comments="")
        res["files"] = [str(folder / "prediction.csv")]
    lines = [f"sequence     {args.sequence} ({len(s) - 1} cells, pooled law "
             f"{args.types})",
             f"tip          ({', '.join(f'{v:.6g}' for v in pts[-1])}), model {sol.model}"]
    _emit(res, args.json, out, lines)
    return EXIT_OK


#: The curvature methods of the inverse (rodlaw.rod.curvature: METHODS and the filters
#: registered by rodlaw.rod.inverse; a test keeps the two in step).
def curvature_methods() -> tuple[str, ...]:
    """The names ``--method`` accepts: the inverse's table (:data:`rodlaw.rod.inverse.curvature.
    METHODS`) and any registered plug-in method, read when the command runs."""
    from rodlaw.rod.inverse.curvature import method_names

    return method_names()


def _run_estimate(args: argparse.Namespace, out: _Sink) -> int:
    if args.types is not None or args.sequence is not None:
        return _run_predict_sequence(args, out)
    if args.shape is None:
        raise BadInput("--shape is required: rodlaw estimate needs --shape FILE (a measured "
                       "centerline), or "
                       "--types library.json with --sequence SEQ (a sequence's predicted "
                       "shape)", "--shape")
    methods = curvature_methods()
    if args.method not in methods:
        raise BadInput(f"--method must be one of {', '.join(methods)} (the curvature "
                       f"method of the inverse), got {args.method!r}", "--method")
    if args.out is not None:
        try:
            check_output(args.out, name="--out", folder=True)
        except ValueError as exc:
            raise BadInput(str(exc), "--out") from None

    from rodlaw.study.estimate import estimate_law, read_shape

    points, s = read_shape(args.shape)
    res = estimate_law(points, args.force, args.moment, s=s,
                       estimator=None if args.estimator == "auto" else args.estimator,
                       method=args.method, tangent=args.tangent,
                       tangent_tol=args.tangent_tol, out=args.out,
                       render=not args.no_render, source=str(args.shape))
    par = res["parameters"]
    lines = [
        f"shape        {res['shape']} ({res['n_stations']} stations, L = {res['length']:.6g}, "
        f"s {'from the file' if res['s_source'] == 'given' else 'by arc length from the chords'}"
        ", "
        f"model {res['model']})",
        f"frame        {res['notes'][0].removeprefix('clamp frame: ')}",
        f"estimator    {res['estimator']} (by {res['selection']}; candidates "
        f"{', '.join(c['estimator'] for c in res['selected']['candidates'])})",
        f"law          stiffness at zero {_nan_if_none(res['stiffness_at_zero']):.8g}, law RMS "
        f"residual {_nan_if_none(res['law_rms_residual']):.3g} "
        f"({100 * _nan_if_none(res['law_relative_residual']):.3g}% of the largest moment)",
        f"parameters   {par['chosen']}",
    ]
    for name, cand in res["candidates"].items():
        if "error" in cand:
            lines.append(f"  {name:<12} failed: {cand['error']}")
        else:
            lines.append(f"  {name:<12} stiffness at zero "
                         f"{_nan_if_none(cand['stiffness_at_zero']):.8g}, RMS residual "
                         f"{_nan_if_none(cand['law_rms_residual']):.3g}, CV error "
                         f"{_nan_if_none(cand['parameters']['cv_error']):.3g}"
                         + (f" (excluded: {cand['excluded']})" if cand.get("excluded") else ""))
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
    p.add_argument("--color-by", default=None,
                   help="spring or node field to colour by (default: strain where the file has "
                        "it, else one colour; 'none': one colour)")
    p.add_argument("--no-ghost", action="store_true", help="do not draw the undeformed lattice")
    p.add_argument("--max-springs", type=_int_at_least("--max-springs", 1), default=200_000,
                   help="draw at most this many springs one by one (default 200000)")
    p.add_argument("--title", default=None, help="text at the top of the image")
    p.set_defaults(run=_run_render)


def _run_render(args: argparse.Namespace, out: _Sink) -> int:
    from pathlib import Path

    source = Path(args.file)
    if source.suffix.lower() not in (".npz", ".vtu"):
        raise BadInput(f"FILE must be a .npz (saved Equilibrium) or a .vtu, got {args.file!r}",
                       "FILE")
    if not source.is_file():
        raise BadInput(f"FILE {args.file!r} does not exist" if not source.exists() else
                       f"FILE {args.file!r} is not a file", "FILE")
    _output_file(str(args.out), "--out", ".png")
    if args.color_by is None:
        color_by = "auto"
    else:
        color_by = None if args.color_by.lower() == "none" else args.color_by

    from rodlaw.viz import render_png

    info = render_png(source, args.out, view=args.view, window_size=args.size,
                      color_by=color_by, ghost=not args.no_ghost,
                      max_springs=args.max_springs, title=args.title)
    info["out"] = info.pop("path")
    info["file"] = str(source)
    lines = [
        f"rendered     {info['out']} ({info['window_size'][0]}x{info['window_size'][1]}, "
        f"{info['view']} view, "
        + (f"coloured by {info['color_by']})" if info["color_by"] else "one colour)"),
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


def _num(value: Any, spec: str) -> str:
    """``format(value, spec)``, or n/a for a missing or non-finite number."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "n/a"
    return format(value, spec)


def _study_lines(m: dict[str, Any], scene: Any, out_dir: Any) -> list[str]:
    """The human summary of a study's metrics."""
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
        rows.append((name, _short_basis(e["chosen"]), _num(e['stiffness_at_zero'], '.6g'),
                     _pct_signed(e.get('relative_to_EI_interior')),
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
        rows.append(("output-error", oe["family"], _num(oe['stiffness_at_zero'], '.6g'),
                     _pct_signed(oe.get('relative_to_EI_interior')),
                     "failed" if failed else _pct_or_na(max(rms, default=None)),
                     "failed" if failed else _pct_or_na(max(mx, default=None)), "no"))
    oef = m.get("output_error_field") or {}
    if oef.get("run"):  # the per-cell output-error fit: EI(0) per cell, so no single value
        vals = oef.get("validation") or []
        rms = [v["centerline_rms_error"] for v in vals if v.get("centerline_rms_error")
               is not None]
        mx = [v["centerline_max_error"] for v in vals if v.get("centerline_max_error")
              is not None]
        failed = len(rms) < len(vals)
        rows.append(("output-error-field",
                     f"per cell, {oef['effective_parameters']:.3g} effective parameters",
                     "per cell", "n/a",
                     "failed" if failed else _pct_or_na(max(rms, default=None)),
                     "failed" if failed else _pct_or_na(max(mx, default=None)), "no"))
    width = [max(len(r[j]) for r in rows) for j in range(len(header))]
    table = ["  ".join(f"{c:<{width[j]}}" for j, c in enumerate(r)).rstrip() for r in rows]
    best = "; ".join(f"validation load {i + 1}: EI {_num(v['best_uniform']['EI'], '.6g')}"
                     f", RMS/L {_pct_or_na(v['best_uniform']['centerline_rms_error'])}"
                     for i, v in enumerate(m["validation"]))
    lines = [
        f"scene        {scene.name} ({scene.source}), model {m['model']} "
        f"({', '.join(m['models'])})",
        f"reference    EI_interior {_num(ref['EI_interior'], '.6g')}, tip deflection "
        f"{_num(ref['EI_tip_deflection'], '.6g')}, tip rotation "
        f"{_num(ref['EI_tip_rotation'], '.6g')}",
        "",
        *table,
        "(val: the worst over the validation loads of the centerline error over L)",
        f"best uniform {best}",
        f"selected     {_selected(m.get('selected'))}",
        f"seconds      {m['timings']['total']:.2f}",
        f"report       {out_dir / 'report.md'}",
    ]
    return lines


def _pct_signed(value: float | None) -> str:
    return "n/a" if value is None else f"{100 * value:+.3f}%"


def _selected(sel: dict[str, Any] | None) -> str:
    if not sel or not sel.get("estimator"):
        return "none (every estimator was excluded; see the report)"
    by = f", by {sel['by']}" if sel.get("by") else ""
    return f"{sel['estimator']} ({_short_basis(str(sel.get('chosen') or ''))}){by}"


def _run_study(args: argparse.Namespace, out: _Sink) -> int:
    from .pipeline import StudyConvergenceError, run_study
    from .scene import load_scene

    def progress(message: str) -> None:
        print(message, file=sys.stderr, flush=True)

    if args.out is not None:
        try:
            check_output(args.out, name="--out", folder=True)
        except ValueError as exc:
            raise BadInput(str(exc), "--out") from None
    try:  # run_study loads the scene after starting its chart helper (imports overlap)
        result = run_study(args.scene, out=args.out, render=not args.no_render,
                           progress=progress)
    except StudyConvergenceError as exc:
        partial: dict[str, Any] = {"converged": False, "error": str(exc)}
        try:
            partial["scene"] = load_scene(args.scene).to_dict()
        except (ValueError, OSError):
            partial["scene"] = None
        _emit(partial, args.json, out, ["converged    False", f"reason       {exc}"])
        return EXIT_NOT_CONVERGED
    scene = result.scene
    m = dict(result.metrics)
    m["converged"] = bool(result.converged)
    failures = [str(f) for f in (m.get("failures") or [])]
    if not result.converged:
        m.setdefault("error", "; ".join(failures) or "some validations or rod predictions "
                     f"failed (see {result.out / 'report.md'})")
    try:
        lines = _study_lines(m, scene, result.out)
    except (KeyError, TypeError, ValueError, IndexError) as exc:  # a partial metrics object
        log.debug("study summary: %s", exc)
        lines = [f"scene        {scene.name}", f"report       {result.out / 'report.md'}"]
    if not result.converged:
        lines += [f"failed       {f}" for f in failures] or [
            "failed       some rod predictions failed (see the report)"]
    _emit(m, args.json, out, lines)
    return EXIT_OK if result.converged else EXIT_NOT_CONVERGED


# ---------------------------------------------------------------------- bench
#: ``rodlaw bench`` lives in the rodlaw-bench distribution (rodlaw-study does not depend on it):
#: the command module is the entry point ``bench`` of this group (see rodlaw.bench.cli).
_COMMANDS_GROUP = "rodlaw.commands"
_BENCH_MISSING = ("rodlaw bench needs the rodlaw-bench package: pip install rodlaw-bench "
                  "(in the rodlaw repository: uv pip install -e packages/bench)")


def _bench_command(name: str = "bench") -> Any:
    """The command module ``name`` (``bench``, ``library``) registered by rodlaw-bench, or None
    if it is not installed."""
    from importlib.metadata import entry_points

    for ep in entry_points(group=_COMMANDS_GROUP, name=name):
        try:
            return ep.load()
        except ImportError as exc:  # installed but broken: as if missing, with the cause
            log.debug("entry point %s = %s does not load: %s", ep.name, ep.value, exc)
            raise BadInput(f"{_missing(name)}; the installed one does not import ({exc})",
                           "COMMAND") from None
    return None


def _missing(name: str) -> str:
    return _BENCH_MISSING.replace("rodlaw bench needs", f"rodlaw {name} needs")


class _BenchParser(_Parser):
    """The ``bench`` sub-parser: takes its arguments from rodlaw-bench when first used.

    The entry point is looked up only when ``rodlaw bench`` is typed, so that the other
    commands do not pay for it; without rodlaw-bench the command is a one-line exit 1.
    """

    _command: Any = None
    _entry = "bench"  # the entry point's name (``library``: rodlaw library)

    def parse_known_args(self, args: Any = None, namespace: Any = None) -> Any:
        if self._command is None:
            command = _bench_command(self._entry)
            if command is None:
                raise BadInput(_missing(self._entry), "COMMAND")
            command.add_arguments(self)
            self.description = command.DESCRIPTION
            self.set_defaults(run=_run_bench, bench_command=command)
            self._command = command
        return super().parse_known_args(args, namespace)


class _LibraryParser(_BenchParser):
    """The ``library`` sub-parser: rodlaw-bench's ``library`` command (sequence libraries on
    Dask), looked up when first used."""

    _entry = "library"


def _add_bench(sub: argparse._SubParsersAction) -> None:
    saved = sub._parser_class  # type: ignore[attr-defined]
    try:
        sub._parser_class = _BenchParser  # type: ignore[attr-defined]
        sub.add_parser("bench", help="speed against accuracy: sweep every method's accuracy "
                                     "knobs (needs rodlaw-bench)")
        sub._parser_class = _LibraryParser  # type: ignore[attr-defined]
        sub.add_parser("library", help="a sequence library: one study per sequence on Dask, "
                                       "per-type laws pooled (needs rodlaw-bench)")
    finally:
        sub._parser_class = saved  # type: ignore[attr-defined]


def _run_bench(args: argparse.Namespace, out: _Sink) -> int:
    code, doc, lines = args.bench_command.run(args)
    _emit(doc, args.json, out, lines)
    return int(code)


# ---------------------------------------------------------------------- main
def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="rodlaw", description=__doc__.split("\n\n")[0] if __doc__ else None,
                     allow_abbrev=False)
    parser.add_argument("--version", action="store_true", help="print the version and exit")
    parser.add_argument("--json", action="store_true", dest="json_first",
                        help="print exactly one JSON object on stdout (also after a command)")
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--json", action="store_true",
                        help="print exactly one JSON object on stdout, on every exit")
    common.add_argument("-v", "--verbose", action="count", default=0,
                        help="log progress to stderr (-vv for debug, and tracebacks)")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser)
    sub._parser_class = _Parser  # type: ignore[attr-defined]
    orig = sub.add_parser
    commands: dict[str, argparse.ArgumentParser] = {}

    def add_parser(name: str, **kw: Any) -> argparse.ArgumentParser:
        # no abbreviations: '--js' must not pass for '--json' (which is detected exactly)
        commands[name] = orig(name, parents=[common], allow_abbrev=False, **kw)
        return commands[name]

    sub.add_parser = add_parser  # type: ignore[method-assign]
    _add_lattice(sub)
    _add_rod(sub)
    _add_estimators(sub)
    _add_estimate(sub)
    _add_render(sub)
    _add_study(sub)
    _add_bench(sub)
    parser.set_defaults(_commands=commands)
    return parser


#: API parameter names (as library messages start with them) and their command-line
#: spellings, where the CLI does not simply spell name_x as --name-x.
_API_NAMES = {
    "path": "--out", "window_size": "--size", "EI": "--stiffness", "GJ": "--torsion",
    "bending": "--stiffness", "threads": "--blas-threads", "result": "FILE", "points": "--shape",
    "shape": "--shape", "scene": "SCENE", "names": "BENCH", "bench": "BENCH", "view": "--view",
}
#: API options that the command line does not offer
_API_ONLY = ("plane_tol", "min_step")
#: the path-valued arguments of each command and their spellings
_PATH_ARGS = {"shape": "--shape", "file": "FILE", "scene": "SCENE", "out": "--out",
              "save": "--save", "baseline": "--baseline"}
_MEMORY_HINTS = {
    "lattice": ("reduce --cells or --section", "--cells"),
    "study": ("reduce [lattice] cells or section in the scene", "SCENE"),
    "bench": ("run fewer benches, or with --quick", "BENCH"),
    "render": ("reduce --size or --max-springs", "--max-springs"),
    "estimate": ("use fewer stations in --shape", "--shape"),
    "rod": ("reduce --stations", "--stations"),
}


def _spelling(name: str, options: set[str]) -> str | None:
    """The command-line spelling of an API parameter name, if the command has one."""
    if name in _API_NAMES and _API_NAMES[name] in options:
        return _API_NAMES[name]
    option = "--" + name.replace("_", "-")
    return option if option in options else None


def _cli_wording(message: str, command: str | None,
                 options: set[str] | None = None) -> str:
    """A library message in the command line's words (options as the user types them)."""
    options = options or set()
    m = re.match(r"([A-Za-z_]\w*)(?=[\s:,.'(])", message)
    if m and not message.startswith("--"):
        option = _spelling(m.group(1), options)
        if option is not None and option.startswith("--"):
            message = option + message[m.end():]
            pair = re.match(r"(--[\w-]+ and )([A-Za-z_]\w*)\b", message)  # "force and moment"
            second = _spelling(pair.group(2), options) if pair else None
            if pair and second and second.startswith("--"):
                message = pair.group(1) + second + message[pair.end():]

    def inline(match: re.Match[str]) -> str:
        option = _spelling(match.group(1), options)
        return f"{option} {match.group(3)}" if option and option.startswith("--") \
            else match.group(0)

    message = re.sub(r"\b([A-Za-z_]\w*)=(['\"]?)([\w.+-]+)\2", inline, message)
    for option in sorted(options):  # bare multi-word API names the command offers
        name = option[2:].replace("-", "_")
        if option.startswith("--") and "_" in name:
            message = re.sub(rf"(?<![\w-]){name}\b(?! \(--)", f"{name} ({option})", message)
    for name in _API_ONLY:
        message = re.sub(rf"\b{name}\b(?! \(Python API only\))",
                         f"{name} (Python API only)", message)
    if command == "render":
        message = message.replace("(or None for one colour)", "(or 'none' for one colour)")
        message = message.replace("must be None (one colour)",
                                  "must be 'none' (one colour) or left out")
    return " ".join(message.split())  # one line


def _parameter_of(message: str, args: argparse.Namespace | None,
                  options: set[str]) -> str | None:
    """The parameter a library message is about: the option it starts with, or the path."""
    m = re.match(r"(--[\w-]+|[A-Z]+\b)", message)
    if m and m.group(1) in options:
        return m.group(1)
    m = re.match(r"(?:unknown |invalid )?([A-Za-z_]\w*)(?=[\s:,.'(])", message)
    if m:
        option = _spelling(m.group(1), options)
        if option is not None:
            return option
    if args is not None:
        for attr, spelling in _PATH_ARGS.items():
            value = getattr(args, attr, None)
            if isinstance(value, str | os.PathLike) and str(value) and \
                    message.startswith(str(value)) and spelling in options:
                return spelling
    return None


def _path_parameter(filename: Any, args: argparse.Namespace | None) -> str | None:
    if args is None or filename is None:
        return None
    name = os.path.abspath(os.fspath(filename))
    for attr, spelling in _PATH_ARGS.items():
        value = getattr(args, attr, None)
        if isinstance(value, str | os.PathLike) and str(value):
            mine = os.path.abspath(os.fspath(value))
            if name == mine or name.startswith(mine + os.sep) or mine.startswith(name + os.sep):
                return spelling
    return None


def _failure(exc: BaseException, command: str | None, args: argparse.Namespace | None,
             options: set[str]) -> tuple[int, dict[str, Any]]:
    """The exit code and the JSON object of a failure."""
    import numpy as np

    if isinstance(exc, KeyboardInterrupt):
        return EXIT_INTERRUPTED, {"error": "interrupted (Ctrl-C); nothing was written",
                                  "parameter": None, "interrupted": True}
    if isinstance(exc, BadInput):
        message = _cli_wording(str(exc), command, options)
        return EXIT_BAD_INPUT, {"error": message, "parameter": exc.parameter or
                                _parameter_of(message, args, options)}
    if isinstance(exc, MemoryError):
        hint, parameter = _MEMORY_HINTS.get(command or "", ("make the problem smaller", None))
        return EXIT_BAD_INPUT, {"error": f"out of memory: the problem is too large for this "
                                         f"machine; {hint}", "parameter": parameter}
    if isinstance(exc, np.linalg.LinAlgError):
        return EXIT_NOT_CONVERGED, {
            "converged": False, "parameter": None,
            "error": f"a linear-algebra step failed ({_cli_wording(str(exc), command)}): the "
                     "problem is singular or too ill-conditioned at these inputs"}
    if isinstance(exc, ValueError):
        message = _cli_wording(str(exc), command, options)
        parameter = _parameter_of(message, args, options)
        if parameter is None and type(exc).__name__ == "SceneError":
            parameter = "SCENE"
        return EXIT_BAD_INPUT, {"error": message, "parameter": parameter}
    if isinstance(exc, OSError):
        where = exc.filename if exc.filename is not None else ""
        parameter = _path_parameter(exc.filename, args)
        what = f" {str(where)!r}" if where else ""
        return EXIT_BAD_INPUT, {
            "error": f"cannot access{what}: {exc.strerror or exc}"
                     + (f"; check {parameter}" if parameter else ""),
            "parameter": parameter}
    if isinstance(exc, ArithmeticError):
        return EXIT_BAD_INPUT, {
            "error": f"a number overflowed or was undefined ({type(exc).__name__}: {exc}): the "
                     "inputs are too large or too small in magnitude; rescale them (other units)",
            "parameter": None}
    if isinstance(exc, RuntimeError):  # a solve that found no equilibrium
        return EXIT_NOT_CONVERGED, {"converged": False, "parameter": None,
                                    "error": _cli_wording(str(exc), command, options)}
    return EXIT_NOT_CONVERGED, {
        "converged": False, "parameter": None,
        "error": f"unexpected failure ({type(exc).__name__}: {' '.join(str(exc).split())}); "
                 "rerun with -vv for the traceback and please report it"}


@contextlib.contextmanager
def _stdout_to_stderr(enabled: bool) -> Iterator[None]:
    """Point file descriptor 1 (and sys.stdout) at stderr for the duration of the block.

    Fortran and C code (LAPACK's ``xerbla``, VTK) write to descriptor 1 directly; under
    ``--json`` nothing but the JSON object may reach stdout.
    """
    if not enabled:
        yield
        return
    saved = None
    try:
        if sys.stdout is not None:
            sys.stdout.flush()
        saved = os.dup(1)
        os.dup2(2, 1)
    except (OSError, ValueError, AttributeError):  # no descriptors 1/2 (embedded): skip
        if saved is not None:
            os.close(saved)
        saved = None
    try:
        with contextlib.redirect_stdout(sys.stderr):
            yield
    finally:
        if saved is not None:
            with contextlib.suppress(OSError, ValueError, AttributeError):
                sys.stdout.flush()
            os.dup2(saved, 1)
            os.close(saved)


def _verbosity(argv: Sequence[str]) -> int:
    n = 0
    for tok in argv:
        if tok == "--verbose":
            n += 1
        elif re.fullmatch(r"-v+", tok):
            n += len(tok) - 1
    return n


def _warning_lines(caught: list[warnings.WarningMessage]) -> list[str]:
    seen: list[str] = []
    for w in caught:
        text = " ".join(str(w.message).split())
        if text not in seen:
            seen.append(text)
    return seen


def main(argv: Sequence[str] | None = None, out: TextIO | None = None) -> int:
    """Run the command line; returns the exit code.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments (default ``sys.argv[1:]``).
    out : text stream, optional
        Where the result goes (default stdout); logs, warnings and errors go to stderr.

    Returns
    -------
    int
        0 success, 1 bad input, 2 not converged (or an unexpected failure), 3 worse than
        the bench baseline (``--check``), 130 interrupted.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    stdout = sys.stdout if out is None else out
    head = argv[:argv.index("--")] if "--" in argv else argv
    as_json = "--json" in head
    verbose = _verbosity(head)
    sink = _Sink()
    state: dict[str, Any] = {"command": None, "args": None, "options": set()}
    error: dict[str, Any] | None = None
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("%(name)s: %(message)s"))
    root = logging.getLogger("rodlaw")
    with _stdout_to_stderr(as_json), warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("default")
        try:
            code = _dispatch(argv, as_json, sink, state, root, handler, verbose)
        except SystemExit:
            raise  # argparse's --help without --json: help on stdout, exit 0
        except BaseException as exc:
            code, error = _failure(exc, state["command"], state["args"], state["options"])
            if verbose >= 2:
                traceback.print_exception(exc, file=sys.stderr)
        finally:
            root.removeHandler(handler)
    notes = _warning_lines(caught)
    for text in notes:
        print(f"warning: {text}", file=sys.stderr)
    obj = error if error is not None else sink.obj
    if error is None and code == EXIT_NOT_CONVERGED and obj is not None:
        obj = dict(obj)  # a partial result: converged false and why, in the CLI's words
        obj["converged"] = False
        obj["error"] = _cli_wording(str(obj.get("error") or obj.get("reason") or
                                        "did not converge"), state["command"],
                                    state["options"])
    if obj is not None and "error" in obj:
        print(f"error: {obj['error']}", file=sys.stderr)
    if as_json:
        obj = dict(obj) if obj is not None else {"exit_code": code}
        if notes:
            listed = [str(w) for w in obj.get("warnings") or []]
            obj["warnings"] = listed + [w for w in notes if w not in listed]
        written = _write(stdout, json_text(obj) + "\n")
    else:
        written = _write(stdout, "\n".join(sink.lines) + "\n") if error is None and \
            sink.lines else True
    return code if written or code else EXIT_NOT_CONVERGED


def _write(stdout: TextIO, text: str) -> bool:
    """Write the result; a reader that went away (``| head``) is not a traceback.

    Returns False (after one line on stderr) if the result could not be written.
    """
    if stdout is None:  # started with stdout closed (`>&-`): nowhere to write
        print("error: stdout is closed: the result cannot be written", file=sys.stderr)
        return False
    try:
        stdout.write(text)
        stdout.flush()
    except BrokenPipeError:
        with contextlib.suppress(OSError, ValueError):  # no "Exception ignored" at exit
            os.dup2(os.open(os.devnull, os.O_WRONLY), stdout.fileno())
    except (OSError, ValueError) as exc:
        print(f"error: cannot write the result to stdout ({exc})", file=sys.stderr)
        return False
    return True


def _dispatch(argv: list[str], as_json: bool, sink: _Sink, state: dict[str, Any],
              root: logging.Logger, handler: logging.Handler, verbose: int) -> int:
    """Parse and run one command (exceptions are turned into exits by :func:`main`)."""
    parser = build_parser()
    _Parser.capture_help = as_json
    try:
        args = parser.parse_args(_join_negative_vectors(argv))
    except _ParserExit as exc:  # --help under --json: the help text in the JSON object
        sink.obj = {"help": exc.text}
        return exc.status
    finally:
        _Parser.capture_help = False
    state["args"] = args
    state["command"] = args.command
    if args.command is not None:
        commands = args._commands
        actions = commands[args.command]._actions
        state["options"] = ({o for a in actions for o in a.option_strings if o.startswith("--")}
                            | {str(a.metavar) for a in actions if not a.option_strings})
    if args.version:
        from importlib.metadata import version

        text = f"rodlaw-study {version('rodlaw-study')}"
        _emit({"version": version("rodlaw-study")}, as_json, sink, [text])
        return EXIT_OK
    if args.command is None:
        if not as_json:
            parser.print_help(sys.stderr)
        raise BadInput("no command given: choose one of " + ", ".join(args._commands)
                       + " (rodlaw --help)", "COMMAND")
    root.addHandler(handler)
    root.setLevel(logging.WARNING - 10 * min(args.verbose, 2))
    return int(args.run(args, sink))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
