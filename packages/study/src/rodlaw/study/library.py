"""Sequence libraries: one base scene, many sequences, one law per letter pooled over all.

A library (``rodlaw library LIBRARY.toml``, DESIGN.md "Sequence libraries") is a base scene
(lattice section, loads, measurement) and many sequences, one letter per cell, whose
``types`` give each letter's stiffness factor: the lattice's ground truth, hidden from the
estimators, which see only the letters. With ``[sequences] steps = "dinucleotide"`` a
sequence has one letter per cell boundary (``cells + 1``, the clamp's face first) and each
cell is the step between its two faces' letters, whose type is the letter pair (``types``
keyed ``AC = 1.1``; :func:`cell_types`): cgDNA's per-dinucleotide stiffness.

This module is the pure computation (numpy, and the rodlaw packages the study already
uses); the Dask runner and the command are rodlaw-bench's (:mod:`rodlaw.bench.library`)::

    lib = load_library("lib.toml")                       # schema checked, sequences resolved
    rec = run_sequence(lib.task_spec(), 0, lib.sequences[0])   # one sequence (a Dask task)
    pooled = pool_joint([rec, ...], length=lib.length)   # the per-letter law, jackknife bands
    rows = predict_holdout(pooled, rec, lib.task_spec())  # a held-out sequence predicted

Each sequence is one task (:func:`run_sequence`): the lattice solved under every calibration
and validation load, the calibration centerlines measured and fitted through the forward rod
solver with one EI per letter (:func:`rodlaw.estimators.fit_output_error_field`,
``model="typed"``), and the inverse's law samples kept. The per-letter law of the library is
pooled from the training sequences in one of three ways, all with a jackknife over sequences
for the band (the samples within a sequence are correlated, so sequences are the independent
units):

* :func:`pool_joint` (the library's law): one EI per type fitted by Gauss-Newton to every
  training sequence's calibration centerlines at once through the forward solver (exact
  sensitivities, :func:`rodlaw.rod.planar_sensitivity`), started from :func:`pool_fits`,
  with the clamp cell's factor and the interfaces' factors where the sequences support them
  (:mod:`rodlaw.study.joint_model`);
* :func:`pool_fits`: per letter, the mean of the sequences' own fitted compliances
  ``1 / EI``, weighted by their Gauss-Newton precision (no forward solve: instant);
* :func:`pool_types`: the sample-based fit, one weighted least-squares fit of the compliances
  ``kappa = C(type(s)) q`` whose design stacks every training sequence's inverse samples with
  its own cell labels (the typed estimator's compliance form,
  :func:`rodlaw.estimators.cells.moment_design`).

Measured on the 200-sequence library of DESIGN.md (packages/bench/README.md): the joint fit
and the average meet 1 % on the stiffness ratios, the sample-based one does not (~4-5 %: the
inverse's curvature smooths the contrast between neighbouring cells); held out, the joint
law predicts best (within 0.05 % of L on every held-out sequence with its chosen model).
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import os
import time
import tomllib
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .scene import Scene, SceneError

__all__ = ["STEPS", "Library", "LibraryError", "PooledTypes", "cell_types", "generate_sequences",
           "load_library", "pool_fits", "pool_joint", "pool_types", "predict_holdout",
           "predict_sequence", "reference_stiffness", "run_sequence", "sequence_file_name",
           "split_holdout", "task_key", "truth_table"]

log = logging.getLogger("rodlaw.study.library")

#: Keys of a library file, of its [sequences] table.
_TOP = ("name", "scene", "sequences")
_SEQUENCES = ("count", "length", "alphabet", "seed", "list", "file", "types", "holdout", "steps")
#: What a type labels: ``"cell"`` (one letter per cell) or ``"dinucleotide"`` (one letter per
#: cell boundary; a cell's type is the pair of its faces' letters).
STEPS = ("cell", "dinucleotide")
#: Confidence level of the pooled bands (Student t over the jackknife, n_sequences - 1 dof).
LEVEL = 0.95
#: Step halvings of the joint Gauss-Newton fit before it stops where it is.
_BACKTRACK = 6
#: Longest sequence written whole into a file name (longer: a prefix and a hash).
_NAME_LETTERS = 64


class LibraryError(SceneError):
    """A library that cannot be run: the message names the key and the valid range."""


# ----------------------------------------------------------------------------- sequences
def cell_types(sequence: str, steps: str = "cell") -> tuple[str, ...]:
    """The type of each cell of a sequence, clamp first.

    Parameters
    ----------
    sequence : str
        ``steps = "cell"``: one letter per cell; ``"dinucleotide"``: one letter per cell
        boundary (``cells + 1`` letters, the clamp's face first).
    steps : {"cell", "dinucleotide"}

    Returns
    -------
    tuple of str
        ``"cell"``: the letters; ``"dinucleotide"``: the pairs ``sequence[i:i + 2]``, one per
        cell (``"ACG"`` -> ``("AC", "CG")``).

    Raises
    ------
    ValueError
        An unknown ``steps``, or a dinucleotide sequence of fewer than 2 letters.
    """
    if steps == "cell":
        return tuple(sequence)
    if steps != "dinucleotide":
        raise ValueError(f"steps must be one of {', '.join(map(repr, STEPS))}, got {steps!r}")
    if len(sequence) < 2:
        raise ValueError(f"a dinucleotide sequence needs at least 2 letters (one per cell "
                         f"boundary), got {sequence!r}")
    return tuple(sequence[i:i + 2] for i in range(len(sequence) - 1))


def generate_sequences(count: int, length: int, alphabet: str, seed: int = 0) -> list[str]:
    """``count`` random sequences of ``length`` letters drawn i.i.d. from ``alphabet``.

    Parameters
    ----------
    count : int >= 1
    length : int >= 1
        Letters per sequence (one per cell).
    alphabet : str
        Distinct letters, e.g. ``"ACGT"``.
    seed : int >= 0
        ``numpy.random.default_rng(seed).choice(list(alphabet), (count, length))``: the same
        seed gives the same library on any machine.

    Returns
    -------
    list of str
    """
    letters = np.array(list(alphabet))
    draw = np.random.default_rng(seed).choice(letters, size=(count, length))
    return ["".join(row) for row in draw]


def split_holdout(n: int, holdout: float, seed: int = 0) -> tuple[list[int], list[int]]:
    """The train/test split of a library: ``round(holdout * n)`` sequences held out.

    Parameters
    ----------
    n : int >= 1
        Sequences in the library.
    holdout : float in [0, 1)
        Fraction predicted with the pooled law and not pooled.
    seed : int
        The held-out indices are the first ones of ``default_rng(seed).permutation(n)``.

    Returns
    -------
    train, test : list of int
        Sorted indices; at least one training sequence.
    """
    k = min(round(holdout * n), n - 1)
    order = np.random.default_rng(seed).permutation(n)
    test = sorted(int(i) for i in order[:k])
    chosen = set(test)
    return [i for i in range(n) if i not in chosen], test


def sequence_file_name(index: int, sequence: str) -> str:
    """``<index>-<sequence>.json`` (index 4 digits; a long sequence: a prefix and a hash)."""
    tag = sequence
    if len(sequence) > _NAME_LETTERS:
        tag = sequence[:48] + "-" + hashlib.sha1(sequence.encode()).hexdigest()[:12]
    return f"{index:04d}-{tag}.json"


def _read_sequence_file(path: Path) -> list[str]:
    """One sequence per line, or FASTA-like records (``>`` header lines, then the sequence
    over one or more lines); blank lines and ``#`` comments are skipped."""
    out: list[str] = []
    fasta = False
    current: list[str] = []
    for raw in path.read_text(encoding="utf-8").splitlines():
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        if line.startswith(">"):
            fasta = True
            if current:
                out.append("".join(current))
            current = []
        elif fasta:
            current.append(line)
        else:
            out.append(line)
    if current:
        out.append("".join(current))
    return out


# ----------------------------------------------------------------------------- the library
@dataclass(frozen=True)
class Library:
    """A sequence library: a base scene, the sequences and the ground-truth factors.

    Parameters
    ----------
    name : str
        Names the default output folder ``rodlaw-out/<name>``.
    scene : dict
        The base scene as a scene dict (:meth:`Scene.to_dict` of the first sequence's scene,
        without its sequence): lattice, loads and measurement of every sequence.
    sequences : tuple of str
        One letter per cell each (``[scene.lattice] cells`` letters; with ``steps =
        "dinucleotide"`` one per cell boundary, ``cells + 1``).
    types : dict of str to float
        The stiffness factor > 0 of each type (the ground truth): a letter, or with
        ``steps = "dinucleotide"`` a letter pair.
    holdout : float
        Fraction of the sequences predicted with the pooled law and not pooled.
    seed : int
        Seed of the generator and of the train/test split.
    origin : dict
        How the sequences were given (``{"count", "alphabet", "seed"}``, ``{"list": n}`` or
        ``{"file": path}``).
    source : str
        The library file (or ``"python"``).
    steps : {"cell", "dinucleotide"}
        What a type labels (:data:`STEPS`, :func:`cell_types`).
    """

    name: str
    scene: Mapping[str, Any]
    sequences: tuple[str, ...]
    types: Mapping[str, float]
    holdout: float = 0.2
    seed: int = 0
    origin: Mapping[str, Any] = field(default_factory=dict)
    source: str = "python"
    steps: str = "cell"

    @property
    def cells(self) -> int:
        """Cells of each lattice (the sequences' length)."""
        return int(self.scene["lattice"]["cells"])

    @property
    def length(self) -> float:
        """Rod length L = cells x spacing (length units)."""
        return float(self.cells * self.scene["lattice"]["spacing"])

    def split(self) -> tuple[list[int], list[int]]:
        """(train, test) indices (:func:`split_holdout`)."""
        return split_holdout(len(self.sequences), self.holdout, self.seed)

    def task_spec(self) -> dict[str, Any]:
        """What every task needs, as plain data (picklable, JSON-ready): the base scene and
        the types."""
        return {"scene": json.loads(json.dumps(dict(self.scene))), "types": dict(self.types),
                "name": self.name, "steps": self.steps}

    def to_dict(self) -> dict[str, Any]:
        """The library as run (``library.json["library"]``), sequences included."""
        train, test = self.split()
        return {"name": self.name, "source": self.source, "cells": self.cells,
                "count": len(self.sequences), "types": dict(self.types), "steps": self.steps,
                "holdout": self.holdout, "seed": self.seed, "origin": dict(self.origin),
                "train": len(train), "test": len(test), "scene": dict(self.scene)}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, name: str | None = None,
                  source: str = "python", base: str | os.PathLike[str] | None = None
                  ) -> Library:
        """Parse a library from the dict of its TOML file.

        Parameters
        ----------
        data : mapping
            The parsed TOML (keys ``name``, ``[scene]``, ``[sequences]``).
        name : str, optional
            Name when ``data`` has none (the file's stem).
        source : str
            Named in error messages.
        base : path-like, optional
            Folder that ``[sequences] file`` is relative to (default: the working folder).

        Raises
        ------
        LibraryError
            Unknown keys (listing the valid ones), wrong types or ranges, sequences of the
            wrong length or with letters that ``types`` lacks (naming the sequence).
        """
        try:
            return _parse_library(data, name=name, source=source,
                                  base=Path(base) if base is not None else Path.cwd())
        except SceneError as exc:
            raise LibraryError(f"library {source}: {exc}") from None


def load_library(path: str | os.PathLike[str]) -> Library:
    """Read a library TOML file (:meth:`Library.from_dict`; ``file`` relative to it).

    Raises
    ------
    LibraryError
        A missing or unreadable file, invalid TOML, or a schema error (naming the key).
    """
    p = Path(path)
    if not p.is_file():
        raise LibraryError(f"library file {os.fspath(path)!r} does not exist")
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError, OSError) as exc:
        raise LibraryError(f"library {os.fspath(path)}: not valid TOML: {exc}") from None
    return Library.from_dict(data, name=p.stem, source=os.fspath(path), base=p.parent)


def _check_keys(table: Mapping[str, Any], valid: Sequence[str], where: str) -> None:
    unknown = [k for k in table if k not in valid]
    if unknown:
        raise LibraryError(f"unknown key{'s' if len(unknown) > 1 else ''} "
                           f"{', '.join(map(repr, unknown))} in {where}; valid keys: "
                           f"{', '.join(valid)}")


def _int(value: Any, key: str, least: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < least:
        raise LibraryError(f"{key} must be an integer >= {least}, got {value!r}")
    return int(value)


def _types(raw: Any, steps: str = "cell") -> dict[str, float]:
    width = 1 if steps == "cell" else 2
    if not isinstance(raw, Mapping) or not raw:
        example = ("{A = 0.7, C = 0.9, G = 1.1, T = 1.3}" if width == 1 else
                   "{AA = 0.8, AC = 1.1, ...}, one per letter pair")
        raise LibraryError(f"[sequences] types must be a table of type = factor > 0 (e.g. "
                           f"{example}), got {raw!r}")
    out = {}
    for letter, v in raw.items():
        if len(letter) != width or any(c.isspace() for c in letter):
            what = "single letters" if width == 1 else "letter pairs (steps = \"dinucleotide\")"
            raise LibraryError(f"[sequences] types keys must be {what}, got {letter!r}")
        if isinstance(v, bool) or not isinstance(v, int | float) or not (
                math.isfinite(v) and v > 0):
            raise LibraryError(f"[sequences] types.{letter} must be a finite number > 0, got "
                               f"{v!r}")
        out[letter] = float(v)
    return out


def _resolve_sequences(seq: Mapping[str, Any], cells: int, types: Mapping[str, float],
                       base: Path, steps: str = "cell") -> tuple[list[str], dict[str, Any], int]:
    n_letters = cells + (steps == "dinucleotide")
    per = "one letter per cell" if steps == "cell" else "one letter per cell boundary"
    given = [k for k in ("count", "list", "file") if k in seq]
    if len(given) != 1:
        raise LibraryError("[sequences] needs exactly one of count (generated, with alphabet "
                           "and seed), list (the sequences) or file (one per line, or FASTA); "
                           f"got {', '.join(given) or 'none'}")
    seed = _int(seq.get("seed", 0), "[sequences] seed", 0)
    kind = given[0]
    if kind != "count":
        stray = [k for k in ("alphabet", "length") if k in seq]
        if stray:
            raise LibraryError(f"[sequences] {', '.join(stray)} belong(s) to count (a "
                               f"generated library); with {kind}, drop it")
    if kind == "count":
        count = _int(seq["count"], "[sequences] count", 1)
        length = _int(seq.get("length", n_letters), "[sequences] length", 1)
        if length != n_letters:
            raise LibraryError(f"[sequences] length must be {n_letters} ({per}: [scene.lattice] "
                               f"cells = {cells}), got {length}")
        alphabet = seq.get("alphabet")
        if alphabet is None:
            alphabet = "".join(dict.fromkeys("".join(types)))
        if not isinstance(alphabet, str) or not alphabet or len(set(alphabet)) != len(
                alphabet):
            raise LibraryError(f"[sequences] alphabet must be a string of distinct letters "
                               f"(e.g. \"ACGT\"), got {alphabet!r}")
        wanted = (set(alphabet) if steps == "cell" else
                  {a + b for a in alphabet for b in alphabet})
        missing = sorted(wanted - set(types))
        if missing:
            raise LibraryError(f"[sequences] alphabet {alphabet!r} makes type(s) "
                               f"{', '.join(map(repr, missing))} with no factor in [sequences] "
                               f"types (which has {', '.join(map(repr, types))})")
        return (generate_sequences(count, n_letters, alphabet, seed),
                {"count": count, "alphabet": alphabet, "seed": seed}, seed)
    if kind == "list":
        raw = seq["list"]
        if isinstance(raw, str) or not isinstance(raw, Sequence) or not raw or not all(
                isinstance(x, str) for x in raw):
            raise LibraryError(f"[sequences] list must be a non-empty list of strings, got "
                               f"{raw!r}")
        out, where = [x.strip() for x in raw], "[sequences] list"
        origin: dict[str, Any] = {"list": len(out)}
    else:
        if not isinstance(seq["file"], str):
            raise LibraryError(f"[sequences] file must be a path (a string), got "
                               f"{seq['file']!r}")
        path = base / seq["file"]
        if not path.is_file():
            raise LibraryError(f"[sequences] file {seq['file']!r}: no such file (looked for "
                               f"{path})")
        out, where = _read_sequence_file(path), f"[sequences] file {seq['file']!r}"
        if not out:
            raise LibraryError(f"{where} holds no sequence")
        origin = {"file": os.fspath(path)}
    for i, s in enumerate(out):
        if len(s) != n_letters:
            raise LibraryError(f"{where}: sequence {i + 1} has {len(s)} letters; each needs "
                               f"{n_letters} ({per}: [scene.lattice] cells = {cells})")
        bad = sorted(set(cell_types(s, steps)) - set(types))
        if bad:
            kind = "letter" if steps == "cell" else "step"
            raise LibraryError(f"{where}: sequence {i + 1} has {kind}(s) "
                               f"{', '.join(map(repr, bad))} with no factor in [sequences] "
                               f"types (which has {', '.join(map(repr, types))})")
    return out, origin, seed


def _parse_library(data: Mapping[str, Any], *, name: str | None, source: str,
                   base: Path) -> Library:
    if not isinstance(data, Mapping):
        raise LibraryError(f"a library must be a table, got {type(data).__name__}")
    _check_keys(data, _TOP, "the library's top level")
    lib_name = data.get("name", name)
    if not isinstance(lib_name, str):
        raise LibraryError(f"name must be a string (it names the output folder), got "
                           f"{lib_name!r}")
    scene_raw = data.get("scene")
    if not isinstance(scene_raw, Mapping):
        raise LibraryError("[scene] is missing or not a table: give the base scene (its "
                           "[scene.lattice], [[scene.calibration]], [[scene.validation]])")
    lat = scene_raw.get("lattice", {})
    if not isinstance(lat, Mapping):
        raise LibraryError(f"[scene.lattice] must be a table, got {lat!r}")
    est = scene_raw.get("estimators", {})
    unused = sorted(set(est) - {"clamp_cells", "tip_cells"}) if isinstance(est, Mapping) else []
    if unused:
        raise LibraryError(f"[scene.estimators] {', '.join(unused)}: a library fits every "
                           "sequence with the typed output-error fit and pools it jointly, so "
                           "it runs no estimator list; [scene.estimators] takes only "
                           "clamp_cells and tip_cells (the sample-based pooling's trim)")
    given = [k for k in ("profile", "sequence", "types", "resolved_profile") if k in lat]
    if given:
        raise LibraryError(f"[scene.lattice] {', '.join(given)}: a library's lattices take "
                           "their sequence from [sequences] and the factors from [sequences] "
                           "types; drop it from [scene.lattice]")
    seq = data.get("sequences")
    if not isinstance(seq, Mapping):
        raise LibraryError("[sequences] is missing or not a table: give count (with alphabet "
                           "and seed), list or file, and types")
    _check_keys(seq, _SEQUENCES, "[sequences]")
    if "types" not in seq:
        raise LibraryError("[sequences] types is missing: the stiffness factor of each letter "
                           "(e.g. {A = 0.7, C = 0.9, G = 1.1, T = 1.3})")
    steps = seq.get("steps", "cell")
    if steps not in STEPS:
        raise LibraryError(f"[sequences] steps must be one of {', '.join(map(repr, STEPS))} "
                           f"(a type per cell, or per letter pair of a cell's faces), got "
                           f"{steps!r}")
    types = _types(seq["types"], steps)
    holdout = seq.get("holdout", 0.2)
    if isinstance(holdout, bool) or not isinstance(holdout, int | float) or not (
            0.0 <= holdout < 1.0):
        raise LibraryError(f"[sequences] holdout must be a fraction in [0, 1), got {holdout!r}")
    cells = lat.get("cells", 30)
    if isinstance(cells, bool) or not isinstance(cells, int):
        raise LibraryError(f"[scene.lattice] cells must be an integer >= 5, got {cells!r}")
    sequences, origin, seed = _resolve_sequences(seq, cells, types, base, steps)
    # the base scene, checked with the first sequence (and read back without it)
    table = dict(scene_raw)
    table.setdefault("name", lib_name)
    table["lattice"] = {**lat, **_lattice_types(sequences[0], types, steps)}
    try:
        scene = Scene.from_dict(table, source=f"{source} [scene]")
    except SceneError as exc:
        raise LibraryError(str(exc).replace("[lattice]", "[scene.lattice]")) from None
    _check_planar_dead(scene)
    sd = scene.to_dict()
    for k in ("sequence", "types", "resolved_profile", "profile"):
        sd["lattice"].pop(k, None)
    return Library(name=lib_name, scene=sd, sequences=tuple(sequences), types=types,
                   holdout=float(holdout), seed=seed, origin=origin, source=source,
                   steps=steps)


def _lattice_types(sequence: str, types: Mapping[str, float], steps: str) -> dict[str, Any]:
    """A sequence's ``[lattice]`` keys: ``sequence`` + ``types`` (one letter per cell), or
    with dinucleotide steps the ``profile`` of its steps' factors."""
    if steps == "cell":
        return {"sequence": sequence, "types": dict(types)}
    return {"profile": [float(types[t]) for t in cell_types(sequence, steps)]}


def _check_planar_dead(scene: Scene) -> None:
    """The per-sequence fit is planar output error: dead loads in the x-y plane."""
    for kind, loads in (("calibration", scene.calibration), ("validation", scene.validation)):
        for i, ld in enumerate(loads):
            f, m = ld.force, ld.moment
            if ld.follower or f[2] != 0.0 or m[0] != 0.0 or m[1] != 0.0:
                raise LibraryError(
                    f"[[scene.{kind}]] load {i + 1}: a library fits each sequence through the "
                    "planar rod solver, so its loads must be dead (follower = false) and in the "
                    "x-y plane: force = [fx, fy, 0], moment = [0, 0, mz]")


# ----------------------------------------------------------------------------- one task
def task_key(spec: Mapping[str, Any], sequence: str) -> str:
    """What a finished sequence's result depends on (a rerun with another scene redoes it).

    Parameters
    ----------
    spec : mapping
        :meth:`Library.task_spec`.
    sequence : str

    Returns
    -------
    str
        16 hex digits of the SHA-256 of the scene, the types, the steps and the sequence.
    """
    text = json.dumps({"scene": spec["scene"], "types": spec["types"], "sequence": sequence,
                       "steps": spec.get("steps", "cell"), "version": 3}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _scene_of(spec: Mapping[str, Any], index: int, sequence: str) -> Scene:
    table = json.loads(json.dumps(spec["scene"]))
    table["name"] = f"{spec.get('name', 'library')}-{index}"
    table["lattice"].update(_lattice_types(sequence, spec["types"], spec.get("steps", "cell")))
    est = table.get("estimators", {})
    # the library's own fit is the typed output-error one; the scene's list is not run
    table["estimators"] = {"use": ["polynomial"], "output_error": "none",
                           "output_error_field": "none",
                           "clamp_cells": est.get("clamp_cells", 0),
                           "tip_cells": est.get("tip_cells", 0)}
    return Scene.from_dict(table, source=f"library sequence {index}", check_estimators=False)


def run_sequence(spec: Mapping[str, Any], index: int, sequence: str) -> dict[str, Any]:
    """One sequence of a library: its lattice solved, measured, fitted (a Dask task).

    Never raises for a sequence that fails: the record says ``"status": "failed"`` with the
    reason (a library lists its failures, never drops them).

    Parameters
    ----------
    spec : mapping
        :meth:`Library.task_spec` (plain data: the base scene and the types).
    index : int
        The sequence's index in the library (seeds its measurement noise).
    sequence : str
        One letter per cell, clamp first.

    Returns
    -------
    dict
        JSON-ready: ``index``, ``sequence``, ``cell_types`` (the type of each cell,
        :func:`cell_types`), ``key``, ``status`` (``"ok"``/``"failed"``),
        ``reason``, ``seconds``, ``steps`` (seconds of ``lattice``, ``fit``), ``calibration``
        (per load: force, moment, iterations, tip_displacement), ``fit`` (the sequence's own
        typed output-error fit: ``types`` {letter: {stiffness, log_sd, n_cells, identified}},
        ``centerline_rms``, ``iterations``; None with ``fit_error`` the reason where it
        failed: the sequence stays ``"ok"``, its shapes are pooled by :func:`pool_joint`),
        ``samples`` (the inverse's law samples per calibration load: s, kappa, moment,
        weight), ``shapes`` (the measured calibration centerlines: s, points, force, moment)
        and ``validation`` (per validation load: force, moment, s, points of the lattice's
        centerline).
    """
    from .pipeline import StudyConvergenceError

    t0 = time.perf_counter()
    rec: dict[str, Any] = {"index": int(index), "sequence": sequence,
                           "cell_types": list(cell_types(sequence, spec.get("steps", "cell"))),
                           "key": task_key(spec, sequence), "status": "failed",
                           "reason": None}
    steps: dict[str, float] = {}
    caught: list[warnings.WarningMessage] = []
    try:
        with warnings.catch_warnings(record=True) as caught:
            # a task's warnings (e.g. an overflow in a rejected Levenberg-Marquardt trial)
            # go into its record, the same under pytest's filterwarnings = error as in use
            warnings.simplefilter("always")
            _run_steps(spec, index, sequence, rec, steps)
    except (StudyConvergenceError, SceneError, ValueError, RuntimeError, ArithmeticError,
            np.linalg.LinAlgError) as exc:
        rec["reason"] = f"{type(exc).__name__}: {exc}"
        log.warning("sequence %d (%s) failed: %s", index, sequence, rec["reason"])
    rec["warnings"] = sorted({f"{w.category.__name__}: {w.message}" for w in caught})
    rec["steps"] = steps
    rec["seconds"] = time.perf_counter() - t0
    from rodlaw.core import json_ready

    return json_ready(rec)  # type: ignore[no-any-return]


def _run_steps(spec: Mapping[str, Any], index: int, sequence: str, rec: dict[str, Any],
               steps: dict[str, float]) -> None:
    """:func:`run_sequence`'s work; fills ``rec`` and ``steps`` (raises on failure)."""
    scene = _scene_of(spec, index, sequence)
    t = time.perf_counter()
    lattice = scene.lattice.build()
    rng = np.random.default_rng([scene.measurement.seed, int(index)])
    cal, measured, samples, shapes = [], [], [], []
    idx = scene.station_index()
    for i, ld in enumerate(scene.calibration):
        eq = _solve(lattice, ld, f"calibration load {i + 1}")
        m = _measure(eq, ld, idx, scene.measurement.noise, rng)
        measured.append(m)
        cal.append({"force": list(ld.force), "moment": list(ld.moment),
                    "iterations": int(eq.iterations),
                    "tip_displacement": [float(v) for v in eq.tip_displacement]})
        samples.append(_samples(m, scene.measurement.noise, i))
        shapes.append({"s": m.s, "points": m.points, "force": list(ld.force),
                       "moment": list(ld.moment)})
    val = []
    for i, ld in enumerate(scene.validation):
        veq = _solve(lattice, ld, f"validation load {i + 1}", arc_length=True)
        vs, vc = veq.centerline()
        val.append({"force": list(ld.force), "moment": list(ld.moment),
                    "converged": bool(veq.converged), "s": np.asarray(vs, float),
                    "points": np.asarray(vc, float)})
    steps["lattice"] = time.perf_counter() - t
    t = time.perf_counter()
    try:  # the sequence's own fit: a diagnostic and the pooling's start; its shapes pool anyway
        rec["fit"] = _typed_fit(scene, measured, rec["cell_types"])
    except (RuntimeError, ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
        rec["fit"] = None
        rec["fit_error"] = f"{type(exc).__name__}: {exc}"
        log.warning("sequence %d (%s): its own typed fit failed (its shapes are still "
                    "pooled): %s", index, sequence, rec["fit_error"])
    steps["fit"] = time.perf_counter() - t
    rec.update(status="ok", calibration=cal, samples=samples, shapes=shapes,
               validation=val)


@dataclass(frozen=True)
class _Shape:
    """A measured calibration centerline and its dead tip wrench (global components)."""

    s: np.ndarray
    points: np.ndarray
    force: np.ndarray
    moment: np.ndarray


def _solve(lattice: Any, load: Any, what: str, arc_length: bool = False) -> Any:
    """The lattice under ``load`` (Newton; then the arc-length method if asked)."""
    from rodlaw.lattice import solve_static

    from .pipeline import StudyConvergenceError

    eq = solve_static(lattice, load.tip_load(), raise_on_failure=False)
    if not eq.converged and arc_length:
        eq = solve_static(lattice, load.tip_load(), method="arc-length",
                          raise_on_failure=False)
    if not eq.converged:
        raise StudyConvergenceError(
            f"the lattice under {what} did not converge (residual {eq.residual:.3g}, reason: "
            f"{eq.info.get('reason', 'unknown')}); use a smaller load")
    return eq


def _measure(eq: Any, load: Any, idx: np.ndarray, noise: float, rng: np.random.Generator
             ) -> _Shape:
    """The measured stations of the centerline (Gaussian ``noise`` per coordinate; the clamp
    station exact), as the study measures them."""
    s, c = eq.centerline()
    s = np.asarray(s, dtype=float)[idx]
    points = np.array(c, dtype=float)[idx]
    if noise > 0:
        points[1:] += rng.normal(0.0, noise, size=points[1:].shape)
    return _Shape(s, points, np.asarray(load.force, float), np.asarray(load.moment, float))


def _samples(m: _Shape, noise: float, i: int) -> dict[str, Any]:
    """The inverse's law samples of a measured shape (the study's Tikhonov inverse)."""
    from rodlaw.rod import invert_shape

    from .pipeline import INVERSE_METHOD

    try:
        inv = invert_shape(m.points, force=m.force, moment=m.moment, s=m.s,
                           method=INVERSE_METHOD, noise=noise if noise > 0 else None)
    except ValueError as exc:
        raise ValueError(f"calibration load {i + 1}: the inverse cannot invert the measured "
                         f"shape: {exc}") from exc
    p = inv.planar
    return {"s": p.s, "kappa": p.kappa, "moment": p.moment, "weight": p.weight}


def _typed_fit(scene: Scene, measured: Sequence[Any], sequence: Sequence[str]
               ) -> dict[str, Any]:
    """One EI per type through the forward solver (exact sensitivities), this sequence
    (``sequence``: the type of each cell, :func:`cell_types`)."""
    from rodlaw.estimators import fit_output_error_field

    fit = fit_output_error_field([(m.s, m.points) for m in measured],
                                 [(m.force, m.moment) for m in measured],
                                 n_cells=scene.lattice.cells, length=scene.lattice.length,
                                 cell_types=tuple(sequence), model="typed")
    bad = set(int(i) for i in fit.unidentified)
    types = {}
    for letter in dict.fromkeys(sequence):
        cells = [i for i, c in enumerate(sequence) if c == letter]
        types[letter] = {"stiffness": float(fit.stiffness[cells[0]]),
                         "log_sd": float(fit.log_sd[cells[0]]), "n_cells": len(cells),
                         "identified": not all(i in bad for i in cells)}
    return {"method": "output-error typed (fit_output_error_field, model='typed')",
            "types": types, "centerline_rms": [float(v) for v in fit.centerline_rms],
            "iterations": int(fit.iterations)}


# ----------------------------------------------------------------------------- pooling
@dataclass(frozen=True)
class PooledTypes:
    """The per-letter law of a library, pooled over its training sequences.

    Attributes
    ----------
    types : dict of str to dict
        Per letter: ``stiffness_at_zero`` (EI, force x length^2), ``band`` [lo, hi] (the
        ``level`` jackknife interval over sequences, Student t, log scale), ``n_cells`` (cells
        of that letter pooled), ``n_sequences`` (sequences holding it).
    method : str
        How it was pooled.
    n_sequences : int
        Sequences pooled.
    level : float
    model : str
        The joint model (:data:`rodlaw.study.joint_model.JOINT_MODELS`; ``"types"`` for the
        other poolings).
    terms : dict
        The joint model's other factors, each ``{"factor", "band", "n_sequences"}``:
        ``clamp`` (the clamp cell's EI over its type's) and ``context`` (per interface
        ``"A-C"``, the factor shared by its two cells, half each). Empty: none.
    selection : dict
        ``models`` (each joint model's left-out misfit, :func:`rodlaw.study.joint_model.
        choose_model`) and ``skipped`` (models the sequences do not determine, why).
    """

    types: dict[str, dict[str, Any]]
    method: str
    n_sequences: int
    level: float = LEVEL
    model: str = "types"
    terms: dict[str, Any] = field(default_factory=dict)
    selection: dict[str, Any] = field(default_factory=dict)

    def stiffness(self, sequence: Sequence[str]) -> np.ndarray:
        """EI per cell of ``sequence``, the type of each cell (:func:`cell_types`; a string:
        one letter per cell), in force x length^2.

        Raises
        ------
        ValueError
            A letter the pooled table has no stiffness for (naming it).
        """
        missing = sorted({c for c in sequence
                          if self.types.get(c, {}).get("stiffness_at_zero") is None})
        if missing:
            raise ValueError(f"the pooled law has no stiffness for letter(s) "
                             f"{', '.join(map(repr, missing))} (not in any training sequence, "
                             f"or never identified)")
        from .joint_model import apply_terms

        return apply_terms(list(sequence), [self.types[c]["stiffness_at_zero"]
                                            for c in sequence], self.terms)

    def to_dict(self) -> dict[str, Any]:
        """``library.json["types"]`` and the method (JSON-ready)."""
        return {"types": self.types, "method": self.method, "n_sequences": self.n_sequences,
                "model": self.model, "terms": self.terms, "selection": self.selection,
                "level": self.level}


def _t_quantile(level: float, dof: int) -> float:
    from scipy.stats import t

    return float(t.ppf(0.5 + level / 2.0, max(dof, 1)))


def _jackknife(estimates: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(mean of the leave-one-out estimates, jackknife standard error), per column; rows are
    the leave-one-out estimates (NaN where undefined)."""
    n = np.sum(np.isfinite(estimates), axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):  # a column of NaN: NaN, no warning
        mean = np.nansum(estimates, axis=0) / n
    var = (n - 1) / np.maximum(n, 1) * np.nansum((estimates - mean) ** 2, axis=0)
    return mean, np.sqrt(var)


def _band(c: float, se: float, z: float) -> list[float]:
    """EI band from the compliance C and its standard error, on a log scale."""
    sd_log = se / c
    return [float(math.exp(-z * sd_log) / c), float(math.exp(z * sd_log) / c)]


def pool_fits(records: Sequence[Mapping[str, Any]], *, level: float = LEVEL,
              weighting: str = "precision") -> PooledTypes:
    """Pool the sequences' own typed fits into one stiffness per letter.

    Per letter, the compliances ``C = 1 / EI`` of the sequences that hold (and identify) it
    are averaged with weights ``w_j`` (``"precision"``: ``1 / (C_j sd_j)^2`` from the fit's
    Gauss-Newton ``log_sd``; ``"cells"``: the letter's cells in the sequence; ``"equal"``).
    The band is a jackknife over sequences (leave one sequence out, refit the means).

    Parameters
    ----------
    records : sequence of dict
        :func:`run_sequence` results with ``status == "ok"`` (others are skipped).
    level : float in (0, 1)
    weighting : {"precision", "cells", "equal"}

    Returns
    -------
    PooledTypes

    Raises
    ------
    ValueError
        No usable record, or a bad ``weighting``/``level``.
    """
    if weighting not in ("precision", "cells", "equal"):
        raise ValueError(f"weighting must be 'precision', 'cells' or 'equal', got "
                         f"{weighting!r}")
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must lie in (0, 1), got {level!r}")
    ok = [r for r in records if r.get("status") == "ok" and r.get("fit")]
    if not ok:
        raise ValueError("no finished sequence to pool (every record failed or is missing)")
    letters = sorted({c for r in ok for c in r["fit"]["types"]})
    n = len(ok)
    C = np.full((n, len(letters)), np.nan)
    W = np.zeros((n, len(letters)))
    cells = np.zeros((n, len(letters)))
    for j, r in enumerate(ok):
        for k, letter in enumerate(letters):
            t = r["fit"]["types"].get(letter)
            if not t or not t["identified"] or not t["stiffness"] or t["stiffness"] <= 0:
                continue
            C[j, k] = 1.0 / t["stiffness"]
            cells[j, k] = t["n_cells"]
            if weighting == "precision":
                sd = float(t.get("log_sd") or 0.0)
                W[j, k] = 1.0 / max(C[j, k] * sd, 1e-300) ** 2 if sd > 0 else 0.0
            elif weighting == "cells":
                W[j, k] = t["n_cells"]
            else:
                W[j, k] = 1.0
    W = np.where(np.isfinite(C), W, 0.0)
    if weighting == "precision":  # a fit with no covariance (exact data): equal weights
        W = np.where((np.isfinite(C)) & (W.sum(axis=0) == 0), 1.0, W)
    Cz = np.where(np.isfinite(C), C, 0.0)
    sw, swc = W.sum(axis=0), (W * Cz).sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        c_all = swc / sw
        loo = (swc[None, :] - W * Cz) / (sw[None, :] - W)
    loo = np.where(np.isfinite(C) & (sw[None, :] - W > 0), loo, np.nan)
    _, se = _jackknife(loo)
    out: dict[str, dict[str, Any]] = {}
    for k, letter in enumerate(letters):
        nk = int(np.isfinite(C[:, k]).sum())
        if nk == 0 or not (c_all[k] > 0):
            out[letter] = {"stiffness_at_zero": None, "band": None, "n_cells": 0,
                           "n_sequences": 0}
            continue
        z = _t_quantile(level, nk - 1)
        band = _band(float(c_all[k]), float(se[k]), z) if nk > 1 else [None, None]
        out[letter] = {"stiffness_at_zero": float(1.0 / c_all[k]), "band": band,
                       "n_cells": int(cells[:, k].sum()), "n_sequences": nk}
    return PooledTypes(types=out, n_sequences=n, level=level,
                       method=f"output-error typed fit per sequence; compliances averaged "
                              f"over sequences ({weighting} weights); jackknife over "
                              f"sequences, Student t, log scale")


def pool_joint(records: Sequence[Mapping[str, Any]], *, length: float,
               start: PooledTypes | None = None, max_iter: int = 8, xtol: float = 1e-6,
               level: float = LEVEL, model: str = "auto") -> PooledTypes:
    """One EI per type fitted to every training sequence's calibration centerlines at once.

    Gauss-Newton on the parameters ``theta`` of each cell's log EI
    (:func:`rodlaw.study.joint_model.design`: one per type, and with ``"clamp"`` the clamp
    cell's factor, with ``"context"`` also one per interface of different types): the
    residuals of all sequences and loads, ``(r_rod(s_i) - points_i) / L``, stacked; each
    sequence's exact Jacobian with respect to its cells' log EI
    (:func:`rodlaw.rod.planar_sensitivity`) mapped by its own design. The band is a
    jackknife over sequences from the normal equations at the optimum (leave one sequence
    out: one Gauss-Newton step from the optimum).

    Parameters
    ----------
    records : sequence of dict
        :func:`run_sequence` results (``status == "ok"``; others skipped) with ``shapes``.
    length : float
        Rod length L (length units).
    start : PooledTypes, optional
        Starting law (default :func:`pool_fits` of the same records).
    max_iter : int
        Most Gauss-Newton iterations.
    xtol : float
        Converged when the largest step in log EI is below it.
    level : float
    model : {"auto", "types", "clamp", "context"}
        ``"auto"``: each of :data:`rodlaw.study.joint_model.JOINT_MODELS` fitted, the one
        kept with the fewest parameters whose leave-one-sequence-out calibration misfit is
        within one paired standard error of the smallest
        (:func:`rodlaw.study.joint_model.choose_model`).

    Returns
    -------
    PooledTypes
        With ``model``, ``terms`` (the clamp's and the interfaces' factors with bands) and
        ``selection`` (each model's left-out misfit).

    Raises
    ------
    ValueError
        No usable record, an unknown model, or a model the sequences do not determine.
    """
    from .joint_model import JOINT_MODELS, choose_model

    if model != "auto" and model not in JOINT_MODELS:
        raise ValueError(f"model must be 'auto' or one of {', '.join(map(repr, JOINT_MODELS))}"
                         f", got {model!r}")
    ok = [r for r in records if r.get("status") == "ok" and r.get("shapes")]
    if not ok:
        raise ValueError("no finished sequence with shapes to pool")
    first = start or pool_fits(ok, level=level)
    letters = sorted(k for k, v in first.types.items() if v.get("stiffness_at_zero"))
    theta = np.log([first.types[k]["stiffness_at_zero"] for k in letters])
    cts = [r.get("cell_types") or list(r["sequence"]) for r in ok]
    states: list[list[Any]] = [[None] * len(r["shapes"]) for r in ok]
    fits, skipped = {}, {}
    for name in (JOINT_MODELS if model == "auto" else (model,)):
        try:
            fits[name] = _fit_joint(ok, cts, letters, name, theta, length, states,
                                    max_iter, xtol)
        except np.linalg.LinAlgError as exc:
            if model != "auto" or name == "types":
                raise ValueError(f"the {name!r} joint model is not determined by these "
                                 f"{len(ok)} sequences ({exc}): pool more sequences") from None
            skipped[name] = f"not determined by these {len(ok)} sequences: {exc}"
            continue
        theta = fits[name]["theta"]
    chosen, table = (choose_model({k: f["scores"] for k, f in fits.items()},
                                  {k: f["theta"].size for k, f in fits.items()})
                     if model == "auto" else (model, {}))
    return _joint_result(fits[chosen], chosen, first, letters, level, table, skipped)


def _fit_joint(ok: Sequence[Mapping[str, Any]], cts: Sequence[Sequence[str]],
               letters: Sequence[str], name: str, start: np.ndarray, length: float,
               states: list[list[Any]], max_iter: int, xtol: float) -> dict[str, Any]:
    """Gauss-Newton of one joint model from ``start`` (its leading parameters; the others
    from 0); raises LinAlgError where the sequences do not determine the model."""
    from .joint_model import design, leave_one_out_scores

    maps, columns = design(cts, letters, name)
    theta = np.zeros(len(columns))
    theta[:start.size] = start[:len(columns)]
    G, b, phi, R, Js = _joint_normal(ok, maps, theta, length, states)
    cond = np.linalg.cond(G.sum(axis=0))
    if cond > 1e12:
        raise np.linalg.LinAlgError(f"{len(columns)} parameters, condition number of the "
                                    f"normal equations {cond:.2g}")
    iterations = 0
    for iterations in range(1, max_iter + 1):  # noqa: B007 (reported below)
        step = np.linalg.solve(G.sum(axis=0), b.sum(axis=0))
        for _ in range(_BACKTRACK):  # halve a step that does not descend
            new = _joint_normal(ok, maps, theta + step, length, states)
            if new[2] <= phi:
                break
            step = step / 2.0
        else:  # no descent along the Gauss-Newton direction: keep the best
            break
        theta = theta + step
        G, b, phi, R, Js = new
        if np.max(np.abs(step)) < xtol:
            break
    return {"theta": theta, "G": G, "b": b, "phi": phi, "iterations": iterations,
            "maps": maps, "columns": columns, "n_residuals": sum(r.size for r in R),
            "scores": leave_one_out_scores(G, b, R, Js)}


def _joint_result(fit: Mapping[str, Any], name: str, first: PooledTypes,
                  letters: Sequence[str], level: float, table: Mapping[str, Any],
                  skipped: Mapping[str, str]) -> PooledTypes:
    """The chosen joint fit as a :class:`PooledTypes`."""
    ok_n = len(fit["maps"])
    out, terms = _joint_table(fit["theta"], fit["G"], fit["b"], fit["maps"], fit["columns"],
                              len(letters), level)
    for letter, row in first.types.items():
        out.setdefault(letter, dict(row))
    what = {"types": "one EI per type", "clamp": "one EI per type and the clamp cell's factor",
            "context": "one EI per type, the clamp cell's factor and one factor per interface "
                       "of different types"}[name]
    chosen = (f"; model {name!r} by leave-one-sequence-out calibration misfit + paired 1-SE "
              f"rule, fewest parameters" if table else f"; model {name!r}, as given")
    return PooledTypes(
        types=out, n_sequences=ok_n, level=level, model=name, terms=terms,
        selection={"models": dict(table), "skipped": dict(skipped)},
        method=f"joint output-error fit: {what} through the forward solver over every "
               f"training sequence's calibration centerlines (Gauss-Newton, "
               f"{fit['iterations']} iteration(s), RMS misfit "
               f"{math.sqrt(fit['phi'] / max(fit['n_residuals'], 1)):.3g} L per "
               f"coordinate){chosen}; jackknife over "
               "sequences, Student t, log scale")


def _typed_normal(samples_by_sequence: Sequence[Sequence[Mapping[str, Any]]],
                  sequences: Sequence[str], letters: Sequence[str], length: float,
                  window: tuple[int, int]
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per sequence, the weighted normal equations of the letters' compliances (its cells'
    moment design mapped to the letters), the cells per letter, and which letters each
    sequence has."""
    from rodlaw.estimators.cells import moment_design

    n, p = len(sequences), len(letters)
    G = np.zeros((n, p, p))
    b = np.zeros((n, p))
    cells = np.zeros(p)
    present = np.zeros((n, p), dtype=bool)
    for j, (loads, seq) in enumerate(zip(samples_by_sequence, sequences, strict=True)):
        m = len(seq)
        edges = np.linspace(0.0, float(length), m + 1)
        T = np.zeros((m, p))
        T[np.arange(m), [letters.index(c) for c in seq]] = 1.0
        cells += T.sum(axis=0)
        present[j] = T.sum(axis=0) > 0
        for smp in loads:
            s, k = np.asarray(smp["s"], float), np.asarray(smp["kappa"], float)
            q, w = np.asarray(smp["moment"], float), np.asarray(smp["weight"], float)
            h = float(length) / m
            keep = (s >= (window[0] - 1e-9) * h) & (s <= (m - window[1] + 1e-9) * h)
            A = (moment_design(s, q, None, edges) @ T)[keep]
            G[j] += A.T @ (A * w[keep][:, None])
            b[j] += A.T @ (w[keep] * k[keep])
    return G, b, cells, present


def _joint_normal(ok: Sequence[Mapping[str, Any]], maps: Sequence[np.ndarray],
                  theta: np.ndarray, length: float, states: list[list[Any]]
                  ) -> tuple[np.ndarray, np.ndarray, float, list[np.ndarray], list[np.ndarray]]:
    """Per sequence, the Gauss-Newton normal equations ``G_j``, ``b_j`` of the parameters
    ``theta`` (each cell's log EI is ``maps[j] @ theta``; the exact Jacobians mapped through
    it), the total squared misfit, and each sequence's residual vector and Jacobian;
    ``states`` warm-starts each solve (updated)."""
    from rodlaw.rod import LinearLaw, PiecewiseLaw, Rod, planar_sensitivity

    n, p = len(ok), theta.size
    G = np.zeros((n, p, p))
    b = np.zeros((n, p))
    phi = 0.0
    R: list[np.ndarray] = []
    Js: list[np.ndarray] = []
    for j, (r, T) in enumerate(zip(ok, maps, strict=True)):
        ei = np.exp(T @ theta)
        law = PiecewiseLaw.linear(np.linspace(0.0, length, T.shape[0] + 1), ei)
        rod = Rod(length=length, bending=(law, law), torsion=LinearLaw(float(ei.mean())))
        res_j, jac_j = [], []
        for k, sh in enumerate(r["shapes"]):
            sol, jac = planar_sensitivity(rod, sh["force"], sh["moment"],
                                          np.asarray(sh["s"], float), initial=states[j][k])
            states[j][k] = sol
            res_j.append(((sol.positions - np.asarray(sh["points"], float)) / length).ravel())
            jac_j.append((jac.reshape(-1, T.shape[0]) / length) @ T)
        res, J = np.concatenate(res_j), np.vstack(jac_j)
        G[j] = J.T @ J
        b[j] = -J.T @ res
        phi += float(res @ res)
        R.append(res)
        Js.append(J)
    return G, b, phi, R, Js


def _joint_table(theta: np.ndarray, G: np.ndarray, b: np.ndarray,
                 maps: Sequence[np.ndarray], columns: Sequence[str], n_types: int,
                 level: float) -> tuple[dict[str, dict[str, Any]], dict[str, Any]]:
    """The pooled types' table and the other parameters' factors (``terms``) at the optimum
    ``theta``, each with the jackknife band over sequences (each left out by one
    Gauss-Newton step from the optimum)."""
    n = len(maps)
    Gs, bs = G.sum(axis=0), b.sum(axis=0)
    loo = np.full((n, len(columns)), np.nan)
    present = np.array([np.any(T != 0, axis=0) for T in maps])
    for j in range(n):
        try:
            loo[j] = theta + np.linalg.solve(Gs - G[j], bs - b[j])
        except np.linalg.LinAlgError:
            continue
    loo[~present] = np.nan
    _, se = _jackknife(loo)
    rows: dict[str, dict[str, Any]] = {}
    for k, name in enumerate(columns):
        nk = int(present[:, k].sum())
        z = _t_quantile(level, nk - 1)
        v = float(np.exp(theta[k]))
        rows[name] = {"band": [v * math.exp(-z * se[k]), v * math.exp(z * se[k])]
                      if nk > 1 else [None, None], "n_sequences": nk, "value": v,
                      "n_cells": int(sum(np.count_nonzero(T[:, k]) for T in maps))}
    out = {}
    for name in columns[:n_types]:
        r = rows[name]
        out[name] = {"stiffness_at_zero": r["value"], "band": r["band"],
                     "n_cells": r["n_cells"], "n_sequences": r["n_sequences"]}
    extra = {c: {"factor": rows[c]["value"], "band": rows[c]["band"],
                 "n_sequences": rows[c]["n_sequences"]} for c in columns[n_types:]}
    terms: dict[str, Any] = {}
    if "clamp" in extra:
        terms["clamp"] = extra.pop("clamp")
    if extra:
        terms["context"] = extra
    return out, terms


def pool_types(samples_by_sequence: Sequence[Sequence[Mapping[str, Any]]],
               sequences: Sequence[str], *, length: float, level: float = LEVEL,
               clamp_cells: int = 0, tip_cells: int = 0) -> PooledTypes:
    """One typed compliance fit over the law samples of many sequences (sample-based).

    The design stacks every sequence's samples with its own cell labels:
    ``kappa_i = sum_c A_ic C_type(c)``, ``A`` the typed estimator's
    :func:`rodlaw.estimators.cells.moment_design` of that sequence and load, weighted least
    squares over all. The band is a jackknife over sequences.

    Parameters
    ----------
    samples_by_sequence : sequence of sequence of mapping
        Per sequence, per load: ``s``, ``kappa``, ``moment``, ``weight`` (arrays of equal
        length; :func:`run_sequence`'s ``samples``).
    sequences : sequence of str
        One letter per cell, one per entry of ``samples_by_sequence``.
    length : float
        Rod length L (length units); the cells are equal.
    level : float
    clamp_cells : int >= 0
        Samples at ``s < clamp_cells * L / cells`` are left out (the clamp's boundary layer).
    tip_cells : int >= 0
        Samples at ``s > L - tip_cells * L / cells`` are left out (the tip's).

    Returns
    -------
    PooledTypes

    Raises
    ------
    ValueError
        Mismatched inputs, or no letter identified.
    """
    if len(samples_by_sequence) != len(sequences) or not sequences:
        raise ValueError(f"samples_by_sequence has {len(samples_by_sequence)} entries for "
                         f"{len(sequences)} sequences: give one (non-empty) list per sequence")
    letters = sorted({c for s in sequences for c in s})
    n = len(sequences)
    G, b, cells, present = _typed_normal(samples_by_sequence, sequences, letters, length,
                                         (clamp_cells, tip_cells))
    Gs, bs = G.sum(axis=0), b.sum(axis=0)
    ident = np.diag(Gs) > 1e-12 * max(float(np.max(np.diag(Gs))), 1e-300)
    idx = np.flatnonzero(ident)
    if idx.size == 0:
        raise ValueError("no letter is identified by the samples (every moment ~0)")
    sub = np.ix_(idx, idx)
    c_all = np.linalg.solve(Gs[sub], bs[idx])
    loo = np.full((n, idx.size), np.nan)
    for j in range(n):
        try:
            loo[j] = np.linalg.solve((Gs - G[j])[sub], (bs - b[j])[idx])
        except np.linalg.LinAlgError:
            continue
    loo[~present[:, idx]] = np.nan  # a sequence without the letter does not inform it
    _, se = _jackknife(loo)
    out: dict[str, dict[str, Any]] = {}
    for k, letter in enumerate(letters):
        if k not in idx or not c_all[list(idx).index(k)] > 0:
            out[letter] = {"stiffness_at_zero": None, "band": None, "n_cells": int(cells[k]),
                           "n_sequences": int(present[:, k].sum())}
            continue
        i = list(idx).index(k)
        nk = int(present[:, k].sum())
        out[letter] = {"stiffness_at_zero": float(1.0 / c_all[i]),
                       "band": _band(float(c_all[i]), float(se[i]),
                                     _t_quantile(level, nk - 1)) if nk > 1 else [None, None],
                       "n_cells": int(cells[k]), "n_sequences": nk}
    return PooledTypes(types=out, n_sequences=n, level=level,
                       method="sample-based: one weighted least-squares fit of the compliances "
                              "over every sequence's inverse samples (moment_design); jackknife "
                              "over sequences, Student t, log scale")


# ----------------------------------------------------------------------------- held out
def predict_holdout(pooled: PooledTypes | Mapping[str, Any], record: Mapping[str, Any],
                    spec: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Predict a held-out sequence's validation shapes with the pooled per-letter law.

    The rod gets the pooled EI of each cell's letter (:class:`rodlaw.rod.PiecewiseLaw`,
    planar; the torsion law is not used by a planar load) and is solved under each validation
    load; the error is DESIGN.md's ``e_i = |c_i - r(s_i)| / L``.

    Parameters
    ----------
    pooled : PooledTypes, a ``library.json`` document (its ``types`` and ``terms``) or a
        ``{type: {"stiffness_at_zero": EI}}`` table
    record : mapping
        The sequence's :func:`run_sequence` result (``status == "ok"``).
    spec : mapping
        :meth:`Library.task_spec`.

    Returns
    -------
    list of dict
        Per validation load: force, moment, centerline_rms_error, centerline_max_error,
        tip_error (fractions of L), or ``error`` (why not predicted).
    """
    from rodlaw.rod import LinearLaw, PiecewiseLaw, Rod, solve_forward
    from rodlaw.viz import centerline_error

    from .pipeline import ROD_ATOL, ROD_RTOL

    table = _as_table(pooled)
    lat = spec["scene"]["lattice"]
    length = float(lat["cells"] * lat["spacing"])
    ei = table.stiffness(record.get("cell_types") or record["sequence"])
    edges = np.linspace(0.0, length, ei.size + 1)
    law = PiecewiseLaw.linear(edges, ei)
    rod = Rod(length=length, bending=(law, law), torsion=LinearLaw(float(np.mean(ei))))
    rows = []
    for v in record["validation"]:
        row: dict[str, Any] = {"force": v["force"], "moment": v["moment"]}
        s, c = np.asarray(v["s"], float), np.asarray(v["points"], float)
        try:
            sol = solve_forward(rod, force=v["force"], moment=v["moment"], follower=False,
                                rtol=ROD_RTOL, atol=ROD_ATOL, stations=s)
            e = centerline_error((s, c), sol, length=length)[1]
            row.update(centerline_rms_error=float(np.sqrt(np.mean(e * e))),
                       centerline_max_error=float(e.max()), tip_error=float(e[-1]))
        except (RuntimeError, ValueError, ArithmeticError) as exc:
            row.update(centerline_rms_error=None, centerline_max_error=None, tip_error=None,
                       error=str(exc))
        rows.append(row)
    return rows


def predict_sequence(table: PooledTypes | Mapping[str, Any], sequence: str, force: Any,
                     moment: Any = (0.0, 0.0, 0.0), *, length: float | None = None,
                     stations: Any = None, steps: str | None = None) -> Any:
    """The shape of a new sequence under a dead tip load, with a pooled per-letter law.

    Parameters
    ----------
    table : PooledTypes, or a ``library.json`` document (its ``types``; the length from its
        ``library.scene.lattice``), or a ``{letter: {"stiffness_at_zero": EI}}`` table
    sequence : str
        One letter per cell, clamp first (with ``steps = "dinucleotide"`` one per cell
        boundary); every type must be in the table.
    force, moment : array_like of shape (3,)
        Dead tip force (force units) and moment (force x length).
    length : float > 0, optional
        Rod length L (length units; equal cells). Default: the library's ``cells x spacing``
        (needed for a bare table).
    stations : array_like, optional
        Arc lengths to return (default: the cell edges).
    steps : {"cell", "dinucleotide"}, optional
        What a type labels (:func:`cell_types`). Default: the library's (``library.steps`` of
        a ``library.json`` document), else ``"cell"``.

    Returns
    -------
    rodlaw.rod.RodSolution
        The forward solve of the rod whose cells have their letter's pooled EI
        (:class:`rodlaw.rod.PiecewiseLaw`).

    Raises
    ------
    ValueError
        An empty sequence, a letter without a pooled stiffness (named), no usable length.
    """
    from rodlaw.rod import LinearLaw, PiecewiseLaw, Rod, solve_forward

    from .pipeline import ROD_ATOL, ROD_RTOL

    if isinstance(table, Mapping) and isinstance(table.get("types"), Mapping):
        if steps is None:
            steps = (table.get("library") or {}).get("steps")
        if length is None:
            lat = ((table.get("library") or {}).get("scene") or {}).get("lattice") or {}
            if "cells" in lat:
                length = float(lat["cells"]) * float(lat.get("spacing", 1.0))
    pooled = _as_table(table)
    if not isinstance(sequence, str) or not sequence:
        raise ValueError(f"sequence must be a non-empty string of letters, got {sequence!r}")
    if length is None or not (isinstance(length, int | float) and math.isfinite(length)
                              and length > 0):
        raise ValueError(f"length must be a finite number > 0 (the rod's length), got "
                         f"{length!r}")
    ei = pooled.stiffness(cell_types(sequence, steps or "cell"))
    edges = np.linspace(0.0, float(length), ei.size + 1)
    law = PiecewiseLaw.linear(edges, ei)
    rod = Rod(length=float(length), bending=(law, law), torsion=LinearLaw(float(np.mean(ei))))
    return solve_forward(rod, force=force, moment=moment, rtol=ROD_RTOL, atol=ROD_ATOL,
                         stations=edges if stations is None else stations)


def _as_table(table: PooledTypes | Mapping[str, Any]) -> PooledTypes:
    """A pooled law from a :class:`PooledTypes`, a ``library.json`` document (``types`` and
    ``terms``) or a bare ``{type: {"stiffness_at_zero": EI}}`` table."""
    if isinstance(table, PooledTypes):
        return table
    if not isinstance(table, Mapping):
        raise ValueError(f"table must be a PooledTypes, a library.json document or a type "
                         f"table, got {type(table).__name__}")
    if isinstance(table.get("types"), Mapping):
        return PooledTypes(types=dict(table["types"]), method="", n_sequences=0,
                           terms=dict(table.get("terms") or {}))
    return PooledTypes(types=dict(table), method="", n_sequences=0)


def reference_stiffness(spec: Mapping[str, Any]) -> float:
    """The homogeneous lattice's interior section law EI (factor 1; force x length^2): the
    truth of letter t is ``types[t] * reference_stiffness`` (DESIGN.md's
    ``EI_interior_homogeneous``)."""
    from rodlaw.lattice import stiffness_references

    table = json.loads(json.dumps(spec["scene"]))
    table["name"] = "reference"
    table["estimators"] = {"use": ["sinusoidal"], "output_error": "none",
                           "output_error_field": "none"}
    scene = Scene.from_dict(table, check_estimators=False)
    return float(stiffness_references(scene.lattice.build(), axis="a2")["EI_interior"])


def truth_table(pooled: PooledTypes, types: Mapping[str, float], ei_ref: float
                ) -> dict[str, dict[str, Any]]:
    """``library.json["types"]``: the pooled table beside the truth.

    Per letter, besides :attr:`PooledTypes.types`: ``true_factor``, ``true_stiffness``
    (factor x ``ei_ref``), ``ratio`` and ``true_ratio`` (EI over the geometric mean of the
    letters' EI, and the same of the factors: scale-free), ``ratio_error`` (ratio /
    true_ratio - 1) and ``stiffness_error`` (EI / true EI - 1).
    """
    est = {k: v["stiffness_at_zero"] for k, v in pooled.types.items()
           if v.get("stiffness_at_zero") is not None and k in types}
    g_est = math.exp(sum(math.log(v) for v in est.values()) / len(est)) if est else math.nan
    g_true = math.exp(sum(math.log(types[k]) for k in est) / len(est)) if est else math.nan
    out = {}
    for letter, row in pooled.types.items():
        r = dict(row)
        f = types.get(letter)
        r["true_factor"] = f
        r["true_stiffness"] = f * ei_ref if f is not None else None
        ei = row.get("stiffness_at_zero")
        if ei is not None and f is not None:
            r["ratio"] = ei / g_est
            r["true_ratio"] = f / g_true
            r["ratio_error"] = r["ratio"] / r["true_ratio"] - 1.0
            r["stiffness_error"] = ei / (f * ei_ref) - 1.0
        else:
            r.update(ratio=None, true_ratio=None, ratio_error=None, stiffness_error=None)
        out[letter] = r
    return out
