"""Shared fixtures of the rodlaw.lattice tests (session-scoped solves: reuse, never mutate)."""

from __future__ import annotations

import pytest

from rodlaw.lattice import Equilibrium, Lattice, TipLoad, solve_static

#: the paper's case 1: a dead shear at the tip of the 30-cell 2x2 cantilever
CASE1 = TipLoad(force=(0.0, 0.004, 0.0), moment=(0.0, 0.0, 0.0), follower=False)


@pytest.fixture(scope="session")
def paper_lattice() -> Lattice:
    return Lattice.cantilever(cells=30, section=(2, 2), spacing=1.0, stiffness=1.0)


@pytest.fixture(scope="session")
def case1(paper_lattice: Lattice) -> Equilibrium:
    return solve_static(paper_lattice, CASE1)
