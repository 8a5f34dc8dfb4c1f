"""The render scripts in examples/ run at a small size (so they cannot rot)."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

pytest.importorskip("pyvista")
Image = pytest.importorskip("PIL.Image")

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def load(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(f"rodlaw_example_{name}", EXAMPLES / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def non_blank(path: Path) -> float:
    with Image.open(path) as im:
        img = np.asarray(im.convert("RGB"), dtype=np.int16)
    return float(np.mean(np.any(np.abs(img - 255) > 30, axis=2)))


@pytest.mark.parametrize("name", ["render_case1", "render_case2", "render_nonhomogeneous"])
def test_png_examples_run_small(name: str, tmp_path: Path) -> None:
    # these estimate the law: rodlaw-estimators is in rodlaw-viz's `test` extra
    out = tmp_path / "sub" / f"{name}.png"
    info = load(name).main(["--small", "--out", str(out)])
    assert info["path"] == str(out) and info["n_springs_drawn"] == 540
    assert info["n_rods"] == 1 and info["window_size"] == [240, 180]
    with Image.open(out) as im:
        assert im.size == (240, 180)
    assert non_blank(out) > 0.02
    if "tip_error" in info:  # the rod prediction is near the lattice (case 2: ~1e-3 L)
        assert 0 < info["tip_error"] < 0.05


def test_load_path_example_writes_a_gif(tmp_path: Path) -> None:
    out = tmp_path / "path.gif"
    info = load("render_load_path").main(["--small", "--out", str(out)])
    assert info["n_frames"] == 4
    with Image.open(out) as im:
        assert im.n_frames == 4 and im.size == (200, 150)


def test_examples_have_main_and_the_options() -> None:
    names = sorted(p.stem for p in EXAMPLES.glob("render_*.py"))
    assert names == ["render_case1", "render_case2", "render_load_path", "render_nonhomogeneous"]
    for name in names:
        text = (EXAMPLES / f"{name}.py").read_text()
        assert "def main(argv" in text and "--small" in text and "--out" in text


def test_render_examples_share_one_helper() -> None:
    # the command line, the calibrated rod, the notes and the render call live in one module
    for name in ("render_case1", "render_case2", "render_nonhomogeneous"):
        text = (EXAMPLES / f"{name}.py").read_text()
        assert "from _render_common import" in text
        assert "def calibrated_rod" not in text and "catch_warnings" not in text
