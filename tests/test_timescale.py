"""The timescale comparison's pieces: embedded scenes and the swelling-time criterion."""

from pathlib import Path

import numpy as np
import pytest

from splitgel.timescale import RUNS, embedded_scene, swelling_time

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("name", [n for _, n in RUNS])
def test_the_demo_reads_the_studies_scenes(name):
    """The demo's scenes are studies/<name>, the one copy, with the demo's overrides on top."""
    from splitgel.scene import load_scene

    sets = ["mesh.cells=[2, 2, 2]", "mesh.order=1"]
    assert embedded_scene(name, sets) == load_scene(ROOT / "studies" / name, sets)
    assert embedded_scene(name, sets)["mesh"]["cells"] == [2, 2, 2]


def test_swelling_time_interpolates_the_tolerance_crossing():
    t = np.linspace(0, 10, 1001)
    s = 3.0 - np.exp(-t)  # from 2 towards 3
    assert swelling_time(t, s, 2.0, 3.0, tol=0.01) == pytest.approx(np.log(100), abs=1e-4)
    assert swelling_time(t[:100], s[:100], 2.0, 3.0, tol=0.01) is None


def test_boundary_faces_of_a_hex_grid():
    """An n^3 grid has 6 n^2 boundary quads (what the Figs. 7-8 snapshots draw)."""
    import skfem
    from skfem.io.meshio import to_meshio

    from splitgel.snapshots import boundary_quads

    m = to_meshio(skfem.MeshHex.init_tensor(*[np.linspace(0, 1, 4)] * 3))
    quads = boundary_quads(m.cells[0].data)
    assert len(quads) == 6 * 9
    pts = m.points[quads]  # every boundary quad lies in one coordinate plane x_i in {0, 1}
    assert all(np.any([np.allclose(q[:, i], q[0, i]) and q[0, i] in (0.0, 1.0) for i in range(3)]) for q in pts)


def test_snapshot_figure_from_a_run(tmp_path):
    from splitgel.cli import main
    from splitgel.snapshots import snapshot_figure

    assert main(["run", str(ROOT / "studies" / "cube_method2.toml"), "--out", str(tmp_path), "--quiet",
                 "--set", "mesh.cells=[2, 2, 2]", "--set", "mesh.order=1", "--set", "time.end=0.01"]) == 0
    times = snapshot_figure(tmp_path / "fields.xdmf", tmp_path / "snap.png")
    assert (tmp_path / "snap.png").stat().st_size > 1000 and times == sorted(times)
