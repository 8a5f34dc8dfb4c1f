"""What a rod model sees: centerline, frames, curvature, resultants, stiffness references."""

from __future__ import annotations

import numpy as np
import pytest

from rodlaw.lattice import (
    Equilibrium,
    Lattice,
    TipLoad,
    centerline,
    section_curvature,
    section_frames,
    section_resultants,
    solve_static,
    stiffness_references,
)

LOADS = {
    "case1": TipLoad(force=(0.0, 0.004, 0.0)),
    "dead-3d": TipLoad(force=(-0.001, 0.003, 0.002), moment=(0.01, -0.005, 0.01)),
    "follower-3d": TipLoad(force=(0.001, 0.002, -0.002), moment=(0.0, 0.004, 0.006),
                           follower=True),
}


@pytest.fixture(scope="module")
def solved(paper_lattice: Lattice) -> dict[str, Equilibrium]:
    return {name: solve_static(paper_lattice, load) for name, load in LOADS.items()}


@pytest.mark.parametrize("name", LOADS)
def test_resultants_balance_the_tip_wrench(solved: dict[str, Equilibrium], name: str) -> None:
    eq = solved[name]
    load = LOADS[name]
    res = eq.section_resultants()
    _, c = eq.centerline()
    if load.follower:
        rot = eq.section_frames().rotations[-1]  # the tip frame rotates the wrench
        force, moment = rot @ load.force, rot @ load.moment
    else:
        force, moment = load.force, load.moment
    q = moment + np.cross(c[-1] - res.points, force)
    scale = np.max(np.linalg.norm(q, axis=1))
    # equilibrium holds to |R| <= 1e-10 |f| per node; summed over <= 120 nodes and lever arms
    # of <= 30 that is < 1e-9 of the moment scale
    np.testing.assert_allclose(res.force, np.broadcast_to(force, res.force.shape), rtol=0,
                               atol=1e-9 * np.linalg.norm(force))
    np.testing.assert_allclose(res.moment, q, rtol=0, atol=1e-9 * scale)
    # the body-frame components are the same vectors in the section frame at the cut
    assert np.allclose(np.linalg.norm(res.moment_body, axis=1), np.linalg.norm(res.moment, axis=1),
                       rtol=1e-12, atol=1e-15)  # a rotation keeps lengths (round-off)
    assert res.s.shape == (30,)
    np.testing.assert_allclose(res.s, np.arange(30) + 0.5, rtol=0, atol=1e-15)


def test_resultant_points_are_cut_midpoints(solved: dict[str, Equilibrium]) -> None:
    eq = solved["case1"]
    _, c = eq.centerline()
    # defined as midpoints of adjacent layer centroids: exact up to one rounding
    np.testing.assert_allclose(eq.section_resultants().points, 0.5 * (c[:-1] + c[1:]),
                               rtol=0, atol=1e-14)


def test_case1_planar_resultants(solved: dict[str, Equilibrium]) -> None:
    """The paper's case 1 in the body frame: shear f1, tension f3, moment q2 > 0 only."""
    res = solved["case1"].section_resultants()
    mb = res.moment_body
    scale = np.max(np.abs(mb))
    # planar problem: the first and third moment components vanish (round-off)
    assert np.max(np.abs(mb[:, [0, 2]])) <= 1e-10 * scale
    assert np.all(mb[:, 1] > 0)
    assert np.max(np.abs(res.force_body[:, 1])) <= 1e-10 * 0.004  # no force along a2 (= z)
    # a2 stays +z in the plane: q2 is the global z moment (round-off)
    np.testing.assert_allclose(mb[:, 1], res.moment[:, 2], rtol=0, atol=1e-12 * scale)
    # the body frame at a cut is the mean of its two layers' frames: turned about z by the
    # mean of their angles, so f1 = F . a1 and f3 = F . a3 with that angle (~1e-12 of |F|)
    rot = solved["case1"].section_frames().rotations
    ang = np.arctan2(rot[:, 1, 0], rot[:, 0, 0])
    mid = 0.5 * (ang[:-1] + ang[1:])
    f = np.array([0.0, 0.004, 0.0])
    a1 = np.stack([-np.sin(mid), np.cos(mid), 0 * mid], axis=1)
    a3 = np.stack([np.cos(mid), np.sin(mid), 0 * mid], axis=1)
    np.testing.assert_allclose(res.force_body[:, 0], a1 @ f, rtol=0, atol=1e-11 * 0.004)
    np.testing.assert_allclose(res.force_body[:, 2], a3 @ f, rtol=0, atol=1e-11 * 0.004)
    assert np.all(res.force_body[:, 0] > 0)  # shear f1 along +a1


def test_centerline_stations(paper_lattice: Lattice, solved: dict[str, Equilibrium]) -> None:
    s, c = centerline(paper_lattice, paper_lattice.nodes)
    assert s.shape == (31,) and c.shape == (31, 3)
    # exact lattice coordinates: round-off only
    np.testing.assert_allclose(s, np.arange(31) * 1.0, rtol=0, atol=1e-15)
    np.testing.assert_allclose(c, np.stack([s, 0 * s, 0 * s], axis=1), rtol=0, atol=1e-15)
    s2, c2 = solved["case1"].centerline()
    np.testing.assert_array_equal(s2, s)
    assert np.all(c2[0] == 0.0)  # the clamp station stays at the origin (exact: fixed nodes)
    # the tip station is the tip displacement added to (L, 0, 0) (same mean, round-off)
    tip = np.array([30.0, 0.0, 0.0]) + solved["case1"].tip_displacement
    np.testing.assert_allclose(c2[-1], tip, rtol=0, atol=1e-12)
    h = 0.5
    lat = Lattice.cantilever(cells=4, section=(3, 2), spacing=h)
    s3, c3 = centerline(lat, lat.nodes)
    np.testing.assert_allclose(s3, np.arange(5) * h, rtol=0, atol=1e-15)
    np.testing.assert_allclose(c3[:, 0], s3, rtol=0, atol=1e-15)


@pytest.mark.parametrize("name", LOADS)
def test_section_frames_are_rotations(solved: dict[str, Equilibrium], name: str) -> None:
    fr = solved[name].section_frames()
    d = fr.directors
    assert d.shape == (31, 3, 3)
    eye = np.broadcast_to(np.eye(3), d.shape)
    # SVD-based polar rotations: orthonormal to round-off
    np.testing.assert_allclose(np.swapaxes(d, 1, 2) @ d, eye, rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(d), 1.0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(fr.rotations), 1.0, rtol=0, atol=1e-12)
    # at the clamp: identity rotation, directors (a1, a2, a3) = (+y, +z, +x) (exact layer)
    np.testing.assert_allclose(fr.rotations[0], np.eye(3), rtol=0, atol=1e-14)
    np.testing.assert_allclose(d[0], [[0, 0, 1], [1, 0, 0], [0, 1, 0]], rtol=0, atol=1e-14)


def test_frames_of_rigidly_rotated_lattice(paper_lattice: Lattice) -> None:
    theta = 0.7
    q = np.array([[np.cos(theta), -np.sin(theta), 0], [np.sin(theta), np.cos(theta), 0],
                  [0, 0, 1]])
    fr = section_frames(paper_lattice, paper_lattice.nodes @ q.T)
    # every layer turned by q: the best fit recovers it (round-off)
    np.testing.assert_allclose(fr.rotations, np.broadcast_to(q, (31, 3, 3)), rtol=0, atol=1e-12)
    _, kappa = section_curvature(paper_lattice, paper_lattice.nodes @ q.T)
    assert np.max(np.abs(kappa)) <= 1e-12  # a rigid rotation does not bend (round-off)


def test_curvature_signs(paper_lattice: Lattice, solved: dict[str, Equilibrium]) -> None:
    s, k0 = section_curvature(paper_lattice, paper_lattice.nodes)
    assert s.shape == (30,) and k0.shape == (30, 3)
    np.testing.assert_allclose(s, np.arange(30) + 0.5, rtol=0, atol=1e-15)
    assert np.max(np.abs(k0)) <= 1e-14  # unloaded: no curvature (round-off)

    _, k_y = solved["case1"].section_curvature()
    # tip force along +y: bending about a2 with kappa2 > 0 everywhere; kappa1 = kappa3 = 0
    assert np.all(k_y[:, 1] > 0)
    assert np.max(np.abs(k_y[:, [0, 2]])) <= 1e-10 * np.max(k_y[:, 1])

    eq_z = solve_static(paper_lattice, TipLoad(force=(0.0, 0.0, 0.004)))
    _, k_z = eq_z.section_curvature()
    # tip force along +z: bending about a1 with kappa1 < 0; the same magnitudes (square section)
    assert np.all(k_z[:, 0] < 0)
    np.testing.assert_allclose(-k_z[:, 0], k_y[:, 1], rtol=1e-8)  # two solves at rtol 1e-10
    # the moment about a2 and the curvature kappa2 have the same sign: a positive stiffness
    mb = solved["case1"].section_resultants().moment_body
    assert np.all(mb[:, 1] * k_y[:, 1] > 0)


def test_section_functions_need_cantilever() -> None:
    lat = Lattice(nodes=[[0, 0, 0], [1, 0, 0]], springs=[[0, 1]], stiffness=1.0,
                  fixed=[[True] * 3, [False] * 3])
    for fn in (centerline, section_frames, section_curvature):
        with pytest.raises(ValueError, match="cantilever"):
            fn(lat, lat.nodes)
    with pytest.raises(ValueError, match="cantilever"):
        section_resultants(lat, lat.nodes, np.zeros(1))


def test_stiffness_references_paper_lattice(paper_lattice: Lattice) -> None:
    refs = stiffness_references(paper_lattice)
    print("stiffness references of the 30-cell 2x2 lattice:", refs)
    values = np.array([refs["EI_interior"], refs["EI_tip_deflection"], refs["EI_tip_rotation"]])
    assert np.all(np.isfinite(values))
    assert all(isinstance(refs[k], float) for k in refs)  # JSON-ready plain floats
    # the three definitions differ by the clamp boundary layer: ~0.5% here, a few % allowed
    assert np.max(values) / np.min(values) - 1 <= 0.03
    np.testing.assert_allclose(values, 1.25, rtol=0.03)
    # interior: measured 1.2500000 (interior spread 3e-7); tip-based: 1.2554 and 1.2539
    assert refs["EI_interior"] == pytest.approx(1.25, rel=1e-4)
    assert refs["EI_tip_deflection"] == pytest.approx(1.255, rel=2e-3)
    assert refs["EI_tip_rotation"] == pytest.approx(1.254, rel=2e-3)
    assert refs["interior_spread"] <= 1e-4


def test_stiffness_references_square_axes_agree(paper_lattice: Lattice) -> None:
    a1 = stiffness_references(paper_lattice, axis="a1")
    a2 = stiffness_references(paper_lattice, axis="a2")
    # square section: the two bending axes are equivalent (two linear solves, rtol 1e-10)
    for key in ("EI_interior", "EI_tip_deflection", "EI_tip_rotation"):
        assert a1[key] == pytest.approx(a2[key], rel=1e-6)
    with pytest.raises(ValueError, match="axis"):
        stiffness_references(paper_lattice, axis="a4")  # a3 (torsion) is valid
    with pytest.raises(ValueError, match="cells"):
        stiffness_references(Lattice.cantilever(cells=4))


def test_stiffness_references_scale_as_k_h_cubed() -> None:
    """EI of a lattice with spacing h and spring constant k is k h^3 times the unit one."""
    unit = stiffness_references(Lattice.cantilever(cells=30, section=(2, 2)))
    scaled = stiffness_references(Lattice.cantilever(cells=30, section=(2, 2), spacing=2.0,
                                                     stiffness=3.0))
    for key in ("EI_interior", "EI_tip_deflection", "EI_tip_rotation"):
        # the same dimensionless linear problem solved twice at rtol 1e-10
        assert scaled[key] == pytest.approx(24.0 * unit[key], rel=1e-8)


def test_stiffness_references_rectangular_section() -> None:
    lat = Lattice.cantilever(cells=30, section=(2, 3))
    weak = stiffness_references(lat, axis="a2")  # bending in y: lever arms +-0.5
    strong = stiffness_references(lat, axis="a1")  # bending in z: lever arms -1, 0, 1
    print("section (2, 3):", weak, strong)
    # in-plane (weak) EI = 2.0 from the interior; the strong axis is clearly stiffer
    assert weak["EI_interior"] == pytest.approx(2.0, rel=1e-4)
    assert strong["EI_interior"] > 1.5 * weak["EI_interior"]
