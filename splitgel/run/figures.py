"""PNG figures every run writes: histories at the probes (the paper's Fig. 10 style)."""

from __future__ import annotations

import csv

import numpy as np


def read_history(path) -> dict:
    """history.csv as a dict of float arrays (one per column)."""
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    if not rows:
        return {}
    # an empty field is a value not computed (nothing non-finite is ever written): NaN here
    return {k: np.array([float(r[k]) if r[k] not in ("", None) else np.nan for r in rows]) for k in rows[0]}


def history_figure(rd, title: str) -> None:
    """figures/history.png: probe stretch (and T, mu where solved) against tbar, titled ``title`` (scene.name)."""
    # the object API on an Agg canvas: never pyplot, so the caller's backend is left alone
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    h = read_history(rd.path / "history.csv")
    if not h or len(h["tbar"]) < 2:
        return
    t = h["tbar"]
    pos = t > 0
    groups = [("stretch", "stretch J^(1/3)"), ("T", "T (K)"), ("mu", "mu (kT)")]
    present = [(suffix, label) for suffix, label in groups if any(k.endswith("." + suffix) for k in h)]
    if not present:
        present = [("volume_ratio", "volume ratio")]
    fig = Figure(figsize=(6, 2.6 * len(present) + 0.6))
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(present), 1, sharex=True, squeeze=False)
    for ax, (suffix, label) in zip(axes[:, 0], present):
        keys = [k for k in h if k.endswith("." + suffix)] or ["volume_ratio"]
        for k in keys:
            ax.semilogx(t[pos], h[k][pos], label=k.split(".")[0])
        ax.set_ylabel(label)
        ax.grid(True, which="both", alpha=0.3)
        if len(keys) > 1:
            ax.legend(fontsize=8)
    axes[-1, 0].set_xlabel("tbar = D t / L^2")
    axes[0, 0].set_title(title)
    fig.tight_layout()
    fig.savefig(rd.path / "figures" / "history.png", dpi=110)
