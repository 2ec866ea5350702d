"""Figures of a simulation: particles (Voronoi runs: their closed cells) coloured by
pressure (the document's Fig. 8.1), an animated GIF of the frames, the monitored
quantities, and the dam-break surge front against Martin & Moyce (1952)."""

from __future__ import annotations

import os

import numpy as np

from .outputs import atomic_write


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def voronoi_polygons(x, cells: dict, max_angle: float | None = None):
    """The closed cells the Voronoi scheme uses at positions ``x``, as polygons.

    The cells come from the Rust geometry (:func:`partdiff._core.sim_voronoi_cells`, the
    closure of ``src/sim/voronoi.rs``): disks of radius ``eta * spacing`` at a free
    surface, the periodic closure along periodic axes; each polygon is the cell whose area
    is the particle's ``V_a``, its disk arcs split into chords of at most ``max_angle``
    radians (default 10°, see ``VoronoiGeometry::cell_polygons``). A cell that reaches
    across a periodic side is repeated, shifted by the period, on the other side.

    Parameters
    ----------
    x : (n, 2) array_like
        Positions of all particles (fluid and wall), wrapped into the period.
    cells : dict
        ``spacing``, ``eta``, ``lo``, ``hi``, ``periodic``: the run's (the driver's
        ``cells`` argument of :func:`pressure_frame`).
    max_angle : float, optional

    Returns
    -------
    polygons : list of (k, 2) ndarray
        Counter-clockwise; first one per particle in order, then the periodic copies.
    owner : (len(polygons),) ndarray of intp
        The particle of each polygon.
    """
    from .. import _core

    x = np.ascontiguousarray(x, dtype=np.float64)
    kw = {} if max_angle is None else {"max_angle": float(max_angle)}
    lo = tuple(float(c) for c in cells["lo"])
    hi = tuple(float(c) for c in cells["hi"])
    periodic = tuple(bool(p) for p in cells["periodic"])
    indptr, verts = _core.sim_voronoi_cells(
        x, lo, hi, periodic, spacing=float(cells["spacing"]), eta=float(cells["eta"]), **kw
    )
    polys = np.split(verts, indptr[1:-1])
    owner = np.arange(len(polys))
    for axis in (0, 1):
        if not periodic[axis]:
            continue
        period = hi[axis] - lo[axis]
        shift = np.zeros(2)
        shift[axis] = period
        extra, extra_owner = [], []
        for poly, a in zip(polys, owner, strict=True):
            c = poly[:, axis]
            if c.min() < lo[axis]:
                extra.append(poly + shift)
                extra_owner.append(a)
            if c.max() > hi[axis]:
                extra.append(poly - shift)
                extra_owner.append(a)
        polys = polys + extra
        owner = np.concatenate([owner, np.asarray(extra_owner, dtype=owner.dtype)])
    return polys, owner


def frame_figure(state: dict, title: str, plim: tuple, box, cells: dict | None = None):
    """The figure of :func:`pressure_frame` (not saved): fluid coloured by pressure (Pa)
    with a colour bar, walls in grey; particles as dots, or with ``cells`` (a Voronoi run,
    see :func:`voronoi_polygons`) the closed cells as polygons with thin edges."""
    plt = _plt()
    x, fl = state["x"], state["fluid"]
    w, h = box[2] - box[0], box[3] - box[1]
    fig, ax = plt.subplots(figsize=(7.0, max(2.5, 7.0 * h / w * 0.9)))
    if cells is None:
        size = max(0.5, 12000.0 / max(len(x), 1))
        ax.scatter(x[~fl, 0], x[~fl, 1], s=size, c="0.6", marker="s", linewidths=0)
        mappable = ax.scatter(x[fl, 0], x[fl, 1], s=size, c=state["p"][fl], cmap="viridis",
                              vmin=plim[0], vmax=plim[1], linewidths=0)
    else:
        from matplotlib.collections import PolyCollection

        polys, owner = voronoi_polygons(x, cells)
        is_fluid = fl[owner]
        walls = [p for p, f in zip(polys, is_fluid, strict=True) if not f]
        fluid = [p for p, f in zip(polys, is_fluid, strict=True) if f]
        # edges thin against the cells: a cell is about 0.75 * 7 in * 72 pt/in * Δx / width
        cell_pt = 378.0 * float(cells["spacing"]) / w
        lw = float(np.clip(0.06 * cell_pt, 0.05, 0.3))
        ax.add_collection(PolyCollection(walls, facecolors="0.6", edgecolors="0.45",
                                         linewidths=lw))
        mappable = PolyCollection(fluid, array=state["p"][owner[is_fluid]], cmap="viridis",
                                  edgecolors="0.1", linewidths=lw)
        mappable.set_clim(plim[0], plim[1])
        ax.add_collection(mappable)
    fig.colorbar(mappable, ax=ax, label="pressure p [Pa]", fraction=0.046, pad=0.03)
    ax.set_aspect("equal")
    ax.set_xlim(box[0], box[2])
    ax.set_ylim(box[1], box[3])
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title, fontsize=9)
    return fig


def pressure_frame(path: str, state: dict, t: float, title: str, plim: tuple, box,
                   cells: dict | None = None) -> str:
    """A PNG of the state, the document's Fig. 8.1: fluid coloured by pressure (Pa) with a
    colour bar, walls in grey; with ``cells`` (Voronoi runs: ``spacing``, ``eta``, ``lo``,
    ``hi``, ``periodic``) the particles' closed Voronoi cells, else dots."""
    plt = _plt()
    fig = frame_figure(state, title, plim, box, cells)
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=100, format="png", bbox_inches="tight"))
    plt.close(fig)
    return path


def gif(path: str, frames: list[str], fps: float = 8.0) -> str | None:
    """An animated GIF of PNG ``frames`` (Pillow, matplotlib's image dependency)."""
    if not frames:
        return None
    from PIL import Image

    imgs = [Image.open(f).convert("RGB") for f in frames]
    size = imgs[0].size
    imgs = [im.resize(size) for im in imgs]

    def w(tmp):
        imgs[0].save(tmp, format="GIF", save_all=True, append_images=imgs[1:],
                     duration=int(1000 / fps), loop=0)

    return atomic_write(path, w)


def monitors_plot(path: str, monitors: dict, title: str) -> str:
    """Energies, momentum and largest speed against time."""
    plt = _plt()
    t = monitors["t"]
    panels = [("energy [J/m]", ("kinetic", "potential", "internal")),
              ("momentum [kg/s per m]", ("momentum_x", "momentum_y")),
              ("max speed [m/s]", ("max_speed",))]
    if "front_x" in monitors:
        panels.append(("front / column [m]", ("front_x", "column_h")))
    fig, axs = plt.subplots(len(panels), 1, figsize=(7, 2.2 * len(panels)), sharex=True)
    for ax, (label, keys) in zip(axs, panels, strict=False):
        for k in keys:
            y = monitors[k]
            if k == "potential":
                y = y - y[0]
                k = "potential − initial"
            ax.plot(t, y, label=k)
        if label.startswith("energy"):
            e = monitors["kinetic"] + monitors["potential"] + monitors["internal"]
            ax.plot(t, e - monitors["potential"][0], "k--", lw=0.8, label="total − initial pot.")
        ax.set_ylabel(label, fontsize=8)
        ax.legend(fontsize=7)
    axs[-1].set_xlabel("t [s]")
    axs[0].set_title(title, fontsize=9)
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=100, format="png", bbox_inches="tight"))
    plt.close(fig)
    return path


def martin_moyce() -> dict:
    """The Martin & Moyce (1952) surge-front data shipped with the package:
    ``{column width in inches: (T, Z/a)}``."""
    path = os.path.join(os.path.dirname(__file__), "data", "martin_moyce_1952.csv")
    raw = np.loadtxt(path, delimiter=",", comments="#", skiprows=4)
    out = {}
    for a in np.unique(raw[:, 0]):
        sel = raw[:, 0] == a
        out[float(a)] = (raw[sel, 1], raw[sel, 2])
    return out


def front_plot(path: str, runs: dict, a: float, g: float = 9.81,
               T_max: float = 4.2) -> str:
    """Z/a against T = t√(2g/a) for ``runs`` (label -> monitors) and the experiment,
    for T ≤ ``T_max``."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4.2))
    for label, mon in runs.items():
        ax.plot(mon["t"] * np.sqrt(2 * g / a), mon["front_x"] / a, label=label)
    for width, (tt, z) in martin_moyce().items():
        sel = tt <= T_max
        ax.plot(tt[sel], z[sel], "o", mfc="none", label=f"Martin & Moyce 1952, a = {width} in")
    ax.set_xlim(0, T_max)
    ax.set_ylim(0.9, 4.2 if T_max >= 4.2 else None)
    ax.set_xlabel("T = t √(2g/a)")
    ax.set_ylabel("Z / a (surge front)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=120, format="png", bbox_inches="tight"))
    plt.close(fig)
    return path
