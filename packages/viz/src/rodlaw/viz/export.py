"""VTK export of rodlaw results with meshio: lattices, rods and load paths.

A lattice :class:`~rodlaw.lattice.Equilibrium` becomes an unstructured grid of line cells, one
per spring; a rod :class:`~rodlaw.rod.RodSolution` a polyline of line cells between consecutive
stations; a load path a ParaView ``.pvd`` collection of ``.vtu`` files, one per converged
increment with the load factor as its time.

Data written (all lengths in lattice / rod length units, forces in the model's force units):

Lattice grid (:func:`lattice_grid`)
    point data ``displacement`` (n, 3), ``reference_position`` (n, 3), ``fixed`` (n,) int
    (bit mask of the held coordinates: 1 x, 2 y, 4 z; 7 for a clamped node, 0 for a free one),
    ``layer`` (n,) int (cross-section layer of a cantilever node, clamp 0; -1 for none);
    cell data ``tension`` (positive in tension), ``strain`` (``l / l0 - 1``), ``family`` (int:
    index into :data:`rodlaw.lattice.FAMILIES`, ``0 axial, 1 transverse, 2 diagonal``, -1 for
    none), ``cell_index`` (the cell along the rod that owns the spring: the springs of cell
    ``c`` join layers ``c`` and ``c + 1`` or lie inside layer ``c + 1``; -1 for none),
    ``stiffness`` (spring constant, force per length), ``rest_length``.
    The family code -> name map is in ``Mesh.field_data`` in meshio's (Gmsh) convention
    ``{name: array([code, 1])}`` (1: line cells). meshio's VTU and legacy VTK writers do not
    store field data, so in files the codes are documented here only.
Rod polyline (:func:`rod_polyline`)
    point data ``s`` (n,), ``curvature`` (n, 3) and ``moment`` (n, 3) (body components on a1,
    a2, a3), frame vectors ``a1``, ``a2``, ``a3`` (n, 3 each, global components).

Files are written whole or not at all, through rodlaw's one atomic writer
(:func:`rodlaw.core.atomic_file`, :class:`rodlaw.core.AtomicFolder`).
"""

from __future__ import annotations

import logging
import os
import re
import time
import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path

import meshio
import numpy as np

from rodlaw.core import AtomicFolder, atomic_file
from rodlaw.lattice import FAMILIES, Equilibrium, Lattice
from rodlaw.rod import RodSolution

__all__ = ["FORMATS", "lattice_grid", "rod_polyline", "write_load_path", "write_vtk"]

log = logging.getLogger(__name__)

#: File suffixes :func:`write_vtk` writes, and the writer used for each.
FORMATS: dict[str, str] = {
    ".vtu": "VTK XML unstructured grid (meshio, zlib-compressed binary)",
    ".vtk": "legacy VTK 4.2 unstructured grid (meshio, binary)",
    ".vtp": "VTK XML polydata (pyvista)",
}

_INT = np.int32
_STEP_FILE = re.compile(r".+_\d{4,}\.vtu")


# ---------------------------------------------------------------------------- meshes
def lattice_grid(eq: Equilibrium, *, deformed: bool = True) -> meshio.Mesh:
    """The lattice as an unstructured grid of line cells, one per spring.

    Parameters
    ----------
    eq : Equilibrium
        A lattice result (``rodlaw.lattice.solve_static``).
    deformed : bool
        Points at the deformed positions (default) or at the reference positions; the data
        (displacement, tension, strain) are those of the deformed state either way, so a
        "Warp By Vector" of ``displacement`` on the reference grid gives the deformed one.

    Returns
    -------
    meshio.Mesh
        ``n_nodes`` points, one ``"line"`` cell block of ``n_springs`` cells (the springs in
        lattice order), point and cell data as listed in the module docstring.

    Raises
    ------
    TypeError
        If ``eq`` is not an Equilibrium.
    ValueError
        If the lattice has no springs or nodes, or the positions do not match the nodes.
    """
    if not isinstance(eq, Equilibrium):
        raise TypeError(f"eq must be a rodlaw.lattice Equilibrium, got {type(eq).__name__}")
    lat = eq.lattice
    positions = _check_lattice(lat, eq.positions, "eq.positions")
    return _lattice_mesh(lat, positions, eq.tensions, eq.strains, deformed=deformed)


def rod_polyline(sol: RodSolution) -> meshio.Mesh:
    """A rod solution as a polyline: line cells between consecutive stations.

    Parameters
    ----------
    sol : RodSolution
        A forward rod solution (``rodlaw.rod.solve_forward``).

    Returns
    -------
    meshio.Mesh
        ``n`` points (the centerline stations, clamp first), one ``"line"`` cell block of
        ``n - 1`` cells ``(i, i + 1)``; point data ``s`` (n,), ``curvature`` (n, 3), ``moment``
        (n, 3), ``a1``, ``a2``, ``a3`` (n, 3).

    Raises
    ------
    TypeError
        If ``sol`` is not a RodSolution.
    ValueError
        If it has fewer than 2 stations or its arrays disagree in shape.
    """
    if not isinstance(sol, RodSolution):
        raise TypeError(f"sol must be a rodlaw.rod RodSolution, got {type(sol).__name__}")
    s = np.asarray(sol.s, dtype=float)
    n = s.shape[0] if s.ndim == 1 else -1
    if n < 2:
        raise ValueError(
            f"result: the rod solution has {max(s.size, 0)} stations; a polyline needs at "
            "least 2 (empty result, nothing to write)"
        )
    arrays = {
        "positions": (np.asarray(sol.positions, dtype=float), (n, 3)),
        "frames": (np.asarray(sol.frames, dtype=float), (n, 3, 3)),
        "curvature": (np.asarray(sol.curvature, dtype=float), (n, 3)),
        "moment": (np.asarray(sol.moment, dtype=float), (n, 3)),
    }
    for name, (value, shape) in arrays.items():
        if value.shape != shape:
            raise ValueError(f"result: sol.{name} must have shape {shape}, got {value.shape}")
    frames = arrays["frames"][0]
    first = np.arange(n - 1, dtype=np.int64)
    point_data = {
        "s": s.copy(),
        "curvature": arrays["curvature"][0].copy(),
        "moment": arrays["moment"][0].copy(),
        "a1": np.ascontiguousarray(frames[:, :, 0]),
        "a2": np.ascontiguousarray(frames[:, :, 1]),
        "a3": np.ascontiguousarray(frames[:, :, 2]),
    }
    return meshio.Mesh(
        points=arrays["positions"][0].copy(),
        cells=[("line", np.stack([first, first + 1], axis=1))],
        point_data=point_data,
    )


# ---------------------------------------------------------------------------- writers
def write_vtk(
    result: Equilibrium | RodSolution,
    path: str | os.PathLike[str],
    *,
    fields: Iterable[str] | None = None,
) -> Path:
    """Write a lattice result or a rod solution to a VTK file, whole or not at all.

    Parameters
    ----------
    result : Equilibrium or RodSolution
        A lattice equilibrium (deformed grid, :func:`lattice_grid`) or a rod solution
        (polyline, :func:`rod_polyline`).
    path : path-like
        Target file; its suffix picks the format (see :data:`FORMATS`): ``.vtu`` (VTK XML
        unstructured grid), ``.vtk`` (legacy) or ``.vtp`` (VTK XML polydata). Its folder must
        exist.
    fields : iterable of str, optional
        Names of the point/cell data arrays to write (default: all). An empty list writes the
        geometry only.

    Returns
    -------
    Path
        The written file.

    Raises
    ------
    TypeError
        If ``result`` is neither an Equilibrium nor a RodSolution.
    ValueError
        Unsupported suffix, unknown field name (the message lists the available ones), empty
        result (no springs / fewer than 2 stations).
    FileNotFoundError, NotADirectoryError, PermissionError, IsADirectoryError
        If ``path`` cannot be written (the message names it).
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in FORMATS:
        hint = " (a load path: use write_load_path)" if suffix == ".pvd" else ""
        raise ValueError(
            f"path must end in one of {sorted(FORMATS)}, got {str(path)!r}{hint}"
        )
    mesh = _result_mesh(result)
    mesh = _select(mesh, fields)
    start = time.perf_counter()
    with _atomic_file(path) as tmp:
        _WRITERS[suffix](mesh, tmp)
    log.debug("wrote %s (%d points, %d cells) in %.3f s", path, len(mesh.points),
              sum(len(c) for c in mesh.cells), time.perf_counter() - start)
    return path


def write_load_path(
    eq: Equilibrium, path: str | os.PathLike[str], *, time_values: str = "auto"
) -> Path:
    """Write the converged increments of a lattice solve as a ParaView ``.pvd`` time series.

    ``path`` (``NAME.pvd``) is a VTK collection file listing one ``.vtu`` per increment, in
    the folder ``NAME/`` beside it (``NAME/NAME_0000.vtu``, ...; ParaView's own layout), with
    the load factor as each step's time. Each step carries the data of :func:`lattice_grid`
    at that increment: points at ``eq.path_positions[i]``, tensions and strains recomputed from
    those positions with the lattice's spring law (exactly as ``Equilibrium.tensions``).

    A ``.pvd`` collection was chosen over meshio's XDMF time series: it needs no HDF5 (h5py),
    ParaView and pyvista (``pyvista.PVDReader``) open it as an animation, and every step is a
    plain ``.vtu`` that meshio reads back.

    Parameters
    ----------
    eq : Equilibrium
    path : path-like
        Target ``.pvd`` file; its folder must exist. An existing ``NAME/`` folder is replaced
        only if it holds nothing but step files (``*_NNNN.vtu``) of an earlier load path.
    time_values : {"auto", "load_factor", "increment"}
        Time of each step: the load factor, or the increment number 0, 1, ... ``"auto"`` uses
        the load factor when it increases strictly along the path (always for load control;
        an arc-length path past a limit point may turn back) and the increment number
        otherwise.

    Returns
    -------
    Path
        The ``.pvd`` file.

    Raises
    ------
    TypeError
        If ``eq`` is not an Equilibrium.
    ValueError
        Wrong suffix, bad ``time_values``, no converged increments, load factors that do not
        increase with ``time_values="load_factor"``, an empty lattice.
    FileNotFoundError, NotADirectoryError, PermissionError, FileExistsError
        If the files cannot be written (the message names the path).
    """
    if not isinstance(eq, Equilibrium):
        raise TypeError(f"eq must be a rodlaw.lattice Equilibrium, got {type(eq).__name__}")
    path = Path(path)
    if path.suffix.lower() != ".pvd":
        raise ValueError(f"path must end in .pvd, got {str(path)!r}")
    lat = eq.lattice
    _check_lattice(lat, eq.positions, "eq.positions")
    factors, steps = _load_path(eq)
    times = _times(factors, time_values)
    stem = path.stem
    data_dir = path.with_name(stem)
    _check_target(path)
    _check_step_folder(data_dir)
    start = time.perf_counter()
    names = [f"{stem}_{i:04d}.vtu" for i in range(len(steps))]
    # the collection is moved into place last, after its step folder
    with _atomic_file(path) as tmp_pvd, _atomic_dir(data_dir) as tmp_dir:
        for name, positions in zip(names, steps, strict=True):
            tension, strain = _spring_state(lat, positions)
            _write_vtu(_lattice_mesh(lat, positions, tension, strain, deformed=True),
                       tmp_dir / name)
        tmp_pvd.write_text(_pvd_xml(times, [f"{stem}/{n}" for n in names]), encoding="utf-8")
    log.debug("wrote %s (%d steps) in %.3f s", path, len(names), time.perf_counter() - start)
    return path


# ---------------------------------------------------------------------------- internals
def _check_lattice(lat: Lattice, positions: np.ndarray, name: str) -> np.ndarray:
    springs = np.asarray(lat.springs)
    nodes = np.asarray(lat.nodes)
    if springs.size == 0 or nodes.size == 0:
        raise ValueError(
            f"result: the lattice has {springs.shape[0] if springs.ndim else 0} springs and "
            f"{nodes.shape[0] if nodes.ndim else 0} nodes (empty result, nothing to write)"
        )
    pos = np.asarray(positions, dtype=float)
    if pos.shape != nodes.shape:
        raise ValueError(f"result: {name} must have shape {nodes.shape}, got {pos.shape}")
    return pos


def _spring_state(lat: Lattice, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tension (n_springs,) and strain (n_springs,) at ``positions`` (as Equilibrium does)."""
    d = positions[lat.springs[:, 1]] - positions[lat.springs[:, 0]]
    stretch = np.linalg.norm(d, axis=1) / lat.rest_length
    tension = lat.stiffness * lat.rest_length * lat.spring_law.tension(stretch)
    return tension, stretch - 1.0


def _node_layers(lat: Lattice) -> np.ndarray:
    layer = np.full(lat.nodes.shape[0], -1, dtype=_INT)
    if lat.layers is not None:
        layers = np.asarray(lat.layers)
        layer[layers.ravel()] = np.repeat(np.arange(layers.shape[0], dtype=_INT), layers.shape[1])
    return layer


def _lattice_mesh(lat: Lattice, positions: np.ndarray, tension: np.ndarray,
                  strain: np.ndarray, *, deformed: bool) -> meshio.Mesh:
    nodes = np.asarray(lat.nodes, dtype=float)
    fixed = np.asarray(lat.fixed, dtype=bool)
    mask = (fixed.astype(_INT) * np.array([1, 2, 4], dtype=_INT)).sum(axis=1, dtype=_INT)
    point_data = {
        "displacement": positions - nodes,
        "reference_position": nodes.copy(),
        "fixed": mask,
        "layer": _node_layers(lat),
    }
    cell_data = {
        "tension": [np.array(tension, dtype=float)],
        "strain": [np.array(strain, dtype=float)],
        "family": [np.array(lat.family, dtype=_INT)],
        "cell_index": [np.array(lat.cell, dtype=_INT)],
        "stiffness": [np.array(lat.stiffness, dtype=float)],
        "rest_length": [np.array(lat.rest_length, dtype=float)],
    }
    field_data = {name: np.array([code, 1], dtype=_INT) for code, name in enumerate(FAMILIES)}
    field_data["none"] = np.array([-1, 1], dtype=_INT)
    # copies throughout: the mesh never shares memory with the result or its lattice
    return meshio.Mesh(
        points=(positions if deformed else nodes).copy(),
        cells=[("line", np.array(lat.springs, dtype=np.int64))],
        point_data=point_data,
        cell_data=cell_data,
        field_data=field_data,
    )


def _result_mesh(result: object) -> meshio.Mesh:
    if isinstance(result, Equilibrium):
        return lattice_grid(result)
    if isinstance(result, RodSolution):
        return rod_polyline(result)
    raise TypeError(
        "result must be a rodlaw.lattice Equilibrium or a rodlaw.rod RodSolution, "
        f"got {type(result).__name__}"
    )


def _select(mesh: meshio.Mesh, fields: Iterable[str] | None) -> meshio.Mesh:
    if fields is None:
        return mesh
    wanted = [fields] if isinstance(fields, str) else list(fields)
    available = [*mesh.point_data, *mesh.cell_data]
    unknown = [name for name in wanted if name not in available]
    if unknown:
        raise ValueError(f"fields: unknown field name(s) {unknown}; available: {available}")
    return meshio.Mesh(
        points=mesh.points,
        cells=mesh.cells,
        point_data={k: v for k, v in mesh.point_data.items() if k in wanted},
        cell_data={k: v for k, v in mesh.cell_data.items() if k in wanted},
        field_data=mesh.field_data,
    )


def _load_path(eq: Equilibrium) -> tuple[np.ndarray, np.ndarray]:
    factors = np.asarray(eq.path_factors, dtype=float).reshape(-1)
    steps = np.asarray(eq.path_positions, dtype=float)
    n_nodes = np.asarray(eq.lattice.nodes).shape[0]
    if factors.size == 0:
        raise ValueError("eq: the result has no converged increments (empty load path)")
    if steps.shape != (factors.size, n_nodes, 3):
        raise ValueError(
            f"eq.path_positions must have shape ({factors.size}, {n_nodes}, 3), "
            f"got {steps.shape}"
        )
    return factors, steps


def _times(factors: np.ndarray, time_values: str) -> np.ndarray:
    modes = ("auto", "load_factor", "increment")
    if time_values not in modes:
        raise ValueError(f"time_values must be one of {modes}, got {time_values!r}")
    increasing = bool(np.all(np.diff(factors) > 0))
    if time_values == "load_factor" and not increasing:
        raise ValueError(
            "time_values='load_factor' needs load factors that increase along the path "
            f"(got {factors.tolist()}); use 'increment'"
        )
    if time_values == "increment" or not increasing:
        if time_values == "auto":
            log.info("load factors do not increase along the path; time = increment number")
        return np.arange(factors.size, dtype=float)
    return factors


def _pvd_xml(times: np.ndarray, files: list[str]) -> str:
    root = ET.Element("VTKFile", type="Collection", version="0.1", byte_order="LittleEndian")
    coll = ET.SubElement(root, "Collection")
    for t, name in zip(times, files, strict=True):
        ET.SubElement(coll, "DataSet", timestep=repr(float(t)), group="", part="0", file=name)
    ET.indent(root)
    return '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def _write_vtu(mesh: meshio.Mesh, path: Path) -> None:
    meshio.write(path, mesh, file_format="vtu")


def _write_legacy(mesh: meshio.Mesh, path: Path) -> None:
    meshio.write(path, mesh, file_format="vtk42", binary=True)


def _write_vtp(mesh: meshio.Mesh, path: Path) -> None:
    import pyvista as pv

    lines = mesh.cells_dict["line"]
    cells = np.column_stack([np.full(len(lines), 2, dtype=lines.dtype), lines]).ravel()
    poly = pv.PolyData(np.asarray(mesh.points, dtype=float), lines=cells)
    for name, value in mesh.point_data.items():
        poly.point_data[name] = value
    for name, (value,) in mesh.cell_data.items():
        poly.cell_data[name] = value
    poly.save(str(path), binary=True)


_WRITERS: dict[str, Callable[[meshio.Mesh, Path], None]] = {
    ".vtu": _write_vtu,
    ".vtk": _write_legacy,
    ".vtp": _write_vtp,
}


def _check_target(path: Path, *, folder: bool = False) -> None:
    """Raise a clear error if the file (or ``folder``) ``path`` cannot be created."""
    parent = path.parent
    if not parent.exists():
        raise FileNotFoundError(
            f"path: cannot write {str(path)!r}: the folder {str(parent)!r} does not exist"
        )
    if not parent.is_dir():
        raise NotADirectoryError(
            f"path: cannot write {str(path)!r}: {str(parent)!r} is not a folder"
        )
    if path.is_dir() and not folder:
        raise IsADirectoryError(f"path: cannot write {str(path)!r}: it is a folder")


def _reraise(exc: OSError, path: Path) -> None:
    if str(exc).startswith("path: "):  # already says which path
        raise exc
    reason = exc.strerror or str(exc)
    raise type(exc)(f"path: cannot write {str(path)!r}: {reason}") from exc


@contextmanager
def _atomic_file(path: Path) -> Iterator[Path]:
    """:func:`rodlaw.core.atomic_file` with this module's checks and one-line messages."""
    _check_target(path)
    try:
        with atomic_file(path) as tmp:
            yield tmp
    except OSError as exc:
        _reraise(exc, path)


def _check_step_folder(data_dir: Path) -> None:
    if data_dir.exists() and not data_dir.is_dir():
        raise FileExistsError(
            f"path: the step folder {str(data_dir)!r} exists and is not a folder"
        )
    if data_dir.is_dir():
        foreign = [p.name for p in data_dir.iterdir() if not _STEP_FILE.fullmatch(p.name)]
        if foreign:
            raise FileExistsError(
                f"path: the step folder {str(data_dir)!r} exists and holds files that are not "
                f"load-path steps ({foreign[:3]}); remove it or choose another name"
            )


@contextmanager
def _atomic_dir(data_dir: Path) -> Iterator[Path]:
    """:class:`rodlaw.core.AtomicFolder` for ``data_dir``, with this module's checks.

    An existing ``data_dir`` is replaced only after the body succeeded; if it fails the
    temporary folder is removed and ``data_dir`` is left as it was.
    """
    _check_target(data_dir, folder=True)
    try:
        folder = AtomicFolder(data_dir, parents=False)
    except OSError as exc:
        _reraise(exc, data_dir)
    with folder as tmp:
        yield tmp
