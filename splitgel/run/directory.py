"""The run directory of CONTRACT.md: summary.json, history.csv, fields.xdmf, checkpoint/, figures/.

Nothing here knows the physics: runners hand it rows, fields and state arrays.
Every file is usable while the run goes on: history rows are flushed as they
come, fields frames are indexed after each write, checkpoints and the summary
are replaced atomically.
"""

from __future__ import annotations

import csv
import json
import math
import os
import platform
import time
from importlib import metadata
from pathlib import Path

import numpy as np

from ..errors import InputError


def versions() -> dict:
    """Versions of Python and of the packages a run depends on (no imports needed)."""
    out = {"python": platform.python_version()}
    for pkg in ("splitgel", "numpy", "scipy", "scikit-fem", "fipy", "meshio", "h5py", "matplotlib"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = None
    return out


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def _clean(obj):
    """JSON-safe copy: numpy scalars to Python, NaN/inf to None (JSON has no NaN)."""
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _clean(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


class RunDirectory:
    """One run's output folder.

    Parameters
    ----------
    out : path
        The folder (created).
    scene : dict
        The resolved scene, saved in summary.json.
    resume : bool
        Continue an earlier run in ``out`` from its checkpoint: history rows past
        the checkpoint are dropped, the rest kept.
    """

    def __init__(self, out, scene: dict, resume: bool = False):
        self.path = Path(out)
        self.scene = scene
        self.t_start = time.perf_counter()
        self.timings = {"transport": 0.0, "mechanics assembly": 0.0, "mechanics solve": 0.0, "other": 0.0}
        self._history = None
        self._columns = None
        self.rows = 0
        self.checkpoint_meta = None
        if resume:
            self.checkpoint_meta = self.read_checkpoint_meta()
            if self.checkpoint_meta is None:
                raise InputError(f"--resume: no checkpoint in {self.path / 'checkpoint'}")
        self.path.mkdir(parents=True, exist_ok=True)
        (self.path / "figures").mkdir(exist_ok=True)

    # -- history -------------------------------------------------------------
    def history_row(self, row: dict) -> None:
        """Append one row to history.csv and flush it (a killed process loses nothing flushed)."""
        if self._history is None:
            self._open_history(list(row))
        missing = [k for k in self._columns if k not in row]
        if missing:
            raise KeyError(f"history row lacks {missing}")
        self._writer.writerow({k: _fmt(row[k]) for k in self._columns})
        self._history.flush()
        self.rows += 1

    def _open_history(self, columns):
        path = self.path / "history.csv"
        self._columns = columns
        keep = self.checkpoint_meta["history_rows"] if self.checkpoint_meta else None
        if keep is not None and path.exists():
            with open(path, newline="") as fh:
                old = list(csv.reader(fh))
            self._history = open(path, "w", newline="")
            self._writer = csv.DictWriter(self._history, fieldnames=columns)
            w = csv.writer(self._history)
            w.writerow(columns)
            w.writerows(old[1:1 + keep])
            self.rows = min(keep, len(old) - 1)
        else:
            self._history = open(path, "w", newline="")
            self._writer = csv.DictWriter(self._history, fieldnames=columns)
            self._writer.writeheader()
        self._history.flush()

    # -- checkpoints ---------------------------------------------------------
    def write_checkpoint(self, state: dict, meta: dict) -> None:
        """Save ``state`` (name -> array) and ``meta`` (JSON) atomically in checkpoint/."""
        d = self.path / "checkpoint"
        d.mkdir(exist_ok=True)
        tmp = d / "state.tmp.npz"
        np.savez(tmp, **{k: np.asarray(v) for k, v in state.items()})
        os.replace(tmp, d / "state.npz")
        _atomic_write(d / "meta.json", json.dumps(_clean({**meta, "history_rows": self.rows}), indent=1))

    def read_checkpoint_meta(self):
        p = self.path / "checkpoint" / "meta.json"
        if not p.exists():
            return None
        return json.loads(p.read_text())

    def read_checkpoint_state(self) -> dict:
        with np.load(self.path / "checkpoint" / "state.npz") as z:
            return {k: z[k] for k in z.files}

    # -- summary -------------------------------------------------------------
    def write_summary(self, status: str, message: str, steps: int, final: dict, probes: dict,
                      **extra) -> dict:
        elapsed = time.perf_counter() - self.t_start
        timings = dict(self.timings)
        if self.checkpoint_meta:
            elapsed += self.checkpoint_meta.get("wall_time_s", 0.0)
        timings["other"] = max(0.0, elapsed - sum(v for k, v in timings.items() if k != "other"))
        summary = {"status": status, "message": message, "resolved": self.scene, "versions": versions(),
                   "wall_time_s": elapsed, "steps": steps, "timings": timings, "final": final,
                   "probes": probes, **extra}
        _atomic_write(self.path / "summary.json", json.dumps(_clean(summary), indent=1))
        return summary

    def elapsed(self) -> float:
        base = self.checkpoint_meta.get("wall_time_s", 0.0) if self.checkpoint_meta else 0.0
        return base + time.perf_counter() - self.t_start

    def close(self) -> None:
        if self._history is not None:
            self._history.close()
            self._history = None


def _fmt(v):
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    return v
