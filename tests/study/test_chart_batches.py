"""The chart helper draws a batch of charts side by side (forked children), and says which
one failed."""

from __future__ import annotations

import os

import numpy as np
import pytest

from rodlaw.study.chart_helper import ChartWorker

pytestmark = pytest.mark.skipif(not hasattr(os, "fork") or (os.cpu_count() or 1) < 2,
                                reason="batches are drawn side by side only with os.fork and "
                                       "two or more cores")


def _centerline_job(path):
    s = np.linspace(0.0, 10.0, 11)
    pts = np.column_stack([s, 0.01 * s**2, np.zeros_like(s)])
    return ("centerline", {"lattice_stations": (s, pts),
                           "rod_solutions": {"a": (s, pts * [1.0, 1.01, 1.0])},
                           "path": str(path)})


def test_a_batch_is_drawn_whole(tmp_path, monkeypatch):
    monkeypatch.delenv("RODLAW_CHARTS_IN_PROCESS", raising=False)
    worker = ChartWorker()
    assert worker.proc is not None
    paths = [tmp_path / f"c{i}.png" for i in range(3)]
    worker.submit([_centerline_job(paths[0]), _centerline_job(paths[1])])
    worker.submit([_centerline_job(paths[2])])
    assert sorted(worker.wait()) == sorted(str(p) for p in paths)
    for p in paths:
        assert p.stat().st_size > 0


def test_a_failed_chart_of_a_batch_is_named(tmp_path, monkeypatch):
    monkeypatch.delenv("RODLAW_CHARTS_IN_PROCESS", raising=False)
    worker = ChartWorker()
    worker.submit([_centerline_job(tmp_path / "ok.png"), _centerline_job(tmp_path / "c.bmp")])
    with pytest.raises(RuntimeError, match=r"drawing the charts failed.*c\.bmp"):
        worker.wait()
