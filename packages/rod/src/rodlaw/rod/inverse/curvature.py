"""Curvature of a measured rod: from a planar centerline, or from section frames.

Planar centerline
-----------------
The points give the chord angles ``phi_j`` (the direction of ``r_{j+1} - r_j``
from +x, unwrapped) on the arc-length intervals ``[s_j, s_{j+1}]``. For an
inextensible rod the chord is ``int e^{i theta} ds`` over the interval, so the
chord angle is the *mean* of the tangent angle over the interval up to a defect
``~ -kappa^2 kappa' h^4 / 720`` (rad). Hence the cumulative sums

    Theta_i = sum_{j < i} h_j phi_j  =  int_0^{s_i} theta(s) ds,     i = 0..n-1,

are exact samples of the antiderivative of theta, with ``Theta(0) = 0`` and,
from the clamp, ``Theta'(0) = theta(0) = 0``. Curvature is ``kappa = Theta''``.
For point noise of standard deviation sigma per coordinate, the noise of
``Theta_i`` is about sigma, nearly independent between stations (it is the
transverse coordinate, unrolled along the rod): every method below works on
``Theta`` and the regularized ones weight it as white noise of that size.
After a first estimate the interval defects are computed from it (the exact
chord of the estimated curve) and the estimate is repeated with corrected
chord angles (``nonlinear`` iterations, default 1), so the answer is limited by
the method, not by the linearization.

Methods (all with the clamp condition built in; names for :func:`estimate`):

``"fd"`` (:func:`finite_difference`)
    Second derivative of the interpolating polynomial through ``order + 1``
    neighbouring samples (a Hermite one with ``Theta'(0) = 0`` in the windows
    that contain the clamp; one more sample at the free end so the one-sided
    stencils keep the order). Fast, no smoothing: the error is
    ``O(h^order kappa^(order))`` on clean data and ``sigma / h^2`` times a
    stencil factor for noisy data (RMS 2.5 for ``order=2``, 4.4 for 4, 41 for 8).
``"savgol"`` (:func:`savitzky_golay`)
    Local least-squares polynomials (Savitzky-Golay) of degree ``order`` over
    ``window`` samples, the window shifted inward at the ends (no padding), with
    the clamp condition as an extra equation.
``"spline"`` (:func:`smoothing_spline`)
    A penalized (smoothing) B-spline of degree ``degree`` (5) for theta(s),
    knots at the stations but the ``(degree - 1) / 2`` next to each end
    (not-a-knot, so there are as many coefficients as data), fitted to the chord
    angles as *interval means* (not as point values at midpoints, which costs
    ``h^2 kappa' / 24``), ``theta(0) = 0`` imposed exactly, roughness
    ``int (theta^(penalty))^2 ds`` (penalty 3). A natural cubic smoothing spline
    of x(s), y(s) would force zero curvature at both ends; here the penalty acts
    on ``d^3 theta / ds^3`` so its natural conditions bear on kappa'' only, not
    on kappa at the clamp.
``"tikhonov"`` (:func:`tikhonov`, the default)
    The unknowns are curvature values at the stations but the one before the
    free end (n - 1 unknowns for the n - 1 data), joined by a not-a-knot spline
    of odd ``degree`` (default 5); ``Theta`` is their exact double integral from
    the clamp (``theta(0) = Theta(0) = 0``); roughness is the ``penalty``-th
    divided difference of kappa (default 3: a quadratic curvature is not
    penalized; 2 would pull kappa'' to 0 at the free end, right for a tip force
    but wrong with a tip moment).
``"kalman"``, ``"gdm"`` (:func:`rodlaw.rod.inverse.filtering.curvature_by_filter`)
    The paper's filter-based input reconstruction, on the points (see that module).

These are the rows of the static table :data:`METHODS` (one :class:`Method` each: the
function, what it takes, whether it takes the noise); :func:`register_method` adds others.

For ``"spline"`` and ``"tikhonov"`` the regularization ``lam`` is chosen from the
data when not given: ``rule="reml"`` (default: restricted maximum likelihood,
the marginal likelihood of the data when the penalized coefficients are
Gaussian with variance ``sigma^2 / lam``, sigma profiled out), ``"gcv"``
(generalized cross-validation; ``gamma < 1`` gives Lukas' robust GCV),
``"lcurve"`` (corner of the log residual / log roughness curve), or
``"discrepancy"`` (the residual's noise estimate ``sqrt(RSS / (m - dof))``
equals ``tau * noise``: Morozov's principle counted on the residual's degrees of
freedom, which plain ``RSS = m noise^2`` over-smooths by).

Why REML: with ~30 stations the GCV score is flat and often has a spurious
minimum near interpolation; over 40 noise draws (31 stations, noise 1e-3) GCV's
worst RMS curvature error was ~50x its median (as bad as plain finite
differences), REML's ~2x, with equal or better medians, and 1e-9 .. 1e-7 on
clean data. The discrepancy rule, even with the true noise, was 1.2x to 2.6x
worse than GCV in median RMS (it still over-smooths).

All rules use a Demmler-Reinsch diagonalization computed once per station grid
(cached), after which every trial ``lam`` costs O(n). ``lam`` is relative: 1
means data misfit and roughness weigh alike at the scale of the operators.

Section frames
--------------
:func:`frame_curvature` takes rotation matrices ``R_i`` (columns a1, a2, a3)
and returns the body curvature vector at the stations: the relative rotations
``psi_j = log(R_j^T R_{j+1})`` are ``h_j`` times the interval mean of kappa plus
the Magnus term ``h^3 (kappa x kappa') / 12``, which is subtracted using a first
estimate; station values then come from the cumulative sums of the increments
by a local polynomial (degree 6 by default), as for Theta above.
"""

from __future__ import annotations

import logging
import math
from collections import OrderedDict
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from functools import partial
from types import MappingProxyType
from typing import Any

import numpy as np
from scipy.interpolate import BSpline, CubicSpline, make_interp_spline
from scipy.linalg import cholesky, eigh
from scipy.linalg.lapack import dtrtri
from scipy.optimize import brentq, minimize_scalar

from . import filtering

__all__ = [
    "METHODS",
    "AngleMethod",
    "Chords",
    "CurvatureFit",
    "Method",
    "chords",
    "estimate",
    "finite_difference",
    "frame_curvature",
    "method_names",
    "register_method",
    "rotation_log",
    "savitzky_golay",
    "smoothing_spline",
    "station_angles",
    "theta_from_kappa",
    "tikhonov",
]

log = logging.getLogger(__name__)

AngleMethod = Callable[..., Any]
"""A pluggable method ``f(s, theta, **options) -> kappa`` (arrays of shape (n,)), or
``f(s, points, **options) -> kappa`` with points (n, 2) (see :func:`register_method`)."""

_GAUSS = np.polynomial.legendre.leggauss(5)
_LAM_RANGE = (1e-14, 1e8)
_CACHE: OrderedDict[tuple, Any] = OrderedDict()
_CACHE_SIZE = 32


# ----------------------------------------------------------------------------- data


@dataclass(frozen=True)
class Chords:
    """Chords of a planar centerline between consecutive stations.

    Attributes
    ----------
    s : ndarray of shape (n,)
        Arc length of the stations (length units), ``s[0] = 0`` at the clamp.
    h : ndarray of shape (n-1,)
        Arc-length steps ``s[j+1] - s[j]``.
    angle : ndarray of shape (n-1,)
        Chord angles from +u (rad), unwrapped starting near 0.
    length : ndarray of shape (n-1,)
        Chord lengths (length units).
    """

    s: np.ndarray
    h: np.ndarray
    angle: np.ndarray
    length: np.ndarray

    def cumulative(self, angle: np.ndarray | None = None) -> np.ndarray:
        """``Theta_i = sum_{j<i} h_j angle_j`` (length x rad), shape (n,), ``Theta_0 = 0``."""
        a = self.angle if angle is None else angle
        return np.concatenate([[0.0], np.cumsum(self.h * a)])


@dataclass(frozen=True)
class CurvatureFit:
    """A curvature estimate at the stations.

    Attributes
    ----------
    s : ndarray of shape (n,)
        Stations (length units).
    kappa : ndarray of shape (n,)
        Curvature ``dtheta/ds`` (1 / length).
    theta : ndarray of shape (n,)
        Tangent angle (rad), ``theta[0] = 0``; the method's own where it has one,
        otherwise the integral of kappa.
    method : str
        Name of the method.
    lam : float or None
        The (relative) regularization used, for ``"spline"`` and ``"tikhonov"``.
    rule : str or None
        How ``lam`` was chosen: ``"given"``, ``"reml"``, ``"gcv"``, ``"lcurve"``,
        ``"discrepancy"``.
    info : dict
        Diagnostics: ``residual_rms`` (RMS misfit of Theta, length units),
        ``dof`` (effective degrees of freedom), ``noise_estimate`` (length units,
        ``sqrt(RSS / (m - dof))``), ``defect_max`` (largest chord-angle defect
        corrected, rad), the knobs used.
    theta_fn : callable or None
        The method's own continuous tangent angle ``theta(s)`` (rad) where it has
        one (``"spline"``, ``"tikhonov"``); :meth:`angle` falls back to the
        integral of a not-a-knot cubic spline through the kappa samples.
    """

    s: np.ndarray
    kappa: np.ndarray
    theta: np.ndarray
    method: str
    lam: float | None = None
    rule: str | None = None
    info: dict[str, Any] = field(default_factory=dict)
    theta_fn: Callable[[np.ndarray], np.ndarray] | None = field(default=None, repr=False,
                                                                compare=False)

    def angle(self, x: np.ndarray) -> np.ndarray:
        """Continuous tangent angle (rad) at arc lengths ``x`` (any shape), theta(0) = 0."""
        if self.theta_fn is not None:
            return self.theta_fn(x)
        return _kappa_spline(self.s, self.kappa).antiderivative()(x)


def chords(s: np.ndarray, u: np.ndarray, v: np.ndarray) -> Chords:
    """Chord angles and lengths of a planar centerline.

    Parameters
    ----------
    s : ndarray of shape (n,)
        Strictly increasing arc length, ``s[0] = 0``.
    u, v : ndarray of shape (n,)
        In-plane coordinates (u along the clamp tangent), relative to the clamp.

    Raises
    ------
    ValueError
        If two consecutive points coincide, or a chord turns by more than pi/2
        from the previous one (the centerline is sampled too coarsely, or the
        points are noisier than the station spacing).
    """
    du, dv = np.diff(u), np.diff(v)
    length = np.hypot(du, dv)
    if np.any(length == 0):
        j = int(np.flatnonzero(length == 0)[0])
        raise ValueError(f"points {j} and {j + 1} coincide: chords must have length > 0")
    ang = np.unwrap(np.arctan2(dv, du))
    ang -= 2 * np.pi * np.round(ang[0] / (2 * np.pi))
    turn = np.abs(np.diff(ang))
    if np.any(turn > np.pi / 2):
        j = int(np.flatnonzero(turn > np.pi / 2)[0])
        h = float(np.median(np.diff(s)))
        raise ValueError(
            f"the centerline turns by {math.degrees(turn[j]):.0f} degrees (more than 90) "
            f"between stations {j} and {j + 2}. If the points are noisy, noise comparable to "
            f"or larger than the station spacing (h = {h:.3g}) causes this: lower the noise "
            "(e.g. average repeated measurements), or use fewer, wider-spaced stations; a "
            "smoothing curvature method cannot help, as the chords are formed first. "
            "Otherwise the centerline is sampled too coarsely for its bending: sample it more "
            "densely")
    return Chords(s=s, h=np.diff(s), angle=ang, length=length)


# ----------------------------------------------------------------------------- helpers


def _cached(key: tuple, build: Callable[[], Any]) -> Any:
    if key in _CACHE:
        _CACHE.move_to_end(key)
        return _CACHE[key]
    value = build()
    _CACHE[key] = value
    if len(_CACHE) > _CACHE_SIZE:
        _CACHE.popitem(last=False)
    return value


def _kappa_spline(s: np.ndarray, kappa: np.ndarray) -> CubicSpline:
    return CubicSpline(s, kappa, bc_type="not-a-knot")


def theta_from_kappa(s: np.ndarray, kappa: np.ndarray) -> np.ndarray:
    """Clamp-consistent tangent angle ``int_0^s kappa`` (rad) at the stations, shape (n,).

    kappa is interpolated by a not-a-knot cubic spline through the samples.
    """
    return _kappa_spline(s, kappa).antiderivative()(s)


def _gauss_points(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre points (n-1, g) and weights (g,) (summing to 1) on each interval."""
    x, w = _GAUSS
    h = np.diff(s)
    pts = s[:-1, None] + 0.5 * h[:, None] * (x[None, :] + 1.0)
    return pts, 0.5 * w


def _chord_defect(s: np.ndarray, theta_fn: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
    """Chord angle minus mean tangent angle on each interval (rad), shape (n-1,)."""
    pts, w = _gauss_points(s)
    th = theta_fn(pts)
    mean = th @ w
    dev = th - mean[:, None]
    return np.arctan2(np.sin(dev) @ w, np.cos(dev) @ w)


def _local_poly(s: np.ndarray, y: np.ndarray, window: int, degree: int, deriv: int,
                clamp_slope: bool, edge_extra: bool = False) -> np.ndarray:
    """Derivative ``deriv`` at each station of local least-squares polynomials.

    Windows of ``window`` consecutive stations, centred where possible and shifted
    inward at the ends. With ``clamp_slope`` the windows containing station 0 also
    impose ``y'(s_0) = 0`` (an extra equation, degree raised by one). With
    ``edge_extra`` the other shifted windows take one more station and degree
    (so that one-sided interpolation stencils keep the order of central ones).
    The linear map ``y -> derivative`` (n, n) is cached per station grid.
    """
    key = ("poly", s.tobytes(), window, degree, deriv, clamp_slope, edge_extra)
    op = _cached(key, lambda: _local_poly_operator(s, window, degree, deriv, clamp_slope,
                                                   edge_extra))
    return op @ y


def _local_poly_operator(s: np.ndarray, window: int, degree: int, deriv: int,
                         clamp_slope: bool, edge_extra: bool) -> np.ndarray:
    n = s.size
    half = window // 2
    centre = np.arange(n) - half
    start = np.clip(centre, 0, n - window)
    clamp = (start == 0) & clamp_slope
    extra = (start != centre) & ~clamp & edge_extra & (window < n)
    start = np.where(extra & (centre > 0), start - 1, start)
    scale = float(np.mean(np.diff(s))) * max(half, 1)
    op = np.zeros((n, n))
    for has_clamp, has_extra in ((False, False), (True, False), (False, True)):
        rows = np.flatnonzero((clamp == has_clamp) & (extra == has_extra))
        if rows.size == 0:
            continue
        deg = degree + int(has_clamp or has_extra)
        win = window + int(has_extra)
        idx = start[rows, None] + np.arange(win)[None, :]
        t = (s[idx] - s[rows, None]) / scale  # (r, win)
        p = np.arange(deg + 1)
        vand = t[..., None] ** p  # (r, win, deg+1)
        if has_clamp:  # y'(s_0) = 0 as a heavily weighted extra equation (rhs 0)
            t0 = (s[0] - s[rows]) / scale
            drow = p * t0[:, None] ** np.maximum(p - 1, 0)
            vand = np.concatenate([vand, 1e3 * math.sqrt(win) * drow[:, None, :]], axis=1)
        pinv = np.linalg.pinv(vand)[:, deriv, :win]  # (r, win): weights of the data
        op[rows[:, None], idx] = math.factorial(deriv) * pinv / scale**deriv
    return op


def _check_int(value: Any, name: str, low: int, high: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    if value < low or (high is not None and value > high):
        rng = f">= {low}" if high is None else f"in [{low}, {high}]"
        raise ValueError(f"{name} must be {rng}, got {value}")
    return int(value)


def _check_positive(value: Any, name: str, allow_none: bool = True) -> float | None:
    if value is None and allow_none:
        return None
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}") from None
    if not (math.isfinite(x) and x > 0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return x


# ----------------------------------------------------------------------------- local methods


def finite_difference(ch: Chords, *, order: int = 4) -> CurvatureFit:
    """Curvature by finite differences of Theta (interpolating local polynomials).

    Parameters
    ----------
    ch : Chords
    order : int, 2 <= order <= 8
        Polynomial degree (window ``order + 1`` stations); the error on smooth
        clean data is ``O(h^(order-1))`` at the ends and ``O(h^order)`` inside
        (even order), the noise amplification grows with the order.
    """
    order = _check_int(order, "order", 2, 8)
    if ch.s.size < order + 1:
        raise ValueError(f"order={order} needs at least {order + 1} stations, got {ch.s.size}")
    big = ch.cumulative()
    kap = _local_poly(ch.s, big, order + 1, order, 2, True, edge_extra=True)
    th = _local_poly(ch.s, big, order + 1, order, 1, True, edge_extra=True)
    th[0] = 0.0
    return CurvatureFit(ch.s, kap, th, "fd", info={"order": order})


def savitzky_golay(ch: Chords, *, window: int | None = None, order: int | None = None
                   ) -> CurvatureFit:
    """Curvature by Savitzky-Golay smoothing differentiation of Theta.

    Parameters
    ----------
    ch : Chords
    window : int, odd, order + 2 <= window <= n, or None
        Number of stations in each local fit (larger: smoother, more bias);
        None: 9, or the largest odd number <= n.
    order : int, 2 <= order <= 8, or None
        Degree of the local polynomial (higher: less bias, more noise); None:
        ``min(4, window - 2)``.
    """
    n = ch.s.size
    if window is None:
        window = min(9, n if n % 2 else n - 1)
    if order is None:
        order = min(4, int(window) - 2) if isinstance(window, int | np.integer) else 4
    order = _check_int(order, "order", 2, 8)
    window = _check_int(window, "window", order + 2, ch.s.size)
    if window % 2 == 0:
        raise ValueError(f"window must be odd, got {window}")
    big = ch.cumulative()
    kap = _local_poly(ch.s, big, window, order, 2, True)
    th = _local_poly(ch.s, big, window, order, 1, True)
    th[0] = 0.0
    return CurvatureFit(ch.s, kap, th, "savgol", info={"window": window, "order": order})


# ----------------------------------------------------------------------------- regularized


class _Penalized:
    """min ||A x - d||^2 + lam ||P x||^2 via a Demmler-Reinsch basis (one O(p^3) setup).

    With ``G = A^T A + P^T P = C C^T`` and ``C^-1 P^T P C^-T = U diag(e) U^T`` the
    coefficients ``x = C^-T U c`` decouple: ``c_j = z_j / (a_j + lam b_j)``,
    ``z = (A C^-T U)^T d``, ``a = 1 - e``, ``b = e``.
    """

    def __init__(self, a_mat: np.ndarray, p_mat: np.ndarray) -> None:
        scale = np.trace(a_mat.T @ a_mat) / np.trace(p_mat.T @ p_mat)
        p_mat = p_mat * math.sqrt(scale)
        g = a_mat.T @ a_mat + p_mat.T @ p_mat
        c = cholesky(g, lower=True)
        ci, info = dtrtri(c, lower=1)
        if info != 0:
            raise np.linalg.LinAlgError(f"triangular inverse failed (LAPACK info {info})")
        pc = p_mat @ ci.T
        _, u = eigh(pc.T @ pc)
        self.t = ci.T @ u  # coefficients per unit c
        self.w = a_mat @ self.t  # orthogonal columns
        self.a = np.sum(self.w**2, axis=0)
        self.b = np.sum((p_mat @ self.t) ** 2, axis=0)
        self.m = a_mat.shape[0]
        good = self.a > 1e-12 * self.a.max()
        self.good = good
        self.q = self.w[:, good] / np.sqrt(self.a[good])  # orthonormal basis of the fit space

    def project(self, d: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        z = self.w.T @ d
        zh = np.zeros_like(z)
        zh[self.good] = z[self.good] / np.sqrt(self.a[self.good])
        perp = d - self.q @ (self.q.T @ d)
        return z, zh, float(perp @ perp)

    def curves(self, zh: np.ndarray, perp: float, lam: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """RSS, roughness, tr(H) and tr(H^2) for each lam (arrays)."""
        lam = np.atleast_1d(lam)[:, None]
        a, b = self.a[None, :], self.b[None, :]
        den = a + lam * b
        rss = perp + np.sum((zh * lam * b / den) ** 2, axis=1)
        c = zh * np.sqrt(a) / den
        rough = np.sum(b * c**2, axis=1)
        h = a / den
        return rss, rough, np.sum(h, axis=1), np.sum(h**2, axis=1)

    def gcv(self, zh: np.ndarray, perp: float, lam: np.ndarray, gamma: float) -> np.ndarray:
        """Robust GCV score (Lukas): GCV * (gamma + (1 - gamma) tr(H^2) / m); gamma=1: GCV."""
        rss, _, tr, tr2 = self.curves(zh, perp, lam)
        m = self.m
        return m * rss / np.maximum(m - tr, 1e-12) ** 2 * (gamma + (1 - gamma) * tr2 / m)

    def reml(self, zh: np.ndarray, perp: float, lam: np.ndarray) -> np.ndarray:
        """Minus twice the restricted (marginal) log-likelihood, sigma profiled out.

        Penalized coordinates ``c_j ~ N(0, sigma^2 / (lam b_j))`` make the data
        coordinates ``zh_j`` Gaussian with variance ``sigma^2 (a_j + lam b_j) / (lam b_j)``;
        the unpenalized ones (``b_j = 0``, the penalty's null space) are fixed effects.
        """
        lam = np.atleast_1d(lam)[:, None]
        pen = self.b > 1e-12 * self.b.max()
        a, b, z2 = self.a[pen][None, :], self.b[pen][None, :], zh[pen][None, :] ** 2
        ratio = lam * b / (a + lam * b)  # 1 / variance factor
        dof = self.m - int(np.count_nonzero(~pen))
        quad = perp + np.sum(z2 * ratio, axis=1)
        return -np.sum(np.log(ratio), axis=1) + dof * np.log(np.maximum(quad / dof, 1e-300))

    def solve(self, z: np.ndarray, lam: float) -> np.ndarray:
        return self.t @ (z / (self.a + lam * self.b))

    def choose(self, d: np.ndarray, rule: str, noise: float | None, tau: float,
               gamma: float) -> tuple[float, dict[str, float]]:
        _, zh, perp = self.project(d)
        m = self.m
        lo, hi = np.log10(_LAM_RANGE[0]), np.log10(_LAM_RANGE[1])
        grid = np.linspace(lo, hi, 89)
        rss, rough, tr, _ = self.curves(zh, perp, 10.0**grid)
        if rule == "gcv":
            score = self.gcv(zh, perp, 10.0**grid, gamma)
            k = int(np.argmin(score))
            a, b = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]

            def f(x: float) -> float:
                return float(self.gcv(zh, perp, np.array([10.0**x]), gamma)[0])

            best = minimize_scalar(f, bounds=(a, b), method="bounded",
                                   options={"xatol": 1e-3}).x if b > a else grid[k]
            lam = 10.0 ** float(best)
        elif rule == "reml":
            score = self.reml(zh, perp, 10.0**grid)
            k = int(np.argmin(score))
            a, b = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]

            def f2(x: float) -> float:
                return float(self.reml(zh, perp, np.array([10.0**x]))[0])

            best = minimize_scalar(f2, bounds=(a, b), method="bounded",
                                   options={"xatol": 1e-3}).x if b > a else grid[k]
            lam = 10.0 ** float(best)
        elif rule == "lcurve":
            x = np.log(np.maximum(rss, 1e-300))
            y = np.log(np.maximum(rough, 1e-300))
            dx, dy = np.gradient(x, grid), np.gradient(y, grid)
            ddx, ddy = np.gradient(dx, grid), np.gradient(dy, grid)
            curv = (dx * ddy - ddx * dy) / np.maximum((dx**2 + dy**2) ** 1.5, 1e-300)
            inner = slice(2, grid.size - 2)
            k = int(np.argmax(curv[inner])) + 2
            lam = 10.0 ** grid[k]
        elif rule == "discrepancy":
            if noise is None:
                raise ValueError("rule='discrepancy' needs noise= (point noise std, length "
                                 "units)")
            # lam where the residual's noise estimate RSS / (m - dof) equals tau * noise
            excess = rss - tau**2 * noise**2 * (m - tr)
            if excess[0] >= 0:
                lam = 10.0**lo
                log.info("discrepancy: even the smallest lam misfits more than tau * noise")
            elif excess[-1] <= 0:
                lam = 10.0**hi
            else:
                def g(x: float) -> float:
                    r, _, t, _ = self.curves(zh, perp, np.array([10.0**x]))
                    return float(r[0] - tau**2 * noise**2 * (m - t[0]))

                k = int(np.flatnonzero(excess >= 0)[0])
                lam = 10.0 ** brentq(g, grid[k - 1], grid[k], xtol=1e-4)
        else:
            raise ValueError(f"rule must be 'reml', 'gcv', 'lcurve' or 'discrepancy', got "
                             f"{rule!r}")
        r, _, t, _ = self.curves(zh, perp, np.array([lam]))
        return lam, {"residual_rms": math.sqrt(r[0] / m), "dof": float(t[0]),
                     "noise_estimate": math.sqrt(r[0] / max(m - t[0], 1e-12))}


def _regularized(ch: Chords, setup: tuple[_Penalized, Any], lam: float | None,
                 rule: str | None, noise: float | None, tau: float, gamma: float
                 ) -> tuple[np.ndarray, float, str, dict[str, Any]]:
    """Coefficients for the data Theta_1..Theta_{n-1}, with lam given or chosen."""
    if not (isinstance(gamma, int | float) and 0 < gamma <= 1):
        raise ValueError(f"gamma must be a number in (0, 1], got {gamma!r}")
    solver = setup[0]
    d = ch.cumulative()[1:]
    if lam is not None:
        lam_v = float(_check_positive(lam, "lam"))  # type: ignore[arg-type]
        _, zh, perp = solver.project(d)
        r, _, t, _ = solver.curves(zh, perp, np.array([lam_v]))
        info: dict[str, Any] = {"residual_rms": math.sqrt(r[0] / solver.m), "dof": float(t[0])}
        used = "given"
    else:
        used = rule or "reml"
        lam_v, info = solver.choose(d, used, noise, tau, gamma)
    return solver.solve(solver.w.T @ d, lam_v), lam_v, used, info


def _tikhonov_setup(s: np.ndarray, penalty: int, degree: int) -> tuple[_Penalized, Any]:
    n = s.size
    nodes = np.delete(np.arange(n), n - 2)  # one node fewer: n-1 unknowns for n-1 data
    sn = s[nodes]
    sp = make_interp_spline(sn, np.eye(n - 1), k=degree)  # not-a-knot type end conditions
    big = sp.antiderivative(2)(s)[1:]  # (n-1, n-1): Theta at stations 1..n-1
    # divided differences of order `penalty` on the nodes, weighted by sqrt of their span
    dmat = np.eye(n - 1)
    for k in range(1, penalty + 1):
        span = sn[k:] - sn[:-k]
        dmat = (dmat[1:] - dmat[:-1]) * (k / span)[:, None]
    span = sn[penalty:] - sn[:-penalty]
    pmat = dmat * np.sqrt(span / penalty)[:, None]
    th = sp.antiderivative(1)
    ops = (sp(s), th(s), th)  # kappa and theta at the stations per unit node, theta basis
    return _Penalized(big, pmat), ops


def tikhonov(ch: Chords, *, lam: float | None = None, rule: str | None = None,
             noise: float | None = None, penalty: int = 3, degree: int | None = None,
             tau: float = 1.0, gamma: float = 1.0) -> CurvatureFit:
    """Tikhonov-regularized double differentiation of Theta; lam chosen from the data.

    Parameters
    ----------
    ch : Chords
    lam : float > 0 or None
        Relative regularization; None: chosen by ``rule``.
    rule : {"reml", "gcv", "lcurve", "discrepancy"} or None
        How lam is chosen when not given; None: ``"reml"``. ``"discrepancy"``
        needs ``noise``.
    noise : float > 0 or None
        Standard deviation of the point noise per coordinate (length units), for
        the discrepancy rule.
    penalty : int, 1 <= penalty <= 4
        Order of the divided difference of kappa that is penalized.
    degree : {1, 3, 5, 7} or None
        Degree of the curvature spline (needs ``degree + 2`` stations); None: 5,
        or 3 with fewer than 7 stations.
    tau : float > 0
        Discrepancy factor: ``sqrt(RSS / (m - dof))`` is set to ``tau * noise``.
    gamma : float in (0, 1]
        Robust-GCV factor for ``rule="gcv"`` (1: plain GCV).
    """
    penalty = _check_int(penalty, "penalty", 1, min(4, ch.s.size - 2))
    if degree is None:
        degree = 5 if ch.s.size >= 7 else 3
    degree = _check_int(degree, "degree", 1, 7)
    if degree % 2 == 0:
        raise ValueError(f"degree must be odd (1, 3, 5 or 7), got {degree}")
    if ch.s.size < degree + 2:
        raise ValueError(f"degree={degree} needs at least {degree + 2} stations, got "
                         f"{ch.s.size}")
    noise = _check_positive(noise, "noise")
    tau = float(_check_positive(tau, "tau", allow_none=False))  # type: ignore[arg-type]
    setup = _cached(("tik", ch.s.tobytes(), penalty, degree),
                    lambda: _tikhonov_setup(ch.s, penalty, degree))
    coef, lam_v, used, info = _regularized(ch, setup, lam, rule, noise, tau, gamma)
    kap, theta, th = setup[1][0] @ coef, setup[1][1] @ coef, setup[1][2]
    info.update(penalty=penalty, degree=degree)
    return CurvatureFit(ch.s, kap, theta, "tikhonov", lam_v, used, info,
                        BSpline(th.t, th.c @ coef, th.k))


def _spline_setup(s: np.ndarray, degree: int, penalty: int) -> tuple[_Penalized, Any]:
    # knots at the stations but the (degree - 1) / 2 next to each end (not-a-knot), so
    # that the spline has as many free coefficients as there are data (n - 1)
    drop = (degree - 1) // 2
    inner = s[1 + drop: s.size - 1 - drop]
    if (degree - 1) % 2:  # even degree: one more knot off the free end
        inner = inner[:-1]
    knots = np.concatenate([np.full(degree + 1, s[0]), inner, np.full(degree + 1, s[-1])])
    nb = knots.size - degree - 1
    basis = BSpline(knots, np.eye(nb)[:, 1:], degree)  # theta(0) = 0: drop B_0
    big = basis.antiderivative()(s)
    big = big[1:] - big[0]
    # roughness: Gauss-Legendre on each station interval, exact for the polynomial degree
    g = max(degree - penalty + 1, 1)
    x, w = np.polynomial.legendre.leggauss(g)
    h = np.diff(s)
    pts = (s[:-1, None] + 0.5 * h[:, None] * (x[None, :] + 1.0)).ravel()
    wts = (0.5 * h[:, None] * w[None, :]).ravel()
    pmat = basis.derivative(penalty)(pts) * np.sqrt(wts)[:, None]
    ops = (basis(s), basis.derivative()(s), basis)
    return _Penalized(big, pmat), ops


def smoothing_spline(ch: Chords, *, smoothing: float | None = None, rule: str | None = None,
                     noise: float | None = None, degree: int | None = None,
                     penalty: int | None = None, tau: float = 1.0, gamma: float = 1.0
                     ) -> CurvatureFit:
    """Penalized smoothing spline of the tangent angle, fitted as interval means.

    Parameters
    ----------
    ch : Chords
    smoothing : float > 0 or None
        Relative smoothing parameter; None: chosen by ``rule`` (as for :func:`tikhonov`).
    rule : {"reml", "gcv", "lcurve", "discrepancy"} or None
    noise : float > 0 or None
        Point noise std per coordinate (length units), for the discrepancy rule.
    degree : int, 3 <= degree <= 7, or None
        Spline degree of theta(s) (kappa has degree ``degree - 1``; needs
        ``degree + 2`` stations); None: 5, or 3 with fewer than 7 stations.
    penalty : int, 1 <= penalty < degree, or None
        Derivative of theta whose square integral is the roughness; None:
        ``min(3, degree - 1)``.
    tau : float > 0
        Discrepancy factor.
    gamma : float in (0, 1]
        Robust-GCV factor for ``rule="gcv"``.
    """
    if degree is None:
        degree = 5 if ch.s.size >= 7 else 3
    degree = _check_int(degree, "degree", 3, 7)
    penalty = _check_int(min(3, degree - 1) if penalty is None else penalty, "penalty", 1,
                         degree - 1)
    if ch.s.size < degree + 2:
        raise ValueError(f"degree={degree} needs at least {degree + 2} stations, got "
                         f"{ch.s.size}")
    noise = _check_positive(noise, "noise")
    tau = float(_check_positive(tau, "tau", allow_none=False))  # type: ignore[arg-type]
    setup = _cached(("spl", ch.s.tobytes(), degree, penalty),
                    lambda: _spline_setup(ch.s, degree, penalty))
    coef, lam_v, used, info = _regularized(ch, setup, smoothing, rule, noise, tau, gamma)
    theta, kap, basis = setup[1][0] @ coef, setup[1][1] @ coef, setup[1][2]
    info.update(degree=degree, penalty=penalty)
    return CurvatureFit(ch.s, kap, theta, "spline", lam_v, used, info,
                        BSpline(basis.t, basis.c @ coef, basis.k))


# ----------------------------------------------------------------------------- table


@dataclass(frozen=True)
class Method:
    """One curvature method of the table: how to call it and what it takes.

    Attributes
    ----------
    fn : callable
        ``takes="chords"``: ``fn(chords, **options) -> CurvatureFit`` (the built-in methods on
        ``Theta``; the chord-defect corrections of :func:`estimate` apply). ``takes="theta"``:
        ``fn(s, theta, **options) -> kappa``. ``takes="points"``: ``fn(s, points, **options)
        -> kappa`` with points (n, 2) the in-plane coordinates relative to the clamp.
    takes : {"chords", "theta", "points"}
    noise : bool
        The method takes the point noise as an option (``noise=``), as the regularized
        methods (for the discrepancy rule) and the filters (fixed instead of estimated) do.
    """

    fn: Callable[..., Any]
    takes: str = "chords"
    noise: bool = False


METHODS: Mapping[str, Method] = MappingProxyType({
    "tikhonov": Method(tikhonov, noise=True),  # the default
    "spline": Method(smoothing_spline, noise=True),
    "savgol": Method(savitzky_golay),
    "fd": Method(finite_difference),
    # the paper's filter-based input reconstruction (rodlaw.rod.inverse.filtering)
    "kalman": Method(partial(filtering.curvature_by_filter, method="kalman"), "points", True),
    "gdm": Method(partial(filtering.curvature_by_filter, method="gdm"), "points", True),
})
"""The built-in curvature methods by name (read-only): the names :func:`estimate`,
``invert_shape(method=...)`` and the CLI's ``--method`` accept, besides those added with
:func:`register_method`."""

_PLUGINS: dict[str, Method] = {}
_TAKES = ("theta", "points")


def method_names() -> tuple[str, ...]:
    """Names of every curvature method: the built-in table, then the registered plug-ins."""
    return (*METHODS, *_PLUGINS)


def register_method(name: str, fn: AngleMethod, *, takes: str = "theta") -> None:
    """Register a pluggable curvature method under ``name``.

    Parameters
    ----------
    name : str
        Not one of the built-in names.
    fn : callable
        ``takes="theta"``: ``fn(s, theta, **options) -> kappa`` with ``s`` (n,) the
        arc length and ``theta`` (n,) the tangent angle at the stations
        (:func:`station_angles`). ``takes="points"``: ``fn(s, points, **options) ->
        kappa`` with ``points`` (n, 2) the in-plane coordinates (u, v) relative to
        the clamp (u along the clamp tangent), e.g.
        ``rodlaw.rod.inverse.filtering.curvature_by_filter``. kappa has shape (n,).
    takes : {"theta", "points"}

    After registration ``estimate(..., method=name)`` and
    ``invert_shape(..., method=name)`` use it. A callable passed directly as
    ``method`` is called with theta unless it has an attribute ``takes = "points"``.
    """
    if not isinstance(name, str) or not name:
        raise ValueError(f"name must be a non-empty string, got {name!r}")
    if name in METHODS:
        raise ValueError(f"{name!r} is a built-in method and cannot be replaced")
    if not callable(fn):
        raise ValueError(f"fn must be callable f(s, theta) -> kappa, got {fn!r}")
    if takes not in _TAKES:
        raise ValueError(f"takes must be 'theta' or 'points', got {takes!r}")
    _PLUGINS[name] = Method(fn, takes)


def station_angles(ch: Chords, order: int = 5) -> np.ndarray:
    """Tangent angle at the stations (rad), shape (n,), from the chords.

    ``Theta'`` by a local interpolating polynomial of degree ``order`` (Hermite at
    the clamp), with ``theta[0] = 0``: accurate to ``O(h^order)`` on clean data,
    unlike the mean of the two neighbouring chord angles (``h^2 kappa' / 6``).
    """
    order = _check_int(order, "order", 2, 8)
    th = _local_poly(ch.s, ch.cumulative(), min(order + 1, ch.s.size), order, 1, True)
    th[0] = 0.0
    return th


def _run(ch: Chords, method: str | AngleMethod, options: dict[str, Any],
         uv: np.ndarray | None = None) -> CurvatureFit:
    if callable(method):
        fn, name = method, getattr(method, "__name__", "callable")
        takes = getattr(method, "takes", "theta")
    elif isinstance(method, str) and (method in METHODS or method in _PLUGINS):
        entry, name = METHODS.get(method) or _PLUGINS[method], method
        if entry.takes == "chords":
            return entry.fn(ch, **options)
        fn, takes = entry.fn, entry.takes
    else:
        valid = sorted(method_names())
        raise ValueError(f"method must be one of {valid} or a callable f(s, theta) -> kappa, "
                         f"got {method!r}")
    if takes == "points":
        if uv is None:
            raise ValueError(f"method {name!r} needs the points")
        kap = np.asarray(fn(ch.s, uv, **options), dtype=float)
    else:
        kap = np.asarray(fn(ch.s, station_angles(ch), **options), dtype=float)
    if kap.shape != ch.s.shape or not np.all(np.isfinite(kap)):
        raise ValueError(f"method {name!r} must return {ch.s.size} finite curvatures, got "
                         f"shape {kap.shape}")
    return CurvatureFit(ch.s, kap, theta_from_kappa(ch.s, kap), name)


def estimate(s: np.ndarray, u: np.ndarray, v: np.ndarray, method: str | AngleMethod = "tikhonov",
             *, nonlinear: int = 1, **options: Any) -> CurvatureFit:
    """Curvature of a planar centerline with the clamp (theta = 0) at ``s[0] = 0``.

    Parameters
    ----------
    s : ndarray of shape (n,)
        Arc length, strictly increasing from 0.
    u, v : ndarray of shape (n,)
        In-plane coordinates relative to the clamp (u along the clamp tangent).
    method : str or callable
        A name in :data:`METHODS` or registered with :func:`register_method`, or
        a callable ``f(s, theta, **options) -> kappa`` (or ``f(s, points, ...)`` if
        it has ``takes = "points"``).
    nonlinear : int >= 0
        Chord-defect corrections (each re-runs the method on corrected chord
        angles; built-in methods only). 0 keeps the linear relation
        "chord angle = interval mean of theta" (error ``~ kappa^2 kappa' h^4``).
    **options
        The method's knobs.
    """
    nonlinear = _check_int(nonlinear, "nonlinear", 0, 10)
    ch = chords(s, u, v)
    fit = _run(ch, method, options, np.column_stack([u, v]))
    if not (isinstance(method, str) and method in METHODS and METHODS[method].takes == "chords"):
        return fit
    defect = np.zeros_like(ch.angle)
    for _ in range(nonlinear):
        defect = _chord_defect(ch.s, fit.angle)
        fit = _run(Chords(ch.s, ch.h, ch.angle - defect, ch.length), method, options)
    fit.info["defect_max"] = float(np.abs(defect).max())
    fit.info["nonlinear"] = nonlinear
    return fit


# ----------------------------------------------------------------------------- frames


def rotation_log(q: np.ndarray) -> np.ndarray:
    """Rotation vectors of rotation matrices: shape (..., 3, 3) -> (..., 3) (rad).

    Accurate for angles well below pi (the axis of a half-turn is ill-conditioned).
    """
    vec = 0.5 * np.stack([q[..., 2, 1] - q[..., 1, 2], q[..., 0, 2] - q[..., 2, 0],
                          q[..., 1, 0] - q[..., 0, 1]], axis=-1)
    sin = np.linalg.norm(vec, axis=-1)
    cos = 0.5 * (np.trace(q, axis1=-2, axis2=-1) - 1.0)
    ang = np.arctan2(sin, cos)
    small = sin < 1e-12
    factor = np.where(small, 1.0 + ang**2 / 6.0, ang / np.where(small, 1.0, sin))
    return vec * factor[..., None]


def frame_curvature(s: np.ndarray, frames: np.ndarray, *, order: int = 6,
                    magnus: bool = True) -> np.ndarray:
    """Body curvature vector at the stations from section frames.

    Parameters
    ----------
    s : ndarray of shape (n,)
        Arc length, strictly increasing.
    frames : ndarray of shape (n, 3, 3)
        Rotation matrices, columns a1, a2, a3 in global components.
    order : int, 2 <= order <= 8
        Degree of the local polynomials that turn cumulative increments into
        station values.
    magnus : bool
        Remove the Magnus term ``h^3 (kappa x kappa') / 12`` from each increment
        (the error of ``psi / h`` as an interval mean when kappa turns).

    Returns
    -------
    ndarray of shape (n, 3)
        ``(kappa1, kappa2, kappa3)`` (1 / length) on (a1, a2, a3).

    Raises
    ------
    ValueError
        If two consecutive frames differ by more than 90 degrees.
    """
    order = _check_int(order, "order", 2, 8)
    rel = np.einsum("nji,njk->nik", frames[:-1], frames[1:])  # R_j^T R_{j+1}
    psi = rotation_log(rel)
    ang = np.linalg.norm(psi, axis=1)
    if np.any(ang > np.pi / 2):
        j = int(np.flatnonzero(ang > np.pi / 2)[0])
        raise ValueError(f"frames {j} and {j + 1} differ by {math.degrees(ang[j]):.1f} "
                         "degrees (> 90): sample the rod more densely (or, if the frames are "
                         "noisy, lower their noise)")
    win = min(order + 1, s.size)

    def stations(incr: np.ndarray) -> np.ndarray:
        cum = np.concatenate([np.zeros((1, 3)), np.cumsum(incr, axis=0)])
        return np.stack([_local_poly(s, cum[:, k], win, order, 1, False) for k in range(3)],
                        axis=1)

    kap = stations(psi)
    if magnus:
        h = np.diff(s)
        mid = 0.5 * (kap[:-1] + kap[1:])
        dk = np.diff(kap, axis=0) / h[:, None]
        kap = stations(psi - h[:, None] ** 3 / 12.0 * np.cross(mid, dk))
    return kap
