"""Closed-form elastica cantilever: linear limit, an independent shooting solver, equilibrium."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from rodlaw.rod.forward.elastica import ALPHA_MAX, elastica_shape, elastica_tip


def _shoot(
    length: float, EI: float, force: tuple[float, float], steps: int = 12
) -> dict[str, object]:
    """Independent reference: shooting on theta'(0) with solve_ivp (DOP853, rtol 1e-12).

    The load is ramped from zero in ``steps`` increments (Newton on theta'(L) = 0 with
    the variational equations at each increment), which follows the fundamental branch.
    """
    fx0, fy0 = force

    def solve(c: float, fx: float, fy: float, s_eval: np.ndarray | None = None) -> np.ndarray:
        def rhs(_s: float, z: np.ndarray) -> list[float]:
            th, w, _x, _y, dth, dw = z
            ct, st = math.cos(th), math.sin(th)
            return [w, -(fy * ct - fx * st) / EI, ct, st, dw, (fy * st + fx * ct) / EI * dth]

        sol = solve_ivp(
            rhs,
            (0.0, length),
            [0.0, c, 0.0, 0.0, 0.0, 1.0],
            method="DOP853",
            rtol=1e-12,
            atol=1e-14,
            t_eval=s_eval,
        )
        return sol.y if s_eval is not None else sol.y[:, -1]

    cs = [0.0]
    for j in range(1, steps + 1):
        lam = j / steps
        fx, fy = lam * fx0, lam * fy0
        c = 2 * cs[-1] - cs[-2] if len(cs) > 1 else cs[-1]  # linear predictor
        for _ in range(30):
            end = solve(c, fx, fy)
            dc = -end[1] / end[5]
            c += dc
            if abs(dc) < 1e-14 * max(1.0, abs(c)):
                break
        else:  # pragma: no cover - diagnostic only
            raise RuntimeError("reference shooting did not converge")
        cs.append(c)
    s_eval = np.linspace(0.0, length, 9)
    z = solve(cs[-1], fx0, fy0, s_eval)
    return {
        "x": z[2, -1],
        "y": z[3, -1],
        "theta": z[0, -1],
        "kappa0": cs[-1],
        "s": s_eval,
        "shape": z[:4],
    }


def test_small_load_matches_linear_beam_theory() -> None:
    L, EI, alpha = 1.7, 2.3, 1e-4
    P = alpha * EI / L**2
    r = elastica_tip(L, EI, (0.0, P))
    assert r["alpha"] == pytest.approx(alpha, rel=1e-14)
    assert r["tip"][1] == pytest.approx(P * L**3 / (3 * EI), rel=1e-4)
    assert r["tip_angle"] == pytest.approx(P * L**2 / (2 * EI), rel=1e-4)
    assert r["root_moment"] == pytest.approx(P * L, rel=1e-4)
    # shortening is second order: L - x_L = (2/15) L (alpha/ ... ) ~ 1e-9 L here
    assert 0.0 < L - r["tip"][0] < 1e-8 * L


@pytest.mark.parametrize("alpha", [0.25, 1.0, 3.0, 10.0])
def test_transverse_force_matches_independent_shooting(alpha: float) -> None:
    L, EI = 1.3, 0.7
    force = (0.0, alpha * EI / L**2)
    r = elastica_tip(L, EI, force)
    ref = _shoot(L, EI, force)
    assert abs(r["tip"][0] - ref["x"]) < 1e-9 * L
    assert abs(r["tip"][1] - ref["y"]) < 1e-9 * L
    assert abs(r["tip_angle"] - ref["theta"]) < 1e-9
    assert abs(r["root_curvature"] - ref["kappa0"]) < 1e-9 / L


@pytest.mark.parametrize(
    ("angle_deg", "alpha"),
    [
        (45.0, 2.0),  # tension + shear
        (10.0, 5.0),  # tension-dominated
        (-60.0, 1.5),  # tension + downward shear
        (135.0, 1.0),  # compression + shear
        (170.0, 2.0),  # nearly axial compression, below the Euler load pi^2/4
        (-150.0, 1.8),  # compression + downward shear
        (160.0, 4.0),  # compression + shear beyond the Euler load, fundamental branch
    ],
)
def test_oblique_force_matches_independent_shooting(angle_deg: float, alpha: float) -> None:
    L, EI = 1.0, 1.0
    a = math.radians(angle_deg)
    P = alpha * EI / L**2
    force = (P * math.cos(a), P * math.sin(a))
    r = elastica_tip(L, EI, force)
    ref = _shoot(L, EI, force, steps=16)
    assert abs(r["tip"][0] - ref["x"]) < 1e-9 * L
    assert abs(r["tip"][1] - ref["y"]) < 1e-9 * L
    assert abs(r["tip_angle"] - ref["theta"]) < 1e-9


def test_known_value_alpha_one() -> None:
    # classic table (Bisshopp & Drucker 1945): alpha = 1 -> y/L = 0.3017, 1 - x/L = 0.0564
    r = elastica_tip(1.0, 1.0, (0.0, 1.0))
    ref = _shoot(1.0, 1.0, (0.0, 1.0))
    assert r["tip"][1] == pytest.approx(0.3017, abs=1e-4)
    assert 1.0 - r["tip"][0] == pytest.approx(0.0564, abs=1e-4)
    assert r["tip"][1] == pytest.approx(ref["y"], abs=1e-12)


@pytest.mark.parametrize("force", [(0.0, 2.0), (1.5, 2.0), (-0.8, 1.1), (0.4, -3.0), (-1.0, -0.3)])
def test_moment_equilibrium_along_the_rod(force: tuple[float, float]) -> None:
    L, EI = 2.0, 1.5
    fx, fy = force
    r = elastica_tip(L, EI, force)
    xL, yL = r["tip"]
    # clamp: EI theta'(0) equals the moment of the tip force about the origin
    assert r["root_moment"] == pytest.approx(xL * fy - yL * fx, rel=1e-12, abs=1e-13)
    # along the rod: EI theta'(s) (4th-order central differences of theta) = q(s)
    s = np.linspace(0.05, L - 0.05, 23)
    h = 1e-3
    th = [elastica_shape(L, EI, force, s + j * h)[2] for j in (-2, -1, 1, 2)]
    dth = (th[0] - 8 * th[1] + 8 * th[2] - th[3]) / (12 * h)
    x, y, _ = elastica_shape(L, EI, force, s)
    q = (xL - x) * fy - (yL - y) * fx
    assert np.allclose(EI * dth, q, rtol=0, atol=1e-9)
    # one-sided at the clamp: theta'(0) from the shape
    t0 = elastica_shape(L, EI, force, np.array([0.0, h, 2 * h, 3 * h, 4 * h]))[2]
    d0 = (-25 * t0[0] + 48 * t0[1] - 36 * t0[2] + 16 * t0[3] - 3 * t0[4]) / (12 * h)
    assert EI * d0 == pytest.approx(xL * fy - yL * fx, abs=1e-7)


@pytest.mark.parametrize("force", [(0.0, 3.0), (2.0, 1.0), (-1.0, 0.5)])
def test_shape_is_consistent(force: tuple[float, float]) -> None:
    L, EI = 1.0, 1.0
    s = np.linspace(0.0, L, 41)
    x, y, th = elastica_shape(L, EI, force, s)
    r = elastica_tip(L, EI, force)
    assert th[0] == pytest.approx(0.0, abs=1e-14)
    assert (x[0], y[0]) == pytest.approx((0.0, 0.0), abs=1e-14)
    assert np.allclose([x[-1], y[-1]], r["tip"], rtol=0, atol=1e-13)
    assert th[-1] == pytest.approx(r["tip_angle"], abs=1e-12)
    # inextensible: dx/ds = cos(theta), dy/ds = sin(theta)
    h = 1e-4
    sm = s[1:-1]
    xp, yp, _ = elastica_shape(L, EI, force, sm + h)
    xm, ym, _ = elastica_shape(L, EI, force, sm - h)
    assert np.allclose((xp - xm) / (2 * h), np.cos(th[1:-1]), atol=1e-7)
    assert np.allclose((yp - ym) / (2 * h), np.sin(th[1:-1]), atol=1e-7)
    # the whole shape agrees with the independent solver
    ref = _shoot(L, EI, force)
    xs, ys, ths = elastica_shape(L, EI, force, ref["s"])
    assert np.allclose(ths, ref["shape"][0], rtol=0, atol=1e-9)
    assert np.allclose(xs, ref["shape"][2], rtol=0, atol=1e-9 * L)
    assert np.allclose(ys, ref["shape"][3], rtol=0, atol=1e-9 * L)


def test_mirror_symmetry_and_scaling() -> None:
    a = elastica_tip(1.0, 1.0, (0.7, 1.9))
    b = elastica_tip(1.0, 1.0, (0.7, -1.9))
    assert np.allclose(b["tip"], a["tip"] * [1, -1], atol=1e-14)
    assert b["tip_angle"] == pytest.approx(-a["tip_angle"], abs=1e-14)
    # dimensional scaling: alpha and tip/L depend only on F L^2 / EI
    c = elastica_tip(3.0, 2.0, (0.7 * 2.0 / 9.0, 1.9 * 2.0 / 9.0))
    assert c["alpha"] == pytest.approx(a["alpha"], rel=1e-14)
    assert np.allclose(c["tip"] / 3.0, a["tip"], atol=1e-13)


@pytest.mark.parametrize("angle_deg", [90.0, 30.0, 150.0, 175.0, -100.0])
def test_tip_rotation_grows_monotonically_with_load(angle_deg: float) -> None:
    # the fundamental branch: |theta_L| increases continuously from 0 towards the
    # force direction as alpha grows (tip tangent -> F direction)
    a = math.radians(angle_deg)
    alphas = np.geomspace(1e-3, 0.999 * ALPHA_MAX, 60)
    th = np.array(
        [
            abs(elastica_tip(1.0, 1.0, (al * math.cos(a), al * math.sin(a)))["tip_angle"])
            for al in alphas
        ]
    )
    assert np.all(np.diff(th) > 0)
    assert th[-1] < abs(a) + 1e-12
    assert th[-1] == pytest.approx(abs(a), abs=0.02)


def test_straight_cases() -> None:
    for force in [(0.0, 0.0), (5.0, 0.0), (-2.0, 0.0)]:  # none, axial tension, compression < pi^2/4
        r = elastica_tip(2.0, 1.0, (force[0] / 4, force[1] / 4))
        assert np.array_equal(r["tip"], [2.0, 0.0])
        assert r["tip_angle"] == 0.0 and r["straight"]
        x, y, th = elastica_shape(2.0, 1.0, (force[0] / 4, force[1] / 4), [0.0, 1.0, 2.0])
        assert np.array_equal(x, [0.0, 1.0, 2.0]) and not y.any() and not th.any()


def test_unsupported_requests_raise() -> None:
    with pytest.raises(ValueError, match="Euler"):
        elastica_tip(1.0, 1.0, (-2.5, 0.0))  # axial compression, alpha > pi^2/4
    with pytest.raises(ValueError, match="supported"):
        elastica_tip(1.0, 1.0, (0.0, 1.01 * ALPHA_MAX))
    with pytest.raises(ValueError, match="branch"):
        elastica_tip(1.0, 1.0, (0.0, 1.0), branch=1)
    with pytest.raises(ValueError, match="EI"):
        elastica_tip(1.0, 0.0, (0.0, 1.0))
    with pytest.raises(ValueError, match=r"\[0, L\]"):
        elastica_shape(1.0, 1.0, (0.0, 1.0), [0.0, 1.5])
