"""The tangent against finite differences of the residual; the tip wrench and its jacobian."""

from __future__ import annotations

import numpy as np
import pytest

from rodlaw.lattice import (
    Assembler,
    CubicSpring,
    Lattice,
    LinearSpring,
    LoadModel,
    NodalLoad,
    TipLoad,
    best_fit_rotation,
    tip_wrench_forces,
)

STEP = 1e-6

LOADS = {
    "dead-force": TipLoad(force=(0.02, -0.03, 0.01)),
    "dead-force-moment-3d": TipLoad(force=(0.02, -0.03, 0.01), moment=(0.02, -0.01, 0.03)),
    "follower-force-moment": TipLoad(force=(0.02, -0.03, 0.01), moment=(0.02, -0.01, 0.03),
                                     follower=True),
    "follower-force": TipLoad(force=(0.01, 0.03, -0.02), follower=True),
    "nodal+tip": [NodalLoad(nodes=[5, 9], forces=[[0.0, 0.01, 0.0], [0.02, 0.0, -0.01]]),
                  TipLoad(moment=(0.0, 0.01, 0.02))],
}
LAWS = {"linear": LinearSpring(), "cubic+": CubicSpring(beta=0.5), "cubic-": CubicSpring(-0.5)}


def random_state(lat: Lattice, asm: Assembler, seed: int) -> np.ndarray:
    """A deformed state: a bend and a twist of finite size plus random noise."""
    rng = np.random.default_rng(seed)
    x0 = lat.nodes
    s = x0[:, 0] / lat.length
    disp = np.stack([-0.1 * s**2, 0.4 * s**2, 0.2 * s], axis=1)
    disp[:, 1] += -0.2 * s * x0[:, 2]  # twist
    disp[:, 2] += 0.2 * s * x0[:, 1]
    disp += 0.03 * rng.standard_normal(x0.shape)
    return asm.free_vector(disp)


def fd_tangent(asm: Assembler, u: np.ndarray, lam: float) -> np.ndarray:
    def res(v):
        return asm.residual(asm.state(asm.full_positions(v)), lam)

    k = np.empty((u.size, u.size))
    for j in range(u.size):
        e = np.zeros(u.size)
        e[j] = STEP
        k[:, j] = (res(u + e) - res(u - e)) / (2 * STEP)
    return k


@pytest.mark.parametrize("law", LAWS.values(), ids=LAWS.keys())
@pytest.mark.parametrize("load", LOADS.values(), ids=LOADS.keys())
def test_tangent_matches_finite_difference(load, law) -> None:
    lat = Lattice.cantilever(cells=3, section=(2, 3), law=law)
    asm = Assembler(lat, LoadModel(lat, load))
    u = random_state(lat, asm, seed=1)
    lam = 0.7
    k = asm.tangent(asm.state(asm.full_positions(u)), lam).csr.toarray()
    k_fd = fd_tangent(asm, u, lam)
    # central differences, h = 1e-6: round-off error ~1e-10 of max|K| (measured 8e-11); 1e-8
    # leaves a 100x margin and is 1e-5..1e-4 of the load-stiffness block the test must see
    assert np.max(np.abs(k - k_fd)) <= 1e-8 * np.max(np.abs(k))


def test_load_stiffness_is_visible_to_the_check() -> None:
    """The follower load block is large enough that dropping it would fail the FD check."""
    load = LOADS["follower-force-moment"]
    lat = Lattice.cantilever(cells=3, section=(2, 3))
    asm = Assembler(lat, LoadModel(lat, load))
    u = random_state(lat, asm, seed=2)
    t = asm.tangent(asm.state(asm.full_positions(u)), 1.0)
    assert t.load_block is not None
    # the check above allows 1e-8 of max|K|; the block is many orders larger (measured 2e-3)
    assert np.max(np.abs(t.load_block)) > 1e-4 * np.max(np.abs(t.csr.toarray()))


def test_symmetry() -> None:
    lat = Lattice.cantilever(cells=3, section=(2, 3), law=CubicSpring(0.5))
    dead = Assembler(lat, LoadModel(lat, LOADS["dead-force"]))
    u = random_state(lat, dead, seed=3)
    st = dead.state(dead.full_positions(u))
    kd = dead.tangent(st, 1.0)
    assert kd.symmetric and kd.load_block is None
    a = kd.csr.toarray()
    # the spring part is mirrored from one lower triangle: exactly symmetric
    assert np.max(np.abs(a - a.T)) <= 1e-15 * np.max(np.abs(a))
    # the dead-force tangent does not depend on the load at all
    zero = Assembler(lat, LoadModel(lat, TipLoad()))
    np.testing.assert_array_equal(zero.tangent(st, 1.0).csr.toarray(), a)

    fol = Assembler(lat, LoadModel(lat, LOADS["follower-force-moment"]))
    kf = fol.tangent(st, 1.0)
    assert not kf.symmetric
    b = kf.csr.toarray()
    # non-conservative: clearly unsymmetric (far above round-off)
    assert np.max(np.abs(b - b.T)) > 1e-6 * np.max(np.abs(b))
    # full tangent = symmetric spring part - load block on the tip dofs (round-off)
    spring = b.copy()
    dofs = fol.tip_dofs
    spring[np.ix_(dofs, dofs)] += kf.load_block
    np.testing.assert_allclose(spring, a, rtol=0, atol=1e-14 * np.max(np.abs(a)))


@pytest.mark.parametrize("load", [LOADS["dead-force"], LOADS["follower-force-moment"]],
                         ids=["dead", "follower"])
def test_band_storage_matches_csr(load) -> None:
    """The LAPACK band arrays used by the banded solver hold the same matrix as csr."""
    lat = Lattice.cantilever(cells=4, section=(3, 2))
    asm = Assembler(lat, LoadModel(lat, load))
    u = random_state(lat, asm, seed=4)
    t = asm.tangent(asm.state(asm.full_positions(u)), 1.0)
    full = t.csr.toarray()
    n, kd = t.n, t.kd
    assert np.all(np.abs(np.subtract.outer(np.arange(n), np.arange(n)))[full != 0] <= kd)
    low = t.lower_band()
    dense = np.zeros((n, n))
    for d in range(kd + 1):
        idx = np.arange(n - d)
        dense[idx + d, idx] = low[d, : n - d]
    spring = full.copy()
    if t.load_block is not None:
        spring[np.ix_(asm.tip_dofs, asm.tip_dofs)] += t.load_block
    # same entries summed in a different order: round-off
    scale = np.max(np.abs(full))
    np.testing.assert_allclose(dense, np.tril(spring), rtol=0, atol=1e-14 * scale)
    gb = t.general_band()
    dense2 = np.zeros((n, n))
    for i in range(n):
        for j in range(max(0, i - kd), min(n, i + kd + 1)):
            dense2[i, j] = gb[2 * kd + i - j, j]
    np.testing.assert_allclose(dense2, full, rtol=0, atol=1e-14 * scale)


# ---------------------------------------------------------------------- tip wrench
def tip_layer(seed: int, section=(2, 3)) -> tuple[np.ndarray, np.ndarray]:
    lat = Lattice.cantilever(cells=2, section=section)
    ref = lat.nodes[lat.tip_nodes]
    rng = np.random.default_rng(seed)
    q = rotation(rng.standard_normal(3) * 0.6)
    x = ref @ q.T + rng.standard_normal(3) + 0.05 * rng.standard_normal(ref.shape)
    return x, ref


def rotation(v: np.ndarray) -> np.ndarray:
    theta = np.linalg.norm(v)
    k = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]]) / theta
    return np.eye(3) + np.sin(theta) * k + (1 - np.cos(theta)) * k @ k


F = np.array([0.3, -0.2, 0.5])
M = np.array([-0.1, 0.4, 0.2])


@pytest.mark.parametrize("section", [(2, 2), (2, 3), (3, 3)])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_tip_wrench_sums_to_force_and_moment(seed: int, section) -> None:
    x, ref = tip_layer(seed, section)
    c = x.mean(axis=0)
    f, jac = tip_wrench_forces(x, ref, F, M, follower=False)
    assert jac is None
    # sums of a few O(1) terms: round-off, 1e-12 absolute
    np.testing.assert_allclose(f.sum(axis=0), F, rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.cross(x - c, f).sum(axis=0), M, rtol=0, atol=1e-12)
    # follower: the same wrench rotated by the best-fit rotation of the tip layer
    rot, _ = best_fit_rotation(x, ref)
    g, _ = tip_wrench_forces(x, ref, F, M, follower=True)
    np.testing.assert_allclose(g.sum(axis=0), rot @ F, rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.cross(x - c, g).sum(axis=0), rot @ M, rtol=0, atol=1e-12)


def test_tip_wrench_minimum_norm_and_rigid_follower() -> None:
    x, ref = tip_layer(5)
    f, _ = tip_wrench_forces(x, ref, F, M, follower=False)
    r = x - x.mean(axis=0)
    # f_i = F/n + w x r_i: the part beyond F/n is a rigid "rotation field" of r (round-off)
    extra = f - F / len(x)
    jm = np.sum(r * r) * np.eye(3) - r.T @ r
    w = np.linalg.solve(jm, M)
    np.testing.assert_allclose(extra, np.cross(w, r), rtol=0, atol=1e-12)
    # a rigid motion of the reference: the follower frame is that rotation exactly (round-off)
    q = rotation(np.array([0.3, -1.1, 0.7]))
    xr = ref @ q.T + np.array([4.0, -2.0, 1.0])
    g, _ = tip_wrench_forces(xr, ref, F, M, follower=True)
    np.testing.assert_allclose(g.sum(axis=0), q @ F, rtol=0, atol=1e-12)
    rot, _ = best_fit_rotation(xr, ref)
    np.testing.assert_allclose(rot, q, rtol=0, atol=1e-12)


@pytest.mark.parametrize("follower", [False, True], ids=["dead", "follower"])
@pytest.mark.parametrize("moment", [M, np.zeros(3)], ids=["moment", "no-moment"])
@pytest.mark.parametrize("seed, section", [(0, (2, 3)), (3, (2, 3)), (1, (2, 2)), (2, (3, 3))])
def test_tip_wrench_jacobian_matches_finite_difference(follower: bool, moment, seed: int,
                                                       section) -> None:
    x, ref = tip_layer(seed, section)
    _, jac = tip_wrench_forces(x, ref, F, moment, follower, jacobian=True)
    n = x.shape[0]
    assert jac.shape == (3 * n, 3 * n)
    fd = np.empty_like(jac)
    for j in range(3 * n):
        e = np.zeros(3 * n)
        e[j] = STEP
        fp, _ = tip_wrench_forces(x + e.reshape(n, 3), ref, F, moment, follower)
        fm, _ = tip_wrench_forces(x - e.reshape(n, 3), ref, F, moment, follower)
        fd[:, j] = (fp - fm).ravel() / (2 * STEP)
    # central differences, h = 1e-6, O(0.1-1) entries: error ~1e-10; 1e-7 absolute is safe
    np.testing.assert_allclose(jac, fd, rtol=0, atol=1e-7)
    if not follower and not np.any(moment):
        assert np.all(jac == 0)  # a dead force alone has no load stiffness (exact)
    else:
        assert np.max(np.abs(jac)) > 1e-3  # the check compared a non-trivial matrix
