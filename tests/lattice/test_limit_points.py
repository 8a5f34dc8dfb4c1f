"""A failed arc-length path reports the limit points it passed and says what to change.

The softening lattice: 10 cells, 2 x 2, CubicSpring(-200) on every spring, under a dead pure
tip moment about a2. Its section law peaks at M* = 0.07436 (kappa 0.0885; traced by
section_law_curve): no equilibrium on the path carries a larger moment, so a tip moment of
0.09 (load factor 1 = 1.21 M*) must fail, and the failure must name a limit point below load
factor 1, at about M* / 0.09.
"""

from __future__ import annotations

import numpy as np
import pytest

from rodlaw.lattice import (
    ArcLength,
    ConvergenceError,
    CubicSpring,
    Lattice,
    TipLoad,
    section_law_curve,
    solve_static,
)

M_TIP = 0.09


@pytest.fixture(scope="module")
def soft() -> Lattice:
    return Lattice.cantilever(cells=10, section=(2, 2), law=CubicSpring(-200.0))


@pytest.fixture(scope="module")
def peak(soft: Lattice) -> float:
    curve = section_law_curve(soft, moment_max=M_TIP)
    assert curve.limit_moment is not None
    return curve.limit_moment


@pytest.mark.parametrize("arc", [ArcLength(max_steps=150), ArcLength(min_length_ratio=0.1)],
                         ids=["max-steps", "arc-length-stalls"])
def test_failure_reports_the_limit_point(soft: Lattice, peak: float, arc: ArcLength) -> None:
    with pytest.raises(ConvergenceError) as info:
        solve_static(soft, TipLoad(moment=(0, 0, M_TIP)), method="arc-length", arc=arc)
    exc = info.value
    text = str(exc)
    part = exc.partial
    lps = part.info["limit_points"]
    lam_max = part.info["max_load_factor"]
    assert lps and all(isinstance(x, float) for x in lps)
    # the first limit point is the last converged point before the turn: just below the peak
    assert lps[0] * M_TIP < peak
    assert lps[0] * M_TIP == pytest.approx(peak, rel=0.01)
    assert lam_max * M_TIP == pytest.approx(peak, rel=0.01)
    assert lam_max * M_TIP <= peak * (1 + 1e-9)
    assert lam_max == pytest.approx(float(np.max(part.path_factors)), rel=1e-15)
    assert f"{lps[0]:.6g}" in text and "beyond the structure's limit load" in text
    assert "reduce the load" in text
    assert "--method arc-length" not in text and "method='arc-length'" not in text
    assert part.info["reason"] in text


def test_stall_without_a_limit_point_advises_more_steps() -> None:
    lat = Lattice.cantilever(cells=10, section=(2, 2))
    with pytest.raises(ConvergenceError) as info:
        solve_static(lat, TipLoad(moment=(0, 0, 0.05)), method="arc-length",
                     arc=ArcLength(max_steps=3))
    text = str(info.value)
    part = info.value.partial
    assert part.info["limit_points"] == []
    assert 0 < part.info["max_load_factor"] < 1
    assert "no limit point was passed" in text and "max_steps" in text
    assert "method='arc-length'" not in text
    # the same structure and load with enough steps converges
    assert solve_static(lat, TipLoad(moment=(0, 0, 0.05)), method="arc-length").converged


def test_newton_failure_still_suggests_arc_length(soft: Lattice) -> None:
    with pytest.raises(ConvergenceError, match="method='arc-length'"):
        solve_static(soft, TipLoad(moment=(0, 0, M_TIP)))


def test_stop_at_limit_ends_the_path_at_the_first_turn(soft: Lattice, peak: float) -> None:
    eq = solve_static(soft, TipLoad(moment=(0, 0, M_TIP)), method="arc-length",
                      arc=ArcLength(stop_at_limit=True, initial=0.05, max_length_ratio=1.0),
                      raise_on_failure=False)
    assert not eq.converged and eq.info["stopped_at_limit"] is True
    f = eq.path_factors
    assert np.all(np.diff(f[:-1]) > 0) and f[-1] < f[-2]  # rising, then one step down
    assert eq.info["limit_points"] == [float(f[-2])]
    assert f[-2] * M_TIP == pytest.approx(peak, rel=0.01)
    assert "first limit point" in eq.info["reason"]
    more = solve_static(soft, TipLoad(moment=(0, 0, M_TIP)), method="arc-length",
                        arc=ArcLength(stop_at_limit=True, initial=0.05, max_length_ratio=1.0,
                                      steps_past_limit=4), raise_on_failure=False)
    g = more.path_factors
    np.testing.assert_array_equal(g[:f.size - 1], f[:-1])  # the same path, 3 more steps
    assert g.size == f.size + 3 and np.all(g[f.size - 1:] < g[f.size - 2])  # below the top


def test_new_arc_length_options_are_validated() -> None:
    for bad in ({"max_length_ratio": 0.5}, {"max_length_ratio": float("nan")},
                {"stop_at_limit": 1}, {"steps_past_limit": 0}, {"steps_past_limit": 1.5}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            ArcLength(**bad)
