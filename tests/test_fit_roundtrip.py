"""``splitgel fit`` round trip: synthetic data from known Nv and D, 0.2 % noise, recovered within 2 SE.

The scene is the bonded layer of method 1 (303 K -> 283 K), one column of 4 cells at order 1,
up to tbar = 300 (onto the plateau), so that each residual run takes a few seconds.  The data
is V / V_dry, which the plateau ties to Nv (the layer's thickness ratio hardly depends on it)
and the rise to D.  D only rescales time there (method 1), so only Nv and its finite
difference cost runs.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from splitgel.cli import main
from splitgel.fit import FD_STEP

pytest.importorskip("distributed")

SCENE = Path(__file__).resolve().parents[1] / "studies" / "layer_method1.toml"
#: small and fast; rtol 1e-4 is still ten times below the fixed finite-difference step
SETS = ["mesh.cells=[1, 4]", "mesh.order=1", "time.rtol=1e-4", "output.checkpoint_every=0"]
NV, D = 0.01, 1.2e-8


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    import splitgel

    d = tmp_path_factory.mktemp("fit")
    run = splitgel.run(SCENE, out=d / "truth", quiet=True,
                       overrides=[*SETS, f"material.Nv={NV}", f"material.D={D}", "time.end=300.0",
                                  "output.xdmf=false", "output.figures=false"])
    h = run.history
    # 25 times spread over the swelling (log-spaced: the curve is steepest early)
    t = np.geomspace(40.0, float(h["t_s"].iloc[-1]) * 0.95, 25)
    # V / V_dry: the layer's initial free swelling at 303 K depends on Nv, its thickness ratio hardly
    y = np.interp(t, h["t_s"], h["volume_ratio_dry"])
    rng = np.random.default_rng(20261215)
    y_noisy = y * (1 + 0.002 * rng.standard_normal(t.size))
    path = d / "curve.csv"
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["time_s", "volume_ratio_dry"])
        w.writerows(zip(t, y_noisy))
    return d, path


def test_fit_recovers_nv_and_d_within_two_standard_errors(synthetic):
    d, data = synthetic
    out = d / "fit"
    # start 30 % off in Nv and 40 % in D
    args = ["fit", str(SCENE), "--data", str(data), "--param", "material.Nv", "--param", "material.D",
            "--out", str(out), "--workers", "2", "--quiet", "--set", "material.Nv=0.013", "--set", "material.D=1.7e-8"]
    for s in SETS:
        args += ["--set", s]
    assert main(args) == 0
    res = json.loads((out / "fit.json").read_text())
    for key, true in (("material.Nv", NV), ("material.D", D)):
        p = res["params"][key]
        assert p["stderr"] > 0
        assert abs(p["value"] - true) < 2 * p["stderr"], (key, p, true)
        # the noise is 0.2 %: the errors are small, not a blanket acceptance
        assert p["stderr"] < 0.05 * true, (key, p)
    assert res["D_rescales_time"] is True
    # D costs no runs: every run differs in Nv (or its end), none in D
    runs = [json.loads((f / "summary.json").read_text())["resolved"]["material"]["D"]
            for f in (out / "runs").iterdir()]
    assert set(runs) == {1.7e-8}
    assert res["runs"] == len(runs)
    assert (out / "fit.png").stat().st_size > 0
    # the fitted scene reads back with the fitted values
    import splitgel

    sc = splitgel.load_scene(out / "fitted.toml")
    assert sc["material"]["Nv"] == pytest.approx(res["params"]["material.Nv"]["value"], rel=1e-5)
    assert FD_STEP == pytest.approx(1e-3)
