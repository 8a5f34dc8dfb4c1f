"""The clamp frame: move a measured shape into the frame the inverse expects.

rodlaw's rod is clamped at the origin with tangent +x, while measured shapes rarely are.
:func:`clamp_frame` finds the rigid motion that puts a shape there: a translation taking the
first station (the clamp) to the origin and, if the clamp tangent is not +x, the smallest
rotation taking that tangent to +x (about the axis ``t x e_x``, :func:`rotation_to_x`). Loads
given in the shape's frame transform with the rotation alone (``F' = R F``, ``M' = R M``; the
moment is about the tip point, which moves with the shape).

The clamp tangent, when not given, is estimated from the first 9 stations (fewer if there are
fewer) by :func:`estimate_clamp_tangent`: the stations are written as a graph over the first
chord's direction and each transverse coordinate is fitted by a least-squares polynomial of
degree 5 (at most the stations less 2); the tangent is the fit's slope at the clamp. Its
uncertainty is 3 standard errors of that slope (from the fit residuals: the noise) plus the
angle by which the tangent moves when the degree is lowered by one (an estimate of the
truncation error, which dominates on clean or coarse data). Measured on clean shapes of a
30-long rod with clamp curvature 0.07: within 4e-5 rad of the true tangent with 31 stations,
3e-6 with 61; with 31 stations and 3 times that curvature, 6e-4 rad; point noise of standard
deviation sigma adds about 4 sigma / h rad (h the station spacing). A rotation of the clamp by
1e-4 rad changes the recovered stiffness by about 0.1%, 1e-2 rad by about 6%: where the clamp
direction is known, give it.

With ``tangent=None`` the shape is rotated only when the estimated tangent differs from +x by
more than ``max(tangent_tol, its uncertainty)``: a rotation the data do not resolve is not
applied, so a shape already in the clamp frame is left exactly as measured.

Examples
--------
>>> import numpy as np
>>> from rodlaw.rod import clamp_frame
>>> s = np.linspace(0.0, 10.0, 11)
>>> points = np.column_stack([1.0 + 0.0 * s, 2.0 + s, 0.0 * s])   # clamp at (1, 2, 0), along +y
>>> frame = clamp_frame(points, tangent=(0, 1, 0))
>>> np.round(frame.apply(points)[-1], 12).tolist()
[10.0, 0.0, 0.0]
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

__all__ = [
    "MIN_STATIONS",
    "ClampFrame",
    "TangentEstimate",
    "clamp_frame",
    "estimate_clamp_tangent",
    "rotation_to_x",
]

#: Fewest stations :func:`clamp_frame` accepts.
MIN_STATIONS = 5
#: Defaults of :func:`estimate_clamp_tangent`: stations used, polynomial degree, and the number
#: of standard errors in the uncertainty.
TANGENT_STATIONS = 9
TANGENT_DEGREE = 5
TANGENT_SIGMAS = 3.0
_EX = np.array([1.0, 0.0, 0.0])


def _angle_to_x(t: np.ndarray) -> float:
    """Angle between the vector t and +x (rad)."""
    return float(math.atan2(float(np.linalg.norm(np.cross(t, _EX))), float(t[0])))


@dataclass(frozen=True)
class ClampFrame:
    """The rigid motion that puts a measured shape into the rod's clamp frame.

    ``p_clamp = R (p_file - origin)``; the loads transform as ``F' = R F``, ``M' = R M``.

    Attributes
    ----------
    origin : ndarray of shape (3,)
        The first station in the file's frame (length units).
    rotation : ndarray of shape (3, 3)
        R (identity when the shape was not rotated).
    tangent : ndarray of shape (3,)
        The clamp tangent used or estimated, file frame (unit vector).
    tangent_source : {"given", "estimated"}
    tangent_se : float or None
        Standard error of the estimated tangent's direction from the fit residuals (rad);
        None when given.
    tangent_uncertainty : float or None
        ``3 * tangent_se`` plus the truncation estimate (rad); None when given.
    rotated : bool
    note : str
        What was done and why, in words.
    tangent_angle : float
        Angle between the tangent and +x (rad), derived.
    angle : float
        Rotation angle of R (rad), derived (0 when not rotated).
    """

    origin: np.ndarray
    rotation: np.ndarray
    tangent: np.ndarray
    tangent_source: str
    tangent_se: float | None
    tangent_uncertainty: float | None
    rotated: bool
    note: str
    tangent_angle: float = field(init=False)
    angle: float = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "tangent_angle", _angle_to_x(self.tangent))
        object.__setattr__(self, "angle",
                           _angle_to_x(self.rotation.T[:, 0]) if self.rotated else 0.0)

    def apply(self, points: np.ndarray) -> np.ndarray:
        """Points (n, 3) of the file's frame in the clamp frame."""
        return (np.asarray(points, dtype=float) - self.origin) @ self.rotation.T

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description."""
        return {"origin": self.origin.tolist(), "rotation": self.rotation.tolist(),
                "rotated": self.rotated, "rotation_angle": self.angle,
                "tangent": self.tangent.tolist(), "tangent_source": self.tangent_source,
                "tangent_angle": self.tangent_angle, "tangent_se": self.tangent_se,
                "tangent_uncertainty": self.tangent_uncertainty}


class TangentEstimate(NamedTuple):
    """What :func:`estimate_clamp_tangent` returns (unpacks as ``t, se, uncertainty``)."""

    tangent: np.ndarray
    """Unit clamp tangent in the shape's frame, shape (3,)."""
    se: float
    """Standard error of its direction from the fit residuals (rad)."""
    uncertainty: float
    """``sigmas * se`` plus the truncation estimate (rad)."""


def rotation_to_x(tangent: Any) -> np.ndarray:
    """Smallest rotation taking the unit vector ``tangent`` to +x (about ``t x e_x``).

    Parameters
    ----------
    tangent : array_like of shape (3,)
        A unit vector (normalize it first).

    Returns
    -------
    ndarray of shape (3, 3)
        R with ``R @ tangent = (1, 0, 0)``; exactly the identity for +x, and half a turn
        about z for -x.

    Examples
    --------
    >>> import numpy as np
    >>> np.round(rotation_to_x([0.0, 1.0, 0.0]) @ [0.0, 1.0, 0.0], 12).tolist()
    [1.0, 0.0, 0.0]
    """
    t = np.asarray(tangent, dtype=float)
    k = np.cross(t, _EX)
    c = float(t @ _EX)
    sin = float(np.linalg.norm(k))
    if sin < 1e-15:
        if c > 0:
            return np.eye(3)
        return np.diag([-1.0, -1.0, 1.0])  # t = -x: half a turn about z
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + kx + kx @ kx * ((1.0 - c) / sin**2)


def _graph_slope(q: np.ndarray, u: np.ndarray, basis: np.ndarray, deg: int
                 ) -> tuple[np.ndarray, float]:
    """Unit tangent at u = 0 of a degree-``deg`` least-squares graph fit, and its slope SE."""
    scale = float(np.max(np.abs(u)))
    a = np.vander(u / scale, deg + 1, increasing=True)
    rhs = q @ basis[1:].T  # the two transverse coordinates, shape (m, 2)
    coef, *_ = np.linalg.lstsq(a, rhs, rcond=None)
    t = basis[0] + (coef[1] / scale) @ basis[1:]
    dof = q.shape[0] - deg - 1
    res = rhs - a @ coef
    sigma2 = float(np.sum(res * res) / (2 * dof)) if dof > 0 else 0.0
    var = sigma2 * float(np.linalg.pinv(a.T @ a)[1, 1])
    return t / np.linalg.norm(t), math.sqrt(max(var, 0.0)) / scale


def _check_points(points: Any) -> np.ndarray:
    try:
        p = np.asarray(points, dtype=float)
    except (TypeError, ValueError):
        raise ValueError("points must be numbers of shape (n, 3), the clamp first") from None
    if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] < MIN_STATIONS:
        raise ValueError(f"points must have shape (n, 3) with n >= {MIN_STATIONS}, got "
                         f"{p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError("points must be finite (no NaN or infinity)")
    return p


def estimate_clamp_tangent(points: Any, *, stations: int = TANGENT_STATIONS,
                           degree: int = TANGENT_DEGREE,
                           sigmas: float = TANGENT_SIGMAS) -> TangentEstimate:
    """Clamp tangent of a measured shape, with its standard error and uncertainty.

    Parameters
    ----------
    points : array_like of shape (n, 3), n >= 5
        Stations in order from the clamp (length units); the first two must differ.
    stations : int >= 4
        Stations fitted (the first ``min(stations, n)``; default 9).
    degree : int >= 2
        Polynomial degree of the graph fit (at most the stations fitted less 2; default 5).
    sigmas : float >= 0
        Standard errors counted in the uncertainty (default 3).

    Returns
    -------
    TangentEstimate
        ``(tangent, se, uncertainty)``: the unit tangent in the shape's frame and two
        angles (rad); see the module notes.
    """
    p = _check_points(points)
    if not (isinstance(stations, int) and stations >= 4):
        raise ValueError(f"stations must be an integer >= 4, got {stations!r}")
    if not (isinstance(degree, int) and degree >= 2):
        raise ValueError(f"degree must be an integer >= 2, got {degree!r}")
    if not (isinstance(sigmas, int | float) and math.isfinite(sigmas) and sigmas >= 0):
        raise ValueError(f"sigmas must be a finite number >= 0, got {sigmas!r}")
    m = min(stations, p.shape[0])
    deg = min(degree, m - 2)
    q = p[:m] - p[0]
    first = float(np.linalg.norm(q[1]))
    if first == 0:
        raise ValueError("points: the first two stations coincide; stations must be distinct "
                         "and in order from the clamp")
    u0 = q[1] / first
    v = np.cross(u0, np.eye(3)[int(np.argmin(np.abs(u0)))])
    v /= np.linalg.norm(v)
    basis = np.stack([u0, v, np.cross(u0, v)])
    u = q @ u0
    t, se = _graph_slope(q, u, basis, deg)
    lower, _ = _graph_slope(q, u, basis, deg - 1)
    truncation = float(math.atan2(float(np.linalg.norm(np.cross(t, lower))), float(t @ lower)))
    return TangentEstimate(t, se, sigmas * se + truncation)


def clamp_frame(points: Any, *, tangent: Any = None, tangent_tol: float = 1e-4) -> ClampFrame:
    """The clamp frame of a measured shape (translation to the origin, rotation of the tangent).

    Parameters
    ----------
    points : array_like of shape (n, 3), n >= 5
        Stations in the file's frame, the clamp first (length units).
    tangent : array_like of shape (3,) or None
        The clamp tangent in the file's frame (any nonzero length); None: estimated from
        the first stations (:func:`estimate_clamp_tangent`), and used only if it differs from
        +x by more than ``max(tangent_tol, its uncertainty)`` (module notes).
    tangent_tol : float >= 0
        Angle (rad) below which an estimated tangent counts as +x (default 1e-4).

    Returns
    -------
    ClampFrame
    """
    p = _check_points(points)
    if not (isinstance(tangent_tol, int | float) and math.isfinite(tangent_tol)
            and tangent_tol >= 0):
        raise ValueError(f"tangent_tol must be a finite angle >= 0 (rad), got {tangent_tol!r}")
    origin = p[0].copy()
    moved = bool(np.any(origin != 0))
    where = (f"translated by {(-origin).tolist()} so that the clamp (first station) is at the "
             "origin" if moved else "the clamp (first station) is at the origin")
    if tangent is not None:
        try:
            t = np.asarray(tangent, dtype=float).reshape(3)
        except (TypeError, ValueError):
            raise ValueError(f"tangent must be 3 numbers (the clamp tangent), got "
                             f"{tangent!r}") from None
        norm = float(np.linalg.norm(t))
        if not (math.isfinite(norm) and norm > 0):
            raise ValueError(f"tangent must be a finite nonzero vector, got {tangent!r}")
        t = t / norm
        rot = rotation_to_x(t)
        rotated = not np.array_equal(rot, np.eye(3))
        how = (f"rotated by {_angle_to_x(t):.6g} rad to take the given clamp tangent "
               f"{t.tolist()} to +x" if rotated else "not rotated (the given clamp tangent is "
               "+x)")
        return ClampFrame(origin, rot, t, "given", None, None, rotated,
                          f"clamp frame: {where}; {how}")
    t, se, unc = estimate_clamp_tangent(p)
    angle = _angle_to_x(t)
    limit = max(float(tangent_tol), unc)
    poor = ("; the data determine the clamp tangent poorly (uncertainty > 1e-3 rad): if the "
            "clamp direction is known, give it (tangent=, --tangent)" if unc > 1e-3 else "")
    if angle <= limit:
        how = (f"not rotated: the estimated clamp tangent is +x within {angle:.2g} rad "
               f"(<= max(tangent_tol, its uncertainty {unc:.2g} rad)){poor}")
        return ClampFrame(origin, np.eye(3), t, "estimated", se, unc, False,
                          f"clamp frame: {where}; {how}")
    rot = rotation_to_x(t)
    how = (f"rotated by {angle:.6g} rad so that the clamp tangent estimated from the first "
           f"{min(TANGENT_STATIONS, p.shape[0])} stations ({np.round(t, 9).tolist()}, "
           f"uncertainty {unc:.2g} rad) is +x; the loads were rotated the same way{poor}")
    return ClampFrame(origin, rot, t, "estimated", se, unc, True,
                      f"clamp frame: {where}; {how}")
