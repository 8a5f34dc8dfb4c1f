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

A lattice's springs follow one law, or one law per spring family (:class:`FamilySprings`:
axial edges, transverse edges, face diagonals; see :data:`FAMILIES`). :func:`bind_spring_law`
turns either into one law over all of a lattice's springs (arrays of shape (n_springs,)).
:func:`spring_law_from_spec` reads the scene format (DESIGN.md ``[lattice] springs``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

__all__ = [
    "DEFAULT_STRAIN_RANGE",
    "FAMILIES",
    "BoundFamilySprings",
    "CubicSpring",
    "FamilySprings",
    "LinearSpring",
    "SpringLaw",
    "bind_spring_law",
    "check_spring_law",
    "law_strain_range",
    "spring_law_from_dict",
    "spring_law_from_spec",
    "spring_strain_ranges",
]

#: Spring families: edges along x, edges across the section, face diagonals.
FAMILIES: tuple[str, ...] = ("axial", "transverse", "diagonal")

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


@dataclass(frozen=True)
class FamilySprings:
    """One spring law per spring family of a cantilever (:data:`FAMILIES`).

    Pass it as a lattice's ``law`` (``Lattice.cantilever(..., law=FamilySprings(...))`` or
    ``Lattice.with_law``): each spring then follows the law of its family, and its strain is
    checked against that law's ``strain_range``.

    Parameters
    ----------
    axial, transverse, diagonal : SpringLaw
        Laws of the edges along x, the edges across the section and the face diagonals
        (default :class:`LinearSpring` each).

    Examples
    --------
    >>> law = FamilySprings(diagonal=CubicSpring(-30.0))
    >>> law.to_dict()["diagonal"]
    {'law': 'cubic', 'beta': -30.0}
    >>> law.laws[0] == LinearSpring()
    True
    """

    axial: SpringLaw = field(default_factory=LinearSpring)
    transverse: SpringLaw = field(default_factory=LinearSpring)
    diagonal: SpringLaw = field(default_factory=LinearSpring)

    def __post_init__(self) -> None:
        for name in FAMILIES:
            law = getattr(self, name)
            if isinstance(law, FamilySprings):
                raise TypeError(f"FamilySprings.{name} must be a spring law (e.g. "
                                f"CubicSpring(-30.0)), not another FamilySprings")
            try:
                check_spring_law(law)
            except (TypeError, ValueError) as exc:
                raise type(exc)(f"FamilySprings.{name}: {exc}") from None

    @property
    def laws(self) -> tuple[SpringLaw, SpringLaw, SpringLaw]:
        """The three laws in :data:`FAMILIES` order (family index 0, 1, 2)."""
        return (self.axial, self.transverse, self.diagonal)

    @property
    def strain_ranges(self) -> dict[str, float]:
        """``strain_range`` of each family's law (see :func:`law_strain_range`)."""
        return {name: law_strain_range(law) for name, law in zip(FAMILIES, self.laws,
                                                                  strict=True)}

    def to_dict(self) -> dict[str, Any]:
        """``{"law": "family", "axial": {...}, "transverse": {...}, "diagonal": {...}}``."""
        out: dict[str, Any] = {"law": "family"}
        for name, law in zip(FAMILIES, self.laws, strict=True):
            out[name] = law.to_dict() if hasattr(law, "to_dict") else {"law": type(law).__name__}
        return out


class BoundFamilySprings:
    """A :class:`FamilySprings` bound to the family of each of a lattice's springs.

    It follows the :class:`SpringLaw` protocol over all springs at once: ``tension``,
    ``dtension`` and ``energy`` take the stretch of every spring, shape (n_springs,), and
    evaluate each family's law on that family's springs (one vectorized call per distinct
    law). Build it with :func:`bind_spring_law`.

    Attributes
    ----------
    law : FamilySprings
    family : ndarray of int, shape (n_springs,)
    strain_range : ndarray of shape (n_springs,)
        The ``strain_range`` of each spring's own law.
    """

    def __init__(self, law: FamilySprings, family: np.ndarray) -> None:
        fam = np.asarray(family, dtype=np.int64)
        if fam.ndim != 1 or fam.size == 0 or fam.min() < 0 or fam.max() >= len(FAMILIES):
            raise ValueError(
                f"a FamilySprings law needs every spring in a family 0..{len(FAMILIES) - 1} "
                f"({', '.join(FAMILIES)}), as Lattice.cantilever assigns them; this lattice has "
                "springs without a family: give it a single spring law instead")
        self.law = law
        self.family = fam
        groups: list[tuple[SpringLaw, list[int]]] = []
        for f, member in enumerate(law.laws):  # families with equal laws are evaluated once
            for g_law, g_fams in groups:
                if g_law is member or _equal(g_law, member):
                    g_fams.append(f)
                    break
            else:
                groups.append((member, [f]))
        self._groups = [(g_law, np.flatnonzero(np.isin(fam, g_fams))) for g_law, g_fams in groups]
        self._groups = [(g_law, idx) for g_law, idx in self._groups if idx.size]
        ranges = np.array([law_strain_range(m) for m in law.laws])
        self.strain_range = ranges[fam]
        self.strain_range.setflags(write=False)

    def _apply(self, what: str, stretch: np.ndarray) -> np.ndarray:
        stretch = np.asarray(stretch, dtype=float)
        if stretch.shape != self.family.shape:
            raise ValueError(f"stretch must have one entry per spring, shape "
                             f"{self.family.shape}, got {stretch.shape}")
        if len(self._groups) == 1:
            return np.asarray(getattr(self._groups[0][0], what)(stretch), dtype=float)
        out = np.empty_like(stretch)
        for law, idx in self._groups:
            out[idx] = getattr(law, what)(stretch[idx])
        return out

    def tension(self, stretch: np.ndarray) -> np.ndarray:
        """Dimensionless tension of every spring by its family's law, shape (n_springs,)."""
        return self._apply("tension", stretch)

    def dtension(self, stretch: np.ndarray) -> np.ndarray:
        """Derivative of :meth:`tension` with respect to the stretch, shape (n_springs,)."""
        return self._apply("dtension", stretch)

    def energy(self, stretch: np.ndarray) -> np.ndarray:
        """Dimensionless stored energy of every spring, shape (n_springs,)."""
        return self._apply("energy", stretch)

    def to_dict(self) -> dict[str, Any]:
        return self.law.to_dict()


def _equal(a: object, b: object) -> bool:
    try:
        return type(a) is type(b) and bool(a == b)
    except Exception:  # a law whose comparison fails is simply not shared
        return False


def bind_spring_law(law: SpringLaw | FamilySprings, family: np.ndarray) -> SpringLaw:
    """One law over all springs: ``law`` itself, or a FamilySprings bound to ``family``.

    Parameters
    ----------
    law : SpringLaw or FamilySprings
    family : ndarray of int, shape (n_springs,)
        Index into :data:`FAMILIES` of each spring (used only by a FamilySprings, which
        needs every entry in 0..2).

    Returns
    -------
    SpringLaw
        ``law`` unchanged for a single law; a :class:`BoundFamilySprings` otherwise.
    """
    if isinstance(law, FamilySprings):
        return BoundFamilySprings(law, family)
    return law


def law_strain_range(law: object) -> float:
    """The largest strain ``|l / l0 - 1|`` a spring law is meant for.

    Its ``strain_range`` attribute if it has one, else :data:`DEFAULT_STRAIN_RANGE`. For a
    :class:`FamilySprings`, the smallest of its families' (each spring is checked against its
    own family's: see :func:`spring_strain_ranges`).
    """
    if isinstance(law, FamilySprings):
        return min(law.strain_ranges.values())
    if isinstance(law, BoundFamilySprings):
        return float(np.min(law.strain_range))
    value = getattr(law, "strain_range", None)
    return DEFAULT_STRAIN_RANGE if value is None else _strain_range(value)


def spring_strain_ranges(law: SpringLaw | FamilySprings, family: np.ndarray) -> np.ndarray:
    """The ``strain_range`` of each spring's own law, shape (n_springs,).

    Parameters
    ----------
    law : SpringLaw or FamilySprings
    family : ndarray of int, shape (n_springs,)
        Index into :data:`FAMILIES` of each spring.
    """
    family = np.asarray(family, dtype=np.int64)
    if isinstance(law, FamilySprings | BoundFamilySprings):
        bound = law if isinstance(law, BoundFamilySprings) else BoundFamilySprings(law, family)
        return np.array(bound.strain_range, dtype=float)
    return np.full(family.shape, law_strain_range(law))


def spring_law_from_dict(spec: dict[str, Any]) -> SpringLaw | FamilySprings:
    """Rebuild a built-in law (or a :class:`FamilySprings` of them) from its ``to_dict()`` form."""
    name = spec.get("law")
    if name == "family":
        return FamilySprings(**{f: spring_law_from_dict(spec[f]) for f in FAMILIES})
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


#: Keys of one law in the scene format, by law name.
_SPEC_KEYS: dict[str, tuple[str, ...]] = {"linear": ("law", "strain_range"),
                                          "cubic": ("law", "beta", "strain_range")}


def spring_law_from_spec(spec: Mapping[str, Any],
                         name: str = "springs") -> SpringLaw | FamilySprings:
    """The spring law of a scene's ``[lattice] springs`` table (DESIGN.md).

    Either one law for every spring, ``{law = "cubic", beta = B}`` or ``{law = "linear"}``
    (each with an optional ``strain_range`` > 0), or one law per family,
    ``{diagonal = {law = "cubic", beta = B}, axial = {...}}``, the families not named
    being linear.

    Parameters
    ----------
    spec : mapping
        The table, as read from TOML.
    name : str
        How the table is named in error messages.

    Returns
    -------
    SpringLaw or FamilySprings

    Raises
    ------
    ValueError
        Unknown keys, families or laws (the message lists the valid ones), or a bad
        ``beta`` / ``strain_range``.

    Examples
    --------
    >>> spring_law_from_spec({"law": "cubic", "beta": 100.0})
    CubicSpring(beta=100.0, strain_range=0.1)
    >>> spring_law_from_spec({"diagonal": {"law": "cubic", "beta": -30.0}}).axial
    LinearSpring(strain_range=0.1)
    """
    if not isinstance(spec, Mapping):
        raise ValueError(f"{name} must be a table, e.g. {{law = \"cubic\", beta = 100.0}} or "
                         f"{{diagonal = {{law = \"cubic\", beta = -30.0}}}}, got {spec!r}")
    keys = set(spec)
    families = keys & set(FAMILIES)
    if families and "law" in keys:
        raise ValueError(f"{name} gives both one law for every spring (law = ...) and laws per "
                         f"family ({sorted(families)}): give one or the other")
    if families and "law" not in keys:
        unknown = sorted(keys - set(FAMILIES), key=str)
        if unknown:
            raise ValueError(f"{name} has unknown families {unknown}; valid: {list(FAMILIES)}")
        return FamilySprings(**{f: _one_law(spec[f], f"{name}.{f}") for f in sorted(families)})
    if "law" not in keys:
        raise ValueError(
            f"{name} must name a law (law = one of {list(_SPEC_KEYS)}) or give laws per family "
            f"(keys among {list(FAMILIES)}), got keys {sorted(keys, key=str)}")
    return _one_law(spec, name)


def _one_law(spec: object, name: str) -> SpringLaw:
    if not isinstance(spec, Mapping):
        raise ValueError(f"{name} must be a table such as {{law = \"cubic\", beta = 100.0}}, "
                         f"got {spec!r}")
    law = spec.get("law")
    if not isinstance(law, str) or law not in _SPEC_KEYS:
        raise ValueError(f"{name}.law must be one of {list(_SPEC_KEYS)}, got {law!r}")
    unknown = sorted(set(spec) - set(_SPEC_KEYS[law]), key=str)
    if unknown:
        raise ValueError(f"{name} has unknown keys {unknown} for law {law!r}; valid: "
                         f"{list(_SPEC_KEYS[law])}")
    extra: dict[str, Any] = {}
    if "strain_range" in spec:
        raw = spec["strain_range"]
        try:
            extra["strain_range"] = _strain_range(_number(raw))
        except ValueError:
            raise ValueError(f"{name}.strain_range must be a number > 0 (the largest "
                             f"|l/l0 - 1| the law is meant for; inf never warns), "
                             f"got {raw!r}") from None
    if law == "linear":
        return LinearSpring(**extra)
    if "beta" not in spec:
        raise ValueError(f"{name} needs beta (the cubic coefficient: > 0 stiffens, < 0 softens) "
                         "for law 'cubic'")
    beta = _number(spec["beta"])
    if not math.isfinite(beta):
        raise ValueError(f"{name}.beta must be a finite number (> 0 stiffens, < 0 softens), "
                         f"got {spec['beta']!r}")
    return CubicSpring(beta, **extra)


def _number(value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        return math.nan
    return float(value)
