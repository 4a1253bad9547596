"""Creasing of the bonded layer (studies/crease_layer.py, small version): flat until it folds, then a closed crease.

Independent checks: before the surface folds the strip is the analytic flat bonded layer
(the thickness ratio its mu was computed for, docs/model.md section 5); the seeded
dimple is symmetric about x = 2, so the crease must sit there; self-contact must close
the fold (penetration far below the surface cells) and carry a pressure; the onset lies
between the incompressible crease and wrinkle thresholds' neighbourhood (2.0 < h/H < 3.6).
The measured onset of the full scene and its sensitivity are in validation/creasing.py.
"""

import pytest

import crease_layer


@pytest.fixture(scope="module")
def path():
    return crease_layer.crease_path(crease_layer.SMALL)


def test_flat_layer_until_the_fold(path):
    rows = path["rows"]
    assert rows[0]["h_over_H"] == pytest.approx(1.5, rel=2e-3)
    assert rows[1]["h_over_H"] == pytest.approx(2.0, rel=2e-3)
    assert rows[0]["creases"] == rows[1]["creases"] == 0


def test_the_seeded_surface_folds_into_a_closed_crease(path):
    on = path["onset"]
    assert path["status"] == "ok", path["message"]
    assert on is not None, "no contact on the small strip"
    assert 2.0 < on["h_over_H"] < 3.6
    assert on["creases"] == 1
    # the dimple's symmetry line
    assert float(on["crease_x"]) == pytest.approx(2.0, abs=0.01)
    # closed by contact: a pressure, and a penetration far below the top cell (0.047 at 8 cells, grading 6)
    assert on["max_pressure"] > 0 and on["max_penetration"] < 1e-3
    assert on["depth_max"] > 0.05


@pytest.fixture(scope="module")
def energetic():
    return crease_layer.energetic_threshold(["mesh.cells=[32, 8]"], crease_layer.ENERGY_UP_SMALL,
                                            crease_layer.ENERGY_DOWN_SMALL)


def test_a_closed_crease_is_favourable_before_it_can_nucleate(energetic):
    """Up past the snap and back down: the creased state's grand potential is below the smooth
    one's at the same bath mu down to the energetic threshold, which lies well below the
    snap (the nucleation onset); measured on this strip 2.128 against a snap at 2.69."""
    r = energetic
    assert r["message"] == "done"
    assert r["snap"] is not None and r["snap"] > 2.6
    favourable = [x for x in r["rows"] if 2.3 <= x["flat"] <= 2.65]
    assert favourable and all(x["dPi"] < 0 and x["contact_pairs"] > 0 for x in favourable)
    assert r["threshold"] is not None and 2.0 < r["threshold"] < 2.3 < r["snap"]


def test_the_crease_reopens_on_unloading_and_leaves_the_smooth_state(energetic):
    r = energetic
    assert r["opens_below"] is not None and 2.0 <= r["opens_below"] < r["threshold"]
    reopened = [x for x in r["rows"] if x["contact_pairs"] == 0]
    assert reopened and all(x["depth_max"] == 0 for x in reopened)
    # the unloaded surface is the smooth branch again: the same energy (no memory of the fold)
    assert r["smooth_mismatch"] < 1e-9


@pytest.fixture(scope="module")
def rough():
    # the quick rough strip of validation/creasing.py: 16 wide, 64x8, a random cosine series top
    # (amplitude 0.004, shortest wavelength 1)
    return crease_layer.rough_path((64, 8), 0.004, 1.0, 1, ratios=[1.5, 2.0, 2.4, 2.5, 2.6])


def test_a_rough_top_creases_in_several_places_with_closed_folds(rough):
    """Flat to the analytic layer until the first fold, then creases at separate places of the
    strip, each closed by contact; measured: first contact between 2.4 and 2.5, five creases
    by 2.6 (their mean spacing 1.3 current thicknesses)."""
    rows = rough["rows"]
    assert rough["status"] == "ok", rough["message"]
    before = [r for r in rows if r["creases"] == 0]
    assert all(r["h_over_H"] == pytest.approx(r["h_over_H_flat"], rel=1e-4) for r in before)
    on = rough["onset"]
    assert on is not None and 2.4 < on["h_over_H_flat"] < 2.68  # below the smooth seed's nucleation
    last = rows[-1]
    xs = [float(x) for x in last["crease_x"].split(";")]
    assert last["creases"] >= 3 and min(b - a for a, b in zip(xs, xs[1:])) > 1.0  # apart, not one fold's flanks
    assert last["max_pressure"] > 0 and last["max_penetration"] < 1e-3
    assert last["spacing_current"] == pytest.approx(last["spacing"] / last["h_over_H_flat"])
    # the profile is the whole contact surface (Q2: two segments a cell), from one symmetry side to the other
    x, y = rough["profiles"][-1]
    assert len(x) == 2 * 64 + 1 and x[0] == pytest.approx(0.0, abs=1e-9) and x[-1] == pytest.approx(16.0)


def test_the_study_script_runs_and_checks_the_flat_layer(tmp_path):
    # the script's own check compares the first load point with the analytic flat layer at its mu
    # (the shipped scene starts at h/H = 1.25, --small at 1.5; a fixed 1.5 failed the default run)
    crease_layer.main(["--small", "--out", str(tmp_path / "r"), "--set", "load.mu=[-0.152903, -0.091888, -0.076612]"])
    assert (tmp_path / "r" / "crease.csv").exists() and (tmp_path / "r" / "figures" / "crease_layer.png").exists()


def test_the_rough_scene_file_is_the_study_rough_strip():
    """studies/crease_rough.toml is crease_layer.rough_overrides() written out: the same problem
    (mesh, seed, load path with the analytic flat layer's mu, contact, solver), only its name,
    probes and output differ."""
    import splitgel

    study = splitgel.load_scene(crease_layer.SCENE, crease_layer.rough_overrides())
    shipped = splitgel.load_scene(crease_layer.SCENE.parent / "crease_rough.toml")
    for sec in set(study) - {"scene", "output"}:
        assert shipped[sec] == study[sec], sec
    assert shipped["scene"]["physics"] == study["scene"]["physics"]
    assert shipped["scene"]["kind"] == study["scene"]["kind"]
