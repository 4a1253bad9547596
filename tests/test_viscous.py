"""``time.viscosity``: the mechanics' dashpot (eta / dt) d (u - u_n) in parallel with the gel.

Checked against independent things:
- its weights ``d`` against the closed-form diagonal of the Laplacian of one element;
- its residual, tangent and energy against each other by central differences, and the
  residual's extra term against its formula;
- a transient's lag behind the quasi-static run: first order in eta, about eta times the rate;
- the solvent ledger, and a resume from a checkpoint repeating the run bit for bit.
"""

from pathlib import Path

import numpy as np
import pytest

import splitgel
from splitgel.cli import main
from splitgel.material.params import Gel
from splitgel.mechanics import GelMechanics
from splitgel.mesh import box
from splitgel.run.transient import TransientRun

M1 = str(Path(__file__).resolve().parents[1] / "studies" / "cube_method1.toml")
GEL = Gel(Nv=0.01)
SMALL = {"mesh.cells": [2, 2, 2], "mesh.order": 2, "mesh.grading": [1.0], "time.stop_tol": 0.0,
         "output.xdmf": False, "output.figures": False}


@pytest.mark.parametrize("kind,dim,laplacian", [("3d", 3, 1.0 / 3.0), ("plane_strain", 2, 2.0 / 3.0)])
def test_weights_are_the_network_laplacians_diagonal(kind, dim, laplacian):
    # one unit Q1 element: int |grad phi_a|^2 = 1/3 (hex) or 2/3 (quad) at every vertex; with an
    # isotropic F0 = f the F0 legs give f^2 / J0 = 1 / f
    f = 2.2
    mech = GelMechanics(box([1.0] * dim, 1), GEL, F0=f, kind=kind, order=1, bcs={})
    d = mech.viscous_weights()
    np.testing.assert_allclose(d, GEL.Nv * laplacian / f, rtol=1e-12)
    held = GelMechanics(box([1.0] * dim, 1), GEL, F0=f, kind=kind, order=1, bcs={"xmin": "fixed"})
    d = held.viscous_weights()
    assert np.all(d[~held.free] == 0.0) and np.all(d[held.free] > 0.0)


@pytest.mark.parametrize("kind,dim", [("3d", 3), ("plane_strain", 2)])
def test_residual_tangent_and_energy_agree_with_the_dashpot(kind, dim):
    rng = np.random.default_rng(3)
    mesh = box([1.0] * dim, 2)
    mech = GelMechanics(mesh, GEL, F0=2.2, kind=kind, order=2, bcs={"xmin": "fixed"}, T_ref=290.0)
    mu = rng.uniform(-0.01, 0.0, mesh.t.shape[1])
    u_ref = mech.initial_guess(0.01 * rng.standard_normal(mech.ndofs))
    u = mech.initial_guess(u_ref + 0.01 * rng.standard_normal(mech.ndofs))
    plain, _ = mech.residual(u, mu, 290.0)
    rate = 7.0
    mech.viscous(u_ref, rate)
    r, _ = mech.residual(u, mu, 290.0)
    expected = rate * mech.viscous_weights() * (u - u_ref)
    np.testing.assert_allclose((r - plain)[mech.free], expected[mech.free], rtol=1e-10, atol=1e-14)
    K = mech.tangent(u, mu, 290.0)
    h = 1e-6
    for _ in range(2):
        v = rng.standard_normal(mech.ndofs)
        v[~mech.free] = 0.0
        dE = (mech.energy(u + h * v, mu, 290.0) - mech.energy(u - h * v, mu, 290.0)) / (2 * h)
        assert dE == pytest.approx(r @ v, rel=1e-6)
        dr = (mech.residual(u + h * v, mu, 290.0)[0] - mech.residual(u - h * v, mu, 290.0)[0]) / (2 * h)
        assert np.linalg.norm((dr - K @ v)[mech.free]) <= 1e-6 * np.linalg.norm((K @ v)[mech.free])
    mech.viscous(None)
    np.testing.assert_array_equal(mech.residual(u, mu, 290.0)[0], plain)


def _volumes(eta, end=0.3):
    tr = TransientRun(splitgel.load_scene(M1, {**SMALL, "time.end": end, "time.viscosity": eta}))
    ts, vs = [], []
    for t, s in tr.split.run(tr.initial_state()):
        ts.append(t)
        vs.append(tr.mech.volume_ratio(s.u))
        # the stability monitor and the output between steps see the quasi-static mechanics
        assert tr.mech._viscous is None
    return np.array(ts), np.array(vs), s


def test_the_dashpot_lags_the_quasi_static_run_by_about_eta():
    t0, v0, s0 = _volumes(0.0)
    lags = {}
    for eta in (1e-3, 3e-3):
        t, v, s = _volumes(eta)
        assert s.mass_error <= 1e-8
        lags[eta] = v0[-1] - v[-1]
    rate = (v0[-1] - np.interp(0.2, t0, v0)) / (t0[-1] - 0.2)
    # the gel lags: first order in eta (3x eta: 3x the lag, up to the time steps' own error) and
    # below eta times the rate of the volume
    assert 0 < lags[1e-3] < 1e-3 * rate
    assert lags[3e-3] / lags[1e-3] == pytest.approx(3.0, rel=0.15)


def test_a_run_with_the_dashpot_resumes_bit_for_bit(tmp_path):
    over = {**SMALL, "time.viscosity": 1e-3, "time.end": 0.05, "output.checkpoint_every": 5}
    ref = splitgel.run(M1, out=tmp_path / "ref", overrides=over)
    out = tmp_path / "cut"
    for _t, s in splitgel.simulate(M1, out=out, overrides=over):
        if s.step == 10:  # a checkpoint step: what follows depends on the checkpoint alone
            break
    assert main(["run", "--out", str(out), "--resume", "--quiet"]) == 0
    cut = splitgel.Run(out)
    assert len(cut.history) == len(ref.history) > 12
    np.testing.assert_array_equal(cut.history.to_numpy(), ref.history.to_numpy())
