"""Centerlines in files and against each other: the reader beside :func:`rodlaw.viz.write_vtk`.

:func:`read_shape` reads a measured centerline (one row per station, the clamp first) from a
file, :func:`check_shape` applies the same checks to arrays, :func:`read_vtk` reads any VTK
file quietly, and :func:`centerline_error` compares a centerline with a rod's, station by
station. A light module: numpy and the standard library at import; meshio, pyvista (for VTK
files) and scipy (for interpolating a rod between its stations) load inside the functions
that need them.

File formats (:func:`read_shape`)
    CSV (``.csv``, ``.txt``, ``.dat``)
        One station per line, fields separated by commas (or, on lines without a comma,
        by blanks); blank lines and lines starting with ``#`` are skipped. An optional
        header names the columns: ``x,y,z`` or, with the arc length, ``s,x,y,z`` (any
        order, case-insensitive). Without a header the file must have exactly 3 columns
        x, y, z (4 columns need a header saying which one is s). The study's
        ``shape-calibration-<i>.csv`` (``s,x,y,z``, 17 significant digits) reads back exactly.
    NPZ (``.npz``)
        An array ``points`` of shape (n, 3) and optionally ``s`` of shape (n,), or three
        1-D arrays ``x``, ``y``, ``z`` (and optionally ``s``).
    VTK polyline (``.vtu``, ``.vtk``, ``.vtp``)
        Points joined by line or polyline cells into one unbranched chain (files written
        by :func:`rodlaw.viz.write_vtk` for a rod solution, ParaView, VMD, ...); point data
        ``s`` is used as the arc length when present. The chain starts at its end with the
        smaller ``s`` (without ``s``: the smaller point index); a file without line cells is
        taken in point order. ``.vtu`` and ``.vtk`` are read with meshio, falling back to
        VTK's own readers (pyvista, :func:`read_vtk`) for what meshio cannot read (legacy
        POLYDATA, polyline cells); ``.vtp`` with pyvista.
    The arc length ``s``, when given, is measured from the first station (an offset is
    removed).

Checks (:func:`check_shape`; a ``ValueError`` naming the file and the problem)
    Unreadable or empty files, wrong or missing columns, non-numeric values, NaN or
    infinity, fewer than :data:`MIN_STATIONS` stations, coordinates beyond
    :data:`MAX_MAGNITUDE`, coincident consecutive stations, stations out of order (``s`` not
    strictly increasing, a chord longer than 1.1 times its arc-length step, or two
    consecutive chords turning by more than 90 degrees).

Centerline error (:func:`centerline_error`, DESIGN.md)
    Station i of a centerline, ``c_i`` at material coordinate ``s_i``, against the rod at the
    same s: ``e_i = |c_i - r(s_i)| / L``; RMS and max are taken over the stations.
"""

from __future__ import annotations

import csv
import logging
import os
import re
import warnings
import zipfile
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "CSV_SUFFIXES",
    "MAX_MAGNITUDE",
    "MIN_STATIONS",
    "NPZ_SUFFIXES",
    "VTK_SUFFIXES",
    "centerline_error",
    "check_shape",
    "curve_at",
    "curve_of",
    "read_shape",
    "read_vtk",
    "stations_of",
    "write_shape_csv",
]

log = logging.getLogger(__name__)

#: Fewest stations of a centerline (the clamp included).
MIN_STATIONS = 5
#: Largest magnitude of a coordinate or a load component, and smallest extent of a shape:
#: beyond them squares and products of lengths overflow or underflow in double precision.
MAX_MAGNITUDE = 1e100
#: File suffixes :func:`read_shape` reads, by format.
CSV_SUFFIXES = (".csv", ".txt", ".dat")
NPZ_SUFFIXES = (".npz",)
VTK_SUFFIXES = (".vtu", ".vtk", ".vtp")

_CHORD_SLACK = 1.1  # a chord may exceed its arc-length step by this factor (noise) at most
_VTK_LINE, _VTK_POLY_LINE, _VTK_VERTEX, _VTK_POLY_VERTEX = 3, 4, 1, 2


# ============================================================================ reading
def write_shape_csv(path: str | os.PathLike[str], s: Any, points: Any) -> Path:
    """Write a centerline as CSV with columns ``s, x, y, z``: the counterpart of
    :func:`read_shape`, which reads it back exactly (every value to 17 significant digits).

    Parameters
    ----------
    path : path-like
        The file (written whole or not at all, :func:`rodlaw.core.atomic_file`).
    s : array-like of shape (n,)
        Arc length of the stations (length units).
    points : array-like of shape (n, 3)
        Positions of the stations (length units).

    Returns
    -------
    Path
        ``path``.
    """
    from rodlaw.core import write_text_atomic

    s_arr = np.asarray(s, dtype=float)
    p = np.asarray(points, dtype=float)
    if s_arr.ndim != 1 or p.shape != (s_arr.size, 3):
        raise ValueError(f"points must have shape (len(s), 3) = ({s_arr.size}, 3), got "
                         f"{p.shape} with s of shape {s_arr.shape}")
    table = np.column_stack([s_arr, p])
    lines = ["s,x,y,z"] + [",".join(f"{v:.17g}" for v in row) for row in table]
    return write_text_atomic(path, "\n".join(lines) + "\n")


def read_shape(path: str | os.PathLike[str]) -> tuple[np.ndarray, np.ndarray | None]:
    """Read a measured centerline from a CSV, NPZ or VTK polyline file.

    Parameters
    ----------
    path : path-like
        ``.csv`` / ``.txt`` / ``.dat``, ``.npz``, or ``.vtu`` / ``.vtk`` / ``.vtp`` (the
        formats are described in the module notes).

    Returns
    -------
    points : ndarray of shape (n, 3)
        Stations in the file's frame (length units), the clamp first; n >= 5.
    s : ndarray of shape (n,) or None
        Arc length from the first station (length units, strictly increasing from 0), if
        the file has it.

    Raises
    ------
    ValueError
        The file is missing, unreadable, malformed, non-numeric, holds NaN or infinity,
        fewer than 5 stations, or stations out of order; the message names the file.
    """
    p = Path(path)
    where = str(p)
    if not p.exists():
        raise ValueError(f"{where}: no such file")
    if p.is_dir():
        raise ValueError(f"{where}: is a folder, not a shape file")
    suffix = p.suffix.lower()
    if suffix in CSV_SUFFIXES:
        points, s = _read_csv(p)
    elif suffix in NPZ_SUFFIXES:
        points, s = _read_npz(p)
    elif suffix in VTK_SUFFIXES:
        points, s = _read_vtk(p)
    else:
        known = ", ".join(CSV_SUFFIXES + NPZ_SUFFIXES + VTK_SUFFIXES)
        raise ValueError(f"{where}: unknown shape format {suffix or '(no suffix)'!r}; use one "
                         f"of {known}")
    points, s = check_shape(points, s, where)
    log.info("%s: %d stations%s", where, points.shape[0], ", with s" if s is not None else "")
    return points, s


def _read_csv(path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    where = str(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError:
        raise ValueError(f"{where}: not a text (UTF-8) CSV file") from None
    except OSError as exc:
        raise ValueError(f"{where}: cannot read it ({exc.strerror or exc})") from None
    rows: list[tuple[int, list[str]]] = []
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        fields = next(csv.reader([line])) if "," in line else line.split()
        rows.append((number, [f.strip() for f in fields]))
    if not rows:
        raise ValueError(f"{where}: empty (no data rows; expected columns x,y,z or s,x,y,z)")
    first_line, first = rows[0]
    if any(not _is_number(f) for f in first):
        columns = _csv_header(first, where, first_line)
        rows = rows[1:]
        if not rows:
            raise ValueError(f"{where}: has a header ({','.join(first)}) but no data rows")
    elif len(first) == 3:
        columns = ["x", "y", "z"]
    elif len(first) == 4:
        raise ValueError(f"{where}: 4 columns but no header: add a header line naming them, "
                         "e.g. s,x,y,z (a 4th column is taken as the arc length s only when "
                         "the header says so)")
    else:
        raise ValueError(f"{where}: line {first_line} has {len(first)} column(s); expected 3 "
                         "(x,y,z) without a header, or a header naming x,y,z and optionally s")
    data = np.empty((len(rows), len(columns)))
    for i, (number, fields) in enumerate(rows):
        if len(fields) != len(columns):
            raise ValueError(f"{where}: line {number} has {len(fields)} column(s), expected "
                             f"{len(columns)} ({','.join(columns)})")
        for j, f in enumerate(fields):
            try:
                data[i, j] = float(f)
            except ValueError:
                raise ValueError(f"{where}: line {number}, column {columns[j]!r}: not a number "
                                 f"({f!r})") from None
        if not np.all(np.isfinite(data[i])):
            j = int(np.flatnonzero(~np.isfinite(data[i]))[0])
            raise ValueError(f"{where}: line {number}, column {columns[j]!r}: NaN or infinity "
                             f"({fields[j]!r}); every value must be finite")
    index = {name: j for j, name in enumerate(columns)}
    points = data[:, [index["x"], index["y"], index["z"]]]
    s = data[:, index["s"]] if "s" in index else None
    return points, s


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _csv_header(fields: list[str], where: str, line: int) -> list[str]:
    names = [f.lower() for f in fields]
    valid = {"s", "x", "y", "z"}
    unknown = [f for f, n in zip(fields, names, strict=True) if n not in valid]
    if unknown:
        raise ValueError(f"{where}: line {line}: unknown column(s) {unknown} in the header "
                         f"{','.join(fields)!r} (or non-numeric values in the first row); valid "
                         "columns are s, x, y, z: x,y,z or s,x,y,z")
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"{where}: line {line}: column(s) {dup} named twice in the header")
    missing = [n for n in ("x", "y", "z") if n not in names]
    if missing:
        raise ValueError(f"{where}: line {line}: the header lacks column(s) {missing}; it must "
                         "name x, y and z (and optionally s)")
    return names


def _read_npz(path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    where = str(path)
    try:
        with open(path, "rb") as fh, np.load(fh, allow_pickle=False) as npz:  # fh closed
            arrays = {k: npz[k] for k in npz.files}
    except ValueError as exc:
        # numpy's messages for pickled content suggest loading it unsafely: never pass that on
        why = ("numpy reads it as pickled Python objects, which rodlaw never loads"
               if "pickle" in str(exc).lower() else "not numpy's .npz format")
        raise ValueError(f"{where}: not a readable .npz file ({why}); save the centerline "
                         "with numpy.savez as an array named points, of shape (n, 3) and "
                         "dtype float") from None
    except (OSError, EOFError, zipfile.BadZipFile) as exc:
        raise ValueError(f"{where}: not a readable .npz file ({exc})") from None
    found = ", ".join(sorted(arrays)) or "none"
    has_points = "points" in arrays
    has_xyz = all(k in arrays for k in ("x", "y", "z"))
    if has_points and has_xyz:
        raise ValueError(f"{where}: holds both 'points' and 'x', 'y', 'z'; keep one of them")
    if has_points:
        points = _numeric(arrays["points"], where, "points")
        if points.ndim != 2 or points.shape[1] != 3:
            raise ValueError(f"{where}: array 'points' must have shape (n, 3), got "
                             f"{points.shape}")
    elif has_xyz:
        cols = [_numeric(arrays[k], where, k) for k in ("x", "y", "z")]
        if any(c.ndim != 1 for c in cols) or len({c.shape for c in cols}) != 1:
            raise ValueError(f"{where}: arrays 'x', 'y', 'z' must be 1-D of one length, got "
                             f"shapes {[c.shape for c in cols]}")
        points = np.column_stack(cols)
    else:
        raise ValueError(f"{where}: no centerline: expected an array 'points' of shape (n, 3) "
                         f"or arrays 'x', 'y', 'z' (and optionally 's'); found: {found}")
    s = None
    if "s" in arrays:
        s = _numeric(arrays["s"], where, "s")
        if s.shape != (points.shape[0],):
            raise ValueError(f"{where}: array 's' must have shape ({points.shape[0]},) like "
                             f"the points, got {s.shape}")
    return points, s


def _numeric(arr: np.ndarray, where: str, name: str) -> np.ndarray:
    if arr.dtype.kind not in "biuf":
        raise ValueError(f"{where}: array {name!r} is not numeric (dtype {arr.dtype})")
    return np.asarray(arr, dtype=float)


def _read_vtk(path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    where = str(path)
    mesh = None
    if path.suffix.lower() in (".vtu", ".vtk"):
        mesh = _read_meshio(path)
    if mesh is None:
        mesh = _read_pyvista(path)
    points, chains, s = mesh
    points = np.asarray(points, dtype=float)
    if points.ndim != 2 or points.shape[0] == 0:
        raise ValueError(f"{where}: empty (no points)")
    if points.shape[1] != 3:
        raise ValueError(f"{where}: points must have 3 coordinates, got shape {points.shape}")
    if s is not None:
        s = np.asarray(s, dtype=float)
        if s.shape not in ((points.shape[0],), (points.shape[0], 1)):
            raise ValueError(f"{where}: point data 's' must have one value per point, got "
                             f"shape {s.shape}")
        s = s.reshape(-1)
    order = _chain_order(points.shape[0], chains, s, where)
    return points[order], None if s is None else s[order]


def _read_meshio(path: Path) -> tuple[np.ndarray, list[np.ndarray], np.ndarray | None] | None:
    """Points, line chains and s through meshio; None if meshio cannot read the file."""
    import meshio

    reader = meshio.vtu.read if path.suffix.lower() == ".vtu" else meshio.vtk.read
    try:  # the format's reader itself: meshio.read prints to stdout and exits on failure
        mesh = reader(str(path))
    except Exception as exc:  # any failure: let VTK's readers try
        log.debug("meshio cannot read %s (%s); trying VTK's readers", path, exc)
        return None
    chains: list[np.ndarray] = []
    for block in mesh.cells:
        if block.type == "line":
            chains.extend(np.asarray(block.data, dtype=np.int64))
        elif block.type != "vertex":
            raise ValueError(f"{path}: holds {block.type!r} cells; a centerline is a polyline "
                             "(line cells) or bare points")
    s = mesh.point_data.get("s")
    return np.asarray(mesh.points, dtype=float), chains, s


def _read_pyvista(path: Path) -> tuple[np.ndarray, list[np.ndarray], np.ndarray | None]:
    pv = _pyvista()
    where = str(path)
    mesh = read_vtk(path)  # quiet; a ValueError naming the file if VTK cannot read it
    if mesh is None or not hasattr(mesh, "points") or mesh.n_points == 0:
        raise ValueError(f"{where}: empty (no points)")
    chains: list[np.ndarray] = []
    if isinstance(mesh, pv.PolyData):
        if mesh.n_cells - mesh.n_lines - mesh.n_verts:
            raise ValueError(f"{where}: holds polygons; a centerline is a polyline")
        chains = _flat_cells(np.asarray(mesh.lines), where)
    elif isinstance(mesh, pv.UnstructuredGrid):
        flat = _flat_cells(np.asarray(mesh.cells), where)
        types = np.asarray(mesh.celltypes)
        bad = sorted({int(t) for t in types} - {_VTK_LINE, _VTK_POLY_LINE, _VTK_VERTEX,
                                                  _VTK_POLY_VERTEX})
        if bad:
            raise ValueError(f"{where}: holds cells of VTK type(s) {bad}; a centerline is a "
                             "polyline (line or polyline cells) or bare points")
        chains = [c for c, t in zip(flat, types, strict=True)
                  if t in (_VTK_LINE, _VTK_POLY_LINE)]
    else:
        raise ValueError(f"{where}: a {type(mesh).__name__}, not a polyline")
    s = mesh.point_data["s"] if "s" in mesh.point_data else None
    return np.asarray(mesh.points, dtype=float), chains, None if s is None else np.asarray(s)


def _flat_cells(flat: np.ndarray, where: str) -> list[np.ndarray]:
    """Split VTK's flat ``[n, i0, ..., i_{n-1}, n, ...]`` cell array (sequential by nature)."""
    out, i = [], 0
    while i < flat.size:
        n = int(flat[i])
        if n < 1 or i + 1 + n > flat.size:
            raise ValueError(f"{where}: corrupt cell connectivity")
        out.append(flat[i + 1:i + 1 + n].astype(np.int64))
        i += 1 + n
    return out


def _chain_order(n: int, chains: Sequence[np.ndarray], s: np.ndarray | None,
                 where: str) -> np.ndarray:
    """Point indices along the polyline, clamp first (see the module notes)."""
    if not chains:
        return np.arange(n)
    edges = np.concatenate([np.column_stack([c[:-1], c[1:]]) for c in chains if c.size > 1]
                           ) if any(c.size > 1 for c in chains) else np.empty((0, 2), np.int64)
    if edges.size == 0:
        return np.arange(n)
    if edges.min() < 0 or edges.max() >= n:
        raise ValueError(f"{where}: cell connectivity refers to points outside 0..{n - 1}")
    edges = np.unique(np.sort(edges, axis=1), axis=0)
    edges = edges[edges[:, 0] != edges[:, 1]]
    used = np.unique(edges)
    if used.size != n:
        raise ValueError(f"{where}: {n - used.size} of {n} points are not on the polyline; a "
                         "centerline file holds one polyline through every point")
    degree = np.bincount(edges.ravel(), minlength=n)
    ends = np.flatnonzero(degree == 1)
    if np.any(degree > 2) or ends.size != 2 or edges.shape[0] != n - 1:
        raise ValueError(f"{where}: the line cells do not form one unbranched polyline "
                         f"({edges.shape[0]} segments, {ends.size} ends, largest point degree "
                         f"{int(degree.max())}); a centerline file holds a single open chain")
    start = int(ends[0])
    if s is not None and s[ends[1]] < s[ends[0]]:
        start = int(ends[1])
    neighbours: list[list[int]] = [[] for _ in range(n)]
    for a, b in edges.tolist():
        neighbours[a].append(b)
        neighbours[b].append(a)
    order = [start]  # walking the chain is sequential by nature
    prev = -1
    while len(order) < n:
        nxt = [v for v in neighbours[order[-1]] if v != prev]
        prev = order[-1]
        order.append(nxt[0])
    return np.asarray(order)


# ============================================================================ checks
def check_shape(points: Any, s: Any = None,
                where: str = "points") -> tuple[np.ndarray, np.ndarray | None]:
    """Check a centerline's stations (and arc length) as :func:`read_shape` checks a file's.

    Parameters
    ----------
    points : array_like of shape (n, 3)
        Stations, the clamp first; n >= :data:`MIN_STATIONS`, finite, distinct, at most
        :data:`MAX_MAGNITUDE` in magnitude, in order (no turn back by more than 90 degrees
        between consecutive chords).
    s : array_like of shape (n,), optional
        Arc length, strictly increasing, no chord longer than 1.1 times its step.
    where : str
        What the stations are (a file name): every message starts with it.

    Returns
    -------
    points : ndarray of shape (n, 3)
    s : ndarray of shape (n,) or None
        Shifted to start at 0.

    Raises
    ------
    ValueError
        The first problem found, naming ``where``, the station and what to change.
    """
    try:
        p = np.asarray(points, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{where}: points must be numbers of shape (n, 3)") from None
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"{where}: points must have shape (n, 3), got {p.shape}")
    n = p.shape[0]
    if n < MIN_STATIONS:
        raise ValueError(f"{where}: {n} station(s); at least {MIN_STATIONS} are needed (clamp "
                         "first, one per row)")
    bad = ~np.all(np.isfinite(p), axis=1)
    if bad.any():
        raise ValueError(f"{where}: NaN or infinity at station {int(np.flatnonzero(bad)[0])} "
                         "(0 = the clamp); every coordinate must be finite")
    _check_scale(p, where)
    chord = np.linalg.norm(np.diff(p, axis=0), axis=1)
    if np.any(chord == 0):
        j = int(np.flatnonzero(chord == 0)[0])
        raise ValueError(f"{where}: stations {j} and {j + 1} coincide; stations must be "
                         "distinct and in order along the rod")
    s_arr = None
    if s is not None:
        try:
            s_arr = np.asarray(s, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise ValueError(f"{where}: s must be numbers, one per station") from None
        if s_arr.shape != (n,):
            raise ValueError(f"{where}: s must have one value per station ({n}), got "
                             f"{s_arr.size}")
        if not np.all(np.isfinite(s_arr)):
            j = int(np.flatnonzero(~np.isfinite(s_arr))[0])
            raise ValueError(f"{where}: s is NaN or infinite at station {j}")
        if np.max(np.abs(s_arr)) > MAX_MAGNITUDE:
            raise ValueError(f"{where}: s reaches {np.max(np.abs(s_arr)):.3g}, beyond "
                             f"{MAX_MAGNITUDE:.0e}: rescale the shape (other length units)")
        step = np.diff(s_arr)
        if np.any(step <= 0):
            j = int(np.flatnonzero(step <= 0)[0])
            hint = (" (the file lists the tip first? the first station must be the clamp)"
                    if np.all(step < 0) else "")
            raise ValueError(f"{where}: stations out of order: s must increase strictly along "
                             f"the rod, but s[{j}] = {s_arr[j]:g} >= s[{j + 1}] = "
                             f"{s_arr[j + 1]:g}{hint}")
        s_arr = s_arr - s_arr[0]
        long = chord > _CHORD_SLACK * step
        if long.any():
            j = int(np.flatnonzero(long)[0])
            raise ValueError(f"{where}: s does not match the points: the chord between "
                             f"stations {j} and {j + 1} ({chord[j]:.6g}) is longer than their "
                             f"arc-length step ({step[j]:.6g}); stations out of order, or s in "
                             "other units than the points?")
    d = np.diff(p, axis=0)
    turn = np.einsum("ij,ij->i", d[:-1], d[1:])
    if np.any(turn < 0):
        j = int(np.flatnonzero(turn < 0)[0])
        raise ValueError(f"{where}: stations out of order: the rod turns back by more than 90 "
                         f"degrees at station {j + 1} (between chords {j}-{j + 1} and "
                         f"{j + 1}-{j + 2}); list the stations in order from the clamp, "
                         "finely enough to resolve the bending")
    return p, s_arr


def _check_scale(p: np.ndarray, where: str) -> None:
    """Coordinates whose squares would overflow, or a shape too small to resolve."""
    big = float(np.max(np.abs(p)))
    extent = float(np.max(np.abs(p - p[0])))
    if big > MAX_MAGNITUDE or (0 < extent < 1 / MAX_MAGNITUDE):
        what = (f"coordinates up to {big:.3g} in magnitude" if big > MAX_MAGNITUDE else
                f"a shape only {extent:.3g} across")
        raise ValueError(f"{where}: {what}: outside the range the inverse computes with "
                         f"(|coordinate| <= {MAX_MAGNITUDE:.0e}, extent >= "
                         f"{1 / MAX_MAGNITUDE:.0e}, so that squares of lengths stay finite); "
                         "rescale the shape (other length units) and the loads with it")


# ============================================================================ VTK files
def _pyvista() -> Any:
    """pyvista, imported the way the renders import it (:mod:`rodlaw.viz.render`)."""
    from .render import offscreen_pyvista

    return offscreen_pyvista()


@contextmanager
def _quiet_vtk() -> Iterator[list[str]]:
    """Silence VTK while reading (its logger, output window and pyvista's warnings).

    Yields the list that receives the VTK error messages seen meanwhile (one line each,
    filled when the block ends).
    """
    pv = _pyvista()
    errors: list[str] = []
    try:
        from vtkmodules.vtkCommonCore import vtkLogger as logger
    except ImportError:  # pragma: no cover - VTK without its logger
        logger = None
    cutoff = logger.GetCurrentVerbosityCutoff() if logger is not None else None
    if logger is not None:
        logger.SetStderrVerbosity(logger.VERBOSITY_OFF)
    previous = logging.root.manager.disable
    logging.disable(logging.CRITICAL)  # pyvista forwards VTK errors to the root logger
    catcher = pv.VtkErrorCatcher(send_to_logging=False)
    try:
        with warnings.catch_warnings(), catcher:
            warnings.simplefilter("ignore")
            yield errors
    finally:
        logging.disable(previous)
        if logger is not None and cutoff is not None:
            logger.SetStderrVerbosity(cutoff)
        for event in getattr(catcher, "error_events", []):
            lines = str(event).strip().splitlines()
            if lines:
                errors.append(re.sub(r"^\w+ \(0x[0-9a-fA-F]+\): ", "", lines[-1]))


def read_vtk(path: str | os.PathLike[str]) -> Any:
    """Read a VTK file (``.vtu``, ``.vtk``, ``.vtp``) with pyvista, keeping VTK quiet.

    VTK's own messages about a bad file (its logger, its output window, pyvista's warnings)
    are silenced while reading; a file VTK cannot read becomes one clear error instead.

    Parameters
    ----------
    path : path-like
        The file.

    Returns
    -------
    pyvista.DataSet
        What VTK read (possibly with no points, for a valid but empty file).

    Raises
    ------
    FileNotFoundError
        No such file.
    ValueError
        Not a VTK file, or a corrupt or truncated one: the message starts with the path and
        quotes VTK's first error.
    """
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{str(p)!r} does not exist")
    with _quiet_vtk() as errors:
        try:
            data = _pyvista().read(p)
        except Exception as exc:  # VTK readers raise assorted types on corrupt files
            data, raised = None, " ".join(str(exc).split())
        else:
            raised = ""
    if data is None or errors or raised:
        why = raised or (errors[0] if errors else "no data")
        if data is not None and getattr(data, "n_points", 0) > 0 and not raised:
            log.warning("VTK reported errors while reading %s (%s); using what it read", p, why)
            return data
        raise ValueError(f"{p}: not a readable VTK file: corrupt, truncated or another format "
                         f"(VTK: {why}); write it again, e.g. with rodlaw.viz.write_vtk")
    return data


# ============================================================================ centerline error
def stations_of(lattice_stations: Any) -> tuple[np.ndarray | None, np.ndarray]:
    """A centerline's stations: (s or None, points (n, 3)).

    From an Equilibrium (its ``centerline()``), an (s, points) pair or bare points; points of
    shape (n, 2) get z = 0. A ``ValueError`` names ``lattice_stations`` and the problem.
    """
    if callable(getattr(lattice_stations, "centerline", None)):
        s, pts = lattice_stations.centerline()
    elif (isinstance(lattice_stations, Sequence) and len(lattice_stations) == 2
          and np.ndim(lattice_stations[0]) == 1 and np.ndim(lattice_stations[1]) == 2):
        s, pts = lattice_stations
    else:
        s, pts = None, lattice_stations
    try:
        p = np.asarray(pts, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError("lattice_stations must be an Equilibrium, an (s, points) pair or "
                         f"points of shape (n, 3): {exc}") from exc
    if p.ndim != 2 or p.shape[1] not in (2, 3):
        raise ValueError(f"lattice_stations: points must have shape (n, 3) (or (n, 2)), got "
                         f"{p.shape}")
    if p.shape[0] < 2:
        raise ValueError(f"lattice_stations: need at least 2 stations, got {p.shape[0]}")
    if p.shape[1] == 2:
        p = np.column_stack([p, np.zeros(len(p))])
    if not np.all(np.isfinite(p)):
        raise ValueError("lattice_stations: points must be finite")
    if s is None:
        return None, p
    sv = np.asarray(s, dtype=float)
    if sv.shape != (p.shape[0],):
        raise ValueError(f"lattice_stations: s has shape {sv.shape}, the points {p.shape}")
    if not (np.all(np.isfinite(sv)) and np.all(np.diff(sv) > 0) and sv[-1] > 0):
        raise ValueError("lattice_stations: s must be finite, strictly increasing and end > 0")
    return sv, p


def curve_of(obj: Any, where: str) -> tuple[np.ndarray, np.ndarray]:
    """(s (m,), positions (m, 3)) of a rod solution or an (s, positions) pair.

    ``where`` names the argument in the ``ValueError`` on malformed or non-finite input.
    """
    if hasattr(obj, "s") and hasattr(obj, "positions"):
        s, pos = obj.s, obj.positions
    elif isinstance(obj, Sequence) and len(obj) == 2:
        s, pos = obj
    else:
        raise ValueError(f"{where} must be a RodSolution (s, positions) or an (s, positions) "
                         f"pair, got {type(obj).__name__}")
    sv, p = np.asarray(s, dtype=float), np.asarray(pos, dtype=float)
    if sv.ndim != 1 or p.ndim != 2 or p.shape != (sv.size, 3):
        raise ValueError(f"{where}: s must have shape (m,) and positions (m, 3), got "
                         f"{sv.shape} and {p.shape}")
    if sv.size < 2 or not np.all(np.diff(sv) > 0):
        raise ValueError(f"{where}: s must hold at least 2 strictly increasing stations")
    if not (np.all(np.isfinite(sv)) and np.all(np.isfinite(p))):
        raise ValueError(f"{where}: s and positions must be finite")
    return sv, p


def curve_at(s_rod: np.ndarray, pos: np.ndarray, s: np.ndarray, where: str) -> np.ndarray:
    """The rod's centerline (stations ``s_rod``, ``pos``) at arc lengths s: a cubic spline.

    At the rod's own stations (a rod solved at the lattice's, ``stations=s``) its positions
    are returned as they are, without round-off from the spline.
    """
    if s.shape == s_rod.shape and np.array_equal(s, s_rod):
        return pos
    from scipy.interpolate import CubicSpline

    tol = 1e-9 * max(float(s_rod[-1] - s_rod[0]), 1.0)
    if s[0] < s_rod[0] - tol or s[-1] > s_rod[-1] + tol:
        raise ValueError(f"{where} covers s in [{s_rod[0]:.6g}, {s_rod[-1]:.6g}], the lattice "
                         f"stations [{s[0]:.6g}, {s[-1]:.6g}]: solve the rod over the whole "
                         "length")
    sc = np.clip(s, s_rod[0], s_rod[-1])
    if s_rod.size == 2:
        return pos[0] + (sc - s_rod[0])[:, None] / (s_rod[1] - s_rod[0]) * (pos[1] - pos[0])
    return CubicSpline(s_rod, pos, axis=0)(sc)


def centerline_error(lattice_stations: Any, rod_solution: Any, *,
                     length: float | None = None, name: str = "rod_solution"
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Centerline error along s, ``e_i = |c_i - r(s_i)| / L`` (DESIGN.md).

    Station i of the lattice centerline, ``c_i`` at material coordinate ``s_i``, is compared
    with the rod's centerline at the same s: the rod's own position where it was solved at
    exactly these stations (``solve_forward(..., stations=s)``), else a cubic spline through
    its stations (exact at them). RMS and max are taken over all stations. The study's
    validation errors are this function, with ``length`` the lattice's length.

    Parameters
    ----------
    lattice_stations : Equilibrium, (s, points) pair, or points of shape (n, 3)
        Without s, the stations are taken as equally spaced over the rod's length.
    rod_solution : RodSolution or (s, positions) pair
        It must cover the stations' range of s.
    length : float, optional
        L (length units, finite and > 0); default the last station's ``s[-1]`` (the
        lattice's length for a centerline from the clamp to the tip).
    name : str
        What messages call ``rod_solution`` (e.g. ``"rod_solutions['fit']"``).

    Returns
    -------
    s : ndarray of shape (n,)
        Arc length of the stations (length units).
    error : ndarray of shape (n,)
        Distance over L (dimensionless).

    Raises
    ------
    ValueError
        Malformed or non-finite stations or rod solution, a rod that does not cover the
        stations, or a ``length`` that is not finite and positive.

    Examples
    --------
    Two parallel straight lines 0.3 apart, over a length of 30:

    >>> import numpy as np
    >>> s = np.linspace(0.0, 30.0, 7)
    >>> rod = (s, np.column_stack([s, np.zeros(7), np.zeros(7)]))
    >>> lattice = (s, np.column_stack([s, np.full(7, 0.3), np.zeros(7)]))
    >>> print(np.round(centerline_error(lattice, rod)[1], 12))
    [0.01 0.01 0.01 0.01 0.01 0.01 0.01]
    """
    s, pts = stations_of(lattice_stations)
    s_rod, pos = curve_of(rod_solution, name)
    if s is None:
        s = np.linspace(s_rod[0], s_rod[-1], pts.shape[0])
    if length is None:
        scale = float(s[-1])
    else:
        try:
            scale = float(length)
        except (TypeError, ValueError):
            raise ValueError(f"length must be a number > 0 (the rod's length L), got "
                             f"{length!r}") from None
        if not (np.isfinite(scale) and scale > 0):
            raise ValueError(f"length must be finite and > 0 (the rod's length L), got {length!r}")
    r = curve_at(s_rod, pos, s, name)
    return s, np.linalg.norm(pts - r, axis=1) / scale
