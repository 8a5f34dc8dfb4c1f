"""``[lattice] springs``: nonlinear spring laws in a scene (every spring, or per family)."""

from __future__ import annotations

import numpy as np
import pytest

from rodlaw.lattice import CubicSpring, FamilySprings, LinearSpring
from rodlaw.study import Scene, SceneError


def _scene(springs):
    return Scene.from_dict({"name": "springs", "lattice": {"cells": 6, "springs": springs},
                            "calibration": [{"force": [0.0, 0.004, 0.0]}],
                            "validation": [{"force": [0.0, 0.003, 0.0]}]})


def test_every_spring_and_per_family_round_trip():
    one = _scene({"law": "cubic", "beta": 50.0})
    assert one.lattice.nonlinear and one.lattice.spring_law == CubicSpring(50.0)
    assert one.lattice.build().law == CubicSpring(50.0)
    fam = _scene({"diagonal": {"law": "cubic", "beta": -30.0}})
    law = fam.lattice.spring_law
    assert isinstance(law, FamilySprings)
    assert law.diagonal == CubicSpring(-30.0) and law.axial == LinearSpring()
    for sc in (one, fam):  # the stored form rebuilds the same scene
        again = Scene.from_dict(sc.to_dict())
        assert again.lattice.spring_law == sc.lattice.spring_law
        assert again.lattice.to_dict() == sc.lattice.to_dict()


def test_linear_springs_are_the_default_and_not_nonlinear():
    sc = _scene({"law": "linear"})
    assert sc.lattice.springs is None and not sc.lattice.nonlinear
    assert "springs" not in sc.lattice.to_dict()


@pytest.mark.parametrize(("springs", "match"), [
    ({"law": "quartic"}, "springs"),
    ({"shear": {"law": "cubic", "beta": 1.0}}, "shear"),
    ({"law": "cubic"}, "beta"),
    ("cubic", "must be a table"),
])
def test_bad_springs_name_the_key(springs, match):
    with pytest.raises(SceneError, match=match):
        _scene(springs)


def test_the_lattice_of_a_nonlinear_scene_is_nonlinear():
    from rodlaw.lattice import TipLoad, solve_static

    lin = _scene({"law": "linear"}).lattice.build()
    stiff = _scene({"law": "cubic", "beta": 200.0}).lattice.build()
    load = TipLoad(moment=(0.0, 0.0, 0.05))
    tips = [np.linalg.norm(solve_static(lat, load).tip_displacement) for lat in (lin, stiff)]
    assert tips[1] < tips[0]  # stiffening springs: a smaller deflection under the same moment
