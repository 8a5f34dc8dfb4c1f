"""Render the paper's case 1: the 30-cell lattice under a tip shear, with the rod prediction.

The lattice (30 unit cubes, a 2x2 section, clamped at x = 0) is solved under the dead tip
force (0, 0.004, 0). Its centerline and the known load give curvature-moment samples
(``invert_shape``); the sinusoidal estimator fits the law; the rod with that law is solved
under the same load and drawn over the lattice (green). Springs are coloured by strain, the
undeformed lattice is the grey ghost, the arrow is the tip force.

Run ``python examples/render_case1.py [--out case1.png] [--view side|iso] [--small]``.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

if str(HERE := Path(__file__).resolve().parent) not in sys.path:
    sys.path.insert(0, str(HERE))  # for _render_common, wherever this is run from
from _render_common import CASE1_FORCE, calibrated_rod, notes, parser, render

FORCE = CASE1_FORCE


def main(argv: Sequence[str] | None = None) -> dict[str, Any]:
    """Solve, estimate, predict and render case 1; returns the render info."""
    args = parser(__doc__, "rodlaw-out/examples/case1.png").parse_args(argv)

    from rodlaw.lattice import Lattice, TipLoad, solve_static
    from rodlaw.rod import solve_forward

    lattice = Lattice.cantilever(cells=30, section=(2, 2))
    eq = solve_static(lattice, TipLoad(force=FORCE))
    with notes():
        prediction = solve_forward(calibrated_rod(eq, FORCE), force=FORCE)
    info = render(eq, args, prediction,
                  "case 1: tip shear (0, 0.004, 0); rod prediction in green")
    print(f"wrote {info['path']} ({info['n_springs_drawn']} springs, {info['seconds']:.2f} s)")
    return info


if __name__ == "__main__":
    main()
