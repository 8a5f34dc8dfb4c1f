"""rodlaw against the independent OpenSeesPy model: the committed fixture.

The tests that need the OpenSeesPy driver itself (its numpy residual, a live run) live in
``tests/bench/test_opensees_peer.py``: the driver is :mod:`rodlaw.bench.opensees`,
and these tests also run with only rodlaw-lattice installed.
"""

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
