"""Plots of homogeneous equilibrium curves (stable solid, unstable dashed, folds marked).

Uses matplotlib's object API with the Agg canvas, so it never touches pyplot's
global backend state and works headless.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

LABELS = {
    "J": "swelling ratio J",
    "stretch": "stretch J^(1/3)",
    "lateral_stretch": "lateral stretch l1 = l2",
    "thickness_stretch": "thickness stretch l3",
    "s33": "s33 (kT/nu)",
    "s11": "s11 (kT/nu)",
}


def quantity(eq, J, T, name):
    """``name`` (``J``, ``stretch`` or a derived key of ``eq``) at swelling ratio ``J``."""
    J = np.asarray(J, dtype=float)
    if name == "J":
        return J
    if name == "stretch":
        return np.cbrt(J)
    return eq.derived(J)[name]


def draw(ax, eq, T_lo, T_hi, y="J", label=None, color=None, scale=None, points=600):
    """Draw every branch of ``eq`` over ``[T_lo, T_hi]`` on ``ax``.

    Parameters
    ----------
    y : str
        Quantity on the vertical axis (see :func:`quantity`).
    scale : callable, optional
        ``scale(T, values)`` applied before plotting (e.g. a change of stress unit).

    Returns
    -------
    list of (T, value)
        The turning points drawn.
    """
    line = None
    for br in eq.branches(T_lo, T_hi, points):
        v = quantity(eq, br.J, br.T, y)
        if scale is not None:
            v = scale(br.T, v)
        kw = {"color": color if line is None else line.get_color()}
        (ln,) = ax.plot(br.T, v, "-" if br.stable else "--",
                        label=label if line is None else None, **kw)
        line = line or ln
    folds = []
    for tp in eq.turning_points():
        if T_lo <= tp.T <= T_hi:
            v = quantity(eq, np.array([tp.J]), tp.T, y)
            if scale is not None:
                v = scale(np.array([tp.T]), v)
            folds.append((tp.T, float(v[0])))
    if folds:
        ax.plot(*zip(*folds), "o", mfc="none", color=line.get_color() if line else "k")
    return folds


def new_figure(figsize=(6.0, 4.5), ncols=1):
    """A figure with an Agg canvas and ``ncols`` axes side by side (one axes if 1)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    if ncols == 1:
        return fig, fig.add_subplot(1, 1, 1)
    return fig, fig.subplots(1, ncols)


def save(fig, path) -> Path:
    """Write ``fig`` as a PNG, creating the folder."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    return path


def plot_curve(eq, T_lo, T_hi, path, y="J", states=(), title=None, logy=None):
    """One equilibrium curve as a PNG: branches, folds (circles) and ``states`` (crosses)."""
    fig, ax = new_figure()
    draw(ax, eq, T_lo, T_hi, y=y, label=eq.kind)
    if states:
        ax.plot([s.T for s in states],
                [float(quantity(eq, np.array([s.J]), s.T, y)[0]) for s in states],
                "x", color="k", label="states")
    ax.set_xlabel("T (K)")
    ax.set_ylabel(LABELS.get(y, y))
    if logy if logy is not None else y == "J":
        ax.set_yscale("log")
    ax.set_title(title or f"{eq!r}: solid stable, dashed unstable, o folds", fontsize=9)
    ax.legend(fontsize=8)
    return save(fig, path)
