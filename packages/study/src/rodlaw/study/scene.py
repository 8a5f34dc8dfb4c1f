"""Scenes: what a study solves, measures, fits and validates (a TOML file, DESIGN.md).

A scene names the lattice, the calibration loads whose deformed shapes are inverted into
moment-curvature samples, the validation loads under which the estimated laws must predict the
lattice, the measurement (noise, seed, section frames) and the estimators. The built-in scene
``paper`` is DESIGN.md's example (the paper's case 1 for calibration, case 2 for validation)::

    name = "paper"              # default output folder rodlaw-out/<name>

    [lattice]                   # defaults: cells 30, section [2, 2], spacing 1, stiffness 1
    cells = 30                  # >= 5
    section = [2, 2]            # nodes across (y, z), each >= 2
    spacing = 1.0               # > 0
    stiffness = 1.0             # > 0, or {axial = .., transverse = .., diagonal = ..} (missing: 1)
    # profile = [...]           # optional: one factor > 0 per cell (a non-homogeneous rod),
    #                           # {random = [a, b, ...], seed = N} or {gradient = [clamp, tip]}
    # sequence = "ATGC..."      # or (not both): one letter per cell, with
    # types = {A = 0.8, T = 0.8, G = 1.2, C = 1.2}   # the stiffness factor > 0 of each letter
    # springs = {law = "cubic", beta = 50.0}   # default linear: the tension-stretch law of
    #                           # every spring (rodlaw.lattice.spring_law_from_spec), or per
    #                           # family {diagonal = {law = "cubic", beta = -30.0}, ...}
    #                           # (unnamed families linear); optional strain_range

    [[calibration]]             # one table per load, at least one
    force = [0.0, 0.004, 0.0]   # required: tip force (Fx, Fy, Fz), |force| <= 1e100
    moment = [0.0, 0.0, 0.0]    # default 0: tip moment about the tip-face centroid (<= 1e100)
    follower = false            # default false (dead load)

    [[validation]]              # at least one, same keys
    force = [-0.001, 0.003, 0.0]
    moment = [0.0, 0.0, 0.01]

    [measurement]
    noise = 0.0                 # >= 0: std of the Gaussian noise on each station coordinate
    seed = 0                    # integer >= 0
    frames = false              # also measure the section frames
    # stations = 31             # default: every lattice station (cells + 1); fewer: every
    #                           # k-th station, clamp and tip included (stations - 1 must
    #                           # divide cells, and at least 5)

    [estimators]
    use = ["sinusoidal", "polynomial", "spline", "ridge"]   # default: these four and the
    #                           # laws along s, "stiffness-field" and "tensor" ("typed" too
    #                           # where the lattice has a sequence)
    # odd = true                # default true: fit odd laws Q(-k) = -Q(k) (the section is
    #                           # symmetric), for the estimators that take the option
    # clamp_cells = 0           # default 0: leave the samples within this many cells of the
    #                           # clamp (its boundary layer) out of the fits
    # tip_cells = 0             # default 0: the same at the tip (under a tip moment its
    #                           # layer bends less than the interior at the same moment)
    # output_error = "auto"     # default "auto": also fit the law through the forward
    #                           # solver (rodlaw.estimators.fit_output_error), linear or
    #                           # cubic as the polynomial estimator's degree; "linear", "cubic",
    #                           # "quintic" or "none"
    # output_error_field = "auto" # default "auto": with 3 or more planar dead calibration
    #                           # loads also fit one EI per cell to the centerlines
    #                           # (rodlaw.estimators.fit_output_error_field), a candidate of
    #                           # the selection by shape; "none"

``[measurement] stations`` measures the centerline (and frames) at fewer stations than the
lattice has layers: ``stations = n`` keeps every ``cells / (n - 1)``-th station, the clamp and
the tip included, so ``n - 1`` must divide ``cells`` and ``n >= 5`` (with ``clamp_cells``, at
least 5 measured stations must remain at ``clamp_cells * spacing <= s <= L - tip_cells *
spacing``). Only the inverse sees
the fewer stations; the validation still compares the centerlines at every lattice station.

The lattice's sizes (spacing, cells x spacing, stiffness x profile, and stiffness x spacing)
must lie in [1e-100, 1e100] and the loads' magnitudes be at most 1e100 (:data:`MAX_MAGNITUDE`,
rodlaw.lattice's own limits: beyond, its norms and products overflow); these are checked when
the scene is loaded, naming the key (e.g. ``validation[2].force``).

A non-homogeneous lattice takes one of ``[lattice] profile`` or ``sequence``, resolved when the
scene is loaded into one stiffness factor per cell (:attr:`LatticeSpec.profile`, what the lattice
is built with: every spring of cell i, the springs between layers i and i + 1 and those inside
layer i + 1, is multiplied by factor i):

- ``profile = [f0, f1, ...]``: the factors themselves, ``cells`` of them, each > 0;
- ``profile = {random = [a, b, ...], seed = N}``: an i.i.d. choice per cell among the values
  (each > 0), ``numpy.random.default_rng(N).choice(values, cells)`` (``seed`` an integer >= 0,
  default 0);
- ``profile = {gradient = [clamp, tip]}`` (each > 0): linear in the cell index i (equivalently in
  the cell midpoint ``(i + 1/2) h``), ``clamp + (tip - clamp) i / (cells - 1)``: the clamp cell
  gets exactly ``clamp`` and the tip cell exactly ``tip``;
- ``sequence = "ATGC..."`` (one letter per cell) with ``types = {A = 0.8, ...}``: the factor of
  each letter (each > 0; every letter of the sequence needs one). The letters per cell are
  :attr:`LatticeSpec.cell_types` (what typed estimators see).

:meth:`Scene.to_dict` writes the form given and, beside it, the resolved factors as
``[lattice] resolved_profile``; reading that back checks it against the form (it is a record,
not a second way to give the profile).

``name`` defaults to the file's stem. Unknown keys anywhere are errors (:class:`SceneError`) that
list the valid ones; a wrong type or range names the key and the valid range; an unknown
estimator lists the registered ones. Loads that are not planar in one principal plane need
``frames = true`` when they are calibration loads (the inverse of a 3-D shape needs the
section orientations).
"""

from __future__ import annotations

import json
import math
import os
import re
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import numpy as np

__all__ = [
    "BUILTIN_SCENES",
    "MAX_MAGNITUDE",
    "MIN_MAGNITUDE",
    "MIN_STATIONS",
    "LatticeSpec",
    "LoadSpec",
    "MeasurementSpec",
    "Scene",
    "SceneError",
    "builtin_scenes",
    "load_scene",
    "station_counts",
]

def _estimator_defaults() -> tuple[tuple[str, ...], bool]:
    """The shared defaults of the fit-and-select service: (candidates, odd), imported when
    first needed (importing rodlaw.study stays light)."""
    from rodlaw.estimators.service import DEFAULT_ODD, SCENE_CANDIDATES

    return tuple(SCENE_CANDIDATES), DEFAULT_ODD


_LAZY = ("DEFAULT_ESTIMATORS",)  # module __getattr__
__all__ += _LAZY


def __getattr__(name: str) -> Any:
    if name == "DEFAULT_ESTIMATORS":  # :data:`rodlaw.estimators.SCENE_CANDIDATES`
        return _estimator_defaults()[0]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
#: Spring families of ``[lattice] stiffness`` (rodlaw.lattice.FAMILIES).
_FAMILIES: tuple[str, ...] = ("axial", "transverse", "diagonal")
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]*$")
_MIN_CELLS = 5  # the interior stiffness reference needs 2 boundary cuts at each end + 1
#: Fewest measured stations of ``[measurement] stations`` (and fewest left for the fits).
MIN_STATIONS = 5
#: Largest magnitude of a tip force or moment, and the range of the lattice's sizes (spacing,
#: length, spring stiffness, stiffness x spacing): rodlaw.lattice's own limits, beyond which its
#: norms and products overflow (or underflow). Checked when the scene is loaded, before any work.
MAX_MAGNITUDE = 1e100
MIN_MAGNITUDE = 1e-100


class SceneError(ValueError):
    """A scene that cannot be run: unknown keys, wrong types or ranges (the message says which)."""


def builtin_scenes() -> list[str]:
    """Names of the built-in scenes (the TOML files shipped in ``rodlaw/study/scenes``)."""
    folder = resources.files("rodlaw.study").joinpath("scenes")
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


BUILTIN_SCENES: tuple[str, ...] = ("kink", "paper", "rect3d", "sequence", "softening",
                                   "stiffening")


# ----------------------------------------------------------------------------- value checks
def _check_keys(table: Mapping[str, Any], valid: Sequence[str], section: str) -> None:
    unknown = [k for k in table if k not in valid]
    if unknown:
        where = f"[{section}]" if section else "the scene's top level"
        raise SceneError(f"unknown key{'s' if len(unknown) > 1 else ''} "
                         f"{', '.join(repr(k) for k in unknown)} in {where}; valid keys: "
                         f"{', '.join(valid)}")


def _table(value: Any, section: str) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise SceneError(f"[{section}] must be a table (key = value lines under [{section}]), "
                         f"got {type(value).__name__}")
    return value


def _number(value: Any, where: str, *, minimum: float | None = None, strict: bool = False
            ) -> float:
    rng = ("any finite number" if minimum is None else
           f"a finite number {'>' if strict else '>='} {minimum:g}")
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise SceneError(f"{where} must be {rng}, got {value!r}")
    v = float(value)
    if not math.isfinite(v) or (minimum is not None and (v <= minimum if strict else
                                                         v < minimum)):
        raise SceneError(f"{where} must be {rng}, got {value!r}")
    return v


def _integer(value: Any, where: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise SceneError(f"{where} must be an integer >= {minimum}, got {value!r}")
    if value < minimum:
        raise SceneError(f"{where} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def _boolean(value: Any, where: str) -> bool:
    if not isinstance(value, bool):
        raise SceneError(f"{where} must be true or false, got {value!r}")
    return value


def _load_vector(value: Any, where: str) -> tuple[float, float, float]:
    """A tip force or moment: three finite numbers whose norm is at most MAX_MAGNITUDE."""
    from rodlaw.core.checks import vector3  # here: reading a scene imports no numpy

    v = vector3(value, where, max_norm=MAX_MAGNITUDE, error=SceneError,
                why="larger loads overflow the lattice solve's norms and products; use a "
                    "smaller load")
    return (float(v[0]), float(v[1]), float(v[2]))


def _magnitude(value: float, where: str, what: str = "") -> float:
    """``value`` (> 0) within [MIN_MAGNITUDE, MAX_MAGNITUDE], or SceneError naming ``where``."""
    if not MIN_MAGNITUDE <= value <= MAX_MAGNITUDE:
        raise SceneError(f"{where}{what} must lie in [{MIN_MAGNITUDE:g}, {MAX_MAGNITUDE:g}] "
                         f"(beyond, the lattice solve's products and sums of squares overflow "
                         f"or underflow), got {value:.3g}")
    return value


def station_counts(cells: int) -> list[int]:
    """The valid ``[measurement] stations`` of a lattice of ``cells`` cells, most first.

    Every k-th lattice station is measured, the clamp and the tip included, so ``stations - 1``
    divides ``cells`` (``stations = cells + 1`` measures them all), and ``stations >=``
    :data:`MIN_STATIONS`.

    Parameters
    ----------
    cells : int
        Cells of the lattice (>= 1).

    Returns
    -------
    list of int
        E.g. ``[31, 16, 11, 7, 6]`` for 30 cells.
    """
    return [cells // k + 1 for k in range(1, cells + 1)
            if cells % k == 0 and cells // k + 1 >= MIN_STATIONS]


# ----------------------------------------------------------------------------- specs
@dataclass(frozen=True)
class LatticeSpec:
    """The cantilever lattice of a scene (:meth:`rodlaw.lattice.Lattice.cantilever`).

    Parameters
    ----------
    cells : int
        Cubes along the rod, >= 5 (length L = cells * spacing).
    section : (int, int)
        Nodes across y and z, each >= 2.
    spacing : float
        Cube edge length h > 0 (length units).
    stiffness : float or mapping
        Spring constant of every spring (> 0), or per family ``{"axial", "transverse",
        "diagonal"}`` (missing families 1.0).
    profile : sequence of float, mapping or None
        One factor > 0 per cell multiplying that cell's springs (a non-homogeneous rod), or a
        ``{"random": [...], "seed": N}`` / ``{"gradient": [clamp, tip]}`` table (module
        docstring). Stored resolved: a tuple of ``cells`` factors (None: homogeneous), the
        profile the lattice is built with, also when it comes from ``sequence``.
    sequence : str or None
        One letter per cell (``cells`` letters), with ``types``; not with a ``profile`` form.
    types : mapping of str to float, or None
        The stiffness factor > 0 of each letter of ``sequence`` (one-character keys).
    profile_form : mapping or None
        The ``random`` / ``gradient`` table the profile was resolved from (set on
        construction from a table ``profile``; None for a list, a sequence or no profile).
    springs : mapping or None
        The springs' tension-stretch law (:func:`rodlaw.lattice.spring_law_from_spec`:
        ``{"law": "cubic", "beta": B}`` for every spring, or a law per family); None: linear.
        Stored as the law's own ``to_dict()`` (checked on construction).
    """

    cells: int = 30
    section: tuple[int, int] = (2, 2)
    spacing: float = 1.0
    stiffness: float | Mapping[str, float] = 1.0
    profile: tuple[float, ...] | None = None
    sequence: str | None = None
    types: Mapping[str, float] | None = None
    profile_form: Mapping[str, Any] | None = None
    springs: Mapping[str, Any] | None = None

    def __post_init__(self) -> None:
        table: dict[str, Any] = {"cells": self.cells, "section": self.section,
                                 "spacing": self.spacing, "stiffness": self.stiffness,
                                 "springs": self.springs}
        # a form (table or sequence) beside a resolved profile, as dataclasses.replace and
        # re-construction pass them: the resolved one is checked against the form
        if self.profile_form is not None:
            table["profile"] = self.profile_form
            if self.profile is not None:
                table["resolved_profile"] = self.profile
        elif self.sequence is not None or self.types is not None:
            if self.profile is not None:
                table["resolved_profile"] = self.profile
        elif self.profile is not None:
            table["profile"] = self.profile
        if self.sequence is not None:
            table["sequence"] = self.sequence
        if self.types is not None:
            table["types"] = self.types
        for name, value in _lattice_values(table).items():
            object.__setattr__(self, name, value)

    @property
    def length(self) -> float:
        """L = cells * spacing (length units)."""
        return self.cells * self.spacing

    @property
    def spring_law(self) -> Any:
        """The springs' law (:mod:`rodlaw.lattice` SpringLaw or FamilySprings; linear by
        default)."""
        from rodlaw.lattice import LinearSpring
        from rodlaw.lattice.springs import spring_law_from_dict

        # stored as the law's to_dict() (checked on construction)
        return LinearSpring() if self.springs is None else spring_law_from_dict(
            json.loads(json.dumps(dict(self.springs))))

    @property
    def nonlinear(self) -> bool:
        """Whether any spring law is not linear (the section law then is not either)."""
        return self.springs is not None and "cubic" in json.dumps(dict(self.springs))

    @property
    def cell_types(self) -> tuple[str, ...] | None:
        """The letter of each cell, clamp first (``cells`` of them), or None without a sequence."""
        return None if self.sequence is None else tuple(self.sequence)

    def build(self) -> Any:
        """The :class:`rodlaw.lattice.Lattice` of this spec (with the resolved profile)."""
        from rodlaw.lattice import Lattice

        stiffness = dict(self.stiffness) if isinstance(self.stiffness, Mapping) else \
            self.stiffness
        return Lattice.cantilever(cells=self.cells, section=self.section, spacing=self.spacing,
                                  stiffness=stiffness, profile=self.profile,
                                  law=self.spring_law)

    def to_dict(self) -> dict[str, Any]:
        """The ``[lattice]`` table (TOML/JSON-ready): the profile in the form given, and the
        resolved factors as ``resolved_profile`` whenever there is a profile."""
        out: dict[str, Any] = {
            "cells": self.cells, "section": list(self.section), "spacing": self.spacing,
            "stiffness": (dict(self.stiffness) if isinstance(self.stiffness, Mapping)
                          else self.stiffness)}
        if self.profile_form is not None:
            out["profile"] = {k: (list(v) if isinstance(v, tuple) else v)
                              for k, v in self.profile_form.items()}
        elif self.sequence is not None:
            out["sequence"] = self.sequence
            out["types"] = dict(self.types or {})
        elif self.profile is not None:
            out["profile"] = list(self.profile)
        if self.profile is not None:
            out["resolved_profile"] = list(self.profile)
        if self.springs is not None:
            out["springs"] = json.loads(json.dumps(dict(self.springs)))
        return out


@dataclass(frozen=True)
class LoadSpec:
    """A tip wrench of a scene (:class:`rodlaw.lattice.TipLoad`).

    Parameters
    ----------
    force : (float, float, float)
        Tip force (Fx, Fy, Fz), lattice units of force.
    moment : (float, float, float)
        Tip moment about the tip-face centroid (force x length).
    follower : bool
        False (dead): global components fixed; True: they rotate with the tip section.
    """

    force: tuple[float, float, float]
    moment: tuple[float, float, float] = (0.0, 0.0, 0.0)
    follower: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "force", _load_vector(self.force, "force"))
        object.__setattr__(self, "moment", _load_vector(self.moment, "moment"))
        object.__setattr__(self, "follower", _boolean(self.follower, "follower"))
        if not any(self.force) and not any(self.moment):
            raise SceneError("a load must have a nonzero force or moment (an unloaded "
                             "cantilever stays straight: nothing to measure or predict)")

    @property
    def planes(self) -> frozenset[str]:
        """Principal planes the load keeps the rod in: ``"xy"`` and/or ``"xz"`` (none: 3-D)."""
        (_, fy, fz), (mx, my, mz) = self.force, self.moment
        out = set()
        if fz == 0 and mx == 0 and my == 0:
            out.add("xy")
        if fy == 0 and mx == 0 and mz == 0:
            out.add("xz")
        return frozenset(out)

    def tip_load(self) -> Any:
        """The :class:`rodlaw.lattice.TipLoad` of this spec."""
        from rodlaw.lattice import TipLoad

        return TipLoad(force=self.force, moment=self.moment, follower=self.follower)

    def to_dict(self) -> dict[str, Any]:
        """The ``[[calibration]]`` / ``[[validation]]`` table."""
        return {"force": list(self.force), "moment": list(self.moment),
                "follower": self.follower}


@dataclass(frozen=True)
class MeasurementSpec:
    """What is measured of each calibration shape.

    Parameters
    ----------
    noise : float
        Standard deviation (length units, >= 0) of the Gaussian noise added to each coordinate
        of each measured centerline station, after averaging a layer's nodes; the clamp station
        is exact. Section frames, when measured, are exact.
    seed : int
        Seed (>= 0) of the noise generator (one stream over the calibration loads in order).
    frames : bool
        Also measure the section orientations (needed for non-planar calibration loads).
    stations : int or None
        Number of measured stations, uniformly spaced along the rod with the clamp and the tip
        included (None, the default: every lattice station, ``cells + 1``). At least
        :data:`MIN_STATIONS`; the scene checks that ``stations - 1`` divides its cells
        (:meth:`Scene.station_index`).
    """

    noise: float = 0.0
    seed: int = 0
    frames: bool = False
    stations: int | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "noise", _number(self.noise, "[measurement] noise",
                                                  minimum=0.0))
        object.__setattr__(self, "seed", _integer(self.seed, "[measurement] seed", 0))
        object.__setattr__(self, "frames", _boolean(self.frames, "[measurement] frames"))
        if self.stations is not None:
            object.__setattr__(self, "stations", _integer(
                self.stations, "[measurement] stations (omit it to measure every station)",
                MIN_STATIONS))

    def to_dict(self) -> dict[str, Any]:
        """The ``[measurement]`` table (``stations`` only when set)."""
        out: dict[str, Any] = {"noise": self.noise, "seed": self.seed, "frames": self.frames}
        if self.stations is not None:
            out["stations"] = self.stations
        return out


@dataclass(frozen=True)
class Scene:
    """A validation study: lattice, loads, measurement and estimators.

    Parameters
    ----------
    name : str
        Letters, digits, ``.``, ``_`` and ``-`` (the default output folder ``rodlaw-out/<name>``).
    lattice : LatticeSpec
    calibration : tuple of LoadSpec
        At least one: their shapes are inverted into the law samples.
    validation : tuple of LoadSpec
        At least one: the estimated laws must predict the lattice under these.
    measurement : MeasurementSpec
    estimators : tuple of str
        Registered estimator names, no repeats (default None:
        :data:`rodlaw.estimators.SCENE_CANDIDATES`, the four homogeneous built-ins and the
        laws along s "stiffness-field" and "tensor", and "typed" where the lattice has a
        sequence).
    odd : bool
        Fit odd laws ``Q(-kappa) = -Q(kappa)`` (the lattice's section is symmetric about
        both principal planes), for the estimators whose factory takes ``odd`` (default None:
        :data:`rodlaw.estimators.DEFAULT_ODD`, true).
    clamp_cells : int
        Samples at arc length ``s < clamp_cells * spacing`` are left out of the fits (default
        0: all). The clamp is a boundary layer of the lattice, and the section-frame
        curvature feels it more than the centerline does: with ``frames = true`` one or two
        cells are worth leaving out. At least 5 samples per load case must remain.
    tip_cells : int
        Samples at ``s > L - tip_cells * spacing`` are left out of the fits (default 0). The
        tip, where the load is applied, is a boundary layer too: under a tip moment its cells
        bend less than the interior at the same moment, a spread of curvature at one moment
        that a flexible law reads as a plateau (zero stiffness) at the top of its range.
        ``clamp_cells + tip_cells <= cells - 5``.
    output_error : {"auto", "linear", "cubic", "quintic", "none"}
        Output-error estimation beside the sample-based estimators: the law family whose
        parameters are fitted by minimising the calibration centerlines' misfit through the
        forward rod solver (:func:`rodlaw.estimators.fit_output_error`; no differentiation
        of the data). Default ``"auto"``: the odd polynomial of the degree the polynomial
        estimator's cross-validation chose on the samples (degree 1: linear; 3 or more:
        cubic; linear without a polynomial fit, and where the cubic fit does not converge),
        so a nonlinear law is fitted through the shapes only where the samples show one.
        ``"linear"`` is one parameter, closed-form solves (~20 ms); a cubic costs ~0.6 s on
        the paper scene, a quintic ~2 s.
        Planar scenes with dead calibration loads only (otherwise it is skipped, and the
        metrics say why).
    output_error_field : {"auto", "none"}
        The per-cell output-error fit (:func:`rodlaw.estimators.fit_output_error_field`, one
        EI per lattice cell, penalty chosen by leave-one-load-out), a candidate of the
        selection by predicted shape: ``"auto"`` (default) runs it on planar x-y scenes with
        three or more dead calibration loads, ``"none"`` never.
    source : str
        Where the scene came from (``"builtin:paper"``, a path, or ``"python"``).
    """

    name: str
    lattice: LatticeSpec = field(default_factory=LatticeSpec)
    calibration: tuple[LoadSpec, ...] = ()
    validation: tuple[LoadSpec, ...] = ()
    measurement: MeasurementSpec = field(default_factory=MeasurementSpec)
    estimators: tuple[str, ...] = None  # type: ignore[assignment]  # None: the shared default
    odd: bool = None  # type: ignore[assignment]  # None: the shared default
    clamp_cells: int = 0
    tip_cells: int = 0
    output_error: str = "auto"
    output_error_field: str = "auto"
    source: str = field(default="python", compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not _NAME.match(self.name):
            raise SceneError(f"name must be letters, digits, '.', '_' or '-' (starting with a "
                             f"letter or digit; it names the output folder), got {self.name!r}")
        for attr, cls in (("lattice", LatticeSpec), ("measurement", MeasurementSpec)):
            if not isinstance(getattr(self, attr), cls):
                raise SceneError(f"{attr} must be a {cls.__name__}, got "
                                 f"{type(getattr(self, attr)).__name__}")
        for attr in ("calibration", "validation"):
            loads = tuple(getattr(self, attr))
            if not loads:
                raise SceneError(f"a scene needs at least one {attr} load "
                                 f"([[{attr}]] with force = [x, y, z])")
            if not all(isinstance(x, LoadSpec) for x in loads):
                raise SceneError(f"{attr} must hold LoadSpec objects")
            object.__setattr__(self, attr, loads)
        default_names, default_odd = _estimator_defaults()
        if self.estimators is None and self.lattice.cell_types is not None:
            default_names = (*default_names, *_NEEDS_SEQUENCE)
        names = tuple(default_names if self.estimators is None else self.estimators)
        if not names:
            raise SceneError("[estimators] use must name at least one estimator")
        if not all(isinstance(n, str) for n in names):
            raise SceneError(f"[estimators] use must be a list of names, got {names!r}")
        repeated = sorted({n for n in names if names.count(n) > 1})
        if repeated:
            raise SceneError(f"[estimators] use names {', '.join(map(repr, repeated))} more "
                             "than once")
        typed = [n for n in names if n in _NEEDS_SEQUENCE]
        if typed and self.lattice.cell_types is None:
            raise SceneError(
                f"[estimators] use names {', '.join(map(repr, typed))}, which needs [lattice] "
                "sequence = \"...\" (one letter per cell, with types = {A = 0.8, ...}): it "
                "pools the cells of each type, and this lattice has no sequence; add one, or "
                "use \"stiffness-field\" (a per-cell EI(s) that needs no types)")
        object.__setattr__(self, "estimators", names)
        object.__setattr__(self, "odd", _boolean(default_odd if self.odd is None else self.odd,
                                                 "[estimators] odd"))
        cc = _integer(self.clamp_cells, "[estimators] clamp_cells", 0)
        if cc > self.lattice.cells - 5:
            raise SceneError(f"[estimators] clamp_cells must be in [0, {self.lattice.cells - 5}] "
                             f"(at least 5 of the {self.lattice.cells + 1} stations must remain "
                             f"for the fits), got {cc}")
        object.__setattr__(self, "clamp_cells", cc)
        tc = _integer(self.tip_cells, "[estimators] tip_cells", 0)
        if cc + tc > self.lattice.cells - 5:
            raise SceneError(f"[estimators] tip_cells must be in [0, "
                             f"{self.lattice.cells - 5 - cc}] (with clamp_cells = {cc}, at "
                             f"least 5 of the {self.lattice.cells + 1} stations must remain "
                             f"for the fits), got {tc}")
        object.__setattr__(self, "tip_cells", tc)
        if self.output_error not in OUTPUT_ERROR_FAMILIES:
            raise SceneError(f"[estimators] output_error must be one of "
                             f"{', '.join(map(repr, OUTPUT_ERROR_FAMILIES))}, got "
                             f"{self.output_error!r}")
        if self.output_error_field not in ("auto", "none"):
            raise SceneError(f"[estimators] output_error_field must be 'auto' or 'none', got "
                             f"{self.output_error_field!r}")
        self._check_stations()
        if self.measurement.frames is False:
            bad = [i + 1 for i, ld in enumerate(self.calibration) if not ld.planes]
            if bad:
                raise SceneError(
                    f"calibration load(s) {bad} are not planar in a principal plane: inverting "
                    "a 3-D shape needs the section orientations; set [measurement] frames = "
                    "true (or use loads with Fz = Mx = My = 0, or Fy = Mx = Mz = 0)")

    def _check_stations(self) -> None:
        """``[measurement] stations`` against the lattice's cells and ``clamp_cells``."""
        n = self.measurement.stations
        if n is None:
            return
        cells = self.lattice.cells
        if cells % (n - 1):
            raise SceneError(
                f"[measurement] stations must be one of "
                f"{', '.join(map(str, sorted(station_counts(cells))))} for a "
                f"lattice of {cells} cells (every k-th lattice station is measured, the clamp "
                f"and the tip included, so stations - 1 must divide the cells), got {n}")
        step = cells // (n - 1)
        left = n - math.ceil(self.clamp_cells / step) - math.ceil(self.tip_cells / step)
        if left < MIN_STATIONS:
            raise SceneError(
                f"[measurement] stations = {n} leaves {left} measured station(s) beyond "
                f"[estimators] clamp_cells = {self.clamp_cells} and tip_cells = "
                f"{self.tip_cells} (one every {step} cells); at least {MIN_STATIONS} must "
                "remain for the fits: measure more stations or lower clamp_cells / tip_cells")

    def fit_window(self) -> tuple[float, float]:
        """The arc-length window of the samples the laws are fitted to (length units).

        Returns
        -------
        (float, float)
            ``(clamp_cells * spacing, (cells - tip_cells) * spacing)``: samples outside are
            the clamp's and the tip's boundary layers (``[estimators] clamp_cells`` and
            ``tip_cells``), left out of the fits.
        """
        h = float(self.lattice.spacing)
        return self.clamp_cells * h, (self.lattice.cells - self.tip_cells) * h

    def station_index(self) -> np.ndarray:
        """Indices of the measured stations among the lattice's ``cells + 1`` stations.

        Returns
        -------
        ndarray of int, shape (stations,)
            ``0, k, 2k, ..., cells`` with ``k = cells / (stations - 1)`` (every station when
            ``[measurement] stations`` is not set).
        """
        import numpy as np

        cells = self.lattice.cells
        n = self.measurement.stations or cells + 1
        return np.arange(0, cells + 1, cells // (n - 1))

    # ------------------------------------------------------------------ derived
    @property
    def loads(self) -> tuple[LoadSpec, ...]:
        """Calibration then validation loads."""
        return self.calibration + self.validation

    @property
    def plane(self) -> str | None:
        """``"xy"`` or ``"xz"`` when every load keeps the rod in that principal plane, else None."""
        common = frozenset(("xy", "xz"))
        for ld in self.loads:
            common = common & ld.planes
        if "xy" in common:
            return "xy"
        return "xz" if "xz" in common else None

    @property
    def planar(self) -> bool:
        """True when all loads are planar in one principal plane (the planar rod model)."""
        return self.plane is not None

    def to_dict(self) -> dict[str, Any]:
        """The scene as a TOML/JSON-ready dict (the schema of the scene file)."""
        return {
            "name": self.name,
            "lattice": self.lattice.to_dict(),
            "calibration": [ld.to_dict() for ld in self.calibration],
            "validation": [ld.to_dict() for ld in self.validation],
            "measurement": self.measurement.to_dict(),
            "estimators": {"use": list(self.estimators), "odd": self.odd,
                           "clamp_cells": self.clamp_cells, "tip_cells": self.tip_cells,
                           "output_error": self.output_error,
                           "output_error_field": self.output_error_field},
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, name: str | None = None,
                  source: str = "python", check_estimators: bool = True) -> Scene:
        """Parse a scene from the dict of a TOML file (see the module docstring).

        Parameters
        ----------
        data : mapping
            The parsed TOML.
        name : str, optional
            Name when ``data`` has none (e.g. the file's stem).
        source : str
            Recorded as :attr:`source` and named in error messages.
        check_estimators : bool
            Check the estimator names against the registry (imports rodlaw.estimators).

        Raises
        ------
        SceneError
            Unknown keys (listing the valid ones), wrong types or ranges, unknown estimators.
        """
        try:
            return _parse_scene(data, name=name, source=source,
                                check_estimators=check_estimators)
        except SceneError as exc:
            raise SceneError(f"scene {source}: {exc}") from None


# ----------------------------------------------------------------------------- parsing
_TOP = ("name", "lattice", "calibration", "validation", "measurement", "estimators")
_LATTICE = ("cells", "section", "spacing", "stiffness", "profile", "sequence", "types",
            "resolved_profile", "springs")
#: Keys of a ``[lattice] profile`` table: ``{random = [...], seed = N}`` or ``{gradient = [a, b]}``.
_PROFILE_TABLE = ("random", "seed", "gradient")
_LOAD = ("force", "moment", "follower")
_MEASUREMENT = ("noise", "seed", "frames", "stations")
_ESTIMATORS = ("use", "odd", "clamp_cells", "tip_cells", "output_error", "output_error_field")
#: Law families of ``[estimators] output_error`` ("none": not run).
OUTPUT_ERROR_FAMILIES = ("auto", "linear", "cubic", "quintic", "none")


def _lattice_values(table: Mapping[str, Any]) -> dict[str, Any]:
    """The checked, normalized values of a ``[lattice]`` table."""
    _check_keys(table, _LATTICE, "lattice")
    cells = _integer(table.get("cells", 30), "[lattice] cells", _MIN_CELLS)
    sec = table.get("section", (2, 2))
    if isinstance(sec, str | bytes) or not isinstance(sec, Sequence) or len(sec) != 2:
        raise SceneError(f"[lattice] section must be two integers >= 2 [ny, nz], got {sec!r}")
    section = (_integer(sec[0], "[lattice] section[0] (ny)", 2),
               _integer(sec[1], "[lattice] section[1] (nz)", 2))
    spacing = _number(table.get("spacing", 1.0), "[lattice] spacing", minimum=0.0, strict=True)
    raw = table.get("stiffness", 1.0)
    stiffness: float | Mapping[str, float]
    if isinstance(raw, Mapping):
        _check_keys(raw, _FAMILIES, "lattice.stiffness")
        stiffness = MappingProxyType({
            k: _number(raw.get(k, 1.0), f"[lattice] stiffness.{k}", minimum=0.0, strict=True)
            for k in _FAMILIES})
    else:
        stiffness = _number(raw, "[lattice] stiffness (a number, or a table of "
                            f"{', '.join(_FAMILIES)})", minimum=0.0, strict=True)
    profile, form, sequence, types = _profile_values(table, cells)
    _magnitude(spacing, "[lattice] spacing")
    _magnitude(cells * spacing, "[lattice] cells x spacing", " (the length L)")
    ks = list(stiffness.values()) if isinstance(stiffness, Mapping) else [stiffness]
    factors = [min(profile), max(profile)] if profile is not None else [1.0]
    key = ("[lattice] stiffness" + (" (each family)" if isinstance(stiffness, Mapping) else "")
           + (" x profile" if profile is not None else ""))
    for k in (min(ks) * factors[0], max(ks) * factors[-1]):
        _magnitude(k, key)
        for rest in (spacing, math.sqrt(2.0) * spacing):  # edges and face diagonals
            _magnitude(k * rest, key + " x spacing", " (the tension at 100% strain)")
    return {"cells": cells, "section": section, "spacing": spacing, "stiffness": stiffness,
            "profile": profile, "sequence": sequence, "types": types, "profile_form": form,
            "springs": _springs_values(table.get("springs"))}


def _springs_values(raw: Any) -> Mapping[str, Any] | None:
    """``[lattice] springs`` checked (:func:`rodlaw.lattice.spring_law_from_spec`) and stored
    as the law's ``to_dict()``; None (linear) when absent or linear."""
    if raw is None:
        return None
    from rodlaw.lattice import spring_law_from_spec

    if not isinstance(raw, Mapping):
        raise SceneError(f"[lattice] springs must be a table ({{law = \"cubic\", beta = B}}, or "
                         f"a law per family), got {raw!r}")
    if raw.get("law") == "family":  # a stored to_dict(): rebuilt as given
        from rodlaw.lattice.springs import spring_law_from_dict

        try:
            law = spring_law_from_dict(dict(raw))
        except (ValueError, TypeError, KeyError) as exc:
            raise SceneError(f"[lattice] springs: {exc}") from None
    else:
        try:
            law = spring_law_from_spec(dict(raw), name="[lattice] springs")
        except ValueError as exc:
            raise SceneError(str(exc)) from None
    spec = law.to_dict()
    return None if spec == {"law": "linear"} else MappingProxyType(spec)


def _factors(value: Any, where: str, *, count: int | None = None, what: str = "") -> list[float]:
    """A non-empty list of factors > 0 (exactly ``count`` of them when given)."""
    need = (f"a list of {count} factors > 0{what}" if count is not None else
            f"a non-empty list of factors > 0{what}")
    if isinstance(value, str | bytes) or not isinstance(value, Sequence) or not value or (
            count is not None and len(value) != count):
        raise SceneError(f"{where} must be {need}, got {value!r}")
    return [_number(v, f"{where} (each factor)", minimum=0.0, strict=True) for v in value]


def _profile_values(table: Mapping[str, Any], cells: int) -> tuple[
        tuple[float, ...] | None, Mapping[str, Any] | None, str | None,
        Mapping[str, float] | None]:
    """``[lattice] profile`` / ``sequence`` + ``types`` resolved: (per-cell factors, the
    random/gradient table or None, the sequence or None, the types or None)."""
    prof, seq, types_raw = table.get("profile"), table.get("sequence"), table.get("types")
    if prof is not None and seq is not None:
        raise SceneError("[lattice] profile and sequence are both given: give one (profile: a "
                         "factor per cell, a {random = ...} or a {gradient = ...} table; "
                         "sequence: a letter per cell, with types = {letter = factor})")
    if prof is not None and types_raw is not None:
        raise SceneError("[lattice] types belongs to sequence (the factor of each letter); with "
                         "a profile, drop types")
    form: Mapping[str, Any] | None = None
    sequence: str | None = None
    types: Mapping[str, float] | None = None
    resolved: list[float] | None = None
    source = "profile"
    if isinstance(prof, Mapping):
        form, resolved = _profile_table(prof, cells)
    elif prof is not None:
        resolved = _factors(prof, "[lattice] profile", count=cells,
                            what=" (one per cell), or a {random = [...], seed = N} or "
                                 "{gradient = [clamp, tip]} table")
    elif seq is not None or types_raw is not None:
        sequence, types, resolved = _sequence_values(seq, types_raw, cells)
        source = "sequence and types"
    recorded = table.get("resolved_profile")
    if recorded is not None:
        if resolved is None:
            raise SceneError("[lattice] resolved_profile records the factors a profile or "
                             "sequence resolves to; without one, give profile = [...] instead")
        got = _factors(recorded, "[lattice] resolved_profile", count=cells,
                       what=" (one per cell)")
        bad = [i for i, (a, b) in enumerate(zip(got, resolved, strict=True))
               if not math.isclose(a, b, rel_tol=1e-12)]
        if bad:
            raise SceneError(
                f"[lattice] resolved_profile (in Python: LatticeSpec.profile given beside a "
                f"sequence or a profile table) does not match the factors [lattice] {source} "
                f"resolves to (cell {bad[0]}: {got[bad[0]]!r} recorded, {resolved[bad[0]]!r} "
                f"resolved; {len(bad)} cell(s) differ): it is a record of the resolved profile, "
                "drop it or make it match")
    profile = None if resolved is None else tuple(resolved)
    return profile, form, sequence, types


def _profile_table(prof: Mapping[str, Any], cells: int
                   ) -> tuple[Mapping[str, Any], list[float]]:
    """A ``{random = [...], seed = N}`` or ``{gradient = [clamp, tip]}`` profile, resolved."""
    _check_keys(prof, _PROFILE_TABLE, "lattice.profile")
    if ("random" in prof) == ("gradient" in prof):
        raise SceneError("[lattice] profile as a table must be {random = [a, b, ...], seed = N} "
                         "(an i.i.d. choice per cell) or {gradient = [clamp, tip]} (linear from "
                         f"the clamp cell to the tip cell), one of the two; got keys "
                         f"{', '.join(map(repr, prof)) or 'none'}")
    if "gradient" in prof:
        if "seed" in prof:
            raise SceneError("[lattice] profile.seed belongs to {random = [...], seed = N}; a "
                             "gradient is not random: drop seed")
        clamp, tip = _factors(prof["gradient"], "[lattice] profile.gradient", count=2,
                              what=" [clamp, tip] (the clamp cell's and the tip cell's)")
        # linear in the cell index (the cell midpoints), both ends exact
        resolved = [clamp + (tip - clamp) * (i / (cells - 1)) for i in range(cells)]
        resolved[0], resolved[-1] = clamp, tip
        return MappingProxyType({"gradient": (clamp, tip)}), resolved
    values = _factors(prof["random"], "[lattice] profile.random",
                      what=" (the values each cell draws one of)")
    seed = _integer(prof.get("seed", 0), "[lattice] profile.seed", 0)
    import numpy as np  # here: reading a scene without a random profile imports no numpy

    drawn = np.random.default_rng(seed).choice(np.asarray(values, dtype=float), cells)
    return MappingProxyType({"random": tuple(values), "seed": seed}), [float(v) for v in drawn]


def _sequence_values(seq: Any, types_raw: Any, cells: int
                     ) -> tuple[str, Mapping[str, float], list[float]]:
    """``sequence`` + ``types``: (the sequence, the types, the factor of each cell)."""
    if seq is None:
        raise SceneError("[lattice] types needs sequence = \"...\" (one letter per cell, whose "
                         "factors types gives)")
    if not isinstance(seq, str) or len(seq) != cells:
        got = (f"{len(seq)} letters" if isinstance(seq, str) else repr(seq))
        raise SceneError(f"[lattice] sequence must be a string of {cells} letters (one per "
                         f"cell, [lattice] cells = {cells}), got {got}")
    if types_raw is None:
        raise SceneError("[lattice] sequence needs types = {A = 0.8, ...} (the stiffness factor "
                         "> 0 of each letter)")
    if not isinstance(types_raw, Mapping) or not types_raw:
        raise SceneError(f"[lattice] types must be a table of letter = factor > 0 (e.g. {{A = "
                         f"0.8, T = 0.8, G = 1.2, C = 1.2}}), got {types_raw!r}")
    types: dict[str, float] = {}
    for letter, value in types_raw.items():
        if not isinstance(letter, str) or len(letter) != 1 or letter.isspace():
            raise SceneError(f"[lattice] types keys must be single letters (one character, "
                             f"as in the sequence), got {letter!r}")
        types[letter] = _number(value, f"[lattice] types.{letter}", minimum=0.0, strict=True)
    missing = sorted(set(seq) - set(types))
    if missing:
        at = [i for i, c in enumerate(seq) if c in missing]
        raise SceneError(
            f"[lattice] sequence has letter(s) {', '.join(map(repr, missing))} (cell(s) "
            f"{', '.join(map(str, at[:10]))}{', ...' if len(at) > 10 else ''}) with no factor in "
            f"[lattice] types (which has {', '.join(map(repr, types))}): add each to types as "
            "letter = factor > 0")
    return seq, MappingProxyType(types), [types[c] for c in seq]


def _parse_loads(value: Any, kind: str) -> tuple[LoadSpec, ...]:
    if value is None:
        raise SceneError(f"a scene needs at least one [[{kind}]] load (force = [x, y, z])")
    if isinstance(value, Mapping):
        value = [value]  # a single [kind] table
    if isinstance(value, str | bytes) or not isinstance(value, Sequence) or not value:
        raise SceneError(f"[[{kind}]] must be one or more tables of loads, got {value!r}")
    out = []
    for i, item in enumerate(value):
        where = f"{kind} load {i + 1}"
        table = _table(item, where)
        _check_keys(table, _LOAD, where)
        if "force" not in table:
            raise SceneError(f"[{where}] needs force = [x, y, z] (the tip force)")
        try:
            force = _load_vector(table["force"], f"{kind}[{i + 1}].force")
            moment = _load_vector(table.get("moment", (0.0, 0.0, 0.0)), f"{kind}[{i + 1}].moment")
            out.append(LoadSpec(force=force, moment=moment,
                                follower=table.get("follower", False)))
        except SceneError as exc:
            raise SceneError(f"[{where}] {exc}") from None
    return tuple(out)


#: Estimators that see the cell types of ``[lattice] sequence`` (a scene without one that names
#: them is a SceneError).
_NEEDS_SEQUENCE = ("typed",)


def _check_estimator_names(names: Sequence[str]) -> None:
    from rodlaw.estimators.registry import UnknownEstimatorError, get

    for n in names:
        try:
            get(n)
        except UnknownEstimatorError as exc:
            raise SceneError(f"[estimators] use: {exc}") from None


def _parse_scene(data: Mapping[str, Any], *, name: str | None, source: str,
                 check_estimators: bool) -> Scene:
    if not isinstance(data, Mapping):
        raise SceneError(f"a scene must be a table, got {type(data).__name__}")
    _check_keys(data, _TOP, "")
    scene_name = data.get("name", name)
    if scene_name is None:
        raise SceneError("name = \"...\" is missing (it names the output folder)")
    if not isinstance(scene_name, str):
        raise SceneError(f"name must be a string, got {scene_name!r}")
    lattice = LatticeSpec(**_lattice_values(_table(data.get("lattice", {}), "lattice")))
    calibration = _parse_loads(data.get("calibration"), "calibration")
    validation = _parse_loads(data.get("validation"), "validation")
    meas = _table(data.get("measurement", {}), "measurement")
    _check_keys(meas, _MEASUREMENT, "measurement")
    measurement = MeasurementSpec(**meas)
    est = _table(data.get("estimators", {}), "estimators")
    _check_keys(est, _ESTIMATORS, "estimators")
    use = est.get("use")  # None: the scene's default (Scene.estimators)
    if use is not None and (isinstance(use, str) or not isinstance(use, Sequence)
                            or not all(isinstance(u, str) for u in use)):
        raise SceneError(f"[estimators] use must be a list of estimator names, got {use!r}")
    if check_estimators and use is not None:
        _check_estimator_names(use)
    return Scene(name=scene_name, lattice=lattice, calibration=calibration,
                 validation=validation, measurement=measurement,
                 estimators=tuple(use) if use is not None else None,
                 odd=est.get("odd"), clamp_cells=est.get("clamp_cells", 0),
                 tip_cells=est.get("tip_cells", 0),
                 output_error=est.get("output_error", "auto"),
                 output_error_field=est.get("output_error_field", "auto"),
                 source=source)


def load_scene(name_or_path: str | os.PathLike[str]) -> Scene:
    """A built-in scene by name (``"paper"``) or a scene TOML file.

    Parameters
    ----------
    name_or_path : str or path-like
        A built-in name (:func:`builtin_scenes`), or the path of a ``.toml`` file.

    Returns
    -------
    Scene

    Raises
    ------
    SceneError
        An unknown name (listing the built-ins), a file that does not exist or is not valid
        TOML, unknown keys (listing the valid ones), wrong types or ranges, unknown estimators
        (listing the registered ones).
    """
    text = os.fspath(name_or_path)
    path = Path(text)
    is_file_like = path.suffix.lower() == ".toml" or os.sep in text or "/" in text
    if not is_file_like and not path.is_file():
        builtins = builtin_scenes()
        if text not in builtins:
            raise SceneError(f"no built-in scene {text!r} and no such file; built-in scenes: "
                             f"{', '.join(builtins)} (or give the path of a .toml file)")
        raw = resources.files("rodlaw.study").joinpath("scenes", f"{text}.toml").read_bytes()
        source, stem = f"builtin:{text}", text
    else:
        if not path.is_file():
            raise SceneError(f"scene file {text!r} does not exist (built-in scenes: "
                             f"{', '.join(builtin_scenes())})")
        try:
            raw = path.read_bytes()
        except OSError as exc:
            raise SceneError(f"scene file {text!r} cannot be read: {exc}") from exc
        source, stem = text, path.stem
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise SceneError(f"scene {source}: not valid TOML: {exc}") from None
    return Scene.from_dict(data, name=stem, source=source)
