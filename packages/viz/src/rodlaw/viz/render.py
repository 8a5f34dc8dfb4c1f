"""Off-screen renders of lattice results (pyvista): PNG stills and load-path GIFs.

A render shows the deformed lattice as one line per spring, coloured by a spring or node
field (strain by default, one colour for data without it) with a scalar bar, the undeformed
lattice as a faint ghost, rod centerlines overlaid (the prediction) and the tip loads as
arrows. Camera presets: ``"side"`` looks at the bending plane (along -z at the x-y plane for
a tip force along +y; along +y at the x-z plane for a force along z) and ``"iso"`` looks
down a diagonal of the same frame.

Model no more than a scene needs: a lattice with more springs than ``max_springs`` is drawn by
the springs that lie in its outer faces (``mode="surface"``), then by the outer-face edges
without the face diagonals (``"surface-edges"``), then by an evenly spaced subset
(``"decimated"``); the returned info and the log say which.

Rendering is headless: on Linux without a display ``VTK_DEFAULT_OPENGL_WINDOW`` defaults to
``vtkEGLRenderWindow`` (Mesa EGL, no X server) and pyvista runs off screen
(``pyvista.OFF_SCREEN``). pyvista is imported on the first render only.
GIF frames are assembled with Pillow (a dependency of matplotlib), so imageio is not needed.
"""

from __future__ import annotations

import logging
import os
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from rodlaw.core import atomic_file

from .shapes import VTK_SUFFIXES, read_vtk

if TYPE_CHECKING:  # pragma: no cover
    from rodlaw.lattice import Equilibrium

__all__ = ["FIELDS", "MODES", "VIEWS", "offscreen_pyvista", "read_vtk", "render_gif", "render_png"]

log = logging.getLogger(__name__)

#: Camera presets.
VIEWS: tuple[str, ...] = ("side", "iso")
#: What a render draws of the springs, from the most to the least complete.
MODES: tuple[str, ...] = ("all", "surface", "surface-edges", "decimated")
#: Colour fields of a lattice Equilibrium (a .vtu offers its own cell and point data).
FIELDS: tuple[str, ...] = ("strain", "tension", "family", "cell", "stiffness", "displacement")

_ALIASES = {"cell": "cell_index", "cell_index": "cell"}
_SYMMETRIC = ("strain", "tension")
_TITLES = {"strain": "spring strain l/l0 - 1", "tension": "spring tension",
           "family": "spring family", "cell": "cell", "cell_index": "cell",
           "stiffness": "spring stiffness", "displacement": "|displacement|"}
_FAMILY_NAMES = ("axial", "transverse", "diagonal")
_DIAGONAL = 2
#: diverging colours of strain and tension: saturated ends, a dark centre so that springs
#: near zero strain stay visible on the white background
_DIVERGING = ("#2166ac", "#3b3b3b", "#c0172b")
_ROD_COLORS = ("#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2")
_ARROW_COLOR = "#e6007e"


# ---------------------------------------------------------------------- the scene
@dataclass
class _Arrow:
    origin: np.ndarray  # (3,)
    vector: np.ndarray  # (3,) direction (any length)
    kind: str  # "force" or "moment"


@dataclass
class _Scene:
    """What can be drawn of one result: springs as index pairs into ``points``."""

    points: np.ndarray  # (n_nodes, 3) deformed positions
    springs: np.ndarray  # (n_springs, 2) node ids
    reference: np.ndarray | None  # (n_nodes, 3) undeformed positions
    cell_fields: dict[str, Callable[[], np.ndarray]] = field(default_factory=dict)
    point_fields: dict[str, Callable[[], np.ndarray]] = field(default_factory=dict)
    family: np.ndarray | None = None  # (n_springs,) index into _FAMILY_NAMES
    arrows: list[_Arrow] = field(default_factory=list)
    source: str = "result"
    titles: dict[str, str] = field(default_factory=dict)  # scalar-bar titles by field
    line_scale: float = 1.0  # a lone polyline (a rod) is drawn thicker than a lattice

    @property
    def n_springs(self) -> int:
        return int(self.springs.shape[0])

    def field_names(self) -> list[str]:
        return sorted(set(self.cell_fields) | set(self.point_fields))


def offscreen_pyvista() -> Any:
    """Import pyvista for off-screen rendering, and return the module.

    On Linux without a display, VTK is pointed at its EGL window (Mesa's EGL: no X server,
    and no failed try on X first) unless the user chose a window class already.
    """
    headless = not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    if sys.platform.startswith("linux") and headless:
        os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    import pyvista as pv

    pv.OFF_SCREEN = True
    return pv


_pyvista = offscreen_pyvista  # the name of earlier releases


def _scene_from_equilibrium(eq: Equilibrium, positions: np.ndarray | None = None) -> _Scene:
    """The scene of an equilibrium, or of another state (``positions``) of its lattice."""
    lat = eq.lattice
    state = eq if positions is None else replace(eq, positions=positions)
    pts = np.asarray(state.positions, dtype=float)
    if pts.shape != lat.nodes.shape:
        raise ValueError(f"result positions must have shape {lat.nodes.shape}, got {pts.shape}")
    cell_fields: dict[str, Callable[[], np.ndarray]] = {
        "strain": lambda: state.strains,
        "tension": lambda: state.tensions,
        "stiffness": lambda: np.asarray(lat.stiffness, dtype=float),
    }
    if np.any(lat.family >= 0):
        cell_fields["family"] = lambda: np.asarray(lat.family, dtype=float)
    if np.any(lat.cell >= 0):
        cell_fields["cell"] = lambda: np.asarray(lat.cell, dtype=float)
    point_fields = {"displacement": lambda: np.linalg.norm(pts - lat.nodes, axis=1)}
    return _Scene(points=pts, springs=np.asarray(lat.springs), reference=np.asarray(lat.nodes),
                  cell_fields=cell_fields, point_fields=point_fields,
                  family=np.asarray(lat.family) if np.any(lat.family >= 0) else None,
                  arrows=_load_arrows(eq, pts), source="Equilibrium")


def _load_arrows(eq: Equilibrium, pts: np.ndarray) -> list[_Arrow]:
    """Arrows of the applied loads in the state ``pts`` (directions only).

    A tip load gives a force and a moment arrow at the tip centroid (a follower load in its
    rotated directions); a nodal load one arrow of its resultant at the loaded nodes' mean.
    """
    from rodlaw.lattice import NodalLoad, TipLoad, best_fit_rotation

    lat = eq.lattice
    arrows: list[_Arrow] = []
    for load in eq.loads:
        if isinstance(load, TipLoad):
            if lat.layers is None:
                log.info("tip-load arrows need a cantilever lattice; not drawn")
                continue
            tip = lat.tip_nodes
            origin = pts[tip].mean(axis=0)
            rot = (best_fit_rotation(pts[tip], lat.nodes[tip])[0] if load.follower
                   else np.eye(3))
            for vec, kind in ((load.force, "force"), (load.moment, "moment")):
                if np.any(vec != 0):
                    arrows.append(_Arrow(origin, rot @ vec, kind))
        elif isinstance(load, NodalLoad):
            total = load.forces.sum(axis=0)
            if np.any(total != 0):
                arrows.append(_Arrow(pts[load.nodes].mean(axis=0), total, "force"))
    return arrows


def _line_pairs(ds: Any, pv: Any) -> tuple[np.ndarray, bool]:
    """``(pairs, per_cell)``: node pairs of a 1-D dataset; per_cell when pair k is cell k."""
    if ds.n_cells == 0:
        raise ValueError("result is empty: it has no springs (line cells) to draw")
    if isinstance(ds, pv.UnstructuredGrid):
        types = np.asarray(ds.celltypes)
        if np.all(types == pv.CellType.LINE):
            return np.asarray(ds.cell_connectivity, dtype=np.int64).reshape(-1, 2), True
    elif isinstance(ds, pv.PolyData) and ds.n_lines == ds.n_cells:
        raw = np.asarray(ds.lines, dtype=np.int64)
        if raw.size == 3 * ds.n_lines and np.all(raw[::3] == 2):
            return raw.reshape(-1, 3)[:, 1:], True
    one_d = {int(pv.CellType.LINE), int(pv.CellType.POLY_LINE)}
    if not set(np.unique(np.asarray(ds.celltypes)).tolist()) <= one_d:
        raise ValueError("result must be a lattice of line cells (one per spring) or a "
                         "polyline; this dataset has surface or volume cells")
    edges = ds.extract_all_edges(use_all_points=True)
    raw = np.asarray(edges.lines, dtype=np.int64)
    return raw.reshape(-1, 3)[:, 1:], False


def _scene_from_dataset(ds: Any, source: str) -> _Scene:
    pv = offscreen_pyvista()
    if ds.n_points == 0:
        raise ValueError(f"result is empty: {source} has no points")
    pairs, per_cell = _line_pairs(ds, pv)
    pts = np.asarray(ds.points, dtype=float)
    ref = ds.point_data.get("reference_position")
    disp = ds.point_data.get("displacement")
    if ref is not None:
        reference = np.asarray(ref, dtype=float).reshape(pts.shape)
    elif disp is not None and np.shape(disp) == pts.shape:
        reference = pts - np.asarray(disp, dtype=float)
    else:
        reference = None

    titles: dict[str, str] = {}

    def getter(name: str, arr: Any) -> Callable[[], np.ndarray]:
        values = np.asarray(arr, dtype=float)
        if values.ndim == 2:
            titles[name] = f"|{name}|"
            return lambda: np.linalg.norm(values, axis=1)
        return lambda: values

    cell_fields = ({name: getter(name, ds.cell_data[name]) for name in ds.cell_data.keys()}
                   if per_cell else {})
    for alias, name in (("cell", "cell_index"),):
        if name in cell_fields:
            cell_fields[alias] = cell_fields[name]
    point_fields = {name: getter(name, ds.point_data[name]) for name in ds.point_data.keys()
                    if name != "reference_position"}
    family = (np.asarray(ds.cell_data["family"], dtype=np.int64)
              if per_cell and "family" in ds.cell_data else None)
    return _Scene(points=pts, springs=pairs, reference=reference, cell_fields=cell_fields,
                  point_fields=point_fields, family=family, source=source, titles=titles,
                  line_scale=1.0 if reference is not None else 3.0)


def _scene(result: Any) -> _Scene:
    """Turn any accepted result (object or file) into a scene."""
    from rodlaw.lattice import Equilibrium

    if isinstance(result, Equilibrium):
        return _scene_from_equilibrium(result)
    if isinstance(result, str | os.PathLike):
        data = _read(Path(result))
        where = f"file {os.fspath(result)!r}"
        if isinstance(data, Equilibrium):
            return replace(_scene_from_equilibrium(data), source=f"the Equilibrium in {where}")
        return _scene_from_dataset(data, where)
    if type(result).__module__.split(".")[0] == "meshio":
        return _scene_from_dataset(offscreen_pyvista().from_meshio(result), "meshio mesh")
    if type(result).__module__.split(".")[0] == "pyvista":
        return _scene_from_dataset(result, type(result).__name__)
    raise TypeError("result must be a lattice Equilibrium, a .npz/.vtu path, a meshio Mesh or a "
                    f"pyvista dataset, got {type(result).__name__}")


def _read(path: Path) -> Any:
    from rodlaw.lattice import Equilibrium

    if not path.is_file():
        raise FileNotFoundError(f"result file {str(path)!r} does not exist")
    suffix = path.suffix.lower()
    if suffix == ".npz":
        try:
            return Equilibrium.load(path)
        except OSError as exc:
            raise ValueError(f"cannot read {str(path)!r} ({exc.strerror or exc})") from None
    if suffix in VTK_SUFFIXES:
        return read_vtk(path)
    raise ValueError(f"result file must be .npz (a saved Equilibrium) or .vtu, got {str(path)!r}")


# ---------------------------------------------------------------------- what to draw
def _surface_mask(scene: _Scene) -> np.ndarray | None:
    """Springs lying in a face of the reference bounding box (a box lattice's outer surface)."""
    ref = scene.reference
    if ref is None:
        return None
    lo, hi = ref.min(axis=0), ref.max(axis=0)
    tol = 1e-6 * max(float(np.max(hi - lo)), 1e-300)
    faces = np.concatenate([np.abs(ref - lo) <= tol, np.abs(ref - hi) <= tol], axis=1)  # (n, 6)
    a, b = scene.springs[:, 0], scene.springs[:, 1]
    return np.any(faces[a] & faces[b], axis=1)


def _select(scene: _Scene, max_springs: int) -> tuple[np.ndarray, str, str]:
    """``(spring ids, mode, note)``: the springs a render draws."""
    m = scene.n_springs
    if m <= max_springs:
        return np.arange(m), "all", ""
    candidates = np.arange(m)
    mode = "decimated"
    surface = _surface_mask(scene)
    if surface is not None:
        candidates = np.flatnonzero(surface)
        mode = "surface"
        if candidates.size > max_springs and scene.family is not None:
            candidates = candidates[scene.family[candidates] != _DIAGONAL]
            mode = "surface-edges"
    if candidates.size > max_springs or candidates.size == 0:
        pool = candidates if candidates.size else np.arange(m)
        candidates = pool[np.unique(np.linspace(0, pool.size - 1, max_springs).astype(np.int64))]
        mode = "decimated"
    what = {"surface": "the springs in its outer faces",
            "surface-edges": "the edges of its outer faces (no face diagonals)",
            "decimated": "an evenly spaced subset"}[mode]
    note = (f"{m} springs > max_springs={max_springs}: drawing {candidates.size} springs, "
            f"{what}")
    log.info("render: %s", note)
    return candidates, mode, note


# ---------------------------------------------------------------------- checks
def _check_view(view: str) -> str:
    if view not in VIEWS:
        raise ValueError(f"view must be one of {list(VIEWS)}, got {view!r}")
    return view


def _check_window(window_size: Sequence[int]) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in window_size)
    except (TypeError, ValueError):
        raise ValueError(f"window_size must be (width, height) in pixels, got {window_size!r}"
                         ) from None
    if not (16 <= w <= 8192 and 16 <= h <= 8192):
        raise ValueError(f"window_size must be 16..8192 pixels each, got {(w, h)}")
    return w, h


def _check_max_springs(max_springs: int) -> int:
    if isinstance(max_springs, bool) or not isinstance(max_springs, int | np.integer) \
            or max_springs < 1:
        raise ValueError(f"max_springs must be an integer >= 1, got {max_springs!r}")
    return int(max_springs)


def _check_color_by(scene: _Scene, color_by: str | None) -> str | None:
    if color_by is None:
        return None
    if color_by == "auto":  # strain where the result has it, else one colour
        return "strain" if "strain" in scene.cell_fields else None
    name = color_by if color_by in scene.cell_fields or color_by in scene.point_fields \
        else _ALIASES.get(color_by, color_by)
    if name not in scene.cell_fields and name not in scene.point_fields:
        names = scene.field_names()
        if not names:
            raise ValueError(f"color_by must be None (one colour): {scene.source} has no cell "
                             f"or point data, got {color_by!r}")
        raise ValueError(f"color_by must be one of {names} (or None for one colour) for "
                         f"{scene.source}, got {color_by!r}")
    return name


def _check_out(path: str | os.PathLike[str], suffix: str) -> Path:
    out = Path(path)
    if out.suffix.lower() != suffix:
        raise ValueError(f"path must end in {suffix}, got {str(out)!r}")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ValueError(f"path {str(out)!r} is not writable: cannot create its folder ({exc})"
                         ) from exc
    if out.is_dir():
        raise ValueError(f"path {str(out)!r} is a folder, not a file")
    if not os.access(out.parent, os.W_OK):
        raise ValueError(f"path {str(out)!r} is not writable (no write permission on its folder)")
    return out


def _check_finite(scene: _Scene) -> None:
    if not np.all(np.isfinite(scene.points)):
        raise ValueError(f"result has non-finite node positions ({scene.source}); a diverged "
                         "solve cannot be drawn")


def _rods(rod: Any) -> list[Any]:
    if rod is None:
        return []
    rods = list(rod) if isinstance(rod, list | tuple) else [rod]
    for r in rods:
        pos = getattr(r, "positions", None)
        if pos is None or np.ndim(pos) != 2 or np.shape(pos)[1] != 3 or len(pos) < 2:
            raise ValueError("rod must be a RodSolution (positions of shape (n >= 2, 3)) or a "
                             f"list of them, got {type(r).__name__}")
    return rods


# ---------------------------------------------------------------------- camera
def _frame(scene: _Scene) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(normal, up, right)`` unit vectors of the side view of the bending plane."""
    ref = scene.reference if scene.reference is not None else scene.points
    disp = scene.points - ref
    k = int(np.argmax(np.einsum("ij,ij->i", disp, disp)))
    transverse = np.array([0.0, disp[k, 1], disp[k, 2]])
    size = max(float(np.ptp(ref, axis=0).max()), 1e-300)
    if np.linalg.norm(transverse) <= 1e-9 * size:
        return np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0]), np.array([1.0, 0.0, 0.0])
    # the bending plane holds x and the larger transverse deflection; x to the right, the
    # positive transverse axis up (a tip force along +y or -y: the x-y plane seen from +z)
    right = np.array([1.0, 0.0, 0.0])
    up = np.array([0.0, 1.0, 0.0]) if abs(transverse[1]) >= abs(transverse[2]) \
        else np.array([0.0, 0.0, 1.0])
    return np.cross(right, up), up, right


def _set_camera(plotter: Any, view: str, points: np.ndarray,
                basis: tuple[np.ndarray, np.ndarray, np.ndarray], bottom: float,
                top: float) -> np.ndarray:
    """Orthographic camera that fits ``points`` between a bottom and a top strip.

    ``bottom`` and ``top`` are the fractions of the image height kept free (scalar bar,
    title). The view direction is the bending-plane normal (side) or a diagonal (iso).
    Returns the unit vector from the scene towards the camera.
    """
    normal, up, right = basis
    if view == "side":
        direction = normal
    else:
        direction = normal + up - 0.6 * right
        direction = direction / np.linalg.norm(direction)
    view_up = up - np.dot(up, direction) * direction
    view_up /= np.linalg.norm(view_up)
    screen_right = np.cross(-direction, view_up)
    lo, hi = points.min(axis=0), points.max(axis=0)
    centre = 0.5 * (lo + hi)
    u = (points - centre) @ screen_right
    v = (points - centre) @ view_up
    centre = centre + 0.5 * (u.max() + u.min()) * screen_right \
        + 0.5 * (v.max() + v.min()) * view_up
    half_w = max(0.5 * float(np.ptp(u)), 1e-9)
    half_h = max(0.5 * float(np.ptp(v)), 1e-9)
    w, h = plotter.window_size
    band = max(1.0 - bottom - top, 0.2)
    margin = 1.08
    scale = margin * max(half_h / band, half_w * h / w)
    # put the scene's centre in the middle of the free band
    focal = centre - (bottom + 0.5 * band - 0.5) * 2.0 * scale * view_up
    diag = max(float(np.linalg.norm(hi - lo)), 1e-9)
    plotter.enable_parallel_projection()
    plotter.camera_position = [tuple(focal + 4.0 * diag * direction), tuple(focal),
                               tuple(view_up)]
    plotter.camera.parallel_scale = scale
    return direction


# ---------------------------------------------------------------------- drawing
def _lines(pv: Any, points: np.ndarray, pairs: np.ndarray) -> Any:
    cells = np.column_stack([np.full(len(pairs), 2, dtype=np.int64), pairs]).ravel()
    return pv.PolyData(points, lines=cells)


def _clim(name: str, values: np.ndarray) -> tuple[float, float]:
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return (-1.0, 1.0)
    if name in _SYMMETRIC:
        top = float(np.max(np.abs(finite)))
        top = top if top > 0 else 1.0
        return (-top, top)
    lo, hi = float(finite.min()), float(finite.max())
    return (lo, hi) if hi > lo else (lo - 0.5, lo + 0.5)


def _diverging() -> Any:
    from matplotlib.colors import LinearSegmentedColormap

    return LinearSegmentedColormap.from_list("rodlaw_diverging", _DIVERGING)


def _scalar_bar_args(name: str, height: int, title: str | None = None) -> dict[str, Any]:
    font = max(8, height // 40)
    return {"title": title or _TITLES.get(name, name), "vertical": False, "position_x": 0.2,
            "position_y": 0.02, "width": 0.6, "height": 0.08, "title_font_size": font,
            "label_font_size": font, "n_labels": 0 if name == "family" else 3,
            "color": "black", "fmt": "%.3g"}


@dataclass
class _Drawing:
    """The live actors of a render (what a GIF frame updates)."""

    plotter: Any
    mesh: Any
    arrows: Any | None
    text: Any | None
    name: str | None
    where: str  # "cell" or "point"
    selection: np.ndarray
    mode: str
    note: str
    clim: tuple[float, float] | None
    arrow_size: float


def _field_values(scene: _Scene, name: str | None, sel: np.ndarray) -> tuple[np.ndarray, str]:
    if name is None:
        return np.empty(0), "cell"
    if name in scene.cell_fields:
        return np.asarray(scene.cell_fields[name](), dtype=float)[sel], "cell"
    return np.asarray(scene.point_fields[name](), dtype=float), "point"


def _arrow_mesh(pv: Any, arrows: list[_Arrow], size: float) -> Any | None:
    """One mesh of all load symbols: a straight arrow per force, a curled one per moment."""
    parts = []
    for arrow in arrows:
        norm = float(np.linalg.norm(arrow.vector))
        if norm == 0:
            continue
        unit = arrow.vector / norm
        if arrow.kind == "force":
            parts.append(pv.Arrow(start=arrow.origin, direction=unit, scale=0.12 * size,
                                  tip_length=0.3, tip_radius=0.12, shaft_radius=0.04))
        else:
            parts.extend(_curl(pv, arrow.origin, unit, 0.04 * size))
    if not parts:
        return None
    merged = pv.merge(parts)
    return merged.extract_surface(algorithm="dataset_surface")


def _curl(pv: Any, origin: np.ndarray, axis: np.ndarray, radius: float) -> list[Any]:
    """A 3/4 circle about ``axis`` (right-handed) with a cone head: a moment vector."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(axis, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    t = np.linspace(0.0, 1.5 * np.pi, 40)[:, None]
    arc = origin + radius * (np.cos(t) * e1 + np.sin(t) * e2)
    tube = pv.lines_from_points(arc).tube(radius=0.12 * radius, n_sides=8)
    tangent = -np.sin(t[-1, 0]) * e1 + np.cos(t[-1, 0]) * e2
    head = pv.Cone(center=arc[-1] + 0.25 * radius * tangent, direction=tangent,
                   height=0.5 * radius, radius=0.3 * radius, resolution=16)
    return [tube, head]


def _add_springs(plotter: Any, mesh: Any, scene: _Scene, color_by: str | None,
                 values: np.ndarray, where: str, clim: tuple[float, float] | None,
                 width: float, scalar_bar: bool) -> tuple[float, float] | None:
    """Add the deformed springs coloured by ``color_by``; returns the colour limits."""
    kw: dict[str, Any] = {"line_width": width, "reset_camera": False, "lighting": False}
    if color_by is None:
        plotter.add_mesh(mesh, color="#1f4e79", **kw)
        return None
    (mesh.cell_data if where == "cell" else mesh.point_data)[color_by] = values
    if color_by == "family":
        clim = (-0.5, 2.5)
        kw.update(cmap=["#1f77b4", "#ff7f0e", "#2ca02c"], n_colors=3,
                  annotations=dict(enumerate(_FAMILY_NAMES)))
    else:
        clim = _clim(color_by, values) if clim is None else clim
        kw.update(cmap=_diverging() if color_by in _SYMMETRIC else "viridis")
    bar = _scalar_bar_args(color_by, plotter.window_size[1], scene.titles.get(color_by))
    plotter.add_mesh(mesh, scalars=color_by, preference=where, clim=clim,
                     show_scalar_bar=scalar_bar, scalar_bar_args=bar, **kw)
    return clim


def _draw(scene: _Scene, *, view: str, window_size: tuple[int, int], color_by: str | None,
          ghost: bool, rods: list[Any], arrows: bool, max_springs: int, scalar_bar: bool,
          title: str | None, clim: tuple[float, float] | None = None,
          extra_bounds: np.ndarray | None = None) -> _Drawing:
    """Set up a plotter with the scene; the caller takes the screenshot(s) and closes it."""
    pv = offscreen_pyvista()
    sel, mode, note = _select(scene, max_springs)
    pairs = scene.springs[sel]
    used = np.unique(pairs)
    w, h = window_size
    width = max(1.0, round(min(w, h) / 300)) * scene.line_scale
    plotter = pv.Plotter(off_screen=True, window_size=[w, h])
    try:
        plotter.set_background("white")
        mesh = _lines(pv, scene.points, pairs)
        values, where = _field_values(scene, color_by, sel)
        clim = _add_springs(plotter, mesh, scene, color_by, values, where, clim, width,
                            scalar_bar)
        boxes = [scene.points[used]]
        if ghost and scene.reference is not None:
            plotter.add_mesh(_lines(pv, scene.reference, pairs), color="#7f7f7f",
                             opacity=0.25, line_width=1, reset_camera=False, lighting=False)
            boxes.append(scene.reference[used])
        overlays = []  # drawn in front of the lattice
        for i, rod in enumerate(rods):
            pos = np.asarray(rod.positions, dtype=float)
            overlays.append(plotter.add_mesh(
                pv.lines_from_points(pos), color=_ROD_COLORS[i % len(_ROD_COLORS)],
                line_width=2 * width + 1, reset_camera=False, lighting=False))
            boxes.append(pos)
        if extra_bounds is not None:
            boxes.append(extra_bounds)
        allpts = np.concatenate(boxes)
        size = float(np.linalg.norm(np.ptp(allpts, axis=0)))
        arrow_mesh = _arrow_mesh(pv, scene.arrows, size) if arrows else None
        if arrow_mesh is not None:
            overlays.append(plotter.add_mesh(arrow_mesh, color=_ARROW_COLOR,
                                             reset_camera=False, lighting=False))
            allpts = np.concatenate([allpts, np.asarray(arrow_mesh.points)])
        text = (plotter.add_text(title, position="upper_edge",
                                 font_size=_title_font(title, w, h), color="black")
                if title else None)
        bar = scalar_bar and color_by is not None
        direction = _set_camera(plotter, view, allpts, _frame(scene),
                                bottom=0.16 if bar else 0.0, top=0.1 if title else 0.0)
        # orthographic: moving the overlays towards the camera keeps them in place on the
        # image and puts them in front of the springs they would otherwise hide behind
        for actor in overlays:
            actor.position = tuple(size * direction)
        plotter.renderer.ResetCameraClippingRange()
    except BaseException:
        plotter.close()
        raise
    return _Drawing(plotter=plotter, mesh=mesh, arrows=arrow_mesh, text=text, name=color_by,
                    where=where, selection=sel, mode=mode, note=note, clim=clim, arrow_size=size)


def _title_font(title: str, width: int, height: int) -> int:
    """A font size (points) that fits ``title`` on one line (about 1.2 points per pixel)."""
    return max(6, int(min(height / 45, 0.75 * width / max(len(title), 1))))


def _snapshot(plotter: Any, window_size: tuple[int, int]) -> np.ndarray:
    plotter.render()  # a no-op before the first screenshot, which renders by itself
    img = np.asarray(plotter.screenshot(return_img=True))
    w, h = window_size
    if img.shape[:2] != (h, w):
        raise RuntimeError(f"the renderer returned an image of {img.shape[1]}x{img.shape[0]} "
                           f"pixels, expected {w}x{h}")
    return img[..., :3].astype(np.uint8, copy=False)


def _write_atomic(out: Path, save: Callable[[Path], None]) -> None:
    with atomic_file(out) as tmp:
        save(tmp)


# ---------------------------------------------------------------------- public API
def render_png(
    result: Any,
    path: str | os.PathLike[str],
    *,
    view: str = "side",
    window_size: Sequence[int] = (800, 600),
    color_by: str | None = "auto",
    ghost: bool = True,
    rod: Any = None,
    arrows: bool = True,
    max_springs: int = 200_000,
    scalar_bar: bool = True,
    title: str | None = None,
) -> dict[str, Any]:
    """Render a lattice result off screen to a PNG file.

    Parameters
    ----------
    result : Equilibrium, path-like, meshio.Mesh or pyvista dataset
        A lattice :class:`~rodlaw.lattice.Equilibrium`, a saved one (``.npz``), or a lattice
        grid (``.vtu`` from :func:`rodlaw.viz.write_vtk`, or the mesh of
        :func:`rodlaw.viz.lattice_grid`): line cells, optional point data
        ``reference_position`` for the ghost.
    path : path-like
        Output ``.png``; written whole or not at all (its folder is created).
    view : {"side", "iso"}
        ``"side"``: the bending plane face on (along -z at the x-y plane when the tip
        deflects along y; along +y at the x-z plane when it deflects along z), x to the
        right and the deflection axis up. ``"iso"``: down a diagonal of the same frame,
        from the clamp's side. Both are orthographic and fit the scene to the image.
    window_size : (int, int)
        Image width and height in pixels.
    color_by : str or None
        Spring field (``"strain"``, ``"tension"``, ``"family"``, ``"cell"``,
        ``"stiffness"``) or node field (``"displacement"``: its magnitude, length units) of
        an Equilibrium; any cell or point data name of a dataset. None: one colour.
        ``"auto"`` (default): strain where the result has it, else one colour (a polyline
        or a rod centerline without spring data).
        Strain and tension use a diverging map symmetric about 0.
    ghost : bool
        Draw the undeformed lattice as faint grey lines.
    rod : RodSolution or list of RodSolution, optional
        Rod centerlines to overlay (the prediction), drawn as thick lines.
    arrows : bool
        Draw the tip loads (force; moment with a double head) as arrows at the tip centroid.
        Arrow lengths are fixed fractions of the scene (the loads' size is in the title, if
        wanted); follower loads are drawn in their deformed directions.
    max_springs : int
        Largest number of springs drawn one by one; above it the render draws the springs
        in the outer faces, then only their edges, then an evenly spaced subset, whichever
        first fits.
    scalar_bar : bool
        Show the colour scale (when ``color_by`` is not None).
    title : str, optional
        Text at the top of the image.

    Returns
    -------
    dict
        ``path`` (str), ``seconds`` (wall time of the call), ``n_springs`` (of the result),
        ``n_springs_drawn``, ``mode`` (one of :data:`MODES`), ``note`` (why fewer springs were
        drawn, else ""), ``view``, ``window_size``, ``color_by``, ``clim`` (colour limits or
        None), ``n_rods``, ``n_arrows``.

    Raises
    ------
    ValueError
        Unknown view or colour field, a bad window size, an output path that is not a
        writable ``.png``, an empty or non-finite result, an unreadable file.
    FileNotFoundError
        ``result`` names a file that does not exist.
    """
    start = time.perf_counter()
    view = _check_view(view)
    size = _check_window(window_size)
    max_springs = _check_max_springs(max_springs)
    rods = _rods(rod)
    out = _check_out(path, ".png")
    scene = _scene(result)
    _check_finite(scene)
    name = _check_color_by(scene, color_by)
    drawing = _draw(scene, view=view, window_size=size, color_by=name, ghost=ghost, rods=rods,
                    arrows=arrows, max_springs=max_springs, scalar_bar=scalar_bar, title=title)
    try:
        img = _snapshot(drawing.plotter, size)
    finally:
        drawing.plotter.close()
    _write_atomic(out, lambda tmp: _save_png(img, tmp))
    return {"path": str(out), "seconds": time.perf_counter() - start,
            "n_springs": scene.n_springs, "n_springs_drawn": int(drawing.selection.size),
            "mode": drawing.mode, "note": drawing.note, "view": view, "window_size": list(size),
            "color_by": name, "clim": None if drawing.clim is None else list(drawing.clim),
            "n_rods": len(rods), "n_arrows": len(scene.arrows) if arrows else 0}


def _save_png(img: np.ndarray, tmp: Path) -> None:
    from PIL import Image

    Image.fromarray(img).save(tmp, format="PNG")


def render_gif(
    eq: Any,
    path: str | os.PathLike[str],
    *,
    view: str = "side",
    window_size: Sequence[int] = (640, 480),
    color_by: str | None = "auto",
    ghost: bool = True,
    arrows: bool = True,
    max_springs: int = 200_000,
    scalar_bar: bool = True,
    title: str | None = "load factor {factor:.2f}",
    fps: float = 8.0,
    hold: float = 1.0,
) -> dict[str, Any]:
    """Animate the load path of a lattice solve (its converged increments) to a GIF.

    Parameters
    ----------
    eq : Equilibrium or path-like
        A lattice :class:`~rodlaw.lattice.Equilibrium` (or its ``.npz``) whose
        ``path_positions`` hold at least two increments.
    path : path-like
        Output ``.gif``; written whole or not at all.
    view, window_size, color_by, ghost, arrows, max_springs, scalar_bar
        As in :func:`render_png` (spring and node fields of an Equilibrium only). The
        colour limits and the camera are fixed over the frames (they fit the whole path).
    title : str or None
        Per-frame text; ``{factor}`` and ``{frame}`` are replaced by the load factor and
        the frame number.
    fps : float
        Frames per second, > 0.
    hold : float
        Extra seconds the last frame stays, >= 0.

    Returns
    -------
    dict
        ``path``, ``seconds``, ``n_frames``, ``load_factors``, ``n_springs``,
        ``n_springs_drawn``, ``mode``, ``note``, ``view``, ``window_size``, ``color_by``,
        ``clim``, ``writer`` (``"pillow"``).
    """
    from rodlaw.lattice import Equilibrium

    start = time.perf_counter()
    view = _check_view(view)
    size = _check_window(window_size)
    max_springs = _check_max_springs(max_springs)
    if not (np.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be > 0, got {fps!r}")
    if not (np.isfinite(hold) and hold >= 0):
        raise ValueError(f"hold must be >= 0 seconds, got {hold!r}")
    out = _check_out(path, ".gif")
    if isinstance(eq, str | os.PathLike):
        eq = _read(Path(eq))
    if not isinstance(eq, Equilibrium):
        raise ValueError("render_gif needs a lattice Equilibrium (or its .npz) with a load path, "
                         f"got {type(eq).__name__}")
    frames_pos = np.asarray(eq.path_positions, dtype=float)
    factors = np.asarray(eq.path_factors, dtype=float)
    if frames_pos.ndim != 3 or frames_pos.shape[0] < 2:
        raise ValueError("result has no load path to animate (fewer than 2 increments in "
                         "path_positions); solve with load_steps >= 2")
    scenes = [_scene_from_equilibrium(eq, positions=p) for p in frames_pos]
    for sc in scenes:
        _check_finite(sc)
    name = _check_color_by(scenes[-1], color_by)
    sel, _, _ = _select(scenes[-1], max_springs)
    clim = None
    if name is not None and name != "family":
        allv = np.concatenate([_field_values(sc, name, sel)[0] for sc in scenes])
        clim = _clim(name, allv)
    used = np.unique(scenes[-1].springs[sel])
    extra = frames_pos[:, used].reshape(-1, 3)
    extra = np.array([extra.min(axis=0), extra.max(axis=0)])
    drawing = _draw(scenes[-1], view=view, window_size=size, color_by=name, ghost=ghost,
                    rods=[], arrows=arrows, max_springs=max_springs, scalar_bar=scalar_bar,
                    title=_frame_title(title, factors[-1], len(factors) - 1), clim=clim,
                    extra_bounds=extra)
    pv = offscreen_pyvista()
    images: list[np.ndarray] = []
    try:
        for k, sc in enumerate(scenes):
            _update(drawing, sc, pv, arrows)
            if drawing.text is not None:
                _set_text(drawing.text, _frame_title(title, factors[k], k) or "")
            images.append(_snapshot(drawing.plotter, size))
    finally:
        drawing.plotter.close()
    duration = [round(1000.0 / fps)] * len(images)
    duration[-1] += round(1000.0 * hold)
    _write_atomic(out, lambda tmp: _save_gif(images, duration, tmp))
    return {"path": str(out), "seconds": time.perf_counter() - start, "n_frames": len(images),
            "load_factors": factors.tolist(), "n_springs": scenes[-1].n_springs,
            "n_springs_drawn": int(drawing.selection.size), "mode": drawing.mode,
            "note": drawing.note, "view": view, "window_size": list(size), "color_by": name,
            "clim": None if drawing.clim is None else list(drawing.clim), "writer": "pillow"}


def _frame_title(title: str | None, factor: float, frame: int) -> str | None:
    return None if title is None else title.format(factor=factor, frame=frame)


def _set_text(actor: Any, text: str) -> None:
    if hasattr(actor, "SetInput"):  # vtkTextActor
        actor.SetInput(text)
    else:  # vtkCornerAnnotation: the upper edge is slot 7
        actor.SetText(7, text)


def _update(drawing: _Drawing, scene: _Scene, pv: Any, arrows: bool) -> None:
    """Move a drawing to another state of the same lattice (one GIF frame)."""
    drawing.mesh.points = scene.points
    if drawing.name is not None:
        values, where = _field_values(scene, drawing.name, drawing.selection)
        data = drawing.mesh.cell_data if where == "cell" else drawing.mesh.point_data
        data[drawing.name] = values
        drawing.mesh.Modified()
    if arrows and drawing.arrows is not None:
        new = _arrow_mesh(pv, scene.arrows, drawing.arrow_size)
        if new is not None:
            drawing.arrows.copy_from(new)


def _save_gif(images: Iterable[np.ndarray], duration: list[int], tmp: Path) -> None:
    from PIL import Image

    frames = [Image.fromarray(img).convert("P", palette=Image.Palette.ADAPTIVE, colors=255)
              for img in images]
    frames[0].save(tmp, format="GIF", save_all=True, append_images=frames[1:],
                   duration=duration, loop=0, disposal=1)
