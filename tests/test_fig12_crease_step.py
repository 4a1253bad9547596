"""Fig. 12 (studies/fig12_crease_step.py): the log strain, and the step's strain concentration on a coarse cell.

Independent checks: ``log_strain`` of a homogeneous stretch is ``ln`` of the stretch;
far from the step the gel rises like the analytic flat bonded layer (docs/model.md
section 5, solved by splitgel.equilibrium); the lateral compression peaks at the free
surface over the step, next to its edge.
"""

import numpy as np
import pytest

import fig12_crease_step as fig12
from splitgel.material.params import Gel
from splitgel.mechanics import GelMechanics
from splitgel.mesh import layer
from splitgel.run.frames import log_strain


def test_log_strain_of_a_homogeneous_stretch():
    mech = GelMechanics(layer(2.0, 1.0, [2, 2], kind="quad"), Gel(Nv=0.01), F0=2.0, kind="plane_strain", order=2)
    X = mech.sbasis.doflocs
    u = np.column_stack([(1.3 - 1.0) * X[0], (0.8 - 1.0) * X[1] + 0.1 * X[0]]).ravel()  # stretch + shear
    E = log_strain(mech, u).reshape(-1, 3, 3)
    # F' = [[1.3, 0], [0.1, 0.8]]: E = 1/2 ln(F'^T F'), from an independent eigen-decomposition
    F = np.array([[1.3, 0.0], [0.1, 0.8]])
    lam, vec = np.linalg.eigh(F.T @ F)
    ref = vec @ np.diag(0.5 * np.log(lam)) @ vec.T
    assert np.allclose(E[:, :2, :2], ref, atol=1e-12)
    assert np.allclose(E[:, 2, :], 0.0) and np.allclose(E[:, :, 2], 0.0)


@pytest.fixture(scope="module")
def coarse(tmp_path_factory):
    pytest.importorskip("gmsh")
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(fig12.__file__).resolve().parents[1] / "docs" / "examples"))
    from gmsh_crease_step import crease_step

    msh = tmp_path_factory.mktemp("step") / "step.msh"
    crease_step(msh, size=0.25, upper_cells=6, lower_cells=3)
    return fig12.step_path(fig12.SMALL[:2] + ["load.T=[300.0, 295.0, 290.0]", f"mesh.file='{msh}'"])


def test_the_step_concentrates_lateral_compression_at_the_surface(coarse):
    rows = coarse["rows"]
    assert coarse["status"] == "ok", coarse["message"]
    assert np.allclose(coarse["snaps"]["initial"]["exx"], 0.0, atol=1e-12)
    for r in rows:
        # the thick gel one thickness away from the step rises like the flat layer (within 5 %)
        assert r["h_left_ratio"] == pytest.approx(r["flat_ratio"], rel=0.05)
        # compression peaks over the step, within 1.5 of its edge, in the top cells
        assert 4.0 < r["exx_min_x"] < 5.5 and r["exx_min_y"] > 3.5
        assert r["exx_min"] < 0 and r["creases"] == 0
    # and grows as the gel cools
    assert rows[-1]["exx_min"] < rows[0]["exx_min"] < 0
