"""examples/lattice_newton.py: the Newton loop written over the public Assembler finds the
equilibrium that ``solve_static`` finds."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

from rodlaw.lattice import Lattice, TipLoad, solve_static

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "lattice_newton.py"


@pytest.fixture(scope="module")
def example() -> ModuleType:
    spec = importlib.util.spec_from_file_location("rodlaw_example_lattice_newton", EXAMPLE)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize(("cells", "force", "steps"), [
    (30, (0.0, 0.004, 0.0), 10),          # the paper's case 1: large rotation
    (8, (-0.002, 0.003, 0.001), 2),      # a 3-D dead load on a short lattice
])
def test_tip_matches_solve_static(example, cells, force, steps):
    lattice = Lattice.cantilever(cells=cells, section=(2, 2))
    load = TipLoad(force=force)
    tip = example.tip_displacement(lattice, example.newton(lattice, load, steps=steps))
    reference = solve_static(lattice, load)
    assert reference.converged
    assert np.linalg.norm(reference.tip_displacement) > 0.01 * cells  # a real deflection
    np.testing.assert_allclose(tip, reference.tip_displacement, rtol=0,
                               atol=1e-9 * np.linalg.norm(reference.tip_displacement))


def test_main_reports_the_gap(example, capsys):
    out = example.main(["--cells", "6", "--steps", "2"])
    assert out["relative_gap"] < 1e-9
    assert "relative gap to solve_static" in capsys.readouterr().out


def test_too_few_steps_is_an_error_naming_the_option(example):
    lattice = Lattice.cantilever(cells=30, section=(2, 2))
    with pytest.raises(RuntimeError, match=r"raise steps \(--steps\)"):
        example.newton(lattice, TipLoad(force=(0.0, 0.004, 0.0)), steps=1, max_iter=3)
