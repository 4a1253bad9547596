"""Circumferential wave modes of a ring: Fourier analysis of u_z(theta) along an edge, over time.

The annulus study (Figs. 14-15, ``studies/fig14_15_annulus.py``) samples the vertical
displacement along the top outer edge, ``u_z(theta, t)``, and asks which wave number n
dominates it at each time, when that number changes, and whether the pattern turns
(the phase of the dominant mode drifting in time).

The edge is written as

    u_z(theta) = a_0 + sum_{n=1}^{N} (a_n cos n theta + b_n sin n theta),

fitted by least squares (the nodes of a randomly perturbed mesh are not exactly evenly
spaced; on an even grid with more than 2N samples this is the discrete Fourier transform).
The amplitude of mode n is ``A_n = hypot(a_n, b_n)`` (``A_0 = |a_0|``), and its phase
``phi_n = atan2(b_n, a_n) / n`` is the angle of one of its crests: ``a_n cos n theta +
b_n sin n theta = A_n cos(n (theta - phi_n))``.  ``phi_n`` is defined modulo 2 pi / n.

n = 0 on the top edge is the plate's thickening and its axisymmetric dishing, present
before any buckling, so the *dominant* mode is the largest of n >= 1, and only once it
exceeds a stated amplitude (``onset``): below that the row's dominant mode is 0, "no wave".

Everything here takes arrays; nothing solves or reads files except :func:`write_csv`.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass

import numpy as np

from ..errors import InputError


def edge_nodes(points, radius: float, z: float, tol: float):
    """Indices of the points on the circle ``r = radius`` at height ``z``, sorted by angle.

    Parameters
    ----------
    points : array (npoints, 3)
        Node coordinates (mesh state).
    radius, z : float
        The edge: its radius about the z axis and its height.
    tol : float
        Largest distance in r and in z from the edge (e.g. a tenth of a cell).

    Returns
    -------
    index : int array
        The edge's nodes, by increasing theta in [0, 2 pi).
    theta : float array
        Their angles.
    """
    p = np.asarray(points, float)
    r = np.hypot(p[:, 0], p[:, 1])
    idx = np.nonzero((np.abs(r - radius) <= tol) & (np.abs(p[:, 2] - z) <= tol))[0]
    if idx.size == 0:
        raise InputError(f"no nodes within {tol:g} of the edge r = {radius:g}, z = {z:g}")
    theta = np.mod(np.arctan2(p[idx, 1], p[idx, 0]), 2.0 * np.pi)
    order = np.argsort(theta)
    return idx[order], theta[order]


def fourier(theta, u, nmax: int = 16):
    """Least-squares Fourier coefficients of ``u(theta)`` up to wave number ``nmax``.

    Parameters
    ----------
    theta : array (m,)
        Sample angles (rad), distinct modulo 2 pi.
    u : array (m,) or (k, m)
        Samples, one row per time for a 2-D array.
    nmax : int
        Highest wave number; needs ``m > 2 nmax`` samples.

    Returns
    -------
    amplitude, phase : arrays (nmax + 1,) or (k, nmax + 1)
        ``A_n`` and ``phi_n`` (rad, the angle of a crest, in [0, 2 pi / n); ``phi_0 = 0``).
    """
    theta = np.asarray(theta, float)
    u = np.asarray(u, float)
    if theta.size <= 2 * nmax:
        raise InputError(f"{theta.size} samples cannot resolve wave numbers up to {nmax} (need > {2 * nmax})")
    n = np.arange(1, nmax + 1)
    basis = np.hstack([np.ones((theta.size, 1)), np.cos(np.outer(theta, n)), np.sin(np.outer(theta, n))])
    coef, *_ = np.linalg.lstsq(basis, np.atleast_2d(u).T, rcond=None)
    a, b = coef[1:nmax + 1].T, coef[nmax + 1:].T
    amp = np.hstack([np.abs(coef[:1].T), np.hypot(a, b)])
    phase = np.hstack([np.zeros((a.shape[0], 1)), np.mod(np.arctan2(b, a), 2.0 * np.pi) / n])
    if u.ndim == 1:
        return amp[0], phase[0]
    return amp, phase


def dominant(amplitude, onset: float):
    """The dominant wave number n >= 1 per row, 0 where no mode reaches ``onset``."""
    amp = np.atleast_2d(np.asarray(amplitude, float))
    n = 1 + np.argmax(amp[:, 1:], axis=1)
    return np.where(amp[np.arange(len(n)), n] >= onset, n, 0)


@dataclass
class Transition:
    """A change of the dominant wave number: from ``before`` to ``after`` at time ``t``.

    ``t`` is the first sample with the new number (the change happened between the sample
    before it and this one).
    """

    t: float
    before: int
    after: int


def transitions(t, n, hold: int = 1) -> list[Transition]:
    """Times at which the dominant mode changes.

    Parameters
    ----------
    t : array (k,)
        Sample times.
    n : int array (k,)
        Dominant mode per sample (:func:`dominant`).
    hold : int
        A new number counts only if it stays for at least ``hold`` samples (1: every
        change; larger values ignore flickering between two nearly equal modes).
    """
    t, n = np.asarray(t, float), np.asarray(n, int)
    out, current = [], int(n[0]) if n.size else 0
    for i in range(1, n.size - hold + 1):
        if n[i] != current and np.all(n[i:i + hold] == n[i]):
            out.append(Transition(float(t[i]), current, int(n[i])))
            current = int(n[i])
    return out


def phase_drift(t, phase, n: int):
    """Unwrapped crest angle of mode ``n`` over time and its mean rate.

    Parameters
    ----------
    t, phase : arrays (k,)
        Times and the phase ``phi_n`` of mode ``n`` (modulo 2 pi / n, :func:`fourier`).
    n : int
        The wave number (>= 1): a jump of ``phi_n`` by about 2 pi / n is one crest
        passing to the next, not a turn, and is unwrapped.

    Returns
    -------
    angle : array (k,)
        The crest angle (rad), continuous, relative to the first sample.
    rate : float
        Least-squares slope d angle / d t (rad per unit of t); 0 with fewer than 2 samples.
    """
    t, phase = np.asarray(t, float), np.asarray(phase, float)
    # unwrap modulo one crest spacing: np.unwrap works on 2 pi, so scale by n
    angle = np.unwrap(phase * n) / n
    angle = angle - angle[0] if angle.size else angle
    if t.size < 2 or np.ptp(t) == 0:
        return angle, 0.0
    rate = float(np.polyfit(t, angle, 1)[0])
    return angle, rate


def write_csv(path, t_s, tbar, amplitude, n_dominant) -> None:
    """``modes.csv``: ``t_s, tbar, A0 ... A<nmax>, dominant`` (amplitudes in mesh length units)."""
    amp = np.atleast_2d(np.asarray(amplitude, float))
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t_s", "tbar"] + [f"A{k}" for k in range(amp.shape[1])] + ["dominant"])
        for row in zip(t_s, tbar, amp, n_dominant):
            w.writerow([repr(float(row[0])), repr(float(row[1]))] + [repr(float(a)) for a in row[2]] + [int(row[3])])
