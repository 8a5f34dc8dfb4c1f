"""Load descriptions: flags, serialization, combination, and value semantics."""

from __future__ import annotations

import numpy as np
import pytest

from rodlaw.lattice import Lattice, LoadModel, NodalLoad, TipLoad
from rodlaw.lattice.loads import load_from_dict


def test_configuration_dependence_flags() -> None:
    assert not TipLoad(force=(0, 1, 0)).configuration_dependent
    assert TipLoad(moment=(0, 0, 1)).configuration_dependent
    assert TipLoad(force=(0, 1, 0), follower=True).configuration_dependent
    assert not NodalLoad(nodes=[1], forces=[[0, 0, 1]]).configuration_dependent
    lat = Lattice.cantilever(cells=2, section=(2, 2))
    assert LoadModel(lat, TipLoad(force=(0, 1, 0))).conservative
    assert not LoadModel(lat, [TipLoad(force=(0, 1, 0)), TipLoad(moment=(1, 0, 0))]).conservative


@pytest.mark.parametrize("load", [
    TipLoad(force=(0.1, -0.2, 0.3), moment=(0.0, 1e-3, 0.0), follower=True),
    NodalLoad(nodes=[3, 4], forces=[[1.0, 0.0, 0.0], [0.0, -2.0, 0.5]]),
])
def test_to_dict_round_trip(load) -> None:
    back = load_from_dict(load.to_dict())
    assert type(back) is type(load)
    assert back.to_dict() == load.to_dict()  # plain floats and ints: exact


def test_load_model_sums_loads() -> None:
    lat = Lattice.cantilever(cells=2, section=(2, 2))
    tip = lat.tip_nodes
    loads = [TipLoad(force=(0.0, 0.4, 0.0)), TipLoad(force=(0.4, 0.0, 0.0)),
             NodalLoad(nodes=[tip[0], tip[0]], forces=[[0, 0, 1.0], [0, 0, 2.0]])]
    model = LoadModel(lat, loads)
    f = model.forces(lat.nodes, 0.5)
    expected = np.zeros((lat.n_nodes, 3))
    expected[tip] += 0.5 * np.array([0.1, 0.1, 0.0])
    expected[tip[0], 2] += 0.5 * 3.0  # repeated nodes accumulate
    np.testing.assert_allclose(f, expected, rtol=0, atol=1e-15)  # a few additions: round-off
    with pytest.raises(ValueError, match="TipLoad"):
        LoadModel(lat, [])
    with pytest.raises(TypeError, match="unknown load"):
        LoadModel(lat, [object()])


def test_nodal_load_accepts_flat_forces() -> None:
    load = NodalLoad(nodes=[1, 2], forces=[0, 0, 1, 0, 2, 0])
    assert load.forces.shape == (2, 3)
    single = NodalLoad(nodes=5, forces=(0.0, 1.0, 0.0))
    assert single.nodes.tolist() == [5] and single.forces.shape == (1, 3)


def test_loads_compare_by_value() -> None:
    """Loads are frozen value objects: equal loads compare equal (and can be hashed or not,
    but comparing them must not raise)."""
    a = TipLoad(force=(0, 1, 0))
    assert a == TipLoad(force=(0, 1, 0))
    assert a != TipLoad(force=(0, 2, 0))
    assert a in [TipLoad(moment=(1, 0, 0)), TipLoad(force=(0, 1, 0))]
    n = NodalLoad(nodes=[1], forces=[[0, 0, 1]])
    assert n == NodalLoad(nodes=[1], forces=[[0, 0, 1]])
