"""Issue 16, item 6 (and 4's output paths): --version, pipes, stderr, validate list, progress, folders."""

import io
import json
import logging
import subprocess
import sys
from pathlib import Path

import pytest

from splitgel import __version__
from splitgel.cli import main
from splitgel.run.folder import RunFolder
from splitgel.run.progress import Progress, ProgressAwareHandler

ROOT = Path(__file__).resolve().parents[1]


def test_version(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"splitgel {__version__}"


def test_version_is_written_once():
    # pyproject.toml takes it from splitgel.__version__; the installed metadata agrees
    import importlib.metadata
    import tomllib

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert "version" not in project and "version" in project["dynamic"]
    assert importlib.metadata.version("splitgel") == __version__


def test_broken_pipe_is_quiet():
    proc = subprocess.Popen([sys.executable, "-m", "splitgel", "equilibrium", "free", "--T-range", "280", "320",
                             "--points", "20000"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    first = proc.stdout.readline()
    proc.stdout.close()  # what `| head -1` does
    err = proc.stderr.read().decode()
    proc.stderr.close()
    proc.wait(timeout=120)
    assert first.startswith(b"# FreeSwelling")
    assert err == "", err
    assert proc.returncode == 141


def test_validate_list_runs_no_code_from_the_folder(tmp_path, monkeypatch, capsys):
    folder = tmp_path / "validation"
    folder.mkdir()
    marker = tmp_path / "ran"
    (folder / "evil.py").write_text(f'NAME = "evil"\nDESCRIPTION = "lists fine"\n'
                                    f'open({str(marker)!r}, "w").write("x")\n'
                                    f'def run(out, quick=False):\n    pass\n')
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("SPLITGEL_VALIDATION_DIR", raising=False)
    # a validation/ in the current directory is not the shipped one: never looked at
    assert main(["validate", "list"]) == 0
    out = capsys.readouterr().out
    assert "evil" not in out and "layer_vs_reference" in out
    # asked for by name it is listed, from the file's text alone
    assert main(["validate", "list", "--dir", str(folder)]) == 0
    out = capsys.readouterr().out
    assert "evil" in out and "lists fine" in out
    assert not marker.exists()


def test_validate_dir_that_does_not_exist_is_one_line(tmp_path, capsys):
    assert main(["validate", "list", "--dir", str(tmp_path / "nowhere")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "nowhere" in err


def test_transient_failure_is_reported_on_stderr(tmp_path, capsys):
    sets = ["mesh.cells=[2, 2, 2]", "mesh.order=1", "solver.newton_maxit=1", "time.dt_min=1e-6",
            "output.figures=false"]
    args = ["run", str(ROOT / "studies" / "cube_method1.toml"), "--out", str(tmp_path / "r"), "--quiet"]
    for s in sets:
        args += ["--set", s]
    assert main(args) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("splitgel: numerical failure: ") and "tbar = 0" in err


def test_static_failing_before_its_first_point_is_exit_1_and_says_why(tmp_path, capsys):
    out = tmp_path / "r"
    code = main(["run", str(ROOT / "studies" / "free_swelling.toml"), "--out", str(out), "--quiet",
                 "--set", "solver.newton_maxit=1"])
    err = capsys.readouterr().err
    assert code == 1, err
    assert err.count("\n") == 1 and "limit point" not in err and "solver.newton_maxit" in err
    assert json.loads((out / "summary.json").read_text())["status"] == "failed"


def test_log_line_is_never_glued_to_the_progress_line():
    stream = io.StringIO()
    progress = Progress(enabled=True, stream=stream)
    handler = ProgressAwareHandler()
    handler.setStream(stream)
    handler.setFormatter(logging.Formatter("%(message)s"))
    progress.update("tbar = 0.5 / 1", force=True)
    handler.emit(logging.makeLogRecord({"msg": "a warning"}))
    progress.done()
    # the progress line is cleared, the log line stands alone, the progress line comes back
    assert stream.getvalue() == "\r\x1b[2Ktbar = 0.5 / 1\r\x1b[2Ka warning\ntbar = 0.5 / 1\n"


def test_demo_folder_replaces_only_its_own_kind(tmp_path):
    demo = tmp_path / "demo"
    with RunFolder(demo, kind="demo"):
        (demo / "timescale.md").write_text("old")
    with RunFolder(demo, kind="demo", overwrite=True):
        assert not (demo / "timescale.md").exists()
    run = tmp_path / "run"
    with RunFolder(run, kind="run"):
        (run / "history.csv").write_text("t\n")
    from splitgel.errors import InputError

    with pytest.raises(InputError, match="not a demo folder"), RunFolder(run, kind="demo", overwrite=True):
        pass
    assert (run / "history.csv").exists()


@pytest.mark.parametrize("cmd", [["equilibrium", "free", "--T", "300", "--out"], ["validate", "--out"],
                                 ["demo", "--out"]])
def test_output_path_that_is_a_file_is_exit_2(tmp_path, capsys, cmd):
    f = tmp_path / "f"
    f.write_text("")
    code = main([*cmd, str(f / "sub")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and str(f) in err, err


def test_demo_without_out_replaces_its_own_folder_and_refuses_a_foreign_one(tmp_path, monkeypatch, capsys):
    import splitgel.timescale as ts

    calls = []

    def fake_compare(out, cells, order, tol, extra, quiet):
        # the real comparison takes minutes: stand in for it, leaving what it leaves (files in out)
        assert sorted(p.name for p in out.iterdir()) == [".splitgel.lock", "splitgel-run.json"]
        (out / "timescale.md").write_text(f"run {len(calls)}")
        calls.append(out)
        return {"rows": [], "sentence": "s"}

    monkeypatch.setattr(ts, "_compare", fake_compare)
    monkeypatch.chdir(tmp_path)
    assert main(["demo"]) == 0
    assert main(["demo"]) == 0  # its own earlier folder: replaced
    assert (tmp_path / "splitgel-demo" / "timescale.md").read_text() == "run 1"
    assert main(["demo", "--out", "splitgel-demo"]) == 2  # an explicit --out is not cleared unasked
    assert main(["demo", "--out", "splitgel-demo", "--overwrite"]) == 0
    capsys.readouterr()
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep")
    assert main(["demo", "--out", str(mine), "--overwrite"]) == 2
    assert "not a splitgel folder" in capsys.readouterr().err
    assert (mine / "notes.txt").read_text() == "keep"
