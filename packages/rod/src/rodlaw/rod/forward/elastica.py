"""Closed-form (elliptic-integral) planar elastica cantilever under a dead tip force.

Problem
-------
An inextensible, unshearable rod of length ``L`` and bending stiffness ``EI``
(linear law, moment ``= EI * kappa``) is clamped at the origin with tangent
+x and bends in the x-y plane. The tangent angle ``theta(s)`` is measured from
+x, ``kappa = dtheta/ds``. A dead tip force ``F = (Fx, Fy)`` (fixed global
direction) acts at ``s = L``; there is no tip moment. Equilibrium:

    EI theta'' = -(Fy cos(theta) - Fx sin(theta)),  theta(0) = 0,  theta'(L) = 0,

and the internal moment is ``q(s) = (x(L) - x(s)) Fy - (y(L) - y(s)) Fx
= EI theta'(s)``. A tip force along +y gives ``kappa > 0``.

Reduction (sign conventions)
----------------------------
Write ``P = |F|``, ``F = P (cos phiF, sin phiF)`` and let ``beta = phiF + pi`` be
the direction of **-F**. With ``psi = theta - beta`` the equation becomes the
pendulum equation

    EI psi'' = -P sin(psi),      lambda = sqrt(P / EI),

so ``psi = 0`` is the straight rod under axial compression (pendulum hanging
down) and ``psi = pi`` the straight rod under axial tension (inverted). The
clamp gives ``psi0 = psi(0) = -beta`` (wrapped to ``(-pi, pi]``) and
``theta = psi - psi0``. By the reflection ``psi -> -psi`` we take
``0 < psi0 < pi`` (the sign ``sigma = sign(psi0)`` is restored at the end). The
first integral with ``psi'(L) = 0`` is

    psi'^2 = 2 lambda^2 (cos psi - cos psiL) = 4 lambda^2 (k^2 - sin^2(psi/2)),
    k = sin(psiL / 2).

The fundamental branch (the one connected to the straight rod as the load
grows from zero) is *non-inflectional*: ``psi`` increases monotonically from
``psi0`` to ``psiL = psi0 + t`` with ``0 < t < pi - psi0`` (``t = |theta(L)|``).
With ``sin(psi/2) = k sin(phi)`` (``phi`` from ``phi0 = arcsin(sin(psi0/2)/k)``
at the clamp to ``pi/2`` at the tip), ``m = k^2`` and Legendre's ``F``, ``E``:

    lambda s  = F(phi|m) - F(phi0|m),          phi(s) = am(lambda s + F(phi0|m) | m),
    lambda L  = K(m) - F(phi0|m)                      (the scalar equation for t),
    lambda xi = 2 (E(phi|m) - E(phi0|m)) - lambda s,
    lambda eta = 2 k (cos(phi0) - cos(phi)),
    theta'(s) = 2 lambda k cos(phi),

where ``(xi, eta)`` are the coordinates along ``e1 = -F / P`` and
``e2 = e1`` rotated by +90 deg. ``lambda L`` increases monotonically from 0
(``t -> 0``) to infinity (``t -> pi - psi0``, ``K -> inf``), so the bracket
``(0, pi - psi0)`` for Brent's method always holds exactly one root. (The sign
change at the ends is exact; the monotonicity, hence uniqueness, was checked
numerically on a 400 x 20000 grid of ``(psi0, t)``, and the tests check that
``|theta(L)|`` grows monotonically with ``alpha``.)

Supported loads
---------------
* ``F = 0``: the straight rod.
* Exactly axial tension (``Fy = 0, Fx > 0``): the straight rod (inextensible).
* Exactly axial compression (``Fy = 0, Fx < 0``): the straight rod for
  ``alpha = P L^2 / EI < pi^2 / 4`` (Euler load); ``ValueError`` at or beyond it
  (the fundamental branch bifurcates there and is not unique).
* Any other direction: the fundamental (non-inflectional) branch for
  ``0 < alpha <= ALPHA_MAX`` (= 100). Beyond, ``ValueError`` (the modulus ``k``
  approaches 1 to within double precision).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.polynomial import Polynomial
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import brentq
from scipy.special import ellipeinc, ellipj, ellipkinc, ellipkm1

__all__ = ["ALPHA_MAX", "ALPHA_SERIES", "elastica_shape", "elastica_tip"]

#: Largest supported load parameter ``alpha = |F| L^2 / EI`` for non-axial loads.
ALPHA_MAX = 100.0

#: Below this ``alpha`` the perturbation series replaces the elliptic integrals: their
#: differences cancel to absolute round-off, which divided by ``lambda = sqrt(P / EI)``
#: is an error of about ``eps L / sqrt(alpha)`` (0.3 L at alpha = 1e-30 before).
ALPHA_SERIES = 1e-2

#: Orders in alpha of the series (truncation error about alpha^(order + 1) L).
_SERIES_ORDER = 9

_EULER = math.pi**2 / 4.0


def _check_inputs(
    length: float, EI: float, force: tuple[float, float], branch: int
) -> tuple[float, float, float, float]:
    length = float(length)
    EI = float(EI)
    if not (math.isfinite(length) and length > 0.0):
        raise ValueError(f"length must be finite and > 0, got {length!r}")
    if not (math.isfinite(EI) and EI > 0.0):
        raise ValueError(f"EI must be finite and > 0, got {EI!r}")
    try:
        fx, fy = (float(c) for c in force)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"force must be a pair (Fx, Fy) of numbers, got {force!r}") from exc
    if not (math.isfinite(fx) and math.isfinite(fy)):
        raise ValueError(f"force components must be finite, got {force!r}")
    if branch != 0:
        raise ValueError(
            f"branch={branch!r} is not supported: only branch=0 (the fundamental branch, "
            "connected to the straight rod as the load grows from zero) is implemented"
        )
    return length, EI, fx, fy


def _series(gx: float, gy: float) -> Polynomial:
    """theta(sigma), sigma = s / L in [0, 1], as a power series in the dimensionless load.

    Picard iteration on ``theta'' = gx sin(theta) - gy cos(theta)`` (``g = F L^2 / EI``),
    ``theta(0) = 0``, ``theta'(1) = 0``: each pass gains one order in alpha; an order-j term
    has degree 2j in sigma, so truncating at degree ``2 (order + 1)`` loses only terms of
    higher order.
    """
    deg = 2 * (_SERIES_ORDER + 1)
    theta = Polynomial([0.0])
    for _ in range(_SERIES_ORDER):
        c, s = _cos_sin(theta, deg)
        g = gx * s - gy * c
        big_g = g.integ()
        theta = (big_g - big_g(1.0)).integ()
    return theta


def _cos_sin(theta: Polynomial, deg: int) -> tuple[Polynomial, Polynomial]:
    """Taylor series of cos and sin of a polynomial without constant term, truncated."""
    c, s, term = Polynomial([1.0]), Polynomial([0.0]), Polynomial([1.0])
    for j in range(1, _SERIES_ORDER + 2):
        term = Polynomial((term * theta).coef[:deg + 1]) / j
        if j % 2:
            s = s + (-1.0) ** ((j - 1) // 2) * term
        else:
            c = c + (-1.0) ** (j // 2) * term
    return c, s


def _solve(length: float, EI: float, fx: float, fy: float) -> dict[str, Any]:
    """Solve the tip equation; return the parameters of the reduced solution."""
    P = math.hypot(fx, fy)
    alpha = P / EI * length * length
    if not math.isfinite(alpha):
        raise ValueError(f"alpha = |F| L^2 / EI overflows (|F| = {P:.3g}, L = {length:.3g}, "
                         f"EI = {EI:.3g}): supported are alpha <= {ALPHA_MAX:g}")
    base: dict[str, Any] = {"alpha": alpha, "P": P, "lambda": math.sqrt(P / EI)}
    if P == 0.0:
        return {**base, "kind": "straight", "force_angle": 0.0, "psi0": float("nan"), "k": 0.0}
    phiF = math.atan2(fy, fx)
    base["force_angle"] = phiF
    if fy == 0.0:
        if fx > 0.0:  # axial tension: straight, psi = pi
            return {**base, "kind": "straight", "psi0": math.pi, "k": 1.0}
        if alpha < _EULER:  # axial compression below the Euler load: straight, psi = 0
            return {**base, "kind": "straight", "psi0": 0.0, "k": 0.0}
        raise ValueError(
            f"purely axial compression with alpha = P L^2/EI = {alpha:.6g} >= pi^2/4 "
            f"= {_EULER:.6g} (Euler buckling load) is not supported: the fundamental "
            "branch bifurcates there. Supported: axial compression with alpha < pi^2/4, "
            f"or any non-axial force with alpha <= {ALPHA_MAX:g}."
        )
    if alpha > ALPHA_MAX:
        raise ValueError(
            f"alpha = P L^2/EI = {alpha:.6g} is not supported: supported are non-axial "
            f"forces with 0 < alpha <= {ALPHA_MAX:g} (fundamental branch), axial tension "
            "of any size and axial compression with alpha < pi^2/4."
        )
    # psi0 = -beta wrapped to (-pi, pi], beta = phiF + pi the direction of -F.
    # phiF in (-pi, pi) \ {0} here, so psi0 = pi - phiF for phiF > 0 (in (0, pi)) and
    # -pi - phiF for phiF < 0 (in (-pi, 0)).
    psi0 = math.pi - phiF if phiF > 0.0 else -math.pi - phiF
    sigma = 1.0 if psi0 > 0.0 else -1.0
    a0 = abs(psi0)  # reduced clamp angle in (0, pi)
    if alpha < ALPHA_SERIES:
        theta = _series(fx / EI * length * length, fy / EI * length * length)
        return {**base, "kind": "series", "psi0": psi0, "theta": theta,
                "k": math.sin(0.5 * (a0 + abs(float(theta(1.0)))))}
    lamL = math.sqrt(alpha)
    s0 = math.sin(0.5 * a0)

    def params(t: float) -> tuple[float, float, float, float]:
        k = math.sin(0.5 * (a0 + t))
        kp = math.cos(0.5 * (a0 + t))  # complementary modulus, accurate near k = 1
        # k cos(phi0) = sqrt(k^2 - s0^2) = sqrt(sin(a0 + t/2) sin(t/2))  (no cancellation)
        kc = math.sqrt(max(math.sin(a0 + 0.5 * t) * math.sin(0.5 * t), 0.0))
        phi0 = math.atan2(s0, kc)
        return k, kp, kc, phi0

    def g(t: float) -> float:
        k, kp, _, phi0 = params(t)
        return float(ellipkm1(kp * kp) - ellipkinc(phi0, k * k)) - lamL

    # g(0+) = -lamL < 0 and g -> +inf as t -> pi - a0 (K(m) -> inf while F(phi0|m)
    # stays finite since phi0 -> a0/2 < pi/2), so (0, pi - a0) is a valid bracket.
    lo, hi = 0.0, math.pi - a0
    ghi = g(hi)
    for _ in range(64):  # step off t = pi - a0 by ulps if K evaluates to inf there
        if math.isfinite(ghi):
            break
        hi = math.nextafter(hi, 0.0)
        ghi = g(hi)
    if not (math.isfinite(ghi) and ghi > 0.0):  # cannot happen for alpha <= ALPHA_MAX
        raise ValueError(f"elastica: no bracket for alpha = {alpha:.6g} (load too large)")
    t = brentq(g, lo, hi, xtol=1e-300, rtol=4 * np.finfo(float).eps, maxiter=200)
    k, kp, kc, phi0 = params(t)
    return {
        **base,
        "kind": "bent",
        "psi0": psi0,
        "sigma": sigma,
        "a0": a0,
        "t": t,
        "k": k,
        "kp": kp,
        "kc": kc,
        "phi0": phi0,
        "F0": float(ellipkinc(phi0, k * k)),
        "E0": float(ellipeinc(phi0, k * k)),
    }


def _to_global(
    xi: NDArray[np.float64], eta: NDArray[np.float64], psi0: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    # r = xi e1 + eta e2, e1 = (cos beta, sin beta), beta = -psi0
    c, s = math.cos(psi0), math.sin(psi0)
    return xi * c + eta * s, -xi * s + eta * c


def elastica_tip(
    length: float, EI: float, force: tuple[float, float], branch: int = 0
) -> dict[str, Any]:
    """Tip of the planar elastica cantilever under a dead tip force (closed form).

    Parameters
    ----------
    length : float
        Rod length ``L`` (length units), > 0.
    EI : float
        Bending stiffness (force x length^2), > 0.
    force : tuple of float, shape (2,)
        Dead tip force ``(Fx, Fy)`` in global components (force units).
    branch : int, optional
        Only ``0`` (the fundamental branch, connected to the straight rod as the
        load grows from zero) is supported.

    Returns
    -------
    dict
        ``"tip"`` : ndarray, shape (2,) -- tip position ``(x(L), y(L))`` (length).
        ``"tip_angle"`` : float -- ``theta(L)`` (rad).
        ``"alpha"`` : float -- load parameter ``|F| L^2 / EI`` (dimensionless).
        ``"root_moment"`` : float -- ``EI theta'(0)`` (force x length).
        ``"root_curvature"`` : float -- ``theta'(0)`` (1 / length).
        ``"k"`` : float -- elliptic modulus ``sin(psi(L) / 2)`` (``m = k^2``).
        ``"psi0"`` : float -- ``psi(0) = -(direction of -F)`` wrapped to
        ``(-pi, pi]`` (rad; nan for ``F = 0``).
        ``"force_angle"`` : float -- direction of ``F`` from +x (rad).
        ``"straight"`` : bool -- whether the solution is the straight rod.

    Raises
    ------
    ValueError
        For invalid inputs, ``branch != 0``, axial compression at or beyond the
        Euler load ``alpha >= pi^2/4``, or a non-axial load with
        ``alpha > ALPHA_MAX``.
    """
    length, EI, fx, fy = _check_inputs(length, EI, force, branch)
    sol = _solve(length, EI, fx, fy)
    out: dict[str, Any] = {
        "alpha": sol["alpha"],
        "force_angle": sol["force_angle"],
        "psi0": sol["psi0"],
        "k": sol["k"],
    }
    if sol["kind"] == "straight":
        out.update(
            tip=np.array([length, 0.0]),
            tip_angle=0.0,
            root_moment=0.0,
            root_curvature=0.0,
            straight=True,
        )
        return out
    if sol["kind"] == "series":
        theta = sol["theta"]
        c, sn = _cos_sin(theta, 2 * (_SERIES_ORDER + 1))
        kappa0 = float(theta.deriv()(0.0)) / length
        out.update(tip=length * np.array([float(c.integ()(1.0)), float(sn.integ()(1.0))]),
                   tip_angle=float(theta(1.0)), root_moment=EI * kappa0,
                   root_curvature=kappa0, straight=False)
        return out
    lam, k, sigma = sol["lambda"], sol["k"], sol["sigma"]
    xi = (2.0 * (float(ellipeinc(0.5 * math.pi, k * k)) - sol["E0"]) - lam * length) / lam
    eta = sigma * 2.0 * sol["kc"] / lam
    x, y = _to_global(np.array(xi), np.array(eta), sol["psi0"])
    kappa0 = sigma * 2.0 * lam * sol["kc"]
    out.update(
        tip=np.array([float(x), float(y)]),
        tip_angle=sigma * sol["t"],
        root_moment=EI * kappa0,
        root_curvature=kappa0,
        straight=False,
    )
    return out


def elastica_shape(
    length: float, EI: float, force: tuple[float, float], s: ArrayLike, branch: int = 0
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Shape of the planar elastica cantilever at given arc lengths (closed form).

    Parameters
    ----------
    length : float
        Rod length ``L`` (length units), > 0.
    EI : float
        Bending stiffness (force x length^2), > 0.
    force : tuple of float, shape (2,)
        Dead tip force ``(Fx, Fy)`` in global components (force units).
    s : array_like, shape (n,) or scalar
        Arc lengths in ``[0, L]`` (length units).
    branch : int, optional
        Only ``0`` (the fundamental branch) is supported.

    Returns
    -------
    x, y : ndarray, shape of ``s``
        Position of the centreline at ``s`` (length units).
    theta : ndarray, shape of ``s``
        Tangent angle from +x at ``s`` (rad).

    Raises
    ------
    ValueError
        As :func:`elastica_tip`, or if some ``s`` lies outside ``[0, L]``.
    """
    length, EI, fx, fy = _check_inputs(length, EI, force, branch)
    s_arr = np.asarray(s, dtype=float)
    if not np.all(np.isfinite(s_arr)) or np.any(s_arr < 0.0) or np.any(s_arr > length):
        raise ValueError(f"arc lengths s must lie in [0, L] = [0, {length:g}]")
    sol = _solve(length, EI, fx, fy)
    if sol["kind"] == "straight":
        return s_arr.copy(), np.zeros_like(s_arr), np.zeros_like(s_arr)
    if sol["kind"] == "series":
        theta = sol["theta"]
        c, sn = _cos_sin(theta, 2 * (_SERIES_ORDER + 1))
        sigma_s = s_arr / length
        return (length * c.integ()(sigma_s), length * sn.integ()(sigma_s),
                np.asarray(theta(sigma_s), dtype=float))
    lam, k, sigma = sol["lambda"], sol["k"], sol["sigma"]
    m = k * k
    u = lam * s_arr + sol["F0"]
    sn, cn, dn, ph = ellipj(u, m)
    # sin(psi/2) = k sn, cos(psi/2) = dn (> 0): atan2 stays accurate near psi = pi
    psi = 2.0 * np.arctan2(k * sn, dn)
    theta = sigma * (psi - sol["a0"])
    xi = (2.0 * (ellipeinc(ph, m) - sol["E0"]) - lam * s_arr) / lam
    eta = sigma * 2.0 * (sol["kc"] - k * cn) / lam
    x, y = _to_global(xi, eta, sol["psi0"])
    return np.asarray(x, dtype=float), np.asarray(y, dtype=float), np.asarray(theta, dtype=float)
