"""Exceptions and warnings raised by rodlaw.lattice."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # pragma: no cover
    import numpy as np

__all__ = ["ConvergenceError", "LargeStrainWarning", "LatticeWarning"]


class LatticeWarning(UserWarning):
    """A warning that rodlaw.lattice raises on purpose (assert it with ``pytest.warns``)."""


class LargeStrainWarning(LatticeWarning):
    """An equilibrium whose springs are strained beyond the range their law is meant for.

    Raised by :func:`~rodlaw.lattice.solve_static` when the largest spring strain
    ``|l / l0 - 1|`` (:attr:`Equilibrium.max_strain`) exceeds the strain limit (the spring
    law's ``strain_range``, or ``strain_limit=``). The equilibrium is still returned: it is
    the lattice's answer, but the spring law (and an inextensible rod model fitted to the
    shape) no longer describes the structure.
    """


class ConvergenceError(RuntimeError):
    """A static solve that did not reach equilibrium.

    Attributes
    ----------
    positions : ndarray of shape (n_nodes, 3)
        The last state reached (the last converged load increment, or the
        last iterate if no increment converged).
    load_factor : float
        The load factor of ``positions`` (1.0 is the full load).
    residual : float
        Euclidean norm of the out-of-balance force at the last iterate.
    partial : Equilibrium or None
        The partial result (``converged = False``), for inspection or saving.
    """

    def __init__(
        self,
        message: str,
        *,
        positions: np.ndarray | None = None,
        load_factor: float = 0.0,
        residual: float = float("nan"),
        partial: Any = None,
    ) -> None:
        super().__init__(message)
        self.positions = positions
        self.load_factor = load_factor
        self.residual = residual
        self.partial = partial
