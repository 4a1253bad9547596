"""Transient scenes end to end: run directory contents, analytic end state, kill and resume."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import meshio
import numpy as np
import pytest

from splitgel.cli import main
from splitgel.run.figures import read_history

ROOT = Path(__file__).resolve().parents[1]
SMALL = ["mesh.cells=[2, 2, 2]", "mesh.order=1"]


def run(scene, out, *sets):
    args = ["run", str(ROOT / "studies" / scene), "--out", str(out), "--quiet"]
    for s in (*SMALL, *sets):
        args += ["--set", s]
    return main(args)


def test_method2_cube_reaches_the_analytic_283K_state(tmp_path):
    assert run("cube_method2.toml", tmp_path) == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["status"] == "ok" and "equilibrium" in s["message"]
    # free-swelling stretch at 283 K, Nv = 0.01 (docs/model.md section 5); the stop leaves T within
    # stop_tol x 20 K = 2e-4 K of the bath, i.e. up to 5e-6 in stretch (d lambda/dT ~ 0.023 / K)
    for p in "ABCD":
        assert s["probes"][p]["stretch"] == pytest.approx(3.067311, abs=5e-6)
        assert s["probes"][p]["T"] == pytest.approx(283.0, abs=1e-3)
    assert s["final"]["volume_ratio"] == pytest.approx((3.067311 / 2.200703) ** 3, rel=1e-5)
    assert set(s["timings"]) == {"transport", "mechanics assembly", "mechanics solve", "other"}
    h = read_history(tmp_path / "history.csv")
    for col in ("t_s", "tbar", "dt", "volume_ratio", "A.stretch", "D.stretch", "D.T"):
        assert col in h
    # cooling: every probe's temperature falls monotonically, never below the bath
    assert np.all(np.diff(h["D.T"]) <= 1e-9) and h["D.T"].min() >= 283.0 - 1e-9
    assert (tmp_path / "figures" / "history.png").exists()
    with meshio.xdmf.TimeSeriesReader(str(tmp_path / "fields.xdmf")) as reader:
        points, cells = reader.read_points_cells()
        t, pd, cd = reader.read_data(reader.num_steps - 1)
    assert pd["displacement"].shape == (len(points), 3)
    # the last frame is the final state (its cell mean is the summary's J_mean)
    assert np.mean(cd["J"][0]) == pytest.approx(s["final"]["J_mean"], rel=1e-12)


def test_method1_cube_conserves_solvent(tmp_path):
    assert run("cube_method1.toml", tmp_path, "time.end=0.5") == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["mass_error"] < 1e-6
    h = read_history(tmp_path / "history.csv")
    # the corner swells first; the centre last (diffusion from the outer faces)
    assert h["A.stretch"][-1] > h["D.stretch"][-1] > 2.2007
    assert h["D.mu"][0] == pytest.approx(-0.0160537, abs=1e-7)


def test_bad_scene_gives_exit_2(tmp_path, capsys):
    assert run("cube_method1.toml", tmp_path, "material.Nv=-1") == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "material.Nv must be positive" in err


def _cli(*args):
    return [sys.executable, "-m", "splitgel", *args]


def test_sigkill_then_resume_gives_the_same_run(tmp_path):
    scene = str(ROOT / "studies" / "cube_method2.toml")
    sets = []
    for s in (*SMALL, "output.checkpoint_every=5", "time.stop_tol=0", "time.end=0.05"):
        sets += ["--set", s]
    ref = tmp_path / "ref"
    subprocess.run(_cli("run", scene, "--out", str(ref), "--quiet", *sets), check=True, capture_output=True)

    cut = tmp_path / "cut"
    proc = subprocess.Popen(_cli("run", scene, "--out", str(cut), "--quiet", *sets),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    manifest = cut / "checkpoint" / "manifest.json"
    deadline = time.time() + 120
    while time.time() < deadline:
        if manifest.exists() and json.loads(manifest.read_text())["meta"]["step"] >= 10:
            break
        time.sleep(0.02)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not (cut / "summary.json").exists(), "the run finished before it could be killed"
    done = subprocess.run(_cli("run", scene, "--out", str(cut), "--resume", "--quiet", *sets),
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    a, b = read_history(ref / "history.csv"), read_history(cut / "history.csv")
    assert len(a["tbar"]) == len(b["tbar"])
    for col in a:
        np.testing.assert_allclose(b[col], a[col], rtol=1e-9, atol=1e-12, err_msg=col)
    sa, sb = (json.loads((d / "summary.json").read_text()) for d in (ref, cut))
    for p in "ABCD":
        assert sb["probes"][p]["stretch"] == pytest.approx(sa["probes"][p]["stretch"], rel=1e-10)


def test_sigint_checkpoints_and_says_how_to_resume(tmp_path):
    scene = str(ROOT / "studies" / "cube_method2.toml")
    sets = []
    for s in (*SMALL, "output.checkpoint_every=1000", "time.stop_tol=0", "time.end=0.05"):
        sets += ["--set", s]
    out = tmp_path / "run"
    proc = subprocess.Popen(_cli("run", scene, "--out", str(out), *sets), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    hist = out / "history.csv"
    deadline = time.time() + 120
    while time.time() < deadline and not (hist.exists() and hist.read_text().count("\n") > 6):
        time.sleep(0.02)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr
    assert "--resume" in stdout
    # the suggested command continues the stored run: no SCENE, no --set to forget
    hint = stdout[stdout.index("continue with: ") + len("continue with: "):].split(" (")[0].split()
    assert hint == ["splitgel", "run", "--out", str(out), "--resume"]
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "interrupted"
    # the checkpoint holds the last accepted step, the history ends at it
    meta = json.loads((out / "checkpoint" / "manifest.json").read_text())["meta"]
    h = read_history(hist)
    assert h["tbar"][-1] == pytest.approx(meta["t"], rel=1e-12)
    done = subprocess.run(_cli("run", "--out", str(out), "--resume", "--quiet"), capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert read_history(hist)["tbar"][-1] == pytest.approx(0.05, rel=1e-9)


def test_a_non_finite_state_is_a_numerical_failure_before_its_row(tmp_path, monkeypatch):
    # issue 16: nothing non-finite is written; the run stops as a numerical failure, exit 1
    from splitgel.run import transient

    real = transient.TransientRun.row

    def poisoned(self, state):
        row = real(self, state)
        if state.step == 3:
            row["volume_ratio"] = float("nan")
        return row

    monkeypatch.setattr(transient.TransientRun, "row", poisoned)
    assert run("cube_method2.toml", tmp_path, "time.end=0.01") == 1
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["status"] == "failed" and "non-finite volume_ratio" in s["message"]
    h = read_history(tmp_path / "history.csv")
    assert len(h["tbar"]) == 3 and np.all(np.isfinite(h["volume_ratio"]))


def test_both_processes_cube_same_on_both_transport_engines(tmp_path):
    """solver.transport_engine = "fipy" runs FiPy's own terms; the coupled run must not notice.

    The engines agree to round-off in a solve; in a run the loops stop at their
    tolerances (time.tol), so the step controller sees errors that differ at that level
    and the steps differ at that level (measured: 9.4e-6 at most on tbar, 5.5e-9 on the
    final swelling, 3.3e-8 K on the centre temperature, which has fallen 4.3 K): a real
    difference between the engines would be far larger.
    """
    hist = {}
    for engine in ("scipy", "fipy"):
        out = tmp_path / engine
        # both on the split: the coupled Newton ("auto" on scipy) would bypass FiPy's solves
        assert run("cube_both.toml", out, "time.end=0.002", "output.xdmf=false", "output.figures=false",
                   f'solver.transport_engine="{engine}"', 'time.coupling="fixed-stress"',
                   # step for step on the linear transfer and the 2:1 grading; on the quadratic
                   # transfer, or graded 3:1, an accept at the tolerance flips and the runs part by
                   # one step (101 against 102; 91 against 90)
                   'solver.field_transfer="linear"', "mesh.grading=[2.0]") == 0
        s = json.loads((out / "summary.json").read_text())
        assert s["resolved"]["solver"]["transport_engine"] == engine
        hist[engine] = read_history(out / "history.csv")
    a, b = hist["scipy"], hist["fipy"]
    assert len(a["tbar"]) == len(b["tbar"]) > 5
    np.testing.assert_allclose(b["tbar"], a["tbar"], rtol=1e-4)
    swell = a["volume_ratio"][-1] - 1.0
    assert swell > 5e-4     # the gel did swell (6.2e-4)
    assert b["volume_ratio"][-1] - 1.0 == pytest.approx(swell, rel=1e-6)
    assert 303.0 - a["D.T"][-1] > 4.0
    assert b["D.T"][-1] == pytest.approx(a["D.T"][-1], abs=1e-6)
