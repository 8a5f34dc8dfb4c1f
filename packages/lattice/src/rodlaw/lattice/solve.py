"""``solve_static``: large-deformation static equilibrium of a lattice."""

from __future__ import annotations

import logging
import math
import time
import warnings
from collections.abc import Callable, Iterable
from typing import Any

import numpy as np

from ._checks import rtol_value
from .assembly import Assembler
from .continuation import ArcLength, LoadStepping, PathResult, arc_length, load_control
from .equilibrium import Equilibrium
from .errors import ConvergenceError, LargeStrainWarning, LatticeWarning
from .geometry import Lattice
from .linsolve import LinearSolver, is_positive_definite, resolve_solver
from .loads import LoadModel, NodalLoad, TipLoad
from .newton import NewtonOptions, tolerance
from .relaxation import RelaxationOptions, dynamic_relaxation
from .springs import FAMILIES, FamilySprings, law_strain_range

__all__ = ["METHODS", "solve_static"]

log = logging.getLogger("rodlaw.lattice")

#: Solution methods of :func:`solve_static`.
METHODS = ("newton", "arc-length", "relaxation")


#: A displacement must exceed the node positions' round-off (``8 eps`` times the lattice's
#: extent) this many times: below it, the positions cannot hold the answer to 1e-6.
RESOLUTION = 1e6


def _load_norm(asm: Assembler) -> float:
    """Norm of the full load over the free dofs, in the reference state."""
    ref = asm.state(asm.full_positions(np.zeros(asm.n_free)))
    return float(np.linalg.norm(asm.free_vector(asm.external(ref, 1.0))))


def _check_resolved(asm: Assembler, u: np.ndarray, converged: bool, f_ext: float) -> None:
    """Refuse a load whose response the node positions cannot represent.

    Positions are stored in absolute coordinates, so they resolve a displacement only down to
    their round-off, ``8 eps`` times the lattice's extent (5e-14 on the paper's lattice). A
    load whose response lies below :data:`RESOLUTION` times that would come back as round-off
    (a tip of 0, or 16% off), however converged the residual looks.
    """
    if not converged:
        return
    umax = float(np.max(np.abs(u))) if u.size else 0.0
    if f_ext > 0 and umax < RESOLUTION * asm.position_roundoff:
        raise ValueError(
            f"load is too small to resolve: its largest displacement ({umax:.3g}) is below "
            f"{RESOLUTION:.0e} times the round-off of the node positions "
            f"({asm.position_roundoff:.3g} for this lattice's size), so the answer would be "
            "round-off. Apply a larger load (the response is linear at this size: scale the "
            "result back) or express the lattice in units where its loads are larger "
            "(--force, --moment)")


def solve_static(
    lattice: Lattice,
    load: TipLoad | NodalLoad | Iterable[TipLoad | NodalLoad],
    *,
    method: str = "newton",
    rtol: float | None = None,
    atol: float | None = None,
    max_iter: int = 30,
    load_steps: int | str | LoadStepping = "auto",
    solver: str | LinearSolver | Callable[..., np.ndarray] = "banded",
    line_search: bool | str = "auto",
    ordering: str = "auto",
    arc: ArcLength | None = None,
    relaxation: RelaxationOptions | None = None,
    check_stability: bool = True,
    raise_on_failure: bool = True,
    strain_limit: float | None = None,
) -> Equilibrium:
    """Solve the lattice for static equilibrium under a load (large deformations).

    Parameters
    ----------
    lattice : Lattice
    load : TipLoad, NodalLoad or a list of them
        Applied at load factor 1.
    method : {"newton", "arc-length", "relaxation"}
        ``newton``: Newton-Raphson with the exact tangent and adaptive load
        steps. ``arc-length``: Riks/Crisfield continuation, follows limit
        points (a failed path reports those it passed, ``info["limit_points"]``,
        and the largest load factor reached, ``info["max_load_factor"]``).
        ``relaxation``: dynamic relaxation (independent check; slow for
        slender lattices).
    rtol : float, optional
        Relative force tolerance, in (0, 1): converged when
        ``|R| <= atol + rtol |f_ext|`` (default 1e-10, 1e-8 for relaxation).
    atol : float, optional
        Absolute force tolerance, >= 0 (default ``1e-14`` times the lattice's
        force scale, the smallest ``k l0``: 1e-14 on the paper's lattice). A
        load larger than ``atol`` never converges in 0 iterations.
    max_iter : int
        Newton iterations per load increment.
    load_steps : "auto", int or LoadStepping
        ``auto`` tries the full load first and cuts/grows increments as
        convergence requires; an int gives that many equal increments.
    solver : "banded", "superlu", a LinearSolver or a callable f(A, b) -> x
        Sparse linear solver of the Newton steps.
    line_search : bool or "auto"
        Energy line search along Newton steps; ``auto`` uses it only to retry
        an increment that failed with full steps.
    ordering : {"auto", "natural", "rcm"}
        Numbering of the free dofs (band width).
    arc : ArcLength, optional
        Options of the arc-length method.
    relaxation : RelaxationOptions, optional
        Options of dynamic relaxation (``rtol``/``atol`` above override theirs).
    check_stability : bool
        For conservative loads, test the converged tangent for positive
        definiteness: the last Newton factorization tells when the final
        correction was negligible (below 1e-8 of the lattice's extent),
        otherwise one more band Cholesky does.
    raise_on_failure : bool
        Raise :class:`ConvergenceError` (carrying the partial result) when the
        solve fails; otherwise return it with ``converged = False``.
    strain_limit : float, optional
        Largest spring strain ``|l / l0 - 1|`` accepted without a
        :class:`LargeStrainWarning` (> 0; ``math.inf``: never warn). Default: the
        spring law's ``strain_range`` (10 % for the built-in laws).

    Returns
    -------
    Equilibrium
        Every number it reports (positions, residual, tolerance, summary) is
        finite: a state that overflows is a failed solve.

    Raises
    ------
    ValueError
        Bad options (named, with their valid range), or loads and lattices whose
        magnitudes overflow the solve (checked before any work).
    ConvergenceError
        The solve failed and ``raise_on_failure`` is True.

    Warns
    -----
    LargeStrainWarning
        The equilibrium strains a spring beyond ``strain_limit``.
    LatticeWarning
        The equilibrium found is unstable.
    """
    if not isinstance(lattice, Lattice):
        raise TypeError(f"lattice must be a Lattice (e.g. Lattice.cantilever(cells=30)), got "
                        f"{type(lattice).__name__}")
    if method not in METHODS:
        raise ValueError(f"method must be one of {list(METHODS)} (--method), got {method!r}")
    if rtol is not None:
        rtol = rtol_value(rtol, "1e-10")
    limit = law_strain_range(lattice.law) if strain_limit is None else _strain_limit(
        strain_limit)
    t0 = time.perf_counter()
    loads = LoadModel(lattice, load)
    lin = resolve_solver(solver)
    asm = Assembler(lattice, loads, ordering=ordering)
    if rtol is None:
        rtol = 1e-8 if method == "relaxation" else 1e-10
    if atol is None:
        atol = 1e-14 * float(np.min(lattice.stiffness * lattice.rest_length))
    opts = NewtonOptions(rtol=rtol, atol=atol, max_iter=max_iter, line_search=line_search)
    if isinstance(load_steps, LoadStepping):
        stepping = load_steps
    elif load_steps == "auto":
        stepping = LoadStepping()
    elif isinstance(load_steps, str):
        raise ValueError(f"load_steps must be 'auto' or an integer >= 1 (--load-steps), "
                         f"got {load_steps!r}")
    else:
        stepping = LoadStepping.fixed(load_steps)
    info: dict[str, Any] = {"rtol": rtol, "atol": atol, "n_free_dof": asm.n_free,
                            "half_bandwidth": asm.kd,
                            "strain_limit": None if math.isinf(limit) else limit}
    per_family = strain_limit is None and isinstance(lattice.law, FamilySprings)
    if per_family:  # each spring is checked against its own family's law
        info["strain_limits"] = {f: None if math.isinf(r) else r
                                 for f, r in lattice.law.strain_ranges.items()}  # type: ignore[union-attr]

    # the solvers test every residual, step and state for finiteness themselves: numpy's
    # floating-point warnings on the way (an overflowing iterate) would only be noise
    pr: PathResult | None = None
    floor_limited, f_ext = False, _load_norm(asm)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore", under="ignore"):
        if method == "relaxation":
            ropts = relaxation or RelaxationOptions()
            ropts = RelaxationOptions(**{**ropts.__dict__, "rtol": rtol, "atol": atol})
            rr = dynamic_relaxation(asm, ropts)
            # relaxation iterates at the full load: a failed run's state is still at factor 1
            u, lam_reached = rr.u, 1.0
            converged, iterations, residual, tol = (rr.converged, rr.iterations, rr.residual,
                                                    rr.tolerance)
            history, reason = rr.history, rr.reason
            factors, states = ([0.0, 1.0], [np.zeros_like(u), u]) if rr.converged else (
                [0.0], [np.zeros_like(u)])
            info["damping"] = ropts.damping
            floor_limited = rr.converged and tol > 10.0 * (atol + rtol * f_ext)
        else:
            pr = (arc_length(asm, lin, opts, arc or ArcLength()) if method == "arc-length"
                  else load_control(asm, lin, opts, stepping))
            u, lam_reached, converged = pr.u, pr.load_factor, pr.converged
            iterations, residual, tol = pr.iterations, pr.residual, pr.tolerance
            history = pr.history
            factors, states, reason = pr.factors, pr.states, pr.reason
            info.update(pr.info)

        u, lam_reached, converged, residual, tol, reason = _finite_state(
            asm, opts, u, lam_reached, converged, residual, tol, reason, factors, states)
        _check_resolved(asm, u, converged, f_ext)
        if floor_limited:
            warnings.warn(
                f"dynamic relaxation stopped at the residual's round-off floor ({tol:.3g}), "
                f"{tol / max(f_ext, 1e-300):.2g} of the load: the requested rtol ({rtol:g}) "
                "is out of reach at this load, and relaxation's answer is only as accurate "
                "as that floor (Newton, --method newton, steps to the linear answer "
                "exactly); apply a larger load or use Newton", LatticeWarning, stacklevel=2)
        positions = asm.full_positions(u)
        stable = _stability(asm, lattice, loads, method, converged, check_stability, pr,
                            positions)
        if (stable is False and method == "newton" and not isinstance(load_steps, LoadStepping)
                and load_steps == "auto"):
            # one big increment can land on an unstable branch where a stable one exists:
            # follow the load path in small increments that refuse to jump to instability
            log.info("the equilibrium found is unstable; following the load path with a "
                     "stability guard")
            guarded = LoadStepping(initial=0.05, max_step=0.05, guard_stability=True)
            pr2 = load_control(asm, lin, opts, guarded)
            if pr2.converged:
                pos2 = asm.full_positions(pr2.u)
                stable2 = _stability(asm, lattice, loads, method, True, True, pr2, pos2)
                if stable2:
                    pr, positions, stable = pr2, pos2, stable2
                    u, lam_reached, converged = pr.u, pr.load_factor, pr.converged
                    iterations += pr.iterations
                    residual, tol, history = pr.residual, pr.tolerance, pr.history
                    factors, states, reason = pr.factors, pr.states, pr.reason
                    info.update(pr.info)
                    info["recovered"] = ("one increment landed on an unstable state; the load path "
                                         "followed in guarded increments reached a stable one")
    if stable is False:
        warnings.warn(
            "the equilibrium found is unstable (tangent stiffness not positive definite): the "
            "structure would leave this state under any disturbance (e.g. past a buckling "
            "load). A stable state may exist on another branch: add a small imperfection to "
            "the load, or follow the path with load_steps=N (--load-steps N) or "
            "method='arc-length' (--method arc-length).",
            LatticeWarning, stacklevel=2)
    seconds = time.perf_counter() - t0
    eq = Equilibrium(
        lattice=lattice, loads=loads.loads, positions=positions, load_factor=float(lam_reached),
        converged=bool(converged), stable=stable, iterations=int(iterations),
        residual=float(residual), tolerance=float(tol),
        residual_history=np.asarray(history, dtype=float),
        path_factors=np.asarray(factors, dtype=float),
        path_positions=np.stack([asm.full_positions(s) for s in states]),
        method=method, solver=getattr(lin, "name", type(lin).__name__), seconds=seconds,
        info={**info, "reason": reason},
    )
    if converged:
        log.info("equilibrium in %d iterations, %d load steps, %.3g s (|R| = %.3g)", iterations,
                 eq.load_steps, seconds, residual)
        worst, worst_limit, law_name = _worst_strain(eq, limit, per_family)
        if worst is not None:
            cell = int(lattice.cell[worst])
            where = f"spring {worst}" + ("" if cell < 0 else f", cell {cell}")
            warnings.warn(
                f"the equilibrium strains a spring by {abs(eq.strains[worst]):.3g} (|l/l0 - 1|, "
                f"{where}), beyond the {worst_limit:.3g} its spring law ({law_name}) is meant "
                "for (its strain_range): the numbers depend on the law's extrapolation, and an "
                "inextensible rod model fitted to this shape would not describe the structure. "
                "Lower "
                "the load, or raise the law's strain_range / solve_static(strain_limit=...) "
                "(Python API) if such strains are intended.",
                LargeStrainWarning, stacklevel=2)
    elif raise_on_failure:
        if "mechanism" in reason:
            hint = "Fix the supports or springs so that no part of the lattice can move freely."
        elif "overflow" in reason or "non-finite" in reason:
            hint = ("Check the load against the lattice's stiffness and size (the state grew "
                    "beyond floating point), or follow the path with load_steps=N "
                    "(--load-steps N).")
        elif method == "relaxation":
            hint = "Or use method='newton' (--method newton, the default)."
        elif method == "arc-length":  # the reason already says what to change
            hint = ("(The path was followed by arc length already: past a limit point no "
                    "other method reaches a larger load on it.)" if info.get("limit_points")
                    else "Or try method='newton' (--method newton) with load_steps=<more> "
                    "(--load-steps N).")
        else:
            hint = ("Try load_steps=<more> (--load-steps N), method='arc-length' "
                    "(--method arc-length, past limit points), or a larger max_iter "
                    "(--max-iter).")
        raise ConvergenceError(
            f"static solve did not converge: {reason}. Last state at load factor "
            f"{lam_reached:.6g}, residual {residual:.3g}. {hint}",
            positions=positions, load_factor=float(lam_reached), residual=float(residual),
            partial=eq)
    return eq


def _worst_strain(eq: Equilibrium, limit: float,
                  per_family: bool) -> tuple[int | None, float, str]:
    """The spring most beyond its strain limit (None if none), its limit and its law's name."""
    law = eq.lattice.law
    if not per_family:
        if eq.max_strain > limit:
            return eq.max_strain_spring, limit, type(law).__name__
        return None, limit, type(law).__name__
    limits = eq.strain_limits
    over = np.abs(eq.strains) / limits
    worst = int(np.argmax(over))
    if not over[worst] > 1.0:
        return None, float(limits[worst]), ""
    fam = int(eq.lattice.family[worst])
    member = law.laws[fam]  # type: ignore[union-attr]
    return worst, float(limits[worst]), f"{type(member).__name__}, {FAMILIES[fam]} family"


def _strain_limit(value: object) -> float:
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        x = math.nan
    if not x > 0:
        raise ValueError(f"strain_limit must be a number > 0 (the largest |l/l0 - 1| accepted "
                         f"without a LargeStrainWarning; math.inf never warns), got {value!r}")
    return x


def _finite_state(asm: Assembler, opts: NewtonOptions, u: np.ndarray, lam: float,
                  converged: bool, residual: float, tol: float, reason: str,
                  factors: list[float], states: list[np.ndarray]) -> tuple[
                      np.ndarray, float, bool, float, float, str]:
    """Make every number of the result finite, or the result a failure.

    A state that overflowed (non-finite positions, or a residual that cannot be
    evaluated there) is replaced by the last evaluable state of the load path (the
    reference state at worst) and the solve fails; a non-finite residual or
    tolerance of a failed solve is re-evaluated at the reported state under the
    full load.
    """

    def evaluate(v: np.ndarray) -> tuple[float, float]:
        st = asm.state(asm.full_positions(v))
        return float(np.linalg.norm(asm.residual(st, 1.0))), tolerance(asm, st, 1.0, opts)

    if converged and not (math.isfinite(residual) and math.isfinite(tol)
                          and residual <= tol):  # pragma: no cover - guarded by the solvers
        converged = False
        reason = f"non-finite residual {residual!r} or tolerance {tol!r}"
    if not (math.isfinite(residual) and math.isfinite(tol)) or not np.all(np.isfinite(u)):
        ok = bool(np.all(np.isfinite(u)))
        if ok:
            residual, tol = evaluate(u)
            ok = math.isfinite(residual) and math.isfinite(tol)
        if not ok:
            converged = False
            for i in range(len(states) - 1, -1, -1):
                if np.all(np.isfinite(states[i])):
                    residual, tol = evaluate(states[i])
                    if math.isfinite(residual) and math.isfinite(tol):
                        u, lam = states[i].copy(), float(factors[i])
                        break
            else:  # pragma: no cover - the reference state evaluates for any admitted load
                raise ValueError(
                    "the solve overflowed even at the reference state: the load is too large "
                    "for the lattice's stiffness and size (reduce --force/--moment)")
            reason = (f"{reason}; the state overflowed (non-finite positions or forces): the "
                      f"last finite state, at load factor {lam:.6g}, is reported")
    return u, lam, converged, residual, tol, reason


def _stability(asm: Assembler, lattice: Lattice, loads: LoadModel, method: str, converged: bool,
               check: bool, pr: Any, positions: np.ndarray) -> bool | None:
    """Positive definiteness of the converged tangent (None: not assessed)."""
    if not (converged and check and loads.conservative):
        return None
    last = None if (method == "relaxation" or pr is None) else pr.last
    fac = None if last is None else last.factorization
    if (fac is not None and fac.positive_definite is not None
            and last.last_step <= 1e-8 * (1.0 + float(np.max(np.abs(lattice.nodes))))):
        # the last Newton factorization is of the converged state to within round-off
        return bool(fac.positive_definite)
    return is_positive_definite(asm.tangent(asm.state(positions), 1.0))
