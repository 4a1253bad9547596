"""Linear solvers: every available one agrees with SuperLU, and Newton stays quadratic with it."""

import numpy as np
import pytest
import scipy.sparse as sp

from splitgel.errors import InputError
from splitgel.material.params import Gel
from splitgel.mechanics import GelMechanics, available_solvers, solvers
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
    def f(A, b):
        return b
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

    def boom(self, phase, A, b=None):
        raise RuntimeError("simulated PARDISO failure")
    monkeypatch.setattr(solvers._PardisoHandle, "call", boom)
    np.testing.assert_allclose(K @ solve(K, b), b, atol=1e-14)
    assert solve.stats["direct_fallbacks"] == 1


@pytest.mark.skipif("pardiso" not in available_solvers(), reason="pypardiso not installed")
def test_pardiso_reuses_analysis_and_stays_exact(systems):
    K, b, _ = systems[302.0]
    solve = get_solver("pardiso")
    solvers.release_pardiso()
    x1 = solve(K, b)
    key = solvers._DRAINED.pattern
    assert key is not None
    K2 = sp.csr_matrix(K, copy=True)
    rows = np.repeat(np.arange(K2.shape[0]), np.diff(K2.indptr))
    f = 1.0 + 0.05 * np.cos(np.arange(K2.shape[0]))
    K2.data *= f[rows] * f[K2.indices]  # same pattern, other (still symmetric) values
    x2 = solve(K2, b)  # reuses the ordering
    assert solvers._DRAINED.pattern == key
    for M, x in ((K, x1), (K2, x2)):
        ref = sp.linalg.spsolve(sp.csc_matrix(M), b)
        assert np.linalg.norm(x - ref) <= 1e-8 * np.linalg.norm(ref)
    solvers.release_pardiso()
    assert solvers._DRAINED.pattern is None


def test_kept_factorizer_without_pardiso_is_superlu(systems):
    K, b, _ = systems[283.0]
    factorize = solvers.kept_factorizer("superlu")
    lu = factorize(K)
    assert factorize.backend == "superlu" and isinstance(lu, solvers.SymmetricLU)
    assert np.linalg.norm(K @ lu.solve(b) - b) <= 1e-10 * np.linalg.norm(b)


@pytest.mark.skipif("pardiso" not in available_solvers(), reason="pypardiso not installed")
@pytest.mark.parametrize("T", [302.0, 283.0])
def test_kept_pardiso_solves_reuses_its_analysis_and_repeats_its_bits(systems, T):
    """The kept PARDISO factorisation (the coupled step's where the solver is pardiso): exact on
    the definite and the indefinite tangent, its analysis kept for the next matrix of the same
    pattern (which retires the previous factor)."""
    K, b, _ = systems[T]
    factorize = solvers.kept_factorizer("pardiso")
    assert factorize.backend == "pardiso"
    lu = factorize(K)
    x = lu.solve(b)
    assert lu.backend == "pardiso" and not lu.pivoting
    ref = sp.linalg.spsolve(sp.csc_matrix(K), b)
    assert np.linalg.norm(x - ref) <= 1e-10 * np.linalg.norm(ref)
    key = lu.handle.pattern
    K2 = sp.csr_matrix(K, copy=True)
    K2.data *= 1.0 + 0.01 * np.cos(np.arange(K2.data.size))  # same pattern, unsymmetric values
    lu2 = factorize(K2)
    assert lu2.handle is lu.handle and lu.handle.pattern == key
    with pytest.raises(RuntimeError, match="replaced"):
        lu.solve(b)
    ref2 = sp.linalg.spsolve(sp.csc_matrix(K2), b)
    assert np.linalg.norm(lu2.solve(b) - ref2) <= 1e-10 * np.linalg.norm(ref2)


def _resident_kib():
    with open("/proc/self/status") as f:
        return next(int(line.split()[1]) for line in f if line.startswith("VmRSS"))


@pytest.mark.skipif("pardiso" not in available_solvers(), reason="pypardiso not installed")
def test_a_cleared_pardiso_cache_frees_its_factor_and_refactorises_to_the_same_bits():
    """FactorCache.clear frees the PARDISO factor (phase 0: MKL's memory, which outlives the
    dropped object), keeping the analysis; the next factorisation repeats the bits."""
    from splitgel.mechanics.newton import FactorCache

    m = _mech(n=6, order=2)
    u = m.initial_guess()
    K, b = m.tangent(u, 0.0, 283.0), -m.residual(u, 0.0, 283.0)[0]
    cache = FactorCache(solvers.kept_factorizer("pardiso"))
    cache.lu = cache.factorize(K)
    lu, first = cache.lu, cache.lu.solve(b)
    held = _resident_kib()
    cache.clear()
    assert cache.lu is None and _resident_kib() < held - 5_000  # the factor (tens of MB) is gone
    cache.clear()  # nothing held: nothing to free
    with pytest.raises(RuntimeError, match="replaced"):
        lu.solve(b)  # a freed factor never solves
    analyses = lu.handle.analyses
    np.testing.assert_array_equal(cache.factorize(K).solve(b), first)
    assert lu.handle.analyses == analyses  # the analysis was kept


def test_a_cleared_cache_calls_its_factorisers_free():
    from splitgel.mechanics.newton import FactorCache

    freed = []

    def factorize(K):
        return object()
    factorize.free = lambda: freed.append(True)
    cache = FactorCache(factorize)
    cache.lu = factorize(None)
    cache.clear()
    assert cache.lu is None and freed == [True]
    FactorCache(solvers.SymmetricLU).clear()  # no free: nothing to do


@pytest.mark.skipif("pardiso" not in available_solvers(), reason="pypardiso not installed")
def test_kept_pardiso_repeats_its_bits():
    """Factorisations of one matrix in fresh handles give the same bits (conditional
    reproducibility: what makes a resumed run exact).  Without it (PARDISO_IPARM[34] = 0), on
    two threads, five repeats of this 2187-unknown tangent all differed from the first."""
    m = _mech(n=4, order=2)
    u = m.initial_guess()
    K, b = m.tangent(u, 0.0, 283.0), -m.residual(u, 0.0, 283.0)[0]
    first = solvers.kept_factorizer("pardiso")(K).solve(b)
    for _ in range(5):
        np.testing.assert_array_equal(solvers.kept_factorizer("pardiso")(K, backend="pardiso").solve(b), first)


@pytest.mark.skipif("pardiso" not in available_solvers(), reason="pypardiso not installed")
def test_kept_pardiso_switches_to_superlu_when_it_fails(systems, monkeypatch):
    K, b, _ = systems[283.0]
    factorize = solvers.kept_factorizer("pardiso")

    def boom(self, phase, A, b=None):
        raise RuntimeError("simulated PARDISO failure")
    good = factorize(K)  # factorised before the failure; its solves fail below
    monkeypatch.setattr(solvers._PardisoHandle, "call", boom)
    lu = factorize(K)
    assert lu.backend == "superlu"
    assert np.linalg.norm(K @ lu.solve(b) - b) <= 1e-10 * np.linalg.norm(b)
    with pytest.raises(RuntimeError, match="replaced"):  # the failed factorisation released the handle
        good.solve(b)
    fresh = solvers.kept_factorizer("pardiso")
    monkeypatch.undo()
    later = fresh(K)
    call = solvers._PardisoHandle.call

    def solve_fails(self, phase, A, b=None):
        if phase == 33:
            raise RuntimeError("simulated PARDISO solve failure")
        return call(self, phase, A, b)
    monkeypatch.setattr(solvers._PardisoHandle, "call", solve_fails)
    assert np.linalg.norm(K @ later.solve(b) - b) <= 1e-10 * np.linalg.norm(b) and later.backend == "superlu"


def test_missing_optional_solver_message(monkeypatch):
    monkeypatch.setattr(solvers, "_have", lambda m: False)
    assert "pardiso" not in solvers.available() and "gmres-amg" not in solvers.available()
    name, reason = solvers.choose(10 * solvers.AUTO_AMG_MIN[1])
    assert name == "superlu" and "pyamg is not installed" in reason
    K = sp.csr_matrix(np.array([[2.0, 1.0], [1.0, 2.0]]))
    np.testing.assert_allclose(get_solver("auto")(K, np.array([3.0, 3.0])), [1.0, 1.0], rtol=1e-14)


def _needs_amg():
    return pytest.mark.skipif("gmres-amg" not in available_solvers(), reason="pyamg not installed")


def test_auto_chooses_by_size_and_records_why(monkeypatch):
    small = _mech("auto", n=2)
    assert small.linear_choice["requested"] == "auto"
    assert small.linear_choice["solver"] in ("superlu", "pardiso")
    assert str(small.ndofs) in small.linear_choice["reason"]
    assert _mech("superlu", n=2).linear_choice == {"requested": "superlu", "solver": "superlu",
                                                    "reason": "requested", "dofs": small.ndofs}
    if "gmres-amg" in available_solvers():
        monkeypatch.setattr(solvers, "AUTO_AMG_MIN", {1: 10, 2: 10})
        big = _mech("auto", n=2)
        assert big.linear_choice["solver"] == "gmres-amg" and big.solver_name == "gmres-amg"
        assert isinstance(big.solve_linear, solvers.AMGKrylov)
        # 2-D systems stay direct (nested-dissection fill is moderate there)
        assert solvers.choose(10**6, dim=2)[0] in ("superlu", "pardiso")
    # Q2 switches later than Q1 (denser rows, more Krylov iterations: bench_scaling)
    if "gmres-amg" in available_solvers() and "pardiso" not in available_solvers():
        monkeypatch.undo()
        assert solvers.choose(60000, 3, order=1)[0] == "gmres-amg"
        assert solvers.choose(60000, 3, order=2)[0] == "superlu"


def test_rigid_modes_follow_the_current_configuration():
    # a free body at its free-swelling state (303 K) rotated by 60 degrees: stress-free, so
    # the tangent there annihilates the rigid motions of the *rotated* body, not of the mesh
    m = GelMechanics(box([1, 1, 1], 2), Gel(Nv=0.01), F0=2.200703, order=2, bcs={}, T_ref=303.0)
    X = m.sbasis.doflocs
    c, s_ = np.cos(np.pi / 3), np.sin(np.pi / 3)
    R = np.array([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]])
    u = (R @ X - X).T.ravel()
    r, bad = m.residual(u, 0.0, 303.0)
    assert bad is None and np.linalg.norm(r) < 1e-6 * m.force_scale
    K = m.tangent(u, 0.0, 303.0)
    B_now, B_mesh = m._rigid_modes(u), m._rigid_modes()
    assert B_now.shape == (m.ndofs, 6)
    scale = abs(K).max() * np.linalg.norm(B_now, axis=0)
    assert np.all(np.linalg.norm(K @ B_now, axis=0) < 1e-5 * scale)
    # rotations about the mesh state are not null modes of the rotated body (so the test can fail)
    assert np.any(np.linalg.norm(K @ B_mesh, axis=0) > 1e-2 * scale)


@_needs_amg()
def test_gmres_amg_reuses_its_hierarchy_and_stays_exact(systems):
    K, b, B = systems[302.0]
    solve = get_solver("gmres-amg", near_nullspace=B)
    x1 = solve(K, b)
    assert solve.last["setup"] and not solve.last["fallback"] and solve.stats["amg_setups"] == 1
    K2 = sp.csr_matrix(K, copy=True)
    rows = np.repeat(np.arange(K2.shape[0]), np.diff(K2.indptr))
    f = 1.0 + 0.02 * np.cos(np.arange(K2.shape[0]))
    K2.data *= f[rows] * f[K2.indices]  # a nearby tangent (the next Newton iteration)
    x2 = solve(K2, b)
    assert solve.last["reused"] and solve.stats["amg_setups"] == 1
    assert solve.stats["linear_solves"] == 2 and solve.stats["factorizations"] == 0
    assert solve.stats["krylov_iterations"] >= 2
    for M, x in ((K, x1), (K2, x2)):
        ref = sp.linalg.spsolve(sp.csc_matrix(M), b)
        assert np.linalg.norm(x - ref) <= 1e-7 * np.linalg.norm(ref)
    solve.forget()
    solve(K2, b)
    assert solve.last["setup"] and solve.stats["amg_setups"] == 2


@_needs_amg()
def test_gmres_amg_falls_back_when_krylov_fails(systems, monkeypatch):
    K, b, B = systems[302.0]
    solve = get_solver("gmres-amg", near_nullspace=B)
    solve.max_iterations = 2  # cannot reach 1e-10 in two iterations: the direct solver answers
    x = solve(K, b)
    assert solve.last["fallback"] and solve.stats["direct_fallbacks"] == 1
    assert solve.stats["factorizations"] >= 1
    ref = sp.linalg.spsolve(sp.csc_matrix(K), b)
    assert np.linalg.norm(x - ref) <= 1e-8 * np.linalg.norm(ref)
    # back-off: the next solve goes straight to the direct solver (no set-up), the one
    # after tries AMG again; forget() (each transient step) resets the back-off
    solve(K, b)
    assert solve.last["fallback"] and not solve.last["setup"] and solve.stats["amg_setups"] == 1
    solve(K, b)
    assert solve.last["setup"] and solve.stats["amg_setups"] == 2 and solve.stats["direct_fallbacks"] == 3
    solve(K, b)
    assert not solve.last["setup"]  # skipped: the back-off has doubled to 2 solves
    solve.forget()
    solve(K, b)
    assert solve.last["setup"] and solve.stats["amg_setups"] == 3
    assert solve.stats["linear_solves"] == 5


@pytest.mark.parametrize("name", NAMES)
def test_newton_after_large_temperature_jump(name):
    # 303 -> 285 K from the 303 K state: the first tangents are indefinite; every solver
    # (GMRES converging or falling back) must retrace SuperLU's Newton path
    ref = _mech("superlu", n=3).solve(0.0, 285.0)
    m = _mech(name, n=3)
    res = m.solve(0.0, 285.0)
    assert ref.converged and res.converged
    assert res.iterations == ref.iterations
    r0, r1 = np.array(ref.residual_norms), np.array(res.residual_norms)
    big = r0 > 1e-6 * r0[0]
    np.testing.assert_allclose(r1[big], r0[big], rtol=1e-5)
    np.testing.assert_allclose(res.u, ref.u, rtol=0, atol=1e-9)
    assert m.counters["linear_solves"] == res.linear_solves == res.iterations


@pytest.mark.parametrize("name", NAMES)
def test_counters_add_up(name):
    m = _mech(name, n=3)
    r1 = m.solve(0.0, 300.0)
    r2 = m.solve(0.0, 298.0, u0=r1.u)
    c = m.counters
    assert c["linear_solves"] == r1.linear_solves + r2.linear_solves == r1.iterations + r2.iterations
    assert c["factorizations"] == r1.factorizations + r2.factorizations
    assert c["krylov_iterations"] == r1.krylov_iterations + r2.krylov_iterations
    if m.solver_name in ("gmres-amg", "cg-amg"):
        assert c["krylov_iterations"] > 0 and c["amg_setups"] >= 1
        assert c["factorizations"] >= c["direct_fallbacks"]
    else:
        assert c["factorizations"] == c["linear_solves"] and c["krylov_iterations"] == 0
    # modified Newton: one kept factorisation serves several solves
    mm = _mech("superlu", n=3)
    assert mm.reuse_factorization(True)
    a = mm.solve(0.0, 300.0)
    b = mm.solve(0.0, 299.5, u0=a.u)
    assert mm.counters["linear_solves"] == a.linear_solves + b.linear_solves
    assert mm.counters["factorizations"] == a.factorizations + b.factorizations < mm.counters["linear_solves"]


@pytest.mark.skipif("pardiso" not in available_solvers(), reason="pypardiso not installed")
def test_drained_pardiso_keeps_its_factorisation_across_a_method2_run(tmp_path):
    """Method 2 solves the drained mechanics at every step: with solver.linear = "pardiso" the
    factorisation is kept (modified Newton) as with SuperLU.  Before, every iteration refactorised
    (4^3 cube: 799 factorisations for 799 solves, 44 s against 11 s); the answer is the same."""
    import json
    from pathlib import Path

    from splitgel.cli import main

    scene = Path(__file__).resolve().parents[1] / "studies" / "cube_method2.toml"
    sets = ["mesh.cells=[2, 2, 2]", "output.figures=false", "output.xdmf=false", "time.end=0.01"]
    totals = {}
    for solver in ("superlu", "pardiso"):
        args = ["run", str(scene), "--out", str(tmp_path / solver), "--quiet"]
        for s in sets + [f'solver.linear="{solver}"']:
            args += ["--set", s]
        assert main(args) == 0
        totals[solver] = json.loads((tmp_path / solver / "summary.json").read_text())
    t = totals["pardiso"]["totals"]
    assert t["factorizations"] < 0.2 * t["linear_solves"]
    a, b = (totals[k]["final"]["volume_ratio"] for k in ("superlu", "pardiso"))
    assert a == pytest.approx(b, rel=1e-8)
