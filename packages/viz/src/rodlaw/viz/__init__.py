"""rodlaw.viz: VTK export (meshio), off-screen renders (pyvista) and charts (matplotlib).

``read_shape`` reads a centerline (CSV, NPZ or a VTK polyline: the counterpart of ``write_vtk``
for a rod), ``check_shape`` checks one given as arrays, ``centerline_error`` compares a centerline
with a rod's station by station, and ``read_vtk`` reads a VTK file quietly (a corrupt one is one
clear ``ValueError``); they live in the light module ``rodlaw.viz.shapes`` (numpy only).

Nothing heavy is imported with the package: each function loads its module (and pyvista or
matplotlib) on first use, so commands that draw nothing do not pay for them.
"""

from __future__ import annotations

import importlib
from typing import Any

_LAZY = {
    "write_vtk": "export",
    "write_load_path": "export",
    "lattice_grid": "export",
    "rod_polyline": "export",
    "read_shape": "shapes",
    "check_shape": "shapes",
    "read_vtk": "shapes",
    "centerline_error": "shapes",
    "write_shape_csv": "shapes",
    "render_png": "render",
    "render_gif": "render",
    "law_chart": "charts",
    "centerline_chart": "charts",
    "speed_accuracy_chart": "charts",
    "stiffness_profile_chart": "charts",
    "law_heatmap_chart": "charts",
    "pareto_front": "charts",
    "save_figure": "charts",
}

__all__ = sorted(_LAZY)


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        module = importlib.import_module(f".{_LAZY[name]}", __name__)
        return getattr(module, name)
    raise AttributeError(f"module 'rodlaw.viz' has no attribute {name!r}")


def __dir__() -> list[str]:
    return __all__
