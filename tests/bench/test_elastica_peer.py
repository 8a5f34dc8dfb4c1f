"""The PyElastica peer (rodlaw.bench.elastica) against the closed-form elastica.

PyElastica integrates damped Cosserat-rod dynamics; the static tip is where the
motion comes to rest. Its clamp (``OneEndFixedBC``) fixes the whole first
element, which makes the static tip error first order in the element length:
about ``0.67 / n`` of ``L`` for the paper-like load (measured ``1.33e-2``,
``6.6e-3``, ``3.3e-3`` at 50, 100, 200 elements). The live tests use a coarse,
thick rod (radius ``0.6``, slenderness 50: about 6 times fewer steps than the
benchmark's ``L / 150``; its extension and shear move the tip by ``~7e-4 L``) so
that the file runs in a few seconds once numba's cache is warm (the very first
run in a fresh environment compiles PyElastica's kernels, about 12 s).
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import pytest

from rodlaw.bench import elastica as peer
from rodlaw.rod import elastica_tip

L, EI, P = 30.0, 1.25, 0.004
RADIUS = 0.6


def _run(n: int, force: tuple[float, float, float]) -> dict[str, Any]:
    pytest.importorskip("elastica", exc_type=ImportError)  # absent, or numba broken on import
    return peer.elastica_cantilever(
        n, length=L, EI=EI, force=force, radius=RADIUS, stationary_tol=1e-6,
        tolerances=(5e-2, 1e-2, 1e-3), warm_up=False,
    )


@pytest.fixture(scope="module")
def runs() -> dict[str, dict[str, Any]]:
    return {
        "y40": _run(40, (0.0, P, 0.0)),
        "y20": _run(20, (0.0, P, 0.0)),
        "z20": _run(20, (0.0, 0.0, P)),
    }


# --- no PyElastica needed ---------------------------------------------------------------


def test_reference_tip_is_the_planar_elastica_rotated_about_x() -> None:
    tip2 = elastica_tip(L, EI, (0.0, P))["tip"]
    # same closed form, only a relabelling of axes: round-off only
    np.testing.assert_allclose(peer.reference_tip(L, EI, (0.0, P, 0.0)), [*tip2, 0.0],
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(peer.reference_tip(L, EI, (0.0, 0.0, P)), [tip2[0], 0.0, tip2[1]],
                               rtol=0, atol=1e-12)
    c, s = np.cos(0.7), np.sin(0.7)
    np.testing.assert_allclose(peer.reference_tip(L, EI, (0.0, P * c, P * s)),
                               [tip2[0], tip2[1] * c, tip2[1] * s], rtol=0, atol=1e-12)


def test_rod_parameters_give_the_requested_bending_stiffness() -> None:
    par = peer.rod_parameters(100, length=L, EI=EI)
    r = par["radius"]
    # E I with I = pi r^4 / 4 is EI by construction: round-off only
    assert par["youngs_modulus"] * np.pi * r**4 / 4 == pytest.approx(EI, rel=1e-12)
    assert r == pytest.approx(L / 150, rel=1e-12)
    # nearly inextensible and unshearable: EA L^2 / EI = 4 (L / r)^2 = 9e4 exactly
    assert par["EA"] * L**2 / EI == pytest.approx(4 * 150**2, rel=1e-12)
    assert par["GA_shear"] * L**2 / EI > 1e4
    assert par["dt_stable"] > 0 and par["omega1"] > 0


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"n_elements": 1}, "n_elements"),
        ({"n_elements": 10.0}, "n_elements"),
        ({"n_elements": 10, "length": -1.0}, "length"),
        ({"n_elements": 10, "EI": 0.0}, "EI"),
        ({"n_elements": 10, "radius": float("nan")}, "radius"),
        ({"n_elements": 10, "dt": 0.0}, "dt"),
        ({"n_elements": 10, "damping": -1.0}, "damping"),
        ({"n_elements": 10, "check_every": 0}, "check_every"),
        ({"n_elements": 10, "force": (0.0, 1.0)}, "force"),
        ({"n_elements": 10, "reference": (1.0, 2.0)}, "reference"),
    ],
)
def test_bad_input_raises_value_error_naming_the_parameter(kwargs: dict, name: str) -> None:
    # validation happens before PyElastica is imported, so this runs without it
    with pytest.raises(ValueError, match=name):
        peer.elastica_cantilever(**kwargs, warm_up=False)


# --- live PyElastica ----------------------------------------------------------------------


@pytest.mark.peer
def test_tip_agrees_with_closed_form_elastica(runs: dict[str, dict[str, Any]]) -> None:
    res = runs["y40"]
    ref = elastica_tip(L, EI, (0.0, P))["tip"]
    assert res["stop"] == "stationary"  # came to rest within 1e-6 L, not cut off
    err = float(np.linalg.norm(res["tip"][:2] - ref)) / L
    print(f"PyElastica n=40: |tip - elastica| / L = {err:.3e}, {res['steps']} steps, "
          f"{res['wall_time']:.2f} s")
    # first-order clamp error ~0.67 / 40 = 1.7e-2 L (+ <1e-3 L from extension/shear);
    # 3e-2 L leaves margin. A wrong axis, sign or load would be off by ~0.6 L (the deflection).
    assert err < 3e-2
    # and the rod really bent the right way: tip deflection 0.59 L along +y, none along z
    assert res["tip"][1] > 0.5 * L
    assert abs(res["tip"][2]) < 1e-12 * L  # planar load, planar motion: round-off only
    assert res["error"] == pytest.approx(err, rel=1e-12)


@pytest.mark.peer
def test_clamp_error_is_first_order(runs: dict[str, dict[str, Any]]) -> None:
    e20, e40 = runs["y20"]["error"], runs["y40"]["error"]
    print(f"PyElastica tip error / L: n=20 {e20:.3e}, n=40 {e40:.3e}, ratio {e20 / e40:.3f}")
    # halving the element length halves the error for a first-order (clamp) error:
    # ratio 2 up to higher-order terms (measured 2.01 and 2.02 for 50->100->200 elements)
    assert 1.7 < e20 / e40 < 2.3


@pytest.mark.peer
def test_load_along_z_mirrors_load_along_y(runs: dict[str, dict[str, Any]]) -> None:
    ty, tz = runs["y20"]["tip"], runs["z20"]["tip"]
    # isotropic section (same EI, shear about d1 and d2), zero twist: the discrete equations
    # are symmetric under y <-> z, and the two runs take the same steps (same stop test on
    # mirrored tips). Measured difference: 0.0; 1e-9 L allows for round-off differences.
    assert runs["z20"]["steps"] == runs["y20"]["steps"]
    np.testing.assert_allclose(tz, [ty[0], ty[2], ty[1]], rtol=0, atol=1e-9 * L)
    assert runs["z20"]["error"] == pytest.approx(runs["y20"]["error"], abs=1e-9)


@pytest.mark.peer
def test_history_is_consistent(runs: dict[str, dict[str, Any]]) -> None:
    res = runs["y40"]
    k = res["history_error"].size
    assert res["history_tip"].shape == (k, 3) and res["history_wall"].shape == (k,)
    assert np.all(np.diff(res["history_wall"]) >= 0) and np.all(np.diff(res["history_time"]) > 0)
    assert res["history_steps"][-1] == res["steps"]
    np.testing.assert_array_equal(res["history_tip"][-1], res["tip"])
    # the final error (~1.6e-2 L) is below 5e-2 L and above 1e-2 L: settled times exist
    # only for 5e-2, and the first crossing of a level cannot come after the settled one
    t5 = res["time_to_tol"][5e-2]
    assert t5 is not None and res["first_below"][5e-2] <= t5 <= res["wall_time"]
    assert 0 < res["steps_to_tol"][5e-2] <= res["steps"]
    assert res["time_to_tol"][1e-2] is None and res["time_to_tol"][1e-3] is None
    # the JSON form keeps every scalar and turns arrays into lists
    back = json.loads(json.dumps(peer.jsonable(res)))
    assert back["steps"] == res["steps"] and back["tip"] == res["tip"].tolist()
    assert back["time_to_tol"]["0.05"] == t5
    assert "history_tip" not in peer.jsonable(res, history=False)
