"""Static scenes through the CLI: the FEM path on the analytic uniaxial state, stop at the fold."""

import json
from pathlib import Path

import meshio
import pytest

from splitgel.cli import main
from splitgel.equilibrium import uniaxial
from splitgel.material import Gel
from splitgel.run.figures import read_history

ROOT = Path(__file__).resolve().parents[1]


def test_uniaxial_lam0_2_scene_follows_the_analytic_state_and_stops_at_the_fold(tmp_path):
    code = main(["run", str(ROOT / "studies" / "uniaxial_lam0_2.toml"), "--out", str(tmp_path), "--quiet"])
    assert code == 1  # the path ends at a limit point: a diagnosed stop, not a crash
    s = json.loads((tmp_path / "summary.json").read_text())
    assert "limit point" in s["message"]
    eq = uniaxial(Gel(Nv=0.01), 2.0)
    h = read_history(tmp_path / "history.csv")
    assert len(h["T"]) >= 5
    for T, J in zip(h["T"], h["J_mean"]):
        (state,) = [st for st in eq.states_at(T) if st.stable and st.J > 4.0]
        assert J == pytest.approx(state.J, rel=1e-6)
    fold = max(tp.T for tp in eq.turning_points())
    assert s["stopped_at"]["T"] == pytest.approx(fold, abs=0.05)
    assert (tmp_path / "figures" / "path.png").exists()
    with meshio.xdmf.TimeSeriesReader(str(tmp_path / "fields.xdmf")) as reader:
        reader.read_points_cells()
        assert reader.num_steps == len(h["T"])


def test_static_scene_needs_a_path(tmp_path, capsys):
    code = main(["run", str(ROOT / "studies" / "uniaxial_lam0_2.toml"), "--out", str(tmp_path),
                 "--set", "load.T=[]"])
    assert code == 2 and "load.T" in capsys.readouterr().err


def test_solver_snap_follows_the_jump_through_the_swollen_fold_to_the_collapsed_state(tmp_path):
    """Heating past the swollen fold (305.805 K): parameter stepping stops there; with
    solver.snap the failed Newton solve is followed by the energy descent to the one stable
    state left, the collapsed one, and the path ends on the analytic collapsed branch."""
    from splitgel.equilibrium import free_swelling

    sets = ["load.T=[300.0, 304.0, 305.5, 306.0, 308.0, 310.0]", "output.xdmf=false", "output.figures=false"]

    def run(out, *extra):
        args = ["run", str(ROOT / "studies" / "free_swelling.toml"), "--out", str(out), "--quiet"]
        for s in sets + list(extra):
            args += ["--set", s]
        return main(args), json.loads((out / "summary.json").read_text())

    code, s = run(tmp_path / "plain")
    assert code == 1 and "limit point" in s["message"]
    code, s = run(tmp_path / "snap", "solver.snap=true")
    assert code == 0 and s["status"] == "ok"
    h = read_history(tmp_path / "snap" / "history.csv")
    eq = free_swelling(Gel(Nv=0.01), 0.0)
    for T, J in zip(h["T"], h["J_mean"]):
        (state,) = [st for st in eq.states_at(T) if st.stable and (st.J > 4.0) == (T < 305.805)]
        assert J == pytest.approx(state.J, rel=1e-6)
    assert h["J_mean"][3] < 1.5 < 4.0 < h["J_mean"][2]  # the jump, between 305.5 and 306 K
