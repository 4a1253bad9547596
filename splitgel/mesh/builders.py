"""Structured builders: boxes, layers on a substrate, axisymmetric disk sections, annular plates."""

from __future__ import annotations

import numpy as np
import skfem

from ..errors import InputError

_KINDS_3D = {"hex": skfem.MeshHex, "tet": skfem.MeshTet}
_KINDS_2D = {"quad": skfem.MeshQuad, "tri": skfem.MeshTri}
_AXES = "xyz"


def _check_cells(cells, ndim):
    cells = np.atleast_1d(np.asarray(cells))
    if cells.size == 1:
        cells = np.repeat(cells, ndim)
    if cells.size != ndim or np.any(cells < 1) or np.any(cells != np.round(cells)):
        raise InputError(f"cells must be {ndim} positive integers, got {cells.tolist()}")
    return [int(c) for c in cells]


def _check_lengths(lengths):
    lengths = [float(v) for v in np.atleast_1d(lengths)]
    if len(lengths) not in (2, 3):
        raise InputError(f"a box needs 2 or 3 lengths, got {len(lengths)}")
    if not all(np.isfinite(v) and v > 0 for v in lengths):
        raise InputError(f"box lengths must be positive, got {lengths}")
    return lengths


def graded_axis(L: float, n: int, g: float = 1.0) -> np.ndarray:
    """``n + 1`` nodes on ``[0, L]`` whose cell sizes fall geometrically by the factor ``g``.

    ``g`` is the size of the first cell (at 0) over the size of the last (at L): ``g > 1``
    puts small cells at ``x = L``, where the bath sits in the shipped scenes and the
    diffusion front is steepest; 1 is uniform.
    """
    if not (np.isfinite(g) and g > 0):
        raise InputError(f"mesh.grading must be positive, got {g!r}")
    if n == 1 or g == 1.0:
        return np.linspace(0.0, L, n + 1)
    sizes = (1.0 / g) ** (np.arange(n) / (n - 1))
    x = np.concatenate([[0.0], np.cumsum(sizes)])
    return L * x / x[-1]


def _grid(lengths, cells, kind, default, grading=None):
    ndim = len(lengths)
    table = _KINDS_3D if ndim == 3 else _KINDS_2D
    kind = kind or default
    if kind not in table:
        raise InputError(f"mesh kind {kind!r} is not a {ndim}-D kind; use one of {sorted(table)}")
    cells = _check_cells(cells, ndim)
    grading = np.broadcast_to(np.asarray(1.0 if grading is None else grading, float), (ndim,))
    axes = [graded_axis(L, n, g) for L, n, g in zip(lengths, cells, grading)]
    return table[kind].init_tensor(*axes)


def _plane_tags(mesh, lengths, names):
    """Facets on the planes x_k = 0 and x_k = L_k, under the given names.

    Matching is on facet midpoints with a tolerance relative to the length, so
    the tags survive round-off in the coordinates.
    """
    tags = {}
    for k, L in enumerate(lengths):
        tol = 1e-9 * L
        lo, hi = names[k]
        tags[lo] = mesh.facets_satisfying(lambda x, k=k, tol=tol: np.abs(x[k]) < tol, boundaries_only=True)
        tags[hi] = mesh.facets_satisfying(lambda x, k=k, L=L, tol=tol: np.abs(x[k] - L) < tol,
                                          boundaries_only=True)
    return mesh.with_boundaries(tags)


def box(lengths, cells, kind=None, grading=None):
    """A box ``[0, L1] x [0, L2] (x [0, L3])`` of structured cells.

    Parameters
    ----------
    lengths : sequence of 2 or 3 floats
        Edge lengths in the mesh (initial, pre-swollen) state; 2 gives a 2-D mesh.
    cells : int or sequence of int
        Cells per direction (tets/tris split each hex/quad).
    kind : {"hex", "tet"} in 3-D, {"quad", "tri"} in 2-D; default hex / quad.
    grading : float or sequence of float, optional
        Per axis, the first cell's size over the last's (:func:`graded_axis`).

    Returns
    -------
    skfem.Mesh
        With boundaries ``xmin, xmax, ymin, ymax`` (and ``zmin, zmax`` in 3-D).
    """
    lengths = _check_lengths(lengths)
    mesh = _grid(lengths, cells, kind, "hex" if len(lengths) == 3 else "quad", grading)
    names = [(f"{a}min", f"{a}max") for a in _AXES[: len(lengths)]]
    return _plane_tags(mesh, lengths, names)


def layer(width, thickness, cells, kind=None, grading=None):
    """A layer of gel on a substrate: thickness along the last axis.

    Parameters
    ----------
    width : float or (float, float)
        In-plane extent: a float gives a 2-D section (x across, y through the
        thickness); a pair gives a 3-D slab (x, y in plane, z through the thickness).
    thickness : float
        Layer thickness in the mesh state.
    cells : sequence of int
        Cells per direction, the last one through the thickness.
    kind : str, optional
        Element shape as in :func:`box`.
    grading : float or sequence of float, optional
        As in :func:`box` (the last axis: small cells at the top).

    Returns
    -------
    skfem.Mesh
        Boundaries ``bottom`` (substrate), ``top`` (bath), ``left``, ``right`` and,
        in 3-D, ``front`` (y = 0) and ``back`` (y = width[1]).
    """
    widths = [float(w) for w in np.atleast_1d(width)]
    lengths = _check_lengths(widths + [float(thickness)])
    mesh = _grid(lengths, cells, kind, "hex" if len(lengths) == 3 else "quad", grading)
    if len(lengths) == 2:
        names = [("left", "right"), ("bottom", "top")]
    else:
        names = [("left", "right"), ("front", "back"), ("bottom", "top")]
    return _plane_tags(mesh, lengths, names)


def axisym_disk(radius, thickness, cells, kind="quad", grading=None):
    """The r-z section of a disk for axisymmetric mechanics (x = r, y = z).

    Parameters
    ----------
    radius, thickness : float
        Disk radius and thickness in the mesh state.
    cells : int or (int, int)
        Cells along r and along z.
    kind : {"quad", "tri"}
    grading : float or (float, float), optional
        As in :func:`box`: small cells at ``outer`` (r) and at ``top`` (z).

    Returns
    -------
    skfem.Mesh
        2-D mesh of ``[0, radius] x [0, thickness]`` with boundaries ``axis``
        (r = 0), ``outer`` (r = radius), ``bottom`` (z = 0), ``top`` (z = thickness).
    """
    lengths = _check_lengths([radius, thickness])
    mesh = _grid(lengths, cells, kind, "quad", grading)
    return _plane_tags(mesh, lengths, [("axis", "outer"), ("bottom", "top")])


def annulus(r_in, r_out, height, cells):
    """A full annular plate of structured hexes, swept around the z axis.

    The sweep maps the box ``[r_in, r_out] x [0, 2 pi) x [0, height]`` in (r, theta, z)
    onto the plate; the nodes at theta = 2 pi are those at theta = 0 (one seam of shared
    nodes, no duplicated or periodic faces), so the transport sees a closed ring. The
    sweep is orientation preserving (r > 0), so each hex keeps scikit-fem's vertex order.

    Parameters
    ----------
    r_in, r_out : float
        Inner and outer radii in the mesh state, ``0 < r_in < r_out``.
    height : float
        Thickness along z.
    cells : sequence of 3 int
        ``[n_r, n_theta, n_z]``; ``n_theta >= 3``.

    Returns
    -------
    skfem.MeshHex
        Boundaries ``inner`` (r = r_in), ``outer`` (r = r_out), ``bottom`` (z = 0) and
        ``top`` (z = height).  The rim is a polygon of ``n_theta`` sides: the volume is
        ``n_theta/2 sin(2 pi/n_theta) (r_out^2 - r_in^2) height``.
    """
    r_in, r_out, height = (float(v) for v in (r_in, r_out, height))
    if not (np.isfinite([r_in, r_out, height]).all() and 0 < r_in < r_out and height > 0):
        raise InputError(f"an annulus needs 0 < r_in < r_out and height > 0, got {[r_in, r_out, height]}")
    n_r, n_t, n_z = _check_cells(cells, 3)
    if n_t < 3:
        raise InputError(f"an annulus needs at least 3 cells around, got {n_t}")
    # the (r, theta-index, z) box; init_tensor numbers nodes with the first axis fastest
    box_ = skfem.MeshHex.init_tensor(np.linspace(r_in, r_out, n_r + 1), np.arange(n_t + 1.0),
                                     np.linspace(0.0, height, n_z + 1))
    ir = np.rint((box_.p[0] - r_in) / (r_out - r_in) * n_r).astype(np.int64)
    it = np.rint(box_.p[1]).astype(np.int64) % n_t  # theta = 2 pi is theta = 0
    iz = np.rint(box_.p[2] / height * n_z).astype(np.int64)
    new = ir + (n_r + 1) * (it + n_t * iz)  # one number per distinct node
    t = new[box_.t]
    idx = np.arange((n_r + 1) * n_t * (n_z + 1))
    i_r, i_t, i_z = idx % (n_r + 1), (idx // (n_r + 1)) % n_t, idx // ((n_r + 1) * n_t)
    r = r_in + (r_out - r_in) * i_r / n_r
    th = 2.0 * np.pi * i_t / n_t
    p = np.vstack([r * np.cos(th), r * np.sin(th), height * i_z / n_z])
    mesh = skfem.MeshHex(p, t)
    # boundaries by node indices (facet midpoints of the chords lie inside the circles)
    on = {"inner": i_r == 0, "outer": i_r == n_r, "bottom": i_z == 0, "top": i_z == n_z}
    bnd = mesh.boundary_facets()
    tags = {name: bnd[np.all(mask[mesh.facets[:, bnd]], axis=0)] for name, mask in on.items()}
    return mesh.with_boundaries(tags)
