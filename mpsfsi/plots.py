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
