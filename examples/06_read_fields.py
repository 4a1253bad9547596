# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
# ---

# %% [markdown]
# # Reading fields.xdmf back: a profile through the cube
#
# `Run.fields()` iterates over the frames of `fields.xdmf` as `(tbar, meshio.Mesh)`:
# the mesh state with the displacement as point data (warp by it for the deformed
# shape) and J, mu, T, the mean and von Mises stresses as cell data.  Here J along the
# cube's diagonal cells, from the centre to the outer corner, at every written frame:
# the swelling front entering from the bath.  The same file opens in ParaView.
#
# `SPLITGEL_EXAMPLES_SMALL=1` for a seconds-long version.

# %%
import os

import numpy as np

import splitgel
from splitgel.shipped import scene_path

SMALL = os.environ.get("SPLITGEL_EXAMPLES_SMALL") == "1"
OUT = os.environ.get("SPLITGEL_EXAMPLES_OUT", "runs/examples")
n = 2 if SMALL else 4
scene = splitgel.load_scene(scene_path("cube_method1"),
                            {"mesh.cells": [n, n, n], "mesh.order": 1, "time.end": 2.0 if SMALL else 20.0,
                             "output.every": 3})
run = splitgel.run(scene, out=f"{OUT}/fields", overwrite=True, quiet=True)

# %%
profiles = []
for t, mesh in run.fields():
    centres = mesh.points[mesh.cells[0].data].mean(axis=1)
    diagonal = np.flatnonzero(np.ptp(centres, axis=1) < 1e-9)  # cells on the line x = y = z
    order = np.argsort(centres[diagonal, 0])
    profiles.append((t, centres[diagonal[order], 0], mesh.cell_data["J"][0][diagonal[order]]))
print(f"{len(profiles)} frames; J along the diagonal at the last one: {np.round(profiles[-1][2], 4)}")

# %%
import matplotlib.pyplot as plt

fig, ax = plt.subplots(figsize=(5, 3.5))
for t, x, J in profiles:
    ax.plot(x * np.sqrt(3), J, "o-", ms=3, label=f"tbar = {t:.3g}")
ax.set_xlabel("distance from the centre along the diagonal")
ax.set_ylabel("J = V / V_dry")
ax.legend(fontsize=7)
