"""Curvature of a measured planar centreline by filter-based input reconstruction.

The paper treats the inverse rod problem as state estimation with an unknown input
(Gillijns & De Moor, Automatica 43, 2007; Kitanidis, Automatica 23, 1987). Here the
kinematics of the centreline along the arc length is the state-space model and the
curvature is the input:

    x' = cos(theta),   y' = sin(theta),   theta' = kappa,

with the clamp at ``points[0]`` and the tangent ``theta0`` (default +x) at ``s[0]`` known.
Two reconstructions are provided, both with a pass over the whole rod:

``method="kalman"`` (default)
    The curvature gets a random-walk prior (``prior="rw"``: ``kappa' = w``) or an
    integrated random walk (``prior="irw"``, default: ``kappa'' = w``) and joins the state.
    The positions are measured directly (independent Gaussian noise of standard deviation
    ``noise`` on each coordinate; the clamp is exact). One step of the kinematics is
    integrated exactly for the polynomial tangent angle of the step with 4-point
    Gauss-Legendre quadrature (the arc step when ``kappa`` is constant) and linearised about
    the current estimate; the process noise of a step is the exact covariance of the
    linearised model, including the tangential effect of the noise (kernels integrated by
    quadrature). A Kalman filter with a diffuse (flat) prior on the unknown clamp curvature
    (de Jong's augmented filter) and a modified Bryson-Frazier fixed-interval smoother give the
    estimate and its covariance, and the linearisation is repeated about the smoothed
    trajectory until the curvature stops changing (an iterated extended Kalman smoother, i.e.
    Gauss-Newton on the posterior mode; a step that lowers the likelihood is halved). The
    prior's intensity ``lambda`` (process noise relative to the measurement noise, lengths in
    units of the mean station spacing) maximises the exact diffuse marginal likelihood over the
    bounded grid ``10^-8 .. 10^12`` (decades, then tenths of a decade about the best, searched
    again after the first re-linearisation). With ``noise=None`` the measurement variance is
    profiled out of that likelihood (its maximum-likelihood value for every ``lambda``), so
    the noise and the smoothing are estimated together from the data. Where the passes do not
    converge (seen with ``prior="rw"`` and a given noise on strongly bent shapes, and on
    noise-free data with very uneven stations) a RodWarning says so.
    The random walk is the weaker prior: one step assumes constant curvature, so its error is
    several times the irw one (see the tests).

``method="gdm"``
    The Gillijns-De Moor unbiased minimum-variance input and state estimator, with no prior
    on the curvature at all. The measurements are the chord angles ``phi_k`` between
    neighbouring points, read as the tangent angle at the chord midpoints ``m_k`` (exact for
    a circular arc; O(h^2 kappa') otherwise), so the state lives on the midpoints and
    ``theta(m_{k+1}) = theta(m_k) + l_k kappa``: the input reaches the output in one step
    (``C G = l_k != 0``) and the system has no invariant zeros. The chord-angle noise is
    handled exactly to first order: a chord angle depends on the errors of both end points,
    so neighbouring chord angles are correlated (correlation about -1/2); the point errors
    ``dp_k, dp_{k-1}`` are carried as states (process noise of variance ``noise^2``) and the
    measurement ``phi_k = theta(m_k) + n_k . (dp_k - dp_{k-1}) / c_k`` is noise-free in that
    augmented model (``n_k``, ``c_k``: normal and length of the measured chord). The
    estimated input on ``[m_k, m_{k+1}]`` is the curvature at station ``s_k``; the two end
    stations are linear extrapolations. Smoother pass: with an unconstrained input every
    chord angle is the only measurement of its own midpoint tangent, so later measurements
    carry no information about earlier states and the fixed-interval smoother equals the
    filter (the test suite checks the filter against the batch generalised-least-squares
    solution over the whole rod, which *is* the fixed-interval estimate). The result is an
    unbiased finite difference of the chord angles with an honest error bar; being
    unregularised it is noisier than the smoothing estimate (see the tests for ratios). The
    tangent at a station is ``theta(m_k) + (h_k / 2) kappa_k`` (O(h^2 kappa') accurate).
    With ``noise=None`` the noise is the maximum-likelihood value of the kalman model.

The naive one-step GDM with positions alone (``measurement="positions"``) is refused with a
ValueError: with the one-step (first-order) kinematics ``x_{k+1} = x_k + h cos(theta_k)``,
``theta_{k+1} = theta_k + h kappa_k`` the curvature reaches the positions only two stations
later, ``C G = 0``, and the unbiased one-step estimator does not exist. (With the exact arc
step ``C G = (h^2/2) n`` is not zero, but the positions then have an invariant zero at
``z = -1``, the sampling zero of a relative-degree-two system: the estimator exists but its
error grows without bound along the rod; the chord-angle model avoids both.)
"""

from __future__ import annotations

import logging
import math
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._checks import RodWarning

__all__ = [
    "FilterResult",
    "GDMResult",
    "curvature_by_filter",
    "gdm_filter",
    "planar_step",
    "reconstruct_curvature",
]

logger = logging.getLogger(__name__)

_METHODS = ("kalman", "gdm")
_PRIORS = {"rw": 1, "irw": 2}
_MEASUREMENTS = ("tangent", "positions")
_GL_X, _GL_W = np.polynomial.legendre.leggauss(4)  # the kinematic step
_GQ_X, _GQ_W = np.polynomial.legendre.leggauss(6)  # the process-noise kernels
_LOG10_LAMBDA_BOUNDS = (-8.0, 12.0)
_COARSE_STEP, _FINE_STEP = 1.0, 0.1
_STAT_TOL = 0.05  # linearisation converged: kappa moves by < 5% of its median std
_WARM_LOG10_LAMBDA = -4.0  # stiff prior of the warm-up pass
_LL_DROP = 1.0  # a pass that lowers the log-likelihood by more than this is halved
_MAX_HALVINGS = 6


@dataclass
class FilterResult:
    """A reconstructed curvature along a measured planar centreline.

    Attributes
    ----------
    s : ndarray of shape (n,)
        Arc length of the stations (length units).
    kappa : ndarray of shape (n,)
        Curvature ``dtheta/ds`` at the stations (1/length; positive turns towards +y).
    kappa_std : ndarray of shape (n,)
        The estimator's own standard deviation of ``kappa`` (1/length).
    theta : ndarray of shape (n,)
        Tangent angle from +x at the stations (rad).
    theta_std : ndarray of shape (n,)
        Its standard deviation (rad).
    method : str
        ``"kalman-irw"``, ``"kalman-rw"`` or ``"gdm-tangent"``.
    noise : float
        Standard deviation of the coordinates used (length units).
    noise_estimated : bool
        True when ``noise`` was estimated from the data.
    hyper : dict
        The chosen hyper-parameters (``lambda``, ``q``, ``log10_lambda`` for kalman).
    log_likelihood : float or None
        The diffuse log marginal likelihood of the positions at the chosen hyper-parameters
        (kalman; None for gdm, whose input is unconstrained).
    iterations : int
        Linearisation passes (kalman) or 1 (gdm).
    """

    s: np.ndarray
    kappa: np.ndarray
    kappa_std: np.ndarray
    theta: np.ndarray
    theta_std: np.ndarray
    method: str
    noise: float
    noise_estimated: bool
    hyper: dict[str, Any] = field(default_factory=dict)
    log_likelihood: float | None = None
    iterations: int = 1


@dataclass
class GDMResult:
    """Output of :func:`gdm_filter` over ``N`` steps (state size m, input size p).

    Attributes
    ----------
    x : ndarray of shape (N + 1, m)
        State estimates ``x_{k|k}`` (row 0 is the initial state).
    P : ndarray of shape (N + 1, m, m)
        Their error covariances.
    d : ndarray of shape (N, p)
        Input estimates: row k is ``d_k``, the input of step k -> k+1, estimated at k+1.
    Pd : ndarray of shape (N, p, p)
        Input error covariances.
    Pd_lag : ndarray of shape (N - 1, p, p)
        ``cov(d_k error, d_{k-1} error)`` for k = 1..N-1.
    Pxd_prev : ndarray of shape (N, m, p)
        ``cov(x_{k+1} error, d_k error)`` (state after the step that estimated ``d_k``).
    Pxd_next : ndarray of shape (N, m, p)
        ``cov(x_k error, d_k error)`` (state before that step).
    """

    x: np.ndarray
    P: np.ndarray
    d: np.ndarray
    Pd: np.ndarray
    Pd_lag: np.ndarray
    Pxd_prev: np.ndarray
    Pxd_next: np.ndarray


# --------------------------------------------------------------------------- input checks


def _check_s(s: Any) -> np.ndarray:
    arr = np.asarray(s, dtype=float)
    if arr.ndim != 1 or arr.size < 5:
        raise ValueError(f"s must be a 1-D array of at least 5 stations, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError("s must be finite (no NaN or inf)")
    if not np.all(np.diff(arr) > 0):
        raise ValueError("s must be strictly increasing (stations ordered from the clamp)")
    return arr


def _check_points(points: Any, n: int) -> np.ndarray:
    arr = np.asarray(points, dtype=float)
    if arr.ndim != 2 or arr.shape[0] != n or arr.shape[1] not in (2, 3):
        raise ValueError(f"points must have shape ({n}, 2) or ({n}, 3), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError("points must be finite (no NaN or inf)")
    xy = arr[:, :2]
    if arr.shape[1] == 3:
        extent = float(np.max(np.ptp(xy, axis=0)))
        off = float(np.max(np.abs(arr[:, 2] - arr[0, 2])))
        if off > 0.01 * max(extent, 1e-300):
            raise ValueError(
                f"points must lie in the x-y plane (|z - z0| <= 1% of the extent); the largest "
                f"out-of-plane offset is {off:.3g} of extent {extent:.3g}: use a 3-D inversion")
    return np.array(xy)


def _check_noise(noise: Any) -> float | None:
    if noise is None:
        return None
    val = float(noise)
    if not (math.isfinite(val) and val > 0):
        raise ValueError(f"noise must be None (estimate it) or a finite number > 0, got {noise!r}")
    return val


# --------------------------------------------------------------------------- kinematics


def planar_step(theta: Any, kappa: Any, dkappa: Any, h: Any) -> tuple[np.ndarray, np.ndarray]:
    """Displacement over one step of a centreline whose tangent angle is quadratic in s.

    Along the step ``theta(t) = theta + kappa t + dkappa t^2 / 2`` for ``0 <= t <= h`` and the
    displacement is ``integral_0^h (cos theta(t), sin theta(t)) dt``, evaluated with 4-point
    Gauss-Legendre quadrature (error below ``6e-10 h (|kappa| h)^8`` for constant kappa; with
    ``dkappa = 0`` this is the arc step of constant curvature).

    Parameters
    ----------
    theta, kappa, dkappa, h : array_like, broadcastable to shape (N,)
        Angle at the start (rad), curvature (1/length), its derivative (1/length^2) and the
        step length (length).

    Returns
    -------
    dp : ndarray of shape (N, 2)
        Displacement (length).
    jac : ndarray of shape (N, 2, 3)
        Its derivatives with respect to ``(theta, kappa, dkappa)``.
    """
    th, k, dk, hh = np.broadcast_arrays(*(np.atleast_1d(np.asarray(a, dtype=float))
                                          for a in (theta, kappa, dkappa, h)))
    t = 0.5 * hh[:, None] * (1.0 + _GL_X[None, :])
    w = 0.5 * hh[:, None] * _GL_W[None, :]
    ang = th[:, None] + k[:, None] * t + 0.5 * dk[:, None] * t * t
    c, sn = np.cos(ang), np.sin(ang)
    dp = np.stack([(w * c).sum(1), (w * sn).sum(1)], axis=1)
    basis = np.stack([np.ones_like(t), t, 0.5 * t * t], axis=-1)  # d ang / d (theta, k, dk)
    jac = np.stack([np.einsum("ni,nij->nj", -w * sn, basis),
                    np.einsum("ni,nij->nj", w * c, basis)], axis=1)
    return dp, jac


def _chord_angles(points: np.ndarray, theta0: float) -> tuple[np.ndarray, np.ndarray,
                                                              np.ndarray]:
    """Unwrapped chord angles (n-1,), chord lengths (n-1,) and unit normals (n-1, 2)."""
    d = np.diff(points, axis=0)
    c = np.hypot(d[:, 0], d[:, 1])
    if np.any(c <= 0):
        raise ValueError("points must not repeat: two neighbouring points coincide")
    phi = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    phi += 2 * np.pi * np.round((theta0 - phi[0]) / (2 * np.pi))
    normal = np.stack([-d[:, 1], d[:, 0]], axis=1) / c[:, None]
    return phi, c, normal


# --------------------------------------------------------------------------- kalman (rw / irw)


def _process_noise(theta: np.ndarray, kappa: np.ndarray, dkappa: np.ndarray, h: np.ndarray,
                   order: int) -> np.ndarray:
    """Covariance of one step's state noise for unit white noise on the order-th kappa derivative.

    Every noise component is ``integral_0^h W(tau) k_i(tau) dtau`` with the kernels
    ``(h - tau)^i / i!`` for the kappa derivatives, ``(h - tau)^order / order!`` for theta and
    ``g(tau) = integral_tau^h n(t) (t - tau)^order / order! dt`` for the position, where n(t)
    is the normal of the nominal tangent inside the step (so the tangential effect of the
    noise, of relative size kappa h, is kept). ``Q_ij = integral_0^h k_i k_j dtau`` by
    6-point Gauss-Legendre quadrature in tau and in t. Returns shape (N, 3 + order, 3 + order)
    in the state order (x, y, theta, kappa[, dkappa]).
    """
    xg, wg = _GQ_X, _GQ_W
    hh = h[:, None]
    tau = 0.5 * hh * (1.0 + xg[None, :])  # (N, q)
    wtau = 0.5 * hh * wg[None, :]
    span = hh - tau  # (N, q)
    t = tau[:, :, None] + 0.5 * span[:, :, None] * (1.0 + xg[None, None, :])  # (N, q, q)
    wt = 0.5 * span[:, :, None] * wg[None, None, :]
    ang = theta[:, None, None] + kappa[:, None, None] * t + 0.5 * dkappa[:, None, None] * t * t
    ker_t = (t - tau[:, :, None]) ** order / math.factorial(order) * wt
    m = 3 + order
    k = np.empty((h.size, m, xg.size))
    k[:, 0] = np.sum(-np.sin(ang) * ker_t, axis=2)
    k[:, 1] = np.sum(np.cos(ang) * ker_t, axis=2)
    k[:, 2] = span ** order / math.factorial(order)
    for i in range(order):  # state index 2 + order - i holds the (order - 1 - i)-th derivative
        k[:, 2 + order - i] = span ** i / math.factorial(i)
    k *= np.sqrt(wtau)[:, None, :]
    return k @ k.transpose(0, 2, 1)


def _linearise(nominal: np.ndarray, h: np.ndarray, order: int, hbar: float
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Affine model ``z_k = F_k z_{k-1} + u_k + w_k`` about a nominal trajectory.

    State ``z = (x, y, theta, kappa[, dkappa])`` (size 3 + order). ``nominal`` has shape
    (n, 3 + order). The process noise is white noise on the order-th derivative of kappa with
    spectral density ``hbar^-(2 order + 3)`` (lambda = 1, unit noise variance), see
    :func:`_process_noise`. Returns F (N, m, m), u (N, m), Q (N, m, m) with N = n - 1.
    """
    m = 3 + order
    z = nominal[:-1]
    th, k = z[:, 2], z[:, 3]
    dk = z[:, 4] if order == 2 else np.zeros_like(k)
    dp, jac = planar_step(th, k, dk, h)
    nsteps = h.size
    F = np.zeros((nsteps, m, m))
    F[:, 0, 0] = F[:, 1, 1] = 1.0
    F[:, 0:2, 2:m] = jac[:, :, :order + 1]
    F[:, 2, 2] = 1.0
    F[:, 2, 3] = h
    F[:, 3, 3] = 1.0
    if order == 2:
        F[:, 2, 4] = 0.5 * h * h
        F[:, 3, 4] = h
        F[:, 4, 4] = 1.0
    fz = z.copy()
    fz[:, 0:2] += dp
    fz[:, 2] = th + k * h + 0.5 * dk * h * h
    if order == 2:
        fz[:, 3] = k + dk * h
    u = fz - np.einsum("nij,nj->ni", F, z)
    Q = _process_noise(th, k, dk, h, order) / hbar ** (2 * order + 3)
    return F, u, Q


@dataclass
class _Forward:
    """Output of :func:`_forward` for B prior intensities (nd diffuse unknowns)."""

    logdet: np.ndarray  # (B,) sum of log det S_k
    W: np.ndarray  # (B, 1 + nd, 1 + nd) sum of E_k' S_k^-1 E_k
    store: dict[str, np.ndarray]  # per step, all B: Z, P (stations), K, Si, E


def _forward(F: np.ndarray, u: np.ndarray, Q: np.ndarray, lam: np.ndarray, y: np.ndarray,
             x0: np.ndarray, X0: np.ndarray) -> _Forward:
    """Batched augmented (diffuse) Kalman filter over B prior intensities, unit noise.

    The measurements ``y_k`` (k = 1..N) are the positions (the first two state components)
    with identity covariance; the initial state is ``x0 + X0 beta`` with beta diffuse
    (de Jong's augmented filter). ``Z = [x, X]`` carries the estimate for ``beta = 0`` and its
    sensitivity to beta; ``E = [v, -V]`` are the innovations and their sensitivity. Only the
    recursion runs step by step; the likelihood sums are formed afterwards.
    """
    B, m, nd = lam.size, x0.size, X0.shape[1]
    N = y.shape[0]
    Z = np.broadcast_to(np.concatenate([x0[:, None], X0], axis=1), (B, m, 1 + nd)).copy()
    P = np.zeros((B, m, m))
    FT = F.transpose(0, 2, 1)
    lQ = lam[None, :, None, None] * Q[:, None]
    Yaug = np.zeros((N, 1, 2, 1 + nd))
    Yaug[:, 0, :, 0] = y
    Uaug = np.zeros((N, 1, m, 1 + nd))
    Uaug[:, 0, :, 0] = u
    Zs, Ps, Ks, Sis, Es, dets = [Z], [P], [], [], [], []
    for k in range(N):
        Z = F[k] @ Z + Uaug[k]
        P = F[k] @ P @ FT[k] + lQ[k]
        a, b, c = P[:, 0, 0] + 1.0, P[:, 0, 1], P[:, 1, 1] + 1.0
        det = a * c - b * b
        Si = np.empty((B, 2, 2))
        Si[:, 0, 0], Si[:, 1, 1], Si[:, 0, 1], Si[:, 1, 0] = c, a, -b, -b
        Si /= det[:, None, None]
        PHt = P[:, :, :2]
        K = PHt @ Si
        E = Yaug[k] - Z[:, :2, :]
        Z = Z + K @ E
        P = P - K @ PHt.transpose(0, 2, 1)
        P = 0.5 * (P + P.transpose(0, 2, 1))
        Zs.append(Z)
        Ps.append(P)
        Ks.append(K)
        Sis.append(Si)
        Es.append(E)
        dets.append(det)
    st = {"Z": np.stack(Zs), "P": np.stack(Ps), "K": np.stack(Ks), "Si": np.stack(Sis),
          "E": np.stack(Es)}
    det_all = np.stack(dets)  # (N, B)
    E_all = st["E"]
    W = (E_all.transpose(0, 1, 3, 2) @ (st["Si"] @ E_all)).sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        logdet = np.where(np.all(det_all > 0, axis=0), np.log(np.abs(det_all)).sum(axis=0),
                          np.nan)  # nan: the filter lost positive definiteness (excluded)
    return _Forward(logdet, W, st)


def _loglik(fw: _Forward, n_obs: int, sigma: float | None) -> tuple[np.ndarray, np.ndarray]:
    """Diffuse log-likelihood (B,) and the noise variance used (B,).

    With ``sigma`` None the variance is profiled out: ``sigma^2 = RSS / (n_obs - nd)``.
    """
    nd = fw.W.shape[1] - 1
    Sb = fw.W[:, 1:, 1:]
    sb = -fw.W[:, 1:, 0]
    resid = fw.W[:, 0, 0] - np.einsum("bi,bi->b", sb, np.linalg.solve(Sb, sb[..., None])[..., 0])
    sign_b, logdet_b = np.linalg.slogdet(Sb)
    ok = np.isfinite(fw.logdet) & (sign_b > 0) & (resid > 0)
    resid = np.where(ok, resid, 1.0)
    dof = n_obs - nd
    if sigma is None:
        var = resid / dof
        ll = -0.5 * (dof * (math.log(2 * math.pi) + np.log(var) + 1.0) + fw.logdet + logdet_b)
    else:
        var = np.full_like(resid, sigma * sigma)
        ll = -0.5 * (dof * (math.log(2 * math.pi) + np.log(var)) + fw.logdet + logdet_b
                     + resid / var)
    return np.where(ok, ll, -np.inf), var


def _smooth(F: np.ndarray, fw: _Forward, b: int) -> tuple[np.ndarray, np.ndarray]:
    """Modified Bryson-Frazier fixed-interval smoother of member b of the augmented filter.

    Returns the smoothed states (n, m), with the diffuse initial unknowns at their GLS values,
    and their covariance (n, m, m) in units of the noise variance, including the uncertainty
    of those unknowns.
    """
    st = fw.store
    Z, Pf = st["Z"][:, b], st["P"][:, b]
    K, Si, E = st["K"][:, b], st["Si"][:, b], st["E"][:, b]
    N, m = K.shape[0], Pf.shape[1]
    # backward recursion for the adjoints after station k: lam_k = -b_k + A_k' lam_{k+1},
    # Lam_k = D_k + A_k' Lam_{k+1} A_k with A = (I - K H) F, b = F' H' S^-1 E, D = F' H' S^-1 H F
    HF = F[:, :2, :]
    A = F - K @ HF
    bvec = HF.transpose(0, 2, 1) @ (Si @ E)
    D = HF.transpose(0, 2, 1) @ Si @ HF
    AT = A.transpose(0, 2, 1)
    lam = np.zeros((N + 1, m, Z.shape[2]))
    Lam = np.zeros((N + 1, m, m))
    for k in range(N - 1, -1, -1):
        lam[k] = AT[k] @ lam[k + 1] - bvec[k]
        Lam[k] = D[k] + AT[k] @ Lam[k + 1] @ A[k]
    Zs = Z - Pf @ lam
    Ps = Pf - Pf @ Lam @ Pf
    W = fw.W[b]
    Sb_inv = np.linalg.inv(W[1:, 1:])
    beta = Sb_inv @ (-W[1:, 0])
    Xs = Zs[:, :, 1:]
    zs = Zs[:, :, 0] + Xs @ beta
    cov = Ps + Xs @ Sb_inv @ Xs.transpose(0, 2, 1)
    return zs, cov


def _initial_nominal(s: np.ndarray, points: np.ndarray, theta0: float, order: int
                     ) -> np.ndarray:
    """Nominal trajectory from the data: chord angles interpolated to the stations."""
    phi, _, _ = _chord_angles(points, theta0)
    mid = 0.5 * (s[1:] + s[:-1])
    theta = np.interp(s, np.concatenate([[s[0]], mid]), np.concatenate([[theta0], phi]))
    theta[-1] = phi[-1] + (phi[-1] - phi[-2]) * (s[-1] - mid[-1]) / (mid[-1] - mid[-2])
    nom = np.zeros((s.size, 3 + order))
    nom[:, :2] = points
    nom[:, 2] = theta
    # curvature 0: a finite difference of noisy chord angles over short steps is no guide
    return nom


def _kalman(s: np.ndarray, points: np.ndarray, sigma: float | None, order: int,
            theta0: float, max_iter: int, rtol: float, log_lam: float | None = None
            ) -> FilterResult:
    """Iterated extended Kalman smoother with the prior intensity chosen by likelihood.

    Passes: (0) one warm-up pass with a stiff prior (``lambda = 1e-4``) about the nominal
    from the chord angles, a robust start for Gauss-Newton; (1) the likelihood over a coarse
    grid of decades within the bounds, then a fine grid (tenths of a decade) about its best;
    (2) the fine grid again about the re-linearised model (the coarse search again if the best
    is at its edge); (3...) re-linearise at that intensity until the curvature moves by less
    than the tolerance.
    """
    n = s.size
    m = 3 + order
    h = np.diff(s)
    hbar = float(np.mean(h))
    y = points[1:]
    n_obs = 2 * (n - 1)
    x0 = np.zeros(m)
    x0[:2] = points[0]
    x0[2] = theta0
    X0 = np.zeros((m, order))  # diffuse unknowns: kappa (and dkappa) at the clamp
    X0[3:, :] = np.eye(order)
    lo, hi = _LOG10_LAMBDA_BOUNDS

    def run(nominal: np.ndarray, grid: np.ndarray) -> tuple[np.ndarray, _Forward, np.ndarray,
                                                            np.ndarray]:
        F, u, Q = _linearise(nominal, h, order, hbar)
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            fw = _forward(F, u, Q, 10.0 ** grid, y, x0, X0)
            ll, var = _loglik(fw, n_obs, sigma)
        return F, fw, ll, var

    fixed = log_lam is not None
    nominal = _initial_nominal(s, points, theta0, order)
    if not fixed:
        F, fw, _, _ = run(nominal, np.array([_WARM_LOG10_LAMBDA]))
        nominal, _ = _smooth(F, fw, 0)
    fine = _FINE_STEP * np.arange(-9, 10)
    ref: dict[str, Any] | None = None  # the last accepted pass
    halvings = 0
    status = "max_iter"
    search = "fixed" if fixed else "coarse"  # the search of the next pass
    it = 0
    while it < max_iter:
        it += 1
        if search == "coarse":  # decades over the bounds, then tenths about the best
            coarse = np.linspace(lo, hi, round((hi - lo) / _COARSE_STEP) + 1)
            _, _, ll_c, _ = run(nominal, coarse)
            grid = _clip_grid(float(coarse[int(np.argmax(ll_c))]) + fine, lo, hi)
        elif search == "fine":
            grid = _clip_grid(log_lam + fine, lo, hi)
        else:
            grid = np.array([log_lam])
        F, fw, ll, var = run(nominal, grid)
        b = int(np.argmax(ll))
        if ref is None and not np.isfinite(ll[b]):
            raise RuntimeError("the marginal likelihood could not be evaluated at any prior "
                               "intensity (the filter lost positive definiteness)")
        if ref is not None and not ll[b] >= ref["ll"] - _LL_DROP:  # also catches nan/-inf
            if halvings == _MAX_HALVINGS:  # stalled: keep the last accepted pass
                status = "stalled"
                break
            halvings += 1  # the last Gauss-Newton step made things worse: take half of it
            nominal = 0.5 * (ref["nominal"] + nominal)
            continue
        halvings = 0
        at_bound = min(abs(grid[b] - lo), abs(grid[b] - hi)) < 1e-9
        settled = search == "fixed" or 0 < b < grid.size - 1 or at_bound
        search = "fixed" if search == "fixed" or settled else "coarse"
        if not fixed and it == 1:
            search = "fine"  # always look again once the model is re-linearised
        zs, cov = _smooth(F, fw, b)
        cur = {"nominal": nominal, "ll": float(ll[b]), "zs": zs, "cov": cov,
               "var": float(var[b]), "log_lam": float(grid[b])}
        log_lam = cur["log_lam"]
        if ref is not None:
            change = float(np.max(np.abs(zs[:, 3] - ref["zs"][:, 3])))
            std_k = np.sqrt(np.maximum(cov[:, 3, 3], 0.0) * cur["var"])
            tol = max(rtol * float(np.max(np.abs(zs[:, 3]))),
                      _STAT_TOL * float(np.median(std_k)))
            logger.debug("pass %d: max change of kappa %.3g (tol %.3g), log10 lambda %g", it,
                         change, tol, log_lam)
            if change <= tol and settled:
                ref = cur
                status = "converged"
                break
        ref = cur
        nominal = zs
    if status != "converged":
        warnings.warn(RodWarning(
            f"the curvature reconstruction did not converge ({status} after {it} "
            "linearisation passes): raise max_iter, fix log10_lambda lower, or check the "
            "stations and the points"), stacklevel=3)
    if ref is None:  # unreachable: the first pass is always accepted
        raise RuntimeError("no linearisation pass was accepted")
    zs, cov, log_lam, ll_b, var_b = ref["zs"], ref["cov"], ref["log_lam"], ref["ll"], ref["var"]
    if min(abs(log_lam - lo), abs(log_lam - hi)) < 1e-9:
        logger.info("prior intensity at the search bound 10^%g", log_lam)
    var_used = var_b
    std = np.sqrt(np.maximum(np.diagonal(cov, axis1=1, axis2=2), 0.0) * var_used)
    lam = 10.0 ** log_lam
    hyper = {"prior": "irw" if order == 2 else "rw", "log10_lambda": log_lam, "lambda": lam,
             "q": lam * var_used / hbar ** (2 * order + 3), "noise": math.sqrt(var_used)}
    return FilterResult(s=s.copy(), kappa=zs[:, 3].copy(), kappa_std=std[:, 3],
                        theta=zs[:, 2].copy(), theta_std=std[:, 2],
                        method=f"kalman-{hyper['prior']}", noise=math.sqrt(var_used),
                        noise_estimated=sigma is None, hyper=hyper,
                        log_likelihood=ll_b, iterations=it)


def _clip_grid(grid: np.ndarray, lo: float, hi: float) -> np.ndarray:
    return grid[(grid >= lo - 1e-9) & (grid <= hi + 1e-9)]


# --------------------------------------------------------------------------- GDM


def gdm_filter(A: np.ndarray, G: np.ndarray, C: np.ndarray, Q: np.ndarray, R: np.ndarray,
               y: np.ndarray, x0: np.ndarray, P0: np.ndarray, u: np.ndarray | None = None,
               *, rank_tol: float = 1e-10) -> GDMResult:
    """Gillijns-De Moor unbiased minimum-variance input and state filter (no feedthrough).

    Model, for steps k = 1..N::

        x_k = A_k x_{k-1} + u_k + G_k d_{k-1} + w_k,   y_k = C_k x_k + v_k,

    with ``w ~ N(0, Q_k)``, ``v ~ N(0, R_k)`` and the input ``d`` unknown and arbitrary
    (Gillijns & De Moor, Automatica 43 (2007) 111-116; equivalent to Kitanidis 1987).
    Each step: time update, ``d_{k-1} = M_k (y_k - C_k x_{k|k-1})`` with
    ``M = (F' Rt^-1 F)^-1 F' Rt^-1``, ``F = C_k G_k``, ``Rt = C P_{k|k-1} C' + R``, then the
    state update with gain ``K = P_{k|k-1} C' Rt^-1``. The covariances are propagated from the
    explicit error maps (valid for any gain). The step needs ``rank(C_k G_k) = p``.

    Parameters
    ----------
    A : ndarray of shape (N, m, m)
    G : ndarray of shape (N, m, p)
    C : ndarray of shape (N, r, m)
    Q : ndarray of shape (N, m, m)
    R : ndarray of shape (N, r, r)
    y : ndarray of shape (N, r)
    x0 : ndarray of shape (m,)
    P0 : ndarray of shape (m, m)
    u : ndarray of shape (N, m), optional
        Known affine term.
    rank_tol : float
        Relative singular-value tolerance of the rank test of ``C G`` (against
        ``|C|_F |G|_F``).

    Returns
    -------
    GDMResult

    Raises
    ------
    ValueError
        When ``C_k G_k`` does not have full column rank p: the input does not reach the
        measurement in one step and the one-step estimator does not exist.
    """
    N, m, p = G.shape
    if u is None:
        u = np.zeros((N, m))
    xs = np.zeros((N + 1, m))
    Ps = np.zeros((N + 1, m, m))
    ds = np.zeros((N, p))
    Pds = np.zeros((N, p, p))
    Pd_lag = np.zeros((max(N - 1, 0), p, p))
    Pxd_prev = np.zeros((N, m, p))
    Pxd_next = np.zeros((N, m, p))
    x, P = np.asarray(x0, float).copy(), np.asarray(P0, float).copy()
    xs[0], Ps[0] = x, P
    CG = C @ G
    sv = np.linalg.svd(CG, compute_uv=False)  # (N, min(r, p))
    scale = np.linalg.norm(C, axis=(1, 2)) * np.linalg.norm(G, axis=(1, 2))
    rank = np.sum(sv > rank_tol * np.maximum(scale, 1e-300)[:, None], axis=1)
    bad = np.flatnonzero(rank < p)
    if bad.size:
        raise ValueError(
            f"rank(C G) = {int(rank[bad[0]])} < {p} (the number of unknown inputs) at step "
            f"{int(bad[0]) + 1}: the unknown input does not reach the measurement in one step "
            "(C G = 0), so the one-step unbiased minimum-variance filter does not exist")
    eye = np.eye(m)
    for k in range(N):
        Ak, Gk, Ck, Fk = A[k], G[k], C[k], CG[k]
        xp = Ak @ x + u[k]
        Pp = Ak @ P @ Ak.T + Q[k]
        Rt = Ck @ Pp @ Ck.T + R[k]
        Rti = np.linalg.inv(Rt)
        FtRi = Fk.T @ Rti
        Pd = np.linalg.inv(FtRi @ Fk)
        M = Pd @ FtRi
        innov = y[k] - Ck @ xp
        d = M @ innov
        xstar = xp + Gk @ d
        K = Pp @ Ck.T @ Rti
        x_new = xstar + K @ (y[k] - Ck @ xstar)
        GMC = Gk @ M @ Ck
        IKC = eye - K @ Ck
        Le = IKC @ (eye - GMC)
        Lv = -IKC @ Gk @ M - K
        Pxd_next[k] = P @ Ak.T @ Ck.T @ M.T
        P_new = Le @ Pp @ Le.T + Lv @ R[k] @ Lv.T
        Pxd_prev[k] = Le @ Pp @ Ck.T @ M.T + Lv @ R[k] @ M.T
        if k > 0:
            Pd_lag[k - 1] = M @ Ck @ Ak @ Pxd_prev[k - 1]
        x, P = x_new, 0.5 * (P_new + P_new.T)
        xs[k + 1], Ps[k + 1], ds[k], Pds[k] = x, P, d, Pd
    return GDMResult(x=xs, P=Ps, d=ds, Pd=Pds, Pd_lag=Pd_lag, Pxd_prev=Pxd_prev,
                     Pxd_next=Pxd_next)


def _gdm_positions_model(s: np.ndarray, points: np.ndarray, theta0: float, sigma: float
                         ) -> None:
    """The naive one-step GDM on positions: first-order kinematics, positions measured.

    State (x, y, theta), input kappa, ``x_{k+1} = x_k + h cos(theta_k)``,
    ``theta_{k+1} = theta_k + h kappa_k``; ``C G = 0``, so :func:`gdm_filter` refuses.
    """
    h = np.diff(s)
    N = h.size
    th = _initial_nominal(s, points, theta0, 1)[:-1, 2]
    A = np.tile(np.eye(3), (N, 1, 1))
    A[:, 0, 2] = -h * np.sin(th)
    A[:, 1, 2] = h * np.cos(th)
    G = np.zeros((N, 3, 1))
    G[:, 2, 0] = h
    C = np.tile(np.eye(3)[:2], (N, 1, 1))
    R = np.tile(sigma * sigma * np.eye(2), (N, 1, 1))
    x0 = np.array([points[0, 0], points[0, 1], theta0])
    try:
        gdm_filter(A, G, C, np.zeros((N, 3, 3)), R, points[1:], x0, np.zeros((3, 3)))
    except ValueError as err:
        raise ValueError(
            f"method='gdm' with measurement='positions' is refused: {err}. The curvature "
            "reaches the positions only two stations later. Use measurement='tangent' "
            "(chord angles, C G != 0) or method='kalman' (random-walk prior on the "
            "curvature).") from err
    raise AssertionError("unreachable: the positions-only model always has C G = 0")


def _interp_weights(loc: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Linear interpolation/extrapolation from values at loc (N,) to s (n,).

    Returns the left index (n,) and the weight of the right neighbour (n,).
    """
    idx = np.clip(np.searchsorted(loc, s) - 1, 0, loc.size - 2)
    return idx, (s - loc[idx]) / (loc[idx + 1] - loc[idx])


def _gdm_tangent(s: np.ndarray, points: np.ndarray, sigma: float, theta0: float
                 ) -> FilterResult:
    n = s.size
    N = n - 1
    h = np.diff(s)
    phi, c, normal = _chord_angles(points, theta0)
    # state (theta(m_k), dp_k, dp_{k-1}); input on [m_{k-1}, m_k] (first step: [s_0, m_1])
    ell = np.concatenate([[0.5 * h[0]], 0.5 * (h[:-1] + h[1:])])
    A = np.zeros((N, 5, 5))
    A[:, 0, 0] = 1.0
    A[:, 3, 1] = A[:, 4, 2] = 1.0
    G = np.zeros((N, 5, 1))
    G[:, 0, 0] = ell
    Qm = np.zeros((N, 5, 5))
    Qm[:, 1, 1] = Qm[:, 2, 2] = sigma * sigma
    C = np.zeros((N, 1, 5))
    C[:, 0, 0] = 1.0
    C[:, 0, 1:3] = normal / c[:, None]
    C[:, 0, 3:5] = -normal / c[:, None]
    x0 = np.array([theta0, 0.0, 0.0, 0.0, 0.0])
    res = gdm_filter(A, G, C, Qm, np.zeros((N, 1, 1)), phi[:, None], x0, np.zeros((5, 5)))
    d = res.d[:, 0]
    mid = 0.5 * (s[1:] + s[:-1])
    loc = np.concatenate([[0.5 * (s[0] + mid[0])], 0.5 * (mid[:-1] + mid[1:])])
    idx, wb = _interp_weights(loc, s)
    wa = 1.0 - wb
    kappa = wa * d[idx] + wb * d[idx + 1]
    # the two-point rows need only the variances and the lag-one covariances of d
    var_d = res.Pd[:, 0, 0]
    cov_lag = res.Pd_lag[:, 0, 0]
    var_k = wa * wa * var_d[idx] + wb * wb * var_d[idx + 1] + 2 * wa * wb * cov_lag[idx]
    # tangent at the stations: theta(m_k) + (h_k / 2) * d_k (d_{N-1} at the tip)
    theta = np.empty(n)
    theta_var = np.empty(n)
    theta[0], theta_var[0] = theta0, 0.0
    th_m = res.x[1:, 0]
    var_m = res.P[1:, 0, 0]
    j = np.minimum(np.arange(1, n), N - 1)
    half = 0.5 * h
    cov_md = np.where(np.arange(1, n) <= N - 1, res.Pxd_next[np.minimum(np.arange(1, n), N - 1),
                                                             0, 0], 0.0)
    cov_md[-1] = res.Pxd_prev[N - 1, 0, 0]
    theta[1:] = th_m + half * d[j]
    theta_var[1:] = var_m + half * half * var_d[j] + 2 * half * cov_md
    return FilterResult(s=s.copy(), kappa=kappa, kappa_std=np.sqrt(np.maximum(var_k, 0.0)),
                        theta=theta, theta_std=np.sqrt(np.maximum(theta_var, 0.0)),
                        method="gdm-tangent", noise=sigma, noise_estimated=False,
                        hyper={"noise": sigma}, log_likelihood=None, iterations=1)


# --------------------------------------------------------------------------- front door


def reconstruct_curvature(s: Any, points: Any, *, noise: float | None = None,
                          method: str = "kalman", prior: str = "irw",
                          measurement: str = "tangent", theta0: float = 0.0,
                          log10_lambda: float | None = None, max_iter: int = 12,
                          rtol: float = 1e-6) -> FilterResult:
    """Curvature along a measured planar centreline by filter-based input reconstruction.

    Parameters
    ----------
    s : array_like of shape (n,)
        Arc length of the stations, strictly increasing, n >= 5 (not necessarily uniform);
        ``s[0]`` is the clamp.
    points : array_like of shape (n, 2) or (n, 3)
        Measured centreline (length units), planar in x-y; ``points[0]`` is the clamp and is
        taken as exact, the tangent there is ``theta0``.
    noise : float or None
        Standard deviation of each measured coordinate (length units, > 0). None estimates it
        by maximum (diffuse marginal) likelihood of the kalman model, jointly with the prior
        intensity.
    method : {"kalman", "gdm"}
        Random-walk prior + Kalman filter and smoother on the positions, or the
        Gillijns-De Moor unbiased minimum-variance input estimator (see the module notes).
    prior : {"irw", "rw"}
        kalman only: integrated random walk (kappa'' white) or random walk (kappa' white).
    measurement : {"tangent", "positions"}
        gdm only: chord angles (default) or positions, which is refused (C G = 0).
    theta0 : float
        Tangent angle at the clamp (rad), +x by default.
    log10_lambda : float or None
        kalman only: fix the prior intensity (dimensionless: process-noise spectral density
        ``q = lambda * noise^2 / h^(2 order + 3)`` with h the mean station spacing and order 2
        for irw, 1 for rw) instead of maximising the likelihood over
        ``[1e-8, 1e12]`` (a grid of decades, then tenths of a decade around the best).
    max_iter : int
        kalman only: maximum number of linearisation passes (>= 1).
    rtol : float
        kalman only: stop re-linearising when the curvature changes by less than
        ``rtol * max|kappa|`` or 5% of its median standard deviation.

    Returns
    -------
    FilterResult

    Raises
    ------
    ValueError
        Bad input (fewer than 5 stations, unordered s, NaN, wrong shapes, non-planar points,
        bad option), or ``method="gdm", measurement="positions"`` (C G = 0).
    """
    s_arr = _check_s(s)
    pts = _check_points(points, s_arr.size)
    sigma = _check_noise(noise)
    if method not in _METHODS:
        raise ValueError(f"method must be one of {_METHODS}, got {method!r}")
    if prior not in _PRIORS:
        raise ValueError(f"prior must be one of {tuple(_PRIORS)}, got {prior!r}")
    if measurement not in _MEASUREMENTS:
        raise ValueError(f"measurement must be one of {_MEASUREMENTS}, got {measurement!r}")
    if not math.isfinite(float(theta0)):
        raise ValueError(f"theta0 must be a finite angle in rad, got {theta0!r}")
    if int(max_iter) < 1:
        raise ValueError(f"max_iter must be >= 1, got {max_iter!r}")
    if not (math.isfinite(float(rtol)) and rtol > 0):
        raise ValueError(f"rtol must be a finite number > 0, got {rtol!r}")
    if log10_lambda is not None and not math.isfinite(float(log10_lambda)):
        raise ValueError(f"log10_lambda must be None or a finite number, got {log10_lambda!r}")
    theta0 = float(theta0)
    if method == "kalman":
        return _kalman(s_arr, pts, sigma, _PRIORS[prior], theta0, int(max_iter), float(rtol),
                       None if log10_lambda is None else float(log10_lambda))
    if measurement == "positions":
        _gdm_positions_model(s_arr, pts, theta0, 1.0 if sigma is None else sigma)
    estimated = sigma is None
    if sigma is None:
        sigma = _kalman(s_arr, pts, None, 2, theta0, int(max_iter), float(rtol)).noise
    res = _gdm_tangent(s_arr, pts, sigma, theta0)
    res.noise_estimated = estimated
    return res


def curvature_by_filter(s: Any, points: Any, **options: Any) -> np.ndarray:
    """Plug-in form ``f(s, points, **options) -> kappa (n,)`` of :func:`reconstruct_curvature`."""
    return reconstruct_curvature(s, points, **options).kappa
