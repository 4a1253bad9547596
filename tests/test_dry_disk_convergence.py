"""The dry disks' mesh study (validation/dry_disk_convergence.py): its extrapolation, and the order on coarse meshes.

``richardson`` must recover a manufactured sequence ``t(h) = t* + c h^p`` exactly, and refuse a
sequence that does not converge monotonically.  On the B03 disk at 5 x 2, 10 x 4 and 20 x 8
cells the volume's t90 and t99 must fall with the mesh at an observed order between 1.5 and
2.5 (measured: 1.95 and 2.04), toward limits within 0.5 % of the ones the full study
extrapolates from 20 x 8 to 80 x 32 (501.4 and 1387.3).
"""

from __future__ import annotations

import math

import pytest

import dry_disk_convergence as study


@pytest.mark.parametrize("p", [1.0, 1.8, 2.0, 3.0])
def test_richardson_recovers_a_manufactured_limit_and_order(p):
    t = [7.5 + 0.3 * h**p for h in (1.0, 0.5, 0.25)]
    lim, order = study.richardson(*t)
    assert lim == pytest.approx(7.5, rel=1e-12)
    assert order == pytest.approx(p, rel=1e-10)


def test_richardson_refuses_a_sequence_that_does_not_converge():
    assert all(math.isnan(x) for x in study.richardson(1.0, 2.0, 1.5))
    assert all(math.isnan(x) for x in study.richardson(1.0, 1.5, 2.5))


def test_the_coarse_ladder_converges_at_second_order_toward_the_full_limit(tmp_path):
    runs = [study._times("B03", (n, m), tmp_path / f"d{n}")[0] for n, m in ((5, 2), (10, 4), (20, 8))]
    for i, full in ((1, 501.44), (2, 1387.3)):
        t = [r["volume"][i] for r in runs]
        assert t[0] > t[1] > t[2]
        lim, order = study.richardson(*t)
        assert 1.5 < order < 2.5
        assert lim == pytest.approx(full, rel=5e-3)
