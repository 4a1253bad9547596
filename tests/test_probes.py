"""Point values: the finite-element solution at a point, and the cell-field reconstructions.

References: fields the discretisations represent exactly (a quadratic displacement on
Q2 elements, a linear cell field away from closed boundaries), the bath value on bath
facets, each cell's quadrature mean, and the range of the values fitted.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from splitgel.material import Gel
from splitgel.mechanics import GelMechanics
from splitgel.mesh import box
from splitgel.mesh.reconstruct import PointReconstruction, QuadratureReconstruction

GEL = Gel(Nv=0.01)
ROOT = Path(__file__).resolve().parents[1]


def _centroids(mesh):
    return mesh.p[:, mesh.t].mean(axis=1)


def test_point_reconstruction_is_exact_for_a_linear_field_inside():
    mesh = box([1.0, 1.0, 1.0], 6)
    a, b = 0.3, np.array([1.0, -2.0, 0.5])
    v = a + b @ _centroids(mesh)
    pts = np.array([[0.41, 0.52, 0.47], [0.5, 0.5, 0.5]])   # inside an interior cell; a shared corner
    got = PointReconstruction(mesh, pts).values(v)
    assert got == pytest.approx(a + pts @ b, abs=1e-12)


def test_point_on_a_bath_facet_takes_the_bath_value_and_bounded_values_stay_in_range():
    mesh = box([1.0, 1.0, 1.0], 4)
    bath = mesh.boundaries["xmax"]
    rng = np.random.default_rng(3)
    v = rng.uniform(-1.0, 0.0, mesh.t.shape[1])
    pts = np.array([[1.0, 0.3, 0.6], [0.0, 0.0, 0.0], [0.9, 0.9, 0.1], [0.37, 0.61, 0.13]])
    rec = PointReconstruction(mesh, pts, bath)
    got = rec.values(v, 0.5, bounds=(v.min(), 0.5))
    assert got[0] == 0.5
    assert np.all(got[1:] >= v.min() - 1e-14) and np.all(got[1:] <= 0.5 + 1e-14)
    # unbounded (mu) too: a point value is held to the local range, also toward a closed corner
    free = rec.values(v, 0.5)
    assert free[0] == 0.5 and free[3] == pytest.approx(got[3], abs=1e-14)
    assert np.all(free[1:] >= v.min() - 1e-14) and np.all(free[1:] <= 0.5 + 1e-14)
    # a symmetry corner of a field falling outward, as a temperature: not above its bounds
    v2 = -np.sum(_centroids(mesh) ** 2, axis=0)
    corner = PointReconstruction(mesh, np.zeros((1, 3))).values(v2, bounds=(v2.min(), v2.max()))[0]
    assert corner <= v2.max() + 1e-14


@pytest.mark.parametrize("n", [4, 8])
def test_a_symmetric_extremum_at_a_closed_corner_is_not_flattened(n):
    """v = -|x|^2 on [0, 1]^3 with closed (symmetry) faces at 0: the corner cell is the field's
    maximum.  A range limiter flattens it (error 1.36 h^2 at its far quadrature point); the
    reconstruction keeps its exact centre gradient, so the error is the curvature's,
    0.25 h^2.  A probe at the corner (a vertex) keeps the cell mean (no extrapolation there)."""
    mech = GelMechanics(box([1.0, 1.0, 1.0], n), GEL, F0=2.0, order=2)
    xq = np.asarray(mech.sbasis.global_coordinates())
    dx = mech.sbasis.dx
    bath = np.concatenate([mech.mesh.boundaries[f] for f in ("xmax", "ymax", "zmax")])
    rec = QuadratureReconstruction(mech.mesh, xq, dx, bath)
    exact = -np.sum(xq ** 2, axis=0)
    v = (exact * dx).sum(1) / dx.sum(1)
    h = 1.0 / n
    c = int(np.argmax(v))
    q = rec.values(v, -3.0)
    assert np.max(np.abs(q[c] - exact[c])) < 0.3 * h ** 2
    assert (q[c] * dx[c]).sum() / dx[c].sum() == pytest.approx(v[c], abs=1e-14)
    corner = PointReconstruction(mech.mesh, np.zeros((1, 3)), bath).values(v, -3.0)[0]
    assert corner == pytest.approx(v[c], abs=1e-14)
    # bounded to the cell values' range (a temperature), the corner cell keeps its mean
    qb = rec.values(v, -3.0, bounds=(-3.0, v.max()))
    assert qb[c].max() <= v.max() + 1e-14
    assert np.max(np.abs(qb[c] - exact[c])) > 1.3 * h ** 2  # flattened, as a range limiter does


def test_quadrature_reconstruction_keeps_cell_means_and_is_exact_for_linear_fields():
    mech = GelMechanics(box([1.0, 1.0, 1.0], 4), GEL, F0=2.0, order=2)
    xq = np.asarray(mech.sbasis.global_coordinates())
    rec = QuadratureReconstruction(mech.mesh, xq, mech.sbasis.dx, mech.mesh.boundaries["xmax"])
    rng = np.random.default_rng(1)
    v = rng.uniform(-1.0, 0.0, mech.nel)
    q = rec.values(v, 0.0)
    dx = mech.sbasis.dx
    assert np.allclose((q * dx).sum(1) / dx.sum(1), v, rtol=0, atol=1e-13)   # mean kept, limited or not
    b = np.array([0.2, -0.1, 0.3])
    lin = b @ (np.einsum("icq,cq->ic", xq, dx) / dx.sum(1))
    ql = rec.values(lin, 0.0)
    inner = np.flatnonzero(np.all((_centroids(mech.mesh) > 0.25) & (_centroids(mech.mesh) < 0.75), axis=0))
    assert np.allclose(ql[inner], np.einsum("i,icq->cq", b, xq)[inner], atol=1e-12)


@pytest.mark.parametrize("order", [1, 2])
def test_fe_point_values_of_an_exactly_represented_displacement(order):
    mech = GelMechanics(box([1.0, 1.0, 1.0], 2), GEL, F0=[2.0, 2.0, 2.5], order=order)
    x = mech.sbasis.doflocs
    c = 0.1 if order == 2 else 0.0
    # u = (0.05 y + c x^2, 0.02 z, -0.03 x): F' = I + grad u, F = F' F0
    disp = np.stack([0.05 * x[1] + c * x[0] ** 2, 0.02 * x[2], -0.03 * x[0]], axis=1).ravel()
    pts = np.array([[0.3, 0.7, 0.2], [0.5, 0.5, 0.5], [1.0, 0.0, 1.0]])  # inside, shared corner, outer corner
    at = mech.point_values(pts)
    for p, J in zip(pts, at.J(disp)):
        Fp = np.eye(3) + np.array([[2 * c * p[0], 0.05, 0.0], [0.0, 0.0, 0.02], [-0.03, 0.0, 0.0]])
        assert J == pytest.approx(np.linalg.det(Fp @ np.diag([2.0, 2.0, 2.5])), rel=1e-12)
    u_pts = at.displacement(disp)
    assert u_pts[:, 0] == pytest.approx(0.05 * pts[:, 1] + c * pts[:, 0] ** 2, abs=1e-12)


@pytest.mark.parametrize("pull", [2.5, 0.48])
def test_a_probe_where_the_map_is_inverted_has_an_empty_stretch(pull):
    """J <= 0 at the point (a crease tip under penalty contact can overlap): no complex J^(1/3).
    0 < J <= 1 (pull 0.48: J' = 1 - 2 pull at the vertex): a stretch, an empty mises, and no
    numpy warning from the law's log(1 - 1/J)."""
    import json
    import warnings

    import numpy as np

    from splitgel.run.checkpoint import json_clean
    from splitgel.run.probes import Probes
    from splitgel.run.static import build_static
    from splitgel.scene.loader import resolve

    scene = resolve({"scene": {"physics": ["mechanics"], "kind": "plane_strain"},
                     "mesh": {"shape": "layer", "size": [1.0, 1.0], "cells": [1, 1], "element": "quad"},
                     "bc": {"bottom": "fixed"}, "initial": {"T": 300.0, "stretch": "free"},
                     "load": {"T": [300.0]}})
    built = build_static(scene)
    mech = built["mech"]
    probes = Probes({"tip": np.array([1.0, 1.0]), "base": np.array([0.0, 0.0])}, built["mesh"], mech, (),
                    "plane_strain")
    u = np.zeros(mech.ndofs)
    x = mech.sbasis.doflocs
    top_right = np.flatnonzero((np.abs(x[0] - 1.0) < 1e-12) & (np.abs(x[1] - 1.0) < 1e-12))[0]
    u[2 * top_right] = -pull  # 2.5: the top-right vertex pulled past the opposite corner
    u[2 * top_right + 1] = -pull
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        vals = probes.values(u, 0.0, 300.0, with_mu=False, with_T=False)
    if pull > 1:
        assert vals["tip"]["J"] <= 0 and vals["tip"]["stretch"] is None
    else:
        assert 0 < vals["tip"]["J"] <= 1 and vals["tip"]["stretch"] == pytest.approx(vals["tip"]["J"] ** (1 / 3))
    assert vals["tip"]["mises"] is None
    assert vals["base"]["stretch"] is not None and vals["base"]["J"] > 0
    json.dumps(json_clean(vals))  # the summary can be written


def test_heat_probe_at_the_symmetry_corner_keeps_to_its_cell_and_the_initial_temperature():
    """Cooling from 303 K: the centre of the cube (corner D of the eighth) reads its cell's value,
    the hottest, never above 303 K (a vertex is not extrapolated to).  The probes pass the
    temperature's range as (lo, hi); a swapped pair is refused."""
    import splitgel
    from splitgel.run.transient import TransientRun

    scene = splitgel.load_scene(ROOT / "studies" / "cube_heat_only.toml", {"mesh.cells": [4, 4, 4],
                                                                          "time.end": 0.02})
    rows = []
    for _t, s in splitgel.simulate(scene):
        rows.append((s.T[0], s.T.max(), s.probes["D"]["T"]))
    cell, hottest, point = np.array(rows[1:]).T
    assert np.any(cell < 303.0 - 1e-3)
    assert np.allclose(point, cell, rtol=0, atol=1e-12) and np.allclose(cell, hottest, rtol=0, atol=1e-12)
    tr = TransientRun(scene.setup)
    assert tr.probes.T_range == (283.0, 303.0)
    with pytest.raises(ValueError, match="lo <= hi"):
        tr.probes.cells_at.values(np.full(tr.ncells, 290.0) - np.arange(tr.ncells) * 1e-3, 283.0, (303.0, 283.0))
