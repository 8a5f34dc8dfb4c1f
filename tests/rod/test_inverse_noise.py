"""Curvature from noisy shapes: every curvature method with its automatic rule, noise 0 .. 1e-2 h.

Shapes: the forward rod (L = 30, EI = 1.25, tip shear 0.004, 31 stations, spacing h = 1, exact
curvature from ``solve_forward``), Gaussian noise of std sigma on x and y of stations 1..30
(the clamp is exact), sigma = 0, 1e-4, 1e-3, 1e-2 of the spacing, seeds 0..2 (medians).
Errors are RMS over the stations, relative to the curvature range R (0.096 / length).

Measured medians (err / R at sigma = 0, 1e-4, 1e-3, 1e-2 h):

| method | 0 | 1e-4 | 1e-3 | 1e-2 |
|---|---|---|---|---|
| fd (order 4) | 3.8e-7 | 4.6e-3 | 4.6e-2 | 0.46 |
| gdm (unregularised) | 8.8e-4 | 2.8e-3 | 2.9e-2 | 0.29 |
| savgol (window 9, fixed) | 8.1e-5 | 6.2e-4 | 6.5e-3 | 6.6e-2 |
| spline REML | 5.8e-8 | 3.3e-4 | 1.5e-3 | 7.6e-3 |
| spline GCV | 1.2e-6 | 1.9e-4 | 1.0e-3 | 9.7e-3 |
| spline L-curve | 5.9e-8 | 3.3e-4 | 8.1e-4 | 2.4e-3 |
| spline discrepancy | needs noise | 5.9e-4 | 2.2e-3 | 9.7e-3 |
| tikhonov REML | 1.3e-9 | 4.5e-4 | 1.7e-3 | 6.9e-3 |
| tikhonov GCV | 3.0e-7 | 6.4e-4 | 2.9e-3 | 6.9e-3 |
| tikhonov L-curve | 4.8e-9 | 5.8e-4 | 2.9e-3 | 2.1e-2 |
| tikhonov discrepancy | needs noise | 9.4e-4 | 5.2e-3 | 7.5e-3 |
| kalman (irw, ML) | 5.3e-7 | 3.2e-4 | 1.1e-3 | 4.5e-3 |

fd and gdm grow linearly (absolute RMS 4.6 and 2.8 sigma / h^2): unbounded, past 10 % of R at
sigma ~ 2e-3 h (fd) and ~ 3.5e-3 h (gdm). savgol is linear too (0.63 sigma / h^2) but 10x
smaller. The automatically regularised methods grow sublinearly (x 7 .. x 52 over the two
decades 1e-4 -> 1e-2 instead of x 100) and stay below 3 % of R at 1e-2 h.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from rodlaw.rod import LinearLaw, Rod, RodSolution, invert_shape, solve_forward
from rodlaw.rod.inverse.filtering import curvature_by_filter

L, EI, N, FY = 30.0, 1.25, 31, 0.004
H = L / (N - 1)
SIGMAS = (0.0, 1e-4 * H, 1e-3 * H, 1e-2 * H)
SEEDS = range(3)
REGULARIZED = [
    ("spline", {}), ("spline", {"rule": "gcv"}), ("spline", {"rule": "lcurve"}),
    ("tikhonov", {}), ("tikhonov", {"rule": "gcv"}), ("tikhonov", {"rule": "lcurve"}),
    ("kalman", {}),
]
DISCREPANCY = [("spline", {"rule": "discrepancy"}), ("tikhonov", {"rule": "discrepancy"})]


@cache
def forward() -> RodSolution:
    return solve_forward(Rod(L, (LinearLaw(EI), LinearLaw(EI))), force=(0, FY, 0), stations=N)


def noisy(sigma: float, seed: int) -> np.ndarray:
    pts = forward().positions.copy()
    pts[1:, :2] += sigma * np.random.default_rng(seed).standard_normal(pts[1:, :2].shape)
    return pts


def error(method: str, opts: dict, sigma: float, seed: int, *, give_noise: bool = False
          ) -> float:
    """RMS curvature error (1/length)."""
    sol = forward()
    kw = dict(opts)
    if give_noise:
        kw["noise"] = sigma
    inv = invert_shape(noisy(sigma, seed), (0, FY, 0), (0, 0, 0), s=sol.s, method=method, **kw)
    return float(np.sqrt(np.mean((inv.planar.kappa - sol.curvature[:, 1]) ** 2)))


def medians(method: str, opts: dict, sigmas=SIGMAS, **kw: bool) -> np.ndarray:
    return np.array([np.median([error(method, opts, sg, seed, **kw) for seed in SEEDS])
                     for sg in sigmas])


def curvature_range() -> float:
    return float(np.ptp(forward().curvature[:, 1]))


@pytest.mark.parametrize(("method", "opts", "low", "high"), [
    ("fd", {}, 2.0, 8.0),  # measured 4.6 sigma / h^2
    ("gdm", {}, 1.0, 6.0),  # measured 2.8
    ("savgol", {}, 0.3, 1.5),  # measured 0.63
])
def test_unregularized_methods_grow_linearly_with_the_noise(method: str, opts: dict,
                                                            low: float, high: float) -> None:
    # the error is sigma / h^2 times a stencil factor at every noise level: no bound
    err = medians(method, opts)
    ratio = err[1:] / (np.array(SIGMAS[1:]) / H**2)
    assert np.all((low < ratio) & (ratio < high)), ratio
    assert np.all(np.diff(err) > 0)


@pytest.mark.parametrize("method", ["fd", "gdm"])
def test_fd_and_gdm_pass_ten_percent_of_the_range_at_1e_2(method: str) -> None:
    # documented failure region: unbounded growth, > 10 % of the curvature range at 1e-2 h
    # (fd 46 %, gdm 29 %), while the default (tikhonov, REML) stays below 1 %
    assert medians(method, {}, SIGMAS[-1:])[0] > 0.1 * curvature_range()
    assert medians("tikhonov", {}, SIGMAS[-1:])[0] < 0.01 * curvature_range()


@pytest.mark.parametrize(("method", "opts"), REGULARIZED)
def test_automatic_regularization_keeps_the_error_bounded(method: str, opts: dict) -> None:
    err = medians(method, opts)
    rng = curvature_range()
    assert err[0] <= 1e-5 * rng  # clean: measured <= 1.2e-6 R
    assert np.all(np.diff(err) > 0), err  # grows with the noise ...
    assert err[-1] <= 0.03 * rng, err[-1] / rng  # ... but stays below 3 % of R at 1e-2 h
    assert err[-1] / err[1] < 60, err  # sublinear: x 7 .. x 52 for two decades (fd: x 100)


@pytest.mark.parametrize(("method", "opts"), DISCREPANCY)
def test_discrepancy_rule_is_bounded_and_needs_the_noise(method: str, opts: dict) -> None:
    err = medians(method, opts, SIGMAS[1:], give_noise=True)
    assert np.all(np.diff(err) > 0), err
    assert err[-1] <= 0.03 * curvature_range()
    with pytest.raises(ValueError, match=r"discrepancy.*noise"):
        error(method, opts, 0.0, 0)  # noise-free data: no noise level to match


@pytest.mark.parametrize("method", ["kalman", "gdm"])
def test_invert_shape_forwards_the_noise_to_the_filters(method: str) -> None:
    # the bug: invert_shape(..., noise=) did not reach kalman/gdm (they estimated it instead)
    sol, sigma = forward(), 1e-3 * H
    pts = noisy(sigma, 0)
    inv = invert_shape(pts, (0, FY, 0), (0, 0, 0), s=sol.s, method=method, noise=sigma)
    direct = curvature_by_filter(sol.s, pts[:, :2], method=method, noise=sigma)
    np.testing.assert_allclose(inv.planar.kappa, direct, rtol=0, atol=1e-12)
    if method == "kalman":  # the noise sets the smoothing (gdm: only its error bar)
        estimated = curvature_by_filter(sol.s, pts[:, :2], method=method)
        assert np.abs(direct - estimated).max() > 1e-9
