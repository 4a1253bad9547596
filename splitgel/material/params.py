"""Gel parameters: crosslink density, diffusivity and the chi(T, phi) fit.

chi(T, phi) = chi0(T) + chi1(T) phi with chi0 = A0 + B0 T and chi1 = A1 + B1 T
(paper Eq. 19; PNIPAM values of Afroze et al. 2000, paper Eq. 38).  Every quantity is normalised as in
docs/model.md section 1: stresses by kT/nu, chemical potentials by kT, ``Nv = N nu``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

#: PNIPAM chi fit of Afroze et al. (2000); B0 and B1 in 1/K.
PNIPAM_CHI = {"A0": -12.947, "B0": 0.04496, "A1": 17.92, "B1": -0.0569}

#: Named gels of the paper (docs/model.md section 8): NIPA:SA ratio, Nv, D in m^2/s.
PRESETS = {
    "B07": {"Nv": 0.003, "D": 7e-8},
    "B03": {"Nv": 0.01, "D": 1.2e-8},
}

#: Temperature range (K) in which the chi fit is meant to be used.
CHI_FIT_RANGE = (273.15, 373.15)


@dataclass(frozen=True)
class Gel:
    """Material constants of one gel.

    Parameters
    ----------
    Nv : float
        Normalised crosslink density ``N nu`` (> 0).
    D : float
        Solvent diffusivity in m^2/s (> 0); enters only through the time scale.
    A0, B0, A1, B1 : float
        Coefficients of ``chi0 = A0 + B0 T`` and ``chi1 = A1 + B1 T``.
    """

    Nv: float = 0.01
    D: float = 1.2e-8
    A0: float = PNIPAM_CHI["A0"]
    B0: float = PNIPAM_CHI["B0"]
    A1: float = PNIPAM_CHI["A1"]
    B1: float = PNIPAM_CHI["B1"]

    def __post_init__(self):
        for name in ("Nv", "D"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive finite number, got {value!r}")
        for name in ("A0", "B0", "A1", "B1"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"{name} must be finite")

    @classmethod
    def preset(cls, name: str, **overrides) -> Gel:
        """Gel ``"B03"`` or ``"B07"`` with PNIPAM chi, optionally overridden."""
        try:
            base = PRESETS[name]
        except KeyError:
            raise ValueError(
                f"unknown gel preset {name!r}; known presets: {', '.join(sorted(PRESETS))}"
            ) from None
        return cls(**{**base, **overrides})

    def replace(self, **changes) -> Gel:
        """A copy with some constants changed."""
        return dataclasses.replace(self, **changes)

    def chi0(self, T):
        """``chi0(T) = A0 + B0 T``."""
        return self.A0 + self.B0 * np.asarray(T, dtype=float)

    def chi1(self, T):
        """``chi1(T) = A1 + B1 T``."""
        return self.A1 + self.B1 * np.asarray(T, dtype=float)

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)
