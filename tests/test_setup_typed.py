"""The scene built once into typed objects (issue 15, item 3): :func:`splitgel.run.setup.build_setup`.

The typed setup must carry every key of the defaults table with the dict's value (the
checks are generated from the table, so a key added there is checked without a word
here), its derived quantities must agree with independent formulas, a bath with no
equilibrium must still be one line and exit 2, and no module outside the scene layer and
the setup may read the scene's dict again.
"""

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest

import splitgel
from splitgel.cli import main
from splitgel.coupling.driver import StepControl
from splitgel.equilibrium import free_swelling
from splitgel.errors import InputError
from splitgel.material import law
from splitgel.material.params import Gel
from splitgel.run.model import TABLES, RunSetup, plain
from splitgel.run.setup import build_setup
from splitgel.scene import DEFAULTS, resolve
from splitgel.shipped import scene_names, scene_path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "splitgel"


def _every_key():
    return [(sec, key) for sec, keys in DEFAULTS.items() for key in keys]


@pytest.mark.parametrize("name", scene_names())
def test_the_setup_carries_every_key_of_the_defaults_with_the_dicts_value(name):
    scene = splitgel.load_scene(scene_path(name))
    setup = scene.setup
    for sec, key in _every_key():
        assert plain(getattr(getattr(setup, sec), key)) == scene[sec][key], f"{sec}.{key}"
    assert plain(setup.bc) == scene["bc"]
    # and nothing else: a table's fields are exactly the keys of the defaults, in their order
    for sec, cls in TABLES.items():
        assert [f.name for f in dataclasses.fields(cls)] == list(DEFAULTS[sec])
    assert set(DEFAULTS) <= {f.name for f in dataclasses.fields(RunSetup)}


@pytest.mark.parametrize("sec,key", _every_key(), ids=[f"{s}.{k}" for s, k in _every_key()])
def test_each_key_is_its_own_field(sec, key):
    """A value put under one key of a table is that field's value, and no other field changes."""
    table = resolve({"scene": {"physics": ["mechanics"]}, "load": {"T": [283.0]}})[sec]
    marker = object()
    typed = TABLES[sec].from_table({**table, key: marker})
    assert getattr(typed, key) is marker
    assert all(plain(v) == table[k] for k, v in typed.items() if k != key)


def test_a_key_an_older_checkpoint_lacks_takes_its_default():
    scene = resolve({"scene": {"physics": ["mechanics", "diffusion"]}, "bath": {"faces": ["xmax"]}})
    old = {sec: dict(t) for sec, t in scene.items()}
    del old["contact"], old["solver"]["transport_engine"], old["time"]["fs_forcing"]
    setup = build_setup(old)
    assert setup.contact.faces == () and setup.contact_spec is None
    assert setup.solver.transport_engine == DEFAULTS["solver"]["transport_engine"][0]
    assert setup.step_control.fs_forcing == DEFAULTS["time"]["fs_forcing"][0]


def test_the_setup_is_frozen():
    setup = splitgel.load_scene(scene_path("cube_method1")).setup
    with pytest.raises(dataclasses.FrozenInstanceError):
        setup.time.dt0 = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        setup.F0 = (1.0, 1.0, 1.0)
    assert isinstance(setup.bath.faces, tuple) and isinstance(setup.mesh.cells, tuple)
    with pytest.raises(TypeError):
        setup.output.probes["Z"] = (0.0, 0.0, 0.0)


def test_step_control_takes_every_key_of_the_time_table():
    scene = splitgel.load_scene(scene_path("cube_method1"), {"output.checkpoint_every": 7, "time.dt0": 3e-6})
    ctl = scene.setup.step_control
    assert isinstance(ctl, StepControl)
    assert ctl.t_end == scene["time"]["end"] and ctl.refresh_every == 7
    for key in DEFAULTS["time"]:
        if key != "end":
            assert getattr(ctl, key) == scene["time"][key], f"time.{key}"


def test_derived_quantities_agree_with_the_equilibrium():
    """F0, the bath's jump and tbar's clock, against the free-swelling solution and Eq. 54 by hand."""
    scene = splitgel.load_scene(scene_path("cube_method1"))
    s = scene.setup
    gel = s.gel
    assert gel.Nv == scene["material"]["Nv"] and gel.D == scene["material"]["D"]
    lam = free_swelling(gel, 0.0).state(303.0).stretch
    assert s.F0 == pytest.approx((lam,) * 3, rel=1e-12) and s.J0 == pytest.approx(lam**3, rel=1e-12)
    # the unchanged mesh state at the bath's 283 K: mu = m1(J0, T1) + Nv (l^2 - 1) / J0 (docstring: -0.0160537)
    J0 = lam**3
    mu = float(law.m1(J0, 283.0, gel) + gel.Nv * (lam**2 - 1.0) / J0)
    assert s.mu_init == pytest.approx(mu, rel=1e-12) and s.mu_init == pytest.approx(-0.0160537, abs=1e-7)
    assert s.T_init == 283.0 and s.T_scale == 20.0 and s.mu_scale == pytest.approx(abs(mu), rel=1e-12)
    assert s.time_scale_s == pytest.approx(scene["scene"]["length_m"] ** 2 / scene["material"]["D"], rel=1e-15)
    assert s.symmetry_faces == ("xmin", "ymin", "zmin")
    assert dict(s.mechanics_bcs) == {"xmin": "symmetry", "ymin": "symmetry", "zmin": "symmetry"}
    assert set(s.probes) == set(scene["output"]["probes"])
    for name, x in scene["output"]["probes"].items():
        np.testing.assert_array_equal(s.probes[name], np.asarray(x, float))
    # method 2 (no diffusion): the gel starts at the bath's mu
    m2 = splitgel.load_scene(scene_path("cube_method2")).setup
    assert m2.mu_init == m2.bath.mu and m2.T_init == m2.initial.T


BATH = ["bath.mu=0.5"]  # above any swollen state's mu: the gel would take up solvent for ever


def test_a_bath_with_no_equilibrium_is_found_by_the_build_not_the_loader():
    scene = resolve({"scene": {"physics": ["mechanics", "diffusion"]}, "bath": {"faces": ["xmax"]}}, BATH)
    gel = Gel(**{k: scene["material"][k] for k in ("Nv", "D", "A0", "B0", "A1", "B1")})
    assert not free_swelling(gel, 0.5).states_at(scene["bath"]["T"])
    with pytest.raises(InputError, match="no swollen state is in equilibrium"):
        build_setup(scene)
    with pytest.raises(InputError, match="no swollen state is in equilibrium"):
        splitgel.load_scene(scene_path("cube_method1"), BATH)
    # method 2 never solves the solvent: its bath mu needs no equilibrium
    build_setup(resolve({"scene": {"physics": ["mechanics", "heat"]}, "bath": {"faces": ["xmax"]}}, BATH))


def test_a_bath_with_no_equilibrium_is_one_line_and_exit_2(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["run", str(scene_path("cube_method1")), "--out", str(out), "--quiet",
                 "--set", "mesh.cells=[2, 2, 2]", "--set", BATH[0]])
    err = capsys.readouterr().err
    assert code == 2, err
    assert "Traceback" not in err and err.count("\n") == 1 and err.startswith("splitgel: error: "), repr(err)
    assert "bath.mu = 0.5 kT at bath.T = 283 K: no swollen state is in equilibrium with it" in err
    assert not out.exists()  # refused before the run folder is made


#: a lookup of the scene's dict: scene["..."], scene['...'], rd.scene[...], scene.get(
LOOKUP = re.compile(r"""\bscene\s*(\[\s*["']|\.get\()""")


def _lookups(root: Path) -> list[str]:
    hits = []
    for path in sorted(root.rglob("*.py")):
        rel = path.relative_to(root).as_posix()
        if rel.startswith("scene/") or rel == "run/setup.py":
            continue  # the scene layer and the setup are where the dict is read
        for i, line in enumerate(path.read_text().splitlines(), 1):
            if LOOKUP.search(line):
                hits.append(f"splitgel/{rel}:{i}: {line.strip()}")
    return hits


def test_no_scene_lookup_outside_the_scene_layer_and_the_setup():
    hits = _lookups(PACKAGE)
    assert not hits, "read the typed setup (splitgel.run.setup.build_setup), not the scene's dict:\n" + "\n".join(hits)


def test_the_lookup_check_can_fail(tmp_path):
    """The grep above finds a lookup that comes back, in either quoting and through an attribute."""
    (tmp_path / "run").mkdir()
    (tmp_path / "scene").mkdir()
    (tmp_path / "run" / "x.py").write_text('a = scene["time"]["end"]\nb = rd.scene[\'output\']\nc = scene.get("bc")\n'
                                           "d = setup.time.end\n")
    (tmp_path / "scene" / "y.py").write_text('a = scene["time"]\n')
    (tmp_path / "run" / "setup.py").write_text('a = scene["time"]\n')
    assert [h.split(":")[1] for h in _lookups(tmp_path)] == ["1", "2", "3"]


def test_the_setup_pickles_and_copies():
    """A worker process or a deepcopy gets the same setup (read-only mappings do not pickle by themselves)."""
    import copy
    import pickle

    s = splitgel.load_scene(scene_path("holey_film")).setup
    for t in (pickle.loads(pickle.dumps(s)), copy.deepcopy(s)):
        for f in dataclasses.fields(RunSetup):
            if f.name not in ("resolved", "probes", "step_control", "gel"):
                assert getattr(t, f.name) == getattr(s, f.name), f.name
        assert t.step_control == s.step_control and t.gel == s.gel and dict(t.resolved) == dict(s.resolved)
    assert pickle.loads(pickle.dumps(s.mesh)) == s.mesh
