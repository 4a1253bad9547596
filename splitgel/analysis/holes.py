"""Shapes of holes in a deformed film: aspect ratio, orientation and opening of each hole's rim.

Used by the holey film (``studies/fig13_holey_film.py``, docs/holey_film.md): a unit cell with
quarter holes at its corners and mirror symmetry on its sides.  A hole's rim at one height is the
closed polygon of its wall's nodes, deformed (mesh point + displacement).  A quarter rim is
completed by mirroring it across the two symmetry planes through the hole's centre (the cell's
sides), which is exact for a mirror-symmetric solution.

The shape is measured by the polygon's **area moments** (Green's theorem, so that the uneven
spacing of the nodes along the rim does not weigh in)::

    A = integral dA,   c = (1/A) integral x dA,   S = integral (x - c)(x - c)^T dA

For an ellipse of semi-axes a >= b, ``S = (A/4) diag(a^2, b^2)`` in its axes, so the
**aspect ratio** ``sqrt(s_max / s_min)`` is ``a/b``, the **semi-axes** are ``2 sqrt(s/A)``,
and the **orientation** is the angle of the major eigenvector (degrees in [0, 180)).  The
**opening** is the smallest width of the hole across its major axis over the central half of
its length (an ellipse's is ``sqrt(3) b``): a slit's faces touch when it reaches 0.

Nothing here solves anything: the functions take arrays and return numbers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["HoleShape", "area_moments", "corner_holes", "full_rim", "hole_shape", "perpendicular_pattern",
           "rim_nodes", "shapes_at"]


@dataclass(frozen=True)
class HoleShape:
    """The measured shape of one hole's rim.

    Attributes
    ----------
    aspect : float
        Major over minor semi-axis of the equivalent ellipse (same area moments), >= 1.
    angle : float
        Orientation of the major axis, degrees in [0, 180) from the x axis.
    a, b : float
        Semi-axes of the equivalent ellipse, ``a >= b``.
    area : float
        Area enclosed by the rim.
    opening : float
        Smallest width across the major axis over the central half of the hole's length.
    centroid : tuple of float
    """

    aspect: float
    angle: float
    a: float
    b: float
    area: float
    opening: float
    centroid: tuple


def rim_nodes(points, centre, radius, z, tol=0.03):
    """Indices of the nodes on a hole's wall at height ``z``, in the reference (mesh) state.

    Parameters
    ----------
    points : ndarray (npoints, 3)
        Mesh points (the state the mesh is drawn in).
    centre : sequence of float
        The hole's axis ``(x, y)``.
    radius : float
        The hole's radius in the mesh.
    z : float
        Height: the nodes of the layer nearest to it are taken (reported by ``points[idx, 2]``).
    tol : float
        Relative tolerance on the radius (the wall's nodes may carry a stated imperfection).

    Returns
    -------
    ndarray of int
    """
    p = np.asarray(points, float)
    r = np.hypot(p[:, 0] - centre[0], p[:, 1] - centre[1])
    on_wall = np.abs(r - radius) <= tol * radius
    if not on_wall.any():
        return np.zeros(0, int)
    heights = np.unique(np.round(p[on_wall, 2], 9))
    z0 = heights[np.argmin(np.abs(heights - z))]
    return np.flatnonzero(on_wall & (np.abs(p[:, 2] - z0) < 1e-6))


def full_rim(xy, centre, mirror=(True, True)):
    """The closed rim polygon (relative to ``centre``) from a part of it and its mirror images.

    Parameters
    ----------
    xy : ndarray (n, 2)
        Deformed positions of the rim nodes (any order).
    centre : sequence of float
        The hole's centre; the mirror planes are ``x = centre[0]`` and ``y = centre[1]``.
    mirror : (bool, bool)
        Mirror across x = cx (x -> -x) and across y = cy (y -> -y): True for a quarter hole of a
        cell with symmetry on both sides through it.

    Returns
    -------
    ndarray (m, 2)
        Vertices ordered by angle about the centre (counter-clockwise), duplicates removed.
    """
    q = np.asarray(xy, float)[:, :2] - np.asarray(centre, float)[:2]
    parts = [q]
    if mirror[0]:
        parts += [part * [-1.0, 1.0] for part in list(parts)]
    if mirror[1]:
        parts += [part * [1.0, -1.0] for part in list(parts)]
    allq = np.concatenate(parts)
    # nodes on a mirror plane appear twice: merge points closer than a tiny fraction of the size
    scale = max(np.abs(allq).max(), 1e-300)
    key = np.round(allq / scale, 9)
    _, first = np.unique(key, axis=0, return_index=True)
    allq = allq[np.sort(first)]
    order = np.argsort(np.arctan2(allq[:, 1], allq[:, 0]))
    return allq[order]


def area_moments(poly):
    """Area, centroid and central second area moment tensor of a simple closed polygon.

    Parameters
    ----------
    poly : ndarray (n, 2)
        Vertices in order (either sense; the closing edge is implied).

    Returns
    -------
    area : float
    centroid : ndarray (2,)
    S : ndarray (2, 2)
        ``integral (x - c)(x - c)^T dA``.
    """
    x, y = np.asarray(poly, float).T
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cr = x * yn - xn * y
    a = 0.5 * cr.sum()
    cx = ((x + xn) * cr).sum() / (6.0 * a)
    cy = ((y + yn) * cr).sum() / (6.0 * a)
    ixx = ((x * x + x * xn + xn * xn) * cr).sum() / 12.0   # integral x^2 dA
    iyy = ((y * y + y * yn + yn * yn) * cr).sum() / 12.0
    ixy = ((x * yn + 2 * x * y + 2 * xn * yn + xn * y) * cr).sum() / 24.0
    S = np.array([[ixx - a * cx * cx, ixy - a * cx * cy], [ixy - a * cx * cy, iyy - a * cy * cy]])
    sign = np.sign(a)   # a clockwise polygon has negative signed area and moments
    return abs(a), np.array([cx, cy]), S * sign


def _opening(poly, c, major, half_length, fraction=0.5, samples=41):
    """Smallest width across the major axis, over stations |s| <= fraction x half_length."""
    d = np.asarray(poly, float) - c
    s = d @ major
    n = d @ np.array([-major[1], major[0]])
    sn, nn = np.roll(s, -1), np.roll(n, -1)
    widths = []
    for st in np.linspace(-fraction * half_length, fraction * half_length, samples):
        cross = (s - st) * (sn - st) <= 0.0
        cross &= s != sn
        if cross.sum() < 2:
            continue
        w = (st - s[cross]) / (sn[cross] - s[cross])
        at = n[cross] + w * (nn[cross] - n[cross])
        widths.append(at.max() - at.min())
    return float(min(widths)) if widths else 0.0


def hole_shape(poly) -> HoleShape:
    """Measure one closed rim polygon (see the module docstring).

    Parameters
    ----------
    poly : ndarray (n, 2)
        The rim's vertices in order, e.g. from :func:`full_rim`.

    Returns
    -------
    HoleShape
    """
    area, c, S = area_moments(poly)
    w, v = np.linalg.eigh(S)
    w = np.maximum(w, 0.0)
    major = v[:, 1]
    a, b = 2.0 * np.sqrt(w[1] / area), 2.0 * np.sqrt(w[0] / area)
    angle = float(np.degrees(np.arctan2(major[1], major[0])) % 180.0)
    # the half length along the major axis from the rim itself (not the equivalent ellipse)
    s = (np.asarray(poly, float) - c) @ major
    opening = _opening(poly, c, major, 0.5 * (s.max() - s.min()))
    return HoleShape(aspect=float(a / b) if b > 0 else np.inf, angle=angle, a=float(a), b=float(b),
                     area=float(area), opening=opening, centroid=(float(c[0]), float(c[1])))


def corner_holes(side):
    """Centres of the four quarter holes of a square cell ``[0, side]^2`` and their neighbour pairs.

    Returns
    -------
    centres : list of (float, float)
        (0, 0), (side, 0), (0, side), (side, side).
    pairs : list of (int, int)
        Holes one pitch apart (along x or y); the diagonal pairs are not neighbours.
    """
    centres = [(0.0, 0.0), (side, 0.0), (0.0, side), (side, side)]
    return centres, [(0, 1), (0, 2), (1, 3), (2, 3)]


def shapes_at(points, displacement, centres, radius, z, tol=0.03):
    """Every corner hole's :class:`HoleShape` at height ``z`` of one deformed state.

    Parameters
    ----------
    points : ndarray (npoints, 3)
        Mesh points.
    displacement : ndarray (npoints, 3)
        Displacement of the points from the mesh state.
    centres : list of (float, float)
        The holes' axes (on the cell's corners: each is a quarter, mirrored across both sides).
    radius : float
        The holes' radius in the mesh.
    z : float
        Height of the rim (the nearest layer of nodes).
    tol : float
        As for :func:`rim_nodes`.

    Returns
    -------
    list of HoleShape
    """
    p = np.asarray(points, float)
    x = p + np.asarray(displacement, float)
    out = []
    for c in centres:
        idx = rim_nodes(p, c, radius, z, tol)
        # the hole's centre moves only along z: it lies on two symmetry planes
        out.append(hole_shape(full_rim(x[idx, :2], c)))
    return out


def perpendicular_pattern(shapes, pairs, min_aspect=1.5, tolerance=15.0):
    """Whether the holes form mutually perpendicular slits (the diamond-plate pattern).

    Parameters
    ----------
    shapes : list of HoleShape
    pairs : list of (int, int)
        Neighbouring holes.
    min_aspect : float
        Every hole's aspect ratio must exceed it.
    tolerance : float
        Neighbours' major axes must be 90 +- tolerance degrees apart.

    Returns
    -------
    bool
    """
    if any(not s.aspect > min_aspect for s in shapes):
        return False
    for i, j in pairs:
        d = abs(shapes[i].angle - shapes[j].angle) % 180.0
        d = min(d, 180.0 - d)
        if abs(d - 90.0) > tolerance:
            return False
    return True
