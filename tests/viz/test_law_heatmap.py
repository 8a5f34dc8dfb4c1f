"""law_heatmap_chart: psi(kappa, s) as a heat map of its relative deviation from a homogeneous
linear law, the samples overlaid; the numbers behind the colours against closed forms; every
form of law; bad inputs refused with the parameter named, before anything is written."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

import rodlaw.viz
from rodlaw.rod import LinearLaw, PiecewiseLaw
from rodlaw.viz.charts import law_heatmap_chart

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
EI_REF = 1.25
L = 10.0


def psi(kappa: np.ndarray, s: np.ndarray) -> np.ndarray:
    """A law both non-homogeneous and nonlinear: EI_ref (1 + 0.3 s / L) kappa + 50 kappa^3."""
    return EI_REF * (1.0 + 0.3 * s / L) * kappa + 50.0 * kappa**3


def image(fig: Any) -> Any:
    (img,) = [a for a in fig.axes[0].get_images() if a.get_gid() == "heatmap"]
    return img


def test_png_written_and_colours_are_the_relative_deviation(tmp_path: Path) -> None:
    path = tmp_path / "psi.png"
    samples = {"load 1": (np.linspace(0.01, 0.05, 11), np.linspace(0.0, L, 11)),
               "load 2": (np.linspace(-0.02, 0.02, 5), np.linspace(1.0, 9.0, 5))}
    fig = law_heatmap_chart(psi, (0.0, L), (-0.06, 0.06), path, reference=EI_REF,
                            samples=samples, fitted_range=(-0.05, 0.05), resolution=(20, 12),
                            title="psi")
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC and len(data) > 1000
    assert [p.name for p in tmp_path.iterdir()] == ["psi.png"]  # no temporary file left
    grid = np.asarray(image(fig).get_array())
    assert grid.shape == (12, 20)  # rows: kappa cells, columns: s cells
    # closed form at the cell centres: 100 (0.3 s / L + 50 kappa^2 / EI_ref) percent
    s_mid = (np.arange(20) + 0.5) * L / 20
    k_mid = -0.06 + (np.arange(12) + 0.5) * 0.12 / 12
    expected = 100.0 * (0.3 * s_mid[None, :] / L + 50.0 * k_mid[:, None] ** 2 / EI_REF)
    np.testing.assert_allclose(grid, expected, rtol=1e-12, atol=1e-12)
    lo, hi = image(fig).get_clim()
    assert lo == pytest.approx(-hi) and hi == pytest.approx(np.max(np.abs(expected)))
    ax = fig.axes[0]
    marks = [ln for ln in ax.get_lines() if ln.get_gid() == "samples"]
    assert [ln.get_label() for ln in marks] == ["load 1", "load 2"]
    np.testing.assert_array_equal(marks[0].get_xdata(), samples["load 1"][1])  # x is s
    np.testing.assert_array_equal(marks[0].get_ydata(), samples["load 1"][0])  # y is kappa
    bounds = [ln.get_ydata()[0] for ln in ax.get_lines() if ln.get_gid() == "fitted_range"]
    assert bounds == [-0.05, 0.05]
    assert ax.get_xlim() == (0.0, L) and ax.get_ylim() == (-0.06, 0.06)


def test_kappa_zero_shows_the_limit_and_psi_without_reference() -> None:
    # an odd number of kappa cells on a symmetric range puts a cell centre at kappa = 0:
    # the ratio there is its limit psi'(0, s) / EI_ref - 1, not 0 / 0
    fig = law_heatmap_chart(psi, (0.0, L), (-0.03, 0.03), reference=EI_REF, resolution=(4, 3))
    grid = np.asarray(image(fig).get_array())
    assert np.all(np.isfinite(grid))
    np.testing.assert_allclose(grid[1], 100 * 0.3 * (np.arange(4) + 0.5) / 4, rtol=1e-6)
    # no reference: the colour is psi itself, symmetric limits about 0
    fig = law_heatmap_chart(psi, (0.0, L), (-0.03, 0.03), resolution=(4, 3))
    grid = np.asarray(image(fig).get_array())
    s_mid = (np.arange(4) + 0.5) * L / 4
    np.testing.assert_allclose(grid[2], psi(np.full(4, 0.02), s_mid), rtol=1e-12)
    lo, hi = image(fig).get_clim()
    assert lo == -hi > -np.inf and hi == pytest.approx(np.max(np.abs(grid)))


class _Estimator:
    """An estimator of X = (kappa, s): predict only."""

    def predict(self, X: np.ndarray) -> np.ndarray:
        X = np.asarray(X, dtype=float)
        assert X.ndim == 2 and X.shape[1] == 2
        return psi(X[:, 0], X[:, 1])


def test_every_form_of_law_gives_the_same_map() -> None:
    kw: dict[str, Any] = {"reference": EI_REF, "resolution": (6, 4)}
    want = np.asarray(image(law_heatmap_chart(psi, (0.0, L), (-0.05, 0.05), **kw)).get_array())
    got = np.asarray(image(law_heatmap_chart(_Estimator(), (0.0, L), (-0.05, 0.05), **kw)
                           ).get_array())
    np.testing.assert_allclose(got, want, rtol=1e-14)
    # a field law of the rod (one linear law per cell) and a homogeneous law
    cells = PiecewiseLaw.linear(np.linspace(0.0, L, 3), [EI_REF, 1.5 * EI_REF])
    grid = np.asarray(image(law_heatmap_chart(cells, (0.0, L), (-0.05, 0.05), **kw)).get_array())
    np.testing.assert_allclose(grid[:, :3], 0.0, atol=1e-9)  # first half: EI_ref
    np.testing.assert_allclose(grid[:, 3:], 50.0, rtol=1e-9)  # second half: 1.5 EI_ref
    grid = np.asarray(image(law_heatmap_chart(LinearLaw(EI_REF), (0.0, L), (-0.05, 0.05), **kw)
                            ).get_array())
    np.testing.assert_allclose(grid, 0.0, atol=1e-9)


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"law": "psi"}, "law must be"),
    ({"law": lambda k, s: k[:3]}, "law must return finite moments of shape"),
    ({"law": lambda k, s: np.full_like(k, np.nan)}, "non-finite"),
    ({"s_range": (1.0, 1.0)}, "s_range"),
    ({"s_range": (0.0, np.inf)}, "s_range"),
    ({"kappa_range": (0.05, -0.05)}, "kappa_range"),
    ({"kappa_range": "wide"}, "kappa_range"),
    ({"reference": 0.0}, "reference must be a positive number"),
    ({"reference": "EI"}, "reference must be a positive number"),
    ({"fitted_range": (0.1,)}, "fitted_range"),
    ({"resolution": (1, 10)}, "resolution"),
    ({"resolution": (10.5, 10)}, "resolution"),
    ({"samples": {"a": (np.ones(3), np.ones(2))}}, r"samples\['a'\]"),
    ({"samples": 3.0}, "samples must be"),
    ({"samples": []}, "samples is empty"),
])
def test_bad_input_names_the_parameter(kwargs: dict[str, Any], match: str,
                                       tmp_path: Path) -> None:
    args: dict[str, Any] = {"law": psi, "s_range": (0.0, L), "kappa_range": (-0.05, 0.05),
                            "path": tmp_path / "psi.png", "resolution": (4, 4)}
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        law_heatmap_chart(**args)
    assert list(tmp_path.iterdir()) == []


def test_bad_path_is_refused_before_drawing(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="extension"):
        law_heatmap_chart(psi, (0.0, L), (-0.05, 0.05), tmp_path / "psi.txt")
    with pytest.raises(ValueError, match="does not exist"):
        law_heatmap_chart(psi, (0.0, L), (-0.05, 0.05), tmp_path / "missing" / "psi.png")
    assert list(tmp_path.iterdir()) == []


def test_lazy_export() -> None:
    assert "law_heatmap_chart" in rodlaw.viz.__all__
    assert rodlaw.viz.law_heatmap_chart is law_heatmap_chart
