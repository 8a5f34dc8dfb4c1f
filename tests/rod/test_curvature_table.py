"""The curvature methods are one static table (rodlaw.rod.inverse.curvature.METHODS)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from rodlaw.rod import LinearLaw, Rod, invert_shape, solve_forward
from rodlaw.rod.inverse import curvature as cv
from rodlaw.rod.inverse.filtering import curvature_by_filter

BUILT_IN = ("tikhonov", "spline", "savgol", "fd", "kalman", "gdm")


def test_the_table_holds_every_built_in_method_and_is_read_only():
    assert tuple(cv.METHODS) == BUILT_IN  # the default first
    assert all(isinstance(m, cv.Method) and callable(m.fn) for m in cv.METHODS.values())
    assert {n for n, m in cv.METHODS.items() if m.noise} == {"tikhonov", "spline", "kalman",
                                                               "gdm"}
    with pytest.raises(TypeError):
        cv.METHODS["mine"] = cv.Method(len)  # type: ignore[index]


def test_nothing_is_registered_at_import_time():
    code = ("import rodlaw.rod, rodlaw.rod.inverse.curvature as cv; "
            "print(len(cv._PLUGINS), ','.join(cv.method_names()))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == ["0", ",".join(BUILT_IN)]


def test_plugins_add_to_the_names_not_to_the_table():
    cv.register_method("test-table-gradient", lambda s, th: np.gradient(th, s))
    try:
        assert "test-table-gradient" in cv.method_names()
        assert "test-table-gradient" not in cv.METHODS
        with pytest.raises(ValueError, match="built-in method"):
            cv.register_method("kalman", lambda s, th: th)
    finally:
        cv._PLUGINS.pop("test-table-gradient", None)


def test_a_filter_row_runs_the_filter():
    rod = Rod(30.0, (LinearLaw(1.25), LinearLaw(1.25)), LinearLaw(1.0))
    sol = solve_forward(rod, force=(0.0, 0.004, 0.0), stations=31)
    inv = invert_shape(sol.positions, force=(0.0, 0.004, 0.0), s=sol.s, method="kalman",
                       noise=1e-4)
    direct = curvature_by_filter(sol.s, sol.positions[:, :2], method="kalman", noise=1e-4)
    np.testing.assert_allclose(inv.planar.kappa, direct, rtol=1e-12, atol=1e-15)
    with pytest.raises(ValueError, match=r"method must be one of \[.*'gdm'.*'tikhonov'"):
        invert_shape(sol.positions, force=(0.0, 0.004, 0.0), s=sol.s, method="nope")
