"""Files a simulation writes, every one atomically (a temporary name in the same folder,
then ``os.replace``): a crash never leaves a half-written snapshot, checkpoint or table.

* snapshots ``snapshots/snap_NNNNN.npz`` (every array, t, step) and ``.vtu`` (points as
  vertex cells with p, rho, v, fluid as point data; meshio) plus ``particles.pvd``, the
  time series ParaView opens;
* ``monitors.csv`` (docs/definitions.md §10 column names);
* ``checkpoint.npz``: the full state, from which ``--restart`` continues bit for bit.
"""

from __future__ import annotations

import csv
import io
import json
import os
import tempfile
from xml.sax.saxutils import quoteattr

import numpy as np

MONITOR_COLUMNS = (
    "t", "step", "dt", "kinetic", "potential", "internal", "momentum_x", "momentum_y",
    "max_speed",
)
FRONT_COLUMNS = ("front_x", "column_h")


def atomic_write(path: str, write) -> str:
    """Call ``write(tmp_path)``, then move the temporary file onto ``path``."""
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".tmp-", suffix=os.path.splitext(path)[1])
    os.close(fd)
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def atomic_text(path: str, text: str) -> str:
    """Write ``text`` to ``path`` atomically."""

    def w(tmp):
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(text)

    return atomic_write(path, w)


def save_npz(path: str, **arrays) -> str:
    """``np.savez`` to ``path`` atomically (no ``.npz`` appended)."""

    def w(tmp):
        with open(tmp, "wb") as f:
            np.savez(f, **arrays)

    return atomic_write(path, w)


def check_writable(out: str) -> None:
    """Create ``out`` and write a probe file in it, or raise ``ValueError`` naming it."""
    try:
        os.makedirs(out, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=out, prefix=".probe-")
        os.close(fd)
        os.unlink(tmp)
    except OSError as exc:
        raise ValueError(f"out: cannot write to {out!r}: {exc}") from None


def snapshot(out: str, index: int, state: dict, t: float, step: int) -> dict:
    """Write snapshot ``index`` as npz and vtu; return their paths."""
    import meshio

    base = os.path.join(out, "snapshots", f"snap_{index:05d}")
    paths = {"npz": save_npz(base + ".npz", t=t, step=step, **state)}
    x = state["x"]
    n = len(x)
    pts = np.column_stack([x, np.zeros(n)])
    v3 = np.column_stack([state["v"], np.zeros(n)])
    mesh = meshio.Mesh(
        pts,
        [("vertex", np.arange(n, dtype=np.int64)[:, None])],
        point_data={
            "p": state["p"],
            "rho": state["rho"],
            "v": v3,
            "fluid": state["fluid"].astype(np.int32),
        },
    )
    paths["vtu"] = atomic_write(base + ".vtu", lambda tmp: meshio.write(tmp, mesh, "vtu"))
    return paths


def write_pvd(out: str, entries: list[tuple[float, str]]) -> str:
    """The ParaView time series of the VTU snapshots (``(t, relative path)`` pairs)."""
    lines = ['<?xml version="1.0"?>',
             '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
             "  <Collection>"]
    for t, rel in entries:
        lines.append(f'    <DataSet timestep="{t:.9g}" group="" part="0" file={quoteattr(rel)}/>')
    lines += ["  </Collection>", "</VTKFile>", ""]
    return atomic_text(os.path.join(out, "particles.pvd"), "\n".join(lines))


def monitor_columns(monitors: dict) -> list[str]:
    """The CSV columns present in ``monitors`` (the front columns only for the dam break)."""
    cols = list(MONITOR_COLUMNS)
    cols += [c for c in FRONT_COLUMNS if c in monitors]
    return cols


def write_monitors(out: str, monitors: dict) -> str:
    """``monitors.csv`` from a dict of equal-length columns (exact repr of each float)."""
    cols = monitor_columns(monitors)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for row in zip(*(monitors[c] for c in cols), strict=False):
        w.writerow([int(v) if c == "step" else repr(float(v)) for c, v in zip(cols, row, strict=False)])
    return atomic_text(os.path.join(out, "monitors.csv"), buf.getvalue())


def read_monitors(path: str) -> dict:
    """Read a ``monitors.csv`` back into a dict of arrays."""
    with open(path, encoding="utf-8") as f:
        rows = list(csv.reader(f))
    cols = rows[0]
    data = np.array([[float(v) for v in r] for r in rows[1:]]).reshape(-1, len(cols))
    out = {c: data[:, k] for k, c in enumerate(cols)}
    if "step" in out:
        out["step"] = out["step"].astype(np.int64)
    return out


def save_checkpoint(out: str, ck: dict, m, fluid, run: dict) -> str:
    """``checkpoint.npz``: the core's checkpoint arrays, masses, kinds and the run record."""
    return save_npz(
        os.path.join(out, "checkpoint.npz"),
        m=m,
        fluid=fluid,
        run=np.array(json.dumps(run)),
        **{k: np.asarray(v) for k, v in ck.items()},
    )


def load_checkpoint(folder: str) -> tuple[dict, dict]:
    """``(checkpoint arrays, run record)`` from ``folder/checkpoint.npz``."""
    path = os.path.join(folder, "checkpoint.npz")
    if not os.path.exists(path):
        raise ValueError(f"restart: no checkpoint.npz in {folder!r}")
    with np.load(path) as z:
        ck = {k: z[k] for k in z.files}
    run = json.loads(str(ck.pop("run")))
    for k in ("t", "dt", "dt0"):
        ck[k] = float(ck[k])
    for k in ("step", "verlet_builds"):
        ck[k] = int(ck[k])
    for k, v in ck.items():
        if isinstance(v, np.ndarray):
            ck[k] = np.ascontiguousarray(v)
    return ck, run
