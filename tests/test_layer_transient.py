"""Fast version of validation/layer_vs_reference.py: the constrained layer, methods 1 and 2.

Coarse (4 Q2 cells through the thickness, loose step control): the 90 % time
within 5 % of the independent 1-D reference (whose t90 differs from the converged
FEM by far less), and the equilibrium thickness equal to the analytic
J_layer(283 K) / J0 = 3.74345 / 2.200703 = 1.70103.  The full refinement study
is ``splitgel validate layer_vs_reference``.
"""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "validation"))

import layer_vs_reference as V  # noqa: E402

H_FINAL = 1.7010268  # 3.74345 / 2.200703


@pytest.fixture(scope="module")
def refs():
    # 200 cells: t90 within ~1e-4 of the 400-cell value, and fast
    return {m: V.reference(m, cells=200) for m in ("method1", "method2")}


def _check(row, ref, tol_t90):
    hist, h_final = ref
    assert row["status"] == "ok"
    assert h_final == pytest.approx(H_FINAL, abs=1e-6)
    t90_ref = V.fraction_time(hist.t, hist.thickness, 0.9, h_final)
    assert row["t90"] == pytest.approx(t90_ref, rel=tol_t90)
    assert row["final_thickness"] == pytest.approx(H_FINAL, abs=1e-4)


def test_layer_method1(tmp_path, refs, monkeypatch):
    monkeypatch.setattr(V, "reference", lambda m, cells=200: refs[m])
    row = V.run_case("method1", N=4, max_change=0.03, tol=1e-8, dt_max=2.0, workdir=tmp_path)
    _check(row, refs["method1"], 0.05)
    assert row["mass_error"] < 5e-6  # measured 2.0e-6 at tol = 1e-8 on this coarse run


def test_layer_method2(tmp_path, refs, monkeypatch):
    monkeypatch.setattr(V, "reference", lambda m, cells=200: refs[m])
    row = V.run_case("method2", N=4, max_change=0.02, tol=1e-5, workdir=tmp_path)
    _check(row, refs["method2"], 0.05)
