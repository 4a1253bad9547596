"""The analytic studies (Figs. 3-5, the paper's quoted values) run and return the checked numbers."""

import numpy as np
import pytest

import fig3_free_swelling
import fig4_uniaxial
import fig5_s33
import paper_values

PNG = b"\x89PNG\r\n\x1a\n"


def png_ok(path):
    data = open(path, "rb").read()
    return data[:8] == PNG and len(data) > 5000


def test_fig3(tmp_path):
    r = fig3_free_swelling.main(tmp_path)
    assert png_ok(tmp_path / "fig3_free_swelling.png")
    assert r["stretch_303"] == pytest.approx(2.200703, abs=1e-6)
    assert r["stretch_283"] == pytest.approx(3.067311, abs=1e-6)
    (J1, T1), (J2, T2) = r["turning_points"]
    assert (J1, T1) == pytest.approx((1.758277, 304.7377), abs=1e-4)
    assert (J2, T2) == pytest.approx((4.055781, 305.8051), abs=1e-4)
    # the FEM arc-length S-curve drawn over it: both folds, on T(J) all along
    fem = r["fem_arclength"]
    assert fem["max_abs_T_err"] <= 1e-6
    (Jf1, Tf1), (Jf2, Tf2) = fem["folds"]
    assert (Jf1, Tf1) == pytest.approx((J2, T2), abs=1e-6)
    assert (Jf2, Tf2) == pytest.approx((J1, T1), abs=1e-6)


def test_fig4(tmp_path):
    r = fig4_uniaxial.main(tmp_path)
    assert png_ok(tmp_path / "fig4_uniaxial.png")
    assert r["lam0=1"]["lateral_stretch"] == pytest.approx(3.972486, abs=1e-6)
    assert r["lam0=2"]["lateral_stretch"] == pytest.approx(0.817915, abs=1e-6)
    assert len(r["lam0=1"]["turning_points"]) == len(r["lam0=2"]["turning_points"]) == 2
    for key in ("lam0=1", "lam0=2"):
        fem = r[key]["fem_arclength"]
        assert fem["max_abs_T_err"] <= 1e-6
        assert np.allclose(sorted(fem["folds"]), sorted(r[key]["turning_points"]), rtol=0, atol=1e-6)


def test_fig5(tmp_path):
    r = fig5_s33.main(tmp_path)
    assert png_ok(tmp_path / "fig5_s33.png")
    assert r["lam0=1"]["s33_kT_nu"] == pytest.approx(-0.009366, abs=1e-6)
    assert r["lam0=2"]["s33_kT_nu"] == pytest.approx(0.024896, abs=1e-6)
    assert r["lam0=1"]["s33_kT0_nu"] == pytest.approx(-0.009366 * 283 / 300, abs=1e-6)
    assert r["lam0=2"]["s33_kT0_nu"] == pytest.approx(0.024896 * 310 / 300, abs=1e-6)


def test_paper_values(tmp_path):
    r = paper_values.main(tmp_path)
    assert png_ok(tmp_path / "paper_values.png")
    rows = {row["quantity"]: row for row in r["rows"]}
    assert rows["free stretch at 283 K"]["eq54"] == pytest.approx(3.067311, abs=1e-6)
    assert rows["free stretch at 283 K"]["paper"] == 3.137
    assert rows["T where free stretch = 3.137 (K)"]["eq54"] == pytest.approx(280.0, abs=0.05)
    assert rows["mu of the 303 K gel at 283 K"]["eq54"] == pytest.approx(-0.0160537, abs=1e-7)
