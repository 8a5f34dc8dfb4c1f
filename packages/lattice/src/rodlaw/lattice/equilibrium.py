"""The result of a static solve, and its round trip through ``.npz``."""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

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
from .springs import SpringLaw, spring_law_from_dict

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
        tension = lat.stiffness * lat.rest_length * lat.law.tension(stretch)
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
        """JSON-ready summary (the ``rodlaw lattice --json`` object)."""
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
        }
        if self.lattice.layers is not None:
            out["tip_displacement"] = self.tip_displacement.tolist()
        return out

    # ------------------------------------------------------------------ I/O
    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the result to ``path`` (.npz), whole or not at all.

        The file holds the lattice (nodes, springs, stiffness, supports,
        layers, law), the loads, the state and the load path.
        """
        path = Path(path)
        if path.suffix != ".npz":
            raise ValueError(f"path must end in .npz, got {str(path)!r}")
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
            "meta": np.array(json.dumps(meta, default=_json_default)),
        }
        if lat.layers is not None:
            arrays["layers"] = lat.layers
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".npz", dir=path.parent)
        try:
            with os.fdopen(fd, "wb") as fh:
                np.savez_compressed(fh, **arrays)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        return path

    @classmethod
    def load(cls, path: str | os.PathLike[str], *, law: SpringLaw | None = None) -> Equilibrium:
        """Read a result written by :meth:`save`.

        Parameters
        ----------
        path : path-like
        law : SpringLaw, optional
            Needed only when the result was made with a custom spring law.
        """
        try:
            data = np.load(Path(path), allow_pickle=False)
        except (ValueError, OSError) as exc:
            raise ValueError(f"{path} is not a rodlaw lattice result ({exc})") from exc
        if not hasattr(data, "files"):
            raise ValueError(f"{path} is not a rodlaw lattice result (a bare array, not .npz)")
        with data:
            try:
                meta = json.loads(str(data["meta"]))
            except (KeyError, ValueError):
                raise ValueError(f"{path} is not a rodlaw lattice result (no metadata)") from None
            if meta.get("format") != _FORMAT:
                raise ValueError(f"{path}: unknown format {meta.get('format')!r}")
            arrays = {k: data[k] for k in data.files if k != "meta"}
        lat = Lattice(
            nodes=arrays["nodes"], springs=arrays["springs"], stiffness=arrays["stiffness"],
            fixed=arrays["fixed"], law=law if law is not None else spring_law_from_dict(
                meta["law"]),
            family=arrays["family"], cell=arrays["cell"], layers=arrays.get("layers"),
            spacing=meta["spacing"],
            section=None if meta["section"] is None else tuple(meta["section"]),
        )
        return cls(
            lattice=lat, loads=[load_from_dict(d) for d in meta["loads"]],
            positions=arrays["positions"], load_factor=meta["load_factor"],
            converged=meta["converged"], stable=meta["stable"], iterations=meta["iterations"],
            residual=meta["residual"], tolerance=meta["tolerance"],
            residual_history=arrays["residual_history"], path_factors=arrays["path_factors"],
            path_positions=arrays["path_positions"], method=meta["method"],
            solver=meta["solver"], seconds=meta["seconds"], info=meta["info"],
        )


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"cannot store {type(obj).__name__} in the result metadata")
