# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
# ---

# %% [markdown]
# # Run a scene from Python
#
# The method-2 cube (heat-driven swelling, the solvent in local equilibrium): an eighth
# of a unit cube of the B03 gel, drawn free-swollen at 303 K, cooled by a 283 K bath on
# its three outer faces.  `splitgel.run` writes the same run folder as
# `splitgel run cube_method2.toml`, and hands it back as a `Run`.
#
# Set `SPLITGEL_EXAMPLES_SMALL=1` for a seconds-long version (the tests run that);
# `SPLITGEL_EXAMPLES_OUT` chooses where the runs go (default `runs/examples`).

# %%
import os

import splitgel
from splitgel.equilibrium import free_swelling
from splitgel.scene import gel_of
from splitgel.shipped import scene_path

SMALL = os.environ.get("SPLITGEL_EXAMPLES_SMALL") == "1"
OUT = os.environ.get("SPLITGEL_EXAMPLES_OUT", "runs/examples")

# %% [markdown]
# Scenes are TOML files over documented defaults; any key can be overridden by its dotted
# path.  `scene_path` finds a shipped scene (`studies/<name>.toml`) from any folder;
# `splitgel scenes copy NAME DIR` puts one where you can edit it.

# %%
size = {"mesh.cells": [2, 2, 2], "mesh.order": 1, "time.end": 0.02} if SMALL else {"mesh.cells": [4, 4, 4]}
scene = splitgel.load_scene(scene_path("cube_method2"), size)
print(scene["material"]["Nv"], scene["bath"]["T"], scene["time"]["end"])

# %%
# overwrite=True: rerunning the example replaces its own earlier run (never a foreign folder)
run = splitgel.run(scene, out=f"{OUT}/cube_method2", overwrite=True)
print(run.status, "-", run.summary["message"])

# %% [markdown]
# `run.history` is `history.csv` as a DataFrame: one row per accepted step.

# %%
h = run.history
h[["tbar", "t_s", "volume_ratio", "A.stretch", "D.stretch", "D.T"]].tail()

# %% [markdown]
# At equilibrium every point has the analytic free-swelling stretch at the bath
# temperature (3.067311 at 283 K for Nv = 0.01); a short run shows how far it got.

# %%
analytic = max(s.stretch for s in free_swelling(gel_of(scene)).states_at(scene["bath"]["T"]))
centre = run.summary["probes"]["D"]["stretch"]
print(f"centre stretch {centre:.6f}, analytic at {scene['bath']['T']:g} K {analytic:.6f}")

# %%
fig = run.figure()  # probe stretches against tbar
fig.savefig(f"{OUT}/cube_method2/stretch.png")

# %% [markdown]
# `run.frame()` reads a frame of `fields.xdmf` (default the last): points, cells,
# displacement and the cell fields.

# %%
last = run.frame()
print(last["frames"], "frames; J from", last["J"].min().round(4), "to", last["J"].max().round(4))
