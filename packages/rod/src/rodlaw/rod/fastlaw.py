"""Fast scalar inverses of constitutive laws for the shooting integrators.

The integrators' right-hand sides run in plain Python floats (per-call numpy
overhead would dominate), so each law's inverse ``kappa(q)`` is turned once per
solve into a pure-float function on the moment range the loads can reach
(for tip loads ``|q| <= |M| + |F| L``):

* a :class:`LinearLaw` is inverted exactly;
* a monotone :class:`TabulatedLaw` uses its own PCHIP inverse, evaluated in pure
  Python (the same piecewise cubic, so exact);
* any other law is tabulated as a cubic Hermite interpolant of kappa against
  moment on a uniform *curvature* grid (uniform between the law's ``breakpoints``,
  which are nodes) (moments ``law.moment``, slopes
  ``1 / law.stiffness``; ``law.curvature`` is called only for the range ends),
  doubling the grid until a forward check at the cell midpoints,
  ``f(Q(kappa_mid)) = kappa_mid``, meets the tolerance.

A law that varies along s (:mod:`rodlaw.rod.fields`) gets one inverse per interval
(:func:`field_inverse`): a table per distinct section law, divided by the interval's factor.
"""

from __future__ import annotations

import math
import warnings
from bisect import bisect_right
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from itertools import pairwise

import numpy as np
from scipy.interpolate import PchipInterpolator

from .laws import Law, LinearLaw, TabulatedLaw

__all__ = ["FieldInverse", "PieceInverse", "ScalarInverse", "field_inverse", "probing",
           "scalar_inverse"]


@contextmanager
def probing() -> Iterator[None]:
    """Silence the law's own warnings while a solver probes it beyond the solution's range.

    Tables and bounds are built on the whole moment range the loads *could* reach; a fitted
    law that warns outside its calibrated range (extrapolation) should warn only when the
    solution itself goes there, which the solvers check by evaluating the law on the
    solution afterwards, outside this context.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        yield


@dataclass(frozen=True)
class ScalarInverse:
    """A pure-float inverse of one law.

    Attributes
    ----------
    kappa_d : callable
        ``kappa_d(q) -> (kappa, dkappa/dq)`` for a float moment ``q``.
    kappa : callable
        ``kappa(q) -> kappa``.
    error : float
        Largest mismatch of the table against the law found by its check (1/length;
        0 for exact inverses).
    smooth : bool
        False for a PCHIP table (C1 only: its kinks mislead high-order error
        estimators), True otherwise.
    nodes : int
        Table nodes (0 for a linear law).
    """

    kappa_d: Callable[[float], tuple[float, float]]
    kappa: Callable[[float], float]
    error: float
    smooth: bool
    nodes: int


def _linear(law: LinearLaw) -> ScalarInverse:
    c = 1.0 / float(law.EI)
    return ScalarInverse(lambda q: (q * c, c), lambda q: q * c, 0.0, True, 0)


def _tabulated(law: TabulatedLaw) -> ScalarInverse:
    """The table's PCHIP inverse as pure-Python piecewise cubics, linear beyond the table."""
    qt, kt = law.moment_table, law.kappa_table
    pp = PchipInterpolator(qt, kt, extrapolate=False)
    xs: list[float] = pp.x.tolist()
    c3, c2, c1, c0 = (row.tolist() for row in pp.c)  # highest power first
    q0, q1, k0, k1 = xs[0], xs[-1], float(kt[0]), float(kt[-1])
    s0, s1 = (float(v) for v in law.stiffness(np.array([k0, k1])))
    last = len(xs) - 2

    def kappa_d(q: float) -> tuple[float, float]:
        if q < q0:
            return k0 + (q - q0) / s0, 1.0 / s0
        if q > q1:
            return k1 + (q - q1) / s1, 1.0 / s1
        i = min(bisect_right(xs, q) - 1, last)
        d = q - xs[i]
        a, b, c = c3[i], c2[i], c1[i]
        return ((a * d + b) * d + c) * d + c0[i], (3.0 * a * d + 2.0 * b) * d + c

    return ScalarInverse(kappa_d, lambda q: kappa_d(q)[0], 0.0, False, len(xs))


def _grid(klo: float, khi: float, breakpoints: list[float], n: int) -> np.ndarray:
    """About ``n`` intervals on [klo, khi], uniform between the breakpoints, which are nodes."""
    edges = [klo, *sorted(b for b in breakpoints if klo < b < khi), khi]
    span = khi - klo
    parts = [np.linspace(a, b, max(1, math.ceil(n * (b - a) / span)) + 1)[:-1]
             for a, b in pairwise(edges)]
    return np.concatenate([*parts, [khi]])


def _hermite(law: Law, qmax: float, tol: float, max_nodes: int) -> ScalarInverse:
    klo, khi = (float(v) for v in np.asarray(law.curvature(np.array([-qmax, qmax]))))
    breakpoints = [float(b) for b in getattr(law, "breakpoints", ()) if np.isfinite(b)]
    n = 32
    while True:
        kn = _grid(klo, khi, breakpoints, n)
        k = np.empty(2 * kn.size - 1)
        k[::2], k[1::2] = kn, 0.5 * (kn[:-1] + kn[1:])
        q = np.asarray(law.moment(k), dtype=float)
        dk = 1.0 / np.asarray(law.stiffness(k), dtype=float)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(dk))):
            raise ValueError("the law's moment or stiffness is not finite on the curvature range "
                             f"[{klo:.3g}, {khi:.3g}] the loads reach")
        qn, dn = q[::2], dk[::2]
        h = np.diff(qn)
        c0, c1 = kn[:-1], h * dn[:-1]
        c2 = 3 * (kn[1:] - kn[:-1]) - h * (2 * dn[:-1] + dn[1:])
        c3 = 2 * (kn[:-1] - kn[1:]) + h * (dn[:-1] + dn[1:])
        t = (q[1::2] - qn[:-1]) / h
        err = float(np.max(np.abs(c0 + t * (c1 + t * (c2 + t * c3)) - k[1::2])))
        if err <= tol or 2 * n > max_nodes:
            break
        n *= 2
    breaks = qn[1:-1].tolist()
    coef = list(zip(qn[:-1].tolist(), (1.0 / h).tolist(), c0.tolist(), c1.tolist(), c2.tolist(),
                    c3.tolist(), strict=True))

    def kappa_d(qv: float) -> tuple[float, float]:
        q0, ih, a, b, c, d = coef[bisect_right(breaks, qv)]
        t = (qv - q0) * ih
        return a + t * (b + t * (c + t * d)), (b + t * (2 * c + 3 * t * d)) * ih

    def kappa(qv: float) -> float:
        q0, ih, a, b, c, d = coef[bisect_right(breaks, qv)]
        t = (qv - q0) * ih
        return a + t * (b + t * (c + t * d))

    return ScalarInverse(kappa_d, kappa, err, True, int(kn.size))


def scalar_inverse(law: Law, qmax: float, tol: float, max_nodes: int = 1 << 15
                   ) -> ScalarInverse:
    """A pure-float inverse of ``law`` good on ``[-qmax, qmax]`` (see the module docstring).

    Parameters
    ----------
    law : Law
        An invertible law (``law.curvature`` must not raise).
    qmax : float
        Half-width of the moment range (force x length).
    tol : float
        Target accuracy of a Hermite table in curvature (1/length).
    max_nodes : int
        Largest table; the error reached is reported in ``error``.
    """
    if isinstance(law, LinearLaw):
        return _linear(law)
    with probing():
        if isinstance(law, TabulatedLaw) and law.monotone:
            return _tabulated(law)
        return _hermite(law, max(float(qmax), 1e-300), tol, max_nodes)


@dataclass(frozen=True)
class PieceInverse:
    """The fast inverse of a rod's law on one interval of ``t = L - s`` (from the tip).

    Attributes
    ----------
    lo, hi : float
        The interval ``[lo, hi]`` of ``t`` (length units), ``lo < hi``.
    kappa_d, kappa : callable
        As :class:`ScalarInverse`, for the section law on this interval.
    track : list of float or None
        None when the law is constant on the interval. Otherwise the inverse depends on s:
        the caller sets ``track[0] = t`` before each call (the integrator's current ``t``).
    """

    lo: float
    hi: float
    kappa_d: Callable[[float], tuple[float, float]]
    kappa: Callable[[float], float]
    track: list[float] | None = None


@dataclass(frozen=True)
class FieldInverse:
    """Fast inverses of a rod's law, one per interval (one for a homogeneous law).

    Attributes
    ----------
    pieces : list of PieceInverse
        In increasing ``t = L - s`` (from the tip to the clamp), covering [0, L].
    error : float
        Largest table error over the pieces (1/length).
    smooth : bool
        Every table is smooth (see :class:`ScalarInverse`).
    nodes : int
        Table nodes, summed over the distinct tables.
    """

    pieces: list[PieceInverse]
    error: float
    smooth: bool
    nodes: int


def field_inverse(law: Law, length: float, qmax: float, tol: float,
                  max_nodes: int = 1 << 15) -> FieldInverse:
    """Pure-float inverses of a rod's law (homogeneous or a field law) on ``|q| <= qmax``.

    A homogeneous law gives one piece, ``scalar_inverse(law, qmax, tol)``. A field law
    (:mod:`rodlaw.rod.fields`) gives one piece per interval of its ``pieces()``: each distinct
    homogeneous law's table is built once (on ``qmax`` over the smallest factor it carries);
    a factor ``c`` turns it into ``kappa(q) = base^-1(q / c)``, ``dkappa/dq = base'(q / c) /
    c``, with ``c`` a constant or evaluated at the integrator's ``t`` (``track``).

    Parameters
    ----------
    law : Law or field law
    length : float
        Rod length L (the pieces are given in ``t = L - s``).
    qmax : float
        Half-width of the moment range (force x length).
    tol : float
        Target accuracy of a Hermite table in curvature (1/length).
    max_nodes : int
        Largest table.
    """
    L = float(length)
    if getattr(law, "homogeneous", True) is not False:
        fast = scalar_inverse(law, qmax, tol, max_nodes)
        return FieldInverse([PieceInverse(0.0, L, fast.kappa_d, fast.kappa)], fast.error,
                            fast.smooth, fast.nodes)
    pieces = law.pieces()  # type: ignore[attr-defined]
    reach: dict[int, float] = {}
    for p in pieces:
        reach[id(p.law)] = max(reach.get(id(p.law), 0.0), qmax / float(p.factor_range[0]))
    tables: dict[int, ScalarInverse] = {}
    for p in pieces:
        if id(p.law) not in tables:
            tables[id(p.law)] = scalar_inverse(p.law, reach[id(p.law)], tol, max_nodes)
    out = []
    for p in reversed(pieces):
        base = tables[id(p.law)]
        lo, hi = L - float(p.end), L - float(p.start)
        if p is pieces[-1]:
            lo = 0.0
        if p is pieces[0]:
            hi = L
        if callable(p.factor):
            out.append(_tracked(base, p.factor, L, lo, hi))
        elif float(p.factor) == 1.0:
            out.append(PieceInverse(lo, hi, base.kappa_d, base.kappa))
        else:
            out.append(_constant(base, float(p.factor), lo, hi))
    return FieldInverse(out, max(t.error for t in tables.values()),
                        all(t.smooth for t in tables.values()),
                        sum(t.nodes for t in tables.values()))


def _constant(base: ScalarInverse, c: float, lo: float, hi: float) -> PieceInverse:
    ic = 1.0 / c
    kd0, k0 = base.kappa_d, base.kappa

    def kappa_d(q: float) -> tuple[float, float]:
        k, dk = kd0(q * ic)
        return k, dk * ic

    return PieceInverse(lo, hi, kappa_d, lambda q: k0(q * ic))


def _tracked(base: ScalarInverse, factor: Callable[[float], float], length: float, lo: float,
             hi: float) -> PieceInverse:
    track = [lo]
    kd0, k0 = base.kappa_d, base.kappa

    def kappa_d(q: float) -> tuple[float, float]:
        ic = 1.0 / factor(length - track[0])
        k, dk = kd0(q * ic)
        return k, dk * ic

    def kappa(q: float) -> float:
        return k0(q / factor(length - track[0]))

    return PieceInverse(lo, hi, kappa_d, kappa, track)
