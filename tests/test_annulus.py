"""The swelling annulus (Figs. 14-15): its mesh, the FiPy view of it, the mode analysis, a smoke run."""

import numpy as np
import pytest
import skfem

from splitgel.analysis import modes
from splitgel.errors import InputError
from splitgel.mesh import annulus
from splitgel.transport import face_mask, fipy_mesh


def _polygon_volume(ri, ro, h, n):
    """Exact volume of the swept mesh: its rims are regular n-gons."""
    return 0.5 * n * np.sin(2 * np.pi / n) * (ro**2 - ri**2) * h


@pytest.mark.parametrize("cells", [[2, 12, 1], [3, 48, 2]])
def test_annulus_volume_areas_and_seam(cells):
    ri, ro, h = 50.0, 75.0, 5.0
    m = annulus(ri, ro, h, cells)
    n_r, n_t, n_z = cells
    # nodes shared at the seam: (n_r + 1) n_t (n_z + 1), not n_t + 1 columns
    assert m.p.shape[1] == (n_r + 1) * n_t * (n_z + 1)
    assert m.t.shape[1] == n_r * n_t * n_z
    vol = skfem.Basis(m, skfem.ElementHex0()).dx.sum(1)
    assert vol.min() > 0  # no cell inverted by the sweep
    np.testing.assert_allclose(vol.sum(), _polygon_volume(ri, ro, h, n_t), rtol=1e-12)
    # boundary areas from scikit-fem's facet quadrature
    fb = skfem.FacetBasis(m, skfem.ElementHex0(), facets=m.boundary_facets())
    assert fb.dx.sum() > 0
    area = {name: skfem.FacetBasis(m, skfem.ElementHex0(), facets=f).dx.sum() for name, f in m.boundaries.items()}
    s = np.sin(np.pi / n_t)
    np.testing.assert_allclose(area["inner"], 2 * n_t * ri * s * h, rtol=1e-12)
    np.testing.assert_allclose(area["outer"], 2 * n_t * ro * s * h, rtol=1e-12)
    for face in ("top", "bottom"):
        np.testing.assert_allclose(area[face], vol.sum() / h, rtol=1e-12)
    # the named boundaries are all of it: no faces left open along the seam
    assert sum(len(f) for f in m.boundaries.values()) == len(m.boundary_facets())


def test_annulus_volume_converges_at_second_order():
    exact = np.pi * (75.0**2 - 50.0**2) * 5.0
    err = [exact - skfem.Basis(annulus(50, 75, 5, [1, n, 1]), skfem.ElementHex0()).dx.sum() for n in (24, 48, 96)]
    rates = np.log2(np.array(err[:-1]) / np.array(err[1:]))
    np.testing.assert_allclose(rates, 2.0, atol=0.01)


def test_annulus_bad_input():
    with pytest.raises(InputError, match="r_in < r_out"):
        annulus(75, 50, 5, [2, 12, 1])
    with pytest.raises(InputError, match="at least 3 cells"):
        annulus(50, 75, 5, [2, 2, 1])


def test_fipy_view_of_the_annulus():
    """Cell k of FiPy is element k; faces are facets; the seam is interior (shared nodes)."""
    m = annulus(50, 75, 5, [2, 16, 2])
    fv = fipy_mesh(m)
    assert fv.numberOfCells == m.t.shape[1]
    assert fv.numberOfFaces == m.facets.shape[1]
    np.testing.assert_allclose(np.asarray(fv.cellVolumes), skfem.Basis(m, skfem.ElementHex0()).dx.sum(1), rtol=1e-12)
    np.testing.assert_allclose(np.asarray(fv.cellCenters), m.p[:, m.t].mean(1), atol=1e-12)
    ext = np.asarray(fv.exteriorFaces)
    assert ext.sum() == len(m.boundary_facets())
    for name, facets in m.boundaries.items():
        mask = np.asarray(face_mask(fv, m, name))
        np.testing.assert_array_equal(np.nonzero(mask)[0], np.sort(facets))
    # each cell across the seam (theta index 0 and n_theta - 1) shares a face
    c = np.asarray(fv.cellCenters)
    th = np.mod(np.arctan2(c[1], c[0]), 2 * np.pi)
    first, last = np.argmin(th), np.argmax(th)
    shared = set(m.t2f[:, first]) & set(m.t2f[:, last])
    assert len(shared) == 1 and not ext[shared.pop()]


def test_annulus_diffusion_through_the_seam():
    """-lap u = 1 between the walls (u = 0 on inner and outer, top and bottom sealed).

    Exact: u = (ri^2 - r^2)/4 + C ln(r/ri), C = (ro^2 - ri^2) / (4 ln(ro/ri)).  The seam must
    carry flux like any other face (a gap there would bend the solution around it), so the
    FV solution converges at second order and the wall flux balances the source volume.
    """
    from splitgel.transport import MeshView
    from splitgel.transport.operator import FVOperator

    ri, ro = 1.0, 2.0
    errs = []
    for n_r, n_t in ((4, 24), (8, 48)):
        view = MeshView(annulus(ri, ro, 0.2, [n_r, n_t, 1]))
        op = FVOperator(view, ["inner", "outer"], 0.0)
        K = np.eye(3)[:, :, None] * np.ones(view.ncells)
        u, _ = op.solve(K, np.zeros(view.ncells), np.ones(view.ncells))
        c = np.asarray(view.fv.cellCenters)
        r = np.hypot(c[0], c[1])
        exact = (ri**2 - r**2) / 4 + (ro**2 - ri**2) / (4 * np.log(ro / ri)) * np.log(r / ri)
        errs.append(np.max(np.abs(u - exact)))
        np.testing.assert_allclose(-op.inflow(K, u), view.cell_measure.sum(), rtol=1e-10)
        # no dependence on theta: the seam is a face like the others
        rings = np.round(r, 9)
        for rr in np.unique(rings):
            assert np.ptp(u[rings == rr]) < 1e-10
    assert np.log2(errs[0] / errs[1]) > 1.8


def test_fourier_recovers_a_synthetic_signal():
    rng = np.random.default_rng(3)
    theta = np.sort(np.mod(np.linspace(0, 2 * np.pi, 48, endpoint=False) + rng.uniform(-0.01, 0.01, 48), 2 * np.pi))
    u = 0.3 + 1.5 * np.cos(3 * (theta - 0.4)) + 0.2 * np.cos(8 * (theta - 0.1)) + 0.05 * np.sin(theta)
    amp, ph = modes.fourier(theta, u, 16)
    np.testing.assert_allclose(amp[[0, 1, 3, 8]], [0.3, 0.05, 1.5, 0.2], atol=1e-12)
    np.testing.assert_allclose(np.delete(amp, [0, 1, 3, 8]), 0, atol=1e-12)
    np.testing.assert_allclose(ph[3], 0.4, atol=1e-12)
    np.testing.assert_allclose(ph[8], 0.1, atol=1e-12)
    with pytest.raises(InputError, match="cannot resolve"):
        modes.fourier(theta[:30], u[:30], 16)


def test_dominant_transitions_and_drift():
    t = np.linspace(0, 100, 201)
    theta = np.linspace(0, 2 * np.pi, 48, endpoint=False)
    # no wave, then mode 3 growing, then mode 4 taking over at t = 60 and turning at 0.01 rad/unit
    a3 = np.clip((t - 10) / 20, 0, 1) * np.where(t < 60, 1.0, 0.2)
    a4 = np.where(t >= 60, 1.0, 0.0)
    rot = 0.01 * np.clip(t - 60, 0, None)
    u = 0.5 + a3[:, None] * np.cos(3 * theta) + a4[:, None] * np.cos(4 * (theta - 0.2 - rot[:, None]))
    amp, ph = modes.fourier(theta, u, 16)
    n = modes.dominant(amp, onset=0.05)
    assert n[0] == 0 and n[t == 50][0] == 3 and n[-1] == 4
    tr = modes.transitions(t, n)
    assert [(x.before, x.after) for x in tr] == [(0, 3), (3, 4)]
    assert tr[0].t == t[a3 >= 0.05][0] and tr[1].t == 60.0
    late = t >= 60
    angle, rate = modes.phase_drift(t[late], ph[late, 4], 4)
    np.testing.assert_allclose(rate, 0.01, rtol=1e-9)
    np.testing.assert_allclose(angle[-1], 0.4, rtol=1e-9)  # 40 time units at 0.01
    # a crest jump of a whole wavelength is unwrapped, not a turn
    jumped = np.mod(0.1 + 0.05 * np.arange(60), np.pi / 2)
    angle, rate = modes.phase_drift(np.arange(60.0), jumped, 4)
    np.testing.assert_allclose(rate, 0.05, rtol=1e-9)
    # flicker between two modes is not a transition when a hold is asked
    flick = np.array([3, 3, 4, 3, 3, 4, 4, 4])
    assert [(x.before, x.after) for x in modes.transitions(np.arange(8.0), flick, hold=2)] == [(3, 4)]


def test_edge_nodes_and_csv(tmp_path):
    m = annulus(50, 75, 5, [2, 24, 2])
    idx, theta = modes.edge_nodes(m.p.T, 75.0, 5.0, tol=0.1)
    assert idx.size == 24 and np.all(np.diff(theta) > 0)
    np.testing.assert_allclose(np.hypot(*m.p[:2, idx]), 75.0)
    with pytest.raises(InputError, match="no nodes"):
        modes.edge_nodes(m.p.T, 80.0, 5.0, tol=0.1)
    amp = np.arange(6.0).reshape(2, 3)
    modes.write_csv(tmp_path / "modes.csv", [0.0, 1.0], [0.0, 0.1], amp, [0, 2])
    lines = (tmp_path / "modes.csv").read_text().splitlines()
    assert lines[0] == "t_s,tbar,A0,A1,A2,dominant" and lines[2].endswith(",2")


def test_annulus_scene_smoke(tmp_path):
    """A few steps of studies/annulus.toml on a coarse mesh: it runs, conserves solvent, and the
    rim analysis sees the plate thicken (n = 0, u_z > 0 on top) with no wave yet."""
    import fig14_15_annulus as study
    import splitgel

    sets = ["mesh.cells=[1, 12, 1]", "time.end=0.02", "output.every=1", "output.figures=false"]
    r = splitgel.run(study.SCENE, out=tmp_path / "a", overrides=sets, quiet=True)
    assert r.status == "ok", r.summary["message"]
    # relative to the inflow so far, which is small this early (2e-5 measured at tbar 0.02; 1e-9 by tbar 5
    # in the full run): a transport that lost the seam or a face would be off by O(1)
    assert abs(r.summary["mass_error"]) < 1e-4
    res = study.analyse(r, tmp_path / "a")
    tbar, n = res.pop("_tbar"), res.pop("_n")
    assert res["edge_nodes"] == 12 and tbar.size == r.summary["steps"] + 1
    assert np.all(n == 0) and res["transitions"] == []
    amp = np.loadtxt(tmp_path / "a" / "modes.csv", delimiter=",", skiprows=1)
    assert amp.shape == (tbar.size, 2 + 6 + 1)  # 12 edge nodes resolve n = 0 ... 5
    # the top swells upward; the u_z the probes record is the same field the edge analysis reads
    a0 = amp[-1, 2]
    assert a0 > 0 and res["max_wave_amplitude"] < 0.5 * a0
    h = r.history
    assert h["rim0.uz"].iloc[-1] > 0
