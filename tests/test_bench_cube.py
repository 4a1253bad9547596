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
                "krylov_per_solve": 0.0, "peak_rss_MB": 1.0}
    monkeypatch.setattr(bench, "_run_isolated", fake)
    first = bench.run(tmp_path, quick=True)
    assert len(calls) == len(bench.QUICK) and not first.passed
    calls.clear()
    second = bench.run(tmp_path, quick=True)
    assert calls == [(1, 8)]  # only the failed size again
    assert [r["dofs"] for r in second.rows] == [r["dofs"] for r in first.rows]
