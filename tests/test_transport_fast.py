"""The scipy fast path of FVOperator is the same discrete system as the FiPy path."""

import numpy as np
import pytest
import skfem

from splitgel.transport.bridge import MeshView
from splitgel.transport.operator import FVOperator


def _mesh(dim, n, distort, rng, planar=False):
    xs = [np.linspace(0, 1, n + 1)] * dim
    if planar:  # graded grid lines: skewless, but every face stays planar
        xs = [np.concatenate([[0.0], np.sort(rng.uniform(0.05, 0.95, n - 1)), [1.0]]) for _ in range(dim)]
    m = (skfem.MeshQuad if dim == 2 else skfem.MeshHex).init_tensor(*xs)
    p = m.p.copy()
    inner = np.all((p > 1e-9) & (p < 1 - 1e-9), axis=0)
    if not planar:
        p[:, inner] += distort / n * rng.uniform(-1, 1, size=(dim, inner.sum()))
    m = type(m)(p, m.t)
    names = "xyz"
    bnd = {}
    for d in range(dim):
        bnd[f"{names[d]}min"] = lambda x, d=d: np.isclose(x[d], 0)
        bnd[f"{names[d]}max"] = lambda x, d=d: np.isclose(x[d], 1)
    return m.with_boundaries(bnd)


def test_cell_volumes_are_exact_on_distorted_hexes():
    """FiPy's volumes (from face centres/normals) fail for non-planar faces; ours must not."""
    from splitgel.mesh import box, distort

    m = distort(box([0.5, 0.5, 0.5], [3, 3, 3]), 0.3, seed=0)  # the stability suite's mesh
    v = MeshView(m)
    # det of a trilinear map is a polynomial of degree 2 per direction: a 5^3 rule is exact
    exact = skfem.CellBasis(m, skfem.ElementHex1(), intorder=8).dx.sum(axis=1)
    np.testing.assert_allclose(v.cell_volumes, exact, rtol=1e-12)
    assert np.all(v.cell_volumes > 0)
    assert v.cell_volumes.sum() == pytest.approx(0.125, rel=1e-12)
    assert np.min(np.asarray(v.fv.cellVolumes)) < 0  # FiPy's own: why they are not used


@pytest.mark.parametrize("dim, n, axisym", [(2, 7, False), (2, 6, True), (3, 4, False)])
@pytest.mark.parametrize("solver", ["lu", "gmres"])
def test_fast_path_equals_fipy_path(dim, n, axisym, solver):
    rng = np.random.default_rng(dim + n)
    # in 3-D FiPy's cell volumes are only right for planar faces (see the next test), so the
    # FiPy path is a reference there only on graded, unskewed grids
    m = _mesh(dim, n, 0.25, rng, planar=dim == 3)
    assert np.allclose(np.asarray(MeshView(m).fv.cellVolumes), MeshView(m).cell_volumes, rtol=1e-12)
    v = MeshView(m, axisymmetric=axisym)
    nc = v.ncells
    A = rng.normal(size=(dim, dim, nc)) * 0.3
    K = np.einsum("ikc,jkc->ijc", A, A) + np.eye(dim)[:, :, None] * (1 + rng.random(nc))
    a, s, u0 = rng.random(nc), rng.normal(size=nc), rng.normal(size=nc)
    faces = ["xmax", "ymax"]
    res = []
    for fast in (False, True):
        op = FVOperator(v, faces, 0.3, u0, fast=fast, tol=1e-13, max_sweeps=300, solver=solver)
        grad = np.array(op._grad(u0))
        flux = op.face_flux(K, u0)
        op.var.value = u0
        op.solve(K, a, s)
        res.append((np.array(op.var.value), flux, grad, op.inflow(K)))
    (u_r, q_r, g_r, i_r), (u_f, q_f, g_f, i_f) = res
    np.testing.assert_allclose(g_f, g_r, rtol=0, atol=1e-10)
    np.testing.assert_allclose(q_f, q_r, rtol=0, atol=1e-10)
    np.testing.assert_allclose(u_f, u_r, rtol=0, atol=1e-10)
    assert i_f == pytest.approx(i_r, abs=1e-10)
