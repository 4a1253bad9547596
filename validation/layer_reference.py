"""High-resolution 1-D reference for the laterally constrained layer (methods 1 and 2).

A gel layer free-swollen at T0 (stretch l0 in every direction) is bonded to a
rigid, impermeable, insulated substrate, so its lateral stretches stay l0; the
bath on top jumps to T1.  Z in [0, 1] is the through-thickness coordinate of the
mesh (initial) state, the initial thickness is the L of tbar.  Through the
thickness nothing varies but Z, so:

* mechanical equilibrium with a traction-free top and no body force gives
  sigma_33 = 0 everywhere, hence the *local* layer relation (docs/model.md section 5)
  ``mu = Nv/J (l3^2 - 1) + m1(J, T)``, ``J = l0^2 l3``;
* with ``J' = J/J0 = l3/l0`` and ``C'^{-1}_33 = 1/J'^2`` the pulled-back mass
  balance (docs/model.md section 6) is, in tbar,

      dJ'/dtbar = d/dZ( (J-1)/(J J') dmu/dZ ),   mu(Z = 1) = mu_bath,  no flux at Z = 0;

* method 2 (mu = 0 everywhere): J = J_layer(T) pointwise and the heat balance
  (docs/model.md section 7) ``J' rho_m c_m dT/dtbar = d/dZ( (k_m / D) / J' dT/dZ )``.

Both are solved by the method of lines: cell-centred finite volumes in Z,
implicit stiff integration (scipy BDF) with a banded Jacobian and tight
tolerances.  This code shares nothing with the FEM/FV solvers but the material
law's ``m1``/``m2``; it is the independent reference of the layer studies.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq
from scipy.sparse import diags

from splitgel.material import WATER_AND_PNIPAM, Gel, law

NAME = "layer_reference"
DESCRIPTION = "self-convergence of the 1-D method-of-lines layer reference (methods 1 and 2)"


@dataclass
class LayerHistory:
    """Thickness history of the layer (thickness in units of the initial thickness)."""

    t: np.ndarray
    thickness: np.ndarray
    wall_time_s: float
    cells: int

    def fraction_time(self, frac: float, final: float | None = None) -> float:
        """tbar at which the thickness has made ``frac`` of its change to ``final`` (interpolated).

        ``final`` defaults to the last sample, which is the equilibrium only if the
        run was long enough: pass the analytic final thickness when it is known.
        """
        h0, h1 = self.thickness[0], (self.thickness[-1] if final is None else final)
        s = (self.thickness - h0) / (h1 - h0)
        k = int(np.argmax(s >= frac))
        if k == 0:
            return float(self.t[0])
        # interpolate in log t: histories are smooth in log t
        lt = np.log(np.maximum(self.t[k - 1:k + 1], 1e-300))
        w = (frac - s[k - 1]) / (s[k] - s[k - 1])
        return float(np.exp(lt[0] + w * (lt[1] - lt[0])))


def layer_mu(J, T, l0, gel):
    """mu of the local layer relation at lateral stretch l0."""
    l3 = J / l0**2
    return gel.Nv / J * (l3**2 - 1.0) + law.m1(J, T, gel)


def layer_dmu_dJ(J, T, l0, gel):
    l3 = J / l0**2
    return gel.Nv * (l3**2 + 1.0) / J**2 + law.m2(J, T, gel)


def layer_J(mu, T, l0, gel, J_guess):
    """Invert the local relation by Newton from a guess (stable branch)."""
    J = np.array(J_guess, dtype=float, copy=True)
    for _ in range(60):
        f = layer_mu(J, T, l0, gel) - mu
        J_new = J - f / layer_dmu_dJ(J, T, l0, gel)
        J_new = np.maximum(J_new, 1.0 + 0.5 * (J - 1.0))
        if np.max(np.abs(J_new - J) / J) < 1e-15:
            return J_new
        J = J_new
    return J


def free_stretch(T, gel, mu=0.0):
    """Free-swelling stretch at T (the swollen stable root, by bracketing on J)."""
    def f(J):
        return gel.Nv / J * (J ** (2 / 3) - 1.0) + law.m1(J, T, gel) - mu
    grid = 1.0 + np.logspace(-6, 4, 4000)
    v = f(grid)
    k = np.nonzero(np.sign(v[:-1]) != np.sign(v[1:]))[0]
    return brentq(f, grid[k[-1]], grid[k[-1] + 1], xtol=1e-15, rtol=1e-15) ** (1 / 3)


def method1(gel: Gel, T0=303.0, T1=283.0, mu_bath=0.0, cells=400, t_end=20.0, rtol=1e-9, samples=400):
    """Method 1 (diffusion-driven): thickness history of the layer."""
    t_start = time.perf_counter()
    l0 = free_stretch(T0, gel)
    J0 = l0**3
    mu0 = float(layer_mu(J0, T1, l0, gel))  # the unchanged gel at T1
    J_top = float(layer_J(mu_bath, T1, l0, gel, J0 * 1.5))
    dz = 1.0 / cells
    n = cells

    def mob(J):
        Jp = J / J0
        return (J - 1.0) / (J * Jp)

    def rhs(t, Jp):
        J = Jp * J0
        mu = layer_mu(J, T1, l0, gel)
        M = mob(J)
        Mf = 2 * M[:-1] * M[1:] / (M[:-1] + M[1:])
        flux = np.zeros(n + 1)  # at faces, positive upward (+Z)
        flux[1:-1] = -Mf * (mu[1:] - mu[:-1]) / dz
        Mtop = mob(np.array([J_top]))[0]
        Mtf = 2 * M[-1] * Mtop / (M[-1] + Mtop)
        flux[-1] = -Mtf * (mu_bath - mu[-1]) / (0.5 * dz)
        return -(flux[1:] - flux[:-1]) / dz

    y0 = np.full(n, 1.0)
    # mu starts at mu0, i.e. J = J0: a consistent start (the jump is at the boundary)
    assert abs(layer_J(mu0, T1, l0, gel, J0) - J0) < 1e-9 * J0
    sparsity = diags([1.0, 1.0, 1.0], [-1, 0, 1], shape=(n, n))
    t_eval = np.minimum(np.concatenate([[0.0], np.logspace(-8, np.log10(t_end), samples)]), t_end)
    sol = solve_ivp(rhs, (0.0, t_end), y0, method="BDF", t_eval=t_eval, rtol=rtol, atol=rtol * 1e-2,
                    jac_sparsity=sparsity, first_step=1e-12)
    if not sol.success:
        raise RuntimeError(f"reference method 1 failed: {sol.message}")
    thickness = sol.y.sum(axis=0) * dz
    return LayerHistory(sol.t, thickness, time.perf_counter() - t_start, cells), {"l0": l0, "J0": J0, "mu0": mu0,
                                                                                  "J_top": J_top}


def method2(gel: Gel, T0=303.0, T1=283.0, cells=400, t_end=1.0, rtol=1e-9, samples=400,
            phases=WATER_AND_PNIPAM):
    """Method 2 (heat-driven, mu = 0): thickness history of the layer."""
    t_start = time.perf_counter()
    l0 = free_stretch(T0, gel)
    J0 = l0**3
    dz = 1.0 / cells
    n = cells
    J_cache = {"J": np.full(n, J0)}

    def J_of(T):
        J = layer_J(0.0, T, l0, gel, J_cache["J"])
        J_cache["J"] = J
        return J

    def rhs(t, T):
        J = J_of(T)
        Jp = J / J0
        phi = 1.0 / J
        cap = Jp * phases.volumetric_heat_capacity(phi)
        K = phases.conductivity(phi, T) / gel.D / Jp
        Kf = 2 * K[:-1] * K[1:] / (K[:-1] + K[1:])
        flux = np.zeros(n + 1)
        flux[1:-1] = -Kf * (T[1:] - T[:-1]) / dz
        Ktop = phases.conductivity(phi[-1], T1) / gel.D / Jp[-1]
        flux[-1] = -Ktop * (T1 - T[-1]) / (0.5 * dz)
        return -(flux[1:] - flux[:-1]) / dz / cap

    sparsity = diags([1.0, 1.0, 1.0], [-1, 0, 1], shape=(n, n))
    t_eval = np.minimum(np.concatenate([[0.0], np.logspace(-9, np.log10(t_end), samples)]), t_end)
    sol = solve_ivp(rhs, (0.0, t_end), np.full(n, T0), method="BDF", t_eval=t_eval, rtol=rtol,
                    atol=rtol * 1e-2, jac_sparsity=sparsity, first_step=1e-13)
    if not sol.success:
        raise RuntimeError(f"reference method 2 failed: {sol.message}")
    thickness = np.array([np.sum(layer_J(0.0, sol.y[:, k], l0, gel, np.full(n, J0 * 1.5)) / J0) * dz
                          for k in range(sol.y.shape[1])])
    return LayerHistory(sol.t, thickness, time.perf_counter() - t_start, cells), {"l0": l0, "J0": J0}


def run(out, quick: bool = False):
    """Self-convergence of the reference: 50/90/99 % times against cell count."""
    from splitgel.report import Report

    gel = Gel(Nv=0.01)
    levels = [50, 100, 200] if quick else [100, 200, 400, 800]
    rows = []
    for method, fn, t_end in (("method 1", method1, 40.0), ("method 2", method2, 2.0)):
        hists = [fn(gel, cells=n, t_end=t_end)[0] for n in levels]
        ref = hists[-1]
        for h in hists[:-1]:
            err = max(abs(h.fraction_time(f) / ref.fraction_time(f) - 1) for f in (0.5, 0.9, 0.99))
            rows.append({"series": method, "cells": h.cells, "t50": h.fraction_time(0.5),
                         "t90": h.fraction_time(0.9), "t99": h.fraction_time(0.99), "error": err,
                         "wall_time_s": h.wall_time_s})
        rows.append({"series": method, "cells": ref.cells, "t50": ref.fraction_time(0.5),
                     "t90": ref.fraction_time(0.9), "t99": ref.fraction_time(0.99), "error": 0.0,
                     "wall_time_s": ref.wall_time_s})
    worst = max(r["error"] for r in rows if r["cells"] == levels[-2])
    return Report(NAME, rows, passed=worst < 1e-3,
                  summary=(f"Relative change of the 50/90/99 % times between {levels[-2]} and {levels[-1]} "
                           f"cells: {worst:.2e} (max over both methods). error = max relative deviation "
                           f"from the {levels[-1]}-cell run."))
