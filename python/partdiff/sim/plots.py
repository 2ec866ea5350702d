"""Figures of a simulation: particles coloured by pressure (the document's Fig. 8.1),
an animated GIF of the frames, the monitored quantities, and the dam-break surge front
against Martin & Moyce (1952)."""

from __future__ import annotations

import os

import numpy as np

from .outputs import atomic_write


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def pressure_frame(path: str, state: dict, t: float, title: str, plim: tuple, box) -> str:
    """Particles coloured by pressure (Pa) with a colour bar; walls in grey."""
    plt = _plt()
    x, fl = state["x"], state["fluid"]
    w, h = box[2] - box[0], box[3] - box[1]
    fig, ax = plt.subplots(figsize=(7.0, max(2.5, 7.0 * h / w * 0.9)))
    size = max(0.5, 12000.0 / max(len(x), 1))
    ax.scatter(x[~fl, 0], x[~fl, 1], s=size, c="0.6", marker="s", linewidths=0)
    sc = ax.scatter(x[fl, 0], x[fl, 1], s=size, c=state["p"][fl], cmap="viridis",
                    vmin=plim[0], vmax=plim[1], linewidths=0)
    fig.colorbar(sc, ax=ax, label="pressure p [Pa]", fraction=0.046, pad=0.03)
    ax.set_aspect("equal")
    ax.set_xlim(box[0], box[2])
    ax.set_ylim(box[1], box[3])
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title, fontsize=9)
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


def front_plot(path: str, runs: dict, a: float, g: float = 9.81) -> str:
    """Z/a against T = t√(2g/a) for ``runs`` (label -> monitors) and the experiment."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4.2))
    for label, mon in runs.items():
        ax.plot(mon["t"] * np.sqrt(2 * g / a), mon["front_x"] / a, label=label)
    for width, (tt, z) in martin_moyce().items():
        ax.plot(tt, z, "o", mfc="none", label=f"Martin & Moyce 1952, a = {width} in")
    ax.set_xlim(0, 4.2)
    ax.set_ylim(0.9, 4.2)
    ax.set_xlabel("T = t √(2g/a)")
    ax.set_ylabel("Z / a (surge front)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=120, format="png", bbox_inches="tight"))
    plt.close(fig)
    return path
