"""The cheapest cases of validation/stability.py: each ends as described, nothing non-finite is written.

Each case runs ``splitgel run`` in a subprocess on a 2^3 cube (or the 2^3 static block) and
reads history.csv, summary.json and every fields.xdmf frame back.
"""

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _stability():
    name = "splitgel_validation_stability"
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, ROOT / "validation" / "stability.py")
        mod = importlib.util.module_from_spec(spec)
        sys.modules[name] = mod
        spec.loader.exec_module(mod)
    return sys.modules[name]


def _case(name):
    return next(c for c in _stability().CASES if c["name"] == name)


@pytest.mark.parametrize("name,outcome", [
    ("dt = 10 (>> diffusion time)", "reached equilibrium"),
    ("dt = 1e-9 (tiny), method 1", "reached time.end"),
    ("static: load.T ends on the swollen fold 305.8050635 K", "stopped: continuation stopped"),
])
def test_stability_case(tmp_path, name, outcome):
    row = _stability().run_case(_case(name), tmp_path / "run", timeout=120)
    assert row["nonfinite"] == "none", row
    assert row["passed"], row
    assert row["outcome"].startswith(outcome), row["outcome"]


def test_heating_across_the_transition_stops_cleanly(tmp_path):
    """Method 2, 297 -> 310 K: the drained mechanics loses convexity near tbar = 1e-3; a one-line
    stop with the time, exit code 1, and nothing non-finite written.  (Whether the message names
    the cell depends on which failure the last cut-back met: see the stability report.)"""
    row = _stability().run_case(_case("heating 297->310 K, method 2"), tmp_path / "run", timeout=120)
    assert row["nonfinite"] == "none", row
    assert row["outcome"].startswith("stopped: time step fell below dt_min"), row["outcome"]
    assert "at tbar = " in row["outcome"] and "\n" not in row["outcome"]
    assert row["steps"] > 0 and row["cutbacks"] > 0


def test_nonfinite_detector_sees_nan(tmp_path):
    """The read-back itself: a NaN in history.csv or a null in summary.json is reported."""
    st = _stability()
    (tmp_path / "history.csv").write_text("t_s,tbar,volume_ratio\n0,0,1\n1,1,nan\n")
    (tmp_path / "summary.json").write_text('{"final": {"volume_ratio": null}, "probes": {}}')
    bad = st.nonfinite_in_outputs(tmp_path)
    assert any("history.csv row 1 volume_ratio" in b for b in bad)
    assert any("summary.json final.volume_ratio" in b for b in bad)


# ---------------------------------------------------------------- known bugs (reproductions)

def _run(tmp_path, scene, *sets):
    from splitgel.cli import main

    args = ["run", str(ROOT / "studies" / scene), "--out", str(tmp_path), "--quiet"]
    for s in ("mesh.cells=[2, 2, 2]", "mesh.order=1", "output.figures=false", *sets):
        args += ["--set", s]
    main(args)
    import json

    return json.loads((tmp_path / "summary.json").read_text())


def test_failed_first_step_writes_no_null(tmp_path):
    # the split fails at the first step here (the spinodal), which may not be cut below dt0; the coupled
    # Newton goes on to tbar ~1.5.  (With dt0 = dt_min = 1e-6 the first step passes since the corner cell's
    # reconstruction is no longer flattened, and the split fails at the second.)
    s = _run(tmp_path, "cube_method1.toml", "initial.T=297.0", "bath.T=310.0", "time.dt0=1e-5", "time.dt_min=1e-5",
             'time.coupling="fixed-stress"')
    assert s["status"] == "failed" and s["steps"] == 0
    assert s["totals"]["dt_min_used"] is not None


def test_newton_stop_names_the_cell(tmp_path):
    s = _run(tmp_path, "cube_method2.toml", "initial.T=310.0", "bath.T=297.0")
    assert s["status"] == "failed"
    assert "element=" in s["message"] or "cell=" in s["message"], s["message"]


def test_heat_on_distorted_mesh_keeps_the_maximum_principle(tmp_path):
    from splitgel.cli import main

    args = ["run", str(ROOT / "studies" / "cube_heat_only.toml"), "--out", str(tmp_path), "--quiet"]
    for s in ("mesh.cells=[3, 3, 3]", "mesh.distort=0.3", "time.end=5e-4", "output.figures=false",
              "output.checkpoint_every=0"):
        args += ["--set", s]
    assert main(args) == 0
    lo, hi = _stability().field_ranges(tmp_path)["T"]
    assert 283.0 - 1e-6 <= lo and hi <= 303.0 + 1e-6, (lo, hi)


def test_spinodal_start_conserves_solvent_or_stops(tmp_path):
    # heating a swollen gel past the transition (297 -> 310 K, method 1) puts it in the spinodal
    # (dJ/dmu < 0); once accepted with a mass error of ~0.1, now the ledger carries each step's
    # unbooked change and the local error test rejects the anti-diffusive growth: a diagnosed stop
    s = _run(tmp_path, "cube_method1.toml", "initial.T=297.0", "bath.T=310.0", "time.end=1e-6", "time.stop_tol=0")
    assert s["status"] == "failed" or s["mass_error"] < 1e-4, (s["status"], s["mass_error"])
    if s["status"] == "failed":
        assert "spinodal" in s["message"], s["message"]
