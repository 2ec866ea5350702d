"""Parameter sweeps: a registered function run over the cartesian product of a grid.

>>> import tempfile, partdiff as pdf
>>> grid = {"study": ["fem2d"], "method": ["fem-full", "fem-lumped"],
...         "layout": ["random"], "n": [100], "seed": [0, 1]}
>>> with tempfile.TemporaryDirectory() as out:
...     res = pdf.sweep("convergence-case", grid, out=out, progress=False)
>>> len(res.rows), res.columns[:6]
(4, ('case', 'study', 'method', 'layout', 'n', 'seed'))

Every parameter set is one task, run where ``scheduler`` says (threads here, a local
Dask cluster, or a running one: :mod:`partdiff.distributed`). Output, under ``out``:

* ``out/<case>/result.json`` for every case, written atomically by this process as the
  case completes: ``function``, ``params``, ``summary`` (its row of the table),
  ``result`` (the function's full record), ``error`` and ``traceback`` (None unless it
  raised) and ``run`` (host, pid, start, seconds, and an id unique to the execution).
  ``<case>`` is readable and stable: the parameters, then 12 hex digits of the SHA-256
  of the function name and parameters (:func:`partdiff.distributed.case_key`).
  Functions that take an ``out`` argument get ``out/<case>/`` for their own files
  (written where the task runs: on a cluster, ``out`` must be on a shared file system).
* ``out/summary.csv`` and ``out/summary.json``: one row per case in grid order (the
  cartesian product, first key slowest), columns ``case``, the parameters, the summary
  columns, ``error``, ``seconds``. The table does not depend on the scheduler or the
  order of completion.

A rerun with the same ``out`` loads the cases whose ``result.json`` holds a result and
runs only the others (cases that raised run again). A case that raises does not stop the
sweep: its row carries the message in ``error``.

Sweepable functions are registered by name (:data:`SWEEPABLE`, :func:`register`). The
registry holds the function, ``summarize(result) -> dict`` (scalar columns of its
summary row) and ``record(result)`` (what goes to ``result.json``); both run where the
task runs, so only the summary and the record travel back. Registered now:
``"convergence-case"`` (one case of a convergence study) and ``"simulate"`` (one
simulation: :mod:`partdiff.sim.sweep`, with the dam-break fronts figure).
"""

from __future__ import annotations

import inspect
import itertools
import json
import math
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from ._io import atomic_write, atomic_write_json, json_default, provenance, write_csv

__all__ = ["SWEEPABLE", "SweepResult", "Sweepable", "register", "sweep"]

_RESERVED = ("case", "error", "seconds")


@dataclass(frozen=True)
class Sweepable:
    """A function that :func:`sweep` can run (see :func:`register`)."""

    name: str
    function: Callable
    summarize: Callable
    record: Callable | None
    check: Callable | None
    description: str
    finish: Callable | None = None

    @property
    def parameters(self) -> dict[str, inspect.Parameter]:
        """The function's parameters (``out`` excluded: the sweep provides it)."""
        sig = inspect.signature(self.function)
        return {k: p for k, p in sig.parameters.items() if k != "out"}

    @property
    def takes_out(self) -> bool:
        """Whether the function accepts ``out=`` (a folder of its own for each case)."""
        return "out" in inspect.signature(self.function).parameters


#: The registry of sweepable functions, by name.
SWEEPABLE: dict[str, Sweepable] = {}


def register(
    name: str,
    function: Callable,
    *,
    summarize: Callable,
    record: Callable | None = None,
    check: Callable | None = None,
    description: str = "",
    finish: Callable | None = None,
    replace: bool = False,
) -> Sweepable:
    """Make ``function`` available to :func:`sweep` under ``name``.

    Parameters
    ----------
    name : str
        The name a sweep asks for (``partdiff sweep NAME``).
    function : callable
        A module-level function (tasks are pickled to the workers) called with one
        parameter set as keyword arguments, plus ``out=<case folder>`` if it has an
        ``out`` parameter.
    summarize : callable
        ``summarize(result) -> dict`` of str → scalar (int, float, str, bool, None):
        the case's columns in the summary table.
    record : callable, optional
        ``record(result)``: the JSON-serialisable document stored in ``result.json``
        (default: the result itself).
    check : callable, optional
        Called with each parameter set as keyword arguments before any task runs;
        raises ``ValueError`` for bad values.
    description : str
    finish : callable, optional
        ``finish(result, records, out) -> dict`` of name → path: called here once every
        case has a row, with the :class:`SweepResult`, the ``record`` of every case that
        succeeded (case → record) and the sweep's folder; it writes the sweep's figures
        (their paths go to ``SweepResult.files``).
    replace : bool
        Allow replacing an existing entry.

    Returns
    -------
    Sweepable
    """
    if not isinstance(name, str) or not name:
        raise ValueError(f"name must be a non-empty string, got {name!r}")
    for arg, f in (("function", function), ("summarize", summarize)):
        if not callable(f):
            raise TypeError(f"{arg} must be callable, got {type(f).__name__}")
    for arg, f in (("record", record), ("check", check), ("finish", finish)):
        if f is not None and not callable(f):
            raise TypeError(f"{arg} must be callable or None, got {type(f).__name__}")
    if name in SWEEPABLE and not replace:
        raise ValueError(f"{name!r} is already registered (pass replace=True to replace it)")
    entry = Sweepable(name, function, summarize, record, check, description, finish)
    SWEEPABLE[name] = entry
    return entry


# -- grid ----------------------------------------------------------------------------


def _scalar(value, where: str, finite: bool = True):
    """A grid (or summary) value as a plain JSON scalar."""
    if isinstance(value, np.generic):
        value = value.item()
    if value is None or isinstance(value, bool | int | str):
        return value
    if isinstance(value, float):
        if finite and not math.isfinite(value):
            raise ValueError(f"{where}: values must be finite, got {value!r}")
        return value
    raise ValueError(
        f"{where}: values must be str, int, float, bool or None, got {type(value).__name__}"
    )


def _check_grid(entry: Sweepable, grid) -> dict[str, list]:
    # every problem of a grid is a ValueError (grids come from the command line too), so
    # one except clause catches them: hence the noqa on the type checks
    if not isinstance(grid, Mapping):
        raise ValueError(  # noqa: TRY004
            f"grid must be a mapping of parameter name -> list of values, got {type(grid).__name__}"
        )
    if not grid:
        raise ValueError("grid is empty: give at least one parameter and its values")
    params = entry.parameters
    var_kw = any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values())
    named = {
        k: p
        for k, p in params.items()
        if p.kind in (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)
    }
    out = {}
    for key, values in grid.items():
        if not isinstance(key, str):
            raise ValueError(f"grid keys must be parameter names (str), got {key!r}")  # noqa: TRY004
        if key in _RESERVED or key == "out":
            raise ValueError(f"grid[{key!r}]: {key!r} is reserved by the sweep")
        if key not in named and not var_kw:
            raise ValueError(
                f"grid[{key!r}]: {entry.name!r} has no parameter {key!r}; its parameters are "
                f"{', '.join(named) or '(none)'}"
            )
        if isinstance(values, str | bytes) or not isinstance(values, list | tuple | np.ndarray):
            raise ValueError(  # noqa: TRY004
                f"grid[{key!r}] must be a list of values (a fixed value as a one-element "
                f"list), got {type(values).__name__}"
            )
        vals = [_scalar(v, f"grid[{key!r}]") for v in values]
        if not vals:
            raise ValueError(f"grid[{key!r}] is empty")
        canon = [json.dumps(v) for v in vals]
        if len(set(canon)) != len(canon):
            raise ValueError(f"grid[{key!r}] has repeated values: {vals}")
        out[key] = vals
    missing = [k for k, p in named.items() if p.default is inspect.Parameter.empty and k not in out]
    if missing:
        raise ValueError(
            f"grid misses the required parameter(s) {', '.join(missing)} of {entry.name!r}"
        )
    return out


def _case_name(function: str, params: dict) -> str:
    from .distributed import case_key

    label = "_".join(f"{k}={v}" for k, v in params.items())
    return case_key(label, {"function": function, "params": params})


# -- result --------------------------------------------------------------------------


class SweepResult:
    """Result of :func:`sweep`.

    Attributes
    ----------
    function : str
    grid : dict
        Parameter name → list of values.
    rows : list of dict
        One per case, in grid order: ``case``, the parameters, the summary columns,
        ``error`` (``""`` unless the case raised), ``seconds``.
    columns : tuple of str
    cases : dict
        ``total``, ``loaded`` (from earlier runs), ``computed``, ``failed``.
    files : dict
        Name → path of what the function's ``finish`` wrote (e.g. ``"fronts"``), besides
        ``summary.csv`` and ``summary.json``.
    """

    def __init__(self, function: str, grid: dict, rows: list[dict], cases: dict | None = None):
        self.function = function
        self.grid = grid
        self.rows = rows
        self.cases = cases
        self.files: dict[str, str] = {}
        cols = ["case", *grid]
        for r in rows:
            cols.extend(k for k in r if k not in cols and k not in _RESERVED)
        self.columns = (*cols, "error", "seconds")

    @property
    def errors(self) -> list[dict]:
        """The rows of cases that raised."""
        return [r for r in self.rows if r.get("error")]

    def to_csv(self, path) -> None:
        """Write the summary table as CSV (atomically)."""
        atomic_write(path, lambda f: write_csv(f, self.columns, self.rows))

    def to_json(self, path) -> None:
        """Write function, grid, columns and rows as JSON (atomically)."""
        atomic_write_json(
            path,
            {
                "function": self.function,
                "grid": self.grid,
                "columns": self.columns,
                "rows": self.rows,
                "provenance": provenance(self.grid.get("seed")),
            },
        )

    @classmethod
    def from_json(cls, path) -> SweepResult:
        """Reload a summary written by :meth:`to_json`."""
        with open(path, encoding="utf-8") as f:
            doc = json.load(f)
        return cls(doc["function"], doc["grid"], doc["rows"])


def _summary_row(case: str, params: dict, summary: dict | None, error: str, seconds) -> dict:
    row = {"case": case, **params}
    for k, v in (summary or {}).items():
        row[f"result.{k}" if k in row or k in _RESERVED else k] = v
    row["error"] = error
    row["seconds"] = seconds
    return row


def _run_one(function, summarize, record, params: dict, case_dir: str | None) -> dict:
    """The task of one case (runs on the worker): call, summarise, record."""
    kwargs = dict(params)
    if case_dir is not None:
        os.makedirs(case_dir, exist_ok=True)
        kwargs["out"] = case_dir
    result = function(**kwargs)
    summary = summarize(result)
    if not isinstance(summary, Mapping):
        raise TypeError(f"summarize must return a dict, got {type(summary).__name__}")
    summary = {str(k): _scalar(v, f"summary[{k!r}]", finite=False) for k, v in summary.items()}
    doc = record(result) if record is not None else result
    json.dumps(doc, default=json_default)  # not serialisable: this case fails, here
    return {"summary": summary, "record": doc}


# -- the sweep -----------------------------------------------------------------------


def sweep(
    function: str,
    grid,
    *,
    out,
    scheduler=None,
    workers: int = 2,
    progress: bool = True,
    resume: bool = True,
    callback: Callable | None = None,
) -> SweepResult:
    """Run a registered function over every combination of the values in ``grid``.

    Parameters
    ----------
    function : str
        A key of :data:`SWEEPABLE` (``"convergence-case"``).
    grid : mapping of str to list
        Parameter name → the values it takes; the cases are the cartesian product (first
        key slowest). Every value is a str, int, float, bool or None.
    out : path
        The sweep's folder (see the module docstring for what goes in it).
    scheduler : None, str or distributed.Client
        Where the cases run (:mod:`partdiff.distributed`): None (threads here),
        ``"local[:N]"``, ``"tcp://host:port"`` or a Client.
    workers : int
        Threads when ``scheduler`` is None.
    progress : bool
        A progress bar on stderr.
    resume : bool
        Load the cases that earlier runs finished (default); False runs every case.
    callback : callable, optional
        Called here with the summary row of each case this run computes, as it
        completes. If it raises, the cases not yet finished are cancelled (the finished
        ones stay on disk) and the exception propagates.

    Returns
    -------
    SweepResult

    Raises
    ------
    ValueError
        Unknown function, bad grid (not a mapping, empty, unknown or reserved
        parameter, a required parameter missing, empty or repeated values, values that
        are not JSON scalars) or bad values (the function's ``check``).
    """
    from .distributed import CaseStore, Task, parse_scheduler, run_tasks

    if function not in SWEEPABLE:
        raise ValueError(
            f"unknown sweepable function {function!r}; registered: {', '.join(SWEEPABLE)}"
        )
    entry = SWEEPABLE[function]
    values = _check_grid(entry, grid)
    parse_scheduler(scheduler)
    if callback is not None and not callable(callback):
        raise TypeError(f"callback must be callable, got {type(callback).__name__}")
    cases = [dict(zip(values, combo, strict=True)) for combo in itertools.product(*values.values())]
    if entry.check is not None:
        for params in cases:
            try:
                entry.check(**params)
            except TypeError as exc:  # a value of the wrong type is a bad grid too
                raise ValueError(f"{function} with {params}: {exc}") from exc
    out = os.fspath(out)
    store = CaseStore(out, filename="result.json")
    names = [_case_name(function, p) for p in cases]
    if len(set(names)) != len(names):  # pragma: no cover - would need a SHA-256 collision
        raise ValueError("two cases have the same name")
    rows: dict[str, dict] = {}
    tasks, loaded, failed = [], 0, 0
    for name, params in zip(names, cases, strict=True):
        rec = store.load(name) if resume else None
        if (
            rec is not None
            and not rec.get("error")
            and rec.get("function") == function
            and rec.get("params") == params
        ):
            rows[name] = _summary_row(
                name, params, rec.get("summary"), "", (rec.get("run") or {}).get("seconds")
            )
            loaded += 1
            continue
        case_dir = os.path.join(out, name) if entry.takes_out else None
        tasks.append(
            Task(
                name,
                _run_one,
                (entry.function, entry.summarize, entry.record, params, case_dir),
                label=" ".join(f"{k}={v}" for k, v in params.items()),
            )
        )
    params_of = dict(zip(names, cases, strict=True))

    def on_done(task, outcome):
        nonlocal failed
        name, params = task.key, params_of[task.key]
        value = outcome["value"] or {}
        run = outcome["run"]
        store.save(
            name,
            {
                "function": function,
                "params": params,
                "summary": value.get("summary"),
                "result": value.get("record"),
                "error": outcome["error"],
                "traceback": outcome["traceback"],
                "run": run,
                "provenance": provenance([params["seed"]] if "seed" in params else None),
            },
        )
        failed += outcome["error"] is not None
        row = _summary_row(
            name,
            params,
            value.get("summary"),
            outcome["error"] or "",
            (run or {}).get("seconds"),
        )
        rows[name] = row
        if callback is not None:
            callback(row)

    run_tasks(
        tasks, on_done, scheduler=scheduler, workers=workers, progress=progress, desc=function
    )
    res = SweepResult(
        function,
        values,
        [rows[n] for n in names],
        {"total": len(cases), "loaded": loaded, "computed": len(tasks), "failed": failed},
    )
    res.to_csv(os.path.join(out, "summary.csv"))
    res.to_json(os.path.join(out, "summary.json"))
    res.files = {"csv": os.path.join(out, "summary.csv"),
                 "json": os.path.join(out, "summary.json")}
    if entry.finish is not None:
        records = {}
        for name in names:
            rec = store.load(name)
            if rec is not None and not rec.get("error"):
                records[name] = rec.get("result")
        res.files.update(entry.finish(res, records, out))
    return res


# -- the registry ----------------------------------------------------------------------


def _register_builtins() -> None:
    from .convergence import case_summary, check_convergence_case, convergence_case
    from .sim import sweep as sim_sweep

    register(
        "convergence-case",
        convergence_case,
        summarize=case_summary,
        check=check_convergence_case,
        description="one (study, method, layout, n, seed) case of a convergence study",
    )
    register(
        "simulate",
        sim_sweep.simulation_case,
        summarize=sim_sweep.case_summary,
        record=sim_sweep.case_record,
        check=sim_sweep.check_simulation_case,
        finish=sim_sweep.fronts_figure,
        description="one simulation (scenario, scheme, resolution, viscosity, ...); "
        "dam-break fronts of all cases drawn on one figure with the experiment",
    )


_register_builtins()
