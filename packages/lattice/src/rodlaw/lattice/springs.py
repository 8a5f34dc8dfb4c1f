"""Spring laws: tension as a function of stretch, from one energy.

A spring of rest length ``l0`` and stiffness ``k`` stretched to length ``l``
(stretch ``lam = l / l0``) carries the tension

    T = k * l0 * law.tension(lam)

and stores the energy ``U = k * l0**2 * law.energy(lam)``, so that
``dU/dl = T`` and ``dT/dl = k * law.dtension(lam)``. A linear law gives
``T = k (l - l0)``. Forces and tangent stiffness of the lattice both follow
from these three functions, so they always agree.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

__all__ = [
    "CubicSpring",
    "LinearSpring",
    "SpringLaw",
    "check_spring_law",
    "spring_law_from_dict",
]


@runtime_checkable
class SpringLaw(Protocol):
    """What a spring law must provide (all functions vectorized over springs).

    Each takes the stretch ``lam = l / l0`` as an array of shape (m,) and
    returns an array of the same shape, in units of the spring's own
    stiffness ``k`` and rest length ``l0``.
    """

    def tension(self, stretch: np.ndarray) -> np.ndarray:
        """Dimensionless tension ``T / (k l0)``; zero at ``stretch = 1``."""
        ...

    def dtension(self, stretch: np.ndarray) -> np.ndarray:
        """Derivative of :meth:`tension` with respect to the stretch (``dT/dl / k``)."""
        ...

    def energy(self, stretch: np.ndarray) -> np.ndarray:
        """Dimensionless stored energy ``U / (k l0**2)``, whose derivative is :meth:`tension`."""
        ...


@dataclass(frozen=True)
class LinearSpring:
    """Hookean spring: ``T = k (l - l0)``."""

    def tension(self, stretch: np.ndarray) -> np.ndarray:
        return stretch - 1.0

    def dtension(self, stretch: np.ndarray) -> np.ndarray:
        return np.ones_like(stretch)

    def energy(self, stretch: np.ndarray) -> np.ndarray:
        return 0.5 * (stretch - 1.0) ** 2

    def to_dict(self) -> dict[str, Any]:
        return {"law": "linear"}


@dataclass(frozen=True)
class CubicSpring:
    """Cubic spring ``T = k l0 (e + beta e**3)`` with strain ``e = l/l0 - 1``.

    ``beta > 0`` stiffens, ``beta < 0`` softens. A softening spring loses
    its stiffness at ``|e| = 1 / sqrt(3 |beta|)``; beyond that strain it has no
    stable equilibrium under increasing tension, which the solvers report.

    Parameters
    ----------
    beta : float
        Cubic coefficient (dimensionless).
    """

    beta: float

    def __post_init__(self) -> None:
        if not np.isfinite(self.beta):
            raise ValueError(f"beta must be a finite number, got {self.beta!r}")

    def tension(self, stretch: np.ndarray) -> np.ndarray:
        e = stretch - 1.0
        return e + self.beta * e**3

    def dtension(self, stretch: np.ndarray) -> np.ndarray:
        e = stretch - 1.0
        return 1.0 + 3.0 * self.beta * e**2

    def energy(self, stretch: np.ndarray) -> np.ndarray:
        e = stretch - 1.0
        return 0.5 * e**2 + 0.25 * self.beta * e**4

    def to_dict(self) -> dict[str, Any]:
        return {"law": "cubic", "beta": float(self.beta)}


def check_spring_law(law: object) -> SpringLaw:
    """Check that ``law`` follows the :class:`SpringLaw` protocol and is sane at rest.

    Raises
    ------
    TypeError
        If a method is missing.
    ValueError
        If the tension at rest is not zero or the stiffness at rest is not positive.
    """
    missing = [name for name in ("tension", "dtension", "energy") if not callable(
        getattr(law, name, None))]
    if missing:
        raise TypeError(
            f"law must provide tension(stretch), dtension(stretch) and energy(stretch); "
            f"{type(law).__name__} lacks {', '.join(missing)}"
        )
    one = np.ones(1)
    t0 = np.asarray(law.tension(one), dtype=float)  # type: ignore[attr-defined]
    k0 = np.asarray(law.dtension(one), dtype=float)  # type: ignore[attr-defined]
    if t0.shape != (1,) or k0.shape != (1,):
        raise ValueError("law.tension and law.dtension must return one value per spring")
    if not abs(t0[0]) < 1e-12:
        raise ValueError(f"law.tension(1.0) must be 0 (no tension at rest), got {t0[0]!r}")
    if not k0[0] > 0:
        raise ValueError(f"law.dtension(1.0) must be > 0 (stiff at rest), got {k0[0]!r}")
    return law  # type: ignore[return-value]


def spring_law_from_dict(spec: dict[str, Any]) -> SpringLaw:
    """Rebuild a built-in law from its ``to_dict()`` form."""
    name = spec.get("law")
    if name == "linear":
        return LinearSpring()
    if name == "cubic":
        return CubicSpring(float(spec["beta"]))
    raise ValueError(
        f"cannot rebuild spring law {spec!r}: only the built-in 'linear' and 'cubic' laws "
        "are saved with a result; pass law= when loading"
    )
