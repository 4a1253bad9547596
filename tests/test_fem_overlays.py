"""Fast checks of studies/fem_overlays.py: FEM on the analytic curves, stops at the folds, UHYPER contrast."""

import importlib.util
from pathlib import Path

import pytest

from splitgel.equilibrium import free_swelling, uniaxial
from splitgel.material import Gel

_spec = importlib.util.spec_from_file_location(
    "fem_overlays", Path(__file__).resolve().parents[1] / "studies" / "fem_overlays.py")
fo = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fo)

GEL = Gel.preset("B03")


@pytest.mark.parametrize("heating", [True, False])
def test_free_swelling_path_stops_at_turning_point(heating):
    start, tg = (283.0, [295.0, 310.0]) if heating else (310.0, [300.0, 283.0])
    pts, stop, _ = fo.fem_path(GEL, "free", start, tg, cells=1)
    e_l, _ = fo._errors(pts, free_swelling(GEL), False)
    assert e_l < 1e-6
    tp = fo._fold(free_swelling(GEL), heating)
    assert stop is not None and abs(stop - tp.T) < 0.05


@pytest.mark.parametrize("lam0", [1.0, 2.0])
def test_uniaxial_heating_matches_analytic_and_stops_at_fold(lam0):
    eq = uniaxial(GEL, lam0)
    pts, stop, _ = fo.fem_path(GEL, "uniaxial", 283.0, [295.0, 310.0], cells=1, lam0=lam0)
    e_l, e_s = fo._errors(pts, eq, True)
    assert e_l < 1e-6 and e_s < 1e-6
    assert abs(stop - fo._fold(eq, True).T) < 0.05


def test_uniaxial_lam0_2_at_310K_checked_values():
    pts, stop, _ = fo.fem_path(GEL, "uniaxial", 310.0, [310.0, 309.0], cells=1, lam0=2.0)
    assert stop is None and [p["T"] for p in pts] == [310.0, 309.0]
    assert pts[0]["lateral"] == pytest.approx(0.817915, rel=1e-6)  # docs/model.md section 5
    assert pts[0]["s33"] == pytest.approx(0.024896, rel=1e-4)
    s = uniaxial(GEL, 2.0).states_at(309.0)[0]
    assert pts[1]["lateral"] == pytest.approx(s.extra["lateral_stretch"], rel=1e-6)
    assert pts[1]["s33"] == pytest.approx(s.extra["s33"], rel=1e-6)


def test_uhyper_contrast():
    assert fo.uhyper_reference_T(1.0, GEL) is None  # lam0 = 1: J = 1 is dry, impossible at every T
    assert fo.uhyper_sweeps(GEL, 1.0) is None
    T2 = fo.uhyper_reference_T(2.0, GEL)
    assert T2 == pytest.approx(304.593, abs=1e-3) and T2 < 305.8051
    # lam0 = 2 from UHYPER's isotropic reference: heating stops at the swollen fold
    sw = fo.uhyper_sweeps(GEL, 2.0, cells=1, step=5.0)
    assert abs(sw["heating"]["stop_T"] - fo._fold(uniaxial(GEL, 2.0), True).T) < 0.05
    assert sw["cooling"]["stop_T"] is None and sw["heating"]["max_rel_err_lateral"] < 1e-6
    # imposing l3 = lam0 on the isotropic free state by ramping: measured to converge (no failure)
    r = fo.uhyper_start(1.0, 283.0, GEL, steps=10)
    assert not r["reference_ok"] and r["ramp_converged"]
    assert r["lateral"] == pytest.approx(3.972486, rel=1e-6)
    r = fo.uhyper_start(2.0, 310.0, GEL, steps=10)
    assert not r["reference_ok"] and r["ramp_converged"]
    assert r["lateral"] == pytest.approx(0.817915, rel=1e-6)
    assert r["s33"] == pytest.approx(0.024896, rel=1e-4)
