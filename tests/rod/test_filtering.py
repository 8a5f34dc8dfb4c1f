"""Filter-based curvature reconstruction (rodlaw.rod.inverse.filtering) on forward-solver shapes.

Shapes: L = 30, EI = 1.25, dead tip force (0, 0.004, 0) and (0, 0.02, 0), 31 stations
(s = 0..30), exact curvature = sol.curvature[:, 1]. Noise: Gaussian, standard deviation 1e-3 on
each coordinate of stations 1..30 (the clamp station is exact, as in rodlaw's measurement
model), seeds 0..9.

Reference for the noisy case: a smoothing spline (scipy.interpolate.make_smoothing_spline,
smoothing chosen by GCV) of the chord tangent angles against the chord midpoints,
differentiated and evaluated at the stations.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.interpolate import make_smoothing_spline

import rodlaw.rod.inverse.filtering as fl
from rodlaw.rod.forward.rod import Rod, solve_forward
from rodlaw.rod.inverse.filtering import (
    curvature_by_filter,
    gdm_filter,
    planar_step,
    reconstruct_curvature,
)
from rodlaw.rod.laws import LinearLaw

L, EI, NOISE, SEEDS = 30.0, 1.25, 1e-3, range(10)
FORCES = (0.004, 0.02)


def _shape(force: float, stations: int | np.ndarray = 31) -> tuple[np.ndarray, ...]:
    rod = Rod(length=L, bending=(LinearLaw(EI), LinearLaw(EI)))
    sol = solve_forward(rod, force=(0, force, 0), stations=stations)
    return sol.s, sol.positions[:, :2].copy(), sol.curvature[:, 1].copy(), sol.planar.theta


def _noisy(points: np.ndarray, seed: int) -> np.ndarray:
    out = points.copy()
    out[1:] += NOISE * np.random.default_rng(seed).standard_normal((points.shape[0] - 1, 2))
    return out


def _spline_curvature(s: np.ndarray, points: np.ndarray) -> np.ndarray:
    d = np.diff(points, axis=0)
    phi = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    spline = make_smoothing_spline(0.5 * (s[1:] + s[:-1]), phi)  # lam=None: GCV
    return spline.derivative()(s)


def _rms(e: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(e))))


@pytest.fixture(scope="module", params=FORCES, ids=lambda f: f"F={f}")
def noisy_runs(request: pytest.FixtureRequest) -> dict:
    s, p, k, _ = _shape(request.param)
    runs: dict = {"kappa": k, "kalman": [], "gdm": [], "spline": []}
    for seed in SEEDS:
        pn = _noisy(p, seed)
        runs["kalman"].append(reconstruct_curvature(s, pn))  # noise estimated
        runs["gdm"].append(reconstruct_curvature(s, pn, method="gdm", noise=NOISE))
        runs["spline"].append(_spline_curvature(s, pn))
    return runs


# --------------------------------------------------------------------------- kinematics


def test_planar_step_is_the_arc_for_constant_curvature() -> None:
    rng = np.random.default_rng(0)
    th, k, h = rng.uniform(-3, 3, 50), rng.uniform(-0.5, 0.5, 50), rng.uniform(0.2, 2.0, 50)
    dp, jac = planar_step(th, k, 0.0, h)
    exact = np.stack([(np.sin(th + k * h) - np.sin(th)) / k,
                      (np.cos(th) - np.cos(th + k * h)) / k], axis=1)
    # 4-point Gauss-Legendre: error <= 6e-10 h (|k| h)^8 <= 6e-10 h here
    assert np.allclose(dp, exact, rtol=0, atol=1e-9 * h.max())
    # Jacobian against central differences (tolerance: 1e-7, the difference error)
    eps = 1e-6
    for j, (dth, dk, ddk) in enumerate(((eps, 0, 0), (0, eps, 0), (0, 0, eps))):
        plus, _ = planar_step(th + dth, k + dk, 0.1 + ddk, h)
        minus, _ = planar_step(th - dth, k - dk, 0.1 - ddk, h)
        _, jac = planar_step(th, k, 0.1, h)
        assert np.allclose(jac[:, :, j], (plus - minus) / (2 * eps), rtol=0, atol=1e-7)


# --------------------------------------------------------------------------- clean data


@pytest.mark.parametrize("force", FORCES)
def test_clean_curvature_kalman(force: float) -> None:
    s, p, k, theta = _shape(force)
    res = reconstruct_curvature(s, p)
    kmax = np.abs(k).max()
    # measured 2.9e-6 (F=0.004) and 5.9e-6 (F=0.02) of max|kappa|; bound 5e-5
    assert np.abs(res.kappa - k).max() <= 5e-5 * kmax
    # measured 4e-8 and 3e-7 rad; bound 2e-6 rad
    assert np.abs(res.theta - theta).max() <= 2e-6
    assert res.method == "kalman-irw" and res.noise_estimated
    assert res.noise < 1e-8  # the forward solve is accurate to ~1e-10
    assert res.kappa.shape == res.kappa_std.shape == res.theta.shape == (31,)
    assert np.isfinite(res.log_likelihood)


@pytest.mark.parametrize("force", FORCES)
def test_clean_curvature_gdm(force: float) -> None:
    s, p, k, theta = _shape(force)
    res = reconstruct_curvature(s, p, method="gdm")
    kmax = np.abs(k).max()
    # unregularised finite differences of chord angles, O(h^2 kappa'') plus linear
    # extrapolation at the two ends: measured max 4.9e-3 / 1.0e-2 and rms 8.8e-4 / 1.8e-3 of
    # max|kappa|; bounds 2e-2 and 3e-3
    assert np.abs(res.kappa - k).max() <= 2e-2 * kmax
    assert _rms(res.kappa - k) <= 3e-3 * kmax
    assert np.abs(res.theta - theta).max() <= 5e-3  # O(h^2 kappa'), measured 6e-4 / 2.6e-3
    assert res.method == "gdm-tangent" and res.log_likelihood is None


def test_nonuniform_stations() -> None:
    st = np.arange(31.0)
    st[1:-1] += np.random.default_rng(3).uniform(-0.3, 0.3, 29)
    for force in FORCES:
        s, p, k, _ = _shape(force, st)
        kmax = np.abs(k).max()
        kal = reconstruct_curvature(s, p)
        gdm = reconstruct_curvature(s, p, method="gdm", noise=NOISE)
        # measured 4.5e-6 / 1.3e-5 (kalman) and 5.1e-3 / 6.6e-3 (gdm) of max|kappa|
        assert np.abs(kal.kappa - k).max() <= 1e-4 * kmax
        assert np.abs(gdm.kappa - k).max() <= 2e-2 * kmax


def test_rotated_data_with_theta0_give_the_same_curvature() -> None:
    s, p, _, _ = _shape(0.004)
    pn = _noisy(p, 1)
    a = 0.7
    rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    moved = (pn - pn[0]) @ rot.T + np.array([3.0, -2.0])
    for method in ("kalman", "gdm"):
        ref = reconstruct_curvature(s, pn, method=method, noise=NOISE)
        res = reconstruct_curvature(s, moved, method=method, noise=NOISE, theta0=a)
        # the model is invariant under rigid motions (tolerance: 1e-6 of max|kappa|)
        assert np.allclose(res.kappa, ref.kappa, rtol=0, atol=1e-6 * np.abs(ref.kappa).max())
        assert np.allclose(res.theta, ref.theta + a, rtol=0, atol=1e-7)


# --------------------------------------------------------------------------- noisy data


def test_noisy_kalman_beats_the_smoothing_spline(noisy_runs: dict) -> None:
    k = noisy_runs["kappa"]
    kal = np.mean([_rms(r.kappa - k) for r in noisy_runs["kalman"]])
    spl = np.mean([_rms(c - k) for c in noisy_runs["spline"]])
    # the bar: no worse than twice the spline; measured ratio 0.091 (F=0.004) and
    # 0.112 (F=0.02) (the spline is worst at the ends; on stations 2..28 the ratio is 0.27 /
    # 0.19)
    assert kal <= 2.0 * spl


def test_noise_is_estimated(noisy_runs: dict) -> None:
    est = np.mean([r.noise for r in noisy_runs["kalman"]])
    # profile maximum likelihood: measured mean 0.973e-3 / 0.966e-3; tolerance 15%
    assert abs(est - NOISE) <= 0.15 * NOISE
    assert all(r.noise_estimated for r in noisy_runs["kalman"])


@pytest.mark.parametrize("method", ["kalman", "gdm"])
def test_kappa_std_is_calibrated(noisy_runs: dict, method: str) -> None:
    k = noisy_runs["kappa"]
    z = np.concatenate([(r.kappa - k) / r.kappa_std for r in noisy_runs[method]])
    inside = np.mean(np.abs(z) < 2.0)
    # nominal 95%; band 80-100% pooled over 10 seeds (measured kalman 99.0 / 100%, gdm
    # 93.9 / 95.8%) and RMS of the standardised error in [0.4, 1.5] (measured kalman
    # 0.68 / 0.62: conservative; gdm 0.98 / 0.97)
    assert 0.80 <= inside <= 1.0
    assert 0.4 <= float(np.sqrt(np.mean(z * z))) <= 1.5


def test_random_walk_prior_works_on_noisy_data() -> None:
    for force in FORCES:
        s, p, k, _ = _shape(force)
        errs, refs = [], []
        for seed in range(5):
            pn = _noisy(p, seed)
            res = reconstruct_curvature(s, pn, prior="rw")  # noise estimated
            assert res.method == "kalman-rw"
            errs.append(_rms(res.kappa - k))
            refs.append(_rms(_spline_curvature(s, pn) - k))
        # measured ratio 0.75 (F=0.004) and 0.57 (F=0.02); the irw default is ~0.1
        assert np.mean(errs) <= 2.0 * np.mean(refs)


# --------------------------------------------------------------------------- refusals


def test_positions_only_gdm_is_refused() -> None:
    s, p, _, _ = _shape(0.004)
    with pytest.raises(ValueError, match=r"C G = 0"):
        reconstruct_curvature(s, p, method="gdm", measurement="positions", noise=NOISE)


@pytest.mark.parametrize(
    ("s", "points", "kwargs", "match"),
    [
        (np.arange(4.0), np.zeros((4, 2)), {}, "at least 5"),
        (np.array([0, 1, 3, 2, 4.0]), np.c_[np.arange(5.0), np.zeros(5)], {}, "increasing"),
        (np.arange(5.0), np.c_[np.arange(5.0), [0, 0, np.nan, 0, 0]], {}, "finite"),
        (np.array([0, 1, np.nan, 3, 4.0]), np.c_[np.arange(5.0), np.zeros(5)], {}, "finite"),
        (np.arange(5.0), np.zeros((6, 2)), {}, "shape"),
        (np.arange(5.0), np.c_[np.arange(5.0), np.zeros(5), np.arange(5.0)], {}, "plane"),
        (np.arange(5.0), np.c_[np.arange(5.0), np.zeros(5)], {"noise": 0.0}, "noise"),
        (np.arange(5.0), np.c_[np.arange(5.0), np.zeros(5)], {"noise": np.nan}, "noise"),
        (np.arange(5.0), np.c_[np.arange(5.0), np.zeros(5)], {"method": "ekf"}, "method"),
        (np.arange(5.0), np.c_[np.arange(5.0), np.zeros(5)], {"prior": "iirw"}, "prior"),
        (np.arange(5.0), np.c_[np.arange(5.0), np.zeros(5)], {"max_iter": 0}, "max_iter"),
    ],
)
def test_bad_input_raises_value_error(s: np.ndarray, points: np.ndarray, kwargs: dict,
                                      match: str) -> None:
    with pytest.raises(ValueError, match=match):
        reconstruct_curvature(s, points, **kwargs)


def test_planar_xyz_points_and_the_plugin_wrapper() -> None:
    s, p, _, _ = _shape(0.004)
    pn = _noisy(p, 2)
    ref = reconstruct_curvature(s, pn, noise=NOISE)
    xyz = reconstruct_curvature(s, np.c_[pn, np.zeros(31)], noise=NOISE)
    assert np.array_equal(xyz.kappa, ref.kappa)
    plug = curvature_by_filter(s, pn, noise=NOISE)
    assert isinstance(plug, np.ndarray) and plug.shape == (31,)
    assert np.array_equal(plug, ref.kappa)
    fixed = reconstruct_curvature(s, pn, noise=NOISE, log10_lambda=-1.0)
    assert fixed.hyper["log10_lambda"] == -1.0


# --------------------------------------------------------------------------- the GDM filter


def _random_system(seed: int, N: int = 12) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    m, p, r = 3, 1, 2
    A = np.eye(m) + 0.1 * rng.standard_normal((N, m, m))
    G = rng.standard_normal((N, m, p))
    C = rng.standard_normal((N, r, m))
    Q = np.array([0.01 * (a @ a.T) + 0.01 * np.eye(m) for a in rng.standard_normal((N, m, m))])
    R = np.tile(0.05 * np.eye(r), (N, 1, 1))
    return A, G, C, Q, R


def test_gdm_filter_is_the_kalman_filter_with_an_infinite_input_variance() -> None:
    # Kitanidis / Gillijns-De Moor: the unbiased minimum-variance state estimate is the limit
    # of the Kalman filter in which the unknown input is white noise of variance V -> inf
    A, G, C, Q, R = _random_system(1)
    N, m = A.shape[0], A.shape[1]
    rng = np.random.default_rng(2)
    y = rng.standard_normal((N, 2))
    x0, P0 = np.zeros(m), 0.1 * np.eye(m)
    res = gdm_filter(A, G, C, Q, R, y, x0, P0)
    V = 1e6
    x, P = x0.copy(), P0.copy()
    for k in range(N):
        x = A[k] @ x
        P = A[k] @ P @ A[k].T + Q[k] + V * G[k] @ G[k].T
        S = C[k] @ P @ C[k].T + R[k]
        K = P @ C[k].T @ np.linalg.inv(S)
        x = x + K @ (y[k] - C[k] @ x)
        IKC = np.eye(m) - K @ C[k]
        P = IKC @ P @ IKC.T + K @ R[k] @ K.T  # Joseph form: V = 1e6 needs it
        # O(1/V) = 1e-6 relative agreement expected (measured 1e-7); tolerance 1e-5
        assert np.allclose(res.x[k + 1], x, rtol=0, atol=1e-5 * np.abs(x).max())
        assert np.allclose(res.P[k + 1], P, rtol=0, atol=1e-5 * np.abs(P).max())


def test_gdm_filter_recovers_an_arbitrary_input_without_noise() -> None:
    A, G, C, Q, R = _random_system(3)
    N, m = A.shape[0], A.shape[1]
    d = np.random.default_rng(4).standard_normal((N, 1)) * 10.0
    x = np.zeros((N + 1, m))
    x[0] = [1.0, -2.0, 0.5]
    for k in range(N):
        x[k + 1] = A[k] @ x[k] + G[k] @ d[k]
    y = np.einsum("kij,kj->ki", C, x[1:])
    res = gdm_filter(A, G, C, Q, R, y, x[0], np.zeros((m, m)))
    # unbiased: exact data give the input and the state exactly (tolerance: rounding)
    assert np.allclose(res.d, d, rtol=0, atol=1e-9 * np.abs(d).max())
    assert np.allclose(res.x, x, rtol=0, atol=1e-9 * np.abs(x).max())


def test_gdm_filter_refuses_when_the_input_misses_the_output() -> None:
    A, G, C, Q, R = _random_system(5)
    G = np.zeros_like(G)
    G[:, 2, 0] = 1.0
    C = C.copy()
    C[:, :, 2] = 0.0  # C G = 0
    with pytest.raises(ValueError, match=r"rank\(C G\) = 0 < 1"):
        gdm_filter(A, G, C, Q, R, np.zeros((A.shape[0], 2)), np.zeros(3), np.eye(3))


def test_gdm_tangent_is_the_batch_gls_solution() -> None:
    # Independent batch formulation: every chord angle is the only measurement of its midpoint
    # tangent, so theta(m) = phi; the inputs are their differences; the covariance follows from
    # the chord-angle Jacobian with respect to the points (clamp exact).
    s, p, _, _ = _shape(0.02)
    pn = _noisy(p, 7)
    res = reconstruct_curvature(s, pn, method="gdm", noise=NOISE)
    n = s.size
    d = np.diff(pn, axis=0)
    c = np.hypot(d[:, 0], d[:, 1])
    phi = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    normal = np.stack([-d[:, 1], d[:, 0]], axis=1) / c[:, None]
    J = np.zeros((n - 1, 2 * (n - 1)))  # d phi / d (points 1..n-1)
    for k in range(n - 1):
        J[k, 2 * k:2 * k + 2] = normal[k] / c[k]
        if k > 0:
            J[k, 2 * k - 2:2 * k] = -normal[k] / c[k]
    cov_phi = NOISE**2 * J @ J.T
    h = np.diff(s)
    mid = 0.5 * (s[1:] + s[:-1])
    ell = np.r_[0.5 * h[0], 0.5 * (h[:-1] + h[1:])]
    D = (np.eye(n - 1) - np.eye(n - 1, k=-1)) / ell[:, None]
    inputs = D @ phi - np.r_[0.0, np.zeros(n - 2)]  # theta0 = 0 drops out of the first row
    loc = np.r_[0.5 * (s[0] + mid[0]), 0.5 * (mid[:-1] + mid[1:])]
    T = np.zeros((n, n - 1))
    for i, si in enumerate(s):
        j = min(max(int(np.searchsorted(loc, si)) - 1, 0), n - 3)
        w = (si - loc[j]) / (loc[j + 1] - loc[j])
        T[i, j], T[i, j + 1] = 1 - w, w
    kappa = T @ inputs
    std = np.sqrt(np.diag(T @ D @ cov_phi @ D.T @ T.T))
    assert np.allclose(res.kappa, kappa, rtol=0, atol=1e-12)  # same numbers up to rounding
    assert np.allclose(res.kappa_std, std, rtol=1e-8)


# --------------------------------------------------------------------------- the smoother


@pytest.mark.parametrize("order", [1, 2])
def test_kalman_smoother_is_the_dense_batch_solution(order: int) -> None:
    # The filter + modified Bryson-Frazier smoother + diffuse initial curvature against the
    # dense generalised-least-squares ("universal kriging") solution of the same linear model.
    s, p, _, _ = _shape(0.004, 11)
    y = p[1:] + 0.01 * np.random.default_rng(1).standard_normal((10, 2))
    m, h = 3 + order, np.diff(s)
    N, n = h.size, s.size
    F, u, Q = fl._linearise(fl._initial_nominal(s, p, 0.0, order), h, order, float(h.mean()))
    lam = 3.0
    x0 = np.zeros(m)
    X0 = np.zeros((m, order))
    X0[3:] = np.eye(order)
    fw = fl._forward(F, u, Q, np.array([lam]), y, x0, X0)
    zs, cov = fl._smooth(F, fw, 0)
    ll, _ = fl._loglik(fw, 2 * N, 1.0)
    a = np.zeros((n, m))
    T = np.zeros((n, m, order))
    a[0], T[0] = x0, X0
    for k in range(N):
        a[k + 1], T[k + 1] = F[k] @ a[k] + u[k], F[k] @ T[k]
    Lw = np.zeros((n * m, N * m))
    for j in range(N):
        M = np.eye(m)
        for k in range(j + 1, n):
            Lw[k * m:(k + 1) * m, j * m:(j + 1) * m] = M
            if k < N:
                M = F[k] @ M
    Cw = np.zeros((N * m, N * m))
    for j in range(N):
        Cw[j * m:(j + 1) * m, j * m:(j + 1) * m] = lam * Q[j]
    H = np.zeros((2 * N, n * m))
    for k in range(1, n):
        H[2 * k - 2, k * m], H[2 * k - 1, k * m + 1] = 1.0, 1.0
    Sz = Lw @ Cw @ Lw.T
    Sy = H @ Sz @ H.T + np.eye(2 * N)
    Syi = np.linalg.inv(Sy)
    B = H @ T.reshape(n * m, order)
    r = y.ravel() - H @ a.ravel()
    Ab = B.T @ Syi @ B
    beta = np.linalg.solve(Ab, B.T @ Syi @ r)
    Gk = Sz @ H.T @ Syi
    mean = a.ravel() + T.reshape(n * m, order) @ beta + Gk @ (r - B @ beta)
    Dm = T.reshape(n * m, order) - Gk @ B
    cz = (Sz - Gk @ H @ Sz + Dm @ np.linalg.solve(Ab, Dm.T)).reshape(n, m, n, m)
    e = r - B @ beta
    ll_dense = -0.5 * ((2 * N - order) * math.log(2 * math.pi) + np.linalg.slogdet(Sy)[1]
                       + np.linalg.slogdet(Ab)[1] + e @ Syi @ e)
    # tolerances: rounding of the dense inverses (1e-8 of the state scale, 1e-5 of the
    # largest variance, 1e-9 relative on the log-likelihood)
    assert np.allclose(zs, mean.reshape(n, m), rtol=0, atol=1e-8 * np.abs(mean).max())
    diag = cz[np.arange(n), :, np.arange(n), :]
    assert np.allclose(cov, diag, rtol=0, atol=1e-5 * np.abs(diag).max())
    assert ll[0] == pytest.approx(ll_dense, rel=1e-9)
