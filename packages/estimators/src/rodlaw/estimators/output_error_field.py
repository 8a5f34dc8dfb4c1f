"""Output-error estimation of a per-cell stiffness field EI(s) through the forward solver.

The per-cell stiffnesses ``EI_i`` (``n_cells`` equal cells on ``[0, L]``, linear law in each)
are fitted to the measured centerlines of all calibration loads at once by Levenberg-Marquardt
(Gauss-Newton with an adaptive damping, Nielsen's update) on

    Phi(p) = sum_loads sum_j |r_rod(s_j; p) - points_j|^2 / L^2 + lambda |D2 p|^2,

with ``p = log EI`` (positive stiffnesses) and ``D2`` the second difference over the cells
(a roughness, Tikhonov, penalty that leaves a uniform and a linear log EI free). The
Jacobian of the centerlines is exact: :func:`rodlaw.rod.planar_sensitivity` (the implicit-
function derivative of the collocated forward solution, no finite differences). The start
is the homogeneous fit (the same Levenberg-Marquardt restricted to a uniform log EI, from the
linear tip-deflection estimate).

The penalty weight
------------------
``penalty="auto"``: with three or more loads, **leave-one-load-out shape error** over a grid
of weights (``lambda_ref * 10**k``, ``lambda_ref = trace(J^T J) / trace(D2^T D2)`` at the
start, ``k`` in ``-6..0``): for each weight, each load is held out, the field is fitted on the
others (``loo_steps`` Gauss-Newton steps from the full-data fit at that weight, default two, or
to convergence) and the held-out centerline predicted by the forward solver; the score is the
mean of the held-out RMS (of ``|r - points| / L``) and the largest weight whose score is
within one standard error of the best is chosen (the one-standard-error rule, toward the
smoother field), the standard error being that of the paired per-load differences from the
best (every weight is scored on the same held-out loads; with three loads the spread of a
weight's own scores is as large as their mean and would accept any weight). With one or two
loads, **generalized cross-validation** ``GCV = N |r|^2 / (N - tr H)^2`` (``H`` the hat matrix
of the linearized penalized problem, ``N`` the residual coordinates at s > 0), its minimum.
A number is used as given.

Typed cells
-----------
With ``cell_types`` (one label per cell, e.g. a sequence) the automatic choice also scores
two tied fields: one EI per type (``p = T c``, ``T`` the 0/1 map of cells to types, no
penalty: a few parameters) and one EI per type with the clamp cell free (an explicit end term
for the clamp's boundary layer). All candidates are scored alike (held-out RMS, or GCV) and
the rule takes the **fewest effective parameters** (``tr H``; the number of types, plus one
for the end term) within one standard error of the best: a typed field is kept only where
the shapes support it as well as the free field. Measured on the built-in ``sequence``
scene (30 cells, 4 letters, three loads): the typed field with the end term is chosen
(5 parameters against 11.4), per-cell EI 1.3 % RMS from the profile over the interior cells
(the free field: 18 %), the same validation error. ``model="typed"`` or ``"typed+clamp"``
fits that field alone (the study's refits of the chosen model).

The band
--------
The Gauss-Newton covariance of ``log EI``: ``sigma^2 (J^T J + lambda D2^T D2)^{-1}`` with the
residual variance ``sigma^2 = |r|^2 / (N - tr H)``; the band is ``EI exp(-+2 sd)`` (about
95 %). Directions of tiny singular value of ``J`` (below ``rcond`` times the largest) are not
identified by the centerlines; the cells that lie mostly (> 50 % of their weight) in them are
listed in ``unidentified``.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from rodlaw.rod import (
    CollocationError,
    LinearLaw,
    PiecewiseField,
    PiecewiseLaw,
    Rod,
    SensitivitySolution,
    SeparableLaw,
    planar_sensitivity,
)

from .output_error import check_shapes

__all__ = ["FieldOutputErrorFit", "OutputErrorConvergenceError", "fit_output_error_field"]

log = logging.getLogger("rodlaw.estimators")

_GRID = tuple(range(-6, 1))  # decades of lambda_ref of the automatic penalty grid
_MAX_DAMPING = 1e12
_UNIT = LinearLaw(1.0)
_START_XTOL = 1e-5  # the homogeneous start's step tolerance (log EI)
_FTOL = 1e-8  # converged when Phi decreases by less than this fraction
#: Initial damping of the automatic grid's fits: each starts from the converged homogeneous
#: fit, where Gauss-Newton steps are good (measured: 10 % fewer forward solves than 1e-4, the
#: same fields to the convergence tolerance).
_GRID_DAMPING = 1e-6


class OutputErrorConvergenceError(RuntimeError):
    """The Levenberg-Marquardt iteration of :func:`fit_output_error_field` did not converge."""


@dataclass
class FieldOutputErrorFit:
    """The result of :func:`fit_output_error_field`.

    Attributes
    ----------
    edges : ndarray of shape (m + 1,)
        Cell edges (length units), equal cells on [0, L].
    stiffness : ndarray of shape (m,)
        Fitted EI per cell (force x length^2).
    band : ndarray of shape (m, 2)
        (low, high) of each EI: ``EI exp(-+2 sd(log EI))`` from the Gauss-Newton covariance
        (see the module notes).
    log_sd : ndarray of shape (m,)
        Standard deviation of each log EI.
    penalty : float
        The roughness weight lambda used.
    penalty_rule : str
        ``"leave-one-load-out"``, ``"gcv"`` or ``"given"``.
    penalty_scores : list of (float, float, float)
        ``(lambda, score, standard error)`` per candidate (empty for ``"given"``): the mean
        held-out centerline RMS (/L) for leave-one-load-out, the GCV value for GCV (its
        standard error NaN).
    penalty_reason : str
        Why this weight was chosen.
    iterations : int
        Levenberg-Marquardt iterations of the final fit.
    centerline_rms : ndarray of shape (n_loads,)
        RMS over the stations of each load of ``|r_rod(s_j) - points_j| / L``.
    condition_number : float
        Of the centerline Jacobian d r / d log EI (all loads stacked; inf if rank deficient).
    singular_values : ndarray of shape (m,), or (k,) for a typed field
        Of that Jacobian (length units / L: the residual scale), descending (with respect to
        the k tied parameters of a typed field).
    unidentified : tuple of int
        Cells mostly in the directions of singular value below ``rcond`` times the largest.
    residual_variance : float
        sigma^2 of the residual coordinates (dimensionless, / L^2).
    effective_parameters : float
        tr H, the effective number of parameters of the penalized fit.
    homogeneous_stiffness : float
        The uniform EI of the starting homogeneous fit.
    seconds : float
        Wall time (s), penalty selection included.
    model : str
        The field fitted: ``"per-cell"`` (one EI per cell, penalized), ``"typed"`` (one EI
        per label of ``cell_types``) or ``"typed+clamp"`` (and the clamp cell free).
    cell_types : tuple of str or None
        The labels per cell when a typed model was fitted.
    """

    edges: np.ndarray
    stiffness: np.ndarray
    band: np.ndarray
    log_sd: np.ndarray
    penalty: float
    penalty_rule: str
    penalty_scores: list[tuple[float, float, float]]
    penalty_reason: str
    iterations: int
    centerline_rms: np.ndarray
    condition_number: float
    singular_values: np.ndarray
    unidentified: tuple[int, ...]
    residual_variance: float
    effective_parameters: float
    homogeneous_stiffness: float
    seconds: float
    model: str = "per-cell"
    cell_types: tuple[str, ...] | None = None

    def to_law(self) -> PiecewiseLaw:
        """The fitted field as a :class:`rodlaw.rod.PiecewiseLaw` of linear laws."""
        return PiecewiseLaw.linear(self.edges, self.stiffness)


@dataclass(frozen=True)
class _Load:
    s: np.ndarray
    points: np.ndarray
    force: np.ndarray
    moment: np.ndarray


def _check(shapes: Any, loads: Any, length: float) -> list[_Load]:
    """:func:`rodlaw.estimators.output_error.check_shapes`, and planar loads in x-y."""
    out = []
    for i, sh in enumerate(check_shapes(shapes, loads, length)):
        f, m = sh.force, sh.moment
        if f[2] != 0 or m[0] != 0 or m[1] != 0:
            raise ValueError(f"loads[{i}]: fit_output_error_field supports planar loads in the "
                             f"x-y plane (force (Fx, Fy, 0), moment (0, 0, Mz)), got force "
                             f"{f.tolist()} and moment {m.tolist()}")
        out.append(_Load(sh.s, sh.points, f, m))
    return out


def _second_difference(m: int) -> np.ndarray:
    if m < 3:
        return np.zeros((0, m))
    d = np.zeros((m - 2, m))
    i = np.arange(m - 2)
    d[i, i], d[i, i + 1], d[i, i + 2] = 1.0, -2.0, 1.0
    return d


class _Model:
    """Residuals and exact Jacobians of the loads at log EI, with warm starts per load."""

    def __init__(self, data: list[_Load], edges: np.ndarray, length: float, tol: float) -> None:
        self.data, self.edges, self.L, self.tol = data, edges, length, tol
        self.states: list[SensitivitySolution | None] = [None] * len(data)
        self.nodes: int | None = None

    def evaluate(self, p: np.ndarray, which: Sequence[int], adaptive: bool = False
                 ) -> tuple[list[np.ndarray], list[np.ndarray], list[SensitivitySolution]]:
        # EI_i as a per-cell factor on a unit linear law: the same law as
        # PiecewiseLaw.linear(edges, exp(p)), built without one LinearLaw per cell
        law = SeparableLaw(PiecewiseField(self.edges, np.exp(p)), _UNIT)
        rod = Rod(self.L, (law, law), _UNIT)
        res, jac, sols = [], [], []
        for k in which:
            d = self.data[k]
            nodes = None if (adaptive or self.nodes is None) else self.nodes
            sol, j = planar_sensitivity(rod, d.force, d.moment, d.s, tol=self.tol, nodes=nodes,
                                        initial=self.states[k])
            res.append(((sol.positions - d.points) / self.L).ravel())
            jac.append(j.reshape(-1, p.size) / self.L)
            sols.append(sol)
        return res, jac, sols

    def commit(self, which: Sequence[int], sols: list[SensitivitySolution]) -> None:
        for k, sol in zip(which, sols, strict=True):
            self.states[k] = sol
            if self.nodes is None or sol.nodes > self.nodes:
                self.nodes = sol.nodes


def _lm(model: _Model, which: Sequence[int], p0: np.ndarray, lam: float, dtd: np.ndarray,
        max_iter: int, xtol: float, basis: np.ndarray | None = None, mu0: float = 1e-4
        ) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Levenberg-Marquardt on Phi; ``basis`` (m, k) restricts p = basis @ c (the start's
    uniform fit); ``mu0`` is the initial damping (relative to the diagonal). Returns p, the
    stacked residual, the stacked Jacobian and iterations."""
    def stacked(p: np.ndarray) -> tuple[np.ndarray, np.ndarray, list]:
        r, j, sols = model.evaluate(p, which)
        return np.concatenate(r), np.vstack(j), sols

    b = np.eye(p0.size) if basis is None else basis
    c = np.linalg.lstsq(b, p0, rcond=None)[0]
    p = b @ c
    r, jf, sols = stacked(p)
    model.commit(which, sols)
    pen = b.T @ dtd @ b
    phi = float(r @ r + lam * (p @ dtd @ p))
    mu, nu = mu0, 2.0  # damping and its growth on a rejected step (Nielsen's update)
    for it in range(1, max_iter + 1):
        j = jf @ b
        a = j.T @ j + lam * pen
        g = j.T @ r + lam * (b.T @ (dtd @ p))
        scale = np.maximum(np.diag(a), 1e-300 + 1e-12 * float(np.max(np.diag(a))))
        while True:
            step = np.linalg.solve(a + mu * np.diag(scale), -g)
            predicted = -float(2 * step @ g + step @ a @ step)  # model decrease of Phi
            trial = p + b @ step
            try:
                rt, jt, st = stacked(trial)
                phit = float(rt @ rt + lam * (trial @ dtd @ trial))
            except (CollocationError, ValueError, ArithmeticError) as exc:
                log.debug("field output error: forward solve failed at a trial step (%s)", exc)
                phit = math.inf
            if phit < phi:
                break
            if predicted <= 1e-13 * phi + 1e-32:  # at the round-off floor of Phi: converged
                return p, r, jf, it
            mu *= nu
            nu *= 2.0
            if mu > _MAX_DAMPING:
                raise OutputErrorConvergenceError(
                    f"fit_output_error_field: Levenberg-Marquardt made no progress (damping "
                    f"{mu:.3g}, Phi = {phi:.6g}) after {it} iterations: the forward solves fail "
                    "near the start; give a closer start_stiffness or check the loads")
        model.commit(which, st)
        decrease = phi - phit
        p, r, jf, phi = trial, rt, jt, phit
        rho = decrease / max(predicted, 1e-300)  # gain ratio
        mu = max(mu * max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3), 1e-15)
        nu = 2.0
        if float(np.max(np.abs(b @ step))) <= xtol or decrease <= _FTOL * (phi + decrease):
            return p, r, jf, it
    raise OutputErrorConvergenceError(
        f"fit_output_error_field: Levenberg-Marquardt did not converge in max_iter = {max_iter} "
        f"iterations (Phi = {phi:.6g}, last step {float(np.max(np.abs(b @ step))):.3g} in log "
        f"EI, xtol = {xtol:g}): raise max_iter or the penalty")


def _refit_steps(model: _Model, rest: list[int], fit: tuple, offsets: np.ndarray, lam: float,
                 dtd: np.ndarray, steps: int, basis: np.ndarray | None = None) -> np.ndarray:
    """``steps`` Gauss-Newton steps of the fit on the loads ``rest`` from the full-data fit
    ``fit`` (its stacked residual and Jacobian give the first step without a solve); ``basis``
    (m, k) restricts the steps to ``p = basis @ c``."""
    p, r_all, j_all = fit[0], fit[1], fit[2]
    b = np.eye(p.size) if basis is None else basis
    pen = b.T @ dtd @ b
    rows = np.concatenate([np.arange(offsets[k], offsets[k + 1]) for k in rest])
    r, j = r_all[rows], j_all[rows]
    for i in range(steps):
        if i:
            res, jac, sols = model.evaluate(p, rest)
            model.commit(rest, sols)
            r, j = np.concatenate(res), np.vstack(jac)
        jb = j @ b
        a = jb.T @ jb + lam * pen
        g = jb.T @ r + lam * (b.T @ (dtd @ p))
        p = p + b @ np.linalg.lstsq(a, -g, rcond=1e-14)[0]
    return p


def _type_maps(cell_types: Sequence[str] | None, m: int, single: bool = False
               ) -> dict[str, np.ndarray]:
    """The tied parameterizations of typed cells: ``{"typed": T, "typed+clamp": T'}`` (m, k)
    0/1 maps of cells to parameters (``T'``: the clamp cell its own parameter); empty without
    types, with one label (``single``: then ``"typed"`` is the one uniform parameter, as asked
    for by ``model="typed"``), or when a map would not be smaller than the cells."""
    if cell_types is None:
        return {}
    labels = list(cell_types) if isinstance(cell_types, str) else [str(v) for v in cell_types]
    if len(labels) != m:
        raise ValueError(f"cell_types must hold one label per cell ({m}), got {len(labels)}")
    types = list(dict.fromkeys(labels))
    if len(types) < 2:
        return {"typed": np.ones((m, 1))} if single and m > 1 else {}
    t = np.zeros((m, len(types)))
    t[np.arange(m), [types.index(v) for v in labels]] = 1.0
    maps = {"typed": t}
    clamp = np.column_stack([t, np.eye(m)[:, 0]])
    clamp[0, :len(types)] = 0.0
    clamp = clamp[:, np.any(clamp != 0, axis=0)]  # a type seen only at the clamp: no column
    if clamp.shape[1] < m and clamp.shape[1] > t.shape[1]:
        maps["typed+clamp"] = clamp
    return {k: v for k, v in maps.items() if v.shape[1] < m}


def _tip_start(data: list[_Load], length: float) -> float:
    """EI from the linear (small-deflection) transverse deflection at the last station."""
    num = den = 0.0
    for d in data:
        s = d.s[-1]
        b = d.force[1] * (length * s**2 / 2 - s**3 / 6) + d.moment[2] * s**2 / 2
        num += b * d.points[-1, 1]
        den += d.points[-1, 1] ** 2
    if not (den > 0 and num > 0):
        raise ValueError("cannot start from the tip deflection (no transverse deflection in the "
                         "direction of the loads); give start_stiffness=")
    return num / den


def _hat_trace(j: np.ndarray, lam: float, dtd: np.ndarray) -> tuple[float, np.ndarray]:
    a = j.T @ j + lam * dtd
    ainv = np.linalg.pinv(a, rcond=1e-14)
    return float(np.trace(ainv @ (j.T @ j))), ainv


def _describe(c: dict[str, Any]) -> str:
    """A candidate field in words."""
    if c["basis"] is None:
        return f"one EI per cell, roughness weight {c['lam']:.3g}"
    extra = " and the clamp cell free" if c["name"] == "typed+clamp" else ""
    return f"one EI per type ({c['basis'].shape[1]} parameters{extra})"


def _paired_one_se(scores: list[tuple[float, float, float]], folds: list[np.ndarray],
                   best: int, sizes: Sequence[float]) -> tuple[int, float, float]:
    """The one-standard-error rule on paired differences: the candidate of fewest effective
    parameters ``sizes`` whose held-out RMS exceeds the best's by at most the standard error
    of that excess over the loads.

    Every weight is scored on the same held-out loads, and which load is held out moves every
    weight's error alike (a hard load is hard for all): the spread of each weight's own
    scores (3 loads: a standard error near the mean itself) would accept any weight. The
    spread of the per-load differences is the uncertainty of the comparison. Returns
    (chosen index, its mean excess, the standard error of the excess).
    """
    ref = folds[best]
    out = (best, 0.0, 0.0)
    for i in range(len(scores)):
        if not np.all(np.isfinite(folds[i])):  # a refit that could not predict a load
            continue
        d = folds[i] - ref
        se = float(np.std(d, ddof=1) / math.sqrt(d.size))
        if float(np.mean(d)) <= se and sizes[i] < sizes[out[0]]:
            out = (i, float(np.mean(d)), se)
    return out


def fit_output_error_field(shapes: Sequence[Any], loads: Sequence[Any], *, n_cells: int,
                           length: float, penalty: float | str = "auto",
                           penalties: Sequence[float] | None = None, rcond: float = 1e-3,
                           max_iter: int = 100, xtol: float = 1e-8, tol: float = 1e-11,
                           start_stiffness: float | None = None,
                           loo_steps: int | None = 2,
                           cell_types: Sequence[str] | None = None,
                           model: str = "auto") -> FieldOutputErrorFit:
    """Fit per-cell stiffnesses EI_i to the centerlines of all loads through the forward solver.

    Parameters
    ----------
    shapes : sequence of (s, points)
        Measured centerlines: arc length ``s`` of shape (n,) from 0 (the clamp, length units)
        to at most ``length``, and ``points`` of shape (n, 3), n >= 5, clamp first with
        tangent +x (shifted so that ``points[0]`` is the origin).
    loads : sequence of (force, moment)
        Dead tip wrench of each shape, in the x-y plane: force (Fx, Fy, 0), moment (0, 0, Mz).
    n_cells : int >= 1
        Number of equal cells (one EI each).
    length : float > 0
        Rod length L (length units).
    penalty : "auto" or float >= 0
        Roughness weight lambda (dimensionless, like the residuals / L), or ``"auto"``:
        leave-one-load-out with >= 3 loads, GCV otherwise (module notes).
    penalties : sequence of float >= 0, optional
        Candidate weights for ``"auto"`` (default ``lambda_ref * 10**k``, k = -6..0).
    rcond : float in (0, 1), default 1e-3
        Relative singular value below which a direction of the Jacobian is not identified.
    max_iter : int >= 1, default 100
        Largest Levenberg-Marquardt iterations per fit.
    xtol : float > 0, default 1e-8
        Converged when the largest step in log EI is below it (or Phi stops decreasing at its
        round-off floor).
    tol : float, default 1e-11
        Forward solver tolerance (:func:`rodlaw.rod.planar_sensitivity`).
    start_stiffness : float > 0, optional
        Start of the homogeneous fit; default the linear tip-deflection estimate.
    loo_steps : int >= 1 or None, default 2
        Gauss-Newton steps of each leave-one-load-out refit, from the full-data fit at the
        same weight (the held-out centerline is then predicted by an exact forward solve);
        None refits to convergence (Levenberg-Marquardt, slower). Measured on 30 cells and
        three loads with noise: two steps give the converged refits' scores to 2 digits.
    cell_types : sequence of str, optional
        One label per cell, clamp first (e.g. a sequence ``"ATGC..."``): the automatic
        choice also scores one EI per label, and one per label with the clamp cell free
        (module notes).
    model : {"auto", "per-cell", "typed", "typed+clamp"}, default "auto"
        The field: ``"auto"`` chooses among the per-cell weights and (with ``cell_types`` and
        ``penalty="auto"``) the typed fields; ``"per-cell"`` ignores the types; ``"typed"``
        and ``"typed+clamp"`` fit that typed field alone (no penalty; ``cell_types`` needed).

    Returns
    -------
    FieldOutputErrorFit

    Raises
    ------
    ValueError
        Bad shapes or loads (3-D loads included), bad parameters.
    OutputErrorConvergenceError
        A fit did not converge (never an unconverged result).
    """
    t0 = time.perf_counter()
    if not (isinstance(n_cells, int | np.integer) and not isinstance(n_cells, bool)
            and n_cells >= 1):
        raise ValueError(f"n_cells must be an int >= 1, got {n_cells!r}")
    if not (isinstance(length, int | float) and math.isfinite(length) and length > 0):
        raise ValueError(f"length must be a finite number > 0, got {length!r}")
    if not (isinstance(max_iter, int | np.integer) and max_iter >= 1):
        raise ValueError(f"max_iter must be an int >= 1, got {max_iter!r}")
    if not (0 < rcond < 1):
        raise ValueError(f"rcond must be in (0, 1), got {rcond!r}")
    if not (xtol > 0):
        raise ValueError(f"xtol must be > 0, got {xtol!r}")
    if isinstance(penalty, str):
        if penalty != "auto":
            raise ValueError(f"penalty must be 'auto' or a number >= 0, got {penalty!r}")
    elif not (math.isfinite(float(penalty)) and float(penalty) >= 0):
        raise ValueError(f"penalty must be 'auto' or a finite number >= 0, got {penalty!r}")
    if loo_steps is not None and not (isinstance(loo_steps, int | np.integer)
                                      and loo_steps >= 1):
        raise ValueError(f"loo_steps must be an int >= 1 or None, got {loo_steps!r}")
    if model not in ("auto", "per-cell", "typed", "typed+clamp"):
        raise ValueError(f"model must be 'auto', 'per-cell', 'typed' or 'typed+clamp', got "
                         f"{model!r}")
    L = float(length)
    m = int(n_cells)
    maps = _type_maps(cell_types, m, single=model == "typed") if model != "per-cell" else {}
    if model in ("typed", "typed+clamp") and model not in maps:
        raise ValueError(f"model={model!r} needs cell_types (for 'typed+clamp' with two or "
                         "more labels and a clamp cell whose label occurs elsewhere too)")
    data = _check(shapes, loads, L)
    nl = len(data)
    edges = np.linspace(0.0, L, m + 1)
    d2 = _second_difference(m)
    dtd = d2.T @ d2
    model_ = _Model(data, edges, L, tol)
    everything = list(range(nl))
    ei0 = _tip_start(data, L) if start_stiffness is None else float(start_stiffness)
    if not (math.isfinite(ei0) and ei0 > 0):
        raise ValueError(f"start_stiffness must be a finite number > 0, got {start_stiffness!r}")
    # the homogeneous fit: a uniform log EI
    ones = np.ones((m, 1))
    p_h, _, j_h, _ = _lm(model_, everything, np.full(m, math.log(ei0)), 0.0, dtd, max_iter,
                         max(xtol, _START_XTOL), basis=ones)
    ei_h = float(math.exp(p_h[0]))
    n_res = sum(3 * int(np.count_nonzero(d.s > 0)) for d in data)
    scores: list[tuple[float, float, float]] = []
    cands: list[dict[str, Any]] = []  # every candidate field: name, lam, basis, fit, size
    basis: np.ndarray | None = None
    name = "per-cell"
    if model in ("typed", "typed+clamp"):
        name, basis, lam, rule, reason = model, maps[model], 0.0, "given", f"{model}, as given"
        p, r, j, iters = _lm(model_, everything, p_h, 0.0, dtd, max_iter, xtol, basis=basis)
    elif isinstance(penalty, str):
        if penalties is None:
            ref = float(np.trace(j_h.T @ j_h)) / max(float(np.trace(dtd)), 1e-300)
            grid = [ref * 10.0**k for k in _GRID]
        else:
            grid = [float(v) for v in penalties]
            if not grid or any(not (math.isfinite(v) and v >= 0) for v in grid):
                raise ValueError(f"penalties must be finite numbers >= 0, got {penalties!r}")
        grid = sorted(set(grid), reverse=True)  # each fit from the homogeneous one
        offsets = np.cumsum([0] + [3 * d.s.size for d in data])
        cands = [{"name": "per-cell", "lam": lam, "basis": None} for lam in grid]
        cands += [{"name": k, "lam": 0.0, "basis": b} for k, b in maps.items()]
        for c in list(cands):
            b = c["basis"]
            try:
                c["fit"] = fit = _lm(model_, everything, p_h, c["lam"], dtd, max_iter, xtol,
                                     basis=b, mu0=_GRID_DAMPING)
            except (OutputErrorConvergenceError, CollocationError) as exc:
                if b is None:  # a roughness weight of the free field: the fit fails
                    raise
                log.info("fit_output_error_field: the %s field is not scored: %s",
                         c["name"], exc)  # a typed field the shapes do not follow
                cands.remove(c)
                continue
            c["size"] = (_hat_trace(fit[2], c["lam"], dtd)[0] if b is None
                         else float(b.shape[1]))
            if nl >= 3:
                held = []
                for h in everything:
                    rest = [k for k in everything if k != h]
                    try:
                        if loo_steps is None:
                            p_h_out = _lm(model_, rest, p_h, c["lam"], dtd, max_iter, xtol,
                                          basis=b)[0]
                        else:
                            p_h_out = _refit_steps(model_, rest, fit, offsets, c["lam"], dtd,
                                                   loo_steps, basis=b)
                        res_h, _, sols = model_.evaluate(p_h_out, [h])
                    except (OutputErrorConvergenceError, CollocationError, ValueError,
                            ArithmeticError) as exc:  # the refit cannot predict load h
                        log.info("fit_output_error_field: %s without load %d: %s",
                                 _describe(c), h + 1, exc)
                        held.append(math.inf)
                        continue
                    model_.commit([h], sols)
                    n_h = int(np.count_nonzero(data[h].s > 0))
                    held.append(float(np.sqrt(res_h[0] @ res_h[0] / max(n_h, 1))))
                c["folds"] = np.array(held)
                finite = bool(np.all(np.isfinite(c["folds"])))
                c["score"] = float(np.mean(held)) if finite else math.inf
                c["se"] = float(np.std(held, ddof=1) / math.sqrt(nl)) if finite else math.inf
            else:
                rr = float(fit[1] @ fit[1])
                c["score"], c["se"] = n_res * rr / max(n_res - c["size"], 1e-300) ** 2, math.nan
        scores = [(c["lam"], c["score"], c["se"]) for c in cands if c["basis"] is None]
        best = min(range(len(cands)), key=lambda i: cands[i]["score"])
        what = (f"over {len(grid)} roughness weights"
                + (f" and the {' and '.join(maps)} field(s)" if maps else ""))
        if nl >= 3:
            rule = "leave-one-load-out"
            chosen, excess, se = _paired_one_se([(c["lam"], c["score"], c["se"]) for c in cands],
                                                [c["folds"] for c in cands], best,
                                                [c["size"] for c in cands])
            reason = (f"the fewest effective parameters ({cands[chosen]['size']:.3g}) whose mean "
                      f"held-out centerline RMS ({cands[chosen]['score']:.3g} L) is within one "
                      f"standard error of the best ({cands[best]['score']:.3g} L, "
                      f"{_describe(cands[best])}), paired over the same held-out loads: "
                      f"{excess:.3g} above it, standard error {se:.3g} L; {what}")
        else:
            rule, chosen = "gcv", best
            reason = (f"the minimum of generalized cross-validation ({nl} load(s): fewer than 3 "
                      f"for leave-one-load-out) {what}")
        c = cands[chosen]
        name, basis, lam = c["name"], c["basis"], c["lam"]
        p, r, j, iters = c["fit"]
        reason = f"{_describe(c)}: {reason}"
    else:
        lam, rule = float(penalty), "given"
        reason = "given"
        p, r, j, iters = _lm(model_, everything, p_h, lam, dtd, max_iter, xtol)
    # the final state at the adaptive resolution (the fixed-resolution fit checked)
    res, jacs, sols = model_.evaluate(p, everything, adaptive=True)
    r, j = np.concatenate(res), np.vstack(jacs)
    rms = np.array([float(np.sqrt(v @ v / max(int(np.count_nonzero(d.s > 0)), 1)))
                    for v, d in zip(res, data, strict=True)])
    b = np.eye(m) if basis is None else basis  # the parameters: p = b @ c
    jb = j @ b
    tr, ainv = _hat_trace(jb, lam, b.T @ dtd @ b)
    sigma2 = float(r @ r) / max(n_res - tr, 1.0)
    sd = np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", b, ainv, b), 0.0) * sigma2)
    ei = np.exp(p)
    sv, vt = np.linalg.svd(jb, full_matrices=False)[1:]
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf
    small = sv < rcond * sv[0]
    weight = b @ np.sum(vt[small] ** 2, axis=0) if small.any() else np.zeros(m)
    unidentified = tuple(int(i) for i in np.flatnonzero(weight > 0.5))
    out = FieldOutputErrorFit(
        edges=edges, stiffness=ei, band=np.stack([ei * np.exp(-2 * sd), ei * np.exp(2 * sd)],
                                                 axis=1),
        log_sd=sd, penalty=float(lam), penalty_rule=rule, penalty_scores=scores,
        penalty_reason=reason, iterations=int(iters), centerline_rms=rms,
        condition_number=cond, singular_values=sv, unidentified=unidentified,
        residual_variance=sigma2, effective_parameters=tr, homogeneous_stiffness=ei_h,
        seconds=time.perf_counter() - t0, model=name,
        cell_types=None if basis is None else tuple(
            list(cell_types) if isinstance(cell_types, str) else map(str, cell_types or ())))
    log.info("fit_output_error_field: %d cells, %d loads, lambda %.3g (%s), RMS %s, cond %.3g",
             m, nl, lam, rule, np.array2string(rms, precision=3), cond)
    return out
