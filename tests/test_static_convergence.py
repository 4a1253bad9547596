"""Fast version of validation/static_convergence.py: the smooth annulus against its 1-D reference."""

import static_convergence as sc


def test_radial_reference_self_consistent():
    a = sc.radial_reference(tol=1e-10, nodes=2001).sol(sc.RO)[0]
    b = sc.radial_reference(tol=1e-8, nodes=501).sol(sc.RO)[0]
    assert abs(a - b) < 1e-11 * abs(a)
    assert a > 0  # swells outward from the held wall
    assert sc._check_stresses() < 1e-12


def test_annulus_rates_and_q2_beats_q1():
    ref = sc.radial_reference()
    rows = sc.annulus_rows({1: [4, 8, 16], 2: [2, 4, 8]}, ref)
    q1 = [r for r in rows if r["series"] == "Q1"]
    q2 = [r for r in rows if r["series"] == "Q2"]
    for key in ("error", "error_L2"):
        for rate in sc.rates([r[key] for r in q1]):
            assert abs(rate - 2.0) < 0.3, (key, rate)
    for rate in sc.rates([r["error_L2"] for r in q2]):
        assert abs(rate - 3.0) < 0.3, rate
    for rate in sc.rates([r["error"] for r in q2]):
        assert rate > 3.0, rate
    assert sc.q2_beats_q1(rows, "error_L2") and sc.q2_beats_q1(rows, "error")
    # Q2 at 54 dofs beats Q1 at 68 dofs by more than 2x in L2
    assert q2[1]["error_L2"] < 0.5 * q1[2]["error_L2"]
    assert all(r["uz_max"] < 1e-10 * r["u_outer"] for r in rows)  # the 1-D solution is exact in z
