# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
# ---

# %% [markdown]
# # A static path, a scene written as a dict, and the analytic curve
#
# A scene need not be a file: a dict of sections is layered over the same defaults
# (and checked the same way).  With `scene.physics = ["mechanics"]` the scene is a
# static continuation along `load.T`, and `simulate` yields one state per converged
# load point.  A free-swelling block heated past the turning point of the swollen
# branch (305.805 K for Nv = 0.01) stops there: the path folds, and `simulate` raises
# `splitgel.NumericalFailure` after the last point it reached.
#
# `SPLITGEL_EXAMPLES_SMALL=1` for fewer load points.

# %%
import os

import matplotlib.pyplot as plt
import numpy as np

import splitgel
from splitgel.equilibrium import free_swelling
from splitgel.scene import gel_of, resolve

SMALL = os.environ.get("SPLITGEL_EXAMPLES_SMALL") == "1"

# %%
temps = [285.0, 295.0, 305.0, 307.0] if SMALL else list(np.arange(284.0, 310.5, 1.0))
scene = {
    "scene": {"name": "free_block", "physics": ["mechanics"]},
    "initial": {"T": 283.0, "stretch": "free"},
    "mesh": {"size": [1.0, 1.0, 1.0], "cells": [2, 2, 2]},
    "bc": {"xmin": "symmetry", "ymin": "symmetry", "zmin": "symmetry"},
    "load": {"T": temps},
    "output": {"probes": {"corner": [1.0, 1.0, 1.0]}},
}

# %%
path = []
try:
    for _, state in splitgel.simulate(scene):
        path.append((float(state.T[0]), state.probes["corner"]["stretch"]))
except splitgel.NumericalFailure as stop:
    print("path stops:", str(stop).split(";")[0])
T_fem, stretch_fem = np.array(path).T

# %% [markdown]
# A homogeneous block follows the analytic swollen branch exactly.

# %%
eq = free_swelling(gel_of(resolve(scene)))  # the gel of the dict over the defaults
analytic = np.array([max(s.stretch for s in eq.states_at(T)) for T in T_fem])
print("largest relative difference from the analytic branch:", np.max(np.abs(stretch_fem / analytic - 1)))

# %%
T_curve = np.linspace(283.0, 305.8, 200)
fig, ax = plt.subplots(figsize=(5.5, 4))
ax.plot(T_curve, [max(s.stretch for s in eq.states_at(T)) for T in T_curve], color="0.5", label="analytic")
ax.plot(T_fem, stretch_fem, "o", label="FEM (corner)")
ax.set_xlabel("T (K)")
ax.set_ylabel("stretch")
ax.legend()
fig.tight_layout()
