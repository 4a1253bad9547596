"""Stability monitoring of static paths: lowest eigenvalues of K phi = lambda M phi.

Checked against known cases: on the free-swelling S-curve the homogeneous state is
stable (lambda_min > 0) exactly where the analytic dmu/dJ|_T > 0 and unstable on the
middle branch, where the drained bulk modulus is negative (the spinodal); both zero
crossings are limit points (folds).  The lowest eigenvalues are those of a dense
generalised eigensolver.
"""

import csv

import numpy as np
import pytest
import scipy.linalg as sla

from splitgel.equilibrium import free_swelling
from splitgel.errors import InputError
from splitgel.material import Gel
from splitgel.mechanics import GelMechanics, arclength_path
from splitgel.mechanics.stability import StabilityMonitor, lowest_eigenvalues, mass_matrix, negative_count
from splitgel.mesh import box
from splitgel.scene import resolve

GEL = Gel.preset("B03")
SYM3 = {"xmin": "symmetry", "ymin": "symmetry", "zmin": "symmetry"}
EQ = free_swelling(GEL)


def _mech_at(J, cells):
    T = float(EQ.temperature(J))
    mech = GelMechanics(box([1, 1, 1], cells), GEL, F0=J ** (1 / 3), bcs=SYM3, T_ref=T, rtol=1e-12)
    res = mech.solve(mu=0.0, T=T)
    assert res.converged
    return mech, res.u, T


@pytest.mark.parametrize("J, cells", [(14.0, 2), (3.6, 2), (2.5, 2), (1.5, 2), (2.5, 3)])
def test_lowest_eigenvalues_are_the_dense_ones(J, cells):
    mech, u, T = _mech_at(J, cells)
    K, M = mech.tangent(u, 0.0, T), mass_matrix(mech)
    w, vec, neg = lowest_eigenvalues(K, M, mech.free, modes=3)
    idx = np.flatnonzero(mech.free)
    wd = sla.eigh(K.toarray()[np.ix_(idx, idx)], M.toarray()[np.ix_(idx, idx)], eigvals_only=True)
    assert w == pytest.approx(wd[:3], rel=1e-8, abs=1e-12)
    assert neg == int(np.sum(wd < 0))
    # the modes solve the generalised problem on the free dofs (and vanish on the constrained ones)
    r = (K @ vec[:, 0] - w[0] * (M @ vec[:, 0]))[idx]
    assert np.linalg.norm(r) <= 1e-8 * np.abs(wd).max() * np.linalg.norm(vec[:, 0])
    assert not vec[~mech.free].any()


def test_mass_matrix_integrates_the_volume():
    mech, _, _ = _mech_at(2.5, 2)
    ones = np.zeros(mech.ndofs)
    ones[0::3] = 1.0  # u_x = 1 everywhere
    assert ones @ mass_matrix(mech) @ ones == pytest.approx(1.0, rel=1e-12)  # the unit mesh box


def test_negative_count_is_the_inertia():
    A = np.diag([3.0, -1.0, 2.0, -5.0]) + 0.1 * np.ones((4, 4))
    assert negative_count(A) == int(np.sum(np.linalg.eigvalsh(A) < 0))


def test_free_swelling_path_stability_matches_the_analytic_spinodal():
    l = max((s for s in EQ.states_at(300.0) if s.stable), key=lambda s: s.J).stretch
    mech = GelMechanics(box([1, 1, 1], 1), GEL, F0=l, bcs=SYM3, T_ref=300.0, rtol=1e-12)
    mon = StabilityMonitor(mech, modes=3)
    n_stable = n_unstable = 0
    for p in arclength_path(mech, 300.0, 310.0):
        lam = mon(p.result.u, 0.0, p.value, p.value, p.dparam_ds)
        if p.kind == "fold":
            assert abs(lam) < 1e-9  # the homogeneous mode is the fold's null vector
            continue
        if EQ.dmu_dJ(p.J_mean, p.value) > 0:
            assert lam > 0
            n_stable += 1
        else:  # the middle branch: drained bulk modulus K < 0
            assert lam < 0 and mon.negative >= 1
            n_unstable += 1
    assert n_stable > 10 and n_unstable > 5
    ev = mon.losses
    assert [(e["event"], e["kind"]) for e in ev] == [
        ("loss", "limit point"), ("loss", "2 bifurcations"), ("regain", "2 bifurcations"), ("regain", "limit point")]
    assert ev[0]["from"] == pytest.approx(305.80506, abs=1e-5) and ev[-1]["from"] == pytest.approx(304.73768, abs=1e-5)
    # on the one-element block two inhomogeneous modes go negative (and positive again) between the
    # path points that bracket J = 2.9524 and 1.8299, where the longitudinal modulus K + 4G/3 changes
    # sign (its zeros: the layer's dmu/dJ at lam0 = J^(1/3) on the free-swelling curve)
    for e, J_edge in ((ev[1], 2.95243), (ev[2], 1.82990)):
        T_edge = float(EQ.temperature(J_edge))
        assert min(e["from"], e["to"]) < T_edge < max(e["from"], e["to"])


def test_negative_eigenvalues_grow_with_the_mesh_where_short_waves_are_unstable():
    """K + 4G/3 < 0 at J = 2.5 (analytically for J in 1.83-2.95): more negative modes on finer meshes.

    At J = 4.0 only K < 0: one negative eigenvalue (the homogeneous mode) on every mesh.
    """
    counts = {}
    for J in (2.5, 4.0):
        for cells in (1, 2, 3):
            mech, u, T = _mech_at(J, cells)
            _, _, counts[J, cells] = lowest_eigenvalues(mech.tangent(u, 0.0, T), mass_matrix(mech), mech.free)
    assert counts[2.5, 1] < counts[2.5, 2] < counts[2.5, 3]
    assert counts[4.0, 1] == counts[4.0, 2] == counts[4.0, 3] == 1


def _scene(**stab):
    return resolve({
        "scene": {"name": "stab", "physics": ["mechanics"]},
        "initial": {"T": 300.0, "stretch": "free"},
        "mesh": {"cells": [1, 1, 1]},
        "bc": SYM3,
        "load": {"T": [300.0, 310.0], "continuation": "arclength"},
        "stability": {"monitor": True, **stab},
        "output": {"xdmf": False, "figures": False},
    })


def test_scene_history_has_lambda_min_empty_where_not_computed(tmp_path):
    from splitgel.run.progress import Progress
    from splitgel.run.static import run_static

    summary = run_static(_scene(every=3), tmp_path, Progress(enabled=False))
    with open(tmp_path / "history.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    cells = [r["stability.lambda_min"] for r in rows]
    assert all(c != "" for c in cells[::3]) and all(c == "" for i, c in enumerate(cells) if i % 3)
    assert not any(c.lower() == "nan" for c in cells)
    neg = [float(r["stability.lambda_min"]) < 0 for r in rows[::3]]
    assert any(neg) and not neg[0] and not neg[-1]
    assert {e["event"] for e in summary["stability"]["losses"]} == {"loss", "regain"}


def test_on_loss_stop_ends_the_path_at_the_first_loss(tmp_path):
    """Heating the free-swelling block along the arc length: the first loss of stability is the
    swollen branch's fold (J, T) = (4.0558, 305.805 K), past which the homogeneous state has
    K < 0; with on_loss = "stop" the path ends there, status ok, the loss named."""
    from splitgel.run.progress import Progress
    from splitgel.run.static import run_static

    full = run_static(_scene(), tmp_path / "report", Progress(enabled=False))
    summary = run_static(_scene(on_loss="stop"), tmp_path / "stop", Progress(enabled=False))
    assert summary["status"] == "ok" and "first loss of stability" in summary["message"]
    loss = summary["stability"]["losses"][0]
    assert loss["event"] == "loss" and "limit point" in loss["kind"]
    # it lies between the located fold itself (lambda_min = 0 there) and the next point, back
    # down the unstable middle branch; the path stopped right after it
    assert loss["from"] == pytest.approx(305.805063, abs=1e-5) and loss["to"] < loss["from"]
    # the fold's mode is the homogeneous swelling: it spans the whole block (symmetry planes at
    # 0, free faces at 1), largest where the displacement is, at the free corner
    box = np.array(loss["region"]["box"])
    assert loss["region"]["peak"] == pytest.approx([1.0, 1.0, 1.0])
    assert np.all(box[1] == pytest.approx(1.0)) and np.all(box[0] < 0.51)
    assert summary["final"]["T"] == pytest.approx(loss["to"], abs=1e-9)
    assert summary["steps"] < full["steps"]  # the reported path goes on (to 310 K)
    assert full["status"] == "ok" and full["final"]["T"] == pytest.approx(310.0)


@pytest.mark.parametrize("stab, match", [({"perturb_amplitude": -1.0}, "stability.perturb_amplitude"),
                                         ({"on_loss": "explode"}, "stability.on_loss must be"),
                                         ({"every": 0}, "stability.every")])
def test_stability_keys_are_checked(stab, match):
    with pytest.raises(InputError, match=match):
        _scene(**stab)


def test_monitor_is_off_by_default_and_needs_the_mechanics():
    assert resolve({"scene": {"physics": ["mechanics"]}, "load": {"T": [300.0]}})["stability"]["monitor"] is False
    with pytest.raises(InputError, match="needs \"mechanics\""):
        resolve({"scene": {"physics": ["heat"]}, "bath": {"faces": ["xmax"]}, "stability": {"monitor": True}})


def test_critical_mode_is_written_into_fields_xdmf(tmp_path):
    import meshio

    from splitgel.run.progress import Progress
    from splitgel.run.static import run_static

    scene = _scene(every=2)
    scene["output"]["xdmf"] = True
    run_static(scene, tmp_path, Progress(enabled=False))
    with open(tmp_path / "history.csv", newline="") as fh:
        lam = [r["stability.lambda_min"] for r in csv.DictReader(fh)]
    with meshio.xdmf.TimeSeriesReader(str(tmp_path / "fields.xdmf")) as reader:
        reader.read_points_cells()
        assert reader.num_steps == len(lam)
        for k in range(reader.num_steps):
            _, point_data, _ = reader.read_data(k)
            amp = np.abs(point_data["critical_mode"]).max()
            # a unit-scaled mode where lambda_min was computed, zeros elsewhere
            assert amp == (pytest.approx(1.0) if lam[k] != "" else 0.0)


def test_stability_band_study(tmp_path):
    import stability_band

    r = stability_band.main(tmp_path)
    assert (tmp_path / "stability_band.md").exists()
    assert r["edges"]["K+4G/3"] == pytest.approx((1.8299, 2.9524), abs=1e-4)  # the "about 1.8 to 2.95"
    assert r["edges"]["K+G/3"] == pytest.approx((1.7730, 3.6775), abs=1e-4)
    rows = {row["J"]: row["fem"] for row in r["rows"]}
    assert [rows[4.0][n][0] for n in (1, 2, 3, 4)] == [1, 1, 1, 1]
    counts = [rows[2.5][n][0] for n in (1, 2, 3, 4)]
    assert counts[0] < counts[1] < counts[2] < counts[3]  # measured 3, 14, 37, 76
    # lambda_min falls like 1/h^2 where short waves are unstable: x (4/2)^2 within a factor 1.5
    ratio = rows[2.5][4][1] / rows[2.5][2][1]
    assert 4.0 / 1.5 < ratio < 4.0 * 1.5


def test_layer_plane_strain_monitor_stable_outside_the_folds():
    """Plane strain (a bonded layer column): lambda_min > 0 where the layer's dmu/dJ > 0, < 0 between the folds."""
    from splitgel.equilibrium import layer
    from splitgel.run.static import static_points

    lam0 = EQ.state(303.0).stretch
    scene = resolve({
        "scene": {"name": "layer_stab", "physics": ["mechanics"], "kind": "plane_strain"},
        "initial": {"T": 303.0, "stretch": "layer", "lam0": lam0},
        "mesh": {"shape": "layer", "element": "quad", "size": [0.5, 1.0], "cells": [1, 1]},
        "bc": {"bottom": "fixed", "left": "symmetry", "right": "symmetry"},
        "load": {"T": [303.0, 310.0], "continuation": "arclength"},
        "stability": {"monitor": True},
        "output": {"xdmf": False, "figures": False},
    })
    eq = layer(GEL, lam0)
    signs = set()
    for p in static_points(scene):
        row = p["row"]
        if row["fold"]:
            continue
        stable = eq.dmu_dJ(row["J_mean"], p["T"]) > 0
        assert (row["stability.lambda_min"] > 0) == stable
        signs.add(stable)
    assert signs == {True, False}


@pytest.mark.parametrize("T_bath", [297.0, 310.0])
def test_lobpcg_agrees_with_shift_invert_on_stable_and_indefinite_tangents(T_bath, monkeypatch):
    """LOBPCG (AMG on K + sigma M) against shift-invert Lanczos with inertia, on a 3^3 Q2 block:
    at its mesh state (297 K, stable) and that state moved to 310 K at unchanged mu (inside the
    spinodal: negative eigenvalues, method 1's first state when heated 297 -> 310 K)."""
    import numpy as np

    from splitgel.mechanics.stability import lowest_eigenvalues, mass_matrix
    from splitgel.run.setup import bath_jump_mu
    from splitgel.run.static import build_static

    scene = resolve({"scene": {"physics": ["mechanics"]}, "mesh": {"cells": [3, 3, 3], "order": 2},
                     "bc": {"xmin": "symmetry", "ymin": "symmetry", "zmin": "symmetry"},
                     "initial": {"T": 297.0, "stretch": "free"}, "load": {"T": [297.0]}})
    built = build_static(scene)
    mech = built["mech"]
    mu = bath_jump_mu(built["F0"], T_bath, mech.gel)
    u = np.zeros(mech.ndofs)
    K, M = mech.tangent(u, mu, T_bath), mass_matrix(mech)
    w1, v1, n1 = lowest_eigenvalues(K, M, mech.free, 3, method="shift-invert")
    w2, v2, n2 = lowest_eigenvalues(K, M, mech.free, 3, method="lobpcg", near_nullspace=mech._rigid_modes(u))
    # "auto" takes LOBPCG from stability.LOBPCG_FROM free dofs on: the monitor, made to use it here
    import splitgel.mechanics.stability as stab

    monkeypatch.setattr(stab, "LOBPCG_FROM", 10)
    monitor = stab.StabilityMonitor(mech, modes=3)
    assert monitor(u, mu, T_bath) == pytest.approx(w1[0], rel=1e-7)
    assert w2 == pytest.approx(w1, rel=1e-7, abs=1e-9 * abs(w1).max())
    assert (n1 == 0) == (T_bath == 297.0) and n2 == min(n1, 3)
    # its vectors are eigenvectors (the cube's symmetry makes the lowest ones degenerate, so they
    # are compared by their residual, not one by one)
    f = mech.free
    for j in range(3):
        r = (K @ v2[:, j] - w2[j] * (M @ v2[:, j]))[f]
        assert np.linalg.norm(r) <= 1e-5 * np.linalg.norm((K @ v2[:, j])[f])
