"""run_study on 3-D scenes and with measured section frames.

* A 3-D scene with frames and a twisting calibration load: both bending laws and the torsion
  law are estimated, the 3-D rod model predicts the validation load, and the GJ estimated from
  the twist samples agrees with the lattice's own torsional stiffness (tip twist under a pure
  torque, measured independently here).
* A 3-D validation load on a square section calibrated in one plane only: the law of the
  other axis is taken from symmetry and the torsion law is assumed, and the metrics say so.
* A planar scene measured with frames gives the same law as without them once the clamp's
  boundary layer is left out of the fits (``clamp_cells``): the frame-based curvature is a
  second, independent route to the same numbers, but it feels the clamp more.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from rodlaw.study import SceneError, StudyResult, load_scene, run_study

TWIST_SCENE = """\
name = "twist"
[lattice]
cells = 16
[[calibration]]
force = [0.0, 0.003, 0.0]
[[calibration]]
force = [0.0, 0.0, 0.003]
[[calibration]]
force = [0.0, 0.0, 0.0]
moment = [0.01, 0.0, 0.0]
[[validation]]
force = [-0.001, 0.002, 0.002]
moment = [0.004, 0.0, 0.005]
[measurement]
frames = true
[estimators]
use = ["polynomial", "spline"]
"""


def write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / f"{name}.toml"
    path.write_text(text, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def twist(tmp_path_factory: pytest.TempPathFactory) -> StudyResult:
    tmp = tmp_path_factory.mktemp("spatial")
    return run_study(load_scene(write(tmp, "twist", TWIST_SCENE)), out=tmp / "out", render=False)


def lattice_torsional_stiffness(cells: int, torque: float) -> float:
    """GJ = T L / phi from the tip twist of the bare lattice under a pure torque."""
    from rodlaw.lattice import Lattice, TipLoad, rotation_vector, solve_static

    lat = Lattice.cantilever(cells=cells, section=(2, 2))
    eq = solve_static(lat, TipLoad(force=(0.0, 0.0, 0.0), moment=(torque, 0.0, 0.0)))
    assert eq.converged
    rot = eq.section_frames().rotations
    # the interior twist rate (away from the clamp and tip boundary layers), per cell
    m = cells // 4
    phi = rotation_vector(rot[cells - m] @ rot[m].T)
    assert abs(phi[1]) < 1e-9 and abs(phi[2]) < 1e-9  # a pure twist about the axis
    return torque * (cells - 2 * m) / phi[0]


def test_3d_scene_uses_the_3d_model_and_fits_both_axes(twist: StudyResult) -> None:
    m = twist.metrics
    assert m["model"] == "3d" and m["plane"] is None and twist.converged
    ei = m["reference"]["EI_interior"]
    for name in ("polynomial", "spline"):
        e = m["estimators"][name]
        assert set(e["axes"]) == {"bend1", "bend2"} == set(e["fitted_axes"])
        k1, k2 = (e["axes"][a]["stiffness_at_zero"] for a in ("bend1", "bend2"))
        # the 2x2 section is square: the two bending laws are the same law
        assert k1 == pytest.approx(k2, rel=2e-3)
        # 16 cells: the clamp boundary layer stiffens the samples by ~1.5%
        assert k1 == pytest.approx(ei, rel=0.03)
        (row,) = e["validation"]
        assert row["converged"] and row["model"] == "3d"
        assert row["centerline_rms_error"] <= 2e-3  # 0.2% of L
        assert row["centerline_max_error"] <= 5e-3
    assert set(m["ground_truth"]["axes"]) == {"bend1", "bend2"}
    assert m["ground_truth"]["curvature_rms_error_interior"] < 1e-4
    oe = m["output_error"]  # said, not silently left out
    assert oe["run"] is False and "planar scenes only" in oe["note"]


def test_torsion_law_from_twist_samples_matches_the_lattice(twist: StudyResult) -> None:
    tors = twist.metrics["torsion"]
    assert tors["source"] == "twist samples" and tors["note"] is None
    gj_ref = lattice_torsional_stiffness(16, 0.01)
    assert tors["GJ"] == pytest.approx(gj_ref, rel=5e-3)


def test_3d_validation_from_one_plane_on_a_square_section(tmp_path: Path) -> None:
    text = TWIST_SCENE.split("[[calibration]]")[0] + """\
[[calibration]]
force = [0.0, 0.003, 0.0]
[[validation]]
force = [0.0, 0.002, 0.002]
[estimators]
use = ["polynomial"]
"""
    scene = load_scene(write(tmp_path, "one-plane", text))
    assert not scene.planar and not scene.measurement.frames
    res = run_study(scene, out=tmp_path / "out", render=False)
    m = res.metrics
    assert m["model"] == "3d"
    e = m["estimators"]["polynomial"]
    assert e["fitted_axes"] == ["bend2"] and "same law (square section)" in e["axes_note"]
    assert m["torsion"]["source"] == "assumed" and "GJ = the bending stiffness" in \
        m["torsion"]["note"]
    (row,) = e["validation"]
    # a force in the diagonal plane of a square section bends the rod without twisting it:
    # the assumed GJ does not matter and the prediction is as good as in-plane
    assert row["converged"] and row["centerline_rms_error"] <= 2e-3
    report = (res.out / "report.md").read_text(encoding="utf-8")
    assert "torsion" in report.lower()


def test_3d_validation_needs_both_axes_on_a_rectangular_section(tmp_path: Path) -> None:
    text = """\
[lattice]
cells = 8
section = [2, 3]
[[calibration]]
force = [0.0, 0.003, 0.0]
[[validation]]
force = [0.0, 0.002, 0.002]
[estimators]
use = ["polynomial"]
"""
    with pytest.raises(SceneError, match=r"not square.*add such a load or measure frames"):
        run_study(load_scene(write(tmp_path, "rect", text)), out=tmp_path / "out",
                  render=False)
    assert not (tmp_path / "out").exists()  # nothing written


def test_planar_scene_with_frames(tmp_path: Path) -> None:
    """Frames change only the clamp's boundary layer: leave it out and both routes agree."""
    base = """\
[lattice]
cells = 20
[[calibration]]
force = [0.0, 0.004, 0.0]
[[validation]]
force = [-0.001, 0.003, 0.0]
moment = [0.0, 0.0, 0.01]
[measurement]
frames = {frames}
[estimators]
use = ["polynomial", "ridge"]
clamp_cells = {clamp}
"""
    runs = {}
    for frames, clamp in (("false", 0), ("false", 2), ("true", 0), ("true", 2)):
        scene = load_scene(write(tmp_path, f"{frames}-{clamp}",
                                 base.format(frames=frames, clamp=clamp)))
        assert scene.planar and scene.clamp_cells == clamp
        runs[frames, clamp] = run_study(scene, out=tmp_path / f"{frames}-{clamp}",
                                        render=False).metrics
    for m in runs.values():
        assert m["model"] == "planar" and m["plane"] == "xy"
    ei = runs["false", 0]["reference"]["EI_interior"]
    n0 = runs["false", 0]["estimators"]["polynomial"]["n_samples"]
    assert runs["false", 2]["estimators"]["polynomial"]["n_samples"] == n0 - 2
    assert runs["true", 0]["scene"]["measurement"]["frames"] is True
    for name in ("polynomial", "ridge"):
        k = {key: m["estimators"][name]["stiffness_at_zero"] for key, m in runs.items()}
        # without the clamp layer, the centerline and the frames give the same law
        assert k["true", 2] == pytest.approx(k["false", 2], rel=3e-3)
        assert k["true", 2] == pytest.approx(ei, rel=5e-3)
        assert k["false", 2] == pytest.approx(ei, rel=5e-3)


def test_clamp_cells_range(tmp_path: Path) -> None:
    text = "[lattice]\ncells = 8\n[[calibration]]\nforce = [0.0, 0.01, 0.0]\n" \
           "[[validation]]\nforce = [0.0, 0.01, 0.0]\n[estimators]\nclamp_cells = {c}\n"
    with pytest.raises(SceneError, match=r"clamp_cells must be in \[0, 3\]"):
        load_scene(write(tmp_path, "c4", text.format(c=4)))
    with pytest.raises(SceneError, match=r"clamp_cells must be an integer >= 0"):
        load_scene(write(tmp_path, "cm", text.format(c=-1)))
    assert load_scene(write(tmp_path, "c3", text.format(c=3))).clamp_cells == 3


def test_tip_cells_range_and_window(tmp_path: Path) -> None:
    text = "[lattice]\ncells = 8\nspacing = 0.5\n[[calibration]]\nforce = [0.0, 0.01, 0.0]\n" \
           "[[validation]]\nforce = [0.0, 0.01, 0.0]\n[estimators]\nclamp_cells = {c}\n" \
           "tip_cells = {t}\n"
    with pytest.raises(SceneError, match=r"tip_cells must be in \[0, 1\] \(with clamp_cells = 2"):
        load_scene(write(tmp_path, "t2", text.format(c=2, t=2)))
    with pytest.raises(SceneError, match=r"tip_cells must be an integer >= 0"):
        load_scene(write(tmp_path, "tm", text.format(c=0, t=-1)))
    scene = load_scene(write(tmp_path, "t1", text.format(c=2, t=1)))
    assert scene.tip_cells == 1 and scene.fit_window() == (1.0, 3.5)  # in length units
    assert scene.to_dict()["estimators"]["tip_cells"] == 1
