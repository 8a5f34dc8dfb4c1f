"""The 3-D rod solver against closed forms, the planar solver and its own equilibrium."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from rodlaw.rod.forward import spatial
from rodlaw.rod.forward.elastica import elastica_tip
from rodlaw.rod.forward.planar import RodWarning, solve_planar
from rodlaw.rod.forward.spatial import REST_FRAME, SpatialSolution, solve_spatial
from rodlaw.rod.laws import LinearLaw, NotInvertibleError, TabulatedLaw

L, EI, GJ = 30.0, 1.25, 1.0
LIN = (LinearLaw(EI), LinearLaw(EI), LinearLaw(GJ))
CUBIC = TabulatedLaw.from_callable(lambda k: 1.25 * k + 2 * k**3, (-1, 1))
TAB = (CUBIC, CUBIC, TabulatedLaw.from_callable(lambda k: k + k**3, (-1, 1)))
F3D, M3D = np.array([0.0, 0.004, 0.003]), np.array([0.002, 0.0, 0.001])


def arm_identity_error(sol: SpatialSolution) -> float:
    """max |m - R^T (M + (r(L) - r(s)) x F)| over the stations, relative to max |m|."""
    q = sol.tip_moment + np.cross(sol.tip_position - sol.positions, sol.tip_force)
    expect = np.einsum("nij,ni->nj", sol.frames, q)
    return float(np.abs(sol.moment - expect).max() / np.abs(expect).max())


def orthonormality_error(sol: SpatialSolution) -> float:
    gram = np.einsum("nji,njk->nik", sol.frames, sol.frames)
    det = np.linalg.det(sol.frames)
    return float(max(np.abs(gram - np.eye(3)).max(), np.abs(det - 1).max()))


# ----------------------------------------------------------------------------- closed forms


@pytest.mark.parametrize("follower", [False, True])
@pytest.mark.parametrize("axis", [1, 2])
def test_pure_bending_moment_is_a_circular_arc(axis: int, follower: bool) -> None:
    # q = M everywhere: kappa_axis = M / EI_axis, an arc (about a1 in the x-z plane toward
    # -z; about a2 in the x-y plane toward +y);
    # EI differs per axis so the law about the right axis must be used (tolerance 1e-8 L)
    laws = (LinearLaw(2.0), LinearLaw(EI), LinearLaw(GJ))
    m = 0.08  # total angle about 1.2 to 1.9 rad
    moment = np.zeros(3)
    moment[axis] = m  # a1 = +y (index 1), a2 = +z (index 2) at rest
    sol = solve_spatial(laws, L, np.zeros(3), moment, follower=follower, stations=41)
    k = m / laws[axis - 1].EI
    expect = np.zeros((sol.s.size, 3))
    expect[:, 0] = np.sin(k * sol.s) / k
    side = 1 if axis == 2 else 2  # the deflected coordinate: y for a2, z for a1
    expect[:, side] = (1 - np.cos(k * sol.s)) / k * (1 if axis == 2 else -1)
    assert np.abs(sol.positions - expect).max() <= 1e-8 * L
    assert np.allclose(sol.curvature[:, axis - 1], k, rtol=1e-9, atol=0)
    assert np.abs(np.delete(sol.curvature, axis - 1, axis=1)).max() <= 1e-12
    assert orthonormality_error(sol) <= 1e-12


@pytest.mark.parametrize("follower", [False, True])
def test_pure_torsion_twists_a_straight_rod(follower: bool) -> None:
    # twist angle M L / GJ at the tip (here 1.5 rad), centerline straight (tolerance 1e-9)
    m = 0.05
    sol = solve_spatial(LIN, L, np.zeros(3), np.array([m, 0, 0]), follower=follower)
    phi = m * sol.s / GJ
    assert np.abs(sol.positions - np.outer(sol.s, [1, 0, 0])).max() <= 1e-9 * L
    a1 = np.stack([np.zeros_like(phi), np.cos(phi), np.sin(phi)], axis=1)
    assert np.abs(sol.frames[:, :, 0] - a1).max() <= 1e-9
    tip_twist = np.arctan2(sol.tip_rotation[2, 0], sol.tip_rotation[1, 0])
    assert tip_twist == pytest.approx(m * L / GJ, abs=1e-9)
    assert np.allclose(sol.curvature[:, 2], m / GJ, rtol=1e-10, atol=0)


def test_tip_force_along_z_matches_the_closed_form_elastica() -> None:
    # the elliptic-integral elastica, mapped from the x-y into the x-z plane (tol 1e-8 L)
    p = 3.0 * EI / L**2
    sol = solve_spatial(LIN, L, np.array([0, 0, p]), np.zeros(3))
    ref = elastica_tip(L, EI, (0.0, p))
    assert np.abs(sol.tip_position - [ref["tip"][0], 0, ref["tip"][1]]).max() <= 1e-8 * L
    assert sol.curvature[0, 0] < 0  # a +z force bends about a1 with kappa1 < 0
    assert sol.curvature[0, 0] == pytest.approx(-ref["root_curvature"], rel=1e-8)


# ----------------------------------------------------------------------------- planar solver


def planar_frames(theta: np.ndarray) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    frames = np.zeros((theta.size, 3, 3))
    frames[:, :, 0] = np.stack([-s, c, 0 * c], axis=1)
    frames[:, 2, 1] = 1.0
    frames[:, :, 2] = np.stack([c, s, 0 * c], axis=1)
    return frames


@pytest.mark.parametrize("follower", [False, True])
@pytest.mark.parametrize("laws", [LIN, TAB], ids=["linear", "tabulated"])
def test_force_in_the_xy_plane_agrees_with_the_planar_solver(laws: tuple, follower: bool
                                                             ) -> None:
    # two formulations (angle state vs quaternions + shooting in 3 unknowns): 1e-8 L; frames
    # to 5e-8 (the planar solver fits its own inverse of a table to its atol: for the table
    # its tip angle is off by 3e-9 rad from both solvers at rtol 1e-13)
    f = np.array([-0.001, 0.004, 0.0])
    sol = solve_spatial(laws, L, f, np.array([0, 0, 0.002]), follower=follower, stations=61)
    ref = solve_planar(laws[1], L, f, 0.002, follower=follower, stations=61)
    assert np.abs(sol.positions - ref.positions).max() <= 1e-8 * L
    assert np.abs(sol.frames - planar_frames(ref.theta)).max() <= 5e-8
    assert np.abs(sol.moment[:, 1] - ref.moment).max() <= 1e-8 * np.abs(ref.moment).max()
    assert np.abs(sol.moment[:, [0, 2]]).max() <= 1e-12


def test_force_along_z_agrees_with_the_planar_answer_in_the_xz_plane() -> None:
    # bending about a1 (its own law, EI1 != EI2): the planar x-y answer with y -> z and
    # kappa2 -> -kappa1 (tolerance 1e-8 L)
    laws = (LinearLaw(2.0), LinearLaw(EI), LinearLaw(GJ))
    sol = solve_spatial(laws, L, np.array([-0.001, 0, 0.006]), np.zeros(3), stations=61)
    ref = solve_planar(laws[0], L, np.array([-0.001, 0.006, 0]), 0.0, stations=61)
    expect = np.stack([ref.positions[:, 0], 0 * ref.s, ref.positions[:, 1]], axis=1)
    assert np.abs(sol.positions - expect).max() <= 1e-8 * L
    assert np.abs(sol.curvature[:, 0] + ref.curvature).max() <= 1e-8 * ref.curvature.max()
    assert np.all(sol.curvature[:-1, 0] < 0)


def test_oblique_force_is_the_planar_answer_rotated_about_x() -> None:
    # equal bending laws: a force at 45 deg between +y and +z gives the planar shape rotated
    # by 45 deg about x (tolerance 1e-8 L)
    p, c = 0.005, np.sqrt(0.5)
    sol = solve_spatial(LIN, L, np.array([0, p * c, p * c]), np.zeros(3), stations=61)
    ref = solve_planar(LIN[1], L, np.array([0, p, 0]), 0.0, stations=61)
    expect = np.stack([ref.positions[:, 0], c * ref.positions[:, 1], c * ref.positions[:, 1]],
                      axis=1)
    assert np.abs(sol.positions - expect).max() <= 1e-8 * L
    assert np.abs(np.hypot(sol.moment[:, 0], sol.moment[:, 1]) - ref.moment).max() <= 1e-9


# ----------------------------------------------------------------------------- equilibrium


@pytest.mark.parametrize("laws", [LIN, TAB], ids=["linear", "tabulated"])
def test_general_dead_load_satisfies_the_moment_arm_identity(laws: tuple) -> None:
    # q(s) = M + (r(L) - r(s)) x F (global) for tip loads only: relative 1e-9
    sol = solve_spatial(laws, L, F3D, M3D)
    assert arm_identity_error(sol) <= 1e-9
    assert orthonormality_error(sol) <= 1e-12
    assert np.abs(sol.positions[0]).max() == 0.0  # clamped at the origin
    assert np.abs(sol.frames[0] - REST_FRAME).max() <= 1e-9  # clamp frame at rest
    assert sol.clamp_residual <= 1e-9 and sol.iterations >= 1
    assert sol.error_estimate <= 1e-8 * L
    assert np.array_equal(sol.tip_rotation, sol.frames[-1])
    # curvature is the law's inverse of the moment, axis by axis
    for i, law in enumerate(laws):
        assert np.allclose(sol.curvature[:, i], law.curvature(sol.moment[:, i]), rtol=1e-12,
                           atol=0)


def test_nonlinear_table_differs_from_its_linear_part() -> None:
    # the cubic term stiffens: the tabulated rod deflects less than the linear one (and the
    # table's linear part alone would give the linear answer); a real, solved difference
    lin = solve_spatial(LIN, L, F3D, M3D)
    tab = solve_spatial(TAB, L, F3D, M3D)
    assert np.abs(tab.curvature).max() < np.abs(lin.curvature).max()
    assert np.linalg.norm(tab.tip_position - lin.tip_position) > 1e-3 * L


def test_follower_equilibrium_is_a_dead_load_equilibrium() -> None:
    # the follower solution's deformed-state tip loads, applied as dead loads, must give the
    # same shape (two code paths: one integration vs shooting); tolerance 1e-8 L. Half the
    # 3-D load: at the full one the rotated force is 1.5x Euler's compression and the dead
    # problem has several equilibria (the continuation then finds another one)
    fol = solve_spatial(LIN, L, 0.5 * F3D, 0.5 * M3D, follower=True)
    assert np.abs(fol.tip_force - 0.5 * F3D).max() > 1e-3  # the loads did rotate
    dead = solve_spatial(LIN, L, fol.tip_force, fol.tip_moment)
    assert np.abs(dead.positions - fol.positions).max() <= 1e-8 * L
    assert np.abs(dead.frames - fol.frames).max() <= 1e-8
    assert arm_identity_error(fol) <= 1e-9
    assert fol.iterations == 0 and fol.stable is None


def test_follower_loads_rotate_with_the_tip() -> None:
    # at the tip the body components of a follower force are (Fy, Fz, Fx) (tolerance 1e-12)
    sol = solve_spatial(TAB, L, F3D, M3D, follower=True)
    body_force = sol.tip_rotation.T @ sol.tip_force
    assert np.abs(body_force - F3D[[1, 2, 0]]).max() <= 1e-12
    assert np.abs(sol.moment[-1] - M3D[[1, 2, 0]]).max() <= 1e-12


def test_dense_output_matches_the_stations() -> None:
    sol = solve_spatial(LIN, L, F3D, M3D, stations=np.array([0.0, 7.5, 30.0]))
    again = sol.at([7.5, 30.0])
    assert np.allclose(again["positions"], sol.positions[1:], rtol=0, atol=1e-14)
    assert np.allclose(again["frames"], sol.frames[1:], rtol=0, atol=1e-14)
    with pytest.raises(ValueError, match="stations"):
        sol.at([31.0])


def test_smooth_user_law_without_a_fast_path() -> None:
    # a law class of its own (closed-form cubic, Cardano inverse) goes through the verified
    # sampled inverse: it must agree with a fine table of the same law (tolerance 1e-7 L,
    # the table's own interpolation error) and satisfy equilibrium
    class Cubic:
        def moment(self, k: np.ndarray) -> np.ndarray:
            k = np.asarray(k, dtype=float)
            return 1.25 * k + 2 * k**3

        def stiffness(self, k: np.ndarray) -> np.ndarray:
            return 1.25 + 6 * np.asarray(k, dtype=float) ** 2

        def curvature(self, m: np.ndarray) -> np.ndarray:
            p, q = 0.625, -np.asarray(m, dtype=float) / 2
            d = np.sqrt(q * q / 4 + p**3 / 27)
            return np.cbrt(-q / 2 + d) + np.cbrt(-q / 2 - d)

    laws = (Cubic(), Cubic(), LinearLaw(GJ))
    sol = solve_spatial(laws, L, F3D, M3D)
    fine = TabulatedLaw.from_callable(lambda k: 1.25 * k + 2 * k**3, (-1, 1), n=4001)
    ref = solve_spatial((fine, fine, LinearLaw(GJ)), L, F3D, M3D)
    assert np.abs(sol.positions - ref.positions).max() <= 1e-7 * L
    assert arm_identity_error(sol) <= 1e-9
    assert sol.method == "DOP853" and ref.method == "RK45"


# ----------------------------------------------------------------------------- hard loads


def test_large_dead_force_follows_the_stable_branch() -> None:
    # alpha = P L^2 / EI = 30: Newton from the linear guess would be far off, so the load is
    # followed from zero; the planar elastica, rotated into the plane of F (tol 1e-8 L)
    p = 30.0 * EI / L**2
    u = np.array([0.0, 0.8, 0.6])
    sol = solve_spatial(LIN, L, p * u, np.zeros(3), stations=11)
    ref = elastica_tip(L, EI, (0.0, p))
    assert np.abs(sol.tip_position - [ref["tip"][0], *(ref["tip"][1] * u[1:])]).max() \
        <= 1e-8 * L
    assert sol.stable is True and sol.load_steps > 1


def test_buckled_column_without_imperfection_warns_unstable() -> None:
    # twice Euler's load exactly along -x: the straight rod is an equilibrium, but unstable
    p = 2 * np.pi**2 * EI / (4 * L**2)
    with pytest.warns(RodWarning, match="unstable"):
        sol = solve_spatial(LIN, L, np.array([-p, 0, 0]), np.zeros(3), stations=5)
    assert sol.stable is False
    assert np.abs(sol.positions[:, 1:]).max() == 0.0


def test_buckled_column_with_imperfection_is_stable_and_bent() -> None:
    # with a small transverse load the stable, buckled branch is found (as solve_planar does)
    p = 2 * np.pi**2 * EI / (4 * L**2)
    f = np.array([-p, 1e-5, 0.0])
    sol = solve_spatial(LIN, L, f, np.zeros(3), stations=5)
    with warnings.catch_warnings():  # the planar solver lists the other (unstable) roots
        warnings.simplefilter("ignore", RodWarning)
        ref = solve_planar(LIN[1], L, f, 0.0, stations=5)
    assert sol.stable is True
    assert np.abs(sol.positions - ref.positions).max() <= 1e-7 * L
    assert sol.tip_position[1] > 0.5 * L


def test_non_convergence_raises_and_says_what_to_change(monkeypatch: pytest.MonkeyPatch
                                                         ) -> None:
    # with Newton and the continuation starved, the solver must refuse, not return
    monkeypatch.setattr(spatial, "_MAX_NEWTON", 1)
    monkeypatch.setattr(spatial, "_PATIENT_ITER", 1)
    monkeypatch.setattr(spatial, "_MAX_CONTINUATION", 2)
    with pytest.raises(RuntimeError, match="reduce the load"):
        solve_spatial(LIN, L, np.array([0, 0.05, 0.03]), np.zeros(3))


# ----------------------------------------------------------------------------- input checks


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"laws": LIN[:2]}, "three laws"),
    ({"laws": (LIN[0], LIN[1], object())}, "torsion"),
    ({"length": 0.0}, "length"),
    ({"length": float("nan")}, "length"),
    ({"force": [0, 1]}, "force"),
    ({"force": [0, np.inf, 0]}, "force"),
    ({"moment": "abc"}, "moment"),
    ({"stations": 1}, "stations"),
    ({"stations": np.array([0.0, 2.0, 1.0])}, "stations"),
    ({"stations": np.array([0.0, 31.0])}, "stations"),
    ({"rtol": 0.0}, "rtol"),
    ({"rtol": 1e-20}, "rtol"),
    ({"atol": -1.0}, "atol"),
    ({"method": "euler"}, "method"),
])
def test_bad_input_raises_value_error(kwargs: dict, match: str) -> None:
    args = {"laws": LIN, "length": L, "force": np.zeros(3), "moment": np.zeros(3)} | kwargs
    options = {k: args.pop(k) for k in ("stations", "rtol", "atol", "method") if k in args}
    with pytest.raises((ValueError, TypeError), match=match):
        solve_spatial(args["laws"], args["length"], args["force"], args["moment"], **options)


def test_kinkable_law_is_refused() -> None:
    k = np.linspace(-3, 3, 61)
    with pytest.raises(NotInvertibleError, match="not monotone"):
        solve_spatial((LIN[0], TabulatedLaw(k, np.sin(k)), LIN[2]), L, F3D, M3D)
