"""Shared fixtures of the rodlaw.lattice tests (session-scoped solves: reuse, never mutate)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import pytest

from rodlaw.lattice import Equilibrium, Lattice, TipLoad, solve_static

HERE = Path(__file__).resolve().parent

#: the paper's case 1: a dead shear at the tip of the 30-cell 2x2 cantilever
CASE1 = TipLoad(force=(0.0, 0.004, 0.0), moment=(0.0, 0.0, 0.0), follower=False)


def load_peer() -> ModuleType:
    """The independent OpenSeesPy peer module, imported by path (numpy only at import)."""
    name = "rodlaw_lattice_tests_opensees_peer"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, HERE / "opensees_peer.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="session")
def peer() -> ModuleType:
    return load_peer()


@pytest.fixture(scope="session")
def paper_lattice() -> Lattice:
    return Lattice.cantilever(cells=30, section=(2, 2), spacing=1.0, stiffness=1.0)


@pytest.fixture(scope="session")
def case1(paper_lattice: Lattice) -> Equilibrium:
    return solve_static(paper_lattice, CASE1)
