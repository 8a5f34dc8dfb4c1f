"""Non-homogeneous scenes: ``[lattice] profile`` (list, random, gradient) and ``sequence`` with
``types`` resolve to one stiffness factor per cell; bad inputs name the key; the built-in
``sequence`` scene; the round trip through metrics.json's "scene"; reference.profile."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from rodlaw.study import LatticeSpec, Scene, SceneError, load_scene, run_study
from rodlaw.study.scene import BUILTIN_SCENES, builtin_scenes

TYPES = {"A": 0.8, "T": 0.8, "G": 1.2, "C": 1.2}


def scene_text(lattice: str, cells: int = 8) -> str:
    """A planar scene of ``cells`` cells whose ``[lattice]`` table adds ``lattice``."""
    return (f"name = \"prof\"\n[lattice]\ncells = {cells}\n{lattice}\n"
            "[[calibration]]\nforce = [0.0, 0.02, 0.0]\n"
            "[[validation]]\nforce = [-0.005, 0.01, 0.0]\nmoment = [0.0, 0.0, 0.02]\n"
            "[estimators]\nuse = [\"polynomial\"]\noutput_error = \"none\"\n")


def load(tmp_path: Path, lattice: str, cells: int = 8) -> Scene:
    path = tmp_path / "prof.toml"
    path.write_text(scene_text(lattice, cells), encoding="utf-8")
    return load_scene(path)


def through_metrics(scene: Scene) -> Scene:
    """The scene as metrics.json holds it (JSON text), read back."""
    return Scene.from_dict(json.loads(json.dumps(scene.to_dict())))


# ----------------------------------------------------------------------------- the forms
def test_list_profile(tmp_path: Path) -> None:
    factors = [1.0, 1.3, 0.7, 1.0, 2.0, 0.5, 1.1, 0.9]
    scene = load(tmp_path, f"profile = {factors}")
    lat = scene.lattice
    assert lat.profile == tuple(factors) and lat.profile_form is None
    assert lat.sequence is None and lat.cell_types is None
    d = lat.to_dict()
    assert d["profile"] == factors and d["resolved_profile"] == factors


@pytest.mark.parametrize(("values", "seed", "cells"), [([0.7, 1.3], 7, 30), ([0.5, 1, 2], 3, 8),
                                                       ([0.9, 1.1], None, 12)])
def test_random_profile_is_numpys_choice(tmp_path: Path, values: list[float], seed: int | None,
                                         cells: int) -> None:
    table = f"random = {values}" + (f", seed = {seed}" if seed is not None else "")
    lat = load(tmp_path, f"profile = {{{table}}}", cells).lattice
    expected = np.random.default_rng(0 if seed is None else seed).choice(
        np.asarray(values, dtype=float), cells)
    assert np.array_equal(lat.profile, expected)  # the same draws, not merely close
    assert set(lat.profile) <= {float(v) for v in values}
    assert lat.profile_form == {"random": tuple(float(v) for v in values),
                                "seed": 0 if seed is None else seed}
    assert lat.to_dict()["profile"] == {"random": [float(v) for v in values],
                                        "seed": 0 if seed is None else seed}


@pytest.mark.parametrize(("clamp", "tip", "cells"), [(2.0, 0.5, 8), (0.3, 1.7, 30),
                                                     (1.0, 1.0, 5)])
def test_gradient_profile_is_linear_with_exact_ends(tmp_path: Path, clamp: float, tip: float,
                                                    cells: int) -> None:
    lat = load(tmp_path, f"profile = {{gradient = [{clamp}, {tip}]}}", cells).lattice
    p = np.asarray(lat.profile)
    assert p.shape == (cells,)
    assert p[0] == clamp and p[-1] == tip  # exactly
    # linear in the cell index, i.e. in the cell midpoints (i + 1/2) h
    i = np.arange(cells)
    np.testing.assert_allclose(p, clamp + (tip - clamp) * i / (cells - 1), rtol=1e-13)
    np.testing.assert_allclose(np.diff(p), (tip - clamp) / (cells - 1), rtol=1e-9,
                               atol=1e-15)
    assert lat.profile_form == {"gradient": (clamp, tip)}


def test_sequence_and_types(tmp_path: Path) -> None:
    seq = "ATGCCGTA"
    lat = load(tmp_path, f"sequence = \"{seq}\"\ntypes = {{A = 0.8, T = 0.8, G = 1.2, "
                         "C = 1.2, U = 3.0}").lattice
    assert lat.sequence == seq and lat.cell_types == tuple(seq)
    assert lat.profile == tuple(TYPES[c] for c in seq)  # the unused type U is allowed
    assert dict(lat.types or {}) == {**TYPES, "U": 3.0}
    assert lat.profile_form is None
    d = lat.to_dict()
    assert "profile" not in d and d["sequence"] == seq
    assert d["resolved_profile"] == [TYPES[c] for c in seq]


def test_python_construction_and_replace() -> None:
    """The Python API takes the same forms; dataclasses.replace keeps the resolved profile."""
    import dataclasses

    spec = LatticeSpec(cells=6, profile={"gradient": [2.0, 1.0]})
    np.testing.assert_allclose(spec.profile, [2.0, 1.8, 1.6, 1.4, 1.2, 1.0], rtol=1e-14)
    wider = dataclasses.replace(spec, section=(2, 3))
    assert wider.profile == spec.profile and wider.profile_form == spec.profile_form
    seq = LatticeSpec(cells=5, sequence="GATTA", types=TYPES)
    again = dataclasses.replace(seq, spacing=0.5)
    assert again.profile == seq.profile and again.cell_types == ("G", "A", "T", "T", "A")
    with pytest.raises(SceneError, match="cells"):  # a new cell count needs a new sequence
        dataclasses.replace(seq, cells=6)


@pytest.mark.parametrize("lattice", [
    "profile = [1.0, 1.3, 0.7, 1.0, 2.0, 0.5, 1.1, 0.9]",
    "profile = {random = [0.7, 1.3], seed = 11}",
    "profile = {gradient = [1.5, 0.75]}",
    "sequence = \"AATTGGCC\"\ntypes = {A = 0.8, T = 0.8, G = 1.2, C = 1.2}",
])
def test_round_trip_through_metrics_scene(tmp_path: Path, lattice: str) -> None:
    scene = load(tmp_path, lattice)
    back = through_metrics(scene)
    assert back.lattice.profile == scene.lattice.profile
    assert back.lattice.cell_types == scene.lattice.cell_types
    assert back.lattice == scene.lattice and back == scene


def test_homogeneous_scene_writes_no_profile() -> None:
    d = load_scene("paper").to_dict()["lattice"]
    assert set(d) == {"cells", "section", "spacing", "stiffness"}


# ----------------------------------------------------------------------------- bad inputs
@pytest.mark.parametrize(("lattice", "needles"), [
    ("profile = [1, 1, 1, 1, 1, 1, 1, 1]\nsequence = \"AAAAAAAA\"",
     ["profile and sequence", "give one"]),
    ("profile = [1, 1, 1, 1, 1, 1, 1, 1]\ntypes = {A = 1.0}", ["[lattice] types", "sequence"]),
    ("sequence = \"ATGC\"\ntypes = {A = 1, T = 1, G = 1, C = 1}",
     ["[lattice] sequence", "8 letters", "got 4 letters"]),
    ("sequence = \"ATGCATGX\"\ntypes = {A = 1, T = 1, G = 1, C = 1}",
     ["[lattice] sequence", "'X'", "cell(s) 7", "[lattice] types"]),
    ("sequence = \"AAAAAAAA\"", ["[lattice] sequence needs types"]),
    ("types = {A = 1.0}", ["[lattice] types needs sequence"]),
    ("sequence = \"AAAAAAAA\"\ntypes = {A = 0.0}", ["[lattice] types.A", "> 0"]),
    ("sequence = \"AAAAAAAA\"\ntypes = {A = -1.0}", ["[lattice] types.A", "> 0"]),
    ("sequence = \"AAAAAAAA\"\ntypes = {AB = 1.0, A = 1.0}",
     ["[lattice] types keys", "single letters", "'AB'"]),
    ("sequence = 12345678\ntypes = {A = 1.0}", ["[lattice] sequence", "string of 8 letters"]),
    ("sequence = \"AAAAAAAA\"\ntypes = [1.0]", ["[lattice] types", "letter = factor"]),
    ("profile = [1, 1, 1, 1, 1, 1, 1, 0]", ["[lattice] profile", "> 0"]),
    ("profile = [1, 1, 1]", ["[lattice] profile", "8 factors"]),
    ("profile = {random = [0.7, 0.0], seed = 1}", ["[lattice] profile.random", "> 0"]),
    ("profile = {seed = 1}", ["[lattice] profile", "random", "gradient", "one of the two"]),
    ("profile = {random = [], seed = 1}", ["[lattice] profile.random", "non-empty"]),
    ("profile = {random = 0.7, seed = 1}", ["[lattice] profile.random", "list of factors"]),
    ("profile = {random = [0.7, 1.3], seed = 1.5}", ["[lattice] profile.seed", "integer >= 0"]),
    ("profile = {random = [0.7, 1.3], seed = -1}", ["[lattice] profile.seed", "integer >= 0"]),
    ("profile = {random = [0.7, 1.3], seed = true}", ["[lattice] profile.seed", "integer"]),
    ("profile = {gradient = [1.0]}", ["[lattice] profile.gradient", "2 factors", "[clamp, tip]"]),
    ("profile = {gradient = [1.0, 2.0, 3.0]}", ["[lattice] profile.gradient", "2 factors"]),
    ("profile = {gradient = [1.0, -2.0]}", ["[lattice] profile.gradient", "> 0"]),
    ("profile = {gradient = [1.0, 2.0], seed = 3}", ["[lattice] profile.seed", "drop seed"]),
    ("profile = {random = [1.0], gradient = [1.0, 2.0]}", ["one of the two"]),
    ("profile = {gradiant = [1.0, 2.0]}",
     ["'gradiant'", "[lattice.profile]", "random, seed, gradient"]),
    ("profile = \"random\"", ["[lattice] profile", "8 factors", "{random"]),
    ("resolved_profile = [1, 1, 1, 1, 1, 1, 1, 1]", ["[lattice] resolved_profile", "profile ="]),
    ("profile = {gradient = [1.0, 2.0]}\nresolved_profile = [1, 1, 1, 1, 1, 1, 1, 1]",
     ["[lattice] resolved_profile", "does not match", "cell 1"]),
    ("sequnce = \"AAAAAAAA\"", ["'sequnce'", "sequence, types"]),
])
def test_bad_profiles_name_the_key(tmp_path: Path, lattice: str, needles: list[str]) -> None:
    with pytest.raises(SceneError) as info:
        load(tmp_path, lattice)
    for needle in needles:
        assert needle in str(info.value), str(info.value)


def test_magnitude_limits_see_the_resolved_profile(tmp_path: Path) -> None:
    with pytest.raises(SceneError, match=r"stiffness x profile"):
        load(tmp_path, "profile = {gradient = [1.0, 1e101]}")
    with pytest.raises(SceneError, match=r"stiffness x profile"):
        load(tmp_path, "sequence = \"AAAAAAAB\"\ntypes = {A = 1.0, B = 1e-101}")


# ----------------------------------------------------------------------------- built-in scene
def test_builtin_sequence_scene() -> None:
    assert "sequence" in builtin_scenes() and "sequence" in BUILTIN_SCENES
    scene = load_scene("sequence")
    paper = load_scene("paper")
    lat = scene.lattice
    assert (lat.cells, lat.section) == (30, (2, 2))
    assert lat.sequence is not None and len(lat.sequence) == 30 and set(lat.sequence) == set("ATGC")
    assert dict(lat.types or {}) == TYPES
    assert lat.profile == tuple(TYPES[c] for c in lat.sequence)
    assert lat.cell_types == tuple(lat.sequence)
    assert [(ld.force, ld.moment) for ld in scene.calibration] == [
        ((0.0, 0.004, 0.0), (0.0, 0.0, 0.0)), ((0.0, 0.0, 0.0), (0.0, 0.0, 0.05)),
        ((-0.001, 0.002, 0.0), (0.0, 0.0, -0.02))]
    assert scene.validation[0] == paper.validation[0]  # the paper's case 2
    # one validation load beyond the calibrated range: a tip shear 40% past the calibration's
    assert scene.validation[1].force[1] == pytest.approx(1.4 * scene.calibration[0].force[1])
    assert scene.measurement.noise == 0.0
    # the paper's homogeneous candidates and the laws along s that this scene exists for
    assert scene.estimators == ("sinusoidal", "polynomial", "spline", "ridge",
                                "stiffness-field", "typed", "tensor")
    assert scene.planar and scene.plane == "xy"
    # the lattice is built with the profile: each spring scaled by its cell's factor
    built, uniform = lat.build(), LatticeSpec(cells=30).build()
    np.testing.assert_array_equal(built.stiffness,
                                  uniform.stiffness * np.asarray(lat.profile)[built.cell])


def test_builtin_sequence_validation_loads_stay_in_the_rod_model() -> None:
    """Both validation lattices converge and stretch less than the study's limit."""
    from rodlaw.lattice import solve_static
    from rodlaw.study.pipeline import MAX_CENTERLINE_STRETCH

    scene = load_scene("sequence")
    lattice = scene.lattice.build()
    for ld in scene.validation:
        eq = solve_static(lattice, ld.tip_load(), raise_on_failure=False)
        assert eq.converged
        s, c = eq.centerline()
        arc = np.sum(np.linalg.norm(np.diff(np.asarray(c), axis=0), axis=1))
        assert abs(arc / np.asarray(s)[-1] - 1.0) < MAX_CENTERLINE_STRETCH


# ----------------------------------------------------------------------------- the study
def test_small_study_writes_reference_profile(tmp_path: Path,
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("RODLAW_CHARTS_IN_PROCESS", "1")
    scene = load(tmp_path, "sequence = \"GATTACAG\"\ntypes = {A = 0.8, T = 0.8, G = 1.2, "
                           "C = 1.2}")
    result = run_study(scene, out=tmp_path / "out", render=False)
    m = json.loads((tmp_path / "out" / "metrics.json").read_text(encoding="utf-8"))
    assert m["reference"]["profile"] == [TYPES[c] for c in "GATTACAG"]
    assert m["reference"]["cell_types"] == list("GATTACAG")
    assert result.metrics["reference"]["profile"] == m["reference"]["profile"]
    again = Scene.from_dict(m["scene"])  # the scene as run, read back from metrics.json
    assert again.lattice.profile == scene.lattice.profile and again == scene
    # a homogeneous scene's reference has neither key
    from rodlaw.study.pipeline import calibrate

    plain = calibrate(load(tmp_path, "")).reference
    assert "profile" not in plain and "cell_types" not in plain
    assert calibrate(load(tmp_path, "profile = {gradient = [2.0, 1.0]}")).reference[
        "profile"] == list(load(tmp_path, "profile = {gradient = [2.0, 1.0]}").lattice.profile)
