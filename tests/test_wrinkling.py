"""Surface wrinkling of a bonded gel layer (docs/wrinkling.md; issue 12 item 3).

The analytic threshold is checked against things computed here independently: the
incremental moduli against central differences of the nominal stress (not the law's
tangent), the characteristic roots and the surface mode against the 2x2 problems built
from those finite-difference moduli, the incompressible limit against the root of
Biot's cubic.  The FEM's first bifurcation on coarse meshes must lie above the
threshold and approach it with refinement; ``stability.on_loss = "perturb"`` must
leave the homogeneous path that the plain run keeps to round-off.
"""

import csv

import numpy as np
import pytest

from splitgel.equilibrium import wrinkling as wr
from splitgel.material import Gel, law

GEL = Gel.preset("B03")
T = 297.0
L0 = wr.DRY_STRETCH


def _fd_moduli(gel, lam, h=1e-6):
    """Current in-plane moduli a[i, j, k, l] from central differences of the nominal stress."""
    F = np.diag([L0, lam, L0])
    mu = float(wr.layer_mu(gel, lam, T))
    J = np.linalg.det(F)
    A = np.zeros((3, 3, 3, 3))
    for k in range(3):
        for m in range(3):
            dF = np.zeros((3, 3))
            dF[k, m] = h
            A[:, :, k, m] = (law.nominal_stress(F + dF, mu, T, gel) - law.nominal_stress(F - dF, mu, T, gel)) / (2 * h)
    a = np.einsum("jM,lN,iMkN->ijkl", F, F, A) / J
    return a[:2, :2, :2, :2], F, mu


def _acoustic(a, s):
    """N_ik(s) = a_ijkl d_j d_l, d = (i, s): the equations of u = U exp(i k x1 + k s x2)."""
    d = np.array([1j, s])
    return np.einsum("ijkl,j,l->ik", a, d, d)


def _traction_matrix(a, roots):
    """Columns: the tractions a_i2kl d_l U_k on x2 = 0 of the two partial waves (U the null vectors)."""
    cols = []
    for s in roots:
        _, _, vh = np.linalg.svd(_acoustic(a, s))
        U = vh.conj()[-1]
        d = np.array([1j, s])
        cols.append(np.einsum("ikl,l,k->i", a[:, 1], d, U))
    return np.array(cols).T


def test_moduli_are_the_finite_difference_ones_and_the_top_face_is_free():
    for lam in (1.6, 2.75, 3.9):
        fd, F, mu = _fd_moduli(GEL, lam)
        assert wr.incremental_moduli(GEL, lam, T).tensor() == pytest.approx(fd, rel=1e-6, abs=1e-9 * np.abs(fd).max())
        assert law.cauchy_stress(F, mu, T, GEL)[1, 1] == pytest.approx(0.0, abs=1e-14)


def test_characteristic_roots_solve_the_finite_difference_problem():
    for lam in (1.6, 2.75, 3.9):
        fd, _, _ = _fd_moduli(GEL, lam)
        roots = wr.characteristic_roots(wr.incremental_moduli(GEL, lam, T))
        assert np.all(roots.real > 0)  # both partial waves decay into x2 < 0
        for s in roots:
            N = _acoustic(fd, s)
            assert abs(np.linalg.det(N)) <= 1e-6 * np.linalg.norm(N) ** 2


def test_threshold_is_where_the_surface_mode_appears():
    th = wr.drained_threshold(GEL, T=T)
    lam = th.lam
    assert th.mu == pytest.approx(float(wr.layer_mu(GEL, lam, T)))
    # the real surface function changes sign there (stable below, the first root on the path)
    f = [wr.surface_determinant(wr.incremental_moduli(GEL, x, T)) for x in (0.999 * lam, 1.001 * lam)]
    assert f[0] * f[1] < 0
    below = np.linspace(1.01, 0.99 * lam, 50)
    assert all(wr.surface_determinant(wr.incremental_moduli(GEL, x, T)) * f[0] > 0 for x in below)
    # the traction matrix of the two partial waves, from the finite-difference moduli: singular at the
    # threshold only
    for x, singular in ((lam, True), (0.9 * lam, False), (1.1 * lam, False)):
        fd, _, _ = _fd_moduli(GEL, x)
        sv = np.linalg.svd(_traction_matrix(fd, wr.characteristic_roots(wr.incremental_moduli(GEL, x, T))),
                           compute_uv=False)
        assert (sv[-1] / sv[0] < 1e-5) == singular, (x, sv)
    assert wr.strongly_elliptic(wr.incremental_moduli(GEL, lam, T))


def test_incompressible_limit_is_biot():
    z = [r.real for r in np.roots([1, 1, 3, -1]) if abs(r.imag) < 1e-12][0]
    assert wr.biot_ratio() == pytest.approx(1 / z, rel=1e-12)
    assert wr.biot_ratio() == pytest.approx(3.383, abs=5e-4)
    # the same code with the volumetric modulus taken to 1e9 x shear: the undrained (incompressible) limit
    assert wr.drained_threshold(GEL, T=T, bulk=1e9).thickness_ratio == pytest.approx(1 / z, rel=1e-7)
    # drained thresholds lie below it; the looser network is the more nearly incompressible one here
    lo = wr.drained_threshold(GEL, T=T).thickness_ratio
    hi = wr.drained_threshold(Gel.preset("B07"), T=T).thickness_ratio
    assert lo < hi < 1 / z


def _layer(cells):
    from splitgel.mechanics import GelMechanics
    from splitgel.mesh import layer

    mesh = layer(4.0, 1.0, list(cells), kind="quad")
    return GelMechanics(mesh, GEL, F0=L0, kind="plane_strain", order=2, T_ref=T, rtol=1e-12,
                        bcs={"bottom": "fixed", "left": "symmetry", "right": "symmetry"})


def _fem_crossing(cells, lo, hi):
    """Thickness ratio where the FEM's lambda_min crosses zero, bracketed by thickness ratios lo, hi."""
    from splitgel.mechanics.branch import locate_crossing

    mech = _layer(cells)
    u = np.zeros(mech.ndofs)
    u[1::2] = (lo - 1.0) * mech.sbasis.doflocs[1]  # the homogeneous state (exact on the mesh) as the guess
    mu = [float(wr.layer_mu(GEL, r * L0, T)) for r in (lo, hi)]
    res = mech.solve(mu=mu[0], T=T, u0=u)
    loc = locate_crossing(mech, "mu", mu[0], mu[1], res.u, T=T, xtol=1e-12)
    return mech, loc


def test_fem_first_bifurcation_lies_above_the_threshold_and_approaches_it():
    from splitgel.mechanics.stability import lowest_eigenvalues, mass_matrix

    th = wr.drained_threshold(GEL, T=T).thickness_ratio
    found = {}
    for cells in ((16, 4), (24, 6)):
        mech, loc = _fem_crossing(cells, 2.76, 2.95)
        found[cells] = mech.volume_ratio(loc["u"])
        assert abs(loc["lambda_min"]) < 1e-9
        # lambda_min changes sign there: positive just before (the homogeneous path was stable until it)
        M = mass_matrix(mech)
        before = mech.solve(mu=loc["value"] - 1e-6, T=T, u0=loc["u"])
        assert lowest_eigenvalues(mech.tangent(before.u, loc["value"] - 1e-6, T), M, mech.free, 1)[0][0] > 0
        # a surface mode: largest at the top, decaying with depth (measured: 1 there, 0.13 at a
        # quarter of the thickness from the bonded bottom, on both meshes)
        y = mech.sbasis.doflocs[1]
        m = np.abs(loc["mode"].reshape(-1, 2)).max(axis=1)
        assert m[y >= 0.75].max() > 5 * m[y <= 0.25].max()
    assert th < found[24, 6] < found[16, 4] < 1.05 * th  # measured: 2.8665 and 2.8012 against 2.7506


def _scene(on_loss):
    from splitgel.scene import resolve

    mus = [float(wr.layer_mu(GEL, r * L0, T)) for r in (2.5, 2.8, 2.9)]
    return resolve({
        "scene": {"name": "wrinkle", "physics": ["mechanics"], "kind": "plane_strain"},
        "material": {"gel": "B03"},
        "initial": {"T": T, "mu": float(wr.layer_mu(GEL, L0, T)), "stretch": L0},
        "mesh": {"shape": "layer", "element": "quad", "size": [4.0, 1.0], "cells": [16, 4], "order": 2},
        "bc": {"bottom": "fixed", "left": "symmetry", "right": "symmetry"},
        "load": {"mu": mus},
        "stability": {"monitor": True, "on_loss": on_loss},
        "output": {"xdmf": False, "figures": False,
                   "probes": {f"x{k}": [float(k), 1.0] for k in range(5)}},
    })


def test_perturb_switches_to_a_non_homogeneous_state(tmp_path):
    """16 x 4 cells: the first loss lies between thickness ratios 2.8 and 2.9; the plain path stays
    homogeneous (the top face flat to round-off), the perturbed one leaves it there."""
    from splitgel.run.progress import Progress
    from splitgel.run.static import run_static

    runs = {}
    for how in ("report", "perturb"):
        summary = run_static(_scene(how), tmp_path / how, Progress(enabled=False))
        with open(tmp_path / how / "history.csv", newline="") as fh:
            runs[how] = (summary, list(csv.DictReader(fh)))
    plain, pert = runs["report"][1], runs["perturb"][1]
    def spread(row):  # of the top face's vertical displacement over the probes x = 0, 1, ..., 4
        uy = [float(row[f"x{k}.uy"]) for k in range(5)]
        return max(uy) - min(uy)

    assert all(spread(r) < 1e-10 for r in plain)
    assert float(plain[-1]["stability.lambda_min"]) < 0  # unstable but homogeneous
    assert [r["stability.perturbed"] for r in pert] == ["0", "0", "1"]
    rec = runs["perturb"][0]["stability"]["perturbations"][0]
    assert rec["switched"] and rec["loss"]["kind"] == "bifurcation" and rec["negative_after"] == 0
    assert rec["amplitude"] == pytest.approx(1e-3 * 0.25)  # the default: 1e-3 x the shortest edge
    # the switched state: stable, the top face far from flat (large next to the 2.5e-4 perturbation)
    assert float(pert[-1]["stability.lambda_min"]) > 0
    assert spread(pert[-1]) > 0.1
    assert rec["max_change"] > 1e3 * rec["amplitude"]
