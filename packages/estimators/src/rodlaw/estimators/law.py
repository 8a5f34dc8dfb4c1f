"""The fitted constitutive law: a rodlaw Law made from an estimator's fit.

Inside the fitted curvature range ``domain = (lo, hi)`` the law is the
estimator's function; outside it continues with its end slope (a straight line
tangent at the end), because validation loads may bend the rod further than
calibration did and a basis expansion would oscillate or run away there. Each
evaluation outside the range warns :class:`ExtrapolationWarning` (or raises
:class:`ExtrapolationError` when ``strict``).

The law is checked for monotonicity on a dense grid at construction
(``monotone``); where it is strictly increasing the inverse ``curvature(moment)``
is computed by a vectorized safeguarded Newton iteration (bracketed by a table,
bisection when a Newton step leaves the bracket), otherwise ``curvature``
raises :class:`rodlaw.rod.NotInvertibleError`.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import Any

import numpy as np

from rodlaw.rod import NotInvertibleError

from .warnings import ExtrapolationError, ExtrapolationWarning

__all__ = ["FittedLaw"]

Evaluate = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]

_SLACK = 1e-10


class FittedLaw:
    """A law ``Q(kappa)`` from a fit, continued linearly outside its fitted range.

    Parameters
    ----------
    evaluate : callable
        ``evaluate(kappa) -> (Q, dQ/dkappa)`` for a 1-D array of curvatures inside
        ``domain`` (1/length -> force x length, force x length^2).
    domain : (float, float)
        Fitted curvature range ``(lo, hi)``, lo < hi.
    name : str, default "fitted law"
        Shown in messages.
    strict : bool, default False
        Raise :class:`ExtrapolationError` instead of warning outside ``domain``.
    warn : bool, default True
        Warn outside ``domain`` (ignored when ``strict``). A solver that probes
        the law beyond the range it will use (e.g. at a bound on the moment)
        may want False.
    n_check : int, default 1025
        Grid points of the monotonicity check and of the inverse's bracketing table.

    Attributes
    ----------
    domain : (float, float)
    monotone : bool
        True if Q is strictly increasing on the grid, with positive end slopes
        (then ``curvature`` is defined everywhere).
    not_monotone_at : ndarray
        Grid curvatures where the stiffness is not positive (empty if monotone).
    end_slopes : (float, float)
        Stiffness at lo and hi, used outside the range.
    """

    def __init__(self, evaluate: Evaluate, domain: tuple[float, float], *,
                 name: str = "fitted law", strict: bool = False, warn: bool = True,
                 n_check: int = 1025) -> None:
        lo, hi = (float(v) for v in domain)
        if not (np.isfinite(lo) and np.isfinite(hi) and hi > lo):
            raise ValueError(f"domain must be (lo, hi) with finite lo < hi, got {domain!r}")
        if n_check < 3:
            raise ValueError(f"n_check must be >= 3, got {n_check}")
        self._evaluate = evaluate
        self.domain = (lo, hi)
        #: Where the law joins its linear extension (C1 there): nodes of the solvers' tables.
        self.breakpoints = (lo, hi)
        self.name = name
        self.strict = bool(strict)
        self.warn = bool(warn)
        grid = np.linspace(lo, hi, int(n_check))
        q, dq = (np.asarray(a, dtype=float) for a in evaluate(grid))
        self._grid, self._table = grid, q
        self.end_values = (float(q[0]), float(q[-1]))
        self.end_slopes = (float(dq[0]), float(dq[-1]))
        bad = ~(dq > 0)
        bad[1:] |= ~(np.diff(q) > 0)
        self.not_monotone_at = grid[bad]
        self.monotone = not bad.any()

    def __repr__(self) -> str:
        lo, hi = self.domain
        return (f"FittedLaw({self.name}, domain=({lo:.6g}, {hi:.6g}), "
                f"monotone={self.monotone})")

    # -- range ------------------------------------------------------------------
    def _outside(self, values: np.ndarray, lo: float, hi: float, what: str) -> None:
        if not (self.strict or self.warn):
            return
        slack = _SLACK * (hi - lo)  # rounding at the ends is not extrapolation
        with np.errstate(invalid="ignore"):
            out = (values < lo - slack) | (values > hi + slack)
        if not out.any():
            return
        far = values[out]
        msg = (f"{self.name}: {what} from {far.min():.6g} to {far.max():.6g} lies outside the "
               f"fitted range [{lo:.6g}, {hi:.6g}] at {out.sum()} point(s); the law continues "
               f"there with its end slopes {self.end_slopes[0]:.6g}, {self.end_slopes[1]:.6g} "
               "(calibrate with loads that reach these curvatures to fit it)")
        if self.strict:
            raise ExtrapolationError(msg)
        warnings.warn(msg, ExtrapolationWarning, stacklevel=3)

    # -- the Law protocol ---------------------------------------------------------
    def moment(self, kappa: Any) -> Any:
        """Moment Q(kappa) (force x length), same shape as ``kappa`` (1/length)."""
        k = np.asarray(kappa, dtype=float)
        flat = k.ravel()
        lo, hi = self.domain
        self._outside(flat, lo, hi, "curvature")
        c = np.clip(flat, lo, hi)
        q, _ = self._evaluate(c)
        q = np.asarray(q, dtype=float) + np.where(flat < lo, self.end_slopes[0] * (flat - lo),
                                                  0.0)
        q = q + np.where(flat > hi, self.end_slopes[1] * (flat - hi), 0.0)
        return q.reshape(k.shape)

    def stiffness(self, kappa: Any) -> Any:
        """Stiffness dQ/dkappa (force x length^2), same shape as ``kappa``."""
        k = np.asarray(kappa, dtype=float)
        flat = k.ravel()
        lo, hi = self.domain
        self._outside(flat, lo, hi, "curvature")
        _, dq = self._evaluate(np.clip(flat, lo, hi))
        return np.asarray(dq, dtype=float).reshape(k.shape)

    def curvature(self, moment: Any) -> Any:
        """The inverse kappa(Q) (1/length), same shape as ``moment`` (force x length).

        Raises
        ------
        NotInvertibleError
            If the law is not strictly increasing (``monotone`` is False).
        """
        if not self.monotone:
            at = self.not_monotone_at
            raise NotInvertibleError(
                f"{self.name} is not monotone (stiffness <= 0 near kappa = "
                f"{at.min():.6g} .. {at.max():.6g}): curvature(moment) is not unique, so the "
                "initial-value (shooting) forward solve cannot use it; refit with a simpler "
                "model or use the collocation formulation")
        q = np.asarray(moment, dtype=float)
        flat = q.ravel()
        (q_lo, q_hi), (s_lo, s_hi) = self.end_values, self.end_slopes
        lo, hi = self.domain
        self._outside(flat, q_lo, q_hi, "moment")
        slack = _SLACK * (q_hi - q_lo)
        below, above = flat < q_lo - slack, flat > q_hi + slack
        out = np.where(below, lo + (flat - q_lo) / s_lo,
                       np.where(above, hi + (flat - q_hi) / s_hi, np.nan))
        inside = ~(below | above | np.isnan(flat))
        if inside.any():
            out[inside] = self._newton(flat[inside])
        return out.reshape(q.shape)

    def _newton(self, q: np.ndarray, max_iter: int = 60) -> np.ndarray:
        """Safeguarded Newton for Q(k) = q inside the range, vectorized over q."""
        g, t = self._grid, self._table
        q = np.clip(q, t[0], t[-1])
        i = np.clip(np.searchsorted(t, q), 1, g.size - 1)
        a, b = g[i - 1].copy(), g[i].copy()
        x = a + (q - t[i - 1]) * (b - a) / (t[i] - t[i - 1])
        scale = max(abs(self.end_values[0]), abs(self.end_values[1]), np.finfo(float).tiny)
        q_tol = 8 * np.finfo(float).eps * scale
        x_tol = 4 * np.finfo(float).eps * max(abs(g[0]), abs(g[-1]))
        active = np.arange(q.size)
        for _ in range(max_iter):
            if active.size == 0:
                break
            xa = x[active]
            fq, dfq = (np.asarray(v, dtype=float) for v in self._evaluate(xa))
            r = fq - q[active]
            done = np.abs(r) <= q_tol
            above = r > 0
            b[active] = np.where(above, xa, b[active])
            a[active] = np.where(above, a[active], xa)
            with np.errstate(divide="ignore", invalid="ignore"):
                xn = xa - r / dfq
            aa, bb = a[active], b[active]
            bad = ~((xn > aa) & (xn < bb))
            xn = np.where(bad, 0.5 * (aa + bb), xn)
            done |= (np.abs(xn - xa) <= x_tol) | (bb - aa <= x_tol)
            x[active] = np.where(done & (np.abs(r) <= q_tol), xa, xn)
            active = active[~done]
        return x
