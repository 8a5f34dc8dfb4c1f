"""Laws: linear, tabulated (monotone interpolation), and the refusal of a kinkable inverse."""

from __future__ import annotations

import numpy as np
import pytest

from rodlaw.rod import LinearLaw, NotInvertibleError, TabulatedLaw


def test_linear_law_round_trip() -> None:
    law = LinearLaw(1.25)
    k = np.linspace(-1, 1, 7)
    assert np.allclose(law.curvature(law.moment(k)), k, rtol=0, atol=1e-15)
    assert np.all(law.stiffness(k) == 1.25)


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf")])
def test_linear_law_rejects_bad_stiffness(bad: float) -> None:
    with pytest.raises(ValueError, match="EI"):
        LinearLaw(bad)


def test_tabulated_law_matches_a_smooth_law_and_inverts() -> None:
    # a stiffening law Q = k + k^3 / 3 sampled on 401 Chebyshev points: PCHIP error ~1e-7
    law = TabulatedLaw.from_callable(lambda k: k + k**3 / 3, (-2.0, 2.0))
    k = np.linspace(-1.9, 1.9, 57)
    assert np.allclose(law.moment(k), k + k**3 / 3, rtol=0, atol=1e-6)
    assert np.allclose(law.stiffness(k), 1 + k**2, rtol=0, atol=1e-3)
    # the inverse is the PCHIP of the swapped table: inverse to interpolation error (~1e-7)
    assert np.allclose(law.curvature(law.moment(k)), k, rtol=0, atol=1e-6)
    # linear extension beyond the table keeps it monotone and invertible
    assert law.moment(3.0) > law.moment(2.0)
    assert np.isclose(law.curvature(law.moment(3.0)), 3.0, atol=1e-9)


def test_kinkable_law_refuses_inverse_but_gives_moment() -> None:
    # Q rises then falls: no unique curvature(moment)
    k = np.linspace(0, 3, 31)
    law = TabulatedLaw(k, np.sin(k))
    assert np.isclose(law.moment(1.0), np.sin(1.0), atol=1e-4)
    with pytest.raises(NotInvertibleError, match="not monotone"):
        law.curvature(0.5)


@pytest.mark.parametrize(("kappa", "moment"), [([0.0], [0.0]), ([0, 0], [0, 1]),
                                               ([1, 0], [0, 1]), ([0, np.nan], [0, 1])])
def test_tabulated_law_bad_tables(kappa: list[float], moment: list[float]) -> None:
    with pytest.raises(ValueError, match="kappa"):
        TabulatedLaw(kappa, moment)
