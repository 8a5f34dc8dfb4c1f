"""Spring laws: tension = d energy / d stretch, dtension = d tension / d stretch; law checks."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rodlaw.lattice import CubicSpring, Lattice, LinearSpring, SpringLaw, TipLoad, solve_static
from rodlaw.lattice.springs import check_spring_law, spring_law_from_dict

LAWS = [LinearSpring(), CubicSpring(beta=0.5), CubicSpring(beta=-0.5)]
STRETCH = st.floats(min_value=0.5, max_value=1.5, allow_nan=False)
STEP = 1e-6


def central(f, x: float) -> float:
    return float((f(np.array([x + STEP])) - f(np.array([x - STEP])))[0] / (2 * STEP))


@pytest.mark.parametrize("law", LAWS, ids=repr)
@settings(database=None, max_examples=60, deadline=None)
@given(stretch=STRETCH)
def test_tension_is_energy_derivative(law: SpringLaw, stretch: float) -> None:
    # central difference, h = 1e-6 on O(1) smooth functions: truncation ~1e-12, round-off ~1e-10
    assert central(law.energy, stretch) == pytest.approx(
        float(law.tension(np.array([stretch]))[0]), abs=1e-8)


@pytest.mark.parametrize("law", LAWS, ids=repr)
@settings(database=None, max_examples=60, deadline=None)
@given(stretch=STRETCH)
def test_dtension_is_tension_derivative(law: SpringLaw, stretch: float) -> None:
    # same finite-difference error budget as above
    assert central(law.tension, stretch) == pytest.approx(
        float(law.dtension(np.array([stretch]))[0]), abs=1e-8)


@pytest.mark.parametrize("law", LAWS, ids=repr)
def test_rest_state_and_vectorization(law: SpringLaw) -> None:
    lam = np.linspace(0.5, 1.5, 11)
    for fn in (law.tension, law.dtension, law.energy):
        assert fn(lam).shape == lam.shape
    # polynomials in (stretch - 1) at stretch = 1: exact
    assert law.tension(np.ones(1))[0] == 0.0
    assert law.energy(np.ones(1))[0] == 0.0
    assert law.dtension(np.ones(1))[0] == 1.0
    assert check_spring_law(law) is law
    assert spring_law_from_dict(law.to_dict()) == law


def test_cubic_law_values() -> None:
    law = CubicSpring(beta=-0.5)
    e = np.array([-0.2, 0.3])
    # closed form T = e + beta e^3, evaluated the same way: round-off
    np.testing.assert_allclose(law.tension(1 + e), e - 0.5 * e**3, rtol=1e-14)
    # softening peak at e = 1/sqrt(3 |beta|): dtension vanishes there (round-off)
    assert abs(law.dtension(np.array([1 + 1 / np.sqrt(1.5)]))[0]) < 1e-14
    with pytest.raises(ValueError, match="beta"):
        CubicSpring(beta=float("nan"))


class _NoEnergy:
    def tension(self, s):
        return s - 1.0

    def dtension(self, s):
        return np.ones_like(s)


class _PreTensioned(_NoEnergy):
    def tension(self, s):
        return s - 0.9

    def energy(self, s):
        return 0.5 * (s - 0.9) ** 2


class _Slack(_NoEnergy):
    def __init__(self, k0: float) -> None:
        self.k0 = k0

    def tension(self, s):
        return self.k0 * (s - 1.0) + (s - 1.0) ** 3

    def dtension(self, s):
        return self.k0 + 3 * (s - 1.0) ** 2

    def energy(self, s):
        return 0.5 * self.k0 * (s - 1.0) ** 2 + 0.25 * (s - 1.0) ** 4


def test_check_spring_law_rejects_bad_laws() -> None:
    with pytest.raises(TypeError, match="energy"):
        check_spring_law(_NoEnergy())
    with pytest.raises(ValueError, match=r"tension\(1\.0\) must be 0"):
        check_spring_law(_PreTensioned())
    for k0 in (0.0, -1.0):
        with pytest.raises(ValueError, match=r"dtension\(1\.0\) must be > 0"):
            check_spring_law(_Slack(k0))
    assert isinstance(check_spring_law(_Slack(2.0)), _Slack)


def test_lattice_rejects_bad_law() -> None:
    with pytest.raises(TypeError, match="energy"):
        Lattice.cantilever(cells=2, law=_NoEnergy())
    with pytest.raises(ValueError, match="tension"):
        Lattice.cantilever(cells=2).with_law(_PreTensioned())


class _MyLinear:
    """A user law following the protocol (not a built-in)."""

    def tension(self, s):
        return s - 1.0

    def dtension(self, s):
        return np.ones_like(s)

    def energy(self, s):
        return 0.5 * (s - 1.0) ** 2


def test_custom_law_solves_like_builtin() -> None:
    lat = Lattice.cantilever(cells=6, section=(2, 2))
    load = TipLoad(force=(0.0, 0.01, 0.0))
    a = solve_static(lat, load)
    b = solve_static(lat.with_law(_MyLinear()), load)
    # identical arithmetic on both paths; both converged to rtol 1e-10: agree far below 1e-10
    np.testing.assert_allclose(b.positions, a.positions, rtol=0, atol=1e-10)
    stiff = solve_static(lat.with_law(CubicSpring(beta=5.0)), TipLoad(force=(0.5, 0.0, 0.0)))
    soft = solve_static(lat.with_law(CubicSpring(beta=-0.5)), TipLoad(force=(0.5, 0.0, 0.0)))
    lin = solve_static(lat, TipLoad(force=(0.5, 0.0, 0.0)))
    # stiffening springs stretch less, softening ones more (strict ordering)
    assert stiff.tip_displacement[0] < lin.tip_displacement[0] < soft.tip_displacement[0]
