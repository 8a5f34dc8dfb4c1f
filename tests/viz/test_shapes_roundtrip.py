"""Write a centerline, read it back with :func:`rodlaw.viz.read_shape` (meshio's round-trip style).

Every format the reader knows, over a few centerlines (straight, a 3-D helix, a noisy planar
curve; with and without an arc-length column): the points come back exactly (binary formats,
and CSV written to 17 significant digits as the study writes ``shape-calibration-<i>.csv``) or
to a stated tolerance (CSV written to fewer digits), the arc length likewise. Bad files give the
reader's messages, naming the file.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path

import meshio
import numpy as np
import pytest

from rodlaw.rod import RodSolution
from rodlaw.viz import check_shape, read_shape, read_vtk, write_shape_csv, write_vtk
from rodlaw.viz.shapes import MIN_STATIONS

N = 31
L = 30.0


def _arc_length(points: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])


def straight(rng: np.random.Generator) -> np.ndarray:
    """A straight line along a random direction from a random origin."""
    d = rng.normal(size=3)
    return rng.normal(size=3) + np.linspace(0.0, L, N)[:, None] * (d / np.linalg.norm(d))


def helix(rng: np.random.Generator) -> np.ndarray:
    """A 3-D helix of random radius and pitch (a curved, non-planar centerline)."""
    t = np.linspace(0.0, rng.uniform(1.0, 2.0) * np.pi, N)
    r, pitch = rng.uniform(5.0, 15.0), rng.uniform(0.5, 2.0)
    return np.column_stack([r * np.sin(t), r * (1.0 - np.cos(t)), pitch * t])


def noisy_bend(rng: np.random.Generator) -> np.ndarray:
    """A cantilever-like bend in x-y with point noise (digits everywhere)."""
    s = np.linspace(0.0, L, N)
    pts = np.column_stack([s, 1e-3 * s**2, np.zeros(N)])
    return pts + 1e-4 * rng.normal(size=pts.shape)


SHAPES = {"straight": straight, "helix": helix, "noisy-bend": noisy_bend}


# ------------------------------------------------------------------------------- writers
def _rod(points: np.ndarray, s: np.ndarray) -> RodSolution:
    """A RodSolution holding only a centerline (what write_vtk writes of a rod)."""
    n = points.shape[0]
    return RodSolution(s=s, positions=points, frames=np.tile(np.eye(3), (n, 1, 1)),
                       tip_position=points[-1], tip_rotation=np.eye(3),
                       moment=np.zeros((n, 3)), curvature=np.zeros((n, 3)), model="3d",
                       method="test", error_estimate=0.0)


def write_csv(path: Path, points: np.ndarray, s: np.ndarray | None) -> None:
    """CSV as the study writes shape-calibration-<i>.csv: header, 17 significant digits."""
    table, header = (points, "x,y,z") if s is None else (np.column_stack([s, points]),
                                                         "s,x,y,z")
    rows = [",".join(f"{v:.17g}" for v in row) for row in table]
    path.write_text("\n".join([header, *rows]) + "\n", encoding="utf-8")


def write_npz(path: Path, points: np.ndarray, s: np.ndarray | None) -> None:
    np.savez(path, points=points, **({} if s is None else {"s": s}))


def write_vtk_file(path: Path, points: np.ndarray, s: np.ndarray | None) -> None:
    if path.suffix == ".vtp":
        pytest.importorskip("pyvista")
    write_vtk(_rod(points, _arc_length(points) if s is None else s), path,
              fields=[] if s is None else ["s"])


WRITERS: dict[str, Callable[[Path, np.ndarray, np.ndarray | None], None]] = {
    ".csv": write_csv, ".npz": write_npz, ".vtu": write_vtk_file, ".vtk": write_vtk_file,
    ".vtp": write_vtk_file,
}


# ------------------------------------------------------------------------------- round trips
@pytest.mark.parametrize("with_s", [True, False], ids=["with-s", "no-s"])
@pytest.mark.parametrize("shape", sorted(SHAPES))
@pytest.mark.parametrize("suffix", sorted(WRITERS))
def test_write_then_read_gives_the_same_centerline(tmp_path: Path, suffix: str, shape: str,
                                                   with_s: bool) -> None:
    rng = np.random.default_rng([sorted(SHAPES).index(shape), sorted(WRITERS).index(suffix)])
    points = SHAPES[shape](rng)
    s = _arc_length(points) if with_s else None
    path = tmp_path / f"{shape}{suffix}"
    WRITERS[suffix](path, points, s)
    got, got_s = read_shape(path)
    assert got.dtype == np.float64 and got.shape == (N, 3)
    np.testing.assert_array_equal(got, points)  # binary, or 17 digits: exact
    if with_s:
        assert got_s is not None
        np.testing.assert_array_equal(got_s, s)
    else:
        assert got_s is None


def test_a_study_shape_file_reads_back_exactly(tmp_path: Path) -> None:
    """write_shape_csv is what the study writes as shape-calibration-<i>.csv."""
    rng = np.random.default_rng(3)
    points = noisy_bend(rng)
    s = np.linspace(0.0, L, N)
    path = tmp_path / "shape-calibration-1.csv"
    write_shape_csv(path, s, points)
    got, got_s = read_shape(path)
    np.testing.assert_array_equal(got, points)
    np.testing.assert_array_equal(got_s, s)


def test_text_to_fewer_digits_reads_back_to_their_precision(tmp_path: Path) -> None:
    points = helix(np.random.default_rng(5))
    path = tmp_path / "six-digits.txt"  # blank-separated, no header: x y z
    np.savetxt(path, points, fmt="%.6e")
    got, s = read_shape(path)
    assert s is None
    np.testing.assert_allclose(got, points, rtol=5e-7, atol=0)  # half a unit in the 7th digit


def test_s_offset_is_removed_and_npz_columns_are_read(tmp_path: Path) -> None:
    points = straight(np.random.default_rng(7))
    s = 100.0 + _arc_length(points)
    path = tmp_path / "columns.npz"
    np.savez(path, x=points[:, 0], y=points[:, 1], z=points[:, 2], s=s)
    got, got_s = read_shape(path)
    np.testing.assert_array_equal(got, points)
    np.testing.assert_array_equal(got_s, s - s[0])


def test_a_polyline_listed_tip_first_is_read_clamp_first_by_its_s(tmp_path: Path) -> None:
    points = helix(np.random.default_rng(11))
    s = _arc_length(points)
    order = np.arange(N)[::-1]  # points stored tip first, cells joining them in that order
    cells = np.column_stack([np.arange(N - 1), np.arange(1, N)])
    mesh = meshio.Mesh(points[order], [("line", cells)], point_data={"s": s[order]})
    path = tmp_path / "reversed.vtu"
    mesh.write(path)
    got, got_s = read_shape(path)
    np.testing.assert_array_equal(got, points)
    np.testing.assert_array_equal(got_s, s)


def test_read_vtk_is_still_public_and_quiet(tmp_path: Path,
                                            capfd: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("pyvista")
    points = helix(np.random.default_rng(13))
    path = write_vtk(_rod(points, _arc_length(points)), tmp_path / "rod.vtp")
    data = read_vtk(path)
    np.testing.assert_array_equal(np.asarray(data.points, dtype=float), points)
    bad = tmp_path / "bad.vtu"
    bad.write_text("<VTKFile type='UnstructuredGrid'> truncated", encoding="utf-8")
    capfd.readouterr()
    with pytest.raises(ValueError, match=r"bad\.vtu: not a readable VTK file"):
        read_vtk(bad)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        read_vtk(tmp_path / "missing.vtu")
    out, err = capfd.readouterr()
    assert out == "" and err == ""


# ------------------------------------------------------------------------------- bad input
def _text(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


def _csv_rows(points: np.ndarray) -> str:
    return "".join(",".join(f"{v:.17g}" for v in p) + "\n" for p in points)


def test_bad_files_give_the_readers_messages(tmp_path: Path) -> None:
    points = straight(np.random.default_rng(17))
    missing = tmp_path / "missing.csv"
    with pytest.raises(ValueError, match=f"^{re.escape(str(missing))}: no such file$"):
        read_shape(missing)
    with pytest.raises(ValueError, match=re.escape(f"{tmp_path}: is a folder, not a shape file")):
        read_shape(tmp_path)
    wrong = _text(tmp_path / "shape.json", "[]")
    with pytest.raises(ValueError, match=re.escape(
            f"{wrong}: unknown shape format '.json'; use one of .csv, .txt, .dat, .npz, .vtu, "
            ".vtk, .vtp")):
        read_shape(wrong)
    bad_cell = _text(tmp_path / "cell.csv", "x,y,z\n" + _csv_rows(points[:3]) + "1,abc,0\n")
    with pytest.raises(ValueError, match=re.escape(
            f"{bad_cell}: line 5, column 'y': not a number ('abc')")):
        read_shape(bad_cell)
    few = _text(tmp_path / "few.csv", _csv_rows(points[:MIN_STATIONS - 1]))
    with pytest.raises(ValueError, match=re.escape(
            f"{few}: {MIN_STATIONS - 1} station(s); at least {MIN_STATIONS} are needed (clamp "
            "first, one per row)")):
        read_shape(few)
    nan = _text(tmp_path / "nan.csv", "x,y,z\n" + _csv_rows(points[:6]) + "1,nan,0\n")
    with pytest.raises(ValueError, match=re.escape(f"{nan}: line 8, column 'y': NaN or infinity")):
        read_shape(nan)
    four = _text(tmp_path / "four.csv", _csv_rows(np.column_stack([np.arange(6.0), points[:6]])))
    with pytest.raises(ValueError, match=re.escape(f"{four}: 4 columns but no header")):
        read_shape(four)
    pickled = tmp_path / "objects.npz"
    np.savez(pickled, points=np.array([object()] * 3, dtype=object))
    with pytest.raises(ValueError, match="pickled Python objects, which rodlaw never loads"):
        read_shape(pickled)
    branched = tmp_path / "branched.vtu"
    cells = np.array([[0, 1], [1, 2], [1, 3], [3, 4], [4, 5]])
    meshio.Mesh(points[:6], [("line", cells)]).write(branched)
    with pytest.raises(ValueError, match=re.escape(
            f"{branched}: the line cells do not form one unbranched polyline")):
        read_shape(branched)


def test_check_shape_checks_arrays_as_the_reader_checks_files() -> None:
    points = straight(np.random.default_rng(19))
    p, s = check_shape(points)
    np.testing.assert_array_equal(p, points)
    assert s is None
    back = points[::-1].copy()
    s_back = _arc_length(points)[::-1].copy()
    with pytest.raises(ValueError, match=r"^mine: stations out of order: s must increase strictly"
                       r".*the file lists the tip first\?"):
        check_shape(back, s_back, "mine")
    twice = np.vstack([points[:3], points[2:]])
    with pytest.raises(ValueError, match="stations 2 and 3 coincide"):
        check_shape(twice, None, "mine")
