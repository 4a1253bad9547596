"""The quadratic field transfer (splitgel/mesh/quadratic.py) against exact quadratic fields.

The cell values are the exact cell means of a quadratic field (by the mechanics' own
quadrature, exact for it), so the unlimited fit must reproduce the field at every
quadrature point to round-off: in the interior for any quadratic (cross terms included),
and next to symmetry planes and bath faces for a field that is even about the planes and
constant on the bath faces.  The limited values keep every cell's mean, stay within the
stencil's range at a front, and the Jacobian is checked against central differences.
"""

from __future__ import annotations

import numpy as np
import pytest

from splitgel.material import Gel
from splitgel.mechanics import GelMechanics
from splitgel.mesh import box
from splitgel.mesh.quadratic import QuadraticReconstruction, vertex_stencils
from splitgel.mesh.reconstruct import QuadratureReconstruction

GEL = Gel.preset("B03")


def _setup(n, bath_faces=(), dim=3, size=1.0):
    mech = GelMechanics(box([size] * dim, n), GEL, F0=2.0, order=2, kind="3d" if dim == 3 else "plane_strain")
    xq = np.asarray(mech.sbasis.global_coordinates())
    dx = mech.sbasis.dx
    faces = [np.asarray(mech.mesh.boundaries[f]) for f in bath_faces]
    bath = np.concatenate(faces) if faces else np.zeros(0, dtype=np.int64)
    return mech, xq, dx, QuadraticReconstruction(mech.mesh, xq, dx, bath)


def _means(f, xq, dx):
    return (f(xq) * dx).sum(1) / dx.sum(1)


def test_vertex_stencils_of_a_box_hold_the_27_neighbours_inside():
    mech = GelMechanics(box([1.0, 1.0, 1.0], 4), GEL, F0=2.0)
    counts = np.diff(vertex_stencils(mech.mesh).indptr)
    assert counts.max() == 27 and counts.min() == 8  # an interior cell, a corner cell


def test_any_quadratic_is_exact_in_the_interior():
    mech, xq, dx, rec = _setup(6)

    def f(x):
        return 0.3 + x[0] - 2 * x[1] + 0.5 * x[2] + 1.5 * x[0] ** 2 - x[1] * x[2] + 0.7 * x[0] * x[1] - 0.4 * x[2] ** 2

    q = rec.quadratic(_means(f, xq, dx))
    xc = np.einsum("icq,cq->ic", xq, dx) / dx.sum(1)
    inner = np.flatnonzero(np.all((xc > 1 / 6) & (xc < 5 / 6), axis=0))
    assert inner.size == 64
    assert np.max(np.abs(q[inner] - f(xq)[inner])) < 1e-12


@pytest.mark.parametrize("dim", [2, 3])
def test_an_even_field_is_exact_at_symmetry_planes_and_bath_faces(dim):
    """v = 1 - x^2 - 0.5 y^2 (- 2 z^2) shifted to 0 on the bath faces is even about the min planes
    (closed) but not constant on the max faces, so take v = (0.25 - x^2) on [0, 0.5]^dim with the
    bath on xmax only: even about x = 0, y, z = 0 and y, z = 0.5 (closed, so mirrored), 0 on xmax."""
    mech, xq, dx, rec = _setup(4, ("xmax",), dim=dim, size=0.5)

    def f(x):
        return 0.25 - x[0] ** 2

    q = rec.quadratic(_means(f, xq, dx), 0.0)
    assert np.max(np.abs(q - f(xq))) < 1e-13
    # well inside the range, the limiter leaves the quadratic nearly whole
    v = rec.values(_means(f, xq, dx), 0.0)
    lin_err = np.max(np.abs(super(QuadraticReconstruction, rec).values(_means(f, xq, dx), 0.0) - f(xq)))
    assert np.max(np.abs(v - f(xq))) < 0.5 * lin_err


def test_means_kept_and_a_front_stays_in_range():
    mech, xq, dx, rec = _setup(6, ("xmax",))
    xc = np.einsum("icq,cq->ic", xq, dx) / dx.sum(1)
    v = np.where(xc[0] > 0.6, 0.0, -8.0)  # a dry start's front: mu jumps by 8 kT
    q = rec.values(v, 0.0)
    assert np.allclose((q * dx).sum(1) / dx.sum(1), v, rtol=0, atol=1e-12)
    # within the range but for the smooth limiter's floor (1e-4 of the range)
    assert q.min() >= -8.0 - 8e-4 and q.max() <= 8e-4
    qb = rec.values(v, 0.0, bounds=(-8.0, 0.0))
    assert qb.min() >= -8.0 and qb.max() <= 0.0
    rng = np.random.default_rng(3)
    w = rng.uniform(-1.0, 0.0, v.size)
    assert np.allclose((rec.values(w, 0.0) * dx).sum(1) / dx.sum(1), w, rtol=0, atol=1e-12)


@pytest.mark.parametrize("quadratic", [False, True])
def test_jacobian_matches_central_differences_column_by_column(quadratic):
    """Both transfers: the colouring must separate every cell a value depends on, the two cells
    along a closed facet's normal (the widening) included."""
    mech, xq, dx, rec = _setup(4, ("xmax", "ymax"))
    if not quadratic:
        bath = np.concatenate([mech.mesh.boundaries[f] for f in ("xmax", "ymax")])
        rec = QuadratureReconstruction(mech.mesh, xq, dx, bath)
    xc = np.einsum("icq,cq->ic", xq, dx) / dx.sum(1)
    v = -0.02 * np.cos(1.3 * xc[0]) * np.cos(0.9 * xc[1]) - 0.004 * xc[2] ** 2
    J = rec.jacobian(v, 0.0).toarray()
    h = 1e-7
    for k in range(v.size):
        e = np.zeros(v.size)
        e[k] = h
        fd = (rec.values(v + e, 0.0) - rec.values(v - e, 0.0)).ravel() / (2 * h)
        assert np.allclose(J[:, k], fd, rtol=0, atol=1e-7)
