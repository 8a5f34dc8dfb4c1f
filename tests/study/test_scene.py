"""Scenes: the built-in paper scene, user TOML files, and the errors bad scenes raise."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from rodlaw.study import LatticeSpec, LoadSpec, MeasurementSpec, Scene, SceneError, load_scene
from rodlaw.study.scene import DEFAULT_ESTIMATORS, builtin_scenes

GOOD = """\
name = "mine"
[lattice]
cells = 8
section = [2, 3]
spacing = 0.5
stiffness = {axial = 2.0, diagonal = 0.5}
[[calibration]]
force = [0.0, 0.01, 0.0]
[[calibration]]
force = [0.0, -0.005, 0.0]
moment = [0.0, 0.0, 0.002]
[[validation]]
force = [0.0, 0.0, 0.01]
follower = true
[measurement]
noise = 1e-4
seed = 7
frames = true
[estimators]
use = ["spline", "polynomial"]
odd = false
"""


def write(tmp_path: Path, text: str, name: str = "scene.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def minimal(extra: str = "") -> str:
    """A scene of one calibration and one validation load, ``extra`` first (top-level keys)."""
    return extra + "[[calibration]]\nforce = [0.0, 0.004, 0.0]\n[[validation]]\n" \
        "force = [0.0, 0.003, 0.0]\n"


def test_paper_scene_is_designs_example() -> None:
    scene = load_scene("paper")
    assert "paper" in builtin_scenes()
    assert scene.name == "paper" and scene.source == "builtin:paper"
    assert scene.lattice == LatticeSpec(cells=30, section=(2, 2), spacing=1.0, stiffness=1.0)
    assert scene.calibration == (LoadSpec(force=(0.0, 0.004, 0.0)),)
    assert scene.validation == (LoadSpec(force=(-0.001, 0.003, 0.0), moment=(0.0, 0.0, 0.01)),)
    assert scene.measurement == MeasurementSpec(noise=0.0, seed=0, frames=False)
    assert scene.estimators == ("sinusoidal", "polynomial", "spline", "ridge")
    assert scene.planar and scene.plane == "xy"
    assert scene.lattice.length == 30.0


def test_paper_toml_is_verbatim_from_design() -> None:
    design = Path(__file__).resolve().parents[3] / "shared" / "DESIGN.md"
    if not design.is_file():
        pytest.skip("DESIGN.md is not beside the repository")
    text = design.read_text(encoding="utf-8")
    block = text.split("## Scene file (TOML)", 1)[1].split("```toml\n", 1)[1].split("```", 1)[0]
    from importlib import resources

    shipped = resources.files("rodlaw.study").joinpath("scenes", "paper.toml").read_text()
    assert shipped == block


def test_round_trip_through_to_dict() -> None:
    scene = load_scene("paper")
    again = Scene.from_dict(scene.to_dict())
    assert again == scene
    d = scene.to_dict()
    # the paper scene names DESIGN.md's four (the default list adds the laws along s)
    assert d["estimators"] == {"use": list(DEFAULT_ESTIMATORS[:4]), "odd": True,
                                "clamp_cells": 0, "tip_cells": 0, "output_error": "auto",
                                "output_error_field": "auto"}
    assert d["measurement"] == {"noise": 0.0, "seed": 0, "frames": False}


def test_user_toml(tmp_path: Path) -> None:
    scene = load_scene(write(tmp_path, GOOD))
    assert scene.name == "mine"
    assert scene.lattice.section == (2, 3) and scene.lattice.spacing == 0.5
    assert dict(scene.lattice.stiffness) == {"axial": 2.0, "transverse": 1.0, "diagonal": 0.5}
    assert len(scene.calibration) == 2 and scene.calibration[1].moment == (0.0, 0.0, 0.002)
    assert scene.validation[0].follower is True
    assert scene.measurement == MeasurementSpec(noise=1e-4, seed=7, frames=True)
    assert scene.estimators == ("spline", "polynomial") and scene.odd is False
    assert not scene.planar and scene.plane is None  # y loads and a z load
    lattice = scene.lattice.build()
    assert lattice.n_nodes == 9 * 2 * 3


def test_defaults_and_name_from_the_file(tmp_path: Path) -> None:
    scene = load_scene(write(tmp_path, minimal(), "my-case.toml"))
    assert scene.name == "my-case"
    assert scene.lattice == LatticeSpec()
    assert scene.measurement == MeasurementSpec()
    assert scene.estimators == DEFAULT_ESTIMATORS and scene.odd is True


@pytest.mark.parametrize(
    ("extra", "needles"),
    [
        ("bogus = 1\n", ["'bogus'", "name, lattice, calibration, validation, measurement"]),
        ("[lattice]\ncels = 3\n", ["'cels'", "[lattice]", "cells, section, spacing, stiffness"]),
        ("[lattice]\nstiffness = {axal = 1.0}\n", ["'axal'", "axial, transverse, diagonal"]),
        ("[measurement]\nnoize = 0.1\n", ["'noize'", "noise, seed, frames"]),
        ("[estimators]\nuse = ['spline']\nfoo = 1\n", ["'foo'", "use, odd"]),
        ("[[validation]]\nforce = [0.0, 0.1, 0.0]\nmomnt = [0, 0, 1]\n",
         ["'momnt'", "validation load 1", "force, moment, follower"]),
    ],
)
def test_unknown_keys_list_the_valid_ones(tmp_path: Path, extra: str, needles: list[str]) -> None:
    with pytest.raises(SceneError) as info:
        load_scene(write(tmp_path, minimal(extra)))
    for needle in needles:
        assert needle in str(info.value)


@pytest.mark.parametrize(
    ("extra", "needles"),
    [
        ("[lattice]\ncells = 3\n", ["[lattice] cells", ">= 5"]),
        ("[lattice]\ncells = 2.5\n", ["[lattice] cells", "integer"]),
        ("[lattice]\nsection = [1, 2]\n", ["section", ">= 2"]),
        ("[lattice]\nspacing = 0\n", ["[lattice] spacing", "> 0"]),
        ("[lattice]\nstiffness = -1\n", ["[lattice] stiffness", "> 0"]),
        ("[lattice]\ncells = 5\nprofile = [1, 1]\n", ["profile", "5 factors"]),
        ("[measurement]\nnoise = -0.1\n", ["[measurement] noise", ">= 0"]),
        ("[measurement]\nseed = -1\n", ["[measurement] seed", ">= 0"]),
        ("[measurement]\nframes = 'yes'\n", ["[measurement] frames", "true or false"]),
        ("[estimators]\noutput_error = 'cubik'\n", ["[estimators] output_error", "'cubic'"]),
        ("[estimators]\nuse = ['spline', 'spline']\n", ["more than once"]),
        ("[estimators]\nodd = 1\n", ["[estimators] odd", "true or false"]),
        ("[[validation]]\nforce = [0.0, 0.1]\n",
         ["validation load 1", "force", "3 finite numbers"]),
        ("[[validation]]\nforce = [0.0, 0.0, 0.0]\n", ["nonzero"]),
        ("[[validation]]\nmoment = [0.0, 0.0, 1.0]\n", ["needs force"]),
    ],
)
def test_bad_values_name_the_key_and_range(tmp_path: Path, extra: str,
                                           needles: list[str]) -> None:
    with pytest.raises(SceneError) as info:
        load_scene(write(tmp_path, minimal(extra)))
    for needle in needles:
        assert needle in str(info.value)


def test_unknown_estimator_lists_the_registered_ones(tmp_path: Path) -> None:
    with pytest.raises(SceneError) as info:
        load_scene(write(tmp_path, minimal("[estimators]\nuse = ['sinusoid']\n")))
    text = str(info.value)
    for name in DEFAULT_ESTIMATORS:
        assert repr(name) in text
    assert "did you mean 'sinusoidal'" in text


def test_missing_loads_and_3d_calibration_without_frames(tmp_path: Path) -> None:
    with pytest.raises(SceneError, match=r"at least one \[\[calibration\]\]"):
        load_scene(write(tmp_path, "[[validation]]\nforce = [0.0, 0.1, 0.0]\n"))
    text = "[[calibration]]\nforce = [0.0, 0.01, 0.01]\n[[validation]]\nforce = [0.0, 0.1, 0.0]\n"
    with pytest.raises(SceneError, match="frames = true"):
        load_scene(write(tmp_path, text))
    assert not load_scene(write(tmp_path, text + "[measurement]\nframes = true\n")).planar


def test_unknown_name_missing_file_and_bad_toml(tmp_path: Path) -> None:
    with pytest.raises(SceneError, match=r"built-in scenes: .*paper"):
        load_scene("papr")
    with pytest.raises(SceneError, match="does not exist"):
        load_scene(tmp_path / "nope.toml")
    with pytest.raises(SceneError, match="not valid TOML"):
        load_scene(write(tmp_path, "name = \n"))
    with pytest.raises(SceneError, match="name must be letters"):
        load_scene(write(tmp_path, minimal('name = "a b"\n')))


def test_planes_of_loads() -> None:
    assert LoadSpec(force=(0, 1, 0)).planes == {"xy"}
    assert LoadSpec(force=(0, 0, 1), moment=(0, 1, 0)).planes == {"xz"}
    assert LoadSpec(force=(1, 0, 0)).planes == {"xy", "xz"}
    assert LoadSpec(force=(0, 1, 1)).planes == set()
    xz = Scene(name="xz", calibration=(LoadSpec(force=(0, 0, 1)),),
               validation=(LoadSpec(force=(-1, 0, 0)),))
    assert xz.plane == "xz" and xz.planar


def test_import_stays_light() -> None:
    code = ("import sys, rodlaw.study; heavy = [m for m in ('sklearn', 'matplotlib', 'pyvista', "
            "'meshio', 'scipy', 'rodlaw.lattice', 'rodlaw.estimators') if m in sys.modules]; "
            "print(','.join(heavy))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == ""
