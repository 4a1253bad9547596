"""The timescale comparison's pieces: embedded scenes and the swelling-time criterion."""

from pathlib import Path

import numpy as np
import pytest

from splitgel.timescale import RUNS, embedded_scene, swelling_time

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("name", [n for _, n in RUNS])
def test_embedded_scenes_are_the_studies_scenes(name):
    """The demo's defaults ship inside the package; they must not drift from studies/."""
    from importlib import resources

    shipped = resources.files("splitgel.scenes").joinpath(name).read_text()
    assert shipped == (ROOT / "studies" / name).read_text()
    assert embedded_scene(name)["scene"]["name"] == name.removesuffix(".toml")


def test_swelling_time_interpolates_the_tolerance_crossing():
    t = np.linspace(0, 10, 1001)
    s = 3.0 - np.exp(-t)  # from 2 towards 3
    assert swelling_time(t, s, 2.0, 3.0, tol=0.01) == pytest.approx(np.log(100), abs=1e-4)
    assert swelling_time(t[:100], s[:100], 2.0, 3.0, tol=0.01) is None
