"""``[measurement] stations``: parsing, defaults, errors, and studies measured at fewer stations
(the inverse sees only those; the validation compares every lattice station)."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from rodlaw.core import json_ready
from rodlaw.study import MeasurementSpec, Scene, SceneError, load_scene, run_study
from rodlaw.study.pipeline import compute_study
from rodlaw.study.report_md import render_report
from rodlaw.study.scene import MIN_STATIONS, station_counts

SCENE = """\
name = "stations"
[lattice]
cells = {cells}
[[calibration]]
force = [0.0, 0.02, 0.0]
[[validation]]
force = [-0.005, 0.01, 0.0]
moment = [0.0, 0.0, 0.02]
[measurement]
noise = {noise}
{stations}
[estimators]
use = ["polynomial"]
clamp_cells = {clamp}
"""


def write(tmp_path: Path, *, cells: int = 8, stations: str = "", noise: float = 0.0,
          clamp: int = 0) -> Path:
    path = tmp_path / "stations.toml"
    path.write_text(SCENE.format(cells=cells, stations=stations, noise=noise, clamp=clamp),
                    encoding="utf-8")
    return path


def test_station_counts() -> None:
    assert station_counts(30) == [31, 16, 11, 7, 6]
    assert station_counts(8) == [9, 5]
    assert station_counts(7) == [8]  # a prime number of cells: all stations only
    assert all(n >= MIN_STATIONS for c in range(5, 40) for n in station_counts(c))
    assert all(station_counts(c)[0] == c + 1 for c in range(5, 40))


def test_default_is_every_station(tmp_path: Path) -> None:
    scene = load_scene(write(tmp_path))
    assert scene.measurement.stations is None
    assert np.array_equal(scene.station_index(), np.arange(9))
    assert "stations" not in scene.to_dict()["measurement"]  # scene files stay as they were
    paper = load_scene("paper")
    assert np.array_equal(paper.station_index(), np.arange(31))


def test_parse_and_round_trip(tmp_path: Path) -> None:
    scene = load_scene(write(tmp_path, cells=30, stations="stations = 11"))
    assert scene.measurement == MeasurementSpec(stations=11)
    assert np.array_equal(scene.station_index(), np.arange(0, 31, 3))
    d = scene.to_dict()
    assert d["measurement"]["stations"] == 11
    assert Scene.from_dict(d) == scene
    all_of_them = load_scene(write(tmp_path, cells=30, stations="stations = 31"))
    assert np.array_equal(all_of_them.station_index(), np.arange(31))


@pytest.mark.parametrize(
    ("cells", "line", "clamp", "needles"),
    [
        (30, "stations = 8", 0, ["[measurement] stations must be one of 6, 7, 11, 16, 31",
                                  "30 cells", "got 8"]),
        (30, "stations = 4", 0, ["[measurement] stations", "integer >= 5", "got 4"]),
        (30, "stations = 11.0", 0, ["[measurement] stations", "integer >= 5"]),
        (30, "stations = true", 0, ["[measurement] stations", "integer >= 5"]),
        (30, "stations = 6", 7, ["stations = 6 leaves 4 measured station(s)",
                                 "clamp_cells = 7", "at least 5"]),
        (7, "stations = 5", 0, ["must be one of 8 for a lattice of 7 cells"]),
        (8, "station = 5", 0, ["unknown key 'station' in [measurement]", "stations"]),
    ],
)
def test_errors_name_the_key_and_the_range(tmp_path: Path, cells: int, line: str, clamp: int,
                                           needles: list[str]) -> None:
    with pytest.raises(SceneError) as info:
        load_scene(write(tmp_path, cells=cells, stations=line, clamp=clamp))
    for needle in needles:
        assert needle in str(info.value), (needle, str(info.value))


def test_errors_from_python() -> None:
    paper = load_scene("paper")
    with pytest.raises(SceneError, match="stations must be one of 6, 7, 11, 16, 31"):
        replace(paper, measurement=MeasurementSpec(stations=9))
    with pytest.raises(SceneError, match=r"\[measurement\] stations"):
        MeasurementSpec(stations=2)


def test_fewer_stations_feed_the_inverse_only(tmp_path: Path) -> None:
    """11 of 31 stations with noise: 11 samples, exact clamp, validation at every station."""
    paper = load_scene("paper")
    scene = replace(paper, estimators=("polynomial",),
                    measurement=MeasurementSpec(noise=1e-3, seed=3, stations=11))
    study = compute_study(scene)
    measured = study.calibration.measured[0]
    s_all, c_all = study.calibration.equilibria[0].centerline()
    assert np.array_equal(measured.s, s_all[::3]) and measured.points.shape == (11, 3)
    assert np.array_equal(measured.points[0], c_all[0])  # the clamp stays exact
    assert 0 < np.max(np.abs(measured.points[1:] - c_all[3::3])) < 1e-2  # noisy elsewhere
    m = study.metrics
    assert m["estimators"]["polynomial"]["n_samples"] == 11
    assert m["calibration"][0]["inverse"]["stations"] == 11
    assert m["scene"]["measurement"]["stations"] == 11
    assert study.validation.predictions["polynomial"][0].positions.shape == (31, 3)  # every station
    assert m["estimators"]["polynomial"]["validation"][0]["centerline_rms_error"] < 2e-3
    # with clamp_cells the samples of the first cells are left out: s = 3, 6, ..., 30
    trimmed = compute_study(replace(scene, clamp_cells=2))
    assert trimmed.metrics["estimators"]["polynomial"]["n_samples"] == 10
    # with tip_cells too, those of the last cells: s = 3, 6, ..., 27
    both = compute_study(replace(scene, clamp_cells=2, tip_cells=2))
    assert both.metrics["estimators"]["polynomial"]["n_samples"] == 9
    report = render_report(json_ready(both.metrics), rendered=False)
    assert "samples within 2 cell(s) of the clamp and 2 of the tip left out" in report


def test_study_with_fewer_stations_runs(tmp_path: Path) -> None:
    """run_study end to end on an 8-cell scene measured at 5 of its 9 stations."""
    result = run_study(write(tmp_path, stations="stations = 5", noise=1e-4), out=tmp_path / "out",
                       render=False)
    metrics = json.loads((result.out / "metrics.json").read_text())
    assert result.converged
    assert metrics["scene"]["measurement"]["stations"] == 5
    assert metrics["estimators"]["polynomial"]["n_samples"] == 5
    assert metrics["calibration"][0]["inverse"]["stations"] == 5
    assert metrics["estimators"]["polynomial"]["validation"][0]["centerline_rms_error"] < 1e-2
    assert "centerline at 5 stations" in (result.out / "report.md").read_text()
    full = compute_study(load_scene(write(tmp_path, noise=1e-4)))
    assert full.metrics["estimators"]["polynomial"]["n_samples"] == 9
