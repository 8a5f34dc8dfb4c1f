"""rodlaw against the independent OpenSeesPy model: the committed fixture, and (peer) a live run."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from rodlaw.lattice import Lattice, TipLoad, solve_static

FIXTURE = Path(__file__).resolve().parent / "fixtures" / "opensees_tips.json"
CASES = json.loads(FIXTURE.read_text(encoding="utf-8"))


def rodlaw_solve(case: dict):
    lat = Lattice.cantilever(cells=case["cells"], section=tuple(case["section"]),
                             spacing=case.get("spacing", 1.0),
                             stiffness=case.get("stiffness", 1.0))
    return solve_static(lat, TipLoad(force=case["force"]))


def test_fixture_has_cases() -> None:
    assert {"case1", "out_of_plane", "oblique", "rect"} <= set(CASES)


@pytest.mark.parametrize("name", sorted(CASES))
def test_tip_matches_opensees_fixture(name: str) -> None:
    case = CASES[name]
    eq = rodlaw_solve(case)
    assert eq.converged and eq.stable is True
    assert (eq.lattice.n_nodes, eq.lattice.n_springs) == (case["n_nodes"], case["n_springs"])
    ref = np.asarray(case["tip_displacement"])
    err = np.linalg.norm(eq.tip_displacement - ref) / np.linalg.norm(ref)
    print(f"{name}: |tip - OpenSees| / |OpenSees| = {err:.2e}")
    # both solvers converge to ~1e-14 relative on the same equations; the fixture's own
    # step/test check agrees to < 1e-11: 1e-8 leaves a wide margin
    assert err <= 1e-8


def test_rodlaw_solution_balances_in_peer_residual(peer) -> None:
    """The peer's numpy residual (its own lattice, no rodlaw code) of rodlaw's case-1 solution."""
    case = CASES["case1"]
    eq = rodlaw_solve(case)
    nodes, springs = peer.build_lattice(case["cells"], tuple(case["section"]))
    n_layer = 4
    loads = np.zeros_like(nodes)
    loads[-n_layer:] = np.asarray(case["force"]) / n_layer
    fixed = np.zeros(nodes.shape[0], dtype=bool)
    fixed[:n_layer] = True
    res = peer.equilibrium_residual(nodes, springs, eq.displacements, loads, fixed)
    # rodlaw converged |R| <= 2e-13 (its tolerance); a different summation adds round-off only
    assert np.linalg.norm(res) <= eq.tolerance + 1e-14


@pytest.mark.peer
def test_live_opensees_small_case(peer) -> None:
    pytest.importorskip("openseespy", exc_type=ImportError)  # absent, or broken on import
    if not peer.available():  # installed, but its shared libraries (libblas3...) are missing
        pytest.skip("openseespy is installed but does not import")
    case = {"cells": 6, "section": (3, 2), "force": (0.001, 0.02, -0.01)}
    out = peer.solve_opensees(case["cells"], case["section"], case["force"], steps=10)
    eq = rodlaw_solve(case)
    # every node, not only the tip: both converged to ~1e-14, so 1e-9 of the tip is generous
    np.testing.assert_allclose(eq.displacements, out["displacements"], rtol=0,
                               atol=1e-9 * np.linalg.norm(out["tip_displacement"]))
    err = (np.linalg.norm(eq.tip_displacement - out["tip_displacement"])
           / np.linalg.norm(out["tip_displacement"]))
    # both solves are converged to ~1e-14: 1e-8 relative is a wide margin
    assert err <= 1e-8
