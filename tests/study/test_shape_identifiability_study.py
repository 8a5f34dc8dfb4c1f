"""The study states what the calibration centerlines identify of EI(s) (identifiability.shapes).

A small scene (10 cells whose stiffness factors alternate in runs, two calibration loads: a tip
shear and a force with a counter-moment, so that the moment is small near the free end and
through the inflection) is written as TOML in a temporary folder and run without files
(:func:`compute_study`): the estimator of a law along s gets ``identifiability.shapes``, its
stiffness profile's band is the wider of its own (sample) band and the band from the shapes,
the report names the load that would identify more, and a homogeneous estimator gets no new
key.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from rodlaw.core import json_ready
from rodlaw.study import load_scene
from rodlaw.study.pipeline import compute_study
from rodlaw.study.report_md import render_report

SCENE = """
name = "shape-ident-small"

[lattice]
cells = 10
section = [2, 2]
profile = [1.3, 1.3, 0.7, 0.7, 1.3, 0.7, 1.3, 1.3, 0.7, 0.7]

[[calibration]]             # tip shear: the moment vanishes at the free end
force = [0.0, 0.012, 0.0]

[[calibration]]             # force and a counter-moment: the moment changes sign along s
force = [-0.003, 0.006, 0.0]
moment = [0.0, 0.0, -0.03]

[[validation]]
force = [-0.003, 0.009, 0.0]
moment = [0.0, 0.0, 0.01]

[estimators]
use = ["polynomial", "stiffness-field"]
output_error = "none"
"""


@pytest.fixture(scope="module")
def study(tmp_path_factory: pytest.TempPathFactory) -> Any:
    path = Path(tmp_path_factory.mktemp("scene")) / "small.toml"
    path.write_text(SCENE)
    return compute_study(load_scene(str(path)))


def test_the_field_estimator_reports_what_the_shapes_identify(study: Any) -> None:
    e = study.metrics["estimators"]["stiffness-field"]
    sh = e["identifiability"]["shapes"]
    assert sh["run"] and sh["n_cells"] == 10 and sh["n_loads"] == 2
    # sigma is the model-error floor: the fitted rod's RMS residual (the scene has no noise)
    assert sh["noise"] == 0.0 and sh["sigma"] == sh["model_error"] > 0
    assert 0 < sh["n_identified"] < sh["n_parameters"] == 10
    assert sh["condition_number"] > 10
    # the sample-space design calls every cell identified; the shapes do not
    assert sh["not_identified"], "the free-end cells are not identified by these two loads"
    assert e["identifiability"]["not_identified"] == []


def test_the_band_is_the_wider_of_the_sample_and_the_shape_band(study: Any) -> None:
    prof = study.metrics["estimators"]["stiffness-field"]["stiffness_profile"]
    sh = study.metrics["estimators"]["stiffness-field"]["identifiability"]["shapes"]
    band, sample, shape = (np.asarray(prof[k]) for k in ("band", "sample_band", "shape_band"))
    ei = np.asarray(prof["EI"])
    np.testing.assert_allclose(shape, np.asarray(sh["band"]), rtol=1e-12)
    assert np.all(band[:, 0] <= np.minimum(sample[:, 0], shape[:, 0]) * (1 + 1e-12))
    assert np.all(band[:, 1] >= np.maximum(sample[:, 1], shape[:, 1]) * (1 - 1e-12))
    assert np.all((band[:, 0] <= ei) & (ei <= band[:, 1]))
    bad = np.asarray(sh["not_identified"])
    # for the cells the shapes do not identify the band is wider than the sample band
    # (at least the identify factor, against a few percent)
    assert np.all(np.log(band[bad, 1] / band[bad, 0])
                  > np.log(sample[bad, 1] / sample[bad, 0]) + np.log(sh["identify_factor"]))
    assert all(prof["band_source"][j] == "shape" for j in bad)
    assert "union of the sample band" in prof["band_kind"]
    assert not any(prof["identified"][j] for j in bad)


def test_the_report_names_the_load_that_would_identify_more(study: Any) -> None:
    sh = study.metrics["estimators"]["stiffness-field"]["identifiability"]["shapes"]
    best = sh["best_candidate"]
    assert best in {c["name"] for c in sh["candidates"]}
    cand = next(c for c in sh["candidates"] if c["name"] == best)
    # adding rows to the Jacobian never loses information, and this load adds some
    assert cand["n_identified"] >= sh["n_identified"]
    assert cand["mean_log_half_width"] < float(np.mean(sh["log_half_width"]))
    report = render_report(json_ready(study.metrics), rendered=False)
    assert "Identifiability from the shapes" in report
    assert f"Adding a {best}" in sh["advice"] and sh["advice"] in report


def test_a_homogeneous_estimator_gets_no_new_key(study: Any) -> None:
    e = study.metrics["estimators"]["polynomial"]
    assert "identifiability" not in e
    assert set(e["stiffness_profile"]) == {"s", "EI", "band", "band_kind",
                                           "error_vs_reference"}
