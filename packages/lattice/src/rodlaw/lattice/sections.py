"""What a rod model sees of a cantilever lattice: centerline, section frames, resultants.

- centerline: the mean of each layer's nodes, stations ``s_i = i h``, i = 0..cells;
- section frames: each layer's best-fit rotation, as directors ``(a1, a2, a3)``
  with ``a1 = +y``, ``a2 = +z``, ``a3 = +x`` at rest;
- section curvature: the rotation vector of ``D_i^T D_{i+1}`` over h, in the
  body frame, at the midpoints ``s = (i + 1/2) h``;
- section resultants: the force and moment that the springs crossing the cut
  between layers i and i+1 exert on the part [0, s] (DESIGN.md sign), the moment
  taken about the midpoint of the two layer centroids.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .geometry import Lattice
from .rotations import best_fit_rotation, rotation_vector

__all__ = ["SectionFrames", "SectionResultants", "centerline", "section_curvature",
           "section_frames", "section_resultants"]

# body axes at rest: a1 = +y, a2 = +z, a3 = +x (columns)
_REST = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def _layers(lattice: Lattice) -> np.ndarray:
    if lattice.layers is None:
        raise ValueError("sections need a cantilever lattice (Lattice.cantilever)")
    return lattice.layers


def centerline(lattice: Lattice, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Stations and centerline points.

    Returns
    -------
    s : ndarray of shape (cells + 1,)
        Material coordinate ``i * spacing``.
    points : ndarray of shape (cells + 1, 3)
        Mean position of each layer's nodes.
    """
    layers = _layers(lattice)
    s = np.arange(layers.shape[0]) * lattice.spacing
    return s, positions[layers].mean(axis=1)


@dataclass(frozen=True)
class SectionFrames:
    """Orientation of every layer.

    Attributes
    ----------
    s : ndarray of shape (cells + 1,)
    directors : ndarray of shape (cells + 1, 3, 3)
        Columns ``a1, a2, a3`` (global components) of each layer's frame.
    rotations : ndarray of shape (cells + 1, 3, 3)
        Best-fit rotation of each layer from its reference.
    """

    s: np.ndarray
    directors: np.ndarray
    rotations: np.ndarray


def section_frames(lattice: Lattice, positions: np.ndarray) -> SectionFrames:
    """Best-fit rotation of each layer (batched Kabsch)."""
    layers = _layers(lattice)
    rot, _ = best_fit_rotation(positions[layers], lattice.nodes[layers])
    s = np.arange(layers.shape[0]) * lattice.spacing
    return SectionFrames(s=s, directors=rot @ _REST, rotations=rot)


def section_curvature(lattice: Lattice, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Body-frame curvature between adjacent layers.

    Returns
    -------
    s : ndarray of shape (cells,)
        Midpoints ``(i + 1/2) h``.
    kappa : ndarray of shape (cells, 3)
        ``(kappa1, kappa2, kappa3)`` about ``(a1, a2, a3)`` (1 / length); a tip
        force along +y gives kappa2 > 0.
    """
    fr = section_frames(lattice, positions)
    d = fr.directors
    rel = np.swapaxes(d[:-1], -1, -2) @ d[1:]
    return 0.5 * (fr.s[:-1] + fr.s[1:]), rotation_vector(rel) / lattice.spacing


@dataclass(frozen=True)
class SectionResultants:
    """Internal force and moment at each cut between layers.

    Attributes
    ----------
    s : ndarray of shape (cells,)
        Midpoints ``(i + 1/2) h`` of the cuts.
    points : ndarray of shape (cells, 3)
        Reference points of the moments (midpoints of adjacent layer centroids).
    force, moment : ndarray of shape (cells, 3)
        Global components of what the part (s, L] exerts on [0, s].
    force_body, moment_body : ndarray of shape (cells, 3)
        The same in the section frame at the cut, components on ``(a1, a2, a3)``.
    """

    s: np.ndarray
    points: np.ndarray
    force: np.ndarray
    moment: np.ndarray
    force_body: np.ndarray
    moment_body: np.ndarray


def section_resultants(lattice: Lattice, positions: np.ndarray,
                       tension: np.ndarray) -> SectionResultants:
    """Resultants of the springs crossing each cut (see module docstring)."""
    layers = _layers(lattice)
    cells = layers.shape[0] - 1
    node_layer = np.empty(lattice.n_nodes, dtype=np.int64)
    node_layer[layers] = np.arange(cells + 1)[:, None]
    a, b = lattice.springs[:, 0], lattice.springs[:, 1]
    la, lb = node_layer[a], node_layer[b]
    cross = la != lb
    near = np.where(la < lb, a, b)[cross]
    far = np.where(la < lb, b, a)[cross]
    cut = np.minimum(la, lb)[cross]
    d = positions[far] - positions[near]
    f = (tension[cross] / np.linalg.norm(d, axis=1))[:, None] * d  # pull on the near node
    _, c = centerline(lattice, positions)
    points = 0.5 * (c[:-1] + c[1:])
    arm = positions[near] - points[cut]
    mom = np.cross(arm, f)
    force = np.stack([np.bincount(cut, f[:, j], minlength=cells) for j in range(3)], axis=1)
    moment = np.stack([np.bincount(cut, mom[:, j], minlength=cells) for j in range(3)], axis=1)
    fr = section_frames(lattice, positions)
    half = rotation_vector(np.swapaxes(fr.directors[:-1], -1, -2) @ fr.directors[1:]) / 2
    mid = fr.directors[:-1] @ _expm_so3(half)
    force_body = np.einsum("cji,cj->ci", mid, force)
    moment_body = np.einsum("cji,cj->ci", mid, moment)
    s = (np.arange(cells) + 0.5) * lattice.spacing
    return SectionResultants(s, points, force, moment, force_body, moment_body)


def _expm_so3(v: np.ndarray) -> np.ndarray:
    """Rodrigues' formula, batched: rotation vectors (..., 3) -> (..., 3, 3)."""
    theta = np.linalg.norm(v, axis=-1)
    small = theta < 1e-8
    safe = np.where(small, 1.0, theta)
    a = np.where(small, 1.0 - theta**2 / 6, np.sin(theta) / safe)
    b = np.where(small, 0.5 - theta**2 / 24, (1.0 - np.cos(theta)) / safe**2)
    k = np.zeros((*v.shape[:-1], 3, 3))
    k[..., 0, 1], k[..., 0, 2], k[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    k[..., 1, 0], k[..., 2, 0], k[..., 2, 1] = v[..., 2], -v[..., 1], v[..., 0]
    return np.eye(3) + a[..., None, None] * k + b[..., None, None] * (k @ k)
