"""Render the paper's case 2: a law calibrated on case 1 predicts the lattice under new loads.

The law is estimated from the lattice under case 1's tip shear (0, 0.004, 0) (sinusoidal
estimator on the inverse rod model's samples). The rod with that law then predicts the
shape under case 2's loads, shear plus compression (-0.001, 0.003, 0) and the moment
(0, 0, 0.01), and the lattice solved under the same loads is drawn with the prediction
overlaid (green), coloured by spring strain; the arrows are the tip force and the moment.
Case 2 reaches moments a little beyond case 1's: the estimator says so (printed as a note).

Run ``python examples/render_case2.py [--out case2.png] [--view side|iso] [--small]``.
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
    """Calibrate on case 1, predict and render case 2; returns the render info."""
    args = parser(__doc__, "rodlaw-out/examples/case2.png").parse_args(argv)

    from rodlaw.lattice import Lattice, TipLoad, solve_static
    from rodlaw.rod import solve_forward

    lattice = Lattice.cantilever(cells=30, section=(2, 2))
    calibration = solve_static(lattice, TipLoad(force=CALIBRATION_FORCE))
    validation = solve_static(lattice, TipLoad(force=FORCE, moment=MOMENT))
    with notes():
        rod = calibrated_rod(calibration, CALIBRATION_FORCE)
        prediction = solve_forward(rod, force=FORCE, moment=MOMENT)
    error = tip_error(validation, prediction)
    info = render(validation, args, prediction,
                  f"case 2: shear + compression + moment; tip error {error:.1e} L")
    info["tip_error"] = error
    print(f"wrote {info['path']} ({info['n_springs_drawn']} springs, {info['seconds']:.2f} s); "
          f"rod tip vs lattice tip: {error:.2e} L")
    return info


if __name__ == "__main__":
    main()
