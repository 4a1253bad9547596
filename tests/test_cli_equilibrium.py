"""``splitgel equilibrium``: JSON shape, checked numbers, files, and bad input -> exit 2."""

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from splitgel.cli import main

ROOT = Path(__file__).resolve().parents[1]


def run_json(capsys, *argv):
    assert main(["equilibrium", *argv, "--json"]) == 0
    out = capsys.readouterr().out
    return json.loads(out)  # exactly one JSON document, nothing else on stdout


def test_free_json_shape_and_values(capsys):
    d = run_json(capsys, "free", "--T", "303")
    assert set(d) == {"states", "turning_points"}
    (s,) = d["states"]
    assert set(s) == {"T", "J", "stretch", "stable"}
    assert s["stretch"] == pytest.approx(2.200703, abs=1e-6)
    assert s["J"] == pytest.approx(s["stretch"] ** 3, rel=1e-14)
    assert s["stable"] is True
    tps = [(round(t["J"], 6), round(t["T"], 4)) for t in d["turning_points"]]
    assert tps == [(1.758277, 304.7377), (4.055781, 305.8051)]


def test_free_three_states_in_the_window(capsys):
    d = run_json(capsys, "free", "--T", "305.2")
    assert [s["stable"] for s in d["states"]] == [True, False, True]


@pytest.mark.parametrize("lam0,T,lateral,s33", [("1", "283", 3.972486, -0.009366),
                                                 ("2", "310", 0.817915, 0.024896)])
def test_uniaxial_json(capsys, lam0, T, lateral, s33):
    d = run_json(capsys, "uniaxial", "--lam0", lam0, "--T", T)
    (s,) = d["states"]
    assert set(s) == {"T", "J", "stretch", "stable", "lateral_stretch", "s33"}
    assert s["lateral_stretch"] == pytest.approx(lateral, abs=1e-6)
    assert s["s33"] == pytest.approx(s33, abs=1e-6)


def test_layer_range_json(capsys):
    d = run_json(capsys, "layer", "--lam0", "2", "--T-range", "300", "312", "--points", "13")
    assert {s["T"] for s in d["states"]} == {float(t) for t in range(300, 313)}
    for s in d["states"]:
        assert set(s) == {"T", "J", "stretch", "stable", "thickness_stretch", "s11"}
        assert s["J"] == pytest.approx(4 * s["thickness_stretch"], rel=1e-14)
    assert all(300 <= t["T"] <= 312 for t in d["turning_points"]) and len(d["turning_points"]) == 2


def test_gel_preset_and_Nv_override(capsys):
    b07 = run_json(capsys, "free", "--gel", "B07", "--T", "297")["states"][0]
    nv = run_json(capsys, "free", "--Nv", "0.003", "--T", "297")["states"][0]
    assert b07 == nv
    over = run_json(capsys, "free", "--gel", "B07", "--Nv", "0.01", "--T", "303")["states"][0]
    assert over["stretch"] == pytest.approx(2.200703, abs=1e-6)


def test_table_output(capsys):
    assert main(["equilibrium", "uniaxial", "--lam0", "1", "--T", "283"]) == 0
    out = capsys.readouterr().out
    assert "lateral_stretch" in out and "3.972485" in out and "turning points" in out


def test_out_writes_csv_and_png(tmp_path, capsys):
    out = tmp_path / "eq"
    assert main(["equilibrium", "free", "--T-range", "280", "312", "--points", "33", "--out", str(out)]) == 0
    rows = list(csv.DictReader(open(out / "equilibrium.csv")))
    assert len(rows) > 33 and {"T", "J", "stretch", "stable"} <= set(rows[0])
    png = (out / "equilibrium.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 5000


BAD = [
    (["free", "--Nv", "0", "--T", "300"], "Nv"),
    (["free", "--Nv", "-1", "--T", "300"], "Nv"),
    (["uniaxial", "--lam0", "0", "--T", "300"], "lam0"),
    (["layer", "--lam0", "-1", "--T", "300"], "lam0"),
    (["uniaxial", "--T", "300"], "--lam0"),
    (["free", "--lam0", "1", "--T", "300"], "--lam0"),
    (["free", "--T", "nan"], "positive finite"),
    (["free", "--T", "inf"], "positive finite"),
    (["free", "--T", "0"], "positive finite"),
    (["free", "--T-range", "300", "290"], "LO < HI"),
    (["free", "--mu", "0.5", "--T-range", "280", "300"], "no equilibrium state"),
    (["free", "--T", "warm"], "invalid float"),
    (["free"], "required"),
    (["free", "--gel", "B99", "--T", "300"], "invalid choice"),
]


def exit_code(argv):
    """Exit code of the CLI, whether it returns (InputError) or exits (argparse)."""
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code


@pytest.mark.parametrize("argv,word", BAD)
def test_bad_input_exit_2_one_line(capsys, argv, word):
    assert exit_code(["equilibrium", *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and word in err and "Traceback" not in err


def test_subprocess_round_trip():
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    ok = subprocess.run([sys.executable, "-m", "splitgel", "equilibrium", "uniaxial", "--lam0", "2",
                         "--T", "310", "--json"], capture_output=True, text=True, env=env, timeout=60)
    assert ok.returncode == 0, ok.stderr
    (s,) = json.loads(ok.stdout)["states"]
    assert s["s33"] == pytest.approx(0.024896, abs=1e-6)
    bad = subprocess.run([sys.executable, "-m", "splitgel", "equilibrium", "uniaxial", "--T", "310"],
                         capture_output=True, text=True, env=env, timeout=60)
    assert bad.returncode == 2
    assert bad.stderr.count("\n") == 1 and "Traceback" not in bad.stderr and "--lam0" in bad.stderr
