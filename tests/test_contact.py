"""Self-contact (splitgel.mechanics.contact): derivatives by finite differences, forces by hand.

The penalty force of a slave pushed a depth delta below a straight segment is worked
out by hand (lever rule on the segment); the gap's gradient and Hessian, the pair
stiffness and the mechanics' tangent with contact are checked against central
differences of the quantity they differentiate.
"""

import numpy as np
import pytest
import skfem

from splitgel.errors import InputError
from splitgel.material.params import Gel
from splitgel.mechanics import GelMechanics
from splitgel.mechanics.contact import (
    SelfContact,
    end_weight,
    gap_derivatives,
    penalty_terms,
    smooth_penalty_terms,
    xi_derivatives,
)
from splitgel.mesh import layer

RNG = np.random.default_rng(3)


def test_gap_gradient_and_hessian_match_finite_differences():
    n = 6
    x = RNG.normal(size=(n, 6))
    s = np.where(RNG.random(n) < 0.5, -1.0, 1.0)

    def g_of(y):
        return gap_derivatives(y[:, 0:2], y[:, 2:4], y[:, 4:6], s)

    g, dg, d2g = g_of(x)
    h = 1e-6
    for j in range(6):
        e = np.zeros(6)
        e[j] = h
        gp, dgp, _ = g_of(x + e)
        gm, dgm, _ = g_of(x - e)
        assert np.allclose((gp - gm) / (2 * h), dg[:, j], atol=1e-8)
        assert np.allclose((dgp - dgm) / (2 * h), d2g[:, :, j], atol=1e-7)
    # the Hessian is symmetric (an energy's second derivative)
    assert np.allclose(d2g, d2g.transpose(0, 2, 1))


def test_penalty_force_by_hand():
    # segment from (0, 0) to (2, 0), outside the body above (s = +1: Q d = (0, 2) points up);
    # slave at xi = 0.25, 0.1 below: g = -0.1, pressure eps * 0.1
    eps, w = 50.0, 0.3
    xs, xa, xb = np.array([[0.5, -0.1]]), np.array([[0.0, 0.0]]), np.array([[2.0, 0.0]])
    E, f, K, g = penalty_terms(xs, xa, xb, np.array([1.0]), np.array([w]), eps)
    assert g[0] == pytest.approx(-0.1)
    assert E[0] == pytest.approx(0.5 * w * eps * 0.01)
    # residual = dE/dx: the slave is pushed up by w eps delta, the segment's ends down by the
    # lever rule (1 - xi, xi) of the same force; nothing along the segment (frictionless)
    push = w * eps * 0.1
    assert f[0] == pytest.approx([0.0, -push, 0.0, 0.75 * push, 0.0, 0.25 * push], abs=1e-12)
    # a slave above the segment (a gap) carries nothing
    E2, f2, K2, _ = penalty_terms(np.array([[0.5, 0.1]]), xa, xb, np.array([1.0]), np.array([w]), eps)
    assert E2[0] == 0.0 and not f2.any() and not K2.any()


def test_pair_stiffness_is_the_derivative_of_the_pair_force():
    n = 4
    xa = RNG.normal(size=(n, 2))
    xb = xa + np.array([1.0, 0.2]) + 0.1 * RNG.normal(size=(n, 2))
    xs = xa + 0.5 * (xb - xa) + np.array([0.0, -0.05])  # below: penetrating for s = +1
    s, w = np.ones(n), np.full(n, 0.4)
    x = np.concatenate([xs, xa, xb], axis=1)
    _, f, K, g = penalty_terms(xs, xa, xb, s, w, 10.0)
    assert np.all(g < 0)
    h = 1e-6
    for j in range(6):
        e = np.zeros(6)
        e[j] = h
        fp = penalty_terms((x + e)[:, 0:2], (x + e)[:, 2:4], (x + e)[:, 4:6], s, w, 10.0)[1]
        fm = penalty_terms((x - e)[:, 0:2], (x - e)[:, 2:4], (x - e)[:, 4:6], s, w, 10.0)[1]
        assert np.allclose((fp - fm) / (2 * h), K[:, :, j], atol=1e-6)


def test_projection_derivatives_match_finite_differences():
    x = RNG.normal(size=(5, 6))
    xi, dxi, d2xi = xi_derivatives(x[:, 0:2], x[:, 2:4], x[:, 4:6])
    h = 1e-6
    for j in range(6):
        e = np.zeros(6)
        e[j] = h
        p = xi_derivatives((x + e)[:, 0:2], (x + e)[:, 2:4], (x + e)[:, 4:6])
        m = xi_derivatives((x - e)[:, 0:2], (x - e)[:, 2:4], (x - e)[:, 4:6])
        assert np.allclose((p[0] - m[0]) / (2 * h), dxi[:, j], atol=1e-7)
        assert np.allclose((p[1] - m[1]) / (2 * h), d2xi[:, :, j], atol=1e-6)


def test_end_weights_share_a_slave_between_neighbouring_segments():
    # a straight surface: segment A ends where B starts; a slave near the node is shared
    xi_a = np.linspace(0.96, 1.04, 9)
    phi_a = end_weight(xi_a, 0.05)[0]
    phi_b = end_weight(xi_a - 1.0, 0.05)[0]
    assert np.allclose(phi_a + phi_b, 1.0)


def test_end_weights_are_smooth_so_the_energy_has_no_kink_at_the_ramp_ends():
    """phi and phi' are continuous everywhere (phi' = 0 at both ends of each ramp); phi' and
    phi'' are the derivatives of phi and phi' (central differences)."""
    tol = 0.05
    ends = np.array([-tol, tol, 1.0 - tol, 1.0 + tol])
    for side in (-1e-9, 1e-9):
        phi, dphi, _ = end_weight(ends + side, tol)
        assert np.allclose(phi, [0.0, 1.0, 1.0, 0.0], atol=1e-8) and np.allclose(dphi, 0.0, atol=1e-6)
    xi = np.concatenate([np.linspace(-0.049, 0.049, 7), np.linspace(0.951, 1.049, 7), [0.5]])
    h = 1e-6
    phi, dphi, d2phi = end_weight(xi, tol)
    p, m = end_weight(xi + h, tol), end_weight(xi - h, tol)
    assert np.allclose((p[0] - m[0]) / (2 * h), dphi, rtol=1e-6, atol=1e-6)
    assert np.allclose((p[1] - m[1]) / (2 * h), d2phi, rtol=1e-5, atol=1e-4)
    assert phi[-1] == 1.0 and dphi[-1] == 0.0 and d2phi[-1] == 0.0


def test_smooth_pair_stiffness_in_the_end_ramps_is_the_derivative_of_the_force():
    n = 6
    xa = RNG.normal(size=(n, 2))
    xb = xa + np.array([1.0, 0.1])
    # slaves inside the end ramps of their segments (xi near 0 and 1), penetrating
    xi = np.array([-0.03, -0.01, 0.02, 0.98, 1.01, 1.04])
    xs = xa + xi[:, None] * (xb - xa) + np.array([0.01, -0.04])
    s, w = np.ones(n), np.full(n, 0.4)
    x = np.concatenate([xs, xa, xb], axis=1)

    def terms(y):
        return smooth_penalty_terms(y[:, 0:2], y[:, 2:4], y[:, 4:6], s, w, 10.0, 0.05)

    E, f, K, g, phi = terms(x)
    assert np.all(g < 0) and np.all((phi > 0) & (phi < 1))
    h = 1e-7
    for j in range(6):
        e = np.zeros(6)
        e[j] = h
        Ep, fp = terms(x + e)[:2]
        Em, fm = terms(x - e)[:2]
        assert np.allclose((Ep - Em) / (2 * h), f[:, j], atol=1e-8)
        assert np.allclose((fp - fm) / (2 * h), K[:, :, j], atol=1e-6)


def _two_blocks():
    """Two Q2 unit squares, the upper one (x from 0.2) pressed 0.02 into the lower one's top."""
    p = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.2, 1.01], [1.2, 1.01], [1.2, 2.01], [0.2, 2.01]], float).T
    t = np.array([[0, 1, 2, 3], [4, 5, 6, 7]]).T
    mesh = skfem.MeshQuad(p, t).with_boundaries({"surface": lambda x: np.ones(x.shape[1], bool),
                                                 "base": lambda x: x[1] < 1e-9})
    mech = GelMechanics(mesh, Gel(Nv=0.01), F0=2.0, kind="plane_strain", order=2, bcs={"base": "fixed"},
                        contact={"faces": ["surface"], "penalty": 20.0, "depth": 0.1})
    X = mech.contact.X
    u = 1e-3 * RNG.normal(size=mech.ndofs)  # generic: no pair sits exactly on a segment end
    u.reshape(-1, 2)[X[1] > 1.005, 1] -= 0.03
    u.reshape(-1, 2)[X[1] < 1e-9] = 0.0
    return mech, u


def test_search_pairs_the_pressed_faces_only():
    mech, u = _two_blocks()
    slave, seg = mech.contact.pairs(u)
    X = mech.contact.X
    # slaves: the upper block's bottom nodes over the lower top (x = 0.2, 0.7) and the lower
    # block's top nodes under the upper bottom (x = 0.5, 1); every pair joins the two blocks
    upper = X[1] > 1.005
    assert sorted(np.round(X[0, slave], 9).tolist()) == [0.2, 0.5, 0.7, 1.0]
    for s_, k in zip(slave, seg):
        a, b = mech.contact.segments[k]
        assert upper[s_] != upper[a] and upper[a] == upper[b]
        assert abs(X[1, s_] - (1.01 if upper[s_] else 1.0)) < 1e-12
    nodes, pres = mech.contact.pressures(u)
    # the press is 0.02 (give or take the 1e-3 noise): pressure = penalty x penetration
    assert np.all(np.abs(pres - 20.0 * 0.02) < 20.0 * 5e-3)


def test_mechanics_tangent_with_contact_matches_finite_differences():
    mech, u = _two_blocks()
    T = 303.0
    K = mech.tangent(u, 0.0, T).toarray()
    free = np.flatnonzero(mech.free)
    slave, seg = mech.contact.pairs(u)
    nodes = np.unique(np.concatenate([slave[:3], mech.contact.segments[seg[:3]].ravel()]))
    cols = sorted(set((2 * nodes[:, None] + np.arange(2)).ravel().tolist()) & set(free.tolist()))
    h = 1e-7
    for j in cols:
        e = np.zeros(mech.ndofs)
        e[j] = h
        rp, _ = mech.residual(u + e, 0.0, T)
        rm, _ = mech.residual(u - e, 0.0, T)
        fd = (rp - rm) / (2 * h)
        assert np.allclose(fd[free], K[free, j], atol=1e-6 * np.abs(K[free, j]).max()), j
    # the contact part is not negligible in what was checked
    Kc = mech.contact.tangent(u).toarray()
    assert np.abs(Kc[np.ix_(cols, cols)]).max() > 0.1 * np.abs(K[np.ix_(cols, cols)]).max()
    # Newton's third law: the contact forces sum to zero
    rc = mech.contact.residual(u).reshape(-1, 2)
    assert np.allclose(rc.sum(axis=0), 0.0, atol=1e-13)


def test_contact_refuses_bad_input():
    mesh = layer(2.0, 0.5, [2, 1], kind="quad")
    basis = skfem.CellBasis(mesh, skfem.ElementQuad2())
    with pytest.raises(InputError, match="not boundaries"):
        SelfContact(basis, ["roof"], 10.0)
    with pytest.raises(InputError, match="positive"):
        SelfContact(basis, ["top"], 0.0)
