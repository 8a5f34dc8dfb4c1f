"""Spring laws: tension as a function of stretch, from one energy.

A spring of rest length ``l0`` and stiffness ``k`` stretched to length ``l``
(stretch ``lam = l / l0``) carries the tension

    T = k * l0 * law.tension(lam)

and stores the energy ``U = k * l0**2 * law.energy(lam)``, so that
``dU/dl = T`` and ``dT/dl = k * law.dtension(lam)``. A linear law gives
``T = k (l - l0)``. Forces and tangent stiffness of the lattice both follow
from these three functions, so they always agree.

Each law also says over which strains ``e = l / l0 - 1`` it is meant to hold: its
``strain_range`` (the largest ``|e|``). :func:`~rodlaw.lattice.solve_static` warns
(:class:`~rodlaw.lattice.LargeStrainWarning`) when an equilibrium strains a spring beyond it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

__all__ = [
    "DEFAULT_STRAIN_RANGE",
    "CubicSpring",
    "LinearSpring",
    "SpringLaw",
    "check_spring_law",
    "law_strain_range",
    "spring_law_from_dict",
]

#: Default ``strain_range`` of the built-in laws (and of custom laws that give none): 10 %.
#: The lattice's springs stand for the small-strain elasticity of a bond or a material
#: element: a linear law is the first-order expansion of any smooth tension-stretch law, whose
#: omitted terms are of relative size ``O(e)``, i.e. about 10 % of the tension at 10 % strain.
#: Beyond it the numbers depend on a law the model does not know, and the lattice no longer
#: behaves as the (inextensible, small-strain) rod it is compared with: the paper's loads strain
#: the springs by about 1e-3.
DEFAULT_STRAIN_RANGE = 0.1


def _strain_range(value: object) -> float:
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        x = math.nan
    if not x > 0:  # inf allowed: never warn
        raise ValueError(
            f"strain_range must be a number > 0 (the largest |l/l0 - 1| the law is meant for; "
            f"math.inf never warns), got {value!r}")
    return x


@runtime_checkable
class SpringLaw(Protocol):
    """What a spring law must provide (all functions vectorized over springs).

    Each takes the stretch ``lam = l / l0`` as an array of shape (m,) and
    returns an array of the same shape, in units of the spring's own
    stiffness ``k`` and rest length ``l0``.

    A law may also have a ``strain_range`` attribute: the largest strain
    ``|l / l0 - 1|`` it is meant for (default :data:`DEFAULT_STRAIN_RANGE`; see
    :func:`law_strain_range`).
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
    """Hookean spring: ``T = k (l - l0)``.

    Parameters
    ----------
    strain_range : float
        Largest strain ``|l / l0 - 1|`` the law is meant for (> 0; ``math.inf``: no limit).
        Default :data:`DEFAULT_STRAIN_RANGE` (10 %): a linear law is the first-order
        expansion of a real bond's tension-stretch law, with terms of relative size
        ``O(strain)`` left out, so at 10 % strain its tension is uncertain by about 10 %.
    """

    strain_range: float = DEFAULT_STRAIN_RANGE

    def __post_init__(self) -> None:
        object.__setattr__(self, "strain_range", _strain_range(self.strain_range))

    def tension(self, stretch: np.ndarray) -> np.ndarray:
        return stretch - 1.0

    def dtension(self, stretch: np.ndarray) -> np.ndarray:
        return np.ones_like(stretch)

    def energy(self, stretch: np.ndarray) -> np.ndarray:
        return 0.5 * (stretch - 1.0) ** 2

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"law": "linear"}
        if self.strain_range != DEFAULT_STRAIN_RANGE:
            out["strain_range"] = _range_to_json(self.strain_range)
        return out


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
    strain_range : float, optional
        Largest strain ``|e|`` the law is meant for (> 0; ``math.inf``: no limit). Default
        :data:`DEFAULT_STRAIN_RANGE` (10 %, as for :class:`LinearSpring`: the cubic is a
        low-order expansion of a bond's law, with the cubic term as large as the linear one
        at ``|e| = 1 / sqrt(|beta|)``), or the peak strain ``1 / sqrt(3 |beta|)`` of a
        softening law when that is smaller (past its peak a softening spring has negative
        stiffness: the law describes a failing bond, not an elastic one).
    """

    beta: float
    strain_range: float | None = None

    def __post_init__(self) -> None:
        if not np.isfinite(self.beta):
            raise ValueError(f"beta must be a finite number, got {self.beta!r}")
        rng = self.default_strain_range(self.beta) if self.strain_range is None else \
            _strain_range(self.strain_range)
        object.__setattr__(self, "strain_range", rng)

    @staticmethod
    def default_strain_range(beta: float) -> float:
        """The default ``strain_range`` of a cubic law of coefficient ``beta``."""
        if beta < 0:
            return min(DEFAULT_STRAIN_RANGE, 1.0 / math.sqrt(3.0 * -beta))
        return DEFAULT_STRAIN_RANGE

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
        out: dict[str, Any] = {"law": "cubic", "beta": float(self.beta)}
        if self.strain_range != self.default_strain_range(self.beta):
            out["strain_range"] = _range_to_json(self.strain_range)
        return out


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


def _range_to_json(value: float) -> float | None:
    return None if math.isinf(value) else float(value)


def law_strain_range(law: object) -> float:
    """The largest strain ``|l / l0 - 1|`` a spring law is meant for.

    Its ``strain_range`` attribute if it has one, else :data:`DEFAULT_STRAIN_RANGE`.
    """
    value = getattr(law, "strain_range", None)
    return DEFAULT_STRAIN_RANGE if value is None else _strain_range(value)


def spring_law_from_dict(spec: dict[str, Any]) -> SpringLaw:
    """Rebuild a built-in law from its ``to_dict()`` form."""
    name = spec.get("law")
    extra = {}
    if "strain_range" in spec:  # null: no limit (strict JSON has no Infinity)
        rng = spec["strain_range"]
        extra["strain_range"] = math.inf if rng is None else float(rng)
    if name == "linear":
        return LinearSpring(**extra)
    if name == "cubic":
        return CubicSpring(float(spec["beta"]), **extra)
    raise ValueError(
        f"cannot rebuild spring law {spec!r}: only the built-in 'linear' and 'cubic' laws "
        "are saved with a result; pass the law to Equilibrium.load(path, law=...) (Python API; "
        "the command line reads results with built-in laws only)"
    )
