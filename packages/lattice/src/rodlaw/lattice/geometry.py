"""Lattice geometry: nodes, springs, stiffness per spring, supports.

The cantilever of unit cubes (DESIGN.md conventions): node ``(i, j, k)`` with
layer ``i = 0..cells`` along x, ``j = 0..ny-1`` across y and ``k = 0..nz-1``
across z sits at ``(i h, (j - (ny-1)/2) h, (k - (nz-1)/2) h)``; node ids are
``i * ny * nz + j * nz + k``. Every unit cube gets a spring on each edge and on
both diagonals of each face, shared edges and faces once. Layer 0 is clamped
and carries no springs of its own; the springs of cell ``c`` are those between
layers ``c`` and ``c + 1`` and those inside layer ``c + 1``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ._checks import MAX_MAGNITUDE, magnitude_range, positive_float, positive_int, section_shape
from .springs import (
    FAMILIES,
    FamilySprings,
    LinearSpring,
    SpringLaw,
    bind_spring_law,
    check_spring_law,
    spring_strain_ranges,
)

__all__ = ["FAMILIES", "Lattice"]


def _family_stiffness(stiffness: float | Mapping[str, float]) -> np.ndarray:
    if isinstance(stiffness, Mapping):
        unknown = set(stiffness) - set(FAMILIES)
        if unknown:
            raise ValueError(
                f"stiffness has unknown families {sorted(unknown)}; valid: {list(FAMILIES)}"
            )
        values = [stiffness.get(name, 1.0) for name in FAMILIES]
        return np.array([magnitude_range(positive_float(v, f"stiffness[{n!r}]"),
                                         f"stiffness[{n!r}]")
                         for v, n in zip(values, FAMILIES, strict=True)])
    k = magnitude_range(positive_float(stiffness, "stiffness"), "stiffness")
    return np.full(len(FAMILIES), k)


@dataclass(frozen=True, eq=False)
class Lattice:
    """A network of springs between nodes, some of whose coordinates are fixed.

    Build the paper's cantilever with :meth:`cantilever`; any other network
    (for tests, for example a two-bar truss) with the constructor.

    Parameters
    ----------
    nodes : ndarray of shape (n_nodes, 3)
        Reference (unloaded) positions, lattice units.
    springs : ndarray of int, shape (n_springs, 2)
        Node ids at the two ends of each spring.
    stiffness : ndarray of shape (n_springs,)
        Spring constant ``k`` of each spring (force per length), each in
        [1e-100, 1e100], as is ``k`` times the rest length (node coordinates at
        most 1e100 in magnitude, rest lengths at least 1e-100).
    fixed : ndarray of bool, shape (n_nodes, 3)
        True where a coordinate is held at its reference value.
    law : SpringLaw or FamilySprings, optional
        Tension as a function of stretch, shared by all springs (default linear), or one
        law per spring family (:class:`~rodlaw.lattice.FamilySprings`, which needs every
        spring's ``family``). :attr:`spring_law` evaluates it over all springs.
    family : ndarray of int, shape (n_springs,), optional
        Index into :data:`FAMILIES` per spring (-1 for none).
    cell : ndarray of int, shape (n_springs,), optional
        Cell along the rod that owns each spring (-1 for none).
    layers : ndarray of int, shape (n_layers, n_per_layer), optional
        Node ids of each cross-section layer, clamp first (cantilevers only).
    spacing : float
        Lattice spacing ``h`` (distance between layers).
    section : (int, int) or None
        Nodes across (y, z) of a cantilever.
    """

    nodes: np.ndarray
    springs: np.ndarray
    stiffness: np.ndarray
    fixed: np.ndarray
    law: SpringLaw | FamilySprings = field(default_factory=LinearSpring)
    family: np.ndarray | None = None
    cell: np.ndarray | None = None
    layers: np.ndarray | None = None
    spacing: float = 1.0
    section: tuple[int, int] | None = None

    def __post_init__(self) -> None:
        nodes = np.array(self.nodes, dtype=float)
        if nodes.ndim != 2 or nodes.shape[1] != 3 or nodes.shape[0] < 2:
            raise ValueError(f"nodes must have shape (n_nodes >= 2, 3), got {nodes.shape}")
        if not np.all(np.isfinite(nodes)):
            raise ValueError("nodes must have finite coordinates")
        if np.max(np.abs(nodes)) > MAX_MAGNITUDE:
            raise ValueError(
                f"nodes must have coordinates of magnitude at most {MAX_MAGNITUDE:g} (beyond, the "
                f"solve's lengths and norms overflow), got {np.max(np.abs(nodes)):.3g}")
        springs = np.array(self.springs, dtype=np.int64)
        if springs.ndim != 2 or springs.shape[1] != 2 or springs.shape[0] < 1:
            raise ValueError(f"springs must have shape (n_springs >= 1, 2), got {springs.shape}")
        if springs.min() < 0 or springs.max() >= nodes.shape[0]:
            raise ValueError(f"springs must name nodes 0..{nodes.shape[0] - 1}")
        if np.any(springs[:, 0] == springs[:, 1]):
            raise ValueError("a spring must join two different nodes")
        k = np.broadcast_to(np.asarray(self.stiffness, dtype=float), springs.shape[:1]).copy()
        if not np.all(np.isfinite(k)) or np.any(k <= 0):
            raise ValueError(
                "stiffness must be finite and > 0 for every spring; "
                f"got min {np.min(k)!r} (remove a spring rather than giving it zero stiffness)"
            )
        fixed = np.broadcast_to(np.asarray(self.fixed, dtype=bool), nodes.shape).copy()
        length = np.linalg.norm(nodes[springs[:, 1]] - nodes[springs[:, 0]], axis=1)
        if np.any(length <= 0):
            raise ValueError("springs must have positive rest length (two nodes coincide)")
        magnitude_range(float(np.min(length)), "the shortest spring's rest length")
        magnitude_range(float(np.min(k)), "stiffness", " (smallest)")
        magnitude_range(float(np.max(k)), "stiffness", " (largest)")
        force_scale = k * length  # the tension at 100 % strain
        magnitude_range(float(np.min(force_scale)), "stiffness x rest length", " (smallest)")
        magnitude_range(float(np.max(force_scale)), "stiffness x rest length", " (largest)")
        if not isinstance(self.law, FamilySprings):
            check_spring_law(self.law)
        for name, value in (("nodes", nodes), ("springs", springs), ("stiffness", k),
                            ("fixed", fixed)):
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        object.__setattr__(self, "spacing", magnitude_range(positive_float(self.spacing, "spacing"),
                                                            "spacing"))
        for name in ("family", "cell"):
            value = getattr(self, name)
            arr = (np.full(springs.shape[0], -1, dtype=np.int64) if value is None
                   else np.asarray(value, dtype=np.int64))
            if arr.shape != springs.shape[:1]:
                raise ValueError(f"{name} must have one entry per spring, got shape {arr.shape}")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if self.layers is not None:
            layers = np.asarray(self.layers, dtype=np.int64)
            if layers.ndim != 2 or layers.shape[0] < 2:
                raise ValueError("layers must have shape (n_layers >= 2, n_per_layer)")
            layers.setflags(write=False)
            object.__setattr__(self, "layers", layers)
        rest = length
        rest.setflags(write=False)
        object.__setattr__(self, "_rest_length", rest)
        object.__setattr__(self, "_spring_law", bind_spring_law(self.law, self.family))

    # ------------------------------------------------------------------ builders
    @classmethod
    def cantilever(
        cls,
        cells: int = 30,
        section: Sequence[int] = (2, 2),
        spacing: float = 1.0,
        stiffness: float | Mapping[str, float] = 1.0,
        *,
        profile: Sequence[float] | np.ndarray | None = None,
        law: SpringLaw | FamilySprings | None = None,
    ) -> Lattice:
        """The cantilever of unit cubes clamped at x = 0.

        Parameters
        ----------
        cells : int
            Number of cubes along the rod, >= 1.
        section : (int, int)
            Nodes across y and z, each >= 2 (the paper: (2, 2)).
        spacing : float
            Edge length of a cube, in [1e-100, 1e100], with ``cells * spacing``
            at most 1e100.
        stiffness : float or mapping
            Spring constant of every spring, or per family
            ``{"axial": ..., "transverse": ..., "diagonal": ...}`` (missing
            families default to 1.0); each in [1e-100, 1e100], and so is
            ``stiffness * spacing`` (the tension at 100 % strain). Outside these
            ranges the solve's products and sums of squares would overflow or
            underflow (``rodlaw.lattice._checks.MAX_MAGNITUDE``).
        profile : sequence of float, shape (cells,), optional
            Factor > 0 per cell multiplying the stiffness of that cell's
            springs: a non-homogeneous rod.
        law : SpringLaw or FamilySprings, optional
            Tension-stretch law of every spring (default linear), or one per family, e.g.
            ``FamilySprings(diagonal=CubicSpring(-30.0))``.

        Returns
        -------
        Lattice
            ``(cells + 1) * ny * nz`` nodes; for the paper's 30 x 2 x 2, 124 nodes
            and 540 springs.
        """
        cells = positive_int(cells, "cells", 1)
        ny, nz = section_shape(section)
        h = magnitude_range(positive_float(spacing, "spacing"), "spacing")
        magnitude_range(cells * h, "cells x spacing (the length)")
        kfam = _family_stiffness(stiffness)
        for kf, name in zip(kfam, FAMILIES, strict=True):
            what = "stiffness x spacing" if np.all(kfam == kf) else \
                f"stiffness[{name!r}] x spacing"
            magnitude_range(float(kf * h), what, " (the tension at 100 % strain)")
        i, j, kk = np.meshgrid(np.arange(cells + 1), np.arange(ny), np.arange(nz), indexing="ij")
        ids = np.arange((cells + 1) * ny * nz).reshape(cells + 1, ny, nz)
        nodes = np.stack(
            [i * h, (j - (ny - 1) / 2) * h, (kk - (nz - 1) / 2) * h], axis=-1
        ).reshape(-1, 3)

        groups: list[tuple[np.ndarray, np.ndarray, int, np.ndarray]] = []

        def add(a: np.ndarray, b: np.ndarray, family: int, layer_a: np.ndarray,
                layer_b: np.ndarray) -> None:
            groups.append((a.ravel(), b.ravel(), family, np.maximum(layer_a, layer_b).ravel() - 1))

        lay = np.broadcast_to(np.arange(cells + 1)[:, None, None], ids.shape)
        # edges along x, between layers i and i+1
        add(ids[:-1], ids[1:], 0, lay[:-1], lay[1:])
        # edges across, inside layers 1..cells
        add(ids[1:, :-1, :], ids[1:, 1:, :], 1, lay[1:, :-1, :], lay[1:, 1:, :])
        add(ids[1:, :, :-1], ids[1:, :, 1:], 1, lay[1:, :, :-1], lay[1:, :, 1:])
        # diagonals of the section faces (normal x), inside layers 1..cells
        add(ids[1:, :-1, :-1], ids[1:, 1:, 1:], 2, lay[1:, :-1, :-1], lay[1:, 1:, 1:])
        add(ids[1:, 1:, :-1], ids[1:, :-1, 1:], 2, lay[1:, 1:, :-1], lay[1:, :-1, 1:])
        # diagonals of the faces normal to z (x-y faces), between layers
        add(ids[:-1, :-1, :], ids[1:, 1:, :], 2, lay[:-1, :-1, :], lay[1:, 1:, :])
        add(ids[:-1, 1:, :], ids[1:, :-1, :], 2, lay[:-1, 1:, :], lay[1:, :-1, :])
        # diagonals of the faces normal to y (x-z faces), between layers
        add(ids[:-1, :, :-1], ids[1:, :, 1:], 2, lay[:-1, :, :-1], lay[1:, :, 1:])
        add(ids[:-1, :, 1:], ids[1:, :, :-1], 2, lay[:-1, :, 1:], lay[1:, :, :-1])

        springs = np.concatenate([np.stack([a, b], axis=1) for a, b, _, _ in groups])
        family = np.concatenate([np.full(a.size, f) for a, _, f, _ in groups])
        cell = np.concatenate([c for _, _, _, c in groups])
        k = kfam[family]
        if profile is not None:
            k = k * _profile(profile, cells)[cell]
        fixed = np.zeros(nodes.shape, dtype=bool)
        fixed[ids[0].ravel()] = True
        return cls(
            nodes=nodes,
            springs=springs,
            stiffness=k,
            fixed=fixed,
            law=LinearSpring() if law is None else law,
            family=family,
            cell=cell,
            layers=ids.reshape(cells + 1, ny * nz),
            spacing=h,
            section=(ny, nz),
        )

    def with_stiffness(
        self,
        stiffness: float | Mapping[str, float] | None = None,
        *,
        profile: Sequence[float] | np.ndarray | None = None,
    ) -> Lattice:
        """A copy with the stiffness set by family and/or scaled by a per-cell profile.

        ``stiffness`` (a number or a mapping by family) replaces the spring
        constants; ``profile`` (one factor per cell) multiplies them.
        """
        k = np.array(self.stiffness, dtype=float)
        if stiffness is not None:
            if np.any(self.family < 0):
                raise ValueError("stiffness by family needs a lattice with spring families")
            k = _family_stiffness(stiffness)[self.family]
        if profile is not None:
            if self.cells is None or np.any(self.cell < 0):
                raise ValueError("profile needs a cantilever lattice (springs owned by cells)")
            k = k * _profile(profile, self.cells)[self.cell]
        return replace(self, stiffness=k)

    def with_law(self, law: SpringLaw | FamilySprings) -> Lattice:
        """A copy whose springs follow ``law`` (one law, or a :class:`FamilySprings`)."""
        return replace(self, law=law)

    # ------------------------------------------------------------------ properties
    @property
    def n_nodes(self) -> int:
        return int(self.nodes.shape[0])

    @property
    def n_springs(self) -> int:
        return int(self.springs.shape[0])

    @property
    def rest_length(self) -> np.ndarray:
        """Rest length of each spring, shape (n_springs,)."""
        return self._rest_length  # type: ignore[attr-defined,no-any-return]

    @property
    def spring_law(self) -> SpringLaw:
        """The law over all springs at once: ``law``, or a FamilySprings bound to ``family``.

        Its ``tension``, ``dtension`` and ``energy`` take the stretch of every spring, shape
        (n_springs,) (see :func:`~rodlaw.lattice.springs.bind_spring_law`).
        """
        return self._spring_law  # type: ignore[attr-defined,no-any-return]

    @property
    def strain_ranges(self) -> np.ndarray:
        """The ``strain_range`` of each spring's own law, shape (n_springs,)."""
        return spring_strain_ranges(self.law, self.family)

    @property
    def cells(self) -> int | None:
        """Number of cells of a cantilever (None for a general network)."""
        return None if self.layers is None else int(self.layers.shape[0] - 1)

    @property
    def length(self) -> float | None:
        """Undeformed length ``cells * spacing`` of a cantilever."""
        return None if self.cells is None else self.cells * self.spacing

    @property
    def tip_nodes(self) -> np.ndarray:
        """Node ids of the free-end layer of a cantilever."""
        if self.layers is None:
            raise ValueError("tip_nodes needs a cantilever lattice (Lattice.cantilever)")
        return self.layers[-1]

    @property
    def n_free(self) -> int:
        """Number of free degrees of freedom."""
        return int(np.count_nonzero(~self.fixed))

    def describe(self) -> dict[str, Any]:
        """A small JSON-ready summary (provenance of results)."""
        return {
            "cells": self.cells,
            "section": None if self.section is None else list(self.section),
            "spacing": self.spacing,
            "n_nodes": self.n_nodes,
            "n_springs": self.n_springs,
            "n_free_dof": self.n_free,
            "law": getattr(self.law, "to_dict", lambda: {"law": type(self.law).__name__})(),
        }

    def __repr__(self) -> str:
        if self.section is not None:
            return (f"Lattice.cantilever(cells={self.cells}, section={self.section}, "
                    f"spacing={self.spacing}) [{self.n_nodes} nodes, {self.n_springs} springs]")
        return f"Lattice({self.n_nodes} nodes, {self.n_springs} springs)"


def _profile(profile: Sequence[float] | np.ndarray, cells: int) -> np.ndarray:
    p = np.asarray(profile, dtype=float)
    if p.shape != (cells,):
        raise ValueError(f"profile must have one factor per cell, shape ({cells},), got {p.shape}")
    if not np.all(np.isfinite(p)) or np.any(p <= 0):
        raise ValueError("profile factors must be finite and > 0")
    return p
