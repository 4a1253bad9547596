"""The operator-split driver in isolation, on toy numpy ports (no FiPy, no scikit-fem).

The driver (:mod:`splitgel.coupling.driver`) talks to mechanics, solvent and heat only
through the protocols of :mod:`splitgel.coupling.ports`.  Here those are played by

* ``ToyMechanics``: the exact local free-swelling relation per cell (docs/model.md Eq. 54),
  ``mu = Nv/J (J^(2/3) - 1) + m1(J, T)``, solved by Newton on the swollen branch;
  ``u`` is the array of J, the gel is isotropic (Ibar = 3, sigma_m = 0);
* ``ToySolvent``: a 1-D cell-centred finite-volume solvent balance on [0, 1], no flux at
  x = 0, ``mu = mu_bath`` at x = 1, mobility ``(J-1)/J J' C'^-1`` (harmonic on faces),
  in exactly the fixed-stress form the driver expects;
* ``ToyHeat``: 1-D implicit-Euler heat conduction with ``T = T_bath`` at x = 1.

Every assertion compares with something the driver does not compute: the monolithic
backward-Euler solution of the same discrete system (scipy ``fsolve``), the analytic
free-swelling state of the bath, the solvent ledger (content change = integrated
inflow), first-order convergence of one-pass staggering, the analytic decay of the 1-D
heat equation, and an independent replay of the heat steps.
"""

from __future__ import annotations

import math
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.optimize import fsolve

from splitgel.coupling.driver import OperatorSplit, StepControl, StepStats
from splitgel.coupling.ports import Equilibrium, FrozenMechanics
from splitgel.errors import NumericalFailure
from splitgel.material import Gel, law


def _control(**kw):
    """StepControl with the settings these tests were written for: fixed steps of implicit Euler
    and the fixed-stress split unless they ask otherwise (the library defaults are the scene
    defaults: BDF2 with error control, the coupled Newton; tests/test_monolithic.py has that)."""
    base = {"scheme": "euler", "rtol": 0.0, "max_change": 0.05, "stop_tol": 0.0, "max_steps": 0,
            "coupling": "fixed-stress"}
    return StepControl(**{**base, **kw})

GEL = Gel(Nv=0.01)
T_HOT, T_COLD = 303.0, 283.0
STRETCH_303, STRETCH_283 = 2.200703, 3.067311          # docs/model.md section 5, checked values
J0 = STRETCH_303**3                                   # the mesh state: free swelling at 303 K, mu = 0


def free_mu(J, T, gel=GEL):
    """Eq. 54: chemical potential of free swelling at J (isotropic, sigma_m = 0)."""
    J = np.asarray(J, float)
    return gel.Nv / J * (J ** (2 / 3) - 1) + law.m1(J, T, gel)


def free_J(mu, T, J_start, gel=GEL, tol=1e-13, maxit=60):
    """Newton on Eq. 54 per cell (stable swollen branch), kept in J > 1. Returns (J, ok, its)."""
    mu = np.asarray(mu, float)
    T = np.broadcast_to(np.asarray(T, float), mu.shape)
    J = np.array(np.broadcast_to(J_start, mu.shape), float)
    for it in range(1, maxit + 1):
        f = free_mu(J, T, gel) - mu
        slope = law.dmu_dJ(J, 3.0, T, gel)          # exact d(Eq. 54)/dJ for Ibar = 3
        step = f / slope
        J_new = J - step
        J_new = np.where(J_new > 1.0, J_new, 0.5 * (J + 1.0))
        done = np.max(np.abs(J_new - J) / J) < tol
        J = J_new
        if done:
            return J, bool(np.all(np.isfinite(J))), it
    return J, False, maxit


class ToyMechanics:
    """Exact local free swelling per cell. ``u`` is J per cell."""

    frozen = False

    def __init__(self, n, J0=J0, gel=GEL):
        self.n, self.J0, self.gel, self.dim = n, J0, gel, 1
        self.calls = 0

    def solve(self, mu, T, u0, looseness=1.0):
        self.calls += 1
        J, ok, its = free_J(mu, T, u0, self.gel)
        return Equilibrium(u=J, converged=ok, iterations=its, message="" if ok else "toy Newton stalled")

    def forget_factorizations(self):
        pass

    def cell_fields(self, u, mu, T):
        J = np.asarray(u, float)
        Jp = J / self.J0
        return {"J": J, "Jp": Jp, "Ibar": np.full(self.n, 3.0), "sigma_m": np.zeros(self.n),
                "Cinv_p": (Jp ** (-2 / 3))[None, None, :].copy()}


def mobility(J, Jp, Cinv_p):
    return (J - 1) / J * Jp * np.asarray(Cinv_p)[0, 0]


class ToySolvent:
    """1-D finite volumes on [0, 1]: no flux at x = 0, mu = mu_bath at x = 1."""

    def forget_factorizations(self):
        pass

    def __init__(self, n, mu_bath=0.0, J0=J0, report_inflow=True):
        self.n, self.mu_bath, self.J0, self.report_inflow = n, mu_bath, J0, report_inflow
        self.dx = 1.0 / n
        #: the SolventPort's cell volumes (content = sum(cell_measure * J'))
        self.cell_measure = np.full(n, self.dx)
        self.calls = 0

    def _faces(self, M):
        """Interior face conductances (harmonic mean / dx) and the bath face's (M / (dx/2))."""
        Mi = 2 * M[:-1] * M[1:] / (M[:-1] + M[1:]) / self.dx
        return Mi, M[-1] / (0.5 * self.dx)

    def div_integral(self, M, mu):
        """Sum over each cell's faces of the inflow rate (cell-integrated divergence)."""
        Mi, Mb = self._faces(M)
        F = Mi * (mu[1:] - mu[:-1])            # flux from i+1 into i through face i+1/2
        out = np.zeros(self.n)
        out[:-1] += F
        out[1:] -= F
        out[-1] += Mb * (self.mu_bath - mu[-1])
        return out

    def solve(self, dt, mu_iter, Jp_iter, Jp_old, J, Cinv_p, cap, extra_rate):
        self.calls += 1
        M = mobility(J, Jp_iter, Cinv_p)
        Mi, Mb = self._faces(M)
        dx = self.dx
        a = dx * cap / self.J0 / dt
        diag = a.copy()
        diag[:-1] += Mi
        diag[1:] += Mi
        diag[-1] += Mb
        A = sp.diags([diag, -Mi, -Mi], [0, 1, -1], format="csc")
        rhs = a * mu_iter - dx * (Jp_iter - Jp_old) / dt
        rhs[-1] += Mb * self.mu_bath
        if extra_rate is not None:
            rhs -= dx * extra_rate
        mu = spla.spsolve(A, rhs)
        # like SolventTransport: the solve's own boundary flux (mobility of iterate k)
        inflow = float(Mb * (self.mu_bath - mu[-1])) if self.report_inflow else None
        return mu, SimpleNamespace(inflow=inflow)

    def content(self, Jp):
        return float(np.sum(self.dx * Jp))

    def inflow(self, mu, J, Jp, Cinv_p):
        M = mobility(J, Jp, Cinv_p)
        return float(M[-1] / (0.5 * self.dx) * (self.mu_bath - mu[-1]))


class ToyHeat:
    """1-D implicit Euler heat conduction, T = T_bath at x = 1, insulated at x = 0.

    ``alpha`` is the diffusivity in tbar units; with ``J_power`` != 0 it is scaled by
    ``(J/J_ref)**J_power`` so that the heat solve depends on the mechanics' J."""

    def forget_factorizations(self):
        pass

    def __init__(self, n, T_bath, alpha=1.0, J_power=0.0, J_ref=J0):
        self.n, self.T_bath, self.alpha, self.J_power, self.J_ref = n, T_bath, alpha, J_power, J_ref
        self.dx = 1.0 / n
        self.calls = 0

    def solve(self, dt, T_old, J, Jp, Cinv_p):
        self.calls += 1
        return implicit_heat_step(dt, np.asarray(T_old, float),
                                  self.alpha * (np.asarray(J) / self.J_ref) ** self.J_power,
                                  self.dx, self.T_bath), None


def implicit_heat_step(dt, T_old, K, dx, T_bath):
    """(T - T_old)/dt = d/dx(K dT/dx), dense, for replay and the toy port."""
    n = T_old.size
    Ki = 2 * K[:-1] * K[1:] / (K[:-1] + K[1:]) / dx**2
    Kb = K[-1] / (0.5 * dx * dx)
    A = np.diag(np.full(n, 1 / dt))
    for i in range(n - 1):
        A[i, i] += Ki[i]
        A[i + 1, i + 1] += Ki[i]
        A[i, i + 1] -= Ki[i]
        A[i + 1, i] -= Ki[i]
    A[-1, -1] += Kb
    b = T_old / dt
    b[-1] += Kb * T_bath
    return np.linalg.solve(A, b)


# --- set-ups ---------------------------------------------------------------------------

MU_INIT = float(free_mu(J0, T_COLD))                  # the 303 K gel seen at 283 K: -0.0160537


def cooled_gel(n=6, control=None, mech=None, solvent=None):
    """Method 1 on the toys: the 303 K gel at 283 K, bath mu = 0."""
    mech = mech or ToyMechanics(n)
    solvent = solvent or ToySolvent(n, mu_bath=0.0)
    drv = OperatorSplit(mech, GEL, J0, solvent=solvent, control=control or _control(),
                        mu_bath=0.0, T_bath=T_COLD, mu_init=MU_INIT, T_init=T_COLD)
    st = drv.initial_state(np.full(n, J0), np.full(n, MU_INIT), np.full(n, T_COLD))
    return drv, st


def last(gen):
    out = None
    for item in gen:
        out = item
    return out


def monolithic_step(mu_n, J_n, dt, n, T=T_COLD, mu_bath=0.0):
    """Backward Euler of the same discrete system, solved for mu directly (no splitting).

    Unknowns (mu, J) per cell: Eq. 54 holds in each cell, and
    dx (J'(mu) - J'^n)/dt = sum of face fluxes with the mobility at the new state."""
    tool = ToySolvent(n, mu_bath)
    Jp_n = J_n / J0

    def resid(x):
        mu, J = x[:n], x[n:]
        Jp = J / J0
        M = mobility(J, Jp, (Jp ** (-2 / 3))[None, None])
        mass = tool.dx * (Jp - Jp_n) / dt - tool.div_integral(M, mu)
        local = free_mu(J, T) - mu
        return np.concatenate([mass * 1e3, local * 1e3])

    x, info, ier, msg = fsolve(resid, np.concatenate([mu_n, J_n]), xtol=1e-13, full_output=True)
    # fsolve may report slow progress once it sits at round-off; the residual decides
    assert np.max(np.abs(resid(x))) < 1e-11, msg
    return x[:n], x[n:]


# --- (1) fixed-stress converges to the monolithic solution ------------------------------

@pytest.mark.parametrize("anderson, beta", [(0, 1.0), (3, 1.0), (0, 0.7), (3, 0.7)])
@pytest.mark.parametrize("dt", [0.05, 2.0])
def test_converged_fixed_stress_step_is_the_monolithic_step(dt, anderson, beta):
    """Acceleration (Anderson depth, stabiliser scale) changes the path, not the fixed point."""
    n = 5
    ctl = _control(t_end=dt, dt0=dt, dt_max=dt, iterations=200, tol=1e-13, fs_anderson=anderson,
                      fs_beta=beta)
    drv, st0 = cooled_gel(n, ctl)
    steps = list(drv.run(st0))
    assert len(steps) == 2 and steps[-1][0] == pytest.approx(dt, rel=1e-14)
    new = steps[-1][1]
    assert new.totals["cutbacks"] == 0
    assert new.stats.fs_iterations > 1            # it really iterated
    mu_ref, J_ref = monolithic_step(st0.mu, st0.fields["J"], dt, n)
    assert np.max(np.abs(mu_ref - st0.mu)) > 1e-4    # the step moved something
    assert np.max(np.abs(new.mu - mu_ref)) < 1e-8 * abs(MU_INIT)
    assert np.max(np.abs(new.fields["J"] / J_ref - 1)) < 1e-8
    assert abs(new.content - st0.content - new.inflow_integral) < 1e-11 * abs(new.content - st0.content)


def test_one_fixed_stress_iteration_is_not_the_monolithic_step():
    """The comparison above can fail: a one-pass step is visibly off the monolithic one."""
    n, dt = 5, 2.0
    drv, st0 = cooled_gel(n, _control(t_end=dt, dt0=dt, dt_max=dt, iterations=1))
    new = last(drv.run(st0))[1]
    mu_ref, _ = monolithic_step(st0.mu, st0.fields["J"], dt, n)
    assert np.max(np.abs(new.mu - mu_ref)) > 1e-6 * abs(MU_INIT)


# --- (2) + (3) the solvent ledger and the approach to the bath ---------------------------

def test_run_to_bath_equilibrium_conserves_solvent():
    n = 8
    ctl = _control(t_end=1e5, dt0=1e-4, dt_max=50.0, growth=1.5, iterations=100, tol=1e-12,
                      stop_tol=1e-6)
    drv, st0 = cooled_gel(n, ctl)
    c0 = st0.content
    assert c0 == pytest.approx(1.0, rel=1e-14)       # J' = 1 in the mesh state, unit length
    ts, states = [], []
    for t, st in drv.run(st0):
        ts.append(t)
        if st.step:
            assert st.mass_error < 1e-9, (t, st.mass_error)
        states.append(st)
    final = states[-1]
    assert final.t < ctl.t_end                       # stopped by the equilibrium criterion
    assert np.all(np.diff(ts) > 0)
    # (3) equilibrium with the bath: mu -> 0, J -> the analytic free-swelling J at 283 K
    assert np.max(np.abs(final.mu)) < 1e-6 * abs(MU_INIT)
    assert np.max(np.abs(states[-2].mu)) >= 1e-6 * abs(MU_INIT)   # it did not stop early
    stretch = final.fields["J"] ** (1 / 3)
    # |mu| < 1.6e-8 with dJ/dmu ~ 5.8e3 at J ~ 28.9: the stretch is within ~4e-6 of the bath's
    assert np.allclose(stretch, STRETCH_283, atol=5e-6)
    # the total solvent taken up is the analytic one: J'(bath) - 1 per unit length
    uptake = final.content - c0
    assert uptake == pytest.approx((STRETCH_283 / STRETCH_303) ** 3 - 1, rel=1e-3)
    assert final.inflow_integral == pytest.approx(uptake, rel=1e-9)
    # the steps grew from dt0 and were bounded by dt_max
    assert final.totals["dt_min_used"] == pytest.approx(1e-4)
    assert final.totals["dt_max_used"] == pytest.approx(50.0)
    # the gel swells from the bath face inward: the cell at x = 1 leads
    mid = states[len(states) // 3]
    assert mid.fields["J"][-1] > mid.fields["J"][0]


# --- (4) one-pass staggering is first order in dt ----------------------------------------

def _fixed_dt_run(dt, iterations, n=5, t_end=4.0):
    ctl = _control(t_end=t_end, dt0=dt, dt_max=dt, growth=1.0, iterations=iterations, tol=1e-13)
    drv, st0 = cooled_gel(n, ctl)
    st = last(drv.run(st0))[1]
    assert st.t == pytest.approx(t_end, rel=1e-12) and st.totals["cutbacks"] == 0
    return st


def test_one_pass_staggering_converges_first_order():
    errs = []
    for dt in (0.5, 0.25, 0.125):
        one = _fixed_dt_run(dt, iterations=1)
        assert one.totals["fs_iterations"] == one.step      # one transport+mechanics pass per step
        full = _fixed_dt_run(dt, iterations=200)
        errs.append(np.max(np.abs(one.mu - full.mu)))
    ratios = [errs[0] / errs[1], errs[1] / errs[2]]
    assert errs[0] > 1e-7
    for r in ratios:
        assert 1.6 < r < 2.5, (errs, ratios)


def test_one_pass_staggering_conserves_solvent_up_to_the_last_defect():
    """One pass stores what the previous step's storage term missed: the ledger telescopes."""
    st = _fixed_dt_run(0.25, iterations=1)
    dx = 1.0 / 5
    change = st.content - st.content0
    assert abs(change - st.inflow_integral) == pytest.approx(abs(np.sum(dx * st.defect)), rel=1e-9, abs=1e-15)
    assert abs(np.sum(dx * st.defect)) < 1e-3 * abs(change)
    # the defect itself is not zero: one pass does not converge the split, it defers the error
    assert np.max(np.abs(st.defect)) > 1e-9


# --- (5) mechanics failures: cut-backs, then a clear NumericalFailure -------------------

class FlakyMechanics(ToyMechanics):
    """Fails whenever mu moves by more than ``max_dmu`` from its last accepted call."""

    def __init__(self, n, max_dmu):
        super().__init__(n)
        self.max_dmu, self.failures = max_dmu, 0

    def solve(self, mu, T, u0, looseness=1.0):
        ref = free_mu(np.asarray(u0, float), T)
        if np.max(np.abs(np.asarray(mu) - ref)) > self.max_dmu:
            self.failures += 1
            return Equilibrium(u=u0, converged=False, iterations=3, message="toy: step too large")
        return super().solve(mu, T, u0)


def test_mechanics_failures_force_cutbacks_and_the_run_completes():
    n = 5
    ctl = _control(t_end=20.0, dt0=1.0, dt_max=5.0, iterations=100, tol=1e-12)
    mech = FlakyMechanics(n, max_dmu=2e-3)
    drv, st0 = cooled_gel(n, ctl, mech=mech)
    final = last(drv.run(st0))[1]
    assert final.t == pytest.approx(20.0)
    assert mech.failures > 0
    assert final.totals["cutbacks"] > 0
    assert final.totals["dt_min_used"] < 1.0                  # it had to go below dt0
    # the accepted steps are still the converged scheme: solvent is conserved
    assert final.mass_error < 1e-9


class DeadMechanics(ToyMechanics):
    def __init__(self, n):
        super().__init__(n)
        self.initial = True

    def solve(self, mu, T, u0, looseness=1.0):
        if self.initial:
            self.initial = False
            return super().solve(mu, T, u0)
        self.calls += 1
        return Equilibrium(u=u0, converged=False, iterations=50, message="toy: Newton diverged",
                           where={"cell": 3})


def test_mechanics_that_always_fails_raises_numerical_failure():
    n = 5
    ctl = _control(t_end=1.0, dt0=1e-3, dt_min=1e-6)
    drv, st0 = cooled_gel(n, ctl, mech=DeadMechanics(n))
    with pytest.raises(NumericalFailure) as exc:
        last(drv.run(st0))
    msg = str(exc.value)
    assert "tbar = 0" in msg and "dt_min" in msg
    assert "toy: Newton diverged" in msg
    assert exc.value.where["t"] == 0.0 and exc.value.where["dt"] < 1e-6
    assert exc.value.where["cell"] == 3
    # 1e-3 halved until below 1e-6: exactly 10 attempts
    assert math.ceil(math.log2(1e-3 / 1e-6)) == 10
    assert drv.mech.calls == 1 + 10


def test_initial_mechanics_failure_is_a_numerical_failure():
    class Never(ToyMechanics):
        def solve(self, mu, T, u0, looseness=1.0):
            return Equilibrium(u=u0, converged=False, iterations=1, message="no initial state")

    drv = OperatorSplit(Never(3), GEL, J0, solvent=ToySolvent(3))
    with pytest.raises(NumericalFailure, match="no initial state"):
        drv.initial_state(np.full(3, J0), np.full(3, MU_INIT), np.full(3, T_COLD))


# --- (6) non-finite and dry fields are rejected -----------------------------------------

class PoisonedMechanics(ToyMechanics):
    """Returns a bad field in one cell for the first ``bad_calls`` solves after the initial one."""

    def __init__(self, n, bad_calls, value, cell=2):
        super().__init__(n)
        self.bad_calls, self.value, self.cell, self.seen = bad_calls, value, cell, -1

    def solve(self, mu, T, u0, looseness=1.0):
        self.seen += 1
        res = super().solve(mu, T, u0)
        if 0 < self.seen <= self.bad_calls:
            res.u = res.u.copy()
            res.u[self.cell] = self.value
        return res


@pytest.mark.parametrize("value,quantity", [(np.nan, "non-finite"), (np.inf, "non-finite"),
                                            (1.0, "J <= 1"), (0.5, "J <= 1")])
def test_bad_fields_are_retried_then_reported(value, quantity):
    n = 5
    # transient: two bad solves, then the step is retried at dt/4 and goes through
    ctl = _control(t_end=0.5, dt0=0.1, dt_max=0.1, iterations=50, tol=1e-12)
    drv, st0 = cooled_gel(n, ctl, mech=PoisonedMechanics(n, bad_calls=2, value=value))
    states = [s for _, s in drv.run(st0)]
    final = states[-1]
    assert final.t == pytest.approx(0.5)
    assert final.totals["cutbacks"] == 2
    assert states[1].stats.dt == pytest.approx(0.025)
    assert np.all(np.isfinite(final.fields["J"])) and np.all(final.fields["J"] > 1)
    # permanent: a NumericalFailure naming the cell and the quantity
    ctl = _control(t_end=0.5, dt0=0.1, dt_min=1e-3)
    drv, st0 = cooled_gel(n, ctl, mech=PoisonedMechanics(n, bad_calls=10**6, value=value))
    with pytest.raises(NumericalFailure) as exc:
        last(drv.run(st0))
    assert quantity in str(exc.value)
    assert exc.value.where["cell"] == 2
    assert "cell=2" in str(exc.value)


def test_non_finite_mu_from_the_solvent_is_rejected():
    class NanSolvent(ToySolvent):
        def solve(self, *args):
            mu, info = super().solve(*args)
            mu = mu.copy()
            mu[4] = np.nan
            return mu, info

    n = 6
    drv, st0 = cooled_gel(n, _control(t_end=1.0, dt0=0.1, dt_min=1e-2), solvent=NanSolvent(n))
    with pytest.raises(NumericalFailure) as exc:
        last(drv.run(st0))
    assert "non-finite mu" in str(exc.value) and exc.value.where["cell"] == 4


# --- (7) heat only, frozen mechanics -----------------------------------------------------

def test_heat_only_with_frozen_mechanics_reaches_the_bath():
    n, alpha, stop = 20, 1.0, 1e-3
    heat = ToyHeat(n, T_bath=T_COLD, alpha=alpha)
    mech = FrozenMechanics(n, 1, J0, 3.0)
    ctl = _control(t_end=100.0, dt0=1e-4, dt_max=0.01, growth=1.5, stop_tol=stop)
    drv = OperatorSplit(mech, GEL, J0, heat=heat, control=ctl, mu_bath=0.0, T_bath=T_COLD,
                        mu_init=0.0, T_init=T_HOT)
    st0 = drv.initial_state(np.zeros(1), np.zeros(n), np.full(n, T_HOT))
    states = [s for _, s in drv.run(st0)]
    final = states[-1]
    dev = np.max(np.abs(final.T - T_COLD))
    assert dev < stop * (T_HOT - T_COLD) <= np.max(np.abs(states[-2].T - T_COLD))
    assert heat.calls == final.step                                # one heat solve per step
    assert np.all(final.fields["J"] == J0) and final.content == 0.0
    # replay: the same implicit-Euler steps, done here, give the same temperatures
    T = np.full(n, T_HOT)
    for s in states[1:]:
        T = implicit_heat_step(s.stats.dt, T, np.full(n, alpha), 1.0 / n, T_COLD)
    assert np.max(np.abs(T - final.T)) < 1e-9
    # and the heat equation's slowest mode, exp(-(pi/2)^2 alpha t), sets the stopping time
    rate = (math.pi / 2) ** 2 * alpha
    t_analytic = math.log(4 / math.pi / stop) / rate
    assert final.t == pytest.approx(t_analytic, rel=0.03)


def test_heat_driven_mechanics_follows_local_temperature():
    """Method 2 (mu = 0) with the toy mechanics: J follows T cell by cell, to the bath's J."""
    n = 10
    heat = ToyHeat(n, T_bath=T_COLD, alpha=1.0, J_power=-0.5)   # coefficients depend on J
    ctl = _control(t_end=100.0, dt0=1e-4, dt_max=0.02, iterations=50, tol=1e-11, stop_tol=1e-5)
    drv = OperatorSplit(ToyMechanics(n), GEL, J0, heat=heat, control=ctl, mu_bath=0.0, T_bath=T_COLD,
                        mu_init=0.0, T_init=T_HOT)
    st0 = drv.initial_state(np.full(n, J0), np.zeros(n), np.full(n, T_HOT))
    assert np.allclose(st0.fields["J"], J0, rtol=1e-6)
    st_prev = st0
    for _t, st in drv.run(st0):
        # the mechanics stands at the step's own temperature, and is Eq. 54 at mu = 0
        assert np.allclose(free_mu(st.fields["J"], st.T), 0.0, atol=1e-10)
        if st.step:
            # the heat solve with the final J reproduces the accepted T (heat-mechanics iteration)
            T_check = implicit_heat_step(st.stats.dt, st_prev.T, (st.fields["J"] / J0) ** -0.5,
                                         1.0 / n, T_COLD)
            assert np.max(np.abs(T_check - st.T)) < 1e-8
        st_prev = st
    assert np.allclose(st.fields["J"] ** (1 / 3), STRETCH_283, atol=1e-5)


# --- both at once (docs/model.md 7b) ----------------------------------------------------------

def both_at_once(n, ctl, T_start, T_end, mech=None):
    """The gel in equilibrium at T_start (mu = 0); bath at T_end, mu = 0."""
    Jstart = free_J(np.zeros(1), T_start, 10.0)[0][0]
    mech = mech or ToyMechanics(n, J0=Jstart)
    solvent = ToySolvent(n, mu_bath=0.0, J0=Jstart)
    heat = ToyHeat(n, T_bath=T_end, alpha=30.0, J_ref=Jstart)
    drv = OperatorSplit(mech, GEL, Jstart, solvent=solvent, heat=heat, control=ctl, mu_bath=0.0,
                        T_bath=T_end, mu_init=0.0, T_init=T_start)
    st0 = drv.initial_state(np.full(n, Jstart), np.zeros(n), np.full(n, T_start))
    return drv, st0, Jstart


def test_heat_and_solvent_together_reach_the_bath_and_conserve_solvent():
    n = 6
    ctl = _control(t_end=3000.0, dt0=1e-4, dt_max=50.0, iterations=100, tol=1e-12)
    drv, st0, Jstart = both_at_once(n, ctl, T_HOT, T_COLD)
    assert Jstart ** (1 / 3) == pytest.approx(STRETCH_303, abs=1e-6)
    states = [s for _, s in drv.run(st0)]
    final = states[-1]
    assert final.t == pytest.approx(3000.0)
    # the heat is fast (alpha = 30): the cooled gel first sucks solvent in at mu < 0 ...
    early = next(s for s in states if s.t > 0.5)
    assert np.max(np.abs(early.T - T_COLD)) < 1e-3 and np.min(early.mu) < -0.01
    # ... and ends in the free-swelling state of the bath
    assert np.max(np.abs(final.T - T_COLD)) < 1e-9
    assert np.max(np.abs(final.mu)) < 1e-6
    assert np.allclose(final.fields["J"] ** (1 / 3), STRETCH_283, atol=1e-5)
    assert final.content - st0.content == pytest.approx((STRETCH_283 / STRETCH_303) ** 3 - 1, rel=1e-3)
    # the ledger: absolute along the way (early changes are ~1e-7 of a content ~1, so a
    # relative error there is round-off), relative at the end
    assert max(abs(s.content - s.content0 - s.inflow_integral) for s in states) < 1e-11
    assert final.mass_error < 1e-9


def test_stop_tol_works_when_only_the_bath_temperature_jumps():
    n = 6
    ctl = _control(t_end=1e5, dt0=1e-4, dt_max=50.0, iterations=100, tol=1e-12, stop_tol=1e-4)
    drv, st0, _ = both_at_once(n, ctl, T_HOT, T_COLD)
    final = last(drv.run(st0))[1]
    assert final.t < ctl.t_end


def test_mass_ledger_without_solver_inflow():
    """A solver that reports no inflow has it computed from its last solution and coefficients:
    the plain loop (Anderson depth 0) accepts the state that solve started from, so that is
    the balance's own boundary term (this was a strict xfail while the plain loop booked the
    inflow of the next iterate's fields: 1.5e-8 off at tol 1e-12)."""
    n, dt = 8, 1e-4
    ctl = _control(t_end=dt, dt0=dt, dt_max=dt, iterations=100, tol=1e-12, fs_anderson=0)
    drv, st0 = cooled_gel(n, ctl, solvent=ToySolvent(n, report_inflow=False))
    new = last(drv.run(st0))[1]
    assert new.mass_error < 1e-9


def test_mass_ledger_without_solver_inflow_anderson():
    """The Anderson loop accepts the state the last transport solve started from, so the
    fallback inflow (of that state's fields) is the solve's own boundary term."""
    n, dt = 8, 1e-4
    ctl = _control(t_end=dt, dt0=dt, dt_max=dt, iterations=100, tol=1e-12, fs_anderson=3)
    drv, st0 = cooled_gel(n, ctl, solvent=ToySolvent(n, report_inflow=False))
    new = last(drv.run(st0))[1]
    assert new.mass_error < 1e-9


def _one_heating_step_residual(dt):
    """One-pass step with heat and solvent while the gel is heated 290 K -> 295 K."""
    n = 4
    ctl = _control(t_end=dt, dt0=dt, dt_max=dt, iterations=1)
    drv, st0, Jstart = both_at_once(n, ctl, 290.0, 295.0)
    new = last(drv.run(st0))[1]
    f0, f1 = st0.fields, new.fields
    dJdT = law.dJ_dT(f0["J"], f0["Ibar"], st0.T, GEL)
    extra_dt = dJdT * (new.T - st0.T) / Jstart
    cap = law.capacity(f0["J"], f0["Ibar"], new.T, GEL)
    # the coupled mass residual of iteration 0, from its definition (driver docstring / MODEL 7b)
    true = np.max(np.abs(f1["Jp"] - f0["Jp"] - cap / Jstart * (new.mu - st0.mu) - extra_dt))
    return new.stats.mass_residual, true, float(np.max(np.abs(extra_dt)))


def test_mass_residual_with_heat_is_the_signed_residual():
    reported, true, extra = _one_heating_step_residual(0.01)
    assert extra > 1e-4                           # the thermal term is not negligible
    assert reported == pytest.approx(true, rel=1e-6, abs=1e-12)


class ReversedThermalMechanics(ToyMechanics):
    """Sees the temperature change mirrored (2 T_ref - T): J moves against law.dJ_dT.

    Not physical, but a mechanics is free to do anything; the coupled mass residual must
    still say whether the step's mass balance holds."""

    def __init__(self, n, J0, T_ref):
        super().__init__(n, J0=J0)
        self.T_ref = T_ref

    def solve(self, mu, T, u0, looseness=1.0):
        return super().solve(mu, 2 * self.T_ref - np.asarray(T), u0)

    def cell_fields(self, u, mu, T):
        return super().cell_fields(u, mu, T)


def test_false_convergence_with_heat_loses_solvent():
    n = 4
    dt = 1e-3
    ctl = _control(t_end=dt, dt0=dt, dt_max=dt, iterations=100, tol=1e-9)
    mech = ReversedThermalMechanics(n, J0=free_J(np.zeros(1), 290.0, 10.0)[0][0], T_ref=290.0)
    drv, st0, _ = both_at_once(n, ctl, 290.0, 290.0 - 1e-4, mech=mech)
    new = last(drv.run(st0))[1]
    # independent: the true coupled residual of the accepted state is 2 |extra dt| ~ 1e-6 >> tol,
    # so a correct driver iterates, and then the ledger closes to ~tol (absolute: the change
    # itself is only ~1e-10, so the relative mass_error says little here)
    assert new.stats.fs_iterations > 1
    assert abs(new.content - st0.content - new.inflow_integral) < 1e-8


@pytest.mark.parametrize("fs_iterations,expected", [(3, 1.5), (20, 1.1)])
def test_a_struggling_coupling_grows_the_step_slowly_not_never(fs_iterations, expected):
    """More than half of time.iterations used: growth capped at 1.1 (it used to be 1.0, which
    froze the 80 x 32 dry disk at one step size for good); an easy step grows by time.growth."""
    drv, st0 = cooled_gel(6, _control(iterations=30, growth=1.5, max_change=1e9))
    new = replace(st0, t=st0.t + 1e-3)  # mu unchanged: no max_change limit
    dt = drv._next_dt(st0, new, StepStats(fs_iterations=fs_iterations), 1e-3, None, 1)
    assert dt == pytest.approx(expected * 1e-3, rel=1e-12)
