"""reference.section_law_per_cut: the lattice's own section law at every cut, from the
calibration lattices' section-frame curvature and section-resultant moment, on a small lattice
that varies along s (it follows the profile), on a homogeneous one (only this key is added), and
in 3-D (one law per bending axis); the EI(s) chart and the heat map of psi(kappa, s) that the
study draws from it.

The studies are computed once (:func:`compute_study`, no files) and the charts drawn from their
jobs in this process (what the chart helper runs).
"""

from __future__ import annotations

import types
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from rodlaw.core import json_ready
from rodlaw.study import Scene
from rodlaw.study.chart_helper import draw, heatmap_job, profile_job
from rodlaw.study.pipeline import calibrate, compute_study, ground_truth
from rodlaw.study.report_md import render_report

CELLS = 10
PROFILE = [1.0, 1.0, 1.3, 1.3, 1.3, 0.7, 0.7, 0.7, 1.0, 1.0]  # the contrast, 0.7 / 1.3
MARGIN = 2  # interior cuts: max(2, cells // 5) left out at each end, as for EI_interior
PURE_MOMENT = 0.05
#: EI_cut of an interior cell whose two neighbours have its factor, against EI_interior of the
#: homogeneous lattice x the factor. Measured: 0.2% and 0.7% (cells 3 and 6); on the
#: homogeneous lattice <= 0.2% over the interior cuts. The cut's law differs from the
#: homogenized one because the calibration loads are finite and include shear (EI_interior is
#: measured under a pure moment of 1e-4 rad): a genuine property of the lattice, not round-off.
SAME_NEIGHBOURS_RTOL = 0.015
#: Any interior cell, next to a change of factor included. Measured: up to 3.3% (the 0.7 cell
#: after a 1.3 one; 4.4% at a 0.6 / 1.5 contrast): a cell's bending stiffness is coupled to its
#: neighbours through the shared layer of nodes, so at an interface the per-cut law is pulled
#: toward the neighbour's (the 30-cell sequence scene: 2.4% RMS, 3.8% max over the interior).
INTERIOR_RTOL = 0.05
#: The homogeneous lattice's interior cuts against its EI_interior (measured: 0.2%).
HOMOGENEOUS_RTOL = 0.005
#: The reference keys of a homogeneous planar scene before the per-cut law (unchanged).
HOMOGENEOUS_KEYS = {"EI_interior", "EI_tip_deflection", "EI_tip_rotation", "moment",
                    "interior_spread", "axis"}


def scene_dict(lattice: dict[str, Any], use: list[str]) -> dict[str, Any]:
    """A 10-cell planar scene with three calibration loads (a tip shear, a pure moment, a force
    with a counter-moment) and one validation load."""
    return {
        "name": "per-cut",
        "lattice": {"cells": CELLS, **lattice},
        "calibration": [{"force": [0.0, 0.012, 0.0]},
                        {"force": [0.0, 0.0, 0.0], "moment": [0.0, 0.0, PURE_MOMENT]},
                        {"force": [-0.003, 0.006, 0.0], "moment": [0.0, 0.0, -0.03]}],
        "validation": [{"force": [-0.003, 0.009, 0.0], "moment": [0.0, 0.0, 0.01]}],
        "estimators": {"use": use, "output_error": "none"},
    }


@pytest.fixture(scope="module")
def profiled() -> Any:
    return compute_study(Scene.from_dict(scene_dict({"profile": PROFILE}, ["tensor"])))


@pytest.fixture(scope="module")
def homogeneous() -> Any:
    return compute_study(Scene.from_dict(scene_dict({}, ["polynomial"])))


def per_cut(study: Any) -> dict[str, Any]:
    return study.metrics["reference"]["section_law_per_cut"]


def test_keys_shapes_and_the_closed_form_of_the_pure_moment(profiled: Any) -> None:
    cut = per_cut(profiled)
    n_loads = len(profiled.scene.calibration)
    assert {"s", "EI", "spread", "relative_residual", "informative_loads", "kappa", "moment",
            "axis", "note"} <= set(cut)
    assert cut["axis"] == "bend2" and "axes" not in cut  # planar: one bending axis
    assert "not the target" in cut["note"]
    np.testing.assert_allclose(cut["s"], np.arange(CELLS) + 0.5, rtol=0, atol=1e-12)
    assert np.shape(cut["EI"]) == (CELLS,) and np.shape(cut["spread"]) == (CELLS, 2)
    assert np.shape(cut["kappa"]) == np.shape(cut["moment"]) == (n_loads, CELLS)
    # equilibrium: under a pure tip moment the section moment is that moment at every cut
    np.testing.assert_allclose(cut["moment"][1], PURE_MOMENT, rtol=1e-6)
    # the least-squares slope is the kappa^2-weighted mean of the secants q / kappa: inside
    # their range where every load informs the cut
    ei, spread = np.asarray(cut["EI"]), np.asarray(cut["spread"])
    full = np.asarray(cut["informative_loads"]) == n_loads
    assert np.sum(full) >= CELLS // 2
    assert np.all(spread[full, 0] <= ei[full] * (1 + 1e-12))
    assert np.all(ei[full] <= spread[full, 1] * (1 + 1e-12))
    k, q = np.asarray(cut["kappa"]), np.asarray(cut["moment"])
    np.testing.assert_allclose(ei, np.sum(k * q, axis=0) / np.sum(k * k, axis=0), rtol=1e-12)
    json_ready(profiled.metrics)  # strict JSON


def test_interior_cuts_follow_the_profile(profiled: Any) -> None:
    ref = profiled.metrics["reference"]
    factors = np.asarray(PROFILE)
    rel = np.asarray(per_cut(profiled)["EI"]) / (ref["EI_interior_homogeneous"] * factors) - 1
    inner = np.arange(MARGIN, CELLS - MARGIN)
    same = [i for i in inner if factors[i - 1] == factors[i] == factors[i + 1]]
    assert same == [3, 6]
    assert np.max(np.abs(rel[same])) < SAME_NEIGHBOURS_RTOL
    assert np.max(np.abs(rel[inner])) < INTERIOR_RTOL
    # the profile, not a constant: a homogeneous EI would be 30% off in the 0.7 and 1.3 cells
    ei = np.asarray(per_cut(profiled)["EI"])[inner]
    assert ei.max() / ei.min() > 1.6
    # the clamp's boundary layer: the first cut is stiffer than its factor says (measured 8%)
    assert rel[0] > 0.05


def test_the_stiffness_profile_chart_draws_the_per_cut_law(profiled: Any, tmp_path: Path
                                                           ) -> None:
    job = profile_job(profiled, tmp_path)
    assert job is not None
    cut = per_cut(profiled)
    np.testing.assert_array_equal(job[1]["section_law"]["s"], cut["s"])
    np.testing.assert_array_equal(job[1]["section_law"]["EI"], cut["EI"])
    np.testing.assert_array_equal(job[1]["section_law"]["band"], cut["spread"])
    assert draw([job]) == [str(tmp_path.resolve() / "stiffness-profile.png")]
    report = render_report(json_ready(profiled.metrics), rendered=False)
    assert "section law per cut" in report


def test_the_tensor_law_is_drawn_as_a_heat_map(profiled: Any, tmp_path: Path) -> None:
    job = heatmap_job(profiled.calibration, profiled.fits.estimators, tmp_path)
    assert job is not None
    kind, kwargs = job
    assert kind == "heatmap"
    est = profiled.fits.estimators["tensor"]["bend2"]
    # the tabulated law is the estimator's psi(kappa, s) (bilinear between the table's nodes)
    law = kwargs["law"]
    k, s = law.kappa[::7], law.s[::11]
    kk, ss = np.meshgrid(k, s, indexing="ij")
    np.testing.assert_allclose(law.moment(kk, ss),
                               est.predict(np.column_stack([kk.ravel(), ss.ravel()])
                                           ).reshape(kk.shape), rtol=1e-12, atol=1e-15)
    assert kwargs["reference"] == profiled.metrics["reference"]["EI_interior_homogeneous"]
    assert set(kwargs["samples"]) == {"calibration 1", "calibration 2", "calibration 3"}
    assert draw([job]) == [str(tmp_path.resolve() / "psi-heatmap.png")]
    assert (tmp_path / "psi-heatmap.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    report = render_report(json_ready(profiled.metrics), rendered=False)
    assert "![psi(kappa, s)](psi-heatmap.png)" in report
    assert "`psi-heatmap.png`" in report  # in the list of files


def test_homogeneous_scene_gains_only_this_key(homogeneous: Any) -> None:
    m = homogeneous.metrics
    assert set(m["reference"]) == HOMOGENEOUS_KEYS | {"section_law_per_cut"}
    assert "section_law_per_cut" not in m["ground_truth"]
    assert all("stiffness_profile" not in e for e in m["estimators"].values())
    ei = np.asarray(per_cut(homogeneous)["EI"])[MARGIN:CELLS - MARGIN]
    np.testing.assert_allclose(ei, m["reference"]["EI_interior"], rtol=HOMOGENEOUS_RTOL)
    # no EI(s) chart and, without the tensor law, no heat map (nor in the report)
    assert profile_job(homogeneous, Path(".")) is None
    assert heatmap_job(homogeneous.calibration, homogeneous.fits.estimators, Path(".")) is None
    report = render_report(json_ready(m), rendered=False)
    assert "psi-heatmap" not in report and "stiffness-profile" not in report


def test_3d_gives_one_law_per_bending_axis() -> None:
    scene = Scene.from_dict({
        "name": "per-cut-3d", "lattice": {"cells": CELLS, "profile": PROFILE},
        "calibration": [{"force": [0.0, 0.006, 0.0]}, {"force": [0.0, 0.0, 0.006]}],
        "validation": [{"force": [-0.001, 0.004, 0.004]}],
        "measurement": {"frames": True}, "estimators": {"use": ["polynomial"]}})
    cal = calibrate(scene)
    assert cal.plane is None and set(cal.fit_axes) == {"bend1", "bend2"}
    # the per-cut law needs the lattice's sections only, no fitted law
    truth = ground_truth(cal, types.SimpleNamespace(names=[], estimators={}))
    cut = truth.reference["section_law_per_cut"]
    assert cut["axis"] == cal.primary and set(cut["axes"]) == {"bend1", "bend2"}
    assert cut["EI"] == cut["axes"][cal.primary]["EI"]
    # the 2x2 section is square: each axis follows the profile, each load informs one axis
    rel = {a: np.asarray(v["EI"]) / (cal.reference["EI_interior_homogeneous"]
                                     * np.asarray(PROFILE)) - 1
           for a, v in cut["axes"].items()}
    for a, r in rel.items():
        assert np.max(np.abs(r[MARGIN:CELLS - MARGIN])) < INTERIOR_RTOL, a
        assert cut["axes"][a]["informative_loads"] == [1] * CELLS
    np.testing.assert_allclose(rel["bend1"], rel["bend2"], atol=1e-6)
