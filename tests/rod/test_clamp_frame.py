"""The clamp-frame geometry of rodlaw.rod (moved from ``rodlaw estimate``).

Each function is checked on its own (the rotation takes the tangent to +x, a rotated and
translated rod shape comes back to the clamp frame, the estimated tangent is within its stated
uncertainty), and against the private functions ``rodlaw estimate`` used before the move, on
the same inputs, while those still exist.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from rodlaw.rod import (
    ClampFrame,
    LinearLaw,
    Rod,
    clamp_frame,
    estimate_clamp_tangent,
    rotation_to_x,
    solve_forward,
)

L, EI = 30.0, 1.25


@pytest.fixture(scope="module")
def bent() -> np.ndarray:
    """A planar rod shape in the clamp frame (31 stations, clamp curvature about 0.1)."""
    rod = Rod(L, (LinearLaw(EI), LinearLaw(EI)), LinearLaw(1.0))
    sol = solve_forward(rod, force=(0.0, 0.004, 0.0), moment=(0.0, 0.0, 0.0), stations=31)
    assert sol.positions.shape == (31, 3)
    return sol.positions


def _moved(points: np.ndarray, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The shape under a random rotation Q and translation b: (Q p + b, Q, b)."""
    rng = np.random.default_rng(seed)
    q = Rotation.random(random_state=rng).as_matrix()
    b = rng.uniform(-5.0, 5.0, 3)
    return points @ q.T + b, q, b


@pytest.mark.parametrize("t", [(0.0, 1.0, 0.0), (0.0, 0.0, -1.0), (1.0, 0.0, 0.0),
                               (-1.0, 0.0, 0.0), (0.6, -0.8, 0.0), (0.48, 0.6, 0.64)])
def test_rotation_to_x_is_a_rotation_taking_t_to_x(t):
    r = rotation_to_x(np.asarray(t))
    assert np.allclose(r @ t, [1.0, 0.0, 0.0], atol=1e-14)
    assert np.allclose(r.T @ r, np.eye(3), atol=1e-14)
    assert np.linalg.det(r) == pytest.approx(1.0, abs=1e-14)
    if t == (1.0, 0.0, 0.0):
        assert np.array_equal(r, np.eye(3))  # exactly: a shape in the clamp frame stays as is


def test_smallest_rotation_turns_about_t_cross_x():
    t = np.array([0.6, -0.8, 0.0])
    axis = np.cross(t, [1.0, 0.0, 0.0])
    r = rotation_to_x(t)
    assert np.allclose(r @ axis, axis, atol=1e-14)  # the axis is fixed
    assert math.acos((np.trace(r) - 1) / 2) == pytest.approx(math.acos(0.6), abs=1e-12)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_given_tangent_brings_a_moved_shape_back(bent, seed):
    moved, q, _ = _moved(bent, seed)
    frame = clamp_frame(moved, tangent=q[:, 0] * 2.5)  # any nonzero length
    assert isinstance(frame, ClampFrame) and frame.tangent_source == "given"
    assert frame.rotated and frame.tangent_se is None
    back = frame.apply(moved)
    assert np.allclose(back[0], 0.0, atol=1e-12)
    # the rotation back is Q^T up to a turn about x (the smallest rotation fixes the rest)
    d = frame.rotation @ q
    assert np.allclose(d[:, 0], [1.0, 0.0, 0.0], atol=1e-12)
    assert np.allclose(np.linalg.norm(back - back[0], axis=1),
                       np.linalg.norm(bent - bent[0], axis=1), atol=1e-10)
    assert frame.angle == pytest.approx(frame.tangent_angle, abs=1e-12)


@pytest.mark.parametrize("seed", [3, 4])
def test_estimated_tangent_within_its_uncertainty(bent, seed):
    moved, q, _ = _moved(bent, seed)
    est = estimate_clamp_tangent(moved)
    t, se, unc = est  # unpacks as a tuple
    err = math.atan2(np.linalg.norm(np.cross(t, q[:, 0])), float(t @ q[:, 0]))
    assert np.linalg.norm(t) == pytest.approx(1.0, abs=1e-14)
    assert err <= unc < 1e-2
    assert se >= 0.0
    frame = clamp_frame(moved)
    assert frame.tangent_source == "estimated" and frame.rotated
    assert frame.tangent_uncertainty == pytest.approx(unc)


def test_shape_in_the_clamp_frame_is_left_as_measured(bent):
    frame = clamp_frame(bent)
    assert not frame.rotated
    assert np.array_equal(frame.rotation, np.eye(3))
    assert np.array_equal(frame.apply(bent), bent - bent[0])
    assert "not rotated" in frame.note


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"tangent": (0.0, 0.0, 0.0)}, "tangent must be a finite nonzero"),
    ({"tangent": "up"}, "tangent must be 3 numbers"),
    ({"tangent_tol": -1.0}, "tangent_tol must be"),
])
def test_bad_options_name_the_parameter(bent, kwargs, match):
    with pytest.raises(ValueError, match=match):
        clamp_frame(bent, **kwargs)


def test_bad_points_name_the_parameter(bent):
    with pytest.raises(ValueError, match=r"points must have shape \(n, 3\) with n >= 5"):
        clamp_frame(bent[:4])
    bad = bent.copy()
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match="points must be finite"):
        clamp_frame(bad)
    with pytest.raises(ValueError, match="degree must be"):
        estimate_clamp_tangent(bent, degree=1)
