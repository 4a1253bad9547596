"""Homogeneous equilibria against docs/model.md's checked values (section 5) and the material law.

The engine works with the explicit curve T(J) = (mu - a(J))/b(J); every check here
goes back to ``splitgel.material.law`` (stresses of F = diag(...), m1, m2) or to
numbers computed outside splitgel, never to the engine's own a(J), b(J).
"""

import math
import time

import numpy as np
import pytest

from splitgel.equilibrium import free_swelling, layer, uniaxial
from splitgel.errors import InputError
from splitgel.material import Gel, law

GEL = Gel(Nv=0.01)
FREE = free_swelling(GEL)


def F_of(state, case, lam0=None):
    """The diagonal deformation gradient of a state, rebuilt from its public fields."""
    if case == "free":
        d = [state.stretch] * 3
    elif case == "uniaxial":
        d = [state.extra["lateral_stretch"]] * 2 + [lam0]
    else:
        d = [lam0, lam0, state.extra["thickness_stretch"]]
    return np.diag(d).reshape(3, 3, 1)


# --- checked values (docs/model.md section 5) -------------------------------------------

@pytest.mark.parametrize("T,stretch", [(303.0, 2.200703), (283.0, 3.067311)])
def test_free_swelling_stretch(T, stretch):
    (s,) = FREE.states_at(T)
    assert s.stretch == pytest.approx(stretch, abs=1e-6)
    assert s.stable


def test_mu_jump_of_the_303K_state_at_283K():
    (s,) = FREE.states_at(303.0)
    # Eq. 54 with the law's m1, at the new temperature and the old J.
    mu = GEL.Nv / s.J * (s.J ** (2 / 3) - 1) + law.m1(s.J, 283.0, GEL)
    assert mu == pytest.approx(-0.0160537, abs=1e-7)
    assert FREE.mu_at(s.J, 283.0) == pytest.approx(mu, abs=1e-15)


def test_free_turning_points():
    tps = [tp for tp in FREE.turning_points() if 273.15 < tp.T < 373.15]
    assert [(round(tp.J, 6), round(tp.T, 4)) for tp in tps] == [(1.758277, 304.7377), (4.055781, 305.8051)]


@pytest.mark.parametrize("lam0,T,lateral,s33", [(1.0, 283.0, 3.972486, -0.009366),
                                                 (2.0, 310.0, 0.817915, 0.024896)])
def test_uniaxial_checked_values(lam0, T, lateral, s33):
    (s,) = uniaxial(GEL, lam0).states_at(T)
    assert s.extra["lateral_stretch"] == pytest.approx(lateral, abs=1e-6)
    assert s.extra["s33"] == pytest.approx(s33, abs=1e-6)
    # Eq. 60 is the law's Cauchy stress along the held axis.
    sig = law.cauchy_stress(F_of(s, "uniaxial", lam0), 0.0, T, GEL)
    assert sig[2, 2, 0] == pytest.approx(s.extra["s33"], abs=1e-13)


# --- every state is an equilibrium of the law ---------------------------------------

CASES = [("free", None, 0.0), ("free", None, -0.01), ("uniaxial", 1.0, 0.0), ("uniaxial", 2.0, 0.0),
         ("uniaxial", 0.7, -0.005), ("layer", 1.5, 0.0), ("layer", 3.0, -0.01)]


def make(case, lam0, mu):
    if case == "free":
        return free_swelling(GEL, mu)
    return (uniaxial if case == "uniaxial" else layer)(GEL, lam0, mu)


@pytest.mark.parametrize("case,lam0,mu", CASES)
def test_states_balance_the_law(case, lam0, mu):
    eq = make(case, lam0, mu)
    free_dirs = {"free": [0, 1, 2], "uniaxial": [0, 1], "layer": [2]}[case]
    n = 0
    for T in np.linspace(280.0, 315.0, 36):
        for s in eq.states_at(T):
            F = F_of(s, case, lam0)
            assert law.det(F)[0] == pytest.approx(s.J, rel=1e-14)
            S = law.nominal_stress(F, mu, T, GEL)
            # Scale: the size of the individual terms that cancel in S.
            c0, c1 = GEL.chi0(T), GEL.chi1(T)
            scale = s.J * (abs(math.log1p(-1 / s.J)) + 1 / s.J + abs(c0 - c1) / s.J**2
                           + 2 * abs(c1) / s.J**3 + abs(mu)) + GEL.Nv * s.J
            for i in free_dirs:
                assert abs(S[i, i, 0]) < 1e-13 * scale, (case, T, s)
            # Stability is the sign of dmu/dJ along the path, from the law's m2.
            if case == "free":
                de = GEL.Nv * (s.J**-2 - s.J ** (-4 / 3) / 3)
            elif case == "uniaxial":
                de = GEL.Nv / s.J**2
            else:
                de = GEL.Nv * (lam0**-4 + s.J**-2)
            assert s.stable == (law.m2(s.J, T, GEL) + de > 0)
            n += 1
    assert n >= 36


def test_layer_lateral_stress_is_the_laws():
    eq = layer(GEL, 2.0)
    for T in (283.0, 300.0, 310.0):
        (s,) = eq.states_at(T)
        sig = law.cauchy_stress(F_of(s, "layer", 2.0), 0.0, T, GEL)
        assert sig[0, 0, 0] == pytest.approx(s.extra["s11"], abs=1e-13)
        assert abs(sig[2, 2, 0]) < 1e-13
        assert s.stretch == pytest.approx(s.J ** (1 / 3), rel=1e-15)


# --- turning points ------------------------------------------------------------------

@pytest.mark.parametrize("case,lam0", [("free", None), ("uniaxial", 1.0), ("uniaxial", 2.0), ("layer", 2.0)])
def test_branch_count_changes_at_turning_points(case, lam0):
    eq = make(case, lam0, 0.0)
    lo, hi = [tp for tp in eq.turning_points() if tp.T > 273.15]
    assert lo.J < hi.J and lo.T < hi.T
    for d in (1e-3, 1e-6):
        assert len(eq.states_at(lo.T - d)) == 1
        assert len(eq.states_at(hi.T + d)) == 1
        inside = eq.states_at(lo.T + d)
        assert len(inside) == 3 and len(eq.states_at(hi.T - d)) == 3
        assert [s.stable for s in inside] == [True, False, True]
        assert len({s.branch for s in inside}) == 3
    # Two of the three states close in on the fold J as T approaches it.
    near = eq.states_at(lo.T + 1e-8)
    assert near[0].J == pytest.approx(lo.J, rel=1e-3) and near[1].J == pytest.approx(lo.J, rel=1e-3)


def test_turning_points_to_high_precision():
    """Solve mu = 0, dmu/dJ = 0 for (J, T) in 30-digit arithmetic from the docs/model.md formulas."""
    mp = pytest.importorskip("mpmath")
    mp.mp.dps = 30
    g = GEL

    def eqs(J, T):
        c0, c1 = g.A0 + g.B0 * T, g.A1 + g.B1 * T
        mu = g.Nv / J * (J ** (mp.mpf(2) / 3) - 1) + mp.log(1 - 1 / J) + 1 / J + (c0 - c1) / J**2 + 2 * c1 / J**3
        dmu = (g.Nv * (J**-2 - J ** (-mp.mpf(4) / 3) / 3) + 1 / (J**2 * (J - 1))
               - 2 * (c0 - c1) / J**3 - 6 * c1 / J**4)
        return mu, dmu

    tps = [tp for tp in FREE.turning_points() if tp.T > 273.15]
    for tp in tps:
        J, T = mp.findroot(eqs, (mp.mpf(tp.J), mp.mpf(tp.T)))
        assert abs(tp.J / float(J) - 1) < 1e-10
        assert abs(tp.T / float(T) - 1) < 1e-10


def test_folds_in_the_extrapolated_chi_region_are_reported_too():
    # Below the chi fit range the formula has a third fold near J = 1.05, T = 148 K.
    low = [tp for tp in FREE.turning_points() if tp.T < 273.15]
    assert len(low) == 1 and 1.0 < low[0].J < 1.1 and 100 < low[0].T < 200


# --- curves ------------------------------------------------------------------------

def test_curve_matches_states_and_is_fast():
    t0 = time.perf_counter()
    c = FREE.curve(280.0, 312.0, 1000)
    elapsed = time.perf_counter() - t0
    assert elapsed < 1.0
    Ts = np.unique(c.T)
    assert Ts.size == 1000
    for T in Ts[::97]:
        ref = FREE.states_at(T)
        assert np.allclose(c.J[c.T == T], [s.J for s in ref], rtol=1e-14)
    assert len(c.turning_points) == 2
    # three states exactly where T lies between the folds
    counts = np.array([np.sum(c.T == T) for T in Ts])
    lo, hi = (tp.T for tp in c.turning_points)
    assert np.all((counts == 3) == ((Ts > lo) & (Ts < hi)))
    assert len(c.states) == len(c)


def test_branches_trace_the_curve():
    brs = FREE.branches(280.0, 312.0, 200)
    assert [b.stable for b in brs] == [True, False, True]
    for b in brs:
        assert np.all((b.T >= 280.0 - 1e-9) & (b.T <= 312.0 + 1e-9))
        mu = GEL.Nv / b.J * (b.J ** (2 / 3) - 1) + law.m1(b.J, b.T, GEL)
        assert np.max(np.abs(mu)) < 1e-12
    # The unstable branch runs fold to fold.
    tps = [tp for tp in FREE.turning_points() if tp.T > 273.15]
    assert brs[1].J[0] == pytest.approx(tps[0].J, rel=1e-12)
    assert brs[1].J[-1] == pytest.approx(tps[1].J, rel=1e-12)


def test_uniaxial_lam0_below_one_and_mu():
    eq = uniaxial(GEL, 0.5, mu=-0.002)
    for s in eq.states_at(295.0):
        J = s.J
        l2 = s.extra["lateral_stretch"] ** 2
        assert J == pytest.approx(l2 * 0.5, rel=1e-14)
        assert GEL.Nv / J * (l2 - 1) + law.m1(J, 295.0, GEL) == pytest.approx(-0.002, abs=1e-14)


# --- input validation --------------------------------------------------------------

@pytest.mark.parametrize("T", [0.0, -1.0, math.nan, math.inf, "warm", None])
def test_bad_temperature(T):
    with pytest.raises(InputError, match="positive finite"):
        FREE.states_at(T)


@pytest.mark.parametrize("lam0", [0.0, -2.0, math.nan, math.inf])
def test_bad_lam0(lam0):
    for f in (uniaxial, layer):
        with pytest.raises(ValueError, match="lam0"):
            f(GEL, lam0)


def test_bad_Nv_and_mu_and_range():
    with pytest.raises(ValueError, match="Nv"):
        free_swelling(Gel(Nv=0.0))
    with pytest.raises(InputError, match="mu"):
        free_swelling(GEL, mu=math.nan)
    with pytest.raises(InputError, match="T_lo < T_hi"):
        FREE.curve(300.0, 290.0, 10)
    with pytest.raises(InputError, match="points"):
        FREE.curve(290.0, 300.0, 1)
    assert issubclass(InputError, ValueError)
