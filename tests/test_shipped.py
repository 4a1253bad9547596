"""One copy of each scene and validation case, reachable by a pip user from any folder.

``studies/`` and ``validation/`` are the only copies in the repository; the build hook
in setup.py ships them as ``splitgel/_data``.  The wheel layout is tested by running the
hook into a temporary folder and using the package from there, in a fresh interpreter
whose current directory holds a decoy ``validation/`` and ``studies/``.
"""

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest

from splitgel import shipped
from splitgel.cli import main
from splitgel.errors import InputError

ROOT = Path(__file__).resolve().parents[1]


def test_the_scenes_are_the_studies_files():
    assert shipped.studies_dir().resolve() == (ROOT / "studies").resolve()
    assert shipped.scene_names() == sorted(p.stem for p in (ROOT / "studies").glob("*.toml"))
    # nothing in the package keeps a second copy of a scene
    assert not list((ROOT / "splitgel").rglob("*.toml"))


def test_scenes_list_names_each_scene_with_its_first_sentence(capsys):
    assert main(["scenes", "list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == shipped.scene_names()
    row = next(line for line in lines if line.startswith("free_swelling "))
    # "Fig. 3" does not end the sentence; the colon after the parenthesis does
    assert row.split(None, 1)[1] == "Fig. 3 (free swelling)"


def test_scenes_copy_brings_the_mesh_and_the_copy_runs_the_same_scene(tmp_path, capsys):
    from splitgel.scene import load_scene

    assert main(["scenes", "copy", "holey_cell", str(tmp_path / "mine")]) == 0
    written = capsys.readouterr().out.split()
    assert sorted(Path(p).name for p in written) == ["holey_cell.msh", "holey_cell.toml"]
    copy = tmp_path / "mine" / "holey_cell.toml"
    assert copy.read_text() == (ROOT / "studies" / "holey_cell.toml").read_text()
    a, b = load_scene(copy), load_scene(ROOT / "studies" / "holey_cell.toml")
    # the copy reads its own mesh file; apart from that path the scene is the same
    assert Path(a["mesh"]["file"]) == tmp_path / "mine" / "holey_cell.msh"
    a["mesh"]["file"] = b["mesh"]["file"]
    assert a == b


def test_scenes_copy_never_replaces_an_edited_scene_unasked(tmp_path, capsys):
    target = tmp_path / "cube_method1.toml"
    target.write_text("# mine\n")
    assert main(["scenes", "copy", "cube_method1", str(tmp_path)]) == 2
    assert "--overwrite" in capsys.readouterr().err
    assert target.read_text() == "# mine\n"
    assert main(["scenes", "copy", "cube_method1.toml", str(tmp_path), "--overwrite"]) == 0
    assert target.read_text() == (ROOT / "studies" / "cube_method1.toml").read_text()


@pytest.mark.parametrize("name", ["no_such_scene", "../pyproject"])
def test_unknown_scene_names_the_known_ones(name):
    with pytest.raises(InputError, match="known scenes: .*cube_method1"):
        shipped.scene_path(name)


def _hook():
    spec = importlib.util.spec_from_file_location("splitgel_setup_hook", ROOT / "setup.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _build(tmp_path, monkeypatch) -> Path:
    """Run setup.py's build_py into ``tmp_path/lib``, as building the wheel does."""
    from setuptools import find_packages
    from setuptools.dist import Distribution

    monkeypatch.chdir(ROOT)
    dist = Distribution({"name": "splitgel", "packages": find_packages(include=["splitgel*"]),
                         "script_name": "setup.py"})
    cmd = _hook().BuildPyWithData(dist)
    cmd.build_lib = str(tmp_path / "lib")
    cmd.ensure_finalized()
    cmd.run()
    return tmp_path / "lib"


def test_build_ships_studies_and_validation_once_each(tmp_path, monkeypatch):
    data = _build(tmp_path, monkeypatch) / "splitgel" / "_data"
    for folder, patterns in _hook().SHIPPED.items():
        expected = sorted(p.name for pat in patterns for p in (ROOT / folder).glob(pat))
        assert expected, folder
        assert sorted(p.name for p in (data / folder).iterdir()) == expected
    assert (data / "studies" / "holey_cell.msh").read_bytes() == (ROOT / "studies" / "holey_cell.msh").read_bytes()


def test_built_package_lists_its_own_cases_and_scenes_from_any_folder(tmp_path, monkeypatch):
    lib = _build(tmp_path, monkeypatch)
    # a decoy in the current directory: a case whose import would leave a marker
    work = tmp_path / "elsewhere"
    (work / "validation").mkdir(parents=True)
    marker = tmp_path / "decoy-ran"
    (work / "validation" / "decoy.py").write_text(
        f'NAME = "decoy"\nopen({str(marker)!r}, "w").close()\ndef run(out, quick=False):\n    pass\n')
    (work / "studies").mkdir()
    (work / "studies" / "decoy.toml").write_text("# decoy\n")
    env = {k: v for k, v in os.environ.items() if k != "SPLITGEL_VALIDATION_DIR"}
    env["PYTHONPATH"] = str(lib)
    code = ("import splitgel, splitgel.shipped as s, sys; print(splitgel.__file__); print(s.data_root()); "
            "from splitgel.cli import main; main(['validate', 'list']); main(['scenes', 'list']); "
            "from splitgel.validation import discover; print(sorted(discover()))")
    proc = subprocess.run([sys.executable, "-c", code], cwd=work, env=env, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert Path(lines[0]).is_relative_to(lib)
    assert Path(lines[1]) == lib / "splitgel" / "_data"
    listed = {line.split()[0] for line in lines[2:-1]}
    cases = {p.stem for p in (ROOT / "validation").glob("*.py") if not p.name.startswith("_")}
    assert cases - {"layer_reference", "transport_series"} <= listed  # helper modules have no run()
    assert set(shipped.scene_names()) <= listed
    assert "decoy" not in proc.stdout and not marker.exists()
