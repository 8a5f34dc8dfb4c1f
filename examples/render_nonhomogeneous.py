"""Render a non-homogeneous lattice: a cantilever whose cells soften towards the tip.

The stiffness of every spring of cell c is multiplied by a factor falling linearly from 2 at
the clamp to 0.5 at the tip (``Lattice.cantilever(profile=...)``). A single (homogeneous)
law is fitted to its curvature-moment samples under case 1's tip shear (0, 0.004, 0); the rod
with that law then predicts the lattice under case 2's loads (force (-0.001, 0.003, 0),
moment (0, 0, 0.01)). The render shows the lattice under case 2, coloured by strain (or by
stiffness with ``--color-by stiffness``), with the prediction in green: the gap shows what a
homogeneous law misses.

Run ``python examples/render_nonhomogeneous.py [--out nonhomogeneous.png] [--small]``.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

if str(HERE := Path(__file__).resolve().parent) not in sys.path:
    sys.path.insert(0, str(HERE))  # for _render_common, wherever this is run from
from _render_common import (
    CASE1_FORCE,
    CASE2_FORCE,
    CASE2_MOMENT,
    calibrated_rod,
    notes,
    parser,
    render,
    tip_error,
)

CALIBRATION_FORCE, FORCE, MOMENT = CASE1_FORCE, CASE2_FORCE, CASE2_MOMENT


def main(argv: Sequence[str] | None = None) -> dict[str, Any]:
    """Calibrate a homogeneous law, predict case 2 and render it; returns the render info."""
    p = parser(__doc__, "rodlaw-out/examples/nonhomogeneous.png")
    p.add_argument("--color-by", default="strain",
                   help="strain (default), stiffness, tension, family, cell, displacement")
    args = p.parse_args(argv)

    import numpy as np

    from rodlaw.lattice import Lattice, TipLoad, solve_static
    from rodlaw.rod import solve_forward

    cells = 30
    profile = np.linspace(2.0, 0.5, cells)
    lattice = Lattice.cantilever(cells=cells, section=(2, 2), profile=profile)
    calibration = solve_static(lattice, TipLoad(force=CALIBRATION_FORCE))
    eq = solve_static(lattice, TipLoad(force=FORCE, moment=MOMENT))
    with notes():
        rod = calibrated_rod(calibration, CALIBRATION_FORCE, "polynomial")
        prediction = solve_forward(rod, force=FORCE, moment=MOMENT)
    error = tip_error(eq, prediction)
    info = render(eq, args, prediction,
                  f"stiffness x2 (clamp) to x0.5 (tip), case 2 loads; homogeneous-law "
                  f"rod (green): tip error {error:.1e} L", color_by=args.color_by)
    info["tip_error"] = error
    print(f"wrote {info['path']} ({info['n_springs_drawn']} springs, {info['seconds']:.2f} s); "
          f"homogeneous-law rod tip vs lattice tip: {error:.2e} L")
    return info


if __name__ == "__main__":
    main()
