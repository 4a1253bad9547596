"""Second-order, error-controlled time stepping (issue 9) on the driver's toy ports.

Independent references: the matrix exponential of the toy heat equation (exact in time
for the semi-discrete system), the driver's own run at a 16x finer fixed step for the
nonlinear solvent problem, the solvent ledger, and a replay of the checkpointed state.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from splitgel.coupling.driver import CoupledState, OperatorSplit, StepControl
from splitgel.coupling.ports import FrozenMechanics
from splitgel.coupling.timestep import Controller, coefficients, error_norm, lte_factor, predict
from test_coupling_driver import GEL, J0, T_COLD, T_HOT, ToyHeat, cooled_gel


def _control(**kw):
    """StepControl with the settings these tests were written for: fixed steps of implicit Euler
    and the fixed-stress split (the toy ports have no coupled solve) unless they ask otherwise
    (the library defaults are the scene defaults: BDF2 with error control, the coupled Newton)."""
    base = {"scheme": "euler", "rtol": 0.0, "max_change": 0.05, "stop_tol": 0.0, "max_steps": 0,
            "coupling": "fixed-stress"}
    return StepControl(**{**base, **kw})

# --- the formulas ------------------------------------------------------------------------

def test_bdf2_coefficients_and_error_constant_at_constant_steps():
    c = coefficients("bdf2", 0.1, 0.1)      # alpha0 = 3/2, alpha2 = 1/2
    assert c.dt_eff == pytest.approx(0.1 / 1.5) and c.beta == pytest.approx(1 / 3)
    assert coefficients("bdf2", 0.1, None).beta == 0.0 and coefficients("euler", 0.1, 0.05).beta == 0.0
    # Milne's constants with predictors of the scheme's order: BDF2 2/11, implicit Euler 1/3
    assert lte_factor("bdf2", [0.1, 0.1, 0.1], c.dt_eff) == pytest.approx(2 / 11)
    assert lte_factor("euler", [0.1, 0.1], 0.1) == pytest.approx(1 / 3)


def test_bdf2_is_exact_for_quadratics_and_its_error_estimate_matches_the_truth():
    # y' = 3 t^2 (y = t^3): BDF2's local error is +y''' h^2 (h + h1) / (6 alpha0)
    h2, h1, h = 0.1, 0.13, 0.2
    t = np.array([0.0, h2, h2 + h1, h2 + h1 + h])
    y = t ** 3
    c = coefficients("bdf2", h, h1)
    # one BDF2 step from the exact history, solved for y^{n+1}: (y - y^n)/dt_eff - beta (y^n - y^{n-1})/dt_eff = f
    y_new = y[2] + c.beta * (y[2] - y[1]) + c.dt_eff * 3 * t[3] ** 2
    lte_true = y_new - y[3]
    pred = predict(list(t[2::-1]), list(y[2::-1]), t[3])
    est = lte_factor("bdf2", [h, h1, h2], c.dt_eff) * (y_new - pred)
    assert est == pytest.approx(lte_true, rel=1e-10)   # y''' is constant: the estimate is exact
    # and a quadratic is integrated exactly
    yq = t ** 2
    y_q = yq[2] + c.beta * (yq[2] - yq[1]) + c.dt_eff * 2 * t[3]
    assert y_q == pytest.approx(yq[3], rel=1e-13)


def test_error_norm_is_relative_to_the_distance_from_the_bath():
    old, new = np.array([1.0, 0.1]), np.array([0.9, 0.09])
    scale = np.sqrt((1.0 + 0.01) / 2)                   # RMS distance of the step's start
    e = error_norm(np.full(2, 1e-3 * scale), old, new, 0.0, rtol=1e-3, atol=0.0)
    assert e == pytest.approx(1.0)
    assert error_norm(np.zeros(2), old, new, 0.0, 1e-3, 1e-9) == 0.0


def test_controller_limits():
    ctl = Controller(growth=2.0)
    assert ctl.factor(1e-12, None, 3, True) == 2.0                 # bounded growth
    assert ctl.factor(1e6, None, 3, False) == pytest.approx(0.2)   # bounded shrink on rejection
    assert ctl.factor(1.0, 1.0, 3, True) == pytest.approx(0.9)     # safety at err = 1


# --- order of the coupled integrator ---------------------------------------------------------

def _heat_run(scheme, dt, t_end, n=10):
    heat = ToyHeat(n, T_bath=T_COLD, alpha=1.0)
    mech = FrozenMechanics(n, 1, J0, 3.0)
    ctl = _control(t_end=t_end, dt0=dt, dt_max=dt, dt_min=1e-14, growth=1.0, scheme=scheme, max_change=1e9)
    drv = OperatorSplit(mech, GEL, J0, heat=heat, control=ctl, T_bath=T_COLD, T_init=T_HOT)
    st = drv.initial_state(np.zeros(1), np.zeros(n), np.full(n, T_HOT))
    for _, item in drv.run(st):
        st = item
    return st


def _heat_exact(t, n=10):
    """The toy heat equation's semi-discrete solution, exactly in time (matrix exponential)."""
    dx = 1.0 / n
    A = np.zeros((n, n))
    for i in range(n - 1):
        A[i, i] -= 1 / dx**2
        A[i + 1, i + 1] -= 1 / dx**2
        A[i, i + 1] += 1 / dx**2
        A[i + 1, i] += 1 / dx**2
    A[-1, -1] -= 2 / dx**2
    # theta = T - T_bath: theta' = A theta
    return T_COLD + expm(A * t) @ np.full(n, T_HOT - T_COLD)


@pytest.mark.parametrize("scheme, order", [("euler", 1.0), ("bdf2", 2.0)])
def test_observed_order_on_the_heat_equation(scheme, order):
    t_end = 0.1
    errs = [np.max(np.abs(_heat_run(scheme, t_end / m, t_end).T - _heat_exact(t_end))) for m in (20, 40, 80)]
    rates = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(np.abs(rates - order) < 0.15), (errs, rates)


def _solvent_run(scheme, dt, t_end, rtol=0.0, n=6):
    ctl = _control(t_end=t_end, dt0=dt, dt_max=dt if rtol == 0 else 1.0, growth=1.0 if rtol == 0 else 1.5,
                      iterations=100, tol=1e-12, scheme=scheme, rtol=rtol, max_change=1e9 if rtol == 0 else 0.25)
    drv, st = cooled_gel(n, ctl)
    states = [s for _, s in drv.run(st)]
    return states


def test_bdf2_is_second_order_on_the_coupled_solvent_problem_and_conserves():
    t_end = 0.2
    ref = _solvent_run("bdf2", t_end / 640, t_end)[-1]
    errs = []
    for m in (20, 40, 80):
        states = _solvent_run("bdf2", t_end / m, t_end)
        last = states[-1]
        errs.append(np.max(np.abs(last.u - ref.u)))
        change = last.content - last.content0
        # the ledger: content change = the scheme's quadrature of the inflow, to the last defect
        assert abs(change - last.inflow_integral) <= 1e-9 * abs(change)
    rates = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(rates > 1.8), (errs, rates)


def test_error_control_delivers_accuracy_in_proportion_to_rtol():
    t_end = 1.0
    ref = _solvent_run("bdf2", t_end / 2000, t_end)[-1]
    out = {}
    for rtol in (1e-3, 1e-5):
        states = _solvent_run("bdf2", 1e-6, t_end, rtol=rtol)
        out[rtol] = (np.max(np.abs(states[-1].u - ref.u)) / abs(ref.u - J0).max(), len(states) - 1)
    (e3, n3), (e5, n5) = out[1e-3], out[1e-5]
    assert e5 < e3 / 10 and n5 > n3, out                # tighter rtol: smaller error, more steps
    assert e3 < 1e-2, out


def test_bdf2_does_not_ring_where_euler_does_not():
    # mu increments per cell keep the sign pattern of the implicit-Euler run (no oscillation in time)
    def signs(scheme):
        states = _solvent_run(scheme, 1e-6, 2.0, rtol=1e-4)
        mu = np.array([s.mu for s in states])
        d = np.diff(mu, axis=0)
        return [int(np.sum(np.diff(np.sign(d[:, c][np.abs(d[:, c]) > 1e-14])) != 0)) for c in range(mu.shape[1])]
    assert signs("bdf2") == signs("euler")


def test_checkpointed_state_continues_bit_identically():
    ctl = _control(t_end=0.5, dt0=1e-4, dt_max=1.0, iterations=100, tol=1e-12, scheme="bdf2", rtol=1e-4)
    drv, st = cooled_gel(6, ctl)
    states = [s for _, s in drv.run(st)]
    k = len(states) // 2
    mid = states[k]
    back = CoupledState.restore({k2: np.array(v) for k2, v in mid.arrays().items()}, mid.scalars(),
                                drv.mech.cell_fields(mid.u, mid.mu, mid.T))
    again = [s for _, s in drv.run(back)]
    assert len(again) == len(states) - k
    for a, b in zip(again, states[k:]):
        assert a.t == b.t and np.array_equal(a.mu, b.mu) and a.inflow_integral == b.inflow_integral


def test_on_the_layer_bdf2_mu_increments_keep_the_sign_pattern_of_implicit_euler(tmp_path):
    # issue 9: the scheme must not ring in time; the layer scene, method 1, 8 Q2 cells
    from splitgel.run.transient import TransientRun
    from splitgel.scene import load_scene
    from test_run_transient import ROOT

    def sign_changes(scheme):
        scene = load_scene(ROOT / "studies" / "layer_method1.toml",
                           ["mesh.cells=[1, 8]", f'time.scheme="{scheme}"', "time.end=100.0"])
        tr = TransientRun(scene)
        mu = np.array([s.mu for _, s in tr.split.run(tr.initial_state())])
        d = np.diff(mu, axis=0)
        # increments below 1e-9 of the jump are solver noise, not a direction
        big = np.abs(d) > 1e-9 * 0.016
        return [int(np.sum(np.diff(np.sign(d[big[:, c], c])) != 0)) for c in range(mu.shape[1])]

    assert sign_changes("bdf2") == sign_changes("euler")


def test_a_step_whose_temperature_leaves_bath_and_initial_is_rejected():
    # BDF2 is not monotone; a step whose T leaves [bath, initial] beyond the tolerance is
    # rejected like one whose error is too large. Here the heat solve undershoots the
    # bath by 1 K in one cell on its second call: that step must be retried, and no state may undershoot.
    class Undershoot(ToyHeat):
        def solve(self, dt, T_old, J, Jp, Cinv_p):
            T, info = super().solve(dt, T_old, J, Jp, Cinv_p)
            if self.calls == 2:
                T = T.copy()
                T[-1] = T_COLD - 1.0  # the cell at the bath, 1 K below it
            return T, info

    n = 10
    heat = Undershoot(n, T_bath=T_COLD, alpha=1.0)
    mech = FrozenMechanics(n, 1, J0, 3.0)
    # no error control (rtol = 0): only the bounds test can catch the undershoot
    ctl = _control(t_end=0.01, dt0=1e-4, dt_max=1.0, scheme="bdf2", rtol=0.0, max_change=10.0)
    drv = OperatorSplit(mech, GEL, J0, heat=heat, control=ctl, T_bath=T_COLD, T_init=T_HOT, T_scale=T_HOT - T_COLD)
    states = [s for _, s in drv.run(drv.initial_state(np.zeros(1), np.zeros(n), np.full(n, T_HOT)))]
    assert states[-1].totals["rejected"] >= 1
    assert min(s.T.min() for s in states) >= T_COLD - 1e-6
    assert states[-1].t == pytest.approx(0.01)


def test_time_order_heat_rows_run_and_bdf2_beats_euler(tmp_path):
    """The work-precision case's heat-cube rows (validation/time_order.py), smallest size: they run
    (this case broke silently once, as nothing imported it), and at the same rtol BDF2's error
    against the series is no larger than Euler's while it takes fewer steps."""
    import time_order

    rows, _ = time_order._heat_rows(2, [1e-2, 1e-3], tmp_path)
    by = {(r["scheme"], r["rtol"]): r for r in rows}
    assert set(by) == {("euler", 1e-2), ("bdf2", 1e-2), ("bdf2", 1e-3)}
    assert by[("bdf2", 1e-2)]["steps"] < by[("euler", 1e-2)]["steps"]
    assert by[("bdf2", 1e-2)]["error"] <= by[("euler", 1e-2)]["error"] * 1.05
    assert all(np.isfinite(r["error"]) for r in rows)


def test_auto_atol_follows_the_stop_test():
    """The lowest error floor (below what the stop test ignores) is ``rtol x stop_tol x jump``,
    ``1e-6`` in place of ``stop_tol`` without a stop test, and a zero jump counts as 1."""
    from splitgel.coupling.timestep import AUTO_ATOL_NO_STOP, auto_atol

    assert auto_atol(3e-4, 8.0, 1e-9) == pytest.approx(3e-4 * 1e-9 * 8.0, rel=1e-15)
    assert auto_atol(3e-4, 8.0, 0.0) == pytest.approx(3e-4 * AUTO_ATOL_NO_STOP * 8.0, rel=1e-15)
    assert auto_atol(1e-3, 0.0, 1e-5) == pytest.approx(1e-8, rel=1e-15)
