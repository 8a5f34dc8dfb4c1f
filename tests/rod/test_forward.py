"""solve_forward's model choice and the second formulation (Chebyshev collocation).

The collocation solves the planar BVP from the law's moment and stiffness only; the shooting
integrates the paper's initial-value form with the inverse law; the elastica is closed form.
Three independent routes: they must agree to the stated tolerances.
"""

from __future__ import annotations

import numpy as np
import pytest

from rodlaw.rod import LinearLaw, Rod, RodWarning, solve_forward
from rodlaw.rod.forward.collocation import solve_collocation
from rodlaw.rod.forward.elastica import elastica_tip
from rodlaw.rod.forward.planar import solve_planar

EI, L = 1.25, 30.0


class CubicLaw:
    """Q = EI k + c k^3 (monotone for c >= 0); inverse by vectorized Newton."""

    def __init__(self, ei: float, c: float) -> None:
        self.ei, self.c = ei, c

    def moment(self, k):
        k = np.asarray(k, dtype=float)
        return self.ei * k + self.c * k**3

    def stiffness(self, k):
        k = np.asarray(k, dtype=float)
        return self.ei + 3 * self.c * k**2

    def curvature(self, q):
        q = np.asarray(q, dtype=float)
        k = q / self.ei
        for _ in range(60):
            k = k - (self.moment(k) - q) / self.stiffness(k)
        return k


class KinkableLaw:
    """Q = EI (k - k^3 / (3 kc^2)): rises to 2/3 EI kc at k = kc, then falls (not invertible)."""

    def __init__(self, ei: float, kc: float) -> None:
        self.ei, self.kc = ei, kc

    def moment(self, k):
        k = np.asarray(k, dtype=float)
        return self.ei * (k - k**3 / (3 * self.kc**2))

    def stiffness(self, k):
        k = np.asarray(k, dtype=float)
        return self.ei * (1 - k**2 / self.kc**2)

    def curvature(self, q):
        from rodlaw.rod import NotInvertibleError

        raise NotInvertibleError("moment is not monotone in curvature")


class MonotoneBranch(KinkableLaw):
    """The kinkable law's rising branch |k| < kc, invertible (Newton from the linear guess)."""

    def curvature(self, q):
        q = np.asarray(q, dtype=float)
        k = q / self.ei
        for _ in range(80):
            k = k - (self.moment(k) - q) / self.stiffness(k)
        return k


LOADS = [  # (force, moment_z, follower)
    ((0.0, 0.004, 0.0), 0.0, False),
    ((0.0, 0.02, 0.0), 0.0, False),
    ((0.003, -0.004, 0.0), 0.01, False),
    ((0.0, 0.004, 0.0), 0.0, True),
    ((-0.002, 0.003, 0.0), -0.02, True),
]


@pytest.mark.parametrize("law", [LinearLaw(EI), CubicLaw(EI, 2.0)], ids=["linear", "cubic"])
@pytest.mark.parametrize(("force", "mz", "follower"), LOADS)
def test_collocation_agrees_with_shooting(law, force, mz, follower) -> None:
    # two independent formulations at tight tolerances: positions to 1e-9 L
    a = solve_collocation(law, L, force, mz, follower=follower, stations=31)
    b = solve_planar(law, L, np.array(force), mz, follower=follower, stations=31)
    assert np.abs(a.positions - b.positions).max() <= 1e-9 * L
    assert np.abs(a.moment - b.moment).max() <= 1e-9 * max(1.0, np.abs(b.moment).max())
    assert a.method == "collocation" and b.method == "shooting"


@pytest.mark.parametrize("alpha", [0.25, 1.0, 3.0, 10.0])
def test_collocation_matches_the_closed_form_elastica(alpha: float) -> None:
    # spectral collocation vs elliptic integrals: tip to 1e-9 L
    p = alpha * EI / L**2
    sol = solve_collocation(LinearLaw(EI), L, (0.0, p), 0.0, tol=1e-13)
    assert np.allclose(sol.positions[-1, :2], elastica_tip(L, EI, (0.0, p))["tip"], rtol=0,
                       atol=1e-9 * L)
    assert sol.error_estimate <= 1e-9 * L and sol.stable


def test_shooting_error_estimate_bounds_its_error() -> None:
    # the solver's own estimate must not be optimistic (against the closed form)
    p = 3.0 * EI / L**2
    sol = solve_forward(Rod(L, (LinearLaw(EI),) * 2), force=(0, p, 0), method="shooting",
                        rtol=1e-8, atol=1e-10)
    err = np.abs(sol.tip_position[:2] - elastica_tip(L, EI, (0.0, p))["tip"]).max()
    assert err <= sol.error_estimate


def test_kinkable_law_is_solved_by_collocation() -> None:
    # the loads keep |q| < 2/3 EI kc, so the solution stays on the rising branch, where the
    # invertible branch law and the shooting give the reference (1e-9 L)
    kc = 0.2
    force = (0.0, 0.004, 0.0)
    rod = Rod(L, (LinearLaw(EI), KinkableLaw(EI, kc)))
    with pytest.raises(ValueError, match="not monotone"):
        solve_forward(rod, force=force, method="shooting")
    sol = solve_forward(rod, force=force)  # auto: collocation for a non-invertible law
    assert sol.method == "collocation" and sol.model == "planar-xy"
    ref = solve_forward(Rod(L, (LinearLaw(EI), MonotoneBranch(EI, kc))), force=force,
                        method="shooting")
    assert np.abs(sol.positions - ref.positions).max() <= 1e-9 * L
    assert np.abs(sol.curvature[:, 1]).max() < kc


def test_kink_beyond_the_peak_moment_fails_loudly() -> None:
    # a tip moment above the law's peak 2/3 EI kc has no equilibrium
    rod = Rod(L, (LinearLaw(EI), KinkableLaw(EI, 0.1)))
    with pytest.raises(RuntimeError, match="did not converge"):
        solve_forward(rod, moment=(0, 0, 0.1))


def test_model_choice_is_reported() -> None:
    rod = Rod(L, (LinearLaw(EI), LinearLaw(EI)))
    assert solve_forward(rod, force=(0, 0.004, 0)).method == "elastica"
    assert solve_forward(rod, force=(0, 0.004, 0), moment=(0, 0, 0.01)).method == "shooting"
    assert solve_forward(rod, force=(0, 0.004, 0), follower=True).method == "shooting"
    assert solve_forward(rod, force=(0, 0, 0.004)).model == "planar-xz"
    assert solve_forward(Rod(L, (LinearLaw(EI), CubicLaw(EI, 1.0))),
                         force=(0, 0.004, 0)).method == "shooting"


def test_elastica_fast_path_equals_shooting() -> None:
    rod = Rod(L, (LinearLaw(EI), LinearLaw(EI)))
    for force in [(0, 0.004, 0), (0.01, -0.003, 0), (-0.001, 0.002, 0)]:
        a = solve_forward(rod, force=force, stations=31)
        b = solve_forward(rod, force=force, stations=31, method="shooting")
        assert a.method == "elastica"
        assert np.abs(a.positions - b.positions).max() <= 1e-9 * L
        assert np.abs(a.moment - b.moment).max() <= 1e-9
        assert np.abs(a.frames - b.frames).max() <= 1e-9


def test_compression_past_buckling_is_not_sent_to_the_closed_form() -> None:
    p = np.pi**2 * EI / (4 * L**2)
    with pytest.warns(RodWarning, match="several tip angles"):
        sol = solve_forward(Rod(L, (LinearLaw(EI),) * 2), force=(-2 * p, 1e-5, 0))
    assert sol.method == "shooting" and sol.stable


def test_unstable_collocation_root_warns() -> None:
    # from the straight guess under twice Euler's load Newton stays near straight: unstable
    p = np.pi**2 * EI / (4 * L**2)
    with pytest.warns(RodWarning, match="unstable"):
        sol = solve_collocation(LinearLaw(EI), L, (-2 * p, 1e-5), 0.0)
    assert sol.stable is False


def test_xz_plane_is_the_xy_plane_mapped() -> None:
    # a +z force on a rod with equal bending laws: the x-y answer with y -> z, kappa1 < 0
    law = CubicLaw(EI, 2.0)
    rod = Rod(L, (law, law))
    a = solve_forward(rod, force=(0.001, 0.004, 0), moment=(0, 0, 0.003))
    b = solve_forward(rod, force=(0.001, 0, 0.004), moment=(0, -0.003, 0))
    assert b.model == "planar-xz"
    assert np.abs(b.positions[:, [0, 2]] - a.positions[:, :2]).max() <= 1e-12 * L
    assert np.all(b.positions[:, 1] == 0)
    assert np.allclose(b.curvature[:, 0], -a.curvature[:, 1], rtol=0, atol=1e-14)
    assert np.all(b.curvature[1:, 0] < 0)


@pytest.mark.parametrize("follower", [False, True])
def test_moment_arm_identity_in_body_components(follower: bool) -> None:
    # q(s) = M + (r(L) - r(s)) x F in global components; body moment = R^T q (1e-8 of max)
    law = CubicLaw(EI, 2.0)
    rod = Rod(L, (law, law))
    for force, moment in [((0.001, 0.004, 0), (0, 0, 0.003)), ((0.001, 0, 0.004), (0, 0.003, 0))]:
        sol = solve_forward(rod, force=force, moment=moment, follower=follower)
        f, m = np.array(force, float), np.array(moment, float)
        if follower:  # the applied wrench turns with the tip frame (given at rest on y, z, x)
            rest = np.array([[0, 0, 1], [1, 0, 0], [0, 1, 0]], float)  # columns a1, a2, a3
            turn = sol.tip_rotation @ rest.T
            f, m = turn @ f, turn @ m
        q = m + np.cross(sol.tip_position - sol.positions, f)
        body = np.einsum("nji,nj->ni", sol.frames, q)
        assert np.abs(body - sol.moment).max() <= 1e-8 * np.abs(q).max()
        assert np.allclose(np.einsum("nji,njk->nik", sol.frames, sol.frames), np.eye(3),
                           atol=1e-14)


def test_positions_at_any_s_match_the_stations() -> None:
    rod = Rod(L, (LinearLaw(EI), CubicLaw(EI, 2.0)))
    for method in ("shooting", "collocation"):
        sol = solve_forward(rod, force=(0, 0.004, 0), method=method, stations=31)
        assert sol.planar is not None
        assert np.abs(sol.planar.positions_at(sol.s) - sol.planar.positions).max() <= 1e-9 * L


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"stations": 1}, "stations"),
    ({"stations": np.array([0.0, 2.0, 1.0])}, "strictly increasing"),
    ({"stations": np.array([0.0, 31.0])}, "within"),
    ({"method": "magic"}, "method"),
    ({"rtol": 0.0}, "rtol"),
    ({"force": (0, np.nan, 0)}, "force"),
    ({"moment": (1, 2)}, "moment"),
])
def test_bad_input_is_named(kwargs, match) -> None:
    args = {"force": (0, 0.004, 0)} | kwargs
    with pytest.raises(ValueError, match=match):
        solve_forward(Rod(L), **args)


def test_elastica_method_refuses_where_the_closed_form_does_not_apply() -> None:
    with pytest.raises(ValueError, match="elastica"):
        solve_forward(Rod(L), force=(0, 0.004, 0), moment=(0, 0, 0.01), method="elastica")
    with pytest.raises(ValueError, match="planar only"):
        solve_forward(Rod(L), force=(0, 0.004, 0.004), method="collocation")
