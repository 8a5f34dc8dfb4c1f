"""Loads: a tip wrench spread over the tip face, and plain nodal forces.

The tip wrench (F, M about the centroid of the tip face) is spread over the
``n`` tip nodes by the minimum-norm rule

    f_i = F / n + w x r_i,   J w = M,   J = sum_i (|r_i|^2 I - r_i r_i^T),

with ``r_i`` measured from the deformed tip centroid: the nodal forces sum to
F and their moment about the centroid is M in the deformed configuration.
``dead`` loads keep the global components of F and M; ``follower`` loads keep
their components in the tip frame (the best-fit rotation of the tip layer).
The derivative of the nodal forces with respect to the tip positions (the load
stiffness) is computed exactly; it vanishes only for a dead force alone.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ._checks import MAX_MAGNITUDE, load_vector3
from .geometry import Lattice
from .rotations import best_fit_rotation, skew

__all__ = ["NodalLoad", "TipLoad", "tip_wrench_forces"]


def _same(a: object, b: object) -> bool:
    return type(a) is type(b) and all(
        np.array_equal(getattr(a, f), getattr(b, f)) for f in a.__dataclass_fields__)  # type: ignore[attr-defined]


@dataclass(frozen=True, eq=False)
class TipLoad:
    """A wrench at the free end of a cantilever.

    Parameters
    ----------
    force : array_like of shape (3,)
        Tip force F (lattice units of force), finite, ``|F| <= 1e100``.
    moment : array_like of shape (3,)
        Tip moment M about the centroid of the tip face, finite, ``|M| <= 1e100``
        (larger loads overflow the solve; see ``rodlaw.lattice._checks.MAX_MAGNITUDE``).
    follower : bool
        False (dead): global components fixed. True: components in the tip
        section's frame fixed (they rotate with the tip).
    """

    force: Any = (0.0, 0.0, 0.0)
    moment: Any = (0.0, 0.0, 0.0)
    follower: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "force", load_vector3(self.force, "force"))
        object.__setattr__(self, "moment", load_vector3(self.moment, "moment"))
        if not isinstance(self.follower, bool | np.bool_):
            raise ValueError(f"follower must be True or False, got {self.follower!r}")
        object.__setattr__(self, "follower", bool(self.follower))

    def __eq__(self, other: object) -> bool:
        return _same(self, other)

    __hash__ = None  # type: ignore[assignment]

    @property
    def configuration_dependent(self) -> bool:
        """True when the nodal forces change with the deformation (load stiffness != 0)."""
        return self.follower or bool(np.any(self.moment != 0))

    def to_dict(self) -> dict[str, Any]:
        return {"type": "tip", "force": self.force.tolist(), "moment": self.moment.tolist(),
                "follower": self.follower}


@dataclass(frozen=True, eq=False)
class NodalLoad:
    """Dead forces on given nodes.

    Parameters
    ----------
    nodes : array_like of int, shape (k,)
        Node ids.
    forces : array_like of shape (k, 3)
        Force on each node (global components, fixed), finite, each of magnitude at most
        1e100 (larger loads overflow the solve).
    """

    nodes: Any
    forces: Any = field(default=None)

    def __post_init__(self) -> None:
        nodes = np.atleast_1d(np.asarray(self.nodes, dtype=np.int64))
        forces = np.asarray(self.forces, dtype=float)
        if forces.ndim == 1 and forces.size == 3 * nodes.size:  # flat (fx, fy, fz, fx, ...)
            forces = forces.reshape(nodes.size, 3)
        if nodes.ndim != 1 or forces.shape != (nodes.size, 3):
            raise ValueError(
                f"NodalLoad needs forces of shape ({nodes.size}, 3) for {nodes.size} nodes, "
                f"got {forces.shape}")
        if not np.all(np.isfinite(forces)):
            raise ValueError("NodalLoad forces must be finite")
        if forces.size:
            # scaled norms (no overflow for components near 1e308)
            scale = np.max(np.abs(forces), axis=1)
            safe = np.where(scale > 0, scale, 1.0)
            size = scale * np.linalg.norm(forces / safe[:, None], axis=1)
            if np.max(size) > MAX_MAGNITUDE:
                raise ValueError(
                    f"NodalLoad forces must each have magnitude at most {MAX_MAGNITUDE:g} (larger "
                    f"loads overflow the solve's norms and products), got {np.max(size):.3g} "
                    f"on node {int(nodes[int(np.argmax(size))])}")
        object.__setattr__(self, "nodes", nodes)
        object.__setattr__(self, "forces", forces)

    configuration_dependent = False

    def __eq__(self, other: object) -> bool:
        return _same(self, other)

    __hash__ = None  # type: ignore[assignment]

    def to_dict(self) -> dict[str, Any]:
        return {"type": "nodal", "nodes": self.nodes.tolist(), "forces": self.forces.tolist()}


def load_from_dict(spec: dict[str, Any]) -> TipLoad | NodalLoad:
    """Rebuild a load from its ``to_dict()`` form."""
    if spec.get("type") == "tip":
        return TipLoad(spec["force"], spec["moment"], bool(spec["follower"]))
    if spec.get("type") == "nodal":
        return NodalLoad(spec["nodes"], spec["forces"])
    raise ValueError(f"unknown load description {spec!r}")


def tip_wrench_forces(
    x: np.ndarray,
    reference: np.ndarray,
    force: np.ndarray,
    moment: np.ndarray,
    follower: bool,
    jacobian: bool = False,
) -> tuple[np.ndarray, np.ndarray | None]:
    """Nodal forces of a tip wrench and their derivative.

    Parameters
    ----------
    x : ndarray of shape (n, 3)
        Current positions of the tip-face nodes.
    reference : ndarray of shape (n, 3)
        Their reference positions (defines the tip frame of follower loads).
    force, moment : ndarray of shape (3,)
        The wrench (global components if dead, tip-frame components if follower).
    follower : bool
        Whether the wrench rotates with the tip frame.
    jacobian : bool
        Also return ``d f / d x`` as a dense array of shape (3n, 3n) with
        ``K[3a + p, 3b + q] = d f[a, p] / d x[b, q]``.

    Returns
    -------
    forces : ndarray of shape (n, 3)
    jac : ndarray of shape (3n, 3n) or None
    """
    n = x.shape[0]
    r = x - x.mean(axis=0)
    if follower:
        rot, s = best_fit_rotation(x, reference)
        fg, mg = rot @ force, rot @ moment
    else:
        fg, mg = force, moment
    has_moment = bool(np.any(mg != 0))
    if has_moment:
        jmat = np.sum(r * r) * np.eye(3) - r.T @ r
        jinv = np.linalg.inv(jmat)
        w = jinv @ mg
    else:
        w = np.zeros(3)
    forces = fg / n + np.cross(w, r)
    if not jacobian:
        return forces, None

    eye = np.eye(3)
    # d(J w)/dx_b at fixed w: A_b = 2 w r_b^T - (r_b . w) I - r_b w^T
    a_b = (2.0 * w[None, :, None] * r[:, None, :] - (r @ w)[:, None, None] * eye
           - r[:, :, None] * w[None, None, :])
    dm_b = np.zeros((n, 3, 3))
    df_b = np.zeros((n, 3, 3))
    if follower:
        p = reference - reference.mean(axis=0)
        g = np.linalg.inv(np.trace(s) * eye - s)
        omega_b = g @ skew(p) @ rot.T  # (n, 3, 3): d omega / d x_b
        df_b = -(rot @ skew(force)) @ omega_b
        dm_b = -(rot @ skew(moment)) @ omega_b
    dw_b = jinv @ (dm_b - a_b) if has_moment else np.zeros((n, 3, 3))
    # df_a/dx_b = dFg/dx_b / n - [r_a]x dw/dx_b + [w]x (delta_ab - 1/n)
    rx = skew(r)
    wx = skew(w)
    jac = df_b[None, :, :, :] / n - np.einsum("aij,bjk->abik", rx, dw_b)
    jac -= wx / n
    jac[np.arange(n), np.arange(n)] += wx
    return forces, jac.transpose(0, 2, 1, 3).reshape(3 * n, 3 * n)


_HINT = " (e.g. TipLoad(force=(0, 0.004, 0)))"


def _describe(value: object) -> str:
    text = repr(value)
    if len(text) > 60:
        text = text[:57] + "..."
    return f"{text} ({type(value).__name__})"


class LoadModel:
    """The external forces of a set of loads on a lattice, as functions of the state.

    ``forces(x, lam)`` gives the nodal forces (n_nodes, 3) at load factor
    ``lam``; ``jacobian(x, lam)`` the load stiffness of the configuration-
    dependent part, as (node ids of the tip face, dense (3n_t, 3n_t) block).
    """

    def __init__(self, lattice: Lattice, loads: TipLoad | NodalLoad | Iterable[Any]) -> None:
        items: Sequence[Any]
        accepted = "load must be a TipLoad, a NodalLoad or a list of them"
        if isinstance(loads, TipLoad | NodalLoad):
            items = [loads]
        elif isinstance(loads, str | bytes | Mapping) or not isinstance(loads, Iterable):
            raise TypeError(f"{accepted}, got {_describe(loads)}{_HINT}")
        else:
            items = list(loads)
        if not items:
            raise ValueError(f"{accepted}, got an empty {type(loads).__name__}")
        self.loads: list[TipLoad | NodalLoad] = []
        constant = np.zeros((lattice.n_nodes, 3))
        self._wrenches: list[TipLoad] = []
        for item in items:
            if isinstance(item, TipLoad):
                tip = lattice.tip_nodes if lattice.layers is not None else None
                if tip is None:
                    raise ValueError("a TipLoad needs a cantilever lattice (Lattice.cantilever); "
                                     "use NodalLoad for other networks")
                if item.configuration_dependent:
                    self._wrenches.append(item)
                else:
                    constant[tip] += item.force / tip.size
            elif isinstance(item, NodalLoad):
                nodes = item.nodes
                if nodes.size and (nodes.min() < 0 or nodes.max() >= lattice.n_nodes):
                    raise ValueError(f"NodalLoad nodes must lie in 0..{lattice.n_nodes - 1}")
                np.add.at(constant, item.nodes, item.forces)
            else:
                raise TypeError(f"unknown load {_describe(item)} in the list: {accepted}{_HINT}")
            self.loads.append(item)
        self.constant = constant
        self.tip = lattice.tip_nodes if self._wrenches else np.zeros(0, dtype=np.int64)
        self._tip_reference = lattice.nodes[self.tip]

    @property
    def conservative(self) -> bool:
        """True when all loads are dead forces (the tangent is then symmetric)."""
        return not self._wrenches

    def forces(self, x: np.ndarray, lam: float) -> np.ndarray:
        out = lam * self.constant
        for w in self._wrenches:
            f, _ = tip_wrench_forces(x[self.tip], self._tip_reference, w.force, w.moment,
                                     w.follower)
            out[self.tip] += lam * f
        return out

    def jacobian(self, x: np.ndarray, lam: float) -> np.ndarray | None:
        if not self._wrenches:
            return None
        total = np.zeros((3 * self.tip.size, 3 * self.tip.size))
        for w in self._wrenches:
            _, jac = tip_wrench_forces(x[self.tip], self._tip_reference, w.force, w.moment,
                                       w.follower, jacobian=True)
            total += lam * jac  # type: ignore[operator]
        return total

    def to_list(self) -> list[dict[str, Any]]:
        return [item.to_dict() for item in self.loads]
