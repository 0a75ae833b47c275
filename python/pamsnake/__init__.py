"""pamsnake: design optimisation for planar snake robots driven by pneumatic
artificial muscles, from Python.

The batched evaluator of the ``pamsnake`` command line for notebooks,
pandas, Optuna and pymoo::

    import pamsnake
    base = pamsnake.Scenario({"sim.duration_s": 4.0})
    out = pamsnake.evaluate({"h1_mm": [100.0, 120.0], "w_mm": [20.0, 25.0]}, base)
    out["mean_vt_mm_s"]        # numpy array, one value per design

Every number is in the files' units (``mean_vt_mm_s`` in mm/s, ``h1_mm`` in
mm); the results are those of the command line bit for bit. Bad input
raises :class:`ConfigError` (a ``ValueError``) with the command line's
message; a GPU that cannot be used raises ``RuntimeError``.
"""

from __future__ import annotations

import csv
import json
import math
import os
from pathlib import Path
from typing import Any, Dict, Mapping, Optional, Tuple, Union

import numpy as np

from . import _native
from ._errors import ConfigError
from ._native import Scenario

__all__ = [
    "ConfigError",
    "Scenario",
    "describe_backend",
    "evaluate",
    "fit",
    "keys",
    "optimize",
    "outcome_columns",
    "sensitivity",
    "simulate",
    "sweep",
]

__version__ = _native.VERSION

PathLike = Union[str, "os.PathLike[str]"]
#: A CPU lane width: "auto", 1, 2, 4 or 8, or None for auto.
LaneWidth = Union[int, str, None]


def keys() -> list:
    """Every scenario key as ``section.key`` (``robot.h1_mm``, …), in the files' order."""
    return list(_native.keys())


def outcome_columns() -> list:
    """The per-design columns of results files, in order: every metric with
    its unit (``mean_vt_mm_s``, …), then ``status``, ``failed_at_s``,
    ``integrator``, ``steps``, ``rejected_steps``, ``rhs_evaluations``.
    :func:`evaluate` returns each of them."""
    return list(_native.outcome_columns())


def describe_backend(
    backend: str = "auto",
    precision: Optional[str] = None,
    threads: Optional[int] = None,
    lanes: LaneWidth = None,
) -> str:
    """Opens (or reuses) the backend :func:`evaluate` would use with these
    arguments and returns its one-line description, e.g. ``"cpu f64 on 2
    thread(s), AVX2+FMA × 4 lanes"``."""
    return _native.describe_backend(backend, precision, threads, _lanes(lanes))


def _scenario(scenario: Any) -> Scenario:
    if scenario is None:
        return Scenario()
    if isinstance(scenario, Scenario):
        return scenario
    if isinstance(scenario, (str, os.PathLike)):
        return Scenario.from_toml(scenario)
    if isinstance(scenario, Mapping):
        return Scenario(dict(scenario))
    raise ConfigError(
        f"scenario must be a pamsnake.Scenario, a TOML file's path or a mapping of keys, not {type(scenario).__name__}"
    )


def _columns(designs: Any) -> Tuple[list, list, int]:
    """Keys, columns (float64/int64/bool arrays or lists of objects) and the row count."""
    if not hasattr(designs, "items"):
        raise ConfigError(
            f"designs must be a mapping of key → 1-D array (a dict, a pandas DataFrame), not {type(designs).__name__}"
        )
    names, cols = [], []
    rows: Optional[int] = None
    first = None
    for name, values in designs.items():
        if not isinstance(name, str):
            raise ConfigError(f"design keys are strings such as \"robot.h1_mm\" or \"h1_mm\", not {name!r}")
        origin = f"designs[{name!r}]".replace("'", '"')
        if hasattr(values, "to_numpy"):  # pandas Series
            values = values.to_numpy()
        try:
            a = np.asarray(values)
        except ValueError as e:  # ragged nested sequences
            raise ConfigError(f"not a 1-D array: {e}", origin) from None
        if a.ndim != 1:
            raise ConfigError(f"must be a 1-D array (one value per design), not {a.ndim}-D with shape {a.shape}", origin)
        if rows is None:
            rows, first = len(a), name
        elif len(a) != rows:
            raise ConfigError(
                f"{len(a)} values, but designs[\"{first}\"] has {rows}: every column needs one value per design (ragged columns)",
                origin,
            )
        kind = a.dtype.kind
        if kind == "f":
            col = a.astype(np.float64, copy=False)
        elif kind in "iu":
            if kind == "u" and a.size and a.max() > np.iinfo(np.int64).max:
                raise ConfigError("values beyond 2^63 − 1", origin)
            col = a.astype(np.int64, copy=False)
        elif kind == "b":
            col = a.astype(np.bool_, copy=False)
        elif kind in "OUS":
            col = [x.decode() if isinstance(x, bytes) else x for x in a.tolist()]
        else:
            raise ConfigError(
                f"has dtype {a.dtype}: a design column holds numbers (float or int), or names (str) for keys that take one",
                origin,
            )
        names.append(name)
        cols.append(np.ascontiguousarray(col) if isinstance(col, np.ndarray) else col)
    return names, cols, rows or 0


def evaluate(
    designs: Any,
    scenario: Any = None,
    backend: str = "auto",
    precision: Optional[str] = None,
    threads: Optional[int] = None,
    *,
    lanes: LaneWidth = None,
    derive_h2: bool = False,
    invalid: str = "raise",
    chunk: Optional[int] = None,
) -> Dict[str, np.ndarray]:
    """Simulates a batch of designs and returns one result row per design.

    Parameters
    ----------
    designs:
        A mapping of scenario key → 1-D array-like, one value per design:
        a dict of lists or arrays, or a pandas DataFrame as it is. Keys are
        ``section.key`` (``"robot.h1_mm"``) or a key name unique across
        sections (``"h1_mm"``); design ``i`` is ``scenario`` with every key
        set to its column's ``i``-th value. Counts (``links``) are integers;
        keys that take a name (``sim.integrator``) take strings.
    scenario:
        The base design: a :class:`Scenario`, a TOML file's path, a mapping
        of overrides, or None for the defaults (the paper's two-link module).
    backend:
        ``"auto"`` (a hardware GPU if there is one, else the CPU), ``"cpu"``
        (the f64 reference on rayon) or ``"gpu"`` (any wgpu adapter, software
        ones included), as ``--backend``. The backend stays open between
        calls with the same backend, precision and threads.
    precision:
        ``"f64"`` (default) or ``"f32"`` for the GPU kernels, as ``--precision``.
    threads:
        CPU worker threads (default: all cores), as ``--threads``.
    lanes:
        The CPU's lane width, as ``--lanes``: ``"auto"`` or None (the
        widest the CPU runs: 8 with AVX-512F, 4 with AVX2+FMA, 2 with
        NEON), or 1, 2, 4 or 8. Every width gives the same results to the
        bit; a width the CPU lacks raises :class:`ConfigError` naming the
        ones it has.
    derive_h2:
        Set ``robot.h2_mm = (lm0_mm + ls0_mm)/2`` in every design, computed
        as ``optimize`` and ``sweep`` do, so the paper's equality
        ``2·h2 = lm0 + ls0`` holds; ``h2_mm`` is then returned and must not
        be among the designs' keys.
    invalid:
        What a design the scenario checks refuse (h2 > h1/2, a negative
        mass, …) does: ``"raise"`` a :class:`ConfigError` naming its row
        (default), or ``"skip"`` it: its status is ``"skipped"``, its
        metrics NaN and its counts 0.
    chunk:
        Designs per backend call (default 256 on the CPU, 4096 on a GPU).
        Ctrl-C raises ``KeyboardInterrupt`` at once; the chunk in flight
        finishes in the background and nothing after it runs.

    Returns
    -------
    dict of str → numpy.ndarray, in the order of :func:`outcome_columns`:
    every metric in file units (``mean_vt_mm_s``, ``peak_vt_mm_s``,
    ``net_speed_mm_s``, ``slip_rms_mm_s``, ``work_j``, ``cost_of_transport``,
    ``max_tension_n``, ``max_contraction``, ``saturated_fraction``; NaN
    unless the status is ``"ok"``), ``status`` (object array: ``ok``,
    ``diverged``, ``step_limit``, ``step_underflow``, ``skipped``),
    ``failed_at_s`` (NaN for ok), ``integrator`` (object array), ``steps``,
    ``rejected_steps``, ``rhs_evaluations`` (int64), and ``h2_mm`` with
    ``derive_h2``. ``pandas.DataFrame(result)`` makes it a table.

    Raises
    ------
    ConfigError
        Unknown keys (with the nearest valid key), wrong dtypes, ragged
        columns, NaN or infinite values, values the scenario checks refuse,
        bad arguments; the message is the command line's.
    RuntimeError
        No usable GPU for ``backend="gpu"``, a lost device, an internal error.

    The GIL is released while the batch runs.
    """
    base = _scenario(scenario)
    names, cols, rows = _columns(designs)
    raw = _native.evaluate(
        base,
        names,
        cols,
        rows,
        backend,
        precision,
        threads,
        _lanes(lanes),
        bool(derive_h2),
        invalid,
        chunk,
    )
    out: Dict[str, np.ndarray] = {}
    for k, v in raw.items():
        out[k] = np.asarray(v, dtype=object) if isinstance(v, list) else v
    return out


def simulate(scenario: Any = None, every: int = 100) -> Dict[str, np.ndarray]:
    """Simulates one design on the f64 reference and returns its trajectory:
    the columns of ``pamsnake simulate --trajectory`` (``t_s``, ``x_mm``, …,
    ``vt_mm_s``), one row every ``every`` samples (stiff integrator) or
    steps (RK4) and at the end, as ``--every``. Numbers are float64 arrays
    in the CSV's units, bit for bit the CSV's values (NaN where the CSV
    cell is empty); the chains' ``state…`` columns are object arrays of
    names. The GIL is released while it runs; Ctrl-C raises
    ``KeyboardInterrupt``."""
    if isinstance(every, bool) or not isinstance(every, (int, np.integer)) or every < 1:
        raise ConfigError(f"every must be a whole number ≥ 1, not {every!r}")
    raw = _native.simulate(_scenario(scenario), int(every))
    return {k: (np.asarray(v, dtype=object) if isinstance(v, list) else v) for k, v in raw.items()}


def _text(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    return str(value)


def _overrides(overrides: Any) -> list:
    if overrides is None:
        return []
    if isinstance(overrides, Mapping):
        return [f"{k}={_text(v)}" for k, v in overrides.items()]
    if isinstance(overrides, str):
        return [overrides]
    return [str(o) for o in overrides]


def _lanes(lanes: LaneWidth) -> Optional[str]:
    return None if lanes is None else str(lanes)


def _backend_words(
    backend: str, precision: Optional[str], threads: Optional[int], lanes: LaneWidth
) -> list:
    words = ["--backend", str(backend)]
    if precision is not None:
        words += ["--precision", str(precision)]
    if threads is not None:
        words += ["--threads", str(threads)]
    if lanes is not None:
        words += ["--lanes", str(lanes)]
    return words


def _read_csv(path: Path) -> list:
    def number(x: str) -> Any:
        try:
            return float(x) if x != "" else math.nan
        except ValueError:
            return x

    with open(path, newline="") as f:
        return [{k: number(v) for k, v in row.items()} for row in csv.DictReader(f)]


def optimize(
    study: Optional[PathLike] = None,
    *,
    out: Optional[PathLike] = None,
    overrides: Any = None,
    resume: bool = False,
    force: bool = False,
    seed: Optional[int] = None,
    backend: str = "auto",
    precision: Optional[str] = None,
    threads: Optional[int] = None,
    lanes: LaneWidth = None,
    quiet: bool = False,
) -> Dict[str, Any]:
    """Runs ``pamsnake optimize [STUDY] --out OUT --set K=V … [--resume]
    [--force] [--seed S] --backend … [--quiet]``: the same code, the same
    files (evaluations.csv, progress.csv, best.csv, pareto.csv, table.md,
    run.json, convergence.png, pareto.png). Without ``study``, the paper's
    design optimisation; without ``out``, a new folder under ``runs/``.
    ``overrides`` is a mapping ``{"search.generations": 10}`` or a list of
    ``"section.key=value"``. Progress goes to stderr (unless ``quiet``) and
    the table to stdout, as the command prints them.

    Returns ``{"out": Path, "interrupted": False, "generations": int,
    "evaluations": int, "best": {column: value} (best.csv's row), "table":
    str (table.md)}``. The first Ctrl-C finishes the current generation,
    writes the outputs and raises ``KeyboardInterrupt`` (continue with
    ``resume=True`` and the same ``out``); a second raises at once. Bad
    input raises :class:`ConfigError` with the command's message."""
    argv = ["optimize"]
    if study is not None:
        argv.append(os.fspath(study))
    if out is not None:
        argv += ["--out", os.fspath(out)]
    for o in _overrides(overrides):
        argv += ["--set", o]
    if resume:
        argv.append("--resume")
    if force:
        argv.append("--force")
    if seed is not None:
        argv += ["--seed", str(seed)]
    argv += _backend_words(backend, precision, threads, lanes)
    if quiet:
        argv.append("--quiet")
    r = dict(_native.run_command(argv))
    d = Path(r["out"])
    r["out"] = d
    best = d / "best.csv"
    r["best"] = _read_csv(best)[0] if best.exists() else {}
    table = d / "table.md"
    r["table"] = table.read_text() if table.exists() else ""
    return r


def sweep(
    study: PathLike,
    *,
    out: Optional[PathLike] = None,
    overrides: Any = None,
    resume: bool = False,
    force: bool = False,
    shard: Optional[str] = None,
    backend: str = "auto",
    precision: Optional[str] = None,
    threads: Optional[int] = None,
    lanes: LaneWidth = None,
) -> Dict[str, Any]:
    """Runs ``pamsnake sweep STUDY --out OUT --set K=V … [--resume]
    [--force] [--shard I/N] --backend …``: the same code and files
    (results.csv, checkpoint.json, run.json, heatmaps). Returns ``{"out":
    Path, "results": Path (results.csv), "interrupted": False, "rows": int,
    "total": int}``; ``pandas.read_csv(r["results"])`` loads the results.
    The first Ctrl-C finishes the current chunk and raises
    ``KeyboardInterrupt`` (continue with ``resume=True``); bad input raises
    :class:`ConfigError` with the command's message."""
    argv = ["sweep", os.fspath(study)]
    if out is not None:
        argv += ["--out", os.fspath(out)]
    for o in _overrides(overrides):
        argv += ["--set", o]
    if resume:
        argv.append("--resume")
    if force:
        argv.append("--force")
    if shard is not None:
        argv += ["--shard", str(shard)]
    argv += _backend_words(backend, precision, threads, lanes)
    r = dict(_native.run_command(argv))
    r["out"] = Path(r["out"])
    r["results"] = r["out"] / "results.csv"
    return r


def fit(
    study: PathLike,
    *,
    out: Optional[PathLike] = None,
    overrides: Any = None,
    force: bool = False,
    quiet: bool = False,
) -> Dict[str, Any]:
    """Runs ``pamsnake fit STUDY --out OUT --set K=V … [--force] [--quiet]``:
    the same code and files (fitted.toml, fit.json, residuals.csv,
    summary.txt, fit.png, profiles.png; without ``out``, ``fit-out``).
    Returns fit.json's document as a dict — per variable ``start``,
    ``estimate``, ``sigma``, ``interval`` (``one_sigma``, ``two_sigma``,
    ``open``), ``intervals`` by method, ``identifiable`` and ``reason``; per
    signal the misfit and noise; the camera ``transform``; the command and
    version — with ``"out": Path`` added. A fit no better than its start
    raises :class:`RuntimeError` (its outputs are written, to look at); bad
    input raises :class:`ConfigError` with the command's message."""
    argv = ["fit", os.fspath(study)]
    if out is not None:
        argv += ["--out", os.fspath(out)]
    for o in _overrides(overrides):
        argv += ["--set", o]
    if force:
        argv.append("--force")
    if quiet:
        argv.append("--quiet")
    r = dict(_native.run_command(argv))
    d = Path(r["out"])
    with open(d / "fit.json") as f:
        doc = json.load(f)
    doc["out"] = d
    return doc


def sensitivity(
    run: PathLike,
    *,
    metrics: Optional[list] = None,
    resamples: int = 1000,
    max_failed: float = 0.05,
) -> Dict[str, list]:
    """Runs ``pamsnake sensitivity RUN [--metrics m,…] [--resamples R]
    [--max-failed F]`` on the folder of a finished ``saltelli`` or
    ``morris`` sweep (as :func:`sweep` returns it in ``"out"``) and returns
    sensitivity.csv as columns, ready for ``pandas.DataFrame``: ``metric``,
    ``variable`` and, for Sobol indices, ``S1``, ``S1_conf``, ``ST``,
    ``ST_conf`` (95% bootstrap half widths), ``base_rows``, ``dropped``; for
    Morris ``mu``, ``mu_star``, ``mu_star_conf``, ``sigma``,
    ``trajectories``, ``dropped``; and ``note`` (why a metric has no
    indices: too many failed designs, or no variation). Where second-order
    indices were sampled, ``"s2"`` holds sensitivity-s2.csv the same way.
    Bad input raises :class:`ConfigError` with the command's message."""
    argv = ["sensitivity", os.fspath(run), "--resamples", str(resamples), "--max-failed", str(max_failed)]
    if metrics:
        argv += ["--metrics", ",".join(metrics)]
    r = dict(_native.run_command(argv))
    d = Path(r["out"])

    text = {"metric", "variable", "variable_1", "variable_2", "note"}

    def columns(path: Path) -> Dict[str, list]:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
            head = list(rows[0].keys()) if rows else []
        return {
            k: [r[k] if k in text else (float(r[k]) if r[k] != "" else math.nan) for r in rows]
            for k in head
        }

    out: Dict[str, Any] = columns(d / "sensitivity.csv")
    s2 = d / "sensitivity-s2.csv"
    if s2.exists():
        out["s2"] = columns(s2)
    return out
