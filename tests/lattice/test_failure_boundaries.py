"""Where the lattice solvers fail, and that they fail loudly or recover (issue 8).

Each test drives a method past its limit: one Newton step too large for the load (step cutting
recovers), the straight column just past its Euler load (an unstable equilibrium, flagged), a
dynamic-relaxation pseudo-time step past its stability limit (divergence detected and named),
and random loads (a converged result is always an equilibrium, recomputed independently).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from rodlaw.lattice import (
    ConvergenceError,
    Equilibrium,
    Lattice,
    LatticeWarning,
    LoadStepping,
    RelaxationOptions,
    TipLoad,
    solve_static,
)

EI, L30 = 1.25, 30.0  # interior section stiffness and length of the paper lattice
P_EULER = np.pi**2 * EI / (4 * L30**2)  # clamped-free column


def out_of_balance(eq: Equilibrium, force: np.ndarray, moment: np.ndarray) -> float:
    """|sum of spring forces + applied tip wrench| over free dofs, from the definitions.

    The dead tip wrench is spread over the tip nodes by the DESIGN.md rule (force equally, moment
    as a rigid rotation field about the deformed tip centroid), written out independently of
    rodlaw.lattice's assembly.
    """
    lat, x = eq.lattice, eq.positions
    a, b = lat.springs[:, 0], lat.springs[:, 1]
    d = x[b] - x[a]
    length = np.linalg.norm(d, axis=1)
    tension = lat.stiffness * lat.rest_length * lat.law.tension(length / lat.rest_length)
    pull = (tension / length)[:, None] * d
    net = np.zeros_like(x)
    np.add.at(net, a, pull)
    np.add.at(net, b, -pull)
    tip = lat.tip_nodes
    r = x[tip] - x[tip].mean(axis=0)
    jm = np.einsum("ij,ij->", r, r) * np.eye(3) - r.T @ r
    w = np.linalg.solve(jm, moment) if np.any(moment) else np.zeros(3)
    net[tip] += force / len(tip) + np.cross(w, r)
    return float(np.linalg.norm(net[~lat.fixed]))


@pytest.fixture(scope="module")
def paper() -> Lattice:
    return Lattice.cantilever(cells=30, section=(2, 2), spacing=1.0, stiffness=1.0)


# ---------------------------------------------------------------------- Newton: step cutting


def test_one_step_too_large_fails_loudly_and_step_cutting_recovers(paper: Lattice) -> None:
    """A tip moment 0.2 (3/4 of the 2 pi EI / L that rolls the rod into a circle): Newton from
    the unloaded state in one increment fails (measured: beyond M = 0.1665); the default
    stepping cuts the increment and reaches an equilibrium of the full load."""
    moment = np.array([0.0, 0.0, 0.2])
    load = TipLoad(moment=tuple(moment))
    with pytest.raises(ConvergenceError, match="load_steps") as info:
        solve_static(paper, load, load_steps=LoadStepping(initial=1.0, min_step=1.0))
    assert info.value.load_factor == 0.0  # nothing converged: it says so, no partial "answer"
    assert info.value.partial.converged is False
    eq = solve_static(paper, load)
    assert eq.converged and eq.load_factor == 1.0
    assert eq.info["cuts"] >= 1 and eq.load_steps >= 2  # recovered by cutting
    assert out_of_balance(eq, np.zeros(3), moment) <= 2 * eq.tolerance
    # a big deformation: the tip has swung far past the quarter circle
    assert eq.tip_displacement[0] < -0.5 * L30


# ---------------------------------------------------------------------- buckling


def test_straight_column_turns_unstable_at_the_euler_load(paper: Lattice) -> None:
    """The straight state is an equilibrium on both sides of the buckling load; past it the
    solve says it is unstable (measured: the tangent loses definiteness at 1.0037 P_euler)."""
    below = solve_static(paper, TipLoad(force=(-0.99 * P_EULER, 0.0, 0.0)))
    assert below.converged and below.stable is True
    with pytest.warns(LatticeWarning, match=r"unstable.*imperfection"):
        above = solve_static(paper, TipLoad(force=(-1.02 * P_EULER, 0.0, 0.0)))
    assert above.converged and above.stable is False
    assert out_of_balance(above, np.array([-1.02 * P_EULER, 0, 0]), np.zeros(3)) <= (
        2 * above.tolerance)
    _, c = above.centerline()
    assert np.max(np.abs(c[:, 1:])) <= 1e-12  # still straight: the symmetric equilibrium


# ---------------------------------------------------------------------- dynamic relaxation


@pytest.mark.parametrize(("damping", "step"), [("kinetic", 1.2), ("viscous", 1.6)])
def test_relaxation_time_step_too_large_diverges_loudly(damping: str, step: float) -> None:
    """Measured on this 8-cell lattice: kinetic damping diverges beyond time_step 1.044
    (sqrt(2 / lambda_max(M^-1 K))), viscous beyond 1.477 (2 / sqrt(lambda_max))."""
    lat = Lattice.cantilever(cells=8, section=(2, 2))
    load = TipLoad(force=(0.0, 0.01, 0.0))
    opts = RelaxationOptions(damping=damping, viscosity=0.02, time_step=step)
    with pytest.raises(ConvergenceError, match=r"diverged.*time_step") as info:
        solve_static(lat, load, method="relaxation", relaxation=opts)
    assert "lower time_step or raise mass_safety" in str(info.value)
    assert info.value.partial.converged is False
    assert info.value.residual > 1e3 * info.value.partial.tolerance
    # the same options with a safe step converge to Newton's answer
    ok = solve_static(lat, load, method="relaxation", relaxation=RelaxationOptions(
        damping=damping, viscosity=0.02, time_step=0.9))
    ref = solve_static(lat, load)
    assert ok.converged
    # |R| <= 1e-8 |f| on a stiff 8-cell lattice: the tip to ~1e-8 relative (1e-6 is far above)
    diff = np.linalg.norm(ok.tip_displacement - ref.tip_displacement)
    assert diff <= 1e-6 * np.linalg.norm(ref.tip_displacement)


@pytest.mark.parametrize("bad", [{"time_step": 0.0}, {"time_step": float("inf")},
                                 {"divergence": 1.0}])
def test_relaxation_step_options_validated(bad: dict) -> None:
    with pytest.raises(ValueError, match=next(iter(bad))):
        RelaxationOptions(**bad)


# ---------------------------------------------------------------------- property: no silent


SMALL = Lattice.cantilever(cells=10, section=(2, 2))
unit = st.floats(-1.0, 1.0, allow_nan=False)


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(f=st.tuples(unit, unit, unit), m=st.tuples(unit, unit, unit),
       max_iter=st.integers(2, 30), steps=st.sampled_from(["auto", 1, 3]))
@example(f=(0.0, 0.0, 0.0), m=(0.0, 0.0, 2.0755502954826035e-94), max_iter=2, steps="auto")
def test_random_loads_converged_means_equilibrium(f, m, max_iter, steps) -> None:
    """Forces up to 0.05 and moments up to 0.1 (beyond buckling of the 10-cell column, and
    large rotations), with iteration limits tight enough that some solves must fail: whenever a
    result is reported converged, the out-of-balance force recomputed from the definitions is
    within its tolerance; otherwise ConvergenceError is raised with an unconverged partial, or,
    for a load too small for the node positions to resolve, a ValueError that says so."""
    force, moment = 0.05 * np.array(f), 0.1 * np.array(m)
    load = TipLoad(force=tuple(force), moment=tuple(moment))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LatticeWarning)  # unstable states are legitimate here
        try:
            eq = solve_static(SMALL, load, max_iter=max_iter, load_steps=steps)
        except ConvergenceError as exc:
            assert exc.partial.converged is False
            assert "did not converge" in str(exc)
            return
        except ValueError as exc:  # a load whose response the positions cannot resolve
            assert "too small to resolve" in str(exc)
            assert np.linalg.norm(np.concatenate([force, moment])) < 1e-6
            return
    assert eq.converged and eq.load_factor == 1.0
    assert eq.residual <= eq.tolerance
    assert out_of_balance(eq, force, moment) <= 2 * eq.tolerance
