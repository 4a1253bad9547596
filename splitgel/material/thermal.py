"""Thermal properties of the gel as a polymer-solvent mixture (docs/model.md section 7).

``k_m = phi k_p + (1 - phi) k_s(T)``, ``rho_m = phi rho_p + (1 - phi) rho_s``,
``c_m = phi c_p + (1 - phi) c_s`` (paper Eqs. 61-63, values of its Table 1), with ``phi = 1/J``
the polymer volume fraction.
SI units throughout.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ThermalPhases:
    """Density (kg/m^3), heat capacity (J/(kg K)) and conductivity of both phases.

    The solvent conductivity is ``ks2 T^2 + ks1 T + ks0`` (water, W/(m K)).
    """

    rho_p: float = 1.2e3
    c_p: float = 2e4
    k_p: float = 2.0
    rho_s: float = 1e3
    c_s: float = 4.2e3
    ks2: float = -1.05e-5
    ks1: float = 7.98e-3
    ks0: float = -0.838

    def k_solvent(self, T):
        T = np.asarray(T, dtype=float)
        return self.ks2 * T**2 + self.ks1 * T + self.ks0

    def dk_solvent_dT(self, T):
        return 2.0 * self.ks2 * np.asarray(T, dtype=float) + self.ks1

    def conductivity(self, phi, T):
        """Mixture conductivity ``k_m`` in W/(m K)."""
        phi = np.asarray(phi, dtype=float)
        return phi * self.k_p + (1.0 - phi) * self.k_solvent(T)

    def density(self, phi):
        phi = np.asarray(phi, dtype=float)
        return phi * self.rho_p + (1.0 - phi) * self.rho_s

    def heat_capacity(self, phi):
        phi = np.asarray(phi, dtype=float)
        return phi * self.c_p + (1.0 - phi) * self.c_s

    def volumetric_heat_capacity(self, phi):
        """``rho_m c_m`` in J/(m^3 K)."""
        return self.density(phi) * self.heat_capacity(phi)

    def diffusivity(self, phi, T):
        """Thermal diffusivity ``k_m / (rho_m c_m)`` in m^2/s."""
        return self.conductivity(phi, T) / self.volumetric_heat_capacity(phi)


WATER_AND_PNIPAM = ThermalPhases()


def dry_ratios(volume_ratio, J0: float, phases: ThermalPhases = WATER_AND_PNIPAM) -> tuple[float, float]:
    """Volume and mass over those of the dry network, from the history's ``volume_ratio``.

    ``volume_ratio`` is ``V / V0`` (V0 the initial mesh state, ``V0 = J0 V_dry``).  Both phases
    are incompressible (docs/model.md section 1), so the gel holds the dry polymer,
    ``rho_p V_dry``, and the solvent that filled the rest, ``rho_s (V - V_dry)``:

    ``V / V_dry = J0 volume_ratio``, ``m / m_dry = 1 + (rho_s / rho_p) (V / V_dry - 1)``,

    with the densities of the heat model (paper Table 1: 1.2e3 and 1e3 kg/m^3).

    Parameters
    ----------
    volume_ratio : float
        ``V / V0``.
    J0 : float
        ``det F0`` of the initial mesh state (from dry).
    phases : ThermalPhases
        Where the densities come from.

    Returns
    -------
    (float, float)
        ``V / V_dry`` and ``m / m_dry``.
    """
    v = float(volume_ratio) * float(J0)
    return v, 1.0 + phases.rho_s / phases.rho_p * (v - 1.0)
