"""A Newton loop written out over the lattice's public Assembler (case 1 of the paper).

``solve_static`` hides its Newton iterations behind load stepping, line searches and checks.
Here the same equilibrium is found by a loop one can read: the :class:`~rodlaw.lattice.Assembler`
gives the residual ``R(u) = f_int(u) - lam f_ext`` over the free degrees of freedom and its
tangent ``dR/du`` (as a SciPy sparse matrix), and any linear solver takes the Newton step; the
load factor ``lam`` grows in equal steps, each solved from the previous equilibrium.

Run ``python examples/lattice_newton.py [--cells N] [--steps N]``; it prints the tip
displacement and how far it is from ``solve_static``'s.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

import numpy as np
from scipy.sparse.linalg import spsolve

from rodlaw.lattice import Assembler, Lattice, LoadModel, TipLoad, solve_static

FORCE = (0.0, 0.004, 0.0)


def newton(lattice: Lattice, load: TipLoad, *, steps: int = 10, rtol: float = 1e-10,
           atol: float = 1e-14, max_iter: int = 25) -> np.ndarray:
    """Node positions (n_nodes, 3) in equilibrium under ``load``, by Newton's method.

    Converged when ``|R| <= atol + rtol |lam f_ext|`` (``solve_static``'s test and defaults),
    or when ``|R|`` reaches the round-off floor of one residual evaluation.
    """
    asm = Assembler(lattice, LoadModel(lattice, load))
    u = np.zeros(asm.n_free)                                  # free displacements
    for lam in np.linspace(1.0 / steps, 1.0, steps):          # load factor, equal steps
        for _ in range(max_iter):
            state = asm.state(asm.full_positions(u))          # spring lengths and tensions
            r = asm.residual(state, lam)                      # f_int - lam f_ext
            f_ext = asm.free_vector(asm.external(state, lam))
            if np.linalg.norm(r) <= max(atol + rtol * np.linalg.norm(f_ext), asm.roundoff_floor):
                break
            u -= spsolve(asm.tangent(state, lam).csr.tocsc(), r)   # any linear solver
        else:
            raise RuntimeError(f"no convergence at load factor {lam:.3g}: raise steps (--steps)")
    return asm.full_positions(u)


def tip_displacement(lattice: Lattice, positions: np.ndarray) -> np.ndarray:
    """Mean displacement of the tip-face nodes, as :class:`~rodlaw.lattice.Equilibrium` has it."""
    return (positions - lattice.nodes)[lattice.tip_nodes].mean(axis=0)


def main(argv: Sequence[str] | None = None) -> dict[str, float | list[float]]:
    """Solve case 1 with the loop above and with ``solve_static``; returns both tips."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cells", type=int, default=30, help="cells along the rod (30)")
    parser.add_argument("--steps", type=int, default=10, help="equal load steps (10)")
    args = parser.parse_args(argv)
    lattice = Lattice.cantilever(cells=args.cells, section=(2, 2))
    load = TipLoad(force=FORCE)
    tip = tip_displacement(lattice, newton(lattice, load, steps=args.steps))
    reference = solve_static(lattice, load).tip_displacement
    gap = float(np.linalg.norm(tip - reference) / np.linalg.norm(reference))
    print(f"tip displacement {tip.round(9).tolist()}; relative gap to solve_static {gap:.1e}")
    return {"tip": tip.tolist(), "reference": reference.tolist(), "relative_gap": gap}


if __name__ == "__main__":
    main()
