"""Contract cases found by probing the command line with values and inputs beyond the issue's
examples: abbreviated options, a closed stdout, tolerances and vector components beyond double
precision, unpicklable .npz files, shapes that cannot identify a law, Ctrl-C while starting."""

from __future__ import annotations

import io
import json
import subprocess
import sys
import types
from pathlib import Path

import numpy as np
import pytest

from rodlaw.study import _entry
from rodlaw.study.cli import main


def run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    buf = io.StringIO()
    code = main(argv, out=buf)
    return code, buf.getvalue(), capsys.readouterr().err


def strict(text: str) -> dict:
    def bad(name: str) -> None:
        raise ValueError(name)

    return json.loads(text, parse_constant=bad)


def test_options_are_never_abbreviated(capsys: pytest.CaptureFixture[str]) -> None:
    """'--js' once passed for '--json' with argparse, while the JSON mode looks for --json."""
    code, out, err = run(["lattice", "--force", "0,0.004,0", "--cells", "3", "--js"], capsys)
    assert code == 1 and out == "" and "unrecognized arguments: --js" in err
    code, out, _ = run(["lattice", "--forc", "0,0.004,0", "--json"], capsys)
    assert code == 1 and strict(out)["error"]


@pytest.mark.parametrize("argv", [
    ["rod", "--length", "30", "--stiffness", "1", "--force", "0,1,0", "--rtol", "1e-300"],
    ["lattice", "--force", "0,0.004,0", "--rtol", "1e-17"],
    ["rod", "--length", "30", "--stiffness", "1", "--force", "0,1e-310,0"],
    ["rod", "--length", "30", "--stiffness", "1", "--force", "0,1,0", "--moment", "0,0,1e-200"],
])
def test_numbers_beyond_double_precision_are_bad_input(argv: list[str],
                                                       capsys: pytest.CaptureFixture[str]
                                                       ) -> None:
    code, out, err = run([*argv, "--json"], capsys)
    obj = strict(out)
    assert code == 1 and obj["parameter"] in ("--rtol", "--force", "--moment"), obj
    assert "Traceback" not in err


def test_a_closed_stdout_is_one_line_not_a_traceback() -> None:
    proc = subprocess.run([sys.executable, "-c", "import sys; from rodlaw.study.cli import "
                           "main; sys.stdout = None; sys.exit(main(['estimators', '--json']))"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "stdout is closed" in proc.stderr


def test_an_npz_never_suggests_unpickling(tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    objects = tmp_path / "objects.npz"
    np.savez(objects, points=np.array([object(), 1], dtype=object))
    noise = tmp_path / "noise.npz"
    noise.write_bytes(bytes(range(256)) * 4)
    for path in (objects, noise):
        code, out, _ = run(["estimate", "--shape", str(path), "--force", "0,0.004,0",
                            "--json"], capsys)
        obj = strict(out)
        assert code == 1 and obj["parameter"] == "--shape"
        assert "allow_pickle" not in obj["error"] and "pickle.load" not in obj["error"]
        assert "never loads" in obj["error"]


def test_a_shape_of_nearly_constant_curvature_identifies_only_the_secant(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Under a pure tip moment every station has about one curvature: the law fitted through
    it once came back with EI(0) 6x the truth and no word."""
    from rodlaw.lattice import Lattice, TipLoad, solve_static

    lat = Lattice.cantilever(cells=16, section=(2, 2))
    moment = 0.02
    s, c = solve_static(lat, TipLoad(force=(0, 0, 0), moment=(0, 0, moment))).centerline()
    path = tmp_path / "pure-moment.csv"
    np.savetxt(path, np.column_stack([s, c]), delimiter=",", header="s,x,y,z", comments="")
    code, out, err = run(["estimate", "--shape", str(path), "--force", "0,0,0", "--moment",
                          f"0,0,{moment}", "--json"], capsys)
    obj = strict(out)
    assert code == 0 and obj["identifiable"] is False
    assert any("secant stiffness" in w for w in obj["warnings"]) and "secant" in err
    # the secant is M / kappa of the interior: within a few % of the section stiffness 1.25
    assert obj["secant_stiffness"] == pytest.approx(1.25, rel=0.05)


def test_ctrl_c_while_starting_is_exit_130(monkeypatch: pytest.MonkeyPatch,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    class Interrupting(types.ModuleType):
        def __getattr__(self, name: str) -> object:
            raise KeyboardInterrupt

    monkeypatch.setitem(sys.modules, "rodlaw.study.cli", Interrupting("rodlaw.study.cli"))
    monkeypatch.setattr(sys, "argv", ["rodlaw", "lattice", "--json"])
    with pytest.raises(SystemExit) as info:
        _entry.run()
    assert info.value.code == 130
    out, err = capsys.readouterr()
    obj = strict(out)
    assert obj["interrupted"] is True and obj["parameter"] is None
    assert "interrupted" in err and "Traceback" not in err


def test_the_console_script_is_the_guarded_entry() -> None:
    from importlib.metadata import entry_points

    (ep,) = [e for e in entry_points(group="console_scripts") if e.name == "rodlaw"]
    assert ep.value == "rodlaw.study._entry:run"
