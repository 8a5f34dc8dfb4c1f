"""The result of a static solve, and its round trip through ``.npz``."""

from __future__ import annotations

import json
import math
import os
import zipfile
import zlib
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from rodlaw.core import atomic_file, json_ready

from .geometry import Lattice
from .loads import NodalLoad, TipLoad, load_from_dict
from .sections import (
    SectionFrames,
    SectionResultants,
    centerline,
    section_curvature,
    section_frames,
    section_resultants,
)
from .springs import FAMILIES, FamilySprings, SpringLaw, law_strain_range, spring_law_from_dict

__all__ = ["Equilibrium"]

_FORMAT = "rodlaw-lattice-equilibrium/1"


@dataclass(eq=False)
class Equilibrium:
    """A (possibly partial) static equilibrium of a lattice.

    Attributes
    ----------
    lattice : Lattice
    loads : list of TipLoad or NodalLoad
    positions : ndarray of shape (n_nodes, 3)
        Deformed node positions.
    load_factor : float
        Fraction of the load reached (1.0 when converged).
    converged : bool
    stable : bool or None
        For conservative loads, whether the tangent stiffness is positive
        definite; None when not assessed (follower loads, dead moments).
    iterations : int
        Newton (or relaxation) iterations over all increments.
    residual : float
        Final out-of-balance force norm (free dofs).
    tolerance : float
        The force tolerance the result was converged to.
    residual_history : ndarray of shape (iterations + increments,)
        Residual norm at every iterate.
    path_factors : ndarray of shape (k,)
        Load factors of the converged increments (0 first).
    path_positions : ndarray of shape (k, n_nodes, 3)
        Node positions at those increments.
    method, solver : str
        Which solve produced it.
    seconds : float
        Wall time of the solve.
    info : dict
        Anything else the solver reports (options, arc-length limit points...).
    """

    lattice: Lattice
    loads: list[TipLoad | NodalLoad]
    positions: np.ndarray
    load_factor: float
    converged: bool
    stable: bool | None
    iterations: int
    residual: float
    tolerance: float
    residual_history: np.ndarray
    path_factors: np.ndarray
    path_positions: np.ndarray
    method: str = "newton"
    solver: str = "banded"
    seconds: float = 0.0
    info: dict[str, Any] = field(default_factory=dict)

    # ------------------------------------------------------------------ derived
    @property
    def displacements(self) -> np.ndarray:
        """Node displacements (n_nodes, 3)."""
        return self.positions - self.lattice.nodes

    @property
    def load_steps(self) -> int:
        """Number of converged load increments."""
        return int(len(self.path_factors) - 1)

    @cached_property
    def _springs(self) -> tuple[np.ndarray, np.ndarray]:
        lat = self.lattice
        d = self.positions[lat.springs[:, 1]] - self.positions[lat.springs[:, 0]]
        stretch = np.linalg.norm(d, axis=1) / lat.rest_length
        tension = lat.stiffness * lat.rest_length * lat.spring_law.tension(stretch)
        return tension, stretch - 1.0

    @property
    def tensions(self) -> np.ndarray:
        """Spring tensions (n_springs,), positive in tension."""
        return self._springs[0]

    @property
    def strains(self) -> np.ndarray:
        """Spring strains ``l / l0 - 1`` (n_springs,)."""
        return self._springs[1]

    @property
    def max_strain(self) -> float:
        """Largest spring strain ``|l / l0 - 1|`` (compare with :attr:`strain_limit`)."""
        return float(np.max(np.abs(self.strains)))

    @property
    def max_strain_spring(self) -> int:
        """Index of the spring with the largest ``|l / l0 - 1|`` (into ``lattice.springs``)."""
        return int(np.argmax(np.abs(self.strains)))

    @property
    def max_strain_cell(self) -> int | None:
        """Cell (0 at the clamp) owning the most strained spring; None if it has no cell."""
        cell = int(self.lattice.cell[self.max_strain_spring])
        return None if cell < 0 else cell

    @property
    def strain_limit(self) -> float:
        """The largest spring strain the solve accepted without a LargeStrainWarning.

        ``solve_static(strain_limit=...)`` if given, else the spring law's
        ``strain_range`` (``math.inf``: no limit). With one law per family
        (:class:`~rodlaw.lattice.FamilySprings`) each spring is checked against its own
        family's (:attr:`strain_limits`); this is then the smallest of them.
        """
        if "strain_limit" in self.info:
            value = self.info["strain_limit"]
            return math.inf if value is None else float(value)
        return law_strain_range(self.lattice.law)

    @property
    def strain_limits(self) -> np.ndarray:
        """The strain limit of each spring, shape (n_springs,) (see :attr:`strain_limit`).

        ``solve_static(strain_limit=...)`` for every spring if given, else each spring's own
        law's ``strain_range`` (``info["strain_limits"]``, by family, for a FamilySprings).
        """
        lat = self.lattice
        by_family = self.info.get("strain_limits")
        if isinstance(by_family, dict):
            values = np.array([math.inf if by_family.get(f) is None else float(by_family[f])
                               for f in FAMILIES])
            return values[lat.family]
        if "strain_limit" in self.info:
            return np.full(lat.n_springs, self.strain_limit)
        return lat.strain_ranges

    @property
    def large_strain(self) -> bool:
        """True when a spring's strain ``|l / l0 - 1|`` exceeds its :attr:`strain_limits`.

        With one law for all springs: :attr:`max_strain` > :attr:`strain_limit`.
        """
        if isinstance(self.info.get("strain_limits"), dict) or (
                "strain_limit" not in self.info and isinstance(self.lattice.law, FamilySprings)):
            return bool(np.any(np.abs(self.strains) > self.strain_limits))
        return self.max_strain > self.strain_limit

    @property
    def centerline_stretch(self) -> float | None:
        """Relative stretch of the centerline: ``arc length / L - 1`` (cantilevers; else None).

        The arc length is that of the polyline through the layer means
        (:meth:`centerline`), L the undeformed length ``cells * spacing``. Positive when the
        centerline is longer than L, negative when shorter; an inextensible rod model
        represents shapes with ``|centerline_stretch|`` well below 1 % only.
        """
        if self.lattice.layers is None:
            return None
        _, c = self.centerline()
        arc = float(np.sum(np.linalg.norm(np.diff(c, axis=0), axis=1)))
        return arc / float(self.lattice.length) - 1.0  # type: ignore[arg-type]

    @property
    def tip_displacement(self) -> np.ndarray:
        """Mean displacement of the tip-face nodes, shape (3,)."""
        return self.displacements[self.lattice.tip_nodes].mean(axis=0)

    def centerline(self) -> tuple[np.ndarray, np.ndarray]:
        """``(s, points)``: stations (cells + 1,) and layer means (cells + 1, 3)."""
        return centerline(self.lattice, self.positions)

    def section_frames(self) -> SectionFrames:
        """Each layer's best-fit frame (see :func:`rodlaw.lattice.section_frames`)."""
        return section_frames(self.lattice, self.positions)

    def section_curvature(self) -> tuple[np.ndarray, np.ndarray]:
        """``(s_mid, kappa)``: body-frame curvature between layers, shape (cells, 3)."""
        return section_curvature(self.lattice, self.positions)

    def section_resultants(self) -> SectionResultants:
        """Internal force and moment at each cut from the springs crossing it."""
        return section_resultants(self.lattice, self.positions, self.tensions)

    def summary(self) -> dict[str, Any]:
        """JSON-ready summary (the ``rodlaw lattice --json`` object).

        Keys: ``converged``, ``stable``, ``load_factor``, ``iterations``, ``residual``,
        ``tolerance``, ``load_steps``, ``method``, ``solver``, ``seconds``, ``max_strain``,
        ``max_strain_spring``, ``max_strain_cell``, ``strain_limit`` (None: no limit),
        ``large_strain``; with one law per family also ``strain_limits`` (by family, None:
        no limit); for cantilevers also ``tip_displacement`` and
        ``centerline_stretch``. All numbers are finite for a result of
        :func:`~rodlaw.lattice.solve_static`.
        """
        out: dict[str, Any] = {
            "converged": self.converged,
            "stable": self.stable,
            "load_factor": self.load_factor,
            "iterations": self.iterations,
            "residual": self.residual,
            "tolerance": self.tolerance,
            "load_steps": self.load_steps,
            "method": self.method,
            "solver": self.solver,
            "seconds": self.seconds,
            "max_strain": self.max_strain,
            "max_strain_spring": self.max_strain_spring,
            "max_strain_cell": self.max_strain_cell,
            "strain_limit": None if math.isinf(self.strain_limit) else self.strain_limit,
            "large_strain": self.large_strain,
        }
        if isinstance(self.info.get("strain_limits"), dict):
            out["strain_limits"] = dict(self.info["strain_limits"])
        if self.lattice.layers is not None:
            out["tip_displacement"] = self.tip_displacement.tolist()
            out["centerline_stretch"] = self.centerline_stretch
        return out

    # ------------------------------------------------------------------ I/O
    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the result to ``path`` (.npz), whole or not at all.

        The file holds the lattice (nodes, springs, stiffness, supports,
        layers, law), the loads, the state and the load path. Missing parent
        folders are created (and removed again if the write fails).

        Raises
        ------
        ValueError
            ``path`` does not end in ``.npz``.
        OSError
            ``path`` cannot be written (a parent is a file, a folder is not
            writable, ``path`` is a folder, the disk is full): a one-line message
            naming the path; nothing is left behind.
        """
        path = self.check_path(path)
        lat = self.lattice
        law = lat.law
        law_spec = law.to_dict() if hasattr(law, "to_dict") else {"law": type(law).__name__}
        meta = {
            "format": _FORMAT,
            "loads": [item.to_dict() for item in self.loads],
            "law": law_spec,
            "spacing": lat.spacing,
            "section": None if lat.section is None else list(lat.section),
            "load_factor": self.load_factor,
            "converged": self.converged,
            "stable": self.stable,
            "iterations": self.iterations,
            "residual": self.residual,
            "tolerance": self.tolerance,
            "method": self.method,
            "solver": self.solver,
            "seconds": self.seconds,
            "info": self.info,
        }
        arrays: dict[str, np.ndarray] = {
            "nodes": lat.nodes, "springs": lat.springs, "stiffness": lat.stiffness,
            "fixed": lat.fixed, "family": lat.family, "cell": lat.cell,
            "positions": self.positions, "residual_history": self.residual_history,
            "path_factors": self.path_factors, "path_positions": self.path_positions,
            "meta": np.array(json.dumps(json_ready(meta, finite=False))),
        }
        if lat.layers is not None:
            arrays["layers"] = lat.layers
        try:
            with atomic_file(path, parents=True) as tmp, open(tmp, "wb") as fh:
                np.savez_compressed(fh, **arrays)
        except OSError as exc:
            reason = exc.strerror or str(exc) or type(exc).__name__
            raise _os_error(exc, f"cannot write {path}: {reason}") from exc
        return path

    @staticmethod
    def check_path(path: str | os.PathLike[str]) -> Path:
        """Check that :meth:`save` can write ``path``, before any work; return it as a Path.

        Raises
        ------
        ValueError
            ``path`` does not end in ``.npz``.
        NotADirectoryError, IsADirectoryError, PermissionError
            A parent of ``path`` is a file, ``path`` is a folder, or the nearest
            existing folder is not writable (one-line messages naming the path).
        """
        path = Path(path)
        if path.suffix != ".npz":
            raise ValueError(f"path must end in .npz, got {str(path)!r}")
        if path.is_dir():
            raise IsADirectoryError(f"cannot write {path}: it is a folder")
        folder = path.parent
        while not folder.exists() and folder != folder.parent:
            folder = folder.parent
        if not folder.is_dir():
            raise NotADirectoryError(f"cannot write {path}: {folder} is a file, not a folder")
        if not os.access(folder, os.W_OK | os.X_OK):
            raise PermissionError(f"cannot write {path}: the folder {folder} is not writable")
        return path

    @classmethod
    def load(cls, path: str | os.PathLike[str], *,
             law: SpringLaw | FamilySprings | None = None) -> Equilibrium:
        """Read a result written by :meth:`save`.

        Only numbers and text are read: a file holding Python objects is refused,
        never unpickled.

        Parameters
        ----------
        path : path-like
        law : SpringLaw or FamilySprings, optional
            Needed only when the result was made with a custom spring law (built-in laws,
            and FamilySprings of them, are rebuilt from the file).

        Raises
        ------
        FileNotFoundError
            ``path`` does not exist.
        ValueError
            ``path`` is not a saved rodlaw Equilibrium (the message says what it lacks).
        """
        path = Path(path)
        if not path.exists():
            raise FileNotFoundError(f"{path} does not exist")
        stem = (f"{path} is not a rodlaw lattice result (a saved rodlaw Equilibrium, written "
                "by Equilibrium.save or rodlaw lattice --save)")
        if not path.is_file():
            raise ValueError(f"{stem}: it is a folder")
        if path.stat().st_size == 0:
            raise ValueError(f"{stem}: the file is empty")
        if not zipfile.is_zipfile(path):
            raise ValueError(f"{stem}: it is not an .npz archive")
        try:
            data = np.load(path, allow_pickle=False)
        except (ValueError, OSError, EOFError, zipfile.BadZipFile, zlib.error) as exc:
            raise ValueError(f"{stem}: the archive cannot be read "
                             f"({type(exc).__name__})") from None
        with data:
            names = set(getattr(data, "files", ()))
            order = sorted(names, key=lambda k: k != "meta")  # the metadata first
            arrays: dict[str, np.ndarray] = {}
            for k in order:
                try:
                    arrays[k] = np.asarray(data[k])
                except ValueError as exc:
                    what = ("holds Python objects (a saved Equilibrium holds only numbers and "
                            "text)" if "pickle" in str(exc).lower() or "object" in str(
                                exc).lower() else "is corrupt")
                    raise ValueError(f"{stem}: its array {k!r} {what}") from None
                except (OSError, EOFError, zipfile.BadZipFile, zlib.error) as exc:
                    raise ValueError(f"{stem}: its array {k!r} cannot be read "
                                     f"({type(exc).__name__})") from None
                if k == "meta":
                    _check_format(arrays["meta"], path, stem)
        if "meta" not in arrays:
            raise ValueError(f"{stem}: it has no metadata (no 'meta' array)")
        meta = json.loads(str(arrays.pop("meta")))
        lacking = [k for k in _REQUIRED if k not in names]
        if lacking:
            raise ValueError(f"{stem}: it lacks the arrays {lacking}")
        lacking = [k for k in _META_KEYS if k not in meta]
        if lacking:
            raise ValueError(f"{stem}: its metadata lacks {lacking}")
        for k, v in arrays.items():
            if v.dtype.kind not in "biuf":
                raise ValueError(f"{stem}: its array {k!r} is not numeric ({v.dtype})")
        try:
            lat = Lattice(
                nodes=arrays["nodes"], springs=arrays["springs"], stiffness=arrays["stiffness"],
                fixed=arrays["fixed"], law=law if law is not None else spring_law_from_dict(
                    meta["law"]),
                family=arrays["family"], cell=arrays["cell"], layers=arrays.get("layers"),
                spacing=meta["spacing"],
                section=None if meta["section"] is None else tuple(meta["section"]),
            )
            positions = np.asarray(arrays["positions"], dtype=float)
            path_positions = np.asarray(arrays["path_positions"], dtype=float)
            if positions.shape != lat.nodes.shape or path_positions.shape[1:] != \
                    lat.nodes.shape:
                raise ValueError(f"positions of shape {positions.shape} and path_positions of "
                                 f"shape {path_positions.shape} do not fit {lat.n_nodes} nodes")
            loads = [load_from_dict(d) for d in meta["loads"]]
        except (KeyError, TypeError, IndexError, AttributeError) as exc:
            raise ValueError(f"{stem}: its contents do not fit together ({type(exc).__name__}: "
                             f"{exc})") from None
        except ValueError as exc:
            if law is None and "law=" in str(exc):
                raise
            raise ValueError(f"{stem}: {exc}") from None
        return cls(
            lattice=lat, loads=loads,
            positions=positions, load_factor=meta["load_factor"],
            converged=meta["converged"], stable=meta["stable"], iterations=meta["iterations"],
            residual=meta["residual"], tolerance=meta["tolerance"],
            residual_history=arrays["residual_history"], path_factors=arrays["path_factors"],
            path_positions=path_positions, method=meta["method"],
            solver=meta["solver"], seconds=meta["seconds"], info=meta["info"],
        )


#: Arrays every saved Equilibrium holds ("layers" only for cantilevers).
_REQUIRED = ("meta", "nodes", "springs", "stiffness", "fixed", "family", "cell", "positions",
             "residual_history", "path_factors", "path_positions")
_META_KEYS = ("loads", "law", "spacing", "section", "load_factor", "converged", "stable",
              "iterations", "residual", "tolerance", "method", "solver", "seconds", "info")


def _check_format(meta_arr: np.ndarray, path: Path, stem: str) -> None:
    """The 'meta' array must be JSON text naming this format."""
    if meta_arr.ndim != 0 or meta_arr.dtype.kind != "U":
        raise ValueError(f"{stem}: it has no metadata (the 'meta' array is not text)")
    try:
        meta = json.loads(str(meta_arr))
    except ValueError:
        raise ValueError(f"{stem}: its metadata is not JSON") from None
    if not isinstance(meta, dict):
        raise ValueError(f"{stem}: its metadata is not a JSON object")
    if meta.get("format") != _FORMAT:
        raise ValueError(f"{path}: unknown format {meta.get('format')!r} ({stem}; expected "
                         f"format {_FORMAT!r})")


def _os_error(exc: OSError, message: str) -> OSError:
    """An OSError of the same kind as ``exc`` carrying a one-line ``message``."""
    try:
        return type(exc)(message)
    except Exception:  # pragma: no cover - an OSError subclass with another signature
        return OSError(message)
