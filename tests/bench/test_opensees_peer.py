"""The OpenSeesPy driver (rodlaw.bench.opensees) against rodlaw's lattice solver.

Moved from tests/lattice (which must run with only rodlaw-lattice installed): the driver's
own lattice against rodlaw's, the numpy residual of the driver's lattice applied to rodlaw's
solution, and (peer) a live OpenSees run. The committed fixture tests stay in
tests/lattice/test_opensees.py.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from rodlaw.bench import opensees as peer
from rodlaw.lattice import Equilibrium, Lattice, TipLoad, solve_static

FIXTURE = (Path(__file__).resolve().parents[1] / "lattice" / "fixtures"
           / "opensees_tips.json")


def rodlaw_solve(case: dict) -> Equilibrium:
    lat = Lattice.cantilever(cells=case["cells"], section=tuple(case["section"]),
                             spacing=case.get("spacing", 1.0),
                             stiffness=case.get("stiffness", 1.0))
    return solve_static(lat, TipLoad(force=case["force"]))


@pytest.mark.parametrize("cells, section", [(30, (2, 2)), (4, (3, 2)), (3, (3, 4))])
def test_springs_match_independent_peer(cells: int, section: tuple[int, int]) -> None:
    """The OpenSees peer builds the lattice from the paper's words: same nodes, same springs."""
    nodes, springs = peer.build_lattice(cells, section)
    lat = Lattice.cantilever(cells=cells, section=section)
    # both place nodes by the same closed formula: agreement to round-off
    np.testing.assert_allclose(lat.nodes, nodes, rtol=0, atol=1e-14)
    ours = {tuple(sorted(p)) for p in lat.springs.tolist()}
    assert ours == {tuple(p) for p in springs.tolist()}
    if (cells, section) == (30, (2, 2)):
        assert (nodes.shape[0], springs.shape[0]) == (124, 540)


def test_rodlaw_solution_balances_in_peer_residual() -> None:
    """The peer's numpy residual (its own lattice, no rodlaw code) of rodlaw's case-1 solution."""
    case = json.loads(FIXTURE.read_text(encoding="utf-8"))["case1"]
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
    # and the residual is not trivially zero: the unloaded state does not balance the load
    unloaded = peer.equilibrium_residual(nodes, springs, np.zeros_like(nodes), loads, fixed)
    assert np.linalg.norm(unloaded) > 1e-3


@pytest.mark.peer
def test_live_opensees_small_case() -> None:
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
