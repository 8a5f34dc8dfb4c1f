"""planar_sensitivity: the exact Jacobian of the collocated centerline against finite
differences (of the same discrete solve, and of the shooting solver), a separable law, and
its input checks."""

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
    planar_sensitivity,
    solve_forward,
)

L = 2.0
EDGES = np.linspace(0.0, L, 7)
EI = 1.0 + 0.6 * np.random.default_rng(3).random(6)  # a random piecewise field
LOADS = [((0.3, 0.9, 0.0), (0.0, 0.0, 0.0)), ((-0.2, 0.4, 0.0), (0.0, 0.0, 0.8))]
S = np.linspace(0.0, L, 13)


class _Cubic:
    """Q = a kappa + b kappa^3 (curvature unused by the collocated solve)."""

    def __init__(self, a, b):
        self.a, self.b = a, b

    def moment(self, kappa):
        k = np.asarray(kappa, dtype=float)
        return self.a * k + self.b * k**3

    def stiffness(self, kappa):
        k = np.asarray(kappa, dtype=float)
        return self.a + 3 * self.b * k**2

    def curvature(self, moment):
        raise NotImplementedError


def _rod(law):
    return Rod(L, (law, law), LinearLaw(1.0))


def _central(positions, p, h):
    """Central differences of positions(p) in each log parameter."""
    cols = []
    for k in range(p.size):
        e = np.zeros(p.size)
        e[k] = h
        cols.append((positions(p + e) - positions(p - e)) / (2 * h))
    return np.stack(cols, axis=-1)


@pytest.mark.parametrize("load", LOADS)
def test_jacobian_matches_central_differences(load):
    force, moment = load
    sol, jac = planar_sensitivity(_rod(PiecewiseLaw.linear(EDGES, EI)), force, moment, S)
    assert jac.shape == (S.size, 3, EI.size)
    assert np.all(jac[:, 2, :] == 0)
    # the discrete solution, same resolution: exact derivative to the differences' error
    def discrete(p):
        law = PiecewiseLaw.linear(EDGES, np.exp(p))
        return planar_sensitivity(_rod(law), force, moment, S, nodes=sol.nodes,
                                  initial=sol)[0].positions
    fd = _central(discrete, np.log(EI), 1e-5)
    assert np.max(np.abs(fd - jac)) <= 1e-6 * np.max(np.abs(jac))
    # the continuous solution (shooting): equal to its discretization error
    def shooting(p):
        law = PiecewiseLaw.linear(EDGES, np.exp(p))
        return solve_forward(_rod(law), force, moment, stations=S, rtol=1e-12,
                             atol=1e-14).positions
    ref = shooting(np.log(EI))
    assert np.max(np.abs(sol.positions - ref)) <= 1e-9 * L
    fd_c = _central(shooting, np.log(EI), 1e-3)
    assert np.max(np.abs(fd_c - jac)) <= 1e-5 * np.max(np.abs(jac))


def test_homogeneous_column_is_the_sum_of_cells():
    force, moment = LOADS[1]
    _, cells = planar_sensitivity(_rod(PiecewiseLaw.linear(EDGES, np.full(6, 1.3))), force,
                                  moment, S)
    _, one = planar_sensitivity(_rod(LinearLaw(1.3)), force, moment, S)
    assert one.shape == (S.size, 3, 1)
    assert np.max(np.abs(cells.sum(axis=2) - one[:, :, 0])) <= 1e-8 * np.max(np.abs(one))


def test_separable_law_parameters_are_the_field_values():
    force, moment = LOADS[0]
    field = PiecewiseField(EDGES, EI / 2.0)
    _, sep = planar_sensitivity(_rod(SeparableLaw(field, LinearLaw(2.0))), force, moment, S)
    _, pw = planar_sensitivity(_rod(PiecewiseLaw.linear(EDGES, EI)), force, moment, S)
    assert np.max(np.abs(sep - pw)) <= 1e-8 * np.max(np.abs(pw))
    # a nonlinear (stiffening, smooth) base against central differences
    base = _Cubic(1.2, 0.05)
    sol, jac = planar_sensitivity(_rod(SeparableLaw(field, base)), force, moment, S)

    def positions(p):
        law = SeparableLaw(PiecewiseField(EDGES, np.exp(p)), base)
        return planar_sensitivity(_rod(law), force, moment, S, nodes=sol.nodes,
                                  initial=sol)[0].positions

    fd = _central(positions, np.log(EI / 2.0), 1e-5)
    assert np.max(np.abs(fd - jac)) <= 1e-6 * np.max(np.abs(jac))


def test_bad_input_raises():
    rod = _rod(PiecewiseLaw.linear(EDGES, EI))
    with pytest.raises(ValueError, match="x-y plane"):
        planar_sensitivity(rod, (0.0, 0.0, 0.5), (0.0, 0.0, 0.0), S)
    with pytest.raises(ValueError, match="x-y plane"):
        planar_sensitivity(rod, (0.0, 0.5, 0.0), (0.1, 0.0, 0.0), S)
    with pytest.raises(ValueError, match=r"in \[0, L\]"):
        planar_sensitivity(rod, (0.0, 0.5, 0.0), (0.0, 0.0, 0.0), [0.0, 2 * L])
    spline = SeparableLaw(SplineField.from_values(np.linspace(0, L, 5), np.ones(5)),
                          LinearLaw(1.0))
    with pytest.raises(ValueError, match="PiecewiseField"):
        planar_sensitivity(_rod(spline), (0.0, 0.5, 0.0), (0.0, 0.0, 0.0), S)
    with pytest.raises(ValueError, match="nodes"):
        planar_sensitivity(rod, (0.0, 0.5, 0.0), (0.0, 0.0, 0.0), S, nodes=2)
