"""A piecewise-stiffness rod against a lattice with a per-cell stiffness profile.

The 30-cell 2x2 lattice with cells 0.7x or 1.3x stiff (numpy default_rng(7), the issue's
lattice) under a pure tip moment small enough to be linear. The rod's law per cell is the
homogeneous lattice's interior section stiffness (``EI_interior``, how the study computes its
reference: :func:`rodlaw.lattice.stiffness_references`) times the cell's factor, a
:class:`~rodlaw.rod.PiecewiseLaw`. Measured: centerline RMS error 7.5e-5 L (0.3% of the tip
deflection), 1.28x the error of the homogeneous lattice against its own uniform law (5.9e-5 L:
the clamp cell's boundary layer, which the per-cell law does not model), and 5x below the best
uniform law's (3.8e-4 L, EI fitted to this very centerline).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize_scalar

from rodlaw.lattice import Lattice, TipLoad, solve_static, stiffness_references
from rodlaw.rod import PiecewiseLaw, solve_planar

CELLS = 30
L = float(CELLS)
MOMENT = 0.002  # tip rotation about 0.05 rad: linear


def _rms(p: np.ndarray, c: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum((p - c) ** 2, axis=1)))) / L


def _arc(ei: float, s: np.ndarray) -> np.ndarray:
    """A uniform linear rod under a pure moment: a circular arc (closed form)."""
    k = MOMENT / ei
    return np.stack([np.sin(k * s) / k, (1 - np.cos(k * s)) / k, np.zeros_like(s)], axis=1)


def test_piecewise_law_predicts_the_profiled_lattice() -> None:
    profile = np.random.default_rng(7).choice([0.7, 1.3], CELLS)
    homogeneous = Lattice.cantilever(cells=CELLS, section=(2, 2))
    ei = stiffness_references(homogeneous)["EI_interior"]
    s = np.arange(CELLS + 1, dtype=float)
    load = TipLoad(moment=(0, 0, MOMENT))

    lattice = Lattice.cantilever(cells=CELLS, section=(2, 2), profile=profile)
    eq = solve_static(lattice, load)
    assert eq.converged
    centerline = eq.centerline()[1]
    rod = solve_planar(PiecewiseLaw.linear(s, ei * profile), L, np.zeros(3), MOMENT,
                       stations=s)
    err = _rms(rod.positions, centerline)

    # the boundary layer of the clamp: the homogeneous lattice against its own uniform law
    floor = _rms(_arc(ei, s), solve_static(homogeneous, load).centerline()[1])
    # the best uniform law, fitted to this centerline itself
    best = minimize_scalar(lambda e: _rms(_arc(e, s), centerline), bounds=(0.5 * ei, 2 * ei),
                           method="bounded", options={"xatol": 1e-9})
    deflection = float(np.abs(centerline[-1, 1])) / L

    assert err <= 1.5e-4  # measured 7.5e-5 L
    assert err <= 0.006 * deflection  # measured 0.31% of the tip deflection
    assert err <= 1.5 * floor  # measured 1.28x: the clamp's boundary layer dominates
    assert err <= 0.3 * best.fun  # measured 0.20x the best uniform law's error
