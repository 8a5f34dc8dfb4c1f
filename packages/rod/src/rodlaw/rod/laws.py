"""Constitutive laws of one deformation mode of a rod: moment as a function of curvature.

A law maps curvature kappa (1 / length) to moment Q(kappa) (force x length)
and provides its stiffness dQ/dkappa and, where Q is monotone, the inverse
curvature(moment) that the initial-value (shooting) formulation needs.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np
from scipy.interpolate import PchipInterpolator

__all__ = ["Law", "LinearLaw", "NotInvertibleError", "TabulatedLaw", "check_law"]


class NotInvertibleError(ValueError):
    """The law's moment is not monotone in curvature: curvature(moment) is not unique."""


@runtime_checkable
class Law(Protocol):
    """One deformation mode (bending about a1 or a2, or torsion about a3).

    A law may also have a ``breakpoints`` attribute: a sequence of curvatures (1/length) where
    it is less smooth than elsewhere (e.g. where a fitted law joins its linear extension, a
    jump in dQ2/dkappa2). The solvers' tables then put nodes there instead of resolving the
    join with a fine grid.

    This protocol is that of a homogeneous law (the same at every section). A rod's law may
    also be a *field law* psi(kappa, s) that varies along the arc length
    (:class:`~rodlaw.rod.fields.SeparableLaw`, :class:`~rodlaw.rod.fields.PiecewiseLaw`; see
    :mod:`rodlaw.rod.fields`): its methods take ``(kappa, s)`` and it has
    ``homogeneous = False``.
    """

    def moment(self, kappa: np.ndarray) -> np.ndarray:
        """Moment Q(kappa), same shape as kappa."""
        ...

    def stiffness(self, kappa: np.ndarray) -> np.ndarray:
        """dQ/dkappa, same shape as kappa."""
        ...

    def curvature(self, moment: np.ndarray) -> np.ndarray:
        """The inverse kappa(Q); raises NotInvertibleError where Q is not monotone."""
        ...


@dataclass(frozen=True)
class LinearLaw:
    """``Q = EI * kappa``.

    Parameters
    ----------
    EI : float
        Stiffness (> 0): bending stiffness, or torsional stiffness GJ.
    """

    EI: float

    def __post_init__(self) -> None:
        if not (np.isfinite(self.EI) and self.EI > 0):
            raise ValueError(f"EI must be a finite number > 0, got {self.EI!r}")

    def moment(self, kappa: Any) -> Any:
        return self.EI * np.asarray(kappa, dtype=float)

    def stiffness(self, kappa: Any) -> Any:
        return np.full(np.shape(kappa), float(self.EI))

    def curvature(self, moment: Any) -> Any:
        return np.asarray(moment, dtype=float) / self.EI


class TabulatedLaw:
    """A law given by samples (or a callable sampled on a grid), interpolated monotonically.

    The moment is a PCHIP interpolant of the samples (shape preserving: a
    monotone table gives a monotone law), extended linearly beyond the table
    with the end slopes. The inverse exists when the samples are strictly
    increasing; otherwise ``curvature`` raises :class:`NotInvertibleError`
    (a "kinkable" law), while ``moment`` and ``stiffness`` still work.

    Parameters
    ----------
    kappa : array_like of shape (n,), n >= 2
        Strictly increasing curvatures.
    moment : array_like of shape (n,)
        Moments at those curvatures.
    """

    def __init__(self, kappa: Any, moment: Any) -> None:
        k = np.asarray(kappa, dtype=float)
        q = np.asarray(moment, dtype=float)
        if k.ndim != 1 or k.shape != q.shape or k.size < 2:
            raise ValueError("kappa and moment must be 1-D arrays of the same length >= 2")
        if not (np.all(np.isfinite(k)) and np.all(np.isfinite(q))):
            raise ValueError("kappa and moment must be finite")
        if np.any(np.diff(k) <= 0):
            raise ValueError("kappa must be strictly increasing")
        self.kappa_table, self.moment_table = k, q
        self._q = PchipInterpolator(k, q, extrapolate=False)
        self._dq = self._q.derivative()
        self._slopes = (float(self._dq(k[0])), float(self._dq(k[-1])))
        self.monotone = bool(np.all(np.diff(q) > 0))
        self._inv = PchipInterpolator(q, k, extrapolate=False) if self.monotone else None

    @classmethod
    def from_callable(cls, fn: Any, kappa_range: tuple[float, float], n: int = 401
                      ) -> TabulatedLaw:
        """Sample ``fn(kappa)`` at ``n`` points of ``kappa_range`` (Chebyshev-spaced)."""
        lo, hi = map(float, kappa_range)
        if not hi > lo:
            raise ValueError(f"kappa_range must be (low, high) with high > low, got {kappa_range}")
        t = 0.5 * (1 - np.cos(np.linspace(0, np.pi, n)))
        k = lo + (hi - lo) * t
        return cls(k, np.asarray(fn(k), dtype=float))

    def moment(self, kappa: Any) -> Any:
        k = np.asarray(kappa, dtype=float)
        k0, k1 = self.kappa_table[0], self.kappa_table[-1]
        inside = self._q(np.clip(k, k0, k1))
        return np.where(k < k0, self.moment_table[0] + self._slopes[0] * (k - k0),
                        np.where(k > k1, self.moment_table[-1] + self._slopes[1] * (k - k1),
                                 inside))

    def stiffness(self, kappa: Any) -> Any:
        k = np.asarray(kappa, dtype=float)
        k0, k1 = self.kappa_table[0], self.kappa_table[-1]
        inside = self._dq(np.clip(k, k0, k1))
        return np.where(k < k0, self._slopes[0], np.where(k > k1, self._slopes[1], inside))

    def curvature(self, moment: Any) -> Any:
        if self._inv is None:
            raise NotInvertibleError(
                "this law's moment is not monotone in curvature (a kinkable law): "
                "curvature(moment) is not unique, so the initial-value (shooting) formulation "
                "cannot use it; use the energy/BVP formulation")
        q = np.asarray(moment, dtype=float)
        q0, q1 = self.moment_table[0], self.moment_table[-1]
        inside = self._inv(np.clip(q, q0, q1))
        return np.where(q < q0, self.kappa_table[0] + (q - q0) / self._slopes[0],
                        np.where(q > q1, self.kappa_table[-1] + (q - q1) / self._slopes[1],
                                 inside))


def check_law(law: object, name: str, length: float | None = None) -> Law:
    """Check that ``law`` provides moment, stiffness and curvature.

    A field law (``law.homogeneous is False``, :mod:`rodlaw.rod.fields`) must also provide
    ``breaks``, ``length``, ``at`` and ``stiffness_range``; with ``length`` given (the rod's
    length), its own length must equal it to 1e-12 relative.

    Raises
    ------
    TypeError
        A method or attribute is missing.
    ValueError
        A field law whose length differs from ``length``.
    """
    missing = [m for m in ("moment", "stiffness", "curvature") if not callable(getattr(law, m,
                                                                                         None))]
    if missing:
        raise TypeError(f"{name} must provide moment, stiffness and curvature; "
                        f"{type(law).__name__} lacks {', '.join(missing)}")
    if getattr(law, "homogeneous", True) is False:
        lacks = [a for a in ("breaks", "length", "at", "stiffness_range", "pieces")
                 if not hasattr(law, a)]
        if lacks:
            raise TypeError(f"{name} is a field law (homogeneous = False) but "
                            f"{type(law).__name__} lacks {', '.join(lacks)}")
        own = float(law.length)  # type: ignore[attr-defined]
        if length is not None and not abs(own - float(length)) <= 1e-12 * abs(float(length)):
            raise ValueError(f"{name}: the field law's length {own!r} differs from the rod's "
                             f"length {float(length)!r}; build the law on [0, {float(length):g}] "
                             "(edges[-1] or the spline's last knot = L)")
    return law  # type: ignore[return-value]
