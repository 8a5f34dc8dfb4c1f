"""The study's validation errors are :func:`rodlaw.viz.centerline_error` (one implementation).

Runs a small noise-free scene through the study's steps :func:`rodlaw.study.calibrate`,
:func:`~rodlaw.study.fit` and :func:`~rodlaw.study.validate` (skipped where rodlaw-study is not
installed, as in the isolated rodlaw-viz environment) and recomputes every validation error of
the metrics rows from the study's own centerlines and rod predictions.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rodlaw.viz import centerline_error

study = pytest.importorskip("rodlaw.study")

SCENE = """\
name = "centerline-error"
[lattice]
cells = 8
[[calibration]]
force = [0.0, 0.02, 0.0]
[[validation]]
force = [-0.005, 0.01, 0.0]
moment = [0.0, 0.0, 0.02]
[estimators]
use = ["polynomial"]
output_error = "none"
"""




def _rms(e: np.ndarray) -> float:
    return float(np.sqrt(np.mean(e**2)))


def test_the_study_validation_error_is_the_viz_function(tmp_path: Path) -> None:
    path = tmp_path / "scene.toml"
    path.write_text(SCENE, encoding="utf-8")
    scene = study.load_scene(path)
    cal = study.calibrate(scene)
    val = study.validate(study.fit(cal, scene), scene)
    length = cal.length
    checked = 0
    for name, sols in val.predictions.items():
        for i, sol in enumerate(sols):
            if sol is None:
                continue
            s, c = val.centerlines[i]
            row = val.rows[name][i]
            _, e = centerline_error((s, c), sol)  # the defaults: L = s[-1]
            assert s[-1] == pytest.approx(length, rel=1e-15)
            assert row["centerline_rms_error"] == pytest.approx(_rms(e), rel=1e-12, abs=0)
            assert row["centerline_max_error"] == pytest.approx(float(e.max()), rel=1e-12, abs=0)
            assert row["tip_error"] == pytest.approx(float(e[-1]), rel=1e-12, abs=0)
            assert row["centerline_rms_error"] > 1e-8  # not trivially zero
            checked += 1
    for i, usol in enumerate(val.uniform):
        if usol is None:
            continue
        s, c = val.centerlines[i]
        _, e = centerline_error((s, c), usol, length=length)
        best = val.baselines[i]["best_uniform"]
        assert best["centerline_rms_error"] == _rms(e)  # the same call: the same bits
        assert best["centerline_max_error"] == float(e.max())
        checked += 1
    assert checked >= 2


def test_the_study_no_longer_has_its_own() -> None:
    pipeline = Path(study.__file__).parent / "pipeline.py"
    text = pipeline.read_text(encoding="utf-8")
    assert "def _centerline_errors" not in text and "centerline_error(" in text
