"""``time.coupling = "monolithic"``: one Newton on displacement and cell mu together.

Checked against independent things:
- the coupled Jacobian's blocks against central differences of the coupled residual
  (the mechanics and coupling blocks exact; the balance's u-block leaves out the
  mobility's dependence on u, a stated 1e-3-level omission);
- the quadrature reconstruction's derivative against brute-force differences;
- the fixed-stress split, which has the same fixed point: the same answer to the
  tolerances, with fewer linear solves, and the solvent ledger closed.
"""

import json
from pathlib import Path

import numpy as np
import pytest

import splitgel.mechanics.coupled as coupled
from splitgel.cli import main
from splitgel.run.figures import read_history
from splitgel.run.transient import TransientRun
from splitgel.scene.loader import load_scene

ROOT = Path(__file__).resolve().parents[1]
M1 = str(ROOT / "studies" / "cube_method1.toml")
# the linear transfer, on which the solve counts below were measured; the quadratic one (the
# default) is compared on its own below
SETS = ["mesh.cells=[3, 3, 3]", "mesh.grading=[1.0]", "mesh.order=2", "time.end=0.5", "time.stop_tol=0",
        "output.xdmf=false", "output.figures=false", 'solver.field_transfer="linear"']


def _coupled_system(monkeypatch, extra=()):
    """The residual, tangent and start of the first coupled solve of a 2^3 Q2 method-1 cube."""
    scene = load_scene(M1, ["mesh.cells=[2,2,2]", 'time.coupling="monolithic"', *extra])
    tr = TransientRun(scene)
    state = tr.initial_state()
    grabbed = {}

    class Stop(Exception):
        pass

    def grab(residual, tangent, solve, x0, free, *args, **kw):
        grabbed.update(residual=residual, tangent=tangent, x0=x0, free=free)
        raise Stop

    monkeypatch.setattr(coupled, "newton", grab)
    with pytest.raises(Stop):
        tr.split._monolithic(state, 1e-3, state.T, dict(state.totals), type(state.stats)())
    return tr, grabbed


@pytest.mark.parametrize("transfer", ["linear", "quadratic", "constant"])
def test_coupled_jacobian_matches_central_differences(monkeypatch, transfer):
    tr, g = _coupled_system(monkeypatch, [f'solver.field_transfer="{transfer}"'])
    R, free = g["residual"], g["free"]
    n = tr.mech.ndofs
    rng = np.random.default_rng(1)
    x = g["x0"].copy()
    # a smooth, non-uniform state (the limiter is not differentiable where mu is uniform)
    xc = tr.mech._centroids
    x[n:] += 2e-3 * np.sin(3 * xc[0] + 2 * xc[1] - xc[2])
    x[:n][free[:n]] += 1e-4 * rng.standard_normal(int(free[:n].sum()))
    K = g["tangent"](x)
    errors = {}
    for name, sl in (("u", slice(0, n)), ("mu", slice(n, None))):
        v = np.zeros_like(x)
        v[sl] = rng.standard_normal(x[sl].shape)
        v[~free] = 0.0
        h = 1e-6
        fd = (R(x + h * v)[0] - R(x - h * v)[0]) / (2 * h)
        jv = K @ v
        for block, bs in (("R_u", slice(0, n)), ("R_mu", slice(n, None))):
            a, b = fd[bs][free[bs]], jv[bs][free[bs]]
            errors[(block, name)] = np.linalg.norm(a - b) / np.linalg.norm(a)
    assert errors[("R_u", "u")] < 1e-7
    assert errors[("R_u", "mu")] < 1e-6
    assert errors[("R_mu", "mu")] < 1e-9
    # d balance/du leaves out d(mobility)/du: small, not zero
    assert 1e-6 < errors[("R_mu", "u")] < 1e-2


def test_coupled_matrix_keeps_one_sparsity_pattern(monkeypatch):
    """The start (mu uniform, so the limiter's derivative vanishes; the mesh state, so the flux
    has no cross terms) and a deformed, non-uniform state give the same pattern: a direct solver
    keeps its symbolic analysis for the run (PARDISO re-analysed at 16 of the 4^3 cube's 19
    factorisations without it).  Without ``_on_pattern`` the two patterns differ."""
    tr, g = _coupled_system(monkeypatch)
    n = tr.mech.ndofs
    x = g["x0"].copy()
    xc = tr.mech._centroids
    x[n:] += 2e-3 * np.sin(3 * xc[0] + 2 * xc[1] - xc[2])
    x[:n][g["free"][:n]] += 1e-4 * np.random.default_rng(2).standard_normal(int(g["free"][:n].sum()))
    K0, K1 = g["tangent"](g["x0"]), g["tangent"](x)
    assert K0.nnz == K1.nnz
    np.testing.assert_array_equal(K0.indptr, K1.indptr)
    np.testing.assert_array_equal(K0.indices, K1.indices)


def test_reconstruction_derivative_matches_brute_force(monkeypatch):
    tr, _ = _coupled_system(monkeypatch)
    recon = tr.mech.recon
    nc = tr.mech.nel
    v = -0.016 + 0.01 * np.cos(np.arange(nc))
    J = recon.jacobian(v, 0.0).toarray()
    h = 1e-7
    brute = np.column_stack([(recon.values(v + h * e, 0.0) - recon.values(v - h * e, 0.0)).ravel() / (2 * h)
                             for e in np.eye(nc)])
    assert np.max(np.abs(J - brute)) < 1e-6 * np.max(np.abs(brute))


def _run(out, coupling, *extra):
    args = ["run", M1, "--out", str(out), "--quiet"]
    for s in (*SETS, f'time.coupling="{coupling}"', *extra):
        args += ["--set", s]
    assert main(args) == 0
    return json.loads((out / "summary.json").read_text()), read_history(out / "history.csv")


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("coupling")
    return {c: _run(base / c, c) for c in ("fixed-stress", "monolithic")}


def _same_answer(split, mono, rel_volume, rel_probes):
    """The two runs' end states within the given tolerances, and their histories within 1e-6."""
    (s0, h0), (s1, h1) = split, mono
    assert s1["final"]["volume_ratio"] == pytest.approx(s0["final"]["volume_ratio"], rel=rel_volume)
    for p in "ABCD":
        assert s1["probes"][p]["stretch"] == pytest.approx(s0["probes"][p]["stretch"], rel=rel_probes)
    t = np.linspace(0.01, 0.5, 50)
    v0, v1 = (np.interp(t, h["tbar"], h["volume_ratio"]) for h in (h0, h1))
    assert np.max(np.abs(v1 / v0 - 1)) < 1e-6


def test_monolithic_gives_the_splits_answer(runs):
    _same_answer(runs["fixed-stress"], runs["monolithic"], 1e-8, 1e-7)


def test_monolithic_gives_the_splits_answer_with_the_quadratic_transfer(tmp_path):
    """The same fixed point with the quadratic transfer.  The two step sequences differ at the
    loops' tolerance, so the states at time.end differ by that much of the time error: measured
    3.1e-8 on the volume (the linear pair: 4.5e-9, and 3.7e-8 with time.tol = 1e-9)."""
    quad = 'solver.field_transfer="quadratic"'
    split, mono = (_run(tmp_path / c, c, quad) for c in ("fixed-stress", "monolithic"))
    (s0, _), (s1, _) = split, mono
    assert s1["resolved"]["solver"]["field_transfer"] == "quadratic"
    _same_answer(split, mono, 1e-7, 2e-7)
    assert s1["totals"]["linear_solves"] < s0["totals"]["linear_solves"]
    assert max(s0["mass_error"], s1["mass_error"]) < 1e-8


def test_monolithic_needs_fewer_linear_solves_and_keeps_the_ledger(runs):
    (s0, _), (s1, _) = runs["fixed-stress"], runs["monolithic"]
    per_step = s1["totals"]["linear_solves"] / s1["steps"]
    assert per_step < 6 and s1["totals"]["linear_solves"] < 0.7 * s0["totals"]["linear_solves"]
    for s in (s0, s1):
        assert s["mass_error"] < 1e-8


def test_unknown_coupling_is_one_clear_line(tmp_path, capsys):
    code = main(["run", M1, "--out", str(tmp_path / "x"), "--set", 'time.coupling="both"'])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "time.coupling" in err[0]


def _cubic_system(n=40, seed=3):
    """``R(x) = A x + x^3 - b`` (free dofs all but the first, held at 0), its Jacobian, and b."""
    import scipy.sparse as sp

    rng = np.random.default_rng(seed)
    A = sp.diags([-np.ones(n - 1), 2.5 * np.ones(n), -np.ones(n - 1)], [-1, 0, 1], format="csc")
    b = rng.uniform(0.5, 1.5, n)
    free = np.ones(n, bool)
    free[0] = False

    def residual(x):
        r = A @ x + x ** 3 - b
        r[~free] = 0.0
        return r, None

    def tangent(x):
        K = (A + sp.diags(3 * x ** 2)).tolil()
        K[0, :] = 0.0
        K[:, 0] = 0.0
        K[0, 0] = 1.0
        return K.tocsc()

    return residual, tangent, free


def test_newton_weights_and_krylov_steps_with_a_kept_factor():
    """The weighted norm sets what converged means; the Krylov step (GMRES on differences of the
    residual, preconditioned by a stale factorisation) saves factorisations and reaches the same root."""
    import scipy.sparse.linalg as spla

    from splitgel.mechanics.newton import FactorCache, newton

    residual, tangent, free = _cubic_system()
    x0 = np.zeros(free.size)
    exact = newton(residual, tangent, spla.spsolve, x0, free, 1e-13, 1e-13)
    assert exact.converged
    # a kept factorisation of the Jacobian at the start, far from the root
    runs = {}
    for krylov in (False, True):
        cache = FactorCache(spla.splu, rate=0.1, krylov=krylov)
        cache.lu = spla.splu(tangent(x0))
        runs[krylov] = res = newton(residual, tangent, None, x0, free, 1e-13, 1e-13, cache=cache)
        assert res.converged and np.allclose(res.u, exact.u, atol=1e-12)
    assert runs[True].krylov_iterations > 0 and runs[True].factorizations < runs[False].factorizations
    # weights: a residual that meets r_tol unweighted but not weighted x 1e6 needs more iterations
    loose = newton(residual, tangent, spla.spsolve, x0, free, 1e-6, 1.0)
    tight = newton(residual, tangent, spla.spsolve, x0, free, 1e-6, 1.0, weights=np.full(free.size, 1e6))
    assert tight.iterations > loose.iterations
    assert np.linalg.norm(residual(tight.u)[0]) <= 1e-12


def test_a_scene_from_before_time_coupling_runs_and_resumes_as_it_did():
    """A resolved scene without time.coupling (a checkpoint of an older splitgel) keeps the split."""
    from splitgel.run.checkpoint import scene_differences
    from splitgel.run.setup import build_setup

    given = load_scene(M1, [])
    old = {sec: dict(t) for sec, t in given.items()}
    del old["time"]["coupling"]
    assert given["time"]["coupling"] == "auto"
    assert build_setup(old).time.coupling == "fixed-stress"
    assert build_setup(given).time.coupling == "auto"
    # resuming it with today's default would change how it runs: refused, with the key named
    assert any(d.startswith("time.coupling") for d in scene_differences(old, given))
    split = load_scene(M1, ['time.coupling="fixed-stress"'])
    assert scene_differences(old, split) == []


def test_a_fall_back_step_holds_one_factorisation_at_a_time(monkeypatch):
    """When the coupled Newton fails and the split takes the step, the kept coupled
    factorisation is dropped before the split's drained one is made, and the drained one after
    the step: two held together made the run's peak memory (PARDISO, 12^3 and 16^3 Q2)."""
    from splitgel.coupling.driver import StepFailed

    scene = load_scene(M1, ["mesh.cells=[2,2,2]", *SETS[1:]])
    tr = TransientRun(scene)
    split, mech = tr.split, tr.split.mech
    state = tr.initial_state()
    state, _ = split.step(state, 1e-6)  # a first step: the coupled factorisation is kept
    state, _ = split.step(state, 2e-6)
    assert mech._coupled_cache is not None and mech._coupled_cache.lu is not None
    order = []

    def failing(*args, **kw):
        raise StepFailed("simulated", {})

    forget, fixed_stress = mech.forget_factorizations, split._fixed_stress

    def forget_spy(*args, **kw):
        order.append("forget")
        return forget(*args, **kw)

    def fixed_stress_spy(*args, **kw):
        # the coupled factorisation is gone while the split solves
        assert mech._coupled_cache.lu is None
        order.append("split")
        return fixed_stress(*args, **kw)

    monkeypatch.setattr(split, "_monolithic", failing)
    monkeypatch.setattr(mech, "forget_factorizations", forget_spy)
    monkeypatch.setattr(split, "_fixed_stress", fixed_stress_spy)
    state, _ = split.step(state, 4e-6)
    assert order[-3:] == ["forget", "split", "forget"]
    assert state.totals["coupled_fallbacks"] >= 1
    assert mech._factors is None or mech._factors.lu is None  # the drained one is not kept either
