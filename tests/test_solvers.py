"""Linear solvers: every available one agrees with SuperLU, and Newton stays quadratic with it."""

import numpy as np
import pytest
import scipy.sparse as sp

from splitgel.errors import InputError
from splitgel.material.params import Gel
from splitgel.mechanics import GelMechanics, available_solvers
from splitgel.mechanics import solvers
from splitgel.mechanics.solvers import get_solver
from splitgel.mesh import box

NAMES = available_solvers() + ["auto"]


def _mech(solver="superlu", n=3, order=1):
    return GelMechanics(box([1, 1, 1], n), Gel(Nv=0.01), F0=2.200703, order=order,
                        bcs={"xmin": "symmetry", "ymin": "symmetry", "zmin": "fixed"},
                        solver=solver, T_ref=303.0)


@pytest.fixture(scope="module")
def systems():
    """Tangents at the mesh state: SPD at 302 K, indefinite at 283 K (compressed gel)."""
    m = _mech(n=3, order=2)
    u = m.initial_guess()
    out = {}
    for T in (302.0, 283.0):
        out[T] = (m.tangent(u, 0.0, T), -m.residual(u, 0.0, T)[0], m._rigid_modes())
    return out


def test_superlu_always_available():
    assert {"superlu", "superlu-colamd"} <= set(available_solvers())


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("T", [302.0, 283.0])
def test_solution_equals_superlu(systems, name, T):
    K, b, B = systems[T]
    x_ref = sp.linalg.spsolve(sp.csc_matrix(K), b)
    x = get_solver(name, near_nullspace=B)(K, b)
    assert np.linalg.norm(K @ x - b) <= 1e-8 * np.linalg.norm(b)
    assert np.linalg.norm(x - x_ref) <= 1e-7 * np.linalg.norm(x_ref)


def test_tangent_at_283_is_indefinite(systems):
    # why CG alone is not robust here (cg-amg falls back to SuperLU)
    with pytest.raises(np.linalg.LinAlgError):
        np.linalg.cholesky(systems[283.0][0].toarray())
    np.linalg.cholesky(systems[302.0][0].toarray())


@pytest.mark.parametrize("name", NAMES)
def test_newton_quadratic_with_each_solver(name):
    ref = _mech("superlu", n=4).solve(0.0, 300.0)
    res = _mech(name, n=4).solve(0.0, 300.0)
    assert ref.converged and res.converged
    assert res.iterations == ref.iterations
    r = res.residual_norms
    # the last steps above round-off are quadratic: log r_{k+1} ~ 2 log r_k relative to r_0
    k = max(i for i in range(1, len(r) - 1) if r[i + 1] > 1e-16)
    order = np.log(r[k + 1] / r[k]) / np.log(r[k] / r[k - 1])
    assert order > 1.6, r
    np.testing.assert_allclose(res.u, ref.u, rtol=0, atol=1e-9)


def test_callable_passthrough_and_unknown_name():
    f = lambda A, b: b
    assert get_solver(f) is f
    with pytest.raises(InputError, match="unknown linear solver"):
        get_solver("nonsense")


def test_fallback_when_solver_fails(monkeypatch):
    # a fast path that returns garbage must not reach Newton: the result is checked
    K = sp.csr_matrix(np.array([[4.0, 1.0], [1.0, -3.0]]))
    b = np.array([1.0, 2.0])
    x = solvers._superlu_symmetric(K, b)
    np.testing.assert_allclose(K @ x, b, atol=1e-14)
    if "cg-amg" in available_solvers():
        x = get_solver("cg-amg")(K, b)  # indefinite: CG breaks down, SuperLU answers
        np.testing.assert_allclose(K @ x, b, atol=1e-12)


@pytest.mark.skipif("pardiso" not in available_solvers(), reason="pypardiso not installed")
def test_pardiso_falls_back_on_error(monkeypatch):
    K = sp.csr_matrix(np.array([[2.0, 1.0], [1.0, 2.0]]))
    b = np.array([1.0, 0.0])
    solve = get_solver("pardiso")
    solve(K, b)  # creates the shared PyPardisoSolver

    def boom(A, b):
        raise RuntimeError("simulated PARDISO failure")
    monkeypatch.setattr(solvers._PARDISO, "_call_pardiso", boom)
    monkeypatch.setattr(solvers._PARDISO, "solve", boom)
    np.testing.assert_allclose(K @ solve(K, b), b, atol=1e-14)


@pytest.mark.skipif("pardiso" not in available_solvers(), reason="pypardiso not installed")
def test_pardiso_reuses_analysis_and_stays_exact(systems):
    K, b, _ = systems[302.0]
    solve = get_solver("pardiso")
    solvers.release_pardiso()
    x1 = solve(K, b)
    key = solvers._PARDISO_PATTERN
    assert key is not None
    K2 = sp.csr_matrix(K, copy=True)
    rows = np.repeat(np.arange(K2.shape[0]), np.diff(K2.indptr))
    f = 1.0 + 0.05 * np.cos(np.arange(K2.shape[0]))
    K2.data *= f[rows] * f[K2.indices]  # same pattern, other (still symmetric) values
    x2 = solve(K2, b)  # reuses the ordering
    assert solvers._PARDISO_PATTERN == key
    for M, x in ((K, x1), (K2, x2)):
        ref = sp.linalg.spsolve(sp.csc_matrix(M), b)
        assert np.linalg.norm(x - ref) <= 1e-8 * np.linalg.norm(ref)
    solvers.release_pardiso()
    assert solvers._PARDISO_PATTERN is None


def test_missing_optional_solver_message(monkeypatch):
    monkeypatch.setattr(solvers, "_have", lambda m: False)
    assert "pardiso" not in solvers.available() and "cg-amg" not in solvers.available()
    assert get_solver("auto") is solvers._superlu_symmetric
