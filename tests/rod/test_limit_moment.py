"""The law's limit moment (the first maximum of |Q|) and the rod's MomentLimitError.

Closed forms: the cubic softening law ``Q = EI (k - k^3 / (3 k0^2))`` peaks at ``k = k0`` with
``Q = 2 EI k0 / 3``; a Gaussian-softened law ``Q = EI k exp(-k^2 / (2 k0^2))`` at ``k = k0`` with
``Q = EI k0 exp(-1/2)``. Under a pure tip moment every section carries it: below the peak the rod
is a circular arc of curvature ``Q^-1(M)`` on the rising branch; above it no equilibrium exists.
"""

from __future__ import annotations

import pickle

import numpy as np
import pytest
from scipy.optimize import brentq

from rodlaw.rod import (
    CollocationError,
    LinearLaw,
    MomentLimitError,
    NotInvertibleError,
    PiecewiseField,
    PiecewiseLaw,
    Rod,
    SeparableLaw,
    SplineField,
    TabulatedLaw,
    limit_moment,
    section_limits,
    solve_forward,
)

EI, K0, L = 1.25, 0.1, 30.0


class Cubic:
    """``Q = EI (k - k^3 / (3 k0^2))``: kinkable, no inverse."""

    def __init__(self, ei: float = EI, k0: float = K0) -> None:
        self.ei, self.k0 = ei, k0

    def moment(self, k):
        k = np.asarray(k, dtype=float)
        return self.ei * (k - k**3 / (3 * self.k0**2))

    def stiffness(self, k):
        k = np.asarray(k, dtype=float)
        return self.ei * (1 - k**2 / self.k0**2)

    def curvature(self, q):
        raise NotInvertibleError("the cubic softening law is not monotone")


class Stiffening(Cubic):
    """``Q = EI (k + k^3 / (3 k0^2))``: monotone, inverse by Newton."""

    def moment(self, k):
        k = np.asarray(k, dtype=float)
        return self.ei * (k + k**3 / (3 * self.k0**2))

    def stiffness(self, k):
        k = np.asarray(k, dtype=float)
        return self.ei * (1 + k**2 / self.k0**2)

    def curvature(self, q):
        q = np.asarray(q, dtype=float)
        k = q / self.ei
        for _ in range(80):
            k = k - (self.moment(k) - q) / self.stiffness(k)
        return k


PEAK = 2 * EI * K0 / 3


# ----------------------------------------------------------------------------- limit_moment
def test_cubic_law_peaks_at_two_thirds_ei_k0() -> None:
    lim = limit_moment(Cubic(), (-5 * K0, 5 * K0))
    assert lim is not None
    assert lim.positive == pytest.approx(PEAK, rel=1e-12)
    assert lim.kappa_positive == pytest.approx(K0, rel=1e-9)
    assert lim.negative == pytest.approx(-PEAK, rel=1e-12)
    assert lim.kappa_negative == pytest.approx(-K0, rel=1e-9)
    assert lim.smallest == pytest.approx(PEAK, rel=1e-12)
    assert lim.exceeded_by(1.01 * PEAK) and not lim.exceeded_by(0.99 * PEAK)
    assert lim.exceeded_by(-1.01 * PEAK) and lim.s_positive is None


def test_gaussian_softening_and_one_sided_ranges() -> None:
    # a table (PCHIP: C1, its stiffness is the table's) of Q = EI k exp(-k^2 / 2 k0^2)
    k = np.linspace(-0.2, 0.6, 1601)
    law = TabulatedLaw(k, EI * k * np.exp(-0.5 * (k / K0) ** 2))
    lim = limit_moment(law, (-0.2, 0.6))
    assert lim.positive == pytest.approx(EI * K0 * np.exp(-0.5), rel=1e-6)
    assert lim.kappa_positive == pytest.approx(K0, rel=1e-3)
    assert lim.negative == pytest.approx(-EI * K0 * np.exp(-0.5), rel=1e-6)
    # a range that stops before the peak: monotone there
    assert limit_moment(law, (-0.05, 0.05)) is None
    only = limit_moment(law, (0.0, 0.3))  # the positive branch only
    assert only.negative is None and only.positive == pytest.approx(lim.positive, rel=1e-9)


def test_monotone_laws_have_no_limit() -> None:
    assert limit_moment(LinearLaw(EI), (-1.0, 1.0)) is None
    assert limit_moment(Stiffening(), (-1.0, 1.0)) is None
    k = np.linspace(-1, 1, 201)
    assert limit_moment(TabulatedLaw(k, np.tanh(k / K0)), (-1.0, 1.0)) is None


def test_a_piecewise_law_takes_its_weakest_cell() -> None:
    # five cells, peaks 2/3 EI_i k0_i; the weakest (EI 1.0, k0 0.06) is cell 3 on [18, 24)
    ei = [1.25, 1.5, 1.25, 1.0, 1.25]
    k0 = [0.1, 0.1, 0.08, 0.06, 0.12]
    law = PiecewiseLaw.cells([Cubic(a, b) for a, b in zip(ei, k0, strict=True)], L)
    lim = limit_moment(law, (-1.0, 1.0))
    assert lim.positive == pytest.approx(2 * 1.0 * 0.06 / 3, rel=1e-12)
    assert lim.kappa_positive == pytest.approx(0.06, rel=1e-9)
    assert lim.s_positive == pytest.approx(18.0)
    assert lim.negative == pytest.approx(-lim.positive, rel=1e-12) and lim.s_negative == 18.0
    pos, neg = section_limits(law, np.array([1.0, 7.0, 13.0, 19.0, 29.0]), (-1.0, 1.0))
    want = [2 * a * b / 3 for a, b in zip(ei, k0, strict=True)]
    assert np.allclose(pos, want, rtol=1e-12) and np.allclose(neg, -np.array(want), rtol=1e-12)
    # a cell that is linear has no limit; the others still do
    mixed = PiecewiseLaw.cells([LinearLaw(1.0), Cubic()], L)
    pos, neg = section_limits(mixed, np.array([5.0, 25.0]), (-1.0, 1.0))
    assert np.isnan(pos[0]) and pos[1] == pytest.approx(PEAK, rel=1e-12)


def test_separable_laws_scale_the_limit_with_the_factor() -> None:
    field = PiecewiseField.cells([1.0, 0.7, 1.3], L)
    lim = limit_moment(SeparableLaw(field, Cubic()), (-1.0, 1.0))
    assert lim.positive == pytest.approx(0.7 * PEAK, rel=1e-12) and lim.s_positive == 10.0
    # a smooth factor 1 + 0.5 (s/L - 1/2)^2 - 0.2: its minimum 0.8 at s = L/2
    s = np.linspace(0, L, 7)
    spline = SplineField.from_values(s, 0.8 + 0.5 * (s / L - 0.5) ** 2)
    lim = limit_moment(SeparableLaw(spline, Cubic()), (-1.0, 1.0))
    assert lim.positive == pytest.approx(0.8 * PEAK, rel=1e-9)
    assert lim.s_positive == pytest.approx(L / 2, abs=1e-4 * L)


def test_bad_ranges_are_refused() -> None:
    with pytest.raises(ValueError, match="kappa_range is required"):
        limit_moment(Cubic())
    with pytest.raises(ValueError, match="kappa_lo < kappa_hi"):
        limit_moment(Cubic(), (1.0, -1.0))
    with pytest.raises(ValueError, match="points must be an int >= 5"):
        limit_moment(Cubic(), (-1.0, 1.0), points=3)


# ----------------------------------------------------------------------------- the rod
def _kinked_rod(law=None) -> Rod:
    return Rod(L, (LinearLaw(EI), Cubic() if law is None else law))


def test_pure_moment_below_the_peak_is_the_circular_arc_of_the_rising_branch() -> None:
    # every section carries M: curvature Q^-1(M) on the rising branch (brentq on [0, k0]),
    # a circle; collocation (spectral) matches it to 1e-10 L
    m = 0.95 * PEAK
    sol = solve_forward(_kinked_rod(), moment=(0, 0, m), stations=31)
    assert sol.method == "collocation"
    kappa = brentq(lambda k: float(Cubic().moment(k)) - m, 0.0, K0, xtol=1e-15)
    assert np.abs(sol.curvature[:, 1] - kappa).max() <= 1e-10 * kappa
    s = sol.s
    arc = np.stack([np.sin(kappa * s) / kappa, (1 - np.cos(kappa * s)) / kappa], axis=1)
    assert np.abs(sol.positions[:, :2] - arc).max() <= 1e-10 * L
    assert np.abs(sol.moment[:, 1] - m).max() <= 1e-12


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_pure_moment_above_the_peak_raises_moment_limit_error(sign: float) -> None:
    m = sign * 1.05 * PEAK
    with pytest.raises(MomentLimitError, match="exceeds the law's limit moment") as info:
        solve_forward(_kinked_rod(), moment=(0, 0, m))
    e = info.value
    assert isinstance(e, CollocationError) and isinstance(e, RuntimeError)  # callers catch it
    assert e.limit_moment == pytest.approx(sign * PEAK, rel=1e-9)
    assert e.demanded_moment == m and e.pure and e.s is None
    # the continuation climbs to the peak: load factor PEAK / |M| = 1 / 1.05, from below
    assert 0.99 / 1.05 <= e.load_factor <= 1 / 1.05 + 1e-9
    assert "did not converge" in str(e) and f"{abs(m):.6g}" in str(e)
    back = pickle.loads(pickle.dumps(e))
    assert type(back) is MomentLimitError and back.limit_moment == e.limit_moment


def test_a_tip_force_beyond_the_kink_raises_with_the_clamp_at_its_limit() -> None:
    # F L = 0.3 is 3.6 times the peak; the rod cannot shorten the arm enough (its curvature
    # stays below k0), so the clamp reaches the peak and the load path folds
    force = (0.0, 0.01, 0.0)
    with pytest.raises(MomentLimitError, match="more moment than the law can carry") as info:
        solve_forward(_kinked_rod(), force=force)
    e = info.value
    assert e.limit_moment == pytest.approx(PEAK, rel=1e-9)
    assert abs(e.demanded_moment) >= 0.98 * PEAK and e.s == pytest.approx(0.0, abs=1e-9)
    assert 0.0 < e.load_factor < 1.0 and not e.pure
    # the same force on a monotone law (same stiffness at zero) converges: no error
    sol = solve_forward(_kinked_rod(Stiffening()), force=force, method="collocation")
    assert sol.method == "collocation" and sol.stable
    ref = solve_forward(_kinked_rod(Stiffening()), force=force, method="shooting")
    assert np.abs(sol.positions - ref.positions).max() <= 1e-8 * L


def test_a_force_below_the_kink_is_solved_on_the_rising_branch() -> None:
    # F = 0.002: every section moment is below F L = 0.06 < PEAK, on the rising branch; the
    # shooting of the same law with the rising branch's inverse (Newton) is the reference
    class Rising(Cubic):
        def curvature(self, q):
            q = np.asarray(q, dtype=float)
            k = q / self.ei
            for _ in range(80):
                k = k - (self.moment(k) - q) / self.stiffness(k)
            return k

    sol = solve_forward(_kinked_rod(), force=(0, 0.002, 0), stations=31)
    ref = solve_forward(_kinked_rod(Rising()), force=(0, 0.002, 0), stations=31,
                        method="shooting")
    assert sol.method == "collocation"
    assert np.abs(sol.positions - ref.positions).max() <= 1e-9 * L
    assert np.abs(sol.curvature[:, 1]).max() < K0


def test_a_piecewise_law_fails_at_its_weakest_cell_under_a_pure_moment() -> None:
    # cell 1 (s in [10, 20)) peaks at 0.7 PEAK; a moment of 0.8 PEAK is carried by the others
    law = PiecewiseLaw.cells([Cubic(), Cubic(0.7 * EI), Cubic()], L)
    ok = solve_forward(Rod(L, (LinearLaw(EI), law)), moment=(0, 0, 0.65 * PEAK))
    assert ok.method == "collocation"
    with pytest.raises(MomentLimitError) as info:
        solve_forward(Rod(L, (LinearLaw(EI), law)), moment=(0, 0, 0.8 * PEAK))
    e = info.value
    assert e.limit_moment == pytest.approx(0.7 * PEAK, rel=1e-9)
    assert 10.0 <= e.s <= 20.0 and e.demanded_moment == pytest.approx(0.8 * PEAK)


def test_scaled_units_report_the_rod_s_own_numbers() -> None:
    # a rod of length 3000 is solved in units of 2048: the error's numbers come back unscaled
    k0 = K0 / 100
    peak = 2 * EI * k0 / 3
    rod = Rod(3000.0, (LinearLaw(EI), Cubic(EI, k0)))
    with pytest.raises(MomentLimitError) as info:
        solve_forward(rod, moment=(0, 0, 1.05 * peak))
    assert info.value.limit_moment == pytest.approx(peak, rel=1e-9)
    assert info.value.demanded_moment == pytest.approx(1.05 * peak, rel=1e-12)


def test_a_field_law_under_a_tip_force_is_not_answered_by_a_falling_branch() -> None:
    # F L = 3.6 x the peak: Newton from the linear guess finds an (unstable) equilibrium whose
    # clamp cells are past their peak; the load path from the straight rod stalls at the
    # limit instead, and the solve says so
    law = PiecewiseLaw.cells([Cubic(), Cubic(0.7 * EI), Cubic()], L)
    with pytest.raises(MomentLimitError) as info:
        solve_forward(Rod(L, (LinearLaw(EI), law)), force=(0, 0.01, 0))
    e = info.value
    assert e.limit_moment == pytest.approx(PEAK, rel=1e-9) and e.s == pytest.approx(0.0)
    assert abs(e.demanded_moment / e.limit_moment - 1) <= 0.02 and e.load_factor < 1


class RisingBranch(Cubic):
    """The cubic softening law with its inverse on the branch through 0 (below the peak):
    ``check_invertible`` passes, and only a moment past the peak has no curvature."""

    def curvature(self, q):
        q = np.asarray(q, dtype=float)
        if np.any(np.abs(q) >= PEAK):
            raise NotInvertibleError("no curvature on the rising branch past the peak")
        k = np.zeros_like(q)
        for _ in range(200):  # Newton from 0 stays on the rising branch below the peak
            k = k - (self.moment(k) - q) / self.stiffness(k)
        return k


def test_a_law_invertible_below_its_peak_reports_the_limit_past_it() -> None:
    """The automatic choice shoots (the law inverts at 0); where the load's moments pass the
    peak the shooting's inverse fails, and the collocation formulation reports the limit."""
    law = RisingBranch()
    rod = Rod(L, (law, law), LinearLaw(EI))
    with pytest.raises(MomentLimitError, match="exceeds the law's limit moment") as info:
        solve_forward(rod, moment=(0, 0, 1.05 * PEAK))
    assert info.value.limit_moment == pytest.approx(PEAK, rel=1e-9)
    below = solve_forward(rod, moment=(0, 0, 0.9 * PEAK))
    assert below.method == "shooting"
    ref = solve_forward(_kinked_rod(), moment=(0, 0, 0.9 * PEAK))
    np.testing.assert_allclose(below.positions, ref.positions, rtol=0, atol=1e-8 * L)
