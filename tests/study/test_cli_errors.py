"""Every exit of every ``rodlaw`` command: one strict-JSON object under ``--json``, no traceback.

The contract (DESIGN.md, CLI): under ``--json`` stdout holds exactly one JSON object with no
NaN or Infinity, on every exit: the result on 0, ``{"error", "parameter"}`` on 1 (the
parameter at fault, as the user spells it), ``{"converged": false, "error", ...}`` on 2, and
``{"error", "interrupted": true}`` on 130 (Ctrl-C). Nothing ends in a traceback (unless -vv).
Output paths are checked before any work starts. The table below holds bad inputs of every
command (values other than the issue's examples) and the faults (memory, interrupt, an
unexpected exception, a library writing to file descriptor 1) are injected.
"""

from __future__ import annotations

import io
import json
import re
import subprocess
import sys
import textwrap
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from rodlaw.study import cli
from rodlaw.study.cli import main


def _no_constants(name: str) -> Any:
    raise ValueError(f"not strict JSON: {name}")


def strict_json(text: str) -> dict[str, Any]:
    """The one JSON object of ``text`` (one line, strict: NaN/Infinity are errors)."""
    assert text.endswith("\n") and text.count("\n") == 1, text
    obj = json.loads(text, parse_constant=_no_constants)
    assert isinstance(obj, dict)
    return obj


def run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    out = io.StringIO()
    code = main(argv, out=out)
    cap = capsys.readouterr()
    assert cap.out == ""  # nothing but ``out`` gets the result
    return code, out.getvalue(), cap.err


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Shapes, results and broken files shared by the table."""
    from rodlaw.lattice import Lattice, TipLoad, solve_static

    d = tmp_path_factory.mktemp("cli_errors")
    eq = solve_static(Lattice.cantilever(cells=30, section=(2, 2)), TipLoad(force=(0, 0.004, 0)))
    _, center = eq.centerline()  # the paper's case-1 centerline (lattice sections)
    f = {"dir": d}
    f["case1"] = d / "case1.csv"
    np.savetxt(f["case1"], center, delimiter=",", header="x,y,z", comments="")
    f["tipfirst"] = d / "tipfirst.csv"
    np.savetxt(f["tipfirst"], center[::-1], delimiter=",", header="x,y,z", comments="")
    f["huge"] = d / "huge.csv"
    np.savetxt(f["huge"], center * 3e160, delimiter=",", header="x,y,z", comments="")
    f["tiny"] = d / "tiny.csv"
    np.savetxt(f["tiny"], center * 1e-120, delimiter=",", header="x,y,z", comments="")
    f["npz"] = eq.save(d / "case1.npz")
    f["afile"] = d / "afile"
    f["afile"].write_text("a file, not a folder")
    f["folder.npz"] = d / "folder.npz"
    f["folder.npz"].mkdir()
    f["empty.npz"] = d / "empty.npz"
    f["empty.npz"].write_bytes(b"")
    f["nometa.npz"] = d / "nometa.npz"
    np.savez(f["nometa.npz"], positions=np.zeros((3, 3)))
    f["garbage.npz"] = d / "garbage.npz"
    f["garbage.npz"].write_bytes(b"PK\x03\x04 not really a zip")
    whole = d / "whole.vtu"
    from rodlaw.viz import write_vtk

    write_vtk(eq, whole)
    raw = whole.read_bytes()
    f["truncated.vtu"] = d / "truncated.vtu"
    f["truncated.vtu"].write_bytes(raw[: len(raw) // 3])
    f["binary.vtu"] = d / "binary.vtu"
    f["binary.vtu"].write_bytes(bytes(range(256)) * 8)
    f["blank.vtu"] = d / "blank.vtu"
    f["blank.vtu"].write_bytes(b"")
    f["scene.toml"] = d / "bad.toml"
    f["scene.toml"].write_text("[lattice]\ncells = -4\n")
    f["notoml.toml"] = d / "notoml.toml"
    f["notoml.toml"].write_text("this = is = not toml")
    return f


def _sub(f: dict[str, Path], argv: list[str]) -> list[str]:
    return [re.sub(r"\{([\w.]+)\}", lambda m: str(f[m.group(1)]), a) for a in argv]


F1 = ["--force", "0,0.001,0"]
ROD = ["rod", "--length", "10", "--stiffness", "2"]

# (argv with {file} placeholders, exit code, parameter or None, a word of the message)
BAD = [
    # lattice
    (["lattice", "--force", "1,2"], 1, "--force", "three"),
    (["lattice", "--force", "0,7e120,0"], 1, "--force", "magnitude"),
    (["lattice", *F1, "--moment", "0,0,-inf"], 1, "--moment", "finite"),
    (["lattice", *F1, "--spacing", "1e250"], 1, "--spacing", "1e+100"),
    (["lattice", *F1, "--stiffness", "0"], 1, "--stiffness", "> 0"),
    (["lattice", *F1, "--rtol", "1.5"], 1, "--rtol", "[1e-15, 1)"),
    (["lattice", *F1, "--rtol", "0"], 1, "--rtol", "[1e-15, 1)"),
    (["lattice", *F1, "--cells", "-3"], 1, "--cells", ">= 1"),
    (["lattice", *F1, "--section", "3"], 1, "--section", "NYxNZ"),
    (["lattice", *F1, "--method", "magic"], 1, "--method", "magic"),
    (["lattice", *F1, "--load-steps", "zero"], 1, "--load-steps", "integer"),
    (["lattice", *F1, "--save", "{afile}/sub/x.npz"], 1, "--save", "is a file"),
    (["lattice", *F1, "--save", "{folder.npz}"], 1, "--save", "folder"),
    (["lattice", *F1, "--save", "x.vtu"], 1, "--save", ".npz"),
    (["lattice", "--cells", "30", "--force", "0,0.1,0", "--max-iter", "2"], 2, None,
     "did not converge"),
    (["lattice", "--cells", "4"], 1, "--force", "required"),
    (["lattice", *F1, "--frobnicate"], 1, "--frobnicate", "unrecognized"),
    # rod
    ([*ROD[:2], "1e120", *ROD[3:], *F1], 1, "--length", "1e+100"),
    ([*ROD[:4], "1e-90", "--force", "0,1e20,0"], 1, "--force", "dimensionless"),
    ([*ROD, *F1, "--stations", "1"], 1, "--stations", ">= 2"),
    ([*ROD, *F1, "--method", "euler"], 1, "--method", "euler"),
    ([*ROD, *F1, "--rtol", "7"], 1, "--rtol", "[1e-15, 1)"),
    ([*ROD, *F1, "--moment", "0,0,0.3", "--method", "elastica"], 1, "--method", "elastica"),
    (["rod", "--stiffness", "2", *F1], 1, "--length", "required"),
    # estimate
    (["estimate", "--shape", "{case1}", "--force", "0,-0.003,0"], 1, "--force", "sign"),
    (["estimate", "--shape", "{case1}", "--force", "0,0,0", "--moment", "0,0,-0.02"], 1,
     "--force", "sign"),
    (["estimate", "--shape", "{tipfirst}", "--force", "0,0.004,0"], 1, "--shape", "clamp"),
    (["estimate", "--shape", "{tipfirst}", "--force", "0,0.004,0", "--estimator", "ridge"], 1,
     "--shape", "clamp"),
    (["estimate", "--shape", "{huge}", "--force", "0,0.004,0"], 1, "--shape", "rescale"),
    (["estimate", "--shape", "{tiny}", "--force", "0,0.004,0"], 1, "--shape", "rescale"),
    (["estimate", "--shape", "{case1}", "--force", "0,0.004,0", "--method", "splines"], 1,
     "--method", "tikhonov"),
    (["estimate", "--shape", "{case1}", "--force", "0,0.004,0", "--estimator", "lasso"], 1,
     "--estimator", "lasso"),
    (["estimate", "--shape", "{case1}", "--force", "0,0.004,0.003"], 1, "--shape", "plane"),
    (["estimate", "--shape", "{case1}", "--force", "0,0.004,0", "--out", "{afile}"], 1,
     "--out", "not a folder"),
    (["estimate", "--shape", "{case1}", "--force", "0,0.004,0", "--out", "{afile}/d"], 1,
     "--out", "is a file"),
    (["estimate", "--shape", "{dir}/missing.csv", "--force", "0,0.004,0"], 1, "--shape",
     "no such file"),
    (["estimate", "--shape", "{case1}", "--force", "0,0.004,0", "--tangent", "0,0,0"], 1,
     "--tangent", "nonzero"),
    (["estimate", "--force", "0,0.004,0"], 1, "--shape", "required"),
    # render
    (["render", "{dir}/none.npz", "--out", "x.png"], 1, "FILE", "does not exist"),
    (["render", "{case1}", "--out", "x.png"], 1, "FILE", ".npz"),
    (["render", "{npz}", "--out", "x.jpeg"], 1, "--out", ".png"),
    (["render", "{npz}", "--out", "{afile}/x.png"], 1, "--out", "is a file"),
    (["render", "{empty.npz}", "--out", "x.png"], 1, "FILE", "npz"),
    (["render", "{nometa.npz}", "--out", "x.png"], 1, "FILE", "npz"),
    (["render", "{garbage.npz}", "--out", "x.png"], 1, "FILE", "npz"),
    (["render", "{truncated.vtu}", "--out", "x.png"], 1, "FILE", "not a readable VTK"),
    (["render", "{binary.vtu}", "--out", "x.png"], 1, "FILE", "not a readable VTK"),
    (["render", "{blank.vtu}", "--out", "x.png"], 1, "FILE", "not a readable VTK"),
    (["render", "{npz}", "--out", "x.png", "--color-by", "heat"], 1, "--color-by", "heat"),
    (["render", "{npz}", "--out", "x.png", "--size", "9x9000"], 1, "--size", "16..8192"),
    (["render", "{npz}", "--out", "x.png", "--view", "top"], 1, "--view", "top"),
    # study
    (["study", "no-such-scene"], 1, "SCENE", "no-such-scene"),
    (["study", "{scene.toml}"], 1, "SCENE", "cells"),
    (["study", "{notoml.toml}"], 1, "SCENE", "TOML"),
    (["study", "--out", "{afile}"], 1, "--out", "not a folder"),
    (["study", "--out", "{afile}/sub"], 1, "--out", "is a file"),
    (["study", "--render"], 1, "--render", "unrecognized"),
    # estimators, top level (rodlaw bench's rows are rodlaw-bench's: tests/bench/test_cli_bench.py)
    (["estimators", "--all"], 1, "--all", "unrecognized"),
    (["frobnicate"], 1, "COMMAND", "invalid choice"),
    ([], 1, "COMMAND", "no command"),
]


@pytest.mark.parametrize(("argv", "code", "parameter", "word"), BAD,
                         ids=[" ".join(c[0])[:60] for c in BAD])
def test_one_strict_json_object_on_every_exit(argv: list[str], code: int,
                                              parameter: str | None, word: str,
                                              files: dict[str, Path], tmp_path: Path,
                                              monkeypatch: pytest.MonkeyPatch,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.chdir(tmp_path)
    args = _sub(files, argv)
    got, text, err = run([*args, "--json"], capsys)
    assert got == code, err
    obj = strict_json(text)
    assert "Traceback" not in err
    assert word.lower() in obj["error"].lower(), obj
    assert f"error: {obj['error']}" in err  # the same one line on stderr
    if code == 1:
        assert set(obj) == {"error", "parameter"} and obj["parameter"] == parameter, obj
    else:
        assert obj["converged"] is False
    # without --json: nothing on stdout on exit 1, the message on stderr, no traceback
    got, text, err = run(args, capsys)
    assert got == code and "Traceback" not in err
    if code == 1:
        assert text == "" and err.strip().splitlines()[-1].startswith("error: ")
    assert not any(tmp_path.iterdir())  # nothing written by a refused command


def test_json_before_the_command_help_and_version(capsys: pytest.CaptureFixture[str]) -> None:
    code, text, _ = run(["--json", "rod", "--length", "1", "--stiffness", "1", *F1], capsys)
    assert code == 0 and strict_json(text)["converged"] is True
    code, text, _ = run(["lattice", "--help", "--json"], capsys)
    assert code == 0 and "--cells" in strict_json(text)["help"]
    code, text, _ = run(["--version", "--json"], capsys)
    assert code == 0 and strict_json(text)["version"]
    with pytest.raises(SystemExit) as exc:  # without --json, help is text (argparse's exit)
        main(["rod", "--help"])
    assert exc.value.code == 0 and "--stiffness" in capsys.readouterr().out


def test_rod_exit_2_is_a_json_object_and_success_has_converged(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    import rodlaw.rod
    from rodlaw.rod import ShootingError

    code, text, _ = run([*ROD, *F1, "--json"], capsys)
    assert code == 0 and strict_json(text)["converged"] is True

    def fail(*args: Any, **kwargs: Any) -> None:
        raise ShootingError("no tip angle satisfies the clamp; raise max_nodes or try "
                            "method='collocation' with plane_tol")

    monkeypatch.setattr(rodlaw.rod, "solve_forward", fail)
    code, text, err = run([*ROD, *F1, "--json"], capsys)
    obj = strict_json(text)
    assert code == 2 and obj["converged"] is False and obj["rod"]["length"] == 10
    # API spellings become the command line's: --method collocation; plane_tol is API only
    assert "--method collocation" in obj["error"]
    assert "plane_tol (Python API only)" in obj["error"]
    assert "Traceback" not in err


def test_non_finite_numbers_become_null(monkeypatch: pytest.MonkeyPatch,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    import rodlaw.rod

    def nan_solution(*args: Any, **kwargs: Any) -> SimpleNamespace:
        return SimpleNamespace(tip_position=np.array([np.nan, np.inf, 0.0]),
                               tip_rotation=np.eye(3) * np.float32(-np.inf), model="planar-xy",
                               method="shooting", error_estimate=np.float64(np.nan),
                               stable=None)

    monkeypatch.setattr(rodlaw.rod, "solve_forward", nan_solution)
    code, text, _ = run([*ROD, *F1, "--json"], capsys)
    obj = strict_json(text)
    assert code == 0 and obj["tip_position"] == [None, None, 0.0]
    assert obj["tip_rotation"][0][0] is None and obj["error_estimate"] is None


def test_json_ready_is_one_recursive_sanitizer() -> None:
    from rodlaw.core import json_ready, json_text

    value = {1: (np.float32(np.nan), [np.inf, -np.inf]), "a": np.array([[1.5, np.nan]]),
             "b": np.int64(3), "c": Path("x/y"), "d": np.bool_(True)}
    assert json_ready(value) == {"1": [None, [None, None]], "a": [[1.5, None]], "b": 3,
                                 "c": "x/y", "d": True}
    assert json.loads(json_text(value), parse_constant=_no_constants)["b"] == 3


@pytest.mark.parametrize(("fault", "code"), [(KeyboardInterrupt, 130), (MemoryError, 1),
                                             (TypeError, 2)])
def test_faults_are_one_line_and_one_object(fault: type[BaseException], code: int,
                                            monkeypatch: pytest.MonkeyPatch,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    import rodlaw.lattice

    def boom(*args: Any, **kwargs: Any) -> None:
        raise fault("injected")

    monkeypatch.setattr(rodlaw.lattice, "solve_static", boom)
    argv = ["lattice", "--cells", "5", *F1]
    got, text, err = run([*argv, "--json"], capsys)
    obj = strict_json(text)
    assert got == code and "Traceback" not in err
    assert len([line for line in err.splitlines() if line.startswith("error: ")]) == 1
    if fault is KeyboardInterrupt:
        assert obj["interrupted"] is True and obj["parameter"] is None
    elif fault is MemoryError:
        assert obj["parameter"] == "--cells" and "reduce --cells or --section" in obj["error"]
    else:
        assert obj["converged"] is False and "-vv" in obj["error"]
        got, _, err = run([*argv, "-vv"], capsys)  # -vv shows the traceback
        assert got == 2 and "Traceback" in err


def test_unwritable_output_is_refused_before_the_work(tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch,
                                                      capsys: pytest.CaptureFixture[str]
                                                      ) -> None:
    import rodlaw.lattice
    from rodlaw.core import files as _output

    calls: list[int] = []
    monkeypatch.setattr(rodlaw.lattice, "solve_static", lambda *a, **k: calls.append(1))
    monkeypatch.setattr(_output.os, "access", lambda path, mode: False)  # a read-only folder
    for argv, option in (
            (["lattice", *F1, "--save", str(tmp_path / "ro" / "x.npz")], "--save"),
            (["study", "--out", str(tmp_path / "ro")], "--out")):
        code, text, _ = run([*argv, "--json"], capsys)
        obj = strict_json(text)
        assert code == 1 and obj["parameter"] == option and "no permission" in obj["error"]
    assert calls == [] and not any(tmp_path.iterdir())


def test_an_os_error_during_the_write_is_one_line(tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    from rodlaw.lattice import Equilibrium

    def denied(self: Any, path: Any) -> None:
        raise PermissionError(13, "Permission denied", str(path))

    monkeypatch.setattr(Equilibrium, "save", denied)
    code, text, err = run(["lattice", "--cells", "5", *F1, "--save",
                           str(tmp_path / "x.npz"), "--json"], capsys)
    obj = strict_json(text)
    assert code == 1 and obj["parameter"] == "--save" and "Permission denied" in obj["error"]
    assert "Traceback" not in err


# ---------------------------------------------------------------------- estimate's checks
def test_paper_centerline_estimates_and_the_sign_error_names_force(
        files: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
    code, text, err = run(["estimate", "--shape", str(files["case1"]), "--force",
                           "0,0.004,0", "--json"], capsys)
    obj = strict_json(text)
    assert code == 0 and obj["warnings"] == [] and "warning" not in err
    assert abs(obj["stiffness_at_zero"] / 1.255 - 1) < 0.02  # EI_interior of the paper scene
    assert obj["law_relative_residual"] < 0.01 and obj["sign_agreement"] > 0.99
    code, text, _ = run(["estimate", "--shape", str(files["case1"]), "--force",
                         "0,-0.004,0", "--json"], capsys)
    obj = strict_json(text)
    assert code == 1 and obj["parameter"] == "--force"
    assert "check the sign of the force" in obj["error"]


def test_a_poor_fit_warns_on_stderr_and_in_the_json(files: dict[str, Path],
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    from rodlaw.study.estimate import POOR_FIT

    # a tip moment the shape never felt on top of the true shear: a sound sign, a poor fit
    code, text, err = run(["estimate", "--shape", str(files["case1"]), "--force", "0,0.004,0",
                           "--moment", "0,0,0.1", "--json"], capsys)
    obj = strict_json(text)
    assert code == 0 and obj["law_relative_residual"] > POOR_FIT
    assert any("explains the samples poorly" in w for w in obj["warnings"])
    assert any("does not vanish where the curvature does" in w for w in obj["warnings"])
    assert "warning: " in err and "Traceback" not in err


def test_poor_fit_warning_in_the_api(files: dict[str, Path]) -> None:
    from rodlaw.study.estimate import PoorFitWarning, estimate_law

    pts = np.loadtxt(files["case1"], delimiter=",", skiprows=1)
    with pytest.warns(PoorFitWarning) as record:
        res = estimate_law(pts, (0, 0.004, 0), (0, 0, 0.1))
    assert [str(w.message) for w in record] == res["warnings"]
    assert any("explains the samples poorly" in w for w in res["warnings"])


def test_the_cli_method_list_matches_the_inverse() -> None:
    from rodlaw.rod.inverse import curvature

    # the built-in table first, then any plug-in other tests registered
    names = cli.curvature_methods()
    assert names[:len(curvature.METHODS)] == tuple(curvature.METHODS)
    assert {"tikhonov", "spline", "savgol", "fd", "kalman", "gdm"} <= set(names)
    assert names == curvature.method_names()


# ---------------------------------------------------------------------- render
def test_files_without_fields_render_in_one_colour(files: dict[str, Path], tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("pyvista")
    import meshio

    from rodlaw.rod import LinearLaw, Rod, solve_forward
    from rodlaw.viz import write_vtk

    pts = np.loadtxt(files["case1"], delimiter=",", skiprows=1)
    i = np.arange(len(pts) - 1)
    poly = tmp_path / "polyline.vtu"
    meshio.write(poly, meshio.Mesh(pts, [("line", np.column_stack([i, i + 1]))]))
    rod = tmp_path / "rod.vtu"  # the project's own rod file: curvature, moment, s, frames
    write_vtk(solve_forward(Rod(30.0, bending=(LinearLaw(1.25), LinearLaw(1.25)),
                                torsion=LinearLaw(1.0)), force=(0, 0.004, 0)), rod)
    for source in (poly, rod):
        code, text, err = run(["render", str(source), "--out", str(tmp_path / "p.png"),
                               "--size", "64x48", "--json"], capsys)
        obj = strict_json(text)
        assert code == 0 and obj["color_by"] is None, err
        assert (tmp_path / "p.png").stat().st_size > 0
    # only an explicit --color-by is checked against the file's fields
    code, text, _ = run(["render", str(poly), "--out", str(tmp_path / "q.png"), "--color-by",
                         "strain", "--json"], capsys)
    obj = strict_json(text)
    assert code == 1 and obj["parameter"] == "--color-by" and "'none'" in obj["error"]


def test_a_corrupt_vtu_is_quiet_and_called_corrupt(files: dict[str, Path], tmp_path: Path,
                                                   capfd: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("pyvista")
    out = io.StringIO()
    code = main(["render", str(files["truncated.vtu"]), "--out", str(tmp_path / "x.png")],
                out=out)
    err = capfd.readouterr().err  # file-descriptor level: VTK writes from C++
    assert code == 1 and out.getvalue() == ""
    assert err.strip().splitlines() == [err.strip()]  # one line, no ERROR:root noise
    assert "not a readable VTK file" in err and "empty" not in err


# ---------------------------------------------------------------------- subprocesses
def _python(code: str, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code), *args],
                          capture_output=True, text=True, check=False, timeout=120)


def test_output_on_descriptor_1_cannot_reach_stdout() -> None:
    # a library that writes to fd 1 itself (LAPACK's xerbla, C code) during a --json run
    proc = _python("""
        import os, sys
        import numpy as np
        import rodlaw.lattice
        from rodlaw.study.cli import main
        real = rodlaw.lattice.solve_static
        def noisy(*args, **kwargs):
            os.write(1, b" ** On entry to DLASCL parameter number  4 had an illegal value\\n")
            print("and a print to sys.stdout")
            try:
                np.linalg.lstsq(np.full((4, 3), np.inf), np.ones(4), rcond=None)
            except np.linalg.LinAlgError:
                pass
            return real(*args, **kwargs)
        rodlaw.lattice.solve_static = noisy
        sys.exit(main(["lattice", "--cells", "4", "--force", "0,0.001,0", "--json"]))
    """)
    assert proc.returncode == 0, proc.stderr
    assert strict_json(proc.stdout)["converged"] is True
    assert "DLASCL" in proc.stderr and "a print" in proc.stderr


def test_huge_coordinates_through_the_installed_command(files: dict[str, Path]) -> None:
    proc = subprocess.run([sys.executable, "-m", "rodlaw.study", "estimate", "--shape",
                           str(files["huge"]), "--force", "0,0.004,0", "--json"],
                          capture_output=True, text=True, check=False, timeout=120)
    obj = strict_json(proc.stdout)
    assert proc.returncode == 1 and obj["parameter"] == "--shape"
    assert "Traceback" not in proc.stderr and "DLASCL" not in proc.stdout


def test_ctrl_c_exits_130_with_one_line() -> None:
    proc = _python("""
        import os, signal, sys, time
        import rodlaw.lattice
        from rodlaw.study.cli import main
        def interrupted(*args, **kwargs):
            os.kill(os.getpid(), signal.SIGINT)  # the user presses Ctrl-C mid-solve
            time.sleep(5)
        rodlaw.lattice.solve_static = interrupted
        sys.exit(main(sys.argv[1:]))
    """, "lattice", "--force", "0,0.001,0", "--json")
    assert proc.returncode == 130
    assert strict_json(proc.stdout)["interrupted"] is True
    assert proc.stderr.strip().splitlines() == ["error: interrupted (Ctrl-C); nothing was "
                                                "written"]
