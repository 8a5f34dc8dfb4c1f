"""The inverse rod problem: curvature and bending moment samples from a measured shape.

Given a measured centerline (and optionally the section frames) of a cantilever
clamped at ``points[0]`` with tangent +x, and the *dead* tip wrench (global
components of the force F and of the moment M about the tip centroid),
:func:`invert_shape` returns samples ``(kappa_i, q_i)`` of the constitutive law
of each deformation mode that the data determine.

Planar shapes (no frames needed)
    The bending plane contains the x axis; it is taken from the loads (the
    transverse force, or the moment's normal) or, without transverse loads, from
    the points. ``alpha`` is its angle about x from the x-y plane: the plane is
    spanned by +x and ``e = (0, cos alpha, sin alpha)``, the bending axis is
    ``n = x cross e = (0, -sin alpha, cos alpha)``. The tangent angle theta is
    measured about n from +x, so in the x-y plane (alpha = 0) ``kappa2 =
    dtheta/ds`` and the moment is ``q_z``; in the x-z plane (alpha = pi/2) the
    rod bends about a1 = +y with ``kappa1 = -dtheta/ds`` (negative for a +z tip
    force) and ``q1 = q . a1 = q_y``. In general the body components are
    ``kappa = theta' (-sin alpha, cos alpha, 0)`` and likewise for the moment.
    Points that leave the plane by more than ``plane_tol`` need frames.
Section frames
    With ``frames`` (n, 3, 3) (columns a1, a2, a3) the body curvature comes from
    the relative rotations between stations (:func:`~rodlaw.rod.inverse.curvature.frame_curvature`)
    and the body moment is ``R^T q``: all three modes are returned.

Moment, two routes
    ``"arm"`` (default): for tip-only loading equilibrium gives exactly
    ``q(s) = M + (r(L) - r(s)) x F`` from the measured points, no differentiation.
    ``"state"`` (planar only): the paper's route. With ``s' = L - s`` the planar
    state equations ``dq/ds' = f1, df1/ds' = u f3, df3/ds' = -u f1`` are
    integrated from the tip with ``u`` the reconstructed curvature, the tip
    values being the loads rotated into the tip frame at the reconstructed tip
    angle ``theta(L) = int_0^L u`` (the clamp fixes theta(0) = 0). The force
    subsystem is a rotation by the accumulated angle and is solved in closed
    form; q is then a quadrature (5-point Gauss-Legendre per interval) of the
    in-plane shear f1. (In the x-y plane f1 = f . a1, q = q2 as in the paper; in
    another plane they are the in-plane shear and the moment about n.)
    On clean data the two agree to the accuracy of theta.

Arc length
    ``s`` given (e.g. a lattice's stations ``i * spacing``) is used as is. If
    None, the cumulative chord length is used: an arc of curvature kappa
    shortens each chord by the relative ``(kappa h)^2 / 24``, so the total
    length is short by ``sum kappa^2 h^3 / 24`` and the curvature comes out too
    large by about that relative amount (4e-4 for kappa h = 0.1) and shifted.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._checks import vector3
from . import curvature as cv

__all__ = ["InverseResult", "LawSamples", "invert_shape"]

log = logging.getLogger(__name__)

_MIN_STATIONS = 5

_LOAD_RTOL = 1e-8
_SNAP = 1e-9


@dataclass(frozen=True)
class LawSamples:
    """Samples of one constitutive law ``moment = Q(kappa)`` along the rod.

    Attributes
    ----------
    s : ndarray of shape (n,)
        Arc length of the stations (length units).
    kappa : ndarray of shape (n,)
        Curvature (or twist) about the mode's axis (1 / length).
    moment : ndarray of shape (n,)
        Moment about the same axis (force x length).
    weight : ndarray of shape (n,)
        Trapezoidal quadrature weights of the stations along s (length units,
        summing to L): a weighted fit ``sum w_i (Q(kappa_i) - q_i)^2`` is then
        the integral of the squared misfit along the rod, independent of how the
        stations are spaced.
    """

    s: np.ndarray
    kappa: np.ndarray
    moment: np.ndarray
    weight: np.ndarray

    def __post_init__(self) -> None:
        n = np.shape(self.s)
        for name in ("s", "kappa", "moment", "weight"):
            arr = getattr(self, name)
            if np.ndim(arr) != 1 or np.shape(arr) != n:
                raise ValueError(f"{name} must be a 1-D array of the same length as s {n}, "
                                 f"got shape {np.shape(arr)}")
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"{name} must be finite")


@dataclass(frozen=True)
class InverseResult:
    """What :func:`invert_shape` recovered.

    Attributes
    ----------
    planar : LawSamples or None
        The law samples of the bending plane (curvature dtheta/ds and moment
        about the bending axis n); None for a non-planar (3-D) shape.
    axes : dict of str to LawSamples
        ``"bend1"`` (about a1), ``"bend2"`` (about a2), ``"twist"`` (about a3), for
        the modes the data determine: the bending axes the plane involves for a
        planar shape without frames, all three with frames.
    method : str
        Curvature method used (``"frames"`` when frames were given).
    model : str
        ``"planar"`` (centerline only) or ``"frames"``.
    s : ndarray of shape (n,)
        Arc length used (length units).
    s_source : str
        ``"given"`` or ``"chord"`` (cumulative chord length).
    plane_angle : float or None
        alpha (rad) in (-pi/2, pi/2]: 0 for the x-y plane, pi/2 for the x-z plane.
    plane_normal : ndarray of shape (3,) or None
        Bending axis n (global components).
    theta : ndarray of shape (n,) or None
        Tangent angle about n (rad), theta[0] = 0 (planar shapes).
    kappa : ndarray of shape (n,) or None
        Curvature about n, dtheta/ds (1 / length) (planar shapes).
    curvature : ndarray of shape (n, 3)
        Body curvature (kappa1, kappa2, kappa3) (1 / length).
    moment : ndarray of shape (n, 3)
        Body moment (q1, q2, q3) (force x length).
    moment_route : str
        ``"arm"`` or ``"state"``.
    fit : CurvatureFit or None
        The planar curvature estimate with its diagnostics (lam, rule, ...).
    """

    planar: LawSamples | None
    axes: dict[str, LawSamples]
    method: str
    model: str
    s: np.ndarray
    s_source: str
    plane_angle: float | None
    plane_normal: np.ndarray | None
    theta: np.ndarray | None
    kappa: np.ndarray | None
    curvature: np.ndarray
    moment: np.ndarray
    moment_route: str
    fit: cv.CurvatureFit | None = field(default=None, repr=False)


# ----------------------------------------------------------------------------- validation


def _check_points(points: Any) -> np.ndarray:
    try:
        p = np.asarray(points, dtype=float)
    except (TypeError, ValueError):
        raise ValueError("points must be an array of shape (n, 3) (or (n, 2)) of numbers"
                         ) from None
    if p.ndim != 2 or p.shape[1] not in (2, 3):
        raise ValueError(f"points must have shape (n, 3) or (n, 2), got {p.shape}")
    if p.shape[0] < _MIN_STATIONS:
        raise ValueError(f"points must have at least {_MIN_STATIONS} stations, got "
                         f"{p.shape[0]}")
    if not np.all(np.isfinite(p)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(p), axis=1))[0])
        raise ValueError(f"points must be finite (NaN or inf at station {bad})")
    if p.shape[1] == 2:
        p = np.column_stack([p, np.zeros(p.shape[0])])
    return p


def _check_s(s: Any, n: int) -> np.ndarray:
    try:
        arr = np.asarray(s, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"s must be an array of {n} numbers") from None
    if arr.shape != (n,):
        raise ValueError(f"s must have shape ({n},) like points, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError("s must be finite")
    d = np.diff(arr)
    if np.any(d <= 0):
        j = int(np.flatnonzero(d <= 0)[0])
        raise ValueError(f"s must be strictly increasing (stations in order, none repeated): "
                         f"s[{j}] = {arr[j]!r} >= s[{j + 1}] = {arr[j + 1]!r}")
    if abs(arr[0]) > 1e-12 * (arr[-1] - arr[0]):
        raise ValueError(f"s must start at 0 (the clamp, points[0]), got s[0] = {arr[0]!r}")
    return arr - arr[0]


def _check_frames(frames: Any, n: int) -> np.ndarray:
    try:
        r = np.asarray(frames, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"frames must be an array of shape ({n}, 3, 3)") from None
    if r.shape != (n, 3, 3):
        raise ValueError(f"frames must have shape ({n}, 3, 3) (columns a1, a2, a3), got "
                         f"{r.shape}")
    if not np.all(np.isfinite(r)):
        raise ValueError("frames must be finite")
    err = np.abs(np.einsum("nji,njk->nik", r, r) - np.eye(3)).max(axis=(1, 2))
    if np.any(err > 1e-6) or np.any(np.linalg.det(r) <= 0):
        j = int(np.flatnonzero((err > 1e-6) | (np.linalg.det(r) <= 0))[0])
        raise ValueError(f"frames must be rotation matrices (orthonormal, det +1): frame {j} "
                         f"is off by {err[j]:.2g}")
    return r


def _cos_sin(alpha: float) -> tuple[float, float]:
    """cos and sin, exact for the coordinate planes (alpha = 0, pi/2)."""
    if alpha == 0.0:
        return 1.0, 0.0
    if alpha == math.pi / 2:
        return 0.0, 1.0
    return math.cos(alpha), math.sin(alpha)


def _weights(s: np.ndarray) -> np.ndarray:
    h = np.diff(s)
    w = np.zeros_like(s)
    w[:-1] += 0.5 * h
    w[1:] += 0.5 * h
    return w


# ----------------------------------------------------------------------------- plane


def _plane_angle(p: np.ndarray, force: np.ndarray, moment: np.ndarray,
                 plane_tol: float | None, noise: float | None, *, raising: bool
                 ) -> float | None:
    """Angle alpha of the bending plane about x, or None (raises if ``raising``)."""
    length = float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)))
    scale = float(np.linalg.norm(force)) * length + float(np.linalg.norm(moment))
    tol = _LOAD_RTOL * scale
    hint = ("3-D inversion needs frames= (section frames, shape (n, 3, 3)): the split "
            "between the two bending axes and the twist cannot be read from a centerline")

    def fail(msg: str) -> None:
        if raising:
            raise ValueError(f"{msg}; {hint}")

    ft, myz = force[1:], moment[1:]
    alpha: float | None = None
    if np.linalg.norm(ft) * length > tol:
        alpha = math.atan2(ft[1], ft[0])
    elif np.linalg.norm(myz) > tol:
        alpha = math.atan2(-myz[0], myz[1])
    yz = p[:, 1:] - p[0, 1:]
    if alpha is None:  # no transverse load: the plane of the points (if they bend)
        _, sv, vt = np.linalg.svd(yz, full_matrices=False)
        alpha = math.atan2(vt[0, 1], vt[0, 0]) if sv[0] > 1e-12 * length else 0.0
    alpha = (alpha + math.pi / 2) % math.pi - math.pi / 2  # into [-pi/2, pi/2)
    if alpha == -math.pi / 2:
        alpha = math.pi / 2
    for snap in (0.0, math.pi / 2):
        if abs(alpha - snap) < _SNAP:
            alpha = snap
    ca, sa = _cos_sin(alpha)
    e = np.array([0.0, ca, sa])
    nrm = np.array([0.0, -sa, ca])
    off = abs(force @ nrm) * length + abs(moment[0]) + abs(moment @ e)
    if off > tol:
        fail(f"the loads are not planar (force {force.tolist()}, moment {moment.tolist()}: "
             f"no plane through x contains the force and is normal to the moment)")
        return None
    out = yz @ nrm[1:]
    rms = float(np.sqrt(np.mean(out**2)))
    transverse = float(np.abs(yz @ e[1:]).max())
    limit = plane_tol if plane_tol is not None else max(
        0.01 * transverse, 4.0 * (noise or 0.0), 1e-9 * length)
    if rms > limit:
        fail(f"the points leave the bending plane (alpha = {alpha:.6g} rad) by {rms:.3g} RMS "
             f"(> plane_tol = {limit:.3g})")
        return None
    return alpha


# ----------------------------------------------------------------------------- moments


def _moment_arm(p: np.ndarray, force: np.ndarray, moment: np.ndarray) -> np.ndarray:
    """Global moment ``M + (r(L) - r(s)) x F`` at the stations, shape (n, 3)."""
    return moment[None, :] + np.cross(p[-1][None, :] - p, force[None, :])


def _moment_state(fit: cv.CurvatureFit, f_u: float, f_v: float, m_n: float) -> np.ndarray:
    """Planar moment about n by integrating the state equations from the tip, shape (n,)."""
    s = fit.s
    theta_tip = float(fit.angle(np.array([s[-1]]))[0])
    c, sn = math.cos(theta_tip), math.sin(theta_tip)
    f1_tip, f3_tip = -sn * f_u + c * f_v, c * f_u + sn * f_v  # tip loads in the tip frame
    x, w = cv._GAUSS
    h = np.diff(s)
    pts = s[:-1, None] + 0.5 * h[:, None] * (x[None, :] + 1.0)
    turn = theta_tip - fit.angle(pts)  # int_{s}^{L} u: the rotation of (f1, f3) from the tip
    f1 = f1_tip * np.cos(turn) + f3_tip * np.sin(turn)
    seg = (f1 @ (0.5 * w)) * h  # int f1 ds' over each interval
    return m_n + np.concatenate([np.cumsum(seg[::-1])[::-1], [0.0]])


# ----------------------------------------------------------------------------- front door


def invert_shape(points: Any, force: Any = (0, 0, 0), moment: Any = (0, 0, 0),
                 frames: Any = None, s: Any = None,
                 method: str | Callable[..., Any] = "tikhonov", *, moment_route: str = "arm",
                 noise: float | None = None, plane_tol: float | None = None,
                 nonlinear: int = 1, **options: Any) -> InverseResult:
    """Curvature and bending-moment samples from a measured shape and its tip loads.

    Parameters
    ----------
    points : array_like of shape (n, 3) or (n, 2), n >= 5
        Measured centerline, station 0 at the clamp (tangent +x there).
    force, moment : array_like of shape (3,)
        Dead tip wrench, global components (force; moment about the tip centroid).
    frames : array_like of shape (n, 3, 3) or None
        Section frames (columns a1, a2, a3, global components). Needed for
        non-planar shapes; when given, all three modes are returned.
    s : array_like of shape (n,) or None
        Arc length of the stations, strictly increasing from 0; None: the
        cumulative chord length (see the module notes for its error).
    method : str or callable
        Planar curvature method: ``"tikhonov"`` (default: regularized double
        differentiation of the clamp-constrained quintic curvature spline, lam
        by REML; 1e-9 .. 1e-7 on clean 31-station data, the best or near the
        best median and by far the best worst case on noisy data), ``"spline"``,
        ``"savgol"``, ``"fd"``, a name registered with
        :func:`rodlaw.rod.inverse.curvature.register_method`, or a callable
        ``f(s, theta, **options) -> kappa``. Not used with frames.
    moment_route : {"arm", "state"}
        ``"arm"``: ``M + (r(L) - r(s)) x F``; ``"state"``: the paper's integration
        of the planar state equations from the tip (planar shapes without frames).
    noise : float > 0 or None
        Standard deviation of the point noise per coordinate (length units).
        Passed to ``"spline"`` / ``"tikhonov"`` for ``rule="discrepancy"`` (the
        default rule stays REML, which did better in the tests), to ``"kalman"`` /
        ``"gdm"`` as their measurement noise (fixed instead of estimated from the
        data), and used in the default ``plane_tol``.
    plane_tol : float > 0 or None
        Largest RMS distance (length units) of the points from the bending plane
        for a planar shape; default ``max(0.01 * max transverse deflection,
        4 * noise, 1e-9 L)``.
    nonlinear : int >= 0
        Chord-defect corrections of the planar curvature (built-in methods).
    **options
        Knobs of the curvature method (e.g. ``order=``, ``window=``,
        ``smoothing=``, ``lam=``, ``rule=``, ``penalty=``, ``degree=``, ``tau=``).

    Returns
    -------
    InverseResult

    Raises
    ------
    ValueError
        Bad input (fewer than 5 stations, NaN/inf, wrong shapes, s not strictly
        increasing, bad method or knob), or a non-planar shape/load without frames.
    """
    p = _check_points(points)
    n = p.shape[0]
    f = vector3(force, "force")
    m = vector3(moment, "moment")
    if moment_route not in ("arm", "state"):
        raise ValueError(f"moment_route must be 'arm' or 'state', got {moment_route!r}")
    noise = cv._check_positive(noise, "noise")
    plane_tol = cv._check_positive(plane_tol, "plane_tol")
    p = p - p[0]
    chord = np.linalg.norm(np.diff(p, axis=0), axis=1)
    if np.any(chord == 0):
        j = int(np.flatnonzero(chord == 0)[0])
        raise ValueError(f"points {j} and {j + 1} coincide: stations must be distinct")
    if s is None:
        s_arr, s_source = np.concatenate([[0.0], np.cumsum(chord)]), "chord"
    else:
        s_arr, s_source = _check_s(s, n), "given"
    weight = _weights(s_arr)
    if frames is not None:
        r = _check_frames(frames, n)
        if moment_route != "arm":
            raise ValueError("moment_route='state' is implemented for planar shapes without "
                             "frames only; use moment_route='arm' with frames")
        return _invert_frames(p, r, s_arr, s_source, f, m, weight, plane_tol, noise)
    alpha = _plane_angle(p, f, m, plane_tol, noise, raising=True)
    assert alpha is not None
    return _invert_planar(p, s_arr, s_source, f, m, weight, float(alpha), method,
                          moment_route, noise, nonlinear, options)


def _invert_planar(p: np.ndarray, s: np.ndarray, s_source: str, f: np.ndarray, m: np.ndarray,
                   weight: np.ndarray, alpha: float, method: str | Callable[..., Any],
                   moment_route: str, noise: float | None, nonlinear: int,
                   options: dict[str, Any]) -> InverseResult:
    ca, sa = _cos_sin(alpha)
    e = np.array([0.0, ca, sa])
    nrm = np.array([0.0, -sa, ca])
    u, v = p[:, 0], p @ e
    if (noise is not None and isinstance(method, str) and method in cv.METHODS
            and cv.METHODS[method].noise):
        options = {"noise": noise, **options}
    fit = cv.estimate(s, u, v, method, nonlinear=nonlinear, **options)
    if moment_route == "arm":
        q_n = _moment_arm(p, f, m) @ nrm
    else:
        q_n = _moment_state(fit, float(f[0]), float(f @ e), float(m @ nrm))
    n_body = np.array([-sa, ca, 0.0])  # n on (a1, a2, a3): constant for a planar bend
    kap3 = fit.kappa[:, None] * n_body[None, :]
    mom3 = q_n[:, None] * n_body[None, :]
    axes: dict[str, LawSamples] = {}
    for k, name in ((0, "bend1"), (1, "bend2")):
        if abs(n_body[k]) > _SNAP:
            axes[name] = LawSamples(s, kap3[:, k].copy(), mom3[:, k].copy(), weight)
    name = method if isinstance(method, str) else fit.method
    return InverseResult(
        planar=LawSamples(s, fit.kappa, q_n, weight), axes=axes, method=name, model="planar",
        s=s, s_source=s_source, plane_angle=alpha, plane_normal=nrm, theta=fit.theta,
        kappa=fit.kappa, curvature=kap3, moment=mom3, moment_route=moment_route, fit=fit)


def _invert_frames(p: np.ndarray, r: np.ndarray, s: np.ndarray, s_source: str, f: np.ndarray,
                   m: np.ndarray, weight: np.ndarray, plane_tol: float | None,
                   noise: float | None) -> InverseResult:
    kap = cv.frame_curvature(s, r)
    q = np.einsum("nji,nj->ni", r, _moment_arm(p, f, m))  # body components R^T q
    axes = {name: LawSamples(s, kap[:, k].copy(), q[:, k].copy(), weight)
            for k, name in enumerate(("bend1", "bend2", "twist"))}
    alpha = _plane_angle(p, f, m, plane_tol, noise, raising=False)
    planar, nrm, theta, kap_n = None, None, None, None
    if alpha is not None:
        ca, sa = _cos_sin(alpha)
        n_body = np.array([-sa, ca, 0.0])
        nrm = np.array([0.0, -sa, ca])
        kap_n = kap @ n_body
        planar = LawSamples(s, kap_n, q @ n_body, weight)
        a3 = r[:, :, 2]
        theta = np.unwrap(np.arctan2(a3 @ np.array([0.0, ca, sa]), a3[:, 0]))
    return InverseResult(
        planar=planar, axes=axes, method="frames", model="frames", s=s, s_source=s_source,
        plane_angle=alpha, plane_normal=nrm, theta=theta, kappa=kap_n, curvature=kap, moment=q,
        moment_route="arm", fit=None)
