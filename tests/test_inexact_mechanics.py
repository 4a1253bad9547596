"""Issue 10 item 1: inexact mechanics inside the fixed-stress loop, kept factorisations across steps.

The loop's fixed point is the monolithic step's only if the state it accepts is an
equilibrium to the mechanics' full tolerance; the intermediate solves may stop early.
So the answer must be the exact loop's (to the tolerances, here ~1e-9), with fewer
linear solves, and the solvent ledger must still close.
"""

import json
from pathlib import Path

import numpy as np
import pytest

from splitgel.cli import main
from splitgel.run.figures import read_history

ROOT = Path(__file__).resolve().parents[1]
M1 = str(ROOT / "studies" / "cube_method1.toml")
# the linear transfer, on which the tolerances below were measured (with the quadratic one the
# two loops' states at time.end differ by 7.6e-8, the step sequences' share of the time error)
SETS = ["mesh.cells=[3, 3, 3]", "mesh.order=2", "time.end=0.5", "time.stop_tol=0",
        "output.xdmf=false", "output.figures=false", 'time.coupling="fixed-stress"', 'solver.field_transfer="linear"']


def _run(out, forcing):
    args = ["run", M1, "--out", str(out), "--quiet"]
    for s in (*SETS, f"time.fs_forcing={forcing}"):
        args += ["--set", s]
    assert main(args) == 0
    return json.loads((out / "summary.json").read_text()), read_history(out / "history.csv")


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("inexact")
    return {f: _run(base / f"f{f}", f) for f in (0.0, 0.1)}


def test_inexact_loop_gives_the_exact_loops_answer(runs):
    (s0, h0), (s1, h1) = runs[0.0], runs[0.1]
    # the error control sees the two loops' different round-off, so their steps differ by
    # ~1e-4 relative, and the states at time.end by that much of the time error (~1e-8)
    assert s1["final"]["volume_ratio"] == pytest.approx(s0["final"]["volume_ratio"], rel=5e-8)
    for p in "ABCD":
        assert s1["probes"][p]["stretch"] == pytest.approx(s0["probes"][p]["stretch"], rel=5e-8)
    # along the way too (the step sequences may differ slightly: compare at common times)
    t = np.linspace(0.01, 0.5, 50)
    v0, v1 = (np.interp(t, h["tbar"], h["volume_ratio"]) for h in (h0, h1))
    assert np.max(np.abs(v1 / v0 - 1)) < 1e-6


def test_inexact_loop_saves_linear_solves_and_keeps_the_ledger(runs):
    (s0, _), (s1, _) = runs[0.0], runs[0.1]
    assert s1["totals"]["linear_solves"] < 0.75 * s0["totals"]["linear_solves"], (s0["totals"], s1["totals"])
    # kept across steps: far fewer factorisations than steps
    assert s1["totals"]["factorizations"] < 0.5 * s1["steps"]
    for s in (s0, s1):
        assert s["mass_error"] < 1e-8
