"""Rotations: best-fit (polar) rotation of point layers, rotation vectors (batched)."""

from __future__ import annotations

import numpy as np

__all__ = ["best_fit_rotation", "rotation_vector", "skew"]


def skew(v: np.ndarray) -> np.ndarray:
    """Cross-product matrices ``[v]x`` of vectors ``v`` of shape (..., 3) -> (..., 3, 3)."""
    v = np.asarray(v, dtype=float)
    out = np.zeros((*v.shape[:-1], 3, 3))
    out[..., 0, 1] = -v[..., 2]
    out[..., 0, 2] = v[..., 1]
    out[..., 1, 0] = v[..., 2]
    out[..., 1, 2] = -v[..., 0]
    out[..., 2, 0] = -v[..., 1]
    out[..., 2, 1] = v[..., 0]
    return out


def best_fit_rotation(current: np.ndarray, reference: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotation that best maps centred reference points onto centred current points.

    Minimizes ``sum_i |(x_i - c) - R (X_i - C)|^2`` (Kabsch / polar decomposition).

    Parameters
    ----------
    current, reference : ndarray of shape (..., n, 3)
        Points of one or many layers (a batch over the leading axes).

    Returns
    -------
    R : ndarray of shape (..., 3, 3)
        Proper rotations (det = +1).
    S : ndarray of shape (..., 3, 3)
        The symmetric factor ``R^T H`` of ``H = sum_i r_i P_i^T`` (needed by
        the derivative of R).
    """
    r = current - current.mean(axis=-2, keepdims=True)
    p = reference - reference.mean(axis=-2, keepdims=True)
    h = np.einsum("...ia,...ib->...ab", r, p)
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(u @ vt))
    d = np.where(d == 0, 1.0, d)
    u = u.copy()
    u[..., :, 2] *= d[..., None]
    rot = u @ vt
    s = np.swapaxes(rot, -1, -2) @ h
    return rot, 0.5 * (s + np.swapaxes(s, -1, -2))


def rotation_vector(rot: np.ndarray) -> np.ndarray:
    """Rotation vectors (axis times angle, |angle| <= pi) of rotations (..., 3, 3) -> (..., 3).

    Accurate for small angles (no loss of precision near the identity).
    """
    rot = np.asarray(rot, dtype=float)
    axial = 0.5 * np.stack(
        [rot[..., 2, 1] - rot[..., 1, 2], rot[..., 0, 2] - rot[..., 2, 0],
         rot[..., 1, 0] - rot[..., 0, 1]], axis=-1)
    sin = np.linalg.norm(axial, axis=-1)
    cos = 0.5 * (np.trace(rot, axis1=-2, axis2=-1) - 1.0)
    angle = np.arctan2(sin, cos)
    with np.errstate(invalid="ignore", divide="ignore"):
        factor = np.where(sin > 1e-12, angle / np.where(sin > 0, sin, 1.0), 1.0 + angle**2 / 6)
    vec = axial * factor[..., None]
    # near pi the axial part vanishes: take the axis from the symmetric part
    near_pi = cos < -0.99
    if np.any(near_pi):
        sym = 0.5 * (rot[near_pi] + np.swapaxes(rot[near_pi], -1, -2)) - (
            cos[near_pi][..., None, None] * np.eye(3))
        _, v = np.linalg.eigh(sym)
        axis = v[..., :, -1]
        sign = np.sign(np.einsum("...i,...i->...", axis, axial[near_pi]))
        sign = np.where(sign == 0, 1.0, sign)
        vec[near_pi] = axis * (sign * angle[near_pi])[..., None]
    return vec
