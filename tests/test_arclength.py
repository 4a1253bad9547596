"""Pseudo-arc-length continuation: the FEM traces whole S-curves, through both folds, on the analytic curves.

A 1^3 hex box with symmetry (and held-stretch) faces is exact for the homogeneous
states, so every point must lie on the explicit analytic curve ``T(J)`` (or
``mu(J, T)``) to round-off times the Newton tolerance: the bound 1e-6 K of the issue is
loose, the measured errors are ~1e-12 K.
"""

import json
import math

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.optimize import brentq

from splitgel.equilibrium import free_swelling, layer, uniaxial
from splitgel.errors import InputError
from splitgel.material import Gel
from splitgel.mechanics import ContinuationStopped, GelMechanics, arclength_path
from splitgel.mechanics.arclength import bordered_solve
from splitgel.mesh import box
from splitgel.scene import resolve

GEL = Gel.preset("B03")  # Nv = 0.01, PNIPAM chi
SYM3 = {"xmin": "symmetry", "ymin": "symmetry", "zmin": "symmetry"}


def _swollen(eq, T):
    return max((s for s in eq.states_at(T) if s.stable), key=lambda s: s.J)


def _free_mech(T0):
    l = _swollen(free_swelling(GEL), T0).stretch
    return GelMechanics(box([1, 1, 1], 1), GEL, F0=l, bcs=SYM3, T_ref=T0, rtol=1e-12)


def _uniaxial_mech(lam0, T0):
    l = _swollen(uniaxial(GEL, lam0), T0).extra["lateral_stretch"]
    bcs = {"xmin": "symmetry", "ymin": "symmetry", "zmin": "symmetry", "zmax": ("stretch", 2, lam0)}
    return GelMechanics(box([1, 1, 1], 1), GEL, F0=(l, l, lam0), bcs=bcs, T_ref=T0, rtol=1e-12)


def _check_s_curve(points, eq, end):
    """Every point on T(J); the path heats, turns back at the upper fold, turns again, heats to the end."""
    err = max(abs(p.value - float(eq.temperature(p.J_mean))) for p in points)
    assert err <= 1e-6
    kinds = [p.kind for p in points]
    assert kinds[0] == "start" and kinds[-1] == "end" and kinds.count("fold") == 2
    assert points[-1].value == end
    folds = [p for p in points if p.kind == "fold"]
    tps = sorted((tp for tp in eq.turning_points() if tp.T > 250.0), key=lambda tp: -tp.J)
    for f, tp in zip(folds, tps):  # the swollen fold first, then the collapsed one
        assert f.value == pytest.approx(tp.T, abs=1e-6)
        assert f.J_mean == pytest.approx(tp.J, abs=1e-5)
        assert abs(f.dparam_ds) <= 1e-7
    # the three branches in path order: heating, cooling (the unstable middle), heating
    i1, i2 = kinds.index("fold"), len(kinds) - 1 - kinds[::-1].index("fold")
    dT = np.diff([p.value for p in points])
    assert np.all(dT[:i1] > 0) and np.all(dT[i1:i2] < 0) and np.all(dT[i2:] > 0)
    middle = [p for p in points[i1 + 1:i2]]
    assert len(middle) >= 5 and all(tps[1].J < p.J_mean < tps[0].J for p in middle)
    # arc length grows strictly along the path
    assert np.all(np.diff([p.arclength for p in points]) > 0)
    return err


def test_free_swelling_s_curve_through_both_folds():
    pts = list(arclength_path(_free_mech(300.0), 300.0, 310.0, mu=0.0))
    _check_s_curve(pts, free_swelling(GEL), 310.0)
    folds = [(p.J_mean, p.value) for p in pts if p.kind == "fold"]
    assert folds[0] == pytest.approx((4.0558, 305.805), abs=1e-3)
    assert folds[1] == pytest.approx((1.7583, 304.738), abs=1e-3)
    assert len(pts) < 120  # adaptive steps: long strides on the flat branches


@pytest.mark.parametrize("lam0, fold_sw, fold_co", [(1.0, (3.1462, 305.193), (1.7760, 304.594)),
                                                    (2.0, (4.0497, 306.088), (1.7679, 305.011))])
def test_uniaxial_s_curves(lam0, fold_sw, fold_co):
    pts = list(arclength_path(_uniaxial_mech(lam0, 300.0), 300.0, 310.0, mu=0.0))
    _check_s_curve(pts, uniaxial(GEL, lam0), 310.0)
    folds = [(p.J_mean, p.value) for p in pts if p.kind == "fold"]
    assert folds[0] == pytest.approx(fold_sw, abs=1e-3)
    assert folds[1] == pytest.approx(fold_co, abs=1e-3)


def _layer_scene(**load):
    return resolve({
        "scene": {"name": "layer_arc", "physics": ["mechanics"], "kind": "plane_strain"},
        "initial": {"T": 303.0, "stretch": "layer", "lam0": free_swelling(GEL).state(303.0).stretch},
        "mesh": {"shape": "layer", "element": "quad", "size": [0.5, 1.0], "cells": [1, 1]},
        "bc": {"bottom": "fixed", "left": "symmetry", "right": "symmetry"},
        "load": {"T": [303.0, 310.0], "continuation": "arclength", **load},
        "output": {"xdmf": False, "figures": False},
    })


def test_layer_bonded_at_303K_through_static_points():
    from splitgel.run.static import static_points

    scene = _layer_scene()
    eq = layer(GEL, scene["initial"]["lam0"])
    pts = list(static_points(scene))
    err = max(abs(p["T"] - float(eq.temperature(p["row"]["J_mean"]))) for p in pts)
    assert err <= 1e-6
    folds = [(p["row"]["J_mean"], p["T"]) for p in pts if p["row"]["fold"] == 1]
    assert np.allclose(folds, [(4.7919, 306.886), (1.7657, 305.365)], rtol=0, atol=1e-3)
    s = [p["row"]["arclength"] for p in pts]
    assert s[0] == 0.0 and np.all(np.diff(s) > 0)
    assert pts[-1]["T"] == 310.0


def test_arclength_scene_writes_history_and_folds(tmp_path):
    from splitgel.run.figures import read_history
    from splitgel.run.progress import Progress
    from splitgel.run.static import run_static

    scene = _layer_scene()
    summary = run_static(scene, tmp_path, Progress(enabled=False))
    assert summary["status"] == "ok"
    h = read_history(tmp_path / "history.csv")
    for col in ("T", "mu", "volume_ratio", "J_mean", "arclength", "dparam_ds", "fold"):
        assert col in h
    assert int(h["fold"].sum()) == 2 and not np.isnan(h["arclength"]).any()
    s = json.loads((tmp_path / "summary.json").read_text())
    assert [round(f["T"], 3) for f in s["folds"]] == [306.886, 305.365]


def test_mu_path_at_fixed_T_through_the_spinodal_folds():
    """At 305.3 K (inside the hysteresis window) mu(J) has two folds, where dmu/dJ|_T = 0."""
    T = 305.3
    eq = free_swelling(GEL)
    l = max(eq.states_at(T), key=lambda s: s.J).stretch
    mech = GelMechanics(box([1, 1, 1], 1), GEL, F0=l, bcs=SYM3, T_ref=T, rtol=1e-12)
    pts = list(arclength_path(mech, 0.0, -0.01, param="mu", T=T, ds0=1e-3, ds_max=0.01))
    err = max(abs(p.value - float(eq.mu_at(p.J_mean, T))) for p in pts)
    assert err <= 1e-9
    folds = [p for p in pts if p.kind == "fold"]
    assert len(folds) == 2 and pts[-1].value == -0.01
    for f in folds:
        # dmu/dJ in kT per unit J: 0 at a fold, of order 1e-3 on the branches around
        assert abs(float(eq.dmu_dJ(f.J_mean, T))) <= 1e-7
    # the analytic spinodal: dmu/dJ|_T = 0 on the swollen side, then on the collapsed side
    for f, (lo, hi) in zip(folds, [(2.5, 6.0), (1.3, 2.5)]):
        J_s = brentq(lambda J: float(eq.dmu_dJ(J, T)), lo, hi, xtol=1e-14)
        assert f.J_mean == pytest.approx(J_s, abs=1e-6)
        assert f.value == pytest.approx(float(eq.mu_at(J_s, T)), abs=1e-10)
    assert folds[0].value < 0.0 < folds[1].value  # -0.0026, +0.0068 kT


@pytest.mark.filterwarnings("ignore::scipy.sparse.linalg.MatrixRankWarning")
def test_bordered_solve_uses_the_full_system_where_K_is_singular():
    K = sp.csr_matrix(np.diag([2.0, 0.0, 1.0]))
    c, a = np.array([0.0, 1.0, 0.0]), np.array([0.0, 1.0, 1.0])
    f, g = np.array([2.0, 3.0, 1.0]), 4.0
    x, y, full = bordered_solve(lambda A, b: sp.linalg.spsolve(sp.csc_matrix(A), b), K, c, a, 0.0, f, g)
    assert full
    A = np.block([[K.toarray(), c[:, None]], [a[None, :], np.zeros((1, 1))]])
    assert np.allclose(A @ np.concatenate([x, [y]]), np.concatenate([f, [g]]))
    # a regular K: block elimination, the same answer as the full system
    K2 = sp.csr_matrix(np.diag([2.0, 5.0, 1.0]))
    x, y, full = bordered_solve(lambda A, b: sp.linalg.spsolve(sp.csc_matrix(A), b), K2, c, a, 0.5, f, g)
    A2 = np.block([[K2.toarray(), c[:, None]], [a[None, :], np.full((1, 1), 0.5)]])
    assert not full and np.allclose(A2 @ np.concatenate([x, [y]]), np.concatenate([f, [g]]))


def test_too_few_steps_stop_with_the_last_point():
    mech = _free_mech(300.0)
    with pytest.raises(ContinuationStopped) as info:
        list(arclength_path(mech, 300.0, 310.0, mu=0.0, max_steps=5))
    value, res = info.value.last
    assert 300.0 < value < 305.81 and res.converged
    assert math.isclose(value, float(free_swelling(GEL).temperature(mech.cell_fields(res.u)["J"].mean())),
                        abs_tol=1e-6)


@pytest.mark.parametrize("load, match", [
    ({"continuation": "pseudo"}, "load.continuation"),
    ({"T": [303.0, 305.0, 310.0]}, r"\[start, end\]"),
    ({"T": [303.0, 303.0]}, r"\[start, end\]"),
    ({"ds0": 2.0}, "ds_min <= ds0 <= ds_max"),
    ({"ds_min": 0.0}, "load.ds_min"),
    ({"max_steps": 0}, "load.max_steps"),
])
def test_arclength_keys_are_checked(load, match):
    with pytest.raises(InputError, match=match):
        _layer_scene(**load)


def test_parameter_stepping_is_still_the_default():
    scene = _layer_scene(continuation="parameter", T=[305.0])
    assert resolve({"scene": {"physics": ["mechanics"]}, "load": {"T": [300.0]}})["load"]["continuation"] == \
        "parameter"
    from splitgel.run.static import static_points

    pts = list(static_points(scene))
    assert [p["T"] for p in pts] == [305.0] and "arclength" not in pts[0]["row"]


def test_free_swelling_arclength_study_scene(tmp_path):
    """The studies scene through the command line: both folds in summary.json, every row on T(J)."""
    from pathlib import Path

    from splitgel.cli import main
    from splitgel.run.figures import read_history

    scene = Path(__file__).resolve().parents[1] / "studies" / "free_swelling_arclength.toml"
    assert main(["run", str(scene), "--out", str(tmp_path), "--quiet", "--set", "output.xdmf=false"]) == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["status"] == "ok" and s["final"]["T"] == 310.0
    assert [(round(f["J_mean"], 4), round(f["T"], 3)) for f in s["folds"]] == [(4.0558, 305.805), (1.7583, 304.738)]
    h = read_history(tmp_path / "history.csv")
    eq = free_swelling(GEL)
    assert np.max(np.abs(h["T"] - eq.temperature(h["J_mean"]))) <= 1e-6


def test_a_range_short_of_the_fold_ends_without_folds_and_cooling_works():
    eq = free_swelling(GEL)
    pts = list(arclength_path(_free_mech(300.0), 300.0, 303.0, mu=0.0))
    assert [p.kind for p in pts].count("fold") == 0 and pts[-1].value == 303.0
    assert pts[-1].J_mean == pytest.approx(eq.state(303.0).J, rel=1e-9)
    # cooling from the collapsed branch at 310 K: through the collapsed fold first, then the swollen one
    l = min(eq.states_at(310.0), key=lambda s: s.J).stretch
    mech = GelMechanics(box([1, 1, 1], 1), GEL, F0=l, bcs=SYM3, T_ref=310.0, rtol=1e-12)
    pts = list(arclength_path(mech, 310.0, 300.0, mu=0.0))
    folds = [round(p.value, 3) for p in pts if p.kind == "fold"]
    assert folds == [304.738, 305.805] and pts[-1].value == 300.0
    assert max(abs(p.value - float(eq.temperature(p.J_mean))) for p in pts) <= 1e-6
