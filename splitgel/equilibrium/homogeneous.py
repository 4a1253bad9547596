"""The three homogeneous equilibria of docs/model.md section 5.

Each case fixes the deformation path and so the network's contribution ``e(J)``
to the chemical potential, ``mu = e(J) + m1(J, T)``:

- free swelling, ``F = l 1``, ``J = l^3``: ``e = Nv (J^(-1/3) - 1/J)`` (Eq. 54);
- uniaxial constraint, ``l3 = lam0``, ``l1 = l2 = l`` free, ``J = l^2 lam0``:
  ``e = Nv (1/lam0 - 1/J)`` (Eq. 56), the only stress ``s33 = Nv/J (lam0^2 - l^2)`` (Eq. 60);
- laterally constrained layer, ``l1 = l2 = lam0``, ``s33 = 0``, ``J = lam0^2 l3``:
  ``e = Nv (J/lam0^4 - 1/J)``, lateral stress ``s11 = Nv/J (lam0^2 - l3^2)``.

Stresses are Cauchy stresses in units of kT/nu at the state's own T.
"""

from __future__ import annotations

import numpy as np

from ..material.params import Gel
from .engine import HomogeneousEquilibrium, check_positive


class FreeSwelling(HomogeneousEquilibrium):
    """Stress-free isotropic swelling in a bath at chemical potential ``mu``."""

    kind = "free"

    def elastic(self, J):
        Nv = self.gel.Nv
        return Nv * (J ** (-1.0 / 3.0) - 1.0 / J), Nv * (J**-2 - J ** (-4.0 / 3.0) / 3.0)

    def derived(self, J):
        return {}


class Uniaxial(HomogeneousEquilibrium):
    """Stretch ``lam0`` held along axis 3, lateral faces free.

    Parameters
    ----------
    gel : Gel
    lam0 : float
        The fixed stretch along axis 3 (from the dry state), any positive value.
    mu : float
        Bath chemical potential (kT).
    """

    kind = "uniaxial"

    def __init__(self, gel: Gel, lam0: float, mu: float = 0.0):
        self.lam0 = check_positive(lam0, "lam0")
        super().__init__(gel, mu)

    def elastic(self, J):
        Nv = self.gel.Nv
        return Nv * (1.0 / self.lam0 - 1.0 / J), Nv / J**2

    def derived(self, J):
        J = np.asarray(J, dtype=float)
        l2 = J / self.lam0
        return {"lateral_stretch": np.sqrt(l2), "s33": self.gel.Nv / J * (self.lam0**2 - l2)}

    def __repr__(self) -> str:
        return f"Uniaxial(Nv={self.gel.Nv}, lam0={self.lam0}, mu={self.mu})"


class Layer(HomogeneousEquilibrium):
    """Film bonded to a rigid substrate: lateral stretches ``lam0``, top face free.

    Parameters
    ----------
    gel : Gel
    lam0 : float
        The lateral stretch imposed by the substrate (from the dry state).
    mu : float
        Bath chemical potential (kT).
    """

    kind = "layer"

    def __init__(self, gel: Gel, lam0: float, mu: float = 0.0):
        self.lam0 = check_positive(lam0, "lam0")
        super().__init__(gel, mu)

    def elastic(self, J):
        Nv, q = self.gel.Nv, self.lam0**-4
        return Nv * (q * J - 1.0 / J), Nv * (q + J**-2)

    def derived(self, J):
        J = np.asarray(J, dtype=float)
        l3 = J / self.lam0**2
        return {"thickness_stretch": l3, "s11": self.gel.Nv / J * (self.lam0**2 - l3**2)}

    def __repr__(self) -> str:
        return f"Layer(Nv={self.gel.Nv}, lam0={self.lam0}, mu={self.mu})"


def _gel(gel) -> Gel:
    return Gel() if gel is None else gel


def free_swelling(gel: Gel | None = None, mu: float = 0.0) -> FreeSwelling:
    """Free-swelling equilibria of ``gel`` (default: Nv = 0.01, PNIPAM chi) at bath ``mu``."""
    return FreeSwelling(_gel(gel), mu)


def uniaxial(gel: Gel | None = None, lam0: float = 1.0, mu: float = 0.0) -> Uniaxial:
    """Equilibria with stretch ``lam0`` fixed along axis 3 and free lateral faces."""
    return Uniaxial(_gel(gel), lam0, mu)


def layer(gel: Gel | None = None, lam0: float = 1.0, mu: float = 0.0) -> Layer:
    """Equilibria of a layer with both lateral stretches fixed at ``lam0``."""
    return Layer(_gel(gel), lam0, mu)
