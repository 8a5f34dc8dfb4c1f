"""Following the load: adaptive load stepping and the arc-length (Riks) method.

Load control tries the whole load in one increment first and cuts the
increment only when Newton fails, growing it again when convergence is easy:
no more increments than convergence needs. The arc-length method (Crisfield's
cylindrical constraint ``|du| = dl``) also follows the equilibrium path through
limit points, where load control cannot.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field, replace

import numpy as np

from .assembly import Assembler
from .linsolve import LinearSolver, SingularTangentError, is_positive_definite
from .newton import NewtonOptions, NewtonResult, newton

__all__ = ["ArcLength", "LoadStepping", "PathResult", "arc_length", "load_control"]

log = logging.getLogger("rodlaw.lattice")


@dataclass(frozen=True)
class LoadStepping:
    """Adaptive load-increment control.

    Parameters
    ----------
    initial : float
        First increment of the load factor (1.0: try the whole load at once).
    min_step : float
        Smallest increment before the solve gives up.
    max_step : float
        Largest increment.
    grow, cut : float
        Factors applied after an easy increment / a failed one.
    easy_iterations : int
        An increment converged in at most this many iterations is "easy".
    guard_stability : bool
        Treat an increment that lands on an unstable state (tangent not
        positive definite) after a stable one as failed and cut it, so that
        the stable branch is followed where one exists (conservative loads).
        Once the increment cannot be cut further the unstable state is kept.
    """

    initial: float = 1.0
    min_step: float = 1e-4
    max_step: float = 1.0
    grow: float = 2.0
    cut: float = 0.5
    easy_iterations: int = 6
    guard_stability: bool = False

    def __post_init__(self) -> None:
        if not 0 < self.min_step <= self.initial <= self.max_step <= 1.0:
            raise ValueError(
                "load stepping needs 0 < min_step <= initial <= max_step <= 1, got "
                f"min_step={self.min_step}, initial={self.initial}, max_step={self.max_step}")
        if not (self.grow >= 1.0 and 0 < self.cut < 1):
            raise ValueError(f"need grow >= 1 and 0 < cut < 1, got {self.grow}, {self.cut}")

    @classmethod
    def fixed(cls, steps: int) -> LoadStepping:
        """``steps`` equal increments (still cut if one fails)."""
        if isinstance(steps, bool) or not isinstance(steps, int | np.integer) or steps < 1:
            raise ValueError(f"load_steps must be 'auto' or an integer >= 1 (--load-steps), "
                             f"got {steps!r}")
        h = 1.0 / int(steps)
        return cls(initial=h, max_step=h, grow=1.0, min_step=min(1e-4, h))


@dataclass(frozen=True)
class ArcLength:
    """Arc-length (Riks) continuation options.

    Parameters
    ----------
    initial : float
        Load-factor increment of the first predictor (sets the arc length).
    max_steps : int
        Arc-length increments allowed before giving up.
    target_iterations : int
        The arc length is scaled by ``sqrt(target / iterations)`` after each
        increment.
    min_length_ratio : float
        The solve gives up when the arc length falls below this fraction of
        the first one.
    max_length_ratio : float
        The arc length never grows beyond this multiple of the first one (>= 1;
        default ``math.inf``: no cap). A cap keeps the converged path points
        (``PathResult.states``) about evenly spaced, for tracing a curve.
    stop_at_limit : bool
        Stop at the first limit point (where the load factor turns back), with
        ``converged = False``, ``info["stopped_at_limit"] = True`` and the reason
        "stopped at the first limit point", after ``steps_past_limit`` converged
        increments past it (the last states of the path).
    steps_past_limit : int
        Converged increments kept past the first limit point when ``stop_at_limit``
        (>= 1; e.g. to see whether the structure localizes there).

    When the path fails (the arc length falls below ``min_length_ratio`` or
    ``max_steps`` run out) the result reports the limit points passed
    (``info["limit_points"]``, load factors of the last converged points before
    each turn) and the largest load factor reached (``info["max_load_factor"]``):
    past a limit point the load lies beyond the structure's limit load.
    """

    initial: float = 0.1
    max_steps: int = 500
    target_iterations: int = 5
    min_length_ratio: float = 1e-6
    max_length_ratio: float = math.inf
    stop_at_limit: bool = False
    steps_past_limit: int = 1

    def __post_init__(self) -> None:
        if not (math.isfinite(self.initial) and self.initial > 0):
            raise ValueError(f"initial must be a load-factor increment > 0, got {self.initial!r}")
        for name in ("max_steps", "target_iterations"):
            v = getattr(self, name)
            if not (isinstance(v, int) and v >= 1):
                raise ValueError(f"{name} must be an integer >= 1, got {v!r}")
        if not 0 < self.min_length_ratio < 1:
            raise ValueError(f"min_length_ratio must lie in (0, 1), got {self.min_length_ratio!r}")
        if not self.max_length_ratio >= 1:  # inf allowed: no cap
            raise ValueError(f"max_length_ratio must be a number >= 1 (math.inf: no cap), got "
                             f"{self.max_length_ratio!r}")
        if not isinstance(self.stop_at_limit, bool):
            raise ValueError(f"stop_at_limit must be True or False, got {self.stop_at_limit!r}")
        if not (isinstance(self.steps_past_limit, int) and not isinstance(
                self.steps_past_limit, bool) and self.steps_past_limit >= 1):
            raise ValueError(f"steps_past_limit must be an integer >= 1, got "
                             f"{self.steps_past_limit!r}")


@dataclass
class PathResult:
    u: np.ndarray
    load_factor: float
    converged: bool
    iterations: int
    residual: float
    tolerance: float
    history: list[float]
    factors: list[float]
    states: list[np.ndarray]
    reason: str
    info: dict[str, object] = field(default_factory=dict)
    last: NewtonResult | None = None


def load_control(asm: Assembler, solver: LinearSolver, opts: NewtonOptions,
                 stepping: LoadStepping, u0: np.ndarray | None = None) -> PathResult:
    """Newton with adaptive load increments from load factor 0 to 1."""
    u = np.zeros(asm.n_free) if u0 is None else u0.copy()
    lam, dlam = 0.0, stepping.initial
    prev: tuple[np.ndarray, float] | None = None
    factors, states = [0.0], [u.copy()]
    history: list[float] = []
    iterations, cuts = 0, 0
    last: NewtonResult | None = None
    stable_so_far = True
    while lam < 1.0:
        target = 1.0 if lam + dlam > 1.0 - 1e-12 else lam + dlam
        if prev is not None and lam > prev[1]:
            u_pred = u + (target - lam) / (lam - prev[1]) * (u - prev[0])
        else:
            u_pred = u
        res = newton(asm, target, u_pred, solver, opts)
        retries = []
        if prev is not None:  # the secant predictor can overshoot: retry from the last state
            retries.append((u, opts))
        if opts.line_search == "auto":  # then with the energy line search
            retries.append((u, replace(opts, line_search=True)))
        for start, retry_opts in retries:
            if res.converged:
                break
            res2 = newton(asm, target, start, solver, retry_opts)
            res2.iterations += res.iterations
            res2.history = res.history + res2.history
            res = res2
        iterations += res.iterations
        history.extend(res.history)
        last = res
        pd = None if res.factorization is None else res.factorization.positive_definite
        if res.converged and stepping.guard_stability and pd is None and asm.load.conservative:
            # the linear solver does not tell (e.g. SuperLU): ask the band Cholesky
            pd = is_positive_definite(asm.tangent(res.state, target))
        if (res.converged and stepping.guard_stability and pd is False and stable_so_far
                and dlam * stepping.cut >= stepping.min_step):
            res.converged = False
            res.reason = "the increment jumped to an unstable state"
        if res.converged:
            log.info("load factor %.4g: converged in %d iterations (|R| = %.3g)", target,
                     res.iterations, res.residual)
            stable_so_far = pd is not False
            prev = (u, lam)
            u, lam = res.u, target
            factors.append(lam)
            states.append(u.copy())
            if res.iterations <= stepping.easy_iterations:
                dlam = min(dlam * stepping.grow, stepping.max_step)
            continue
        cuts += 1
        dlam *= stepping.cut
        log.info("load factor %.4g: %s; cutting the increment to %.3g", target, res.reason, dlam)
        if dlam < stepping.min_step:
            return PathResult(u, lam, False, iterations, res.residual, res.tolerance, history,
                              factors, states,
                              f"load increment fell below min_step={stepping.min_step:g} at load "
                              f"factor {lam:.6g} (last failure: {res.reason})",
                              {"cuts": cuts}, last)
    assert last is not None
    return PathResult(u, lam, True, iterations, last.residual, last.tolerance, history, factors,
                      states, "converged", {"cuts": cuts}, last)


def arc_length(asm: Assembler, solver: LinearSolver, opts: NewtonOptions,
               options: ArcLength) -> PathResult:
    """Crisfield's cylindrical arc-length method from load factor 0 to 1.

    The path is followed through limit points (where the load factor turns
    back); on crossing load factor 1 a load-controlled Newton lands on it
    exactly. Limit points met on the way are reported in ``info``.
    """
    n = asm.n_free
    u, lam = np.zeros(n), 0.0
    factors, states = [0.0], [u.copy()]
    history: list[float] = []
    iterations = 0
    du_prev: np.ndarray | None = None
    dl: float | None = None
    dl0 = 0.0
    limit_points: list[float] = []
    past = 0  # converged increments past the first limit point
    dlam_prev = 1.0
    for _step in range(options.max_steps):
        st = asm.state(asm.full_positions(u))
        f_ref = asm.free_vector(asm.external(st, 1.0))
        try:
            fac = solver.factorize(asm.tangent(st, lam))
        except SingularTangentError as exc:
            why, more = _path_report(f"arc length: {exc}", limit_points, factors, options,
                                     stalled=False)
            return PathResult(u, lam, False, iterations, math.nan, math.nan, history, factors,
                              states, why, more)
        uf = fac.solve(f_ref)
        if dl is None:
            f0 = float(np.linalg.norm(f_ref))
            if f0 == 0.0:  # the reference state's residual is exactly the load
                return PathResult(u, lam, True, 0, f0, opts.atol, [f0], [*factors, 1.0],
                                  [*states, u.copy()], "no load")
            dl = options.initial * float(np.linalg.norm(uf))
            dl0 = dl
            if not (math.isfinite(dl) and dl > 0):
                return PathResult(u, lam, False, 0, f0, opts.atol, [f0], factors, states,
                                  f"arc length: the first predictor has length {dl!r} (the "
                                  "tangent solve under the load underflowed or overflowed)")
        sign = 1.0 if du_prev is None else math.copysign(1.0, float(uf @ du_prev))
        dlam = sign * dl / float(np.linalg.norm(uf))
        du = dlam * uf
        ok = False
        f_norm = float(np.linalg.norm(f_ref))
        tol = opts.atol
        it = 0
        while it < opts.max_iter:
            it += 1
            st_t = asm.state(asm.full_positions(u + du))
            r = asm.residual(st_t, lam + dlam)
            norm = float(np.linalg.norm(r))
            history.append(norm)
            if not np.isfinite(norm):
                break
            tol = max(opts.atol + opts.rtol * abs(lam + dlam) * f_norm, asm.roundoff_floor)
            if norm <= tol:
                ok = True
                break
            try:
                fac = solver.factorize(asm.tangent(st_t, lam + dlam))
            except SingularTangentError:
                break
            f_t = asm.free_vector(asm.external(st_t, 1.0))
            sol = fac.solve(np.column_stack([-r, f_t]))
            a, b = sol[:, 0], sol[:, 1]
            w = du + a
            qa, qb, qc = b @ b, 2.0 * (b @ w), w @ w - dl * dl
            disc = qb * qb - 4 * qa * qc
            if disc < 0:
                break
            roots = ((-qb + math.sqrt(disc)) / (2 * qa), (-qb - math.sqrt(disc)) / (2 * qa))
            dlam_i = max(roots, key=lambda g: float((w + g * b) @ du))
            du = w + dlam_i * b
            dlam += dlam_i
        iterations += it
        if not ok:
            dl *= 0.5
            log.info("arc length: increment failed, arc length cut to %.3g", dl)
            if dl < options.min_length_ratio * dl0:
                why, more = _path_report(
                    f"arc length fell below {options.min_length_ratio:g} of its first value at "
                    f"load factor {lam:.6g}", limit_points, factors, options)
                return PathResult(u, lam, False, iterations, norm, tol, history, factors, states,
                                  why, more)
            continue
        new_lam = lam + dlam
        if dlam * dlam_prev < 0:
            limit_points.append(float(lam))
            log.info("arc length: limit point near load factor %.6g", lam)
        dlam_prev = dlam
        if new_lam >= 1.0 and lam < 1.0:
            t = (1.0 - lam) / dlam
            res = newton(asm, 1.0, u + t * du, solver, opts)
            iterations += res.iterations
            history.extend(res.history)
            if res.converged:
                factors.append(1.0)
                states.append(res.u.copy())
                return PathResult(res.u, 1.0, True, iterations, res.residual, res.tolerance,
                                  history, factors, states, "converged",
                                  {"limit_points": limit_points, "arc_length_steps": _step + 1},
                                  res)
            dl *= 0.5
            continue
        u, lam, du_prev = u + du, new_lam, du
        factors.append(lam)
        states.append(u.copy())
        log.info("arc length: load factor %.6g in %d iterations", lam, it)
        if options.stop_at_limit and limit_points:
            past += 1
            if past >= options.steps_past_limit:
                return PathResult(
                    u, lam, False, iterations, norm, tol, history, factors, states,
                    f"stopped at the first limit point, near load factor {limit_points[0]:.6g} "
                    f"(ArcLength(stop_at_limit=True), {past} increment(s) past it)",
                    {"limit_points": list(limit_points), "max_load_factor": float(max(factors)),
                     "arc_length_steps": _step + 1, "stopped_at_limit": True})
        dl *= min(2.0, max(0.25, math.sqrt(options.target_iterations / max(it, 1))))
        dl = min(dl, options.max_length_ratio * dl0)
        if lam < -1.0:
            break
    why, more = _path_report(
        f"load factor 1 not reached in {options.max_steps} arc-length steps"
        if lam >= -1.0 else "the path ran back below load factor -1 (the load reversed)",
        limit_points, factors, options)
    return PathResult(u, lam, False, iterations, math.nan, math.nan, history, factors, states,
                      why, more)


def _path_report(what: str, limit_points: list[float], factors: list[float],
                 options: ArcLength, stalled: bool = True) -> tuple[str, dict[str, object]]:
    """The reason and info of a failed arc-length path: its limit points and what to change.

    Past a limit point the load lies beyond the structure's limit load (the advice is to
    reduce it); with none passed, the path was cut short (the advice is more steps or a
    smaller arc length).
    """
    lam_max = float(max(factors))
    lps = [float(x) for x in limit_points]
    info: dict[str, object] = {"limit_points": lps, "max_load_factor": lam_max}
    if lps:
        shown = ", ".join(f"{x:.6g}" for x in lps[:5]) + (f", ... ({len(lps)} in all)"
                                                            if len(lps) > 5 else "")
        advice = (f"the path passed {len(lps)} limit point(s), at load factors near [{shown}] "
                  f"(the first near {lps[0]:.6g}; largest load factor reached {lam_max:.6g}): "
                  f"the load lies beyond the structure's limit load, about {lam_max:.4g} times "
                  f"the applied load; reduce the load below that (--force, --moment; no "
                  f"equilibrium on this path carries more)")
    elif stalled:
        advice = (f"no limit point was passed (largest load factor reached {lam_max:.6g}): "
                  f"raise ArcLength(max_steps=...) (now {options.max_steps}), lower "
                  f"ArcLength(min_length_ratio=...) (now {options.min_length_ratio:g}) or "
                  f"ArcLength(initial=...) (now {options.initial:g}) (Python API: "
                  "solve_static(arc=...)), or allow more Newton iterations (--max-iter)")
    else:
        advice = f"no limit point was passed (largest load factor reached {lam_max:.6g})"
    return f"{what}; {advice}", info

