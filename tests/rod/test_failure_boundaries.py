"""Where the rod's forward formulations fail, and that they fail loudly or say so (issue 8).

Compressive dead loads past buckling (several shooting roots: all found, the stable one
returned), a law that flattens (shooting cannot integrate: the error names the stiffness),
loose tolerances (the error estimate grows with them), and random loads (shooting agrees with
the independent collocation formulation whenever both return).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from rodlaw.rod import (
    CollocationError,
    LinearLaw,
    Rod,
    RodWarning,
    ShootingError,
    elastica_tip,
    solve_forward,
)

EI, L = 1.25, 30.0
P_CR = math.pi**2 * EI / (4 * L**2)  # first buckling load of the clamped-free column
ROD = Rod(L, (LinearLaw(EI), LinearLaw(EI)))


def clamp_angle(tip_angle: float, fx: float, fy: float) -> float:
    """theta(0) of the linear elastica integrated from the tip (theta(L) = tip_angle, q(L) = 0),
    written out independently: q' = -(dq/ds) with dq/ds = Fx sin(theta) - Fy cos(theta)."""

    def rhs(_sp: float, y: np.ndarray) -> list[float]:
        q, th = y
        return [-math.sin(th) * fx + math.cos(th) * fy, -q / EI]

    sol = solve_ivp(rhs, (0.0, L), [0.0, tip_angle], rtol=1e-11, atol=1e-13)
    return float(sol.y[1, -1])


# ---------------------------------------------------------------------- several roots


@pytest.mark.parametrize(("ratio", "n_roots"), [(2.0, 3), (12.0, 5)])
def test_compressed_column_all_roots_found_stable_one_returned(ratio: float,
                                                               n_roots: int) -> None:
    """Between the (2n-1)^2 and (2n+1)^2 multiples of P_cr the imperfect column has 2n + 1
    equilibria with tip angle in (-pi, pi]: all are found (each satisfies the clamp,
    checked by an independent integration), the stable one is returned, the rest are listed."""
    fx, fy = -ratio * P_CR, 1e-5
    with pytest.warns(RodWarning, match=r"several tip angles.*\(stable\), others") as rec:
        sol = solve_forward(ROD, force=(fx, fy, 0), method="shooting")
    assert len(rec) == 1
    planar = sol.planar
    roots = sorted([planar.tip_angle, *planar.other_tip_angles])
    assert len(roots) == n_roots
    assert np.all(np.diff(roots) > 1e-3)  # distinct
    for r in roots:
        assert abs(clamp_angle(r, fx, fy)) <= 1e-7
    assert sol.stable is True
    # the returned root is the fundamental bent one (largest |tip angle| with theta monotone)
    assert abs(planar.tip_angle) == pytest.approx(max(abs(r) for r in roots), abs=2e-3)
    assert planar.tip_angle > 0  # towards the imperfection


# ---------------------------------------------------------------------- a law that flattens


class FlatteningLaw:
    """Q = EI kc tanh(kappa / kc) + eps EI kappa: monotone, but its stiffness falls to eps EI
    above kappa ~ 3 kc (a saturating fit); the moment plateau is about EI kc."""

    def __init__(self, kc: float, eps: float) -> None:
        self.kc, self.eps = kc, eps

    def moment(self, kappa):
        k = np.asarray(kappa, dtype=float)
        return EI * (self.kc * np.tanh(k / self.kc) + self.eps * k)

    def stiffness(self, kappa):
        k = np.asarray(kappa, dtype=float)
        return EI * (1.0 / np.cosh(k / self.kc) ** 2 + self.eps)

    def curvature(self, moment):
        q = np.asarray(moment, dtype=float)
        out = [brentq(lambda k, v=v: float(self.moment(k)) - v, -1e9, 1e9, xtol=1e-14)
               for v in q.ravel()]
        return np.reshape(out, q.shape)


def test_flattening_law_shooting_failure_names_the_stiffness() -> None:
    """The loads' moments (up to 0.6) go far past the plateau 0.0625: the curvature runs to
    ~4e5 and LSODA gives up ("excess work"). The error must say why and what to change."""
    rod = Rod(L, (LinearLaw(EI), FlatteningLaw(kc=0.05, eps=1e-6)))
    with pytest.raises(ShootingError) as info:
        solve_forward(rod, force=(0, 0.02, 0), method="shooting")
    msg = str(info.value)
    assert "stiffness nearly vanishes" in msg and "moment range" in msg
    assert "at zero curvature" in msg and "from curvature" in msg
    assert "method='collocation'" in msg and "smaller loads" in msg


def test_flattening_law_in_3d_fails_within_a_bounded_effort() -> None:
    """The 3-D shooting with the same law past its plateau (a load out of the principal
    planes): the integrator's curvature runs away; each integration stops after its budget of
    evaluations with an error that says why and what to change, instead of crawling on for
    minutes (measured before the budget: more than 100 s in a study)."""
    law = FlatteningLaw(kc=0.05, eps=1e-6)
    rod = Rod(L, (law, law), torsion=LinearLaw(EI))
    with pytest.raises((ShootingError, RuntimeError)) as info:
        solve_forward(rod, force=(0, 0.02, 0.02), moment=(0.01, 0, 0), method="shooting")
    msg = str(info.value)
    assert "stiffness" in msg and ("smaller loads" in msg or "reduce the load" in msg)


def test_flattening_law_within_its_stiff_range_is_solved() -> None:
    """The same law under loads that stay on its stiff part (|q| < 0.01 << 0.0625): shooting
    works and matches the collocation formulation."""
    rod = Rod(L, (LinearLaw(EI), FlatteningLaw(kc=0.05, eps=1e-6)))
    a = solve_forward(rod, force=(0, 3e-4, 0), method="shooting")
    b = solve_forward(rod, force=(0, 3e-4, 0), method="collocation")
    assert np.abs(a.tip_position - b.tip_position).max() <= 1e-7 * L


# ---------------------------------------------------------------------- loose tolerances


@pytest.mark.parametrize("rtol", [1e-3, 1e-5, 1e-8])
def test_loose_tolerance_error_estimate_says_so(rtol: float) -> None:
    """Measured (alpha = 3): rtol 1e-3 gives estimate 3.0e-2 against a true tip error 6.2e-3,
    1e-5 gives 3.0e-4 against 2.4e-4, 1e-8 gives 3.0e-7 against 1.6e-7: the estimate bounds the
    error and grows with the tolerance, so a loose solve does not pass for an accurate one."""
    p = 3.0 * EI / L**2
    sol = solve_forward(ROD, force=(0, p, 0), method="shooting", rtol=rtol, atol=1e-2 * rtol)
    err = float(np.abs(sol.tip_position[:2] - elastica_tip(L, EI, (0.0, p))["tip"]).max())
    assert err <= sol.error_estimate
    assert sol.error_estimate >= 0.5 * rtol * L  # reports the tolerance it was solved to
    assert sol.error_estimate <= 100 * max(err, rtol * L)  # and is not absurdly pessimistic


# ---------------------------------------------------------------------- property: no silent


@settings(max_examples=15, deadline=None)
@given(fx=st.floats(-0.9, 1.0), fy=st.floats(-1.0, 1.0), mz=st.floats(-1.0, 1.0))
def test_random_loads_shooting_agrees_with_collocation(fx: float, fy: float, mz: float) -> None:
    """Dead tip loads up to a compression of 0.9 P_cr, a shear of 0.004 and a moment of 0.1
    (half a turn of the tip): whenever both formulations return, their tips agree to well
    within their error estimates; a failure must be an exception, never a wrong tip."""
    force = (fx * P_CR, 0.004 * fy, 0.0)
    moment = (0.0, 0.0, 0.1 * mz)
    tips = []
    for method in ("shooting", "collocation"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RodWarning)
            try:
                sol = solve_forward(ROD, force=force, moment=moment, method=method)
            except (ShootingError, CollocationError):
                return
        assert np.all(np.isfinite(sol.positions))
        tips.append((sol.tip_position, sol.error_estimate, sol.stable))
    (a, ea, sa), (b, eb, _) = tips
    assert sa is not False  # below buckling the returned shooting root is the stable one
    # collocation is exact here to ~1e-11 L. The shooting's estimate (clamp residual + the
    # final pass against the same pass at 10x looser tolerances) misses the tip angle's own
    # integration error: measured up to 3.1x optimistic over 60 random loads of this range
    # (4.8x before the looser pass was added), hence the factor 5; a wrong root or an
    # unconverged solve would be off by orders of magnitude more
    assert np.abs(a - b).max() <= 5 * (ea + eb)
