"""Lattice geometry: counts, placement, supports, springs, stiffness, and input validation."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from rodlaw.lattice import FAMILIES, Lattice, NodalLoad, TipLoad, solve_static


def expected_springs(cells: int, ny: int, nz: int) -> int:
    """Springs per cell: axial, transverse, section diagonals, side-face diagonals."""
    axial = ny * nz
    transverse = (ny - 1) * nz + ny * (nz - 1)
    section_diagonals = 2 * (ny - 1) * (nz - 1)
    side_diagonals = 2 * (ny - 1) * nz + 2 * ny * (nz - 1)
    return cells * (axial + transverse + section_diagonals + side_diagonals)


def geometric_family(lat: Lattice) -> np.ndarray:
    """Family of each spring from its rest geometry alone (0 axial, 1 transverse, 2 diagonal)."""
    d = lat.nodes[lat.springs[:, 1]] - lat.nodes[lat.springs[:, 0]]
    length = np.linalg.norm(d, axis=1)
    h = lat.spacing
    axial = np.isclose(length, h) & np.isclose(np.abs(d[:, 0]), h)
    transverse = np.isclose(length, h) & np.isclose(d[:, 0], 0.0)
    diagonal = np.isclose(length, math.sqrt(2) * h)
    assert np.all(axial.astype(int) + transverse + diagonal == 1)
    return np.where(axial, 0, np.where(transverse, 1, 2))


def geometric_cell(lat: Lattice) -> np.ndarray:
    """Cell owning each spring: the farther of its two layers, minus one."""
    layer = np.rint(lat.nodes[:, 0] / lat.spacing).astype(int)
    return np.maximum(layer[lat.springs[:, 0]], layer[lat.springs[:, 1]]) - 1


def test_paper_lattice_counts(paper_lattice: Lattice) -> None:
    # integer counts: exact
    assert paper_lattice.n_nodes == 124
    assert paper_lattice.n_springs == 540
    assert paper_lattice.n_free == 3 * (124 - 4)
    assert paper_lattice.cells == 30 and paper_lattice.length == 30.0
    assert paper_lattice.section == (2, 2)


@pytest.mark.parametrize("cells, section", [(1, (2, 2)), (3, (3, 2)), (2, (2, 4)), (4, (3, 3)),
                                            (5, (4, 3))])
def test_counts_follow_formula(cells: int, section: tuple[int, int]) -> None:
    lat = Lattice.cantilever(cells=cells, section=section)
    ny, nz = section
    # integer counts: exact
    assert lat.n_nodes == (cells + 1) * ny * nz
    assert lat.n_springs == expected_springs(cells, ny, nz)
    assert lat.layers.shape == (cells + 1, ny * nz)


def test_section_centred_on_x_axis(paper_lattice: Lattice) -> None:
    y, z = paper_lattice.nodes[:, 1], paper_lattice.nodes[:, 2]
    # coordinates are exact multiples of 0.5: compare to round-off
    np.testing.assert_allclose(np.sort(np.unique(y)), [-0.5, 0.5], atol=1e-15)
    np.testing.assert_allclose(np.sort(np.unique(z)), [-0.5, 0.5], atol=1e-15)
    for layer in paper_lattice.layers:
        centroid = paper_lattice.nodes[layer].mean(axis=0)
        np.testing.assert_allclose(centroid[1:], 0.0, atol=1e-15)
    lat = Lattice.cantilever(cells=3, section=(3, 4), spacing=0.5)
    np.testing.assert_allclose(lat.nodes[:, 1:].mean(axis=0), 0.0, atol=1e-15)
    np.testing.assert_allclose(np.unique(lat.nodes[:, 1]), [-0.5, 0.0, 0.5], atol=1e-15)
    np.testing.assert_allclose(np.unique(lat.nodes[:, 2]), [-0.75, -0.25, 0.25, 0.75],
                               atol=1e-15)
    np.testing.assert_allclose(np.unique(lat.nodes[:, 0]), [0.0, 0.5, 1.0, 1.5], atol=1e-15)


def test_layer0_clamped_and_springless(paper_lattice: Lattice) -> None:
    lat = paper_lattice
    clamp = lat.layers[0]
    # the clamp layer is the x = 0 face (exact)
    assert np.all(lat.nodes[clamp, 0] == 0.0)
    assert np.all(lat.fixed[clamp])
    assert not np.any(np.delete(lat.fixed, clamp, axis=0))
    in_clamp = np.isin(lat.springs, clamp)
    assert not np.any(in_clamp.all(axis=1)), "a spring joins two clamped nodes"
    # every other layer is free and the tip layer is the last one
    assert np.array_equal(lat.tip_nodes, lat.layers[-1])
    assert np.all(lat.nodes[lat.tip_nodes, 0] == 30.0)


def test_no_duplicate_springs_and_rest_lengths() -> None:
    for section, h in (((2, 2), 1.0), ((3, 4), 0.7)):
        lat = Lattice.cantilever(cells=5, section=section, spacing=h)
        pairs = np.sort(lat.springs, axis=1)
        assert np.unique(pairs, axis=0).shape[0] == lat.n_springs
        ratio = lat.rest_length / h
        # rest lengths come from exact node coordinates: round-off only
        is_edge = np.isclose(ratio, 1.0, rtol=0, atol=1e-12)
        is_diag = np.isclose(ratio, math.sqrt(2), rtol=0, atol=1e-12)
        assert np.all(is_edge | is_diag)
        assert np.array_equal(is_diag, lat.family == 2)


def test_family_and_cell_labels_match_geometry() -> None:
    lat = Lattice.cantilever(cells=4, section=(3, 2))
    assert np.array_equal(lat.family, geometric_family(lat))
    assert np.array_equal(lat.cell, geometric_cell(lat))
    assert FAMILIES == ("axial", "transverse", "diagonal")


def test_stiffness_by_family() -> None:
    lat = Lattice.cantilever(cells=4, section=(2, 3), stiffness={"axial": 2.0})
    fam = geometric_family(lat)
    # stiffness values are copied, not computed: exact
    assert np.all(lat.stiffness[fam == 0] == 2.0)
    assert np.all(lat.stiffness[fam != 0] == 1.0)
    lat2 = Lattice.cantilever(cells=4, section=(2, 3),
                              stiffness={"axial": 3.0, "transverse": 0.5, "diagonal": 0.25})
    assert np.array_equal(lat2.stiffness, np.array([3.0, 0.5, 0.25])[fam])
    lat3 = Lattice.cantilever(cells=4, section=(2, 3), stiffness=0.3)
    assert np.all(lat3.stiffness == 0.3)
    # with_stiffness rebuilds the same springs with new constants
    again = lat3.with_stiffness({"axial": 2.0})
    assert np.array_equal(again.stiffness, lat.stiffness)
    assert np.array_equal(again.springs, lat3.springs)


def test_stiffness_profile_per_cell() -> None:
    cells = 5
    profile = np.array([1.0, 2.0, 0.5, 3.0, 1.5])
    lat = Lattice.cantilever(cells=cells, section=(2, 2), stiffness={"diagonal": 2.0},
                             profile=profile)
    base = np.where(geometric_family(lat) == 2, 2.0, 1.0)
    # one product per spring: exact up to one rounding
    np.testing.assert_allclose(lat.stiffness, base * profile[geometric_cell(lat)], rtol=1e-15)
    plain = Lattice.cantilever(cells=cells, section=(2, 2), stiffness={"diagonal": 2.0})
    np.testing.assert_allclose(plain.with_stiffness(profile=profile).stiffness, lat.stiffness,
                               rtol=1e-15)


def test_general_constructor_and_describe() -> None:
    lat = Lattice(nodes=[[0, 0, 0], [1, 0, 0], [1, 1, 0]], springs=[[0, 1], [1, 2]],
                  stiffness=2.0, fixed=[[True] * 3, [False] * 3, [False] * 3])
    assert lat.cells is None and lat.length is None and lat.section is None
    np.testing.assert_allclose(lat.rest_length, [1.0, 1.0], rtol=1e-15)  # exact coordinates
    assert np.all(lat.stiffness == 2.0)
    assert np.all(lat.family == -1) and np.all(lat.cell == -1)
    with pytest.raises(ValueError, match="tip_nodes"):
        _ = lat.tip_nodes
    d = Lattice.cantilever(cells=2, section=(2, 2)).describe()
    assert d["n_nodes"] == 12 and d["n_springs"] == 36 and d["n_free_dof"] == 24


def test_arrays_are_read_only(paper_lattice: Lattice) -> None:
    for arr in (paper_lattice.nodes, paper_lattice.springs, paper_lattice.stiffness,
                paper_lattice.fixed, paper_lattice.rest_length):
        with pytest.raises(ValueError):
            arr[0] = 0


# ---------------------------------------------------------------------- bad input
def _lattice_error(**kw):
    with pytest.raises(ValueError) as info:
        Lattice.cantilever(**kw)
    return str(info.value)


@pytest.mark.parametrize(
    "kw, names",
    [
        ({"cells": 0}, ["cells", ">= 1"]),
        ({"cells": 2.5}, ["cells", ">= 1"]),
        ({"section": (1, 2)}, ["section", ">= 2"]),
        ({"section": (2, 1)}, ["section", ">= 2"]),
        ({"section": "2x2"}, ["section", ">= 2"]),
        ({"section": (2, 2, 2)}, ["section", ">= 2"]),
        ({"spacing": 0}, ["spacing", "> 0"]),
        ({"spacing": float("nan")}, ["spacing", "> 0"]),
        ({"stiffness": -1}, ["stiffness", "> 0"]),
        ({"stiffness": 0}, ["stiffness", "> 0"]),
        ({"stiffness": {"axial": 0.0}}, ["stiffness", "axial", "> 0"]),
        ({"stiffness": {"bogus": 1}}, ["stiffness", "bogus", "axial", "transverse", "diagonal"]),
        ({"cells": 3, "profile": [1.0, 1.0]}, ["profile", "(3,)"]),
        ({"cells": 3, "profile": [1.0, 0.0, 1.0]}, ["profile", "> 0"]),
        ({"cells": 3, "profile": [1.0, float("inf"), 1.0]}, ["profile", "finite"]),
    ],
)
def test_bad_lattice_input_names_parameter_and_range(kw: dict, names: list[str]) -> None:
    message = _lattice_error(**kw)
    for word in names:
        assert word in message, f"{word!r} missing from {message!r}"


@pytest.mark.parametrize(
    "kw, names",
    [
        ({"force": (float("nan"), 0, 0)}, ["force", "finite"]),
        ({"force": (0, float("inf"), 0)}, ["force", "finite"]),
        ({"moment": (0, 0, float("-inf"))}, ["moment", "finite"]),
        ({"force": (1, 2)}, ["force", "3"]),
        ({"follower": "yes"}, ["follower", "True", "False"]),
    ],
)
def test_bad_tip_load(kw: dict, names: list[str]) -> None:
    with pytest.raises(ValueError) as info:
        TipLoad(**kw)
    for word in names:
        assert word in str(info.value)


def test_bad_nodal_load() -> None:
    with pytest.raises(ValueError, match=re.escape("(2, 3)")) as info:
        NodalLoad(nodes=[1, 2], forces=[[0.0, 0.0, 1.0]])
    assert "forces" in str(info.value)
    with pytest.raises(ValueError, match="finite"):
        NodalLoad(nodes=[1], forces=[[0.0, float("nan"), 1.0]])
    lat = Lattice.cantilever(cells=2, section=(2, 2))
    with pytest.raises(ValueError, match=r"0\.\.11"):
        solve_static(lat, NodalLoad(nodes=[12], forces=[[0.0, 0.0, 1.0]]))


def test_nodal_load_forces_not_multiple_of_three_names_parameter() -> None:
    """4 numbers of force for one node: the message must name the parameter (not numpy's)."""
    with pytest.raises(ValueError) as info:
        NodalLoad(nodes=[1], forces=[0.0, 0.0, 1.0, 2.0])
    assert "forces" in str(info.value)


@pytest.mark.parametrize(
    "kw, names",
    [
        ({"method": "bogus"}, ["method", "newton", "arc-length", "relaxation"]),
        ({"solver": "bogus"}, ["solver", "banded", "superlu"]),
        ({"load_steps": 0}, ["load_steps", ">= 1"]),
        ({"load_steps": "many"}, ["load_steps", "auto"]),
        ({"load_steps": 2.5}, ["load_steps", ">= 1"]),
        ({"rtol": -1}, ["rtol", "(0, 1)"]),
        ({"rtol": float("nan")}, ["rtol", "(0, 1)"]),
        ({"atol": -1e-3}, ["atol", ">= 0"]),
        ({"rtol": 0, "atol": 0}, ["rtol", "(0, 1)"]),
        ({"max_iter": 0}, ["max_iter", ">= 1"]),
        ({"line_search": "maybe"}, ["line_search", "True", "False", "auto"]),
        ({"ordering": "bogus"}, ["ordering", "natural", "rcm"]),
    ],
)
def test_bad_solve_options_name_parameter_and_range(kw: dict, names: list[str]) -> None:
    lat = Lattice.cantilever(cells=2, section=(2, 2))
    with pytest.raises(ValueError) as info:
        solve_static(lat, TipLoad(force=(0, 1e-3, 0)), **kw)
    for word in names:
        assert word in str(info.value), f"{word!r} missing from {info.value!s}"


def test_tip_load_needs_cantilever() -> None:
    lat = Lattice(nodes=[[0, 0, 0], [1, 0, 0]], springs=[[0, 1]], stiffness=1.0,
                  fixed=[[True] * 3, [False, True, True]])
    with pytest.raises(ValueError, match="NodalLoad"):
        solve_static(lat, TipLoad(force=(1e-3, 0, 0)))


@pytest.mark.parametrize("kw, word", [
    ({"nodes": [[0, 0, 0]]}, "nodes"),
    ({"nodes": [[0, 0, 0], [1, 0, float("nan")]]}, "finite"),
    ({"springs": [[0, 2]]}, "springs"),
    ({"springs": [[1, 1]]}, "different"),
    ({"stiffness": 0.0}, "stiffness"),
    ({"stiffness": [-1.0]}, "stiffness"),
    ({"nodes": [[0, 0, 0], [0, 0, 0]], "springs": [[0, 1]]}, "rest length"),
    ({"family": [0, 1]}, "family"),
])
def test_general_constructor_validation(kw: dict, word: str) -> None:
    base = {"nodes": [[0, 0, 0], [1, 0, 0]], "springs": [[0, 1]], "stiffness": 1.0,
            "fixed": False}
    with pytest.raises(ValueError, match=word):
        Lattice(**{**base, **kw})
