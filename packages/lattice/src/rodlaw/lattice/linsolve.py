"""Pluggable sparse linear solvers for the Newton and arc-length iterations.

A solver turns a :class:`~rodlaw.lattice.assembly.Tangent` into a
factorization with a ``solve(rhs)`` method (reused for several right-hand
sides) and reports whether the matrix was found positive definite.

Built-ins
---------
``"banded"`` (default)
    LAPACK band Cholesky (``dpbtrf``) for symmetric tangents, falling back to
    band LU with partial pivoting (``dgbtrf``) when the tangent is
    unsymmetric (follower loads, dead moments) or not positive definite. The
    lattice's layer-by-layer numbering makes the band narrow
    (``3 (ny nz + min(ny, nz)) + 2``), so this is both exact and fast.
``"superlu"``
    SciPy's SuperLU on the CSR matrix, any sparsity.

Any object with a ``factorize(tangent)`` method, or a plain callable
``f(csr_matrix, rhs) -> x``, can be passed as ``solver=``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol, runtime_checkable

import numpy as np
import scipy.sparse.linalg as spla
from scipy.linalg import lapack

from .assembly import Tangent

__all__ = [
    "BandedSolver",
    "CallableSolver",
    "Factorization",
    "LinearSolver",
    "SuperLUSolver",
    "is_positive_definite",
    "resolve_solver",
]


@runtime_checkable
class Factorization(Protocol):
    """A factorized tangent."""

    #: True/False when the factorization tells, None when it does not.
    positive_definite: bool | None

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """Solve ``K x = rhs`` for rhs of shape (n,) or (n, k)."""
        ...


@runtime_checkable
class LinearSolver(Protocol):
    """Factorizes tangents."""

    name: str

    def factorize(self, tangent: Tangent) -> Factorization: ...


class _Cholesky:
    positive_definite: bool | None = True

    def __init__(self, factor: np.ndarray) -> None:
        self._c = factor

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        x, info = lapack.dpbtrs(self._c, rhs, lower=1)
        if info != 0:  # pragma: no cover - LAPACK argument error
            raise RuntimeError(f"dpbtrs failed (info={info})")
        return np.asarray(x)


class _BandLU:
    def __init__(self, lu: np.ndarray, piv: np.ndarray, kd: int, pd: bool | None) -> None:
        self._lu, self._piv, self._kd = lu, piv, kd
        self.positive_definite = pd

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        x, info = lapack.dgbtrs(self._lu, self._kd, self._kd, rhs, self._piv)
        if info != 0:  # pragma: no cover - LAPACK argument error
            raise RuntimeError(f"dgbtrs failed (info={info})")
        return np.asarray(x)


class SingularTangentError(np.linalg.LinAlgError):
    """The tangent is singular to working precision."""


class BandedSolver:
    """Band Cholesky, or band LU where the tangent is unsymmetric or indefinite."""

    name = "banded"

    def factorize(self, tangent: Tangent) -> Factorization:
        pd: bool | None = None
        if tangent.symmetric:
            c, info = lapack.dpbtrf(tangent.lower_band(), lower=1, overwrite_ab=1)
            if info == 0:
                return _Cholesky(c)
            pd = False
        lu, piv, info = lapack.dgbtrf(tangent.general_band(), tangent.kd, tangent.kd,
                                      overwrite_ab=1)
        if info > 0:
            raise SingularTangentError(
                f"the tangent stiffness is singular (zero pivot at dof {info - 1}): the lattice "
                "is a mechanism at this state (check supports and springs) or exactly at a "
                "critical point")
        return _BandLU(lu, piv, tangent.kd, pd)


class _SuperLU:
    positive_definite: bool | None = None

    def __init__(self, lu: spla.SuperLU) -> None:
        self._lu = lu

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        return np.asarray(self._lu.solve(rhs))


class SuperLUSolver:
    """SciPy's SuperLU (any sparsity; slower than the band solver on lattices)."""

    name = "superlu"

    def factorize(self, tangent: Tangent) -> Factorization:
        try:
            return _SuperLU(spla.splu(tangent.csr.tocsc()))
        except RuntimeError as exc:
            raise SingularTangentError(f"SuperLU: {exc}") from exc


class _Deferred:
    positive_definite: bool | None = None

    def __init__(self, fn: Callable[..., np.ndarray], tangent: Tangent) -> None:
        self._fn, self._mat = fn, tangent.csr

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        if rhs.ndim == 2:
            return np.column_stack([self._fn(self._mat, rhs[:, j]) for j in range(rhs.shape[1])])
        return np.asarray(self._fn(self._mat, rhs))


class CallableSolver:
    """Wrap ``f(A_csr, rhs) -> x`` (e.g. ``scipy.sparse.linalg.spsolve``) as a solver."""

    def __init__(self, fn: Callable[..., np.ndarray], name: str | None = None) -> None:
        self._fn = fn
        self.name = name or getattr(fn, "__name__", "callable")

    def factorize(self, tangent: Tangent) -> Factorization:
        return _Deferred(self._fn, tangent)


_BUILTIN: dict[str, type] = {"banded": BandedSolver, "superlu": SuperLUSolver}


def resolve_solver(solver: str | LinearSolver | Callable[..., np.ndarray]) -> LinearSolver:
    """Turn ``solver=`` (a name, a LinearSolver or a callable) into a LinearSolver."""
    if isinstance(solver, str):
        try:
            return _BUILTIN[solver]()  # type: ignore[no-any-return]
        except KeyError:
            raise ValueError(
                f"solver must be one of {sorted(_BUILTIN)}, a LinearSolver or a callable "
                f"f(A, b) -> x; got {solver!r}") from None
    if hasattr(solver, "factorize"):
        return solver  # type: ignore[return-value]
    if callable(solver):
        return CallableSolver(solver)
    raise ValueError(f"solver must be a name, a LinearSolver or a callable, got {solver!r}")


def is_positive_definite(tangent: Tangent) -> bool:
    """Whether the symmetric tangent is positive definite (band Cholesky succeeds)."""
    if not tangent.symmetric:
        raise ValueError("positive definiteness is assessed on symmetric tangents only")
    _, info = lapack.dpbtrf(tangent.lower_band(), lower=1, overwrite_ab=1)
    return bool(info == 0)
