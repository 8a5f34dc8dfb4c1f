"""Scientific tick labels of the charts: plain text labels, a mathtext offset."""

from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import ScalarFormatter

from rodlaw.viz import centerline_chart, law_chart
from rodlaw.viz.charts import _SciFormatter


def _labels(fmt, lo, hi):
    fig = Figure(dpi=50)
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    ax.plot([lo, hi], [lo, hi])
    ax.xaxis.set_major_formatter(fmt)
    fig.canvas.draw()
    return [t.get_text() for t in ax.get_xticklabels()], ax.xaxis.get_offset_text().get_text()


def test_labels_are_matplotlibs_without_the_mathtext_wrapper():
    for lo, hi in ((-0.09, 0.09), (0.0, 1.5e-3), (-2.0e5, 3.0e5), (0.0, 30.0)):
        ref = ScalarFormatter(useMathText=True)
        ref.set_scientific(True)
        ref.set_powerlimits((-3, 4))
        want, want_offset = _labels(ref, lo, hi)
        got, offset = _labels(_SciFormatter((-3, 4)), lo, hi)
        assert offset == want_offset  # the "x10^n" stays mathtext
        assert all("$" not in g for g in got)
        assert got == [w.removeprefix("$\\mathdefault{").removesuffix("}$") for w in want]


def test_charts_use_it_for_their_scientific_axes():
    k = np.linspace(-0.1, 0.1, 21)
    fig = law_chart((k, 1.25 * k))
    for ax in fig.axes:
        assert isinstance(ax.yaxis.get_major_formatter(), _SciFormatter)
    s = np.linspace(0.0, 30.0, 31)
    pts = np.column_stack([s, 1e-3 * s**2, np.zeros_like(s)])
    fig = centerline_chart((s, pts), {"rod": (s, pts * [1.0, 1.01, 1.0])})
    assert isinstance(fig.axes[1].yaxis.get_major_formatter(), _SciFormatter)
