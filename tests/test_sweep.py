"""``splitgel sweep``: grid and list parsing, case names, results.csv, reruns, failures, a killed worker."""

from __future__ import annotations

import csv
import json
import os
import signal
import threading
import time
from pathlib import Path

import pytest

from splitgel.cli import main
from splitgel.errors import InputError
from splitgel.material.thermal import WATER_AND_PNIPAM, dry_ratios
from splitgel.sweep import Case, cases_from_csv, cases_from_grid, parse_grid

SCENE = Path(__file__).resolve().parents[1] / "studies" / "layer_method1.toml"
#: a few seconds per case
SMALL = ["mesh.cells=[1, 4]", "mesh.order=1", "output.xdmf=false", "output.figures=false"]


def test_grid_values_are_toml_split_on_commas_or_semicolons():
    assert parse_grid("material.Nv=0.002,0.003, 4e-3") == ("material.Nv", ["0.002", "0.003", "4e-3"])
    assert parse_grid("mesh.cells=[4,4,4];[8,8,8]") == ("mesh.cells", ["[4,4,4]", "[8,8,8]"])
    cases = cases_from_grid(["material.Nv=0.002,0.003", "material.D=5e-8,7e-8,9e-8"])
    assert len(cases) == 6
    assert cases[0].values == {"material.Nv": 0.002, "material.D": 5e-8}
    assert cases[-1].values == {"material.Nv": 0.003, "material.D": 9e-8}


@pytest.mark.parametrize("spec", ["material.Nv", "=1,2", "material.Nv=", "material.Nv=1,,2", "mesh.cells=[1,2"])
def test_bad_grid_is_input_error(spec):
    with pytest.raises(InputError):
        cases_from_grid([spec])


def test_case_names_are_deterministic_and_spelling_free():
    a = Case((("material.Nv", "0.003"), ("material.D", "7e-8")))
    b = Case((("material.Nv", "3e-3"), ("material.D", "7.0e-08")))
    c = Case((("material.Nv", "0.004"), ("material.D", "7e-8")))
    assert a.name == b.name != c.name
    assert "/" not in Case((("mesh.cells", "[1, 2]"),)).name


def test_cases_from_csv(tmp_path):
    p = tmp_path / "cases.csv"
    p.write_text("material.Nv,mesh.cells\n0.002,\"[1, 4]\"\n0.003,\"[1, 6]\"\n")
    cases = cases_from_csv(p)
    assert [c.values for c in cases] == [{"material.Nv": 0.002, "mesh.cells": [1, 4]},
                                         {"material.Nv": 0.003, "mesh.cells": [1, 6]}]
    (tmp_path / "bad.csv").write_text("material.Nv\n0.002,3\n")
    with pytest.raises(InputError, match="line 2"):
        cases_from_csv(tmp_path / "bad.csv")


def test_bad_sweep_input_exits_2_with_one_line(tmp_path, capsys):
    # an unknown key is found before any worker starts
    code = main(["sweep", str(SCENE), "--grid", "material.Nvv=0.01,0.02", "--out", str(tmp_path / "s")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "material.Nvv" in err


def test_dry_ratios_from_the_phase_masses():
    # independent: a dry disk of 1 m^3 polymer with J0 = 1.0003, swollen to 30 times its mesh volume
    J0, vr = 1.0003, 30.0
    V_dry, V = 1.0, 30.0 * 1.0003
    m_dry = WATER_AND_PNIPAM.rho_p * V_dry
    m = m_dry + WATER_AND_PNIPAM.rho_s * (V - V_dry)
    v, mr = dry_ratios(vr, J0)
    assert v == pytest.approx(V / V_dry, rel=1e-14)
    assert mr == pytest.approx(m / m_dry, rel=1e-14)


def _rows(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("distributed")
    # the sweep's own settings (one thread per worker); two workers, as on this machine
    from splitgel.sweep.runner import _client

    client, lc = _client(None, 2)
    yield client
    client.close()
    lc.close()
    del distributed


def test_sweep_results_rerun_and_failure(tmp_path, cluster):
    from splitgel.sweep import sweep

    out = tmp_path / "s"
    # three cases; the last cannot finish in 5 steps: a numerical failure, recorded, the sweep goes on
    cases = cases_from_grid(["material.Nv=0.01,0.012"]) + [Case((("material.Nv", "0.011"), ("time.max_steps", "5")))]
    res = sweep(SCENE, cases, out, common=SMALL + ["time.end=30.0"], client=cluster, quiet=True)
    rows = {r["case"]: r for r in _rows(res)}
    assert len(rows) == 3
    for c in cases:
        r = rows[c.name]
        s = json.loads((out / "cases" / c.name / "summary.json").read_text())
        assert r["status"] == s["status"]
        assert float(r["material.Nv"]) == s["resolved"]["material"]["Nv"]
        if s["status"] == "ok":
            # the table holds the run's own final values; V/V_dry is J0 times V/V0
            J0 = s["F0"][0] * s["F0"][1] * s["F0"][2]
            assert float(r["volume_ratio"]) == pytest.approx(s["final"]["volume_ratio"], rel=1e-12)
            assert float(r["volume_ratio_dry"]) == pytest.approx(J0 * s["final"]["volume_ratio"], rel=1e-12)
            assert float(r["top.stretch"]) == pytest.approx(s["probes"]["top"]["stretch"], rel=1e-12)
            assert float(r["wall_time_s"]) > 0
    assert rows[cases[2].name]["status"] == "failed" and "max_steps" in rows[cases[2].name]["message"]
    assert {rows[c.name]["status"] for c in cases[:2]} == {"ok"}
    # the two Nv give different swelling: the table is not one case copied
    assert float(rows[cases[0].name]["volume_ratio"]) != pytest.approx(float(rows[cases[1].name]["volume_ratio"]))
    # a rerun runs nothing: every summary stays as it was
    stamps = {c.name: (out / "cases" / c.name / "summary.json").stat().st_mtime_ns for c in cases}
    res2 = sweep(SCENE, cases, out, common=SMALL + ["time.end=30.0"], client=cluster, quiet=True)
    assert {c.name: (out / "cases" / c.name / "summary.json").stat().st_mtime_ns for c in cases} == stamps
    assert _rows(res2) == _rows(res)


def test_killed_worker_loses_no_case_and_its_case_is_retried(tmp_path, cluster):
    from splitgel.sweep import sweep

    out = tmp_path / "k"
    cases = cases_from_grid(["material.Nv=0.01,0.011"])
    common = SMALL + ["time.end=600.0", "output.checkpoint_every=5"]
    box = {}

    def target():
        box["res"] = sweep(SCENE, cases, out, common=common, client=cluster, quiet=True)

    th = threading.Thread(target=target)
    th.start()
    victim, case = None, None
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and victim is None:
        time.sleep(0.2)
        for c in cases:
            ck = out / "cases" / c.name / "checkpoint" / "manifest.json"
            if ck.exists():
                # the worker processing that case's task
                pids = cluster.run(os.getpid)
                for addr, keys in cluster.processing().items():
                    if any(c.name in str(k) for k in keys):
                        victim, case = pids[addr], c
                break
    assert victim is not None, "no case reached a checkpoint"
    os.kill(victim, signal.SIGKILL)  # mid-case: it has a checkpoint but no summary
    assert not (out / "cases" / case.name / "summary.json").exists()
    th.join(timeout=300)
    assert not th.is_alive()
    rows = {r["case"]: r for r in _rows(box["res"])}
    assert {r["status"] for r in rows.values()} == {"ok"}
    # the retried case resumed from its checkpoint and ended where an uninterrupted run does
    import splitgel

    clean = splitgel.run(SCENE, out=tmp_path / "clean", quiet=True, overrides=[*common, *case.sets])
    assert float(rows[case.name]["volume_ratio"]) == pytest.approx(clean.summary["final"]["volume_ratio"],
                                                                   rel=1e-9)
