"""Forward solvers on laws that vary along s: closed forms and independent formulations.

Closed form: a rod whose stiffness is constant on each cell, under a pure tip moment, is a chain
of circular arcs (curvature M / EI_i on cell i); with isotropic bending and a 3-D tip moment each
cell is a helix about the moment's direction (the tangent turns about it at |M| / EI_i),
whatever the torsion law. Independent formulations: shooting (an initial-value problem from the
tip, integrated interval by interval) against collocation (a boundary-value problem on one
Chebyshev element per interval), and the 3-D shooting against the planar one. Each comparison
uses the solvers' own error estimates as its tolerance: |a - b| <= est_a + est_b.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from rodlaw.rod import (
    LinearLaw,
    PiecewiseField,
    PiecewiseLaw,
    Rod,
    RodWarning,
    SeparableLaw,
    SplineField,
    TabulatedLaw,
    solve_collocation,
    solve_forward,
    solve_planar,
    solve_spatial,
)

L = 30.0
CELLS = 30
EDGES = np.linspace(0.0, L, CELLS + 1)


class Softening:
    """An analytic softening law ``Q = EI (a k0 tanh(k / k0) + (1 - a) k)`` (smooth, monotone)."""

    def __init__(self, ei: float = 1.25, k0: float = 0.03, a: float = 0.6) -> None:
        self.ei, self.k0, self.a = ei, k0, a

    def moment(self, kappa: Any) -> Any:
        k = np.asarray(kappa, dtype=float)
        return self.ei * (self.a * self.k0 * np.tanh(k / self.k0) + (1 - self.a) * k)

    def stiffness(self, kappa: Any) -> Any:
        k = np.asarray(kappa, dtype=float)
        return self.ei * (self.a / np.cosh(k / self.k0) ** 2 + (1 - self.a))

    def curvature(self, moment: Any) -> Any:
        q = np.asarray(moment, dtype=float)
        k = q / (self.ei * (1 - self.a))  # Newton from the far side converges monotonically
        for _ in range(60):
            k = k - (self.moment(k) - q) / self.stiffness(k)
        return k


def _arcs(ei: np.ndarray, moment: float) -> np.ndarray:
    """Positions (CELLS + 1, 3) at the cell edges of the chain of circular arcs."""
    h = np.diff(EDGES)
    k = moment / ei
    th = np.concatenate([[0.0], np.cumsum(k * h)])
    dx = (np.sin(th[1:]) - np.sin(th[:-1])) / k
    dy = (np.cos(th[:-1]) - np.cos(th[1:])) / k
    return np.stack([np.concatenate([[0.0], np.cumsum(dx)]),
                     np.concatenate([[0.0], np.cumsum(dy)]), np.zeros(CELLS + 1)], axis=1)


def _stiffness(seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(0.5, 2.0, CELLS)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_chain_of_arcs_planar(seed: int) -> None:
    ei = _stiffness(seed)
    law = PiecewiseLaw.linear(EDGES, ei)
    moment = 0.05
    want = _arcs(ei, moment)
    shot = solve_planar(law, L, np.zeros(3), moment, stations=EDGES, rtol=1e-12, atol=1e-14)
    coll = solve_collocation(law, L, (0.0, 0.0), moment, stations=EDGES)
    for sol in (shot, coll):
        err = float(np.max(np.linalg.norm(sol.positions - want, axis=1)))
        assert err <= 1e-9 * L
        assert err <= sol.error_estimate  # the estimate is honest
        # curvature M / EI_i on cell i (a station on a break belongs to the cell on its right)
        np.testing.assert_allclose(sol.curvature, moment / np.append(ei, ei[-1]), rtol=1e-8)
    assert coll.error_estimate <= 1e-9 * L


@pytest.mark.parametrize("seed", [0, 3])
def test_chain_of_arcs_spatial_about_each_axis(seed: int) -> None:
    ei = _stiffness(seed)
    law = PiecewiseLaw.linear(EDGES, ei)
    moment = 0.05
    arcs = _arcs(ei, moment)
    one = LinearLaw(1.0)
    # about a2 (moment +z): the x-y plane
    sol = solve_spatial((one, law, one), L, (0, 0, 0), (0, 0, moment), stations=EDGES)
    assert np.max(np.linalg.norm(sol.positions - arcs, axis=1)) <= 1e-9 * L
    # about a1 (moment +y): bends towards -z
    sol = solve_spatial((law, one, one), L, (0, 0, 0), (0, moment, 0), stations=EDGES)
    want = np.stack([arcs[:, 0], np.zeros(CELLS + 1), -arcs[:, 1]], axis=1)
    assert np.max(np.linalg.norm(sol.positions - want, axis=1)) <= 1e-9 * L
    np.testing.assert_allclose(sol.curvature[:, 0], moment / np.append(ei, ei[-1]), rtol=1e-8)


def test_helices_under_a_twisting_moment_with_a_torsion_field() -> None:
    """Isotropic bending EI_i and a torsion field GJ(s) on other breaks: a dead moment M with
    a twisting component turns the tangent about M at |M| / EI_i on cell i."""
    ei = _stiffness(5)
    bend = PiecewiseLaw.linear(EDGES, ei)
    twist = SeparableLaw(PiecewiseField(np.linspace(0.0, L, 21), np.random.default_rng(6)
                                        .uniform(0.6, 1.4, 20)), LinearLaw(1.0))
    moment = np.array([0.02, 0.0, 0.04])
    sol = solve_spatial((bend, bend, twist), L, (0, 0, 0), moment, stations=EDGES)
    n = moment / np.linalg.norm(moment)
    r, t = np.zeros(3), np.array([1.0, 0.0, 0.0])
    want = [r]
    for i in range(CELLS):
        w = np.linalg.norm(moment) / ei[i]
        h = EDGES[i + 1] - EDGES[i]
        par, perp = n * (n @ t), t - n * (n @ t)
        r = r + par * h + np.sin(w * h) / w * perp + (1 - np.cos(w * h)) / w * np.cross(n, perp)
        t = par + np.cos(w * h) * perp + np.sin(w * h) * np.cross(n, perp)
        want.append(r)
    err = float(np.max(np.linalg.norm(sol.positions - np.array(want), axis=1)))
    assert err <= 1e-9 * L
    np.testing.assert_allclose(sol.frames[-1][:, 2], t, atol=1e-9)


LOADS = [((-0.001, 0.003, 0.0), 0.01), ((0.0, 0.004, 0.0), 0.0), ((0.002, -0.002, 0.0), 0.03)]


def _laws() -> dict[str, Any]:
    rng = np.random.default_rng(7)
    spline = SplineField.from_values(np.linspace(0.0, L, 7), [1.4, 0.8, 1.2, 0.7, 1.1, 0.9, 1.3])
    soft = Softening()
    return {
        "piecewise-linear": PiecewiseLaw.linear(EDGES, 1.25 * rng.choice([0.7, 1.3], CELLS)),
        "spline-linear": SeparableLaw(spline, LinearLaw(1.25)),
        "spline-softening": SeparableLaw(spline, soft),
        "cells-softening": SeparableLaw(PiecewiseField.cells(rng.uniform(0.6, 1.4, CELLS), L),
                                        soft),
        "piecewise-mixed": PiecewiseLaw.cells(
            [soft if i % 3 else LinearLaw(1.0 + 0.02 * i) for i in range(CELLS)], L),
    }


@pytest.mark.parametrize("name", list(_laws()))
@pytest.mark.parametrize("load", LOADS)
def test_shooting_against_collocation(name: str, load: tuple) -> None:
    law = _laws()[name]
    force, moment = load
    a = solve_planar(law, L, np.array(force), moment, stations=EDGES)
    b = solve_collocation(law, L, force, moment, stations=EDGES)
    diff = float(np.max(np.linalg.norm(a.positions - b.positions, axis=1)))
    assert diff <= a.error_estimate + b.error_estimate
    assert a.error_estimate + b.error_estimate <= 1e-7 * L  # a meaningful tolerance
    assert a.stable and b.stable
    np.testing.assert_allclose(a.moment, b.moment, atol=1e-6 * (abs(moment) + 0.004 * L))


def test_tabulated_base_shooting_against_collocation() -> None:
    """A PCHIP table (C1 only) as the base law: collocation converges slowly; the two still
    agree within their estimates."""
    k0 = 0.03
    base = TabulatedLaw.from_callable(lambda k: 1.25 * (0.6 * k0 * np.tanh(k / k0) + 0.4 * k),
                                      (-0.6, 0.6), 801)
    law = SeparableLaw(PiecewiseField.cells(np.random.default_rng(3).choice([0.7, 1.3], CELLS),
                                            L), base)
    force, moment = (-0.001, 0.003, 0.0), 0.01
    a = solve_planar(law, L, np.array(force), moment, stations=EDGES)
    b = solve_collocation(law, L, force, moment, stations=EDGES, tol=1e-9)
    diff = float(np.max(np.linalg.norm(a.positions - b.positions, axis=1)))
    assert diff <= a.error_estimate + b.error_estimate <= 1e-6 * L


@pytest.mark.parametrize("name", ["piecewise-linear", "spline-softening"])
def test_spatial_against_planar(name: str) -> None:
    law = _laws()[name]
    force, moment = LOADS[0]
    p = solve_planar(law, L, np.array(force), moment, stations=EDGES)
    s = solve_spatial((LinearLaw(1.0), law, LinearLaw(1.0)), L, force, (0, 0, moment),
                      stations=EDGES)
    diff = float(np.max(np.linalg.norm(s.positions - p.positions, axis=1)))
    assert diff <= s.error_estimate + p.error_estimate <= 1e-6 * L
    # the x-z plane (bending about a1) by the dispatcher, against the x-y plane
    rod = Rod(L, bending=(law, law), torsion=LinearLaw(1.0))
    xy = solve_forward(rod, force, (0, 0, moment), stations=EDGES)
    xz = solve_forward(rod, (force[0], 0, force[1]), (0, -moment, 0), stations=EDGES)
    assert xy.model == "planar-xy" and xz.model == "planar-xz"
    np.testing.assert_allclose(xz.positions[:, [0, 2]], xy.positions[:, :2],
                               atol=xy.error_estimate + xz.error_estimate)


@pytest.mark.parametrize("load", LOADS)
def test_a_homogeneous_field_law_is_the_homogeneous_law(load: tuple) -> None:
    force, moment = load
    soft = Softening()
    cases = [(PiecewiseLaw.linear(EDGES, np.full(CELLS, 1.25)), LinearLaw(1.25)),
             (SeparableLaw(PiecewiseField.cells(np.ones(CELLS), L), soft), soft),
             (PiecewiseLaw.cells([soft] * CELLS, L), soft)]
    for field, hom in cases:
        a = solve_forward(Rod(L, bending=(field, field)), force, (0, 0, moment),
                          method="shooting", stations=EDGES, rtol=1e-12, atol=1e-14)
        b = solve_forward(Rod(L, bending=(hom, hom)), force, (0, 0, moment),
                          method="shooting", stations=EDGES, rtol=1e-12, atol=1e-14)
        assert np.max(np.linalg.norm(a.positions - b.positions, axis=1)) <= 1e-10 * L


def test_dispatcher_never_uses_the_closed_form_for_a_field_law() -> None:
    law = PiecewiseLaw.linear(EDGES, np.full(CELLS, 1.25))
    sol = solve_forward(Rod(L, bending=(law, law)), (0, 0.004, 0), stations=EDGES)
    assert sol.method == "shooting"
    hom = solve_forward(Rod(L, bending=(LinearLaw(1.25), LinearLaw(1.25))), (0, 0.004, 0),
                        stations=EDGES)
    assert hom.method == "elastica"
    assert np.max(np.linalg.norm(sol.positions - hom.positions, axis=1)) <= (
        sol.error_estimate + hom.error_estimate)
    with pytest.raises(ValueError, match="method='elastica'"):
        solve_forward(Rod(L, bending=(law, law)), (0, 0.004, 0), method="elastica")


def test_dispatcher_uses_collocation_for_a_kinkable_cell() -> None:
    """One cell's law is not monotone (a kink): no inverse, so collocation, as for a
    homogeneous kinkable law."""
    k = np.linspace(-0.5, 0.5, 201)
    kink = TabulatedLaw(k, 1.25 * k - 2.0 * k**3)  # not monotone beyond |k| = 0.456
    laws = [LinearLaw(1.25)] * CELLS
    laws[10] = kink
    law = PiecewiseLaw.cells(laws, L)
    sol = solve_forward(Rod(L, bending=(law, law)), (0, 0.002, 0), stations=EDGES)
    assert sol.method == "collocation"
    with pytest.raises(ValueError, match="not monotone"):
        solve_planar(law, L, np.array([0, 0.002, 0.0]), 0.0)


def test_scaled_units_with_a_field_law() -> None:
    """A rod outside the native scales is solved in scaled units; the answer scales back."""
    law = PiecewiseLaw.linear(EDGES, 1.25 * np.random.default_rng(1).choice([0.7, 1.3], CELLS))
    base = solve_forward(Rod(L, bending=(law, law)), (-0.001, 0.003, 0), (0, 0, 0.01),
                         stations=EDGES)
    big = 1e4  # length x 1e4 and stiffness x 1e8: the same dimensionless loads
    law_big = PiecewiseLaw.linear(EDGES * big, 1.25e8 * np.asarray(
        [law.at(s).EI / 1.25 for s in EDGES[:-1]]))
    sol = solve_forward(Rod(L * big, bending=(law_big, law_big)), (-0.001, 0.003, 0),
                        (0, 0, 0.01 * 1e4), stations=EDGES * big)
    np.testing.assert_allclose(sol.positions / big, base.positions,
                               atol=(sol.error_estimate / big + base.error_estimate))


def test_field_law_of_another_length_is_refused_by_the_solvers() -> None:
    law = PiecewiseLaw.linear(np.linspace(0.0, 20.0, 21), np.ones(20))
    with pytest.raises(ValueError, match="differs from the rod's length"):
        solve_planar(law, L, np.array([0, 0.001, 0.0]), 0.0)
    with pytest.raises(ValueError, match="differs from the rod's length"):
        solve_collocation(law, L, (0, 0.001), 0.0)
    with pytest.raises(ValueError, match=r"laws\[1\] \(about a2\).*differs"):
        solve_spatial((LinearLaw(1.0), law, LinearLaw(1.0)), L, (0, 0, 0.001), (0, 0, 0))


def test_stability_past_buckling() -> None:
    """A compressed column with cells 0.7x / 1.3x: below its buckling load both formulations
    find the stable, nearly straight shape; far past it (3x the softest cell's Euler load)
    collocation, started from the straight rod, stays on the straight branch and flags it
    unstable (the second variation's pivots), while the shooting returns the stable, buckled
    shape."""
    ei = 1.25 * np.random.default_rng(7).choice([0.7, 1.3], CELLS)
    law = PiecewiseLaw.linear(EDGES, ei)
    euler = np.pi**2 * float(ei.min()) / (4 * L**2)  # below the rod's own buckling load
    for p in (0.5 * euler, 0.9 * euler):
        a = solve_planar(law, L, np.array([-p, 1e-6, 0.0]), 0.0, stations=EDGES)
        b = solve_collocation(law, L, (-p, 1e-6), 0.0, stations=EDGES)
        assert a.stable and b.stable
        assert np.max(np.abs(a.positions - b.positions)) <= a.error_estimate + b.error_estimate
    with pytest.warns(RodWarning, match="unstable"):
        b = solve_collocation(law, L, (-3 * np.pi**2 * float(ei.max()) / (4 * L**2), 0.0), 0.0)
    assert b.stable is False and abs(b.tip_angle) < 1e-9
    with pytest.warns(RodWarning, match="several tip angles satisfy the clamp"):
        a = solve_planar(law, L, np.array([-3 * np.pi**2 * float(ei.max()) / (4 * L**2), 1e-6,
                                           0.0]), 0.0)
    assert a.stable and abs(a.tip_angle) > 0.5 and a.other_tip_angles


@pytest.mark.parametrize("load", LOADS[:2])
def test_follower_loads(load: tuple) -> None:
    """Follower loads (one integration, no shooting): planar shooting, collocation and the 3-D
    integration agree within their estimates."""
    law = _laws()["piecewise-linear"]
    force, moment = load
    a = solve_planar(law, L, np.array(force), moment, follower=True, stations=EDGES)
    b = solve_collocation(law, L, force, moment, follower=True, stations=EDGES)
    c = solve_spatial((law, law, LinearLaw(1.0)), L, force, (0, 0, moment), follower=True,
                      stations=EDGES)
    assert np.max(np.abs(a.positions - b.positions)) <= a.error_estimate + b.error_estimate
    assert np.max(np.abs(c.positions - b.positions)) <= c.error_estimate + b.error_estimate
    assert a.error_estimate + b.error_estimate + c.error_estimate <= 1e-6 * L
