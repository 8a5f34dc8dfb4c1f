"""Exact sensitivities of the planar rod's centerline to per-interval stiffnesses.

:func:`planar_sensitivity` solves the planar rod (tip wrench in the x-y plane, bending about
a2) whose bending law is a per-interval law and returns the centerline at given stations with
its Jacobian with respect to the **logarithm** of each interval's stiffness factor.

Formulation: the Chebyshev collocation of :mod:`.collocation` (one element per interval of
the law, ``n + 1`` Lobatto nodes per element; the equilibrium ``d/ds psi(theta', s) + Fy
cos(theta) - Fx sin(theta) = 0`` at the interior nodes, ``theta(0) = 0``, theta and the moment
continuous at the interfaces, ``psi(theta'(L), L) = M`` at the tip). Its discrete residual
``R(theta, p)`` is solved by Newton's method with a banded LU factorization (LAPACK
``dgbtrf``: the Jacobian's bandwidths are ``n + 1`` below and ``n`` above the diagonal), and the
sensitivity is the implicit-function derivative of that discrete solution,

    d theta / d p = -R_theta^{-1} R_p,

with the LU factorization of ``R_theta`` at the converged theta (one solve with m
right-hand sides; when the last Newton step was below the step tolerance, the
factorization of the iterate before it, which differs from it by that step). The positions
are the exact Chebyshev integrals of the tangent ``(cos theta, sin theta)`` per element, a
linear map ``W`` of the nodal tangents, so

    d r / d p = W diag(-sin theta, cos theta) d theta / d p.

This is the **exact derivative of the discretized solution** (not a finite difference); the
discretization itself is resolved (the nodes per element double until the positions change by
at most ``tol * L``), so it equals the continuous solution's derivative to the discretization
error of the positions' derivative (measured in the tests against central differences of the
shooting solver).

Parameters ``p_k = log c_k``: ``psi(kappa, s) = c_k psi_k(kappa)`` on interval k at
``c_k = 1``, i.e. ``d psi / d p_k = psi`` there. For a :class:`~rodlaw.rod.PiecewiseLaw` of
:class:`~rodlaw.rod.LinearLaw` this is ``d / d log EI_k``; for a
:class:`~rodlaw.rod.SeparableLaw` with a :class:`~rodlaw.rod.PiecewiseField`, ``d / d log
field.values[k]``; a homogeneous law is one interval (``d / d log`` of its scale).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.polynomial import chebyshev as C
from scipy.fft import dct
from scipy.linalg.lapack import dgbtrf, dgbtrs
from scipy.sparse import csc_matrix

from .._checks import vector3
from ..fastlaw import probing
from ..fields import PiecewiseField, PiecewiseLaw, SeparableLaw, is_field_law
from ..laws import LinearLaw
from .collocation import CollocationError, chebyshev_lobatto, solve_collocation
from .rod import Rod

__all__ = ["SensitivitySolution", "planar_sensitivity"]

log = logging.getLogger(__name__)

#: Chebyshev intervals per element at the first level of the adaptive resolution.
_FIRST_NODES = 8

#: Largest Newton iterations from a start.
_MAX_NEWTON = 30

#: A final Newton step below this fraction of the step tolerance reuses the factorization
#: before it for the sensitivity (the Jacobian moves by that step: relative change ~ tol).
_REUSE = 1.0


@dataclass
class SensitivitySolution:
    """A planar equilibrium from :func:`planar_sensitivity`.

    Attributes
    ----------
    s : ndarray of shape (n_stations,)
        Station arc lengths (length units).
    positions : ndarray of shape (n_stations, 3)
        Centerline at the stations (z = 0), clamp at the origin with tangent +x.
    theta : ndarray of shape (n_stations,)
        Tangent angle (rad) at the stations.
    tip_angle : float
        theta(L) (rad).
    edges : ndarray of shape (m + 1,)
        The law's interval edges (one collocation element per interval).
    nodes : int
        Chebyshev intervals per element.
    node_theta : ndarray of shape (m, nodes + 1)
        theta at the Lobatto nodes of each element (from its start): a warm start for the
        next solve (``initial=``).
    error_estimate : float
        Length units: the position change when the nodes per element were doubled (at least
        ``tol * L``); NaN when ``nodes`` was given (not measured).
    iterations : int
        Newton iterations (all levels).
    parameters : ndarray of shape (m,) or None
        The log stiffness factors solved for, where the law gives them (linear laws per
        interval: log EI; a separable law: log field values); None otherwise.
    node_sensitivity : ndarray of shape (m (nodes + 1), m)
        d node_theta / d parameters (rad), with ``parameters`` a first-order warm start.
    method : str
        ``"collocation-sensitivity"``.
    """

    s: np.ndarray
    positions: np.ndarray
    theta: np.ndarray
    tip_angle: float
    edges: np.ndarray
    nodes: int
    node_theta: np.ndarray
    error_estimate: float
    iterations: int
    parameters: np.ndarray | None = None
    node_sensitivity: np.ndarray | None = None
    method: str = "collocation-sensitivity"


@lru_cache(maxsize=16)
def _coefficient_matrix(n: int) -> np.ndarray:
    """(n+1, n+1): nodal values at x_j = cos(j pi / n) -> Chebyshev coefficients."""
    a = dct(np.eye(n + 1), type=1, axis=0) / n
    a[0] /= 2
    a[-1] /= 2
    a.setflags(write=False)
    return a


def _parametrized(law: Any, length: float) -> tuple[Any, np.ndarray]:
    """The law as a field law with its edges (a homogeneous law: one interval)."""
    if not is_field_law(law):
        return PiecewiseLaw([0.0, length], [law]), np.array([0.0, length])
    if isinstance(law, PiecewiseLaw):
        return law, np.asarray(law.edges, dtype=float)
    if isinstance(law, SeparableLaw) and isinstance(law.field, PiecewiseField):
        return law, np.asarray(law.field.edges, dtype=float)
    raise ValueError(f"rod.bending[1] must be a PiecewiseLaw, a SeparableLaw with a "
                     f"PiecewiseField, or a homogeneous law (the parameters are one stiffness "
                     f"factor per interval), got {type(law).__name__}"
                     + (" with a " + type(law.field).__name__
                        if isinstance(law, SeparableLaw) else ""))


def _entry_positions(m: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Row and column of each entry of the collocation Jacobian on m elements of n + 1 nodes,
    in the order :meth:`_Discrete.jacobian` builds them: diagonal blocks, moment continuity
    (the start row of element k >= 1 against the nodes of k - 1), theta continuity (-1 at the
    start of k + 1 in the end row of k <= m - 2)."""
    blk = (np.arange(m) * (n + 1))[:, None, None]
    ii = np.arange(n + 1)
    rows_b = np.broadcast_to(blk + ii[None, :, None], (m, n + 1, n + 1))
    cols_b = np.broadcast_to(blk + ii[None, None, :], (m, n + 1, n + 1))
    start = np.arange(1, m) * (n + 1)
    rows_m = np.repeat(start, n + 1)
    cols_m = ((start - (n + 1))[:, None] + ii[None, :]).ravel()
    rows_t = np.arange(m - 1) * (n + 1) + n
    return (np.concatenate([rows_b.ravel(), rows_m, rows_t]),
            np.concatenate([cols_b.ravel(), cols_m, rows_t + 1]))


@lru_cache(maxsize=32)
def _pattern(m: int, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The CSC structure of the collocation Jacobian on m elements of n + 1 nodes: the order
    of the entries (diagonal blocks, then moment continuity: the start row of element k >= 1
    against the nodes of k - 1, then theta continuity: -1 at the start of k + 1 in the end row
    of k <= m - 2) in it, its indices and indptr."""
    size = m * (n + 1)
    rows, cols = _entry_positions(m, n)
    pattern = csc_matrix((np.arange(1.0, rows.size + 1), (rows, cols)), shape=(size, size))
    out = (pattern.data.astype(np.int64) - 1, pattern.indices, pattern.indptr)
    for a in out:
        a.setflags(write=False)
    return out


@lru_cache(maxsize=32)
def _band_index(m: int, n: int) -> np.ndarray:
    """Flat indices into LAPACK band storage (``2 kl + ku + 1`` rows, ``kl = n + 1``,
    ``ku = n``) of the collocation Jacobian's entries, in the order :meth:`_Discrete.jacobian`
    builds them (diagonal blocks, moment continuity, theta continuity)."""
    size = m * (n + 1)
    rows, cols = _entry_positions(m, n)
    kl, ku = n + 1, n
    out = (kl + ku + rows - cols) * size + cols
    out.setflags(write=False)
    return out


class _BandLU:
    """LU factorization (partial pivoting) of the collocation Jacobian in band storage
    (LAPACK ``dgbtrf``; bandwidths ``n + 1`` below and ``n`` above the diagonal)."""

    def __init__(self, band: np.ndarray, kl: int, ku: int) -> None:
        self.lu, self.piv, info = dgbtrf(band, kl, ku, overwrite_ab=1)
        if info > 0:
            raise CollocationError(
                f"planar_sensitivity: the collocation Jacobian is exactly singular (LAPACK "
                f"dgbtrf, zero pivot {info} of {band.shape[1]}) at a Newton iterate: the "
                "iteration left the region it converges in, or the law's stiffness vanishes "
                "there; give a closer initial state, smaller load steps or a stiffer law")
        self.kl, self.ku = kl, ku

    def solve(self, b: np.ndarray) -> np.ndarray:
        """``A^{-1} b`` for b of shape (size,) or (size, k)."""
        rhs = np.asarray(b, dtype=float)
        x, _ = dgbtrs(self.lu, self.kl, self.ku, rhs.reshape(rhs.shape[0], -1), self.piv)
        return x.reshape(rhs.shape)


@lru_cache(maxsize=16)
def _integration(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Row maps of nodal values to the integral from the element start (x = 1): (n+2, n+1)
    on the Chebyshev basis of the antiderivative, and the whole element's (n+1,)."""
    ic = C.chebint(np.eye(n + 1), m=1, lbnd=1.0, axis=0) @ _coefficient_matrix(n)
    full = (C.chebvander(np.array([-1.0]), n + 1) @ ic)[0]
    ic.setflags(write=False)
    full.setflags(write=False)
    return ic, full


class _Discrete:
    """The collocated residual, its sparse Jacobian, R_p and the position map at level n."""

    def __init__(self, law: Any, edges: np.ndarray, n: int, fx: float, fy: float,
                 mz: float) -> None:
        self.law, self.edges, self.n = law, edges, n
        self.fx, self.fy, self.mz = fx, fy, mz
        m = edges.size - 1
        self.m = m
        x, dx = chebyshev_lobatto(n)
        self.x, self.dx = x, dx
        self.h = np.diff(edges)
        self.scale = -2.0 / self.h
        self.s = (edges[:-1, None] + 0.5 * self.h[:, None] * (1.0 - x[None, :])).ravel()
        self.elem = np.repeat(np.arange(m), n + 1)
        self.size = m * (n + 1)
        self._order, self._indices, self._indptr = _pattern(m, n)
        self._band = _band_index(m, n)
        self._interior = np.zeros((m, n + 1), dtype=bool)
        self._interior[:, 1:n] = True
        # a linear law per interval: psi = EI_k kappa, evaluated without the law's dispatch
        ei = _linear_stiffness(law)
        self._ei = None if ei is None else np.repeat(ei, n + 1).reshape(m, n + 1)
        self._linear: tuple[np.ndarray, np.ndarray] | None = None
        if ei is not None:  # R_theta's entries but the diagonal's force term: constant
            unit, fixed, elem, where = _linear_entries(self)
            self._linear = (unit * ei[elem] + fixed, where)

    def _q(self, th: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        kappa = (th @ self.dx.T) * self.scale[:, None]
        if self._ei is not None:
            return kappa, self._ei * kappa
        q = np.asarray(self.law.moment(kappa.ravel(), self.s, interval=self.elem),
                       dtype=float).reshape(th.shape)
        return kappa, q

    def _stiffness(self, th: np.ndarray) -> np.ndarray:
        if self._ei is not None:
            return self._ei
        kappa = (th @ self.dx.T) * self.scale[:, None]
        return np.asarray(self.law.stiffness(kappa.ravel(), self.s, interval=self.elem),
                          dtype=float).reshape(th.shape)

    def residual(self, theta: np.ndarray) -> np.ndarray:
        m, n = self.m, self.n
        th = theta.reshape(m, n + 1)
        _, q = self._q(th)
        r = (q @ self.dx.T) * self.scale[:, None] + self.fy * np.cos(th) - self.fx * np.sin(th)
        r[0, 0] = th[0, 0]
        r[1:, 0] = q[1:, 0] - q[:-1, n]
        r[:-1, n] = th[:-1, n] - th[1:, 0]
        r[-1, n] = q[-1, n] - self.mz
        return r.ravel()

    def jacobian(self, theta: np.ndarray) -> csc_matrix:
        """R_theta (sparse, CSC)."""
        return csc_matrix((self._entries(theta)[self._order], self._indices, self._indptr),
                          shape=(self.size, self.size))

    def factor(self, theta: np.ndarray) -> _BandLU:
        """The LU factorization of R_theta in band storage (its bandwidths are n + 1 below
        and n above the diagonal, whatever m)."""
        n = self.n
        band = np.zeros((3 * n + 4) * self.size)
        band[self._band] = self._entries(theta)
        return _BandLU(band.reshape(3 * n + 4, self.size), n + 1, n)

    def _entries(self, theta: np.ndarray, force: bool = True, k: np.ndarray | None = None
                 ) -> np.ndarray:
        """The nonzero entries of R_theta in the order of :func:`_band_index` (without
        ``force``: without the tip force's term on the diagonal; ``k``: the nodal stiffness,
        default the law's)."""
        m, n, dx = self.m, self.n, self.dx
        th = theta.reshape(m, n + 1)
        if force and k is None and self._linear is not None:  # only the force term varies
            base, where = self._linear
            out = base.copy()
            out[where] += -(self.fy * np.sin(th[:, 1:n]) + self.fx * np.cos(th[:, 1:n])).ravel()
            return out
        if k is None:
            k = self._stiffness(th)
        blocks = (dx[None, :, :] * k[:, None, :]) @ dx * (self.scale**2)[:, None, None]
        if force:
            diag = -(self.fy * np.sin(th) + self.fx * np.cos(th))
            idx = np.arange(n + 1)
            blocks[:, idx, idx] += diag
        # constraint rows: clamp, moment continuity at the starts, theta continuity at the
        # ends, the tip moment
        blocks[:, 0, :] = (k[:, 0] * self.scale)[:, None] * dx[0]
        blocks[0, 0, :] = 0.0
        blocks[0, 0, 0] = 1.0
        blocks[:-1, n, :] = 0.0
        blocks[:-1, n, n] = 1.0
        blocks[-1, n, :] = k[-1, n] * self.scale[-1] * dx[n]
        cross_m = (-(k[:-1, n] * self.scale[:-1])[:, None] * dx[n][None, :]).ravel()
        return np.concatenate([blocks.ravel(), cross_m, -np.ones(m - 1)])

    def parameter_derivative(self, theta: np.ndarray) -> np.ndarray:
        """R_p of shape (size, m): d R / d log c_k (psi scaled by c_k on element k)."""
        m, n = self.m, self.n
        th = theta.reshape(m, n + 1)
        _, q = self._q(th)
        rp = np.zeros((m, n + 1, m))
        k = np.arange(m)
        inner = (q @ self.dx.T) * self.scale[:, None]  # (m, n+1): element k's own rows
        rp[k, :, k] = np.where(self._interior, inner, 0.0)
        rp[k[1:], 0, k[1:]] = q[1:, 0]
        rp[k[1:], 0, k[:-1]] = -q[:-1, n]
        rp[m - 1, n, m - 1] = q[m - 1, n]
        return rp.reshape(self.size, m)

    def position_map(self, s: np.ndarray) -> np.ndarray:
        """W of shape (len(s), size): positions (x or y) = W @ (cos or sin of nodal theta)."""
        return _station_maps(self, s)[0]

    def _position_map(self, s: np.ndarray) -> np.ndarray:
        m, n = self.m, self.n
        ic, full = _integration(n)
        e = np.clip(np.searchsorted(self.edges, s, side="right") - 1, 0, m - 1)
        he = self.h[e]
        x = np.clip(1.0 - 2.0 * (s - self.edges[e]) / he, -1.0, 1.0)
        local = C.chebvander(x, n + 1) @ ic * (-0.5 * he)[:, None]  # (ns, n+1)
        before = (np.arange(m)[None, :] < e[:, None]).astype(float) * (-0.5 * self.h)[None, :]
        w = before[:, :, None] * full[None, None, :]
        w[np.arange(s.size), e, :] = local
        return w.reshape(s.size, self.size)

    def newton(self, theta: np.ndarray, tol: float) -> tuple[np.ndarray, Any, int, bool]:
        """Damped Newton; returns theta, the LU of R_theta at it, iterations, converged."""
        r = self.residual(theta)
        norm = float(np.linalg.norm(r))
        done = False
        lu = None
        last = small = math.inf
        for it in range(_MAX_NEWTON + 1):
            if done and lu is not None and last <= _REUSE * small:
                # the last step was at round-off: the factorization at the previous iterate is
                # the Jacobian at the solution to that size
                return theta, lu, it, True
            lu = self.factor(theta)
            if done:
                return theta, lu, it, True
            if it == _MAX_NEWTON:
                break
            step = lu.solve(-r)
            if not np.all(np.isfinite(step)):
                return theta, lu, it, False
            t = 1.0
            while True:
                trial = theta + t * step
                rt = self.residual(trial)
                nt = float(np.linalg.norm(rt))
                if np.isfinite(nt) and (nt < (1 - 1e-4 * t) * norm or nt <= 1e-15 * (1 + norm)):
                    break
                t *= 0.5
                if t < 1e-6:
                    break
            small = tol * max(1.0, float(np.max(np.abs(theta))))
            last = float(np.max(np.abs(t * step)))
            done = last <= small
            if t < 1e-6 and not done:
                return theta, lu, it, False
            theta, r, norm = trial, rt, nt
        return theta, lu, _MAX_NEWTON, False


def _vector(value: Any, name: str) -> np.ndarray:
    """A finite 3-vector (the message built only on failure: this is on the fit's hot path)."""
    try:
        v = np.asarray(value, dtype=float).reshape(3)
    except (TypeError, ValueError):
        v = None
    if v is None or not np.all(np.isfinite(v)):
        return vector3(value, name)  # raises with the standard message
    return v


def _planar_load(force: Any, moment: Any) -> tuple[float, float, float]:
    f = _vector(force, "force")
    mo = _vector(moment, "moment")
    if f[2] != 0 or mo[0] != 0 or mo[1] != 0:
        raise ValueError(f"planar_sensitivity supports planar loads in the x-y plane only (a "
                         f"tip force (Fx, Fy, 0) and a moment (0, 0, Mz), bending about a2); got "
                         f"force {f.tolist()} and moment {mo.tolist()}: 3-D loads are not "
                         "supported")
    return float(f[0]), float(f[1]), float(mo[2])


def planar_sensitivity(rod: Rod, force: Any, moment: Any, stations: Any, *,
                       tol: float = 1e-11, nodes: int | None = None, max_nodes: int = 128,
                       initial: SensitivitySolution | None = None
                       ) -> tuple[SensitivitySolution, np.ndarray]:
    """Centerline and its exact Jacobian with respect to the log stiffness of each interval.

    The sensitivity of the **discretized** (collocated) solution, exact to round-off (the
    implicit-function derivative ``-R_theta^{-1} R_p`` of the collocation residual with the
    final Newton factorization); the discretization is resolved to ``tol * L`` in the
    positions (see the module notes).

    Parameters
    ----------
    rod : Rod
        ``rod.bending[1]`` (about a2) is a :class:`~rodlaw.rod.PiecewiseLaw` (parameters: the
        log of a factor on each interval's law, ``log EI_k`` for linear laws), a
        :class:`~rodlaw.rod.SeparableLaw` with a :class:`~rodlaw.rod.PiecewiseField` and a
        homogeneous base (parameters: ``log field.values[k]``), or a homogeneous law (one
        parameter, the log of its scale). The other laws are not used (planar).
    force : array_like of shape (3,)
        Dead tip force (Fx, Fy, 0) (force units).
    moment : array_like of shape (3,)
        Dead tip moment (0, 0, Mz) (force x length).
    stations : array_like of shape (n_stations,)
        Arc lengths in [0, L] (length units) at which to return positions.
    tol : float in (0, 1e-3], default 1e-11
        Newton step tolerance (rad) and, times L, the target of the position change at a
        doubling of the nodes per element.
    nodes : int >= 4, optional
        Chebyshev intervals per element, fixed (no resolution check: ``error_estimate`` is
        NaN). Default: adaptive from 8, doubling to ``max_nodes``.
    max_nodes : int, default 128
        Largest Chebyshev intervals per element of the adaptive resolution.
    initial : SensitivitySolution, optional
        A previous solution on the same edges (e.g. at nearby parameters): its nodal theta
        starts Newton. Default (or if Newton fails from it): the equilibrium of
        :func:`~rodlaw.rod.solve_collocation` (continuation from the straight rod).

    Stability is not checked here: the default start is the equilibrium of
    :func:`~rodlaw.rod.solve_collocation` (which checks it and warns); a warm start keeps the
    branch it starts on. Dead loads only.

    Returns
    -------
    solution : SensitivitySolution
    jacobian : ndarray of shape (n_stations, 3, m)
        ``d positions[j, c] / d log c_k`` (length units; the z row is 0).

    Raises
    ------
    ValueError
        A 3-D load (only x-y planar loads are supported), an unsupported law (e.g. a
        SplineField), stations outside [0, L], bad ``tol``/``nodes``.
    CollocationError
        Newton did not converge, or ``max_nodes`` did not resolve the shape.
    """
    if not isinstance(rod, Rod):
        raise ValueError(f"rod must be a rodlaw.rod.Rod, got {type(rod).__name__}")
    fx, fy, mz = _planar_load(force, moment)
    L = float(rod.length)
    law, edges = _parametrized(rod.bending[1], L)
    s = np.atleast_1d(np.asarray(stations, dtype=float))
    if s.ndim != 1 or s.size < 1 or not np.all(np.isfinite(s)) or s.min() < -1e-12 * L or \
            s.max() > (1 + 1e-12) * L:
        raise ValueError(f"stations must be a 1-D array of finite arc lengths in [0, L] = "
                         f"[0, {L:g}]")
    s = np.clip(s, 0.0, L)
    if not (isinstance(tol, float | int) and 0 < tol <= 1e-3):
        raise ValueError(f"tol must be a number in (0, 1e-3], got {tol!r}")
    if nodes is not None and not (isinstance(nodes, int | np.integer) and nodes >= 4):
        raise ValueError(f"nodes must be an int >= 4 (Chebyshev intervals per element), got "
                         f"{nodes!r}")
    if not (isinstance(max_nodes, int | np.integer) and max_nodes >= _FIRST_NODES):
        raise ValueError(f"max_nodes must be an int >= {_FIRST_NODES}, got {max_nodes!r}")
    m = edges.size - 1
    n = int(nodes) if nodes is not None else _FIRST_NODES
    if initial is not None and (initial.edges.shape != edges.shape
                                or np.max(np.abs(initial.edges - edges)) > 1e-12 * L):
        raise ValueError("initial must be a SensitivitySolution on the same interval edges")
    sys_ = _Discrete(law, edges, n, fx, fy, mz)
    total = 0

    params = _log_factors(rod.bending[1])

    def start(level: _Discrete, previous: np.ndarray | None) -> np.ndarray:
        if (previous is not None and initial is not None and previous is initial.node_theta
                and params is not None and initial.parameters is not None
                and initial.node_sensitivity is not None and initial.nodes == level.n):
            # first-order prediction from the previous solution's sensitivity
            return (previous.ravel() + initial.node_sensitivity @ (params - initial.parameters))
        if previous is None:
            sol = solve_collocation(rod.bending[1], L, np.array([fx, fy]), mz, tol=tol,
                                    stations=level.s)
            return np.asarray(sol.theta, dtype=float)
        return _resample(previous, level)

    def solve(level: _Discrete, previous: np.ndarray | None) -> tuple[np.ndarray, Any]:
        nonlocal total
        theta0 = start(level, previous)
        with probing():
            theta, lu, its, ok = level.newton(theta0, tol)
        total += its
        if not ok and previous is not None:
            log.debug("planar_sensitivity: Newton failed from the warm start; collocation")
            with probing():
                theta, lu, its, ok = level.newton(start(level, None), tol)
            total += its
        if not ok:
            raise CollocationError(
                f"planar_sensitivity: Newton did not converge on {m} elements of {level.n} "
                "Chebyshev intervals: reduce the load or loosen tol")
        return theta, lu

    warm = None if initial is None else initial.node_theta
    theta, lu = solve(sys_, warm)
    change = math.nan
    if nodes is None:
        while True:
            fine = _Discrete(law, edges, 2 * sys_.n, fx, fy, mz)
            theta_f, lu_f = solve(fine, theta.reshape(m, sys_.n + 1))
            probe = np.unique(np.concatenate([s, edges, sys_.s]))
            pc = _positions(sys_, theta, probe)
            pf = _positions(fine, theta_f, probe)
            change = float(np.max(np.hypot(*(pc - pf).T)))
            if change <= tol * L:
                break
            if 2 * fine.n > max_nodes:
                raise CollocationError(
                    f"planar_sensitivity: {fine.n} Chebyshev intervals per element did not "
                    f"resolve the shape (the positions moved by {change:.3g} = "
                    f"{change / L:.2g} L at the last doubling, target tol * L = {tol * L:.3g}): "
                    "raise max_nodes or loosen tol")
            sys_, theta, lu = fine, theta_f, lu_f
        change = max(change, tol * L)
    w = sys_.position_map(s)
    c, sn = np.cos(theta), np.sin(theta)
    dtheta = -lu.solve(sys_.parameter_derivative(theta))  # (size, m)
    jac = np.zeros((s.size, 3, m))
    jac[:, 0, :] = w @ (-sn[:, None] * dtheta)
    jac[:, 1, :] = w @ (c[:, None] * dtheta)
    pos = np.zeros((s.size, 3))
    pos[:, 0], pos[:, 1] = w @ c, w @ sn
    node_theta = theta.reshape(m, sys_.n + 1)
    th_s = _theta_at(sys_, node_theta, s)
    sol = SensitivitySolution(s=s, positions=pos, theta=th_s, tip_angle=float(theta[-1]),
                              edges=edges, nodes=sys_.n, node_theta=node_theta.copy(),
                              error_estimate=change, iterations=total, parameters=params,
                              node_sensitivity=dtheta)
    return sol, jac


_LINEAR: dict[tuple[bytes, int], tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = {}


def _linear_entries(level: _Discrete) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """For linear laws, R_theta's entries without the force term are ``unit * EI[elem] +
    fixed`` (each entry is an element's EI times geometry, or a constant of the constraint
    rows); also the positions of the interior diagonal among the entries. Cached per edges
    and nodes (read-only)."""
    key = (level.edges.tobytes(), level.n)
    hit = _LINEAR.get(key)
    if hit is not None:
        return hit
    m, n = level.m, level.n
    zero = np.zeros(level.size)
    fixed = level._entries(zero, force=False, k=np.zeros((m, n + 1)))
    unit = level._entries(zero, force=False, k=np.ones((m, n + 1))) - fixed
    # the element whose EI each entry carries: its row's element (moment continuity rows
    # carry the previous element's EI in their cross block, which lies in its columns)
    blk = np.repeat(np.arange(m), (n + 1) ** 2)
    elem = np.concatenate([blk, np.repeat(np.arange(m - 1), n + 1), np.zeros(m - 1, int)])
    where = (np.arange(m)[:, None] * (n + 1) ** 2 + np.arange(1, n)[None, :] * (n + 2)).ravel()
    out = (unit, fixed, elem, where)
    for a in out:
        a.setflags(write=False)
    if len(_LINEAR) >= _MAPS_SIZE:
        _LINEAR.pop(next(iter(_LINEAR)))
    _LINEAR[key] = out
    return out


def _linear_stiffness(law: Any) -> np.ndarray | None:
    """EI of each interval (force x length^2) when every interval's law is linear (a
    PiecewiseLaw of LinearLaw, a SeparableLaw of a PiecewiseField and a LinearLaw); else None."""
    if isinstance(law, SeparableLaw):
        if isinstance(law.field, PiecewiseField) and type(law.base) is LinearLaw:
            return np.asarray(law.field.values, dtype=float) * float(law.base.EI)
        return None
    if isinstance(law, PiecewiseLaw) and all(type(lw) is LinearLaw for lw in law.laws):
        return np.array([lw.EI for lw in law.laws], dtype=float)
    return None


def _log_factors(law: Any) -> np.ndarray | None:
    """The log stiffness factors of a law whose intervals are linear laws or a separable law
    with a piecewise field; None if the law does not give them."""
    if isinstance(law, SeparableLaw) and isinstance(law.field, PiecewiseField):
        return np.log(np.asarray(law.field.values, dtype=float))
    laws = law.laws if isinstance(law, PiecewiseLaw) else (law,)
    if all(type(lw) is LinearLaw for lw in laws):
        return np.log(np.array([lw.EI for lw in laws], dtype=float))
    return None


def _positions(level: _Discrete, theta: np.ndarray, s: np.ndarray) -> np.ndarray:
    w = level.position_map(s)
    return np.stack([w @ np.cos(theta), w @ np.sin(theta)], axis=1)


def _theta_at(level: _Discrete, node_theta: np.ndarray, s: np.ndarray) -> np.ndarray:
    return _station_maps(level, s)[1] @ node_theta.ravel()


#: Station maps of recent (edges, nodes, stations): a fit solves the same loads many times.
_MAPS: dict[tuple[bytes, int, bytes], tuple[np.ndarray, np.ndarray]] = {}
_MAPS_SIZE = 64


def _station_maps(level: _Discrete, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(W, T) at the stations ``s``, each of shape (len(s), size): positions (x or y) =
    W @ (cos or sin of the nodal theta), theta = T @ nodal theta (cached, read-only)."""
    s = np.ascontiguousarray(s, dtype=float)
    key = (level.edges.tobytes(), level.n, s.tobytes())
    hit = _MAPS.get(key)
    if hit is not None:
        return hit
    m, n = level.m, level.n
    e = np.clip(np.searchsorted(level.edges, s, side="right") - 1, 0, m - 1)
    x = np.clip(1.0 - 2.0 * (s - level.edges[e]) / level.h[e], -1.0, 1.0)
    t = np.zeros((s.size, m, n + 1))
    t[np.arange(s.size), e, :] = C.chebvander(x, n) @ _coefficient_matrix(n)
    out = (level._position_map(s), t.reshape(s.size, level.size))
    for a in out:
        a.setflags(write=False)
    if len(_MAPS) >= _MAPS_SIZE:
        _MAPS.pop(next(iter(_MAPS)))
    _MAPS[key] = out
    return out


def _resample(node_theta: np.ndarray, level: _Discrete) -> np.ndarray:
    """Nodal theta (m, k+1) of another level, interpolated to the nodes of ``level``."""
    k = node_theta.shape[1] - 1
    a = node_theta @ _coefficient_matrix(k).T  # (m, k+1)
    return (a @ C.chebvander(level.x, k).T).ravel()
