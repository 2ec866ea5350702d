"""Atomic file output shared by the study engine, the task records and the sweeps.

Every file is written to a temporary name in the same folder and moved into place with
``os.replace`` (atomic on POSIX and Windows), so a reader never sees half a file and an
interrupted run leaves either the old file or the new one.
"""

from __future__ import annotations

import csv
import json
import os
import threading

import numpy as np


def json_default(o):
    """``json.dump`` fallback: numpy scalars and arrays, tuples and sets."""
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, tuple | set):
        return list(o)
    raise TypeError(f"{type(o).__name__} is not JSON serialisable")


def write_csv(f, columns, rows) -> None:
    """Write ``rows`` (dicts) with the header ``columns``; other keys are ignored."""
    w = csv.DictWriter(f, fieldnames=list(columns), extrasaction="ignore")
    w.writeheader()
    w.writerows(rows)


def atomic_write(path, write) -> None:
    """Call ``write(f)`` on a temporary text file, then move it to ``path``."""
    path = os.fspath(path)
    tmp = f"{path}.tmp{os.getpid()}-{threading.get_ident()}"
    try:
        with open(tmp, "w", newline="", encoding="utf-8") as f:
            write(f)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def atomic_write_json(path, doc) -> None:
    """Write ``doc`` as indented JSON, atomically (NaN is written as ``NaN``)."""
    atomic_write(path, lambda f: json.dump(doc, f, indent=1, default=json_default))


def provenance(seeds=None) -> dict:
    """What produced a result file: the partdiff, numpy, scipy and Python versions, the
    command line (``sys.argv``) and the seeds of its random clouds (``None``: none)."""
    import platform
    import sys

    import scipy

    from . import __version__

    return {
        "partdiff": __version__,
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "python": platform.python_version(),
        "argv": list(sys.argv),
        "seeds": None
        if seeds is None
        else [int(s) if isinstance(s, int | np.integer) else s for s in seeds],
    }
