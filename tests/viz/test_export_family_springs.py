"""VTK export of a lattice with a spring law per family: the load path's tensions are each
family's own law (as the equilibrium's)."""

from __future__ import annotations

import meshio
import numpy as np

from rodlaw.lattice import CubicSpring, FamilySprings, Lattice, TipLoad, solve_static
from rodlaw.viz import write_load_path


def test_load_path_tensions_follow_each_family(tmp_path):
    lat = Lattice.cantilever(cells=4, law=FamilySprings(diagonal=CubicSpring(-30.0)))
    eq = solve_static(lat, TipLoad(force=(0.0, 0.002, 0.0)), load_steps=2)
    path = write_load_path(eq, tmp_path / "path.pvd")
    last = sorted((tmp_path / "path").glob("*.vtu"))[-1]
    mesh = meshio.read(last)
    np.testing.assert_allclose(mesh.cell_data["tension"][0], eq.tensions, rtol=1e-12,
                               atol=1e-15)
    assert path.exists()
