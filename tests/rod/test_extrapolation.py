"""The planar shooting's per-interval integrator (Gragg-Bulirsch-Stoer extrapolation) against
closed forms, and its hand-over to LSODA on a piece it gives up on."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rodlaw.rod import LinearLaw, PiecewiseLaw, Rod, solve_collocation, solve_forward
from rodlaw.rod.forward import planar


@pytest.mark.parametrize("rtol", [1e-6, 1e-10, 1e-13])
def test_harmonic_oscillator_to_its_tolerance(rtol: float) -> None:
    """y'' = -w^2 y from y = (1, 0): (cos wt, -w sin wt) at the targets and at the end."""
    w = 3.0

    def rhs(_t: float, y: list[float]) -> list[float]:
        return [y[1], -w * w * y[0]]

    targets = [0.3, 0.7, 1.1, 2.0]
    out, h = planar._extrapolate(rhs, 0.0, 2.5, [1.0, 0.0], targets, rtol, 1e-2 * rtol, 2.5)
    assert len(out) == len(targets) + 1 and h > 0
    for t, y in zip([*targets, 2.5], out, strict=True):
        exact = (math.cos(w * t), -w * math.sin(w * t))
        # local error per step <= atol + rtol |y|; a few dozen steps at most
        assert max(abs(a - b) for a, b in zip(y, exact, strict=True)) <= 100 * rtol


def test_array_form_matches_the_float_form() -> None:
    def rhs_list(_t: float, y: list[float]) -> list[float]:
        return [y[1], -math.sin(y[0])]

    def rhs_array(_t: float, y: np.ndarray) -> np.ndarray:
        return np.array([y[1], -math.sin(y[0])])

    a, _ = planar._extrapolate(rhs_list, 0.0, 3.0, [1.0, 0.0], [], 1e-11, 1e-13, 3.0)
    b, _ = planar._extrapolate_array(rhs_array, 0.0, 3.0, np.array([1.0, 0.0]), 1e-11, 1e-13,
                                     3.0)
    np.testing.assert_allclose(a[-1], b, rtol=0, atol=1e-9)


def test_runaway_piece_raises_step_failure() -> None:
    """y' = y^2 from 1 blows up at t = 1: the integrator gives up instead of looping."""
    with pytest.raises(planar._StepFailure):
        planar._extrapolate(lambda _t, y: [y[0] * y[0]], 0.0, 2.0, [1.0], [], 1e-10, 1e-12, 2.0)


def test_lsoda_takes_over_a_piece_the_extrapolation_gives_up(monkeypatch) -> None:
    """With every piece handed to LSODA (the integrator made to give up at once), the per-cell
    shooting gives the same rod to the solvers' estimates."""
    ei = np.random.default_rng(3).choice([0.7, 1.3], 12) * 1.25
    law = PiecewiseLaw.linear(np.linspace(0.0, 12.0, 13), ei)
    rod = Rod(12.0, (law, law), LinearLaw(1.0))
    load = ((-0.01, 0.03, 0.0), (0.0, 0.0, 0.05))
    a = solve_forward(rod, *load, method="shooting", stations=13)
    monkeypatch.setattr(planar, "_MAX_STEPS", 0)
    b = solve_forward(rod, *load, method="shooting", stations=13)
    assert np.max(np.abs(a.positions - b.positions)) <= a.error_estimate + b.error_estimate
    assert a.error_estimate + b.error_estimate <= 1e-6 * 12.0


def test_per_cell_shooting_against_collocation_under_shear_and_moment() -> None:
    ei = np.random.default_rng(7).choice([0.7, 1.3], 30) * 1.25
    law = PiecewiseLaw.linear(np.linspace(0.0, 30.0, 31), ei)
    stations = np.linspace(0.0, 30.0, 31)
    shot = solve_forward(Rod(30.0, (law, law), LinearLaw(1.0)), (-0.001, 0.003, 0.0),
                         (0.0, 0.0, 0.01), method="shooting", stations=stations, rtol=1e-8,
                         atol=1e-10)
    coll = solve_collocation(law, 30.0, np.array([-0.001, 0.003]), 0.01, tol=1e-11,
                             stations=stations)
    diff = float(np.max(np.linalg.norm(shot.positions[:, :2] - coll.positions[:, :2], axis=1)))
    assert diff <= shot.error_estimate + coll.error_estimate <= 1e-6 * 30.0
