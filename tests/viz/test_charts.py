"""Charts (matplotlib, Agg): files written whole, the right artists, the numbers behind them."""

from __future__ import annotations

import os
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from matplotlib.collections import PathCollection, PolyCollection
from matplotlib.figure import Figure

from rodlaw.viz import charts
from rodlaw.viz.charts import (
    centerline_chart,
    centerline_error,
    law_chart,
    pareto_front,
    speed_accuracy_chart,
)


# --------------------------------------------------------------------------- helpers
def check_png(path: Path, size: tuple[int, int], dpi: float) -> float:
    """A valid PNG of ``size`` pixels at ``dpi`` that is not blank; returns the inked fraction."""
    from PIL import Image

    assert path.is_file() and path.stat().st_size > 1000
    with Image.open(path) as im:
        assert im.format == "PNG"
        assert im.size == size
        assert im.info["dpi"] == pytest.approx((dpi, dpi), abs=0.5)
        rgb = np.asarray(im.convert("RGB"), dtype=float)
    inked = float(np.mean(np.any(rgb < 235, axis=2)))
    assert 0.02 < inked < 0.6, inked
    return inked


def by_gid(items: list[Any], gid: str) -> list[Any]:
    return [a for a in items if a.get_gid() == gid]


def arc(radius: float, s: np.ndarray, plane: str = "xy") -> np.ndarray:
    """A circular arc of the given radius from the origin along +x, bending into +y (or +z)."""
    p = np.zeros((s.size, 3))
    p[:, 0] = radius * np.sin(s / radius)
    p[:, 1 if plane == "xy" else 2] = radius * (1 - np.cos(s / radius))
    return p


@pytest.fixture(scope="module")
def fitted() -> dict[str, Any]:
    """Two load cases of a mildly stiffening law with noise, and two fitted estimators."""
    from rodlaw.estimators import create, from_samples
    from rodlaw.rod import LawSamples

    rng = np.random.default_rng(1)
    s = np.linspace(0.0, 30.0, 31)
    w = np.full(31, 1.0)

    def truth(k: np.ndarray) -> np.ndarray:
        return 1.25 * k + 40.0 * k**3

    cases = []
    for kmax in (0.04, 0.07):
        k = kmax * (1 - s / 30.0)
        cases.append(LawSamples(s=s, kappa=k, moment=truth(k) + 2e-4 * rng.standard_normal(31),
                                weight=w))
    X, y, sw, groups, ss = from_samples(cases)
    ests = {name: create(name).fit(X, y, sample_weight=sw, groups=groups, s=ss)
            for name in ("polynomial", "sinusoidal")}
    return {"cases": cases, "ests": ests, "truth": truth}


# --------------------------------------------------------------------------- Pareto front
def test_pareto_front_hand_made_cases() -> None:
    assert pareto_front([1.0, 2.0, 3.0, 2.0], [3.0, 1.0, 0.5, 2.0]).tolist() == [
        True, True, True, False]
    assert pareto_front([5.0], [1.0]).tolist() == [True]  # a single point
    assert pareto_front([], []).tolist() == []
    # exact duplicates do not dominate each other; a dominated duplicate pair stays dominated
    assert pareto_front([1, 1, 2, 2], [1, 1, 0.5, 0.5]).tolist() == [True] * 4
    assert pareto_front([1, 1, 0.5], [1, 1, 0.5]).tolist() == [False, False, True]
    # ties in one coordinate: equally fast but less accurate, or as accurate but slower
    assert pareto_front([1, 1], [1, 2]).tolist() == [True, False]
    assert pareto_front([1, 2], [1, 1]).tolist() == [True, False]
    # a point that is slower and less accurate than one, but not than another
    assert pareto_front([1, 3, 2], [5, 1, 2]).tolist() == [True, True, True]
    assert pareto_front([1, 3, 2], [5, 3, 2]).tolist() == [True, False, True]
    # an error of 0 and an infinite error are ordinary values
    assert pareto_front([1, 2, 3], [np.inf, 0.0, 0.0]).tolist() == [True, True, False]


def test_pareto_front_matches_the_definition_with_many_ties() -> None:
    rng = np.random.default_rng(0)
    for n in (1, 2, 7, 60):
        t = rng.integers(0, 4, n).astype(float)
        e = rng.integers(0, 4, n).astype(float)
        le = (t[None, :] <= t[:, None]) & (e[None, :] <= e[:, None])
        lt = (t[None, :] < t[:, None]) | (e[None, :] < e[:, None])
        brute = ~np.any(le & lt, axis=1)  # row i: does any j dominate i?
        assert pareto_front(t, e).tolist() == brute.tolist()


@pytest.mark.parametrize(("times", "errors", "match"), [
    ([1.0, 2.0], [1.0], "same length"),
    ([[1.0, 2.0]], [[1.0, 2.0]], "1-D"),
    ([1.0, np.nan], [1.0, 2.0], "NaN"),
])
def test_pareto_front_bad_input(times: Any, errors: Any, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        pareto_front(times, errors)


# --------------------------------------------------------------------------- law chart
def test_law_chart_series_and_png(fitted: dict[str, Any], tmp_path: Path) -> None:
    out = tmp_path / "law.png"
    fig = law_chart(fitted["cases"], fitted["ests"], true_law=fitted["truth"], path=out,
                    figsize=(6.0, 5.0), dpi=100)
    assert isinstance(fig, Figure)
    check_png(out, (600, 500), 100)
    ax, axd = fig.axes
    for a in (ax, axd):
        assert len(by_gid(a.lines, "estimator")) == 2
        assert len(by_gid(a.lines, "extension")) == 2
        assert len(by_gid(a.lines, "true-law")) == 1
        bands = by_gid(a.collections, "band")
        assert len(bands) == 2 and all(isinstance(b, PolyCollection) for b in bands)
        samples = by_gid(a.collections, "samples")
        assert len(samples) == 2 and all(isinstance(c, PathCollection) for c in samples)
        assert [len(c.get_offsets()) for c in samples] == [31, 31]
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any(t.startswith("polynomial: degree=") for t in legend)
    assert any(t.startswith("sinusoidal: n_terms=") for t in legend)
    assert "true law" in legend and "95% confidence band" in legend


def test_law_chart_curves_are_the_estimators(fitted: dict[str, Any]) -> None:
    fig = law_chart(fitted["cases"], fitted["ests"], true_law=fitted["truth"])
    ax, axd = fig.axes
    for j, est in enumerate(fitted["ests"].values()):
        lo, hi = est.domain_
        solid = by_gid(ax.lines, "estimator")[j]
        x, y = solid.get_xdata(), solid.get_ydata()
        assert x.min() == pytest.approx(lo) and x.max() == pytest.approx(hi)
        np.testing.assert_allclose(y, est.predict(x), rtol=1e-12, atol=1e-15)
        ext = by_gid(ax.lines, "extension")[j]
        xe = ext.get_xdata()[np.isfinite(ext.get_xdata())]
        assert np.all((xe <= lo + 1e-12) | (xe >= hi - 1e-12)) and xe.min() < lo < hi < xe.max()
        dev = by_gid(axd.lines, "estimator")[j]  # deviation from the true law
        np.testing.assert_allclose(dev.get_ydata(), est.predict(x) - fitted["truth"](x),
                                   atol=1e-14)
        band = by_gid(ax.collections, "band")[j].get_paths()[0].vertices
        inside = (band[:, 0] > lo) & (band[:, 0] < hi)
        lower, upper = est.predict_band(band[inside, 0])
        assert np.all(np.isclose(band[inside, 1], lower) | np.isclose(band[inside, 1], upper))


def test_law_chart_pairs_no_band_no_deviation(tmp_path: Path) -> None:
    k = np.linspace(0.0, 0.05, 20)
    fig = law_chart((k, 1.25 * k), band=False, deviation=False, path=tmp_path / "law.svg")
    assert len(fig.axes) == 1
    assert len(by_gid(fig.axes[0].collections, "samples")) == 1
    assert not by_gid(fig.axes[0].collections, "band")
    assert "<svg" in (tmp_path / "law.svg").read_text()[:500]
    fig = law_chart({"a": (k, k), "b": (k, 2 * k), "c": (k, 3 * k)}, path=tmp_path / "law.pdf")
    assert len(by_gid(fig.axes[0].collections, "samples")) == 3
    assert (tmp_path / "law.pdf").read_bytes()[:5] == b"%PDF-"


@pytest.mark.parametrize(("samples", "match"), [
    ([], "samples is empty"),
    ((np.empty(0), np.empty(0)), "empty"),
    ((np.arange(3.0), np.arange(4.0)), "same length"),
    ([(np.arange(3.0), np.arange(3.0)), "nonsense"], r"samples\[1\]"),
    ((np.array([0.0, np.nan]), np.zeros(2)), "finite"),
])
def test_law_chart_bad_samples(samples: Any, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        law_chart(samples)


def test_law_chart_bad_estimators(fitted: dict[str, Any]) -> None:
    from rodlaw.estimators import create

    with pytest.raises(ValueError, match=r"estimators\['polynomial'\] could not predict"):
        law_chart(fitted["cases"], [create("polynomial")])
    with pytest.raises(ValueError, match="no predict"):
        law_chart(fitted["cases"], {"x": object()})
    with pytest.raises(ValueError, match="level"):
        law_chart(fitted["cases"], level=1.5)


# --------------------------------------------------------------------------- centerline chart
@pytest.fixture(scope="module")
def paper_case() -> dict[str, Any]:
    from rodlaw.lattice import Lattice, TipLoad, solve_static
    from rodlaw.rod import LinearLaw, Rod, solve_forward

    force, moment = (-0.001, 0.003, 0.0), (0.0, 0.0, 0.01)
    eq = solve_static(Lattice.cantilever(cells=30, section=(2, 2)),
                      TipLoad(force=force, moment=moment))
    s, pts = eq.centerline()
    rods = {ei: Rod(30.0, (LinearLaw(ei), LinearLaw(ei))) for ei in (1.2, 1.25, 1.3)}
    on_stations = {ei: solve_forward(r, force=force, moment=moment, stations=s)
                   for ei, r in rods.items()}
    fine = {ei: solve_forward(r, force=force, moment=moment) for ei, r in rods.items()}
    return {"eq": eq, "s": s, "pts": pts, "on_stations": on_stations, "fine": fine}


def test_centerline_chart_errors_equal_an_independent_computation(
        paper_case: dict[str, Any], tmp_path: Path) -> None:
    s, pts = paper_case["s"], paper_case["pts"]
    sols = {f"EI={ei}": sol for ei, sol in paper_case["on_stations"].items()}
    out = tmp_path / "centerline.png"
    fig = centerline_chart(paper_case["eq"], sols, path=out, figsize=(7.0, 6.0), dpi=80)
    check_png(out, (560, 480), 80)
    ax, axe = fig.axes
    assert len(by_gid(ax.lines, "rod")) == 3 and len(by_gid(ax.lines, "stations")) == 1
    assert ax.get_xlabel().startswith("x") and ax.get_ylabel().startswith("y")
    (tip,) = ax.child_axes  # the magnified tip view, around the lattice's tip station
    (x0, x1), (y0, y1) = tip.get_xlim(), tip.get_ylim()
    assert x0 < pts[-1, 0] < x1 and y0 < pts[-1, 1] < y1 and x1 - x0 < 0.1 * 30.0
    lines = by_gid(axe.lines, "error")
    assert len(lines) == 3
    legend = [t.get_text() for t in axe.get_legend().get_texts()]
    for line, text, sol in zip(lines, legend, sols.values(), strict=True):
        # the rod was solved at the lattice's stations: e_i = |c_i - r_i| / L directly
        e = np.sqrt(np.sum((pts - sol.positions) ** 2, axis=1)) / 30.0
        np.testing.assert_array_equal(line.get_xdata(), s)
        np.testing.assert_allclose(line.get_ydata(), e, rtol=1e-12, atol=1e-15)
        assert f"RMS {np.sqrt(np.mean(e**2)):.2e}" in text and f"max {e.max():.2e}" in text
    # the same prediction on a finer grid of its own, interpolated at the stations
    fine = paper_case["fine"][1.25]
    _, e2 = centerline_error((s, pts), fine)
    e_ref = np.linalg.norm(pts - paper_case["on_stations"][1.25].positions, axis=1) / 30.0
    np.testing.assert_allclose(e2, e_ref, atol=1e-8)
    assert e_ref.max() > 1e-4  # the comparison is not trivially zero


def test_centerline_error_on_an_arc_with_a_known_offset() -> None:
    L, R = 30.0, 40.0
    s_rod = np.linspace(0.0, L, 201)
    rod = SimpleNamespace(s=s_rod, positions=arc(R, s_rod, "xz"))
    s = np.linspace(0.0, L, 31)
    offset = 0.02 * np.sin(np.pi * s / L)  # out of the plane, along y
    pts = arc(R, s, "xz") + offset[:, None] * np.array([0.0, 1.0, 0.0])
    got_s, e = centerline_error((s, pts), rod)
    np.testing.assert_array_equal(got_s, s)
    np.testing.assert_allclose(e, offset / L, atol=1e-9)
    # points only: stations equally spaced over the rod's length
    np.testing.assert_allclose(centerline_error(pts, rod)[1], offset / L, atol=1e-9)
    fig = centerline_chart((s, pts), [rod, (s_rod, arc(R, s_rod, "xz"))])
    assert fig.axes[0].get_ylabel().startswith("z")  # the bending plane is x-z
    assert [line.get_label() for line in by_gid(fig.axes[0].lines, "rod")] == ["rod 1", "rod 2"]


def test_centerline_chart_bands(paper_case: dict[str, Any], tmp_path: Path) -> None:
    sols = paper_case["on_stations"]
    fig = centerline_chart(paper_case["eq"], sols[1.25], band=(sols[1.2], sols[1.3]))
    (band,) = by_gid(fig.axes[0].collections, "band")
    assert isinstance(band, PolyCollection)
    verts = band.get_paths()[0].vertices
    assert len(verts) >= 2 * 31
    env = np.stack([sols[1.2].positions[:, :2], sols[1.3].positions[:, :2]], axis=1)
    # the error panel shows the band's half-width about the prediction
    (half,) = by_gid(fig.axes[1].collections, "band")
    top = half.get_paths()[0].vertices[:, 1].max()
    expected = max(np.linalg.norm(sols[ei].positions - sols[1.25].positions, axis=1).max()
                   for ei in (1.2, 1.3)) / 30.0
    assert top == pytest.approx(expected, rel=1e-9)
    fig = centerline_chart(paper_case["eq"], sols[1.25], band=env, plane="xy", inset=False)
    assert len(by_gid(fig.axes[0].collections, "band")) == 1
    assert not by_gid(fig.axes[1].collections, "band") and not fig.axes[0].child_axes
    with pytest.raises(ValueError, match=r"shape \(n, 2, 2\)"):
        centerline_chart(paper_case["eq"], sols[1.25], band=np.zeros((31, 3, 2)))
    with pytest.raises(ValueError, match="band must be"):
        centerline_chart(paper_case["eq"], sols[1.25], band="wide")


def test_centerline_chart_bad_input(paper_case: dict[str, Any]) -> None:
    s, pts = paper_case["s"], paper_case["pts"]
    sol = paper_case["on_stations"][1.25]
    short = SimpleNamespace(s=sol.s[:10], positions=sol.positions[:10])
    with pytest.raises(ValueError, match="rod_solutions is empty"):
        centerline_chart((s, pts), [])
    with pytest.raises(ValueError, match=r"rod_solutions\['short'\] covers s"):
        centerline_chart((s, pts), {"short": short})
    with pytest.raises(ValueError, match=r"s has shape \(30,\)"):
        centerline_chart((s[:-1], pts), sol)
    with pytest.raises(ValueError, match=r"shape \(n, 3\)"):
        centerline_chart(np.zeros((31, 4)), sol)
    with pytest.raises(ValueError, match="positions"):
        centerline_chart((s, pts), SimpleNamespace(s=sol.s, positions=sol.positions[:, :2]))
    with pytest.raises(ValueError, match="plane"):
        centerline_chart((s, pts), sol, plane="xw")


# --------------------------------------------------------------------------- speed vs accuracy
def sweep_rows() -> list[dict[str, Any]]:
    rows = []
    for method, t0, e0 in (("fast", 1e-3, 1e-4), ("slow", 1e-2, 1e-6)):
        for i, rtol in enumerate((1e-6, 1e-8, 1e-10)):
            t = t0 * (1 + i)
            rows.append({"method": method, "case": "a", "rtol": rtol,
                         "times": [t, 0.9 * t, 1.3 * t], "err": e0 / 10**i})
    return rows


def test_speed_accuracy_chart_series_and_front(tmp_path: Path) -> None:
    rows = sweep_rows()
    out = tmp_path / "speed.png"
    fig = speed_accuracy_chart(rows, error_key="err", annotate_key="rtol", path=out,
                               figsize=(8.0, 5.0), dpi=90)
    check_png(out, (720, 450), 90)
    (ax,) = fig.axes
    assert ax.get_xscale() == "log" and ax.get_yscale() == "log"
    series = by_gid(ax.lines, "series")
    assert [line.get_label() for line in series] == ["fast", "slow"]
    np.testing.assert_allclose(series[0].get_xdata(), [1e-3, 2e-3, 3e-3])  # medians
    np.testing.assert_allclose(series[1].get_ydata(), [1e-6, 1e-7, 1e-8])
    t = np.array([np.median(r["times"]) for r in rows])
    e = np.array([r["err"] for r in rows])
    (rings,) = by_gid(ax.collections, "pareto")
    np.testing.assert_allclose(rings.get_offsets(), np.column_stack([t, e])[pareto_front(t, e)])
    # slow's first point (1e-2 s, 1e-6) ties fast's last in error but is slower: dominated
    assert len(rings.get_offsets()) == 5
    assert [1e-2, 1e-6] not in rings.get_offsets().tolist()
    assert len(by_gid(ax.lines, "pareto-step")) == 1
    assert {"1e-06", "1e-08", "1e-10"} <= {a.get_text() for a in ax.texts}


def test_speed_accuracy_chart_groups_time_keys_and_zero_errors() -> None:
    rows = [
        {"name": "a", "case": "small", "median_s": 1e-3, "min_s": 9e-4, "max_s": 2e-3, "e": 1e-3},
        {"name": "b", "case": "small", "median_s": 2e-3, "min_s": 2e-3, "max_s": 2e-3, "e": 1e-5},
        {"name": "a", "case": "big", "median_s": 1.0, "min_s": 0.9, "max_s": 1.1, "e": 0.0},
        {"name": "b", "case": "big", "median_s": 2.0, "min_s": 2.0, "max_s": 2.1, "e": 1e-4},
        {"name": "c", "case": "big", "median_s": 0.5, "min_s": 0.5, "max_s": 0.5, "e": np.nan},
    ]
    fig = speed_accuracy_chart(rows, error_key="e", time_key=("median_s", "min_s", "max_s"),
                               label_key="name", group_key="case")
    (ax,) = fig.axes
    assert len(by_gid(ax.lines, "series")) == 4  # (a, b) x (small, big); c has no finite error
    assert len(fig.legends) == 2  # methods, cases
    (rings,) = by_gid(ax.collections, "pareto")
    # fronts per case: small -> a, b; big -> a (error 0 beats b, which is slower)
    assert len(rings.get_offsets()) == 3
    assert len(by_gid(ax.lines, "pareto-step")) == 2
    (zero,) = by_gid(ax.collections, "zero-error")
    assert zero.get_offsets()[0, 1] == pytest.approx(1e-6)  # a tenth of the smallest error
    assert any("not shown" in t.get_text() for t in ax.texts)


def test_speed_accuracy_chart_label_callable_and_scalar_times() -> None:
    rows = [{"m": "x", "k": 1, "t": 0.1, "e": 1.0}, {"m": "x", "k": 2, "t": 0.2, "e": 0.5}]
    fig = speed_accuracy_chart(rows, error_key="e", time_key="t",
                               label_key=lambda r: f"{r['m']}{r['k']}", connect=False)
    assert [line.get_label() for line in by_gid(fig.axes[0].lines, "series")] == ["x1", "x2"]
    fig = speed_accuracy_chart(rows, error_key="e", time_key="t", label_key=("m", "k"))
    assert by_gid(fig.axes[0].lines, "series")[0].get_label() == "x, 1"


@pytest.mark.parametrize(("rows", "kwargs", "match"), [
    ([], {}, "rows is empty"),
    ({"a": 1}, {}, "sequence of mappings"),
    ([{"method": "m", "times": [1.0]}], {}, "error_key 'err' is not a key of rows"),
    ([{"method": "m", "err": 1.0}], {}, "time_key 'times' is not a key of rows"),
    ([{"times": [1.0], "err": 1.0}], {}, "label_key 'method'"),
    ([{"method": "m", "times": [], "err": 1.0}], {}, "empty"),
    ([{"method": "m", "times": [1.0], "err": "big"}], {}, "not a number"),
    ([{"method": "m", "times": [1.0], "err": np.nan}], {}, "no row"),
    ([{"method": "m", "times": [1.0], "err": 1.0}], {"group_key": "case"}, "group_key"),
    ([{"method": "m", "times": [1.0], "err": 1.0}], {"annotate_key": "rtol"}, "annotate_key"),
])
def test_speed_accuracy_chart_bad_input(rows: Any, kwargs: dict[str, Any], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        speed_accuracy_chart(rows, error_key="err", **kwargs)


# --------------------------------------------------------------------------- files
def test_bad_paths_are_named_before_drawing(tmp_path: Path) -> None:
    rows = sweep_rows()
    (tmp_path / "file.txt").write_text("x")
    cases = [
        (tmp_path / "chart.jpg", "unsupported extension"),
        (tmp_path / "missing" / "chart.png", "does not exist"),
        (tmp_path / "file.txt" / "chart.png", "does not exist"),
    ]
    (tmp_path / "dir.png").mkdir()
    cases.append((tmp_path / "dir.png", "is a folder"))
    for path, match in cases:
        with pytest.raises(ValueError, match=match) as info:
            speed_accuracy_chart(rows, error_key="err", path=path)
        assert str(path) in str(info.value)
    k = np.linspace(0, 1, 5)
    with pytest.raises(ValueError, match="unsupported extension"):
        law_chart((k, k), path=tmp_path / "law.gif")


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0,
                    reason="needs a non-root POSIX user for folder permissions")
def test_unwritable_folder(tmp_path: Path) -> None:
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        with pytest.raises(ValueError, match="not writable"):
            speed_accuracy_chart(sweep_rows(), error_key="err", path=ro / "x.png")
    finally:
        ro.chmod(0o700)


def test_unwritable_folder_as_seen_by_access(tmp_path: Path,
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(charts.os, "access", lambda *a, **k: False)
    with pytest.raises(ValueError, match=r"folder .* is not writable"):
        centerline_chart(np.zeros((3, 3)), (np.arange(3.0), np.zeros((3, 3))),
                         path=tmp_path / "x.png")
    assert not list(tmp_path.iterdir())


def test_write_is_atomic(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "speed.png"
    out.write_bytes(b"previous")

    def broken(self: Figure, fh: Any, **kwargs: Any) -> None:
        fh.write(b"partial")
        raise OSError("disk full")

    monkeypatch.setattr(Figure, "savefig", broken)
    with pytest.raises(ValueError, match="could not be written: disk full"):
        speed_accuracy_chart(sweep_rows(), error_key="err", path=out)
    assert out.read_bytes() == b"previous"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["speed.png"]  # no temporary left


def test_public_names_resolve_lazily() -> None:
    import rodlaw.viz

    for name in ("law_chart", "centerline_chart", "speed_accuracy_chart", "pareto_front"):
        assert getattr(rodlaw.viz, name) is getattr(charts, name)


def test_save_figure_is_atomic_and_checks_the_folder(tmp_path: Path) -> None:
    from matplotlib.figure import Figure

    from rodlaw.viz import save_figure

    fig = Figure(figsize=(2, 2))
    fig.subplots().plot([0, 1], [1, 0])
    out = save_figure(fig, tmp_path / "f.png", dpi=50)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in tmp_path.iterdir()] == ["f.png"]  # no temporary left
    with pytest.raises(ValueError, match="does not exist"):
        save_figure(fig, tmp_path / "missing" / "f.png")
