"""identifiability_from_shapes: what the calibration centerlines determine of a stiffness field.

Checked against independent formulations and closed forms:

- the stacked Jacobian against central differences of the shooting solver (another
  formulation than the collocation the sensitivities come from);
- a homogeneous linear rod under a pure tip moment: the tip's sensitivity to the log stiffness
  of cell ``[a, b]`` in closed form, ``dx = (sin kb - sin ka) / k - (b - a) cos kL``,
  ``dy = (cos ka - cos kb) / k - (b - a) sin kL`` (k = M / EI);
- the structure: cell-to-cell alternation is the direction the centerlines see least; adding a
  load can only add information (singular values of a stacked matrix interlace), and a pure
  moment identifies the cells near the free end that a tip shear leaves unidentified;
- a cell-type basis: the band of each type is the band of a 1-parameter fit when the others
  are known exactly (a closed form of the linearized covariance);
- the tabulation of a law per cell: exact reduction of linear tables, small table error
  otherwise.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from rodlaw.core import json_ready
from rodlaw.estimators import ShapeIdentifiability, identifiability_from_shapes
from rodlaw.rod import (
    LinearLaw,
    PiecewiseLaw,
    Rod,
    SeparableLaw,
    SplineField,
    TabulatedLaw,
    solve_forward,
)

L = 12.0
M_CELLS = 12
STATIONS = np.linspace(0.0, L, M_CELLS + 1)
#: a tip shear, a pure moment, a force with a counter-moment (the study's three kinds)
LOADS = [((0.0, 0.012, 0.0), (0.0, 0.0, 0.0)), ((0.0, 0.0, 0.0), (0.0, 0.0, 0.05)),
         ((-0.003, 0.006, 0.0), (0.0, 0.0, -0.03))]


def two_type_law(m: int = M_CELLS, length: float = L, seed: int = 3) -> PiecewiseLaw:
    ei = 1.25 * np.random.default_rng(seed).choice([0.8, 1.2], m)
    return PiecewiseLaw.linear(np.linspace(0.0, length, m + 1), ei)


def test_jacobian_matches_central_differences_of_the_shooting_solver() -> None:
    m, length = 5, 5.0
    ei = np.array([1.0, 1.4, 0.8, 1.2, 0.9])
    edges = np.linspace(0.0, length, m + 1)
    s = np.linspace(0.0, length, 11)  # stations inside the cells too
    loads = [((-0.01, 0.04, 0.0), (0.0, 0.0, 0.05)), ((0.0, 0.0, 0.0), (0.0, 0.0, 0.2))]
    res = identifiability_from_shapes(PiecewiseLaw.linear(edges, ei), loads, s, length=length,
                                noise=1e-3, candidate_loads=(), tol=1e-11)

    def positions(p: np.ndarray) -> np.ndarray:
        law = PiecewiseLaw.linear(edges, ei * np.exp(p))
        rod = Rod(length=length, bending=(law, law), torsion=LinearLaw(1.0))
        return np.concatenate([
            np.asarray(solve_forward(rod, force=f, moment=mo, method="shooting", rtol=1e-12,
                                     atol=1e-14, stations=s).positions)[:, :2].ravel()
            for f, mo in loads])

    h = 1e-4  # central differences: truncation ~h^2 |d3 r| ~1e-8, round-off ~1e-12 / h
    eye = np.eye(m)
    fd = np.column_stack([(positions(h * eye[j]) - positions(-h * eye[j])) / (2 * h)
                          for j in range(m)])
    assert res.jacobian.shape == fd.shape
    np.testing.assert_allclose(res.jacobian, fd, rtol=0, atol=1e-5 * np.max(np.abs(fd)))


def test_tip_sensitivity_of_a_pure_moment_has_a_closed_form() -> None:
    ei, mz, m = 1.25, 0.05, M_CELLS
    law = LinearLaw(ei)  # homogeneous: split into n_cells equal cells
    res = identifiability_from_shapes(law, [((0, 0, 0), (0, 0, mz))], STATIONS, length=L,
                                noise=1e-3, n_cells=m, candidate_loads=(), tol=1e-11)
    k = mz / ei
    a, b = STATIONS[:-1], STATIONS[1:]
    dx = (np.sin(k * b) - np.sin(k * a)) / k - (b - a) * np.cos(k * L)
    dy = (np.cos(k * a) - np.cos(k * b)) / k - (b - a) * np.sin(k * L)
    tip = res.jacobian.reshape(STATIONS.size, 2, m)[-1]  # rows: stations x (x, y)
    scale = float(np.max(np.abs(np.r_[dx, dy])))
    np.testing.assert_allclose(tip[0], dx, rtol=0, atol=1e-8 * scale)
    np.testing.assert_allclose(tip[1], dy, rtol=0, atol=1e-8 * scale)
    # the clamp station does not move
    np.testing.assert_allclose(res.jacobian.reshape(STATIONS.size, 2, m)[0], 0.0, rtol=0,
                               atol=1e-12 * scale)


def test_cell_to_cell_alternation_is_the_weakest_direction() -> None:
    res = identifiability_from_shapes(two_type_law(), LOADS, STATIONS, length=L, noise=1e-3,
                                candidate_loads=())
    m = M_CELLS
    checker = (-1.0) ** np.arange(m) / math.sqrt(m)
    smooth = [np.ones(m) / math.sqrt(m), np.linspace(-1.0, 1.0, m)]
    # a centerline is a double integral of q / EI: alternation averages out, cell by cell
    assert res.weakest_checkerboard > 0.7
    seen = [np.linalg.norm(res.jacobian @ (v / np.linalg.norm(v))) for v in smooth]
    assert np.linalg.norm(res.jacobian @ checker) < 0.2 * min(seen)
    # and the singular values span orders of magnitude (ill-conditioned, not rank deficient)
    assert 100 < res.condition_number < 1e8
    assert res.singular_values[0] == pytest.approx(
        np.linalg.svd(res.jacobian / L, compute_uv=False)[0], rel=1e-12)


def test_a_pure_moment_identifies_the_cells_a_tip_shear_leaves_out() -> None:
    law = two_type_law()
    shear = identifiability_from_shapes(law, LOADS[:1], STATIONS, length=L, noise=1e-3)
    both = identifiability_from_shapes(law, LOADS[:2], STATIONS, length=L, noise=1e-3,
                                 candidate_loads=())
    # under a tip shear q -> 0 at the free end: the last cells are not identified
    assert not shear.identified[-1]
    assert shear.log_half_width[-1] > shear.log_half_width[0]
    # more rows never lose information (interlacing): every band shrinks or stays
    assert np.all(both.log_half_width <= shear.log_half_width + 1e-12)
    assert both.n_identified >= shear.n_identified
    assert both.identified.sum() > shear.identified.sum()
    # the advice ranks the candidates by what they add, and names a load
    best = shear.best_candidate
    assert best is not None and best.name in shear.advice
    assert best.n_cells_identified >= max(c.n_cells_identified or 0 for c in shear.candidates)
    assert best.n_cells_identified > shear.identified.sum()


def test_a_type_basis_gives_the_band_of_one_stiffness_per_type() -> None:
    law = two_type_law()
    ei = np.asarray(law.stiffness(np.zeros(M_CELLS), STATIONS[:-1] + 0.5))
    labels = np.where(ei > 1.25, "G", "A")
    basis = np.column_stack([labels == "A", labels == "G"]).astype(float)
    res = identifiability_from_shapes(law, LOADS, STATIONS, length=L, noise=1e-3, basis=basis,
                                labels=["A", "G"], candidate_loads=())
    cells = identifiability_from_shapes(law, LOADS, STATIONS, length=L, noise=1e-3,
                                  candidate_loads=())
    assert res.parameterization == "basis" and res.n_parameters == 2
    # closed form of the linearized covariance in the basis: sigma^2 (B^T J^T J B)^-1
    Jb = cells.jacobian @ basis
    cov = 1e-6 * np.linalg.inv(Jb.T @ Jb)
    z = 1.959963984540054
    expect = z * np.sqrt(np.diag(basis @ cov @ basis.T))
    np.testing.assert_allclose(res.log_half_width, expect, rtol=1e-9)
    assert res.identified.all() and res.n_identified == 2
    # pooling cells of a type narrows every cell's band
    assert np.all(res.log_half_width < cells.log_half_width)
    # the per-cell analysis is reported with it
    assert res.cell_condition_number == pytest.approx(cells.condition_number, rel=1e-9)


def test_sigma_is_the_larger_of_noise_and_the_fitted_shapes_residual() -> None:
    law = two_type_law()
    rod = Rod(length=L, bending=(law, law), torsion=LinearLaw(1.0))
    exact = [np.asarray(solve_forward(rod, force=f, moment=mo, stations=STATIONS).positions)
             for f, mo in LOADS]
    offset = 2e-3  # a model error: every measured y off by this (clamp station exact)
    shapes = [p + np.r_[0.0, 0.0, 0.0] for p in exact]
    for p in shapes:
        p[1:, 1] += offset
    res = identifiability_from_shapes(law, LOADS, STATIONS, length=L, noise=1e-4, shapes=shapes,
                                candidate_loads=())
    # RMS per coordinate over the x and y of the stations s > 0: offset / sqrt(2)
    assert res.model_error == pytest.approx(offset / math.sqrt(2), rel=1e-3)
    assert res.sigma == res.model_error
    quiet = identifiability_from_shapes(law, LOADS, STATIONS, length=L, noise=1e-2, shapes=exact,
                                  candidate_loads=())
    assert quiet.sigma == 1e-2 and quiet.model_error < 1e-6
    # bands scale with sigma (linearized)
    low = identifiability_from_shapes(law, LOADS, STATIONS, length=L, noise=1e-4,
                                candidate_loads=())
    cap = math.log(1e6)
    ok = (quiet.log_half_width < cap) & (low.log_half_width < cap)
    np.testing.assert_allclose(quiet.log_half_width[ok], 100 * low.log_half_width[ok],
                               rtol=1e-6)


def test_tables_reduce_exactly_when_linear_and_approximate_a_nonlinear_law() -> None:
    m = 6
    edges = np.linspace(0.0, 6.0, m + 1)
    s = np.linspace(0.0, 6.0, m + 1)
    ei = np.array([1.0, 1.3, 0.8, 1.1, 0.9, 1.2])
    loads = LOADS[:2]
    linear = identifiability_from_shapes(PiecewiseLaw.linear(edges, ei), loads, s, length=6.0,
                                   noise=1e-3, candidate_loads=())
    k = np.linspace(-1.0, 1.0, 41)
    as_tables = PiecewiseLaw(edges, [TabulatedLaw(k, e * k) for e in ei])
    red = identifiability_from_shapes(as_tables, loads, s, length=6.0, noise=1e-3, tabulate=65,
                                candidate_loads=())
    assert red.tabulated == "linear"
    np.testing.assert_allclose(red.jacobian, linear.jacobian, rtol=0,
                               atol=1e-8 * np.max(np.abs(linear.jacobian)))
    # a stiffening law that differs from cell to cell (not one law times a factor)
    cubic = PiecewiseLaw(edges, [TabulatedLaw(k, e * k + (j + 1) * 0.5 * k**3)
                                 for j, e in enumerate(ei)])
    full = identifiability_from_shapes(cubic, loads, s, length=6.0, noise=1e-3, candidate_loads=())
    tab = identifiability_from_shapes(cubic, loads, s, length=6.0, noise=1e-3, tabulate=257,
                                candidate_loads=(), advise="fast")
    assert tab.tabulated == "tables" and tab.advice_skipped
    np.testing.assert_allclose(tab.jacobian, full.jacobian, rtol=0,
                               atol=1e-3 * np.max(np.abs(full.jacobian)))


def test_to_dict_is_json_ready_and_names_the_best_load() -> None:
    res = identifiability_from_shapes(two_type_law(), LOADS[:1], STATIONS, length=L, noise=1e-3)
    assert isinstance(res, ShapeIdentifiability)
    d = res.to_dict()
    json.dumps(json_ready(d), allow_nan=False)
    assert d["best_candidate"] == res.candidates[0].name
    assert len(d["band"]) == M_CELLS and d["not_identified"] == res.not_identified
    assert {c["name"] for c in d["candidates"]} == {
        "pure tip moment", "tip shear of the opposite sign", "tip force with a counter-moment"}
    # the default candidates reach the calibration's largest bending moment
    moment = next(c for c in d["candidates"] if c["name"] == "pure tip moment")["moment"][2]
    assert 0.5 * 0.012 * L < abs(moment) <= 0.012 * L


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"loads": [((0, 0.01, 0.001), (0, 0, 0))]}, r"loads\[0\] is out of the x-y plane.*planar"),
    ({"loads": [((0, 0.01, 0), (0.01, 0, 0))]}, r"planar only"),
    ({"loads": [{"force": (0, 0.01, 0), "follower": True}]}, r"follower"),
    ({"loads": []}, r"at least one"),
    ({"noise": -1.0}, r"noise must be a finite number >= 0"),
    ({"noise": 0.0}, r"noise > 0"),
    ({"length": 0.0}, r"length must be a finite number > 0"),
    ({"stations": [0.0, 13.0]}, r"stations must be .* \[0, L\]"),
    ({"basis": np.ones((3, 1))}, r"basis must be .* = \(12, p >= 1\)"),
    ({"level": 1.0}, r"level must be a number in \(0, 1\)"),
    ({"identify_factor": 1.0}, r"identify_factor must be a finite number > 1"),
    ({"n_cells": 5}, r"n_cells = 5: every interval edge"),
    ({"advise": "sometimes"}, r"advise must be"),
    ({"tabulate": 3}, r"tabulate must be"),
    ({"shapes": [np.zeros((3, 2))]}, r"shapes\[0\] must be a finite array of shape"),
    ({"candidate_loads": [((0, 0, 0.1), (0, 0, 0))]}, r"candidate_loads\[0\] is out of"),
])
def test_bad_input_names_the_parameter(kwargs: dict, match: str) -> None:
    args = {"loads": LOADS[:1], "stations": STATIONS, "length": L, "noise": 1e-3}
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        identifiability_from_shapes(two_type_law(), args.pop("loads"), args.pop("stations"), **args)


def test_a_law_not_constant_on_cells_is_refused() -> None:
    field = SplineField.from_values(np.linspace(0, L, 7), np.linspace(1.0, 1.5, 7))
    with pytest.raises(ValueError, match="constant along s on each cell"):
        identifiability_from_shapes(SeparableLaw(field, LinearLaw(1.0)), LOADS[:1], STATIONS,
                              length=L, noise=1e-3)
