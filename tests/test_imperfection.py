"""Geometric imperfections (``imperfection.*``): offsets checked against their definitions."""

import json
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sla

from splitgel import mesh as meshes
from splitgel.cli import main
from splitgel.mesh import imperfection as imp
from splitgel.run.setup import build_mesh
from splitgel.scene.loader import resolve

ROOT = Path(__file__).resolve().parents[1]


def _layer_scene(**imperfection):
    return resolve({"scene": {"kind": "plane_strain"}, "mesh": {"shape": "layer", "size": [4.0, 1.0],
                                                               "cells": [8, 4], "element": "quad"},
                    "bc": {"bottom": "fixed", "left": "symmetry", "right": "symmetry"},
                    "initial": {"T": 297.0, "stretch": "layer", "lam0": 1.5},
                    "load": {"T": [297.0, 296.0]}, "imperfection": imperfection})


def test_facet_normals_of_a_box_are_the_outward_axes():
    m = meshes.box([1.0, 2.0, 3.0], [2, 3, 2])
    want = {"xmin": [-1, 0, 0], "xmax": [1, 0, 0], "ymin": [0, -1, 0], "ymax": [0, 1, 0], "zmin": [0, 0, -1],
            "zmax": [0, 0, 1]}
    for name, n in want.items():
        got = imp.facet_normals(m, m.boundaries[name])
        assert np.allclose(got, np.array(n, float)[:, None], atol=1e-14), name


def test_surface_cosine_moves_the_top_along_its_normal_and_decays_with_depth():
    scene = _layer_scene(kind="surface", amplitude=0.01, faces=["top"], wavelength=8.0, depth=0.5)
    perfect = meshes.layer(4.0, 1.0, [8, 4], kind="quad")
    m = build_mesh(scene)
    d = m.p - perfect.p
    x, y = perfect.p
    top = np.isclose(y, 1.0)
    assert np.allclose(d[1, top], 0.01 * np.cos(2 * np.pi * x[top] / 8.0), atol=1e-15)
    assert np.all(d[0] == 0.0)  # the normal of a flat top is vertical; the symmetry sides keep x
    # a node 0.25 below the top moves by half its column's offset; 0.5 and deeper not at all
    mid = np.isclose(y, 0.75)
    assert np.allclose(d[1, mid], 0.5 * 0.01 * np.cos(2 * np.pi * x[mid] / 8.0), atol=1e-15)
    assert np.all(d[:, y <= 0.5 + 1e-12] == 0.0)


def test_random_offsets_are_seeded_bounded_and_keep_symmetry_planes():
    scene = _layer_scene(kind="random", amplitude=0.02, seed=7)
    a, b = build_mesh(scene).p, build_mesh(scene).p
    assert np.array_equal(a, b)
    perfect = meshes.layer(4.0, 1.0, [8, 4], kind="quad").p
    d = a - perfect
    assert 0.01 < np.max(np.abs(d)) <= 0.02
    on_sides = np.isclose(perfect[0], 0.0) | np.isclose(perfect[0], 4.0)
    assert np.all(d[0, on_sides] == 0.0) and np.any(d[1, on_sides] != 0.0)
    other = build_mesh(_layer_scene(kind="random", amplitude=0.02, seed=8)).p
    assert not np.array_equal(a, other)


def test_random_cosine_surface_is_the_same_on_every_mesh_even_at_the_ends_and_band_limited():
    # the surface (wavelength 0, shortest 0.5) sampled by two meshes is one function of x
    tops = []
    for cells in ([8, 4], [32, 4]):
        scene = _layer_scene(kind="surface", amplitude=0.01, faces=["top"], wavelength=0.0, shortest=0.5, seed=3)
        scene["mesh"]["cells"] = cells
        perfect = meshes.layer(4.0, 1.0, cells, kind="quad")
        d = build_mesh(scene).p - perfect.p
        top = np.isclose(perfect.p[1], 1.0)
        tops.append((perfect.p[0, top], d[1, top]))
        assert np.all(d[0] == 0.0) and np.all(d[:, ~top] == 0.0)
    (x8, f8), (x32, f32) = tops
    assert np.allclose(np.interp(x8, x32, f32), f8, atol=1e-15)  # the coarse nodes are fine-mesh nodes too
    series = lambda t: imp.random_cosine_series(t, (0.0, 4.0), 0.01, 0.5, seed=3)  # noqa: E731
    t = np.linspace(0.0, 4.0, 20001)
    f = series(t)
    assert np.isclose(np.max(np.abs(f)), 0.01, rtol=1e-4)
    h = 1e-3
    assert np.allclose(series(np.array([-h, 4.0 + h])), series(np.array([h, 4.0 - h])), atol=1e-15)  # even
    # no wavelength below 0.5: the cosine coefficients of k pi x / 4 vanish past k = 16
    from scipy.integrate import trapezoid

    coef = [trapezoid(f * np.cos(k * np.pi * t / 4.0), t) / 2.0 for k in range(1, 25)]
    assert max(abs(c) for c in coef[16:]) < 1e-9 < max(abs(c) for c in coef[:16])
    other = imp.random_cosine_series(t, (0.0, 4.0), 0.01, 0.5, seed=4)
    assert not np.allclose(other, f)


def test_a_random_surface_longer_than_its_surface_is_refused(tmp_path, capsys):
    code = main(["run", str(ROOT / "studies" / "crease_layer.toml"), "--out", str(tmp_path / "r"),
                 "--set", "imperfection.wavelength=0", "--set", "imperfection.shortest=9.0"])
    err = capsys.readouterr().err
    assert code == 2 and "imperfection.shortest" in err and "Traceback" not in err


def test_mode_moves_the_vertices_along_the_lowest_drained_eigenmode():
    """The offsets are the dense generalised eigenvector of (K, M) at the first load state, at the vertices."""
    from splitgel.mechanics.stability import mass_matrix
    from splitgel.run.static import build_static

    scene = _layer_scene(kind="mode", amplitude=1e-3)
    perfect_scene = _layer_scene()
    built = build_static(perfect_scene)
    mech = built["mech"]
    u = mech.solve(perfect_scene["initial"]["mu"], 297.0, None).u  # load.T[0] = 297 K: the mesh state
    K, M = mech.tangent(u, 0.0, 297.0), mass_matrix(mech)
    f = np.flatnonzero(mech.free)
    w, v = sla.eigh(K.toarray()[np.ix_(f, f)], M.toarray()[np.ix_(f, f)], subset_by_index=[0, 0])
    phi = np.zeros(mech.ndofs)
    phi[f] = v[:, 0]
    d = build_mesh(scene).p - built["mesh"].p
    want = np.array([phi[mech.basis.nodal_dofs[k]] for k in range(2)])
    want *= 1e-3 / np.max(np.abs(want))
    # the eigenvector's sign is arbitrary: the imperfection fixes it (its largest offset positive)
    want *= np.sign(want.flat[int(np.argmax(np.abs(want)))])
    assert np.max(np.abs(d - want)) < 1e-8 and np.max(d) == pytest.approx(1e-3)


def test_an_imperfection_that_inverts_cells_is_refused():
    scene = _layer_scene(kind="random", amplitude=0.6, seed=1)
    with pytest.raises(Exception, match="invert"):
        build_mesh(scene)


@pytest.mark.parametrize("override, words", [
    ("imperfection.kind='bump'", "imperfection.kind"),
    ("imperfection.kind='random'", "amplitude > 0"),
    ("imperfection.amplitude=-1", "imperfection.amplitude"),
    ("imperfection.axis=3", "imperfection.axis"),
    ("imperfection.shortest=-0.5", "imperfection.shortest"),
    ("stability.on_loss='jump'", "stability.on_loss"),
])
def test_bad_imperfection_keys_are_one_line_and_exit_2(tmp_path, capsys, override, words):
    code = main(["run", str(ROOT / "studies" / "uniaxial_lam0_2.toml"), "--out", str(tmp_path / "r"),
                 "--set", override])
    err = capsys.readouterr().err
    assert code == 2 and words in err and "Traceback" not in err


def test_a_static_run_records_its_imperfection(tmp_path):
    code = main(["run", str(ROOT / "studies" / "uniaxial_lam0_2.toml"), "--out", str(tmp_path), "--quiet",
                 "--set", "imperfection.kind='random'", "--set", "imperfection.amplitude=1e-4",
                 "--set", "load.T=[303.0, 303.5]", "--set", "output.xdmf=false", "--set", "output.figures=false"])
    assert code == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["resolved"]["imperfection"]["kind"] == "random" and s["resolved"]["imperfection"]["amplitude"] == 1e-4
