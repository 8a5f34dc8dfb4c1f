"""The planar forward solver against closed forms (arcs), symmetry and its own equilibrium."""

from __future__ import annotations

import numpy as np
import pytest

from rodlaw.rod import LinearLaw, Rod, RodWarning, TabulatedLaw, solve_forward

EI, L = 1.25, 30.0


def test_pure_tip_moment_is_a_circular_arc() -> None:
    # q = M everywhere, so kappa = M / EI and the centerline is an arc (tolerance: rtol 1e-10)
    m = 0.05
    sol = solve_forward(Rod(L, (LinearLaw(EI), LinearLaw(EI))), moment=(0, 0, m))
    k = m / EI
    expect = np.stack([np.sin(k * sol.s) / k, (1 - np.cos(k * sol.s)) / k], axis=1)
    assert np.allclose(sol.positions[:, :2], expect, rtol=0, atol=1e-8 * L)
    assert np.allclose(sol.curvature[:, 1], k, rtol=1e-9)
    assert sol.model == "planar-xy"


def test_follower_moment_equals_dead_moment_in_plane() -> None:
    rod = Rod(L, (LinearLaw(EI), LinearLaw(EI)))
    a = solve_forward(rod, moment=(0, 0, 0.03))
    b = solve_forward(rod, moment=(0, 0, 0.03), follower=True)
    assert np.allclose(a.positions, b.positions, rtol=0, atol=1e-8 * L)


def test_dead_force_satisfies_the_moment_arm_identity() -> None:
    # q(s) = (r(L) - r(s)) x F for a tip force only: the integrated moment must match
    f = np.array([-0.001, 0.004, 0.0])
    sol = solve_forward(Rod(L, (LinearLaw(EI), LinearLaw(EI))), force=f, stations=61)
    arm = sol.tip_position - sol.positions
    q = arm[:, 0] * f[1] - arm[:, 1] * f[0]
    assert np.allclose(sol.moment[:, 1], q, rtol=0, atol=1e-8 * np.abs(q).max())
    assert abs(sol.positions[0]).max() == 0.0  # clamped at the origin
    assert sol.frames[0, :, 2] == pytest.approx([1, 0, 0], abs=1e-9)  # tangent +x at the clamp


def test_mirror_symmetry_of_a_transverse_force() -> None:
    rod = Rod(L, (LinearLaw(EI), LinearLaw(EI)))
    up = solve_forward(rod, force=(0, 0.002, 0))
    down = solve_forward(rod, force=(0, -0.002, 0))
    assert np.allclose(up.positions[:, 1], -down.positions[:, 1], rtol=0, atol=1e-9 * L)


def test_small_force_matches_linear_beam_theory() -> None:
    f = 1e-8
    sol = solve_forward(Rod(L, (LinearLaw(EI), LinearLaw(EI))), force=(0, f, 0))
    assert sol.tip_position[1] == pytest.approx(f * L**3 / (3 * EI), rel=1e-6)


def test_tabulated_linear_law_equals_linear_law() -> None:
    lin = Rod(L, (LinearLaw(EI), LinearLaw(EI)))
    tab = Rod(L, (LinearLaw(EI), TabulatedLaw([-1.0, 1.0], [-EI, EI])))
    a = solve_forward(lin, force=(0, 0.004, 0))
    b = solve_forward(tab, force=(0, 0.004, 0))
    assert np.allclose(a.positions, b.positions, rtol=0, atol=1e-8 * L)


def test_buckled_column_returns_the_stable_root_and_warns() -> None:
    # twice Euler's load with a small imperfection: the straight-ish root is unstable
    p = np.pi**2 * EI / (4 * L**2)
    with pytest.warns(RodWarning, match="several tip angles"):
        sol = solve_forward(Rod(L, (LinearLaw(EI), LinearLaw(EI))), force=(-2 * p, 1e-5, 0))
    assert sol.planar is not None and sol.planar.other_tip_angles
    assert sol.tip_position[1] > 0.5 * L  # bent toward the imperfection, far from straight


def test_kinkable_law_refused_by_shooting() -> None:
    k = np.linspace(-3, 3, 61)
    rod = Rod(L, (LinearLaw(EI), TabulatedLaw(k, np.sin(k))))
    with pytest.raises(ValueError, match="not monotone"):
        solve_forward(rod, force=(0, 0.001, 0), method="shooting")


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan")])
def test_rod_rejects_bad_length(bad: float) -> None:
    with pytest.raises(ValueError, match="length"):
        Rod(bad)


@pytest.mark.parametrize("alpha", [0.25, 1.0, 3.0, 10.0])
def test_shooting_matches_the_closed_form_elastica(alpha: float) -> None:
    # two independent formulations: shooting from the free end vs elliptic integrals
    from rodlaw.rod.forward.elastica import elastica_tip

    p = alpha * EI / L**2
    sol = solve_forward(Rod(L, (LinearLaw(EI), LinearLaw(EI))), force=(0, p, 0), rtol=1e-12,
                        atol=1e-14, method="shooting")
    assert sol.method == "shooting"
    ref = elastica_tip(L, EI, (0.0, p))
    assert np.allclose(sol.tip_position[:2], ref["tip"], rtol=0, atol=1e-9 * L)
