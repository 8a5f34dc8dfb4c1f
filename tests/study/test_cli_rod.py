"""The ``rodlaw rod`` command: JSON contract, model choice, closed-form answer, exit codes."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest

from rodlaw.rod import elastica_tip
from rodlaw.study.cli import main


def run(*argv: str) -> tuple[int, str]:
    out = io.StringIO()
    code = main(list(argv), out=out)
    return code, out.getvalue()


def test_json_keys_and_the_closed_form_answer() -> None:
    code, text = run("rod", "--length", "30", "--stiffness", "1.25", "--force", "0,0.004,0",
                     "--json")
    assert code == 0
    obj = json.loads(text)
    for key in ("tip_position", "tip_rotation", "model", "seconds"):
        assert key in obj
    assert obj["model"] == "planar-xy" and obj["method"] == "elastica"
    ref = elastica_tip(30.0, 1.25, (0.0, 0.004))["tip"]
    assert np.allclose(obj["tip_position"][:2], ref, rtol=0, atol=1e-9 * 30)
    rot = np.array(obj["tip_rotation"])
    assert np.allclose(rot.T @ rot, np.eye(3), atol=1e-12)


def test_moment_and_negative_vectors_use_shooting() -> None:
    code, text = run("rod", "--length", "30", "--stiffness", "1.25", "--force",
                     "-0.001,0.003,0", "--moment", "0,0,-0.01", "--json")
    assert code == 0
    obj = json.loads(text)
    assert obj["method"] == "shooting" and obj["load"]["force"][0] == -0.001


def test_xz_plane_loads_pick_the_planar_xz_model() -> None:
    code, text = run("rod", "--length", "30", "--stiffness", "1.25", "--force", "0,0,0.004",
                     "--json")
    obj = json.loads(text)
    assert code == 0 and obj["model"] == "planar-xz"
    assert obj["tip_position"][1] == 0 and obj["tip_position"][2] > 15


def test_human_output_names_the_model() -> None:
    code, text = run("rod", "--length", "10", "--stiffness", "2", "--force", "0,0.01,0")
    assert code == 0 and "planar-xy" in text and "tip" in text


@pytest.mark.parametrize(("argv", "needle"), [
    (["--length", "0", "--stiffness", "1", "--force", "0,1,0"], "--length"),
    (["--length", "1", "--stiffness", "-1", "--force", "0,1,0"], "--stiffness"),
    (["--length", "1", "--stiffness", "1", "--force", "0,1"], "--force"),
    (["--length", "1", "--stiffness", "1", "--force", "0,1,0", "--rtol", "2"], "--rtol"),
    (["--length", "1", "--stiffness", "1", "--force", "0,1,0", "--moment", "0,0,0.5",
      "--method", "elastica"], "elastica"),
])
def test_bad_input_exits_1_and_names_it(argv: list[str], needle: str,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    code, _ = run("rod", *argv)
    assert code == 1
    assert needle in capsys.readouterr().err
