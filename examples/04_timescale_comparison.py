# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
# ---

# %% [markdown]
# # Heat against diffusion: the cube's two limits (the paper's Figs. 9-10)
#
# The unit cube, free-swollen at 303 K, is put into a 283 K bath.  Method 1 takes heat
# transfer as instantaneous (the swelling is diffusion-limited), method 2 takes solvent
# diffusion as instantaneous (heat-limited).  Both end at the analytic 283 K stretch;
# the ratio of their times to 90 % of the swelling at the centre D says which process
# governs: the paper finds about three orders of magnitude.
#
# `SPLITGEL_EXAMPLES_SMALL=1` for a seconds-long version (2^3 linear cells).

# %%
import os

import numpy as np

import splitgel
from splitgel.equilibrium import free_swelling
from splitgel.scene import gel_of
from splitgel.shipped import scene_path

SMALL = os.environ.get("SPLITGEL_EXAMPLES_SMALL") == "1"
OUT = os.environ.get("SPLITGEL_EXAMPLES_OUT", "runs/examples")
size = {"mesh.cells": [2, 2, 2], "mesh.order": 1} if SMALL else {"mesh.cells": [4, 4, 4]}


def t90(run, final):
    """tbar at which the centre has made 90 % of its change (linear between rows)."""
    h = run.history
    y = h["D.stretch"].to_numpy()
    s = (y - y[0]) / (final - y[0])
    k = int(np.argmax(s >= 0.9))
    w = (0.9 - s[k - 1]) / (s[k] - s[k - 1])
    return float(h["tbar"][k - 1] + w * (h["tbar"][k] - h["tbar"][k - 1]))


# %%
scenes = {m: splitgel.load_scene(scene_path(f"cube_{m}"), {**size, "output.xdmf": False})
          for m in ("method1", "method2")}
runs = {m: splitgel.run(sc, out=f"{OUT}/{m}", overwrite=True, quiet=True) for m, sc in scenes.items()}
gel = gel_of(scenes["method1"])
final = max(s.stretch for s in free_swelling(gel).states_at(283.0))
times = {m: t90(r, final) for m, r in runs.items()}
ratio = times["method1"] / times["method2"]
print(f"t90 at D: method 1 {times['method1']:.4g}, method 2 {times['method2']:.4g} (tbar); "
      f"ratio {ratio:.3g}, {np.log10(ratio):.2f} orders of magnitude")

# %%
import matplotlib.pyplot as plt

fig, ax = plt.subplots(figsize=(5, 3.5))
for m, r in runs.items():
    h = r.history
    ax.semilogx(h["tbar"][1:], h["D.stretch"][1:], label=m)
ax.axhline(final, color="0.5", ls=":", label="analytic 283 K")
ax.set_xlabel("tbar = D t / L^2")
ax.set_ylabel("stretch at the centre D")
ax.legend()
