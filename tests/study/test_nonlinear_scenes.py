"""The built-in nonlinear and 3-D scenes against issue 16's targets: ``stiffening`` (cubic
springs that stiffen), ``softening`` (cubic springs that soften, the limit beyond the loads),
``kink`` (softening springs: a section law with a limit moment) and ``rect3d`` (a 2x3 section
bent about both axes and twisted, with frames).

Each study is computed once per module (:func:`compute_study`, no files). The lattice's own
section law (``reference.section_law_curve``, traced by pure tip moments) is the ground truth
of the nonlinear scenes; the interior section references about each axis that of ``rect3d``.
"""

from __future__ import annotations

import json
import warnings
from typing import Any

import numpy as np
import pytest

from rodlaw.core import json_ready
from rodlaw.study import load_scene
from rodlaw.study.pipeline import compute_study
from rodlaw.study.report_md import render_report


def _study(name: str) -> Any:
    with warnings.catch_warnings():  # the families that cannot fit a law warn (recorded)
        warnings.simplefilter("ignore")
        return compute_study(load_scene(name))


def _selected_rows(m: dict[str, Any]) -> list[dict[str, Any]]:
    sel = m["selected"]["estimator"]
    if sel == "output-error":
        return m["output_error"]["validation"]
    if sel == "output-error-field":
        return m["output_error_field"]["validation"]
    return m["estimators"][sel]["validation"]


@pytest.fixture(scope="module")
def stiffening() -> Any:
    return _study("stiffening")


@pytest.fixture(scope="module")
def softening() -> Any:
    return _study("softening")


@pytest.fixture(scope="module")
def kink() -> Any:
    return _study("kink")


@pytest.fixture(scope="module")
def rect3d() -> Any:
    return _study("rect3d")


def test_stiffening_lattice_stiffens_by_a_fifth_over_the_calibrated_range(stiffening):
    m = stiffening.metrics
    curve = m["reference"]["section_law_curve"]
    k, q = np.asarray(curve["kappa"]), np.asarray(curve["moment"])
    assert curve["limit_moment"] is None and k.size >= 10
    top = m["estimators"]["polynomial"]["fitted_range"][1]
    tangent = np.gradient(q, k)
    rise = np.interp(top, k, tangent) / tangent[0]
    assert rise >= 1.2  # the "at least 20%" (measured 1.35)


def test_stiffening_laws_follow_the_lattice_and_the_selection_predicts(stiffening):
    m = stiffening.metrics
    # every family within 0.5% of the moment range (the clamp's layer left out: with it,
    # sinusoidal and ridge read the stiffer clamp as stiffening, 2.2% and 1.1%)
    assert m["scene"]["estimators"]["clamp_cells"] == 2
    assert m["scene"]["estimators"]["tip_cells"] == 2
    for name, e in m["estimators"].items():
        assert e["law_error_vs_curve"] <= 5e-3, name
    assert m["estimators"]["polynomial"]["chosen"].startswith("degree=3")  # nonlinear kept
    assert m["output_error"]["family"] == "cubic"  # auto: the polynomial's degree
    inside, beyond = (r["centerline_rms_error"] for r in _selected_rows(m))
    assert inside <= 5e-4  # 0.05% of L inside the calibrated range
    assert beyond <= 2e-3  # 0.2% of L on the shear 30% past it
    assert stiffening.metrics["converged"]


def test_softening_laws_follow_the_lattice_and_the_selection_predicts(softening):
    m = softening.metrics
    curve = m["reference"]["section_law_curve"]
    k, q = np.asarray(curve["kappa"]), np.asarray(curve["moment"])
    top = m["estimators"]["polynomial"]["fitted_range"][1]
    tangent = np.gradient(q, k)
    assert np.interp(top, k, tangent) / tangent[0] <= 0.8  # softens by a fifth (measured 0.76)
    lim = curve["limit_moment"]
    assert lim is not None and lim > 1.3 * max(abs(ld["moment"][2])
                                               for ld in m["scene"]["calibration"])
    # every family within 0.5% of the moment range, the tip's layer left out (with it, the
    # pure moment's spread of curvature at one moment reads as a plateau: sinusoidal 1.4%,
    # ridge 0.55%)
    assert m["scene"]["estimators"]["tip_cells"] == 2
    for name, e in m["estimators"].items():
        assert e["law_error_vs_curve"] <= 5e-3, name
    assert m["output_error"]["family"] == "cubic"
    inside, beyond = (r["centerline_rms_error"] for r in _selected_rows(m))
    assert inside <= 5e-4 and beyond <= 2e-3  # the stiffening scene's targets
    assert not any(r["extrapolated"] for r in
                   m["estimators"]["polynomial"]["validation"][:1])  # the first is inside
    assert m["converged"]


def test_kink_limit_moment_of_the_laws_against_the_lattice(kink):
    m = kink.metrics
    lim = m["reference"]["section_law_curve"]["limit_moment"]
    assert lim == pytest.approx(0.07435, rel=1e-3)  # measured 0.0743525 (30 cells)
    for name in ("polynomial", "spline", "ridge", "tensor"):
        est = m["estimators"][name]["limit_moment"]
        assert est is not None and abs(est / lim - 1) <= 0.02, name  # the 2%


def test_kink_beyond_the_limit_is_reported_on_both_sides(kink):
    m = kink.metrics
    assert m["converged"] and m["selected"]["estimator"] is not None
    below = _selected_rows(m)[0]["centerline_rms_error"]
    assert below <= 1e-3  # 0.1% of L below the limit
    beyond = m["validation"][1]["beyond_limit"]
    assert beyond is not None and beyond["lattice"]["max_load_factor"] < 1
    assert m["selected"]["estimator"] in beyond["agree"]
    row = _selected_rows(m)[1]
    assert row["beyond_limit"] is True and row["centerline_rms_error"] is None
    assert row["demanded_moment"] > row["limit_moment"]
    # a law that carries the load where the lattice cannot is excluded, with the reason
    cands = {c["estimator"]: c for c in m["selected"]["candidates"]}
    for name, e in m["estimators"].items():
        if e["validation"][1]["beyond_limit"] is False:
            assert cands[name]["excluded"], name
    text = render_report(json_ready(m), rendered=False)
    assert "Beyond the lattice's limit load" in text and "own nonlinear law" in text
    json.dumps(json_ready(m), allow_nan=False)


def test_rect3d_laws_per_axis_stiffness_matrix_and_prediction(rect3d):
    m = rect3d.metrics
    ref = m["reference"]["axes"]
    sel = m["selected"]["estimator"]
    axes = m["estimators"][sel]["axes"]
    assert set(axes) == {"bend1", "bend2", "twist"}
    assert ref["bend1"]["EI_interior"] / ref["bend2"]["EI_interior"] > 2  # a 2x3 section
    for a in ("bend1", "bend2", "twist"):
        assert axes[a]["stiffness_at_zero"] == pytest.approx(ref[a]["EI_interior"], rel=0.01), a
    km = m["stiffness_matrix"]
    k, c, band = np.asarray(km["K"]), np.asarray(km["couplings"]), np.asarray(km["band"])
    off = ~np.eye(3, dtype=bool)
    assert np.all(np.abs(c[off]) < 0.01)  # couplings below 1% of sqrt(K_ii K_jj)
    assert np.all(band[..., 0] <= k) and np.all(k <= band[..., 1])
    assert km["band_kind"] == "jackknife"
    for a, i in (("bend1", 0), ("bend2", 1), ("twist", 2)):
        assert k[i, i] == pytest.approx(ref[a]["EI_interior"], rel=0.01), a
    (row,) = m["estimators"][sel]["validation"]
    assert row["centerline_rms_error"] <= 1e-3  # 0.1% of L
    assert row["tip_rotation_relative"] <= 0.01  # within 1% of the tip section's angle
    assert m["validation"][0]["tip_rotation_error"] == row["tip_rotation_error"]  # selected
    # the 3-D uniform baseline scales (EI1, EI2, GJ) together, at the references' ratios
    st = m["validation"][0]["best_uniform"]["stiffnesses"]
    assert st["bend1"] / st["bend2"] == pytest.approx(
        ref["bend1"]["EI_interior"] / ref["bend2"]["EI_interior"], rel=1e-9)
    assert st["twist"] / st["bend2"] == pytest.approx(
        ref["twist"]["EI_interior"] / ref["bend2"]["EI_interior"], rel=1e-9)
    assert "One law per axis (3-D)" in render_report(json_ready(m), rendered=False)
