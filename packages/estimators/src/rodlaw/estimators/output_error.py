"""Output-error estimation: law parameters fitted through the forward rod solver.

The sample-based route (``invert_shape`` -> moment-curvature samples -> regression)
differentiates the measured shape twice, and its regression of moment on a noisy
curvature is biased (errors in variables). The output-error route never
differentiates the data: it searches the parameters ``p`` of a law family for the
rod whose forward solution under the known loads matches the measured centerlines,

    min_p  sum_shapes sum_i |r_rod(s_i; p) - points_i|^2 / L^2,

by :func:`scipy.optimize.least_squares` (trust-region reflective, finite-difference
Jacobian of the *model*, i.e. of the forward solver, never of the data). Each
residual evaluation is one :func:`rodlaw.rod.solve_forward` per shape (the planar
model is picked automatically from the loads; a linear law under a dead force
uses the closed-form elastica, anything else shooting).

Families
--------
``"linear"``
    ``Q = EI kappa``, params ``[EI]`` (force x length^2).
``"cubic"``
    ``Q = EI kappa + c kappa^3``, params ``[EI, c]``.
``"quintic"``
    ``Q = EI kappa + c3 kappa^3 + c5 kappa^5``, params ``[EI, c3, c5]``.
callable
    ``family(params) -> Law`` (moment, stiffness, curvature); ``x0`` is required.

A forward solve that fails inside the optimisation (not invertible, shooting not
converged, a RodWarning) gives a large residual (one rod length per coordinate)
instead of an exception, so the search steps back; a final state that is not a
success (iteration limit, a failed solve at the optimum) is reported in
``success`` / ``message`` and logged, never silent.
"""

from __future__ import annotations

import logging
import math
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import least_squares

from rodlaw.rod import (
    Law,
    LinearLaw,
    NotInvertibleError,
    Rod,
    RodWarning,
    check_law,
    invert_shape,
    solve_forward,
    vector3,
)

__all__ = ["FAMILIES", "OddPolynomialLaw", "OutputErrorFit", "check_shapes", "fit_output_error"]

log = logging.getLogger("rodlaw.estimators")

FAMILIES: dict[str, int] = {"linear": 1, "cubic": 2, "quintic": 3}
"""Built-in families: name -> number of parameters (odd powers kappa, kappa^3, ...)."""

_MIN_STATIONS = 5
_FAIL_RESIDUAL = 1.0  # misfit (in rod lengths) of a coordinate whose forward solve failed
_DIFF_STEP = 1e-6  # relative finite-difference step of the model Jacobian
_SOLVER_FAILURES = (ValueError, RuntimeError, ArithmeticError, RodWarning)


class OddPolynomialLaw:
    """``Q = sum_j c_j kappa^(2 j + 1)``: the law of the built-in families.

    Parameters
    ----------
    coef : sequence of float
        ``(EI, c3, c5, ...)``: stiffness at zero (force x length^2, > 0) and the
        coefficients of kappa^3 (force x length^4), kappa^5 (force x length^6), ...

    Notes
    -----
    The inverse ``curvature(moment)`` is the branch through 0: it is defined for
    moments below the first stiffness zero (softening coefficients), beyond which
    :class:`rodlaw.rod.NotInvertibleError` is raised.
    """

    def __init__(self, coef: Sequence[float]) -> None:
        c = np.asarray(coef, dtype=float).ravel()
        if c.size < 1 or not np.all(np.isfinite(c)):
            raise ValueError(f"coef must be one or more finite numbers, got {coef!r}")
        if not c[0] > 0:
            raise ValueError(f"the stiffness at zero coef[0] must be > 0, got {c[0]!r}")
        self.coef = c
        self.EI = float(c[0])
        self._powers = 2 * np.arange(c.size) + 1
        # the monotone branch about 0 ends at the smallest positive root of the stiffness
        stiff = np.zeros(2 * c.size - 1)  # coefficients of Q' in kappa^0, kappa^1, ...
        stiff[self._powers - 1] = c * self._powers
        roots = np.roots(stiff[::-1]) if c.size > 1 else np.empty(0)
        real = roots[np.abs(roots.imag) <= 1e-12 * np.maximum(1.0, np.abs(roots))].real
        pos = real[real > 0]
        self.kappa_max = float(pos.min()) if pos.size else math.inf
        self.moment_max = (float(self.moment(self.kappa_max)) if math.isfinite(self.kappa_max)
                           else math.inf)

    def __repr__(self) -> str:
        return f"OddPolynomialLaw(coef={self.coef.tolist()})"

    def moment(self, kappa: Any) -> Any:
        """Moment Q(kappa) (force x length), same shape as ``kappa`` (1/length)."""
        k = np.asarray(kappa, dtype=float)
        return np.sum(self.coef * k[..., None] ** self._powers, axis=-1)

    def stiffness(self, kappa: Any) -> Any:
        """dQ/dkappa (force x length^2), same shape as ``kappa``."""
        k = np.asarray(kappa, dtype=float)
        return np.sum(self.coef * self._powers * k[..., None] ** (self._powers - 1), axis=-1)

    def curvature(self, moment: Any) -> Any:
        """The inverse kappa(Q) on the branch through 0 (1/length).

        Raises
        ------
        NotInvertibleError
            Where ``|moment|`` reaches the peak moment of a softening law.
        """
        q = np.asarray(moment, dtype=float)
        a = np.abs(q).ravel()
        if np.any(a >= self.moment_max):
            raise NotInvertibleError(
                f"{self!r} peaks at |moment| = {self.moment_max:.6g} (kappa = "
                f"{self.kappa_max:.6g}); moments up to {a.max():.6g} have no curvature on the "
                "branch through 0")
        lo = np.zeros_like(a)
        hi = np.minimum(a / self.EI, self.kappa_max) if self.coef.size == 1 else None
        if hi is None:  # expand a bracket [0, hi] with Q(hi) >= |q|
            hi = np.minimum(a / self.EI, 0.5 * self.kappa_max) + 1e-300
            for _ in range(200):
                short = self.moment(hi) < a
                if not short.any():
                    break
                hi = np.where(short, np.minimum(2.0 * hi, 0.5 * (hi + self.kappa_max)), hi)
        x = np.clip(a / self.EI, lo, hi)
        for _ in range(100):
            r = self.moment(x) - a
            lo, hi = np.where(r < 0, x, lo), np.where(r > 0, x, hi)
            with np.errstate(divide="ignore", invalid="ignore"):
                xn = x - r / self.stiffness(x)
            xn = np.where((xn > lo) & (xn < hi), xn, 0.5 * (lo + hi))
            if np.all(np.abs(xn - x) <= 4 * np.finfo(float).eps * np.maximum(np.abs(x), 1e-300)):
                x = xn
                break
            x = xn
        return (np.sign(q).ravel() * x).reshape(q.shape)


@dataclass
class OutputErrorFit:
    """The result of :func:`fit_output_error`.

    Attributes
    ----------
    law : Law
        The fitted law: :class:`rodlaw.rod.LinearLaw` (``"linear"``),
        :class:`OddPolynomialLaw` (``"cubic"``, ``"quintic"``), or what the
        callable family returns.
    params : ndarray of shape (p,)
        Fitted parameters (``[EI]``, ``[EI, c]``, ``[EI, c3, c5]`` or the callable's).
    family : str
        The family's name (``"callable"`` for a callable).
    centerline_rms : float
        RMS over all stations of all shapes of ``|r_rod(s_i) - points_i| / L``
        (dimensionless).
    nfev : int
        Forward-model evaluations (each solves every shape), finite-difference
        ones included.
    success : bool
        The optimiser converged and the final forward solves succeeded.
    message : str
        The optimiser's message, or why the fit is not a success.
    seconds : float
        Wall time (s).
    x0 : ndarray of shape (p,)
        The starting parameters.
    """

    law: Law
    params: np.ndarray
    family: str
    centerline_rms: float
    nfev: int
    success: bool
    message: str
    seconds: float
    x0: np.ndarray


@dataclass(frozen=True)
class _Shape:
    s: np.ndarray
    points: np.ndarray
    force: np.ndarray
    moment: np.ndarray
    length: float


def check_shapes(shapes: Any, loads: Any, length: float | None = None) -> list[_Shape]:
    """Measured centerlines and their tip loads, checked (the input of the output-error fits).

    Parameters
    ----------
    shapes : sequence of (s, points)
        Arc length of shape (n,) from 0 (the clamp) and points of shape (n, 3), n >= 5.
    loads : sequence of (force, moment)
        One tip wrench per shape (3-vectors).
    length : float, optional
        The rod length: each s must end at most at it (default: each shape's last s).

    Returns
    -------
    list
        Per shape ``s`` (from 0), ``points`` (shifted so the clamp is the origin), ``force``,
        ``moment`` and ``length`` (its last s).

    Raises
    ------
    ValueError
        Naming the shape or load and what is wrong.
    """
    shapes, loads = list(shapes), list(loads)
    if not shapes:
        raise ValueError("shapes must hold at least one (s, points) pair, got none")
    if len(shapes) != len(loads):
        raise ValueError(f"shapes and loads must pair up: {len(shapes)} shapes but "
                         f"{len(loads)} loads (one (force, moment) per shape)")
    out = []
    for i, (shape, load) in enumerate(zip(shapes, loads, strict=True)):
        try:
            s_raw, p_raw = shape
            f_raw, m_raw = load
        except (TypeError, ValueError):
            raise ValueError(f"shapes[{i}] must be (s, points) and loads[{i}] (force, moment)"
                             ) from None
        s, p = np.asarray(s_raw, dtype=float), np.asarray(p_raw, dtype=float)
        if p.ndim != 2 or p.shape[1] != 3:
            raise ValueError(f"shapes[{i}]: points must have shape (n, 3), got {p.shape}")
        if s.shape != (p.shape[0],):
            raise ValueError(f"shapes[{i}]: s must have shape ({p.shape[0]},) like points, got "
                             f"{s.shape}")
        if p.shape[0] < _MIN_STATIONS:
            raise ValueError(f"shapes[{i}]: at least {_MIN_STATIONS} stations are needed, got "
                             f"{p.shape[0]}")
        if not (np.all(np.isfinite(s)) and np.all(np.isfinite(p))):
            raise ValueError(f"shapes[{i}]: s and points must be finite (no NaN or infinity)")
        if length is None:
            if np.any(np.diff(s) <= 0) or abs(s[0]) > 1e-12 * s[-1]:
                raise ValueError(f"shapes[{i}]: s must start at 0 (the clamp) and increase "
                                 "strictly")
        elif np.any(np.diff(s) <= 0) or abs(s[0]) > 1e-12 * length or \
                s[-1] > (1 + 1e-12) * length:
            raise ValueError(f"shapes[{i}]: s must start at 0 (the clamp), increase strictly "
                             f"and end at most at length = {length:g}")
        s0 = s - s[0] if length is None else np.clip(s - s[0], 0.0, length)
        out.append(_Shape(s0, p - p[0], vector3(f_raw, f"loads[{i}] force"),
                          vector3(m_raw, f"loads[{i}] moment"), float(s[-1] - s[0])))
    return out


def _family(family: Any, x0: Any) -> tuple[str, Callable[[np.ndarray], Law], int | None]:
    if callable(family):
        if x0 is None:
            raise ValueError("a callable family needs x0= (its starting parameters)")

        def make_callable(p: np.ndarray) -> Law:
            return check_law(family(p), "family(params)")

        return "callable", make_callable, None
    if not isinstance(family, str) or family not in FAMILIES:
        raise ValueError(f"family must be one of {sorted(FAMILIES)} or a callable params -> Law, "
                         f"got {family!r}")

    def make(p: np.ndarray) -> Law:
        return LinearLaw(float(p[0])) if p.size == 1 else OddPolynomialLaw(p)

    return family, make, FAMILIES[family]


def _tip_stiffness(shapes: list[_Shape]) -> float:
    """EI from the linear tip deflection ``F L^3 / (3 EI) + M L^2 / (2 EI)``, pooled."""
    num = den = 0.0
    for sh in shapes:
        L = sh.length
        b = np.array([sh.force[1] * L**3 / 3 + sh.moment[2] * L**2 / 2,
                      sh.force[2] * L**3 / 3 - sh.moment[1] * L**2 / 2])
        d = sh.points[-1, 1:]
        num += float(b @ d)
        den += float(d @ d)
    if not (den > 0 and num > 0):
        raise ValueError("cannot start from the tip deflection (no transverse deflection in the "
                         "direction of the loads); give x0=")
    return num / den


def sample_fit(shapes: list[_Shape], n_params: int, samples: Sequence[Any] | None = None
               ) -> np.ndarray:
    """Starting parameters from the samples: ``invert_shape`` + odd-polynomial least squares.

    Parameters
    ----------
    shapes : list of _Shape
    n_params : int
        1 (EI), 2 (EI, c3), 3 (EI, c3, c5).
    samples : sequence of LawSamples, optional
        The shapes' samples, already inverted (default: ``invert_shape`` of each shape).

    Returns
    -------
    ndarray of shape (n_params,)
        Falls back to the tip-deflection EI (higher coefficients 0) when a shape
        cannot be inverted (non-planar without frames).
    """
    try:
        if samples is None:
            samples = []
            for sh in shapes:
                inv = invert_shape(sh.points, sh.force, sh.moment, s=sh.s)
                assert inv.planar is not None
                samples.append(inv.planar)
        ks = [np.asarray(x.kappa, dtype=float) for x in samples]
        qs = [np.asarray(x.moment, dtype=float) for x in samples]
        ws = [np.asarray(x.weight, dtype=float) for x in samples]
    except ValueError as exc:
        log.info("output error: sample-based start not available (%s); tip deflection", exc)
        return np.concatenate([[_tip_stiffness(shapes)], np.zeros(n_params - 1)])
    k, q, w = (np.concatenate(v) for v in (ks, qs, ws))
    scale = float(np.max(np.abs(k))) or 1.0
    t = k / scale
    A = t[:, None] ** (2 * np.arange(n_params) + 1)[None, :]
    sw = np.sqrt(w)
    c, *_ = np.linalg.lstsq(A * sw[:, None], q * sw, rcond=None)
    c = c / scale ** (2 * np.arange(n_params) + 1)
    if not c[0] > 0:
        c = np.concatenate([[_tip_stiffness(shapes)], np.zeros(n_params - 1)])
    return c


def fit_output_error(family: str | Callable[[np.ndarray], Law], shapes: Sequence[Any],
                     loads: Sequence[Any], *, x0: Any = None, stations: Any = None,
                     rtol: float = 1e-8, max_nfev: int = 200, bounds: Any = None,
                     torsion: Law | None = None, samples: Sequence[Any] | None = None
                     ) -> OutputErrorFit:
    """Fit a law's parameters by minimising the centerline misfit through the forward solver.

    Parameters
    ----------
    family : {"linear", "cubic", "quintic"} or callable
        The law family (see the module notes); a callable ``params -> Law``
        needs ``x0``.
    shapes : sequence of (s, points)
        Measured centerlines: arc length ``s`` of shape (n,) from 0 (the clamp,
        length units) and ``points`` of shape (n, 3), n >= 5, clamp first with
        tangent +x (shifted so that ``points[0]`` is the origin). Planar or 3-D.
    loads : sequence of (force, moment)
        Dead tip wrench of each shape (global 3-vectors; force, force x length).
    x0 : array_like of shape (p,), optional
        Starting parameters; default :func:`sample_fit` (invert_shape + an odd
        polynomial least-squares fit of the family's order), or EI from the
        tip deflection where the shapes cannot be inverted.
    stations : sequence of int, optional
        Indices of the stations that enter the misfit (the same for every
        shape); default all.
    rtol : float in (0, 1), default 1e-8
        Relative tolerance of the optimiser (ftol, xtol, gtol); the forward
        solves use ``min(1e-10, rtol / 100)``.
    max_nfev : int >= 1, default 200
        Largest number of optimiser iterations' function evaluations.
    bounds : (lower, upper), optional
        Parameter bounds (arrays of shape (p,) or scalars); default EI > 0 for
        the built-in families, none for a callable.
    torsion : Law, optional
        Torsion law of the rod for 3-D shapes; default ``LinearLaw`` with the
        fitted stiffness at zero. (Planar shapes do not use it.)
    samples : sequence of LawSamples, optional
        The shapes' moment-curvature samples where the caller has inverted them
        already (one per shape): the default start is fitted to them instead of
        inverting every shape again.

    Returns
    -------
    OutputErrorFit

    Raises
    ------
    ValueError
        Mismatched shapes and loads, fewer than 5 stations, NaN/inf, an unknown
        family (the message lists the valid ones), bad x0/bounds/stations.
    """
    t0 = time.perf_counter()
    name, make, n_params = _family(family, x0)
    data = check_shapes(shapes, loads)
    if not (isinstance(rtol, int | float) and 0 < rtol < 1):
        raise ValueError(f"rtol must be a number in (0, 1), got {rtol!r}")
    if isinstance(max_nfev, bool) or not isinstance(max_nfev, int | np.integer) or max_nfev < 1:
        raise ValueError(f"max_nfev must be an integer >= 1, got {max_nfev!r}")
    n_min = min(sh.s.size for sh in data)
    if stations is None:
        idx = None
    else:
        idx = np.asarray(stations)
        if idx.ndim != 1 or idx.size == 0 or idx.dtype.kind not in "iu" or idx.min() < 0 or \
                idx.max() >= n_min:
            raise ValueError(f"stations must be a non-empty 1-D array of station indices in "
                             f"[0, {n_min - 1}], got {stations!r}")
    if x0 is None:
        assert n_params is not None
        if samples is not None and len(samples) != len(data):
            raise ValueError(f"samples must hold one LawSamples per shape ({len(data)}), got "
                             f"{len(samples)}")
        start = sample_fit(data, n_params, samples)
    else:
        start = np.asarray(x0, dtype=float).ravel()
        if start.size == 0 or not np.all(np.isfinite(start)):
            raise ValueError(f"x0 must be finite parameters, got {x0!r}")
        if n_params is not None and start.size != n_params:
            raise ValueError(f"family {name!r} has {n_params} parameter(s), x0 has {start.size}")
    p = start.size
    if bounds is None:
        lower = np.full(p, -np.inf)
        if n_params is not None:
            lower[0] = 0.0
        upper = np.full(p, np.inf)
    else:
        try:
            lower, upper = (np.broadcast_to(np.asarray(b, dtype=float), (p,)).copy()
                            for b in bounds)
        except (TypeError, ValueError):
            raise ValueError(f"bounds must be (lower, upper) of shape ({p},) or scalars, got "
                             f"{bounds!r}") from None
        if np.any(lower >= upper):
            raise ValueError(f"bounds must have lower < upper, got {bounds!r}")
    if np.any((start <= lower) | (start >= upper)):
        span = np.where(np.isfinite(upper - lower), upper - lower, np.maximum(np.abs(start), 1.0))
        start = np.clip(start, lower + 1e-6 * span, upper - 1e-6 * span)
    solve_rtol = min(1e-10, 0.01 * rtol)
    sizes = [3 * (sh.s.size if idx is None else idx.size) for sh in data]
    calls = [0, 0]  # evaluations, failed ones

    def residual(x: np.ndarray) -> np.ndarray:
        calls[0] += 1
        out = []
        try:
            law = make(x)
            tor = torsion if torsion is not None else LinearLaw(float(law.stiffness(0.0)))
            rod_kw = {"bending": (law, law), "torsion": tor}
        except _SOLVER_FAILURES as exc:
            log.debug("output error: params %s give no law (%s)", x, exc)
            calls[1] += 1
            return np.full(sum(sizes), _FAIL_RESIDUAL)
        for sh, size in zip(data, sizes, strict=True):
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("error", RodWarning)
                    sol = solve_forward(Rod(sh.length, **rod_kw), force=sh.force,
                                        moment=sh.moment, rtol=solve_rtol, atol=1e-14,
                                        stations=sh.s)
                e = (sol.positions - sh.points) / sh.length
                out.append((e if idx is None else e[idx]).ravel())
            except _SOLVER_FAILURES as exc:
                log.debug("output error: forward solve failed at params %s (%s)", x, exc)
                calls[1] += 1
                out.append(np.full(size, _FAIL_RESIDUAL))
        return np.concatenate(out)

    res = least_squares(residual, start, jac="3-point", bounds=(lower, upper), method="trf",
                        x_scale="jac", diff_step=_DIFF_STEP, ftol=rtol, xtol=rtol, gtol=rtol,
                        max_nfev=int(max_nfev))
    failed_before = calls[1]
    final = residual(res.x)
    ok, message = bool(res.success), str(res.message)
    if calls[1] > failed_before:
        ok, message = False, f"the forward solve fails at the final parameters ({message})"
    if not ok:
        log.warning("fit_output_error(%s) did not succeed: %s", name, message)
    n_all = sum(s // 3 for s in sizes)
    rms = float(np.sqrt(np.sum(final**2) / n_all))
    try:
        law = make(res.x)
    except _SOLVER_FAILURES as exc:  # a callable family may refuse its own optimum
        ok, message = False, f"family(params) fails at the final parameters: {exc}"
        law = make(start)
    return OutputErrorFit(law=law, params=np.asarray(res.x, dtype=float), family=name,
                          centerline_rms=rms, nfev=calls[0], success=ok, message=message,
                          seconds=time.perf_counter() - t0, x0=start)
