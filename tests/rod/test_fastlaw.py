"""The solvers' scalar law inverses (rodlaw.rod.fastlaw): exact where they can be, checked
Hermite tables otherwise, with nodes at a law's declared breakpoints."""

from __future__ import annotations

import numpy as np
import pytest

from rodlaw.rod import LinearLaw, TabulatedLaw
from rodlaw.rod.fastlaw import scalar_inverse


class JoinedLaw:
    """Stiffening cubic on |kappa| <= a, continued linearly (C1 at +-a: a jump in Q'')."""

    def __init__(self, a: float = 0.3, declare: bool = True) -> None:
        self.a = a
        if declare:
            self.breakpoints = (-a, a)

    def moment(self, kappa: np.ndarray) -> np.ndarray:
        k = np.asarray(kappa, dtype=float)
        a = self.a
        kc = np.clip(k, -a, a)
        return kc + kc**3 + (1 + 3 * a * a) * (k - kc)

    def stiffness(self, kappa: np.ndarray) -> np.ndarray:
        k = np.asarray(kappa, dtype=float)
        return np.where(np.abs(k) <= self.a, 1 + 3 * k * k, 1 + 3 * self.a**2)

    def curvature(self, moment: np.ndarray) -> np.ndarray:
        q = np.asarray(moment, dtype=float)
        out = np.empty_like(q)
        for i, qi in np.ndenumerate(q):  # reference inverse: bisection (tests only)
            lo, hi = -10.0, 10.0
            for _ in range(200):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if self.moment(mid) < qi else (lo, mid)
            out[i] = 0.5 * (lo + hi)
        return out


def test_linear_and_tabulated_laws_are_exact() -> None:
    lin = scalar_inverse(LinearLaw(2.0), 1.0, 1e-12)
    assert lin.error == 0 and lin.kappa(0.7) == pytest.approx(0.35, rel=1e-15)
    tab = TabulatedLaw(np.linspace(-1, 1, 21), np.sinh(np.linspace(-1, 1, 21)))
    inv = scalar_inverse(tab, 1.0, 1e-12)
    q = np.linspace(-1, 1, 7)
    assert np.allclose([inv.kappa(v) for v in q], tab.curvature(q), atol=1e-14)


@pytest.mark.parametrize("tol", [1e-6, 1e-9])
def test_breakpoints_are_nodes_of_the_table(tol: float) -> None:
    declared = scalar_inverse(JoinedLaw(declare=True), 1.5, tol)
    blind = scalar_inverse(JoinedLaw(declare=False), 1.5, tol)
    assert declared.error <= tol and blind.error <= tol
    # the join costs the blind table an O(h^2) error: far more nodes for the same tolerance
    assert declared.nodes * 4 < blind.nodes
    law = JoinedLaw()
    q = np.linspace(-1.5, 1.5, 41)
    k = law.curvature(q)
    got = np.array([declared.kappa(v) for v in q])
    assert np.max(np.abs(got - k)) <= 2 * tol
    kd = np.array([declared.kappa_d(v)[1] for v in q])
    assert np.allclose(kd, 1 / law.stiffness(k), rtol=1e-4)
