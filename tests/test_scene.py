"""Scene loading: layering, presets, overrides, strict keys and clean errors."""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from splitgel.errors import InputError
from splitgel.scene import load_scene, parse_override, resolve

STATIC = {"scene": {"physics": ["mechanics"]}, "load": {"T": [283.0]}}


def test_defaults_and_layers():
    s = resolve(STATIC, ["material.Nv=0.005", "load.T=[283, 290]"])
    assert s["material"]["Nv"] == 0.005
    assert s["load"]["T"] == [283, 290]
    assert s["initial"]["stretch"] == "free"


def test_preset_sets_Nv_and_D_unless_given():
    s = resolve({**STATIC, "material": {"gel": "B07"}})
    assert (s["material"]["Nv"], s["material"]["D"]) == (0.003, 7e-8)
    s = resolve({**STATIC, "material": {"gel": "B07", "Nv": 0.02}})
    assert (s["material"]["Nv"], s["material"]["D"]) == (0.02, 7e-8)
    s = resolve(STATIC, ["material.gel=B03"])
    assert s["material"]["Nv"] == 0.01


@pytest.mark.parametrize("doc,overrides,match", [
    ({"materail": {}}, [], r"unknown section 'materail' \(did you mean 'material'\?\)"),
    ({"material": {"Nu": 0.01}}, [], r"did you mean 'material.Nv'"),
    ({}, ["material.Nv=-1"], "material.Nv must be positive"),
    ({}, ["material.D=0"], "material.D must be positive"),
    ({}, ["material.Nv='a'"], "material.Nv must be a finite number"),
    ({}, ["initial.T=200"], "outside the range the chi fit"),
    ({}, ["initial.stretch=0.9"], "J = l1 l2 l3 <= 1"),
    ({}, ["initial.stretch=[1, 1, 1]"], "J = l1 l2 l3 <= 1"),
    ({}, ["mesh.order=3"], "mesh.order must be 1 or 2"),
    ({}, ["scene.physics=['mechanics', 'magic']"], "scene.physics"),
    ({}, ["material.gel=B99"], "material.gel must be one of"),
    ({}, ["bc.top='glued'"], "bc.top must be one of"),
    ({}, ["output.probes.A=[0, 0]"], "output.probes.A must be 3 numbers"),
    ({}, ["nope"], "--set expects KEY=VALUE"),
    ({}, ["time.ends=3"], r"did you mean 'time.end'"),
    ({}, ["mesh.shape='file'", "mesh.file='a.msh'", "mesh.grading=[2.0]"], "only the box, layer and disk"),
    ({}, ["mesh.grading=[2.0, 1.0]"], "mesh.grading must be 1 or 3 positive numbers"),
])
def test_bad_input_is_one_clear_line(doc, overrides, match):
    with pytest.raises(InputError, match=match) as info:
        resolve({**STATIC, **doc}, overrides)
    assert "\n" not in str(info.value)


def test_transient_without_bath_faces_is_rejected():
    with pytest.raises(InputError, match="bath.faces"):
        resolve({"scene": {"physics": ["mechanics", "diffusion"]}})


def test_transport_on_tets_is_rejected():
    with pytest.raises(InputError, match="quad or hex"):
        resolve({"scene": {"physics": ["heat"]}, "mesh": {"element": "tet"}, "bath": {"faces": ["xmax"]}})


def test_static_needs_a_path():
    with pytest.raises(InputError, match="load.T"):
        resolve({"scene": {"physics": ["mechanics"]}})


def test_override_parsing():
    assert parse_override("mesh.cells=[8, 8, 8]") == (["mesh", "cells"], [8, 8, 8])
    assert parse_override("material.gel=B07") == (["material", "gel"], "B07")
    assert parse_override("output.xdmf=false") == (["output", "xdmf"], False)


def test_files(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text('[scene]\nphysics = ["mechanics"]\n[load]\nT = [283.0]\n')
    assert load_scene(p)["load"]["T"] == [283.0]
    with pytest.raises(InputError, match="not found"):
        load_scene(tmp_path / "missing.toml")
    p.write_text("[scene\n")
    with pytest.raises(InputError, match="not valid TOML"):
        load_scene(p)


toml_values = st.recursive(
    st.none().map(lambda _: 0) | st.booleans() | st.integers(-5, 5)
    | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=6),
    lambda children: st.lists(children, max_size=3) | st.dictionaries(st.text(max_size=6), children, max_size=3),
    max_leaves=6,
)
sections = st.sampled_from(["scene", "material", "initial", "bath", "mesh", "bc", "load", "time", "solver",
                            "output", "bogus"])
keys = st.sampled_from(["physics", "Nv", "D", "T", "mu", "stretch", "cells", "order", "end", "probes",
                        "faces", "kind", "gel", "top", "x"])


@settings(max_examples=300, deadline=None)
@given(st.dictionaries(sections, st.dictionaries(keys, toml_values, max_size=4), max_size=4))
def test_random_documents_give_clean_errors_or_valid_scenes(doc):
    try:
        s = resolve(doc)
    except InputError as exc:
        assert "\n" not in str(exc) and str(exc)
        return
    assert s["material"]["Nv"] > 0 and math.isfinite(s["material"]["Nv"])


def test_old_transport_solver_name_is_logged_and_replaced_by_the_honest_one(caplog):
    """"pcg" ran GMRES with a kept LU: a scene file may still say so, with a logged warning."""
    transient = {"scene": {"physics": ["mechanics", "diffusion"]}, "bath": {"faces": ["xmax"], "T": 283.0}}
    with caplog.at_level("WARNING", logger="splitgel.scene.loader"):
        s = resolve(transient, ['solver.transport="pcg"'])
    assert s["solver"]["transport"] == "gmres-lu"
    assert any("deprecated" in r.getMessage() and "gmres-lu" in r.getMessage() for r in caplog.records)
    caplog.clear()
    with caplog.at_level("WARNING", logger="splitgel.scene.loader"):
        s = resolve(transient)
    assert (s["solver"]["transport"], s["solver"]["transport_engine"]) == ("gmres-lu", "scipy")
    assert not caplog.records
