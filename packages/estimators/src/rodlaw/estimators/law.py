"""The fitted constitutive law: a rodlaw Law made from an estimator's fit.

Inside the fitted curvature range ``domain = (lo, hi)`` the law is the
estimator's function; outside it continues with its end slope (a straight line
tangent at the end), because validation loads may bend the rod further than
calibration did and a basis expansion would oscillate or run away there. Each
evaluation outside the range warns :class:`ExtrapolationWarning` (or raises
:class:`ExtrapolationError` when ``strict``).

A kink just beyond the data: where the law's stiffness at an end of the range has fallen
to at most :data:`PEAK_EDGE` of its stiffness at zero curvature (the samples approach a
maximum of the moment), and the quadratic that the fit's stiffness and its slope at that
end give peaks within :data:`PEAK_REACH` of that side's curvature range beyond the end, the
law continues with that quadratic through its maximum (``peaks``, ``natural``), then with
the slope there: the law is kinkable (``kink_beyond``; its ``curvature`` raises, so the
forward solve uses collocation, which reports a load beyond the maximum as
:class:`rodlaw.rod.MomentLimitError`). A linear continuation would let the rod carry any
load, however close the samples came to the lattice's limit moment.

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

__all__ = ["PEAK_EDGE", "PEAK_REACH", "FittedLaw"]

Evaluate = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]

_SLACK = 1e-10
#: How far beyond an end of the fitted range (fraction of that side's curvature range) the
#: fitted function is followed to a maximum of the moment (a kink just beyond the data).
PEAK_REACH = 0.1
#: A kink beyond the data is looked for only where the stiffness at that end of the range is
#: at most this fraction of the stiffness at zero curvature (the samples show the softening).
PEAK_EDGE = 0.5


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
    peak_reach : float >= 0, default :data:`PEAK_REACH`
        A maximum of the fitted function this far beyond an end (fraction of that side's
        range) is kept (module notes); 0: always linear beyond the range.
    peak_edge : float in [0, 1], default :data:`PEAK_EDGE`
        The end stiffness, relative to the stiffness at zero, below which a maximum is
        looked for.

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
    peaks : list of (float, float)
        ``(kappa, moment)`` of each maximum of |moment| kept just beyond the range (empty:
        none).
    natural : (float, float)
        Where the law is the fit or its quadratic continuation (the domain, widened past
        the peaks).
    kink_beyond : bool
        The law is not monotone only because of those peaks (it is on its fitted range).
    """

    def __init__(self, evaluate: Evaluate, domain: tuple[float, float], *,
                 name: str = "fitted law", strict: bool = False, warn: bool = True,
                 n_check: int = 1025, peak_reach: float = PEAK_REACH,
                 peak_edge: float = PEAK_EDGE) -> None:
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
        self.peaks: list[tuple[float, float]] = []
        self.natural = (lo, hi)
        self._pieces: dict[int, tuple[float, float, float, float, float]] = {}
        self.kink_beyond = False
        if self.monotone and peak_reach > 0:
            self._find_peaks(float(peak_reach), float(peak_edge), grid, dq)

    def _find_peaks(self, reach: float, edge: float, grid: np.ndarray, dq: np.ndarray) -> None:
        """The maxima just beyond the range (module notes): at an end whose stiffness ``Q'``
        is at most ``edge`` of the stiffness at zero and falls (``Q'' < 0``, measured inside
        the range), the quadratic continuation ``Q_e + Q'_e d + Q''_e d^2 / 2`` peaks at
        ``d* = -Q'_e / Q''_e``; kept when ``d*`` is within ``reach`` of that side's range.
        It uses the fit's derivatives at the end only, not the basis beyond the data (which
        may turn over where the truth only saturates)."""
        lo, hi = self.domain
        k0 = float(dq[int(np.argmin(np.abs(grid)))])  # the stiffness nearest zero curvature
        step = 8 * (grid[1] - grid[0])  # the stiffness's slope over a few grid steps
        pieces: dict[int, tuple[float, float, float, float, float]] = {}
        for end, sign in ((1, 1.0), (0, -1.0)):
            ke = grid[-1] if end else grid[0]
            slope = float(dq[-1] if end else dq[0])
            width = abs(ke - min(max(0.0, lo), hi)) or (hi - lo)
            if not (0 < slope <= edge * k0):
                continue
            inner = np.asarray(self._evaluate(np.array([ke - sign * step]))[1], dtype=float)[0]
            curv = sign * (slope - float(inner)) / step  # dQ'/d|kappa| outward
            if not curv < 0:
                continue
            dstar = -slope / curv  # outward distance to the maximum
            if dstar > reach * width:
                continue
            qe = float(self.end_values[end])
            pieces[end] = (float(ke), sign, qe, slope, curv)
            self.peaks.append((float(ke + sign * dstar), qe + sign * 0.5 * slope * dstar))
        if pieces:
            self._pieces = pieces
            nat = list(self.domain)
            for end, (ke, sign, _, slope, curv) in pieces.items():
                nat[end] = ke + sign * 2.0 * (-slope / curv)  # as far past the peak as to it
            self.natural = (nat[0], nat[1])
            self.breakpoints = (self.domain[0], self.domain[1], *self.natural)
            self.not_monotone_at = np.array([p for p, _ in self.peaks])
            self.monotone = False
            self.kink_beyond = True

    def _quadratic(self, flat: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The kink continuation: (mask, moment, stiffness) where ``flat`` lies beyond an end
        with a peak (the parabola up to twice the peak's distance, then its end slope)."""
        mask = np.zeros(flat.shape, dtype=bool)
        q = np.zeros(flat.shape)
        dq = np.zeros(flat.shape)
        for ke, sign, qe, slope, curv in self._pieces.values():
            d = sign * (flat - ke)  # outward distance
            side = d > 0
            if not side.any():
                continue
            dmax = 2.0 * (-slope / curv)
            dd = np.minimum(d[side], dmax)
            qq = qe + sign * (slope * dd + 0.5 * curv * dd * dd)
            kk = slope + curv * dd
            qq = qq + sign * kk * (d[side] - dd)  # linear past the parabola's end
            mask[side], q[side], dq[side] = True, qq, kk
        return mask, q, dq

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
        if self._pieces:  # a kink just beyond the data
            mask, qk, _ = self._quadratic(flat)
            q = np.where(mask, qk, q)
        return q.reshape(k.shape)

    def stiffness(self, kappa: Any) -> Any:
        """Stiffness dQ/dkappa (force x length^2), same shape as ``kappa``."""
        k = np.asarray(kappa, dtype=float)
        flat = k.ravel()
        lo, hi = self.domain
        self._outside(flat, lo, hi, "curvature")
        _, dq = self._evaluate(np.clip(flat, lo, hi))
        dq = np.asarray(dq, dtype=float)
        if self._pieces:
            mask, _, dk = self._quadratic(flat)
            dq = np.where(mask, dk, dq)
        return dq.reshape(k.shape)

    def curvature(self, moment: Any) -> Any:
        """The inverse kappa(Q) (1/length), same shape as ``moment`` (force x length).

        Raises
        ------
        NotInvertibleError
            If the law is not strictly increasing (``monotone`` is False).
        """
        if self.kink_beyond:
            raise NotInvertibleError(
                f"{self.name} has a maximum of the moment just beyond its fitted range ("
                + ", ".join(f"{q:.6g} at kappa = {k:.6g}" for k, q in self.peaks)
                + "): a kink, so curvature(moment) is not unique past it and the initial-value "
                "(shooting) forward solve cannot use it; use the collocation formulation")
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
