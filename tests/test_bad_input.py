"""Bad input through the command line and the runner: exit code 2, one line on stderr, no traceback.

tests/test_scene.py checks the loader's messages; these go through ``splitgel run`` (the CLI
in-process, and once as a subprocess), so the errors the runner raises while building the
mesh, the probes and the initial state are covered too.
"""

import subprocess
import sys
from pathlib import Path

import pytest

from splitgel.cli import main

ROOT = Path(__file__).resolve().parents[1]
M1 = str(ROOT / "studies" / "cube_method1.toml")
M2 = str(ROOT / "studies" / "cube_method2.toml")
STATIC = str(ROOT / "studies" / "free_swelling.toml")
SMALL = ["mesh.cells=[2, 2, 2]", "mesh.order=1"]


def cli(capsys, scene, out, *sets, extra=()):
    args = ["run", str(scene), "--out", str(out), "--quiet", *extra]
    for s in (*SMALL, *sets):
        args += ["--set", s]
    code = main(args)
    cap = capsys.readouterr()
    return code, cap.err


def assert_one_clean_line(code, err, match):
    assert code == 2, err
    assert "Traceback" not in err
    assert err.count("\n") == 1 and err.endswith("\n"), repr(err)
    assert err.startswith("splitgel: error: ") or err.startswith("splitgel run: error: "), err
    assert match in err, err


# (id, scene, overrides, expected fragment)
OVERRIDE_CASES = [
    ("unknown key", M1, ["time.ends=3"], "did you mean 'time.end'"),
    ("unknown section", M1, ["materail.Nv=0.01"], "did you mean 'material'"),
    ("wrong type Nv", M1, ["material.Nv='a'"], "material.Nv must be a finite number"),
    ("wrong type cells", M1, ["mesh.cells='abc'"], "mesh.cells"),
    ("wrong type physics", M1, ["scene.physics=3"], "scene.physics"),
    ("Nv zero", M1, ["material.Nv=0"], "material.Nv must be positive"),
    ("Nv negative", M1, ["material.Nv=-0.01"], "material.Nv must be positive"),
    ("D zero", M1, ["material.D=0"], "material.D must be positive"),
    ("D negative", M2, ["material.D=-1e-8"], "material.D must be positive"),
    ("initial T below chi fit", M1, ["initial.T=200"], "outside the range the chi fit"),
    ("bath T above chi fit", M1, ["bath.T=400"], "outside the range the chi fit"),
    ("load T above chi fit", STATIC, ["load.T=[290, 500]"], "outside the range the chi fit"),
    ("stretch J<1", M1, ["initial.stretch=0.9"], "J = l1 l2 l3 <= 1"),
    ("stretch J=1", M1, ["initial.stretch=[1, 1, 1]"], "J = l1 l2 l3 <= 1"),
    ("stretch anisotropic J<1", M1, ["initial.stretch=[2.0, 0.5, 0.9]"], "J = l1 l2 l3 <= 1"),
    ("probe outside", M1, ["output.probes.Z=[2.0, 2.0, 2.0]"], "probe Z"),
    ("probe outside static", STATIC, ["output.probes.Z=[-1.0, 0.5, 0.5]"], "outside the body"),
    ("no bath face", M1, ["bath.faces=[]"], "bath.faces"),
    ("bath face not on mesh", M1, ["bath.faces=['top']"], "boundary 'top' is not on the mesh"),
    ("bc face not on mesh", M2, ["bc.bottom='fixed'"], "boundary 'bottom' is not on the mesh"),
    ("missing mesh file", M1, ["mesh.shape='file'", "mesh.file='/nonexistent/gel.msh'"], "mesh file"),
    ("bad --set syntax", M1, ["material.Nv"], "--set expects KEY=VALUE"),
    ("Nv nan", M1, ["material.Nv=nan"], "material.Nv must be a finite number"),
    ("D inf", M1, ["material.D=inf"], "material.D must be a finite number"),
    ("initial T nan", M1, ["initial.T=nan"], "initial.T must be a finite number"),
    ("stretch word", M1, ["initial.stretch='banana'"], "initial.stretch must be"),
    ("faces not a list", M1, ["bath.faces='xmax'"], "bath.faces must be a list"),
    ("no equilibrium at initial mu", M1, ["initial.mu=5.0"], "no equilibrium state at initial.T"),
    ("initial T in the transition window", M1, ["initial.T=305.0"], "2 stable states"),
]


@pytest.mark.parametrize("scene,sets,match", [c[1:] for c in OVERRIDE_CASES], ids=[c[0] for c in OVERRIDE_CASES])
def test_bad_override_exit_2(tmp_path, capsys, scene, sets, match):
    code, err = cli(capsys, scene, tmp_path / "run", *sets)
    assert_one_clean_line(code, err, match)


def test_unknown_key_in_scene_file(tmp_path, capsys):
    p = tmp_path / "s.toml"
    p.write_text('[scene]\nphysics = ["mechanics"]\n[material]\nNu = 0.01\n[load]\nT = [283.0]\n')
    code, err = cli(capsys, p, tmp_path / "run")
    assert_one_clean_line(code, err, "did you mean 'material.Nv'")


# meshio prints "Error: Couldn't read file ..." to stderr before its sys.exit(1); splitgel.mesh.io
# captures that and reports one line.
@pytest.mark.parametrize("suffix,text", [
    (".msh", "$MeshFormat\nthis is not gmsh\n$EndMeshFormat\n$Nodes\ngarbage\n"),
    (".vtk", "# vtk DataFile Version 2.0\nrubbish\nASCII\nDATASET NOTHING\n1 2 3\n"),
    (".msh", ""),
    (".vtu", "<VTKFile><garbage"),
])
def test_malformed_mesh_file_exit_2(tmp_path, capsys, suffix, text):
    f = tmp_path / f"bad{suffix}"
    f.write_text(text)
    code, err = cli(capsys, M1, tmp_path / "run", "mesh.shape='file'", f"mesh.file='{f}'")
    assert_one_clean_line(code, err, "mesh")


def test_missing_scene_file(tmp_path, capsys):
    code, err = cli(capsys, tmp_path / "nope.toml", tmp_path / "run")
    assert_one_clean_line(code, err, "scene file not found")


@pytest.mark.parametrize("text", ["[scene\n", 'physics = ["mechanics"\n', "a = = 1\n", "\x00\x01\x02"])
def test_malformed_toml(tmp_path, capsys, text):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    code, err = cli(capsys, p, tmp_path / "run")
    assert_one_clean_line(code, err, "TOML")


def _subprocess(tmp_path, *sets):
    args = [sys.executable, "-m", "splitgel", "run", M1, "--out", str(tmp_path / "run")]
    for s in (*SMALL, *sets):
        args += ["--set", s]
    return subprocess.run(args, capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("sets", [
    ["material.Nv=0"],
    ["bath.faces=['top']"],
    ["output.probes.Z=[9, 9, 9]"],
], ids=["Nv=0", "bath face", "probe outside"])
def test_subprocess_no_traceback(tmp_path, sets):
    """The real entry point, with logging at its default level (no --quiet, stderr not a terminal)."""
    done = _subprocess(tmp_path, *sets)
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr, done.stderr
    assert done.stderr.startswith("splitgel: error: "), done.stderr
    assert done.stderr.count("\n") == 1, done.stderr
