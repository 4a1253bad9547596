"""Adaptive continuation: targets on the analytic curve, stops at the turning points."""

import numpy as np
import pytest
from scipy.optimize import brentq

from splitgel.material import law
from splitgel.material.params import Gel
from splitgel.mechanics import ContinuationStopped, GelMechanics, sweep
from splitgel.mesh import box

GEL = Gel(Nv=0.01)
SYM3 = {"xmin": "symmetry", "ymin": "symmetry", "zmin": "symmetry"}


def free_J(T, lo, hi, mu=0.0):
    """Free-swelling J on the branch bracketed by [lo, hi] (paper Eq. 54, docs/model.md section 5)."""
    def f(J):
        return GEL.Nv / J * (J ** (2 / 3) - 1) + law.m1(J, T, GEL) - mu
    return brentq(f, lo, hi, xtol=1e-14, rtol=1e-15)


def _mech(J0, T0):
    return GelMechanics(box([1, 1, 1], 2), GEL, F0=J0 ** (1 / 3), bcs=SYM3, T_ref=T0)


def test_heating_from_swollen_side_hits_targets_then_stops_at_turning_point():
    mech = _mech(free_J(283.0, 2.5, 100.0), 283.0)
    seen = []
    with pytest.raises(ContinuationStopped) as info:
        for T, res in sweep(mech, [290.0, 300.0, 310.0], dT0=0.5, dT_min=1e-3, dT_max=2.0):
            assert res.converged
            J = mech.cell_fields(res.u)["J"]
            assert np.allclose(J, free_J(T, 2.5, 100.0), rtol=1e-8)
            seen.append(T)
    assert seen == [290.0, 300.0]
    stop = info.value
    T_last, res = stop.last
    assert abs(T_last - 305.8051) < 0.05
    assert T_last < 305.8051  # a limit point: no solution on this branch beyond it
    J = mech.cell_fields(res.u)["J"].mean()
    assert J == pytest.approx(4.055781, rel=0.05)
    assert "T=305.8" in str(stop) and "limit point" in str(stop)
    assert stop.where["T"] == T_last


def test_cooling_from_collapsed_side_stops_at_turning_point():
    mech = _mech(free_J(310.0, 1.0 + 1e-9, 1.7), 310.0)
    with pytest.raises(ContinuationStopped) as info:
        for _ in sweep(mech, [283.0], dT0=0.5, dT_min=1e-3, dT_max=2.0):
            pass
    T_last, res = info.value.last
    assert abs(T_last - 304.7377) < 0.05 and T_last > 304.7377
    assert mech.cell_fields(res.u)["J"].mean() == pytest.approx(1.758277, rel=0.05)


def test_mu_path_and_step_growth():
    mech = _mech(free_J(300.0, 2.0, 100.0), 300.0)
    calls = []
    orig = mech.solve

    def counting_solve(*a, **k):
        calls.append(1)
        return orig(*a, **k)

    mech.solve = counting_solve
    out = list(sweep(mech, [-0.002, -0.01], param="mu", T=300.0, start=0.0, dT0=1e-4, dT_min=1e-7,
                     dT_max=5e-3))
    assert [v for v, _ in out] == [-0.002, -0.01]
    for v, res in out:
        assert np.allclose(mech.cell_fields(res.u, v, 300.0)["J"], free_J(300.0, 1.5, 100.0, mu=v), rtol=1e-8)
    # growing steps: far fewer solves than the 100 of a fixed first step
    assert len(calls) < 30


def test_the_last_try_before_a_path_stops_gives_the_snap_descent_its_long_budget():
    """Steps halve while Newton fails; only the try at the smallest step (the last before the
    path stops at a limit point) asks for LAST_RESORT_SOLVES descent solves, the others for
    the mechanics' own budget; a solve that then converges lets the path go on."""
    from splitgel.mechanics.continuation import LAST_RESORT_SOLVES

    mech = _mech(free_J(300.0, 2.0, 100.0), 300.0)
    orig = mech.solve
    asked = []

    def failing_until_last_try(*a, relax_solves=None, **k):
        res = orig(*a, **k)
        asked.append(relax_solves)
        if len(asked) > 1 and relax_solves is None:  # the start converges; every normal retry fails
            res.converged = False
            res.message = "made to fail"
        return res

    mech.solve = failing_until_last_try
    out = list(sweep(mech, [-0.002], param="mu", T=300.0, start=0.0, dT0=1e-3, dT_min=2e-4, predictor=False))
    assert [v for v, _ in out] == [-0.002]
    # 1e-3 and 5e-4 fail with the normal budget; at 2.5e-4 halving would go below dT_min: the long budget
    assert asked[:4] == [None, None, None, LAST_RESORT_SOLVES]
    assert all(a in (None, LAST_RESORT_SOLVES) for a in asked)
