"""The holey film (Fig. 13): the hole-shape measurement on analytic shapes, and the scene's cell.

The pattern itself (mutually perpendicular slits, or not) is checked by ``validation/holey_film.py``
(minutes); here: the measurement (ellipses, regular polygons, mirror completion, the pattern
criterion) and a few steps of the shipped scene on the coarse mesh, whose symmetric state must
keep the four holes alike.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from splitgel.analysis.holes import (
    HoleShape,
    area_moments,
    corner_holes,
    full_rim,
    hole_shape,
    perpendicular_pattern,
    rim_nodes,
    shapes_at,
)

ROOT = Path(__file__).resolve().parents[1]


def ellipse(a, b, angle_deg, centre=(0.0, 0.0), n=400):
    t = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    c, s = math.cos(math.radians(angle_deg)), math.sin(math.radians(angle_deg))
    x, y = a * np.cos(t), b * np.sin(t)
    return np.column_stack([c * x - s * y + centre[0], s * x + c * y + centre[1]])


@pytest.mark.parametrize("a, b, angle", [(2.0, 0.5, 30.0), (1.3, 0.4, 100.0), (0.7, 0.69, 0.0), (3.0, 0.1, 135.0)])
def test_ellipse_aspect_angle_axes_area_opening(a, b, angle):
    s = hole_shape(ellipse(a, b, angle, centre=(0.3, -0.2)))
    # a 400-gon inscribed in the ellipse: area and moments low by (pi/n)^2-type amounts (~1e-4)
    assert s.aspect == pytest.approx(a / b, rel=1e-9)
    assert s.a == pytest.approx(a, rel=1e-4) and s.b == pytest.approx(b, rel=1e-4)
    assert s.area == pytest.approx(math.pi * a * b, rel=1e-4)
    assert s.centroid == pytest.approx((0.3, -0.2), abs=1e-12)
    if a / b > 1.05:
        d = abs(s.angle - angle) % 180.0
        assert min(d, 180.0 - d) < 1e-6
    # the smallest width over the central half of an ellipse: at s = a/2, 2 b sqrt(1 - 1/4)
    assert s.opening == pytest.approx(math.sqrt(3.0) * b, rel=1e-3)


def test_clockwise_polygon_gives_the_same_moments():
    p = ellipse(2.0, 0.7, 20.0)
    a1, c1, s1 = area_moments(p)
    a2, c2, s2 = area_moments(p[::-1])
    assert a1 == pytest.approx(a2) and np.allclose(c1, c2) and np.allclose(s1, s2)


def test_rectangle_moments_exact():
    # a 4 x 1 rectangle: S = A/12 diag(16, 1), equivalent ellipse a/b = 4, a = 2 sqrt(16/12)
    p = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 1.0], [0.0, 1.0]]) + [1.0, 2.0]
    area, c, S = area_moments(p)
    assert area == pytest.approx(4.0) and c == pytest.approx([3.0, 2.5])
    assert S == pytest.approx(np.diag([4.0 * 16.0 / 12.0, 4.0 / 12.0]))
    s = hole_shape(p)
    assert s.aspect == pytest.approx(4.0) and s.angle == pytest.approx(0.0, abs=1e-9)
    assert s.opening == pytest.approx(1.0)


def test_quarter_rim_mirrored_is_the_whole_ellipse():
    t = np.linspace(0.0, 0.5 * np.pi, 26)
    quarter = np.column_stack([5.0 - 0.4 * np.cos(t), 1.6 * np.sin(t)])   # a quarter at the corner (5, 0)
    rim = full_rim(quarter, (5.0, 0.0))
    assert len(rim) == 4 * 25   # the points on the mirror planes are not doubled
    s = hole_shape(rim)
    whole = hole_shape(ellipse(1.6, 0.4, 90.0, n=100))
    assert s.aspect == pytest.approx(whole.aspect, rel=1e-12) and s.angle == pytest.approx(90.0)
    assert s.area == pytest.approx(whole.area, rel=1e-12)


def test_pattern_criterion():
    _, pairs = corner_holes(3.0)

    def hs(aspect, angle):
        return HoleShape(aspect=aspect, angle=angle, a=aspect, b=1.0, area=1.0, opening=1.0, centroid=(0, 0))

    diamond = [hs(2.0, 0.0), hs(2.0, 90.0), hs(2.0, 88.0), hs(1.8, 179.0)]
    assert perpendicular_pattern(diamond, pairs)
    assert not perpendicular_pattern([hs(2.0, 0.0)] * 4, pairs)                       # all parallel
    assert not perpendicular_pattern([hs(1.4, 0.0), hs(2.0, 90.0), hs(2.0, 90.0), hs(2.0, 0.0)], pairs)
    assert not perpendicular_pattern([hs(2.0, 0.0), hs(2.0, 70.0), hs(2.0, 90.0), hs(2.0, 0.0)], pairs)
    assert perpendicular_pattern([hs(2.0, 10.0), hs(2.0, 95.0), hs(2.0, 95.0), hs(2.0, 10.0)], pairs)
    # the study asks for it at each height and at both: the top face's slits with mid-thickness
    # lagging (two holes at 1.3, as on the 5 x 5 x 2 mesh at 283 K) are the top's pattern only
    import sys

    sys.path.insert(0, str(ROOT / "studies"))
    import fig13_holey_film as study

    lagging = [hs(1.37, 0.0), hs(1.29, 90.0), hs(1.87, 90.0), hs(1.77, 0.0)]
    row = study._row(1.0, {"top": diamond, "mid": lagging})
    assert (row["pattern.top"], row["pattern.mid"], row["pattern"]) == (1, 0, 0)
    assert study.pattern({"top": diamond, "mid": lagging}, ("top",))
    assert study._row(1.0, {"top": diamond, "mid": diamond})["pattern"] == 1


def test_shipped_coarse_cell_rims_are_regular_polygons():
    """The structured cell's rims: 2 x arc + 1 nodes per quarter at each height; mirrored, the
    regular 16-gon of radius 1 (area 8 sin(pi/8) x 2 = 16/2 sin(2 pi/16))."""
    from splitgel.mesh import load

    mesh = load(ROOT / "studies" / "holey_film_coarse.msh")
    p = mesh.p.T
    centres, _ = corner_holes(3.0)
    for z in (1.0, 0.5, 0.0):
        for c in centres:
            assert len(rim_nodes(p, c, 1.0, z)) == 5
    for s in shapes_at(p, np.zeros_like(p), centres, 1.0, 1.0):
        assert s.aspect == pytest.approx(1.0, abs=1e-9)
        assert s.area == pytest.approx(8.0 * math.sin(2.0 * math.pi / 16.0), rel=1e-9)
    assert mesh.t.shape[1] == 64 and sorted(mesh.boundaries) == ["bottom", "holes", "top", "xmax", "xmin",
                                                                  "ymax", "ymin"]


def test_coarse_scene_few_steps_keeps_the_symmetric_holes_alike(tmp_path):
    """No seed, a symmetric mesh: every hole shrinks the same (mirror completion and the cell's
    symmetry), and the rim moves inwards as the top and walls swell."""
    import splitgel
    from splitgel.run.setup import build_mesh

    scene = splitgel.load_scene(ROOT / "studies" / "holey_film.toml",
                                ['mesh.file="holey_film_coarse.msh"', 'imperfection.kind="none"', "time.end=0.05",
                                 "output.xdmf=false", "output.figures=false", "output.checkpoint_every=0",
                                 "stability.monitor=false"])
    p = build_mesh(scene).p.T
    centres, _ = corner_holes(3.0)
    last = None
    for _, st in splitgel.simulate(scene):
        last = st
    shapes = shapes_at(p, last.u, centres, 1.0, 1.0)
    areas = [s.area for s in shapes]
    assert max(areas) - min(areas) < 1e-6 * areas[0]
    assert all(abs(s.aspect - 1.0) < 1e-6 for s in shapes)
    assert areas[0] < 8.0 * math.sin(2.0 * math.pi / 16.0) * (1.0 - 1e-3)   # the holes close


def test_coarse_film_below_its_onset_forms_the_diamond_pattern(tmp_path):
    """The coarse cell at 275 K (below its drained onset, 278.6 K) with the scene's dashpot
    (``time.viscosity``): the quasi-static run stalled at tbar 31.9 (docs/holey_film.md); with
    it the holes pass the snap and turn into mutually perpendicular slits, the diamond's
    orientations ((0,0) and (3,3) along x, (3,0) and (0,3) along y) at both heights."""
    import sys

    import splitgel

    sys.path.insert(0, str(ROOT / "studies"))
    import fig13_holey_film as study

    scene = splitgel.load_scene(study.SCENE, ['mesh.file="holey_film_coarse.msh"', "bath.T=275.0", "time.end=40.0",
                                              "output.xdmf=false", "output.figures=false",
                                              "stability.monitor=false"])
    res = study.run_film(scene, tmp_path / "film")
    assert res["status"] == "ok" and res["t_contact"] is None
    assert res["t_pattern"] is not None and 36.0 < res["t_pattern"] < 40.0
    assert res["t_pattern_top"] is not None and res["t_pattern_top"] <= res["t_pattern"]
    f = res["final"]
    for h in ("top", "mid"):
        assert min(f[f"{h}{i}.aspect"] for i in range(4)) > 1.5
        assert [f[f"{h}{i}.angle"] for i in range(4)] == pytest.approx([0.0, 90.0, 90.0, 0.0], abs=15.0)
    assert splitgel.Run(tmp_path / "film").summary["mass_error"] < 1e-8


def _canned_onset(tc):
    def onset(mesh, out, temps=None, sets=()):
        return {"mesh": mesh, "hexes": 1, "T_c": tc[mesh], "T_stop": None, "onset": tc[mesh],
                "lambda_min": {}, "wall_time_s": 1.0, "status": "ok"}
    return onset


def _canned_film(top, both, loss):
    def film(study, mesh, out, *sets):
        below = any(s.startswith("bath.T=") for s in sets)
        aspects = {f"{h}{i}.aspect": 2.0 if (below or top[mesh]) else 1.02 for h in ("top", "mid") for i in range(4)}
        t_top = 40.0 if (below or top[mesh]) else None
        return {"t_pattern": 41.0 if (below or both[mesh]) else None, "t_pattern_top": t_top, "t_contact": None,
                "t_end": 60.0, "steps": 10, "wall_time_s": 1.0, "status": "ok", "message": "", "final": aspects,
                "mesh": mesh,
                "losses": [{"event": "loss", "from": 30.0, "tbar": loss}] if (below or top[mesh]) else [],
                "first_loss": (30.0, loss) if (below or top[mesh]) else None}
    return film


@pytest.mark.parametrize("shipped_top, passed", [(True, True), (False, False)])
def test_validation_asks_each_mesh_for_what_its_own_onset_implies(monkeypatch, tmp_path, shipped_top, passed):
    """validate holey_film (full) on canned runs: a 283 K transient must form no slits on a mesh whose
    onset lies below 283 K and the top face's pattern, after the first loss, on one whose onset lies
    above it; the onsets must rise by less each time."""
    import sys

    sys.path.insert(0, str(ROOT / "validation"))
    sys.path.insert(0, str(ROOT / "studies"))
    import fig13_holey_film as study
    import holey_film as case

    tc = {"coarse": 278.64, "medium": 281.79, "fine": 285.48, "shipped": 286.49}
    monkeypatch.setattr(study, "drained_onset", _canned_onset(tc))
    monkeypatch.setattr(case, "_film", _canned_film({"coarse": False, "medium": False, "shipped": shipped_top},
                                                    {"coarse": False, "medium": False, "shipped": False}, 31.0))
    report = case.run(tmp_path, quick=False)
    assert report.passed is passed
    rows = [r for r in report.rows if r["series"] == "transient 283 K"]
    assert [r["mesh"] for r in rows] == ["coarse", "medium", "shipped"]
    # onsets that stop converging fail the case
    tc["shipped"] = 290.0
    assert case.run(tmp_path, quick=False).passed is False
