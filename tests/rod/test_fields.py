"""Laws that vary along s (rodlaw.rod.fields): values, conventions at a break, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from rodlaw.rod import (
    LinearLaw,
    PiecewiseField,
    PiecewiseLaw,
    Rod,
    SeparableLaw,
    SplineField,
    TabulatedLaw,
    check_law,
    is_field_law,
)

L = 30.0


def _softening() -> TabulatedLaw:
    k0 = 0.03
    return TabulatedLaw.from_callable(lambda k: 1.25 * (0.6 * k0 * np.tanh(k / k0) + 0.4 * k),
                                      (-0.6, 0.6), 401)


def test_piecewise_field_values_breaks_and_convention() -> None:
    values = np.random.default_rng(0).uniform(0.5, 2.0, 30)
    f = PiecewiseField.cells(values, L)
    assert f.length == L
    assert f.breaks == tuple(float(b) for b in np.arange(1.0, 30.0))
    mid = np.arange(30) + 0.5
    np.testing.assert_array_equal(f(mid), values)
    # a break belongs to the interval on its right; the tip to the last interval
    np.testing.assert_array_equal(f(np.arange(30.0)), values)
    assert f(np.array(L)) == values[-1]
    # an explicit interval is closed at both ends
    assert f(np.array(1.0), interval=0) == values[0]
    with pytest.raises(ValueError, match="s must be"):
        f(np.array([-1.0]))
    with pytest.raises(ValueError, match="s must be"):
        f(np.array([L + 1.0]))


def test_spline_field_interpolates_and_is_positive() -> None:
    s = np.linspace(0.0, L, 7)
    v = np.array([1.4, 0.8, 1.2, 0.7, 1.1, 0.9, 1.3])
    f = SplineField.from_values(s, v)
    assert f.breaks == ()
    assert f.length == L
    np.testing.assert_allclose(f(s), v, rtol=1e-13)
    lo, hi = f.range()
    dense = f(np.linspace(0.0, L, 20001))
    assert lo <= dense.min() + 1e-12 and hi >= dense.max() - 1e-12
    assert dense.min() - lo < 1e-6 and hi - dense.max() < 1e-6
    # the pure-float evaluator is the same polynomial
    fs = f.scalar()
    sv = np.linspace(0.0, L, 97)
    np.testing.assert_allclose([fs(x) for x in sv], f(sv), rtol=1e-14, atol=1e-14)


def test_separable_law() -> None:
    f = PiecewiseField.cells([0.7, 1.3, 1.0], 3.0)
    base = _softening()
    law = SeparableLaw(f, base)
    assert is_field_law(law) and not law.homogeneous
    assert law.breaks == (1.0, 2.0) and law.length == 3.0
    kappa = np.linspace(-0.2, 0.2, 11)
    s = np.array([[0.5], [1.0], [2.9]])  # broadcast (3, 1) x (11,)
    want = np.array([0.7, 1.3, 1.0])[:, None] * base.moment(kappa)[None, :]
    np.testing.assert_allclose(law.moment(kappa, s), want, rtol=1e-14)
    np.testing.assert_allclose(law.stiffness(kappa, s),
                               np.array([0.7, 1.3, 1.0])[:, None] * base.stiffness(kappa),
                               rtol=1e-14)
    # the inverse at fixed s is the base's inverse of the moment over the factor
    np.testing.assert_allclose(law.curvature(law.moment(kappa, s), s),
                               np.broadcast_to(base.curvature(base.moment(kappa)), (3, 11)),
                               rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(law.curvature(law.moment(kappa, s), s), np.broadcast_to(
        kappa, (3, 11)), atol=1e-6)  # the table's own inverse, not exact
    sec = law.at(1.0)  # right-continuous: the second interval
    np.testing.assert_allclose(sec.moment(kappa), 1.3 * base.moment(kappa), rtol=1e-14,
                               atol=1e-16)
    k0 = float(base.stiffness(np.zeros(1))[0])
    np.testing.assert_allclose(law.stiffness_range(), (0.7 * k0, 1.3 * k0), rtol=1e-14)
    lin = SeparableLaw(f, LinearLaw(2.0))
    assert isinstance(lin.at(2.5), LinearLaw) and lin.at(2.5).EI == 2.0


def test_piecewise_law() -> None:
    soft = _softening()
    laws = [LinearLaw(1.0), soft, LinearLaw(2.0), soft]
    law = PiecewiseLaw.cells(laws, 4.0)
    assert law.breaks == (1.0, 2.0, 3.0) and law.length == 4.0
    kappa = np.linspace(-0.1, 0.1, 5)
    for s, sec in ((0.0, laws[0]), (1.0, laws[1]), (2.5, laws[2]), (3.0, laws[3]),
                   (4.0, laws[3])):
        assert law.at(s) is sec
        np.testing.assert_allclose(law.moment(kappa, s), sec.moment(kappa), rtol=1e-14)
        np.testing.assert_allclose(law.stiffness(kappa, s), sec.stiffness(kappa), rtol=1e-14)
        q = sec.moment(kappa)
        np.testing.assert_allclose(law.curvature(q, s), sec.curvature(q), rtol=1e-14,
                                   atol=1e-15)
    # an explicit interval holds at its closing edge
    np.testing.assert_allclose(law.moment(kappa, 1.0, interval=0), kappa, rtol=1e-14)
    k0 = float(soft.stiffness(np.zeros(1))[0])
    np.testing.assert_allclose(law.stiffness_range(), (min(1.0, k0), max(2.0, k0)))
    lin = PiecewiseLaw.linear([0.0, 1.0, 3.0], [1.5, 0.5])
    np.testing.assert_array_equal(lin.moment(np.ones(4), np.array([0.0, 0.99, 1.0, 3.0])),
                                  [1.5, 1.5, 0.5, 0.5])


def test_field_laws_on_a_rod() -> None:
    law = PiecewiseLaw.linear(np.linspace(0.0, L, 31), np.full(30, 1.25))
    rod = Rod(L, bending=(law, law), torsion=SeparableLaw(PiecewiseField.cells([1.0], L),
                                                         LinearLaw(1.0)))
    assert check_law(law, "law", L) is law
    assert is_field_law(rod.bending[1]) and not is_field_law(LinearLaw(1.0))
    assert rod.length == L


@pytest.mark.parametrize(("make", "match"), [
    (lambda: PiecewiseField([0.0, 2.0, 1.0, 3.0], [1.0, 1.0, 1.0]), "edges must be strictly"),
    (lambda: PiecewiseField([1.0, 2.0], [1.0]), r"edges\[0\] must be 0"),
    (lambda: PiecewiseField([0.0, 1.0, np.nan], [1.0, 1.0]), "edges must be finite"),
    (lambda: PiecewiseField([0.0, 1.0, 2.0], [1.0, 0.0]), "values must be finite and > 0"),
    (lambda: PiecewiseField([0.0, 1.0, 2.0], [1.0, -1.0]), "values must be finite and > 0"),
    (lambda: PiecewiseField([0.0, 1.0, 2.0], [1.0, np.inf]), "values must be finite and > 0"),
    (lambda: PiecewiseField([0.0, 1.0, 2.0], [1.0]), r"values must have shape"),
    (lambda: PiecewiseLaw([0.0, 1.0, 0.5], [LinearLaw(1.0)] * 2), "edges must be strictly"),
    (lambda: PiecewiseLaw([0.0, 1.0, 2.0], [LinearLaw(1.0)]), "laws must be one law per"),
    (lambda: PiecewiseLaw.linear([0.0, 1.0, 2.0], [1.0, 0.0]), "stiffness must be finite"),
    (lambda: SplineField.from_values([0.0, 1.0, 2.0, 3.0, 4.0], [1.0, 0.1, -0.5, 0.1, 1.0]),
     "SplineField must be > 0"),
    (lambda: SplineField([0, 0, 0, 0, 1, 1, 1, 1], [1.0, -2.0, 1.0, 1.0]),
     "SplineField must be > 0"),
    (lambda: SeparableLaw(PiecewiseField.cells([1.0], 1.0),
                          PiecewiseLaw.linear([0.0, 1.0], [1.0])), "base must be a homogeneous"),
])
def test_bad_input_names_the_parameter(make, match) -> None:
    with pytest.raises(ValueError, match=match):
        make()


def test_spline_that_dips_between_positive_coefficients_is_caught() -> None:
    # positive at every knot value check grid but negative in between: found exactly
    t = [0, 0, 0, 0, 1, 2, 3, 3, 3, 3]
    with pytest.raises(ValueError, match="minimum is -"):
        SplineField(t, [1.0, 1.0, -1.2, -1.2, 1.0, 1.0])


@pytest.mark.parametrize("axis", ["bending[0] (about a1)", "bending[1] (about a2)",
                                  "torsion (about a3)"])
def test_rod_refuses_a_field_law_of_another_length(axis: str) -> None:
    short = PiecewiseLaw.linear(np.linspace(0.0, 29.0, 30), np.ones(29))
    laws = {"bending[0] (about a1)": LinearLaw(1.0), "bending[1] (about a2)": LinearLaw(1.0),
            "torsion (about a3)": LinearLaw(1.0)}
    laws[axis] = short
    with pytest.raises(ValueError, match=r"length 29\.0 differs from the rod's length 30") as e:
        Rod(L, bending=(laws["bending[0] (about a1)"], laws["bending[1] (about a2)"]),
            torsion=laws["torsion (about a3)"])
    assert axis in str(e.value)
    # within 1e-12 relative is the same length
    near = PiecewiseLaw.linear(np.linspace(0.0, L * (1 + 1e-13), 31), np.ones(30))
    Rod(L, bending=(near, near), torsion=near)
