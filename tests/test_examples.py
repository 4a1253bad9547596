"""Issue 17: every example in examples/ runs at its small size and gets the numbers it claims."""

import runpy
from pathlib import Path

import matplotlib
import numpy as np
import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _run(name, tmp_path, monkeypatch):
    monkeypatch.setenv("SPLITGEL_EXAMPLES_SMALL", "1")
    monkeypatch.setenv("SPLITGEL_EXAMPLES_OUT", str(tmp_path / "out"))
    monkeypatch.chdir(tmp_path)
    matplotlib.use("Agg")
    try:
        return runpy.run_path(str(EXAMPLES / name), run_name="__main__")
    finally:
        import matplotlib.pyplot as plt

        plt.close("all")


def test_every_example_is_a_percent_notebook_with_a_test():
    names = sorted(p.name for p in EXAMPLES.glob("*.py"))
    assert names == ["01_run_a_scene.py", "02_simulate_custom_measurement.py", "03_static_path_from_a_dict.py",
                     "04_timescale_comparison.py", "05_parameter_study_nv.py", "06_read_fields.py"]
    for n in names:
        text = (EXAMPLES / n).read_text()
        assert "format_name: percent" in text and text.count("# %%") >= 3 and "SPLITGEL_EXAMPLES_SMALL" in text


def test_run_a_scene(tmp_path, monkeypatch):
    g = _run("01_run_a_scene.py", tmp_path, monkeypatch)
    run = g["run"]
    assert run.status == "ok" and run.summary["final"]["tbar"] == pytest.approx(0.02, rel=1e-12)
    assert g["analytic"] == pytest.approx(3.067311, abs=1e-6)
    # cooling has swollen the centre most of the way from 2.200703 towards the 283 K stretch
    assert 2.9 < g["centre"] < g["analytic"]
    assert g["centre"] == run.history["D.stretch"].iloc[-1]
    assert (tmp_path / "out" / "cube_method2" / "stretch.png").stat().st_size > 1000
    # a frame every 5 steps (output.every) and the final state, once if it falls on that grid
    steps = len(run.history) - 1
    assert g["last"]["J"].shape == (8,) and g["last"]["frames"] == steps // 5 + 1 + (steps % 5 != 0)


def test_simulate_custom_measurement(tmp_path, monkeypatch):
    g = _run("02_simulate_custom_measurement.py", tmp_path, monkeypatch)
    t, centre = np.array(g["rows"])[:, 0], np.array(g["rows"])[:, 1]
    half = g["start"] + 0.5 * (g["final"] - g["start"])
    assert g["start"] == pytest.approx(2.200703, abs=1e-6) and g["final"] == pytest.approx(3.067311, abs=1e-6)
    # the loop stopped at the first state past half-way: nothing beyond it was computed
    assert centre[-1] >= half > centre[-2] and g["t_half"] == t[-1]
    # diffusion-limited: half-way takes tbar of order one (method 2 needs ~1e-2), cf. README
    assert 1.0 < g["t_half"] < 20.0
    assert not (tmp_path / "runs").exists()  # simulate without out= writes nothing


def test_static_path_from_a_dict(tmp_path, monkeypatch):
    g = _run("03_static_path_from_a_dict.py", tmp_path, monkeypatch)
    # 307 K is past the turning point of the swollen branch (305.805 K): the path stops before it
    assert list(g["T_fem"]) == [285.0, 295.0, 305.0]
    assert np.max(np.abs(g["stretch_fem"] / g["analytic"] - 1)) < 1e-9


def test_timescale_comparison(tmp_path, monkeypatch):
    g = _run("04_timescale_comparison.py", tmp_path, monkeypatch)
    # both limits end at the analytic 283 K stretch; diffusion is the slow process by far
    for r in g["runs"].values():
        assert r.summary["probes"]["D"]["stretch"] == pytest.approx(g["final"], abs=5e-5)
    assert 2.5 < np.log10(g["ratio"]) < 4.5


def test_parameter_study_over_nv(tmp_path, monkeypatch):
    g = _run("05_parameter_study_nv.py", tmp_path, monkeypatch)
    got = [r[1] for r in g["rows"]]
    for nv, stretch, analytic, _, _ in g["rows"]:
        assert stretch == pytest.approx(analytic, abs=1e-4), nv
    assert got[0] > got[1] > got[2]  # a stiffer network swells less


def test_reading_fields_back(tmp_path, monkeypatch):
    g = _run("06_read_fields.py", tmp_path, monkeypatch)
    profiles = g["profiles"]
    assert len(profiles) >= 2 and profiles[0][0] == 0.0
    # the frames are the run's: the last one's J at the centre cell equals the field file's last frame
    assert profiles[-1][2][0] == pytest.approx(g["run"].frame()["J"][np.argmin(
        np.linalg.norm(g["run"].frame()["points"][g["run"].frame()["cells"]].mean(axis=1), axis=1))], rel=1e-12)
    # swelling enters from the bath: at the last frame J grows outward along the diagonal
    assert np.all(np.diff(profiles[-1][2]) > 0)
