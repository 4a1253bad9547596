"""Contour snapshots of a run's displacement on its outer faces (the paper's Figs. 7-8).

Reads ``fields.xdmf`` of a 3-D run (the mesh state plus the displacement
frames) and draws the outer faces of the body, in the deformed configuration,
coloured by the displacement magnitude, at a few times.
"""

from __future__ import annotations

import numpy as np

# meshio/VTK hexahedron faces (node indices within a cell)
HEX_FACES = ((0, 1, 2, 3), (4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7))


def boundary_quads(cells: np.ndarray) -> np.ndarray:
    """Faces of a hexahedral mesh that belong to one cell only, as (nfaces, 4) node ids."""
    faces = np.concatenate([cells[:, list(f)] for f in HEX_FACES])
    key = np.sort(faces, axis=1)
    _, inverse, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    return faces[counts[inverse.ravel()] == 1]


def read_frames(xdmf):
    """(points, cells, [(t, displacement)]) of a fields.xdmf time series."""
    import meshio

    with meshio.xdmf.TimeSeriesReader(str(xdmf)) as reader:
        points, blocks = reader.read_points_cells()
        frames = []
        for k in range(reader.num_steps):
            t, pd, _ = reader.read_data(k)
            frames.append((float(t), pd["displacement"]))
    return points, blocks[0].data, frames


def snapshot_figure(xdmf, png, times=None, title="", view=(25, 35)):
    """Draw the deformed outer faces at (the frames nearest to) ``times``; return the frame times."""
    # the object API on an Agg canvas: never pyplot, so the caller's backend is left alone
    from matplotlib import colormaps
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize
    from matplotlib.figure import Figure
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    points, cells, frames = read_frames(xdmf)
    if cells.shape[1] != 8:
        raise ValueError("snapshots are drawn for hexahedral meshes")
    ts = np.array([t for t, _ in frames])
    if times is None:
        pos = ts[ts > 0]
        times = np.geomspace(pos[0], pos[-1], 4) if len(pos) else ts[-1:]
    picks = sorted({int(np.argmin(np.abs(np.log(np.maximum(ts, 1e-300)) - np.log(t)))) for t in times})
    quads = boundary_quads(cells)
    umax = max(float(np.max(np.linalg.norm(frames[k][1], axis=1))) for k in picks) or 1.0
    fig = Figure(figsize=(3.2 * len(picks), 3.6))
    FigureCanvasAgg(fig)
    cmap = colormaps["viridis"]
    extent = float(np.max(points + frames[picks[-1]][1]))
    for i, k in enumerate(picks):
        t, u = frames[k]
        x = points + u
        mag = np.linalg.norm(u, axis=1)[quads].mean(axis=1)
        ax = fig.add_subplot(1, len(picks), i + 1, projection="3d")
        ax.add_collection3d(Poly3DCollection(x[quads], facecolors=cmap(mag / umax), edgecolor="k", linewidths=0.2))
        ax.set_xlim(0, extent)
        ax.set_ylim(0, extent)
        ax.set_zlim(0, extent)
        ax.view_init(*view)
        ax.set_title(f"tbar = {t:.3g}", fontsize=9)
        ax.set_axis_off()
    sm = ScalarMappable(cmap=cmap, norm=Normalize(0, umax))
    fig.colorbar(sm, ax=fig.axes, shrink=0.6, label="|u| (mesh units)")
    fig.suptitle(title)
    fig.savefig(png, dpi=110)
    return [float(ts[k]) for k in picks]
