"""run_study end to end: the paper scene's files, schema and accuracy targets; atomic output;
reproducible noise; a lattice that does not converge; ``rodlaw study`` through cli.main."""

from __future__ import annotations

import io
import json
from pathlib import Path
from typing import Any

import pytest

from rodlaw.study import Scene, StudyConvergenceError, StudyResult, load_scene, run_study
from rodlaw.study.cli import build_parser, main

SMALL = """\
name = "small"
[lattice]
cells = 8
[[calibration]]
force = [0.0, 0.02, 0.0]
[[validation]]
force = [-0.005, 0.01, 0.0]
moment = [0.0, 0.0, 0.02]
[measurement]
noise = {noise}
seed = {seed}
[estimators]
use = ["polynomial"]
"""


def small_scene(tmp_path: Path, noise: float = 0.0, seed: int = 0) -> Path:
    path = tmp_path / f"small-{noise:g}-{seed}.toml"
    path.write_text(SMALL.format(noise=noise, seed=seed), encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def paper(tmp_path_factory: pytest.TempPathFactory) -> StudyResult:
    """The paper scene, run once (charts drawn by the helper process, no renders)."""
    out = tmp_path_factory.mktemp("study") / "paper"
    messages: list[str] = []
    result = run_study(load_scene("paper"), out=out, render=False, progress=messages.append)
    assert any(m.startswith("[1/6]") for m in messages) and any("[6/6]" in m for m in messages)
    return result


def test_paper_files(paper: StudyResult) -> None:
    names = set(paper.files)
    expected = {"metrics.json", "report.md", "law.png", "centerline-1.png",
                "lattice-calibration-1.vtu", "lattice-validation-1.vtu"}
    expected |= {f"rod-{name}-1.vtu" for name in paper.scene.estimators}
    assert expected <= names
    assert not any(n.startswith("lattice-") and n.endswith(".png") for n in names)  # no renders
    assert {p.name for p in paper.out.iterdir()} == names
    for name in expected:
        assert (paper.out / name).stat().st_size > 100
    assert (paper.out / "law.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    siblings = [p.name for p in paper.out.parent.iterdir()]
    assert siblings == ["paper"]  # no temporary folder left beside it


def test_paper_metrics_schema(paper: StudyResult) -> None:
    m = json.loads((paper.out / "metrics.json").read_text(encoding="utf-8"))
    assert m == paper.metrics
    for key in ("rodlaw_version", "scene", "model", "reference", "estimators", "ground_truth",
                "timings"):
        assert key in m
    assert m["scene"] == load_scene("paper").to_dict()
    assert m["model"] == "planar" and m["models"] == ["planar-xy"]
    assert {"EI_interior", "EI_tip_deflection", "EI_tip_rotation"} <= set(m["reference"])
    assert list(m["estimators"]) == ["sinusoidal", "polynomial", "spline", "ridge"]
    for e in m["estimators"].values():
        for key in ("stiffness_at_zero", "law_rms_residual", "complexity", "chosen",
                    "validation"):
            assert key in e
        assert " by " in e["chosen"]
        (row,) = e["validation"]
        assert row["force"] == [-0.001, 0.003, 0.0] and row["moment"] == [0.0, 0.0, 0.01]
        for key in ("centerline_rms_error", "centerline_max_error", "extrapolated"):
            assert key in row
        assert row["model"] == "planar-xy"
    for key in ("moment_rms_error", "curvature_rms_error"):
        assert key in m["ground_truth"]
    for key in ("lattice", "inverse", "fit", "validate", "total"):
        assert m["timings"][key] >= 0
    assert m["timings"]["total"] >= m["timings"]["fit"] + m["timings"]["validate"]
    assert m["selected"]["estimator"] in m["estimators"]
    assert m["converged"] is True and m["warnings"] == []


def test_paper_accuracy_targets(paper: StudyResult) -> None:
    """Issue 6: EI(0) within 0.5% of EI_interior, validation RMS <= 0.2% of L (each estimator)."""
    m = paper.metrics
    ei = m["reference"]["EI_interior"]
    assert abs(ei - 1.25) < 1e-3  # the 2x2 unit-spring section (measured, not assumed)
    for name, e in m["estimators"].items():
        assert abs(e["stiffness_at_zero"] / ei - 1) <= 5e-3, name
        assert e["validation"][0]["centerline_rms_error"] <= 2e-3, name
        assert e["validation"][0]["centerline_max_error"] <= 4e-3, name
    (val,) = m["validation"]
    best, hom = val["best_uniform"], val["homogenized"]
    # the 1-D search can only do better than the homogenized EI (to its tolerance)
    assert best["centerline_rms_error"] <= hom["centerline_rms_error"] * (1 + 1e-6)
    assert 1.2 < best["EI"] < 1.3
    for e in m["estimators"].values():
        ratio = e["validation"][0]["ratio_to_best_uniform"]
        assert ratio == pytest.approx(e["validation"][0]["centerline_rms_error"]
                                      / best["centerline_rms_error"])


def test_paper_output_error(paper: StudyResult) -> None:
    """Output-error estimation (linear law through the forward solver) beside the estimators."""
    oe = paper.metrics["output_error"]
    assert oe["run"] and oe["family"] == "linear" and oe["success"]
    assert abs(oe["relative_to_EI_interior"]) <= 0.005  # the 0.5% target of the estimators
    (row,) = oe["validation"]
    assert row["converged"] and row["centerline_rms_error"] <= 2e-3
    # a uniform law fitted to the calibration shape cannot beat the best uniform law fitted
    # to the validation lattice itself
    assert row["ratio_to_best_uniform"] >= 1 - 1e-6
    assert "## Output-error estimation" in (paper.out / "report.md").read_text()


def test_paper_ground_truth(paper: StudyResult) -> None:
    gt = paper.metrics["ground_truth"]
    # interior cuts: the centerline inverse matches the section-frame curvature to 1e-4
    # (measured 4e-5) and the section-resultant moment to 1e-4 of its maximum (measured 1e-5)
    assert gt["curvature_rms_error_interior"] < 1e-4
    assert gt["relative"]["moment_rms_error"] < 1e-3
    # the clamp's boundary layer is where they differ most
    assert gt["cases"][0]["curvature_max_error_at"] < 3.0
    assert gt["curvature_rms_error"] > gt["curvature_rms_error_interior"]


def test_paper_report(paper: StudyResult) -> None:
    text = (paper.out / "report.md").read_text(encoding="utf-8")
    assert text.startswith("# rodlaw study: paper")
    for needle in ("![law](law.png)", "centerline-1.png", "best uniform", "Selected estimator",
                   "EI_interior", "Ground truth", "target 0.5%: met", "target 0.2% of L: met"):
        assert needle in text
    assert "lattice-validation-1.png" not in text  # not rendered
    sel = paper.metrics["selected"]["estimator"]
    assert f"**Selected estimator: {sel}**" in text


def test_in_memory_results(paper: StudyResult) -> None:
    assert paper.converged and len(paper.calibration) == 1 and len(paper.validation) == 1
    for name in paper.scene.estimators:
        assert set(paper.estimators[name]) == {"bend2"}
        (sol,) = paper.predictions[name]
        assert sol.model == "planar-xy" and sol.s[-1] == pytest.approx(30.0)


# ----------------------------------------------------------------------------- atomic output
def listing(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def test_failed_run_leaves_previous_results_untouched(tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("RODLAW_CHARTS_IN_PROCESS", "1")
    out = tmp_path / "runs" / "small"
    first = run_study(small_scene(tmp_path), out=out, render=False)
    assert first.out == out and (out / "metrics.json").is_file()
    before = listing(out)

    import rodlaw.study.report as report

    def boom(*args: Any, **kwargs: Any) -> str:
        raise RuntimeError("injected failure while writing the report")

    monkeypatch.setattr(report, "render_report", boom)
    with pytest.raises(RuntimeError, match="injected failure"):
        run_study(small_scene(tmp_path, noise=1e-4), out=out, render=False)
    assert listing(out) == before  # the previous result, byte for byte
    assert [p.name for p in out.parent.iterdir()] == ["small"]  # no temporary folder left


def test_successful_rerun_replaces_the_folder(tmp_path: Path,
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("RODLAW_CHARTS_IN_PROCESS", "1")
    out = tmp_path / "small"
    out.mkdir()
    (out / "metrics.json").write_text("{}")
    (out / "stale.txt").write_text("from an older run")
    result = run_study(small_scene(tmp_path), out=out, render=False)
    assert not (out / "stale.txt").exists()
    assert json.loads((out / "metrics.json").read_text())["scene"]["name"] == "small"
    assert result.metrics["timings"]["total"] > 0
    assert [p.name for p in tmp_path.iterdir() if p.is_dir()] == ["small"]


def test_refuses_to_replace_a_folder_that_is_not_a_study(tmp_path: Path) -> None:
    out = tmp_path / "docs"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    with pytest.raises(ValueError, match="does not hold a previous rodlaw study"):
        run_study(small_scene(tmp_path), out=out, render=False)
    assert (out / "notes.txt").read_text() == "mine"


def test_lattice_that_does_not_converge(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import rodlaw.lattice

    real = rodlaw.lattice.solve_static

    def starved(*args: Any, **kwargs: Any) -> Any:  # one Newton iteration, one load step
        return real(*args, **{**kwargs, "max_iter": 1, "load_steps": 1})

    monkeypatch.setattr(rodlaw.lattice, "solve_static", starved)
    out = tmp_path / "never"
    with pytest.raises(StudyConvergenceError, match="calibration load 1"):
        run_study(small_scene(tmp_path), out=out, render=False)
    assert not out.exists() and list(tmp_path.iterdir()) == [small_scene(tmp_path)]


# ----------------------------------------------------------------------------- noise
def test_noise_is_seeded(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("RODLAW_CHARTS_IN_PROCESS", "1")

    def run(seed: int, name: str) -> dict[str, Any]:
        return run_study(small_scene(tmp_path, noise=1e-3, seed=seed), out=tmp_path / name,
                         render=False).metrics

    a, b, c = run(1, "a"), run(1, "b"), run(2, "c")
    ei = [m["estimators"]["polynomial"]["stiffness_at_zero"] for m in (a, b, c)]
    assert ei[0] == ei[1]  # same seed, same noise
    assert ei[0] != ei[2]
    ref = a["reference"]["EI_interior"]  # of the lattice: the same in every run
    assert c["reference"]["EI_interior"] == ref
    # noise 1e-3 on an 8-cell rod moves EI(0) by a few percent at most (tolerance 10%)
    assert abs(ei[0] / ref - 1) < 0.1 and abs(ei[2] / ref - 1) < 0.1


# ----------------------------------------------------------------------------- CLI
def test_cli_json_prints_metrics_alone(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setenv("RODLAW_CHARTS_IN_PROCESS", "1")
    out_dir = tmp_path / "cli"
    stdout = io.StringIO()
    code = main(["study", str(small_scene(tmp_path)), "--out", str(out_dir), "--no-render",
                 "--json"], out=stdout)
    assert code == 0
    obj = json.loads(stdout.getvalue())  # exactly one JSON document
    assert obj == json.loads((out_dir / "metrics.json").read_text())
    assert "[1/6]" in capsys.readouterr().err  # progress on stderr


def test_cli_summary_and_errors(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setenv("RODLAW_CHARTS_IN_PROCESS", "1")
    stdout = io.StringIO()
    code = main(["study", str(small_scene(tmp_path)), "--out", str(tmp_path / "o"),
                 "--no-render"], out=stdout)
    text = stdout.getvalue()
    assert code == 0
    for needle in ("polynomial", "EI_interior", "best uniform", "report", "report.md"):
        assert needle in text
    bad = tmp_path / "bad.toml"
    bad.write_text("[lattice]\ncels = 3\n")
    assert main(["study", str(bad)], out=io.StringIO()) == 1
    assert "'cels'" in capsys.readouterr().err
    assert build_parser().parse_args(["study"]).scene == "paper"


def test_cli_exit_2_when_a_lattice_does_not_converge(tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    import rodlaw.lattice

    real = rodlaw.lattice.solve_static
    monkeypatch.setattr(rodlaw.lattice, "solve_static", lambda *a, **k: real(
        *a, **{**k, "max_iter": 1, "load_steps": 1}))
    stdout = io.StringIO()
    code = main(["study", str(small_scene(tmp_path)), "--out", str(tmp_path / "x"), "--json"],
                out=stdout)
    assert code == 2
    obj = json.loads(stdout.getvalue())
    assert obj["converged"] is False and "did not converge" in obj["error"]


def test_scene_objects_run_directly(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A Scene built in Python (no TOML), planar in the x-z plane."""
    from rodlaw.study import LatticeSpec, LoadSpec

    monkeypatch.setenv("RODLAW_CHARTS_IN_PROCESS", "1")
    scene = Scene(name="xz", lattice=LatticeSpec(cells=8),
                  calibration=(LoadSpec(force=(0.0, 0.0, 0.02)),),
                  validation=(LoadSpec(force=(0.0, 0.0, 0.01), moment=(0.0, -0.01, 0.0)),),
                  estimators=("spline",))
    r = run_study(scene, out=tmp_path / "xz", render=False)
    assert r.metrics["models"] == ["planar-xz"] and r.metrics["reference"]["axis"] == "a1"
    assert set(r.estimators["spline"]) == {"bend1"}
    # an 8-cell rod: the clamp layer is a larger share; 5% and 1% of L are loose bounds
    e = r.metrics["estimators"]["spline"]
    assert abs(e["relative_to_EI_interior"]) < 0.05
    assert e["validation"][0]["centerline_rms_error"] < 1e-2


def test_failed_rod_predictions_are_recorded_and_exit_2(tmp_path: Path,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    """A forward solve that fails is loud: recorded per estimator, converged false, exit 2."""
    import rodlaw.rod
    from rodlaw.rod import LinearLaw, ShootingError

    monkeypatch.setenv("RODLAW_CHARTS_IN_PROCESS", "1")
    real = rodlaw.rod.solve_forward

    def fails_for_fitted_laws(rod: Any, *args: Any, **kwargs: Any) -> Any:
        if not isinstance(rod.bending[1], LinearLaw):
            raise ShootingError("injected: no equilibrium found")
        return real(rod, *args, **kwargs)

    monkeypatch.setattr(rodlaw.rod, "solve_forward", fails_for_fitted_laws)
    stdout = io.StringIO()
    out = tmp_path / "failing"
    code = main(["study", str(small_scene(tmp_path)), "--out", str(out), "--no-render",
                 "--json"], out=stdout)
    assert code == 2
    obj = json.loads(stdout.getvalue())
    assert obj["converged"] is False
    (row,) = obj["estimators"]["polynomial"]["validation"]
    assert row["converged"] is False and "injected" in row["error"]
    assert row["centerline_rms_error"] is None
    assert obj["validation"][0]["best_uniform"]["centerline_rms_error"] > 0  # still measured
    assert "failed" in (out / "report.md").read_text()
    assert not (out / "rod-polynomial-1.vtu").exists()


def test_renders_are_written_and_linked(tmp_path: Path) -> None:
    # the render path: one PNG per solved lattice, non-trivial, referenced by the report
    from PIL import Image

    result = run_study(load_scene(small_scene(tmp_path)), out=tmp_path / "r", render=True)
    for name in ("lattice-calibration-1.png", "lattice-validation-1.png"):
        path = result.out / name
        assert path.stat().st_size > 1000
        with Image.open(path) as im:
            assert im.size[0] >= 200 and im.size[1] >= 150
        assert name in (result.out / "report.md").read_text(encoding="utf-8")
