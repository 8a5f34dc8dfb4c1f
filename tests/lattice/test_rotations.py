"""Rotations: rotation vectors (incl. near pi and near 0) and best-fit rotations of layers."""

from __future__ import annotations

import numpy as np
import pytest

from rodlaw.lattice import best_fit_rotation, rotation_vector


def rodrigues(v: np.ndarray) -> np.ndarray:
    t = np.linalg.norm(v)
    if t == 0:
        return np.eye(3)
    k = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]]) / t
    return np.eye(3) + np.sin(t) * k + (1 - np.cos(t)) * k @ k


@pytest.mark.parametrize("angle", [0.0, 1e-15, 1e-9, 1e-4, 0.3, 1.5, 2.9, 3.1, np.pi - 1e-6])
def test_rotation_vector_inverts_rodrigues(angle: float) -> None:
    rng = np.random.default_rng(int(angle * 1e6) % 1000)
    for _ in range(5):
        n = rng.standard_normal(3)
        v = angle * n / np.linalg.norm(n)
        # accurate to round-off at every angle, also near 0 and pi (measured <= 3e-15)
        np.testing.assert_allclose(rotation_vector(rodrigues(v)), v, rtol=0, atol=1e-12)


def test_rotation_vector_batched() -> None:
    rng = np.random.default_rng(1)
    v = rng.uniform(-1.5, 1.5, size=(4, 5, 3))
    rots = np.array([[rodrigues(x) for x in row] for row in v])
    assert rotation_vector(rots).shape == (4, 5, 3)
    np.testing.assert_allclose(rotation_vector(rots), v, rtol=0, atol=1e-12)  # round-off


def test_best_fit_rotation_recovers_rigid_motion_and_is_batched() -> None:
    rng = np.random.default_rng(2)
    ref = rng.standard_normal((6, 3))
    qs = np.array([rodrigues(rng.standard_normal(3)) for _ in range(3)])
    cur = np.einsum("bij,nj->bni", qs, ref) + rng.standard_normal((3, 1, 3))
    rot, s = best_fit_rotation(cur, np.broadcast_to(ref, cur.shape))
    # exact rigid motions: recovered to round-off; S symmetric by construction
    np.testing.assert_allclose(rot, qs, rtol=0, atol=1e-12)
    np.testing.assert_allclose(s, np.swapaxes(s, 1, 2), rtol=0, atol=1e-14)
    # a reflection of the points still gives a proper rotation
    mirrored = ref * np.array([1.0, 1.0, -1.0])
    r2, _ = best_fit_rotation(mirrored, ref)
    assert np.linalg.det(r2) == pytest.approx(1.0, abs=1e-12)
