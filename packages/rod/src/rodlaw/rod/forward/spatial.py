"""The 3-D static Kirchhoff rod (cantilever, tip loads), integrated from the free end.

Model
-----
Inextensible, unshearable rod of length ``L`` clamped at the origin with
tangent +x. The body frame ``R(s) = [a1 a2 a3]`` (global components, columns)
is ``a1 = +y, a2 = +z, a3 = +x`` at rest (DESIGN.md), i.e. ``R = Q R0`` with
``Q(s)`` the rotation from rest and ``R0 = [e_y e_z e_x]``. Each principal axis
has its own law, ``m_i = Q_i(kappa_i)`` (bending about a1 and a2, torsion about
a3), with body moment ``m = R^T q``. In the global frame

    r' = a3,   R' = R hat(kappa),   f' = 0,   q' = -a3 x f,   kappa_i = Q_i^{-1}(m_i),

so for tip-only loading ``f(s) = F`` and ``q(s) = M + (r(L) - r(s)) x F``.
With ``Q' = Q hat(omega)``, ``omega = R0 kappa = (kappa3, kappa1, kappa2)``,
``Q`` is carried as a quaternion (its rotation matrix is formed with
``2 / |p|^2`` so it is orthonormal whatever the norm drift; output frames are
built from the normalised quaternion). The equations are integrated in
``t = L - s`` from the free end (as :mod:`rodlaw.rod.forward.planar` does) with an
adaptive, error-controlled explicit Runge-Kutta method of scipy (DOP853 for
smooth laws, RK45 for tabulated ones, see ``method``), with dense output.

Loads
-----
* **Follower** (``follower=True``): the given ``force`` and ``moment`` are the
  loads' components in the tip frame *at rest orientation*, i.e. their body
  components on ``(a1, a2, a3)`` at the tip are ``(F_y, F_z, F_x)`` (and the
  same for ``M``): a follower load's global components at rest equal the given
  vector and they rotate with the tip, ``F_global = Q(L) F`` (the planar
  solver's mapping ``f1 = Fy, f3 = Fx``). One integration with ``Q(L) = I``
  followed by the rigid rotation ``Q(0)^T`` that puts the clamp at rest gives
  the answer, with no iteration.
* **Dead** (default): the global components are fixed. The tip rotation
  ``Q(L)`` (3 unknowns) is found by shooting on ``Q(0) = I``: damped Newton on
  the clamp rotation vector, with the exact Jacobian from variational
  equations integrated alongside (a left perturbation ``delta Q = hat(xi) Q``
  per unknown), inexact (loose integrator tolerance) while far from the
  solution. It starts from the small-load (linear beam) tip rotation when that
  is trusted (moderate rotation, and no strong axial compression when there is
  a tip moment); otherwise, when it fails, or when its result is unstable, the
  load is followed from zero (natural-parameter continuation, secant
  predictor, steps cut when Newton's correction suggests a jump to another
  branch). The residual clamp rotation is reported; failure raises
  :class:`RuntimeError`, and a proportional load path with a limit point
  (snap-through) falls back to Newton from the guess with a
  :class:`~rodlaw.rod.forward.planar.RodWarning`.

For dead loads without a tip moment (conservative loading) the stability of
the returned equilibrium is assessed by the conjugate-point test: the 3 x 3
Jacobian of the frame at ``s`` with respect to the tip rotation must stay
non-singular along the rod. An unstable equilibrium (e.g. a straight column
past buckling, without imperfection) is returned with a RodWarning. A 3-D dead
tip moment is not conservative, so stability is then not assessed (``None``).

Speed
-----
The right-hand side is pure-float Python (small numpy arrays cost more in
call overhead than the arithmetic). Laws are evaluated through scalar
fast paths: exact for :class:`~rodlaw.rod.laws.LinearLaw`; for a monotone
:class:`~rodlaw.rod.laws.TabulatedLaw` the same PCHIP inverse evaluated in
pure Python (checked against ``law.curvature`` when built); for any other law
a cubic Hermite fit of ``curvature`` (slopes ``1 / stiffness``) over the moment
range the loads can produce, accepted only if it reproduces the law to 1e-13
of its range. A law that passes neither check is called directly (slower,
about 10x). The output stations always use the law's own ``curvature``.
"""

from __future__ import annotations

import logging
import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from itertools import pairwise
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from .._checks import RodWarning, check_scales, vector3
from ..fastlaw import PieceInverse, field_inverse, probing, scalar_inverse
from ..fields import is_field_law
from ..laws import Law, check_law
from .planar import check_invertible, curvature_scale, zero_stiffness

__all__ = ["REST_FRAME", "SpatialSolution", "solve_spatial"]

logger = logging.getLogger(__name__)

#: Columns of the rest frame: a1 = +y, a2 = +z, a3 = +x.
REST_FRAME = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])

_Scalar = Callable[[float], float]
_ScalarD = Callable[[float], tuple[float, float]]

_MAX_NEWTON = 40        # Newton iterations at the full load of the continuation
_MAX_STEP = 1.0         # largest Newton update of the tip rotation (rad)
_MIN_DAMPING = 1.0 / 64  # smallest line-search factor before giving up
_DENSE_BELOW = 1e-5     # residual (rad) below which the next iteration carries dense output
_MAX_CONTINUATION = 200  # load steps of the continuation
_RTOL_MIN = 100 * float(np.finfo(float).eps)  # scipy's smallest rtol
_RTOL_LOOSE = 1e-6      # integrator rtol of Newton iterations far from the solution
_SAMPLED_TOL = 1e-13    # accuracy (of the curvature range) of the sampled inverse of a law
_NOISE = 100.0          # residual / rtol accepted when Newton stagnates at full accuracy
_DIRECT_ROTATION = math.pi  # linear tip rotation (rad) up to which Newton starts directly
_DIRECT_COMPRESSION = 1.0  # axial compression (EI / L^2) up to which that holds with a moment
_GUESS_OK = 0.1         # clamp residual (rad) of a small-load guess trusted beyond that
_STEP_ROTATION = 0.25   # largest predicted tip rotation (rad) of a continuation step
_CORRECTOR = 0.2        # largest Newton correction / predicted change of a continuation step
_STEP_TOL = 1e-6        # Newton update (rad) of intermediate continuation steps
_STEP_RTOL = 1e-8       # integrator rtol of intermediate continuation steps
_PATIENT_ITER = 12      # Newton iterations before a try that can fall back gives up
_PATIENT_DAMPING = 1.0 / 8  # smallest line-search factor of such a try
_MIN_LOAD_STEP = 1e-4   # smallest continuation step in the load factor
_METHODS = frozenset({"auto", "DOP853", "RK45", "RK23"})


# ----------------------------------------------------------------------------- the result


@dataclass
class SpatialSolution:
    """A 3-D equilibrium of the cantilever (all arrays over the stations ``s``).

    Attributes
    ----------
    s : ndarray of shape (n,)
        Arc length from the clamp (length units).
    positions : ndarray of shape (n, 3)
        Centerline, global (length units); ``positions[0]`` is the origin when
        ``s[0] == 0``.
    frames : ndarray of shape (n, 3, 3)
        Body frames, columns ``a1, a2, a3`` in global components.
    moment : ndarray of shape (n, 3)
        Body components ``m_i = a_i . q`` of the internal moment (force x length).
    curvature : ndarray of shape (n, 3)
        Body components ``kappa_i = Q_i^{-1}(m_i)`` (1 / length).
    tip_rotation : ndarray of shape (3, 3)
        The body frame at ``s = L`` (columns a1, a2, a3; equal to ``frames[-1]``
        when the last station is ``L``, as with an integer ``stations``). The
        rotation from rest is ``tip_rotation @ REST_FRAME.T``.
    error_estimate : float
        Estimated position error (length units), measured: twice the largest
        position difference from the final integration repeated at 10x tighter
        tolerances (10x looser at scipy's smallest rtol; at least ``rtol * L``),
        plus, for dead loads, the turn along the rod that the clamp rotation's
        error (the residual, and its change between the two integrations) causes
        through the tip rotation's shift, integrated over s.
    iterations : int
        Newton iterations (summed over continuation steps); 0 for follower loads.
    tip_position : ndarray of shape (3,)
        ``r(L)`` (length units).
    tip_force, tip_moment : ndarray of shape (3,)
        The tip loads in global components in the deformed state (equal to the
        inputs for dead loads, rotated with the tip for follower loads).
    clamp_residual : float
        Angle (rad) of the clamp frame's rotation from rest (0 for follower loads).
    stable : bool or None
        Conjugate-point test (dead loads without tip moment); None where not assessed.
    follower : bool
    load_steps : int
        Continuation steps used (1 when Newton converged at the full load).
    nfev : int
        Right-hand-side evaluations over all integrations.
    method : str
        The integrator used.
    """

    s: np.ndarray
    positions: np.ndarray
    frames: np.ndarray
    moment: np.ndarray
    curvature: np.ndarray
    tip_rotation: np.ndarray
    error_estimate: float
    iterations: int
    tip_position: np.ndarray
    tip_force: np.ndarray
    tip_moment: np.ndarray
    clamp_residual: float = 0.0
    stable: bool | None = None
    follower: bool = False
    load_steps: int = 1
    nfev: int = 0
    method: str = ""
    _sampler: Callable[[np.ndarray], dict[str, np.ndarray]] | None = field(
        default=None, repr=False)
    _length: float | None = field(default=None, repr=False)

    def at(self, s: Any) -> dict[str, np.ndarray]:
        """The solution at arbitrary arc lengths (from the dense output).

        Parameters
        ----------
        s : array_like of shape (k,)
            Arc lengths in ``[0, L]`` (length units).

        Returns
        -------
        dict
            ``"s"`` (k,), ``"positions"`` (k, 3), ``"frames"`` (k, 3, 3),
            ``"moment"`` (k, 3) and ``"curvature"`` (k, 3), as the attributes.
        """
        if self._sampler is None:
            raise ValueError("this solution carries no dense output")
        length = float(self.s[-1]) if self._length is None else self._length
        return self._sampler(_stations(np.atleast_1d(np.asarray(s, dtype=float)), length))


# ----------------------------------------------------------------------------- laws, scalar


def _scalar_law(law: Law, half_width: float) -> tuple[_Scalar, _ScalarD, bool]:
    """Pure-float ``kappa(m)``, ``(kappa(m), dkappa/dm)`` and whether the law is smooth.

    ``half_width`` bounds ``|m|`` over every shooting integration (for tip
    loads ``|m| <= |q| <= |M| + L |F|``); see :func:`rodlaw.rod.fastlaw.scalar_inverse`.
    A PCHIP table is not smooth (its kinks mislead DOP853's error estimate).
    """
    with probing():
        k_scale = float(np.max(np.abs(np.asarray(law.curvature(
            np.array([-half_width, half_width])), dtype=float)))) if half_width > 0 else 1.0
    fast = scalar_inverse(law, max(half_width, 1e-12), _SAMPLED_TOL * (k_scale or 1.0))
    return fast.kappa, fast.kappa_d, fast.smooth


# ----------------------------------------------------------------------------- right-hand sides


def _make_rhs(kap: Sequence[_Scalar], force: np.ndarray) -> Callable[[float, Any], list[float]]:
    """d/dt of (p0..p3, q, r), t = L - s, for a constant global force."""
    k1f, k2f, k3f = kap
    fx, fy, fz = (float(v) for v in force)

    def rhs(_t: float, y: Any) -> list[float]:
        w, x, yq, z, qx, qy, qz = y.tolist()[:7]
        s2 = 2.0 / (w * w + x * x + yq * yq + z * z)
        # a3 = Q e_x, a1 = Q e_y, a2 = Q e_z
        a3x, a3y, a3z = 1.0 - s2 * (yq * yq + z * z), s2 * (x * yq + w * z), s2 * (x * z - w * yq)
        a1x, a1y, a1z = s2 * (x * yq - w * z), 1.0 - s2 * (x * x + z * z), s2 * (yq * z + w * x)
        a2x, a2y, a2z = s2 * (x * z + w * yq), s2 * (yq * z - w * x), 1.0 - s2 * (x * x + yq * yq)
        vy = k1f(a1x * qx + a1y * qy + a1z * qz)
        vz = k2f(a2x * qx + a2y * qy + a2z * qz)
        vx = k3f(a3x * qx + a3y * qy + a3z * qz)
        return [0.5 * (x * vx + yq * vy + z * vz), -0.5 * (w * vx + yq * vz - z * vy),
                -0.5 * (w * vy + z * vx - x * vz), -0.5 * (w * vz + x * vy - yq * vx),
                a3y * fz - a3z * fy, a3z * fx - a3x * fz, a3x * fy - a3y * fx,
                -a3x, -a3y, -a3z]

    return rhs


def _make_rhs_var(kap_d: Sequence[_ScalarD], force: np.ndarray
                  ) -> Callable[[float, Any], list[float]]:
    """As :func:`_make_rhs` plus 3 variational pairs (xi, eta) = (delta rotation, delta q)."""
    k1f, k2f, k3f = kap_d
    fx, fy, fz = (float(v) for v in force)

    def rhs(_t: float, y: Any) -> list[float]:
        v = y.tolist()
        w, x, yq, z, qx, qy, qz = v[:7]
        s2 = 2.0 / (w * w + x * x + yq * yq + z * z)
        a3x, a3y, a3z = 1.0 - s2 * (yq * yq + z * z), s2 * (x * yq + w * z), s2 * (x * z - w * yq)
        a1x, a1y, a1z = s2 * (x * yq - w * z), 1.0 - s2 * (x * x + z * z), s2 * (yq * z + w * x)
        a2x, a2y, a2z = s2 * (x * z + w * yq), s2 * (yq * z - w * x), 1.0 - s2 * (x * x + yq * yq)
        vy, c1 = k1f(a1x * qx + a1y * qy + a1z * qz)
        vz, c2 = k2f(a2x * qx + a2y * qy + a2z * qz)
        vx, c3 = k3f(a3x * qx + a3y * qy + a3z * qz)
        out = [0.5 * (x * vx + yq * vy + z * vz), -0.5 * (w * vx + yq * vz - z * vy),
               -0.5 * (w * vy + z * vx - x * vz), -0.5 * (w * vz + x * vy - yq * vx),
               a3y * fz - a3z * fy, a3z * fx - a3x * fz, a3x * fy - a3y * fx,
               -a3x, -a3y, -a3z]
        for j in (10, 16, 22):
            xx, xy, xz, ex, ey, ez = v[j:j + 6]
            # u = delta q + q x xi;  delta kappa_i = c_i a_i . u
            ux = ex + qy * xz - qz * xy
            uy = ey + qz * xx - qx * xz
            uz = ez + qx * xy - qy * xx
            d1 = c1 * (a1x * ux + a1y * uy + a1z * uz)
            d2 = c2 * (a2x * ux + a2y * uy + a2z * uz)
            d3 = c3 * (a3x * ux + a3y * uy + a3z * uz)
            # b = xi x a3;  d eta / dt = b x F
            bx = xy * a3z - xz * a3y
            by = xz * a3x - xx * a3z
            bz = xx * a3y - xy * a3x
            out += [-(d1 * a1x + d2 * a2x + d3 * a3x), -(d1 * a1y + d2 * a2y + d3 * a3y),
                    -(d1 * a1z + d2 * a2z + d3 * a3z),
                    by * fz - bz * fy, bz * fx - bx * fz, bx * fy - by * fx]
        return out

    return rhs


# ----------------------------------------------------------------------------- quaternions


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def _quat_exp(phi: np.ndarray) -> np.ndarray:
    """Unit quaternion of the rotation vector ``phi`` (rad)."""
    a = float(np.linalg.norm(phi))
    if a < 1e-300:
        return np.array([1.0, 0.0, 0.0, 0.0])
    return np.concatenate([[math.cos(0.5 * a)], math.sin(0.5 * a) / a * np.asarray(phi)])


def _quat_log(p: np.ndarray) -> np.ndarray:
    """Rotation vector (rad, angle in [0, pi]) of a (not necessarily unit) quaternion."""
    p = p if p[0] >= 0 else -p
    nv = float(np.linalg.norm(p[1:]))
    if nv < 1e-300:
        return np.zeros(3)
    return 2.0 * math.atan2(nv, float(p[0])) / nv * p[1:]


def _quat_matrices(p: np.ndarray) -> np.ndarray:
    """Rotation matrices of quaternions ``p`` of shape (4, n) -> (n, 3, 3) (normalised)."""
    w, x, y, z = p / np.linalg.norm(p, axis=0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=-1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=-1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1),
    ], axis=1)


# ----------------------------------------------------------------------------- input checks


def _stations(value: Any, length: float) -> np.ndarray:
    if isinstance(value, bool):
        raise ValueError(f"stations must be an int >= 2 or an array in [0, L], got {value!r}")
    if isinstance(value, int | np.integer):
        if value < 2:
            raise ValueError(f"stations must be an int >= 2, got {value}")
        return np.linspace(0.0, length, int(value))
    s = np.asarray(value, dtype=float)
    if (s.ndim != 1 or s.size < 1 or not np.all(np.isfinite(s)) or np.any(np.diff(s) <= 0)
            or s[0] < 0 or s[-1] > length):
        raise ValueError(f"stations must be a strictly increasing 1-D array of arc lengths in "
                         f"[0, L] = [0, {length:g}], got {value!r}")
    return s


def _check(laws: Any, length: Any, rtol: Any, atol: Any) -> tuple[tuple[Law, Law, Law], float]:
    if not isinstance(laws, Sequence) or len(laws) != 3:
        raise ValueError("laws must be three laws: (about a1, about a2, about a3 = torsion)")
    names = ("laws[0] (about a1)", "laws[1] (about a2)", "laws[2] (torsion, about a3)")
    try:
        length = float(length)
    except (TypeError, ValueError):
        length = math.nan
    if not (math.isfinite(length) and length > 0):
        raise ValueError(f"length must be a finite number > 0, got {length!r}")
    checked = tuple(check_law(law, n, length) for law, n in zip(laws, names, strict=True))
    for law in checked:
        check_invertible(law)  # refuses a non-invertible law up front
    eps100 = 100 * np.finfo(float).eps
    if not (isinstance(rtol, int | float) and eps100 <= rtol < 1):
        raise ValueError(f"rtol must be a number in [{eps100:.3g}, 1), got {rtol!r}")
    if not (isinstance(atol, int | float) and 0 < atol < math.inf):
        raise ValueError(f"atol must be a finite number > 0, got {atol!r}")
    return checked, length  # type: ignore[return-value]


# ----------------------------------------------------------------------------- integration


@dataclass(frozen=True)
class _Segment:
    """An interval ``[lo, hi]`` of ``t = L - s`` on which no law jumps, with its inverses."""

    lo: float
    hi: float
    kap: list[_Scalar]
    kap_d: list[_ScalarD]
    tracks: list[list[float]]  # inverses that depend on s read t from these


def _segments(pieces: list[list[PieceInverse]], length: float) -> list[_Segment]:
    """The common refinement of the three laws' pieces (all in increasing t)."""
    cuts = sorted({0.0, length, *(p.lo for ps in pieces for p in ps),
                   *(p.hi for ps in pieces for p in ps)})
    cuts = [c for c in cuts if 0.0 <= c <= length]
    out = []
    for lo, hi in pairwise(cuts):
        if not hi > lo:
            continue
        mid = 0.5 * (lo + hi)
        own = [next(p for p in ps if p.lo <= mid <= p.hi) for ps in pieces]
        out.append(_Segment(lo, hi, [p.kappa for p in own], [p.kappa_d for p in own],
                            [p.track for p in own if p.track is not None]))
    return out


class _Joined:
    """Integrations of consecutive segments joined as one ``solve_ivp`` result."""

    def __init__(self, parts: list[Any]) -> None:
        self.parts = parts
        self.t = np.concatenate([p.t for p in parts])
        self.y = np.concatenate([p.y for p in parts], axis=1)
        self.nfev = sum(int(p.nfev) for p in parts)
        self.status = 0
        self.message = parts[-1].message
        self.sol = (_JoinedDense([p.sol for p in parts], [float(p.t[-1]) for p in parts[:-1]])
                    if all(p.sol is not None for p in parts) else None)


class _JoinedDense:
    """Dense output of joined segments (each ``t`` evaluated on its own segment)."""

    def __init__(self, sols: list[Any], bounds: list[float]) -> None:
        self.sols, self.bounds = sols, np.asarray(bounds)

    def __call__(self, t: Any) -> np.ndarray:
        tv = np.asarray(t, dtype=float)
        flat = np.atleast_1d(tv)
        idx = np.searchsorted(self.bounds, flat, side="left")
        out = None
        for k in np.unique(idx).tolist():
            sel = idx == k
            y = self.sols[k](flat[sel])
            if out is None:
                out = np.empty((y.shape[0], flat.size))
            out[:, sel] = y
        assert out is not None
        return out[:, 0] if tv.ndim == 0 else out


class _Shooter:
    """Integrations from the free end for one rod (laws, length, tolerances, method).

    Field laws (:mod:`rodlaw.rod.fields`) are integrated segment by segment between their
    breaks (the union over the three laws), restarting the integrator at each; the result
    joins the segments (:class:`_Joined`)."""

    def __init__(self, laws: tuple[Law, Law, Law], length: float, rtol: float, atol: float,
                 half_width: float, method: str) -> None:
        self.segments: list[_Segment] | None = None
        if any(is_field_law(law) for law in laws):
            inv = [field_inverse(law, length, max(half_width, 1e-12),
                                 _SAMPLED_TOL * curvature_scale(law, half_width))
                   for law in laws]
            self.segments = _segments([f.pieces for f in inv], length)
            smooth = all(f.smooth for f in inv)
            self.kap, self.kap_d = self.segments[0].kap, self.segments[0].kap_d
        else:
            fast = [_scalar_law(law, half_width) for law in laws]
            self.kap = [f[0] for f in fast]
            self.kap_d = [f[1] for f in fast]
            smooth = all(f[2] for f in fast)
        if method == "auto":  # DOP853 for smooth laws; RK45 copes better with kinks
            method = "DOP853" if smooth else "RK45"
        self.method = method
        self.laws, self.length, self.rtol, self.atol = laws, length, rtol, atol
        self.nfev = 0

    def _integrate(self, make: Callable[..., Callable], y0: np.ndarray, rtol: float,
                   atol: Any, dense: bool) -> Any:
        if self.segments is None:
            return solve_ivp(make(self.kap, self.kap_d), (0.0, self.length), y0,
                             method=self.method, rtol=rtol, atol=atol, dense_output=dense)
        parts = []
        y, step = y0, None
        for seg in self.segments:
            rhs = make(seg.kap, seg.kap_d)
            if seg.tracks:
                tracks, inner = seg.tracks, rhs

                def rhs(t: float, yv: Any, tracks: list = tracks, inner: Callable = inner
                        ) -> list[float]:
                    for tr in tracks:
                        tr[0] = t
                    return inner(t, yv)

            # a restart: the new segment starts with the largest step of the previous one (its
            # own initial-step estimate would spend evaluations rediscovering it)
            part = solve_ivp(rhs, (seg.lo, seg.hi), y, method=self.method, rtol=rtol,
                             atol=atol, dense_output=dense,
                             first_step=None if step is None else min(step, seg.hi - seg.lo))
            if part.status != 0:
                return part
            parts.append(part)
            y = part.y[:, -1]
            step = float(np.max(np.diff(part.t)))
        return _Joined(parts)

    def run(self, p_tip: np.ndarray, force: np.ndarray, moment: np.ndarray, *,
            variational: bool, dense: bool, rtol: float | None = None) -> Any:
        """Integrate from ``t = 0`` (tip, rotation ``p_tip``, ``q = moment``) to the clamp."""
        rtol = self.rtol if rtol is None else rtol
        atol: float | np.ndarray = self.atol * rtol / self.rtol
        if variational:
            def make(_kap: Any, kap_d: Any) -> Callable:
                return _make_rhs_var(kap_d, force)

            y0 = np.concatenate([p_tip, moment, np.zeros(3), _VAR0])
            # Error control on the 10 primary states only: the variational ones (the
            # Jacobian) carry the law's derivative, which for a table has kinks, and need
            # no accuracy of their own. The RMS error norm runs over all 28 states, so the
            # tolerances are scaled to give the primary ones their usual weight.
            w = math.sqrt(10.0 / 28.0)
            rtol = max(rtol * w, _RTOL_MIN)
            atol = np.concatenate([np.full(10, float(atol) * w), np.full(18, 1e30)])
        else:
            def make(kap: Any, _kap_d: Any) -> Callable:
                return _make_rhs(kap, force)

            y0 = np.concatenate([p_tip, moment, np.zeros(3)])
        budget = [_MAX_RHS_EVALS]

        def counted(kap: Any, kap_d: Any) -> Callable:
            rhs = make(kap, kap_d)

            def f(t: float, yv: Any) -> Any:
                budget[0] -= 1
                if budget[0] < 0:
                    raise _WorkExceeded
                return rhs(t, yv)
            return f

        try:
            sol = self._integrate(counted, y0, rtol, atol, dense)
        except _WorkExceeded:
            self.nfev += _MAX_RHS_EVALS
            raise RuntimeError(
                f"integration of the rod failed: more than {_MAX_RHS_EVALS} evaluations of the "
                "equations in one integration (the curvature runs away: the law's stiffness "
                "nearly vanishes on the moments this load reaches); use a law whose stiffness "
                "stays positive, smaller loads, or looser rtol/atol") from None
        self.nfev += int(sol.nfev)
        if sol.status != 0:
            raise RuntimeError(f"integration of the rod failed: {sol.message}; loosen rtol/atol "
                               "or reduce the load")
        return sol


#: The most evaluations of the equations one integration may spend (a smooth 30-cell rod takes
#: a few thousand); beyond it the curvature is running away (a law whose stiffness vanishes)
#: and the integrator would otherwise crawl on for minutes.
_MAX_RHS_EVALS = 50_000


class _WorkExceeded(Exception):
    """One integration spent :data:`_MAX_RHS_EVALS` evaluations."""


#: Variational initial values at the tip: xi_j = e_j, eta_j = 0 (tip moment fixed).
_VAR0 = np.concatenate([np.eye(3), np.zeros((3, 3))], axis=1).ravel()


def _residual(sol: Any) -> tuple[np.ndarray, np.ndarray]:
    """Clamp rotation vector (rad) and its Jacobian with respect to the tip rotation.

    With the left perturbation ``Q(L) -> exp(hat(phi)) Q(L)`` the clamp moves
    by ``Xi phi`` with ``Xi = [xi_1 xi_2 xi_3](0)``; since the left Jacobian of
    SO(3) maps ``rho`` to itself, the Newton step ``Xi phi = -rho`` is exact.
    """
    end = sol.y[:, -1]
    rho = _quat_log(end[:4])
    jac = end[10:28].reshape(3, 6)[:, :3].T  # column j = xi_j at the clamp
    return rho, jac


def _linear_rotation(laws: tuple[Law, Law, Law], length: float, force: np.ndarray,
                     moment: np.ndarray) -> np.ndarray:
    """Tip rotation vector (global, rad) of small-load beam theory (stiffness at zero)."""
    if any(is_field_law(law) for law in laws):
        return _linear_rotation_field(laws, length, force, moment)
    c = [1.0 / float(np.asarray(law.stiffness(np.zeros(1)), dtype=float).ravel()[0])
         for law in laws]
    # q(s) = M + (L - s) e_x x F; rotations about (x, y, z) use (GJ, EI1, EI2)
    return np.array([moment[0] * length * c[2],
                     (moment[1] * length - 0.5 * force[2] * length**2) * c[0],
                     (moment[2] * length + 0.5 * force[1] * length**2) * c[1]])


def _linear_rotation_field(laws: tuple[Law, Law, Law], length: float, force: np.ndarray,
                           moment: np.ndarray) -> np.ndarray:
    """:func:`_linear_rotation` for laws that vary along s: the compliance ``1 / Q'(0, s)``
    integrated against the small-load moment (Gauss-Legendre on each interval of each law:
    exact for piecewise constant stiffness)."""
    xg, wg = np.polynomial.legendre.leggauss(8)
    w0, w1 = [], []  # int c ds, int (L - s) c ds
    for law in laws:
        edges = [0.0, *getattr(law, "breaks", ()), length]
        a, b = np.array(edges[:-1]), np.array(edges[1:])
        s = (0.5 * (a + b)[:, None] + 0.5 * (b - a)[:, None] * xg[None, :]).ravel()
        w = (0.5 * (b - a)[:, None] * wg[None, :]).ravel()
        with probing():
            k0 = (np.asarray(law.stiffness(np.zeros(s.size), s), dtype=float)
                  if is_field_law(law) else np.full(s.size, float(np.asarray(
                      law.stiffness(np.zeros(1)), dtype=float).ravel()[0])))
        c = w / k0
        w0.append(float(np.sum(c)))
        w1.append(float(np.sum(c * (length - s))))
    return np.array([moment[0] * w0[2], moment[1] * w0[0] - force[2] * w1[0],
                     moment[2] * w0[1] + force[1] * w1[1]])


def _effective_stiffness(law: Law, length: float) -> float:
    """The stiffness at zero curvature; for a field law its harmonic mean over s,
    ``L / int ds / Q'(0, s)`` (the stiffness of the uniform rod with the same compliance),
    which sets the rod's response to compression (used to trust the small-load guess)."""
    if not is_field_law(law):
        return min(zero_stiffness(law, "law").values())
    xg, wg = np.polynomial.legendre.leggauss(8)
    edges = np.array([0.0, *law.breaks, length])  # type: ignore[attr-defined]
    a, b = edges[:-1], edges[1:]
    s = (0.5 * (a + b)[:, None] + 0.5 * (b - a)[:, None] * xg[None, :]).ravel()
    w = (0.5 * (b - a)[:, None] * wg[None, :]).ravel()
    with probing():
        k0 = np.asarray(law.stiffness(np.zeros(s.size), s), dtype=float)
    return float(length / np.sum(w / k0))


class _NewtonFailed(Exception):
    def __init__(self, residual: float) -> None:
        super().__init__(residual)
        self.residual = residual


@dataclass
class _Shot:
    """A converged shooting solve."""

    p_tip: np.ndarray
    sol: Any
    residual: float
    iterations: int
    load_steps: int = 1


def _newton(sh: _Shooter, p_tip: np.ndarray, force: np.ndarray, moment: np.ndarray, *,
            tol: float, rtol: float, dense: bool, first_max: float = math.inf,
            max_iter: int = _MAX_NEWTON, min_damping: float = _MIN_DAMPING,
            step_tol: float = 0.0) -> _Shot:
    """Damped Newton on the clamp condition ``Q(0) = I``.

    Inexact far from the solution: an iteration integrates with the tolerance
    ``1e-4 * residual**2`` of the previous one (within ``[rtol, 1e-6]``), so only
    the last iterations pay for full accuracy. Convergence is accepted from an
    integration at ``rtol`` when the residual is below ``tol``, or when it stops
    decreasing below ``_NOISE * rtol`` (the noise floor of adaptive integration);
    the best iterate is returned. A step that does not decrease the residual is
    halved (down to ``min_damping``); updates are capped at ``_MAX_STEP`` rad.
    A first residual above ``first_max`` (a guess not trusted) fails at once;
    so does a run of more than ``max_iter`` iterations. With ``step_tol`` > 0 an
    integration at ``rtol`` whose Newton update is below ``step_tol`` rad also
    converges: the updated tip is returned with the integration *before* the
    update (for continuation steps, which need an accurate tip rotation near
    buckling, where a small residual does not mean a small error, but no
    integration of their own).
    """
    rho_prev, res = math.inf, math.inf
    p_base, step = p_tip, np.zeros(3)
    damping, rt = 1.0, max(rtol, _RTOL_LOOSE)
    best: _Shot | None = None
    for it in range(max_iter + 1):
        full = rt <= rtol
        sol = sh.run(p_tip, force, moment, variational=True,
                     dense=dense and full and rho_prev < _DENSE_BELOW, rtol=rt)
        rho, jac = _residual(sol)
        res = float(np.linalg.norm(rho))
        logger.debug("newton %d: clamp residual %.3e (rtol %.1e, damping %g)", it, res, rt,
                     damping)
        if it == 0 and res > first_max:
            break
        if full and (best is None or res < best.residual):
            best = _Shot(p_tip, sol, res, it)
        if full and (res <= tol or (res >= 0.5 * rho_prev and res <= _NOISE * rtol)):
            assert best is not None
            if dense and best.sol.sol is None:
                best.sol = sh.run(best.p_tip, force, moment, variational=True, dense=True,
                                  rtol=rtol)
            best.iterations = it
            return best
        if res >= rho_prev:  # no decrease: backtrack
            if damping <= min_damping:
                break
            damping *= 0.5
            p_tip = _quat_mul(_quat_exp(damping * step), p_base)
            continue
        try:
            step = -np.linalg.solve(jac, rho)
        except np.linalg.LinAlgError:
            break
        size = float(np.linalg.norm(step))
        if not math.isfinite(size):
            break
        if full and size <= step_tol:
            return _Shot(_quat_mul(_quat_exp(step), p_tip), sol, res, it)
        if size > _MAX_STEP:
            step *= _MAX_STEP / size
        rho_prev, p_base, damping = res, p_tip, 1.0
        rt = min(max(rtol, 1e-4 * res * res), rt)
        p_tip = _quat_mul(_quat_exp(step), p_base)
    raise _NewtonFailed(res)


def _continuation(sh: _Shooter, force: np.ndarray, moment: np.ndarray, phi_lin: np.ndarray,
                  tol: float) -> _Shot:
    """Follow the branch from the unloaded rod: load factor 0 -> 1, secant predictor.

    Each step predicts at most ``_STEP_ROTATION`` rad of tip rotation; a step
    whose Newton correction exceeds ``_CORRECTOR`` of the predicted change (a
    sign that Newton may have jumped to another branch) or that fails is retried
    with a quarter of the step; a step needing at most 3 iterations doubles the
    next. Intermediate load steps converge loosely (a Newton update below
    ``_STEP_TOL`` at ``_STEP_RTOL``); only the full load is solved to ``tol``
    and ``rtol``.
    """
    lam, p_cur = 0.0, np.array([1.0, 0.0, 0.0, 0.0])
    slope = phi_lin  # tip rotation vector per unit load factor (linear, then secant)
    dlam = 1.0
    total, steps, res = 0, 0, math.inf
    while steps < _MAX_CONTINUATION:
        rate = float(np.linalg.norm(slope))
        dlam = min(dlam, 1.0 - lam, _STEP_ROTATION / rate if rate > 0 else 1.0)
        if dlam < _MIN_LOAD_STEP * max(lam, 1.0) and lam + dlam < 1.0:
            break
        nxt = 1.0 if lam + dlam >= 1.0 - 1e-12 else lam + dlam
        last = nxt == 1.0
        pred = (nxt - lam) * slope
        guess = _quat_mul(_quat_exp(pred), p_cur)
        try:
            shot = _newton(sh, guess, nxt * force, nxt * moment,
                           tol=tol if last else 0.0, step_tol=0.0 if last else _STEP_TOL,
                           rtol=sh.rtol if last else max(sh.rtol, _STEP_RTOL), dense=last,
                           max_iter=_MAX_NEWTON if last else _PATIENT_ITER,
                           min_damping=_MIN_DAMPING if last else _PATIENT_DAMPING)
        except _NewtonFailed as err:
            res, dlam = err.residual, 0.25 * dlam
            total += _PATIENT_ITER
            continue
        total += shot.iterations + 1
        corr = float(np.linalg.norm(_quat_log(_quat_mul(shot.p_tip, _quat_conj(guess)))))
        if corr > _CORRECTOR * float(np.linalg.norm(pred)) + 1e-3:
            logger.debug("continuation: corrector %.3g rad too large, step %.3g cut", corr, dlam)
            dlam *= 0.25
            continue
        steps += 1
        slope = _quat_log(_quat_mul(shot.p_tip, _quat_conj(p_cur))) / (nxt - lam)
        lam, p_cur = nxt, shot.p_tip
        logger.debug("continuation: load factor %.4g in %d iterations", lam, shot.iterations)
        if last:
            shot.iterations, shot.load_steps = total, steps
            return shot
        if shot.iterations <= 3:
            dlam *= 2.0
    raise RuntimeError(
        f"dead-load shooting did not converge (clamp residual {res:.3g} rad near load factor "
        f"{lam:.4g} after {steps} load steps): the load may be past a limit point; reduce the "
        "load, check the laws (stiffness > 0 over the moment range), use follower=True, or "
        "loosen rtol")


def _solve_dead(sh: _Shooter, force: np.ndarray, moment: np.ndarray, tol: float,
                assess: bool) -> tuple[_Shot, bool | None, str | None]:
    """Newton from the small-load guess, else (or if unstable) continuation in the load.

    Newton starts directly from the small-load guess when that guess is
    trusted: a linear tip rotation of at most ``_DIRECT_ROTATION`` rad and,
    with a tip moment (where stability cannot be assessed to catch a wrong
    branch), an axial compression below ``_DIRECT_COMPRESSION`` (in units of
    ``EI / L^2``, EI the smaller bending stiffness at zero curvature, for a field law its
    harmonic mean over s; Euler's load is pi^2/4); or a guess whose clamp residual is
    below ``_GUESS_OK`` rad (e.g. a pure moment on linear laws, for which it is
    exact). Otherwise, or when the direct result is unstable, the load is
    followed from zero. If that path has a limit point, Newton from the guess
    is the last resort (with a note that the branch is not the one loading
    reaches). Returns the shot, its stability (None: not assessed) and a note.
    """
    phi_lin = _linear_rotation(sh.laws, sh.length, force, moment)
    ei_min = min(_effective_stiffness(law, sh.length) for law in sh.laws[:2])
    compression = max(0.0, -float(force[0])) * sh.length**2 / ei_min
    trusted = float(np.linalg.norm(phi_lin)) <= _DIRECT_ROTATION and (
        assess or compression < _DIRECT_COMPRESSION)
    spent = 0

    def direct(patient: bool, first_max: float) -> _Shot | None:
        nonlocal spent
        try:
            return _newton(sh, _quat_exp(phi_lin), force, moment, tol=tol, rtol=sh.rtol,
                           dense=True, first_max=first_max,
                           max_iter=_PATIENT_ITER if patient else _MAX_NEWTON,
                           min_damping=_PATIENT_DAMPING if patient else _MIN_DAMPING)
        except _NewtonFailed:
            spent += _PATIENT_ITER if patient else _MAX_NEWTON
            return None

    shot = direct(True, math.inf if trusted else _GUESS_OK)
    stable = _stable(shot.sol, sh.length) if (shot is not None and assess) else None
    if shot is not None and stable is not False:
        return shot, stable, None
    first = shot
    if first is not None:
        spent += first.iterations + 1
    try:
        shot = _continuation(sh, force, moment, phi_lin, tol)
    except RuntimeError:
        last = first if first is not None else direct(False, math.inf)
        if last is None:
            raise
        last.iterations += spent
        note = ("the load path from the unloaded rod has a limit point: returned the "
                "equilibrium Newton found from the small-load guess; other equilibria exist")
        return last, (_stable(last.sol, sh.length) if assess else None), note
    shot.iterations += spent
    return shot, (_stable(shot.sol, sh.length) if assess else None), None


def _quat_conj(p: np.ndarray) -> np.ndarray:
    return np.array([p[0], -p[1], -p[2], -p[3]])


# ----------------------------------------------------------------------------- stability


def _jacobi(sol: Any, t: np.ndarray) -> np.ndarray:
    """``U(s) = d(rotation at s) / d(tip rotation)`` at ``t = L - s``: shape (k, 3, 3)."""
    y = sol.sol(t)[10:28].reshape(3, 6, -1)[:, :3, :]  # (j, component, k)
    return np.transpose(y, (2, 1, 0))


def _stable(sol: Any, length: float) -> bool:
    """Conjugate-point test for conservative loads: ``U(s)`` non-singular on ``[0, L]``.

    ``det U`` is 1 at the tip; a sign change on a grid of 401 stations marks a
    conjugate point. Where two modes cross together (equal bending laws, e.g. a
    straight compressed rod) ``det U`` touches zero without changing sign, so
    each local minimum of the smallest singular value below 0.1 is refined
    (bounded Brent on the dense output) and one below 1e-6 counts too.
    """
    from scipy.optimize import minimize_scalar

    t = np.linspace(0.0, length, 401)
    u = _jacobi(sol, t)
    if np.any(np.linalg.det(u) <= 0):
        return False
    smin = np.linalg.svd(u, compute_uv=False)[:, -1]
    dips = np.flatnonzero((smin[1:-1] <= smin[:-2]) & (smin[1:-1] <= smin[2:])
                          & (smin[1:-1] < 0.1)) + 1
    ends = [k for k in (0, t.size - 1) if smin[k] < 0.1]
    for k in [*dips.tolist(), *ends]:
        lo, hi = t[max(k - 1, 0)], t[min(k + 1, t.size - 1)]

        def sigma(x: float) -> float:
            return float(np.linalg.svd(_jacobi(sol, np.array([x]))[0], compute_uv=False)[-1])

        best = minimize_scalar(sigma, bounds=(lo, hi), method="bounded",
                               options={"xatol": 1e-9 * length})
        if min(float(best.fun), smin[k]) < 1e-6:
            return False
    return True


# ----------------------------------------------------------------------------- output


def _error_estimate(sh: _Shooter, shot: _Shot, force: np.ndarray, moment: np.ndarray,
                    rot: np.ndarray, follower: bool, s: np.ndarray) -> float:
    """Position error of a solve (length units), measured: the final integration again at 10x
    tighter tolerances (10x looser at scipy's smallest rtol) gives the integration error (twice
    the largest position difference; at least ``rtol * L``). For dead loads the clamp
    rotation's error (the residual, and its change between the two integrations) also shifts
    the tip rotation by ``Xi^-1`` times itself (``Xi`` the Jacobian of the clamp rotation in
    the tip rotation), which turns the section at ``s`` by ``xi(s)`` times that shift: the
    positions move by up to the integral of that turn along the rod."""
    length, rtol = sh.length, sh.rtol
    p_tip = np.array([1.0, 0.0, 0.0, 0.0]) if follower else shot.p_tip
    # the other pass: 10x tighter (its difference is then this pass's own error), or, at
    # scipy's smallest rtol, 10x looser (a bound when the error grows with the tolerance)
    other = 0.1 * rtol if 0.1 * rtol >= _RTOL_MIN else min(10.0 * rtol, 1e-2)
    again = sh.run(p_tip, force, moment, variational=False, dense=True, rtol=other)
    rot_again = _quat_matrices(again.y[:4, -1:])[0].T if follower else rot

    def positions(sol: Any, turn: np.ndarray) -> np.ndarray:
        return (sol.sol(length - s)[7:10].T - sol.y[7:10, -1]) @ turn.T

    # twice the difference: an adaptive integrator's error does not fall by the full factor
    # 10 with the tolerance (measured: by 2.6x from rtol 1e-4 to 1e-5 on a follower load)
    integration = 2.0 * float(np.max(np.linalg.norm(positions(again, rot_again)
                                                    - positions(shot.sol, rot), axis=1)))
    turn = 0.0
    if not follower:
        rho = _quat_log(shot.sol.y[:4, -1])
        errors = (rho, _quat_log(again.y[:4, -1]) - rho)  # residual, integration error
        if shot.sol.y.shape[0] == 28 and shot.sol.sol is not None:
            # each error shifts the tip rotation by Xi^-1 error, which turns the section at s
            # by xi(s) Xi^-1 error (xi the variational states): integrate that turn along s
            t = np.linspace(0.0, length, 65)
            xi = shot.sol.sol(t)[10:28].reshape(3, 6, t.size)[:, :3, :]  # xi[j, :, k]
            try:
                shifts = [np.linalg.solve(_residual(shot.sol)[1], e) for e in errors]
            except np.linalg.LinAlgError:
                return math.inf
            angle = sum(np.linalg.norm(np.einsum("jik,j->ki", xi, d), axis=1)
                        for d in shifts)
            turn = float(np.sum(0.5 * (angle[1:] + angle[:-1]) * np.diff(t)))
        else:
            turn = length * sum(float(np.linalg.norm(e)) for e in errors)
    return float(turn + max(rtol * length, integration))


def _sampler(sol: Any, laws: tuple[Law, Law, Law], length: float, rot: np.ndarray
             ) -> Callable[[np.ndarray], dict[str, np.ndarray]]:
    """Stations from the dense output, rigidly rotated by ``rot`` about the clamp."""
    r_clamp = sol.y[7:10, -1]

    def sample(s: np.ndarray) -> dict[str, np.ndarray]:
        y = sol.sol(length - s)
        q_rest = rot @ _quat_matrices(y[:4])  # (n, 3, 3) rotations from rest
        frames = q_rest[:, :, [1, 2, 0]]  # a1 = Q e_y, a2 = Q e_z, a3 = Q e_x
        positions = (y[7:10].T - r_clamp) @ rot.T
        m = np.einsum("nij,ni->nj", frames, y[4:7].T @ rot.T)
        kap = np.stack([np.asarray(law.curvature(m[:, i], s) if is_field_law(law)
                                   else law.curvature(m[:, i]), dtype=float)
                        for i, law in enumerate(laws)], axis=1)
        return {"s": s, "positions": positions, "frames": frames, "moment": m,
                "curvature": kap}

    return sample


def solve_spatial(laws: Sequence[Law], length: float, force: Any, moment: Any, *,
                  follower: bool = False, rtol: float = 1e-10, atol: float = 1e-12,
                  stations: int | np.ndarray = 101, method: str = "auto") -> SpatialSolution:
    """3-D equilibrium of the cantilever under a tip force and a tip moment.

    Parameters
    ----------
    laws : (Law, Law, Law)
        Laws about a1 (bending, +y at rest), a2 (bending, +z at rest) and a3
        (torsion); each must be invertible (``curvature(moment)``). Each may be a field law
        (:mod:`rodlaw.rod.fields`, of length ``length``): the integration then restarts at
        every break of any of the three, so no step straddles a jump.
    length : float
        Rod length ``L`` (> 0, length units).
    force : array_like of shape (3,)
        Tip force (force units): global components for dead loads; for follower
        loads the components at rest orientation, rotating with the tip.
    moment : array_like of shape (3,)
        Tip moment (force x length), same convention as ``force``.
    follower : bool
        Follower loads (one integration) instead of dead loads (shooting).
    rtol, atol : float
        Integrator tolerances (``rtol`` in [100 eps, 1), ``atol`` > 0).
    stations : int or ndarray
        Number (>= 2) of equally spaced output stations, or the arc lengths
        themselves (strictly increasing, in ``[0, L]``).
    method : {"auto", "DOP853", "RK45", "RK23"}
        Integrator. ``"auto"``: DOP853 when every law is smooth (linear, or a
        law whose sampled inverse is verified), RK45 otherwise (a tabulated
        PCHIP law has kinks in its second derivative, which mislead DOP853's
        error estimate: RK45 is then both faster and more accurate).

    Returns
    -------
    SpatialSolution

    Raises
    ------
    ValueError
        Bad input (the message names the parameter and its valid range), or a
        non-invertible law (:class:`~rodlaw.rod.laws.NotInvertibleError`).
    RuntimeError
        Dead-load shooting did not converge (the message says what to change).

    Warns
    -----
    RodWarning
        The dead-load equilibrium found (without tip moment) is unstable.
    """
    laws3, length = _check(laws, length, rtol, atol)
    if method not in _METHODS:
        raise ValueError(f"method must be one of {sorted(_METHODS)}, got {method!r}")
    f = vector3(force, "force")
    m = vector3(moment, "moment")
    zero: dict[str, float] = {}
    for name, law in zip(("laws[0] (about a1)", "laws[1] (about a2)",
                          "laws[2] (torsion, about a3)"), laws3, strict=True):
        zero.update(zero_stiffness(law, name))
    check_scales(length, zero, f, m)
    s = _stations(stations, length)
    # |m_i| <= |q(s)| <= |M| + (L - s) |F| on every trial shape (inextensible rod)
    bound = 1.001 * (float(np.linalg.norm(m)) + length * float(np.linalg.norm(f)))
    sh = _Shooter(laws3, length, float(rtol), float(atol), bound, method)
    if follower:
        sol = sh.run(np.array([1.0, 0.0, 0.0, 0.0]), f, m, variational=False, dense=True)
        rot = _quat_matrices(sol.y[:4, -1:])[0].T  # rigid rotation putting the clamp at rest
        shot, stable = _Shot(np.zeros(4), sol, 0.0, 0), None
        tip_f, tip_m = rot @ f, rot @ m
    else:
        shot, stable, note = _solve_dead(sh, f, m, max(1e-2 * rtol, 1e-14),
                                         assess=not np.any(m))
        rot, tip_f, tip_m = np.eye(3), f.copy(), m.copy()
        if note is not None:
            warnings.warn(note, RodWarning, stacklevel=2)
        if stable is False:
            warnings.warn(
                "the dead-load equilibrium found has a conjugate point: it is unstable (e.g. a "
                "straight rod compressed past buckling); add a small transverse load to reach "
                "the stable branch", RodWarning, stacklevel=2)
    sample = _sampler(shot.sol, laws3, length, rot)
    out = sample(s)
    tip = sample(np.array([length]))
    estimate = _error_estimate(sh, shot, f, m, rot, follower, np.append(s, length))
    return SpatialSolution(
        s=s, positions=out["positions"], frames=out["frames"], moment=out["moment"],
        curvature=out["curvature"], tip_rotation=tip["frames"][0],
        error_estimate=estimate, iterations=shot.iterations,
        tip_position=tip["positions"][0], tip_force=tip_f, tip_moment=tip_m,
        clamp_residual=shot.residual, stable=stable, follower=follower,
        load_steps=shot.load_steps, nfev=sh.nfev, method=sh.method, _sampler=sample,
        _length=length)
