"""Independent OpenSeesPy reference solver for the spring-lattice cantilever.

The peer of the lattice benchmark (``rodlaw bench lattice``: the ``peers`` family, see
:mod:`rodlaw.bench.lattice`) and of the committed fixture
``tests/lattice/fixtures/opensees_tips.json``. This module rebuilds the cubic spring lattice
of the seed paper from its verbal description, without importing rodlaw.lattice, and solves
its large-displacement static equilibrium under a dead tip force with OpenSeesPy
(``corotTruss`` elements, full Newton, load control, an exact sparse direct solver). It
serves as a trusted peer for rodlaw's own lattice solver.

The lattice
-----------
Node ``(i, j, k)`` with ``i = 0..cells``, ``j = 0..ny-1``, ``k = 0..nz-1`` sits at
``x = i h``, ``y = (j - (ny - 1) / 2) h``, ``z = (k - (nz - 1) / 2) h``. Every unit
cube carries one spring on each of its 12 edges and on both diagonals of each of
its 6 faces; shared edges and faces get their springs once. The layer ``i = 0``
is clamped, and springs joining two clamped nodes are left out (they carry no
load; the paper's clamp face has no springs), so a 30-cell 2x2 cantilever has
124 nodes and 540 springs. Each spring has tension ``k (l - l0)``, which a
``corotTruss`` of area 1 and modulus ``k l0`` reproduces exactly.

Only numpy is imported at module level; openseespy is imported inside the
functions that need it, so this module imports on a machine without it
(``pip install 'rodlaw-bench[peers]'`` installs it; it also needs Debian's libblas3
and liblapack3).
"""

from __future__ import annotations

import importlib
import importlib.util
import logging
import os
import tempfile
import time
from importlib import metadata
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "available",
    "build_lattice",
    "equilibrium_residual",
    "installed",
    "opensees_version",
    "solve_opensees",
]

logger = logging.getLogger(__name__)

_EDGE_OFFSETS = (
    # The 8 corners of a unit cube as (di, dj, dk) offsets.
    (0, 0, 0),
    (1, 0, 0),
    (0, 1, 0),
    (1, 1, 0),
    (0, 0, 1),
    (1, 0, 1),
    (0, 1, 1),
    (1, 1, 1),
)


def available() -> bool:
    """Tell whether openseespy can be imported here.

    Returns
    -------
    bool
        True when ``openseespy.opensees`` imports (its shared libraries, such as
        Debian's libblas3 and liblapack3, are present), False otherwise.
    """
    try:
        importlib.import_module("openseespy.opensees")
    except Exception as exc:  # ImportError, or OSError from a missing shared library
        logger.debug("openseespy is not available: %s", exc)
        return False
    return True


def installed() -> bool:
    """Tell whether an openseespy distribution is installed, without importing it.

    Importing openseespy makes OpenSees print a line to stdout when the process exits, so a
    process whose stdout is a machine-readable document (``rodlaw bench --json``) asks this
    and runs the solves in a child process.

    Returns
    -------
    bool
        True when ``openseespy`` can be found on the import path (it may still fail to import:
        see :func:`available`).
    """
    try:
        return importlib.util.find_spec("openseespy") is not None
    except (ImportError, ValueError):  # a broken or blocked entry on the import path
        return False


def opensees_version() -> str:
    """Return the installed openseespy distribution version.

    Returns
    -------
    str
        The version string of the ``openseespy`` distribution, for example
        ``"3.7.1.2"``, or ``"unknown"`` when its metadata cannot be read.
    """
    try:
        return metadata.version("openseespy")
    except metadata.PackageNotFoundError:
        return "unknown"


def build_lattice(
    cells: int, section: tuple[int, int] = (2, 2), spacing: float = 1.0
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Build the node positions and spring list of the cantilever lattice.

    Parameters
    ----------
    cells : int
        Number of unit cells along +x (at least 1).
    section : tuple of int
        Nodes ``(ny, nz)`` across the section, each at least 2.
    spacing : float
        Cube edge length ``h``.

    Returns
    -------
    positions : ndarray of shape (n_nodes, 3)
        Rest positions, nodes ordered i-major, then j, then k:
        ``index = (i * ny + j) * nz + k``.
    springs : ndarray of shape (n_springs, 2)
        Node index pairs ``(a, b)`` with ``a < b``, sorted, without duplicates
        and without springs whose two nodes both lie in the clamped layer.

    Raises
    ------
    ValueError
        If ``cells < 1`` or a section count is below 2.
    """
    ny, nz = (int(n) for n in section)
    if cells < 1 or ny < 2 or nz < 2:
        raise ValueError(
            f"need cells >= 1 and a section of at least 2x2 nodes, got cells={cells}, "
            f"section={section}"
        )
    i, j, k = np.meshgrid(np.arange(cells + 1), np.arange(ny), np.arange(nz), indexing="ij")
    positions = np.column_stack(
        [
            i.ravel() * spacing,
            (j.ravel() - (ny - 1) / 2.0) * spacing,
            (k.ravel() - (nz - 1) / 2.0) * spacing,
        ]
    ).astype(np.float64)

    # Corner pairs of one cube that are edges (differ in one offset) or face
    # diagonals (differ in two offsets); body diagonals (three) get no spring.
    corners = np.array(_EDGE_OFFSETS)
    pairs = [
        (a, b)
        for a in range(8)
        for b in range(a + 1, 8)
        if int(np.abs(corners[a] - corners[b]).sum()) in (1, 2)
    ]
    ci, cj, ck = np.meshgrid(np.arange(cells), np.arange(ny - 1), np.arange(nz - 1), indexing="ij")
    origin = np.column_stack([ci.ravel(), cj.ravel(), ck.ravel()])

    def index(ijk: NDArray[np.int64]) -> NDArray[np.int64]:
        return (ijk[:, 0] * ny + ijk[:, 1]) * nz + ijk[:, 2]

    ends = []
    for a, b in pairs:
        na = index(origin + corners[a])
        nb = index(origin + corners[b])
        ends.append(np.column_stack([np.minimum(na, nb), np.maximum(na, nb)]))
    springs = np.unique(np.concatenate(ends), axis=0)
    in_clamp = ny * nz
    springs = springs[~((springs[:, 0] < in_clamp) & (springs[:, 1] < in_clamp))]
    return positions, springs.astype(np.int64)


def equilibrium_residual(
    positions: NDArray[np.float64],
    springs: NDArray[np.int64],
    displacements: NDArray[np.float64],
    loads: NDArray[np.float64],
    fixed: NDArray[np.bool_],
    stiffness: float = 1.0,
) -> NDArray[np.float64]:
    """Compute the out-of-balance nodal force of the lattice in numpy.

    This is an independent check of an OpenSees solution: spring tension
    ``k (l - l0)`` along each deformed spring, summed at the nodes, minus the
    applied loads, on the free nodes only.

    Parameters
    ----------
    positions : ndarray of shape (n_nodes, 3)
        Rest positions.
    springs : ndarray of shape (n_springs, 2)
        Node index pairs.
    displacements : ndarray of shape (n_nodes, 3)
        Nodal displacements.
    loads : ndarray of shape (n_nodes, 3)
        Applied nodal forces.
    fixed : ndarray of shape (n_nodes,)
        True for clamped nodes, whose residual (a reaction) is set to zero.
    stiffness : float
        Spring constant ``k``.

    Returns
    -------
    ndarray of shape (n_nodes, 3)
        Internal minus external force at each free node (zero at clamped nodes).
    """
    a, b = springs[:, 0], springs[:, 1]
    rest = positions[b] - positions[a]
    current = rest + displacements[b] - displacements[a]
    l0 = np.linalg.norm(rest, axis=1)
    length = np.linalg.norm(current, axis=1)
    force = (stiffness * (length - l0) / length)[:, None] * current
    internal = np.zeros_like(positions)
    np.add.at(internal, a, -force)
    np.add.at(internal, b, force)
    residual = internal - loads
    residual[fixed] = 0.0
    return residual


def solve_opensees(
    cells: int,
    section: tuple[int, int] = (2, 2),
    force: tuple[float, float, float] = (0.0, 0.0, 0.0),
    spacing: float = 1.0,
    stiffness: float = 1.0,
    steps: int = 10,
    tol: float = 1e-14,
    test: str = "NormDispIncr",
    max_iter: int = 100,
    system: str = "UmfPack",
) -> dict[str, Any]:
    """Solve the lattice cantilever under a dead tip force with OpenSeesPy.

    Parameters
    ----------
    cells : int
        Number of unit cells along +x.
    section : tuple of int
        Nodes ``(ny, nz)`` across the section.
    force : tuple of float
        Total dead tip force ``(Fx, Fy, Fz)``, spread as ``F / (ny nz)`` over
        the nodes of the last layer (no moment).
    spacing : float
        Cube edge length ``h``.
    stiffness : float
        Spring constant ``k`` of every spring.
    steps : int
        Number of equal load increments of the load-controlled Newton solve.
    tol : float
        Relative convergence tolerance on the root-mean-square per free degree
        of freedom: with ``n`` free degrees of freedom, the 2-norm of the Newton
        displacement increment must fall below ``tol * L * sqrt(n)`` for
        ``"NormDispIncr"`` (``L = cells h``), and the 2-norm of the
        out-of-balance force below ``tol * k h * sqrt(n)`` for
        ``"NormUnbalance"``. Round-off sets a floor near 1e-15 of these scales.
    test : {"NormDispIncr", "NormUnbalance"}
        OpenSees convergence test.
    max_iter : int
        Newton iterations allowed per load step.
    system : str
        OpenSees linear system of equations: ``"UmfPack"`` (sparse LU, the
        default), or another exact direct one such as ``"SparseSYM"``,
        ``"ProfileSPD"`` or ``"BandSPD"`` (these need a symmetric positive
        definite tangent, which a stable equilibrium under dead loads has).

    Returns
    -------
    dict
        ``tip_displacement`` (list of 3 floats, mean displacement of the tip
        layer), ``displacements`` (ndarray of shape (n_nodes, 3), nodes
        i-major then j then k), ``positions`` (rest positions, same order),
        ``n_nodes``, ``n_springs``, ``seconds`` (wall time of the analysis
        alone, ``time.perf_counter``), ``steps``, ``iterations`` (Newton
        iterations per step), ``test``, ``tol`` (relative), ``tol_abs``,
        ``residual_max`` (largest out-of-balance force component, recomputed
        in numpy), ``load_factor`` (final load factor, 1 up to round-off), ``system``
        and ``opensees_version``.

    Raises
    ------
    ImportError
        If openseespy cannot be imported (install it, and Debian's libblas3
        and liblapack3).
    ValueError
        If ``steps < 1`` or ``test`` is unknown.
    RuntimeError
        If a load step fails to converge; try more ``steps`` or a looser ``tol``.
    """
    import openseespy.opensees as ops

    if steps < 1:
        raise ValueError(f"steps must be at least 1, got {steps}")
    ny, nz = (int(n) for n in section)
    positions, springs = build_lattice(cells, (ny, nz), spacing)
    n_nodes = positions.shape[0]
    n_layer = ny * nz
    f = np.asarray(force, dtype=np.float64)
    rms = float(np.sqrt(3 * (n_nodes - n_layer)))
    if test == "NormDispIncr":
        tol_abs = tol * cells * spacing * rms
    elif test == "NormUnbalance":
        tol_abs = tol * stiffness * spacing * rms
    else:
        raise ValueError(f"test must be 'NormDispIncr' or 'NormUnbalance', got {test!r}")

    ops.wipe()
    log_fd, log_path = tempfile.mkstemp(prefix="opensees_peer_", suffix=".log")
    os.close(log_fd)
    ops.logFile(log_path, "-noEcho")
    try:
        ops.model("basic", "-ndm", 3, "-ndf", 3)
        for tag, (x, y, z) in enumerate(positions, start=1):
            ops.node(tag, float(x), float(y), float(z))
        for tag in range(1, n_layer + 1):
            ops.fix(tag, 1, 1, 1)

        # One Elastic material per distinct rest length (edge, face diagonal)
        # with E = k * l0 and A = 1, so that E A / l0 = k exactly.
        l0 = np.linalg.norm(positions[springs[:, 1]] - positions[springs[:, 0]], axis=1)
        kinds, first, kind = np.unique(
            np.round(l0 / spacing, 6), return_index=True, return_inverse=True
        )
        for mat_tag, rest in enumerate(l0[first], start=1):
            ops.uniaxialMaterial("Elastic", mat_tag, float(stiffness * rest))
        for tag, ((a, b), mat) in enumerate(zip(springs, kind, strict=True), start=1):
            ops.element("corotTruss", tag, int(a) + 1, int(b) + 1, 1.0, int(mat) + 1)
        logger.debug("%d spring kinds, rest lengths %s", kinds.size, l0[first])

        ops.timeSeries("Linear", 1)
        ops.pattern("Plain", 1, 1)
        per_node = f / n_layer
        for tag in range(n_nodes - n_layer + 1, n_nodes + 1):
            ops.load(tag, *(float(c) for c in per_node))

        ops.constraints("Plain")
        ops.numberer("RCM")
        ops.system(system)
        ops.test(test, tol_abs, max_iter, 0, 2)
        ops.algorithm("Newton")
        ops.integrator("LoadControl", 1.0 / steps)
        ops.analysis("Static")

        iterations: list[int] = []
        start = time.perf_counter()
        for step in range(steps):
            if ops.analyze(1) != 0:
                with open(log_path, encoding="utf-8", errors="replace") as handle:
                    message = handle.read()[-2000:]
                raise RuntimeError(
                    f"OpenSees failed to converge in load step {step + 1}/{steps} "
                    f"({test}, tol_abs={tol_abs:.3g}, max_iter={max_iter}); try more "
                    f"steps or a looser tol. OpenSees said: {message.strip()}"
                )
            iterations.append(int(ops.testIter()))
        seconds = time.perf_counter() - start
        load_factor = float(ops.getLoadFactor(1))

        displacements = np.array(
            [ops.nodeDisp(tag) for tag in range(1, n_nodes + 1)], dtype=np.float64
        )
    finally:
        ops.wipe()
        ops.logFile(os.devnull)  # restore echo to stderr
        os.unlink(log_path)

    loads = np.zeros_like(positions)
    loads[-n_layer:] = f / n_layer
    fixed = np.zeros(n_nodes, dtype=bool)
    fixed[:n_layer] = True
    residual = equilibrium_residual(positions, springs, displacements, loads, fixed, stiffness)
    tip = displacements[-n_layer:].mean(axis=0)
    logger.debug(
        "OpenSees lattice %d cells %dx%d, F=%s: tip=%s in %.3f s, iterations %s",
        cells,
        ny,
        nz,
        f.tolist(),
        tip.tolist(),
        seconds,
        iterations,
    )
    return {
        "tip_displacement": [float(c) for c in tip],
        "displacements": displacements,
        "positions": positions,
        "n_nodes": int(n_nodes),
        "n_springs": int(springs.shape[0]),
        "seconds": float(seconds),
        "steps": int(steps),
        "iterations": iterations,
        "test": test,
        "tol": float(tol),
        "tol_abs": float(tol_abs),
        "residual_max": float(np.abs(residual).max()),
        "load_factor": load_factor,
        "system": system,
        "opensees_version": opensees_version(),
    }
