"""What the render examples share: their command line, the calibrated rod, the notes, the render.

Not an example itself: ``render_case1.py``, ``render_case2.py`` and ``render_nonhomogeneous.py``
import it (from this folder, whichever directory they are run from).
"""

from __future__ import annotations

import argparse
import sys
import warnings
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import Any

#: The paper's case 1 (calibration) and case 2 (validation) tip loads.
CASE1_FORCE = (0.0, 0.004, 0.0)
CASE2_FORCE = (-0.001, 0.003, 0.0)
CASE2_MOMENT = (0.0, 0.0, 0.01)
SMALL, LARGE = (240, 180), (1200, 900)


def parser(doc: str, out: str) -> argparse.ArgumentParser:
    """The options every render example takes: ``--out``, ``--view`` and ``--small``."""
    p = argparse.ArgumentParser(description=doc.splitlines()[0])
    p.add_argument("--out", default=out, help="output PNG")
    p.add_argument("--view", choices=("side", "iso"), default="side")
    p.add_argument("--small", action="store_true",
                   help="a small quick render (240x180 pixels), as the tests run it")
    return p


def calibrated_rod(eq: Any, force: Sequence[float], estimator: str = "sinusoidal") -> Any:
    """A rod whose bending law is estimated from the lattice's deformed shape."""
    from rodlaw.estimators import create
    from rodlaw.rod import LinearLaw, Rod, invert_shape

    s, points = eq.centerline()
    samples = invert_shape(points, force=force, s=s).planar
    law = create(estimator).fit(samples.kappa, samples.moment).to_law()
    return Rod(length=float(s[-1]), bending=(law, law), torsion=LinearLaw(1.0))


@contextmanager
def notes() -> Iterator[None]:
    """Print the warnings raised inside the block as notes on stderr (an example carries on)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        yield
    for w in caught:
        print(f"note: {w.message}", file=sys.stderr)


def tip_error(eq: Any, prediction: Any) -> float:
    """Distance between the lattice's and the rod's tips, over the length."""
    import numpy as np

    s, centre = eq.centerline()
    return float(np.linalg.norm(centre[-1] - prediction.tip_position) / s[-1])


def render(eq: Any, args: argparse.Namespace, prediction: Any, title: str,
           **options: Any) -> dict[str, Any]:
    """``render_png`` of the lattice with the rod prediction, small and untitled with --small."""
    from rodlaw.viz import render_png

    return render_png(eq, args.out, view=args.view, window_size=SMALL if args.small else LARGE,
                      rod=prediction, title=None if args.small else title, **options)
