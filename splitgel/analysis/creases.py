"""Creases of a free surface: where the surface is in self-contact, how deep the folds are, how far apart.

A **crease** is a run of consecutive surface nodes in self-contact (a contact pressure
on a segment, :meth:`splitgel.mechanics.contact.SelfContact.pressures`), with the
nodes of the fold's flanks between them.  For each crease:

* ``x``: its position, the current x of the fold's tip (the lowest surface point of the
  run), and ``X`` the tip node's mesh coordinate;
* ``depth``: the fold's length below the free surface, the vertical distance from the
  tip to the highest contacting node (the mouth, where the two flanks part);
* ``pressure``: the largest contact pressure on it (kT/nu).

Spacing: a strip with symmetry (mirror) sides at ``x = lo`` and ``x = hi`` repeats as the
mirror images of its creases, so the spacing is measured between neighbours of that
mirrored set (one crease in the middle of a strip of width W is a spacing of W).
"""

from __future__ import annotations

import numpy as np


def surface_chain(contact) -> np.ndarray:
    """Surface node ids in order along the surface (from the segments of a :class:`SelfContact`).

    The segments of a simple open surface form one chain; it is returned from the end
    with the smaller mesh x.
    """
    seg = contact.segments
    nxt = dict(zip(seg[:, 0].tolist(), seg[:, 1].tolist()))
    prv = dict(zip(seg[:, 1].tolist(), seg[:, 0].tolist()))
    # segments of one facet run in facet order; orient the chain by following shared nodes
    adj = {}
    for a, b in seg.tolist():
        adj.setdefault(a, []).append(b)
        adj.setdefault(b, []).append(a)
    ends = [n for n, nb in adj.items() if len(nb) == 1]
    start = min(ends, key=lambda n: contact.X[0, n]) if ends else seg[0, 0]
    chain, seen = [start], {start}
    while True:
        nb = [n for n in adj[chain[-1]] if n not in seen]
        if not nb:
            break
        chain.append(nb[0])
        seen.add(nb[0])
    del nxt, prv
    return np.array(chain)


def find_creases(contact, u, min_pressure=0.0) -> list[dict]:
    """The creases at the state ``u`` (see the module docstring), ordered by x.

    Parameters
    ----------
    contact : SelfContact
    u : ndarray
        Displacement dofs of the mechanics that owns ``contact``.
    min_pressure : float
        Contact pressures at or below this do not count.

    Returns
    -------
    list of dict
        ``x``, ``y`` (the tip's current position), ``X``, ``depth``, ``pressure``, ``nodes``
        (contacting node ids).
    """
    slaves, p = contact.pressures(u)
    hot = set(slaves[p > min_pressure].tolist())
    if not hot:
        return []
    chain = surface_chain(contact)
    x = contact.positions(u)
    on = np.array([n in hot for n in chain])
    pres = dict(zip(slaves.tolist(), p.tolist()))
    # runs of contacting nodes; a fold's two flanks are separated only by its tip nodes,
    # so runs closer than a few nodes along the chain are one crease
    idx = np.flatnonzero(on)
    groups, cur = [], [idx[0]]
    for i in idx[1:]:
        if i - cur[-1] <= 4:
            cur.append(i)
        else:
            groups.append(cur)
            cur = [i]
    groups.append(cur)
    out = []
    for g in groups:
        span = chain[g[0]:g[-1] + 1]
        tip = span[np.argmin(x[1, span])]
        contacting = chain[g]
        out.append({"x": float(x[0, tip]), "y": float(x[1, tip]), "X": float(contact.X[0, tip]),
                    "depth": float(x[1, contacting].max() - x[1, tip]),
                    "pressure": float(max(pres[n] for n in contacting)), "nodes": contacting.tolist()})
    return sorted(out, key=lambda c: c["x"])


def spacing(positions, lo=None, hi=None) -> float | None:
    """Mean distance between neighbouring creases, mirror images at symmetry sides included.

    Parameters
    ----------
    positions : sequence of float
        Crease x positions in the strip.
    lo, hi : float, optional
        Mirror (symmetry) sides of the strip; None: an open end.

    Returns
    -------
    float or None
        None when fewer than two creases (images included) exist.
    """
    xs = [float(v) for v in positions]
    allx = list(xs)
    if lo is not None:
        allx += [2 * lo - v for v in xs]
    if hi is not None:
        allx += [2 * hi - v for v in xs]
    allx = np.unique(np.round(allx, 12))
    if len(allx) < 2:
        return None
    d = np.diff(allx)
    # only gaps next to a crease of the strip itself
    keep = [k for k in range(len(d)) if any(abs(allx[k] - v) < 1e-9 or abs(allx[k + 1] - v) < 1e-9 for v in xs)]
    return float(np.mean(d[keep])) if keep else None
