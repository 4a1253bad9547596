"""Finite-element mechanics against analytic homogeneous states and finite differences.

The analytic references are solved here with brentq from docs/model.md section 5, not
taken from splitgel.equilibrium, so that the two checks are independent.
"""

import numpy as np
import pytest
from scipy.optimize import brentq

from splitgel.errors import InputError
from splitgel.material import law
from splitgel.material.params import Gel
from splitgel.mechanics import GelMechanics
from splitgel.mesh import axisym_disk, box, distort

GEL = Gel(Nv=0.01)
SYM3 = {"xmin": "symmetry", "ymin": "symmetry", "zmin": "symmetry"}


def free_stretch(T, mu=0.0):
    def f(J):
        return GEL.Nv / J * (J ** (2 / 3) - 1) + law.m1(J, T, GEL) - mu
    return brentq(f, 1.0 + 1e-9, 1e3, xtol=1e-15, rtol=1e-15) ** (1 / 3)


def uniaxial_lateral(T, lam0, mu=0.0):
    def f(l):
        return GEL.Nv / (l * l * lam0) * (l * l - 1) + law.m1(l * l * lam0, T, GEL) - mu
    return brentq(f, np.sqrt((1.0 + 1e-9) / lam0), 1e3, xtol=1e-15, rtol=1e-15)


def test_analytic_helpers_match_model_table():
    assert free_stretch(303.0) == pytest.approx(2.200703, abs=1e-6)
    assert free_stretch(283.0) == pytest.approx(3.067311, abs=1e-6)


def test_free_swelling_from_anisotropic_state_goes_isotropic():
    mech = GelMechanics(box([1, 1, 1], 2), GEL, F0=(2.0, 2.5, 3.0), bcs=SYM3)
    res = mech.solve(mu=0.0, T=283.0)
    assert res.converged, res.message
    F = mech.quadrature_F(res.u)
    l = free_stretch(283.0)
    for k in range(3):
        assert np.allclose(F[k, k], l, rtol=1e-8, atol=0)
    off = F - np.einsum("ij,...->ij...", np.eye(3), np.ones(F.shape[2:])) * F
    assert np.abs(F[0, 1]).max() < 1e-10 and np.abs(off).max() < 1e-8
    assert mech.volume_ratio(res.u) == pytest.approx(l**3 / (2.0 * 2.5 * 3.0), rel=1e-10)


@pytest.mark.parametrize("lam0,T,F0,lateral,s33", [
    (1.0, 283.0, (3.0, 3.0, 1.2), 3.972486, -0.009366),
    (2.0, 310.0, (0.85, 0.85, 2.0), 0.817915, 0.024896),
])
def test_uniaxial_held_stretch(lam0, T, F0, lateral, s33):
    bcs = {**SYM3, "zmax": ("stretch", 2, lam0)}
    mech = GelMechanics(box([1, 1, 1], 2), GEL, F0=F0, bcs=bcs)
    res = mech.solve(mu=0.0, T=T)
    assert res.converged, res.message
    F = mech.quadrature_F(res.u)
    l = uniaxial_lateral(T, lam0)
    s33_exact = GEL.Nv / (lam0 * l * l) * (lam0**2 - l * l)
    assert l == pytest.approx(lateral, abs=1e-6) and s33_exact == pytest.approx(s33, abs=1e-6)
    assert np.allclose(F[2, 2], lam0, rtol=1e-12)
    assert np.allclose(F[0, 0], l, rtol=1e-6) and np.allclose(F[1, 1], l, rtol=1e-6)
    sig = law.cauchy_stress(F, 0.0, T, GEL)
    assert np.allclose(sig[2, 2], s33_exact, rtol=1e-6)
    assert np.abs(sig[0, 0]).max() < 1e-9


def test_plane_strain_keeps_out_of_plane_stretch():
    l3 = 2.5
    mech = GelMechanics(box([1, 1], [3, 3]), GEL, F0=(2.0, 2.4, l3), kind="plane_strain",
                        bcs={"xmin": "symmetry", "ymin": "symmetry"})
    res = mech.solve(mu=0.0, T=290.0)
    assert res.converged, res.message
    F = mech.quadrature_F(res.u)
    l = uniaxial_lateral(290.0, l3)  # s11 = s22 = 0 with F33 = l3: the uniaxial equation
    assert np.allclose(F[0, 0], l, rtol=1e-8) and np.allclose(F[1, 1], l, rtol=1e-8)
    assert np.all(F[2, 2] == l3)


def test_axisymmetric_free_swelling():
    # l_r = l_t: the only compatible homogeneous initial states of a disk.
    mech = GelMechanics(axisym_disk(1.0, 0.5, [3, 2]), GEL, F0=(2.0, 2.4, 2.0), kind="axisymmetric",
                        bcs={"bottom": "symmetry"})
    res = mech.solve(mu=0.0, T=290.0)
    assert res.converged, res.message
    F = mech.quadrature_F(res.u)
    l = free_stretch(290.0)
    for k in range(3):
        assert np.allclose(F[k, k], l, rtol=1e-8)
    assert mech.volume_ratio(res.u) == pytest.approx(l**3 / (2.0 * 2.4 * 2.0), rel=1e-9)


def test_newton_converges_quadratically():
    mech = GelMechanics(distort(box([1, 1, 1], 3), 0.2, seed=1), GEL, F0=2.200703, bcs=SYM3,
                        rtol=1e-13, du_tol=1e-14)
    res = mech.solve(mu=0.0, T=290.0)
    assert res.converged, res.message
    r = np.array(res.residual_norms)
    # Where the residual is above round-off, r_{k+1} <= C r_k^2 with a modest C.
    ratios = [r[k + 1] / r[k] ** 2 for k in range(len(r) - 1) if r[k + 1] > 1e-13 and r[k] < 1e-3]
    assert len(ratios) >= 2
    assert max(ratios[-2:]) < 1e3


CASES = [
    ("3d", 1, lambda: distort(box([1, 1, 1], 2), 0.2, 2), {"xmin": "fixed"}, (2.0, 2.2, 2.4)),
    ("3d", 2, lambda: distort(box([1, 1, 1], 1), 0.0, 2), {"zmin": "symmetry"}, (2.0, 2.2, 2.4)),
    ("3d", 1, lambda: box([1, 1, 1], 1, kind="tet"), {"xmin": "fixed"}, (2.0, 2.2, 2.4)),
    ("plane_strain", 1, lambda: distort(box([1, 1], 3), 0.2, 2), {"ymin": "fixed"}, (2.0, 2.2, 2.4)),
    ("plane_strain", 2, lambda: distort(box([1, 1], 2), 0.2, 2), {"ymin": "fixed"}, (2.0, 2.2, 2.4)),
    ("plane_strain", 2, lambda: box([1, 1], 2, kind="tri"), {"ymin": "fixed"}, (2.0, 2.2, 2.4)),
    ("axisymmetric", 1, lambda: distort(axisym_disk(1, 1, 3), 0.2, 2), {"bottom": "fixed"}, (2.0, 2.2, 2.0)),
    ("axisymmetric", 2, lambda: distort(axisym_disk(1, 1, 2), 0.2, 2), {"bottom": "fixed"}, (2.0, 2.2, 2.0)),
]


@pytest.mark.parametrize("kind,order,make,bcs,F0", CASES)
def test_residual_and_tangent_against_finite_differences(kind, order, make, bcs, F0):
    mesh = make()
    ncell = mesh.t.shape[1]
    rng = np.random.default_rng(7)
    T = rng.uniform(285.0, 300.0, ncell)  # per-element T exercises the T/T_ref scaling
    mu = rng.uniform(-0.01, 0.0, ncell)
    mech = GelMechanics(mesh, GEL, F0=F0, kind=kind, order=order, bcs=bcs, T_ref=290.0)
    u = mech.initial_guess(0.01 * rng.standard_normal(mech.ndofs))
    r, bad = mech.residual(u, mu, T)
    assert bad is None
    K = mech.tangent(u, mu, T)
    free = mech.free
    h = 1e-6
    for _ in range(3):
        v = rng.standard_normal(mech.ndofs)
        v[~free] = 0.0
        dE = (mech.energy(u + h * v, mu, T) - mech.energy(u - h * v, mu, T)) / (2 * h)
        assert dE == pytest.approx(r @ v, rel=1e-6, abs=1e-10)
        dr = (mech.residual(u + h * v, mu, T)[0] - mech.residual(u - h * v, mu, T)[0]) / (2 * h)
        Kv = K @ v
        assert np.linalg.norm(dr[free] - Kv[free]) <= 1e-6 * np.linalg.norm(Kv[free])
    # the tangent is symmetric (hyperelastic)
    assert abs(K - K.T).max() <= 1e-12 * abs(K).max()


@pytest.mark.parametrize("order,make", [(1, lambda: distort(box([1, 1, 1], 2), 0.2, 2)),
                                         (2, lambda: distort(box([1, 1, 1], 2), 0.2, 2)),
                                         (2, lambda: box([1, 1, 1], 1, kind="tet"))])
def test_structured_3d_tangent_equals_full_law_tangent(order, make):
    # the 3-D element tangents use the law's three coefficients (kinematics.StructuredTangent);
    # the reference is B^T (dS/dF) B with law.tangent, the code path the 2-D kinds still use
    mesh = make()
    ncell = mesh.t.shape[1]
    rng = np.random.default_rng(11)
    F0 = rng.uniform(2.0, 2.5, (3, ncell))  # per-element anisotropic F0: folded into the gradients
    mech = GelMechanics(mesh, GEL, F0=F0, order=order, bcs={"xmin": "fixed"}, T_ref=290.0)
    T, mu = rng.uniform(283.0, 305.0, ncell), rng.uniform(-0.02, 0.0, ncell)
    u = mech.initial_guess(0.01 * rng.standard_normal(mech.ndofs))
    F, _ = mech.kinematics(u)
    assert mech._admissible(F) is None
    mu_q, T_q, scale = mech._fields(mu, T)
    new = mech._element_tangents(F, mu_q, T_q, scale)
    ref = mech._element_tangents_generic(F, mu_q, T_q, scale)
    assert mech._structured is not None
    assert np.all(np.isfinite(ref)) and np.abs(ref).max() > 0
    np.testing.assert_allclose(new, ref, rtol=0, atol=1e-13 * np.abs(ref).max())


@pytest.mark.parametrize("kind,order,make", [("3d", 2, lambda: distort(box([1, 1, 1], 2), 0.2, 2)),
                                              ("3d", 2, lambda: box([1, 1, 1], 1, kind="tet")),
                                              ("plane_strain", 2, lambda: box([1, 1], 3, kind="tri"))])
def test_node_level_pattern_equals_dof_level_pattern(kind, order, make):
    # Scatter.from_nodes builds the CSR pattern and the element-entry map from the node
    # map; the reference is the generic constructor on the vector dofs
    from splitgel.mechanics.assembly import Scatter

    mech = GelMechanics(make(), GEL, F0=2.2, kind=kind, order=order, bcs={"xmin": "symmetry"}, T_ref=290.0)
    ref = Scatter(mech.gdofs, mech.ndofs, mech.dirichlet_dofs)
    new = mech.scatter
    for name in ("gdofs", "indptr", "indices", "_map", "_zero", "_diag", "constrained"):
        np.testing.assert_array_equal(getattr(new, name), getattr(ref, name), err_msg=name)
    Ke = np.random.default_rng(3).standard_normal((mech.nel, mech.gdofs.shape[1], mech.gdofs.shape[1]))
    assert (new.matrix(Ke) != ref.matrix(Ke)).nnz == 0
    assert len(ref.constrained) > 0


@pytest.mark.parametrize("kind,order", [("3d", 1), ("3d", 2), ("plane_strain", 1), ("plane_strain", 2),
                                        ("axisymmetric", 1), ("axisymmetric", 2)])
def test_patch_test_on_distorted_mesh(kind, order):
    T = 288.0
    if kind == "3d":
        mesh, bcs, F0 = distort(box([1, 1, 1], 2), 0.25, 5), SYM3, (2.1, 2.3, 2.5)
    elif kind == "plane_strain":
        mesh, bcs, F0 = distort(box([1, 1], 3), 0.25, 5), {"xmin": "symmetry", "ymin": "symmetry"}, (2.1, 2.3, 2.5)
    else:
        mesh, bcs, F0 = distort(axisym_disk(1, 1, 3), 0.25, 5), {"bottom": "symmetry"}, (2.1, 2.3, 2.1)
    mech = GelMechanics(mesh, GEL, F0=F0, kind=kind, order=order, bcs=bcs)
    res = mech.solve(mu=0.0, T=T)
    assert res.converged, res.message
    F = mech.quadrature_F(res.u)
    l = uniaxial_lateral(T, F0[2]) if kind == "plane_strain" else free_stretch(T)
    assert np.allclose(F[0, 0], l, rtol=1e-8) and np.allclose(F[1, 1], l, rtol=1e-8)
    assert np.abs(F[0, 1]).max() < 1e-8
    f = mech.cell_fields(res.u, 0.0, T)
    assert np.allclose(f["Cinv_p"][0, 0], (F0[0] / l) ** 2, rtol=1e-7)
    assert np.abs(f["sigma_m"]).max() < 1e-8 or kind == "plane_strain"


def test_cell_fields_probes_and_outputs():
    mech = GelMechanics(box([1, 1, 1], 2), GEL, F0=2.0, bcs=SYM3)
    res = mech.solve(mu=0.0, T=295.0)
    l = free_stretch(295.0)
    f = mech.cell_fields(res.u, 0.0, 295.0)
    assert set(f) >= {"J", "Jp", "Ibar", "sigma_m", "von_mises", "Cinv_p"}
    assert f["Cinv_p"].shape == (3, 3, 8)
    assert np.allclose(f["J"], l**3) and np.allclose(f["Jp"], l**3 / 8.0) and np.allclose(f["Ibar"], 3.0)
    assert np.abs(f["von_mises"]).max() < 1e-9
    pts = np.array([[1.0, 1.0, 1.0], [0.5, 0.25, 0.0]])
    disp = mech.probes(pts)(res.u)
    assert np.allclose(disp, (l / 2.0 - 1.0) * pts)
    at = mech.point_values(pts)
    assert np.allclose(at.J(res.u), l**3) and np.allclose(at.displacement(res.u), disp)
    assert np.allclose(at.von_mises(res.u, np.zeros(2), np.full(2, 295.0)), 0.0, atol=1e-9)
    nd = mech.nodal_displacement(res.u)
    assert nd.shape == (27, 3) and np.allclose(nd, (l / 2.0 - 1.0) * mech.mesh.p.T)


@pytest.mark.parametrize("kind, make", [("3d", lambda: distort(box([1, 1, 1], 2), 0.2, seed=1)),
                                        ("plane_strain", lambda: distort(box([1, 1], 3), 0.2, seed=2))])
def test_cell_inverse_strain_is_the_mean_of_the_inverse(kind, make):
    """``Cinv_p`` (by cofactors) is the element mean of ``np.linalg.inv(F'^T F')`` on a sheared state."""
    mech = GelMechanics(make(), GEL, F0=(2.0, 2.2, 2.4), bcs={}, order=2, kind=kind)
    rng = np.random.default_rng(3)
    u = 0.01 * rng.standard_normal(mech.ndofs)
    _, Fp = mech.kinematics(u)
    C = np.einsum("kI...,kJ...->...IJ", Fp, Fp)
    d = mech.dim
    direct = np.moveaxis(np.linalg.inv(C)[..., :d, :d], (-2, -1), (0, 1))
    w = mech.dx
    expect = np.sum(direct * w, axis=-1) / np.sum(w, axis=-1)
    for fields in (mech.cell_fields(u, 0.0, 295.0), mech.transport_fields(u)):
        assert np.allclose(fields["Cinv_p"], expect, rtol=1e-11, atol=0)


def test_inadmissible_state_is_reported_not_raised():
    mech = GelMechanics(box([1, 1, 1], 2), GEL, F0=1.05, bcs={**SYM3, "zmax": ("stretch", 2, 0.5)})
    res = mech.solve(mu=0.0, T=295.0)
    assert not res.converged
    assert "J" in res.message and res.where["element"] >= 0 and len(res.where["x"]) == 3


def test_bad_bcs_and_kinds():
    m = box([1, 1, 1], 1)
    with pytest.raises(InputError, match="not in the mesh"):
        GelMechanics(m, GEL, F0=2.0, bcs={"nope": "fixed"})
    with pytest.raises(InputError):
        GelMechanics(m, GEL, F0=2.0, kind="plane_strain")
    with pytest.raises(InputError):
        GelMechanics(m, GEL, F0=2.0, bcs={"xmin": "glued"})
    with pytest.raises(InputError):
        GelMechanics(m, GEL, F0=0.9)
    with pytest.raises(InputError):
        GelMechanics(m, GEL, F0=2.0, solver="nope")
