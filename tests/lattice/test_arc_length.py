"""Arc-length continuation through a real limit point: the shallow two-bar (von Mises) truss.

Supports at (-a, 0, 0) and (a, 0, 0), apex at (0, h, 0), two linear springs of stiffness k. A
downward force P on the apex, apex height h - w. With L(w) = sqrt(a^2 + (h - w)^2) and
L0 = L(0), vertical equilibrium of the apex gives

    P(w) = 2 k (L0 - L(w)) (h - w) / L(w),

which rises to the limit load P_lim at L = (L0 a^2)^(1/3), falls to zero at w = h (flat), is
negative until w = 2h (the mirror image), and grows without bound beyond: for P* > P_lim the
only equilibria lie past snap-through, at w > 2h.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

from rodlaw.lattice import (
    ArcLength,
    ConvergenceError,
    CubicSpring,
    Equilibrium,
    Lattice,
    NodalLoad,
    solve_static,
)

A, H, K = 1.0, 0.2, 1.0
L0 = float(np.hypot(A, H))
L_LIM = (L0 * A * A) ** (1 / 3)
P_LIM = 2 * K * (L0 / L_LIM - 1) * np.sqrt(L_LIM**2 - A**2)
W_LIM = H - np.sqrt(L_LIM**2 - A**2)


def closed_form(w: np.ndarray) -> np.ndarray:
    length = np.hypot(A, H - w)
    return 2 * K * (L0 - length) * (H - w) / length


def truss(apex_free: tuple[int, ...] = (1,)) -> Lattice:
    nodes = [[-A, 0.0, 0.0], [A, 0.0, 0.0], [0.0, H, 0.0]]
    fixed = np.ones((3, 3), dtype=bool)  # supports fixed, z fixed everywhere
    fixed[2, list(apex_free)] = False
    return Lattice(nodes=nodes, springs=[[0, 2], [1, 2]], stiffness=[K, K], fixed=fixed)


def load(p: float) -> NodalLoad:
    return NodalLoad(nodes=[2], forces=[[0.0, -p, 0.0]])


def deflection(positions: np.ndarray) -> np.ndarray:
    """w of the apex from node positions (..., 3 nodes, 3)."""
    return H - positions[..., 2, 1]


def assert_on_closed_form(eq: Equilibrium, p_target: float) -> None:
    w = deflection(eq.path_positions)
    # every converged point is an equilibrium at rtol 1e-10: on the curve to ~1e-12 of P_lim
    np.testing.assert_allclose(eq.path_factors * p_target, closed_form(w), rtol=0,
                               atol=1e-8 * P_LIM)
    np.testing.assert_allclose(eq.path_positions[:, 2, [0, 2]], 0.0, atol=1e-12)  # symmetric


def test_closed_form_limit_load() -> None:
    w = np.linspace(0, 2 * H, 200_001)
    # the analytic maximum is the maximum over a fine grid (grid spacing 2e-6 -> ~1e-12)
    assert np.max(closed_form(w)) == pytest.approx(P_LIM, rel=1e-9)
    assert closed_form(np.array([W_LIM]))[0] == pytest.approx(P_LIM, rel=1e-14)
    assert closed_form(np.array([H, 2 * H])) == pytest.approx([0.0, 0.0], abs=1e-15)


@pytest.mark.parametrize("apex_free", [(1,), (0, 1)], ids=["y-only", "x-and-y"])
def test_below_limit_load(apex_free) -> None:
    lat = truss(apex_free)
    p = 0.5 * P_LIM
    eq = solve_static(lat, load(p), method="arc-length")
    assert eq.converged and eq.stable is True and eq.info["limit_points"] == []
    assert_on_closed_form(eq, p)
    w = deflection(eq.positions)
    w_exact = brentq(lambda x: closed_form(np.array([x]))[0] - p, 0, W_LIM, xtol=1e-15)
    assert w == pytest.approx(w_exact, rel=1e-10)  # converged at rtol 1e-10 on a 1-dof curve
    newton = solve_static(lat, load(p))
    assert deflection(newton.positions) == pytest.approx(w_exact, rel=1e-10)


@pytest.mark.parametrize("apex_free", [(1,), (0, 1)], ids=["y-only", "x-and-y"])
@pytest.mark.parametrize("initial", [0.1, 0.02])
def test_arc_length_passes_limit_point(apex_free, initial: float) -> None:
    lat = truss(apex_free)
    p = 1.5 * P_LIM
    eq = solve_static(lat, load(p), method="arc-length", arc=ArcLength(initial=initial))
    assert eq.converged and eq.load_factor == 1.0 and eq.stable is True
    assert_on_closed_form(eq, p)
    w = deflection(eq.positions)
    w_exact = brentq(lambda x: closed_form(np.array([x]))[0] - p, 2 * H, 10.0, xtol=1e-15)
    assert w > 2 * H
    assert w == pytest.approx(w_exact, rel=1e-10)  # rtol 1e-10 equilibrium on the far branch
    ratio = P_LIM / p
    lp = eq.info["limit_points"]
    # the maximum and the minimum of the curve were both passed; the recorded factors are
    # the last converged points before each turn, so they lie inside [-ratio, ratio]
    assert len(lp) == 2
    assert 0.9 * ratio <= lp[0] <= ratio + 1e-8
    assert -ratio - 1e-8 <= lp[1] < 0
    f = eq.path_factors
    assert np.max(f[:-1]) <= ratio + 1e-8  # no path point above the limit before the end
    assert np.min(f) < 0  # the path went through the mirror (unloaded) configurations


def test_load_control_beyond_limit_never_silently_wrong() -> None:
    """Load control cannot follow the path down; it may jump to the far branch (the only
    equilibrium there is) or fail loudly, but it may not return a point off the curve."""
    lat = truss()
    p = 1.5 * P_LIM
    for kw in ({}, {"load_steps": 10}):
        try:
            eq = solve_static(lat, load(p), **kw)
        except ConvergenceError as exc:
            assert exc.load_factor < 1.0
            continue
        w = deflection(eq.positions)
        assert eq.converged and w > 2 * H
        assert closed_form(np.array([w]))[0] == pytest.approx(p, rel=1e-9)  # rtol 1e-10
        assert_on_closed_form(eq, p)


def test_arc_length_beyond_a_true_maximum_fails_loudly() -> None:
    """A softening bar: its tension peaks at 0.544 k l0, so a pull of 1 k l0 has no equilibrium."""
    lat = Lattice(nodes=[[0, 0, 0], [1, 0, 0]], springs=[[0, 1]], stiffness=1.0,
                  fixed=[[True] * 3, [False, True, True]], law=CubicSpring(beta=-0.5))
    with pytest.raises(ConvergenceError, match="limit") as info:
        solve_static(lat, NodalLoad(nodes=[1], forces=[[1.0, 0, 0]]), method="arc-length",
                     arc=ArcLength(max_steps=200))
    exc = info.value
    assert exc.load_factor < 1.0
    part = exc.partial
    peak = 1 / np.sqrt(1.5) - 0.5 / 1.5**1.5  # max of e - 0.5 e^3
    # every converged path point is on the bar's law (rtol 1e-10 per point)
    e = part.path_positions[:, 1, 0] - 1.0
    np.testing.assert_allclose(part.path_factors, e - 0.5 * e**3, rtol=0, atol=1e-9)
    assert np.max(part.path_factors) <= peak + 1e-9
    assert part.info["limit_points"] and part.info["limit_points"][0] <= peak + 1e-9


def test_arc_length_options_are_validated() -> None:
    """A zero first increment must not pass for "no load": that would return the unloaded
    state as a converged equilibrium under a real load (a silent wrong answer)."""
    lat = truss()
    for bad in ({"initial": 0.0}, {"initial": -0.1}, {"max_steps": 0},
                {"target_iterations": 0}, {"min_length_ratio": 0.0}):
        name = next(iter(bad))
        with pytest.raises(ValueError, match=name):
            solve_static(lat, load(0.5 * P_LIM), method="arc-length", arc=ArcLength(**bad))


def test_arc_length_zero_initial_is_not_a_silent_zero_solution() -> None:
    lat = truss()
    try:
        eq = solve_static(lat, load(0.5 * P_LIM), method="arc-length",
                          arc=ArcLength(initial=0.0), raise_on_failure=False)
    except ValueError:
        return  # rejected up front: fine
    # if it runs, it must not claim the unloaded state as the equilibrium under load
    assert not (eq.converged and deflection(eq.positions) == 0.0)
