"""``rodlaw estimate`` and :mod:`rodlaw.study.estimate`: a law from a user's measured shape.

The shape is simulated with the forward rod (linear law EI = 1.25, L = 30, 31 stations) under
the paper's tip shear, so the true stiffness is known: every route (CSV with and without a
header, NPZ, VTK .vtu/.vtk/.vtp, rotated and translated input) must recover the stiffness at
zero within 0.5% (the issue's target), and every bad input must exit 1 with a message naming
the file and the problem.
"""

from __future__ import annotations

import io
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from rodlaw.rod import LinearLaw, Rod, RodSolution, solve_forward
from rodlaw.study import estimate as est_mod
from rodlaw.study.cli import main
from rodlaw.study.estimate import clamp_frame, estimate_law, read_shape

EI, L, N = 1.25, 30.0, 31
FORCE = (0.0, 0.004, 0.0)
RTOL = 5e-3  # the target: stiffness at zero within 0.5%


def run(*argv: str) -> tuple[int, str]:
    out = io.StringIO()
    code = main(["estimate", *argv], out=out)
    return code, out.getvalue()


def run_json(*argv: str) -> dict[str, Any]:
    code, text = run(*argv, "--json")
    assert code == 0
    assert text.endswith("\n") and text.count("\n") == 1  # exactly one JSON line on stdout
    obj = json.loads(text)
    assert isinstance(obj, dict)
    return obj


def error_object(text: str) -> dict[str, Any]:
    """The one JSON error object that ``--json`` prints on exit 1."""
    assert text.endswith("\n") and text.count("\n") == 1
    obj = json.loads(text)
    assert set(obj) == {"error", "parameter"}
    return obj


@pytest.fixture(scope="module")
def sol() -> RodSolution:
    rod = Rod(length=L, bending=(LinearLaw(EI), LinearLaw(EI)), torsion=LinearLaw(1.0))
    return solve_forward(rod, force=FORCE, stations=N)


def write_csv(path: Path, sol: RodSolution, header: bool) -> Path:
    if header:
        np.savetxt(path, np.column_stack([sol.s, sol.positions]), delimiter=",",
                   header="s,x,y,z", comments="")
    else:
        np.savetxt(path, sol.positions, delimiter=",")
    return path


def write_vtk(path: Path, sol: RodSolution) -> Path:
    from rodlaw.viz import write_vtk as viz_write_vtk

    return viz_write_vtk(sol, path)


def write_polyline_without_s(path: Path, points: np.ndarray) -> Path:
    import meshio

    i = np.arange(len(points) - 1)
    meshio.write(path, meshio.Mesh(points, [("line", np.column_stack([i, i + 1]))]))
    return path


def relative_error(obj: dict[str, Any]) -> float:
    return abs(obj["stiffness_at_zero"] / EI - 1.0)


# ---------------------------------------------------------------------- recovery per format
@pytest.mark.parametrize("kind", ["csv-header", "csv-plain", "npz-points", "npz-xyz", "vtu",
                                  "vtk", "vtp", "vtu-no-s"])
def test_recovers_the_stiffness_from_every_format(tmp_path: Path, sol: RodSolution,
                                                  kind: str) -> None:
    if kind == "csv-header":
        path, s_source = write_csv(tmp_path / "shape.csv", sol, header=True), "given"
    elif kind == "csv-plain":
        path, s_source = write_csv(tmp_path / "shape.csv", sol, header=False), "arc"
    elif kind == "npz-points":
        path, s_source = tmp_path / "shape.npz", "given"
        np.savez(path, points=sol.positions, s=sol.s)
    elif kind == "npz-xyz":
        path, s_source = tmp_path / "shape.npz", "arc"
        np.savez(path, x=sol.positions[:, 0], y=sol.positions[:, 1], z=sol.positions[:, 2])
    elif kind == "vtu-no-s":
        path = write_polyline_without_s(tmp_path / "shape.vtu", sol.positions)
        s_source = "arc"
    else:
        path, s_source = write_vtk(tmp_path / f"shape.{kind}", sol), "given"
    obj = run_json("--shape", str(path), "--force", "0,0.004,0")
    for key in ("estimator", "stiffness_at_zero", "parameters", "law_rms_residual",
                "n_stations", "model", "notes"):
        assert key in obj
    for key in ("complexity", "chosen", "coefficients"):
        assert key in obj["parameters"]
    assert obj["n_stations"] == N and obj["model"] == "planar-xy"
    assert obj["s_source"] == s_source
    if s_source == "arc":  # no s: the chord length corrected by the curvature, near L
        chord = float(np.sum(np.linalg.norm(np.diff(sol.positions, axis=0), axis=1)))
        assert abs(obj["length"] - L) < 0.1 * (L - chord)
        assert any("chord length corrected" in n for n in obj["notes"])
    assert obj["frame"]["rotated"] is False  # already in the clamp frame: left as measured
    assert relative_error(obj) < RTOL
    # the law of a linear rod is a straight line: the residual is tiny against q ~ 0.09
    assert obj["law_rms_residual"] < 1e-4 * max(abs(v) for v in obj["moment_range"])


def test_shear_compression_and_moment_with_a_named_estimator(tmp_path: Path) -> None:
    rod = Rod(length=L, bending=(LinearLaw(EI), LinearLaw(EI)), torsion=LinearLaw(1.0))
    case2 = solve_forward(rod, force=(-0.001, 0.003, 0.0), moment=(0.0, 0.0, 0.01), stations=N)
    path = write_csv(tmp_path / "case2.csv", case2, header=True)
    obj = run_json("--shape", str(path), "--force", "-0.001,0.003,0", "--moment", "0,0,0.01",
                   "--estimator", "polynomial")
    assert obj["estimator"] == "polynomial" and list(obj["candidates"]) == ["polynomial"]
    assert obj["load"]["moment"] == [0.0, 0.0, 0.01]
    assert relative_error(obj) < RTOL


def test_a_polyline_stored_out_of_point_order_follows_its_cells(tmp_path: Path,
                                                                sol: RodSolution) -> None:
    import meshio

    perm = np.random.default_rng(1).permutation(N)  # file point k is station perm[k]
    where = np.argsort(perm)  # station i is file point where[i]
    i = np.arange(N - 1)
    cells = np.column_stack([where[i], where[i + 1]])
    path = tmp_path / "shuffled.vtu"
    meshio.write(path, meshio.Mesh(sol.positions[perm], [("line", cells)],
                                   point_data={"s": sol.s[perm]}))
    points, s = read_shape(path)
    assert np.array_equal(points, sol.positions) and np.allclose(s, sol.s, rtol=0, atol=1e-12)


def test_legacy_polydata_vtk_goes_through_vtk_readers_and_stdout_stays_clean(
        tmp_path: Path, sol: RodSolution, capfd: pytest.CaptureFixture[str]) -> None:
    import pyvista as pv

    lines = np.concatenate([[N], np.arange(N)])
    poly = pv.PolyData(sol.positions.copy(), lines=lines)
    path = tmp_path / "polydata.vtk"
    poly.save(str(path), binary=False)  # meshio cannot read legacy POLYDATA (and would exit)
    capfd.readouterr()
    obj = run_json("--shape", str(path), "--force", "0,0.004,0")
    assert capfd.readouterr().out == ""  # nothing but the JSON (in `out`) reaches stdout
    assert obj["s_source"] == "arc" and obj["n_stations"] == N
    assert relative_error(obj) < RTOL


# ---------------------------------------------------------------------- the clamp frame
def rotation(axis: tuple[float, float, float], angle: float) -> np.ndarray:
    k = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * kx + (1 - np.cos(angle)) * kx @ kx


def test_rotated_and_translated_input_is_moved_into_the_clamp_frame(
        tmp_path: Path, sol: RodSolution) -> None:
    r = rotation((0.3, -0.5, 0.7), 0.9)
    shift = np.array([3.0, -2.0, 5.0])
    path = tmp_path / "moved.npz"
    np.savez(path, points=sol.positions @ r.T + shift, s=sol.s + 7.0)  # s offset removed
    f_file = r @ np.asarray(FORCE)  # the loads are given in the file's frame
    obj = run_json("--shape", str(path), "--force", ",".join(f"{v:.17g}" for v in f_file))
    frame = obj["frame"]
    assert frame["rotated"] is True and frame["tangent_source"] == "estimated"
    assert np.allclose(frame["origin"], shift, rtol=0, atol=1e-12)
    rot = np.array(frame["rotation"])
    assert np.allclose(rot @ rot.T, np.eye(3), atol=1e-12) and np.linalg.det(rot) > 0
    # the clamp tangent (r e_x in the file's frame) goes to +x, within the estimate's 1e-4 rad
    assert np.linalg.norm(rot @ r[:, 0] - [1.0, 0.0, 0.0]) < 1e-4
    # and the force, transverse to the clamp tangent, stays transverse in the clamp frame
    f_clamp = np.array(obj["load"]["force_clamp_frame"])
    assert abs(f_clamp[0]) < 1e-4 * np.linalg.norm(FORCE)
    assert np.isclose(np.linalg.norm(f_clamp), np.linalg.norm(FORCE), rtol=1e-12)
    assert "translated" in obj["notes"][0] and "rotated" in obj["notes"][0]
    assert relative_error(obj) < RTOL
    # with the clamp tangent given the rotation is exact, and so is the answer (to 1e-4)
    given = run_json("--shape", str(path), "--force", ",".join(f"{v:.17g}" for v in f_file),
                     "--tangent", ",".join(f"{v:.17g}" for v in r[:, 0]))
    assert given["frame"]["tangent_source"] == "given"
    assert relative_error(given) < 1e-4


def test_translation_alone_is_not_a_rotation(tmp_path: Path, sol: RodSolution) -> None:
    path = tmp_path / "shifted.csv"
    np.savetxt(path, sol.positions + np.array([10.0, 20.0, -30.0]), delimiter=",", header="x,y,z",
               comments="")
    obj = run_json("--shape", str(path), "--force", "0,0.004,0")
    assert obj["frame"]["rotated"] is False and obj["frame"]["origin"] == [10.0, 20.0, -30.0]
    assert obj["load"]["force_clamp_frame"] == list(FORCE)
    assert relative_error(obj) < RTOL


def test_a_noisy_shape_in_the_clamp_frame_is_not_rotated_by_its_noise(sol: RodSolution
                                                                     ) -> None:
    rng = np.random.default_rng(0)
    noisy = sol.positions + 1e-3 * rng.standard_normal(sol.positions.shape)
    noisy[0] = 0.0  # the clamp station is exact
    frame = clamp_frame(noisy)
    # the estimated tangent is off by about 4 sigma / h = 4e-3 rad, within its uncertainty
    assert frame.tangent_angle > 1e-4 and frame.tangent_se is not None
    assert frame.rotated is False and np.array_equal(frame.rotation, np.eye(3))


@pytest.mark.parametrize("shear", [0.004, 0.012])
@pytest.mark.parametrize("stations", [5, 6, 8, 11, 16, 31, 61])
def test_the_tangent_uncertainty_covers_the_actual_error(stations: int, shear: float) -> None:
    rod = Rod(length=L, bending=(LinearLaw(EI), LinearLaw(EI)), torsion=LinearLaw(1.0))
    shape = solve_forward(rod, force=(0.0, shear, 0.0), stations=stations).positions
    aligned = clamp_frame(shape)
    assert aligned.tangent_uncertainty is not None
    assert aligned.tangent_angle <= aligned.tangent_uncertainty  # the true tangent is +x
    assert aligned.rotated is False  # so a clean shape in the clamp frame is never rotated
    r = rotation((1.0, 2.0, -0.5), 0.7)
    moved = clamp_frame(shape @ r.T)
    true_error = np.linalg.norm(np.cross(moved.tangent, r[:, 0]))
    assert moved.rotated and true_error <= moved.tangent_uncertainty


def test_a_rod_pointing_along_minus_x_is_turned_around(sol: RodSolution) -> None:
    flipped = sol.positions * [-1.0, -1.0, 1.0]  # half a turn about z
    frame = clamp_frame(flipped)
    assert frame.rotated and np.isclose(frame.angle, np.pi, atol=1e-4)
    assert np.allclose(frame.apply(flipped), sol.positions, rtol=0, atol=1e-3 * L)


# ---------------------------------------------------------------------- the Python API
def test_library_api_with_one_estimator(sol: RodSolution) -> None:
    res = estimate_law(sol.positions, FORCE, s=sol.s, estimator="spline", source="sim")
    assert res["estimator"] == "spline" and res["shape"] == "sim"
    assert abs(res["stiffness_at_zero"] / EI - 1) < RTOL
    assert isinstance(res["parameters"]["coefficients"], list)
    json.dumps(res)  # JSON-ready as returned
    with pytest.raises(ValueError, match="unknown estimator 'nope'; available"):
        estimate_law(sol.positions, FORCE, estimator="nope")
    with pytest.raises(ValueError, match="force must be 3 finite numbers"):
        estimate_law(sol.positions, (0.0, float("nan"), 0.0))


def test_read_shape_returns_points_and_s(tmp_path: Path, sol: RodSolution) -> None:
    points, s = read_shape(write_csv(tmp_path / "a.csv", sol, header=True))
    assert points.shape == (N, 3) and s is not None and s.shape == (N,)
    assert np.allclose(points, sol.positions, rtol=0, atol=1e-15 * L)
    points, s = read_shape(write_csv(tmp_path / "b.csv", sol, header=False))
    assert s is None and points.shape == (N, 3)


# ---------------------------------------------------------------------- the output folder
def test_out_folder_is_complete_and_matches_the_json(tmp_path: Path, sol: RodSolution) -> None:
    shape = write_csv(tmp_path / "shape.csv", sol, header=True)
    out = tmp_path / "results" / "law1"  # parents are created
    obj = run_json("--shape", str(shape), "--force", "0,0.004,0", "--out", str(out))
    assert obj["out"] == str(out) and obj["files"] == ["law.png", "samples.csv", "result.json"]
    assert sorted(p.name for p in out.iterdir()) == sorted(obj["files"])
    png = (out / "law.png").read_bytes()
    assert png.startswith(b"\x89PNG\r\n\x1a\n") and png.endswith(b"IEND\xaeB`\x82")
    table = np.loadtxt(out / "samples.csv", delimiter=",", skiprows=1)
    header = (out / "samples.csv").read_text().splitlines()[0]
    assert header == "s,x,y,z,kappa,moment,weight,moment_fit" and table.shape == (N, 8)
    assert np.isclose(table[:, 4].max(), obj["curvature_range"][1], rtol=1e-12)
    assert np.allclose(table[:, 7], table[:, 5], rtol=0, atol=1e-6)  # the fit follows q
    saved = json.loads((out / "result.json").read_text())
    saved.pop("seconds")
    assert saved == {k: v for k, v in obj.items() if k != "seconds"}
    assert [p.name for p in out.parent.iterdir()] == ["law1"]  # no temporary folders left


def test_out_is_replaced_whole_and_a_failed_run_leaves_it_untouched(
        tmp_path: Path, sol: RodSolution, monkeypatch: pytest.MonkeyPatch) -> None:
    shape = write_csv(tmp_path / "shape.csv", sol, header=True)
    out = tmp_path / "out"
    run_json("--shape", str(shape), "--force", "0,0.004,0", "--out", str(out))
    before = {p.name: p.read_bytes() for p in out.iterdir()}

    def broken(*args: Any, **kw: Any) -> None:
        raise ValueError("chart failed on purpose")

    monkeypatch.setattr(est_mod, "_write_chart", broken)
    code, text = run("--shape", str(shape), "--force", "0,0.005,0", "--out", str(out))
    assert code == 1 and text == ""
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "shape.csv"]
    monkeypatch.undo()
    obj = run_json("--shape", str(shape), "--force", "0,0.004,0", "--out", str(out),
                   "--no-render")  # the folder is one run's: the old law.png goes
    assert sorted(p.name for p in out.iterdir()) == ["result.json", "samples.csv"]
    assert obj["files"] == ["samples.csv", "result.json"]


def test_out_with_foreign_files_is_refused(tmp_path: Path, sol: RodSolution,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    shape = write_csv(tmp_path / "shape.csv", sol, header=True)
    out = tmp_path / "mine"
    out.mkdir()
    (out / "thesis.tex").write_text("precious")
    code, text = run("--shape", str(shape), "--force", "0,0.004,0", "--out", str(out))
    err = capsys.readouterr().err
    assert code == 1 and text == "" and "--out" in err and "thesis.tex" in err
    assert (out / "thesis.tex").read_text() == "precious"


# ---------------------------------------------------------------------- help and bad input
def test_help_states_the_assumption(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["estimate", "--help"])
    assert exc.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "loaded only at its tip" in text
    assert "q(s) = M + (r(L) - r(s)) x F" in text and "moment-arm identity" in text


def good_rows(sol: RodSolution) -> list[str]:
    return [",".join(f"{v:.17g}" for v in row) for row in sol.positions]


def bad_csv_cases(sol: RodSolution) -> dict[str, tuple[str, str]]:
    rows = good_rows(sol)
    with_s = [",".join(f"{v:.17g}" for v in (s, *p)) for s, p in zip(sol.s, sol.positions,
                                                                    strict=True)]
    shuffled = [rows[i] for i in (0, 1, 2, 5, 4, 3, *range(6, N))]
    s_swapped = with_s.copy()
    s_swapped[4], s_swapped[5] = with_s[5], with_s[4]
    nan_row, inf_row = rows.copy(), rows.copy()
    nan_row[7] = "7,nan,0"
    inf_row[7] = "7,0,inf"
    return {
        "empty": ("", "empty"),
        "comments only": ("# nothing\n\n", "empty"),
        "header only": ("x,y,z\n", "no data rows"),
        "unknown columns": ("a,b,c\n" + "\n".join(rows), "unknown column"),
        "missing column": ("x,y\n1,2\n", "lacks column"),
        "two columns": ("\n".join(r.rsplit(",", 1)[0] for r in rows), "3 (x,y,z)"),
        "four columns, no header": ("\n".join(with_s), "no header"),
        "non-numeric": ("\n".join([*rows[:3], "1,two,3", *rows[4:]]), "not a number"),
        "ragged row": ("\n".join([*rows[:3], "1,2", *rows[4:]]), "expected 3"),
        "NaN": ("\n".join(nan_row), "NaN or infinity"),
        "inf": ("\n".join(inf_row), "NaN or infinity"),
        "four stations": ("\n".join(rows[:4]), "at least 5"),
        "repeated station": ("\n".join([*rows[:3], rows[2], *rows[3:]]), "coincide"),
        "shuffled stations": ("\n".join(shuffled), "out of order"),
        "s out of order": ("s,x,y,z\n" + "\n".join(s_swapped), "out of order"),
        "tip first": ("s,x,y,z\n" + "\n".join(with_s[::-1]), "tip first"),
        "s in other units": ("s,x,y,z\n" + "\n".join(
            f"{0.5 * s:.17g},{r}" for s, r in zip(sol.s, rows, strict=True)), "does not match"),
    }


@pytest.mark.parametrize("case", [
    "empty", "comments only", "header only", "unknown columns", "missing column",
    "two columns", "four columns, no header", "non-numeric", "ragged row", "NaN", "inf",
    "four stations", "repeated station", "shuffled stations", "s out of order", "tip first",
    "s in other units"])
def test_bad_csv_exits_1_naming_the_file_and_the_problem(
        tmp_path: Path, sol: RodSolution, capsys: pytest.CaptureFixture[str],
        case: str) -> None:
    text, needle = bad_csv_cases(sol)[case]
    path = tmp_path / "bad.csv"
    path.write_text(text)
    code, out = run("--shape", str(path), "--force", "0,0.004,0", "--json")
    err = capsys.readouterr().err
    assert code == 1 and error_object(out)["parameter"] == "--shape"
    assert str(path) in err and needle in err, err


def npz_cases(sol: RodSolution) -> dict[str, tuple[dict[str, Any], str]]:
    nan = sol.positions.copy()
    nan[3, 1] = np.nan
    return {
        "no arrays": ({"q": sol.positions}, "no centerline"),
        "wrong shape": ({"points": sol.positions[:, :2]}, "shape (n, 3)"),
        "strings": ({"points": np.full((N, 3), "a")}, "not numeric"),
        "NaN": ({"points": nan}, "NaN or infinity at station 3"),
        "s too short": ({"points": sol.positions, "s": sol.s[:-1]}, "array 's'"),
        "ragged xyz": ({"x": sol.s, "y": sol.s[:-1], "z": sol.s}, "1-D of one length"),
        "four stations": ({"points": sol.positions[:4]}, "at least 5"),
    }


@pytest.mark.parametrize("case", ["no arrays", "wrong shape", "strings", "NaN", "s too short",
                                  "ragged xyz", "four stations"])
def test_bad_npz_exits_1_naming_the_file_and_the_problem(
        tmp_path: Path, sol: RodSolution, capsys: pytest.CaptureFixture[str],
        case: str) -> None:
    arrays, needle = npz_cases(sol)[case]
    path = tmp_path / "bad.npz"
    np.savez(path, **arrays)
    code, out = run("--shape", str(path), "--force", "0,0.004,0")
    err = capsys.readouterr().err
    assert code == 1 and out == "" and str(path) in err and needle in err, err


def test_bad_files_of_every_kind(tmp_path: Path, sol: RodSolution,
                                 capsys: pytest.CaptureFixture[str]) -> None:
    import meshio

    branched = tmp_path / "branched.vtu"
    edges = np.array([[0, 1], [1, 2], [2, 3], [1, 4], [4, 5]])
    meshio.write(branched, meshio.Mesh(sol.positions[:6], [("line", edges)]))
    stray = tmp_path / "stray.vtu"
    meshio.write(stray, meshio.Mesh(sol.positions[:8], [("line", np.array([[0, 1], [1, 2]]))]))
    cases = {
        tmp_path / "missing.csv": "no such file",
        tmp_path / "shape.xyz": "unknown shape format",
        tmp_path / "garbage.npz": "not a readable .npz",
        tmp_path / "garbage.vtu": "not a readable VTK file",
        tmp_path / "garbage.vtp": "not a readable VTK file",
        branched: "unbranched",
        stray: "not on the polyline",
    }
    for name in ("shape.xyz", "garbage.npz", "garbage.vtu", "garbage.vtp"):
        (tmp_path / name).write_text("this is not a shape\n")
    for path, needle in cases.items():
        code, out = run("--shape", str(path), "--force", "0,0.004,0")
        err = capsys.readouterr().err
        assert code == 1 and out == "", path
        assert str(path) in err and needle in err, err


@pytest.mark.parametrize(("argv", "needle"), [
    (["--force", "0,0,0"], "both zero"),
    (["--force", "0,0.004,0.002"], "must lie in one plane"),
    (["--force", "0,0.004,0", "--estimator", "nope"], "unknown estimator 'nope'; available"),
    (["--force", "0,0.004,0", "--tangent", "0,0,0"], "--tangent"),
    (["--force", "0,0.004,0", "--tangent-tol", "-1"], "--tangent-tol"),
    (["--force", "0,0.004"], "--force"),
    (["--force", "0,0.004,0", "--method", "nope"], "method"),
])
def test_bad_options_exit_1_with_a_clear_message(
        tmp_path: Path, sol: RodSolution, capsys: pytest.CaptureFixture[str],
        argv: list[str], needle: str) -> None:
    shape = write_csv(tmp_path / "shape.csv", sol, header=True)
    code, out = run("--shape", str(shape), *argv, "--json")
    err = capsys.readouterr().err
    assert code == 1 and needle in error_object(out)["error"] and needle in err, err


def test_out_that_is_a_file_is_refused(tmp_path: Path, sol: RodSolution,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    shape = write_csv(tmp_path / "shape.csv", sol, header=True)
    target = tmp_path / "taken"
    target.write_text("a file")
    code, _ = run("--shape", str(shape), "--force", "0,0.004,0", "--out", str(target))
    err = capsys.readouterr().err
    assert code == 1 and "--out" in err and "not a folder" in err
    assert target.read_text() == "a file"
