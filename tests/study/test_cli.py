"""The ``rodlaw lattice`` command: JSON contract, negative vectors, exit codes, --save."""

from __future__ import annotations

import io
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rodlaw.study.cli import main


def run(*argv: str) -> tuple[int, str]:
    out = io.StringIO()
    code = main(list(argv), out=out)
    return code, out.getvalue()


def test_json_is_one_object_with_the_documented_keys() -> None:
    code, text = run("lattice", "--cells", "30", "--section", "2x2", "--force", "0,0.004,0",
                     "--json")
    assert code == 0
    obj = json.loads(text)  # exactly one JSON document on stdout
    for key in ("tip_displacement", "converged", "stable", "iterations", "residual",
                "load_steps", "seconds"):
        assert key in obj
    assert obj["converged"] is True and obj["stable"] is True
    # the paper's case 1 bends the tip by more than half the length (a large deflection)
    assert 15 < obj["tip_displacement"][1] < 20


@pytest.mark.parametrize("form", [["--force", "-0.001,0.003,0"], ["--force=-0.001,0.003,0"]])
def test_negative_vectors_typed_naturally(form: list[str]) -> None:
    code, text = run("lattice", "--cells", "6", *form, "--json")
    assert code == 0
    obj = json.loads(text)
    assert obj["load"]["force"] == [-0.001, 0.003, 0.0]


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["lattice", "--force", "0,0.004"], "--force"),
        (["lattice", "--force", "0,a,0"], "--force"),
        (["lattice", "--force", "0,nan,0"], "--force"),
        (["lattice", "--force", "0,0.004,0", "--cells", "0"], "--cells"),
        (["lattice", "--force", "0,0.004,0", "--section", "1x2"], "section"),
        (["lattice", "--force", "0,0.004,0", "--spacing", "-1"], "--spacing"),
        (["lattice", "--force", "0,0.004,0", "--save", "out.txt"], "--save"),
        (["lattice", "--force", "0,0.004,0", "--bogus"], "--bogus"),
        (["lattice"], "--force"),
    ],
)
def test_bad_input_exits_1_and_names_the_parameter(argv: list[str], needle: str,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    code, text = run(*argv)
    assert code == 1
    assert text == ""  # nothing on stdout
    assert needle in capsys.readouterr().err


def test_not_converged_prints_json_and_exits_2() -> None:
    code, text = run("lattice", "--cells", "30", "--force", "0,0.1,0", "--max-iter", "2",
                     "--json")
    assert code == 2
    obj = json.loads(text)
    assert obj["converged"] is False
    assert obj["load_factor"] < 1


def test_save_round_trip(tmp_path: Path) -> None:
    from rodlaw.lattice import Equilibrium

    target = tmp_path / "case1.npz"
    code, text = run("lattice", "--cells", "10", "--force", "0,0.004,0", "--save", str(target),
                     "--json")
    assert code == 0
    eq = Equilibrium.load(target)
    assert np.allclose(eq.tip_displacement, json.loads(text)["tip_displacement"], rtol=0,
                       atol=1e-15)


def test_entry_point_runs_as_a_module() -> None:
    # the same command through a fresh interpreter: stdout holds only the JSON object
    proc = subprocess.run([sys.executable, "-m", "rodlaw.study", "lattice", "--cells", "4",
                           "--force", "0,0.001,0", "--json", "-v"],
                          capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["converged"] is True
    assert "rodlaw" in proc.stderr  # -v logs go to stderr
