"""The two transport engines (scipy re-assembly, FiPy's own terms) solve the same discrete system."""

import warnings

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
@pytest.mark.parametrize("solver", ["lu", "gmres-lu"])
def test_scipy_engine_equals_fipy_engine(dim, n, axisym, solver):
    """A transient + sink + sheared-tensor problem: the FiPy engine sweeps, the scipy one does not."""
    rng = np.random.default_rng(dim + n)
    m = _mesh(dim, n, 0.25, rng, planar=dim == 3)
    v = MeshView(m, axisymmetric=axisym)
    nc = v.ncells
    A = rng.normal(size=(dim, dim, nc)) * 0.3
    K = np.einsum("ikc,jkc->ijc", A, A) + np.eye(dim)[:, :, None] * (1 + rng.random(nc))
    a, s, u_old, c = rng.random(nc), rng.normal(size=nc), rng.normal(size=nc), 1 + rng.random(nc)
    res = []
    for engine in ("scipy", "fipy"):
        op = FVOperator(v, ["xmax", "ymax"], 0.3, engine=engine, tol=1e-13, max_sweeps=300, solver=solver)
        u, info = op.solve(K, a, s, capacity=c, dt=0.05, u_old=u_old)
        res.append((u, op.face_flux(K, u), op.inflow(K, u), info))
    (u_s, q_s, i_s, inf_s), (u_f, q_f, i_f, inf_f) = res
    assert inf_s.sweeps == 1 and inf_f.sweeps > 2   # the FiPy engine really swept a deferred correction
    np.testing.assert_allclose(u_f, u_s, rtol=0, atol=1e-11)
    np.testing.assert_allclose(q_f, q_s, rtol=0, atol=1e-11)
    assert i_f == pytest.approx(i_s, abs=1e-11)
    # and it is the problem posed: the discrete balance of every cell, from the face fluxes
    op = FVOperator(v, ["xmax", "ymax"], 0.3)
    V = v.cell_measure
    balance = c * V * (u_s - u_old) / 0.05 + a * V * u_s - op.divergence_integral(K, u_s) - s * V
    assert np.max(np.abs(balance)) < 1e-10 * np.max(np.abs(s * V))


def test_our_gauss_gradient_is_fipys():
    """The tangential flux uses the description's gradient; it must be FiPy's Gauss gradient."""
    fp = pytest.importorskip("fipy")
    rng = np.random.default_rng(5)
    m = _mesh(2, 6, 0.25, rng)
    v = MeshView(m)
    op = FVOperator(v, ["xmax"], 0.7)
    u = rng.normal(size=v.ncells)
    var = fp.CellVariable(mesh=v.fv, value=u)
    var.constrain(0.7, where=v.mask(["xmax"]))
    np.testing.assert_allclose(op.grad(u), np.asarray(var.grad.value), rtol=0, atol=1e-12)


def test_fipy_engine_carries_exact_volumes_on_nonplanar_hexes():
    """On a distorted cube FiPy's own volumes are wrong (one negative); the engines still agree."""
    from splitgel.mesh import box, distort

    m = distort(box([0.5, 0.5, 0.5], [3, 3, 3]), 0.3, seed=0)
    v = MeshView(m)
    nc = v.ncells
    assert np.min(np.asarray(v.fv.cellVolumes)) < 0
    K = np.eye(3)[:, :, None] * np.linspace(1.0, 2.0, nc)
    out = []
    for engine in ("scipy", "fipy"):
        op = FVOperator(v, ["xmax", "ymax"], 1.0, engine=engine, tol=1e-13)
        out.append(op.solve(K, capacity=1.0, dt=0.01, u_old=np.zeros(nc))[0])
    np.testing.assert_allclose(out[1], out[0], rtol=0, atol=1e-12)
    assert 0.0 < out[0].min() and out[0].max() < 1.0    # heated from the bath, maximum principle


def test_old_solver_names_warn_and_run_gmres_lu():
    from splitgel.transport._fipy import solver_name

    with pytest.warns(DeprecationWarning, match="gmres-lu"):
        assert solver_name("pcg") == "gmres-lu"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert solver_name("gmres-lu") == "gmres-lu"
    from splitgel.errors import InputError

    with pytest.raises(InputError, match="unknown transport solver"):
        solver_name("cg")


@pytest.mark.parametrize("d", [2, 3])
def test_harmonic_face_mean_is_the_inverse_of_the_mean_inverse(d):
    """2 A (A + B)^-1 B (closed-form adjugate) against ((A^-1 + B^-1) / 2)^-1, symmetric to
    round-off; equal cells give their own value, a non-conducting cell a closed face."""
    from splitgel.transport.bridge import _harmonic

    rng = np.random.default_rng(d)
    M = rng.normal(size=(2, 50, d, d))
    A, B = (m @ np.swapaxes(m, 1, 2) + 0.1 * np.eye(d) for m in M)
    B[0] = A[0]
    B[1] = 0.0
    got = _harmonic(A, B)
    ref = np.linalg.inv((np.linalg.inv(A[2:]) + np.linalg.inv(B[2:])) / 2)
    assert np.allclose(got[2:], ref, rtol=1e-11, atol=1e-13 * np.abs(ref).max())
    assert np.array_equal(got, np.swapaxes(got, 1, 2))
    assert np.array_equal(got[0], A[0]) and np.all(got[1] == 0.0)
