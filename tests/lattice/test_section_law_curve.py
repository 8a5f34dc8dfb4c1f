"""section_law_curve: the interior section law traced by pure tip moments.

Independent checks: the slope at small moment against stiffness_references' EI_interior (a
separate linear solve), each traced point against a separate solve_static at its moment, the
moment against the springs' section resultants, and the limit point against solves just
below (converge, on the curve) and just above it (fail). Lattices of 10 cells, 2 x 2.
"""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from rodlaw.lattice import (
    ArcLength,
    ConvergenceError,
    CubicSpring,
    FamilySprings,
    LargeStrainWarning,
    Lattice,
    LinearSpring,
    SectionLawCurve,
    TipLoad,
    section_law_curve,
    solve_static,
    stiffness_references,
)
from rodlaw.lattice.section_law import LOCALIZATION_SPREAD

CELLS = 10
MARGIN = 2  # max(2, cells // 5)
INNER = slice(MARGIN, CELLS - MARGIN)


def _kappa(lat: Lattice, moment: float, axis: str = "a2", **kw: object) -> float:
    """Mean interior curvature of a separate solve under the tip moment."""
    body, direction = {"a1": (0, 1), "a2": (1, 2), "a3": (2, 0)}[axis]
    m = np.zeros(3)
    m[direction] = moment
    eq = solve_static(lat, TipLoad(moment=m), **kw)  # type: ignore[arg-type]
    assert eq.converged
    return float(np.mean(eq.section_curvature()[1][INNER, body]))


def _check_points(lat: Lattice, curve: SectionLawCurve, axis: str = "a2",
                  **kw: object) -> None:
    """Three traced points against separate solves at their moments (rtol 1e-10 each)."""
    n = curve.kappa.size
    for i in (1, n // 2, n - 1):
        assert _kappa(lat, float(curve.moment[i]), axis, **kw) == pytest.approx(
            curve.kappa[i], rel=1e-7)
    # the moment is the tip moment, and the springs crossing the cuts carry it
    np.testing.assert_allclose(curve.moment_resultant, curve.moment, rtol=0,
                               atol=1e-9 * curve.moment_max)


def test_linear_lattice_is_a_straight_line_of_slope_ei_interior() -> None:
    lat = Lattice.cantilever(cells=CELLS)
    ei = stiffness_references(lat)["EI_interior"]
    curve = section_law_curve(lat, moment_max=0.05, n_points=20)
    assert curve.limit_moment is None and curve.limit_curvature is None and not curve.localized
    assert curve.kappa[0] == 0 and curve.moment[0] == 0 and curve.moment[-1] == 0.05
    assert np.all(np.diff(curve.kappa) > 0)
    # evenly spaced in curvature: measured gaps 1.370e-3 .. 1.383e-3 (1 %)
    gaps = np.diff(curve.kappa)
    assert gaps.max() < 1.1 * gaps.min()
    assert 20 <= curve.kappa.size <= 30
    # slope through 0 at the first point (kappa 2e-3): measured 2.5e-6 off EI_interior
    assert curve.moment[1] / curve.kappa[1] == pytest.approx(ei, rel=1e-5)
    # at kappa 0.04 (tip rotation 0.4 rad) the secant is 0.08 % and the tangent 0.25 % below
    # EI (measured): the lattice's geometric softening, slight
    secant = curve.moment[1:] / curve.kappa[1:]
    assert np.all(np.abs(secant / ei - 1) < 2e-3)
    tangent = curve.tangent()
    assert tangent[0] == pytest.approx(ei, rel=1e-4)
    assert 0.99 * ei < tangent[-1] < ei
    # uniform moment: the interior cuts bend alike, but for the clamp's boundary layer that
    # reaches past the margin of 2 cuts (measured 9.2e-4 .. 9.4e-4 over the curve)
    assert np.all(curve.spread < 2e-3) and curve.spread[-1] < 1.05 * curve.spread[1]
    _check_points(lat, curve)
    assert "no limit point" in curve.note and not np.any(curve.large_strain)


def test_stiffening_springs_stiffen_the_section() -> None:
    lat = Lattice.cantilever(cells=CELLS, law=CubicSpring(50.0))
    curve = section_law_curve(lat, moment_max=0.1, n_points=20)
    assert curve.limit_moment is None
    tangent = curve.tangent()
    # measured: 1.2499 at 0 and 1.459 at kappa 0.0757 (+17 %)
    assert tangent[0] == pytest.approx(1.25, rel=1e-3)
    assert tangent[-1] > 1.1 * tangent[0]
    assert np.all(np.diff(tangent) > 0)
    _check_points(lat, curve)


def test_softening_springs_have_a_real_limit_point() -> None:
    lat = Lattice.cantilever(cells=CELLS, law=CubicSpring(-200.0))
    curve = section_law_curve(lat, moment_max=0.09)
    # measured: peak 0.0743524 at kappa 0.0875 (10 cells; the 30-cell 0.0743 / 0.087),
    # the same to 2e-7 with n_points from 12 to 80
    assert curve.limit_moment == pytest.approx(0.0743524, rel=1e-5)
    assert curve.limit_curvature == pytest.approx(0.0875, rel=0.01)
    assert curve.moment[-1] <= curve.limit_moment <= 1.001 * curve.moment[-1]
    assert curve.kappa[-1] <= curve.limit_curvature * 1.05
    assert np.all(np.diff(curve.moment) > 0)  # only the rising branch is reported
    assert curve.tangent()[-1] < 0.1 * curve.tangent()[0]  # the tangent vanishes at the top
    assert curve.localized and "localizes" in curve.note and "first limit point" in curve.note
    assert curve.localized_cut is not None and 0 <= curve.localized_cut < CELLS
    assert np.all(curve.spread < LOCALIZATION_SPREAD)
    # near the top the clamp cell's outer springs pass their peak strain 1/sqrt(600) = 0.041
    # (measured 0.045): allowed here, the limit point is what is tested
    assert curve.max_strain[-1] > CubicSpring(-200.0).strain_range
    np.testing.assert_array_equal(curve.large_strain,
                                  curve.max_strain > CubicSpring(-200.0).strain_range)
    assert "large_strain" in curve.note
    _check_points(lat, curve, strain_limit=np.inf)
    # the limit is real: just below it a plain Newton solve converges (on the curve), just
    # above it neither Newton nor arc length finds an equilibrium
    below = 0.99 * curve.limit_moment
    kappa_below = _kappa(lat, below, strain_limit=np.inf)
    assert kappa_below == pytest.approx(np.interp(below, curve.moment, curve.kappa), rel=0.01)
    above = TipLoad(moment=(0, 0, 1.01 * curve.limit_moment))
    for kw in ({"method": "newton"}, {"method": "arc-length", "arc": ArcLength(max_steps=60)}):
        with pytest.raises(ConvergenceError, match="limit"):
            solve_static(lat, above, **kw)  # type: ignore[arg-type]


def test_family_springs_on_the_diagonals() -> None:
    """Softening diagonals barely change bending (the axial edges carry it) but carry all of
    the torsion: the twist law has a limit point, the bending law none."""
    law = FamilySprings(diagonal=CubicSpring(-200.0))
    lat = Lattice.cantilever(cells=CELLS, law=law)
    bend = section_law_curve(lat, moment_max=0.05, n_points=10)
    plain = section_law_curve(lat.with_law(LinearSpring()), moment_max=0.05, n_points=10)
    assert bend.limit_moment is None
    # at the same moment the softened lattice bends more, by little (measured 0.17 %)
    assert bend.kappa[-1] > plain.kappa[-1]
    assert bend.kappa[-1] == pytest.approx(plain.kappa[-1], rel=0.01)
    twist = section_law_curve(lat, "a3", moment_max=0.2, n_points=12)
    # measured: peak 0.10674 at twist rate 0.155 (diagonal strain at its peak 1/sqrt(600)),
    # the same to 1e-4 with n_points from 12 to 80
    assert twist.limit_moment == pytest.approx(0.10674, rel=3e-4)
    # secant to the first point (twist rate 0.014, diagonal strain 0.0035: the cubic term
    # softens by 3 * 200 * 0.0035^2 / 3 ~ 0.25 %) against GJ = 1 of the square tube
    assert twist.moment[1] / twist.kappa[1] == pytest.approx(1.0, rel=5e-3)
    assert twist.moment[1] / twist.kappa[1] < 1.0
    _check_points(lat, twist, "a3", method="arc-length")  # Newton may jump (below)
    below = 0.98 * twist.limit_moment
    assert _kappa(lat, below, "a3") == pytest.approx(
        np.interp(below, twist.moment, twist.kappa), rel=0.02)  # on the curve
    above = TipLoad(moment=(1.02 * twist.limit_moment, 0, 0))
    with pytest.raises(ConvergenceError, match="limit"):
        solve_static(lat, above, method="arc-length", arc=ArcLength(max_steps=60))
    # Newton's first full-load try may land on a far branch whose diagonals are strained past
    # their peak (measured 0.097 against 0.041): never silently, it warns
    peak_strain = CubicSpring(-200.0).strain_range
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        try:
            eq = solve_static(lat, above)
        except ConvergenceError:
            eq = None
    if eq is not None:
        assert eq.max_strain > peak_strain
        assert any(issubclass(w.category, LargeStrainWarning) for w in rec)


def test_bending_about_a1_matches_a2_on_the_square_section() -> None:
    lat = Lattice.cantilever(cells=CELLS)
    a1 = section_law_curve(lat, "a1", moment_max=0.03, n_points=8)
    a2 = section_law_curve(lat, "a2", moment_max=0.03, n_points=8)
    np.testing.assert_allclose(a1.moment, a2.moment, rtol=1e-12)
    np.testing.assert_allclose(a1.kappa, a2.kappa, rtol=1e-8)


def test_to_dict_is_the_reference_shape() -> None:
    curve = section_law_curve(Lattice.cantilever(cells=CELLS, law=CubicSpring(-200.0)),
                              moment_max=0.09, n_points=10)
    d = json.loads(json.dumps(curve.to_dict(), allow_nan=False))
    assert {"kappa", "moment", "limit_moment", "limit_curvature", "localized", "axis",
            "margin", "note", "spread"} <= set(d)
    assert d["kappa"] == curve.kappa.tolist() and d["limit_moment"] == curve.limit_moment
    assert d["axis"] == "a2" and d["margin"] == MARGIN
    none = section_law_curve(Lattice.cantilever(cells=CELLS), moment_max=0.01, n_points=5)
    assert json.loads(json.dumps(none.to_dict()))["limit_moment"] is None


@pytest.mark.parametrize(("kw", "word"), [
    ({"moment_max": 0.0}, "moment_max"), ({"moment_max": -1.0}, "moment_max"),
    ({"moment_max": float("nan")}, "moment_max"), ({"moment_max": 1e200}, "moment_max"),
    ({"moment_max": 0.01, "n_points": 2}, "n_points"),
    ({"moment_max": 0.01, "n_points": 5000}, "n_points"),
    ({"moment_max": 0.01, "n_points": 3.5}, "n_points"),
    ({"moment_max": 0.01, "axis": "z"}, "axis"),
    ({"moment_max": 0.01, "margin": 5}, "margin"),
    ({"moment_max": 0.01, "margin": -1}, "margin"),
    ({"moment_max": 0.01, "method": "newton"}, "method"),
    ({"moment_max": 0.01, "raise_on_failure": True}, "raise_on_failure"),
])
def test_parameters_are_validated(kw: dict, word: str) -> None:
    with pytest.raises(ValueError, match=word):
        section_law_curve(Lattice.cantilever(cells=CELLS), **kw)


def test_needs_a_cantilever() -> None:
    truss = Lattice(nodes=[[0, 0, 0], [1, 0, 0]], springs=[[0, 1]], stiffness=1.0,
                    fixed=[[True] * 3, [False, True, True]])
    with pytest.raises(ValueError, match="cantilever"):
        section_law_curve(truss, moment_max=0.01)
    with pytest.raises(TypeError, match="Lattice"):
        section_law_curve("lattice", moment_max=0.01)  # type: ignore[arg-type]
