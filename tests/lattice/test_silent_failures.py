"""Never a silent wrong answer from the lattice (issue 13).

- loads and lattices whose magnitudes overflow the solve are input errors, raised before work;
- rtol lies in (0, 1); a load above atol never "converges" in 0 iterations, whatever the units;
- every number an Equilibrium reports is finite, or the solve fails loudly;
- spring strains beyond the spring law's range are reported and warned about;
- messages name the load argument, never suggest unpickling, and give CLI spellings.
"""

from __future__ import annotations

import json
import math
import os
import warnings
from pathlib import Path

import numpy as np
import pytest

from rodlaw.lattice import (
    DEFAULT_STRAIN_RANGE,
    ConvergenceError,
    CubicSpring,
    Equilibrium,
    LargeStrainWarning,
    Lattice,
    LatticeWarning,
    LinearSpring,
    NewtonOptions,
    NodalLoad,
    RelaxationOptions,
    TipLoad,
    law_strain_range,
    solve_static,
)

METHODS_SOLVERS = [("newton", "banded"), ("newton", "superlu"), ("arc-length", "banded"),
                   ("arc-length", "superlu"), ("relaxation", "banded")]


def small(**kw) -> Lattice:
    return Lattice.cantilever(cells=kw.pop("cells", 4), section=(2, 2), **kw)


def assert_all_finite(eq: Equilibrium) -> None:
    assert np.all(np.isfinite(eq.positions))
    assert np.all(np.isfinite(eq.tip_displacement))
    assert math.isfinite(eq.residual) and math.isfinite(eq.tolerance)
    assert math.isfinite(eq.max_strain)
    json.dumps(eq.summary(), allow_nan=False)  # strict JSON: no NaN, no Infinity


# ------------------------------------------------------------------ loads that overflow
@pytest.mark.parametrize("size", [1.5e100, 1e155, 1e160, 1e250, 1e300])
@pytest.mark.parametrize("name", ["force", "moment"])
def test_overflowing_tip_loads_are_input_errors(name: str, size: float) -> None:
    with pytest.raises(ValueError) as info:
        TipLoad(**{name: (0.0, size, 0.0)})
    text = str(info.value)
    assert name in text and "1e+100" in text


def test_the_load_bound_is_on_the_magnitude_not_the_components() -> None:
    c = 0.7e100  # every component below the bound, the magnitude (1.2e100) above it
    with pytest.raises(ValueError, match="magnitude"):
        TipLoad(force=(c, c, c))
    TipLoad(force=(0.0, 0.5e100, 0.0))  # at most 1e100: accepted
    for bad in (math.inf, -math.inf, math.nan):
        with pytest.raises(ValueError, match="finite"):
            TipLoad(force=(0.0, bad, 0.0))


@pytest.mark.parametrize("size", [2e100, 1e155, 1e300])
def test_overflowing_nodal_loads_are_input_errors(size: float) -> None:
    lat = small()
    with pytest.raises(ValueError, match=r"NodalLoad.*1e\+100.*node 7"):
        NodalLoad(nodes=[5, 7], forces=[[0, 1.0, 0], [size, 0, 0]])
    NodalLoad(nodes=[5], forces=[[0, 1e99, 0]])  # within the range
    assert lat.n_nodes > 7


# ------------------------------------------------------------------ geometry that overflows
@pytest.mark.parametrize(("kw", "name"), [
    ({"spacing": 1e300}, "spacing"),
    ({"spacing": 1e101}, "spacing"),
    ({"spacing": 1e-150}, "spacing"),
    ({"stiffness": 1e155}, "stiffness"),
    ({"stiffness": 1e-120}, "stiffness"),
    ({"stiffness": {"diagonal": 1e200}}, "stiffness['diagonal']"),
    ({"stiffness": 1e60, "spacing": 1e60}, "stiffness x spacing"),  # each fine, product not
    ({"stiffness": 1e-60, "spacing": 1e-60}, "stiffness x spacing"),
    ({"cells": 10, "spacing": 1e100}, "cells x spacing"),
])
def test_geometry_whose_products_overflow_is_an_input_error(kw: dict, name: str) -> None:
    with pytest.raises(ValueError) as info:
        Lattice.cantilever(section=(2, 2), **{"cells": 4, **kw})
    text = str(info.value)
    assert name in text and "[1e-100, 1e+100]" in text


def test_profile_and_general_networks_are_checked_too() -> None:
    with pytest.raises(ValueError, match="stiffness"):
        Lattice.cantilever(cells=3, section=(2, 2), stiffness=1e90, profile=[1.0, 1e20, 1.0])
    with pytest.raises(ValueError, match="nodes"):
        Lattice(nodes=[[0, 0, 0], [1e150, 0, 0]], springs=[[0, 1]], stiffness=1.0,
                fixed=[[True] * 3, [False] * 3])
    with pytest.raises(ValueError, match="rest length"):
        Lattice(nodes=[[0, 0, 0], [1e-120, 0, 0]], springs=[[0, 1]], stiffness=1.0,
                fixed=[[True] * 3, [False] * 3])
    # large but representable units work
    lat = Lattice.cantilever(cells=3, section=(2, 2), spacing=1e40, stiffness=1e-45)
    assert lat.length == pytest.approx(3e40)


# ------------------------------------------------------------------ rtol and atol
@pytest.mark.parametrize("rtol", [0, 0.0, 1, 1.0, 1.5, 2, -1e-10, -1, math.nan, math.inf])
@pytest.mark.parametrize("method", ["newton", "arc-length", "relaxation"])
def test_rtol_must_lie_in_the_open_unit_interval(method: str, rtol: float) -> None:
    with pytest.raises(ValueError) as info:
        solve_static(small(), TipLoad(force=(0, 1e-3, 0)), method=method, rtol=rtol)
    text = str(info.value)
    assert "rtol" in text and "(0, 1)" in text and "--rtol" in text


def test_option_classes_check_rtol_too() -> None:
    for bad in (0.0, 1.0, 1.5):
        with pytest.raises(ValueError, match=r"rtol must lie in \(0, 1\)"):
            NewtonOptions(rtol=bad)
        with pytest.raises(ValueError, match=r"rtol must lie in \(0, 1\)"):
            RelaxationOptions(rtol=bad)
    assert NewtonOptions(rtol=0.999).rtol == 0.999


@pytest.mark.parametrize(("method", "solver"), METHODS_SOLVERS)
def test_a_load_above_atol_never_converges_in_zero_iterations(method: str, solver: str) -> None:
    lat = small()
    for shear in (1e-6, 1e-4):
        eq = solve_static(lat, TipLoad(force=(0, shear, 0)), method=method, solver=solver,
                          rtol=0.9)  # a loose tolerance: still not the unloaded state
        assert eq.converged and eq.iterations >= 1
        assert eq.tip_displacement[1] > 0
        assert_all_finite(eq)


@pytest.mark.parametrize(("method", "solver"), METHODS_SOLVERS)
@pytest.mark.parametrize("shear", [1e-16, 5e-14, 1e-20, 1e-60, 1e-90])
def test_a_load_too_small_to_resolve_is_refused(method: str, solver: str,
                                                shear: float) -> None:
    """Loads whose response is below the positions' round-off once came back 'converged' with
    the tip at rest (or 16% off): on the 30-cell lattice the residual's round-off floor
    (~1e-13) exceeds atol (1e-14), and positions resolve displacements only to ~5e-14."""
    lat = Lattice.cantilever(cells=30, section=(2, 2))
    with pytest.raises(ValueError, match="too small to resolve") as info:
        solve_static(lat, TipLoad(force=(0, shear, 0)), method=method, solver=solver)
    assert "larger load" in str(info.value)


@pytest.mark.parametrize(("method", "solver"), METHODS_SOLVERS)
def test_a_small_resolvable_load_is_linear(method: str, solver: str) -> None:
    lat = Lattice.cantilever(cells=30, section=(2, 2))
    if method == "relaxation":  # stops at the round-off floor, 1e-3 of this load: it says so
        with pytest.warns(LatticeWarning, match="round-off floor"):
            eq = solve_static(lat, TipLoad(force=(0, 1e-10, 0)), method=method, solver=solver)
        ref = solve_static(lat, TipLoad(force=(0, 1e-8, 0))).tip_displacement[1] / 1e-8
        assert abs(eq.tip_displacement[1] / 1e-10 / ref - 1) < 1e-2
        return
    tips = [solve_static(lat, TipLoad(force=(0, f, 0)), method=method,
                         solver=solver).tip_displacement[1] / f for f in (1e-10, 1e-8)]
    assert tips[0] > 0 and abs(tips[0] / tips[1] - 1) < 1e-5


def test_no_load_is_the_reference_state() -> None:
    eq = solve_static(small(), TipLoad(force=(0, 0, 0)))
    assert eq.converged and eq.iterations == 0 and eq.residual == 0.0
    assert np.all(eq.tip_displacement == 0.0)


@pytest.mark.parametrize("scale", [1e-60, 1e-20, 1e30])
@pytest.mark.parametrize(("method", "solver"), METHODS_SOLVERS)
def test_results_do_not_depend_on_the_unit_of_force(method: str, solver: str,
                                                    scale: float) -> None:
    """Stiffness and load scaled together give the same shape: the default atol follows the
    lattice's force scale (an absolute 1e-14 would call a soft lattice's loads 'nothing')."""
    ref = solve_static(small(), TipLoad(force=(0, 0.01, 0)), method=method, solver=solver)
    eq = solve_static(small(stiffness=scale), TipLoad(force=(0, 0.01 * scale, 0)),
                      method=method, solver=solver)
    assert eq.converged and eq.iterations >= 1
    np.testing.assert_allclose(eq.tip_displacement, ref.tip_displacement, rtol=1e-6,
                               atol=1e-6 * np.linalg.norm(ref.tip_displacement))


# ------------------------------------------------------------------ finite or loud
@pytest.mark.parametrize(("method", "solver"), METHODS_SOLVERS)
@pytest.mark.parametrize(("geometry", "load"), [
    ({"spacing": 1e90, "stiffness": 1e-95}, {"force": (0, 1e100, 0)}),  # products overflow
    ({}, {"force": (0, 0.9e100, 0)}),
    ({}, {"moment": (0, 0, 1e99)}),
    ({"spacing": 1e-90, "stiffness": 1e-9}, {"force": (0, 5e99, 0)}),
])
def test_every_reported_number_is_finite_or_the_solve_fails(method: str, solver: str,
                                                            geometry: dict, load: dict) -> None:
    lat = small(cells=3, **geometry)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        eq = solve_static(lat, TipLoad(**load), method=method, solver=solver, max_iter=4,
                          raise_on_failure=False)
    assert_all_finite(eq)
    # rodlaw's own warnings only (no numpy overflow noise); an absurd "converged" state says so
    assert all(issubclass(w.category, LatticeWarning) for w in caught), [
        str(w.message) for w in caught]
    if eq.converged:
        assert eq.large_strain and any(w.category is LargeStrainWarning for w in caught)
    else:
        assert eq.info["reason"] and eq.load_factor < 1


@pytest.mark.parametrize("method", ["newton", "arc-length", "relaxation"])
def test_an_overflowing_solve_raises_with_a_finite_partial_result(method: str) -> None:
    lat = small(cells=3, spacing=1e90, stiffness=1e-95)
    with pytest.raises(ConvergenceError, match="did not converge") as info:
        solve_static(lat, TipLoad(force=(0, 1e100, 0)), method=method)
    assert_all_finite(info.value.partial)
    assert math.isfinite(info.value.residual) and info.value.partial.converged is False


# ------------------------------------------------------------------ strains
@pytest.fixture(scope="module")
def paper() -> Lattice:
    return Lattice.cantilever(cells=30, section=(2, 2))


def test_paper_case_1_is_within_the_spring_range(paper: Lattice) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error", LargeStrainWarning)
        eq = solve_static(paper, TipLoad(force=(0, 0.004, 0)))
    assert 0 < eq.max_strain < DEFAULT_STRAIN_RANGE and eq.large_strain is False
    assert eq.strain_limit == DEFAULT_STRAIN_RANGE
    # the centerline keeps its length to well within 1 % (the study's refusal threshold)
    assert 0 < eq.centerline_stretch < 1e-3
    summary = eq.summary()
    for key in ("max_strain", "max_strain_spring", "max_strain_cell", "strain_limit",
                "large_strain", "centerline_stretch"):
        assert key in summary
    assert summary["max_strain"] == eq.max_strain
    assert summary["max_strain"] == pytest.approx(abs(eq.strains[summary["max_strain_spring"]]))


@pytest.mark.parametrize("shear", [1.0, 10.0])
def test_large_shear_warns_about_spring_strain(paper: Lattice, shear: float) -> None:
    with pytest.warns(LargeStrainWarning, match=r"strains a spring by .*beyond the 0\.1") as rec:
        eq = solve_static(paper, TipLoad(force=(0, shear, 0)))
    assert len(rec) == 1
    assert eq.converged and eq.large_strain and eq.max_strain > 0.4
    assert eq.max_strain_cell is not None and 0 <= eq.max_strain_cell < 30
    assert eq.lattice.cell[eq.max_strain_spring] == eq.max_strain_cell
    assert eq.centerline_stretch > 0.1  # the centerline itself stretches by more than 10 %
    assert eq.summary()["large_strain"] is True


def test_the_strain_threshold_is_a_knob(paper: Lattice) -> None:
    load = TipLoad(force=(0, 1.0, 0))
    eq = solve_static(paper, load, strain_limit=5.0)  # no warning (filterwarnings = error)
    assert eq.large_strain is False and eq.strain_limit == 5.0
    assert solve_static(paper.with_law(LinearSpring(strain_range=math.inf)), load).strain_limit \
        == math.inf
    with pytest.warns(LargeStrainWarning):
        solve_static(Lattice.cantilever(cells=5, section=(2, 2)), TipLoad(force=(0, 0.004, 0)),
                     strain_limit=1e-4)
    for bad in (0, -0.1, math.nan, "a lot"):
        with pytest.raises(ValueError, match="strain_limit"):
            solve_static(paper, load, strain_limit=bad)


def test_spring_laws_document_their_strain_range() -> None:
    assert LinearSpring().strain_range == DEFAULT_STRAIN_RANGE == 0.1
    assert CubicSpring(beta=100.0).strain_range == DEFAULT_STRAIN_RANGE
    # a softening law is meant for strains below its peak 1/sqrt(3|beta|)
    assert CubicSpring(beta=-300.0).strain_range == pytest.approx(1 / math.sqrt(900.0))
    assert CubicSpring(beta=-3.0).strain_range == DEFAULT_STRAIN_RANGE
    assert CubicSpring(beta=1.0, strain_range=0.4).strain_range == 0.4
    for bad in (0, -1, math.nan, "wide"):
        with pytest.raises(ValueError, match="strain_range"):
            LinearSpring(strain_range=bad)
        with pytest.raises(ValueError, match="strain_range"):
            CubicSpring(beta=1.0, strain_range=bad)

    class Custom:  # a law without strain_range gets the default
        def tension(self, s):
            return s - 1.0

        def dtension(self, s):
            return np.ones_like(s)

        def energy(self, s):
            return 0.5 * (s - 1.0) ** 2

    assert law_strain_range(Custom()) == DEFAULT_STRAIN_RANGE


@pytest.mark.parametrize("law", [LinearSpring(strain_range=0.3), LinearSpring(math.inf),
                                 CubicSpring(beta=-30.0), CubicSpring(beta=2.0, strain_range=0.2)])
def test_strain_range_survives_save_and_load(tmp_path: Path, law) -> None:
    lat = Lattice.cantilever(cells=3, section=(2, 2), law=law)
    eq = solve_static(lat, TipLoad(force=(0, 1e-3, 0)))
    json.dumps(eq.summary(), allow_nan=False)
    back = Equilibrium.load(eq.save(tmp_path / "x.npz"))
    assert back.lattice.law == law
    assert back.strain_limit == eq.strain_limit == law.strain_range
    assert back.summary() == eq.summary()


@pytest.mark.parametrize("axial", [0.05, -0.05, 0.3])
def test_centerline_stretch_of_a_straight_bar_is_its_axial_strain(axial: float) -> None:
    eq = solve_static(Lattice.cantilever(cells=6, section=(2, 2)), TipLoad(force=(axial, 0, 0)),
                      strain_limit=math.inf)
    length = eq.lattice.length
    assert np.sign(eq.centerline_stretch) == np.sign(axial)
    assert eq.centerline_stretch == pytest.approx(eq.tip_displacement[0] / length, rel=1e-9)


def test_general_networks_have_strains_but_no_centerline() -> None:
    lat = Lattice(nodes=[[0, 0, 0], [1, 0, 0]], springs=[[0, 1]], stiffness=1.0,
                  fixed=[[True] * 3, [False, True, True]])
    eq = solve_static(lat, NodalLoad(nodes=[1], forces=[[0.02, 0, 0]]))
    assert eq.max_strain == pytest.approx(0.02, rel=1e-9)
    assert eq.max_strain_cell is None and eq.centerline_stretch is None
    assert "centerline_stretch" not in eq.summary()


# ------------------------------------------------------------------ messages
@pytest.mark.parametrize("bad", ["notaload", b"bytes", 42, None, {"force": (0, 1, 0)},
                                 (0, 0.004, 0), [TipLoad(force=(0, 1, 0)), "x"]])
def test_a_non_load_is_a_clear_type_error(bad) -> None:
    with pytest.raises(TypeError) as info:
        solve_static(small(), bad)
    text = str(info.value)
    assert "load" in text and "TipLoad" in text and "NodalLoad" in text
    assert "unknown load 'n'" not in text


def test_empty_load_list_and_non_lattice() -> None:
    with pytest.raises(ValueError, match="TipLoad, a NodalLoad or a list"):
        solve_static(small(), [])
    with pytest.raises(TypeError, match="lattice must be a Lattice"):
        solve_static("paper", TipLoad(force=(0, 1e-3, 0)))


@pytest.fixture(scope="module")
def saved(tmp_path_factory: pytest.TempPathFactory) -> Path:
    eq = solve_static(small(cells=2), TipLoad(force=(0, 1e-3, 0)))
    return eq.save(tmp_path_factory.mktemp("saved") / "good.npz")


def _arrays(path: Path) -> dict[str, np.ndarray]:
    with np.load(path) as data:
        return {k: data[k] for k in data.files}


@pytest.mark.parametrize("kind", ["random", "empty", "text", "no-arrays", "object-meta",
                                  "object-extra", "no-positions", "wrong-shape", "truncated",
                                  "numeric-meta", "folder"])
def test_a_file_that_is_not_a_saved_result_is_a_clear_value_error(tmp_path: Path, saved: Path,
                                                                  kind: str) -> None:
    path = tmp_path / f"{kind}.npz"
    good = _arrays(saved)
    if kind == "random":
        path.write_bytes(np.random.default_rng(13).bytes(4096))
    elif kind == "empty":
        path.write_bytes(b"")
    elif kind == "text":
        path.write_text("x,y,z\n0,0,0\n")
    elif kind == "no-arrays":
        np.savez(path, something=np.arange(4))
    elif kind == "object-meta":
        np.savez(path, meta=np.array([{"format": 1}], dtype=object))
    elif kind == "object-extra":
        np.savez(path, **good, extra=np.array([None, "x"], dtype=object))
    elif kind == "no-positions":
        np.savez(path, **{k: v for k, v in good.items() if k != "positions"})
    elif kind == "wrong-shape":
        np.savez(path, **{**good, "positions": good["positions"][:2]})
    elif kind == "truncated":
        data = saved.read_bytes()
        path.write_bytes(data[: len(data) // 3])
    elif kind == "numeric-meta":
        np.savez(path, **{**good, "meta": np.arange(3.0)})
    else:
        path.mkdir()
    with pytest.raises(ValueError) as info:
        Equilibrium.load(path)
    text = str(info.value)
    assert "not a rodlaw lattice result" in text and "saved rodlaw Equilibrium" in text
    assert "pickle" not in text.lower()  # never suggest unpickling a user's file
    assert "\n" not in text


def test_load_of_a_missing_file(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="does not exist"):
        Equilibrium.load(tmp_path / "missing.npz")


def test_save_into_a_file_or_folder_is_a_clear_error(tmp_path: Path, saved: Path) -> None:
    eq = Equilibrium.load(saved)
    afile = tmp_path / "afile"
    afile.write_text("keep")
    for target in (afile / "x.npz", afile / "sub" / "deeper" / "x.npz"):
        for call in (eq.save, Equilibrium.check_path):
            with pytest.raises(NotADirectoryError) as info:
                call(target)
            assert str(target) in str(info.value) and "\n" not in str(info.value)
    (tmp_path / "dir.npz").mkdir()
    with pytest.raises(IsADirectoryError, match="it is a folder"):
        eq.save(tmp_path / "dir.npz")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile", "dir.npz"]
    assert afile.read_text() == "keep" and not any((tmp_path / "dir.npz").iterdir())


def test_a_failed_save_removes_the_folders_it_made(tmp_path: Path, saved: Path,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    eq = Equilibrium.load(saved)

    def boom(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(np, "savez_compressed", boom)
    target = tmp_path / "new" / "deep" / "x.npz"
    with pytest.raises(PermissionError) as info:
        eq.save(target)
    assert str(target) in str(info.value) and "Permission denied" in str(info.value)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() == 0,
                    reason="root writes into read-only folders")
def test_save_into_a_read_only_folder(tmp_path: Path, saved: Path) -> None:
    eq = Equilibrium.load(saved)
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        with pytest.raises(PermissionError, match="not writable"):
            eq.save(ro / "sub" / "x.npz")
        assert list(ro.iterdir()) == []
    finally:
        ro.chmod(0o700)


def test_failure_hints_give_the_cli_spelling_too() -> None:
    lat = small(cells=6)
    with pytest.raises(ConvergenceError) as info:
        solve_static(lat, TipLoad(force=(0, 0.05, 0)), max_iter=1, load_steps=2)
    text = str(info.value)
    for api, cli in (("max_iter", "--max-iter"), ("load_steps", "--load-steps"),
                     ("method='arc-length'", "--method arc-length")):
        assert api in text and cli in text
    with pytest.raises(ConvergenceError) as info:
        solve_static(lat, TipLoad(force=(0, 0.01, 0)), method="relaxation",
                     relaxation=RelaxationOptions(max_iter=5))
    assert "RelaxationOptions(max_iter" in str(info.value) and "--method newton" in str(
        info.value)
    # a column past its buckling load, in one increment: straight and unstable
    with pytest.warns(LatticeWarning, match="unstable") as rec:
        solve_static(lat, TipLoad(force=(-0.2, 0, 0)), load_steps=1)
    text = str(rec[0].message)
    assert "--load-steps" in text and "--method arc-length" in text
