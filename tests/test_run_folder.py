"""Issue 16: a run folder belongs to one run; resume continues that run or refuses.

Resume is checked against the stored scene, a checkpoint is one atomic unit, kills
at each write step of the checkpoint and of the history rewrite resume exactly or
refuse with one line, and folders cannot be shared or mixed.
"""

import fcntl
import hashlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from splitgel.cli import main
from splitgel.run.figures import read_history

ROOT = Path(__file__).resolve().parents[1]
M2 = str(ROOT / "studies" / "cube_method2.toml")
M1 = str(ROOT / "studies" / "cube_method1.toml")
# small and quick; time.stop_tol = 0 so every run takes the same steps to time.end
SETS = ["mesh.cells=[2, 2, 2]", "mesh.order=1", "output.checkpoint_every=4", "time.stop_tol=0",
        "time.end=0.02", "output.figures=false", "output.xdmf=false"]


def _sets(*extra):
    out = []
    for s in (*SETS, *extra):
        out += ["--set", s]
    return out


def _run(capsys, *args):
    code = main(["run", *args, "--quiet"])
    return code, capsys.readouterr().err


def _one_line(code, err, *fragments):
    assert code == 2, err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    for f in fragments:
        assert f in err, err


def _cli(*args, env=None):
    return subprocess.run([sys.executable, "-m", "splitgel", "run", *args, "--quiet"], capture_output=True, check=False,
                          text=True, env={**os.environ, **(env or {})}, timeout=300)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """One complete run: its history is what every resumed run must reproduce."""
    out = tmp_path_factory.mktemp("ref") / "run"
    assert main(["run", M2, "--out", str(out), "--quiet", *_sets()]) == 0
    return out


def _same_history(a, b):
    ha, hb = read_history(Path(a) / "history.csv"), read_history(Path(b) / "history.csv")
    assert len(ha["tbar"]) == len(hb["tbar"]) > 10
    for col in ha:
        np.testing.assert_allclose(hb[col], ha[col], rtol=1e-9, atol=1e-12, err_msg=col)


# -- item 1: resume is checked against the stored scene --------------------------------------

@pytest.fixture
def finished(tmp_path, reference):
    out = tmp_path / "run"
    shutil.copytree(reference, out)
    return out


def test_resume_refuses_a_changed_override_naming_the_key(finished, capsys):
    code, err = _run(capsys, M2, "--out", str(finished), "--resume", *_sets("bath.T=290"))
    _one_line(code, err, "bath.T (stored 283.0, given 290.0)")


def test_resume_refuses_another_scene_file_naming_the_keys(finished, capsys):
    code, err = _run(capsys, M1, "--out", str(finished), "--resume")
    _one_line(code, err, "scene.physics", "scene.name")


def test_resume_refuses_an_edited_scene_file(finished, tmp_path, capsys):
    edited = tmp_path / "edited.toml"
    edited.write_text(Path(M2).read_text().replace('gel = "B03"', 'gel = "B03"\nNv = 0.02'))
    code, err = _run(capsys, str(edited), "--out", str(finished), "--resume")
    _one_line(code, err, "material.Nv")


def test_resume_without_scene_or_flags_continues_the_stored_run(tmp_path, reference, capsys):
    # a run cut at its 2nd checkpoint (the copy of the checkpoint dir of a finished run would be
    # at the end): rebuild one by resuming from the reference's scene text with the flags left out
    out = tmp_path / "run"
    r = _cli(M2, "--out", str(out), *_sets(), env={"SPLITGEL_TEST_KILL_AT": "state-written:3"})
    assert r.returncode == 137
    code, err = _run(capsys, "--out", str(out), "--resume")
    assert code == 0, err
    _same_history(reference, out)


def test_resume_accepts_flags_that_agree(finished, capsys):
    code, err = _run(capsys, M2, "--out", str(finished), "--resume", "--set", "bath.T=283.0")
    assert code == 0, err


def test_resume_with_a_later_time_end_continues_a_finished_run(finished, tmp_path, capsys):
    """A finished run continued past its end: its rows are kept, the new ones reach the new end,
    and the answer there is the run made to that end at once (the one step that landed on the
    former end differs, within the scheme's error); the next resume needs no flag."""
    ref = read_history(finished / "history.csv")
    code, err = _run(capsys, "--out", str(finished), "--resume", "--set", "time.end=0.04")
    assert code == 0, err
    got = read_history(finished / "history.csv")
    n = len(ref["tbar"])
    for col in ref:
        np.testing.assert_array_equal(got[col][:n], ref[col], err_msg=col)
    assert len(got["tbar"]) > n and np.all(np.diff(got["tbar"]) > 0)
    assert got["tbar"][-1] == pytest.approx(0.04, rel=1e-12)
    summary = json.loads((finished / "summary.json").read_text())
    assert summary["status"] == "ok" and summary["resolved"]["time"]["end"] == 0.04
    direct = tmp_path / "direct"
    assert main(["run", M2, "--out", str(direct), "--quiet", *_sets("time.end=0.04")]) == 0
    once = read_history(direct / "history.csv")
    assert got["volume_ratio"][-1] == pytest.approx(once["volume_ratio"][-1], rel=1e-4)
    assert got["volume_ratio"][-1] != once["volume_ratio"][-1]  # not the same run: one step differs
    # the new end is the stored run's now: a plain resume agrees with it, an earlier end is refused
    code, err = _run(capsys, "--out", str(finished), "--resume")
    assert code == 0, err
    code, err = _run(capsys, "--out", str(finished), "--resume", "--set", "time.end=0.03")
    _one_line(code, err, "time.end (stored 0.04, given 0.03)")


def test_api_resume_with_a_later_time_end(finished):
    import splitgel

    scene = splitgel.load_scene(M2, [*SETS, "time.end=0.03"])
    run = splitgel.run(scene, out=finished, resume=True, quiet=True)
    assert run.status == "ok" and run.history["tbar"].iloc[-1] == pytest.approx(0.03, rel=1e-12)


def _corrupt_state(d):
    state = next((d / "checkpoint").glob("state-*.npz"))
    state.write_bytes(state.read_bytes()[:100])


def _garbage_manifest(d):
    (d / "checkpoint" / "manifest.json").write_text('{"format": 2, "state": ')


def _old_format(d):
    shutil.rmtree(d / "checkpoint")
    (d / "checkpoint").mkdir()
    (d / "checkpoint" / "meta.json").write_text('{"t": 0.01, "step": 4}')


def _future_format(d):
    p = d / "checkpoint" / "manifest.json"
    p.write_text(p.read_text().replace('"format": 2', '"format": 99'))


def _missing_state(d):
    next((d / "checkpoint").glob("state-*.npz")).unlink()


@pytest.mark.parametrize("damage,fragment", [(_corrupt_state, "digest"), (_garbage_manifest, "corrupt"),
                                             (_old_format, "older splitgel"), (_future_format, "format 99"),
                                             (_missing_state, "missing")],
                         ids=["truncated state", "garbage manifest", "format 1", "format 99", "no state"])
def test_damaged_checkpoint_is_refused_with_one_line(finished, capsys, damage, fragment):
    damage(finished)
    before = (finished / "history.csv").read_bytes()
    code, err = _run(capsys, "--out", str(finished), "--resume")
    _one_line(code, err, fragment)
    assert (finished / "history.csv").read_bytes() == before  # nothing half-used


# -- item 5: kill at every write step, then resume: exact or refused ---------------------------

@pytest.mark.parametrize("point", ["state-written:2", "state-renamed:2", "manifest-written:2",
                                   "manifest-renamed:2"])
def test_kill_while_checkpointing_then_resume_is_exact(tmp_path, reference, point):
    out = tmp_path / "run"
    r = _cli(M2, "--out", str(out), *_sets(), env={"SPLITGEL_TEST_KILL_AT": point})
    assert r.returncode == 137, r.stderr
    assert not (out / "summary.json").exists()
    done = _cli("--out", str(out), "--resume")
    assert done.returncode == 0, done.stderr
    _same_history(reference, out)


@pytest.mark.parametrize("point", ["history-written:1", "history-renamed:1"])
def test_kill_while_rewriting_history_then_resume_is_exact(tmp_path, reference, point):
    out = tmp_path / "run"
    # killed between checkpoints: the history runs past the 2nd checkpoint
    r = _cli(M2, "--out", str(out), *_sets(), env={"SPLITGEL_TEST_KILL_AT": "state-written:3"})
    assert r.returncode == 137
    rows = len(read_history(out / "history.csv")["tbar"])
    meta = json.loads((out / "checkpoint" / "manifest.json").read_text())["meta"]
    assert rows > meta["history_rows"] > 0
    r = _cli("--out", str(out), "--resume", env={"SPLITGEL_TEST_KILL_AT": point})
    assert r.returncode == 137, r.stderr
    # never truncated in place: the old rows (or exactly the checkpoint's) are all there
    assert len(read_history(out / "history.csv")["tbar"]) in (rows, meta["history_rows"])
    done = _cli("--out", str(out), "--resume")
    assert done.returncode == 0, done.stderr
    _same_history(reference, out)


# -- item 2: one folder, one run ---------------------------------------------------------------

def _digest(p):
    return hashlib.sha256(Path(p).read_bytes()).hexdigest()


def test_second_run_on_a_run_folder_is_refused_and_leaves_it_intact(finished, capsys):
    before = {p.name: _digest(p) for p in finished.iterdir() if p.is_file()}
    code, err = _run(capsys, M2, "--out", str(finished), *_sets())
    _one_line(code, err, "not empty", "--overwrite")
    assert {p.name: _digest(p) for p in finished.iterdir() if p.is_file()} == before


def test_locked_folder_is_refused(tmp_path, capsys):
    from splitgel.run.folder import RunFolder

    out = tmp_path / "run"
    with RunFolder(out):
        code, err = _run(capsys, M2, "--out", str(out), *_sets())
        _one_line(code, err, "in use by another splitgel process", f"pid {os.getpid()}")
    # released with the holder
    with RunFolder(out, resume=True):
        pass


def test_overwrite_clears_a_run_folder_and_nothing_else(tmp_path, finished, capsys):
    stale = finished / "figures" / "old.png"
    stale.write_bytes(b"x")
    code, err = _run(capsys, M2, "--out", str(finished), "--overwrite", *_sets("time.end=0.01"))
    assert code == 0, err
    assert not stale.exists()
    assert read_history(finished / "history.csv")["tbar"][-1] == pytest.approx(0.01)
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "thesis.tex").write_text("keep me")
    code, err = _run(capsys, M2, "--out", str(foreign), "--overwrite", *_sets())
    _one_line(code, err, "not a splitgel folder")
    assert (foreign / "thesis.tex").read_text() == "keep me"
    code, err = _run(capsys, M2, "--out", str(foreign), *_sets())
    _one_line(code, err, "not empty")


def test_two_runs_started_at_once_one_refuses_the_other_is_intact(tmp_path, reference):
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "splitgel", "run", M2, "--out", str(out), "--quiet", *_sets()]
    procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(2)]
    res = [(p.wait(timeout=300), p.stderr.read()) for p in procs]
    for p in procs:
        p.stdout.close()
        p.stderr.close()
    codes = sorted(c for c, _ in res)
    assert codes == [0, 2], res
    err = next(e for c, e in res if c == 2)
    assert err.count("\n") == 1 and ("in use" in err or "not empty" in err), err
    _same_history(reference, out)
    assert json.loads((out / "summary.json").read_text())["status"] == "ok"


def test_lock_dies_with_its_process(tmp_path):
    out = tmp_path / "run"
    r = _cli(M2, "--out", str(out), *_sets(), env={"SPLITGEL_TEST_KILL_AT": "state-written:2"})
    assert r.returncode == 137
    fd = os.open(out / ".splitgel.lock", os.O_RDWR)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)  # raises if the dead run still held it
    finally:
        os.close(fd)


@pytest.mark.parametrize("name,expect", [("../x", "x"), ("/tmp/abs", "tmp_abs"), ("..", "scene"),
                                         ("a/../../b", "a_b")])
def test_scene_name_is_one_path_component(tmp_path, monkeypatch, capsys, name, expect):
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    code, err = _run(capsys, M2, *_sets(f'scene.name="{name}"', "time.end=1e-5"))
    assert code == 0, err
    assert [p.name for p in (work / "runs").iterdir()] == [expect]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["work"]


@pytest.mark.parametrize("make", ["file", "under_file", "too_long", "proc"])
def test_unusable_output_path_is_exit_2(tmp_path, capsys, make):
    if make == "file":
        out = tmp_path / "f"
        out.write_text("")
    elif make == "under_file":
        (tmp_path / "f").write_text("")
        out = tmp_path / "f" / "run"
    elif make == "too_long":
        out = tmp_path / ("x" * 300)
    else:
        out = Path("/proc/splitgel-cannot-be-here")
    code, err = _run(capsys, M2, "--out", str(out), *_sets())
    _one_line(code, err, str(out)[:40])


def test_resume_refuses_a_changed_mesh_file(tmp_path):
    from splitgel.errors import InputError
    from splitgel.run.directory import RunDirectory

    f = tmp_path / "m.msh"
    f.write_text("mesh v1")
    scene = {"mesh": {"shape": "file", "file": str(f)}}
    rd = RunDirectory(tmp_path / "run", scene)
    rd.history_row({"t": 0.0})
    rd.write_checkpoint({"u": np.zeros(3)}, {"t": 0.0})
    rd.close()
    RunDirectory(tmp_path / "run", scene, resume=True).close()  # unchanged: accepted
    f.write_text("mesh v2")
    with pytest.raises(InputError, match="mesh file .* content changed"):
        RunDirectory(tmp_path / "run", scene, resume=True)


def test_a_refused_run_leaves_nothing_that_blocks_the_next(tmp_path, capsys):
    out = tmp_path / "run"
    code, err = _run(capsys, M2, "--out", str(out), *_sets("solver.memory_limit_gb=1e-6"))
    _one_line(code, err, "expected peak memory")
    assert not out.exists()
    # refused while building (a probe outside the body), after the folder was claimed
    code, err = _run(capsys, M2, "--out", str(out), *_sets("output.probes.Z=[9, 9, 9]"))
    _one_line(code, err, "outside the body")
    code, err = _run(capsys, M2, "--out", str(out), *_sets())
    assert code == 0, err


@pytest.mark.parametrize("point", ["state-written:1", "manifest-written:1"])
def test_kill_before_the_first_checkpoint_is_complete_then_resume_refuses(tmp_path, point):
    out = tmp_path / "run"
    r = _cli(M2, "--out", str(out), *_sets(), env={"SPLITGEL_TEST_KILL_AT": point})
    assert r.returncode == 137, r.stderr
    done = _cli("--out", str(out), "--resume")
    assert done.returncode == 2 and done.stderr.count("\n") == 1, done.stderr
    assert "no checkpoint" in done.stderr
    # and the folder is recognised as a run, so --overwrite may start it afresh
    again = _cli(M2, "--out", str(out), "--overwrite", *_sets())
    assert again.returncode == 0, again.stderr


@pytest.mark.parametrize("point", ["fields-written:1", "fields-renamed:1"])
def test_kill_while_cutting_the_fields_file_then_resume_is_exact(tmp_path, point):
    import meshio

    sets = _sets("output.xdmf=true")
    ref = tmp_path / "ref"
    assert _cli(M2, "--out", str(ref), *sets).returncode == 0
    out = tmp_path / "run"
    assert _cli(M2, "--out", str(out), *sets, env={"SPLITGEL_TEST_KILL_AT": "state-written:3"}).returncode == 137
    r = _cli("--out", str(out), "--resume", env={"SPLITGEL_TEST_KILL_AT": point})
    assert r.returncode == 137, r.stderr
    done = _cli("--out", str(out), "--resume")
    assert done.returncode == 0, done.stderr
    _same_history(ref, out)
    frames = []
    for d in (ref, out):
        with meshio.xdmf.TimeSeriesReader(str(d / "fields.xdmf")) as reader:
            reader.read_points_cells()
            frames.append([reader.read_data(k) for k in range(reader.num_steps)])
    assert len(frames[0]) == len(frames[1]) > 5
    for (ta, _, ca), (tb, _, cb) in zip(*frames):
        assert tb == pytest.approx(ta, rel=1e-12)
        np.testing.assert_allclose(cb["J"][0], ca["J"][0], rtol=1e-9)


def test_resume_refuses_a_fields_file_shorter_than_the_checkpoint(tmp_path, capsys):
    import h5py

    out = tmp_path / "run"
    assert _cli(M2, "--out", str(out), *_sets("output.xdmf=true"),
                env={"SPLITGEL_TEST_KILL_AT": "state-written:3"}).returncode == 137
    with h5py.File(out / "fields.h5", "a") as f:
        f.attrs["times"] = []  # the checkpoint was written after its first frame
    code, err = _run(capsys, "--out", str(out), "--resume")
    _one_line(code, err, "frames")


def _have_pardiso():
    from splitgel.mechanics import available_solvers

    return "pardiso" in available_solvers()


@pytest.mark.parametrize("transfer, linear", [
    ("quadratic", "superlu"), ("linear", "superlu"), ("constant", "superlu"),
    *(pytest.param(t, "pardiso", marks=pytest.mark.skipif(not _have_pardiso(), reason="pypardiso not installed"))
      for t in ("quadratic", "linear"))])
def test_method1_kill_then_resume_repeats_the_run_exactly(tmp_path, transfer, linear):
    """The mechanics keeps its factorisations across steps.  At each checkpoint the runner
    drops the drained ones and keeps the coupled step's, whose origin (x, T, dt, pivoting,
    backend) the checkpoint stores, so a run resumed from one rebuilds it and repeats the
    original to the last bit (without the rebuild 21 of 28 history values differ).  With
    PARDISO too: its factorisations are made in conditional-reproducibility mode."""
    sets = _sets("mesh.order=2", "output.checkpoint_every=3", f'solver.field_transfer="{transfer}"',
                 f'solver.linear="{linear}"')
    ref = tmp_path / "ref"
    assert _cli(M1, "--out", str(ref), *sets).returncode == 0
    out = tmp_path / "run"
    # killed once the checkpoint of step 6 is complete (steps 0 and 3 before it): the resumed run
    # starts step 7 with the coupled factorisation rebuilt, the drained ones dropped as the original's
    r = _cli(M1, "--out", str(out), *sets, env={"SPLITGEL_TEST_KILL_AT": "manifest-renamed:3"})
    assert r.returncode == 137, r.stderr
    done = _cli("--out", str(out), "--resume")
    assert done.returncode == 0, done.stderr
    ha, hb = read_history(ref / "history.csv"), read_history(out / "history.csv")
    assert len(ha["tbar"]) == len(hb["tbar"]) > 6
    for col in ha:
        np.testing.assert_array_equal(hb[col], ha[col], err_msg=col)


def test_a_run_checkpointed_before_a_key_existed_resumes_when_that_key_is_at_its_default():
    """Keys are added with the default that keeps earlier runs' behaviour: missing in the stored
    scene and at the default in the given one is no difference; anything else still is."""
    from splitgel.run.checkpoint import scene_differences
    from splitgel.scene.loader import resolve

    given = resolve({"scene": {"physics": ["mechanics"]}, "load": {"T": [300.0]}})
    stored = {k: v for k, v in given.items() if k not in ("imperfection", "contact")}
    stored["stability"] = {k: v for k, v in given["stability"].items() if k != "perturb_amplitude"}
    assert scene_differences(stored, given) == []
    changed = resolve({"scene": {"physics": ["mechanics"]}, "load": {"T": [300.0]},
                       "imperfection": {"kind": "random", "amplitude": 0.01}})
    diffs = scene_differences(stored, changed)
    assert any(d.startswith("imperfection.kind") for d in diffs) and any("amplitude" in d for d in diffs)
    assert scene_differences(given, stored)  # a key the given scene lacks is still a difference
