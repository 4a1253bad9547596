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
    ("missing mesh file", M1, ["mesh.shape='file'", "mesh.file='/nonexistent/gel.msh'", "mesh.grading=[1.0]"],
     "mesh file"),
    ("graded file mesh", M1, ["mesh.shape='file'", "mesh.file='/nonexistent/gel.msh'"], "only the box, layer and disk"),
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


# -- issue 16, item 4: sizes, mesh files, tolerances, derived quantities ------------------------

@pytest.mark.parametrize("sets,match", [
    (["mesh.cells=[1000, 1000, 1000]"], "expected peak memory"),
    (["mesh.cells=[200, 200, 200]", "mesh.order=2"], "expected peak memory"),
    (["mesh.cells=[40, 40, 40]", "solver.memory_limit_gb=0.01"], "solver.memory_limit_gb"),
], ids=["1e9 cells", "8e6 cells order 2", "override key"])
def test_too_large_is_refused_before_allocating(tmp_path, capsys, sets, match):
    import resource
    import time

    t0, rss0 = time.perf_counter(), resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    code, err = cli(capsys, STATIC, tmp_path / "run", *sets)
    assert_one_clean_line(code, err, match)
    assert "fewer" in err  # says how to go on
    # refused from the estimate, not after trying: quick, and no memory taken
    assert time.perf_counter() - t0 < 5.0
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - rss0 < 100_000  # KB


def test_memory_limit_is_the_smaller_of_total_and_address_space(monkeypatch):
    import resource

    from splitgel.run import setup

    total = setup.memory_limit_bytes(0.0)
    assert total > 0
    monkeypatch.setattr(resource, "getrlimit", lambda what: (2 * 1024**3, resource.RLIM_INFINITY))
    assert setup.memory_limit_bytes(0.0) == min(total, 2 * 1024**3)
    assert setup.memory_limit_bytes(3.0) == 3 * 1024**3


def _write_mesh(path, points, cells):
    import meshio

    meshio.write(str(path), meshio.Mesh(points, [("hexahedron", cells)]))


HEX = [[0, 1, 3, 2, 4, 5, 7, 6]]
CUBE = [[x, y, z] for z in (0.0, 1.0) for y in (0.0, 1.0) for x in (0.0, 1.0)]


@pytest.mark.parametrize("points,cells,match", [
    ([[float("nan"), 0, 0]] + CUBE[1:], HEX, "not finite"),
    (CUBE, [[0, 1, 3, 2, 4, 5, 7, 8]], "refers to point 8"),
    ([[0, 0, 0]] * 8, HEX, "degenerate"),
    ([[x, y, 0.0] for x, y, _ in CUBE], HEX, "degenerate"),
], ids=["NaN coordinate", "out-of-range connectivity", "all points equal", "flat cell"])
def test_bad_mesh_file_contents_exit_2(tmp_path, capsys, points, cells, match):
    import numpy as np

    f = tmp_path / "m.vtu"
    _write_mesh(f, np.array(points, dtype=float), np.array(cells))
    code, err = cli(capsys, STATIC, tmp_path / "run", "mesh.shape='file'", f"mesh.file='{f}'")
    assert_one_clean_line(code, err, match)


@pytest.mark.parametrize("sets,match", [
    (["solver.newton_rtol=-1e-9"], "solver.newton_rtol must be positive"),
    (["solver.transport_tol=-1"], "solver.transport_tol must be positive"),
    (["solver.newton_rtol=0"], "solver.newton_rtol must be positive"),
    (["material.D=1e-320"], "material.D"),
    (["material.D=5e-324"], "material.D"),
    (["scene.length_m=1e300", "material.D=1e-300"], "tbar"),
    (["time.end=1e308", "scene.length_m=1e10"], "time.end"),
    (["solver.memory_limit_gb=-1"], "solver.memory_limit_gb"),
    (['solver.transport_engine="petsc"'], "solver.transport_engine must be one of scipy, fipy"),
    (['solver.transport="cg"'], "solver.transport must be one of lu, gmres-lu"),
], ids=["newton_rtol<0", "transport_tol<0", "newton_rtol=0", "subnormal D", "smallest D", "huge L^2/D",
        "t_s overflow", "negative memory limit", "unknown engine", "unknown transport solver"])
def test_bad_tolerances_and_derived_quantities_exit_2(tmp_path, capsys, sets, match):
    code, err = cli(capsys, M1, tmp_path / "run", *sets)
    assert_one_clean_line(code, err, match)


def test_non_finite_value_is_an_empty_history_field(tmp_path):
    from splitgel.run.directory import RunDirectory

    rd = RunDirectory(tmp_path / "r", {"scene": {}})
    rd.history_row({"a": 1.5, "b": float("nan"), "c": float("inf"), "d": None})
    rd.close()
    assert (tmp_path / "r" / "history.csv").read_text().splitlines() == ["a,b,c,d", "1.5,,,"]
