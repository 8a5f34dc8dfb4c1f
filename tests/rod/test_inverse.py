"""The inverse rod problem against forward solutions (planar shooting) and closed-form frames.

Shapes: L = 30, EI = 1.25, 31 stations (s = 0, 1, ..., 30), exact curvature and
moment from ``solve_forward`` (rtol 1e-10). Noise: Gaussian, on every coordinate
of stations 1..30 (the clamp station is exact), fixed seeds.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np
import pytest
from scipy.linalg import expm

from rodlaw.rod.forward.rod import Rod, RodSolution, solve_forward
from rodlaw.rod.inverse import InverseResult, LawSamples, invert_shape
from rodlaw.rod.inverse import curvature as cv
from rodlaw.rod.laws import LinearLaw

L, EI, N = 30.0, 1.25, 31
CASES = {
    "weak": ((0.0, 0.004, 0.0), (0.0, 0.0, 0.0)),
    "strong": ((0.0, 0.02, 0.0), (0.0, 0.0, 0.0)),
    "moment": ((0.0, 0.004, 0.0), (0.0, 0.0, 0.03)),
}


@cache
def forward(case: str) -> RodSolution:
    f, m = CASES[case]
    return solve_forward(Rod(L, (LinearLaw(EI), LinearLaw(EI))), force=f, moment=m, stations=N)


def noisy(points: np.ndarray, sigma: float, seed: int) -> np.ndarray:
    out = points.copy()
    out[1:] += sigma * np.random.default_rng(seed).standard_normal(out[1:].shape)
    return out


def kappa_error(case: str, sigma: float = 0.0, seed: int = 0, **kw: object) -> np.ndarray:
    sol = forward(case)
    f, m = CASES[case]
    inv = invert_shape(noisy(sol.positions, sigma, seed), f, m, s=sol.s, **kw)
    return inv.planar.kappa - sol.curvature[:, 1]


def rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x**2)))


def hat(k: np.ndarray) -> np.ndarray:
    return np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])


# ----------------------------------------------------------------------------- clean data


@pytest.mark.parametrize("case", sorted(CASES))
def test_default_method_recovers_clean_curvature_to_1e_6(case: str) -> None:
    # default = tikhonov (quintic kappa, REML); measured 4e-10 .. 1e-7 max abs error
    err = kappa_error(case)
    assert np.abs(err).max() < 1e-6
    inv = invert_shape(forward(case).positions, *CASES[case], s=forward(case).s)
    assert inv.method == "tikhonov" and inv.fit is not None and inv.fit.rule == "reml"


# tolerances (max abs error, 1/length) per method on clean data, about 3x the worst measured
# over the three cases: fd(2) 9.1e-5, fd(4) 8.3e-6, fd(8) 5e-8, savgol(9, 4) 1.7e-4,
# spline(5, 3) 2.7e-5 (REML) / 2.7e-5 (GCV), tikhonov GCV 1.2e-7, L-curve 1e-7,
# cubic kappa with penalty 2 (GCV) 4.3e-6
CLEAN_TOL = [
    ("fd", {"order": 2}, 3e-4),
    ("fd", {}, 3e-5),
    ("fd", {"order": 8}, 1e-6),
    ("savgol", {}, 5e-4),
    ("spline", {}, 1e-4),
    ("spline", {"rule": "gcv"}, 1e-4),
    ("tikhonov", {"rule": "gcv"}, 1e-6),
    ("tikhonov", {"rule": "lcurve"}, 1e-6),
    ("tikhonov", {"degree": 3, "penalty": 2, "rule": "gcv"}, 2e-5),
]


@pytest.mark.parametrize(("method", "opts", "tol"), CLEAN_TOL)
def test_every_method_on_clean_data(method: str, opts: dict, tol: float) -> None:
    for case in CASES:
        err = kappa_error(case, method=method, **opts)
        assert np.abs(err).max() < tol, (case, np.abs(err).max())


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("route", ["arm", "state"])
def test_moment_by_both_routes_to_1e_9(case: str, route: str) -> None:
    # arm: exact identity (round-off, 1e-16); state: paper's integration with the
    # reconstructed curvature, measured 1e-11 .. 2e-11 absolute
    sol = forward(case)
    inv = invert_shape(sol.positions, *CASES[case], s=sol.s, moment_route=route)
    assert np.abs(inv.planar.moment - sol.moment[:, 1]).max() < 1e-9
    assert inv.moment_route == route
    # the tangent angle returned for plots is the forward one (tolerance 1e-7 rad)
    assert np.abs(inv.theta - sol.planar.theta).max() < 1e-7


def test_state_route_with_a_coarse_method_is_still_close() -> None:
    # savgol's curvature error (2e-4) bounds the angle error by ~L * 2e-4 / 10; the moment
    # error |F| L dtheta stays below 1e-4 (measured 3e-5)
    sol = forward("strong")
    inv = invert_shape(sol.positions, *CASES["strong"], s=sol.s, method="savgol",
                       moment_route="state")
    assert np.abs(inv.planar.moment - sol.moment[:, 1]).max() < 1e-4


def test_chord_length_arc_length_error_is_as_documented() -> None:
    # without s the chord length is used: short by sum kappa^2 h^3 / 24 (to 5 %), and the
    # curvature error is then about that relative shortening times kappa (< 5e-4 here)
    sol = forward("strong")
    inv = invert_shape(sol.positions, *CASES["strong"])
    k = sol.curvature[:, 1]
    kmid = 0.5 * (k[1:] + k[:-1])
    predicted = float(np.sum(kmid**2) / 24.0)
    assert inv.s_source == "chord"
    assert L - inv.s[-1] == pytest.approx(predicted, rel=0.05)
    err = np.interp(inv.s, sol.s, k) - inv.planar.kappa
    assert 1e-5 < np.abs(err).max() < 5e-4  # measurably worse than with s given (1e-7)


# ----------------------------------------------------------------------------- noise

SIGMAS = (1e-6, 1e-4, 1e-3)
SEEDS = range(5)


def median_rms(case: str, sigma: float, **kw: object) -> float:
    return float(np.median([rms(kappa_error(case, sigma, seed, **kw)) for seed in SEEDS]))


@pytest.mark.parametrize("case", ["weak", "moment"])
def test_noise_scaling_of_the_regularized_default(case: str) -> None:
    # expected: RMS curvature error ~ 0.01 * sigma^0.6 (length units L = 30; sublinear, as
    # REML lets lam grow with the noise; measured 0.51 .. 0.69 of this prediction for
    # 1e-6 <= sigma <= 1e-3); accepted within a factor 3 either way
    for sigma in SIGMAS:
        err = median_rms(case, sigma)
        pred = 0.01 * sigma**0.6
        assert pred / 3 < err < 3 * pred, (sigma, err, pred)


@pytest.mark.parametrize("case", ["weak", "moment"])
def test_finite_differences_amplify_noise_linearly(case: str) -> None:
    # fd(order 2): curvature noise = sigma / h^2 times the stencil factor, measured RMS
    # ~2.6 sigma; accepted within [1, 6] sigma at the two larger noise levels
    for sigma in SIGMAS[1:]:
        err = median_rms(case, sigma, method="fd", order=2)
        assert sigma < err < 6 * sigma, (sigma, err)


@pytest.mark.parametrize(("method", "opts"), [
    ("tikhonov", {}),
    ("tikhonov", {"rule": "lcurve"}),
    ("spline", {}),
])
def test_automatic_regularization_beats_finite_differences(method: str, opts: dict) -> None:
    # REML (default) and the L-curve, on every one of 10 seeds at sigma = 1e-4 and 1e-3:
    # RMS error > 3x smaller than fd(2) (measured min 3.7x, median 6x .. 26x) and max
    # error > 1.5x smaller (measured min 1.9x; the max sits at the free end)
    for sigma in SIGMAS[1:]:
        for seed in range(10):
            reg = kappa_error("weak", sigma, seed, method=method, **opts)
            fd = kappa_error("weak", sigma, seed, method="fd", order=2)
            assert 3 * rms(reg) < rms(fd), (sigma, seed)
            assert 1.5 * np.abs(reg).max() < np.abs(fd).max(), (sigma, seed)


@pytest.mark.parametrize("method", ["tikhonov", "spline"])
def test_gcv_beats_finite_differences_in_median_only(method: str) -> None:
    # GCV: median RMS over 10 seeds > 3x smaller than fd(2)'s (measured 9x .. 25x), but
    # single seeds can fail (the spline's worst seed is 5x WORSE than fd: a spurious
    # near-interpolation minimum), which is why REML is the default
    for sigma in SIGMAS[1:]:
        reg = [rms(kappa_error("weak", sigma, seed, method=method, rule="gcv"))
               for seed in range(10)]
        fd = [rms(kappa_error("weak", sigma, seed, method="fd", order=2)) for seed in range(10)]
        assert 3 * np.median(reg) < np.median(fd), sigma


def test_discrepancy_principle_with_known_noise() -> None:
    # rule="discrepancy": lam makes the residual's noise estimate sqrt(RSS / (m - dof))
    # equal the given noise (to 1 %). It over-smooths: median RMS error within 5x of REML's
    # (measured 2.5x .. 3.7x) and still > 3x better than fd(2). REML's own noise estimate
    # is within 50 % of the truth (measured 0.76 .. 1.21).
    sol = forward("weak")
    sigma = 1e-3
    exact = sol.curvature[:, 1]
    disc, reml, fd = [], [], []
    for seed in SEEDS:
        pts = noisy(sol.positions, sigma, seed)
        a = invert_shape(pts, *CASES["weak"], s=sol.s, noise=sigma, rule="discrepancy")
        b = invert_shape(pts, *CASES["weak"], s=sol.s, noise=sigma)
        assert a.fit is not None and a.fit.rule == "discrepancy"
        assert a.fit.info["noise_estimate"] == pytest.approx(sigma, rel=0.01)
        assert b.fit is not None and b.fit.rule == "reml"
        assert b.fit.info["noise_estimate"] == pytest.approx(sigma, rel=0.5)
        disc.append(rms(a.planar.kappa - exact))
        reml.append(rms(b.planar.kappa - exact))
        fd.append(rms(kappa_error("weak", sigma, seed, method="fd", order=2)))
    assert np.median(disc) < 5 * np.median(reml)
    assert 3 * np.median(disc) < np.median(fd)
    with pytest.raises(ValueError, match="noise"):
        invert_shape(sol.positions, *CASES["weak"], s=sol.s, rule="discrepancy")


# ----------------------------------------------------------------------------- planes


def rotate_about_x(sol: RodSolution, angle: float) -> tuple[np.ndarray, np.ndarray]:
    c, s = math.cos(angle), math.sin(angle)
    rx = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    return sol.positions @ rx.T, rx


def test_xz_plane_bends_about_a1_with_negative_kappa1() -> None:
    # the x-y shape rotated by +90 degrees about x: tip force along +z; expect kappa1 =
    # -kappa2(x-y) < 0 and q1 = q_y = -q_z(x-y), so q1 / kappa1 = EI > 0 (tolerance 1e-6)
    sol = forward("weak")
    pts, _ = rotate_about_x(sol, math.pi / 2)
    inv = invert_shape(pts, (0, 0, 0.004), (0, 0, 0), s=sol.s)
    assert set(inv.axes) == {"bend1"}
    b1 = inv.axes["bend1"]
    assert np.all(b1.kappa[:-1] < 0)
    assert np.abs(b1.kappa + sol.curvature[:, 1]).max() < 1e-6
    assert np.abs(b1.moment + sol.moment[:, 1]).max() < 1e-12
    assert np.allclose(b1.moment[:-3] / b1.kappa[:-3], EI, rtol=1e-4)
    assert inv.plane_angle == pytest.approx(math.pi / 2, abs=0)
    assert inv.plane_normal == pytest.approx([0, -1, 0])
    # body components: only a1
    assert np.abs(inv.curvature[:, 1:]).max() == 0.0


def test_xy_plane_bends_about_a2() -> None:
    sol = forward("moment")
    inv = invert_shape(sol.positions, *CASES["moment"], s=sol.s)
    assert set(inv.axes) == {"bend2"} and inv.plane_angle == 0.0
    assert np.array_equal(inv.axes["bend2"].kappa, inv.planar.kappa)
    assert np.allclose(inv.axes["bend2"].moment / inv.axes["bend2"].kappa, EI, rtol=1e-5)


def test_general_plane_through_x() -> None:
    # rotated by 30 degrees: planar law samples unchanged (1e-6), split on a1 and a2 by
    # (-sin, cos) of the plane angle
    a = math.radians(30)
    sol = forward("moment")
    pts, rx = rotate_about_x(sol, a)
    f, m = (rx @ np.array(v) for v in CASES["moment"])
    inv = invert_shape(pts, f, m, s=sol.s)
    assert inv.plane_angle == pytest.approx(a, abs=1e-12)
    assert np.abs(inv.planar.kappa - sol.curvature[:, 1]).max() < 1e-6
    assert np.abs(inv.planar.moment - sol.moment[:, 1]).max() < 1e-12
    assert np.allclose(inv.axes["bend1"].kappa, -math.sin(a) * inv.planar.kappa)
    assert np.allclose(inv.axes["bend2"].moment, math.cos(a) * inv.planar.moment)


def test_plane_from_points_when_only_axial_load() -> None:
    # no transverse load (a tip moment along z would be one): a bent shape under a pure
    # axial force takes its plane from the points
    sol = forward("weak")
    pts, _ = rotate_about_x(sol, math.pi / 2)
    inv = invert_shape(pts, (-0.001, 0, 0), (0, 0, 0), s=sol.s)
    assert inv.plane_angle == pytest.approx(math.pi / 2)


def test_non_planar_points_without_frames_raise() -> None:
    sol = forward("weak")
    pts = sol.positions.copy()
    pts[:, 2] = 0.05 * sol.s**2 / L  # leaves the plane of the load
    with pytest.raises(ValueError, match="frames"):
        invert_shape(pts, *CASES["weak"], s=sol.s)


def test_non_planar_loads_without_frames_raise() -> None:
    sol = forward("weak")
    with pytest.raises(ValueError, match="frames"):
        invert_shape(sol.positions, (0, 0.004, 0.001), (0, 0, 0), s=sol.s)
    with pytest.raises(ValueError, match="frames"):
        invert_shape(sol.positions, (0, 0.004, 0), (0.01, 0, 0), s=sol.s)  # twist


def test_noise_out_of_plane_is_tolerated() -> None:
    # noise on z (1e-3) is far below the default plane_tol (1 % of the deflection)
    sol = forward("weak")
    inv = invert_shape(noisy(sol.positions, 1e-3, 0), *CASES["weak"], s=sol.s)
    assert inv.plane_angle == 0.0
    with pytest.raises(ValueError, match="plane_tol"):
        invert_shape(noisy(sol.positions, 1e-3, 0), *CASES["weak"], s=sol.s, plane_tol=1e-4)


# ----------------------------------------------------------------------------- frames


def constant_curvature_rod(kappa: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """R(s) = expm(s hat(kappa)), r(s) = int_0^s R e3 (exact, from one augmented expm)."""
    aug = np.zeros((4, 4))
    aug[:3, :3] = hat(kappa)
    aug[:3, 3] = [0, 0, 1]
    big = np.array([expm(si * aug) for si in s])
    r0 = np.array([[0, 0, 1], [1, 0, 0], [0, 1, 0]], dtype=float)  # a1 = y, a2 = z, a3 = x
    frames = np.einsum("ij,njk->nik", r0, big[:, :3, :3])
    return big[:, :3, 3] @ r0.T, frames


def test_frames_recover_constant_curvature_and_twist() -> None:
    # a helix: constant body curvature (0.03, -0.05, 0.02); exact to 1e-12
    k = np.array([0.03, -0.05, 0.02])
    s = np.arange(N, dtype=float)
    pts, frames = constant_curvature_rod(k, s)
    f, m = np.array([0.001, -0.002, 0.003]), np.array([0.01, 0.0, -0.02])
    inv = invert_shape(pts, f, m, frames=frames, s=s)
    assert inv.model == "frames" and inv.planar is None and set(inv.axes) == {
        "bend1", "bend2", "twist"}
    for i, name in enumerate(("bend1", "bend2", "twist")):
        assert np.abs(inv.axes[name].kappa - k[i]).max() < 1e-12
    q = m + np.cross(pts[-1] - pts, f)
    body = np.einsum("nji,nj->ni", frames, q)
    assert np.abs(inv.moment - body).max() < 1e-14
    with pytest.raises(ValueError, match="frames"):  # the same shape without frames
        invert_shape(pts, f, m, s=s)


def test_frames_with_varying_curvature() -> None:
    # kappa(s) varies in all three components: frames integrated to rtol 1e-13, recovered to
    # 1e-6 (measured 2e-7 with the Magnus correction, 2.5e-5 without)
    from scipy.integrate import solve_ivp

    def kap(t: float) -> np.ndarray:
        return np.array([0.05 * np.cos(t / 7), -0.04 + 0.002 * t, 0.03 * np.sin(t / 5)])

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        r = y[:9].reshape(3, 3)
        return np.concatenate([(r @ hat(kap(t))).ravel(), r[:, 2]])

    s = np.arange(N, dtype=float)
    y0 = np.concatenate([np.array([[0, 0, 1], [1, 0, 0], [0, 1, 0]], float).ravel(), [0, 0, 0]])
    sol = solve_ivp(rhs, (0, L), y0, method="DOP853", rtol=1e-13, atol=1e-14, t_eval=s)
    frames = sol.y[:9].T.reshape(-1, 3, 3)
    inv = invert_shape(sol.y[9:].T, (0, 0.001, 0.001), (0, 0, 0), frames=frames, s=s)
    exact = np.array([kap(t) for t in s])
    assert np.abs(inv.curvature - exact).max() < 1e-6
    assert np.abs(cv.frame_curvature(s, frames, magnus=False) - exact).max() > 1e-5


def test_frames_of_a_planar_forward_solution() -> None:
    # frames from solve_forward: bend2 = kappa2 (1e-6), twist and bend1 vanish (1e-12)
    sol = forward("moment")
    inv = invert_shape(sol.positions, *CASES["moment"], frames=sol.frames, s=sol.s)
    assert np.abs(inv.axes["bend2"].kappa - sol.curvature[:, 1]).max() < 1e-6
    assert np.abs(inv.axes["twist"].kappa).max() < 1e-12
    assert np.abs(inv.axes["bend1"].kappa).max() < 1e-12
    assert inv.planar is not None and inv.plane_angle == 0.0
    assert np.abs(inv.planar.moment - sol.moment[:, 1]).max() < 1e-12
    assert np.abs(inv.theta - sol.planar.theta).max() < 1e-12


# ----------------------------------------------------------------------------- plug-in


def test_callable_method_gets_station_angles() -> None:
    # a callable f(s, theta) receives theta at the stations (accurate to 1e-7 rad here)
    sol = forward("weak")
    seen = {}

    def grad(s: np.ndarray, theta: np.ndarray, *, edge: int = 2) -> np.ndarray:
        seen["theta"] = theta
        return np.gradient(theta, s, edge_order=edge)

    inv = invert_shape(sol.positions, *CASES["weak"], s=sol.s, method=grad, edge=2)
    assert np.abs(seen["theta"] - sol.planar.theta).max() < 1e-7
    assert inv.method == "grad"
    assert np.abs(inv.planar.kappa - sol.curvature[:, 1]).max() < 5e-3  # np.gradient is O(h^2)


def test_registered_method_by_name() -> None:
    sol = forward("weak")
    cv.register_method("test-gradient", lambda s, th: np.gradient(th, s))
    inv = invert_shape(sol.positions, *CASES["weak"], s=sol.s, method="test-gradient")
    assert inv.method == "test-gradient"
    with pytest.raises(ValueError, match="built-in"):
        cv.register_method("tikhonov", lambda s, th: th)
    with pytest.raises(ValueError, match="takes"):
        cv.register_method("x", lambda s, th: th, takes="frames")


def test_registered_points_method() -> None:
    # takes="points": the plug-in gets s and the in-plane points (u, v) from the clamp, as
    # rodlaw.rod.inverse.filtering.curvature_by_filter expects; here it runs the built-in fd on them
    sol = forward("moment")
    got = {}

    def from_points(s: np.ndarray, pts: np.ndarray) -> np.ndarray:
        got["pts"] = pts
        return cv.estimate(s, pts[:, 0], pts[:, 1], "fd").kappa

    cv.register_method("test-points", from_points, takes="points")
    inv = invert_shape(sol.positions, *CASES["moment"], s=sol.s, method="test-points")
    assert got["pts"].shape == (N, 2)
    assert np.abs(got["pts"] - sol.positions[:, :2]).max() < 1e-15
    assert np.abs(inv.planar.kappa - sol.curvature[:, 1]).max() < 3e-5  # fd(4), as above


def test_law_samples_and_weights() -> None:
    sol = forward("weak")
    inv = invert_shape(sol.positions, *CASES["weak"], s=sol.s)
    assert isinstance(inv, InverseResult)
    w = inv.planar.weight
    assert w.sum() == pytest.approx(L, rel=1e-14)  # trapezoid weights
    assert w[0] == pytest.approx(0.5) and w[1] == pytest.approx(1.0)
    with pytest.raises(AttributeError):
        inv.planar.kappa = np.zeros(N)  # type: ignore[misc]
    with pytest.raises(ValueError, match="moment"):
        LawSamples(np.arange(3.0), np.zeros(3), np.zeros(2), np.ones(3))


# ----------------------------------------------------------------------------- bad input


def test_bad_input_names_what_is_wrong() -> None:
    sol = forward("weak")
    p, f, m, s = sol.positions, *CASES["weak"], sol.s
    cases = [
        (dict(points=p[:4], s=s[:4]), "at least 5"),
        (dict(points=p[:, :1]), "shape"),
        (dict(points=np.where(np.arange(N)[:, None] == 7, np.nan, p)), "station 7"),
        (dict(s=s[::-1]), "strictly increasing"),
        (dict(s=np.r_[s[:5], s[4], s[6:]]), "strictly increasing"),
        (dict(s=s[:-1]), "shape"),
        (dict(s=s + 1), "start at 0"),
        (dict(force=(0, np.nan, 0)), "force"),
        (dict(moment=(0, 0, np.inf)), "moment"),
        (dict(force=(0, 1)), "force"),
        (dict(frames=np.ones((N, 3))), "frames"),
        (dict(frames=np.where(np.arange(N)[:, None, None] == 3, np.inf, sol.frames)), "finite"),
        (dict(frames=2 * sol.frames), "rotation"),
        (dict(points=np.r_[p[:3], p[2:3], p[4:]]), "coincide"),
        (dict(method="kalman-nope"), "method must be one of"),
        (dict(method="savgol", window=8), "window must be odd"),
        (dict(method="fd", order=1), "order"),
        (dict(method="tikhonov", rule="aic"), "rule"),
        (dict(method="tikhonov", lam=-1), "lam"),
        (dict(moment_route="both"), "moment_route"),
        (dict(frames=sol.frames, moment_route="state"), "moment_route"),
        (dict(noise=0.0), "noise"),
    ]
    for kw, msg in cases:
        args = dict(points=p, force=f, moment=m, s=s) | kw
        with pytest.raises(ValueError, match=msg):
            invert_shape(**args)


@pytest.mark.parametrize("n", [5, 6])
def test_few_stations_work_with_every_method(n: int) -> None:
    # 5 or 6 stations (h = 7.5 or 6): defaults shrink (degree 3, savgol window 5); the error is
    # then the discretization's, measured <= 2.4e-3 (of kappa(0) = 0.073); accepted 5e-3
    sol = solve_forward(Rod(L, (LinearLaw(EI), LinearLaw(EI))), force=CASES["weak"][0],
                        stations=n)
    for method in ("tikhonov", "spline", "fd", "savgol"):
        inv = invert_shape(sol.positions, *CASES["weak"], s=sol.s, method=method)
        assert np.abs(inv.planar.kappa - sol.curvature[:, 1]).max() < 5e-3, method


def test_knobs_are_used() -> None:
    # the degree knob changes the representation: cubic vs quintic kappa differ by > 1e-7
    a = kappa_error("strong", degree=3)
    b = kappa_error("strong", degree=5)
    assert np.abs(a - b).max() > 1e-7
    fit = invert_shape(forward("weak").positions, *CASES["weak"], s=forward("weak").s,
                       method="savgol", window=11, order=3).fit
    assert fit is not None and fit.info["window"] == 11 and fit.info["order"] == 3
