"""Identifiability of a stiffness field EI(s) from the centerlines themselves.

The per-cell estimators judge identifiability from the sample-space design (``q = EI kappa`` per
cell, :func:`rodlaw.estimators.cells.identifiability`). That is overconfident: what is measured
is the centerline, the double integral of ``q / EI``, and it averages cell-to-cell alternation
away (the Jacobian of three 30-cell calibration centerlines with respect to the 30 log
stiffnesses has a condition number of a few 1e4), as it hides a cell near a free end under a tip
force (``q -> 0`` there). :func:`identifiability_from_shapes` measures what the **shapes**
determine.

Method (linearized, at the fitted law)
--------------------------------------
For each calibration load ``l`` (a dead planar tip wrench), the exact discrete sensitivity of
the centerline at the stations with respect to the log stiffness factor of each cell,
``J_l = d r(s_i) / d log c_k`` (:func:`rodlaw.rod.planar_sensitivity`: the implicit-function
derivative of the Chebyshev collocation, not a finite difference), is stacked over the loads
and both in-plane coordinates into ``J`` (rows: loads x stations x (x, y); columns: cells). With
a parameterization ``log EI = log EI_fit + B theta`` (``B`` the identity: one parameter per
cell; or e.g. a cell-type indicator matrix) the Gauss-Newton (linearized least-squares)
covariance of the parameters at a noise ``sigma`` per coordinate is

    cov(theta) = sigma^2 (B^T J^T J B)^+  =  sigma^2 V diag(1 / S_i^2) V^T

from the SVD ``J B = U S V^T``. The noise level is ``sigma = max(noise, model_error)``: the
measurement noise per coordinate and the model-error floor, the RMS residual per coordinate of
the fitted law's centerlines against the measured ones (given, or computed here from
``shapes``); a fitted law that misses its own calibration shapes by more than the noise cannot
resolve a direction that moves them by less.

- A **direction** ``V_i`` is identified when its band is narrow, ``z sigma / S_i <=
  ln(identify_factor)`` (``z`` the normal quantile of ``level``; default: a 95% band within a
  factor 2).
- The **per-cell band** of ``EI_j`` is ``EI_j exp(+- z sd_j)`` with ``sd_j^2 =
  (B cov B^T)_jj`` over **every** direction, so that a cell with weight in a poorly determined
  direction gets a wide band (the pseudo-inverse is not truncated: truncation would claim that
  the undetermined directions are known to be zero). Directions in the numerical null space
  (``S_i <= 1e-12 S_max max(J.shape)``) have an infinite variance; every half-width is capped
  at ``ln(MAX_BAND_FACTOR)`` (:data:`rodlaw.estimators.cells.MAX_BAND_FACTOR`, as
  :func:`~rodlaw.estimators.cells.log_band`). A cell is identified when its band lies within
  ``identify_factor``. Beyond a factor of about 1.5 the linearization is only an order of
  magnitude: such a band says "not determined by the centerlines", not a calibrated interval.
- **Advice**: each candidate extra load (default: a pure tip moment, a tip shear of the
  opposite sign to the calibration's, a tip force with a counter-moment, each scaled so that
  its largest bending moment equals the calibration's largest) is added to ``J`` (its
  sensitivity at the same law) and the analysis repeated; the candidates are ranked by
  identified directions, then identified cells, then the mean log half-width of the cells.

Costs: one collocation solve with its sensitivity per load (a sparse LU; a per-cell linear
law of 30 cells: a few ms per load from a warm start, the measured shape when ``shapes`` is
given). Planar dead loads only (x-y plane, bending about a2).
"""

from __future__ import annotations

import logging
import math
import numbers
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from statistics import NormalDist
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
    TabulatedLaw,
    is_field_law,
    planar_sensitivity,
)

from .cells import MAX_BAND_FACTOR

__all__ = ["DEFAULT_IDENTIFY_FACTOR", "CandidateLoad", "ShapeIdentifiability",
           "default_candidate_loads", "identifiability_from_shapes"]

log = logging.getLogger("rodlaw.estimators")

#: Default band factor within which a direction or a cell counts as identified.
DEFAULT_IDENTIFY_FACTOR = 2.0
#: Singular values below this fraction of the largest (times max(J.shape)) are the null space.
_NULL_RTOL = 1e-12
#: Chebyshev intervals per cell of the warm start built here (any value: it is resampled).
_START_NODES = 8
#: The small-deflection warm start of a load with a tip force is used only when its largest
#: tangent angle is below this (rad); beyond it the default start of
#: :func:`planar_sensitivity` (continuation from the straight rod) is safer. A pure moment's is
#: exact for a linear law per cell, and used at any angle.
_LINEAR_START_MAX_ANGLE = 1.0
#: Tabulated laws cover |kappa| up to this multiple of the largest moment bound over the
#: smallest stiffness at zero.
_TABLE_MARGIN = 1.5


@dataclass(frozen=True)
class CandidateLoad:
    """A candidate extra calibration load and what adding it would identify.

    Attributes
    ----------
    name : str
        What the load is (e.g. ``"pure tip moment"``).
    force, moment : tuple of float
        The dead tip wrench (force units; force x length), x-y plane.
    n_identified : int or None
        Identified directions with the load added (None: its solve failed).
    n_cells_identified : int or None
        Cells whose band lies within the identify factor, with the load added.
    mean_log_half_width : float or None
        Mean over the cells of the capped log half-width of the band, with the load added.
    median_band_factor : float or None
        Median over the cells of ``hi / EI`` (``exp`` of the half-width).
    condition_number : float or None
        Of the stacked Jacobian with the load added.
    failed : str or None
        Why its sensitivity could not be computed (None: it was).
    """

    name: str
    force: tuple[float, float, float]
    moment: tuple[float, float, float]
    n_identified: int | None = None
    n_cells_identified: int | None = None
    mean_log_half_width: float | None = None
    median_band_factor: float | None = None
    condition_number: float | None = None
    failed: str | None = None

    def to_dict(self) -> dict[str, Any]:
        """Plain types (JSON-ready apart from a possibly infinite condition number)."""
        return {"name": self.name, "force": list(self.force), "moment": list(self.moment),
                "n_identified": self.n_identified, "n_cells_identified": self.n_cells_identified,
                "mean_log_half_width": self.mean_log_half_width,
                "median_band_factor": self.median_band_factor,
                "condition_number": self.condition_number, "failed": self.failed}


@dataclass(frozen=True)
class ShapeIdentifiability:
    """What the calibration centerlines determine of a stiffness field (see the module notes).

    Attributes
    ----------
    n_cells : int
        Cells m of the field (its parameters' support).
    n_parameters : int
        Parameters p (columns of the basis; m without one).
    parameterization : str
        ``"cells"`` (one log stiffness per cell) or ``"basis"`` (``log EI = B theta``).
    labels : tuple of str
        A name per parameter.
    n_loads, n_stations : int
        Calibration loads and stations per load.
    noise, model_error, sigma : float
        Measurement noise per coordinate, model-error floor (RMS residual per coordinate of
        the fitted law's centerlines against the measured ones; 0 when neither given nor
        computable) and ``sigma = max(noise, model_error)`` (length units).
    length : float
        Rod length L (length units).
    level, identify_factor : float
        Band level and the factor within which a direction or cell counts as identified.
    singular_values : ndarray of shape (p,)
        Of ``J B`` in units of L per unit log factor, largest first.
    condition_number : float
        ``S_max / S_min`` (inf with a null space).
    n_identified : int
        Directions with ``z sigma / S_i <= ln(identify_factor)``.
    cell_singular_values : ndarray of shape (m,)
        Of the per-cell ``J`` (units of L per unit log factor), whatever the basis.
    cell_condition_number : float
    cell_n_identified : int
        Identified directions of the per-cell ``J``.
    stiffness : ndarray of shape (m,)
        The band's centre per cell (force x length^2).
    log_half_width : ndarray of shape (m,)
        ``z sd_j`` of log EI per cell, capped at ``ln(MAX_BAND_FACTOR)``.
    band : ndarray of shape (m, 2)
        ``stiffness * exp(-+ log_half_width)``.
    identified : ndarray of bool, shape (m,)
        Cells whose band lies within ``identify_factor``.
    weakest_direction : ndarray of shape (m,)
        The unit per-cell log-stiffness direction the centerlines see least (per-cell ``J``).
    weakest_checkerboard : float
        ``|cos|`` of the angle between the weakest direction and the cell-to-cell alternation
        ``(-1)^j``.
    jacobian : ndarray of shape (n_loads * n_stations * 2, m)
        The stacked per-cell ``J`` (length units per unit log factor).
    candidates : tuple of CandidateLoad
        Ranked, best first (empty when no candidate was given).
    advice : str
        A sentence: what the shapes identify and the load that would identify more.
    seconds : float
        Wall time of the analysis.
    tabulated : str or None
        How the cells' laws were evaluated with ``tabulate=``: None (as given), ``"linear"``
        (every cell's table linear: a LinearLaw per cell), ``"separable"`` (every table one
        base table times a factor: a SeparableLaw) or ``"tables"`` (a table per cell).
    advice_skipped : str or None
        Why no candidate load was assessed with ``advise="fast"`` (None: not skipped).
    """

    n_cells: int
    n_parameters: int
    parameterization: str
    labels: tuple[str, ...]
    n_loads: int
    n_stations: int
    noise: float
    model_error: float
    sigma: float
    length: float
    level: float
    identify_factor: float
    singular_values: np.ndarray
    condition_number: float
    n_identified: int
    cell_singular_values: np.ndarray
    cell_condition_number: float
    cell_n_identified: int
    stiffness: np.ndarray
    log_half_width: np.ndarray
    band: np.ndarray
    identified: np.ndarray
    weakest_direction: np.ndarray
    weakest_checkerboard: float
    jacobian: np.ndarray = field(repr=False)
    candidates: tuple[CandidateLoad, ...] = ()
    advice: str = ""
    seconds: float = 0.0
    tabulated: str | None = None
    advice_skipped: str | None = None

    @property
    def not_identified(self) -> list[int]:
        """Indices of the cells whose band is wider than ``identify_factor``."""
        return [int(j) for j in np.flatnonzero(~self.identified)]

    @property
    def best_candidate(self) -> CandidateLoad | None:
        """The candidate load that identifies most (None: none given, or all failed)."""
        ok = [c for c in self.candidates if c.failed is None]
        return ok[0] if ok else None

    def to_dict(self) -> dict[str, Any]:
        """The metrics entry (``estimators.<name>.identifiability.shapes``): plain types; the
        Jacobian is left out. Infinite values stay ``inf`` (``rodlaw.core.json_ready`` maps
        them to null)."""
        best = self.best_candidate
        return {
            "method": "linearized Gauss-Newton covariance of the calibration centerlines' exact "
                      "sensitivities (rodlaw.rod.planar_sensitivity) to the log stiffness per "
                      "cell, at the fitted law",
            "parameterization": self.parameterization, "labels": list(self.labels),
            "n_cells": self.n_cells, "n_parameters": self.n_parameters,
            "n_loads": self.n_loads, "n_stations": self.n_stations,
            "noise": self.noise, "model_error": self.model_error, "sigma": self.sigma,
            "sigma_over_L": self.sigma / self.length, "level": self.level,
            "identify_factor": self.identify_factor,
            "singular_values": [float(v) for v in self.singular_values],
            "singular_values_unit": "L per unit log stiffness factor",
            "condition_number": float(self.condition_number),
            "n_identified": self.n_identified,
            "cell_condition_number": float(self.cell_condition_number),
            "cell_n_identified": self.cell_n_identified,
            "band": [[float(a), float(b)] for a, b in self.band],
            "log_half_width": [float(v) for v in self.log_half_width],
            "identified": [bool(v) for v in self.identified],
            "not_identified": self.not_identified,
            "weakest_direction": [float(v) for v in self.weakest_direction],
            "weakest_checkerboard": float(self.weakest_checkerboard),
            "candidates": [c.to_dict() for c in self.candidates],
            "best_candidate": None if best is None else best.name,
            "advice": self.advice, "seconds": float(self.seconds),
            "tabulated": self.tabulated, "advice_skipped": self.advice_skipped,
        }


# ----------------------------------------------------------------------------- input checks
def _positive(value: Any, name: str, *, zero: bool = False) -> float:
    ok = (isinstance(value, numbers.Real) and not isinstance(value, bool)
          and math.isfinite(value) and (value >= 0 if zero else value > 0))
    if not ok:
        raise ValueError(f"{name} must be a finite number {'>= 0' if zero else '> 0'}, got "
                         f"{value!r}")
    return float(value)


def _vec3(value: Any, name: str) -> np.ndarray:
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        v = None
    if v is None or v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be 3 finite numbers (x, y, z components), got {value!r}")
    return v


def _loads(loads: Any, name: str) -> list[tuple[np.ndarray, np.ndarray]]:
    """(force, moment) pairs in the x-y plane; a clear error otherwise."""
    if isinstance(loads, Mapping) or not isinstance(loads, Sequence) or isinstance(loads, str):
        raise ValueError(f"{name} must be a sequence of (force, moment) pairs (or mappings with "
                         f"'force' and 'moment'), got {type(loads).__name__}")
    out = []
    for i, ld in enumerate(loads):
        if isinstance(ld, Mapping):
            f, m = ld.get("force", (0.0, 0.0, 0.0)), ld.get("moment", (0.0, 0.0, 0.0))
            if ld.get("follower", False):
                raise ValueError(f"{name}[{i}] is a follower load: identifiability_from_shapes "
                                 "takes dead loads only (the sensitivities of "
                                 "planar_sensitivity)")
        elif (isinstance(ld, Sequence) and len(ld) == 2) or (
                isinstance(ld, np.ndarray) and ld.shape == (2, 3)):
            f, m = ld
        else:
            raise ValueError(f"{name}[{i}] must be a (force, moment) pair or a mapping with "
                             f"'force' and 'moment', got {ld!r}")
        fv, mv = _vec3(f, f"{name}[{i}] force"), _vec3(m, f"{name}[{i}] moment")
        if fv[2] != 0 or mv[0] != 0 or mv[1] != 0:
            raise ValueError(
                f"{name}[{i}] is out of the x-y plane (force {fv.tolist()}, moment "
                f"{mv.tolist()}): identifiability_from_shapes is planar only (a dead tip force "
                "(Fx, Fy, 0) and moment (0, 0, Mz), bending about a2); a 3-D scene is not "
                "assessed")
        out.append((fv, mv))
    return out


def _cells_law(law: Any, length: float, n_cells: int | None) -> tuple[Any, np.ndarray]:
    """The law as one homogeneous law per cell (the sensitivities' parameters) and its edges."""
    if n_cells is not None and not (isinstance(n_cells, numbers.Integral)
                                    and not isinstance(n_cells, bool) and 1 <= n_cells <= 10_000):
        raise ValueError(f"n_cells must be None (the law's intervals) or an integer in "
                         f"[1, 10000], got {n_cells!r}")
    if not is_field_law(law):
        if not (hasattr(law, "moment") and hasattr(law, "stiffness")):
            raise ValueError(f"law must be a rodlaw.rod Law (homogeneous), a PiecewiseLaw or a "
                             f"SeparableLaw with a PiecewiseField, got {type(law).__name__}")
        m = 1 if n_cells is None else int(n_cells)
        edges = np.linspace(0.0, length, m + 1)
        return PiecewiseLaw(edges, [law] * m), edges
    if isinstance(law, PiecewiseLaw):
        edges = np.asarray(law.edges, dtype=float)
    elif isinstance(law, SeparableLaw) and isinstance(law.field, PiecewiseField):
        edges = np.asarray(law.field.edges, dtype=float)
    else:
        raise ValueError(
            f"law must be constant along s on each cell (a PiecewiseLaw, or a SeparableLaw with "
            f"a PiecewiseField), got {type(law).__name__}"
            + (f" with a {type(law.field).__name__}" if isinstance(law, SeparableLaw) else "")
            + ": the parameters are one stiffness factor per cell")
    if abs(edges[-1] - length) > 1e-9 * length:
        raise ValueError(f"length = {length:g} must be the law's length {edges[-1]:g}")
    if n_cells is None or int(n_cells) == edges.size - 1:
        return law, edges
    new = np.linspace(0.0, length, int(n_cells) + 1)
    off = np.min(np.abs(edges[1:-1, None] - new[None, :]), axis=1) if edges.size > 2 else []
    if np.any(np.asarray(off) > 1e-9 * length):
        raise ValueError(f"n_cells = {n_cells}: every interval edge of the law must be a cell "
                         f"edge (the law has {edges.size - 1} intervals); give n_cells = None "
                         "or a multiple of the law's intervals")
    mids = 0.5 * (new[:-1] + new[1:])
    return PiecewiseLaw(new, [law.at(float(s)) for s in mids]), new


def _tabulated(law: Any, edges: np.ndarray, kappa_max: float, n: int) -> tuple[Any, str | None]:
    """The per-cell law with its cells' laws that are not linear tabulated on ``n`` curvatures of
    ``[-kappa_max, kappa_max]`` (Chebyshev-spaced), reduced where the tables allow it.

    Every table linear (to 1e-10 of the largest moment): a LinearLaw per cell (exact). Every
    table one base table times a factor per cell (same tolerance): ``SeparableLaw(
    PiecewiseField(factors), TabulatedLaw(base))``. Otherwise a PCHIP
    :class:`~rodlaw.rod.TabulatedLaw` per distinct law (linear beyond the table).
    """
    if not isinstance(law, PiecewiseLaw) or all(type(lw) is LinearLaw for lw in law.laws):
        return law, None
    u = 0.5 * (1 - np.cos(np.linspace(0, np.pi, n)))
    k = -kappa_max + 2.0 * kappa_max * u
    distinct: dict[int, int] = {}
    for lw in law.laws:
        distinct.setdefault(id(lw), len(distinct))
    first = {id(lw): lw for lw in law.laws}
    M = np.array([np.asarray(first[key].moment(k), dtype=float) for key in distinct])
    which = np.array([distinct[id(lw)] for lw in law.laws])
    scale = float(np.max(np.abs(M)))
    if not (np.all(np.isfinite(M)) and scale > 0):
        raise ValueError("law: a cell's moment is not finite (or every moment is 0) on the "
                         "curvatures the loads reach")
    tol = 1e-10 * scale
    slope = (M @ k) / float(k @ k)
    if np.max(np.abs(M - slope[:, None] * k[None, :])) <= tol and np.all(slope > 0):
        return PiecewiseLaw.linear(edges, slope[which]), "linear"
    base = M[int(np.argmax(np.linalg.norm(M, axis=1)))]
    c = (M @ base) / float(base @ base)
    if np.max(np.abs(M - c[:, None] * base[None, :])) <= tol and np.all(c > 0):
        return SeparableLaw(PiecewiseField(edges, c[which]), TabulatedLaw(k, base)), "separable"
    tables = [TabulatedLaw(k, row) for row in M]
    return PiecewiseLaw(edges, [tables[j] for j in which]), "tables"


def _basis(basis: Any, labels: Any, m: int) -> tuple[np.ndarray | None, tuple[str, ...]]:
    if basis is None:
        lab = tuple(str(j) for j in range(m)) if labels is None else tuple(map(str, labels))
        if len(lab) != m:
            raise ValueError(f"labels must have one name per cell ({m}), got {len(lab)}")
        return None, lab
    b = np.asarray(basis, dtype=float)
    if b.ndim != 2 or b.shape[0] != m or b.shape[1] < 1 or not np.all(np.isfinite(b)):
        raise ValueError(f"basis must be a finite array of shape (n_cells, p) = ({m}, p >= 1) "
                         f"(log EI per cell = basis @ theta), got shape {b.shape}")
    lab = (tuple(str(j) for j in range(b.shape[1])) if labels is None
           else tuple(map(str, labels)))
    if len(lab) != b.shape[1]:
        raise ValueError(f"labels must have one name per basis column ({b.shape[1]}), got "
                         f"{len(lab)}")
    return b, lab


# ----------------------------------------------------------------------------- the solves
def _lobatto_s(edges: np.ndarray, n: int) -> np.ndarray:
    """(m, n + 1): arc length of the Chebyshev-Lobatto nodes of each cell, from its start."""
    x = np.cos(np.pi * np.arange(n + 1) / n)
    h = np.diff(edges)
    return edges[:-1, None] + 0.5 * h[:, None] * (1.0 - x[None, :])


def _start(edges: np.ndarray, theta_of_s: np.ndarray, s_grid: np.ndarray) -> SensitivitySolution:
    """A warm start for :func:`planar_sensitivity` from theta on a grid of s."""
    sn = _lobatto_s(edges, _START_NODES)
    node_theta = np.interp(sn.ravel(), s_grid, theta_of_s).reshape(sn.shape)
    node_theta[0, 0] = 0.0
    return SensitivitySolution(s=s_grid, positions=np.zeros((s_grid.size, 3)),
                               theta=theta_of_s, tip_angle=float(theta_of_s[-1]), edges=edges,
                               nodes=_START_NODES, node_theta=node_theta,
                               error_estimate=math.nan, iterations=0)


def _shape_start(edges: np.ndarray, s: np.ndarray, pts: np.ndarray) -> SensitivitySolution:
    """Warm start from a measured centerline: its chord angles at the chord midpoints."""
    d = np.diff(pts[:, :2], axis=0)
    phi = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    mid = 0.5 * (s[:-1] + s[1:])
    grid = np.concatenate([[0.0], mid, [edges[-1]]])
    return _start(edges, np.concatenate([[0.0], phi, [phi[-1]]]), grid)


def _linear_start(law: Any, edges: np.ndarray, f: np.ndarray, mo: np.ndarray
                  ) -> SensitivitySolution | None:
    """Small-deflection warm start: theta' = q0(s) / EI(0, s), q0 on the straight rod (exact
    for a pure moment and a linear law per cell); None when a load with a tip force turns it
    more than :data:`_LINEAR_START_MAX_ANGLE` (continuation is safer then)."""
    length = float(edges[-1])
    mids = 0.5 * (edges[:-1] + edges[1:])
    ei = np.asarray(law.stiffness(np.zeros(mids.size), mids), dtype=float)
    if not np.all(np.isfinite(ei) & (ei > 0)):
        return None
    grid = np.linspace(0.0, length, 16 * (edges.size - 1) + 1)
    q0 = mo[2] + f[1] * (length - grid)
    kappa = q0 / ei[np.clip(np.searchsorted(edges, grid, side="right") - 1, 0, ei.size - 1)]
    theta = np.concatenate([[0.0], np.cumsum(0.5 * (kappa[1:] + kappa[:-1]) * np.diff(grid))])
    if np.any(f[:2] != 0) and float(np.max(np.abs(theta))) > _LINEAR_START_MAX_ANGLE:
        return None
    return _start(edges, theta, grid)


def _solve(rod: Rod, law: Any, edges: np.ndarray, f: np.ndarray, mo: np.ndarray,
           s_all: np.ndarray, shape: tuple[np.ndarray, np.ndarray] | None, tol: float,
           nodes: int | None) -> tuple[SensitivitySolution, np.ndarray]:
    start = (_shape_start(edges, *shape) if shape is not None
             else _linear_start(law, edges, f, mo))
    return planar_sensitivity(rod, f, mo, s_all, tol=tol, nodes=nodes, initial=start)


# ----------------------------------------------------------------------------- the analysis
@dataclass(frozen=True)
class _Analysis:
    singular_values: np.ndarray
    condition_number: float
    n_identified: int
    half: np.ndarray
    identified: np.ndarray
    vt: np.ndarray


def _analyse(J: np.ndarray, B: np.ndarray | None, sigma: float, z: float, ln_f: float
             ) -> _Analysis:
    """SVD of ``J B``; per-cell log half-width over every direction (null: infinite, capped)."""
    Jb = J if B is None else J @ B
    p = Jb.shape[1]
    if Jb.shape[0] < p:  # fewer rows than parameters: the missing directions are null
        Jb = np.vstack([Jb, np.zeros((p - Jb.shape[0], p))])
    _, S, vt = np.linalg.svd(Jb, full_matrices=False)
    sv = np.zeros(p)
    sv[:S.size] = S
    s_max = float(sv[0]) if p else 0.0
    null = sv <= _NULL_RTOL * s_max * max(Jb.shape)
    with np.errstate(divide="ignore"):
        sd = np.where(null, np.inf, sigma / np.where(null, 1.0, sv))
    n_ident = int(np.sum(z * sd <= ln_f))
    w = (vt.T if B is None else B @ vt.T)  # (m, p): each direction in per-cell log EI
    var = (w[:, ~null] ** 2) @ (sd[~null] ** 2)
    touches = (w[:, null] ** 2).sum(axis=1) > 1e-12 if null.any() else np.zeros(w.shape[0],
                                                                                  dtype=bool)
    cap = math.log(MAX_BAND_FACTOR)
    half = np.where(touches, cap, np.minimum(z * np.sqrt(var), cap))
    cond = s_max / float(sv[-1]) if p and not null[-1] else math.inf
    return _Analysis(sv, cond, n_ident, half, half <= ln_f, vt)


def default_candidate_loads(q_max: float, length: float, shear_sign: float = 1.0,
                            moment_sign: float = 1.0
                            ) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """The default candidate extra loads, each with a largest bending moment ``q_max``.

    Parameters
    ----------
    q_max : float > 0
        The calibration's largest |bending moment| (force x length).
    length : float > 0
        Rod length L.
    shear_sign, moment_sign : float
        Sign of the calibration's dominant tip shear Fy and of its dominant moment.

    Returns
    -------
    list of (name, force, moment)
        A pure tip moment ``Mz = moment_sign q_max`` (every cell the same moment); a tip shear
        ``Fy = -shear_sign q_max / L`` (the opposite sign); a tip force ``Fy = moment_sign 2
        q_max / L`` with a counter-moment ``Mz = -moment_sign q_max`` (the moment ``q_max (1 -
        2 s / L)``, zero at mid-length).
    """
    q, L = _positive(q_max, "q_max"), _positive(length, "length")
    sm = 1.0 if moment_sign >= 0 else -1.0
    ss = 1.0 if shear_sign >= 0 else -1.0
    zero = np.zeros(3)
    return [("pure tip moment", zero, np.array([0.0, 0.0, sm * q])),
            ("tip shear of the opposite sign", np.array([0.0, -ss * q / L, 0.0]), zero),
            ("tip force with a counter-moment", np.array([0.0, sm * 2.0 * q / L, 0.0]),
             np.array([0.0, 0.0, -sm * q]))]


def _describe(load: tuple[np.ndarray, np.ndarray]) -> str:
    f, m = load
    return (f"force ({f[0]:.4g}, {f[1]:.4g}, 0), moment (0, 0, {m[2]:.4g})")


def identifiability_from_shapes(law: Any, loads: Any, stations: Any, *, length: float,
                                noise: float, model_error: float | None = None,
                                shapes: Any = None, n_cells: int | None = None,
                                basis: Any = None, labels: Any = None, stiffness: Any = None,
                                candidate_loads: Any = None, level: float = 0.95,
                                identify_factor: float = DEFAULT_IDENTIFY_FACTOR,
                                tol: float = 1e-9, nodes: int | None = None,
                                tabulate: int | None = None, advise: str = "always"
                                ) -> ShapeIdentifiability:
    """What the calibration centerlines determine of the stiffness field of ``law``.

    Linearized at ``law`` from the exact sensitivities of the centerlines to the log stiffness
    of each cell (module notes).

    Parameters
    ----------
    law : Law, PiecewiseLaw or SeparableLaw with a PiecewiseField
        The fitted bending law (about a2); constant along s on each cell (a homogeneous law:
        one cell, or ``n_cells`` equal cells).
    loads : sequence of (force, moment) or of mappings with "force", "moment"
        The calibration loads: dead tip wrenches in the x-y plane, force ``(Fx, Fy, 0)``
        (force units) and moment ``(0, 0, Mz)`` (force x length). An out-of-plane component is
        a ValueError (planar only).
    stations : array_like of shape (n_stations,)
        Measured arc lengths in ``[0, L]`` (length units), the same for every load.
    length : float > 0
        Rod length L (length units).
    noise : float >= 0
        Measurement noise per coordinate (length units).
    model_error : float >= 0, optional
        The model-error floor: RMS residual per coordinate of the fitted law's calibration
        centerlines (length units). Default: computed from ``shapes``, else 0.
    shapes : sequence of array_like of shape (n_stations, 2 or 3), optional
        The measured calibration centerlines, one per load (clamp at the origin, tangent +x):
        their residual against the fitted law gives ``model_error`` (the larger of the two
        when both are given), and they start the solves.
    n_cells : int, optional
        Cells (equal, on [0, L]); default the law's intervals. Each interval edge of the law
        must be a cell edge.
    basis : array_like of shape (n_cells, p), optional
        Parameterization ``log EI = log EI_fit + basis @ theta`` (e.g. a cell-type indicator
        matrix: one stiffness per type); default one parameter per cell.
    labels : sequence of str, optional
        A name per parameter (default their indices).
    stiffness : array_like of shape (n_cells,), optional
        The band's centre per cell (force x length^2); default the law's stiffness at zero
        curvature at each cell's midpoint.
    candidate_loads : sequence of (force, moment), or of (name, force, moment), optional
        Extra loads to rank (x-y plane); default :func:`default_candidate_loads` scaled to the
        calibration's largest bending moment; an empty sequence gives no advice.
    level : float in (0, 1), default 0.95
        Level of the bands (normal quantile).
    identify_factor : float > 1, default 2.0
        A direction or cell is identified when its band lies within this factor.
    tol : float in (0, 1e-3], default 1e-9
        Tolerance of the solves (:func:`rodlaw.rod.planar_sensitivity`).
    nodes : int >= 4, optional
        Chebyshev intervals per cell, fixed (default adaptive).
    tabulate : int >= 16, optional
        Replace each cell's law that is not linear by a monotone PCHIP table of this many
        curvatures (:meth:`rodlaw.rod.TabulatedLaw.from_callable`) on ``+-1.5 q_bound /
        min EI(0)`` (``q_bound`` the largest ``|Mz| + |F| L`` of the loads; linear beyond),
        before the solves: for laws that are slow to evaluate cell by cell (a fitted law per
        cell), at the table's interpolation error; tables that are all linear, or all one base
        table times a factor, become a linear or separable law (exact to 1e-10 of the
        moment). Default: the law as given.
    advise : {"always", "fast"}, default "always"
        ``"fast"``: assess the candidate loads only when the law is fast to evaluate (not a
        separate non-linear law or table per cell, whose every solve evaluates each cell's law
        on its own: ~0.15 s a load for 30 cells); ``advice_skipped`` says when it was not.

    Returns
    -------
    ShapeIdentifiability

    Raises
    ------
    ValueError
        Bad input (each message names the parameter and its valid range): a 3-D or follower
        load, a law not constant on cells, a zero noise level (``noise``, ``model_error`` and
        the residual of ``shapes`` all 0: the centerlines would identify everything),
        mismatched shapes.
    rodlaw.rod.CollocationError
        A calibration load's solve did not converge (a candidate's failure is recorded in its
        entry instead).
    """
    t0 = time.perf_counter()
    L = _positive(length, "length")
    noise_v = _positive(noise, "noise", zero=True)
    me = None if model_error is None else _positive(model_error, "model_error", zero=True)
    if not (isinstance(level, numbers.Real) and 0 < level < 1):
        raise ValueError(f"level must be a number in (0, 1), got {level!r}")
    if not (isinstance(identify_factor, numbers.Real) and math.isfinite(identify_factor)
            and identify_factor > 1):
        raise ValueError(f"identify_factor must be a finite number > 1, got {identify_factor!r}")
    cal = _loads(loads, "loads")
    if not cal:
        raise ValueError("loads must hold at least one calibration load")
    s = np.asarray(stations, dtype=float)
    if s.ndim != 1 or s.size < 2 or not np.all(np.isfinite(s)) or s.min() < -1e-12 * L \
            or s.max() > (1 + 1e-12) * L or np.any(np.diff(s) <= 0):
        raise ValueError(f"stations must be a 1-D increasing array of at least 2 finite arc "
                         f"lengths in [0, L] = [0, {L:g}]")
    s = np.clip(s, 0.0, L)
    law_c, edges = _cells_law(law, L, n_cells)
    m = edges.size - 1
    B, labs = _basis(basis, labels, m)
    mids = 0.5 * (edges[:-1] + edges[1:])
    if stiffness is None:
        ei = np.asarray(law_c.stiffness(np.zeros(m), mids), dtype=float)
    else:
        ei = np.asarray(stiffness, dtype=float)
        if ei.shape != (m,):
            raise ValueError(f"stiffness must have shape (n_cells,) = ({m},), got {ei.shape}")
    if not np.all(np.isfinite(ei) & (ei > 0)):
        raise ValueError("stiffness (the band's centre per cell) must be finite and > 0")
    shp = None
    if shapes is not None:
        if not isinstance(shapes, Sequence) or len(shapes) != len(cal):
            raise ValueError(f"shapes must be one centerline per load ({len(cal)}), got "
                             f"{type(shapes).__name__}"
                             + (f" of {len(shapes)}" if isinstance(shapes, Sequence) else ""))
        shp = []
        for i, c in enumerate(shapes):
            a = np.asarray(c, dtype=float)
            if a.ndim != 2 or a.shape[0] != s.size or a.shape[1] not in (2, 3) \
                    or not np.all(np.isfinite(a)):
                raise ValueError(f"shapes[{i}] must be a finite array of shape (n_stations, 2 "
                                 f"or 3) = ({s.size}, 2|3), got shape {a.shape}")
            shp.append(a[:, :2])
    if nodes is not None and not (isinstance(nodes, numbers.Integral) and nodes >= 4):
        raise ValueError(f"nodes must be None (adaptive) or an integer >= 4, got {nodes!r}")
    if advise not in ("always", "fast"):
        raise ValueError(f"advise must be 'always' or 'fast', got {advise!r}")
    if tabulate is not None and not (isinstance(tabulate, numbers.Integral)
                                     and not isinstance(tabulate, bool) and tabulate >= 16):
        raise ValueError(f"tabulate must be None (the law as given) or an integer >= 16 "
                         f"(curvatures per table), got {tabulate!r}")
    cands_in = None
    if candidate_loads is not None:
        if isinstance(candidate_loads, str | Mapping) or not isinstance(candidate_loads,
                                                                       Sequence):
            raise ValueError("candidate_loads must be None (the defaults), a sequence of "
                             "(force, moment) or of (name, force, moment), or () for no advice; "
                             f"got {type(candidate_loads).__name__}")
        named = [c for c in candidate_loads
                 if isinstance(c, Sequence) and len(c) == 3 and isinstance(c[0], str)]
        if named and len(named) != len(candidate_loads):
            raise ValueError("candidate_loads must be all (force, moment) or all "
                             "(name, force, moment)")
        if named:
            pairs = _loads([(c[1], c[2]) for c in named], "candidate_loads")
            cands_in = [(c[0], f, mo) for c, (f, mo) in zip(named, pairs, strict=True)]
        else:
            pairs = _loads(candidate_loads, "candidate_loads")
            cands_in = [(f"candidate {i}: {_describe(p)}", *p) for i, p in enumerate(pairs)]

    tabulated = None
    if tabulate is not None:
        every = cal + [(f, mo) for _, f, mo in (cands_in or [])]
        q_bound = max(abs(mo[2]) + float(np.linalg.norm(f)) * L for f, mo in every)
        ei_min = float(np.min(np.asarray(law_c.stiffness(np.zeros(m), mids), dtype=float)))
        if not (math.isfinite(ei_min) and ei_min > 0):
            raise ValueError(f"tabulate: the law's stiffness at zero curvature must be > 0 in "
                             f"every cell to set the table's range, got a minimum of "
                             f"{ei_min:.6g}; give tabulate=None")
        kappa_max = _TABLE_MARGIN * max(q_bound, 1e-300) / ei_min
        law_c, tabulated = _tabulated(law_c, edges, kappa_max, int(tabulate))
    skipped = None
    if advise == "fast" and isinstance(law_c, PiecewiseLaw) and not all(
            type(lw) is LinearLaw for lw in law_c.laws):
        skipped = ("advise='fast': the law has its own non-linear law (or table) per cell, slow "
                   "to evaluate; no candidate load assessed")
    rod = Rod(length=L, bending=(law_c, law_c), torsion=LinearLaw(1.0))
    s_all = np.unique(np.concatenate([s, [L]]))
    rows = np.searchsorted(s_all, s)
    blocks, resid, q_abs = [], [], []
    for i, (f, mo) in enumerate(cal):
        start = (s, shp[i]) if shp is not None else None
        sol, jac = _solve(rod, law_c, edges, f, mo, s_all, start, tol, nodes)
        blocks.append(jac[rows, :2, :].reshape(-1, m))
        pos = sol.positions
        arm = pos[-1, :2] - pos[:, :2]  # r(L) - r(s)
        q_abs.append(mo[2] + arm[:, 0] * f[1] - arm[:, 1] * f[0])
        if shp is not None:
            r = shp[i] - pos[rows, :2]
            resid.append(r[s > 0].ravel())
    J = np.vstack(blocks)
    res = math.sqrt(float(np.mean(np.concatenate(resid) ** 2))) if resid and \
        np.concatenate(resid).size else 0.0
    model = max(res, me if me is not None else 0.0)
    sigma = max(noise_v, model)
    if not sigma > 0:
        raise ValueError("noise, model_error and the residual of shapes are all 0: give the "
                         "measurement noise per coordinate (noise > 0) or the model error "
                         "(model_error > 0); with no error the centerlines identify every "
                         "direction")
    z = NormalDist().inv_cdf(0.5 + float(level) / 2)
    ln_f = math.log(float(identify_factor))
    main = _analyse(J, B, sigma, z, ln_f)
    cells = main if B is None else _analyse(J, None, sigma, z, ln_f)
    weak = cells.vt[-1] / np.linalg.norm(cells.vt[-1])
    weak = weak * (1.0 if weak[np.argmax(np.abs(weak))] > 0 else -1.0)
    cb = (-1.0) ** np.arange(m)
    checker = abs(float(weak @ cb)) / math.sqrt(m)
    cap = math.log(MAX_BAND_FACTOR)

    if cands_in is None:
        q_all = np.concatenate(q_abs)
        k = int(np.argmax(np.abs(q_all)))
        q_max = float(abs(q_all[k]))
        fys = np.array([f[1] for f, _ in cal])
        shear = float(np.sign(fys[np.argmax(np.abs(fys))])) if np.any(fys != 0) else \
            float(np.sign(q_all[k]))
        cands_in = (default_candidate_loads(q_max, L, shear, float(np.sign(q_all[k])))
                    if q_max > 0 else [])
    cands = []
    for name, f, mo in ([] if skipped else cands_in):
        try:
            _, jac = _solve(rod, law_c, edges, f, mo, s_all, None, tol, nodes)
        except (CollocationError, ValueError, ArithmeticError) as exc:
            log.info("identifiability_from_shapes: candidate %s failed: %s", name, exc)
            cands.append(CandidateLoad(name, tuple(map(float, f)), tuple(map(float, mo)),
                                       failed=str(exc)))
            continue
        an = _analyse(np.vstack([J, jac[rows, :2, :].reshape(-1, m)]), B, sigma, z, ln_f)
        h = np.minimum(an.half, cap)
        cands.append(CandidateLoad(name, tuple(map(float, f)), tuple(map(float, mo)),
                                   n_identified=an.n_identified,
                                   n_cells_identified=int(an.identified.sum()),
                                   mean_log_half_width=float(np.mean(h)),
                                   median_band_factor=float(np.exp(np.median(h))),
                                   condition_number=float(an.condition_number)))
    cands.sort(key=lambda c: (c.failed is not None, -(c.n_identified or 0),
                              -(c.n_cells_identified or 0),
                              c.mean_log_half_width if c.mean_log_half_width is not None
                              else math.inf))
    band = np.column_stack([ei * np.exp(-main.half), ei * np.exp(main.half)])
    out = ShapeIdentifiability(
        n_cells=m, n_parameters=int(main.singular_values.size),
        parameterization="cells" if B is None else "basis", labels=labs, n_loads=len(cal),
        n_stations=int(s.size), noise=noise_v, model_error=model, sigma=sigma, length=L,
        level=float(level), identify_factor=float(identify_factor),
        singular_values=main.singular_values / L, condition_number=main.condition_number,
        n_identified=main.n_identified, cell_singular_values=cells.singular_values / L,
        cell_condition_number=cells.condition_number, cell_n_identified=cells.n_identified,
        stiffness=ei, log_half_width=main.half, band=band, identified=main.identified,
        weakest_direction=weak, weakest_checkerboard=checker, jacobian=J,
        candidates=tuple(cands), tabulated=tabulated, advice_skipped=skipped)
    advice = _advice(out)
    return replace(out, advice=advice, seconds=time.perf_counter() - t0)


def _cell_list(idx: list[int]) -> str:
    text = ", ".join(str(j) for j in idx[:10])
    return text + (f" and {len(idx) - 10} more" if len(idx) > 10 else "")


def _advice(r: ShapeIdentifiability) -> str:
    """What the shapes identify, why the rest is not, and the load that would help most."""
    what = ("per-cell log stiffness" if r.parameterization == "cells"
            else f"parameter ({', '.join(r.labels)})")
    head = (f"the {r.n_loads} calibration centerline(s) identify {r.n_identified} of the "
            f"{r.n_parameters} {what} directions at sigma = {r.sigma:.3g} "
            f"({r.sigma / r.length:.2g} L) per coordinate (condition number "
            f"{r.condition_number:.3g}; a {100 * (r.level):.0f}% band within a factor "
            f"{r.identify_factor:g})")
    bad = r.not_identified
    if not bad:
        return head + "; every cell's EI is identified from the shapes"
    tail_w = float(np.sum(r.weakest_direction[int(0.75 * r.n_cells):] ** 2))
    why = []
    if r.weakest_checkerboard >= 0.5:
        why.append(f"the weakest direction is cell-to-cell alternation (|cos| "
                   f"{r.weakest_checkerboard:.2f} with (-1)^j), which a centerline averages "
                   "away at any load")
    if tail_w >= 0.5:
        why.append("the weakest direction sits near the free end (the bending moment is small "
                   "there)")
    text = (head + f"; {len(bad)} of {r.n_cells} cells are not identified from the shapes "
            f"(cells {_cell_list(bad)}: band wider than a factor {r.identify_factor:g})")
    if why:
        text += "; " + "; ".join(why)
    best = r.best_candidate
    if best is None:
        return text + (f". No candidate extra load was assessed ({r.advice_skipped})"
                       if r.advice_skipped else ". No candidate extra load was assessed")
    gain_d = (best.n_identified or 0) - r.n_identified
    gain_c = (best.n_cells_identified or 0) - int(r.identified.sum())
    now = float(np.exp(np.median(np.minimum(r.log_half_width, math.log(MAX_BAND_FACTOR)))))
    if gain_d <= 0 and gain_c <= 0 and (best.median_band_factor or now) >= now:
        return text + (". None of the candidate extra loads (" +
                       ", ".join(c.name for c in r.candidates) + ") identifies more: "
                       "measure the section frames (frames = true) or fit the typed law")
    load = _describe((np.array(best.force), np.array(best.moment)))
    text += (f". Adding a {best.name} ({load}) would identify {best.n_identified} directions "
             f"and {best.n_cells_identified} cell(s) (median band factor {now:.3g} -> "
             f"{best.median_band_factor:.3g})")
    if (best.n_cells_identified or 0) < r.n_cells:
        text += ("; no single candidate load identifies every cell from the centerlines: "
                 "fit fewer parameters (a linear EI(s), or the typed law of a sequence) or "
                 "measure the section frames (frames = true)")
    return text
