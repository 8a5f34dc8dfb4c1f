"""Torsional stiffness references (axis a3) and the symmetry of the bending references.

Closed form: the 2 x 2 lattice is a closed thin-walled tube of unit square section whose four
side faces are shear panels with crossed diagonals. Under a shear strain gamma each diagonal
(k = 1, l0 = sqrt 2) is strained by +-gamma / 2 and carries +-gamma / sqrt 2, whose component
along the panel is gamma / 2: a panel's shear flow is gamma (shear stiffness G t = 1). Bredt's
formula GJ = 4 A^2 / (perimeter / G t) with A = 1, perimeter 4 gives GJ = 1 exactly in the
linear regime (the section faces' own springs see only a rigid rotation; the axial edges are
strained at second order in the twist).
"""

from __future__ import annotations

import pytest

from rodlaw.lattice import Lattice, stiffness_references


def test_twist_references_of_the_square_tube() -> None:
    lat = Lattice.cantilever(cells=10, section=(2, 2))
    ref = stiffness_references(lat, axis="a3")
    assert set(ref) == {"GJ_interior", "GJ_tip_rotation", "moment", "interior_spread"}
    # measured: both 1 - 1.1e-10 (tip rotation 1e-4 rad: the nonlinear terms are
    # O(theta^2) = 1e-8 relative; the 2x2 tube has no warping boundary layer at the clamp)
    assert ref["GJ_interior"] == pytest.approx(1.0, rel=1e-8)
    assert ref["GJ_tip_rotation"] == pytest.approx(ref["GJ_interior"], rel=1e-8)
    assert ref["interior_spread"] < 1e-8
    assert ref["moment"] > 0


def test_rotating_the_section_swaps_the_bending_axes_and_keeps_gj() -> None:
    """A 2x3 section rotated by 90 degrees about x is the 3x2 section: a1 and a2 swap."""
    wide = Lattice.cantilever(cells=15, section=(2, 3))
    tall = Lattice.cantilever(cells=15, section=(3, 2))
    w1, w2 = (stiffness_references(wide, axis=a) for a in ("a1", "a2"))
    t1, t2 = (stiffness_references(tall, axis=a) for a in ("a1", "a2"))
    # the same equations in another numbering: equal to the solves' round-off (rtol 1e-10;
    # measured 2e-13 on EI_interior)
    for key in ("EI_interior", "EI_tip_deflection", "EI_tip_rotation", "moment"):
        assert w1[key] == pytest.approx(t2[key], rel=1e-9)
        assert w2[key] == pytest.approx(t1[key], rel=1e-9)
    assert w1["EI_interior"] > 2.5 * w2["EI_interior"]  # about a1 the 3-node side bends
    gw = stiffness_references(wide, axis="a3")
    gt = stiffness_references(tall, axis="a3")
    for key in ("GJ_interior", "GJ_tip_rotation"):
        assert gw[key] == pytest.approx(gt[key], rel=1e-9)
    # the 2x3 section warps: the two torsion references differ by its clamp boundary layer
    # (measured 5e-6 relative on 30 cells), but by little
    assert gw["GJ_tip_rotation"] == pytest.approx(gw["GJ_interior"], rel=1e-3)


def test_axis_and_rotation_are_validated() -> None:
    lat = Lattice.cantilever(cells=6)
    with pytest.raises(ValueError, match="'a1', 'a2' or 'a3'"):
        stiffness_references(lat, axis="x")
    for bad in (0.0, -1e-4, 2.0, float("nan")):
        with pytest.raises(ValueError, match="rotation"):
            stiffness_references(lat, axis="a3", rotation=bad)
