# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
# ---

# %% [markdown]
# # A parameter study in a loop: the crosslink density Nv
#
# A stiffer network (larger Nv) swells less and, at fixed D, reaches its end state
# sooner.  Each run starts from the free-swollen state of its own gel at 303 K and
# cools to 283 K (method 1); its end state is checked against the analytic free
# swelling at 283 K.
#
# `SPLITGEL_EXAMPLES_SMALL=1` for a seconds-long version.

# %%
import os

import splitgel
from splitgel.equilibrium import free_swelling
from splitgel.material import Gel
from splitgel.shipped import scene_path

SMALL = os.environ.get("SPLITGEL_EXAMPLES_SMALL") == "1"
OUT = os.environ.get("SPLITGEL_EXAMPLES_OUT", "runs/examples")
size = {"mesh.cells": [1, 1, 1], "mesh.order": 1} if SMALL else {"mesh.cells": [3, 3, 3], "mesh.order": 1}

# %%
rows = []
for nv in (0.005, 0.01, 0.02):
    scene = splitgel.load_scene(scene_path("cube_method1"),
                                {**size, "material.Nv": nv, "time.end": 2000.0, "output.xdmf": False,
                                 "output.figures": False})
    run = splitgel.run(scene, out=f"{OUT}/nv_{nv}", overwrite=True, quiet=True)
    analytic = max(s.stretch for s in free_swelling(Gel(Nv=nv)).states_at(283.0))
    rows.append((nv, run.summary["probes"]["D"]["stretch"], analytic, run.summary["final"]["tbar"],
                 run.summary["steps"]))
for nv, got, ana, t_end, steps in rows:
    print(f"Nv = {nv:<6g} stretch at D {got:.6f} (analytic {ana:.6f}), equilibrium at tbar = {t_end:.4g} "
          f"in {steps} steps")
