"""Frictionless self-contact of a 2-D free surface: node-to-segment penalty.

A crease is a fold of the free surface onto itself.  Without contact the two
flanks of the fold pass through each other; with it they close and press.

The surface (the boundary facets named in ``faces``) is cut into straight
**segments** between consecutive surface nodes (a Q2 edge gives two: vertex-mid,
mid-vertex), and every surface node is a **slave** that may not enter the body
through a segment that does not contain it.  For a slave ``x_s`` and a segment
``(x_a, x_b)`` with ``d = x_b - x_a``, ``r = x_s - x_a``, ``L = |d|``:

    xi = r . d / L^2           (projection, the pair counts for -0.05 <= xi <= 1.05)
    g  = s (Q d) . r / L       (signed gap, Q the +90 degree rotation, s = +-1 so
                                that g > 0 outside the body)

and a penetrating pair (``g < 0`` and ``-g`` below the search depth) stores the
energy ``phi(xi) w_s eps g^2 / 2``: ``w_s`` is the slave's tributary length in the
mesh state, so ``p = -eps g`` is the contact pressure (kT/nu, force per length per
unit out-of-plane depth), and ``phi`` the segment's end weight (:func:`end_weight`,
smooth, so that a slave passing from one segment to the next leaves the energy C1).
The residual is the energy's gradient and the tangent its Hessian, both exact for a
fixed set of pairs (the pairs are searched anew at every evaluation; a pair enters at
``g = 0`` or at the end of a ramp, where its energy and force vanish, or by the facing
test, which is not smooth):

    dg/dr = s Q d / L,   dg/dd = -s (Q r / L + c d / L^3),   c = (Q d) . r
    d2g/dr dd = s (Q / L - Q d d^T / L^3)
    d2g/dd2   = s ((Q r d^T + d (Q r)^T) / L^3 - c I / L^3 + 3 c d d^T / L^5)

Everything here is vectorised over pairs; :class:`SelfContact` holds the surface
and maps to the global displacement dofs (layout ``dim * node + component``, the
one of :class:`~splitgel.mechanics.gel_mechanics.GelMechanics`).
"""

from __future__ import annotations

import logging

import numpy as np
import scipy.sparse as sp

from ..errors import InputError

log = logging.getLogger(__name__)

#: +90 degree rotation: Q d is the left normal of d
_Q = np.array([[0.0, -1.0], [1.0, 0.0]])
#: chain rule to x = (x_s, x_a, x_b) from (r, d): r = x_s - x_a, d = x_b - x_a
_B = np.zeros((4, 6))
_B[0:2, 0:2], _B[0:2, 2:4] = np.eye(2), -np.eye(2)
_B[2:4, 2:4], _B[2:4, 4:6] = -np.eye(2), np.eye(2)


def project(xs, xa, xb):
    """Projection parameter ``xi`` and unsigned-orientation gap ``c / L`` of slaves on segments.

    Parameters
    ----------
    xs, xa, xb : ndarray (..., 2)
        Slave point, segment start and end.

    Returns
    -------
    xi, h : ndarray (...)
        ``xi = r.d / L^2`` and ``h = (Q d).r / L`` (positive on the left of ``d``).
    """
    d, r = xb - xa, xs - xa
    L2 = np.einsum("...i,...i->...", d, d)
    xi = np.einsum("...i,...i->...", r, d) / L2
    h = (d[..., 0] * r[..., 1] - d[..., 1] * r[..., 0]) / np.sqrt(L2)
    return xi, h


def gap_derivatives(xs, xa, xb, sign):
    """Gap ``g``, its gradient and Hessian with respect to ``(x_s, x_a, x_b)`` (6 coordinates).

    Parameters
    ----------
    xs, xa, xb : ndarray (n, 2)
    sign : ndarray (n,)
        ``s = +-1``: the side of the segment that is outside the body.

    Returns
    -------
    g : ndarray (n,)
    dg : ndarray (n, 6)
    d2g : ndarray (n, 6, 6)
    """
    d, r = xb - xa, xs - xa
    L = np.sqrt(np.einsum("ni,ni->n", d, d))
    Qd, Qr = d @ _Q.T, r @ _Q.T
    c = np.einsum("ni,ni->n", Qd, r)
    s = np.asarray(sign, float)
    g = s * c / L
    L1, L3, L5 = L[:, None], L[:, None, None] ** 3, L[:, None, None] ** 5
    g_r = s[:, None] * Qd / L1
    g_d = -s[:, None] * (Qr / L1 + c[:, None] * d / L1**3)
    ddT = np.einsum("ni,nj->nij", d, d)
    H_rd = s[:, None, None] * (_Q[None] / L[:, None, None] - np.einsum("ij,nj,nk->nik", _Q, d, d) / L3)
    H_dd = s[:, None, None] * ((np.einsum("ni,nj->nij", Qr, d) + np.einsum("ni,nj->nij", d, Qr)) / L3
                               - c[:, None, None] * np.eye(2)[None] / L3 + 3.0 * c[:, None, None] * ddT / L5)
    B = _B
    grd = np.concatenate([g_r, g_d], axis=1)  # (n, 4)
    H = np.zeros((len(g), 4, 4))
    H[:, 0:2, 2:4] = H_rd
    H[:, 2:4, 0:2] = H_rd.transpose(0, 2, 1)
    H[:, 2:4, 2:4] = H_dd
    return g, grd @ B, np.einsum("ai,nab,bj->nij", B, H, B)


def xi_derivatives(xs, xa, xb):
    """Projection ``xi = r.d / L^2``, its gradient (n, 6) and Hessian (n, 6, 6) in ``(x_s, x_a, x_b)``."""
    d, r = xb - xa, xs - xa
    L2 = np.einsum("ni,ni->n", d, d)
    rd = np.einsum("ni,ni->n", r, d)
    xi = rd / L2
    L2a, L4 = L2[:, None], L2[:, None, None] ** 2
    x_r = d / L2a
    x_d = r / L2a - 2.0 * rd[:, None] * d / L2a**2
    I2 = np.eye(2)[None]
    ddT = np.einsum("ni,nj->nij", d, d)
    H_rd = I2 / L2[:, None, None] - 2.0 * ddT / L4
    H_dd = (-2.0 * (np.einsum("ni,nj->nij", r, d) + np.einsum("ni,nj->nij", d, r)) / L4
            - 2.0 * rd[:, None, None] * I2 / L4 + 8.0 * rd[:, None, None] * ddT / (L4 * L2[:, None, None]))
    H = np.zeros((len(xi), 4, 4))
    H[:, 0:2, 2:4] = H_rd
    H[:, 2:4, 0:2] = H_rd.transpose(0, 2, 1)
    H[:, 2:4, 2:4] = H_dd
    return xi, np.concatenate([x_r, x_d], axis=1) @ _B, np.einsum("ai,nab,bj->nij", _B, H, _B)


def end_weight(xi, tol):
    """Partition-of-unity weight of a segment at projection ``xi``, and its first two derivatives.

    1 inside ``[tol, 1 - tol]``, falling to 0 over ``[-tol, tol]`` and ``[1 - tol, 1 + tol]``
    along the smoothstep ``3 t^2 - 2 t^3``: at the node between two segments of a straight
    surface the weights of the two add up to 1, so a slave slides from one to the next
    without a jump of the energy (a minimum-gap choice of one segment would jump), and
    with zero slope at both ends of a ramp the energy has no kink there either.  (Linear
    ramps put kinks in the energy at ``xi = +-tol``; an energy descent can stop on such a
    kink with a residual that no step lowers.)
    """
    lo = np.clip((xi + tol) / (2 * tol), 0.0, 1.0)
    hi = np.clip((1.0 + tol - xi) / (2 * tol), 0.0, 1.0)
    rising = lo < hi
    t = np.where(rising, lo, hi)
    dt = np.where(rising, 1.0, -1.0) / (2 * tol)
    phi = t * t * (3.0 - 2.0 * t)
    dphi = 6.0 * t * (1.0 - t) * dt
    d2phi = np.where((t > 0) & (t < 1), (6.0 - 12.0 * t) * dt * dt, 0.0)
    return phi, dphi, d2phi


def smooth_penalty_terms(xs, xa, xb, sign, weight, eps, tol):
    """Energy, force and stiffness of slave-segment candidates with end weights.

    ``E = phi(xi) w eps g_-^2 / 2`` (``g_- = min(g, 0)``, ``phi`` of :func:`end_weight`);
    force ``dE/dx`` and stiffness ``d2E/dx2`` with the derivatives of both ``g`` and ``xi``.
    """
    g, dg, d2g = gap_derivatives(xs, xa, xb, sign)
    xi, dxi, d2xi = xi_derivatives(xs, xa, xb)
    phi, dphi, d2phi = end_weight(xi, tol)
    gm = np.minimum(g, 0.0)
    k = np.asarray(weight, float) * float(eps)
    on = (g < 0.0).astype(float)
    E = 0.5 * k * phi * gm**2
    f = (k * phi * gm)[:, None] * dg + (0.5 * k * dphi * gm**2)[:, None] * dxi
    outer = np.einsum("ni,nj->nij", dg, dxi)
    K = ((k * phi * on)[:, None, None] * np.einsum("ni,nj->nij", dg, dg) + (k * phi * gm)[:, None, None] * d2g
         + (k * dphi * gm)[:, None, None] * (outer + outer.transpose(0, 2, 1))
         + (0.5 * k * dphi * gm**2)[:, None, None] * d2xi
         + (0.5 * k * d2phi * gm**2)[:, None, None] * np.einsum("ni,nj->nij", dxi, dxi))
    return E, f, K, g, phi


def penalty_terms(xs, xa, xb, sign, weight, eps):
    """Energy, force vector (n, 6) and stiffness (n, 6, 6) of penetrating pairs.

    ``E = w eps g^2 / 2`` for ``g < 0`` (zero otherwise); the force is ``dE/dx`` and the
    stiffness ``w eps (dg dg^T + g d2g)``.
    """
    g, dg, d2g = gap_derivatives(xs, xa, xb, sign)
    gm = np.minimum(g, 0.0)
    k = np.asarray(weight, float) * float(eps)
    on = (g < 0.0).astype(float)
    E = 0.5 * k * gm**2
    f = (k * gm)[:, None] * dg
    K = (k * on)[:, None, None] * np.einsum("ni,nj->nij", dg, dg) + (k * gm)[:, None, None] * d2g
    return E, f, K, g


class SelfContact:
    """Frictionless node-to-segment self-contact of the named boundary faces of a 2-D mesh.

    Parameters
    ----------
    basis : skfem.CellBasis
        The scalar basis of the displacement (its nodes are the contact nodes).
    faces : sequence of str
        Boundary names of the surface that may fold onto itself.
    penalty : float
        ``eps`` (kT/nu per mesh length): contact pressure per unit penetration.
    depth : float, optional
        Largest penetration that still counts as contact (mesh lengths); default: twice
        the largest segment length in the mesh state (deeper points are far parts of the
        body seen through it, not contact).
    relax : bool
        Tells the mechanics to retry a failed Newton solve by a damped descent of the
        energy (the snap of a crease, :mod:`splitgel.mechanics.relax`).
    """

    def __init__(self, basis, faces, penalty, depth=None, relax=True):
        mesh = basis.mesh
        if mesh.dim() != 2:
            raise InputError("contact is implemented for 2-D (plane-strain) meshes only")
        if not (np.isfinite(penalty) and penalty > 0):
            raise InputError(f"contact.penalty must be positive, got {penalty!r}")
        known = mesh.boundaries or {}
        missing = [f for f in faces if f not in known]
        if missing:
            raise InputError(f"contact.faces {missing} are not boundaries of the mesh (it has: "
                             f"{', '.join(sorted(known))})")
        self.eps = float(penalty)
        self.relax = bool(relax)
        self.facing = 0.5  # -cos of the smallest angle between facing normals (120 degrees)
        # the end weights' overlap: a slave facing a node of the other flank (a node-to-node
        # fold, e.g. of a symmetric mesh) is shared by the two segments at that node
        self.xi_tol = 0.05
        facets = np.unique(np.concatenate([np.asarray(known[f]) for f in faces]))
        vdofs = basis.nodal_dofs[0]
        fdofs = basis.facet_dofs[0] if basis.facet_dofs.size else None
        segs, sgn = [], []
        X = basis.doflocs
        cent = mesh.p[:, mesh.t].mean(axis=1)
        for f in facets:
            a, b = vdofs[mesh.facets[0, f]], vdofs[mesh.facets[1, f]]
            chain = [a, fdofs[f], b] if fdofs is not None else [a, b]
            # outward: from the owning element's centroid to the facet
            out = X[:, chain].mean(axis=1) - cent[:, mesh.f2t[0, f]]
            d = X[:, b] - X[:, a]
            s = 1.0 if (_Q @ d) @ out > 0 else -1.0
            for i in range(len(chain) - 1):
                segs.append((chain[i], chain[i + 1]))
                sgn.append(s)
        self.segments = np.array(segs, dtype=int)  # (nseg, 2) scalar node ids
        self.sign = np.array(sgn)
        self.nodes = np.unique(self.segments)
        L0 = np.linalg.norm(X[:, self.segments[:, 1]] - X[:, self.segments[:, 0]], axis=0)
        w = np.zeros(X.shape[1])
        np.add.at(w, self.segments[:, 0], 0.5 * L0)
        np.add.at(w, self.segments[:, 1], 0.5 * L0)
        self.weight = w  # tributary length per node (mesh state)
        self.min_segment = float(L0.min())
        # deep enough to see a node a few load steps through the surface; the facing test
        # keeps far parts of the body seen through it out
        self.depth = float(depth) if depth else 2.0 * float(L0.max())
        self.X = X
        self.last = {"pairs": 0, "max_pressure": 0.0, "max_penetration": 0.0}
        log.info("contact on %s: %d nodes, %d segments, penalty %g, depth %g", ", ".join(faces),
                 len(self.nodes), len(self.segments), self.eps, self.depth)

    def positions(self, u):
        """Current positions (2, nnodes) of every node of the basis."""
        return self.X + np.asarray(u).reshape(-1, 2).T

    def normals(self, x):
        """Outward unit normals (2, nseg) of the segments at the node positions ``x`` (2, nnodes)."""
        d = x[:, self.segments[:, 1]] - x[:, self.segments[:, 0]]
        n = self.sign * (_Q @ d)
        return n / np.linalg.norm(n, axis=0)

    def pairs(self, u):
        """Active pairs at the state ``u``: ``(slave, segment)`` index arrays.

        For each surface node: among the segments that do not contain it, onto which it
        projects inside (-0.05 < xi < 1.05) and below which it lies by less than ``depth``,
        all of them (their end weights share a slave between neighbouring segments); slave
        and segment must face each other (outward normals more than 120 degrees apart).
        """
        x = self.positions(u)
        xs = x[:, self.nodes].T[:, None, :]
        xa, xb = x[:, self.segments[:, 0]].T[None], x[:, self.segments[:, 1]].T[None]
        xi, h = project(xs, xa, xb)
        g = h * self.sign[None]
        own = (self.segments[None, :, 0] == self.nodes[:, None]) | (self.segments[None, :, 1] == self.nodes[:, None])
        # facing surfaces only: the slave's outward normal against the segment's (a fold's
        # flanks face each other; a node seen through the body near a corner does not)
        nm = self.normals(x)
        acc = np.zeros_like(x)
        np.add.at(acc.T, self.segments[:, 0], nm.T)
        np.add.at(acc.T, self.segments[:, 1], nm.T)
        ns = acc[:, self.nodes]
        ns = ns / np.maximum(np.linalg.norm(ns, axis=0), 1e-300)
        facing = (ns.T @ nm) < -self.facing
        ok = (xi > -self.xi_tol) & (xi < 1.0 + self.xi_tol) & (g < 0.0) & (-g < self.depth) & ~own & facing
        i, k = np.nonzero(ok)
        return self.nodes[i], k

    def _terms(self, u):
        slave, seg = self.pairs(u)
        if slave.size == 0:
            self.last = {"pairs": 0, "max_pressure": 0.0, "max_penetration": 0.0}
            return None
        x = self.positions(u)
        a, b = self.segments[seg, 0], self.segments[seg, 1]
        E, f, K, g, phi = smooth_penalty_terms(x[:, slave].T, x[:, a].T, x[:, b].T, self.sign[seg],
                                               self.weight[slave], self.eps, self.xi_tol)
        nodes = np.stack([slave, a, b], axis=1)  # (n, 3)
        dofs = (2 * nodes[:, :, None] + np.arange(2)).reshape(-1, 6)
        # a slave's penetration: its pairs' gaps weighted by their end weights (a pair at the far
        # end of its ramp, weight 0, is inert however deep it seems)
        pen = np.zeros(self.X.shape[1])
        np.add.at(pen, slave, phi * np.maximum(0.0, -g))
        self.last = {"pairs": int(slave.size), "max_pressure": float(self.eps * pen.max()),
                     "max_penetration": float(pen.max())}
        return E, f, K, dofs, slave, g, phi, pen

    def energy(self, u):
        """Penalty energy at ``u``."""
        t = self._terms(u)
        return 0.0 if t is None else float(t[0].sum())

    def residual(self, u):
        """Contact force on every displacement dof (ndofs,)."""
        r = np.zeros(np.asarray(u).size)
        t = self._terms(u)
        if t is not None:
            np.add.at(r, t[3].ravel(), t[1].ravel())
        return r

    def tangent(self, u):
        """Contact stiffness (CSR, ndofs x ndofs) for the pairs active at ``u``."""
        n = np.asarray(u).size
        t = self._terms(u)
        if t is None:
            return sp.csr_matrix((n, n))
        dofs, K = t[3], t[2]
        rows = np.repeat(dofs, 6, axis=1).ravel()
        cols = np.tile(dofs, (1, 6)).ravel()
        return sp.csr_matrix((K.ravel(), (rows, cols)), shape=(n, n))

    def pressures(self, u):
        """``(slave node ids, contact pressure eps (-g))`` of the active pairs at ``u``."""
        t = self._terms(u)
        if t is None:
            return np.zeros(0, int), np.zeros(0)
        # per slave: the pressure of its segments, shared by their end weights
        p = self.eps * t[7]
        nodes = np.unique(t[4])
        nodes = nodes[p[nodes] > 0]
        return nodes, p[nodes]
