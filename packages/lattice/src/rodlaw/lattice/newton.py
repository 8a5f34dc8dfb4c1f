"""Newton-Raphson at a fixed load factor, with a backtracking line search.

The loop is the textbook one, kept short and visible::

    r, K = R(u), dR/du(u)
    solve K du = -r
    u += alpha du      (alpha halved while |R(u + alpha du)| does not decrease)

The line search is the energy one of nonlinear finite elements (Crisfield):
along the Newton direction ``du`` it looks for a zero of the directional
derivative of the potential, ``g(alpha) = du . R(u + alpha du)``, accepting
``alpha = 1`` when ``|g(1)| <= eta |g(0)|``. (A line search on ``|R|`` fails on
slender lattices: the stiff stretching modes dominate the norm long before the
soft bending mode has converged.) Where ``g(0) >= 0`` (an indefinite or
unsymmetric tangent: no potential to descend) only non-finite steps are cut.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ._checks import rtol_value
from .assembly import Assembler, SpringState
from .linsolve import Factorization, LinearSolver, SingularTangentError

__all__ = ["NewtonOptions", "NewtonResult", "newton"]


@dataclass(frozen=True)
class NewtonOptions:
    """Accuracy and robustness knobs of the Newton iteration.

    Parameters
    ----------
    rtol : float
        Converged when ``|R| <= atol + rtol * |f_ext|`` (Euclidean norms over
        free dofs; ``f_ext`` at the target load), or when the Newton correction
        falls below the round-off of the positions (``8 eps max|x|``). The
        force tolerance is never below the residual's own round-off floor
        (see :func:`tolerance`); the result reports the tolerance applied.
        Must lie in (0, 1): at ``rtol >= 1`` the unloaded state would pass for
        the equilibrium of any load. The unloaded (reference) state itself, whose
        residual is exactly the load, is accepted only under no load at all: a load,
        however small against ``atol`` or the round-off floor, always takes a Newton
        step (which in the linear range is the answer, accurate to the solver's
        relative precision).
    atol : float
        Absolute force tolerance (lattice force units).
    max_iter : int
        Iterations allowed per load increment before it is cut.
    line_search : bool or "auto"
        Energy line search along the Newton direction. ``auto`` takes full
        Newton steps (fastest on slender lattices, where a full step may raise
        the residual a thousandfold and still converge quadratically) and lets
        the load stepping retry a failed increment with the line search before
        cutting it.
    max_backtracks : int
        Line-search evaluations allowed per iteration.
    eta : float
        Line-search tolerance on the directional derivative, in (0, 1).
    divergence : float
        An increment is abandoned when the residual exceeds this multiple of
        its starting value.
    """

    rtol: float = 1e-10
    atol: float = 1e-14
    max_iter: int = 30
    line_search: bool | str = "auto"
    max_backtracks: int = 8
    eta: float = 0.5
    divergence: float = 1e6

    def __post_init__(self) -> None:
        rtol_value(self.rtol, "1e-10")
        try:
            atol = float(self.atol)
        except (TypeError, ValueError):
            atol = math.nan
        if not (math.isfinite(atol) and atol >= 0):
            raise ValueError(f"atol must be a finite number >= 0 (an absolute force tolerance), "
                             f"got {self.atol!r}")
        if self.line_search not in (True, False, "auto"):
            raise ValueError(f"line_search must be True, False or 'auto', got {self.line_search!r}")
        if not (isinstance(self.max_iter, int) and self.max_iter >= 1):
            raise ValueError(f"max_iter must be an integer >= 1 (--max-iter), "
                             f"got {self.max_iter!r}")


@dataclass
class NewtonResult:
    u: np.ndarray
    state: SpringState
    converged: bool
    iterations: int
    residual: float
    tolerance: float
    history: list[float] = field(default_factory=list)
    reason: str = ""
    factorization: Factorization | None = None
    last_step: float = float("inf")  # max |du| of the last correction


def tolerance(asm: Assembler, st: SpringState, lam: float, opts: NewtonOptions) -> float:
    """Force tolerance ``atol + rtol |f_ext|``, not below the residual's round-off floor.

    The floor is the force noise of one residual evaluation: positions carry an
    absolute error of about ``eps * extent``, which each spring turns into a
    force error ``k eps extent``; over the free dofs, ``eps sqrt(n) max(k) extent``.
    """
    f_ext = asm.free_vector(asm.external(st, lam))
    return max(opts.atol + opts.rtol * float(np.linalg.norm(f_ext)), asm.roundoff_floor)


def newton(
    asm: Assembler,
    lam: float,
    u0: np.ndarray,
    solver: LinearSolver,
    opts: NewtonOptions,
    tol: float | None = None,
) -> NewtonResult:
    """Solve ``R(u, lam) = 0`` from ``u0``.

    Returns a result with ``converged`` False (and a ``reason``) rather than
    raising, so that the load stepping can cut the increment.
    """
    u = u0.copy()
    st = asm.state(asm.full_positions(u))
    r = asm.residual(st, lam)
    norm = float(np.linalg.norm(r))
    if tol is None:
        tol = tolerance(asm, st, lam, opts)
    history = [norm]
    if not (math.isfinite(norm) and math.isfinite(tol)):
        return NewtonResult(u, st, False, 0, norm, tol, history,
                            "non-finite residual or tolerance at the start state")
    # at the reference state the residual is exactly the load (no round-off): it is in
    # equilibrium only under no load, never because the load is below a tolerance
    at_rest = not np.any(u)
    start = norm
    fac: Factorization | None = None
    last_step = float("inf")
    for it in range(1, opts.max_iter + 1):
        if norm <= (0.0 if (it == 1 and at_rest) else tol):
            return NewtonResult(u, st, True, it - 1, norm, tol, history, "converged", fac,
                                last_step)
        try:
            fac = solver.factorize(asm.tangent(st, lam))
        except SingularTangentError as exc:
            return NewtonResult(u, st, False, it - 1, norm, tol, history, str(exc), None)
        du = -fac.solve(r)
        if not np.all(np.isfinite(du)):
            return NewtonResult(u, st, False, it, norm, tol, history, "non-finite Newton step")
        if float(np.max(np.abs(du))) <= asm.position_roundoff:
            # the correction is below the precision of the positions: nothing is left to gain
            u = u + du
            st = asm.state(asm.full_positions(u))
            r = asm.residual(st, lam)
            norm = float(np.linalg.norm(r))
            history.append(norm)
            if not math.isfinite(norm):
                return NewtonResult(u, st, False, it, norm, tol, history, "non-finite residual")
            return NewtonResult(u, st, True, it, norm, max(tol, norm), history,
                                "converged (correction at round-off)", fac,
                                float(np.max(np.abs(du))))
        alpha, st_try, r_try = _line_search(asm, lam, u, du, r, opts)
        u_try = u + alpha * du
        n_try = float(np.linalg.norm(r_try))
        if not np.isfinite(n_try):
            return NewtonResult(u, st, False, it, norm, tol, history, "non-finite residual")
        u, st, r, norm = u_try, st_try, r_try, n_try
        last_step = alpha * float(np.max(np.abs(du)))
        history.append(norm)
        if norm > opts.divergence * max(start, tol):
            return NewtonResult(u, st, False, it, norm, tol, history, "diverged")
    converged = norm <= tol
    reason = "converged" if converged else f"not converged in {opts.max_iter} iterations"
    return NewtonResult(u, st, converged, opts.max_iter, norm, tol, history, reason, fac,
                        last_step)


def _line_search(asm: Assembler, lam: float, u: np.ndarray, du: np.ndarray, r: np.ndarray,
                 opts: NewtonOptions) -> tuple[float, SpringState, np.ndarray]:
    """Step length along ``du`` (see the module docstring); returns (alpha, state, residual)."""

    def at(alpha: float) -> tuple[SpringState, np.ndarray]:
        st = asm.state(asm.full_positions(u + alpha * du))
        return st, asm.residual(st, lam)

    st1, r1 = at(1.0)
    if opts.line_search is not True:
        return 1.0, st1, r1
    alpha = 1.0
    for _ in range(opts.max_backtracks):  # non-finite states (inverted springs): halve
        if np.all(np.isfinite(r1)):
            break
        alpha *= 0.5
        st1, r1 = at(alpha)
    g0 = float(du @ r)
    g1 = float(du @ r1)
    if g0 >= 0 or g1 <= 0 or abs(g1) <= opts.eta * abs(g0):
        return alpha, st1, r1
    # a minimum of the potential lies in (0, alpha): Illinois regula falsi on g
    a_lo, g_lo, a_hi, g_hi = 0.0, g0, alpha, g1
    best = (alpha, st1, r1)
    side = 0
    for _ in range(opts.max_backtracks):
        a = a_hi - g_hi * (a_hi - a_lo) / (g_hi - g_lo)
        a = min(max(a, a_lo + 0.05 * (a_hi - a_lo)), a_hi - 0.05 * (a_hi - a_lo))
        st_a, r_a = at(a)
        g = float(du @ r_a)
        best = (a, st_a, r_a)
        if not np.isfinite(g) or abs(g) <= opts.eta * abs(g0):
            break
        if g > 0:
            a_hi, g_hi = a, g
            if side == -1:
                g_lo *= 0.5
            side = -1
        else:
            a_lo, g_lo = a, g
            if side == 1:
                g_hi *= 0.5
            side = 1
    return best
