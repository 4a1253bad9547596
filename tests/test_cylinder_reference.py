"""The long cylinder from the dry state (axisymmetric transient, issue 11 item 2).

The 1-D radial reference (validation/cylinder_reference.py) is checked on its own first:
its end state against the held-stretch equilibrium of :mod:`splitgel.equilibrium` (computed
by other code), its nonlocal mechanics against the nominal-stress balance
``d(X s_RR)/dX = s_tt`` by finite differences on a profile it did not build, and its
solvent uptake against its content.  Then a coarse splitgel r-z run of the same cylinder
must reproduce its t50 and t90 within 1 %.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

VALIDATION = Path(__file__).resolve().parents[1] / "validation"
sys.path.insert(0, str(VALIDATION))

import cylinder_reference as C  # noqa: E402
import cylinder_vs_reference as V  # noqa: E402
from splitgel.equilibrium import uniaxial  # noqa: E402
from splitgel.material import Gel  # noqa: E402


@pytest.mark.parametrize("gel", ["B07", "B03"])
def test_reference_end_state_is_the_held_stretch_equilibrium(gel):
    (state,) = [s for s in uniaxial(Gel(Nv=C.GELS[gel]), lam0=C.L0).states_at(297.0) if s.stable]
    assert C.held_equilibrium_J(C.GELS[gel]) == pytest.approx(state.J, rel=1e-12)
    h = C.swell(gel, cells=25, t_end=1e4, rtol=1e-7, samples=60)
    # the whole profile, not only the volume, ends at the homogeneous state
    assert np.max(np.abs(h.J_profile_end / state.J - 1.0)) < 2e-7
    assert h.volume_ratio[-1] == pytest.approx(state.J / C.L0**3, rel=2e-7)
    # uptake through the outer face integrated beside the contents: solvent conserved
    assert h.mass_error < 1e-10
    # it starts dry and swells monotonically (to the integrator's noise at the end, rtol 1e-7)
    assert h.volume_ratio[0] == 1.0 and np.all(np.diff(h.volume_ratio) > -1e-7 * h.volume_ratio[1:])


def test_reference_mechanics_satisfy_the_nominal_balance():
    """sigma_rr by quadrature from the free face: check d(X s_RR)/dX = s_tt and s_RR(1) = 0."""
    n = 2000
    sys_ = C.RadialCylinder(C.GELS["B07"], n)
    X = sys_.Xc
    Jp = 1.0 + 20.0 / (1.0 + np.exp(-(X - 0.7) / 0.05))  # a swollen skin on a dry core
    J, lr, lt, mu, _ = sys_.state(Jp)
    m = C.m1(J, C.T_BATH)
    s_rr = (C.GELS["B07"] / J * (lr**2 - 1.0) + m - mu) * lt * C.L0  # nominal: sigma J / l_r
    s_tt = (C.GELS["B07"] / J * (lt**2 - 1.0) + m - mu) * lr * C.L0
    lhs = np.gradient(X * s_rr, X)
    scale = np.max(np.abs(s_tt))
    assert scale > 1e-3  # the profile does load the network
    assert np.max(np.abs(lhs - s_tt)[5:-5]) < 1e-3 * scale
    assert abs(s_rr[-1]) < 1e-2 * scale  # half a cell in from the free face
    # and a wrong sign of the hoop term would be seen: the residual is not small without it
    assert np.max(np.abs(lhs + s_tt)[5:-5]) > 0.1 * scale


def test_reference_grid_convergence():
    t = [C.swell("B03", cells=n, t_end=1e3, rtol=1e-8, samples=300) for n in (20, 40, 80)]
    for f in (0.5, 0.9):
        a, b, c = (h.fraction_time(f) for h in t)
        order = np.log2(abs(a - b) / abs(b - c))
        assert 1.6 < order < 3.0, (f, a, b, c)


def test_rz_cylinder_matches_the_radial_reference(tmp_path):
    """Coarse (10 x 1 Q1) r-z run of the B07 cylinder: t50 and t90 within 1 % of the reference."""
    # to tbar 2000 (t90 = 666): the fractions are of the change to the analytic end state
    row = V.run_case("B07", 10, workdir=tmp_path, ref_cells=100, extra=("time.end=2000",))
    assert row["status"] == "ok"
    assert abs(row["err_t50"]) < 0.01 and abs(row["err_t90"]) < 0.01, row
    assert -0.02 < row["err_final"] < 1e-6  # at tbar 2000 still swelling: 0.7 % short, from below
    assert abs(row["mass_error"]) < 1e-8
