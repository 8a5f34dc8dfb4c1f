"""The study with estimators of laws that vary along s (stiffness-field, typed, tensor): their
geometry from the scene, the stiffness profile and identifiability in metrics.json, the EI(s)
chart and the report, and homogeneous scenes unchanged (no stiffness_profile key).

The study is computed once (:func:`compute_study`, no files); the chart is drawn from its job
in this process (:func:`rodlaw.study.chart_helper.draw`, what the chart helper runs), and the
report rendered from the metrics: the whole ``run_study`` would add the helper process's
matplotlib import and the other charts (seconds).
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from rodlaw.core import json_ready
from rodlaw.study import Scene, SceneError
from rodlaw.study.chart_helper import draw, profile_job
from rodlaw.study.pipeline import compute_study
from rodlaw.study.report_md import render_report

SEQUENCE = "AAAGGGAAGG"  # 10 cells: runs of each type, so few interfaces between types
TYPES = {"A": 0.8, "G": 1.2}
FIELD = ("stiffness-field", "typed", "tensor")
#: The typed estimator's ratio of the G cells' EI to the A cells' against 1.2 / 0.8. It is not
#: exact: a lattice cell's factor scales its springs, but the springs of a face between two
#: cells and the clamp's boundary layer make a cell's bending stiffness differ from
#: factor x EI_interior by a few percent (measured here: 1.5%; the 30-cell sequence scene:
#: 4%). Without the cell types the typed law would be homogeneous (ratio 1).
RATIO_RTOL = 0.05


def scene_dict(lattice: dict[str, Any], use: list[str]) -> dict[str, Any]:
    """A 10-cell planar scene with three calibration loads (a tip shear, a pure moment, a force
    with a counter-moment: the moment changes sign along s) and one validation load."""
    return {
        "name": "fields-small",
        "lattice": {"cells": 10, **lattice},
        "calibration": [{"force": [0.0, 0.012, 0.0]},
                        {"force": [0.0, 0.0, 0.0], "moment": [0.0, 0.0, 0.05]},
                        {"force": [-0.003, 0.006, 0.0], "moment": [0.0, 0.0, -0.03]}],
        "validation": [{"force": [-0.003, 0.009, 0.0], "moment": [0.0, 0.0, 0.01]}],
        "estimators": {"use": use, "output_error": "none"},
    }


@pytest.fixture(scope="module")
def sequence_study() -> Any:
    scene = Scene.from_dict(scene_dict({"sequence": SEQUENCE, "types": TYPES},
                                       ["polynomial", *FIELD]))
    return compute_study(scene)


def test_every_estimator_has_a_profile_and_field_ones_identifiability(sequence_study: Any
                                                                       ) -> None:
    m = sequence_study.metrics
    s_mid = np.arange(10) + 0.5  # unit cells
    for name, e in m["estimators"].items():
        prof = e["stiffness_profile"]
        np.testing.assert_allclose(prof["s"], s_mid, rtol=0, atol=1e-12)
        ei, band = np.asarray(prof["EI"]), np.asarray(prof["band"])
        assert ei.shape == (10,) and band.shape == (10, 2)
        assert np.all(ei > 0) and np.all(band[:, 0] <= ei) and np.all(ei <= band[:, 1])
        if name in FIELD:
            assert isinstance(e["identifiability"], dict)
            assert isinstance(e["identifiability"]["advice"], str)
        else:  # a homogeneous law: its stiffness at zero at every cell, no band along s
            np.testing.assert_array_equal(ei, e["stiffness_at_zero"])
            np.testing.assert_array_equal(band, np.column_stack([ei, ei]))
            assert "identifiability" not in e
    # the field estimators were fitted on the lattice's cells
    assert all(len(m["estimators"][n]["stiffness_profile"]["EI"]) == 10 for n in FIELD)
    assert m["reference"]["EI_interior_homogeneous"] > 0


def test_typed_recovers_the_type_ratio(sequence_study: Any) -> None:
    m = sequence_study.metrics
    ei = np.asarray(m["estimators"]["typed"]["stiffness_profile"]["EI"])
    labels = np.array(list(SEQUENCE))
    for letter in TYPES:  # one stiffness per type: the typed estimator saw the sequence
        np.testing.assert_allclose(ei[labels == letter], ei[labels == letter][0], rtol=1e-12)
    ratio = ei[labels == "G"][0] / ei[labels == "A"][0]
    assert ratio == pytest.approx(TYPES["G"] / TYPES["A"], rel=RATIO_RTOL)
    # and the typed law is validated by the forward rod like the others
    row = m["estimators"]["typed"]["validation"][0]
    assert row["converged"] and row["centerline_rms_error"] is not None


def test_the_stiffness_profile_chart_is_written_and_listed(sequence_study: Any,
                                                           tmp_path: Path) -> None:
    job = profile_job(sequence_study, tmp_path)
    assert job is not None
    kind, kwargs = job
    assert kind == "profile" and set(kwargs["profiles"]) == {"polynomial", *FIELD}
    # the reference: the homogeneous lattice's EI_interior times each cell's factor
    ref = sequence_study.metrics["reference"]
    np.testing.assert_allclose(kwargs["reference"]["EI"],
                               ref["EI_interior_homogeneous"] * np.asarray(ref["profile"]),
                               rtol=1e-14)
    assert draw([job]) == [str(tmp_path.resolve() / "stiffness-profile.png")]
    assert (tmp_path / "stiffness-profile.png").stat().st_size > 1000
    report = render_report(json_ready(sequence_study.metrics), rendered=False)
    assert "![stiffness profile](stiffness-profile.png)" in report
    assert "`stiffness-profile.png`" in report  # in the list of files
    for name in FIELD:
        assert sequence_study.metrics["estimators"][name]["identifiability"]["advice"] in report


def test_homogeneous_scene_has_no_stiffness_profile() -> None:
    scene = Scene.from_dict(scene_dict({}, ["polynomial"]))
    study = compute_study(scene)
    m = study.metrics
    assert all("stiffness_profile" not in e for e in m["estimators"].values())
    assert "profile" not in m["reference"] and "EI_interior_homogeneous" not in m["reference"]
    assert profile_job(study, Path(".")) is None  # no EI(s) chart


def test_typed_without_a_sequence_is_a_scene_error() -> None:
    with pytest.raises(SceneError, match=r"typed.*\[lattice\] sequence"):
        Scene.from_dict(scene_dict({}, ["polynomial", "typed"]))
    with pytest.raises(SceneError, match=r"\[lattice\] sequence"):  # a profile is not enough
        Scene.from_dict(scene_dict({"profile": [1.0] * 10}, ["typed"]))


def test_the_output_error_field_keeps_one_stiffness_per_letter() -> None:
    """With a sequence, the per-cell output-error fit also scores one EI per letter; on the
    built-in ``sequence`` scene (30 cells, 4 letters) the typed field is kept (fewer
    parameters, the same held-out shape error), its EI per cell within the issue's 3% of
    EI_interior x profile over the interior cells (measured 1.5%; the free per-cell field:
    18%), and the report says which field was kept."""
    from rodlaw.study import load_scene

    scene = load_scene("sequence")
    with warnings.catch_warnings():  # its sinusoidal and ridge laws warn (not monotone)
        warnings.simplefilter("ignore")
        study = compute_study(scene)
    oef = study.metrics["output_error_field"]
    assert oef["run"] and oef["model"] in ("typed", "typed+clamp")
    assert oef["effective_parameters"] <= 4 + 1 + 1e-9
    ei = np.asarray(oef["stiffness_profile"]["EI"])
    labels = np.array(list(scene.lattice.cell_types))
    for letter in set(labels):  # tied per letter (the clamp cell may have its own)
        tied = ei[1:][labels[1:] == letter]
        np.testing.assert_allclose(tied, tied[0], rtol=1e-12)
    err = oef["stiffness_profile"]["error_vs_reference"]
    assert err["rms_relative_interior"] <= 0.03
    assert study.metrics["selected"]["estimator"] == "output-error-field"
    assert "one EI per letter" in render_report(json_ready(study.metrics), rendered=False)
