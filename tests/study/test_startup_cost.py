"""What the cold start of ``rodlaw study`` must not pay for (issue 14's regression).

Each check runs in a fresh interpreter, where ``sys.modules`` shows what was imported.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest


def _run(code: str) -> str:
    proc = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc.stdout.strip().splitlines()[-1]


def test_chart_helper_draws_the_study_charts_without_scipy(tmp_path):
    """The helper process imports matplotlib only: the study's rods are solved at the lattice's
    stations, so the centerline chart needs no interpolation (scipy loads only where one
    does)."""
    out = _run(f"""
        import sys
        import numpy as np
        from rodlaw.study.chart_helper import _warm_up, draw
        _warm_up()
        s = np.linspace(0.0, 10.0, 11)
        lattice = np.column_stack([s, 0.01 * s**2, np.zeros_like(s)])
        rod = np.column_stack([s, 0.0101 * s**2, np.zeros_like(s)])
        files = draw([("centerline", {{"lattice_stations": (s, lattice),
                                       "rod_solutions": {{"a": (s, rod)}},
                                       "path": r"{tmp_path / 'c.png'}"}})], clear=False)
        print(len(files), "scipy" in sys.modules)
        """)
    assert out == "1 False"
    assert (tmp_path / "c.png").stat().st_size > 0


def test_single_load_folds_do_not_import_model_selection():
    """Blocks along s (one load case) need no scikit-learn splitter; grouped folds load it."""
    out = _run("""
        import sys
        import numpy as np
        from rodlaw.estimators.selection import make_folds
        make_folds(12, cv=3, s=np.arange(12.0))
        before = "sklearn.model_selection" in sys.modules
        make_folds(12, cv=3, groups=np.repeat([0, 1, 2], 4))
        print(before, "sklearn.model_selection" in sys.modules)
        """)
    assert out == "False True"


def test_grouped_folds_are_scikit_learns():
    from sklearn.model_selection import GroupKFold, LeaveOneGroupOut

    from rodlaw.estimators.selection import make_folds

    groups = np.repeat([3, 1, 2, 0, 4], [2, 5, 3, 4, 1])
    n = groups.size
    for cv, splitter in ((5, LeaveOneGroupOut()), (3, GroupKFold(n_splits=3))):
        ours = make_folds(n, cv=cv, groups=groups).splits
        ref = list(splitter.split(np.zeros(n), groups=groups))
        assert len(ours) == len(ref)
        for (tr, te), (rtr, rte) in zip(ours, ref, strict=True):
            np.testing.assert_array_equal(tr, rtr)
            np.testing.assert_array_equal(te, rte)


def test_the_study_computes_with_one_blas_thread():
    threadpoolctl = pytest.importorskip("threadpoolctl")
    from rodlaw.study.pipeline import _one_blas_thread

    def blas_threads() -> list[int]:
        return [i["num_threads"] for i in threadpoolctl.threadpool_info()
                if i["user_api"] == "blas"]

    before = blas_threads()
    with _one_blas_thread():
        inside = blas_threads()
    assert inside and all(n == 1 for n in inside)
    assert blas_threads() == before


def _centerline_job(path):
    s = np.linspace(0.0, 10.0, 11)
    pts = np.column_stack([s, 0.01 * s**2, np.zeros_like(s)])
    return ("centerline", {"lattice_stations": (s, pts),
                           "rod_solutions": {"a": (s, pts * [1.0, 1.01, 1.0])},
                           "path": str(path)})


def test_chart_helper_process_replies_then_exits(tmp_path, monkeypatch):
    """The helper draws, replies and ends its process at once; a failed chart is an error."""
    from rodlaw.study.chart_helper import ChartWorker

    monkeypatch.delenv("RODLAW_CHARTS_IN_PROCESS", raising=False)
    worker = ChartWorker()
    proc = worker.proc
    assert proc is not None
    worker.submit([_centerline_job(tmp_path / "c.png")])
    assert worker.wait() == [str(tmp_path / "c.png")]
    assert proc.returncode == 0 and worker.info["draw_seconds"] > 0
    assert (tmp_path / "c.png").stat().st_size > 0

    failing = ChartWorker()
    failing.submit([_centerline_job(tmp_path / "c.bmp")])  # unsupported extension
    with pytest.raises(RuntimeError, match="drawing the charts failed"):
        failing.wait()
