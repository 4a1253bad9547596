"""Analytic homogeneous equilibria (docs/model.md section 5): free, uniaxial, layer.

Examples
--------
>>> from splitgel.equilibrium import free_swelling
>>> eq = free_swelling()                      # Nv = 0.01, PNIPAM chi, mu = 0
>>> round(eq.states_at(303.0)[0].stretch, 6)
2.200703
"""

from .engine import Branch, Curve, HomogeneousEquilibrium, State, TurningPoint
from .homogeneous import FreeSwelling, Layer, Uniaxial, free_swelling, layer, uniaxial

CASES = {"free": free_swelling, "uniaxial": uniaxial, "layer": layer}

__all__ = [
    "free_swelling", "uniaxial", "layer", "CASES",
    "FreeSwelling", "Uniaxial", "Layer", "HomogeneousEquilibrium",
    "State", "TurningPoint", "Curve", "Branch",
]
