"""The FiPy view of scikit-fem meshes: same cells, same faces, same tags; transfer."""

import numpy as np
import pytest
import skfem

from splitgel.errors import InputError
from splitgel.transport import MeshView, cell_means, face_mask, fipy_mesh, to_quadrature
from splitgel.transport.operator import FVOperator


def _graded(n, a, b, ratio=1.3):
    w = ratio ** np.arange(n)
    return a + (b - a) * np.concatenate([[0], np.cumsum(w)]) / w.sum()


def _quad():
    m = skfem.MeshQuad.init_tensor(_graded(5, 0, 1), _graded(3, 0, 2, 0.7))
    return m.with_boundaries({"xmin": lambda x: np.isclose(x[0], 0),
                              "ymax": lambda x: np.isclose(x[1], 2)})


def _hex():
    m = skfem.MeshHex.init_tensor(_graded(3, 0, 1), _graded(4, 0, 2, 0.8), np.linspace(0, 3, 3))
    return m.with_boundaries({"zmax": lambda x: np.isclose(x[2], 3),
                              "xmin": lambda x: np.isclose(x[0], 0)})


@pytest.mark.parametrize("make, elem", [(_quad, skfem.ElementQuad0), (_hex, skfem.ElementHex0)])
def test_cells_and_faces_match_scikit_fem(make, elem):
    m = make()
    fv = fipy_mesh(m)
    assert fv.numberOfCells == m.t.shape[1]
    assert fv.numberOfFaces == m.facets.shape[1]
    # element volumes from scikit-fem's own quadrature, independent of FiPy's geometry
    vol = skfem.Basis(m, elem()).dx.sum(1)
    np.testing.assert_allclose(np.asarray(fv.cellVolumes), vol, rtol=1e-12)
    np.testing.assert_allclose(np.asarray(fv.cellCenters), m.p[:, m.t].mean(1), atol=1e-14)
    np.testing.assert_allclose(np.asarray(fv.faceCenters), m.p[:, m.facets].mean(1), atol=1e-14)
    for name, facets in m.boundaries.items():
        mask = np.asarray(face_mask(fv, m, name))
        assert mask.sum() == len(facets)
        np.testing.assert_array_equal(np.nonzero(mask)[0], np.sort(facets))
        assert np.all(np.asarray(fv.exteriorFaces)[mask])


def test_distorted_quads_keep_volumes():
    m = skfem.MeshQuad.init_tensor(np.linspace(0, 1, 5), np.linspace(0, 1, 5))
    p = m.p.copy()
    p[0] += 0.05 * np.sin(np.pi * p[1]) * np.sin(np.pi * p[0])
    m = skfem.MeshQuad(p, m.t)
    fv = fipy_mesh(m)
    np.testing.assert_allclose(np.asarray(fv.cellVolumes), skfem.Basis(m, skfem.ElementQuad0()).dx.sum(1),
                               rtol=1e-12)


@pytest.mark.parametrize("m", [skfem.MeshTri.init_symmetric(), skfem.MeshTet.init_tensor(*[np.linspace(0, 1, 3)] * 3),
                               skfem.MeshQuad2.init_tensor(np.linspace(0, 1, 3), np.linspace(0, 1, 3))])
def test_rejects_simplices_and_quadratic_geometry(m):
    with pytest.raises(InputError, match="quadrilateral or hexahedral|linear quad/hex"):
        fipy_mesh(m)


def test_unknown_boundary_is_input_error():
    m = _quad()
    with pytest.raises(InputError, match="unknown boundary 'top'"):
        face_mask(fipy_mesh(m), m, "top")


@pytest.mark.parametrize("engine", ["scipy", "fipy"])
def test_axisymmetric_radial_conduction_is_second_order(engine):
    """Thick cylinder r in [1, 2], walls at 0, unit source: -(1/r)(r T')' = 1.

    Exact: T = (1 - r^2)/4 + 3 ln(r) / (4 ln 2); the r-z mesh weighted by 2 pi r must
    reproduce it at second order (an unweighted 2-D solve would give a parabola).
    """
    errs = []
    for n in (8, 16, 32):
        m = skfem.MeshQuad.init_tensor(np.linspace(1, 2, n + 1), np.linspace(0, 0.5, 3))
        m = m.with_boundaries({"walls": lambda x: np.isclose(x[0], 1) | np.isclose(x[0], 2)})
        view = MeshView(m, axisymmetric=True)
        op = FVOperator(view, ["walls"], 0.0, engine=engine)
        K = np.eye(2)[:, :, None] * np.ones(view.ncells)
        u, _ = op.solve(K, np.zeros(view.ncells), np.ones(view.ncells))
        r = np.asarray(view.fv.cellCenters)[0]
        exact = (1 - r**2) / 4 + 3 * np.log(r) / (4 * np.log(2))
        errs.append(np.max(np.abs(u - exact)))
        # the weighted operator's wall flux balances the weighted source volume
        np.testing.assert_allclose(-op.inflow(K, u), view.cell_measure.sum(), rtol=1e-10)
    rates = np.log2(np.array(errs[:-1]) / errs[1:])
    assert errs[-1] < 3e-4
    np.testing.assert_allclose(rates, 2.0, atol=0.1)


def test_axisymmetric_measure_is_swept_volume():
    m = skfem.MeshQuad.init_tensor(np.linspace(0, 2, 5), np.linspace(0, 1, 3))
    view = MeshView(m, axisymmetric=True)
    np.testing.assert_allclose(view.cell_measure.sum(), np.pi * 4.0 * 1.0, rtol=1e-13)


def test_transfer_means_and_broadcast():
    m = _hex()
    basis = skfem.Basis(m, skfem.ElementHex1(), intorder=3)
    x = basis.mapping.F(basis.quadrature[0])  # (3, nelems, nqp)
    lin = 1.0 + 2.0 * x[0] - x[1] + 0.5 * x[2]
    means = cell_means(lin, basis.dx)
    # a linear field's element mean is its value at the centroid (tensor cells)
    c = np.asarray(fipy_mesh(m).cellCenters)
    np.testing.assert_allclose(means, 1.0 + 2.0 * c[0] - c[1] + 0.5 * c[2], rtol=1e-12)
    tens = np.stack([np.stack([lin, 0 * lin]), np.stack([0 * lin, 2 * lin])])
    np.testing.assert_allclose(cell_means(tens, basis.dx)[1, 1], 2 * means, rtol=1e-12)
    back = to_quadrature(means, basis.dx.shape[1])
    assert back.shape == basis.dx.shape
    ref = basis.with_element(skfem.ElementHex0()).interpolate(means)
    np.testing.assert_allclose(back, np.asarray(ref), rtol=1e-13)
    with pytest.raises(InputError):
        cell_means(lin[:, :2], basis.dx)
