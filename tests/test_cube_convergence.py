"""The cubes' mesh study (validation/cube_convergence.py): its extrapolation, and the coarse ladder.

``richardson`` must recover a manufactured ``t(h) = t* + c h^p`` on the study's unequal
ratios (h = 1/6, 1/8, 1/12) and refuse a sequence that does not converge monotonically.  On
the method-1 cube at 3^3, 4^3 and 6^3 uniform Q2 cells the volume's t90 and D's t99 must fall
with the mesh at an observed order between 1.5 and 3.5 (measured: 2.30 and 2.10) toward
limits within 0.5 % of the full study's, from 6^3 / 8^3 / 12^3 (15.636 and 47.016,
docs/accuracy.md).
"""

from __future__ import annotations

import math

import pytest

import cube_convergence as study


@pytest.mark.parametrize("p", [1.0, 1.5, 2.0, 3.0])
def test_richardson_recovers_a_manufactured_limit_and_order_on_unequal_ratios(p):
    hs = [1 / 6, 1 / 8, 1 / 12]
    lim, order = study.richardson(hs, [7.5 + 0.3 * h**p for h in hs])
    assert lim == pytest.approx(7.5, rel=1e-10)
    assert order == pytest.approx(p, rel=1e-8)


def test_richardson_refuses_a_sequence_that_does_not_converge():
    hs = [1 / 6, 1 / 8, 1 / 12]
    assert all(math.isnan(x) for x in study.richardson(hs, [1.0, 2.0, 1.5]))


def test_the_coarse_ladder_converges_toward_the_full_limits(tmp_path):
    runs = {n: study._times("cube_method1", n, 1.0, tmp_path / f"c{n}") for n in (3, 4, 6)}
    for q, i, full in (("volume", 1, 15.636), ("D", 2, 47.016)):
        t = [runs[n][0][q][i] for n in (3, 4, 6)]
        assert t[0] > t[1] > t[2]
        lim, order = study.richardson([1 / 3, 1 / 4, 1 / 6], t)
        assert 1.5 < order < 3.5
        assert lim == pytest.approx(full, rel=5e-3)
    assert max(r[1]["mass_error"] for r in runs.values()) < 1e-8
