"""Failures of the study are loud and never a silent wrong answer (issue 13).

Selection never picks a law that failed, has a non-positive stiffness at zero or is not
monotone without the data showing the kink; a calibration shape the inextensible rod cannot
represent (or the inverse cannot invert) is refused with exit 2; a validation against an
unstable or over-stretched lattice, or a rod prediction without a stable equilibrium, is a failed
validation (exit 2, outputs still written, no centerline error); bad loads and lattice sizes are
caught when the scene is loaded; the output folder is checked before any work.
"""

from __future__ import annotations

import io
import json
import os
import warnings
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from rodlaw.estimators import DEFAULT_RULE, select
from rodlaw.study import SceneError, StudyConvergenceError, load_scene, pipeline, run_study
from rodlaw.study.cli import main
from rodlaw.study.pipeline import CalibrationShapeError

SMALL = """\
name = "small"
[lattice]
cells = 8
[[calibration]]
force = {calibration}
{validation}
[measurement]
noise = {noise}
[estimators]
use = {use}
output_error = "none"
"""
#: The small scene's validation load (dead moment: stability not assessed).
VALIDATION = '[[validation]]\nforce = [-0.005, 0.01, 0.0]\nmoment = [0.0, 0.0, 0.02]\n'


def small(tmp_path: Path, *, use: tuple[str, ...] = ("polynomial",),
          calibration: str = "[0.0, 0.02, 0.0]", validation: str = VALIDATION,
          noise: float = 0.0, name: str = "small") -> Path:
    path = tmp_path / f"{name}.toml"
    path.write_text(SMALL.format(calibration=calibration, validation=validation, noise=noise,
                                 use=json.dumps(list(use))), encoding="utf-8")
    return path


@pytest.fixture(autouse=True)
def _charts_in_process(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("RODLAW_CHARTS_IN_PROCESS", "1")


# ----------------------------------------------------------------------------- law checks
class _Law:
    """A law Q(kappa) on a fitted range (the part of FittedLaw the checks use)."""

    def __init__(self, q: Any, dq: Any, domain: tuple[float, float]) -> None:
        self._q, self._dq, self.domain = q, dq, domain

    def moment(self, k: Any) -> np.ndarray:
        return self._q(np.asarray(k, dtype=float))

    def stiffness(self, k: Any) -> np.ndarray:
        return self._dq(np.asarray(k, dtype=float))


def _samples(kappa: np.ndarray, moment: np.ndarray) -> list[Any]:
    from rodlaw.rod.inverse import LawSamples

    s = np.linspace(0.0, 1.0, kappa.size)
    return [LawSamples(s=s, kappa=kappa, moment=moment, weight=np.full(kappa.size, 1.0))]


def _check(law: _Law, kappa: np.ndarray, moment: np.ndarray, ei0: float | None = None
           ) -> dict[str, Any]:
    info = {"stiffness_at_zero": float(law.stiffness(np.zeros(1))[0]) if ei0 is None else ei0,
            "law_rms_residual": 0.0}
    return pipeline._law_checks({"bend2": law}, {"bend2": info},
                                {"bend2": _samples(kappa, moment)}, ["bend2"])


KAPPA = np.linspace(-1.0, 1.0, 41)
LINEAR = _Law(lambda k: 1.25 * k, lambda k: np.full(k.shape, 1.25), (-1.0, 1.0))
#: Turns down near the ends of the fitted range (stiffness 0 at |kappa| = 0.95).
DROOP = _Law(lambda k: k - k**3 / (3 * 0.95**2), lambda k: 1 - (k / 0.95) ** 2, (-1.0, 1.0))
#: A kinkable law: its moment peaks at |kappa| = 0.6 and falls beyond.
KINK = _Law(lambda k: k * np.exp(-0.5 * (k / 0.6) ** 2),
            lambda k: (1 - (k / 0.6) ** 2) * np.exp(-0.5 * (k / 0.6) ** 2), (-1.0, 1.0))


def test_a_monotone_law_with_positive_stiffness_is_selectable() -> None:
    out = _check(LINEAR, KAPPA, 1.25 * KAPPA)
    assert out["excluded"] == []
    assert out["law_check"] == {"monotone": True, "not_monotone_at": None, "kink_in_data": None}


def test_a_law_with_nonpositive_stiffness_at_zero_is_excluded() -> None:
    (why,) = _check(LINEAR, KAPPA, 1.25 * KAPPA, ei0=-0.015)["excluded"]
    assert "EI(0) = -0.015" in why and "<= 0" in why


def test_a_law_that_turns_down_at_the_ends_of_linear_data_is_excluded() -> None:
    out = _check(DROOP, KAPPA, KAPPA)
    (why,) = out["excluded"]
    assert "not monotone" in why and "kink" in why
    check = out["law_check"]
    assert check["monotone"] is False and check["kink_in_data"] is False
    ends = check["not_monotone_at"]  # one interval at each end, none around zero
    assert len(ends) == 2 and ends[0][0] == -1.0 and ends[1][1] == 1.0
    assert min(abs(v) for run in ends for v in run) > 0.9


def test_a_kinkable_law_is_legitimate_once_the_samples_show_the_kink() -> None:
    # the samples follow the law past its maximum: a calibration load reached it
    shown = _check(KINK, KAPPA, KINK.moment(KAPPA))
    assert shown["excluded"] == [] and shown["law_check"]["kink_in_data"] is True
    # the same law on samples that keep rising: the data show no maximum
    rising = _check(KINK, KAPPA, KAPPA)
    assert rising["law_check"]["kink_in_data"] is False
    assert any("not monotone" in why for why in rising["excluded"])


def test_a_stiffness_that_vanishes_on_the_range_counts_as_not_monotone() -> None:
    # a sine fitted to a quarter period: its slope is 0 at the end of the range (round-off
    # may leave it at +1e-17), and the law cannot carry a larger moment
    quarter = _Law(lambda k: np.sin(0.5 * np.pi * k), lambda k: 0.5 * np.pi * np.cos(0.5 * np.pi
                                                                                    * k),
                   (-1.0, 1.0))
    out = _check(quarter, KAPPA, 0.5 * np.pi * KAPPA)
    assert out["law_check"]["monotone"] is False and out["excluded"]


# ----------------------------------------------------------------------------- selection
def _est(cv: float, chosen: str = "basis by CV") -> dict[str, Any]:
    return {"cv_error": cv, "law_rms_residual": 1e-3, "chosen": chosen}


def test_select_picks_the_best_candidate_that_is_not_excluded() -> None:
    ests = {"a": _est(1e-9), "b": _est(2e-9), "c": _est(float("nan")), "d": _est(5e-9)}
    sel = select(ests, rule=DEFAULT_RULE,
                 exclusions={"a": ["its prediction of validation load 1 failed: x"],
                             "b": [], "c": [], "d": [], "e": ["the fit failed: y"]},
                 order=["a", "b", "c", "d", "e"])
    assert sel["estimator"] == "b" and sel["chosen"] == "basis by CV"
    assert {"estimator", "chosen", "by", "candidates"} <= set(sel)
    cand = {c["estimator"]: c for c in sel["candidates"]}
    assert list(cand) == ["a", "b", "c", "d", "e"]
    for c in cand.values():
        assert set(c) == {"estimator", "chosen", "score", "excluded"}
    assert "failed" in cand["a"]["excluded"] and cand["a"]["score"] == 1e-9
    assert cand["b"]["excluded"] is None and cand["d"]["excluded"] is None
    assert "cross-validation" in cand["c"]["excluded"]  # no score: the rule cannot rank it
    assert "fit failed" in cand["e"]["excluded"] and cand["e"]["chosen"] is None


def test_select_names_no_estimator_when_every_candidate_is_excluded() -> None:
    sel = select({"a": _est(1e-9)}, rule=DEFAULT_RULE,
                 exclusions={"a": ["its stiffness ... <= 0"]}, order=["a"])
    assert sel["estimator"] is None and sel["score"] is None
    assert sel["candidates"][0]["excluded"]


# ----------------------------------------------------------------------------- the study
def test_selection_excludes_failed_and_unphysical_laws(tmp_path: Path,
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    """spline and ridge are made the best by CV; spline's prediction fails and ridge's
    EI(0) is negative: polynomial is selected, the study completes, and both are explained."""
    import rodlaw.rod

    real_fit, real_solve = pipeline._fit_axis, rodlaw.rod.solve_forward

    def fit(name: str, *args: Any, **kwargs: Any) -> Any:
        est, info = real_fit(name, *args, **kwargs)
        if name in ("spline", "ridge"):
            info = {**info, "cv_error": 0.0}
        if name == "ridge":
            info = {**info, "stiffness_at_zero": -0.015}
        return est, info

    def solve(rod: Any, *args: Any, **kwargs: Any) -> Any:
        if "spline" in str(getattr(rod.bending[1], "name", "")):
            raise rodlaw.rod.ShootingError("injected: no equilibrium found")
        return real_solve(rod, *args, **kwargs)

    monkeypatch.setattr(pipeline, "_fit_axis", fit)
    monkeypatch.setattr(rodlaw.rod, "solve_forward", solve)
    stdout = io.StringIO()
    out = tmp_path / "out"
    code = main(["study", str(small(tmp_path, use=("polynomial", "spline", "ridge"))), "--out",
                 str(out), "--no-render", "--json"], out=stdout)
    assert code == 0
    m = json.loads((out / "metrics.json").read_text(encoding="utf-8"))
    assert m["converged"] is True and m["failures"] == []
    sel = m["selected"]
    assert sel["estimator"] == "polynomial"
    cand = {c["estimator"]: c for c in sel["candidates"]}
    assert cand["polynomial"]["excluded"] is None
    assert "injected" in cand["spline"]["excluded"] and "validation load 1" in \
        cand["spline"]["excluded"]
    assert "EI(0) = -0.015" in cand["ridge"]["excluded"]
    (row,) = m["estimators"]["spline"]["validation"]
    assert row["converged"] is False and row["centerline_rms_error"] is None
    # the dead moment's stability is not assessed: recorded, not a failure
    assert m["validation"][0]["lattice"]["stable"] is None and m["validation"][0]["failed"] is None
    report = (out / "report.md").read_text(encoding="utf-8")
    assert "**Selected estimator: polynomial**" in report
    assert "| candidate | basis chosen | score | excluded (why) |" in report
    assert "| ridge |" in report and "EI(0) = -0.015" in report


def test_no_stable_rod_equilibrium_fails_and_nothing_is_selected(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import rodlaw.rod

    real_solve = rodlaw.rod.solve_forward

    def unstable(rod: Any, *args: Any, **kwargs: Any) -> Any:
        sol = real_solve(rod, *args, **kwargs)
        return sol if isinstance(rod.bending[1], rodlaw.rod.LinearLaw) else replace(
            sol, stable=False)

    monkeypatch.setattr(rodlaw.rod, "solve_forward", unstable)
    stdout = io.StringIO()
    out = tmp_path / "out"
    code = main(["study", str(small(tmp_path)), "--out", str(out), "--no-render", "--json"],
                out=stdout)
    assert code == 2
    m = json.loads(stdout.getvalue())
    assert m["converged"] is False and m["selected"]["estimator"] is None
    (row,) = m["estimators"]["polynomial"]["validation"]
    assert "no stable equilibrium" in row["failed"] and row["centerline_rms_error"] is None
    assert "no stable equilibrium" in m["selected"]["candidates"][0]["excluded"]
    assert any("every estimator was excluded" in f for f in m["failures"])
    saved = json.loads((out / "metrics.json").read_text(encoding="utf-8"))
    assert saved["selected"] == m["selected"] and saved["failures"] == m["failures"]
    assert "No estimator selected" in (out / "report.md").read_text(encoding="utf-8")


def test_paper_scene_with_frames_completes_without_the_laws_that_fail() -> None:
    """frames = true: a law that is not monotone on its range (or whose prediction fails) is
    excluded; the study completes with a law that predicts the lattice within 0.2% of L."""
    scene = load_scene("paper")
    scene = replace(scene, measurement=replace(scene.measurement, frames=True),
                    estimators=("polynomial", "ridge"), output_error="none")
    with warnings.catch_warnings(record=True):  # run_study records rodlaw's warnings as notes
        warnings.simplefilter("always")
        m = pipeline.compute_study(scene).metrics
    assert m["converged"] is True and m["failures"] == []
    sel = m["selected"]
    assert sel["estimator"] is not None
    e = m["estimators"][sel["estimator"]]
    assert e["law_check"]["monotone"] is True and e["stiffness_at_zero"] > 0
    assert all(r["centerline_rms_error"] < 2e-3 for r in e["validation"])
    for cand in sel["candidates"]:
        est = m["estimators"][cand["estimator"]]
        bad = (not est["law_check"]["monotone"] and not est["law_check"]["kink_in_data"]) or \
            any(r["centerline_rms_error"] is None for r in est["validation"])
        assert bool(cand["excluded"]) is bad


# ----------------------------------------------------------------------------- calibration
def test_a_calibration_shape_that_stretches_is_refused(tmp_path: Path) -> None:
    path = small(tmp_path, calibration="[0.0, 0.5, 0.0]")  # the centerline stretches ~6%
    with pytest.raises(CalibrationShapeError) as info:
        run_study(path, out=tmp_path / "out", render=False)
    assert isinstance(info.value, StudyConvergenceError)
    msg = str(info.value)
    assert "calibration load 1" in msg and "stretches by" in msg and "1%" in msg
    assert "smaller calibration load" in msg and "inextensible" in msg
    assert not (tmp_path / "out").exists()
    stdout = io.StringIO()
    assert main(["study", str(path), "--out", str(tmp_path / "o2"), "--no-render", "--json"],
                out=stdout) == 2


def test_the_stretch_limit_is_a_knob(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # the small scene's calibration stretches its centerline by ~0.1%: refused below that
    monkeypatch.setattr(pipeline, "MAX_CENTERLINE_STRETCH", 1e-4)
    with pytest.raises(CalibrationShapeError, match=r"more than the 0\.01%"):
        run_study(small(tmp_path), out=tmp_path / "out", render=False)


def test_noise_that_the_inverse_cannot_invert_is_exit_2_and_names_the_noise(
        tmp_path: Path) -> None:
    path = small(tmp_path, noise=3.0)  # three times the station spacing
    with pytest.raises(CalibrationShapeError) as info:
        run_study(path, out=tmp_path / "out", render=False)
    msg = str(info.value)
    assert "lattice was solved" in msg and "[measurement] noise = 3" in msg
    assert "station spacing" in msg
    assert main(["study", str(path), "--out", str(tmp_path / "o2"), "--no-render"],
                out=io.StringIO()) == 2


def test_the_chord_message_mentions_noise() -> None:
    from rodlaw.rod.inverse.curvature import chords

    s = np.arange(6.0)
    v = np.array([0.0, 0.0, 1.5, -1.5, 1.5, 0.0])  # noise larger than the spacing
    with pytest.raises(ValueError, match="more than 90") as info:
        chords(s, s.copy(), v)
    assert "noise" in str(info.value) and "station spacing (h = 1)" in str(info.value)


# ----------------------------------------------------------------------------- validation
def test_validation_against_an_unstable_or_stretched_lattice_fails(tmp_path: Path) -> None:
    val = ("[[validation]]\nforce = [-0.2, 0.0, 0.0]\n"  # past buckling (about 0.05)
           "[[validation]]\nforce = [0.0, 0.5, 0.0]\n")  # stable, stretches by ~6%
    stdout = io.StringIO()
    out = tmp_path / "out"
    code = main(["study", str(small(tmp_path, validation=val)), "--out", str(out),
                 "--no-render", "--json"], out=stdout)
    assert code == 2
    m = json.loads(stdout.getvalue())
    assert m["converged"] is False
    buckled, stretched = m["validation"]
    assert buckled["lattice"]["stable"] is False and "unstable" in buckled["failed"]
    assert stretched["lattice"]["stable"] is True and "stretches by" in stretched["failed"]
    assert "unstable" not in stretched["failed"]
    for entry in (buckled, stretched):
        assert entry["best_uniform"]["centerline_rms_error"] is None
        assert entry["homogenized"]["centerline_rms_error"] is None
    for row in m["estimators"]["polynomial"]["validation"]:
        assert row["centerline_rms_error"] is None and row["centerline_max_error"] is None
        assert row["failed"].startswith("the validation failed")
    assert len(m["failures"]) == 2
    report = (out / "report.md").read_text(encoding="utf-8")
    assert report.count("**This validation failed**") == 2
    assert "The study failed" in report
    assert not list(out.glob("rod-*.vtu"))  # nothing predicted, nothing to compare


# ----------------------------------------------------------------------------- scene load
@pytest.mark.parametrize(("table", "words"), [
    ("[[validation]]\nforce = [0.0, 1e200, 0.0]\n", ["validation[1].force", "1e+100"]),
    (VALIDATION + "[[validation]]\nforce = [0.0, 0.01, 0.0]\nmoment = [1e308, 1e308, 0.0]\n",
     ["validation[2].moment", "magnitude"]),
])
def test_loads_whose_norms_overflow_are_scene_errors(tmp_path: Path, table: str,
                                                     words: list[str]) -> None:
    path = small(tmp_path, validation=table)
    with pytest.raises(SceneError) as info:
        load_scene(path)
    for word in words:
        assert word in str(info.value)
    assert main(["study", str(path), "--out", str(tmp_path / "o"), "--no-render"],
                out=io.StringIO()) == 1
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(("lattice", "key"), [
    ("spacing = 1e300", "[lattice] spacing"),
    ("stiffness = 1e-200", "[lattice] stiffness"),
    ("spacing = 1e60\nstiffness = 1e60", "x spacing"),
])
def test_lattice_sizes_that_overflow_are_scene_errors(tmp_path: Path, lattice: str,
                                                      key: str) -> None:
    path = small(tmp_path)
    path.write_text(path.read_text().replace("cells = 8", f"cells = 8\n{lattice}"))
    with pytest.raises(SceneError, match="must lie in") as info:
        load_scene(path)
    assert key in str(info.value)


# ----------------------------------------------------------------------------- output path
def _no_work(monkeypatch: pytest.MonkeyPatch) -> None:
    def compute(*args: Any, **kwargs: Any) -> Any:
        raise AssertionError("the study ran before its output path was checked")

    monkeypatch.setattr(pipeline, "calibrate", compute)  # the study's first step


def test_output_below_a_file_or_on_a_file_is_refused_before_work(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    _no_work(monkeypatch)
    afile = tmp_path / "afile"
    afile.write_text("x")
    scene = small(tmp_path)
    for out, words in ((afile / "sub", ["is a file", "below it"]), (afile, ["is a file"])):
        with pytest.raises(ValueError, match=r"^out ") as info:
            run_study(scene, out=out, render=False)
        for word in words:
            assert word in str(info.value)
    assert afile.read_text() == "x"


def test_an_output_folder_that_cannot_be_written_is_refused_before_work(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # os.access stands in for a read-only folder (root may write anywhere, so permission bits
    # cannot make one in a test)
    _no_work(monkeypatch)
    scene = small(tmp_path)
    real = os.access
    locked = tmp_path / "locked"
    locked.mkdir()

    def access(path: Any, mode: int, *args: Any, **kwargs: Any) -> bool:
        if Path(path) == locked and mode & os.W_OK:
            return False
        return real(path, mode, *args, **kwargs)

    monkeypatch.setattr(os, "access", access)
    with pytest.raises(ValueError, match=r"^out .*no permission to write"):
        run_study(scene, out=locked / "study", render=False)
    assert list(locked.iterdir()) == []
