"""The dry disk as a 3-D quarter of gmsh hexes (validation/disk_quarter_3d.py), small checks.

The full comparison with the r-z run (to equilibrium, about 40 s) is the validation case;
here: the O-grid mesh's named faces are where they must be (the curved blocks' interface is
not part of ``outer``: it once was, and the solvent ledger then missed 1.7 %), its volume is
the quarter disk's less the chords' known deficit, and the first swelling of the quarter
agrees with the r-z section's and conserves solvent.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("gmsh")

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "validation"))

import disk_quarter_3d as D  # noqa: E402
import splitgel  # noqa: E402
from splitgel.mesh import load  # noqa: E402


@pytest.fixture(scope="module")
def quarter(tmp_path_factory):
    path = tmp_path_factory.mktemp("q") / "quarter.msh"
    n = D.quarter_disk_hexes(path, core=4, ring=6, layers=4)
    return path, n


def test_quarter_mesh_faces_and_volume(quarter):
    path, n = quarter
    m = load(path)
    assert n == (4 * 4 + 2 * 4 * 6) * 4 == m.t.shape[1]
    centres = {k: m.p[:, m.facets[:, f]].mean(axis=1) for k, f in m.boundaries.items()}
    # the outer face: 8 arc cells x 4 layers, every facet's corners on the circle
    assert len(m.boundaries["outer"]) == 32
    corners = m.p[:, m.facets[:, m.boundaries["outer"]]]
    assert np.allclose(np.hypot(corners[0], corners[1]), D.RADIUS, rtol=1e-9)
    assert np.allclose(centres["xmin"][0], 0) and np.allclose(centres["ymin"][1], 0)
    assert np.allclose(centres["top"][2], D.HALF) and np.allclose(centres["bottom"][2], 0)
    # volume: the 8 chords of the arc cut 8 segments of R^2/2 (a - sin a), a = pi/16
    import skfem

    basis = skfem.Basis(m, skfem.ElementHex1())
    vol = float(skfem.Functional(lambda w: 1.0 + 0 * w.x[0]).assemble(basis))
    a = math.pi / 16
    exact = (math.pi * D.RADIUS**2 / 4 - 8 * 0.5 * D.RADIUS**2 * (a - math.sin(a))) * D.HALF
    assert vol == pytest.approx(exact, rel=1e-10)


def test_quarter_first_swelling_matches_rz(quarter, tmp_path):
    """To tbar = 1: the uptake of the 3-D quarter and of the r-z section within 6 %, the ledger closed.

    Measured at tbar = 2: uptake 0.683 (3-D) against 0.655 (r-z), +4.3 %: both coarse meshes are far
    from converged this early (the r-z 10 x 4 t50 is 10 % from its 80 x 32 value, docs/fig6.md),
    and the gap closes later (t50 -1.75 %, t90 -0.72 % in the validation case).
    """
    path, _ = quarter
    common = ["output.xdmf=false", "output.figures=false", "output.checkpoint_every=0", "output.probes={}",
              "time.end=1.0", "time.iterations=60"]
    rz = splitgel.run(splitgel.load_scene(D.SCENE, ["mesh.cells=[10, 4]"] + common), out=tmp_path / "rz",
                      quiet=True)
    q_sets = ['scene.kind="3d"', 'mesh.shape="file"', f'mesh.file="{path}"', 'mesh.element="hex"',
              'bath.faces=["outer", "top"]', 'bc.xmin="symmetry"', 'bc.ymin="symmetry"']
    q = splitgel.run(splitgel.load_scene(D.SCENE, q_sets + common), out=tmp_path / "q", quiet=True)
    for r in (rz, q):
        assert r.summary["status"] == "ok"
        assert abs(r.summary["mass_error"]) < 1e-8
    v_rz, v_q = rz.summary["final"]["volume_ratio_dry"], q.summary["final"]["volume_ratio_dry"]
    assert v_rz > 1.3  # it has swollen well beyond the dry state
    assert (v_q - 1) == pytest.approx(v_rz - 1, rel=0.06)
