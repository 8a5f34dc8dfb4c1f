"""Constitutive laws that vary along the arc length: psi(kappa, s), with psi(0, s) = 0.

A homogeneous :class:`~rodlaw.rod.laws.Law` maps curvature to moment the same way at every
section. A *field law* also takes the arc length ``s`` (length units, ``0 <= s <= L``):

* :class:`SeparableLaw` ``psi(kappa, s) = c(s) * base.moment(kappa)``: a positive stiffness
  factor field ``c(s)`` (:class:`PiecewiseField`, constant per interval, or
  :class:`SplineField`, a smooth B-spline) times a homogeneous base law;
* :class:`PiecewiseLaw` ``psi(kappa, s) = laws[i].moment(kappa)`` for ``s`` in interval ``i``:
  one homogeneous law per interval (per lattice cell).

Both provide ``moment(kappa, s)``, ``stiffness(kappa, s)`` (d psi / d kappa) and
``curvature(moment, s)`` (the inverse in kappa at fixed s), vectorized with ``kappa`` and ``s``
broadcast; ``breaks`` (the arc lengths in (0, L) where the law jumps), ``length``, ``at(s)``
(the homogeneous law of the section at ``s``), ``stiffness_range()`` and
``homogeneous = False``. :func:`is_field_law` tells them from homogeneous laws.

Convention at a break: interval ``i`` is ``[e_i, e_{i+1})`` and owns its left edge ``e_i``, so a
law evaluated exactly at a break is the one of the interval to its right (right-continuous);
the tip ``s = L`` belongs to the last interval. The methods take an optional ``interval``
(int or int array broadcast with ``s``) that selects the interval explicitly, closed at both
ends: solvers that represent each interval separately (collocation elements) evaluate an
interval's law at its own right edge with it.

The forward solvers integrate interval by interval (:meth:`SeparableLaw.pieces`,
:meth:`PiecewiseLaw.pieces`): no integrator step straddles a jump.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.interpolate import BSpline, PPoly, make_interp_spline

from .laws import Law, LinearLaw, TabulatedLaw

__all__ = ["FieldPiece", "PiecewiseField", "PiecewiseLaw", "SeparableLaw", "SplineField",
           "is_field_law"]

#: Relative tolerance (of L) on arc lengths just outside [0, L] (round-off of s = L - s').
_S_TOL = 1e-9


def is_field_law(law: object) -> bool:
    """True for a law that varies along s (``law.homogeneous is False``)."""
    return getattr(law, "homogeneous", True) is False


def _edges(edges: Any, name: str = "edges") -> np.ndarray:
    e = np.asarray(edges, dtype=float)
    if e.ndim != 1 or e.size < 2:
        raise ValueError(f"{name} must be a 1-D array of at least 2 arc lengths (m + 1 edges of "
                         f"m intervals), got shape {e.shape}")
    if not np.all(np.isfinite(e)):
        raise ValueError(f"{name} must be finite, got {e.tolist()}")
    if e[0] != 0.0:
        raise ValueError(f"{name}[0] must be 0 (the clamp), got {e[0]!r}")
    if np.any(np.diff(e) <= 0):
        bad = int(np.flatnonzero(np.diff(e) <= 0)[0])
        raise ValueError(f"{name} must be strictly increasing: {name}[{bad}] = {e[bad]!r} >= "
                         f"{name}[{bad + 1}] = {e[bad + 1]!r}")
    return e


def _interval(edges: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Interval index of each arc length (right-continuous; the tip in the last interval)."""
    length = float(edges[-1])
    if s.size and (np.nanmin(s) < -_S_TOL * length or np.nanmax(s) > (1 + _S_TOL) * length
                   or not np.all(np.isfinite(s))):
        raise ValueError(f"s must be finite arc lengths in [0, L] = [0, {length:g}], got values "
                         f"in [{np.nanmin(s):.6g}, {np.nanmax(s):.6g}]")
    return np.clip(np.searchsorted(edges, s, side="right") - 1, 0, edges.size - 2)


def _index(interval: Any, m: int, shape: tuple[int, ...]) -> np.ndarray:
    idx = np.asarray(interval)
    if not np.issubdtype(idx.dtype, np.integer) or (idx.size and (idx.min() < 0
                                                                   or idx.max() >= m)):
        raise ValueError(f"interval must be integers in [0, {m - 1}], got {interval!r}")
    return np.broadcast_to(idx, shape)


# ----------------------------------------------------------------------------- fields


class PiecewiseField:
    """A stiffness factor constant on each interval ``[edges[i], edges[i+1])``.

    Parameters
    ----------
    edges : array_like of shape (m + 1,)
        Strictly increasing arc lengths (length units), ``edges[0] = 0``, ``edges[-1] = L``.
    values : array_like of shape (m,)
        Factor on each interval (finite, > 0; dimensionless).

    Attributes
    ----------
    edges, values : ndarray
    breaks : tuple of float
        The interior edges (where the factor jumps).
    length : float
        ``edges[-1]``.
    """

    def __init__(self, edges: Any, values: Any) -> None:
        e = _edges(edges)
        v = np.asarray(values, dtype=float)
        if v.shape != (e.size - 1,):
            raise ValueError(f"values must have shape (m,) = ({e.size - 1},) for {e.size} "
                             f"edges, got {v.shape}")
        if not (np.all(np.isfinite(v)) and np.all(v > 0)):
            bad = int(np.flatnonzero(~(np.isfinite(v) & (v > 0)))[0])
            raise ValueError(f"values must be finite and > 0 (stiffness factors), got "
                             f"values[{bad}] = {v[bad]!r}")
        self.edges, self.values = e, v
        self.edges.setflags(write=False)
        self.values.setflags(write=False)
        self.breaks: tuple[float, ...] = tuple(float(b) for b in e[1:-1])
        self.joints = self.breaks
        self.length = float(e[-1])

    @classmethod
    def cells(cls, values: Any, length: float) -> PiecewiseField:
        """``m = len(values)`` equal cells on ``[0, length]``."""
        v = np.asarray(values, dtype=float)
        if v.ndim != 1 or v.size < 1:
            raise ValueError(f"values must be a 1-D array of >= 1 factors, got shape {v.shape}")
        if not (math.isfinite(length) and length > 0):
            raise ValueError(f"length must be a finite number > 0, got {length!r}")
        return cls(np.linspace(0.0, float(length), v.size + 1), v)

    def interval(self, s: Any) -> np.ndarray:
        """Interval index of each ``s`` (right-continuous at a break; the tip in the last)."""
        return _interval(self.edges, np.asarray(s, dtype=float))

    def __call__(self, s: Any, interval: Any = None) -> np.ndarray:
        """Factor at ``s`` (array_like), same shape."""
        s = np.asarray(s, dtype=float)
        idx = (self.interval(s) if interval is None
               else _index(interval, self.values.size, s.shape))
        return self.values[idx]

    def range(self) -> tuple[float, float]:
        """(min, max) of the factor over [0, L]."""
        return float(self.values.min()), float(self.values.max())

    def piece_factors(self) -> list[tuple[float, float, float | Callable[[float], float],
                                          tuple[float, float]]]:
        """``(start, end, factor, (min, max))`` per interval; the factor is a float."""
        return [(float(a), float(b), float(v), (float(v), float(v)))
                for a, b, v in zip(self.edges[:-1], self.edges[1:], self.values, strict=True)]

    def rescaled(self, length_unit: float) -> PiecewiseField:
        """The same field with arc lengths in units of ``length_unit``."""
        return PiecewiseField(self.edges / length_unit, self.values)

    def __repr__(self) -> str:
        return f"PiecewiseField(edges={self.edges.tolist()}, values={self.values.tolist()})"


class SplineField:
    """A smooth stiffness factor c(s): a B-spline in s, positive on [0, L].

    Parameters
    ----------
    knots : array_like of shape (n + degree + 1,)
        Knot vector (length units); the base interval ``[knots[degree], knots[-degree-1]]``
        must be ``[0, L]``.
    coefficients : array_like of shape (n,)
        B-spline coefficients (dimensionless).
    degree : int
        Spline degree (default 3).

    Raises
    ------
    ValueError
        Knots not non-decreasing or not starting the base interval at 0, coefficients of the
        wrong size or not finite, or a spline that is not > 0 somewhere on [0, L] (the
        message gives its minimum and where).

    Attributes
    ----------
    breaks : tuple
        ``()``: the field is continuous (no jumps).
    joints : tuple of float
        The interior knots in (0, L): where a derivative of the field jumps (collocation
        puts element boundaries there).
    length : float
    spline : scipy.interpolate.BSpline
    """

    breaks: tuple[float, ...] = ()

    def __init__(self, knots: Any, coefficients: Any, degree: int = 3) -> None:
        t = np.asarray(knots, dtype=float)
        c = np.asarray(coefficients, dtype=float)
        if not (isinstance(degree, int | np.integer) and 0 <= degree <= 5):
            raise ValueError(f"degree must be an int in [0, 5], got {degree!r}")
        k = int(degree)
        if t.ndim != 1 or not np.all(np.isfinite(t)) or np.any(np.diff(t) < 0):
            raise ValueError("knots must be a finite, non-decreasing 1-D array")
        if c.ndim != 1 or c.size != t.size - k - 1 or c.size < k + 1:
            raise ValueError(f"coefficients must have shape (len(knots) - degree - 1,) = "
                             f"({t.size - k - 1},) with at least degree + 1 = {k + 1} entries, "
                             f"got {c.shape}")
        if not np.all(np.isfinite(c)):
            raise ValueError("coefficients must be finite")
        if t[k] != 0.0 or not t[-k - 1] > 0:
            raise ValueError(f"knots: the base interval [knots[degree], knots[-degree-1]] must "
                             f"be [0, L] with L > 0, got [{t[k]!r}, {t[-k - 1]!r}]")
        self.spline = BSpline(t, c, k, extrapolate=False)
        self.length = float(t[-k - 1])
        self.joints = tuple(sorted({float(v) for v in t if 0.0 < v < self.length}))
        pp = PPoly.from_spline(BSpline(t, c, k))
        keep = (pp.x[:-1] >= 0) & (pp.x[1:] <= self.length) & (np.diff(pp.x) > 0)
        lo = pp.x[:-1][keep]
        self._x = [*lo.tolist(), self.length]
        self._c = pp.c[:, keep].T.tolist()  # per span, highest power first
        # positivity on [0, L], exactly: the minimum is at a span end or a root of c'(s)
        cand = [0.0, self.length, *lo.tolist()]
        der = PPoly(pp.c[:, keep], np.asarray(self._x)).derivative() if k > 0 else None
        if der is not None:
            roots = der.roots(extrapolate=False)
            cand += [float(r) for r in roots if np.isfinite(r)]
        cs = np.array(cand)
        vals = self._eval(cs)
        i = int(np.argmin(vals))
        if not vals[i] > 0:
            raise ValueError(f"the SplineField must be > 0 on [0, L] = [0, {self.length:g}] (a "
                             f"stiffness factor): its minimum is {vals[i]:.6g} at s = "
                             f"{cs[i]:.6g}; raise the coefficients (all > 0 suffices)")
        self._range = (float(vals.min()), float(vals.max()))  # the maximum likewise

    @classmethod
    def from_values(cls, s: Any, values: Any, degree: int = 3) -> SplineField:
        """The interpolating spline through ``(s_j, values_j)``; ``s[0] = 0``, ``s[-1] = L``.

        Parameters
        ----------
        s : array_like of shape (n,), n >= degree + 1
            Strictly increasing arc lengths from 0 to L.
        values : array_like of shape (n,)
            Factors at those arc lengths (the interpolant must stay > 0 on [0, L]).
        degree : int
            Spline degree (default 3, not-a-knot ends).
        """
        sv = _edges(s, "s")
        v = np.asarray(values, dtype=float)
        if v.shape != sv.shape:
            raise ValueError(f"values must have the shape of s, {sv.shape}, got {v.shape}")
        if not np.all(np.isfinite(v)):
            raise ValueError("values must be finite")
        if sv.size < degree + 1:
            raise ValueError(f"s needs at least degree + 1 = {degree + 1} points, got {sv.size}")
        spl = make_interp_spline(sv, v, k=degree)
        return cls(spl.t, spl.c, degree)

    def _eval(self, s: np.ndarray) -> np.ndarray:
        x = np.asarray(self._x)
        i = np.clip(np.searchsorted(x, s, side="right") - 1, 0, len(self._c) - 1)
        c = np.asarray(self._c)[i]  # (n, k + 1)
        d = s - x[i]
        out = np.zeros_like(s, dtype=float)
        for j in range(c.shape[1]):
            out = out * d + c[:, j]
        return out

    def scalar(self) -> Callable[[float], float]:
        """A pure-float evaluator ``c(s)`` (the same piecewise polynomial)."""
        xs, cs, last = self._x, self._c, len(self._c) - 1

        def f(s: float) -> float:
            i = min(max(bisect_right(xs, s) - 1, 0), last)
            row, d = cs[i], s - xs[i]
            out = 0.0
            for a in row:
                out = out * d + a
            return out

        return f

    def __call__(self, s: Any, interval: Any = None) -> np.ndarray:
        """Factor at ``s`` (array_like), same shape; ``interval`` must be 0 if given."""
        s = np.asarray(s, dtype=float)
        if interval is not None:
            _index(interval, 1, s.shape)
        _interval(np.array([0.0, self.length]), s)  # checks the range
        return self._eval(np.clip(s, 0.0, self.length))

    def range(self) -> tuple[float, float]:
        """(min, max) of the factor over [0, L]."""
        return self._range

    def piece_factors(self) -> list[tuple[float, float, float | Callable[[float], float],
                                          tuple[float, float]]]:
        """One piece ``(0, L, c, (min, max))`` with ``c`` a pure-float callable of s."""
        return [(0.0, self.length, self.scalar(), self._range)]

    def rescaled(self, length_unit: float) -> SplineField:
        """The same field with arc lengths in units of ``length_unit``."""
        return SplineField(self.spline.t / length_unit, self.spline.c, int(self.spline.k))

    def __repr__(self) -> str:
        return f"SplineField(length={self.length:g}, degree={self.spline.k})"


# ----------------------------------------------------------------------------- laws


@dataclass(frozen=True)
class FieldPiece:
    """One interval of a field law, for the solvers: psi(kappa, s) = factor(s) law(kappa).

    Attributes
    ----------
    start, end : float
        The interval [start, end] of arc length (length units).
    law : Law
        A homogeneous law.
    factor : float or callable
        A constant factor, or a pure-float callable ``c(s)`` (> 0).
    factor_range : (float, float)
        (min, max) of the factor on the interval.
    """

    start: float
    end: float
    law: Law
    factor: float | Callable[[float], float]
    factor_range: tuple[float, float] = (1.0, 1.0)


class _Scaled:
    """``c * law`` for a homogeneous law and a factor c > 0 (the section of a separable law)."""

    def __init__(self, law: Law, c: float) -> None:
        self.law, self.c = law, float(c)
        if hasattr(law, "breakpoints"):
            self.breakpoints = tuple(law.breakpoints)

    def moment(self, kappa: Any) -> Any:
        return self.c * np.asarray(self.law.moment(kappa), dtype=float)

    def stiffness(self, kappa: Any) -> Any:
        return self.c * np.asarray(self.law.stiffness(kappa), dtype=float)

    def curvature(self, moment: Any) -> Any:
        return self.law.curvature(np.asarray(moment, dtype=float) / self.c)


def scaled_law(law: Law, factor: float) -> Law:
    """The homogeneous law ``factor * law`` (``factor`` > 0), keeping the fast paths."""
    c = float(factor)
    if type(law) is LinearLaw:
        return LinearLaw(c * law.EI)
    if type(law) is TabulatedLaw:  # PCHIP is homogeneous in the moments: exact
        return TabulatedLaw(law.kappa_table, c * law.moment_table)
    return _Scaled(law, c)


def _homogeneous(law: Any, name: str) -> Law:
    if type(law) is LinearLaw:  # checked by its own constructor (the fits' hot path)
        return law
    from .laws import check_law

    if is_field_law(law):
        raise ValueError(f"{name} must be a homogeneous law (moment(kappa)), got a field law "
                         f"{type(law).__name__}")
    return check_law(law, name)


def _zero_stiffness(law: Law) -> float:
    return float(np.asarray(law.stiffness(np.zeros(1)), dtype=float).ravel()[0])


class SeparableLaw:
    """``psi(kappa, s) = field(s) * base.moment(kappa)``.

    Parameters
    ----------
    field : PiecewiseField or SplineField
        Positive stiffness factor along s (dimensionless).
    base : Law
        A homogeneous law (moment in force x length of curvature in 1/length).

    Attributes
    ----------
    breaks : tuple of float
        The field's jumps (``()`` for a spline).
    joints : tuple of float
        Where the law is less smooth in s: the breaks, and a spline's interior knots.
    length : float
    homogeneous : bool
        False.
    """

    homogeneous = False

    def __init__(self, field: PiecewiseField | SplineField, base: Law) -> None:
        if not (callable(field) and hasattr(field, "range") and hasattr(field, "length")):
            raise ValueError(f"field must be a PiecewiseField or a SplineField, got "
                             f"{type(field).__name__}")
        self.field = field
        self.base = _homogeneous(base, "base")
        self.breaks = tuple(field.breaks)
        self.joints = tuple(sorted({*self.breaks, *getattr(field, "joints", ())}))
        self.length = float(field.length)

    def moment(self, kappa: Any, s: Any, interval: Any = None) -> np.ndarray:
        """psi(kappa, s) (force x length); kappa and s broadcast."""
        k, sv = np.broadcast_arrays(np.asarray(kappa, dtype=float), np.asarray(s, dtype=float))
        return self.field(sv, interval) * np.asarray(self.base.moment(k), dtype=float)

    def stiffness(self, kappa: Any, s: Any, interval: Any = None) -> np.ndarray:
        """d psi / d kappa (force x length^2); kappa and s broadcast."""
        k, sv = np.broadcast_arrays(np.asarray(kappa, dtype=float), np.asarray(s, dtype=float))
        return self.field(sv, interval) * np.asarray(self.base.stiffness(k), dtype=float)

    def curvature(self, moment: Any, s: Any, interval: Any = None) -> np.ndarray:
        """The inverse in kappa at fixed s: ``base.curvature(moment / field(s))``."""
        q, sv = np.broadcast_arrays(np.asarray(moment, dtype=float), np.asarray(s, dtype=float))
        return np.asarray(self.base.curvature(q / self.field(sv, interval)), dtype=float)

    def at(self, s: float) -> Law:
        """The homogeneous law of the section at ``s`` (right-continuous at a break)."""
        return scaled_law(self.base, float(self.field(np.array([float(s)]))[0]))

    def stiffness_range(self) -> tuple[float, float]:
        """(min, max) over s of the stiffness at zero curvature (force x length^2)."""
        lo, hi = self.field.range()
        k0 = _zero_stiffness(self.base)
        return (lo * k0, hi * k0) if k0 >= 0 else (hi * k0, lo * k0)

    def pieces(self) -> list[FieldPiece]:
        """One :class:`FieldPiece` per interval of the field (the base law, its factor)."""
        return [FieldPiece(a, b, self.base, f, r) for a, b, f, r in self.field.piece_factors()]

    def map_sections(self, law_map: Callable[[Law], Law], length_unit: float = 1.0
                     ) -> SeparableLaw:
        """The law with ``law_map`` applied to the base and arc lengths in ``length_unit``."""
        return SeparableLaw(self.field.rescaled(length_unit), law_map(self.base))

    def __repr__(self) -> str:
        return f"SeparableLaw({self.field!r}, {self.base!r})"


class PiecewiseLaw:
    """One homogeneous law per interval: ``psi(kappa, s) = laws[i].moment(kappa)``.

    Parameters
    ----------
    edges : array_like of shape (m + 1,)
        Strictly increasing arc lengths (length units), ``edges[0] = 0``, ``edges[-1] = L``.
    laws : sequence of m Law
        Homogeneous law of each interval ``[edges[i], edges[i+1])`` (the last closed at L).

    Attributes
    ----------
    edges : ndarray of shape (m + 1,)
    laws : tuple of Law
    breaks : tuple of float
        The interior edges.
    joints : tuple of float
        Same as ``breaks``.
    length : float
    homogeneous : bool
        False.
    """

    homogeneous = False

    def __init__(self, edges: Any, laws: Sequence[Law]) -> None:
        e = _edges(edges)
        laws = tuple(laws)
        if len(laws) != e.size - 1:
            raise ValueError(f"laws must be one law per interval: {e.size - 1} for {e.size} "
                             f"edges, got {len(laws)}")
        self.laws = tuple(_homogeneous(law, f"laws[{i}]") for i, law in enumerate(laws))
        self.edges = e
        self.edges.setflags(write=False)
        self.breaks = tuple(float(b) for b in e[1:-1])
        self.joints = self.breaks
        self.length = float(e[-1])
        # group the intervals by law object (typed laws share one), and linear laws' stiffness
        groups: dict[int, list[int]] = {}
        for i, law in enumerate(self.laws):
            groups.setdefault(id(law), []).append(i)
        self._groups = [(self.laws[ids[0]], np.array(ids)) for ids in groups.values()]
        self._ei = (np.array([law.EI for law in self.laws], dtype=float)
                    if all(type(law) is LinearLaw for law in self.laws) else None)
        self._range: tuple[float, float] | None = None

    @classmethod
    def cells(cls, laws: Sequence[Law], length: float) -> PiecewiseLaw:
        """``len(laws)`` equal cells on ``[0, length]``."""
        if not (math.isfinite(length) and length > 0):
            raise ValueError(f"length must be a finite number > 0, got {length!r}")
        laws = tuple(laws)
        if not laws:
            raise ValueError("laws must hold at least one law")
        return cls(np.linspace(0.0, float(length), len(laws) + 1), laws)

    @classmethod
    def linear(cls, edges: Any, stiffness: Any) -> PiecewiseLaw:
        """A :class:`LinearLaw` per interval with the given stiffnesses (force x length^2)."""
        ei = np.asarray(stiffness, dtype=float)
        if ei.ndim != 1:
            raise ValueError(f"stiffness must be a 1-D array, got shape {ei.shape}")
        bad = np.flatnonzero(~(np.isfinite(ei) & (ei > 0)))
        if bad.size:
            raise ValueError(f"stiffness must be finite and > 0, got stiffness[{bad[0]}] = "
                             f"{ei[bad[0]]!r}")
        return cls(edges, [LinearLaw(float(v)) for v in ei])

    def interval(self, s: Any) -> np.ndarray:
        """Interval index of each ``s`` (right-continuous at a break; the tip in the last)."""
        return _interval(self.edges, np.asarray(s, dtype=float))

    def _apply(self, what: str, x: Any, s: Any, interval: Any) -> np.ndarray:
        xv, sv = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(s, dtype=float))
        idx = (self.interval(sv) if interval is None
               else _index(interval, len(self.laws), sv.shape))
        if self._ei is not None:
            ei = self._ei[idx]
            if what == "moment":
                return ei * xv
            if what == "stiffness":
                return ei.astype(float, copy=True)
            return xv / ei
        out = np.empty(xv.shape)
        for law, ids in self._groups:
            mask = np.isin(idx, ids)
            if mask.any():
                out[mask] = np.asarray(getattr(law, what)(xv[mask]), dtype=float)
        return out

    def moment(self, kappa: Any, s: Any, interval: Any = None) -> np.ndarray:
        """psi(kappa, s) (force x length); kappa and s broadcast."""
        return self._apply("moment", kappa, s, interval)

    def stiffness(self, kappa: Any, s: Any, interval: Any = None) -> np.ndarray:
        """d psi / d kappa (force x length^2); kappa and s broadcast."""
        return self._apply("stiffness", kappa, s, interval)

    def curvature(self, moment: Any, s: Any, interval: Any = None) -> np.ndarray:
        """The inverse in kappa of the law of the section at s."""
        return self._apply("curvature", moment, s, interval)

    def at(self, s: float) -> Law:
        """The homogeneous law of the section at ``s`` (right-continuous at a break)."""
        return self.laws[int(self.interval(np.array([float(s)]))[0])]

    def stiffness_range(self) -> tuple[float, float]:
        """(min, max) over s of the stiffness at zero curvature (force x length^2)."""
        if self._range is None:  # the laws are fixed at construction: evaluated once
            k = [_zero_stiffness(law) for law, _ in self._groups]
            self._range = (float(min(k)), float(max(k)))
        return self._range

    def pieces(self) -> list[FieldPiece]:
        """One :class:`FieldPiece` per interval (its law, factor 1)."""
        return [FieldPiece(float(a), float(b), law, 1.0)
                for a, b, law in zip(self.edges[:-1], self.edges[1:], self.laws, strict=True)]

    def map_sections(self, law_map: Callable[[Law], Law], length_unit: float = 1.0
                     ) -> PiecewiseLaw:
        """The law with ``law_map`` applied to each interval's law (once per distinct law) and
        arc lengths in ``length_unit``."""
        mapped = {id(law): law_map(law) for law, _ in self._groups}
        return PiecewiseLaw(self.edges / length_unit, [mapped[id(law)] for law in self.laws])

    def __repr__(self) -> str:
        return f"PiecewiseLaw({len(self.laws)} intervals on [0, {self.length:g}])"
