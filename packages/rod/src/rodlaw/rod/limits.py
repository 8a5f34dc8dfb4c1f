"""The largest moment a law carries: the first maximum of |Q(kappa)| on each side of zero.

A softening law ``Q(kappa)`` whose stiffness ``dQ/dkappa`` vanishes and turns negative (a
*kinkable* law) can carry no moment beyond its first maximum: a section loaded past it has no
equilibrium on the rising branch, and a rod under a tip load that asks more "kinks".
:func:`limit_moment` finds that maximum inside a curvature range, on the positive branch
(``kappa > 0``, the largest moment) and the negative branch (``kappa < 0``, the most negative
moment) separately:

1. the law is evaluated (vectorized) on ``points`` equally spaced curvatures from 0 to each
   end of the range; the first maximum is the largest moment before the first grid interval
   where the moment strictly decreases or the stiffness is negative;
2. it is refined by a root of the stiffness bracketed by the neighbouring grid points
   (Brent's method), or, where the stiffness does not change sign there (a law whose
   stiffness jumps, a table), by a bounded scalar maximization of the moment.

A law that only flattens (a plateau, zero stiffness without a decrease) has no maximum there.

For a law along s (:class:`~rodlaw.rod.fields.PiecewiseLaw`,
:class:`~rodlaw.rod.fields.SeparableLaw`) the limit of each section is found the same way and
the law's limit is the smallest over s (per branch), with the arc length where it is
smallest: a rod kinks at its weakest section.
:func:`section_limits` gives the limit of every section at given arc lengths (the forward
solvers compare each section's moment with its own limit).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from .fastlaw import probing
from .fields import is_field_law

__all__ = ["LimitMoment", "limit_moment", "section_limits"]

#: Default number of grid points on each side of zero.
POINTS = 2049

#: Relative floor (of the largest |moment| on the grid) below which a decrease is round-off.
_DECREASE_TOL = 1e-12
#: Relative floor (of the largest |stiffness| on the grid) below which a negative stiffness
#: is round-off.
_STIFFNESS_TOL = 1e-9


@dataclass(frozen=True)
class LimitMoment:
    """The first maximum of |moment| of a law on each side of zero curvature.

    Attributes
    ----------
    positive : float or None
        The first maximum of ``Q`` on ``kappa > 0`` (force x length); None where the law is
        monotone on the positive part of the range.
    kappa_positive : float or None
        Its curvature (1/length).
    negative : float or None
        The first minimum of ``Q`` on ``kappa < 0`` (signed: a negative moment, force x
        length); None where the law is monotone on the negative part of the range.
    kappa_negative : float or None
        Its curvature (1/length, negative).
    s_positive, s_negative : float or None
        For a law along s: the arc length (length units) of the weakest section of each
        branch (the start of its interval for a piecewise law, the minimum of the factor for
        a spline field); None for a homogeneous law.
    kappa_range : (float, float)
        The curvature range searched (a field law's default: the union of its section laws'
        fitted ranges).
    """

    positive: float | None
    kappa_positive: float | None
    negative: float | None
    kappa_negative: float | None
    s_positive: float | None = None
    s_negative: float | None = None
    kappa_range: tuple[float, float] = (-math.inf, math.inf)

    def branch(self, sign: float) -> tuple[float, float, float | None] | None:
        """``(moment, kappa, s)`` of the branch of ``sign`` (> 0 or < 0), or None."""
        if sign > 0:
            if self.positive is None:
                return None
            return self.positive, float(self.kappa_positive), self.s_positive  # type: ignore
        if self.negative is None:
            return None
        return self.negative, float(self.kappa_negative), self.s_negative  # type: ignore

    @property
    def smallest(self) -> float:
        """The smaller magnitude of the two branches' limits (force x length, > 0 normally)."""
        vals = [abs(v) for v in (self.positive, self.negative) if v is not None]
        return min(vals)

    def exceeded_by(self, moment: float) -> bool:
        """True when the moment ``moment`` (signed) lies beyond the limit of its branch."""
        b = self.branch(moment)
        return b is not None and abs(moment) > abs(b[0])


def _range(kappa_range: Any, law: Any) -> tuple[float, float]:
    if kappa_range is None:
        dom = getattr(law, "domain", None)
        if dom is None:
            raise ValueError(
                f"kappa_range is required for a law without a fitted range (domain): "
                f"{type(law).__name__} has none; give (kappa_lo, kappa_hi) in 1/length")
        kappa_range = dom
    try:
        lo, hi = (float(v) for v in kappa_range)
    except (TypeError, ValueError):
        raise ValueError(f"kappa_range must be (kappa_lo, kappa_hi), two finite curvatures "
                         f"(1/length) with kappa_lo < kappa_hi, got {kappa_range!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
        raise ValueError(f"kappa_range must be (kappa_lo, kappa_hi), two finite curvatures "
                         f"(1/length) with kappa_lo < kappa_hi, got {kappa_range!r}")
    return lo, hi


def _side(law: Any, start: float, end: float, points: int
          ) -> tuple[float, float] | None:
    """The first maximum of ``sign * Q`` from ``start`` towards ``end`` (sign of ``end -
    start``): ``(Q, kappa)`` or None."""
    sign = 1.0 if end > start else -1.0
    k = np.linspace(start, end, points)
    q = sign * np.asarray(law.moment(k), dtype=float)
    dq = np.asarray(law.stiffness(k), dtype=float)
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(dq))):
        raise ValueError(f"the law's moment or stiffness is not finite on kappa in "
                         f"[{min(start, end):.6g}, {max(start, end):.6g}]; give a kappa_range "
                         "where the law is defined")
    qtol = _DECREASE_TOL * max(float(np.max(np.abs(q))), np.finfo(float).tiny)
    ktol = _STIFFNESS_TOL * max(float(np.max(np.abs(dq))), np.finfo(float).tiny)
    falls = np.flatnonzero((np.diff(q) < -qtol) | (dq[1:] < -ktol))
    if falls.size == 0:
        return None
    j = int(falls[0]) + 1  # the grid is rising (or flat) on k[0..j-1]
    i = int(np.argmax(q[: j + 1]))
    a, b = k[max(i - 1, 0)], k[min(i + 1, k.size - 1)]
    best_k, best_q = float(k[i]), float(q[i])

    def stiff(x: float) -> float:
        return float(np.asarray(law.stiffness(np.array([x])), dtype=float)[0])

    def mom(x: float) -> float:
        return sign * float(np.asarray(law.moment(np.array([x])), dtype=float)[0])

    cand: float | None = None
    left, right = (a, b) if a < b else (b, a)
    fl, fr = stiff(left), stiff(right)
    if fl * fr < 0:
        cand = float(brentq(stiff, left, right, xtol=1e-14 * max(abs(left), abs(right), 1e-300),
                            rtol=4 * np.finfo(float).eps))
    if cand is None or mom(cand) < best_q - qtol:
        res = minimize_scalar(lambda x: -mom(x), bounds=(left, right), method="bounded",
                              options={"xatol": 1e-12 * max(abs(left), abs(right), 1e-300)})
        cand = float(res.x)
    if mom(cand) >= best_q:
        best_k, best_q = cand, mom(cand)
    return sign * best_q, best_k


def _homogeneous_limits(law: Any, lo: float, hi: float, points: int
                        ) -> tuple[tuple[float, float] | None, tuple[float, float] | None]:
    pos = _side(law, max(lo, 0.0), hi, points) if hi > 0 else None
    neg = _side(law, min(hi, 0.0), lo, points) if lo < 0 else None
    return pos, neg


def _check_points(points: Any) -> int:
    if not (isinstance(points, int | np.integer) and not isinstance(points, bool)
            and points >= 5):
        raise ValueError(f"points must be an int >= 5 (grid points on each side of zero), "
                         f"got {points!r}")
    return int(points)


def _pieces(law: Any, lo: float | None, hi: float | None, points: int
            ) -> list[tuple[float, float, Any, Any, tuple[Any, Any]]]:
    """Per interval of a field law: (start, end, factor, section law, limits of the section
    law at factor 1). Distinct section laws are searched once."""
    out = []
    seen: dict[int, tuple[Any, Any]] = {}
    for p in law.pieces():
        if id(p.law) not in seen:
            plo, phi = _range((lo, hi) if lo is not None else None, p.law)
            seen[id(p.law)] = _homogeneous_limits(p.law, plo, phi, points)
        out.append((p.start, p.end, p.factor, p.law, seen[id(p.law)]))
    return out


def _factor_min(factor: Any, start: float, end: float) -> tuple[float, float]:
    """(min of the factor on [start, end], where) for a float or a pure-float callable."""
    if not callable(factor):
        return float(factor), float(start)
    s = np.linspace(start, end, 1025)
    c = np.array([factor(float(v)) for v in s])
    i = int(np.argmin(c))
    a, b = s[max(i - 1, 0)], s[min(i + 1, s.size - 1)]
    res = minimize_scalar(lambda v: factor(float(v)), bounds=(a, b), method="bounded",
                          options={"xatol": 1e-12 * max(end, 1e-300)})
    if float(res.fun) < c[i]:
        return float(res.fun), float(res.x)
    return float(c[i]), float(s[i])


def _union(law: Any) -> tuple[float, float]:
    """The union of the section laws' fitted ranges (``domain``) of a field law."""
    doms = [_range(None, p.law) for p in law.pieces()]
    return min(d[0] for d in doms), max(d[1] for d in doms)


def limit_moment(law: Any, kappa_range: Any = None, *, points: int = POINTS
                 ) -> LimitMoment | None:
    """The law's limit moment: the first maximum of |Q| on each branch inside ``kappa_range``.

    Parameters
    ----------
    law : Law or field law
        A homogeneous law (``moment``, ``stiffness``) or a law along s
        (:class:`~rodlaw.rod.fields.PiecewiseLaw`, :class:`~rodlaw.rod.fields.SeparableLaw`).
    kappa_range : (float, float), optional
        Curvatures ``(kappa_lo, kappa_hi)`` (1/length), ``kappa_lo < kappa_hi``; the positive
        branch is searched on ``[max(kappa_lo, 0), kappa_hi]``, the negative one on
        ``[kappa_lo, min(kappa_hi, 0)]`` (each from its end nearer zero). Default: the law's
        fitted range ``law.domain`` (a field law: each section law's own).
    points : int, default 2049
        Grid points on each side (>= 5) before the refinement; a maximum narrower than two
        grid steps may be missed.

    Returns
    -------
    LimitMoment or None
        None where the law is monotone on the whole range (both branches).

    Raises
    ------
    ValueError
        A bad ``kappa_range`` (or none for a law without ``domain``), ``points``, or a law
        that is not finite on the range.

    Examples
    --------
    >>> import numpy as np
    >>> from rodlaw.rod import TabulatedLaw, limit_moment
    >>> k = np.linspace(-3, 3, 601)
    >>> law = TabulatedLaw(k, k - k**3 / 3)          # EI = 1, k0 = 1: peak 2/3 at kappa = 1
    >>> lim = limit_moment(law, (-2, 2))
    >>> round(lim.positive, 6), round(lim.kappa_positive, 4), round(lim.negative, 6)
    (0.666667, 1.0, -0.666667)
    >>> limit_moment(TabulatedLaw(k, k + k**3), (-2, 2)) is None
    True
    """
    n = _check_points(points)
    with probing():
        if not is_field_law(law):
            lo, hi = _range(kappa_range, law)
            pos, neg = _homogeneous_limits(law, lo, hi, n)
            if pos is None and neg is None:
                return None
            return LimitMoment(positive=None if pos is None else pos[0],
                               kappa_positive=None if pos is None else pos[1],
                               negative=None if neg is None else neg[0],
                               kappa_negative=None if neg is None else neg[1],
                               kappa_range=(lo, hi))
        lo_hi = (None, None) if kappa_range is None else _range(kappa_range, law)
        pieces = _pieces(law, lo_hi[0], lo_hi[1], n)
        best: list[tuple[float, float, float] | None] = [None, None]  # (|Q|, kappa, s)
        for start, end, factor, _, lims in pieces:
            for b, lim in enumerate(lims):
                if lim is None:
                    continue
                c, where = _factor_min(factor, start, end)
                mag = c * abs(lim[0])
                if best[b] is None or mag < best[b][0]:  # type: ignore[index]
                    best[b] = (mag, lim[1], where)
    if best[0] is None and best[1] is None:
        return None
    pb, nb = best
    return LimitMoment(positive=None if pb is None else pb[0],
                       kappa_positive=None if pb is None else pb[1],
                       negative=None if nb is None else -nb[0],
                       kappa_negative=None if nb is None else nb[1],
                       s_positive=None if pb is None else pb[2],
                       s_negative=None if nb is None else nb[2],
                       kappa_range=lo_hi if kappa_range is not None else _union(law))


def section_limits(law: Any, s: Any, kappa_range: Any = None, *, points: int = POINTS
                   ) -> tuple[np.ndarray, np.ndarray]:
    """The limit moment of the section at each arc length: ``(positive, negative)``.

    Parameters
    ----------
    law : Law or field law
    s : array_like of shape (n,)
        Arc lengths (length units; ignored for a homogeneous law but for the shape).
    kappa_range, points :
        As for :func:`limit_moment`.

    Returns
    -------
    positive, negative : ndarray of shape (n,)
        Each section's first maximum of Q on ``kappa > 0`` and first minimum on ``kappa < 0``
        (force x length, signed), NaN where that branch is monotone on the range.
    """
    n = _check_points(points)
    sv = np.asarray(s, dtype=float).ravel()
    pos, neg = np.full(sv.size, np.nan), np.full(sv.size, np.nan)
    with probing():
        if not is_field_law(law):
            lo, hi = _range(kappa_range, law)
            lims = _homogeneous_limits(law, lo, hi, n)
            for out, lim in zip((pos, neg), lims, strict=True):
                if lim is not None:
                    out[:] = lim[0]
            return pos, neg
        lo_hi = (None, None) if kappa_range is None else _range(kappa_range, law)
        holder = law if hasattr(law, "interval") else getattr(law, "field", None)
        idx = (holder.interval(sv) if hasattr(holder, "interval")
               else np.zeros(sv.size, dtype=int))  # a spline field: one piece
        for i, (_, _, factor, _, lims) in enumerate(_pieces(law, lo_hi[0], lo_hi[1], n)):
            mask = idx == i
            if not mask.any():
                continue
            c = (np.array([factor(float(v)) for v in sv[mask]]) if callable(factor)
                 else float(factor))
            for out, lim in zip((pos, neg), lims, strict=True):
                if lim is not None:
                    out[mask] = c * lim[0]
    return pos, neg
