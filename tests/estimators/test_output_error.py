"""Output-error estimation through the forward rod solver (rodlaw.estimators.fit_output_error).

Shapes: L = 30, 31 stations (spacing h = 1) from ``solve_forward``; loads: tip shear 0.004, and
tip shear 0.01 with a tip moment 0.02. Noise: Gaussian on x and y of stations 1..30.

Which is better at which noise level (linear law EI = 1.25, shear 0.004, 8 seeds, relative EI
error, mean / RMS; the sample-based fit is invert_shape (tikhonov, REML) + weighted least squares
of the moment on the curvature, i.e. the default start ``x0``):

| noise / h | output error | sample-based |
|---|---|---|
| 1e-4 | 1.6e-7 / 3.1e-6 | -7.6e-6 / 1.5e-5 |
| 1e-3 | 1.6e-6 / 3.1e-5 | -2.1e-5 / 1.4e-4 |
| 1e-2 | 1.6e-5 / 3.1e-4 | 1.7e-4 / 1.3e-3 |

Output error is 4-5x more accurate at every level (it uses the positions directly; the
sample route differentiates them twice), at ~10 ms per fit for the closed-form elastica.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from rodlaw.estimators import OddPolynomialLaw, OutputErrorFit, fit_output_error
from rodlaw.rod import LinearLaw, NotInvertibleError, Rod, solve_forward

L, EI, C3 = 30.0, 1.25, 40.0
LOADS = [((0.0, 0.004, 0.0), (0.0, 0.0, 0.0)), ((0.0, 0.01, 0.0), (0.0, 0.0, 0.02))]


@cache
def shapes(family: str) -> tuple[tuple[np.ndarray, np.ndarray], ...]:
    law = LinearLaw(EI) if family == "linear" else OddPolynomialLaw([EI, C3])
    out = []
    for f, m in LOADS:
        sol = solve_forward(Rod(L, (law, law)), force=f, moment=m, stations=31, rtol=1e-11)
        out.append((sol.s, sol.positions))
    return tuple(out)


def noisy(sigma: float, seed: int) -> list[tuple[np.ndarray, np.ndarray]]:
    s, p = shapes("linear")[0]
    q = p.copy()
    q[1:, :2] += sigma * np.random.default_rng(seed).standard_normal(q[1:, :2].shape)
    return [(s, q)]


def test_recovers_a_linear_law_from_clean_shapes() -> None:
    fit = fit_output_error("linear", list(shapes("linear")), LOADS, x0=[2.0])
    assert isinstance(fit, OutputErrorFit) and fit.success, fit.message
    assert isinstance(fit.law, LinearLaw) and fit.family == "linear"
    assert fit.params[0] == pytest.approx(EI, rel=1e-6)
    assert fit.centerline_rms < 1e-8 and fit.nfev > 1 and fit.seconds > 0


def test_recovers_a_cubic_law_from_clean_shapes() -> None:
    # from a linear start: the optimiser has to find c (30 % of the moment at the clamp)
    fit = fit_output_error("cubic", list(shapes("cubic")), LOADS, x0=[1.0, 0.0])
    assert fit.success, fit.message
    np.testing.assert_allclose(fit.params, [EI, C3], rtol=1e-6)
    k = np.linspace(0.0, 0.15, 7)
    np.testing.assert_allclose(fit.law.moment(k), EI * k + C3 * k**3, rtol=1e-6)
    np.testing.assert_allclose(fit.law.curvature(fit.law.moment(k)), k, atol=1e-12)
    # the default start (invert_shape + odd polynomial) is already close on clean data
    assert fit_output_error("cubic", list(shapes("cubic")), LOADS).params == pytest.approx(
        [EI, C3], rel=1e-6)


def test_output_error_beats_the_sample_based_fit_under_noise() -> None:
    # noise 1e-3 h, 5 seeds: |EI error| of output error below the sample-based start's on
    # average by > 2x (measured 4.5x in RMS), and at most 1e-4 relative on every seed
    oe, sample = [], []
    for seed in range(5):
        fit = fit_output_error("linear", noisy(1e-3, seed), LOADS[:1])
        assert fit.success, fit.message
        oe.append(abs(fit.params[0] / EI - 1))
        sample.append(abs(fit.x0[0] / EI - 1))
    assert 2 * np.sqrt(np.mean(np.square(oe))) < np.sqrt(np.mean(np.square(sample)))
    assert max(oe) < 1e-4
    # the centerline misfit is the noise: RMS |e| / L ~ sqrt(2) sigma / L
    assert fit.centerline_rms == pytest.approx(np.sqrt(2) * 1e-3 / L, rel=0.3)


def test_3d_shape_starts_from_the_tip_deflection() -> None:
    # shear + twisting moment: a non-planar centerline that invert_shape cannot read without
    # frames, so the start is EI from the tip deflection; the 3-D forward model is used
    law, tor = LinearLaw(EI), LinearLaw(1.0)
    f, m = (0.0, 0.003, 0.0), (0.02, 0.0, 0.0)
    sol = solve_forward(Rod(L, (law, law), torsion=tor), force=f, moment=m, stations=21,
                        rtol=1e-11)
    assert sol.model == "3d"
    fit = fit_output_error("linear", [(sol.s, sol.positions)], [(f, m)], torsion=tor)
    assert fit.success, fit.message
    assert fit.x0[0] != pytest.approx(EI, rel=1e-3)  # a rough start ...
    assert fit.params[0] == pytest.approx(EI, rel=1e-6)  # ... refined through the 3-D solver


def test_bad_input_is_refused_with_clear_errors() -> None:
    sh = list(shapes("linear"))
    with pytest.raises(ValueError, match="2 shapes but 1 loads"):
        fit_output_error("linear", sh, LOADS[:1])
    with pytest.raises(ValueError, match=r"\['cubic', 'linear', 'quintic'\]"):
        fit_output_error("septic", sh, LOADS)
    with pytest.raises(ValueError, match="at least 5 stations"):
        fit_output_error("linear", [(sh[0][0][:4], sh[0][1][:4])], LOADS[:1])
    bad = sh[0][1].copy()
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match="finite"):
        fit_output_error("linear", [(sh[0][0], bad)], LOADS[:1])
    with pytest.raises(ValueError, match="x0"):
        fit_output_error(lambda p: LinearLaw(p[0]), sh, LOADS)
    with pytest.raises(ValueError, match="2 parameter"):
        fit_output_error("cubic", sh, LOADS, x0=[1.0])


def test_forward_failures_are_large_residuals_and_non_success_is_reported() -> None:
    # a law no formulation can solve with (below EI = 1 here; a softening law past its peak
    # under a tip force is no longer one: the collocation solves it where an equilibrium
    # exists): each failed solve is a residual of one rod length per coordinate (no crash);
    # started inside the failure region the penalty is flat, the search cannot leave it, and
    # that is reported
    calls = {"failed": 0}

    class Unsolvable(OddPolynomialLaw):
        def __init__(self, coef):
            super().__init__(coef)
            self.broken = True

        def moment(self, kappa):
            if getattr(self, "broken", False):
                raise ValueError("no moment, for the test")
            return super().moment(kappa)

        def curvature(self, moment):
            raise NotInvertibleError("no curvature, for the test")

    def family(p: np.ndarray) -> OddPolynomialLaw:
        if p[0] < 1.0:
            calls["failed"] += 1
            return Unsolvable([p[0], -2.0])
        return OddPolynomialLaw([p[0], -2.0])

    sh = list(shapes("linear"))[:1]
    fit = fit_output_error(family, sh, LOADS[:1], x0=[0.5], bounds=(0.1, 10.0))
    assert calls["failed"] > 0  # the start itself is not solvable
    assert not fit.success and "forward solve fails" in fit.message
    assert fit.centerline_rms == pytest.approx(np.sqrt(3.0))  # the penalty, visible
    # started where the solve works, the same family fits (the misfit steers away from failures)
    good = fit_output_error(family, sh, LOADS[:1], x0=[2.0], bounds=(0.1, 10.0))
    assert good.success and good.centerline_rms < 1e-3
    # an iteration limit is reported, never silent
    short = fit_output_error("cubic", list(shapes("cubic")), LOADS, x0=[1.0, 0.0], max_nfev=1)
    assert not short.success and short.message
