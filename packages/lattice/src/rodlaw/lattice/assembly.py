"""Vectorized residual and tangent of a spring lattice.

One energy per spring, ``U = k l0^2 * law.energy(l / l0)`` (each spring's own law: one for
all, or one per family, see :attr:`Lattice.spring_law`), gives the internal
force (its gradient) and the tangent stiffness (its Hessian). For a spring
from node a to node b with unit vector e, tension T and ``dT/dl``:

    grad_b = -grad_a = T e,
    K_aa = K_bb = -K_ab = dT/dl e e^T + T / l (I - e e^T).

The sparsity pattern and every scatter index are computed once per lattice;
each evaluation is a handful of array operations and one ``np.bincount``, with
no Python loop over springs or nodes. The tangent is assembled straight into
LAPACK's symmetric band storage (free degrees of freedom ordered for a narrow
band: layer by layer, or reverse Cuthill-McKee for general networks).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import reverse_cuthill_mckee

from .geometry import Lattice
from .loads import LoadModel

__all__ = ["Assembler", "SpringState", "Tangent"]


@dataclass
class SpringState:
    """Per-spring quantities at one configuration (arrays of shape (m,) or (m, 3))."""

    x: np.ndarray  # (n_nodes, 3) positions
    length: np.ndarray
    unit: np.ndarray
    tension: np.ndarray
    dtension: np.ndarray  # dT/dl
    strain: np.ndarray  # l / l0 - 1


class Tangent:
    """The tangent stiffness ``dR/du`` over the free degrees of freedom.

    The spring part is symmetric and kept in LAPACK lower band storage; a
    configuration-dependent load adds a dense, generally unsymmetric block on
    the tip-face degrees of freedom.

    Attributes
    ----------
    n : int
        Number of free degrees of freedom.
    kd : int
        Half bandwidth (number of sub-diagonals).
    symmetric : bool
        True when there is no load block (dead forces only).
    """

    def __init__(self, assembler: Assembler, kb: np.ndarray,
                 load_block: np.ndarray | None) -> None:
        self._asm = assembler
        self._kb = kb
        self.n = assembler.n_free
        self.kd = assembler.kd
        self.load_block = load_block
        self.symmetric = load_block is None

    @cached_property
    def _kb_signed(self) -> np.ndarray:
        flat = self._kb.reshape(-1)
        return np.concatenate([flat, -flat])

    def lower_band(self) -> np.ndarray:
        """Lower band of the symmetric spring part, Fortran-ordered shape (kd + 1, n).

        A fresh array on every call (factorizations may overwrite it).
        """
        asm = self._asm
        vals = self._kb_signed[asm.band_src]
        flat = np.bincount(asm.band_target, weights=vals, minlength=(self.kd + 1) * self.n)
        return flat.reshape(self.n, self.kd + 1).T

    def general_band(self) -> np.ndarray:
        """Full band with ``kd`` extra rows for LU fill, shape (3 kd + 1, n), Fortran order.

        Row ``2 kd + i - j`` of column ``j`` holds ``A[i, j]`` (LAPACK ``gbtrf`` layout).
        """
        kd, n = self.kd, self.n
        low = self.lower_band()
        ab = np.zeros((3 * kd + 1, n), order="F")
        ab[2 * kd:, :] = low
        for d in range(1, kd + 1):  # mirror the strict lower band into the upper band
            ab[2 * kd - d, d:] = low[d, : n - d]
        if self.load_block is not None:
            dofs, block = self._asm.tip_dofs, self.load_block
            keep = dofs >= 0
            rows, cols = np.meshgrid(dofs[keep], dofs[keep], indexing="ij")
            ab[2 * kd + rows - cols, cols] -= block[np.ix_(keep, keep)]
        return ab

    @cached_property
    def csr(self) -> sp.csr_matrix:
        """The tangent as a CSR matrix (for general sparse solvers and products)."""
        asm = self._asm
        vals = self._kb_signed[asm.band_src]
        rows, cols = asm._lower_rows, asm._lower_cols
        strict = rows != cols
        mat = sp.coo_matrix(
            (np.concatenate([vals, vals[strict]]),
             (np.concatenate([rows, cols[strict]]), np.concatenate([cols, rows[strict]]))),
            shape=(self.n, self.n)).tocsr()
        if self.load_block is not None:
            dofs = asm.tip_dofs
            keep = dofs >= 0
            rows, cols = np.meshgrid(dofs[keep], dofs[keep], indexing="ij")
            mat = mat - sp.csr_matrix(
                (self.load_block[np.ix_(keep, keep)].ravel(), (rows.ravel(), cols.ravel())),
                shape=mat.shape)
        mat.sum_duplicates()
        return mat

    def matvec(self, v: np.ndarray) -> np.ndarray:
        return self.csr @ v


class Assembler:
    """Residual and tangent of a lattice under a load, over its free degrees of freedom.

    Parameters
    ----------
    lattice : Lattice
    load : LoadModel
    ordering : {"auto", "natural", "rcm"}
        Numbering of the free degrees of freedom. ``auto`` keeps the natural
        (layer by layer) numbering unless reverse Cuthill-McKee narrows the band.
    """

    def __init__(self, lattice: Lattice, load: LoadModel, ordering: str = "auto") -> None:
        if ordering not in ("auto", "natural", "rcm"):
            raise ValueError(f"ordering must be 'auto', 'natural' or 'rcm', got {ordering!r}")
        self.lattice = lattice
        self.load = load
        n = lattice.n_nodes
        a, b = lattice.springs[:, 0], lattice.springs[:, 1]
        self._a, self._b = a, b
        self._k = lattice.stiffness
        self._l0 = lattice.rest_length
        tip = load.tip
        node_order = self._node_order(ordering, n, a, b, tip, lattice.layers is not None)
        free = ~lattice.fixed
        dof = np.full((n, 3), -1, dtype=np.int64)
        ordered_free = free[node_order]
        dof_ordered = np.full((n, 3), -1, dtype=np.int64)
        dof_ordered[ordered_free] = np.arange(int(ordered_free.sum()))
        dof[node_order] = dof_ordered
        self.dof = dof
        self.n_free = int(free.sum())
        if self.n_free == 0:
            raise ValueError("the lattice has no free degree of freedom (everything is fixed)")
        self.free = free
        self.tip_dofs = dof[tip].reshape(-1)

        da, db = dof[a], dof[b]
        # residual scatter: spring force on a (-T e) and b (+T e), fixed dofs to a dump slot
        dump = self.n_free
        self._res_index = np.concatenate([np.where(da < 0, dump, da).ravel(),
                                          np.where(db < 0, dump, db).ravel()])
        # tangent scatter: blocks (a,a,+), (b,b,+), (a,b,-), (b,a,-) of the 3x3 spring block
        blocks = ((da, da, 1.0), (db, db, 1.0), (da, db, -1.0), (db, da, -1.0))
        m = a.size
        src_base = np.arange(m * 9, dtype=np.int64).reshape(m, 3, 3)
        kd = 0
        if tip.size:
            td = self.tip_dofs[self.tip_dofs >= 0]
            kd = int(td.max() - td.min()) if td.size else 0
        band_src, band_rows, band_cols, band_sign = [], [], [], []
        for p, q, sign in blocks:
            rows = np.broadcast_to(p[:, :, None], (m, 3, 3))
            cols = np.broadcast_to(q[:, None, :], (m, 3, 3))
            low = (cols >= 0) & (rows >= cols)  # rows >= cols >= 0: lower triangle, free
            r, c = rows[low], cols[low]
            if r.size:
                kd = max(kd, int(np.max(r - c)))
            band_src.append(src_base[low])
            band_rows.append(r)
            band_cols.append(c)
            band_sign.append(np.full(r.size, sign < 0))
        self.kd = kd
        rows = np.concatenate(band_rows)
        cols = np.concatenate(band_cols)
        # Fortran layout of the (kd + 1, n) lower band; sorted for a cache-friendly scatter
        target = cols * (kd + 1) + (rows - cols)
        order = np.argsort(target)
        self.band_target = target[order]
        # index into the spring blocks followed by their negatives (no sign multiply)
        self.band_src = (np.concatenate(band_src) + np.concatenate(band_sign) * (9 * m))[order]
        self._lower_rows = rows[order]
        self._lower_cols = cols[order]
        extent = float(np.max(np.abs(lattice.nodes))) + float(np.max(self._l0))
        eps = float(np.finfo(float).eps)
        #: displacement below which a correction is lost in the positions' round-off
        self.position_roundoff = 8.0 * eps * extent
        #: estimated force noise of one residual evaluation (positions carry an
        #: error ~ eps * extent, which each spring turns into k * eps * extent)
        self.roundoff_floor = eps * np.sqrt(self.n_free) * float(np.max(self._k)) * extent

    @staticmethod
    def _node_order(ordering: str, n: int, a: np.ndarray, b: np.ndarray,
                    tip: np.ndarray, self_layers: bool) -> np.ndarray:
        # a cantilever numbered layer by layer already has the narrowest band
        natural = np.arange(n)
        if ordering == "natural" or (ordering == "auto" and self_layers):
            return natural
        graph = sp.coo_matrix((np.ones(a.size), (a, b)), shape=(n, n))
        graph = (graph + graph.T).tocsr()
        rcm = np.asarray(reverse_cuthill_mckee(graph, symmetric_mode=True), dtype=np.int64)
        if ordering == "rcm":
            return rcm

        def bandwidth(order: np.ndarray) -> int:
            pos = np.empty(n, dtype=np.int64)
            pos[order] = np.arange(n)
            bw = int(np.max(np.abs(pos[a] - pos[b])))
            if tip.size:
                bw = max(bw, int(pos[tip].max() - pos[tip].min()))
            return bw

        return rcm if bandwidth(rcm) < bandwidth(natural) else natural

    # ------------------------------------------------------------------ state
    def full_positions(self, u: np.ndarray) -> np.ndarray:
        """Node positions (n_nodes, 3) from free displacements u (n_free,)."""
        x = self.lattice.nodes.copy()
        x[self.free] += u[self.dof[self.free]]
        return x

    def free_vector(self, v: np.ndarray) -> np.ndarray:
        """Restrict a nodal array (n_nodes, 3) to the free degrees of freedom (n_free,)."""
        out = np.empty(self.n_free)
        out[self.dof[self.free]] = v[self.free]
        return out

    def state(self, x: np.ndarray) -> SpringState:
        """Spring lengths, directions and tensions at positions x (n_nodes, 3)."""
        d = x[self._b] - x[self._a]
        length = np.sqrt(np.einsum("ij,ij->i", d, d))
        unit = d / length[:, None]
        stretch = length / self._l0
        law = self.lattice.spring_law  # per family where the lattice has a FamilySprings
        tension = self._k * self._l0 * law.tension(stretch)
        dtension = self._k * law.dtension(stretch)
        return SpringState(x=x, length=length, unit=unit, tension=tension, dtension=dtension,
                           strain=stretch - 1.0)

    def energy(self, st: SpringState) -> float:
        """Stored elastic energy of the springs."""
        stretch = st.length / self._l0
        return float(np.sum(self._k * self._l0**2 * self.lattice.spring_law.energy(stretch)))

    def external(self, st: SpringState, lam: float) -> np.ndarray:
        """External nodal forces (n_nodes, 3) at load factor lam."""
        return self.load.forces(st.x, lam)

    def residual(self, st: SpringState, lam: float) -> np.ndarray:
        """Out-of-balance force ``f_int - f_ext`` over the free dofs, shape (n_free,)."""
        return self.internal_force(st) - self.free_vector(self.external(st, lam))

    def internal_force(self, st: SpringState) -> np.ndarray:
        """Spring forces ``dU/du`` over the free dofs, shape (n_free,)."""
        te = st.tension[:, None] * st.unit
        vals = np.concatenate([-te.ravel(), te.ravel()])
        return np.bincount(self._res_index, weights=vals, minlength=self.n_free + 1)[:-1]

    def tangent(self, st: SpringState, lam: float) -> Tangent:
        """Tangent stiffness ``dR/du`` at the state (spring part + load stiffness)."""
        e = st.unit
        geo = st.tension / st.length
        kb = (st.dtension - geo)[:, None, None] * (e[:, :, None] * e[:, None, :])
        kb[:, [0, 1, 2], [0, 1, 2]] += geo[:, None]
        block = self.load.jacobian(st.x, lam)
        return Tangent(self, kb, block)
