"""stiffness_profile_chart: EI(s) per cell as steps, bands, the reference and the section law
per cut; the numbers behind the lines; bad inputs and paths refused before drawing."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from matplotlib.collections import PolyCollection

import rodlaw.viz
from rodlaw.viz.charts import stiffness_profile_chart

S = np.arange(6) + 0.5  # midpoints of 6 unit cells
EI = np.array([1.0, 1.5, 1.5, 1.0, 1.0, 1.5])


def by_gid(items: list[Any], gid: str) -> list[Any]:
    return [a for a in items if a.get_gid() == gid]


def profiles() -> dict[str, Any]:
    band = np.column_stack([0.95 * EI, 1.05 * EI])
    return {"field": {"s": S, "EI": EI, "band": band},
            "uniform": {"s": S, "EI": np.full(6, 1.25), "band": [[1.25, 1.25]] * 6}}


def test_steps_bands_reference_and_cuts(tmp_path: Path) -> None:
    path = tmp_path / "ei.png"
    cuts = {"s": np.arange(1.0, 6.0), "EI": np.full(5, 1.2)}
    fig = stiffness_profile_chart(profiles(), reference=(S, EI), section_law=cuts,
                                  selected="field", path=path, title="EI(s)")
    assert path.is_file() and path.stat().st_size > 1000
    ax = fig.axes[0]
    lines = by_gid(ax.get_lines(), "profile")
    assert [ln.get_label() for ln in lines] == ["field (selected)", "uniform"]
    x, y = lines[0].get_data()
    # a step per cell: from edge i to edge i + 1 at the cell's EI (edges 0, 1, ..., 6)
    np.testing.assert_allclose(x, np.repeat(np.arange(7.0), 2)[1:-1], atol=1e-12)
    np.testing.assert_array_equal(y, np.repeat(EI, 2))
    assert lines[0].get_linewidth() > lines[1].get_linewidth()  # the selected one stands out
    # one band only: a band of zero width (a homogeneous law) is not shaded
    bands = by_gid(ax.collections, "band")
    assert len(bands) == 1 and isinstance(bands[0], PolyCollection)
    verts = bands[0].get_paths()[0].vertices
    assert verts[:, 1].min() == pytest.approx(0.95 * EI.min())
    assert verts[:, 1].max() == pytest.approx(1.05 * EI.max())
    (ref,) = by_gid(ax.get_lines(), "reference")
    assert ref.get_linestyle() == "--"
    np.testing.assert_array_equal(ref.get_ydata(), y)  # the same profile as "field"
    (dots,) = by_gid(ax.get_lines(), "section_law")
    np.testing.assert_array_equal(dots.get_xdata(), cuts["s"])


def test_wide_bands_are_clipped_and_said() -> None:
    wide = {"field": {"s": S, "EI": EI, "band": np.column_stack([0.01 * EI, 100 * EI])}}
    fig = stiffness_profile_chart(wide)
    ax = fig.axes[0]
    lo, hi = ax.get_ylim()
    assert lo > 0.5 and hi < 2.0  # the axes follow the EI values, not the band
    assert any("clipped" in t.get_text() for t in ax.texts)


@pytest.mark.parametrize(("bad", "match"), [
    ({}, "non-empty"),
    ({"a": {"s": S, "EI": EI[:-1]}}, "same length"),
    ({"a": {"s": S[::-1], "EI": EI}}, "increasing"),
    ({"a": {"s": S, "EI": EI, "band": np.column_stack([EI, 0.9 * EI])}}, "lo <= hi"),
    ({"a": {"s": S, "EI": np.where(EI > 1.2, np.nan, EI)}}, "finite"),
])
def test_bad_profiles_are_value_errors(bad: dict[str, Any], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        stiffness_profile_chart(bad)


def test_bad_path_is_refused_before_drawing(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="extension"):
        stiffness_profile_chart(profiles(), path=tmp_path / "ei.txt")
    with pytest.raises(ValueError, match="does not exist"):
        stiffness_profile_chart(profiles(), path=tmp_path / "missing" / "ei.png")
    assert list(tmp_path.iterdir()) == []


def test_lazy_export() -> None:
    assert "stiffness_profile_chart" in rodlaw.viz.__all__
    assert rodlaw.viz.stiffness_profile_chart is stiffness_profile_chart
