"""``solve_static``: large-deformation static equilibrium of a lattice."""

from __future__ import annotations

import logging
import time
import warnings
from collections.abc import Callable, Iterable
from typing import Any

import numpy as np

from .assembly import Assembler
from .continuation import ArcLength, LoadStepping, arc_length, load_control
from .equilibrium import Equilibrium
from .errors import ConvergenceError, LatticeWarning
from .geometry import Lattice
from .linsolve import LinearSolver, is_positive_definite, resolve_solver
from .loads import LoadModel, NodalLoad, TipLoad
from .newton import NewtonOptions
from .relaxation import RelaxationOptions, dynamic_relaxation

__all__ = ["METHODS", "solve_static"]

log = logging.getLogger("rodlaw.lattice")

#: Solution methods of :func:`solve_static`.
METHODS = ("newton", "arc-length", "relaxation")


def solve_static(
    lattice: Lattice,
    load: TipLoad | NodalLoad | Iterable[TipLoad | NodalLoad],
    *,
    method: str = "newton",
    rtol: float | None = None,
    atol: float = 1e-14,
    max_iter: int = 30,
    load_steps: int | str | LoadStepping = "auto",
    solver: str | LinearSolver | Callable[..., np.ndarray] = "banded",
    line_search: bool | str = "auto",
    ordering: str = "auto",
    arc: ArcLength | None = None,
    relaxation: RelaxationOptions | None = None,
    check_stability: bool = True,
    raise_on_failure: bool = True,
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
        points. ``relaxation``: dynamic relaxation (independent check; slow
        for slender lattices).
    rtol : float, optional
        Relative force tolerance: converged when ``|R| <= atol + rtol |f_ext|``
        (default 1e-10, 1e-8 for relaxation).
    atol : float
        Absolute force tolerance.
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

    Returns
    -------
    Equilibrium
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {list(METHODS)}, got {method!r}")
    t0 = time.perf_counter()
    loads = LoadModel(lattice, load)
    lin = resolve_solver(solver)
    asm = Assembler(lattice, loads, ordering=ordering)
    if rtol is None:
        rtol = 1e-8 if method == "relaxation" else 1e-10
    opts = NewtonOptions(rtol=rtol, atol=atol, max_iter=max_iter, line_search=line_search)
    if isinstance(load_steps, LoadStepping):
        stepping = load_steps
    elif load_steps == "auto":
        stepping = LoadStepping()
    elif isinstance(load_steps, str):
        raise ValueError(f"load_steps must be 'auto' or an integer >= 1, got {load_steps!r}")
    else:
        stepping = LoadStepping.fixed(load_steps)
    info: dict[str, Any] = {"rtol": rtol, "atol": atol, "n_free_dof": asm.n_free,
                            "half_bandwidth": asm.kd}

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
    else:
        pr = (arc_length(asm, lin, opts, arc or ArcLength()) if method == "arc-length"
              else load_control(asm, lin, opts, stepping))
        u, lam_reached, converged = pr.u, pr.load_factor, pr.converged
        iterations, residual, tol, history = pr.iterations, pr.residual, pr.tolerance, pr.history
        factors, states, reason = pr.factors, pr.states, pr.reason
        info.update(pr.info)

    positions = asm.full_positions(u)
    stable = _stability(asm, lattice, loads, method, converged, check_stability, locals().get("pr"),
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
            "the load, or follow the path with load_steps=N or method='arc-length'.",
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
    elif raise_on_failure:
        if "mechanism" in reason:
            hint = "Fix the supports or springs so that no part of the lattice can move freely."
        elif method == "relaxation":
            hint = "Or use method='newton' (the default)."
        else:
            hint = ("Try load_steps=<more>, method='arc-length' (past limit points), or a larger "
                    "max_iter.")
        raise ConvergenceError(
            f"static solve did not converge: {reason}. Last state at load factor "
            f"{lam_reached:.6g}, residual {residual:.3g}. {hint}",
            positions=positions, load_factor=float(lam_reached), residual=float(residual),
            partial=eq)
    return eq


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
