"""The collocation Jacobian's banded LU and the linear laws' fast path in planar_sensitivity:
the same matrix and solves as the sparse form and the general law evaluation."""

from __future__ import annotations

import numpy as np

from rodlaw.rod import LinearLaw, PiecewiseLaw, SeparableLaw, TabulatedLaw
from rodlaw.rod.fields import PiecewiseField
from rodlaw.rod.forward import sensitivity


def _level(law, m, n=6):
    return sensitivity._Discrete(law, np.asarray(law.length * np.linspace(0, 1, m + 1)), n,
                                 -0.01, 0.02, 0.1)


def test_banded_lu_solves_the_sparse_jacobian() -> None:
    k = np.linspace(-1.0, 1.0, 9)
    tab = TabulatedLaw(k, 1.3 * k + 0.4 * k**3)  # a nonlinear law: the general path
    law = PiecewiseLaw(np.linspace(0.0, 7.0, 8), [tab, LinearLaw(0.8)] * 3 + [tab])
    level = _level(law, 7)
    theta = np.random.default_rng(2).normal(size=level.size) * 0.1
    a = level.jacobian(theta).toarray()
    b = np.random.default_rng(3).normal(size=(level.size, 4))
    x = level.factor(theta).solve(b)
    np.testing.assert_allclose(a @ x, b, rtol=0, atol=1e-10 * np.abs(a).max())
    np.testing.assert_allclose(level.factor(theta).solve(b[:, 0]), x[:, 0], rtol=1e-12)


def test_linear_fast_path_is_the_general_evaluation() -> None:
    ei = np.random.default_rng(1).uniform(0.5, 2.0, 7)
    edges = np.linspace(0.0, 7.0, 8)
    for law in (PiecewiseLaw.linear(edges, ei),
                SeparableLaw(PiecewiseField(edges, ei), LinearLaw(1.7))):
        level = _level(law, 7)
        assert level._linear is not None
        theta = np.random.default_rng(4).normal(size=level.size) * 0.1
        fast_r, fast_j = level.residual(theta), level.jacobian(theta).toarray()
        level._ei, level._linear = None, None  # the law's own moment and stiffness
        np.testing.assert_allclose(fast_r, level.residual(theta), rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(fast_j, level.jacobian(theta).toarray(), rtol=1e-13,
                                   atol=1e-12)
