"""One spring law per spring family (FamilySprings): assembly, strain checks, I/O, scene specs.

The checks are exact or independent: the assembled tensions and internal forces against a
hand-built per-spring evaluation (each spring through its own family's law, scattered with
``np.add.at``), the tangent against central differences of the residual, the internal force
against differences of the energy, and FamilySprings with one law everywhere against that law.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from rodlaw.lattice import (
    FAMILIES,
    Assembler,
    CubicSpring,
    Equilibrium,
    FamilySprings,
    LargeStrainWarning,
    Lattice,
    LinearSpring,
    LoadModel,
    NodalLoad,
    TipLoad,
    law_strain_range,
    solve_static,
    spring_law_from_spec,
)
from rodlaw.lattice.springs import spring_law_from_dict

MIXED = FamilySprings(axial=CubicSpring(3.0), transverse=LinearSpring(),
                      diagonal=CubicSpring(-30.0))


def _lattice(law: object, cells: int = 4) -> Lattice:
    return Lattice.cantilever(cells=cells, section=(2, 3), law=law)  # type: ignore[arg-type]


def _state(lat: Lattice, seed: int = 0, size: float = 0.02) -> tuple[Assembler, np.ndarray]:
    """An assembler under a tip wrench and a random displaced state (strains up to ~4 %)."""
    asm = Assembler(lat, LoadModel(lat, TipLoad(force=(0.01, 0.02, -0.01))))
    u = size * np.random.default_rng(seed).standard_normal(asm.n_free)
    return asm, u


def test_same_law_everywhere_equals_the_single_law() -> None:
    law = CubicSpring(5.0)
    load = TipLoad(force=(0.02, 0.05, 0.01))
    one = solve_static(_lattice(law), load)
    fam = solve_static(_lattice(FamilySprings(law, law, law)), load)
    assert one.converged and fam.converged
    # the same equations: equal to the solve's round-off (rtol 1e-10 on forces ~0.05)
    np.testing.assert_allclose(fam.positions, one.positions, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fam.tensions, one.tensions, rtol=0, atol=1e-12)
    assert fam.strain_limit == one.strain_limit == law.strain_range


def test_assembled_forces_match_a_per_spring_evaluation() -> None:
    lat = _lattice(MIXED)
    asm, u = _state(lat)
    x = asm.full_positions(u)
    st = asm.state(x)
    # by hand: each spring through its family's law, one spring at a time
    a, b = lat.springs[:, 0], lat.springs[:, 1]
    d = x[b] - x[a]
    length = np.linalg.norm(d, axis=1)
    stretch = length / lat.rest_length
    laws = [MIXED.laws[f] for f in lat.family]
    t_hand = np.array([lat.stiffness[i] * lat.rest_length[i] * laws[i].tension(stretch[i:i + 1])[0]
                       for i in range(lat.n_springs)])
    k_hand = np.array([lat.stiffness[i] * laws[i].dtension(stretch[i:i + 1])[0]
                       for i in range(lat.n_springs)])
    assert np.max(np.abs(stretch - 1)) > 0.01  # the nonlinear terms matter at these strains
    np.testing.assert_allclose(st.tension, t_hand, rtol=1e-13, atol=1e-16)
    np.testing.assert_allclose(st.dtension, k_hand, rtol=1e-13)
    nodal = np.zeros((lat.n_nodes, 3))
    te = (t_hand / length)[:, None] * d
    np.add.at(nodal, a, -te)
    np.add.at(nodal, b, te)
    np.testing.assert_allclose(asm.internal_force(st), asm.free_vector(nodal), rtol=0,
                               atol=1e-14)
    # the diagonals follow the softening law, the other families theirs: not the same numbers
    diag = lat.family == FAMILIES.index("diagonal")
    plain = Assembler(lat.with_law(LinearSpring()), asm.load).state(x)
    assert np.all(plain.tension[~diag & (lat.family == 1)] == st.tension[~diag & (lat.family == 1)])
    assert np.max(np.abs(plain.tension[diag] - st.tension[diag])) > 1e-6


def test_tangent_matches_finite_differences_of_the_residual() -> None:
    lat = _lattice(MIXED)
    asm, u = _state(lat, seed=1)
    lam = 1.0
    k = asm.tangent(asm.state(asm.full_positions(u)), lam).csr
    rng = np.random.default_rng(2)
    h = 1e-6
    for _ in range(3):
        v = rng.standard_normal(asm.n_free)

        def res(w: np.ndarray) -> np.ndarray:
            return asm.residual(asm.state(asm.full_positions(w)), lam)

        fd = (res(u + h * v) - res(u - h * v)) / (2 * h)
        # central differences: O(h^2) truncation and ~eps |R| / h round-off, both < 1e-8 |Kv|
        np.testing.assert_allclose(fd, k @ v, rtol=0, atol=1e-7 * np.linalg.norm(k @ v))


def test_internal_force_is_the_gradient_of_the_energy() -> None:
    lat = _lattice(MIXED)
    asm, u = _state(lat, seed=3)
    f = asm.internal_force(asm.state(asm.full_positions(u)))
    rng = np.random.default_rng(4)
    h = 1e-6
    for _ in range(3):
        v = rng.standard_normal(asm.n_free)
        e_plus = asm.energy(asm.state(asm.full_positions(u + h * v)))
        e_minus = asm.energy(asm.state(asm.full_positions(u - h * v)))
        assert (e_plus - e_minus) / (2 * h) == pytest.approx(float(f @ v), rel=1e-6)


def test_each_spring_is_checked_against_its_own_family_range() -> None:
    load = TipLoad(force=(0.0, 0.003, 0.0))
    base = solve_static(_lattice(LinearSpring(), cells=6), load)
    diag = base.lattice.family == 2
    e_diag = float(np.max(np.abs(base.strains[diag])))
    e_rest = float(np.max(np.abs(base.strains[~diag])))
    assert 0 < e_diag < 0.1 and 0 < e_rest < 0.1
    tight = 0.5 * e_diag  # below the diagonals' strain
    law = FamilySprings(diagonal=LinearSpring(strain_range=tight))
    with pytest.warns(LargeStrainWarning, match="LinearSpring, diagonal family") as rec:
        eq = solve_static(_lattice(law, cells=6), load)
    assert len(rec) == 1 and f"beyond the {tight:.3g}" in str(rec[0].message)
    assert eq.large_strain and eq.strain_limit == pytest.approx(tight)
    np.testing.assert_array_equal(eq.strain_limits, np.where(diag, tight, 0.1))
    assert eq.summary()["strain_limits"] == {"axial": 0.1, "transverse": 0.1,
                                             "diagonal": pytest.approx(tight)}


def test_a_family_range_that_is_not_exceeded_does_not_warn() -> None:
    load = TipLoad(force=(0.0, 0.003, 0.0))
    base = solve_static(_lattice(LinearSpring(), cells=6), load)
    fam = base.lattice.family
    most = [float(np.max(np.abs(base.strains[fam == f]))) for f in range(3)]
    lo = int(np.argmin(most))  # the least strained family gets a range just above its strain
    assert max(most) > 1.05 * most[lo]
    law = FamilySprings(**{FAMILIES[lo]: LinearSpring(strain_range=1.01 * most[lo])})
    eq = solve_static(_lattice(law, cells=6), load)  # filterwarnings = error: no warning
    assert not eq.large_strain
    assert eq.strain_limit == pytest.approx(1.01 * most[lo])  # the smallest family's
    assert eq.max_strain > eq.strain_limit  # a larger strain, but in a family allowed more
    # an explicit strain_limit applies to every spring, as for a single law
    with pytest.warns(LargeStrainWarning):
        solve_static(_lattice(law, cells=6), load, strain_limit=0.5 * most[lo])


@pytest.mark.parametrize("law", [MIXED, FamilySprings(), FamilySprings(
    diagonal=CubicSpring(-30.0, strain_range=math.inf), axial=LinearSpring(strain_range=0.3))])
def test_save_load_round_trip(tmp_path: Path, law: FamilySprings) -> None:
    eq = solve_static(_lattice(law), TipLoad(force=(0.0, 0.002, 0.001), moment=(0, 0, 0.001)))
    path = eq.save(tmp_path / "fam.npz")
    back = Equilibrium.load(path)
    assert back.lattice.law == law and isinstance(back.lattice.law, FamilySprings)
    np.testing.assert_array_equal(back.positions, eq.positions)
    np.testing.assert_array_equal(back.tensions, eq.tensions)
    np.testing.assert_array_equal(back.strain_limits, eq.strain_limits)
    assert back.large_strain == eq.large_strain and back.strain_limit == eq.strain_limit
    spec = law.to_dict()
    assert spec["law"] == "family" and set(spec) == {"law", *FAMILIES}
    json.dumps(spec, allow_nan=False)  # strict JSON (no Infinity)
    assert spring_law_from_dict(spec) == law


def test_lattice_accepts_family_springs() -> None:
    lat = Lattice.cantilever(cells=3, law=FamilySprings(diagonal=CubicSpring(-300.0)))
    assert lat.describe()["law"] == {"law": "family", "axial": {"law": "linear"},
                                     "transverse": {"law": "linear"},
                                     "diagonal": {"law": "cubic", "beta": -300.0}}
    again = Lattice.cantilever(cells=3).with_law(FamilySprings(diagonal=CubicSpring(-300.0)))
    assert again.law == lat.law
    stretch = np.full(lat.n_springs, 1.1)
    t = lat.spring_law.tension(stretch)
    np.testing.assert_allclose(t[lat.family == 2], 0.1 - 300.0 * 0.1**3)
    np.testing.assert_allclose(t[lat.family != 2], 0.1)
    peak = 1 / math.sqrt(900.0)  # the softening diagonals' peak strain is their range
    assert law_strain_range(lat.law) == pytest.approx(peak)
    np.testing.assert_allclose(lat.strain_ranges, np.where(lat.family == 2, peak, 0.1))


def test_family_springs_need_families_and_valid_laws() -> None:
    truss = dict(nodes=[[0, 0, 0], [1, 0, 0]], springs=[[0, 1]], stiffness=1.0,
                 fixed=[[True] * 3, [False, True, True]])
    with pytest.raises(ValueError, match="family"):
        Lattice(**truss, law=FamilySprings())
    lat = Lattice(**truss, family=[0], law=FamilySprings(axial=CubicSpring(2.0)))
    eq = solve_static(lat, NodalLoad(nodes=[1], forces=[[0.05, 0, 0]]))
    e = eq.strains[0]
    assert e + 2.0 * e**3 == pytest.approx(0.05, rel=1e-9)  # the axial law, closed form

    class NoEnergy:
        def tension(self, s: np.ndarray) -> np.ndarray:
            return s - 1.0

        def dtension(self, s: np.ndarray) -> np.ndarray:
            return np.ones_like(s)

    with pytest.raises(TypeError, match=r"FamilySprings\.diagonal"):
        FamilySprings(diagonal=NoEnergy())  # type: ignore[arg-type]
    with pytest.raises(TypeError, match=r"FamilySprings\.axial"):
        FamilySprings(axial=FamilySprings())  # type: ignore[arg-type]


# ------------------------------------------------------------------ scene specs
def test_spec_one_law_for_every_spring() -> None:
    assert spring_law_from_spec({"law": "cubic", "beta": 100.0}) == CubicSpring(100.0)
    assert spring_law_from_spec({"law": "linear"}) == LinearSpring()
    assert spring_law_from_spec({"law": "cubic", "beta": -30, "strain_range": 0.05}) == \
        CubicSpring(-30.0, strain_range=0.05)
    assert spring_law_from_spec({"law": "linear", "strain_range": math.inf}) == \
        LinearSpring(strain_range=math.inf)


def test_spec_per_family() -> None:
    law = spring_law_from_spec({"diagonal": {"law": "cubic", "beta": -30.0},
                                "axial": {"law": "linear", "strain_range": 0.2}})
    assert law == FamilySprings(axial=LinearSpring(strain_range=0.2),
                                diagonal=CubicSpring(-30.0))
    assert spring_law_from_spec({"transverse": {"law": "cubic", "beta": 2.0}}).diagonal == \
        LinearSpring()


@pytest.mark.parametrize(("spec", "words"), [
    ({"law": "quintic"}, ["springs.law", "linear", "cubic", "quintic"]),
    ({"law": "cubic"}, ["beta"]),
    ({"law": "cubic", "beta": 1.0, "gamma": 2.0}, ["gamma", "beta", "strain_range"]),
    ({"law": "linear", "beta": 1.0}, ["beta", "'law', 'strain_range'"]),
    ({"law": "cubic", "beta": "big"}, ["springs.beta", "finite"]),
    ({"law": "cubic", "beta": True}, ["springs.beta"]),
    ({"law": "cubic", "beta": math.nan}, ["springs.beta"]),
    ({"law": "cubic", "beta": 1.0, "strain_range": 0.0}, ["springs.strain_range", "> 0"]),
    ({"law": "cubic", "beta": 1.0, "strain_range": "x"}, ["springs.strain_range"]),
    ({"diagonal": {"law": "cubic", "beta": 1.0}, "shear": {}},
     ["unknown families", "shear", "axial", "transverse", "diagonal"]),
    ({"diagonal": {"law": "bogus"}}, ["springs.diagonal.law", "linear", "cubic"]),
    ({"diagonal": "cubic"}, ["springs.diagonal", "table"]),
    ({"diagonal": {"law": "cubic", "beta": 1.0}, "law": "cubic", "beta": 1.0},
     ["springs", "both", "diagonal"]),
    ({}, ["springs", "law", "axial"]),
    ({"beta": 1.0}, ["springs", "law", "axial"]),
    ("cubic", ["springs must be a table"]),
])
def test_spec_errors_name_the_valid_choices(spec: object, words: list[str]) -> None:
    with pytest.raises(ValueError) as info:
        spring_law_from_spec(spec)  # type: ignore[arg-type]
    for word in words:
        assert word in str(info.value)
