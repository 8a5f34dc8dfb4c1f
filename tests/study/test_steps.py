"""The study as typed steps (issue 14, section 1) and one answer from every door (section 2).

A small noise-free single-load scene (8 cells) runs through :func:`calibrate`, :func:`fit`,
:func:`validate`, :func:`ground_truth` and :func:`to_metrics`; the study writes its measured
calibration centerline as ``shape-calibration-1.csv``, and ``rodlaw estimate`` on that file
selects the same estimator with the same stiffness at zero, by the same rule.
"""

from __future__ import annotations

import ast
import dataclasses
import io
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import rodlaw.study as study
from rodlaw.study import load_scene, run_study
from rodlaw.study.cli import main
from rodlaw.study.estimate import read_shape

FORCE = "0,0.02,0"
SCENE = """\
name = "steps"
[lattice]
cells = 8
[[calibration]]
force = [0.0, 0.02, 0.0]
[[validation]]
force = [-0.005, 0.01, 0.0]
moment = [0.0, 0.0, 0.02]
[estimators]
use = ["sinusoidal", "polynomial", "spline", "ridge"]  # rodlaw estimate's own candidates
output_error = "{oe}"
"""
PACKAGE = Path(study.__file__).parent


def scene_file(tmp_path: Path, oe: str = "none") -> Path:
    path = tmp_path / f"steps-{oe}.toml"
    path.write_text(SCENE.format(oe=oe), encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def ran(tmp_path_factory: pytest.TempPathFactory) -> Any:
    tmp = tmp_path_factory.mktemp("steps")
    return run_study(scene_file(tmp), out=tmp / "out", render=False)


def test_same_law_from_study_and_estimate(ran: Any, monkeypatch: pytest.MonkeyPatch) -> None:
    """Done when: estimate on shape-calibration-1.csv = the study's selection and EI(0)."""
    monkeypatch.chdir(ran.out.parent)
    shape = ran.out / "shape-calibration-1.csv"
    out = io.StringIO()
    code = main(["estimate", "--shape", str(shape), "--force", FORCE, "--tangent", "1,0,0",
                 "--json"], out=out)
    assert code == 0
    got = json.loads(out.getvalue())
    sel = ran.metrics["selected"]
    assert sel["estimator"] is not None
    assert got["estimator"] == sel["estimator"] == got["selected"]["estimator"]
    ei_study = ran.metrics["estimators"][sel["estimator"]]["stiffness_at_zero"]
    assert got["stiffness_at_zero"] == pytest.approx(ei_study, rel=1e-9, abs=0)
    names = [c["estimator"] for c in sel["candidates"]]
    assert [c["estimator"] for c in got["selected"]["candidates"]] == names
    assert names == list(ran.scene.estimators)
    for mine, theirs in zip(got["selected"]["candidates"], sel["candidates"], strict=True):
        assert (mine["excluded"] is None) == (theirs["excluded"] is None)
        assert mine["score"] == pytest.approx(theirs["score"], rel=1e-9, abs=0)
    assert got["selected"]["by"] == sel["by"] and sel["by"]  # both name the rule
    assert got["selected"]["rule"] == sel["rule"]
    assert got["selection"] == sel["by"]


def test_the_study_writes_each_measured_calibration_shape(ran: Any) -> None:
    cal = ran.study.calibration
    assert "shape-calibration-1.csv" in ran.files
    header = (ran.out / "shape-calibration-1.csv").read_text().splitlines()[0]
    assert header == "s,x,y,z"
    points, s = read_shape(ran.out / "shape-calibration-1.csv")
    assert np.array_equal(points, cal.measured[0].points)  # exactly, 17 digits
    assert s is not None and np.array_equal(s, cal.measured[0].s)


def test_steps_are_frozen_dataclasses_and_compose(tmp_path: Path) -> None:
    scene = load_scene(scene_file(tmp_path))
    timer = study.Timer()
    cal = study.calibrate(scene, timer=timer)
    fits = study.fit(cal, scene, timer=timer)
    val = study.validate(fits, scene, timer=timer)
    truth = study.ground_truth(cal, fits, timer=timer)
    metrics = study.to_metrics(cal, fits, val, truth)
    for obj in (cal, fits, val, truth):
        assert dataclasses.is_dataclass(obj)
        with pytest.raises(dataclasses.FrozenInstanceError):
            obj.scene = None  # type: ignore[misc]
    assert {"lattice", "inverse", "fit", "validate", "ground_truth"} <= set(timer.seconds)
    assert list(fits.estimators) == list(scene.estimators)
    assert set(metrics["estimators"]) == set(fits.estimators)
    sel = metrics["selected"]
    assert {"estimator", "chosen", "by", "candidates"} <= set(sel)
    for c in sel["candidates"]:
        assert set(c) == {"estimator", "chosen", "score", "excluded"}
    assert val.centerlines[0][1].shape == (scene.lattice.cells + 1, 3)
    assert isinstance(study.compute_study(scene), study.Study)


def test_what_was_computed_twice_is_computed_once(tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    """Each validation centerline, each calibration section curvature and resultant once,
    and the output-error fit starts from the samples already inverted."""
    import rodlaw.estimators.output_error as oe_mod
    from rodlaw.lattice import Equilibrium

    # per equilibrium (the references have their own); keyed by the object itself, which keeps
    # it alive: an id() of a collected temporary can be reused by a later equilibrium
    calls: dict[tuple[Any, str], int] = {}

    def counted(name: str) -> Any:
        real = getattr(Equilibrium, name)

        def wrapper(self: Any, *args: Any, **kwargs: Any) -> Any:
            calls[self, name] = calls.get((self, name), 0) + 1
            return real(self, *args, **kwargs)
        return wrapper

    for name in ("section_curvature", "section_resultants"):
        monkeypatch.setattr(Equilibrium, name, counted(name))

    def no_inverse(*args: Any, **kwargs: Any) -> Any:
        raise AssertionError("the output-error fit inverted a shape again")

    monkeypatch.setattr(oe_mod, "invert_shape", no_inverse)
    scene = load_scene(scene_file(tmp_path, oe="linear"))
    result = study.compute_study(scene)
    assert result.metrics["output_error"]["run"] is True
    for eq in result.calibration.equilibria:
        for name in ("section_curvature", "section_resultants"):
            assert calls[eq, name] == 1


# ----------------------------------------------------------------------------- the house rules
def _functions(tree: ast.AST) -> list[ast.FunctionDef | ast.AsyncFunctionDef]:
    return [n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef)]


def test_no_function_of_the_study_is_longer_than_80_lines() -> None:
    long = [f"{path.name}:{fn.name} ({fn.end_lineno - fn.lineno + 1} lines)"
            for path in sorted(PACKAGE.rglob("*.py"))
            for fn in _functions(ast.parse(path.read_text(encoding="utf-8")))
            if fn.end_lineno - fn.lineno + 1 > 80]  # type: ignore[operator]
    assert long == []


def test_no_module_of_the_study_imports_a_private_name_of_another() -> None:
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom):
                found += [f"{path.name}: {node.module}.{a.name}" for a in node.names
                          if a.name.startswith("_") and a.name != "__version__"]
    assert found == []
