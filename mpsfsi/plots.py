"""Comparison plots written next to a run's summary (matplotlib, no screen needed)."""
from __future__ import annotations

from pathlib import Path


def compare(path: str | Path, title: str, panels: list[dict]) -> Path:
    """Save side-by-side panels of measured curves against references.

    Parameters
    ----------
    path : path-like
        PNG file to write.
    title : str
    panels : list of dict
        Each with ``x``, ``xlabel``, ``ylabel``, ``curves`` (list of
        ``(label, x, y, style)``) and optional ``hlines`` (list of ``(label, y)``).

    Returns
    -------
    pathlib.Path
        The PNG file written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(panels), figsize=(5.5 * len(panels), 4), squeeze=False)
    for ax, panel in zip(axes[0], panels):
        for label, x, y, style in panel["curves"]:
            ax.plot(x, y, style, label=label)
        for label, y in panel.get("hlines", []):
            ax.axhline(y, color="k", ls="--", lw=1, label=label)
        ax.set_xlabel(panel["xlabel"])
        ax.set_ylabel(panel["ylabel"])
        ax.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def snapshot(run_dir: str | Path, t: float, path: str | Path, z: float | None = None,
             window: tuple[float, float, float, float] | None = None, title: str | None = None) -> Path:
    """Save the frame of a run folder nearest to time ``t`` (s): particles coloured by
    pressure, walls grey, and each body's deformed mesh (its VTU frames; x-y view).

    Parameters
    ----------
    run_dir : path-like
        A folder written by ``simulate(..., out=run_dir)`` or ``mpsfsi run``.
    t : float, s
    path : path-like
        PNG file to write.
    z : float, optional, m
        In 3D, show the particles within one spacing of this plane (default: all).
    window : (x0, x1, y0, y1), optional, m
        The region shown (default: everything).
    title : str, optional
        Shown before the frame's time (default: the folder's name).

    Returns
    -------
    pathlib.Path
        The PNG file written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import meshio
    import numpy as np

    from mpsfsi.fluid import FLUID
    from mpsfsi.io.vtk import read_pvd

    run_dir = Path(run_dir)

    def frame(name):
        frames = read_pvd(run_dir / f"{name}.pvd")
        t_frame, file = min(frames, key=lambda f: abs(f[0] - t))
        return t_frame, meshio.read(file)

    t_frame, parts = frame("particles")
    x, kind, p = parts.points, parts.point_data["kind"], parts.point_data["pressure"]
    keep = np.ones(len(x), bool)
    if z is not None:
        keep = np.abs(x[:, 2] - z) <= np.min(np.diff(np.unique(np.round(x[:, 0], 9))))
    fig, ax = plt.subplots(figsize=(9, 4.5))
    fluid = keep & (kind == FLUID)
    ax.scatter(x[keep & ~fluid, 0], x[keep & ~fluid, 1], s=4, c="0.75", lw=0)
    sc = ax.scatter(x[fluid, 0], x[fluid, 1], s=6, c=p[fluid], cmap="viridis", lw=0)
    fig.colorbar(sc, ax=ax, label="pressure (Pa)")
    for pvd in sorted(run_dir.glob("*.pvd")):
        if pvd.stem == "particles":
            continue
        _, body = frame(pvd.stem)
        q = body.points + body.point_data["displacement"]
        hexes = body.cells_dict["hexahedron"]
        for a, b in ((0, 1), (1, 2), (2, 3), (3, 0)):  # the edges of each hexahedron's bottom face
            seg = np.stack([q[hexes[:, a]], q[hexes[:, b]]], axis=1)
            ax.plot(seg[..., 0].T, seg[..., 1].T, color="crimson", lw=0.8)
    if window is not None:
        ax.set_xlim(window[:2])
        ax.set_ylim(window[2:])
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"{title or run_dir.name}, t = {t_frame:.3f} s")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)
