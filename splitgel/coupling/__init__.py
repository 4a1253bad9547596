"""Operator-split coupling of mechanics and transport (a generator of (t, state))."""

from .driver import CoupledState, OperatorSplit, StepControl, StepFailed
from .ports import FrozenMechanics, HeatPort, MechanicsPort, SolventPort

__all__ = ["OperatorSplit", "StepControl", "CoupledState", "StepFailed", "FrozenMechanics",
           "MechanicsPort", "SolventPort", "HeatPort"]
