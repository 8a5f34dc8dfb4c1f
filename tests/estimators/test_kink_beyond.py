"""A fitted law whose stiffness falls toward a maximum just beyond its data continues
through it (``FittedLaw.kink_beyond``), and only then: a saturating or linear law keeps its
linear extension."""

from __future__ import annotations

import numpy as np
import pytest

from rodlaw.estimators import create
from rodlaw.estimators.law import PEAK_REACH
from rodlaw.rod import LinearLaw, MomentLimitError, NotInvertibleError, Rod, solve_forward

EI, K0 = 1.25, 0.08


def _fit(law, kmax, name="polynomial"):
    s = np.linspace(0.0, 30.0, 31)
    k = np.concatenate([kmax * f * (1 - 0.3 * s / 30) for f in (0.4, 0.7, 1.0)])
    g = np.repeat(np.arange(3), s.size)
    return create(name).fit(k, law(k), groups=g).to_law()


def _cubic(k):  # maximum 2 EI K0 / 3 at K0
    return EI * (k - k**3 / (3 * K0**2))


@pytest.mark.parametrize("name", ["polynomial", "spline"])
def test_a_maximum_just_beyond_the_data_is_kept(name):
    law = _fit(_cubic, 0.95 * K0, name)  # the data stop 5% before the peak
    assert law.kink_beyond and not law.monotone
    (kp, qp), *_ = sorted(law.peaks)[-1:]
    assert kp == pytest.approx(K0, rel=0.02)
    assert qp == pytest.approx(2 * EI * K0 / 3, rel=0.005)
    with pytest.raises(NotInvertibleError, match="maximum of the moment just beyond"):
        law.curvature(np.array([0.01]))
    rod = Rod(30.0, (law, law), LinearLaw(1.0))
    below = solve_forward(rod, moment=(0.0, 0.0, 0.95 * qp), stations=np.linspace(0, 30, 7))
    assert below.converged and below.method == "collocation"
    with pytest.raises(MomentLimitError) as exc:
        solve_forward(rod, moment=(0.0, 0.0, 1.02 * qp), stations=np.linspace(0, 30, 7))
    assert exc.value.limit_moment == pytest.approx(qp, rel=1e-6)


def test_far_from_a_maximum_or_saturating_the_extension_stays_linear():
    far = _fit(_cubic, 0.5 * K0)  # the stiffness has not fallen by half at the data's end
    assert not far.kink_beyond and far.monotone
    tanh = _fit(lambda k: EI * 0.05 * np.tanh(k / 0.05), 0.1)  # saturates: no maximum
    assert not tanh.kink_beyond and tanh.monotone
    lin = _fit(lambda k: EI * k, 0.1)
    assert not lin.kink_beyond
    assert PEAK_REACH == pytest.approx(0.1)
