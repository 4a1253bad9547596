"""Mesh dependence of the dry-disk swelling: t10, t50, t90 of V / V_dry for each case of a sweep.

    splitgel sweep studies/dry_disk_B07.toml --grid 'mesh.cells=[10,4];[20,8];[40,16]' --out sweeps/b07
    python studies/dry_disk_mesh.py sweeps/b07

The harmonic face mean of the mobility (about 3e-4 D on the dry side of the front against D
on the swollen side) slows the front on coarse meshes: the times fall as the mesh is refined.
``t_p`` is the first time at which ``V / V_dry`` has made the fraction p of its whole change.
"""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

import numpy as np


def fraction_times(t, v, fractions=(0.1, 0.5, 0.9)) -> dict:
    """``{p: t_p}``: the first time ``v`` reaches ``v[0] + p (v[-1] - v[0])`` (linear interpolation)."""
    t, v = np.asarray(t, float), np.asarray(v, float)
    out = {}
    for p in fractions:
        target = v[0] + p * (v[-1] - v[0])
        k = int(np.argmax(v >= target))
        out[p] = float(t[k - 1] + (target - v[k - 1]) * (t[k] - t[k - 1]) / (v[k] - v[k - 1])) if k else float(t[0])
    return out


def table(sweep_dir) -> list[dict]:
    """One row per finished case: its overrides, steps, wall time, end V / V_dry and t10/t50/t90 (s)."""
    import pandas as pd

    sweep_dir = Path(sweep_dir)
    with (sweep_dir / "results.csv").open() as fh:
        results = list(csv.DictReader(fh))
    rows = []
    for r in results:
        if r["status"] != "ok":
            continue
        folder = sweep_dir / "cases" / r["case"]
        h = pd.read_csv(folder / "history.csv")
        s = json.loads((folder / "summary.json").read_text())
        ft = fraction_times(h["t_s"], h["volume_ratio_dry"])
        rows.append({"case": r["case"], "cells": s["resolved"]["mesh"]["cells"], "steps": s["steps"],
                     "cutbacks": s["totals"].get("cutbacks", 0), "rejected": s["totals"].get("rejected", 0),
                     "wall_time_s": round(s["wall_time_s"], 1), "V_end": s["final"]["volume_ratio_dry"],
                     "t_end_s": s["final"]["t_s"], **{f"t{int(p * 100)}_s": v for p, v in ft.items()}})
    return rows


if __name__ == "__main__":
    for row in table(sys.argv[1]):
        print(json.dumps(row))
