"""The transient cost benchmark (validation/bench_cube_transient.py): one small run's row adds
up, and the slope fit recovers a known power law."""

import numpy as np
import pytest

import bench_cube_transient as bench


def test_one_row_counts_the_steps_and_splits_the_wall_time():
    row = bench.one(2, 2, 3)
    assert row["dofs"] == bench.dofs(2, 2) == 375
    assert row["steps"] == 3 and row["coupled_steps"] + row["coupled_fallbacks"] == 3
    phases = [row[k] for k in ("transport_per_step_s", "assembly_per_step_s", "solve_per_step_s")]
    assert all(p >= 0 for p in phases)
    assert sum(phases) <= row["wall_per_step_s"] * 1.001
    assert row["other_per_step_s"] == pytest.approx(row["wall_per_step_s"] - sum(phases))
    assert row["linear_solves_per_step"] >= 1 and row["factorizations"] >= 1
    assert row["solver"] in ("superlu", "pardiso") and row["peak_rss_MB"] > 0


def test_slope_of_a_power_law():
    rows = [{"dofs": n, "wall_per_step_s": 3e-5 * n ** 1.5} for n in (1e4, 3e4, 1e5)]
    assert bench.slope(rows) == pytest.approx(1.5, abs=1e-12)
    assert np.isnan(bench.slope(rows[:1]))


def test_finished_sizes_are_kept_and_not_run_again(tmp_path, monkeypatch):
    calls = []

    def fake(order, n, steps):
        calls.append((order, n))
        if (order, n) == (1, 8):
            return {"failed": "exit 1: simulated"}
        return {"dofs": bench.dofs(order, n), "solver": "superlu", "wall_per_step_s": 1e-4 * bench.dofs(order, n),
                "solve_per_step_s": 0.0, "assembly_per_step_s": 0.0, "linear_solves_per_step": 1.0,
                "krylov_per_solve": 0.0, "peak_rss_MB": 1.0, "steps": 5, "wall_s": 1.0, "assembly_s": 0.5,
                "factorizations": 1}
    monkeypatch.setattr(bench, "_run_isolated", fake)
    first = bench.run(tmp_path, quick=True)
    assert len(calls) == len(bench.QUICK) and not first.passed
    calls.clear()
    second = bench.run(tmp_path, quick=True)
    assert calls == [(1, 8)]  # only the failed size again
    assert [r["dofs"] for r in second.rows] == [r["dofs"] for r in first.rows]


def test_a_whole_run_is_judged_against_its_goals():
    row = {"order": 2, "cells": 8, "solver": "superlu", "steps": 208, "wall_s": 55.0, "assembly_s": 11.9,
           "linear_solves_per_step": 7.6, "factorizations": 14, "peak_rss_MB": 760.0}
    text = bench.whole_run(row)
    assert "wall 55.0 s (goal 60 s: met)" in text
    assert "assembly 11.9 s (goal 10 s: not met)" in text
    assert "7.6 (goal 6: not met) linear solves per step" in text
    assert "goal" not in bench.whole_run({**row, "cells": 3})  # no goals for other sizes
    assert text.count("Why:") == 2  # the missed ones say why
    assert "Why:" not in bench.whole_run({**row, "assembly_s": 9.0, "linear_solves_per_step": 5.0})


def test_a_whole_run_to_equilibrium_adds_up():
    row = bench.one(2, 2, 0)
    assert row["steps"] > 20  # the run went on past any fixed count, to equilibrium
    assert row["wall_s"] >= row["wall_per_step_s"] * row["steps"]
    assert row["assembly_s"] == pytest.approx(row["assembly_per_step_s"] * row["steps"])
