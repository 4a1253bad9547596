# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
# ---

# %% [markdown]
# # A measurement of your own, step by step
#
# `splitgel.simulate` is the driver's generator: it yields `(tbar, state)` for the
# initial state and after every accepted step, and nothing is written unless `out=` is
# given.  Here: the method-1 cube (solvent diffusion, heat instantaneous), and the time
# at which the centre has gone half-way from its initial to its final stretch (a
# swelling half-time).  The loop stops there: the rest is not computed.
#
# `SPLITGEL_EXAMPLES_SMALL=1` for a seconds-long version.

# %%
import os

import numpy as np

import splitgel
from splitgel.equilibrium import free_swelling
from splitgel.scene import gel_of
from splitgel.shipped import scene_path

SMALL = os.environ.get("SPLITGEL_EXAMPLES_SMALL") == "1"

# %%
size = {"mesh.cells": [2, 2, 2], "mesh.order": 1} if SMALL else {"mesh.cells": [4, 4, 4]}
scene = splitgel.load_scene(scene_path("cube_method1"), size)
gel = gel_of(scene)
final = max(s.stretch for s in free_swelling(gel).states_at(scene["bath"]["T"]))

# %%
t_half, rows = None, []
for t, state in splitgel.simulate(scene):
    centre = state.probes["D"]["stretch"]
    if state.step == 0:
        start = centre
    # a measurement the history does not have: the spread of J over the cells
    rows.append((t, centre, float(np.ptp(state.J)), float(state.mu.min())))
    if centre - start >= 0.5 * (final - start):
        t_half = t
        break

print(f"centre stretch {start:.6f} -> {final:.6f}; half-way at tbar = {t_half:.4g} "
      f"({t_half * scene['scene']['length_m'] ** 2 / gel.D:.4g} s) after {len(rows) - 1} steps")

# %% [markdown]
# The state is a read-only view: `state.J`, `state.mu`, `state.T` per cell, `state.u`
# at the mesh points, `state.probes[name][quantity]`, `state.volume_ratio`.

# %%
import matplotlib.pyplot as plt

t, centre, spread, mu_min = np.array(rows).T
fig, ax = plt.subplots(figsize=(6, 3.5))
ax.semilogx(t[1:], spread[1:], label="max J - min J over cells")
ax.set_xlabel("tbar")
ax.set_ylabel("spread of J")
ax.legend()
fig.tight_layout()
