"""The ``rodlaw render`` command: JSON contract, .npz and .vtu inputs, exit codes."""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pytest

from rodlaw.lattice import Lattice, TipLoad, solve_static
from rodlaw.study.cli import main

pytest.importorskip("pyvista")
Image = pytest.importorskip("PIL.Image")


def run(*argv: str) -> tuple[int, str]:
    out = io.StringIO()
    code = main(list(argv), out=out)
    return code, out.getvalue()


@pytest.fixture(scope="module")
def saved(tmp_path_factory: pytest.TempPathFactory) -> Path:
    eq = solve_static(Lattice.cantilever(cells=30, section=(2, 2)), TipLoad(force=(0, 0.004, 0)))
    return eq.save(tmp_path_factory.mktemp("cli_render") / "case1.npz")


def test_json_has_out_and_seconds(saved: Path, tmp_path: Path) -> None:
    out = tmp_path / "case1.png"
    code, text = run("render", str(saved), "--out", str(out), "--size", "200x150", "--json")
    assert code == 0
    obj = json.loads(text)  # exactly one JSON object on stdout
    assert obj["out"] == str(out) and obj["seconds"] > 0
    assert obj["n_springs_drawn"] == 540 and obj["mode"] == "all" and obj["view"] == "side"
    with Image.open(out) as im:
        assert im.size == (200, 150)
        img = np.asarray(im.convert("RGB"), dtype=np.int16)
    assert np.mean(np.any(np.abs(img - 255) > 30, axis=2)) > 0.02


def test_vtu_input_iso_view_and_human_output(saved: Path, tmp_path: Path) -> None:
    pv = pytest.importorskip("pyvista")
    from rodlaw.lattice import Equilibrium

    eq = Equilibrium.load(saved)
    springs = np.asarray(eq.lattice.springs)
    grid = pv.UnstructuredGrid(np.column_stack([np.full(len(springs), 2), springs]).ravel(),
                               np.full(len(springs), pv.CellType.LINE), eq.positions)
    grid.cell_data["strain"] = eq.strains
    grid.save(tmp_path / "case1.vtu")
    code, text = run("render", str(tmp_path / "case1.vtu"), "--out", str(tmp_path / "v.png"),
                     "--view", "iso", "--size", "160x120", "--max-springs", "100")
    assert code == 0
    assert "v.png" in text and "decimated" in text and "note" in text
    assert (tmp_path / "v.png").is_file()


@pytest.mark.parametrize(("argv", "needle"), [
    (["--out", "x.jpg"], "--out"),
    (["--out", "x.png", "--view", "top"], "--view"),
    (["--out", "x.png", "--color-by", "stress"], "--color-by"),
    (["--out", "x.png", "--size", "10x10"], "--size"),
    (["--out", "x.png", "--max-springs", "0"], "--max-springs"),
    ([], "--out"),
])
def test_bad_options_exit_1_and_name_them(saved: Path, argv: list[str], needle: str,
                                          tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.chdir(tmp_path)
    code, text = run("render", str(saved), *argv, "--json")
    assert code == 1 and json.loads(text)["parameter"] == needle  # the JSON error object
    assert needle in capsys.readouterr().err
    assert not (tmp_path / "x.png").exists()


def test_missing_or_wrong_input_file_exits_1(tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    code, _ = run("render", str(tmp_path / "missing.npz"), "--out", str(tmp_path / "x.png"))
    assert code == 1 and "does not exist" in capsys.readouterr().err
    (tmp_path / "shape.csv").write_text("0,0,0\n")
    code, _ = run("render", str(tmp_path / "shape.csv"), "--out", str(tmp_path / "x.png"))
    assert code == 1 and "FILE must be" in capsys.readouterr().err
    (tmp_path / "junk.npz").write_bytes(b"junk")
    code, _ = run("render", str(tmp_path / "junk.npz"), "--out", str(tmp_path / "x.png"))
    assert code == 1 and "not a rodlaw lattice result" in capsys.readouterr().err
