"""Sequence libraries, the pure parts (rodlaw.study.library): schema, generator, one sequence's
task, the pooled per-letter law and the held-out predictions (no Dask here)."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from rodlaw.study import (
    Library,
    LibraryError,
    load_library,
    pool_fits,
    pool_joint,
    pool_types,
    predict_holdout,
    run_sequence,
)
from rodlaw.study.library import (
    generate_sequences,
    reference_stiffness,
    sequence_file_name,
    split_holdout,
    task_key,
    truth_table,
)

TYPES = {"A": 0.7, "C": 0.9, "G": 1.1, "T": 1.3}

#: 12 sequences of 10 cells, 3 held out: the small library of the tests.
SMALL: dict[str, Any] = {
    "name": "small",
    "scene": {"lattice": {"cells": 10, "section": [2, 2]},
              "calibration": [{"force": [0.0, 0.004, 0.0]}],
              "validation": [{"force": [-0.001, 0.003, 0.0], "moment": [0.0, 0.0, 0.01]}]},
    "sequences": {"count": 12, "alphabet": "ACGT", "seed": 1, "types": TYPES,
                  "holdout": 0.25},
}

#: Measured on SMALL with seeds 0-3: the largest |ratio error| 2.05 % (letter T, seed 0), the
#: largest held-out centerline RMS 6.7e-4 L; the tolerances leave a margin above both.
RATIO_TOL = 0.03
HOLDOUT_TOL = 1.5e-3
#: The joint fit (pool_joint) on SMALL with seeds 0-5: the largest |ratio error| 1.04 %, the
#: largest held-out centerline RMS 4.4e-4 L.
JOINT_RATIO_TOL = 0.02
JOINT_HOLDOUT_TOL = 1e-3


def small(**sequences: Any) -> dict[str, Any]:
    d = copy.deepcopy(SMALL)
    d["sequences"].update(sequences)
    return d


@pytest.fixture(scope="module")
def finished() -> tuple[Library, list[dict[str, Any]]]:
    lib = Library.from_dict(SMALL)
    spec = lib.task_spec()
    return lib, [run_sequence(spec, i, s) for i, s in enumerate(lib.sequences)]


# ----------------------------------------------------------------------------- schema
@pytest.mark.parametrize(("change", "match"), [
    (lambda d: d.update(bogus=1), r"unknown key 'bogus'.*valid keys: name, scene, sequences"),
    (lambda d: d["sequences"].update(colour=1), r"'colour' in \[sequences\].*valid keys"),
    (lambda d: d["scene"]["lattice"].update(sequence="A" * 10),
     r"\[scene.lattice\] sequence.*\[sequences\]"),
    (lambda d: d["scene"]["lattice"].update(profile=[1.0] * 10), r"\[scene.lattice\] profile"),
    (lambda d: d["sequences"].pop("types"), r"\[sequences\] types is missing"),
    (lambda d: d["sequences"].update(types={"A": -1.0}), r"\[sequences\] types.A must be"),
    (lambda d: d["sequences"].update(holdout=1.0), r"\[sequences\] holdout must be a fraction"),
    (lambda d: d["sequences"].update(count=0), r"\[sequences\] count must be an integer >= 1"),
    (lambda d: d["sequences"].update(length=12), r"\[sequences\] length must be 10 \(one "
     r"letter per cell"),
    (lambda d: d["sequences"].update(alphabet="ACGU"), r"alphabet 'ACGU' makes type\(s\) 'U'"),
    (lambda d: d["sequences"].update(steps="trinucleotide"),
     r"\[sequences\] steps must be one of 'cell', 'dinucleotide'"),
    (lambda d: d["sequences"].update(steps="dinucleotide"),
     r"types keys must be letter pairs"),
    (lambda d: d["sequences"].update(steps="dinucleotide", types={"AA": 1.0, "AC": 1.1}),
     r"alphabet 'ACGT' makes type\(s\) 'AG', 'AT', 'CA'"),
    (lambda d: d["sequences"].update(list=["A" * 10]), r"exactly one of count.*list"),
    (lambda d: (d["sequences"].pop("count"), d["sequences"].pop("alphabet"),
                d["sequences"].update(list=["ACGTACGTAC", "ACGT"])),
     r"\[sequences\] list: sequence 2 has 4 letters.*cells = 10"),
    (lambda d: (d["sequences"].pop("count"), d["sequences"].pop("alphabet"),
                d["sequences"].update(list=["ACGTACGTAX"])),
     r"sequence 1 has letter\(s\) 'X'"),
    (lambda d: d["scene"]["calibration"][0].update(follower=True),
     r"\[\[scene.calibration\]\] load 1.*dead"),
    (lambda d: d["scene"]["lattice"].update(cells=3), r"\[scene.lattice\] cells"),
    (lambda d: d["scene"].update(estimators={"use": ["polynomial"], "clamp_cells": 1}),
     r"\[scene.estimators\] use: a library fits every sequence with the typed"),
])
def test_schema_errors_name_the_key(change: Any, match: str) -> None:
    d = copy.deepcopy(SMALL)
    change(d)
    with pytest.raises(LibraryError, match=match):
        Library.from_dict(d)


def test_file_lines_and_fasta(tmp_path: Path) -> None:
    seqs = generate_sequences(3, 10, "ACGT", seed=4)
    (tmp_path / "lines.txt").write_text("# three\n" + "\n".join(seqs) + "\n")
    (tmp_path / "recs.fa").write_text("".join(f">s{i}\n{s[:4]}\n{s[4:]}\n\n"
                                              for i, s in enumerate(seqs)))
    for name in ("lines.txt", "recs.fa"):
        toml = (f'name = "f"\n[scene.lattice]\ncells = 10\n[[scene.calibration]]\n'
                f'force = [0.0, 0.004, 0.0]\n[[scene.validation]]\nforce = [0.0, 0.003, 0.0]\n'
                f'[sequences]\nfile = "{name}"\ntypes = {{A = 0.7, C = 0.9, G = 1.1, T = 1.3}}\n')
        path = tmp_path / f"{name}.toml"
        path.write_text(toml)
        lib = load_library(path)
        assert lib.sequences == tuple(seqs)
        assert lib.origin["file"].endswith(name)
    with pytest.raises(LibraryError, match="no such file"):
        Library.from_dict({**SMALL, "sequences": {"file": "missing.txt", "types": TYPES}},
                          base=tmp_path)


# ----------------------------------------------------------------------------- generator
def test_generator_is_deterministic() -> None:
    a, b = Library.from_dict(SMALL), Library.from_dict(SMALL)
    assert a.sequences == b.sequences
    assert len(a.sequences) == 12 and all(len(s) == 10 for s in a.sequences)
    assert set("".join(a.sequences)) <= set("ACGT")
    assert a.sequences == tuple(generate_sequences(12, 10, "ACGT", seed=1))
    assert Library.from_dict(small(seed=2)).sequences != a.sequences
    assert a.split() == b.split() == split_holdout(12, 0.25, 1)
    train, test = a.split()
    assert len(test) == 3 and sorted(train + test) == list(range(12))
    assert split_holdout(5, 0.0)[1] == [] and len(split_holdout(2, 0.9)[0]) == 1


def test_file_names_and_keys() -> None:
    assert sequence_file_name(7, "ACGT") == "0007-ACGT.json"
    long = sequence_file_name(1, "A" * 500)
    assert len(long) < 100 and long.startswith("0001-AAAA")
    spec = Library.from_dict(SMALL).task_spec()
    other = copy.deepcopy(spec)
    other["types"]["A"] = 0.75
    assert task_key(spec, "ACGTACGTAC") == task_key(copy.deepcopy(spec), "ACGTACGTAC")
    assert task_key(spec, "ACGTACGTAC") != task_key(other, "ACGTACGTAC")
    assert task_key(spec, "ACGTACGTAC") != task_key(spec, "ACGTACGTAA")


# ----------------------------------------------------------------------------- one task
def test_run_sequence_record(finished: tuple[Library, list[dict[str, Any]]]) -> None:
    lib, recs = finished
    rec = recs[0]
    assert rec["status"] == "ok" and rec["reason"] is None
    assert rec["sequence"] == lib.sequences[0] and rec["index"] == 0
    assert set(rec["fit"]["types"]) == set(lib.sequences[0])
    assert len(rec["samples"]) == 1 and len(rec["samples"][0]["s"]) == 11
    assert len(rec["validation"]) == 1 and np.asarray(rec["validation"][0]["points"]).shape \
        == (11, 3)
    assert rec["seconds"] > 0 and {"lattice", "fit"} <= set(rec["steps"])
    assert isinstance(rec["warnings"], list)
    assert len(rec["shapes"]) == 1 and np.asarray(rec["shapes"][0]["points"]).shape == (11, 3)


def test_a_failing_sequence_is_a_record_not_an_exception() -> None:
    spec = Library.from_dict(SMALL).task_spec()
    rec = run_sequence(spec, 3, "ACGTACGTAX")  # X has no factor
    assert rec["status"] == "failed" and "X" in rec["reason"]


# ----------------------------------------------------------------------------- pooling
def test_pooled_ratios_near_the_truth(finished: tuple[Library, list[dict[str, Any]]]) -> None:
    lib, recs = finished
    train, _ = lib.split()
    pooled = pool_fits([recs[i] for i in train])
    assert pooled.n_sequences == 9
    table = truth_table(pooled, lib.types, reference_stiffness(lib.task_spec()))
    for letter, row in table.items():
        assert abs(row["ratio_error"]) < RATIO_TOL, (letter, row)
        lo, hi = row["band"]
        assert lo < row["stiffness_at_zero"] < hi
        assert row["n_cells"] == sum(lib.sequences[i].count(letter) for i in train)
    # the sample-based pooling runs and gives a positive stiffness per letter with bands
    samples = pool_types([recs[i]["samples"] for i in train],
                         [lib.sequences[i] for i in train], length=lib.length)
    for row in samples.types.values():
        assert row["stiffness_at_zero"] > 0 and row["band"][0] < row["band"][1]


def test_pooling_errors() -> None:
    with pytest.raises(ValueError, match="no finished sequence"):
        pool_fits([{"status": "failed"}])
    with pytest.raises(ValueError, match="weighting"):
        pool_fits([], weighting="bogus")


def test_held_out_predictions(finished: tuple[Library, list[dict[str, Any]]]) -> None:
    lib, recs = finished
    train, test = lib.split()
    pooled = pool_fits([recs[i] for i in train])
    for i in test:
        rows = predict_holdout(pooled, recs[i], lib.task_spec())
        assert len(rows) == 1
        assert 0 < rows[0]["centerline_rms_error"] < HOLDOUT_TOL
        assert rows[0]["centerline_max_error"] >= rows[0]["centerline_rms_error"]
    types = {k: dict(v) for k, v in pooled.types.items()}
    types["A"]["stiffness_at_zero"] = None
    with pytest.raises(ValueError, match="no stiffness for letter"):
        predict_holdout(types, {**recs[test[0]], "sequence": "A" * 10}, lib.task_spec())


def test_joint_pooling(finished: tuple[Library, list[dict[str, Any]]]) -> None:
    lib, recs = finished
    train, test = lib.split()
    joint = pool_joint([recs[i] for i in train], length=lib.length)
    assert "Gauss-Newton" in joint.method and joint.n_sequences == 9
    # nine sequences do not support one factor per interface: its left-out misfit is the
    # largest (measured 1.2e-4 L against 6.1e-5 for the clamp model), so it is not kept
    sel = joint.selection["models"]
    assert set(sel) == {"types", "clamp", "context"} and joint.model != "context"
    assert not sel["context"]["within_one_se"] and sel[joint.model]["within_one_se"]
    assert ("clamp" in joint.terms) == (joint.model == "clamp")
    plain = pool_joint([recs[i] for i in train], length=lib.length, model="types")
    assert plain.model == "types" and plain.terms == {} and plain.selection["models"] == {}
    with pytest.raises(ValueError, match="model must be 'auto' or one of"):
        pool_joint([recs[i] for i in train], length=lib.length, model="neighbours")
    table = truth_table(joint, lib.types, reference_stiffness(lib.task_spec()))
    for letter, row in table.items():
        assert abs(row["ratio_error"]) < JOINT_RATIO_TOL, (letter, row)
        assert row["band"][0] < row["stiffness_at_zero"] < row["band"][1]
    for i in test:
        (row,) = predict_holdout(joint, recs[i], lib.task_spec())
        assert 0 < row["centerline_rms_error"] < JOINT_HOLDOUT_TOL
    with pytest.raises(ValueError, match="no finished sequence"):
        pool_joint([{"status": "failed"}], length=10.0)


# ------------------------------------------------------------------ a new sequence's shape
def test_predict_sequence_with_a_pooled_table_and_the_estimate_command(tmp_path):
    import io
    import json as _json

    from rodlaw.rod import LinearLaw, PiecewiseLaw, Rod, solve_forward
    from rodlaw.study.cli import main
    from rodlaw.study.library import predict_sequence

    doc = {"types": {"A": {"stiffness_at_zero": 0.9}, "B": {"stiffness_at_zero": 1.5}},
           "library": {"scene": {"lattice": {"cells": 6, "spacing": 2.0}}}}
    seq = "ABBAAB"
    sol = predict_sequence(doc, seq, (0.0, 0.01, 0.0))  # length from the library: 12
    ei = np.array([0.9 if c == "A" else 1.5 for c in seq])
    edges = np.linspace(0.0, 12.0, 7)
    law = PiecewiseLaw.linear(edges, ei)
    ref = solve_forward(Rod(12.0, (law, law), LinearLaw(1.0)), force=(0.0, 0.01, 0.0),
                        stations=edges, rtol=1e-11, atol=1e-13)
    np.testing.assert_allclose(sol.positions, ref.positions, rtol=0, atol=1e-8)
    with pytest.raises(ValueError, match="'C'"):
        predict_sequence(doc, "ABC", (0.0, 0.01, 0.0))
    with pytest.raises(ValueError, match="length"):
        predict_sequence(doc["types"], seq, (0.0, 0.01, 0.0))  # a bare table needs a length
    path = tmp_path / "library.json"
    path.write_text(_json.dumps(doc))
    out = io.StringIO()
    code = main(["estimate", "--types", str(path), "--sequence", seq, "--force", "0,0.01,0",
                 "--out", str(tmp_path / "p"), "--json"], out=out)
    assert code == 0
    res = _json.loads(out.getvalue())
    np.testing.assert_allclose(res["tip_position"], sol.positions[-1], rtol=0, atol=1e-12)
    table = np.loadtxt(tmp_path / "p" / "prediction.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(table[:, 1:], sol.positions, rtol=0, atol=1e-12)
    out = io.StringIO()
    assert main(["estimate", "--types", str(path), "--force", "0,0.01,0", "--json"],
                out=out) == 1  # --sequence missing: named
    assert _json.loads(out.getvalue())["parameter"] == "--sequence"


def test_a_failed_own_fit_keeps_the_sequence_for_the_joint_fit(monkeypatch) -> None:
    import rodlaw.study.library as library

    def fails(*args: Any, **kwargs: Any) -> None:
        raise RuntimeError("no convergence, for the test")

    lib = Library.from_dict(SMALL)
    monkeypatch.setattr(library, "_typed_fit", fails)
    rec = run_sequence(lib.task_spec(), 0, lib.sequences[0])
    assert rec["status"] == "ok" and rec["fit"] is None and rec["shapes"]
    assert rec["fit_error"] == "RuntimeError: no convergence, for the test"
    with pytest.raises(ValueError, match="no finished sequence to pool"):
        pool_fits([rec])  # the average needs the sequence's own fit; the joint fit does not
    monkeypatch.undo()
    other = run_sequence(lib.task_spec(), 1, lib.sequences[1])
    joint = pool_joint([rec, other], length=lib.length, model="types")
    assert joint.n_sequences == 2 and pool_fits([rec, other]).n_sequences == 1


# ------------------------------------------------------------------ dinucleotide steps
#: Four step types over the alphabet "AC" (cgDNA's per-dinucleotide stiffness, in miniature).
STEPS = {"AA": 0.7, "AC": 1.2, "CA": 0.9, "CC": 1.3}
DINUC: dict[str, Any] = {
    "name": "dinuc",
    "scene": {"lattice": {"cells": 8, "section": [2, 2]},
              "calibration": [{"force": [0.0, 0.004, 0.0]}],
              "validation": [{"force": [-0.001, 0.003, 0.0], "moment": [0.0, 0.0, 0.01]}]},
    "sequences": {"count": 12, "alphabet": "AC", "seed": 0, "types": STEPS,
                  "holdout": 0.25, "steps": "dinucleotide"},
}
#: Measured with seeds 0-2: the largest |ratio error| 0.94 %, held-out RMS 4.9e-4 L.
STEP_RATIO_TOL = 0.02
STEP_HOLDOUT_TOL = 1e-3


def test_cell_types_of_steps() -> None:
    from rodlaw.study.library import cell_types

    assert cell_types("ACG") == ("A", "C", "G")
    assert cell_types("ACG", "dinucleotide") == ("AC", "CG")
    with pytest.raises(ValueError, match="steps must be one of"):
        cell_types("ACG", "triplet")
    with pytest.raises(ValueError, match="at least 2 letters"):
        cell_types("A", "dinucleotide")


def test_dinucleotide_library_pools_one_law_per_step() -> None:
    from rodlaw.study.library import predict_sequence

    lib = Library.from_dict(DINUC)
    assert lib.steps == "dinucleotide" and len(lib.sequences[0]) == 9  # cells + 1 letters
    spec = lib.task_spec()
    recs = [run_sequence(spec, i, s) for i, s in enumerate(lib.sequences)]
    assert all(r["status"] == "ok" for r in recs), [r["reason"] for r in recs]
    rec = recs[0]
    assert rec["cell_types"] == [rec["sequence"][i:i + 2] for i in range(8)]
    assert set(rec["fit"]["types"]) == set(rec["cell_types"])
    # the lattice's cells carry their step's factor (the ground truth, via a profile)
    train, test = lib.split()
    joint = pool_joint([recs[i] for i in train], length=lib.length)
    table = truth_table(joint, lib.types, reference_stiffness(spec))
    assert set(table) == set(STEPS)
    for step, row in table.items():
        assert abs(row["ratio_error"]) < STEP_RATIO_TOL, (step, row)
    for i in test:
        (row,) = predict_holdout(joint, recs[i], spec)
        assert 0 < row["centerline_rms_error"] < STEP_HOLDOUT_TOL
    # a new sequence: the steps (and the joint model's factors) come from the library document
    doc = {"types": joint.types, "terms": joint.terms, "library": lib.to_dict()}
    sol = predict_sequence(doc, "ACCA" * 2 + "A", (0.0, 0.004, 0.0))
    assert sol.positions.shape == (9, 3)
    same = predict_sequence(joint, "ACCA" * 2 + "A", (0.0, 0.004, 0.0), length=lib.length,
                            steps="dinucleotide")
    np.testing.assert_array_equal(sol.positions, same.positions)
    with pytest.raises(ValueError, match="no stiffness for letter"):
        predict_sequence(doc, "ACGA" * 2 + "A", (0.0, 0.004, 0.0))  # 'CG', 'GA': no steps
    with pytest.raises(LibraryError, match=r"sequence 1 has step\(s\) 'AG'"):
        Library.from_dict({**DINUC, "sequences": {"list": ["AAAAAAAAG"], "types": STEPS,
                                                  "steps": "dinucleotide"}})
    with pytest.raises(LibraryError, match="has 8 letters; each needs 9"):
        Library.from_dict({**DINUC, "sequences": {"list": ["AAAAAAAA"], "types": STEPS,
                                                  "steps": "dinucleotide"}})
