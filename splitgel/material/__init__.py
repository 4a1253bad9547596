"""Constitutive model: Flory-Rehner network + Flory-Huggins mixing with chi(T, phi)."""

from . import law
from .params import CHI_FIT_RANGE, PNIPAM_CHI, PRESETS, Gel
from .thermal import WATER_AND_PNIPAM, ThermalPhases

__all__ = ["law", "Gel", "PRESETS", "PNIPAM_CHI", "CHI_FIT_RANGE", "ThermalPhases", "WATER_AND_PNIPAM"]
