"""Where the independent tasks of a study or sweep run: threads here, or a Dask cluster.

A convergence study (:func:`partdiff.convergence`) and a parameter sweep
(:func:`partdiff.sweep`) are lists of independent tasks. ``scheduler`` says where they
run:

* ``None``: threads of this process (``workers`` of them). The Rust core releases the
  GIL and is itself parallel inside each task.
* ``"local"`` or ``"local:N"``: a ``distributed.LocalCluster`` of N worker processes
  with one thread each (default N: the cores this process may use), started for the
  run and closed after it. The Rust core of each worker uses ``cores // N`` threads
  (``RAYON_NUM_THREADS``), so the processes do not oversubscribe the machine. The
  dashboard address is logged when the cluster starts.
* ``"tcp://host:port"`` (or ``tls://``): the scheduler of a running cluster
  (``dask scheduler`` / ``dask worker``, dask-jobqueue, …); the connection times out
  after :data:`CONNECT_TIMEOUT` seconds.
* a ``distributed.Client``: its cluster, left open afterwards.

Every task is a module-level function called with small arguments (a study case builds
its particles from its seed on the worker; no particle arrays travel). It runs inside
:func:`execute`, which catches any exception, so a failing task comes back as an outcome
carrying its error instead of stopping the batch. Dask reschedules a task whose worker
died (up to ``distributed.scheduler.allowed-failures`` times, default 3; after that the
outcome carries the ``KilledWorker`` error). Outcomes arrive at the client, which
records them (:class:`CaseStore`: one JSON file per task, written atomically as it
completes), so a rerun loads what is finished and runs only the rest.

Dask is imported here only, and only when a scheduler other than ``None`` is used:
``import partdiff`` never imports it (it is the optional ``distributed`` extra). The
progress bar of either kind of run is tqdm's (a dependency), imported only when a run
shows progress.
"""

from __future__ import annotations

import datetime
import hashlib
import json
import logging
import os
import re
import socket
import sys
import time
import traceback
import uuid
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor, as_completed
from contextlib import contextmanager
from dataclasses import dataclass, field

from ._io import atomic_write_json, json_default

__all__ = [
    "CONNECT_TIMEOUT",
    "CaseStore",
    "Task",
    "case_key",
    "client_for",
    "execute",
    "parse_scheduler",
    "run_tasks",
]

logger = logging.getLogger(__name__)

#: Seconds to wait for the scheduler of a ``tcp://`` address before giving up.
CONNECT_TIMEOUT = 5.0

_ADDRESS = re.compile(r"^(tcp|tls)://[^\s/:]+:\d+/?$")
_INSTALL_HINT = "install the optional extra: pip install 'partdiff[distributed]'"


@dataclass(frozen=True)
class Task:
    """One independent unit of work.

    Attributes
    ----------
    key : str
        Stable, unique name of the task (its record's file name; see :func:`case_key`).
    fn : callable
        A module-level (picklable) function.
    args, kwargs
        Its arguments: small values, not particle arrays.
    label : str
        What the progress bar shows.
    """

    key: str
    fn: Callable
    args: tuple = ()
    kwargs: dict = field(default_factory=dict)
    label: str = ""


def case_key(name: str, definition: dict) -> str:
    """A readable, stable file name for a task: ``<slug of name>-<12 hex digits>``.

    The digits are the start of the SHA-256 of ``definition`` as canonical JSON (sorted
    keys), so equal definitions give equal keys in any process and on any machine, and
    any change of a parameter or option gives a new key.

    Examples
    --------
    >>> case_key("fem2d fem-full random N=100 seed=0", {"N": 100, "seed": 0})
    'fem2d-fem-full-random-N=100-seed=0-28d1087d4e6c'
    """
    text = json.dumps(definition, sort_keys=True, separators=(",", ":"), default=json_default)
    digest = hashlib.sha256(text.encode()).hexdigest()[:12]
    slug = re.sub(r"[^A-Za-z0-9.+=_]+", "-", name).strip("-_")[:80]
    return f"{slug}-{digest}" if slug else digest


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def parse_scheduler(scheduler):
    """Check a ``scheduler`` argument; returns ``(kind, value)``.

    ``kind`` is ``"threads"`` (value None), ``"local"`` (value: number of worker
    processes), ``"address"`` (value: the address) or ``"client"`` (value: the
    ``distributed.Client``).

    Raises
    ------
    ValueError
        For a string that is none of ``"local"``, ``"local:N"`` (N >= 1), ``tcp://host:port``,
        ``tls://host:port``.
    TypeError
        For anything else that is not None or a ``distributed.Client``.
    """
    if scheduler is None:
        return "threads", None
    dist = sys.modules.get("distributed")
    if dist is not None and isinstance(scheduler, dist.Client):
        return "client", scheduler
    if not isinstance(scheduler, str):
        raise TypeError(
            "scheduler must be None, 'local', 'local:N', a 'tcp://host:port' address or a "
            f"distributed.Client, got {type(scheduler).__name__}"
        )
    s = scheduler.strip()
    if s == "local":
        return "local", _cores()
    if s.startswith("local:"):
        n = s[len("local:") :]
        if not n.isdigit() or int(n) < 1:
            raise ValueError(
                f"scheduler {scheduler!r}: the number of local workers must be an integer "
                ">= 1, as in 'local:2'"
            )
        return "local", int(n)
    if _ADDRESS.match(s):
        return "address", s.rstrip("/")
    raise ValueError(
        f"unknown scheduler {scheduler!r}: use None (threads in this process), 'local' or "
        "'local:N' (a Dask cluster of N processes on this machine), or the address of a "
        "running Dask scheduler such as 'tcp://host:8786'"
    )


def _run_info(started: float, seconds: float) -> dict:
    return {
        "id": uuid.uuid4().hex,
        "host": socket.gethostname(),
        "pid": os.getpid(),
        "started": datetime.datetime.fromtimestamp(started, datetime.timezone.utc).isoformat(),
        "seconds": seconds,
    }


def execute(fn, args=(), kwargs=None) -> dict:
    """Run ``fn(*args, **kwargs)`` and return its outcome; never raises ``Exception``.

    Returns
    -------
    dict
        ``value`` (the return value, or None), ``error`` (``"Type: message"`` or None),
        ``traceback`` (text or None) and ``run`` (``id``: a fresh UUID per execution,
        ``host``, ``pid``, ``started`` (UTC, ISO 8601), ``seconds``).
    """
    started, t0 = time.time(), time.perf_counter()
    value = error = tb = None
    try:
        value = fn(*args, **(kwargs or {}))
    except Exception as exc:  # noqa: BLE001 - the batch goes on; the outcome carries it
        error = f"{type(exc).__name__}: {exc}"
        tb = traceback.format_exc()
    return {
        "value": value,
        "error": error,
        "traceback": tb,
        "run": _run_info(started, time.perf_counter() - t0),
    }


class _Call:
    """A task as one opaque callable for Dask: its arguments are not scanned for keys
    (Dask would run a tuple whose first element is callable as a task of its own)."""

    __slots__ = ("args", "fn", "kwargs")

    def __init__(self, fn, args, kwargs):
        self.fn, self.args, self.kwargs = fn, args, kwargs

    def __call__(self) -> dict:
        return execute(self.fn, self.args, self.kwargs)

    def __getstate__(self):
        return (self.fn, self.args, self.kwargs)

    def __setstate__(self, state):
        self.fn, self.args, self.kwargs = state


def _failure(exc: BaseException) -> dict:
    """Outcome of a task the cluster could not run (worker killed too often, …)."""
    return {
        "value": None,
        "error": f"{type(exc).__name__}: {exc}",
        "traceback": "".join(traceback.format_exception(exc)),
        "run": None,
    }


class CaseStore:
    """One JSON record per finished task, under a folder, written atomically.

    Parameters
    ----------
    folder : path
        Created if missing.
    filename : str, optional
        None: records are ``folder/<key>.json``; otherwise ``folder/<key>/<filename>``.
    """

    def __init__(self, folder, filename: str | None = None):
        self.folder = os.fspath(folder)
        self.filename = filename
        os.makedirs(self.folder, exist_ok=True)

    def path(self, key: str) -> str:
        """The record file of ``key``."""
        if self.filename is None:
            return os.path.join(self.folder, f"{key}.json")
        return os.path.join(self.folder, key, self.filename)

    def load(self, key: str) -> dict | None:
        """The record of ``key``, or None if there is none (or it cannot be read)."""
        path = self.path(key)
        try:
            with open(path, encoding="utf-8") as f:
                doc = json.load(f)
        except FileNotFoundError:
            return None
        except (OSError, ValueError) as exc:
            logger.warning("ignoring unreadable record %s (%s); the case runs again", path, exc)
            return None
        return doc if isinstance(doc, dict) else None

    def save(self, key: str, record: dict) -> str:
        """Write the record of ``key``; returns its path."""
        path = self.path(key)
        os.makedirs(os.path.dirname(path), exist_ok=True)
        atomic_write_json(path, record)
        return path


def _announce(message: str, progress: bool) -> None:
    """Log at INFO; if that goes nowhere and progress is on, say it on stderr."""
    logger.info(message)
    if progress and not logger.isEnabledFor(logging.INFO):
        print(f"partdiff: {message}", file=sys.stderr, flush=True)


def _import_distributed():
    try:
        import distributed
    except ImportError as exc:
        raise ImportError(f"a Dask scheduler needs dask.distributed: {_INSTALL_HINT}") from exc
    return distributed


def _dashboard(link: str) -> str:
    import importlib.util

    if not link:
        return "no dashboard"
    if importlib.util.find_spec("bokeh") is None:
        return f"dashboard {link} (needs bokeh>=3.1 to draw)"
    return f"dashboard {link}"


@contextmanager
def client_for(scheduler, *, progress: bool = True):
    """A ``distributed.Client`` for a scheduler argument other than None (context manager).

    ``"local[:N]"`` starts a ``LocalCluster`` (closed on exit); an address connects (the
    connection closed on exit, the cluster left running); a Client is used as it is.

    Raises
    ------
    ConnectionError
        If the scheduler at an address does not answer within :data:`CONNECT_TIMEOUT` s.
    """
    kind, value = parse_scheduler(scheduler)
    if kind == "threads":
        raise ValueError("client_for needs a Dask scheduler, not None")
    if kind == "client":
        yield value
        return
    dist = _import_distributed()
    if kind == "local":
        rayon = str(max(1, _cores() // value))
        cluster = dist.LocalCluster(
            n_workers=value,
            threads_per_worker=1,
            processes=True,
            dashboard_address=":0",
            env={"RAYON_NUM_THREADS": rayon},
        )
        try:
            client = dist.Client(cluster)
        except BaseException:
            cluster.close()
            raise
        _announce(
            f"Dask LocalCluster of {value} worker process(es) × 1 thread "
            f"({rayon} Rust thread(s) each), {_dashboard(cluster.dashboard_link)}",
            progress,
        )
        try:
            yield client
        finally:
            client.close()
            cluster.close()
        return
    try:
        client = dist.Client(value, timeout=CONNECT_TIMEOUT)
    except (OSError, TimeoutError) as exc:
        raise ConnectionError(
            f"cannot reach the Dask scheduler at {value} within {CONNECT_TIMEOUT:g} s ({exc}); "
            "is `dask scheduler` running there and the port open?"
        ) from None
    try:
        n = len(client.scheduler_info().get("workers", {}))
        _announce(
            f"connected to the Dask scheduler at {value}: {n} worker(s), "
            f"{_dashboard(client.dashboard_link)}",
            progress,
        )
        if n == 0:
            logger.warning("the scheduler at %s has no workers yet; tasks wait for them", value)
        yield client
    finally:
        client.close()


class _NoBar:
    """What a run without progress reports to (tqdm is not even imported)."""

    def set_postfix_str(self, *args, **kwargs) -> None:
        pass

    def update(self, n: int = 1) -> None:
        pass

    def close(self) -> None:
        pass


def _progress_bar(total: int, desc: str, progress: bool):
    """The tqdm bar of a run on stderr (count, rate, elapsed and ETA); silent when
    ``progress`` is off or stderr is not a terminal."""
    if not progress:
        return _NoBar()
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="task", disable=None, file=sys.stderr)


def _run_threads(tasks, on_done, workers, progress, desc) -> None:
    bar = _progress_bar(len(tasks), desc, progress)
    pool = ThreadPoolExecutor(max_workers=workers)
    try:
        futs = {pool.submit(execute, t.fn, t.args, t.kwargs): t for t in tasks}
        for fut in as_completed(futs):
            t = futs[fut]
            on_done(t, fut.result())
            bar.set_postfix_str(t.label[:40], refresh=False)
            bar.update()
    finally:
        # on an exception (KeyboardInterrupt, or raised by on_done): drop what has not
        # started; what runs finishes (threads cannot be stopped) and is discarded
        pool.shutdown(wait=True, cancel_futures=True)
        bar.close()


def _run_dask(client, tasks, on_done, progress, desc) -> None:
    from distributed import as_completed as dask_completed

    token = uuid.uuid4().hex[:8]  # fresh keys: never collide with a cancelled earlier run
    by_key, futures = {}, []
    for t in tasks:
        fut = client.submit(_Call(t.fn, t.args, t.kwargs), key=f"{t.key}-{token}", pure=False)
        by_key[fut.key] = t
        futures.append(fut)
    bar = _progress_bar(len(tasks), desc, progress)
    try:
        for fut in dask_completed(futures):
            t = by_key[fut.key]
            try:
                outcome = fut.result()
            except Exception as exc:  # noqa: BLE001 - KilledWorker, lost scheduler: record it
                outcome = _failure(exc)
            fut.release()
            on_done(t, outcome)
            bar.set_postfix_str(t.label[:40], refresh=False)
            bar.update()
    except BaseException:
        client.cancel([f for f in futures if not f.done()])
        raise
    finally:
        bar.close()


def run_tasks(
    tasks, on_done, *, scheduler=None, workers: int = 2, progress: bool = True, desc="tasks"
) -> None:
    """Run ``tasks``, calling ``on_done(task, outcome)`` here as each one finishes.

    Parameters
    ----------
    tasks : sequence of Task
        Their keys must be unique.
    on_done : callable
        Called in the calling thread, in order of completion, with the task and its
        outcome (see :func:`execute`). If it raises, the tasks not yet finished are
        cancelled and the exception propagates.
    scheduler : None, str or distributed.Client
        See the module docstring.
    workers : int
        Threads when ``scheduler`` is None (ignored otherwise).
    progress : bool
        A tqdm progress bar on stderr with the ETA (shown only on a terminal).
    desc : str
        The progress bar's label.
    """
    kind, _ = parse_scheduler(scheduler)
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    tasks = list(tasks)
    keys = [t.key for t in tasks]
    if len(set(keys)) != len(keys):
        raise ValueError("task keys must be unique")
    if not tasks:
        return
    if kind == "threads":
        _run_threads(tasks, on_done, workers, progress, desc)
        return
    with client_for(scheduler, progress=progress) as client:
        _run_dask(client, tasks, on_done, progress, desc)
