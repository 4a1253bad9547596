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
