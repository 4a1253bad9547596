"""Heat operator: series solutions, monotonicity at tiny steps, energy balance, k_s(T)."""

import numpy as np
import pytest
import skfem

import transport_series as ts
from splitgel.material import law
from splitgel.material.params import Gel
from splitgel.material.thermal import WATER_AND_PNIPAM
from splitgel.transport import HeatTransport


def test_series_itself():
    """The series is 1 inside at t = 0+ and satisfies the bath value at x = 1."""
    x = np.linspace(0, 0.9, 10)
    np.testing.assert_allclose(ts.slab_series(x, 1e-9, 1.0, terms=20000), 1.0, atol=2e-3)
    assert abs(ts.slab_series(1.0, 0.01, 1.0)) < 1e-12


def test_slab_converges_to_series_at_second_order():
    errs = [ts.run_case(n, max(2, n * n // 8), dim=1)[0] for n in (10, 20, 40)]
    assert errs[-1] < 0.02  # kelvin, on a 20 K jump
    rates = np.log2(np.array(errs[:-1]) / errs[1:])
    np.testing.assert_allclose(rates, 2.0, atol=0.15)


def test_slab_and_cube_same_error_on_both_engines():
    for n, nt, dim in ((20, 8, 1), (4, 4, 3)):
        e_s, e_f = (ts.run_case(n, nt, dim=dim, engine=e, solver="gmres-lu")[0] for e in ("scipy", "fipy"))
        assert e_s > 1e-3   # a real discretisation error to compare
        assert abs(e_f - e_s) < 1e-9 * e_s


def test_cube_converges_to_product_series():
    errs = [ts.run_case(n, max(2, n * n // 8), dim=3)[0] for n in (4, 8)]
    assert errs[1] < errs[0] / 3
    assert errs[1] < 1.0  # kelvin; the corner where three bath faces meet dominates


def test_slab_time_refinement_is_first_order():
    errs = [ts.run_case(40, nt, dim=1)[0] for nt in (4, 8, 16)]
    rates = np.log2(np.array(errs[:-1]) / errs[1:])
    assert np.all(rates > 0.85) and np.all(rates < 1.15)


def _swollen_303():
    gel = Gel()
    J = 2.200703**3
    for _ in range(50):
        f = law.local_mu(J, 3.0, 0.0, 303.0, gel)
        J = J - f * law.capacity(J, 3.0, 303.0, gel)
    return float(J)


@pytest.mark.parametrize("dim, n", [(2, 20), (3, 6)])
def test_cooling_never_overshoots_even_at_tiny_steps(dim, n):
    """303 K gel into a 283 K bath, first step 1e-8 tbar, real k_s(T): T stays in [283, 303]."""
    xs = [np.linspace(0, 1, n + 1)] * dim
    m = (skfem.MeshQuad if dim == 2 else skfem.MeshHex).init_tensor(*xs)
    m = m.with_boundaries({"xmax": lambda x: np.isclose(x[0], 1), "ymax": lambda x: np.isclose(x[1], 1)})
    h = HeatTransport(m, 1.2e-8, WATER_AND_PNIPAM, ["xmax", "ymax"], 283.0)
    nc = h.view.ncells
    J = np.full(nc, _swollen_303())
    Jp = np.ones(nc)
    dt, lo, hi = 1e-8, np.inf, -np.inf
    T_prev = np.full(nc, 303.0)
    for _ in range(30):
        T, info = h.solve(dt, T_prev, J, Jp, 1.0)
        lo, hi = min(lo, T.min()), max(hi, T.max())
        assert np.all(T <= T_prev + 1e-9)  # cooling everywhere, never re-heating
        T_prev = T
        dt *= 2.0
    assert lo >= 283.0 - 1e-9 and hi <= 303.0 + 1e-9
    assert T.min() < 284.0  # and it did cool down


@pytest.mark.parametrize("engine", ["scipy", "fipy"])
def test_energy_balance_and_picard_with_temperature_dependent_k(engine):
    m = skfem.MeshQuad.init_tensor(np.linspace(0, 1, 13), np.linspace(0, 1, 9))
    m = m.with_boundaries({"xmax": lambda x: np.isclose(x[0], 1)})
    h = HeatTransport(m, 1.2e-8, WATER_AND_PNIPAM, ["xmax"], 283.0, tol=1e-13, engine=engine)
    nc = h.view.ncells
    rng = np.random.default_rng(0)
    J = 8.0 + rng.random(nc)          # phi varies cell to cell
    Jp = 1.0 + 0.1 * rng.random(nc)
    T_old = np.full(nc, 303.0)
    for dt in (1e-4, 1e-3, 1e-2):
        E0 = h.energy(J, Jp, T_old)
        T, info = h.solve(dt, T_old, J, Jp, 1.0)
        assert info.picard >= 2 and info.dT < 1e-9
        dE = h.energy(J, Jp, T) - E0
        assert dE < 0
        assert abs(dE - dt * info.inflow) < 1e-9 * abs(dE)
        T_old = T


def test_a_step_depends_on_its_arguments_alone_and_length_scale_cancels():
    """Same mesh-unit problem on a mesh 1000x larger in mesh units with t scaled by 1e6.

    A second solve from the same arguments, after a solve from another T_old (which
    leaves a kept LU behind), repeats the first bit for bit: resume depends on it.
    """
    out = []
    for s in (1.0, 1000.0):
        m = skfem.MeshQuad.init_tensor(np.linspace(0, s, 9), np.linspace(0, s / 8, 2))
        m = m.with_boundaries({"xmax": lambda x, s=s: np.isclose(x[0], s)})
        h = HeatTransport(m, 1.2e-8, WATER_AND_PNIPAM, ["xmax"], 283.0)
        args = (0.01 * s**2, np.full(8, 303.0), np.full(8, 2.0), np.ones(8), 1.0)
        T, _ = h.solve(*args)
        h.solve(args[0], np.linspace(290.0, 300.0, 8), *args[2:])
        h.forget_factorizations()
        np.testing.assert_array_equal(h.solve(*args)[0], T)
        out.append(T)
    assert out[0].min() < 300.0   # it did conduct
    np.testing.assert_allclose(out[0], out[1], rtol=1e-12)
