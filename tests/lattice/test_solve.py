"""solve_static: equilibrium, symmetry, objectivity, linear limit, methods, stability, failures."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.sparse.linalg as spla
from scipy.special import ellipe, ellipk

from rodlaw.lattice import (
    Assembler,
    ConvergenceError,
    CubicSpring,
    Equilibrium,
    Lattice,
    LatticeWarning,
    LoadModel,
    LoadStepping,
    NodalLoad,
    TipLoad,
    solve_static,
)

CASE1 = TipLoad(force=(0.0, 0.004, 0.0))  # the paper's case 1 (as the case1 fixture)

# ---------------------------------------------------------------------- independent physics


def spring_tensions(lat: Lattice, x: np.ndarray) -> np.ndarray:
    """Tension of every spring from positions, straight from the lattice's definition."""
    length = np.linalg.norm(x[lat.springs[:, 1]] - x[lat.springs[:, 0]], axis=1)
    return lat.stiffness * lat.rest_length * lat.law.tension(length / lat.rest_length)


def tip_wrench(x_tip: np.ndarray, force: np.ndarray, moment: np.ndarray) -> np.ndarray:
    """Nodal forces of a dead tip wrench by the DESIGN.md rule, written out independently."""
    r = x_tip - x_tip.mean(axis=0)
    jm = np.einsum("ij,ij->", r, r) * np.eye(3) - r.T @ r
    w = np.linalg.solve(jm, moment) if np.any(moment) else np.zeros(3)
    return force / len(x_tip) + np.cross(w, r)


def out_of_balance(eq: Equilibrium, applied: np.ndarray) -> float:
    """Norm over free dofs of (sum of spring forces on each node) + applied nodal forces."""
    lat, x = eq.lattice, eq.positions
    a, b = lat.springs[:, 0], lat.springs[:, 1]
    d = x[b] - x[a]
    pull = (spring_tensions(lat, x) / np.linalg.norm(d, axis=1))[:, None] * d
    net = np.zeros_like(x)
    np.add.at(net, a, pull)  # a tensioned spring pulls a towards b
    np.add.at(net, b, -pull)
    net += applied
    return float(np.linalg.norm(net[~lat.fixed]))


def rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(np.asarray(a) - np.asarray(b)) / np.linalg.norm(b))


# ---------------------------------------------------------------------- basic cases


def test_zero_load_gives_zero_displacement(paper_lattice: Lattice) -> None:
    eq = solve_static(paper_lattice, TipLoad())
    assert eq.converged and eq.stable is True
    assert eq.load_factor == 1.0
    # nothing to solve: the reference state is exact up to round-off
    assert np.max(np.abs(eq.displacements)) <= 1e-14
    assert eq.residual <= 1e-14


def test_case1_converges_stable(case1: Equilibrium) -> None:
    assert case1.converged and case1.stable is True
    assert case1.load_factor == 1.0
    assert case1.residual <= case1.tolerance
    # tolerance = atol + rtol |f_ext| (defaults 1e-14 and 1e-10) or the round-off floor
    assert case1.tolerance <= 1e-12
    assert case1.method == "newton" and case1.solver == "banded"
    assert case1.path_factors[0] == 0.0 and case1.path_factors[-1] == 1.0
    # large deflection: the tip moves by more than half the length along +y, and back along x
    tip = case1.tip_displacement
    assert tip[1] > 15 and tip[0] < -5
    summary = case1.summary()
    assert summary["converged"] is True and summary["tip_displacement"] == tip.tolist()


def test_in_plane_load_stays_in_plane(case1: Equilibrium) -> None:
    """Mirror symmetry about z = 0: the rod stays in the x-y plane.

    The nodes themselves do move in z (the section distorts, the stretched side narrowing and
    the compressed side widening, ~1e-2 here), but oddly: node (j, k) mirrors node (j, nz-1-k).
    """
    tip = np.linalg.norm(case1.tip_displacement)
    _, c = case1.centerline()
    # the centerline has no z component beyond round-off
    assert np.max(np.abs(c[:, 2])) <= 1e-10 * tip
    assert abs(case1.tip_displacement[2]) <= 1e-10 * tip
    lat = case1.lattice
    ids = lat.layers.reshape(-1, 2, 2)  # (layer, j, k)
    mirror, order = ids[:, :, ::-1].reshape(-1), ids.reshape(-1)
    d = case1.displacements
    # mirrored nodes: same x, y motion, opposite z motion (round-off relative to the tip)
    np.testing.assert_allclose(d[mirror, :2], d[order, :2], rtol=0, atol=1e-10 * tip)
    np.testing.assert_allclose(d[mirror, 2], -d[order, 2], rtol=0, atol=1e-10 * tip)
    # and the section does distort (so the test above compares something)
    assert np.max(np.abs(d[:, 2])) > 1e-3


def test_mirror_load_gives_mirror_response(paper_lattice: Lattice, case1: Equilibrium) -> None:
    """A tip force along +z is case 1 turned by 90 degrees about x (the section is square)."""
    eq = solve_static(paper_lattice, TipLoad(force=(0.0, 0.0, 0.004)))
    t1, t2 = case1.tip_displacement, eq.tip_displacement
    # two converged solves (rtol 1e-10) of the same problem in rotated coordinates
    np.testing.assert_allclose(t2, [t1[0], -t1[2], t1[1]], rtol=0, atol=1e-9 * np.linalg.norm(t1))


def test_rigid_motion_changes_no_tension(case1: Equilibrium) -> None:
    lat = case1.lattice
    rng = np.random.default_rng(7)
    q, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    q *= np.sign(np.linalg.det(q))  # a proper rotation
    moved = case1.positions @ q.T + rng.standard_normal(3) * 10
    t0 = spring_tensions(lat, case1.positions)
    scale = np.max(np.abs(t0))
    # the Equilibrium's tensions are the definition (round-off)
    np.testing.assert_allclose(case1.tensions, t0, rtol=0, atol=1e-12 * scale)
    # objectivity: lengths do not change under a rigid motion (round-off of |x| ~ 30)
    np.testing.assert_allclose(spring_tensions(lat, moved), t0, rtol=0, atol=1e-12 * scale)
    other = dataclasses.replace(case1, positions=moved)
    np.testing.assert_allclose(other.tensions, t0, rtol=0, atol=1e-12 * scale)
    # and the assembled internal forces rotate with the body (off equilibrium, so that they
    # are large: at equilibrium they cancel to ~1e-3 at the tip and round-off elsewhere)
    asm = Assembler(lat, LoadModel(lat, CASE1))
    x = case1.positions + 0.01 * rng.standard_normal(case1.positions.shape)
    x[lat.layers[0]] = lat.nodes[lat.layers[0]]
    f0 = asm.internal_force(asm.state(x)).reshape(-1, 3)
    f1 = asm.internal_force(asm.state(x @ q.T + 3.0)).reshape(-1, 3)
    # lengths of ~1 computed from coordinates of ~30: round-off ~1e-14 of the forces
    np.testing.assert_allclose(f1, f0 @ q.T, rtol=0, atol=1e-11 * np.max(np.abs(f0)))


def test_tiny_load_is_linear_stiffness_solve(paper_lattice: Lattice) -> None:
    lat = paper_lattice
    load = [TipLoad(force=(1e-9, -2e-9, 1e-9), moment=(0.0, 1e-9, -1e-9)),
            NodalLoad(nodes=[50, 77], forces=[[0.0, 1e-9, 0.0], [2e-9, 0.0, -1e-9]])]
    eq = solve_static(lat, load)
    asm = Assembler(lat, LoadModel(lat, load))
    st0 = asm.state(lat.nodes)
    k0 = asm.tangent(st0, 0.0).csr  # the reference stiffness: no load, no load stiffness
    f = asm.free_vector(asm.external(st0, 1.0))
    u_lin = spla.spsolve(k0.tocsc(), f)
    u = asm.free_vector(eq.displacements)
    # the nonlinear correction is O(load) ~ 1e-9 relative; 1e-6 is far above it
    assert rel(u, u_lin) <= 1e-6


def test_equilibrium_residual_recomputed_independently(case1: Equilibrium,
                                                       paper_lattice: Lattice) -> None:
    lat = paper_lattice
    applied = np.zeros((lat.n_nodes, 3))
    applied[lat.tip_nodes] = CASE1.force / 4
    # a different summation order adds ~1e-16 |f| of round-off: the tolerance itself suffices
    assert out_of_balance(case1, applied) <= case1.tolerance

    force, moment = np.array([-0.001, 0.003, 0.002]), np.array([0.01, -0.005, 0.01])
    eq = solve_static(lat, TipLoad(force=force, moment=moment))
    applied = np.zeros((lat.n_nodes, 3))
    applied[lat.tip_nodes] = tip_wrench(eq.positions[lat.tip_nodes], force, moment)
    assert eq.converged and eq.residual <= eq.tolerance
    # the wrench is recomputed here from the deformed tip: round-off ~1e-16 of |f|, far below
    assert out_of_balance(eq, applied) <= eq.tolerance


@pytest.mark.parametrize("load", [CASE1, TipLoad(force=(0, 0.003, 0.001), moment=(0, 0, 0.01),
                                                  follower=True)], ids=["dead", "follower"])
def test_linear_solvers_agree(paper_lattice: Lattice, load: TipLoad) -> None:
    ref = solve_static(paper_lattice, load, solver="banded")
    for solver in ("superlu", spla.spsolve):
        eq = solve_static(paper_lattice, load, solver=solver)
        assert eq.converged
        # each converges |R| to <= 1e-10 |f|; positions then agree to ~1e-12 relative
        assert rel(eq.positions, ref.positions) <= 1e-10
    assert eq.solver == "spsolve"


def test_fixed_load_steps_agree_with_auto(paper_lattice: Lattice, case1: Equilibrium) -> None:
    eq = solve_static(paper_lattice, CASE1, load_steps=5)
    assert eq.converged and eq.load_steps == 5
    # equal increments of 0.2 summed: round-off only
    np.testing.assert_allclose(eq.path_factors, np.linspace(0, 1, 6), rtol=0, atol=1e-12)
    # both at rtol 1e-10 on the same equilibrium: ~1e-12 relative
    assert rel(eq.positions, case1.positions) <= 1e-10
    # every intermediate state is an equilibrium of its own load factor, to the solver's rule
    # max(atol + rtol |f_ext(lam)|, round-off floor); |f_ext| = 0.002 over the free dofs and
    # the floor eps sqrt(n_free) k extent is ~1.3e-13 here (2e-13 allowed)
    applied = np.zeros((paper_lattice.n_nodes, 3))
    for lam, x in zip(eq.path_factors, eq.path_positions, strict=True):
        applied[paper_lattice.tip_nodes] = lam * CASE1.force / 4
        partial = dataclasses.replace(eq, positions=x)
        assert out_of_balance(partial, applied) <= max(1e-14 + 1e-10 * lam * 0.002, 2e-13)


def test_arc_length_agrees_with_newton(paper_lattice: Lattice, case1: Equilibrium) -> None:
    eq = solve_static(paper_lattice, CASE1, method="arc-length")
    assert eq.converged and eq.stable is True and eq.method == "arc-length"
    assert eq.info["limit_points"] == []
    assert eq.load_steps >= 2  # it followed a path, not one jump
    # the same equilibrium converged twice at rtol 1e-10: ~1e-12 relative
    assert rel(eq.positions, case1.positions) <= 1e-8
    # the path is monotone in the load factor (no limit point in case 1)
    assert np.all(np.diff(eq.path_factors) > 0)


def test_relaxation_agrees_with_newton() -> None:
    lat = Lattice.cantilever(cells=8, section=(2, 2))
    load = TipLoad(force=(0.0, 0.01, 0.0))
    newton = solve_static(lat, load, rtol=1e-12)
    relax = solve_static(lat, load, method="relaxation", rtol=1e-9)
    assert relax.converged and relax.method == "relaxation" and relax.stable is True
    assert relax.residual <= relax.tolerance
    # dynamic relaxation stops at |R| <= 1e-9 |f|: the tip is then good to ~1e-9..1e-8 relative
    assert rel(relax.tip_displacement, newton.tip_displacement) <= 1e-6


def test_relaxation_viscous_damping_converges() -> None:
    from rodlaw.lattice import RelaxationOptions

    lat = Lattice.cantilever(cells=3, section=(2, 2))
    load = TipLoad(force=(0.0, 0.01, 0.0))
    eq = solve_static(lat, load, method="relaxation", rtol=1e-8,
                      relaxation=RelaxationOptions(damping="viscous", viscosity=0.05))
    ref = solve_static(lat, load)
    assert eq.converged and eq.info["damping"] == "viscous"
    # residual 1e-8 |f| on a stiff 3-cell lattice: tip good to ~1e-8 relative
    assert rel(eq.tip_displacement, ref.tip_displacement) <= 1e-6


@pytest.mark.parametrize("load", [
    TipLoad(force=(0.0, 0.004, 0.0), moment=(0.0, 0.0, 0.01), follower=True),
    TipLoad(force=(0.0, 0.004, 0.0), follower=True),
    TipLoad(force=(-0.001, 0.003, 0.002), moment=(0.01, -0.005, 0.01)),
], ids=["follower-wrench", "follower-force", "dead-3d-moment"])
def test_nonconservative_loads_converge_stability_not_assessed(paper_lattice: Lattice,
                                                               load: TipLoad) -> None:
    eq = solve_static(paper_lattice, load)
    assert eq.converged and eq.residual <= eq.tolerance
    assert eq.stable is None


def test_follower_force_differs_from_dead(paper_lattice: Lattice, case1: Equilibrium) -> None:
    eq = solve_static(paper_lattice, TipLoad(force=CASE1.force, follower=True))
    # a follower shear stays normal to the tip: it bends more than the dead one (large effect)
    assert eq.tip_displacement[0] < case1.tip_displacement[0] - 1.0
    # the applied force is the tip-frame force rotated by the tip frame (equilibrium at rtol
    # 1e-10 of |F| = 0.004 at the last cut: 1e-10 absolute is ~2e-8 of |F|, far above it)
    rot = eq.section_frames().rotations[-1]
    res = eq.section_resultants()
    np.testing.assert_allclose(res.force[-1], rot @ CASE1.force, rtol=0, atol=1e-10)


# ---------------------------------------------------------------------- stability / buckling

L30 = 30.0


def euler_load(ei: float) -> float:
    """Euler's buckling load of a clamped-free column of length 30."""
    return np.pi**2 * ei / (4 * L30**2)


def test_below_buckling_straight_and_stable(paper_lattice: Lattice) -> None:
    eq = solve_static(paper_lattice, TipLoad(force=(-0.5 * euler_load(1.25), 0, 0)))
    assert eq.converged and eq.stable is True
    # pure axial compression: the centerline does not move sideways (round-off; the nodes do
    # move sideways symmetrically, as the section widens under compression)
    _, c = eq.centerline()
    assert np.max(np.abs(c[:, 1:])) <= 1e-12  # symmetric problem: round-off of O(1) numbers


def test_compressed_past_buckling_straight_is_unstable(paper_lattice: Lattice) -> None:
    load = TipLoad(force=(-2.0 * euler_load(1.25), 0.0, 0.0))
    with pytest.warns(LatticeWarning, match="unstable"):
        eq = solve_static(paper_lattice, load)
    assert eq.converged and eq.residual <= eq.tolerance
    assert eq.stable is False
    # no imperfection: the straight (symmetric) state, shortened axially only (round-off)
    _, c = eq.centerline()
    assert np.max(np.abs(c[:, 1:])) <= 1e-12
    assert eq.tip_displacement[0] < 0


def elastica_tip(ratio: float) -> tuple[float, float]:
    """Tip (axial shortening, lateral deflection) of the inextensible elastica at P = ratio P_cr."""
    from scipy.optimize import brentq

    big_k = np.pi / 2 * np.sqrt(ratio)
    m = brentq(lambda m: ellipk(m) - big_k, 1e-12, 1 - 1e-15)
    k = np.sqrt(m)
    return L30 * (2 * ellipe(m) / ellipk(m) - 1) - L30, 2 * k * L30 / big_k


def test_imperfect_column_buckles_to_stable_bent_state() -> None:
    """Section (2, 3): bending in y is the weak plane, so the planar bent state is stable.

    (On the square 2x2 section the bent state is only neutrally stable against turning its
    bending plane, see the next test.)
    """
    lat = Lattice.cantilever(cells=30, section=(2, 3))
    ei = 2.0  # stiffness_references(lat)["EI_interior"] = 2.0000016
    p = 2.0 * euler_load(ei)
    load = TipLoad(force=(-p, 1e-3 * p, 0.0))
    eq = solve_static(lat, load, method="arc-length")
    assert eq.converged and eq.stable is True
    dx, dy = elastica_tip(2.0)
    tip = eq.tip_displacement
    # lattice vs inextensible, shear-rigid elastica with a 1e-3 imperfection: ~0.3% apart
    assert tip[0] == pytest.approx(dx, rel=0.02)
    assert tip[1] == pytest.approx(dy, rel=0.02)
    assert abs(tip[2]) <= 1e-10 * abs(tip[1])  # in plane (round-off)
    # Newton with the default load stepping finds the same stable branch (possibly by
    # its guarded retry) rather than the unstable near-straight one
    newton = solve_static(lat, load)
    assert newton.converged and newton.stable is True
    # same equilibrium at rtol 1e-10
    assert rel(newton.positions, eq.positions) <= 1e-8


@pytest.mark.parametrize("ratio", [1.5, 3.0])
def test_stable_branch_found_whatever_the_linear_solver(ratio: float) -> None:
    """The default Newton solve must reach the same (stable, bent) equilibrium with every linear
    solver: the stability-guarded retry may not depend on the factorization telling definiteness
    (SuperLU and callables do not)."""
    import warnings

    lat = Lattice.cantilever(cells=30, section=(2, 3))
    p = ratio * euler_load(2.0)
    load = TipLoad(force=(-p, 1e-3 * p, 0.0))
    ref = solve_static(lat, load, solver="banded")
    assert ref.converged and ref.stable is True
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        eq = solve_static(lat, load, solver="superlu")
    assert [str(w.message)[:40] for w in caught] == []
    assert eq.stable is True
    # the same equilibrium at rtol 1e-10
    assert rel(eq.positions, ref.positions) <= 1e-8


def test_imperfect_square_column_buckles(paper_lattice: Lattice) -> None:
    """On the square 2x2 section the planar bent state is a saddle: a nearly neutral mode
    (turning the bending plane, tangent eigenvalue ~ -6e-8 against +8e-6 for the next) is
    slightly unstable, and a tiny out-of-plane imperfection lets the rod settle, stably, in a
    plane near the section diagonal."""
    p = 2.0 * euler_load(1.25)
    dx, dy = elastica_tip(2.0)
    planar = TipLoad(force=(-p, 1e-3 * p, 0.0))
    with pytest.warns(LatticeWarning, match="unstable"):
        eq = solve_static(paper_lattice, planar, method="arc-length")
    assert eq.converged and eq.stable is False
    # lattice vs elastica, as above
    assert eq.tip_displacement[1] == pytest.approx(dy, rel=0.02)
    assert eq.tip_displacement[0] == pytest.approx(dx, rel=0.02)
    skew = TipLoad(force=(-p, 1e-3 * p, 1e-4 * p))
    eq3 = solve_static(paper_lattice, skew, method="arc-length")
    assert eq3.converged and eq3.stable is True
    tip = eq3.tip_displacement
    # the same elastica, now in a plane turned out of x-y (measured about 41 degrees)
    assert np.hypot(tip[1], tip[2]) == pytest.approx(dy, rel=0.02)
    assert tip[0] == pytest.approx(dx, rel=0.02)
    assert 20 < np.degrees(np.arctan2(tip[2], tip[1])) < 50


# ---------------------------------------------------------------------- failures


def _check_failure(exc: ConvergenceError, lat: Lattice) -> None:
    assert exc.load_factor < 1.0
    assert np.isfinite(exc.residual) and exc.residual > 0
    assert exc.positions.shape == (lat.n_nodes, 3)
    part = exc.partial
    assert isinstance(part, Equilibrium)
    assert part.converged is False and part.stable is None
    assert part.load_factor == exc.load_factor
    np.testing.assert_array_equal(part.positions, exc.positions)


def test_max_iter_one_fails_loudly(paper_lattice: Lattice) -> None:
    kw = {"max_iter": 1, "load_steps": LoadStepping(initial=1.0, min_step=0.1)}
    with pytest.raises(ConvergenceError, match="did not converge") as info:
        solve_static(paper_lattice, CASE1, **kw)
    _check_failure(info.value, paper_lattice)
    assert "load_steps" in str(info.value)  # says what to change
    eq = solve_static(paper_lattice, CASE1, raise_on_failure=False, **kw)
    assert eq.converged is False and eq.load_factor < 1.0


def test_softening_springs_past_peak_fail_loudly() -> None:
    lat = Lattice.cantilever(cells=3, section=(2, 2), law=CubicSpring(beta=-0.5))
    # the cut can carry at most 4 * 0.544 + 8 * 0.77 = 8.3 (peak tensions): 10 is past it
    load = TipLoad(force=(10.0, 0.0, 0.0))
    with pytest.raises(ConvergenceError) as info:
        solve_static(lat, load, load_steps=10)
    _check_failure(info.value, lat)
    assert 0.5 < info.value.load_factor < 1.0  # it got up to the peak, not stuck at 0
    eq = solve_static(lat, load, load_steps=10, raise_on_failure=False)
    assert eq.converged is False and eq.load_factor == info.value.load_factor


def test_softening_springs_auto_never_silently_stable() -> None:
    """With 'auto' stepping the full load may land on a folded state of the cubic law
    (tension turns negative past stretch 1 + sqrt(2)): then it must be flagged unstable."""
    lat = Lattice.cantilever(cells=3, section=(2, 2), law=CubicSpring(beta=-0.5))
    with pytest.warns(LatticeWarning):
        eq = solve_static(lat, TipLoad(force=(10.0, 0.0, 0.0)), raise_on_failure=False)
    assert (not eq.converged) or eq.stable is False


def test_mechanism_fails_loudly_naming_it() -> None:
    """A node held by one spring only is free to swing: the tangent is singular."""
    lat = Lattice(nodes=[[0, 0, 0], [1, 0, 0]], springs=[[0, 1]], stiffness=1.0,
                  fixed=[[True] * 3, [False] * 3])
    with pytest.raises(ConvergenceError, match="mechanism"):
        solve_static(lat, NodalLoad(nodes=[1], forces=[[0.1, 0.1, 0.0]]))


def test_relaxation_options_validated() -> None:
    from rodlaw.lattice import RelaxationOptions

    for bad in ({"damping": "none"}, {"viscosity": 0.0}, {"mass_safety": 0.5},
                {"mass_refresh": 0}, {"max_iter": 0}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            RelaxationOptions(**bad)


def test_check_stability_off(paper_lattice: Lattice) -> None:
    eq = solve_static(paper_lattice, CASE1, check_stability=False)
    assert eq.converged and eq.stable is None


# ---------------------------------------------------------------------- invariances / options


def test_scaling_with_spacing_and_stiffness() -> None:
    """Spacing h and stiffness k: lengths scale by h and forces by k h, so a force k h F moves
    the tip by h times the unit lattice's tip under F, and curvature scales by 1/h."""
    load = TipLoad(force=(0.0, 0.01, 0.004))
    unit = solve_static(Lattice.cantilever(cells=10, section=(2, 2)), load)
    h, k = 2.0, 3.0
    scaled = solve_static(Lattice.cantilever(cells=10, section=(2, 2), spacing=h, stiffness=k),
                          TipLoad(force=k * h * load.force))
    tip = np.linalg.norm(unit.tip_displacement)
    # both solved at rtol 1e-10 of the same dimensionless problem
    np.testing.assert_allclose(scaled.tip_displacement, h * unit.tip_displacement, rtol=0,
                               atol=1e-9 * h * tip)
    _, k1 = unit.section_curvature()
    _, k2 = scaled.section_curvature()
    np.testing.assert_allclose(k2, k1 / h, rtol=0, atol=1e-9 * np.max(np.abs(k1)))


@pytest.mark.parametrize("load", [TipLoad(force=(0, 0.01, 0.005)),
                                  TipLoad(force=(0, 0.01, 0.005), moment=(0.01, 0, 0.01),
                                          follower=True)], ids=["dead", "follower"])
def test_dof_orderings_agree(load: TipLoad) -> None:
    lat = Lattice.cantilever(cells=8, section=(2, 3))
    ref = solve_static(lat, load, ordering="natural")
    for ordering in ("rcm", "auto"):
        eq = solve_static(lat, load, ordering=ordering)
        # a renumbering of the same equations: round-off differences only
        assert rel(eq.positions, ref.positions) <= 1e-12


def test_numpy_integer_load_steps() -> None:
    """load_steps read from an array or a config parsed by numpy is a numpy integer."""
    lat = Lattice.cantilever(cells=4, section=(2, 2))
    eq = solve_static(lat, TipLoad(force=(0, 0.01, 0)), load_steps=np.int64(4))
    assert eq.converged and eq.load_steps == 4


@pytest.mark.parametrize("method", ["arc-length", "relaxation"])
def test_zero_load_other_methods(method: str) -> None:
    lat = Lattice.cantilever(cells=4, section=(2, 2))
    eq = solve_static(lat, TipLoad(), method=method)
    assert eq.converged and eq.stable is True
    assert np.max(np.abs(eq.displacements)) <= 1e-14  # nothing moves (round-off at most)
