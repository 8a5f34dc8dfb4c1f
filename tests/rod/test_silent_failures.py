"""No silent wrong answer from the forward rod (issue 13).

A returned solution's ``error_estimate`` must bound its actual error (here against closed forms:
the circle of a pure planar moment, the elastica of a dead force, the helix of a 3-D dead moment)
or the solve must raise; inputs whose magnitudes overflow are refused before any work; every
number returned is finite.

The factor: every test asserts ``true error <= error_estimate`` (factor 1). The estimates are
measurements (collocation: the position change to the solve with twice the Chebyshev
intervals; shooting: the final pass against one at other tolerances, and the clamp angle's
error carried through the tip angle's sensitivity; closed form: its measured accuracy). They
are bounds, not sharp: collocation reports at least its tolerance (``0.1 rtol L``) while its
spectral convergence leaves the true error far below; the shootings exceed their true error by
up to about 100x in these tests.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from rodlaw.rod import (
    CollocationError,
    LinearLaw,
    Rod,
    RodWarning,
    ShootingError,
    elastica_shape,
    elastica_tip,
    solve_collocation,
    solve_forward,
    solve_spatial,
)
from rodlaw.rod.forward import elastica
from rodlaw.rod.forward import rod as rod_module
from rodlaw.rod.forward.elastica import ALPHA_SERIES

EI, L = 1.25, 30.0
ROD = Rod(L, (LinearLaw(EI), LinearLaw(EI)), LinearLaw(EI))


def circle(moment: float, s: np.ndarray) -> np.ndarray:
    """The exact planar pure-moment shape: a circle of radius EI / M (x-y plane)."""
    r = EI / moment
    return np.stack([r * np.sin(s / r), r * (1 - np.cos(s / r)), 0 * s], axis=1)


def station_error(sol, exact: np.ndarray) -> float:
    return float(np.max(np.linalg.norm(sol.positions - exact, axis=1)))


# ---------------------------------------------------------------------- collocation, circle


@pytest.mark.parametrize("moment", [0.01, 0.1, 0.5, 1.0, 2.0, 3.0, 4.0, 4.5, 5.0, 6.0])
def test_collocation_estimate_bounds_the_circle(moment: float) -> None:
    """Before: estimate 3e-10 for every moment, true error 4.4e-5 L at M = 4, 4.5e-3 L at
    M = 4.5 and 0.10 L at M = 5 (theta is linear in s, so its Chebyshev tail vanished however
    many turns the tangent makes). Now the shape is refined until resolved or the solve raises;
    the tip winds up to 23 turns here (M = 6)."""
    try:
        sol = solve_forward(ROD, moment=(0, 0, moment), method="collocation")
    except CollocationError as exc:  # allowed, if it says what to change
        assert "max_nodes" in str(exc)
        return
    assert sol.method == "collocation" and sol.converged
    assert station_error(sol, circle(moment, sol.s)) <= sol.error_estimate
    assert sol.error_estimate <= 1e-6 * L  # the default budget resolves all of these


def test_collocation_beyond_its_budget_raises_and_says_what_to_change() -> None:
    """M = 100 winds the rod 382 turns: beyond 512 intervals; M = 5 needs more than 64."""
    with pytest.raises(CollocationError) as info:
        solve_forward(ROD, moment=(0, 0, 100), method="collocation")
    msg = str(info.value)
    assert "node budget max_nodes" in msg and "turns" in msg
    assert "--method shooting" in msg  # and what the other formulation can do, CLI-spelled
    with pytest.raises(CollocationError, match="max_nodes = 64"):
        solve_forward(ROD, moment=(0, 0, 5), method="collocation", max_nodes=64)
    sol = solve_forward(ROD, moment=(0, 0, 5), method="collocation", max_nodes=256)
    assert station_error(sol, circle(5.0, sol.s)) <= sol.error_estimate


def test_collocation_at_its_budget_reports_what_it_could_not_check() -> None:
    """At the node budget the finest solve is returned only with the change from the solve
    with half the intervals as its estimate (above the tolerance, and above the true error),
    or it raises."""
    tol = 1e-3
    sol = solve_collocation(LinearLaw(EI), L, (0.0, 0.0), 0.2, nodes=8, max_nodes=8, tol=tol)
    err = float(np.max(np.linalg.norm(sol.positions - circle(0.2, sol.s), axis=1)))
    assert tol * L < sol.error_estimate and err <= sol.error_estimate
    with pytest.raises(CollocationError, match="max_nodes = 8"):
        solve_collocation(LinearLaw(EI), L, (0.0, 0.0), 0.35, nodes=8, max_nodes=8, tol=tol)


def test_auto_uses_collocation_where_shooting_cannot() -> None:
    """A tip that turns more than half a turn: shooting refuses (CLI-spelled advice), auto
    then solves it by collocation."""
    with pytest.raises(ShootingError, match="--method collocation"):
        solve_forward(ROD, moment=(0, 0, 1.0), method="shooting")
    sol = solve_forward(ROD, moment=(0, 0, 1.0))
    assert sol.method == "collocation"
    assert station_error(sol, circle(1.0, sol.s)) <= sol.error_estimate


# ---------------------------------------------------------------------- forces, elastica

FORCES = [(alpha, angle) for alpha in (0.5, 5.0, 30.0, 90.0) for angle in (90, 30, 150, -60, 102)]


@pytest.mark.parametrize("method", ["elastica", "shooting", "collocation"])
@pytest.mark.parametrize(("alpha", "angle"), FORCES)
def test_force_estimates_bound_the_closed_form(method: str, alpha: float, angle: float) -> None:
    """Dead forces of alpha = |F| L^2 / EI up to 90 in five directions (150 and 102 degrees
    compress the rod past its Euler load): every station against the closed-form elastica
    (fundamental branch). The collocation used to answer alpha = 46, 102 degrees with a
    stable looped equilibrium 0.46 L away (Newton from the linear guess); it now follows the
    load from the straight rod when that guess is far off."""
    p = alpha * EI / L**2
    force = (p * math.cos(math.radians(angle)), p * math.sin(math.radians(angle)), 0.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RodWarning)  # several shooting roots past buckling
        sol = solve_forward(ROD, force=force, method=method, stations=41)
    x, y, _ = elastica_shape(L, EI, force[:2], sol.s)
    exact = np.stack([x, y, 0 * x], axis=1)
    assert sol.stable and station_error(sol, exact) <= sol.error_estimate


def test_elastica_is_accurate_for_small_loads() -> None:
    """The elliptic-integral differences cancel for small alpha (error ~ eps L / sqrt(alpha)):
    alpha = 7e-28 gave a tip 0.29 L from the straight rod, alpha = 7e-14 one 1e-8 L beyond L.
    Below ALPHA_SERIES a perturbation series replaces them: linear beam theory to O(alpha^2)."""
    for p in (1e-30, 1e-20, 1e-16, 1e-12, 1e-8, 1e-6):
        alpha = p * L**2 / EI
        tip = elastica_tip(L, EI, (0.0, p))
        assert tip["tip"][0] <= L
        assert abs(tip["tip"][1] - p * L**3 / (3 * EI)) <= (1e-14 + 10 * alpha**2) * L
        assert abs(tip["tip_angle"] - p * L**2 / (2 * EI)) <= 1e-14 + 10 * alpha**2
        sol = solve_forward(ROD, force=(0.0, p, 0.0))
        assert abs(sol.tip_position[1] - p * L**3 / (3 * EI)) \
            <= sol.error_estimate + 10 * alpha**2 * L


def test_series_and_closed_form_agree_where_they_meet(monkeypatch) -> None:
    """At alpha = ALPHA_SERIES both ways of the closed form agree (measured 1e-14 L)."""
    s = np.linspace(0.0, L, 11)
    for angle in (90, 30, 150, -120):
        a = math.radians(angle)
        force = (ALPHA_SERIES * EI / L**2) * np.array([math.cos(a), math.sin(a)])
        shapes = []
        for switch in (2 * ALPHA_SERIES, 0.0):  # the series, then the elliptic integrals
            monkeypatch.setattr(elastica, "ALPHA_SERIES", switch)
            shapes.append(np.array(elastica_shape(L, EI, force, s)))
            shapes.append(elastica_tip(L, EI, force)["tip"])
        assert np.abs(shapes[0][:2] - shapes[2][:2]).max() <= 1e-13 * L
        assert np.abs(shapes[0][2] - shapes[2][2]).max() <= 1e-13
        assert np.abs(shapes[1] - shapes[3]).max() <= 1e-13 * L


# ---------------------------------------------------------------------- shooting, random loads


def test_shooting_estimate_bounds_its_error_on_random_loads() -> None:
    """Dead and follower loads up to 0.9 of the Euler load, shear 0.004 and moment 0.1, against
    collocation at rtol 1e-12 (itself resolved to ~1e-11 L): the shooting's estimate used to
    miss the tip angle's own integration error (up to 3.1x optimistic)."""
    rng = np.random.default_rng(7)
    p_cr = math.pi**2 * EI / (4 * L**2)
    for _ in range(12):
        fx, fy, mz = rng.uniform(-0.9, 1.0), rng.uniform(-1, 1), rng.uniform(-1, 1)
        for follower in (False, True):
            args = {"force": (fx * p_cr, 0.004 * fy, 0.0), "moment": (0, 0, 0.1 * mz),
                    "follower": follower}
            a = solve_forward(ROD, method="shooting", **args)
            b = solve_forward(ROD, method="collocation", rtol=1e-12, **args)
            err = float(np.abs(a.positions - b.positions).max())
            assert err <= a.error_estimate + b.error_estimate


def test_large_dead_force_returns_the_stable_equilibrium() -> None:
    """alpha = 400: the shooting's scan of tip angles misses the stable root next to the force
    direction (it returned an unstable one, with a warning); auto now takes the collocation's
    stable answer, which matches the rod aligned with the force."""
    p = 400 * EI / L**2
    sol = solve_forward(ROD, force=(0.0, p, 0.0))
    assert sol.stable is True and sol.method == "collocation"
    assert abs(sol.tip_rotation[0, 2]) <= 1e-6  # the tip tangent along the force (+y)
    assert sol.tip_position[1] > 0.9 * L


# ---------------------------------------------------------------------- 3-D


def helix(moment: np.ndarray, s: np.ndarray) -> np.ndarray:
    """The exact 3-D shape of a dead tip moment on equal bending stiffnesses: a helix about
    M (the tangent precesses about M at the rate |M| / EI)."""
    mn = float(np.linalg.norm(moment))
    u, ex = moment / mn, np.array([1.0, 0.0, 0.0])
    ph = (mn * s / EI)[:, None]
    return (EI / mn) * (np.sin(ph) * ex + (1 - np.cos(ph)) * np.cross(u, ex)
                        + (ph - np.sin(ph)) * u.dot(ex) * u)


@pytest.mark.parametrize("size", [0.01, 0.1, 0.3])
def test_3d_dead_moment_estimate_bounds_the_helix(size: float) -> None:
    d = np.array([0.3, 0.5, 0.8]) / np.linalg.norm([0.3, 0.5, 0.8])
    sol = solve_forward(ROD, moment=size * d, stations=31)
    assert sol.model == "3d"
    assert station_error(sol, helix(size * d, sol.s)) <= sol.error_estimate


@pytest.mark.parametrize("rtol", [1e-4, 1e-6, 1e-8])
def test_3d_follower_estimate_bounds_its_error(rtol: float) -> None:
    """A follower force in a plane turned 40 degrees about x on equal bending laws is the
    planar problem turned: the 3-D estimate (rtol L before) was up to 2.7x optimistic."""
    b = math.radians(40)
    turn = np.array([[1, 0, 0], [0, math.cos(b), -math.sin(b)], [0, math.sin(b), math.cos(b)]])
    ref = solve_forward(ROD, force=(0, 0.1, 0), follower=True, method="collocation",
                        rtol=1e-12, stations=21)
    sol = solve_spatial((LinearLaw(EI),) * 3, L, turn @ np.array([0, 0.1, 0]), (0, 0, 0),
                        follower=True, rtol=rtol, atol=1e-2 * rtol, stations=21)
    err = float(np.max(np.linalg.norm(sol.positions - ref.positions @ turn.T, axis=1)))
    assert err <= sol.error_estimate


# ---------------------------------------------------------------------- magnitudes


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"length": 1e300}, r"length must be a finite number in \[1e-100, 1e\+100\]"),
    ({"length": 1e-300}, r"length must be a finite number in \[1e-100, 1e\+100\]"),
    ({"ei": 1e300}, r"bending\[0\].*stiffness at zero curvature must lie in \[1e-100"),
    ({"ei": 1e-300}, r"bending\[0\].*stiffness at zero curvature must lie in \[1e-100"),
    ({"force": (0, 1e200, 0)}, r"force is too large.*\|F\| L\^2 / EI = 10\^202.*at most 1e\+12"),
    ({"force": (1e300, 1e300, 0)}, r"force is too large"),  # its norm overflows
    ({"moment": (0, 0, 1e300)}, r"moment is too large.*\|M\| L / EI"),
    ({"force": (0, math.inf, 0)}, r"force must be 3 finite numbers"),
    ({"moment": (math.nan, 0, 0)}, r"moment must be 3 finite numbers"),
])
def test_overflowing_inputs_are_named_before_work(kwargs, match) -> None:
    """``rodlaw rod --length 1e300`` ended in an OverflowError (``length**2`` in the closed
    form); now every magnitude whose products overflow is a ValueError naming it and its
    range, raised before any solve."""
    with pytest.raises(ValueError, match=match):
        ei = kwargs.get("ei", EI)
        rod = Rod(kwargs.get("length", L), (LinearLaw(ei), LinearLaw(ei)), LinearLaw(ei))
        solve_forward(rod, force=kwargs.get("force", (0, 0.004, 0)),
                      moment=kwargs.get("moment", (0, 0, 0)))


@pytest.mark.parametrize("method", ["elastica", "shooting", "collocation", "auto-3d"])
@pytest.mark.parametrize(("length", "ei"), [(1e-8, 2e-28), (1e-90, 1.0), (1e90, 1e-90),
                                            (2000.0, 1e9)])
def test_extreme_but_valid_scales_are_solved_in_units(method, length, ei) -> None:
    """Lengths and stiffnesses far from 1 (SI units of DNA: L = 10 nm, EI = 2e-28 N m^2) are
    solved in scaled units: the dimensionless answer is the one of L = EI = 1. Before, the
    collocation refused L = 1e-3 and the shooting failed at L = 1e-90."""
    rod = Rod(length, (LinearLaw(ei),) * 2, LinearLaw(ei))
    unit = ei / length**2
    force = np.array([0.3, 3.0, 0.0]) * unit
    exact = elastica_tip(1.0, 1.0, (0.3, 3.0))["tip"]
    if method == "auto-3d":  # the same force turned 0.5 rad about x
        force = np.array([0.3, 3.0 * math.cos(0.5), 3.0 * math.sin(0.5)]) * unit
        sol = solve_forward(rod, force=force)
        tip = sol.tip_position / length
        err = math.hypot(tip[0] - exact[0], math.hypot(tip[1], tip[2]) - exact[1])
    else:
        sol = solve_forward(rod, force=force, method=method)
        err = float(np.abs(sol.tip_position[:2] / length - exact).max())
    assert err <= sol.error_estimate / length <= 1e-6
    assert all(np.all(np.isfinite(v)) for v in (sol.positions, sol.moment, sol.curvature))


class Stiffening:
    """Q = EI (k + c k^3 / k0^2): a nonlinear law with its own curvature scale k0."""

    def __init__(self, ei: float, c: float, k0: float) -> None:
        self.ei, self.c, self.k0 = ei, c, k0

    def moment(self, k):
        k = np.asarray(k, dtype=float)
        return self.ei * (k + self.c * k**3 / self.k0**2)

    def stiffness(self, k):
        k = np.asarray(k, dtype=float)
        return self.ei * (1 + 3 * self.c * k**2 / self.k0**2)

    def curvature(self, q):
        q = np.asarray(q, dtype=float)
        k = q / self.ei
        for _ in range(80):
            k = k - (self.moment(k) - q) / self.stiffness(k)
        return k


@pytest.mark.parametrize("method", ["shooting", "collocation"])
def test_general_law_at_another_scale_is_similar(method: str) -> None:
    """The same nonlinear rod in units 1e-7 times smaller (length), 1e-20 times (stiffness):
    the shape scales exactly with the length (similarity), within both estimates."""
    lam, mu = 1e-7, 1e-20
    big = Rod(L, (Stiffening(EI, 2.0, 0.05),) * 2, LinearLaw(EI))
    small = Rod(L * lam, (Stiffening(EI * mu, 2.0, 0.05 / lam),) * 2, LinearLaw(EI * mu))
    a = solve_forward(big, force=(0.001, 0.004, 0), moment=(0, 0, 0.01), method=method)
    b = solve_forward(small, force=(0.001 * mu / lam**2, 0.004 * mu / lam**2, 0),
                      moment=(0, 0, 0.01 * mu / lam), method=method)
    err = float(np.abs(b.positions / lam - a.positions).max())
    assert err <= a.error_estimate + b.error_estimate / lam
    assert np.allclose(b.moment * lam / mu, a.moment, rtol=1e-6, atol=1e-9)


# ---------------------------------------------------------------------- finite, converged


def test_a_returned_solution_is_converged_and_finite() -> None:
    for kwargs in ({"force": (0, 0.004, 0)}, {"force": (0, 0.004, 0), "moment": (0, 0, 0.01)},
                   {"force": (0, 0.004, 0.002)}, {"moment": (0, 0, 2.0)}):
        sol = solve_forward(ROD, **kwargs)
        assert sol.converged is True
        for name in ("s", "positions", "frames", "tip_position", "tip_rotation", "moment",
                     "curvature", "error_estimate"):
            assert np.all(np.isfinite(getattr(sol, name))), name


def test_a_non_finite_solution_is_an_error(monkeypatch) -> None:
    """The guard at the end of solve_forward: a solver that returned NaN (here injected) is a
    RuntimeError (the CLI's 'no equilibrium found'), never a result."""
    real = rod_module.solve_planar

    def broken(*args, **kwargs):
        sol = real(*args, **kwargs)
        sol.positions[3] = np.nan
        return sol

    monkeypatch.setattr(rod_module, "solve_planar", broken)
    with pytest.raises(RuntimeError, match="non-finite numbers"):
        solve_forward(ROD, force=(0, 0.004, 0), moment=(0, 0, 0.01), method="shooting")
