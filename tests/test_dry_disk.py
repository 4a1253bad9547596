"""The dry disk of Fig. 6 (axisymmetric, method 1) from the dry state to its analytic end state.

A coarse r-z mesh of ``studies/dry_disk_B03.toml``: the end state is homogeneous whatever the
mesh, so it must be the analytic free swelling at 297 K, mu = 0 (docs/model.md section 5),
independently computed by :func:`splitgel.equilibrium.free_swelling`.  The history's dry
ratios must follow from its volume_ratio and the phase densities, and solvent is conserved.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import splitgel
from splitgel.equilibrium import free_swelling
from splitgel.material.thermal import WATER_AND_PNIPAM
from splitgel.scene import gel_of

SCENE = Path(__file__).resolve().parents[1] / "studies" / "dry_disk_B03.toml"


def test_dry_disk_reaches_the_analytic_free_swelling_state(tmp_path):
    sets = {"mesh.cells": [5, 2], "output.xdmf": False, "output.figures": False}
    scene = splitgel.load_scene(SCENE, sets)
    gel = gel_of(scene)
    (state,) = [s for s in free_swelling(gel, 0.0).states_at(297.0) if s.stable]
    run = splitgel.run(scene, out=tmp_path / "disk", quiet=True)
    s = run.summary
    assert s["status"] == "ok" and "equilibrium" in s["message"], s["message"]
    fin = s["final"]
    # six digits of J = 17.6363 (stop_tol 1e-10: mu within ~1e-9 kT, dJ/dmu = 3.2e3)
    assert fin["volume_ratio_dry"] == pytest.approx(state.J, rel=1e-6)
    assert fin["J_mean"] == pytest.approx(state.J, rel=1e-6)
    for p in s["probes"].values():
        assert p["stretch"] == pytest.approx(state.stretch, rel=1e-6)
    h = run.history
    J0 = 1.0001**3
    assert np.allclose(h["volume_ratio_dry"], J0 * h["volume_ratio"], rtol=1e-13)
    rho = WATER_AND_PNIPAM.rho_s / WATER_AND_PNIPAM.rho_p
    assert np.allclose(h["mass_ratio_dry"], 1 + rho * (h["volume_ratio_dry"] - 1), rtol=1e-13)
    # it really swells from dry: the first row is the dry state; the curve rises monotonically to
    # 99 % of the way (late, at steps of tbar ~ 1e3, it overshoots the end state by < 1e-4: see docs/fig6.md)
    v = h["volume_ratio_dry"].to_numpy()
    assert v[0] == pytest.approx(J0, rel=1e-12)
    rise = v[: int(np.argmax(v >= J0 + 0.99 * (state.J - J0)))]
    assert rise.size > 10 and np.all(np.diff(rise) > -1e-9)
    assert v.max() < state.J * (1 + 1e-4)
    assert abs(s["mass_error"]) < 1e-8


def test_dry_start_times_are_right_at_the_default_tolerance(tmp_path):
    """t50 / t90 / t99 of the swelling at the default ``time.rtol`` against ``rtol = 1e-6``.

    The swollen gel is so flat in mu (dJ/dmu = 3.2e3 at mu = 0) that the last percent of the
    swelling happens while mu is within about 1e-4 of its jump: an absolute error floor of
    1e-2 x rtol x the jump (the first releases) put t99 1.9 % early on the shipped mesh, and
    fails this test on this one (-0.54 %).
    """
    base = {"mesh.cells": [5, 2], "output.xdmf": False, "output.figures": False}
    runs = {}
    for name, rtol in (("default", None), ("tight", 1e-6)):
        sets = dict(base) if rtol is None else {**base, "time.rtol": rtol}
        runs[name] = splitgel.run(splitgel.load_scene(SCENE, sets), out=tmp_path / name, quiet=True)
    from dry_disk_mesh import fraction_times  # studies/: the dry-disk study's t_p

    got, ref = (fraction_times(runs[k].history["tbar"], runs[k].history["volume_ratio"], (0.5, 0.9, 0.99))
                for k in ("default", "tight"))
    for frac in ref:
        assert got[frac] == pytest.approx(ref[frac], rel=2e-3), frac


def test_the_stop_test_waits_for_the_content_to_settle(tmp_path):
    """With the default ``stop_tol = 1e-5``, mu is within 1e-5 of its 6-kT jump while the
    volume still has 0.38 % to go (dJ/dmu = 3.2e3; measured without the content check, which
    keeps the run going)."""
    sets = {"mesh.cells": [5, 2], "output.xdmf": False, "output.figures": False, "time.stop_tol": 1e-5}
    scene = splitgel.load_scene(SCENE, sets)
    (state,) = [s for s in free_swelling(gel_of(scene), 0.0).states_at(297.0) if s.stable]
    run = splitgel.run(scene, out=tmp_path / "disk", quiet=True)
    s = run.summary
    assert s["status"] == "ok" and "equilibrium" in s["message"], s["message"]
    J0 = 1.0001**3
    left = (state.J - s["final"]["volume_ratio_dry"]) / (state.J - J0)
    assert 0 <= left < 2e-4, left
