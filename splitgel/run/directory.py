"""The run directory of CONTRACT.md: summary.json, history.csv, fields.xdmf, checkpoint/, figures/.

Nothing here knows the physics: runners hand it rows, fields and state arrays.
Every file is usable while the run goes on: history rows are flushed as they
come, fields frames are indexed after each write, checkpoints and the summary
are replaced atomically.
"""

from __future__ import annotations

import csv
import io
import json
import logging
import math
import platform
import time
from importlib import metadata
from pathlib import Path

import numpy as np

from ..errors import InputError
from .checkpoint import json_clean

log = logging.getLogger(__name__)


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
    from .checkpoint import atomic_write_bytes

    atomic_write_bytes(path, text.encode())


class RunDirectory:
    """One run's output folder.

    Parameters
    ----------
    out : path
        The folder (created).
    scene : RunSetup or dict
        The run's setup (its resolved scene is saved), or the resolved scene itself: the
        record in summary.json and the checkpoint.
    resume : bool
        Continue an earlier run in ``out`` from its checkpoint: history rows past
        the checkpoint are dropped, the rest kept.
    """

    def __init__(self, out, scene: dict, resume: bool = False, source: dict | None = None):
        from . import checkpoint
        from .folder import ensure_folder
        from .model import RunSetup

        self.path = Path(out)
        #: the resolved scene: the record this directory keeps (the runners read the typed setup)
        self.scene = scene = scene.resolved if isinstance(scene, RunSetup) else scene
        mesh_file = _mesh_file(scene)
        # what the checkpoint records of the problem: the scene file's text and path, the
        # --set overrides, and the resolved scene that a resume must reproduce exactly
        self.source = {"text": None, "path": None, "overrides": [], **(source or {}),
                       "resolved": checkpoint.json_safe(scene), "mesh_file_sha256": _mesh_digest(mesh_file)}
        self.t_start = time.perf_counter()
        self.timings = {"transport": 0.0, "mechanics assembly": 0.0, "mechanics solve": 0.0, "other": 0.0}
        self._history = None
        self._columns = None
        self.rows = 0
        self.checkpoint_meta = None
        self._checkpoint_arrays = None
        if resume:
            arrays, manifest = checkpoint.read(self.path / "checkpoint")
            stored = manifest["scene"].get("resolved", {})
            diffs = checkpoint.scene_differences(stored, scene, extend=True)
            if diffs:
                raise InputError(f"--resume: {self.path} holds a run of another problem; would change "
                                 f"{'; '.join(diffs)}. Resume with no SCENE or --set (but a later time.end) to "
                                 "continue the stored run, or use --overwrite to start afresh")
            end = checkpoint.extended_end(stored, scene)
            stored_mesh = manifest["scene"].get("mesh_file_sha256")
            if stored_mesh != self.source["mesh_file_sha256"]:
                raise InputError(f"--resume: the mesh file {mesh_file} is not the one the run in "
                                 f"{self.path} started from (its content changed); use --overwrite to start afresh")
            self.checkpoint_meta, self._checkpoint_arrays = manifest["meta"], arrays
            # the stored problem, so that a resumed run checkpoints the same source again; a run
            # continued past its end records the new end as one more override, so that the next
            # resume (from the command line too) resolves to it
            self.source = manifest["scene"]
            if end is not None:
                self.source = {**self.source, "resolved": checkpoint.json_safe(scene),
                               "overrides": [*self.source.get("overrides", []), f"time.end={end!r}"]}
                log.info("resuming with time.end = %g (was %g)", end, stored["time"]["end"])
        ensure_folder(self.path)
        ensure_folder(self.path / "figures")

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
        from .checkpoint import atomic_write_bytes

        path = self.path / "history.csv"
        self._columns = columns
        keep = self.checkpoint_meta["history_rows"] if self.checkpoint_meta else None
        if keep is not None:
            try:
                with open(path, newline="") as fh:
                    old = list(csv.reader(fh))
            except FileNotFoundError:
                old = []
            if len(old) - 1 < keep:
                raise InputError(f"--resume: {path} has {max(len(old) - 1, 0)} rows, the checkpoint was written "
                                 f"after {keep}: refusing to continue a history with a gap; rerun with --overwrite")
            # the kept rows are made whole aside and renamed over: a kill at any moment leaves
            # either the old file (still longer than the checkpoint) or the new one
            buf = io.StringIO(newline="")
            w = csv.writer(buf)
            w.writerow(columns)
            w.writerows(old[1:1 + keep])
            atomic_write_bytes(path, buf.getvalue().encode(), step="history")
            self._history = open(path, "a", newline="")
            self._writer = csv.DictWriter(self._history, fieldnames=columns)
            self.rows = keep
        else:
            self._history = open(path, "w", newline="")
            self._writer = csv.DictWriter(self._history, fieldnames=columns)
            self._writer.writeheader()
        self._history.flush()

    # -- checkpoints ---------------------------------------------------------
    def write_checkpoint(self, state: dict, meta: dict) -> None:
        """Save ``state`` (name -> array, stored as given) and ``meta`` (JSON) as one atomic checkpoint.

        See :mod:`splitgel.run.checkpoint`; the checkpoint also records the problem
        (:attr:`source`) so that a resume can be checked against it.
        """
        from . import checkpoint

        checkpoint.write(self.path / "checkpoint", state, json_clean({**meta, "history_rows": self.rows}),
                         self.source)

    def read_checkpoint_meta(self):
        """The checked checkpoint's scalars (None if there is no checkpoint)."""
        from . import checkpoint

        m = checkpoint.read_manifest(self.path / "checkpoint")
        return None if m is None else m["meta"]

    def read_checkpoint_state(self) -> dict:
        """The checkpoint's arrays (read and verified once, on ``resume``)."""
        if self._checkpoint_arrays is None:
            from . import checkpoint

            self._checkpoint_arrays = checkpoint.read(self.path / "checkpoint")[0]
        return self._checkpoint_arrays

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
        _atomic_write(self.path / "summary.json", json.dumps(json_clean(summary), indent=1))
        return summary

    def elapsed(self) -> float:
        base = self.checkpoint_meta.get("wall_time_s", 0.0) if self.checkpoint_meta else 0.0
        return base + time.perf_counter() - self.t_start

    def close(self) -> None:
        if self._history is not None:
            self._history.close()
            self._history = None


def _mesh_file(record: dict) -> str | None:
    """The mesh file a resolved scene reads (None for a built mesh): the record's ``mesh`` table."""
    m = record.get("mesh", {})
    return (m.get("file") or None) if m.get("shape") == "file" else None


def _mesh_digest(path) -> str | None:
    """SHA-256 of the mesh file at ``path`` (None for none or an unreadable file)."""
    import hashlib

    if not path:
        return None
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return None


def _fmt(v):
    """A history cell: floats in full precision; a value not computed (None, NaN, inf) empty."""
    if v is None:
        return ""
    if isinstance(v, (float, np.floating)):
        v = float(v)
        return repr(v) if math.isfinite(v) else ""
    return v
