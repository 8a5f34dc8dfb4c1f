"""Equilibrium.save / Equilibrium.load: exact round trip, atomic writes, clear errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from rodlaw.lattice import CubicSpring, Equilibrium, Lattice, NodalLoad, TipLoad, solve_static


def assert_same(a: Equilibrium, b: Equilibrium) -> None:
    """Every field equal; arrays bit for bit (npz stores float64 exactly)."""
    for name in ("nodes", "springs", "stiffness", "fixed", "family", "cell", "layers",
                 "rest_length"):
        x, y = getattr(a.lattice, name), getattr(b.lattice, name)
        if x is None or y is None:
            assert x is None and y is None, name
            continue
        assert x.dtype == y.dtype, name
        np.testing.assert_array_equal(x, y, err_msg=name)
    assert a.lattice.spacing == b.lattice.spacing
    assert a.lattice.section == b.lattice.section
    assert a.lattice.law == b.lattice.law
    for name in ("positions", "residual_history", "path_factors", "path_positions"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    for name in ("load_factor", "converged", "stable", "iterations", "residual", "tolerance",
                 "method", "solver", "seconds"):
        assert getattr(a, name) == getattr(b, name), name
        assert type(getattr(a, name)) is type(getattr(b, name)), name
    assert [item.to_dict() for item in a.loads] == [item.to_dict() for item in b.loads]
    assert [type(item) for item in a.loads] == [type(item) for item in b.loads]
    assert json.loads(json.dumps(a.info, default=float)) == b.info


def test_round_trip_case1(tmp_path: Path, case1: Equilibrium) -> None:
    path = case1.save(tmp_path / "case1.npz")
    assert path == tmp_path / "case1.npz" and path.is_file()
    back = Equilibrium.load(path)
    assert_same(case1, back)
    # derived quantities follow exactly from the same arrays
    np.testing.assert_array_equal(back.tip_displacement, case1.tip_displacement)
    np.testing.assert_array_equal(back.section_resultants().moment,
                                  case1.section_resultants().moment)
    assert back.summary() == case1.summary()


def test_round_trip_mixed_loads_cubic_law_arc_length(tmp_path: Path) -> None:
    lat = Lattice.cantilever(cells=5, section=(3, 2), spacing=0.5, law=CubicSpring(beta=0.3),
                             stiffness={"axial": 2.0}, profile=[1, 2, 1, 3, 1])
    loads = [TipLoad(force=(0, 0.01, 0), moment=(0.001, 0, 0.002), follower=True),
             NodalLoad(nodes=[10, 20], forces=[[0, 0, 0.01], [0.01, 0, 0]])]
    eq = solve_static(lat, loads, method="arc-length")
    assert eq.converged and eq.stable is None and len(eq.path_factors) > 2
    back = Equilibrium.load(eq.save(tmp_path / "sub" / "dir" / "mixed.npz"))
    assert_same(eq, back)
    assert back.lattice.law == CubicSpring(beta=0.3)


def test_round_trip_general_network(tmp_path: Path) -> None:
    """A two-bar truss (no layers, no families) solved by arc-length past its limit point."""
    lat = Lattice(nodes=[[-1, 0, 0], [1, 0, 0], [0, 0.2, 0]], springs=[[0, 2], [1, 2]],
                  stiffness=[1.0, 1.0], fixed=[[True] * 3, [True] * 3, [True, False, True]])
    eq = solve_static(lat, NodalLoad(nodes=[2], forces=[[0, -0.0045, 0]]), method="arc-length")
    assert eq.converged and eq.info["limit_points"]
    back = Equilibrium.load(eq.save(str(tmp_path / "truss.npz")))  # a str path works too
    assert back.lattice.layers is None and back.lattice.section is None
    assert_same(eq, back)
    assert back.summary() == eq.summary()


def test_round_trip_partial_result(tmp_path: Path) -> None:
    lat = Lattice.cantilever(cells=4, section=(2, 2))
    eq = solve_static(lat, TipLoad(force=(0, 0.05, 0)), max_iter=1, raise_on_failure=False,
                      load_steps=3)
    assert eq.converged is False
    back = Equilibrium.load(eq.save(tmp_path / "partial.npz"))
    assert_same(eq, back)


def test_save_refuses_non_npz(tmp_path: Path, case1: Equilibrium) -> None:
    for name in ("case1.npy", "case1", "case1.npz.tmp"):
        with pytest.raises(ValueError, match=r"\.npz"):
            case1.save(tmp_path / name)
    assert list(tmp_path.iterdir()) == []


def test_failed_write_leaves_nothing(tmp_path: Path, case1: Equilibrium,
                                     monkeypatch: pytest.MonkeyPatch) -> None:
    existing = tmp_path / "old.npz"
    case1.save(existing)
    before = existing.read_bytes()

    def boom(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(np, "savez_compressed", boom)
    with pytest.raises(OSError, match="disk full"):
        case1.save(tmp_path / "new.npz")
    with pytest.raises(OSError, match="disk full"):
        case1.save(existing)
    # no partial or temporary file, and the previous result is untouched (byte for byte)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.npz"]
    assert existing.read_bytes() == before


def test_load_foreign_npz_is_a_clear_error(tmp_path: Path) -> None:
    path = tmp_path / "foreign.npz"
    np.savez(path, a=np.arange(3))
    with pytest.raises(ValueError, match="not a rodlaw lattice result"):
        Equilibrium.load(path)
    other = tmp_path / "other_format.npz"
    np.savez(other, meta=np.array(json.dumps({"format": "something-else/9"})))
    with pytest.raises(ValueError, match="unknown format"):
        Equilibrium.load(other)


def test_load_garbage_bytes_is_a_clear_value_error(tmp_path: Path) -> None:
    """A file that is not an .npz archive at all: the error should say what the file is not
    (numpy's own message here talks about pickles and suggests allow_pickle)."""
    path = tmp_path / "garbage.npz"
    path.write_bytes(np.random.default_rng(0).bytes(256))
    with pytest.raises(ValueError, match="not a rodlaw lattice result"):
        Equilibrium.load(path)


class _UserLaw:
    def tension(self, s):
        return s - 1.0

    def dtension(self, s):
        return np.ones_like(s)

    def energy(self, s):
        return 0.5 * (s - 1.0) ** 2


def test_custom_law_needs_law_on_load(tmp_path: Path) -> None:
    lat = Lattice.cantilever(cells=3, section=(2, 2), law=_UserLaw())
    eq = solve_static(lat, TipLoad(force=(0, 0.01, 0)))
    path = eq.save(tmp_path / "custom.npz")
    with pytest.raises(ValueError, match="law="):
        Equilibrium.load(path)
    back = Equilibrium.load(path, law=_UserLaw())
    np.testing.assert_array_equal(back.positions, eq.positions)
    assert isinstance(back.lattice.law, _UserLaw)
