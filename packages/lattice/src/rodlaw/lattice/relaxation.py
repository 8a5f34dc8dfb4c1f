"""Dynamic relaxation: equilibrium as the rest state of damped pseudo-dynamics.

An independent second method (no tangent solve, only internal forces). The
fictitious nodal masses follow Underwood's Gershgorin bound so that the
explicit central-difference step ``dt = 1`` is stable:

    m_i = safety * dt^2 / 4 * sum_j |K_ij|,

refreshed as the geometric stiffness changes. A pseudo-time step ``time_step``
other than 1 keeps these masses. The central difference is stable for
``time_step^2 lambda_max(M^-1 K) <= 4``, i.e. (Gershgorin) for
``time_step <= sqrt(mass_safety)`` with viscous damping; with kinetic damping
every restart from rest is a gradient step ``time_step^2 / m`` on the residual,
stable only for ``time_step^2 lambda_max <= 2``, i.e. ``time_step <=
sqrt(mass_safety / 2)`` (the default step 1 with the default safety 2). The
true limits are somewhat larger than these guarantees. Beyond them the
iteration diverges: the run stops as soon as the residual grows
``divergence`` times above its starting value and says so.
With kinetic damping the velocities are zeroed whenever the kinetic energy
passes a peak; with viscous damping they decay by ``1 - c`` per step.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from ._checks import rtol_value
from .assembly import Assembler

__all__ = ["RelaxationOptions", "RelaxationResult", "dynamic_relaxation"]

log = logging.getLogger("rodlaw.lattice")


@dataclass(frozen=True)
class RelaxationOptions:
    """Knobs of dynamic relaxation.

    Parameters
    ----------
    rtol, atol : float
        Converged when ``|R| <= atol + rtol * |f_ext|``; ``rtol`` in (0, 1),
        ``atol >= 0``. The unloaded start, whose residual is exactly the load, is
        accepted only under no load.
    max_iter : int
        Pseudo-time steps allowed (``solve_static``'s ``max_iter``, the CLI's
        ``--max-iter``, counts Newton iterations and does not set this).
    damping : {"kinetic", "viscous"}
    viscosity : float
        Velocity decay per step for viscous damping, in (0, 1).
    mass_safety : float
        Factor >= 1 on the Gershgorin mass (larger is more robust, slower).
    mass_refresh : int
        Steps between mass updates.
    time_step : float
        Pseudo-time step (> 0) with the masses above; guaranteed stable up to
        ``sqrt(mass_safety / 2)`` (kinetic damping) or ``sqrt(mass_safety)``
        (viscous damping).
    divergence : float
        The run is stopped as diverged when the residual exceeds this multiple
        (> 1) of its starting value.
    """

    rtol: float = 1e-8
    atol: float = 1e-14
    max_iter: int = 500_000
    damping: str = "kinetic"
    viscosity: float = 0.01
    mass_safety: float = 2.0
    mass_refresh: int = 500
    time_step: float = 1.0
    divergence: float = 1e6

    def __post_init__(self) -> None:
        rtol_value(self.rtol, "1e-8")
        if not (isinstance(self.atol, int | float | np.floating) and np.isfinite(self.atol)
                and self.atol >= 0):
            raise ValueError(f"atol must be a finite number >= 0 (an absolute force tolerance), "
                             f"got {self.atol!r}")
        if not (np.isfinite(self.time_step) and self.time_step > 0):
            raise ValueError(f"time_step must be a finite number > 0, got {self.time_step!r}")
        if not (np.isfinite(self.divergence) and self.divergence > 1):
            raise ValueError(f"divergence must be a finite number > 1, got {self.divergence!r}")
        if self.damping not in ("kinetic", "viscous"):
            raise ValueError(f"damping must be 'kinetic' or 'viscous', got {self.damping!r}")
        if not 0 < self.viscosity < 1:
            raise ValueError(f"viscosity must lie in (0, 1), got {self.viscosity!r}")
        if not self.mass_safety >= 1:
            raise ValueError(f"mass_safety must be >= 1, got {self.mass_safety!r}")
        for name in ("max_iter", "mass_refresh"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {v!r}")


@dataclass
class RelaxationResult:
    u: np.ndarray
    converged: bool
    iterations: int
    residual: float
    tolerance: float
    history: list[float]
    reason: str


def _masses(asm: Assembler, u: np.ndarray, lam: float, safety: float) -> np.ndarray:
    st = asm.state(asm.full_positions(u))
    k = asm.tangent(st, lam).csr
    rows = np.asarray(abs(k).sum(axis=1)).ravel()
    return safety * 0.25 * np.maximum(rows, 1e-300)


def dynamic_relaxation(asm: Assembler, opts: RelaxationOptions, lam: float = 1.0,
                       u0: np.ndarray | None = None) -> RelaxationResult:
    """Relax to equilibrium at load factor ``lam`` (step ``opts.time_step``, lattice time units).

    Returns an unconverged result whose ``reason`` names the cause and the
    option to change when the residual blows up or the steps run out.
    """
    u = np.zeros(asm.n_free) if u0 is None else u0.copy()
    v = np.zeros_like(u)
    st = asm.state(asm.full_positions(u))
    f_ext = asm.free_vector(asm.external(st, lam))
    tol = max(opts.atol + opts.rtol * float(np.linalg.norm(f_ext)), asm.roundoff_floor)
    m = _masses(asm, u, lam, opts.mass_safety)
    r = asm.residual(st, lam)
    norm = float(np.linalg.norm(r))
    history = [norm]
    if not (np.isfinite(norm) and np.isfinite(tol)):
        return RelaxationResult(u, False, 0, norm, tol, history,
                                "non-finite residual or tolerance at the start state")
    # the reference state's residual is exactly the load: accepted only under no load
    at_rest = not np.any(u)
    start = max(norm, tol)
    dt = float(opts.time_step)
    bound_text = (f"sqrt(mass_safety / 2) = {np.sqrt(opts.mass_safety / 2):.3g} with kinetic "
                  "damping" if opts.damping == "kinetic" else
                  f"sqrt(mass_safety) = {np.sqrt(opts.mass_safety):.3g} with viscous damping")
    ke_prev = 0.0
    for it in range(1, opts.max_iter + 1):
        if norm <= (0.0 if (it == 1 and at_rest) else tol):
            return RelaxationResult(u, True, it - 1, norm, tol, history, "converged")
        if it % opts.mass_refresh == 0:
            m = _masses(asm, u, lam, opts.mass_safety)
        v_new = v - dt * r / m
        if opts.damping == "viscous":
            v_new *= 1.0 - opts.viscosity
        ke = 0.5 * float(np.sum(m * v_new * v_new))
        if opts.damping == "kinetic" and ke < ke_prev:
            # kinetic-energy peak passed: stop and restart from rest
            v = np.zeros_like(u)
            ke_prev = 0.0
            continue
        ke_prev = ke
        v = v_new
        u = u + dt * v
        st = asm.state(asm.full_positions(u))
        r = asm.residual(st, lam)
        norm = float(np.linalg.norm(r))
        if not np.isfinite(norm):
            history.append(norm)
            return RelaxationResult(
                u, False, it, norm, tol, history,
                f"dynamic relaxation overflowed at step {it} (non-finite residual): the load is "
                f"far beyond what the lattice carries at small strain, or the pseudo-time step "
                f"time_step={dt:g} is too large for the masses (guaranteed stable up to "
                f"{bound_text}); lower the load or time_step, or use method='newton' "
                "(--method newton)")
        if norm > opts.divergence * start:
            history.append(norm)
            return RelaxationResult(
                u, False, it, norm, tol, history,
                f"dynamic relaxation diverged at step {it} (|R| = {norm:.3g}, "
                f"over {opts.divergence:g} times its start {start:.3g}): the pseudo-time step "
                f"time_step={dt:g} is too large for the masses (guaranteed stable up to "
                f"{bound_text}); lower time_step or raise mass_safety (RelaxationOptions, "
                f"Python API), or use method='newton' (--method newton)")
        if it % 1000 == 0:
            history.append(norm)
            log.debug("relaxation step %d: |R| = %.3g", it, norm)
    history.append(norm)
    return RelaxationResult(u, False, opts.max_iter, norm, tol, history,
                            f"not converged in {opts.max_iter} relaxation steps "
                            f"(|R| = {norm:.3g} > {tol:.3g}); raise "
                            "RelaxationOptions(max_iter=...) (Python API; --max-iter counts "
                            "Newton iterations) or use method='newton' (--method newton)")
