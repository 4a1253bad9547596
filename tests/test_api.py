"""Issue 17: the Python API (load_scene, run, simulate, Run, State, InputError) gives the CLI's numbers."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import splitgel
from splitgel.cli import main

ROOT = Path(__file__).resolve().parents[1]
STUDIES = ROOT / "studies"
SMALL = {"mesh.cells": [2, 2, 2], "mesh.order": 1, "output.figures": False}
# method 2 (heat-driven) cube: a few dozen steps of a real transient in a few seconds
HEAT = {**SMALL, "time.end": 0.01}


def test_splitgel_run_is_the_function_and_the_subpackage_still_imports():
    code = ("import sys, splitgel.run.transient\n"
            "import splitgel\n"
            "from splitgel.run.transient import TransientRun\n"
            "from splitgel.run import run_scene\n"
            "assert callable(splitgel.run) and splitgel.run.__module__ == 'splitgel.api', splitgel.run\n"
            "assert sys.modules['splitgel.run'].transient.TransientRun is TransientRun\n"
            "import splitgel.run.checkpoint\n"  # a submodule first imported now rebinds nothing
            "assert callable(splitgel.run) and splitgel.run is splitgel.api.run\n"
            "assert splitgel.equilibrium.free_swelling\n"
            "assert 'fipy' not in sys.modules, 'import splitgel must stay light'\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=False)
    assert proc.returncode == 0, proc.stderr


def test_docstrings_are_numpydoc_for_help():
    for obj in (splitgel.run, splitgel.simulate, splitgel.load_scene, splitgel.Run, splitgel.State):
        doc = obj.__doc__
        assert doc and ("Parameters\n" in doc or "Attributes\n" in doc), obj


def test_load_scene_overrides_mapping_and_strings_agree():
    path = STUDIES / "cube_method1.toml"
    a = splitgel.load_scene(path, {"mesh.cells": [3, 2, 2], "material.Nv": 0.005, "material.gel": "B07",
                                   "output.figures": False, "time.end": 1e-3})
    b = splitgel.load_scene(path, ["mesh.cells=[3, 2, 2]", "material.Nv=0.005", "material.gel=B07",
                                   "output.figures=false", "time.end=1e-3"])
    assert a == b
    assert a["mesh"]["cells"] == [3, 2, 2] and a["material"]["Nv"] == 0.005 and a["time"]["end"] == 1e-3
    # the B07 preset gives D; the explicit Nv stays (overrides win over presets)
    assert a["material"]["D"] == splitgel.load_scene(path, {"material.gel": "B07"})["material"]["D"]
    assert a.name == "cube_method1" and isinstance(a, splitgel.Scene) and isinstance(a, dict)
    assert a.source["overrides"][0] == "mesh.cells=[3, 2, 2]"
    assert a.source["text"] == path.read_text() and a.source["path"] == str(path.resolve())
    # a resolved scene is a fixed point of resolve: run() takes a plain dict as well
    from splitgel.scene import resolve

    assert resolve(dict(a)) == a


@pytest.mark.parametrize("call, words", [
    (lambda: splitgel.load_scene(STUDIES / "nope.toml"), "not found"),
    (lambda: splitgel.load_scene(STUDIES / "cube_method1.toml", {"material.nv": 0.01}), "material.Nv"),
    (lambda: splitgel.load_scene(STUDIES / "cube_method1.toml", {"mesh.cells": [0, 2, 2]}), "mesh.cells"),
    (lambda: splitgel.load_scene(STUDIES / "cube_method1.toml", {"mesh.cells": object()}), "mesh.cells"),
    (lambda: splitgel.run({"scene": {"physic": ["heat"]}}), "scene.physics"),
    (lambda: splitgel.simulate(STUDIES / "cube_method1.toml", resume=True), "out="),
    (lambda: splitgel.run(42), "a scene is"),
    (lambda: splitgel.Run(ROOT / "docs"), "summary.json"),
])
def test_bad_input_raises_input_error(call, words):
    with pytest.raises(splitgel.InputError, match=words.replace(".", r"\.")):
        call()


def test_run_refuses_a_foreign_folder(tmp_path):
    (tmp_path / "keep.txt").write_text("mine")
    with pytest.raises(splitgel.InputError):
        splitgel.run(STUDIES / "cube_method2.toml", out=tmp_path, overrides=HEAT)
    assert (tmp_path / "keep.txt").read_text() == "mine"


def _cli_run(out, scene, sets):
    args = ["run", str(scene), "--out", str(out), "--quiet"]
    for k, v in sets.items():
        args += ["--set", f"{k}={json.dumps(v)}"]  # JSON numbers, lists and booleans are TOML values
    return main(args)


@pytest.fixture(scope="module")
def heat_runs(tmp_path_factory):
    """The method-2 cube run once by the CLI and once by splitgel.run, and its states by simulate."""
    base = tmp_path_factory.mktemp("heat")
    assert _cli_run(base / "cli", STUDIES / "cube_method2.toml", HEAT) == 0
    scene = splitgel.load_scene(STUDIES / "cube_method2.toml", HEAT)
    api = splitgel.run(scene, out=base / "api")
    states = list(splitgel.simulate(scene))
    return base, scene, api, states


def test_api_run_equals_cli_run(heat_runs):
    base, _, api, _ = heat_runs
    assert api.status == "ok" and api.summary["message"] == "reached time.end = 0.01"
    cli = splitgel.Run(base / "cli")
    # the same scene, the same integration: the same numbers to the last digit
    assert api.summary["probes"] == cli.summary["probes"]
    assert api.summary["final"] == cli.summary["final"]
    assert api.summary["resolved"] == cli.summary["resolved"]
    pd.testing.assert_frame_equal(api.history, cli.history)
    # a real transient: the centre has started to swell from its 303 K state (stretch 2.200703)
    d = api.history["D.stretch"]
    assert d.iloc[0] == pytest.approx(2.200703, abs=1e-6) and d.iloc[-1] > d.iloc[0] + 1e-3
    assert len(api.history) > 10


def test_simulate_states_are_the_history_rows(heat_runs):
    _, _, api, states = heat_runs
    h = api.history
    assert len(states) == len(h)
    for (t, s), (_, row) in zip(states, h.iterrows()):
        assert t == s.t == row["tbar"]
        assert s.t_s == pytest.approx(row["t_s"], rel=1e-15)
        assert s.volume_ratio == row["volume_ratio"]
        assert float(np.mean(s.J)) == row["J_mean"]
        for p in "ABCD":
            assert s.probes[p]["stretch"] == row[f"{p}.stretch"]
            assert s.probes[p]["T"] == row[f"{p}.T"]
            assert s.probes[p]["ux"] == row[f"{p}.ux"]
    assert [s.step for _, s in states] == list(range(len(states)))
    last = states[-1][1]
    assert last.probes == api.summary["probes"]
    assert last.u.shape == (27, 3) and last.J.shape == last.mu.shape == last.T.shape == (8,)
    assert np.all(last.mu == 0.0)  # method 2: diffusion instantaneous, mu = bath
    with pytest.raises(ValueError):
        last.J[0] = 1.0  # a view: the arrays are read-only
    # the displacement is the one written for ParaView
    f = api.frame()
    assert f["t"] == pytest.approx(last.t, rel=1e-12) and f["frames"] >= 2
    np.testing.assert_allclose(f["displacement"], last.u, rtol=0, atol=1e-12)
    np.testing.assert_allclose(f["J"], last.J, rtol=1e-12)


def test_custom_measurement_in_a_simulate_loop(heat_runs):
    """What a user computes from states: the coldest cell and the gel's mean J against time."""
    _, _, api, states = heat_runs
    t = np.array([s.t for _, s in states])
    coldest = np.array([s.T.min() for _, s in states])
    jbar = np.array([s.J.mean() for _, s in states])
    # cooling from the faces: the coldest cell cools monotonically from 303 K towards the 283 K bath
    assert coldest[0] == 303.0 and np.all(np.diff(coldest) <= 1e-12) and 283.0 < coldest[-1] < 303.0
    # the mean J is the history's J_mean; its rate is positive (the gel swells as it cools)
    np.testing.assert_array_equal(jbar, api.history["J_mean"].to_numpy())
    assert np.all(np.diff(jbar) >= -1e-12) and jbar[-1] > jbar[0]
    # its rate, from the states' own times, is largest early (the faces cool first) and stays finite
    rate = np.diff(jbar) / np.diff(t)
    assert np.all(np.isfinite(rate)) and rate.max() > 0


def test_simulate_with_out_writes_the_run_and_break_then_resume_by_cli(heat_runs, tmp_path):
    _, scene, api, _ = heat_runs
    out = tmp_path / "sim"
    seen = []
    for _t, s in splitgel.simulate(scene, out=out):
        seen.append(s)
        if len(seen) == 8:
            break
    stopped = splitgel.Run(out)
    assert stopped.status == "interrupted" and "stopped by the caller" in stopped.summary["message"]
    pd.testing.assert_frame_equal(stopped.history, api.history.iloc[:8])
    # the folder is a normal run folder: the CLI continues it from its checkpoint
    assert main(["run", "--out", str(out), "--resume", "--quiet"]) == 0
    resumed = splitgel.Run(out)
    assert resumed.status == "ok"
    # the caller's break checkpoints between the periodic checkpoints, where the uninterrupted
    # run still had kept factorisations: the same answer to the Newton tolerance, not bit for bit
    assert resumed.summary["probes"]["D"]["stretch"] == pytest.approx(api.summary["probes"]["D"]["stretch"],
                                                                      rel=1e-10)
    assert len(resumed.history) == len(api.history)
    # and resume=True through the API refuses a changed scene
    with pytest.raises(splitgel.InputError, match="material.Nv"):
        list(splitgel.simulate(scene, out=out, resume=True, overrides={"material.Nv": 0.02}))


def test_numerical_failure_returns_a_failed_run(tmp_path):
    run = splitgel.run(STUDIES / "cube_method1.toml", out=tmp_path / "r",
                       overrides={**SMALL, "solver.newton_maxit": 1, "time.dt_min": 1e-6})
    assert run.status == "failed" and "tbar = 0" in run.summary["message"]
    assert json.loads((tmp_path / "r" / "summary.json").read_text())["status"] == "failed"
    with pytest.raises(splitgel.NumericalFailure):
        list(splitgel.simulate(STUDIES / "cube_method1.toml",
                               overrides={**SMALL, "solver.newton_maxit": 1, "time.dt_min": 1e-6}))


def test_static_scene_one_state_per_load_point(tmp_path):
    """free_swelling.toml: heated along load.T until the swollen branch turns (305.805 K)."""
    scene = splitgel.load_scene(STUDIES / "free_swelling.toml", {"output.figures": False})
    states = []
    with pytest.raises(splitgel.NumericalFailure, match="continuation stopped|limit"):
        for _t, s in splitgel.simulate(scene):
            states.append(s)
    temps = [float(s.T[0]) for s in states]
    assert temps == [285.0, 290.0, 295.0, 300.0, 303.0, 305.0]
    # homogeneous free swelling: the FEM corner stretch is the analytic one at each T
    from splitgel.scene import gel_of

    eq = splitgel.equilibrium.free_swelling(gel_of(scene))
    for s, T in zip(states, temps):
        analytic = max(st.stretch for st in eq.states_at(T))
        assert s.probes["corner"]["stretch"] == pytest.approx(analytic, rel=1e-6)
        assert s.t == 0.0
    run = splitgel.run(scene, out=tmp_path / "r")
    assert run.status == "failed" and "continuation stopped" in run.summary["message"]
    h = run.history
    assert list(h["T"]) == temps
    np.testing.assert_array_equal(h["corner.stretch"], [s.probes["corner"]["stretch"] for s in states])
    np.testing.assert_array_equal(h["volume_ratio"], [s.volume_ratio for s in states])
    fig = run.figure()
    assert fig.axes[0].get_xlabel() == "T (K)"


def test_validate_is_the_function_the_cli_calls(tmp_path, capsys):
    folder = tmp_path / "cases"
    folder.mkdir()
    (folder / "free283.py").write_text(
        'NAME = "free283"\nDESCRIPTION = "analytic free swelling at 283 K"\n'
        "from splitgel.equilibrium import free_swelling\n"
        "from splitgel.report import Report\n"
        "def run(out, quick=False):\n"
        "    s = max(st.stretch for st in free_swelling().states_at(283.0))\n"
        "    err = abs(s - 3.067311) / 3.067311\n"
        "    return Report(name=NAME, rows=[{'series': 'a', 'error': err, 'wall_time_s': 0.01, 'stretch': s}],\n"
        "                  summary=f'stretch {s:.6f}', passed=err < 1e-6)\n")
    index = splitgel.validate(out=tmp_path / "rep", folder=folder, quick=True)
    assert [(e["name"], e["passed"], e["summary"]) for e in index] == [("free283", True, "stretch 3.067311")]
    assert json.loads((tmp_path / "rep" / "free283" / "free283.json").read_text())["table"][0]["stretch"] \
        == pytest.approx(3.067311, abs=5e-7)
    # the CLI is the same call: it replaces its own earlier report and says where it is
    assert main(["validate", "--dir", str(folder), "--out", str(tmp_path / "rep"), "--quick"]) == 0
    assert "report written to" in capsys.readouterr().out
    assert json.loads((tmp_path / "rep" / "index.json").read_text())[0]["name"] == "free283"
    with pytest.raises(splitgel.InputError, match="unknown validation case"):
        splitgel.validate(["nope"], out=tmp_path / "rep2", folder=folder)


def test_static_simulate_with_out_break_leaves_an_interrupted_run(tmp_path):
    scene = splitgel.load_scene(STUDIES / "free_swelling.toml", {"output.figures": False})
    for _, s in splitgel.simulate(scene, out=tmp_path / "r"):
        if s.step == 1:
            break
    run = splitgel.Run(tmp_path / "r")
    assert run.status == "interrupted" and run.summary["steps"] == 2
    assert list(run.history["T"]) == [285.0, 290.0]
    assert run.frame()["frames"] == 2


def test_scene_pickles_with_its_source():
    import pickle

    scene = splitgel.load_scene(STUDIES / "cube_method2.toml", {"mesh.cells": [2, 2, 2]})
    back = pickle.loads(pickle.dumps(scene))
    assert back == scene and isinstance(back, splitgel.Scene) and back.source == scene.source
    # overrides on a Scene re-resolve its file, and the record keeps all of them
    more = splitgel.api._as_scene(scene, {"material.Nv": 0.02})
    assert more["material"]["Nv"] == 0.02 and more["mesh"]["cells"] == [2, 2, 2]
    assert more.source["overrides"] == ["mesh.cells=[2, 2, 2]", "material.Nv=0.02"]
