"""Solvent transport: manufactured solutions (rates), fixed-stress conservation, relaxation."""

import numpy as np
import pytest
import skfem

from splitgel.material import law
from splitgel.material.params import Gel
from splitgel.transport import SolventTransport
from transport_mms import mms_error


def _box(n, dim):
    xs = [np.linspace(0, 1, n + 1)] * dim
    m = (skfem.MeshQuad if dim == 2 else skfem.MeshHex).init_tensor(*xs)
    names = "xyz"
    bnd = {}
    for d in range(dim):
        bnd[f"{names[d]}min"] = lambda x, d=d: np.isclose(x[d], 0)
        bnd[f"{names[d]}max"] = lambda x, d=d: np.isclose(x[d], 1)
    return m.with_boundaries(bnd)


def _all(dim):
    return [f"{c}{s}" for c in "xyz"[:dim] for s in ("min", "max")]


@pytest.mark.parametrize("dim, ns", [(2, (8, 16, 32)), (3, (4, 8, 16))])
@pytest.mark.parametrize("tensor", [False, True])
def test_manufactured_solution_second_order(dim, ns, tensor):
    errs = [mms_error(n, dim, tensor)[0] for n in ns]
    rates = np.log2(np.array(errs[:-1]) / errs[1:])
    np.testing.assert_allclose(rates, 2.0, atol=0.1)


@pytest.mark.parametrize("dim, n", [(2, 16), (3, 8)])
def test_manufactured_solution_same_on_both_engines(dim, n):
    """The FiPy engine sweeps the tangential flux of the tensor case; the scipy one solves it at once."""
    (e_s, i_s), (e_f, i_f) = (mms_error(n, dim, True, engine=e) for e in ("scipy", "fipy"))
    assert i_s.sweeps == 1 and i_f.sweeps > 2
    assert abs(e_f - e_s) < 1e-9 * e_s


def _J_free(mu, T, gel, J):
    """Free-swelling local equilibrium J(mu) (paper Eq. 54, docs/model.md section 5) by Newton with law.capacity."""
    J = np.array(J, dtype=float)
    for _ in range(80):
        f = law.local_mu(J, 3.0, 0.0, T, gel) - mu
        J = J - f * law.capacity(J, 3.0, T, gel)
        if np.max(np.abs(f)) < 1e-15:
            break
    return J


@pytest.mark.parametrize("engine", ["scipy", "fipy"])
@pytest.mark.parametrize("dim, n", [(2, 8), (3, 4)])
def test_fixed_stress_loop_conserves_solvent_and_relaxes(dim, n, engine):
    """Mechanics replaced by the exact local relation J = J(mu) (free swelling, Ibar = 3).

    The 303 K gel (stretch 2.200703) sits in 283 K water: its mu jumps to -0.0160537 and
    relaxes to the bath's 0 through the two max faces.  Each converged step must satisfy
    content(J'^{n+1}) - content(J'^n) = dt * inflow to 1e-10 of the change.
    """
    gel, T = Gel(), 283.0
    m = _box(n, dim)
    J0 = 2.200703**3
    J0 = float(_J_free(0.0, 303.0, gel, J0))
    mu0 = float(law.local_mu(J0, 3.0, 0.0, T, gel))
    assert mu0 == pytest.approx(-0.0160537, abs=1e-6)
    bath = ["xmax", "ymax"] + (["zmax"] if dim == 3 else [])
    st = SolventTransport(m, bath, 0.0, J0=J0, engine=engine)
    nc = st.view.ncells
    J = np.full(nc, J0)
    Jp = J / J0
    mu_n = np.full(nc, mu0)
    content0 = st.content(Jp)
    dt, t, booked = 1e-3, 0.0, 0.0
    worst = 0.0
    while t < (1000.0 if engine == "scipy" else 10.0):
        Jp_n = Jp.copy()
        mu_k = mu_n
        for k in range(60):  # noqa: B007 (k is read after the loop)
            Cinv = np.eye(dim)[:, :, None] * Jp ** (-2.0 / 3.0)
            mu, info = st.solve(dt, mu_k, Jp, Jp_n, J, Cinv, law.capacity(J, 3.0, T, gel))
            Jp_k, mu_k = Jp, mu
            J = _J_free(mu, T, gel, J)
            Jp = J / J0
            if info.dmu < 1e-14:
                break
        assert k < 59
        change = st.content(Jp_k) - st.content(Jp_n)
        worst = max(worst, abs(change - dt * info.inflow))
        booked += dt * info.inflow
        Jp, mu_n = Jp_k, mu_k
        J = Jp * J0
        t += dt
        dt = min(dt * 2.0, 100.0)
    swelling = st.content(Jp) - content0
    assert swelling > (0.5 if engine == "scipy" else 0.02) * content0     # the gel took up a lot of solvent
    # every step's balance and the ledger, relative to the solvent taken up
    assert worst < 1e-10 * swelling
    assert abs(swelling - booked) < 1e-10 * swelling
    if engine == "fipy":
        return  # a shorter run (FiPy's assembly per solve): balances only
    assert np.max(np.abs(mu_n)) < 1e-5          # relaxed to the bath
    J_bath = float(_J_free(0.0, T, gel, 3.067311**3))
    np.testing.assert_allclose(J, J_bath, rtol=1e-3)
    assert J_bath ** (1 / 3) == pytest.approx(3.067311, abs=1e-6)


def test_closed_faces_carry_no_flux_with_sheared_tensor():
    m = _box(5, 3)
    st = SolventTransport(m, [], 0.0)  # sealed everywhere
    rng = np.random.default_rng(1)
    nc = st.view.ncells
    A = rng.normal(size=(3, 3, nc)) * 0.3 + np.eye(3)[:, :, None]
    Cinv = np.einsum("ikn,jkn->ijn", A, A)  # SPD with off-diagonals
    mu = rng.normal(size=nc)
    q = st.face_flux(mu, np.full(nc, 3.0), np.ones(nc), Cinv)
    ext = np.asarray(st.view.fv.exteriorFaces)
    assert np.all(q[ext] == 0.0)
    div = st.op.divergence_integral(st.mobility(3.0, 1.0, Cinv), mu)
    assert abs(div.sum()) < 1e-12 * np.abs(div).sum()


def test_extra_rate_enters_like_a_J_change_and_solvers_and_engines_agree():
    m = _box(6, 2)
    nc = 36
    rng = np.random.default_rng(2)
    rate = rng.normal(size=nc) * 1e-2
    cap = np.full(nc, 0.5)
    args = dict(mu_iter=np.zeros(nc), J=np.full(nc, 2.5), Cinv_p=1.0, cap=cap)
    ref = None
    for engine in ("scipy", "fipy"):
        for solver in ("lu", "gmres-lu"):
            st = SolventTransport(m, ["xmax"], 0.0, J0=2.0, engine=engine, solver=solver, tol=1e-12)
            mu1, _ = st.solve(0.1, Jp_iter=np.ones(nc) + 0.1 * rate, Jp_old=np.ones(nc), **args)
            mu2, _ = st.solve(0.1, Jp_iter=np.ones(nc) + 0.1 * rate, Jp_old=np.ones(nc) + 0.1 * rate,
                              extra_rate=rate, **args)
            np.testing.assert_allclose(mu1, mu2, atol=1e-13)
            ref = mu1 if ref is None else ref
            np.testing.assert_allclose(mu1, ref, rtol=1e-8, atol=1e-12)
    assert np.max(np.abs(ref)) > 1e-4   # the rate did move mu (5.4e-4), far above the tolerances


def test_pcg_still_runs_with_a_deprecation_warning():
    m = _box(4, 2)
    with pytest.warns(DeprecationWarning, match="gmres-lu"):
        st = SolventTransport(m, ["xmax"], 0.0, solver="pcg")
    assert st.op.engine.solver == "gmres-lu"
