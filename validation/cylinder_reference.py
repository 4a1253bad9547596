"""Independent 1-D radial reference: a long cylinder swelling from the dry state, axial stretch held.

A long cylinder of the gel, in its mesh (initial) state the isotropic stretch ``l0 = 1.0001``
of the dry network at 297 K, is put into water (mu = 0, 297 K) through its outer face
X = 1 (the mesh radius, the L of tbar).  Rollers on its ends hold the axial stretch at
``l0`` (u_z = 0) and let no solvent through, so nothing varies but the mesh radius X:
plane strain in z about the initial state.  Method 1 (the temperature stays at 297 K).

Kinematics.  With r(X) the current radius, the principal stretches from the dry state are
``lr = l0 dr/dX``, ``lt = l0 r/X`` and ``lz = l0``.  Molecular incompressibility
(docs/model.md section 1) ties them to the solvent content, ``J = lr lt lz``, so
``d(r^2)/dX = 2 X J / l0^3``: the radial displacement follows from the solvent content by
an integral from the axis, and the solvent content (``J' = J / l0^3`` per cell) is the
only state of the ODE system.  With J constant in a cell, r^2 is exactly quadratic in X
there, which this code uses.

Equilibrium.  The Cauchy stresses are ``sigma_i = Nv/J (l_i^2 - 1) + m1(J) - mu``
(docs/model.md section 3), mu being the local chemical potential, so that
``sigma_rr - sigma_tt = Nv/J (lr^2 - lt^2)`` is known from the kinematics, and radial
equilibrium ``d sigma_rr/dr = -(sigma_rr - sigma_tt)/r`` with a traction-free outer face
gives sigma_rr by an integral from the outer face inwards (the same balance as
``d(R s_RR)/dR = s_tt`` in nominal stresses).  Then ``mu = m1(J) + Nv/J (lr^2 - 1) -
sigma_rr``: not local, unlike the layer's relation.

Transport (docs/model.md section 6, in tbar): ``dJ'/dtbar = (1/X) d/dX(X M dmu/dX)`` with
``M = (J - 1)/J * J' * C'^-1_XX``, ``C'^-1_XX = l0^2 / lr^2``; ``mu = 0`` at X = 1 (the
bath), no flux at the axis.

Numerics: cell-centred finite volumes in X (the cells' r-weighted volumes), harmonic face
means of M, the half-cell next to the bath with the cell's own M; sigma_rr by two-point
Gauss quadrature over each half cell; the method of lines with scipy's BDF and a dense
finite-difference Jacobian (sigma_rr and r couple every cell to every other).  The
solvent taken up through the outer face is integrated alongside, so that mass
conservation can be checked against the content.  Nothing here is shared with the
FEM/FV code: not even the mixing law, which is written out again from docs/model.md
section 2 (chi of Afroze et al. 2000).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

NAME = "cylinder_reference"
DESCRIPTION = ("1-D radial method-of-lines reference of a long cylinder swelling from the dry state (axial "
               "stretch held): mass conservation, analytic end state, grid convergence of t50/t90")

#: chi(T, phi) = chi0 + chi1 phi with chi0 = A0 + B0 T, chi1 = A1 + B1 T (docs/model.md section 2)
A0, B0, A1, B1 = -12.947, 0.04496, 17.92, -0.0569
#: the paper's gels (docs/model.md section 8): Nv
GELS = {"B07": 0.003, "B03": 0.01}
L0 = 1.0001
T_BATH = 297.0


def m1(J, T):
    """d(w_mix)/dJ: ``ln(1 - 1/J) + 1/J + (chi0 - chi1)/J^2 + 2 chi1/J^3`` (written out again here)."""
    c0, c1 = A0 + B0 * T, A1 + B1 * T
    return np.log1p(-1.0 / J) + 1.0 / J + (c0 - c1) / J**2 + 2.0 * c1 / J**3


def held_equilibrium_J(Nv, T=T_BATH, lz=L0, mu=0.0):
    """J of the homogeneous end state: axial stretch ``lz`` held, lateral stretch free, bath ``mu``.

    With ``lr = lt = sqrt(J/lz)`` the stresses sigma_rr = sigma_tt = 0 give
    ``mu = Nv/J (J/lz - 1) + m1(J, T)``, solved here by bracketing on the swollen side.
    """
    def f(J):
        return Nv / J * (J / lz - 1.0) + m1(J, T) - mu
    grid = 1.0 + np.logspace(-6, 4, 4000)
    v = f(grid)
    k = np.nonzero(np.sign(v[:-1]) != np.sign(v[1:]))[0]
    return brentq(f, grid[k[-1]], grid[k[-1] + 1], xtol=1e-15, rtol=1e-15)


@dataclass
class CylinderHistory:
    """Volume history of the cylinder (volume per unit length over its mesh-state volume)."""

    t: np.ndarray
    volume_ratio: np.ndarray
    wall_time_s: float
    cells: int
    J_final_analytic: float
    mass_error: float
    J_profile_end: np.ndarray = field(repr=False)
    nfev: int = 0

    @property
    def final_ratio(self) -> float:
        """The analytic end state's V/V0 (``J_end / l0^3``)."""
        return self.J_final_analytic / L0**3

    def fraction_time(self, frac: float) -> float:
        """tbar at which V/V0 has made ``frac`` of its change to the analytic end state (log-t interpolation)."""
        s = (self.volume_ratio - 1.0) / (self.final_ratio - 1.0)
        k = int(np.argmax(s >= frac))
        if s[k] < frac:
            return float("nan")
        if k == 0:
            return float(self.t[0])
        lt = np.log(np.maximum(self.t[k - 1:k + 1], 1e-300))
        w = (frac - s[k - 1]) / (s[k] - s[k - 1])
        return float(np.exp(lt[0] + w * (lt[1] - lt[0])))


class RadialCylinder:
    """Right-hand side of the method of lines on ``cells`` equal cells of X in [0, 1].

    Parameters
    ----------
    Nv : float
        Network density N nu.
    cells : int
        Cells along the radius.
    T : float
        Temperature (K), bath and gel.
    mu_bath : float
        The bath's chemical potential (kT).
    """

    def __init__(self, Nv: float, cells: int, T: float = T_BATH, mu_bath: float = 0.0):
        self.Nv, self.n, self.T, self.mu_bath = Nv, cells, T, mu_bath
        self.Xf = np.linspace(0.0, 1.0, cells + 1)
        self.Xc = 0.5 * (self.Xf[:-1] + self.Xf[1:])
        self.dX = 1.0 / cells
        self.vol = 0.5 * (self.Xf[1:] ** 2 - self.Xf[:-1] ** 2)  # per radian and unit length
        # two Gauss points in each half cell, inner half then outer half (X, weight)
        g = 0.5 / np.sqrt(3.0)
        halves = []
        for a, b in ((self.Xf[:-1], self.Xc), (self.Xc, self.Xf[1:])):
            m, h = 0.5 * (a + b), b - a
            halves.append((np.stack([m - g * h, m + g * h]), 0.5 * h))
        self.halves = halves

    def state(self, Jp):
        """``(J, lr, lt, mu, M)`` at the cell centres for the cell contents ``Jp = J'``."""
        Nv, l0 = self.Nv, L0
        J = Jp * l0**3
        k = Jp  # r^2 = r_L^2 + k (X^2 - X_L^2) inside a cell, k = J / l0^3
        r2f = np.concatenate([[0.0], np.cumsum(k * (self.Xf[1:] ** 2 - self.Xf[:-1] ** 2))])
        r2L = r2f[:-1]

        def stretches(X):
            r2 = r2L + k * (X**2 - self.Xf[:-1] ** 2)
            lt = l0 * np.sqrt(r2) / X
            lr = l0 * k * X / np.sqrt(r2)
            return r2, lr, lt

        # d sigma_rr/dX = -(sigma_rr - sigma_tt)/r dr/dX = -Nv/J (lr^2 - lt^2) k X / r^2
        def dsig(X):
            r2, lr, lt = stretches(X)
            return -Nv / J * (lr**2 - lt**2) * k * X / r2

        d_in = sum(w * dsig(X) for X, w in zip(self.halves[0][0], [self.halves[0][1]] * 2))
        d_out = sum(w * dsig(X) for X, w in zip(self.halves[1][0], [self.halves[1][1]] * 2))
        # sigma_rr = 0 at X = 1; integrate inwards: sigma(centre_i) = -(d_out_i + sum_{j>i}(d_in_j + d_out_j))
        cell_total = d_in + d_out
        outer_of = np.concatenate([np.cumsum(cell_total[::-1])[::-1][1:], [0.0]])
        sig_c = -(d_out + outer_of)
        _, lr, lt = stretches(self.Xc)
        mu = m1(J, self.T) + Nv / J * (lr**2 - 1.0) - sig_c
        M = (J - 1.0) / J * Jp * l0**2 / lr**2
        return J, lr, lt, mu, M

    def rhs(self, t, y):
        """d/dtbar of ``[J'_1..J'_n, uptake]`` (uptake: the solvent in through the outer face, per radian)."""
        Jp = y[:-1]
        _, _, _, mu, M = self.state(Jp)
        Mf = 2.0 * M[:-1] * M[1:] / (M[:-1] + M[1:])
        flux = np.zeros(self.n + 1)  # X * M dmu/dX at the faces (inflow positive outward-in sign below)
        flux[1:-1] = self.Xf[1:-1] * Mf * (mu[1:] - mu[:-1]) / self.dX
        flux[-1] = self.Xf[-1] * M[-1] * (self.mu_bath - mu[-1]) / (0.5 * self.dX)
        dJp = (flux[1:] - flux[:-1]) / self.vol
        return np.concatenate([dJp, [flux[-1]]])

    def volume_ratio(self, Jp):
        """V / V0 = r(1)^2 (the axial stretch is held)."""
        return 2.0 * np.sum(Jp * self.vol)


def swell(gel: str = "B07", cells: int = 200, t_end: float = 1e5, rtol: float = 1e-8, samples: int = 600,
          T: float = T_BATH) -> CylinderHistory:
    """Run the reference from the dry state to ``t_end`` (tbar) and return its volume history.

    Parameters
    ----------
    gel : {"B07", "B03"}
        Sets Nv (docs/model.md section 8); D only sets the clock, and tbar is D-free.
    cells : int
        Cells along the radius.
    t_end : float
        End time in tbar = D t / R0^2 (R0 the mesh-state radius).
    rtol : float
        Integrator tolerance (atol = rtol * 1e-3 on J' of order 1 to 36).
    samples : int
        Log-spaced output times.

    Returns
    -------
    CylinderHistory
    """
    Nv = GELS[gel]
    t0 = time.perf_counter()
    sys_ = RadialCylinder(Nv, cells, T)
    y0 = np.concatenate([np.ones(cells), [0.0]])
    t_eval = np.concatenate([[0.0], np.logspace(-8, np.log10(t_end), samples)])
    t_eval[-1] = t_end
    sol = solve_ivp(sys_.rhs, (0.0, t_end), y0, method="BDF", t_eval=t_eval, rtol=rtol, atol=rtol * 1e-3,
                    first_step=1e-12)
    if not sol.success:
        raise RuntimeError(f"cylinder reference failed: {sol.message}")
    Jp = sol.y[:-1]
    V = np.array([sys_.volume_ratio(Jp[:, k]) for k in range(Jp.shape[1])])
    content = np.array([np.sum(sys_.vol * (Jp[:, k] - 1.0)) for k in range(Jp.shape[1])])
    mass_error = float(np.max(np.abs(content - sol.y[-1])) / max(content[-1], 1e-300))
    return CylinderHistory(sol.t, V, time.perf_counter() - t0, cells, held_equilibrium_J(Nv, T), mass_error,
                           Jp[:, -1] * L0**3, sol.nfev)


def run(out, quick: bool = False):
    """Checks of the reference: mass conservation, the analytic end state, grid convergence of t50/t90."""
    from splitgel.report import Report

    levels = [25, 50, 100] if quick else [50, 100, 200, 400]
    rows = []
    ok = True
    for gel in ("B07", "B03"):
        hists = [swell(gel, cells=n, t_end=T_END[gel], rtol=1e-7 if quick else 1e-8) for n in levels]
        for h in hists:
            end_err = float(abs(h.J_profile_end / h.J_final_analytic - 1.0).max())
            rows.append({"gel": gel, "cells": h.cells, "t50": h.fraction_time(0.5), "t90": h.fraction_time(0.9),
                         "end_J_error": end_err, "mass_error": h.mass_error, "wall_time_s": h.wall_time_s})
            ok &= end_err < 1e-5 and h.mass_error < 1e-6
        for key in ("t50", "t90"):
            v = [r[key] for r in rows if r["gel"] == gel]
            order = np.log2(abs(v[-3] - v[-2]) / abs(v[-2] - v[-1]))
            rows[-1][f"order_{key}"] = float(order)
            rows[-1][f"change_{key}"] = float(abs(v[-1] / v[-2] - 1.0))
            ok &= abs(v[-1] / v[-2] - 1.0) < 2e-3
    return Report(NAME, rows, passed=bool(ok),
                  summary=("1-D radial reference of the long cylinder (axial stretch held, from the dry state "
                           "1.0001 at 297 K into water): end J against the held-stretch analytic state, "
                           "solvent uptake through the face against the content, and t50/t90 (tbar = D t/R0^2) "
                           "under grid refinement (observed order from the last three grids)."))


#: end times (tbar) long enough for the end state (measured at 400 cells: V/V0 within 5e-9 (B07) and 1e-12 (B03) of it)
T_END = {"B07": 1e4, "B03": 1e4}
