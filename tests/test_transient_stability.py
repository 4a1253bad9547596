"""Stability monitoring in transient runs (issue 12, items 2 and 4).

Two independent references: the free-swelling relation mu(J) of docs/model.md (a
homogeneous state with dmu/dJ < 0 is inside the spinodal, so its drained tangent has a
negative eigenvalue), and a tangent shifted by a known multiple of the mass matrix, whose
lowest eigenvalue crosses zero exactly where the shift passes the unshifted lambda_min.
"""

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from splitgel.cli import main
from splitgel.material import Gel, law
from splitgel.mechanics.stability import lowest_eigenvalues, mass_matrix
from splitgel.run.setup import bath_jump_mu
from splitgel.run.static import build_static
from splitgel.run.transient import TransientStability
from splitgel.scene.loader import resolve

ROOT = Path(__file__).resolve().parents[1]
HEAT_ACROSS = ["mesh.cells=[2, 2, 2]", "mesh.order=1", "output.figures=false", "output.xdmf=false",
               "output.checkpoint_every=0", "initial.T=297.0", "bath.T=310.0", "time.end=100.0",
               "time.max_steps=40", "stability.monitor=true"]


def _run(tmp_path, *sets):
    args = ["run", str(ROOT / "studies" / "cube_method1.toml"), "--out", str(tmp_path), "--quiet"]
    for s in HEAT_ACROSS + list(sets):
        args += ["--set", s]
    code = main(args)
    return code, json.loads((tmp_path / "summary.json").read_text())


def _spinodal_at_start():
    """dmu/dJ of free swelling at the cube's t = 0 state of method 1 heated 297 -> 310 K (negative)."""
    from splitgel.equilibrium import free_swelling

    gel = Gel(Nv=0.01)
    (st,) = [s for s in free_swelling(gel, 0.0).states_at(297.0) if s.stable]
    J = st.J

    def mu(J):
        return law.m1(J, 310.0, gel) + gel.Nv * (J ** (2 / 3) - 1.0) / J

    return J, (mu(J * (1 + 1e-6)) - mu(J * (1 - 1e-6))) / (2e-6 * J), bath_jump_mu((st.stretch,) * 3, 310.0, gel)


def test_a_state_inside_the_spinodal_is_reported_unstable_and_stop_ends_the_run(tmp_path):
    J, dmu_dJ, _ = _spinodal_at_start()
    assert dmu_dJ < 0  # the analytic statement: the mesh state at 310 K is inside the spinodal
    code, s = _run(tmp_path, "stability.on_loss='stop'")
    assert code == 0 and s["status"] == "ok" and "first loss of stability" in s["message"]
    (loss,) = s["stability"]["losses"]
    assert loss["event"] == "loss" and loss["negative"][1] >= 1 and loss["lambda_min"][1] < 0
    assert loss["tbar"] == 0.0 and "peak" in loss["region"]
    assert s["steps"] == 0  # the run ended at the first monitored state


def test_a_failed_run_says_the_mechanics_lost_stability(tmp_path):
    code, s = _run(tmp_path, "stability.monitor=false", "time.max_steps=3")
    assert code != 0 and s["status"] == "failed"
    assert "lost stability" in s["message"] and "negative eigenvalue" in s["message"]


@dataclass
class _State:
    t: float
    step: int
    u: np.ndarray
    mu: float
    T: float


class _Shifted:
    """A real mechanics whose drained tangent is shifted by ``-shift M``: lambda -> lambda - shift."""

    def __init__(self, mech):
        self.inner, self.shift = mech, 0.0
        self.M = mass_matrix(mech)

    def tangent(self, u, mu, T):
        return self.inner.tangent(u, mu, T) - self.shift * self.M

    def __getattr__(self, name):
        return getattr(self.inner, name)


def _block():
    scene = resolve({"scene": {"physics": ["mechanics"], "kind": "plane_strain"},
                     "mesh": {"shape": "layer", "size": [2.0, 1.0], "cells": [4, 2], "element": "quad", "order": 2},
                     "bc": {"bottom": "fixed", "left": "symmetry", "right": "symmetry"},
                     "initial": {"T": 300.0, "stretch": "free"}, "load": {"T": [300.0]}})
    mech = build_static(scene)["mech"]
    lam0 = lowest_eigenvalues(mech.tangent(np.zeros(mech.ndofs), 0.0, 300.0), mass_matrix(mech), mech.free, 1)[0][0]
    return scene, _Shifted(mech), float(lam0)


@pytest.mark.parametrize("policy", ["report", "stop", "perturb"])
def test_a_crossing_is_found_at_the_step_where_lambda_min_passes_zero(policy):
    scene, mech, lam0 = _block()
    scene["stability"].update(every=2, on_loss=policy, perturb_amplitude=0.01)
    mon = TransientStability(scene, mech, time_scale_s=2.0)
    u = np.zeros(mech.ndofs)
    shifts = [0.0, 0.0, 0.5 * lam0, 0.5 * lam0, 1.5 * lam0, 1.5 * lam0, 1.5 * lam0, 1.5 * lam0]
    cols = []
    for step, sh in enumerate(shifts):
        mech.shift = sh
        cols.append(mon.columns(_State(t=0.1 * step, step=step, u=u, mu=0.0, T=300.0)))
        if mon.stopped is not None:
            break
    # monitored at even steps only; the lowest eigenvalue is lam0 - shift
    assert cols[1]["stability.lambda_min"] is None
    assert cols[2]["stability.lambda_min"] == pytest.approx(0.5 * lam0, rel=1e-6)
    (loss,) = mon.monitor.losses
    assert loss["event"] == "loss" and loss["step"] == 4 and loss["tbar"] == pytest.approx(0.4)
    assert loss["t_s"] == pytest.approx(0.8) and loss["lambda_min"][1] == pytest.approx(-0.5 * lam0, rel=1e-6)
    if policy == "stop":
        assert mon.stopped is loss and len(cols) == 5
    else:
        assert mon.stopped is None and len(cols) == len(shifts)
    kick = mon.take_kick()
    if policy == "perturb":
        # the shifted tangent is a fiction the energy does not know: the descent relaxes u + a phi back
        # to the (truly stable) mesh state, so the kick is small but there, once
        assert loss["perturbed"] == 0.01 and "switched" in loss and kick is not None
        assert np.max(np.abs(kick)) <= 0.01 * (1 + 1e-9)
        assert mon.take_kick() is None  # once
    else:
        assert kick is None


def test_perturb_starts_the_next_step_off_the_unstable_state(tmp_path):
    import meshio

    code, s = _run(tmp_path, "stability.on_loss='perturb'", "stability.perturb_amplitude=1e-3", "time.max_steps=2",
                   "output.xdmf=true")
    loss = s["stability"]["losses"][0]
    assert loss["perturbed"] == 1e-3
    # the energy descent from u + a phi at the state's own mu and T was tried; from this spinodal state
    # (every cell inside it, the stable state at that mu a collapse) it stalls, and the next step then
    # starts from u + a phi: the fallback, recorded as not switched
    assert loss["switched"] is False and loss["descent_iterations"] > 0
    # the critical mode of the monitored state is in fields.xdmf, largest component 1
    with meshio.xdmf.TimeSeriesReader(str(tmp_path / "fields.xdmf")) as reader:
        reader.read_points_cells()
        _, point_data, _ = reader.read_data(0)
    assert np.max(np.abs(point_data["critical_mode"])) == pytest.approx(1.0)


def test_a_failure_at_the_fold_is_diagnosed_as_the_end_of_the_branch(tmp_path):
    """Method 2 heated 297 -> 310 K: the cells' T passes the swollen fold (305.805 K), where the drained
    equilibrium ends; the last accepted state's lambda_min has dropped by orders of magnitude, not sign."""
    args = ["run", str(ROOT / "studies" / "cube_method2.toml"), "--out", str(tmp_path), "--quiet"]
    for s in HEAT_ACROSS[:5] + ["initial.T=297.0", "bath.T=310.0"]:
        args += ["--set", s]
    assert main(args) != 0
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["status"] == "failed" and "close to a limit point" in s["message"]
