""":func:`rodlaw.viz.centerline_error`, ``e_i = |c_i - r(s_i)| / L`` (DESIGN.md), in closed form.

One implementation (``rodlaw.viz.shapes``, numpy only) serves the charts and the study; here it
is checked against cases whose error is known exactly: parallel lines at a known offset, a rod
solved at the lattice's own stations, and a rod sampled on a grid of its own.
"""

from __future__ import annotations

import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest

from rodlaw.viz import centerline_error

L = 30.0


def line(s: np.ndarray, offset: tuple[float, float, float] = (0.0, 0.0, 0.0),
         direction: tuple[float, float, float] = (1.0, 0.0, 0.0)) -> np.ndarray:
    d = np.asarray(direction, dtype=float) / np.linalg.norm(direction)
    return np.asarray(offset, dtype=float) + s[:, None] * d


@pytest.mark.parametrize("n_rod", [31, 7, 201], ids=["same-stations", "coarser", "finer"])
def test_parallel_lines_at_a_known_offset(n_rod: int) -> None:
    rng = np.random.default_rng(n_rod)
    direction = tuple(rng.normal(size=3))
    normal = np.cross(direction, rng.normal(size=3))
    d = 0.3
    offset = tuple(d * normal / np.linalg.norm(normal))
    s = np.linspace(0.0, L, 31)
    s_rod = np.linspace(0.0, L, n_rod)
    rod = SimpleNamespace(s=s_rod, positions=line(s_rod, direction=direction))
    got_s, e = centerline_error((s, line(s, offset, direction)), rod)
    np.testing.assert_array_equal(got_s, s)
    np.testing.assert_allclose(e, d / L, rtol=1e-12)  # a spline through a line is the line
    _, e_len = centerline_error((s, line(s, offset, direction)), rod, length=2 * L)
    np.testing.assert_allclose(e_len, d / (2 * L), rtol=1e-12)
    # points only: the stations are taken as equally spaced over the rod's length
    _, e_pts = centerline_error(line(s, offset, direction), (s_rod, rod.positions))
    np.testing.assert_allclose(e_pts, d / L, rtol=1e-12)


def test_a_rod_at_the_lattice_stations_is_compared_point_by_point() -> None:
    """The study's case (solve_forward(..., stations=s)): no interpolation, no round-off."""
    rng = np.random.default_rng(1)
    s = np.sort(rng.uniform(0.0, L, 12))
    s[0], s[-1] = 0.0, L
    c, r = rng.normal(size=(12, 3)), rng.normal(size=(12, 3))
    got_s, e = centerline_error((s, c), (s.copy(), r), length=L)
    np.testing.assert_array_equal(got_s, s)
    np.testing.assert_array_equal(e, np.linalg.norm(c - r, axis=1) / L)
    # an arc sampled coarsely and compared at points between its stations: only spline error
    s_rod = np.linspace(0.0, L, 61)
    arc = np.column_stack([20 * np.sin(s_rod / 20), 20 * (1 - np.cos(s_rod / 20)),
                           np.zeros(61)])
    s_mid = np.linspace(0.0, L, 17)
    exact = np.column_stack([20 * np.sin(s_mid / 20), 20 * (1 - np.cos(s_mid / 20)),
                             np.zeros(17)])
    _, e_arc = centerline_error((s_mid, exact), (s_rod, arc))
    # a cubic spline with h = 0.5 on a radius-20 arc: h^4 / R^3 / L = 3e-8 times a constant
    # well below 1 (7e-10 measured), yet more than round-off
    assert 1e-13 < e_arc.max() < 1e-8


def test_two_columns_are_a_planar_centerline() -> None:
    s = np.linspace(0.0, L, 11)
    rod = (s, line(s))
    _, e = centerline_error((s, np.column_stack([s, np.full(11, 0.6)])), rod)
    np.testing.assert_allclose(e, 0.6 / L, rtol=1e-12)


def test_bad_inputs_name_the_parameter() -> None:
    s = np.linspace(0.0, L, 11)
    rod = (s, line(s))
    pts = line(s, (0.0, 0.1, 0.0))
    for bad in (0.0, -1.0, float("nan"), float("inf"), "long"):
        with pytest.raises(ValueError, match=r"^length must be .*the rod's length L"):
            centerline_error((s, pts), rod, length=bad)
    short = (s[:6], line(s[:6]))
    with pytest.raises(ValueError, match=r"rod_solution covers s in .* solve the rod over the "
                                         r"whole length"):
        centerline_error((s, pts), short)
    with pytest.raises(ValueError, match="rod_solution: s must hold at least 2 strictly"):
        centerline_error((s, pts), (s[::-1].copy(), line(s)))
    with pytest.raises(ValueError, match="lattice_stations: points must be finite"):
        centerline_error((s, np.full((11, 3), np.nan)), rod)


def test_the_module_is_light() -> None:
    code = ("import sys, rodlaw.viz.shapes; heavy = [m for m in ('pyvista', 'vtk', 'matplotlib', "
            "'meshio', 'scipy') if m in sys.modules]; print(','.join(heavy))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
