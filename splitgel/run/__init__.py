"""Running a resolved scene into a run directory (CONTRACT.md).

``scene.physics`` chooses the runner, and nothing a scene does not list is built:
``["mechanics"]`` is a static continuation in T (or mu); any list with
``"diffusion"`` or ``"heat"`` is transient (method 1, method 2, both, or heat alone).
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from ..errors import InputError, NumericalFailure

log = logging.getLogger(__name__)


def run_scene(scene: dict, out, resume: bool = False, quiet: bool = False, overwrite: bool = False,
              source: dict | None = None) -> dict:
    """Run ``scene`` into the folder ``out``; return the summary (also in summary.json).

    Parameters
    ----------
    scene : dict
        The resolved scene.
    out : path
        The run folder.  It is locked for the run's lifetime; a non-empty folder is
        refused unless ``resume`` (its checkpoint must be of this very scene) or
        ``overwrite`` (it is cleared first, if it is a splitgel run folder).
    resume : bool
        Continue the checkpointed run in ``out``.
    quiet : bool
        No progress line.
    overwrite : bool
        Replace an earlier splitgel run in ``out``.
    source : dict, optional
        ``{"text", "path", "overrides"}``: the scene file's text and path and the
        ``--set`` overrides, recorded in the checkpoint beside the resolved scene.

    Raises
    ------
    InputError
        Bad folder, folder in use, or a checkpoint that does not match ``scene``.
    """
    from .folder import RunFolder
    from .progress import Progress

    if resume and overwrite:
        raise InputError("--resume and --overwrite contradict each other: give one")
    check_scene_size(scene)
    progress = Progress(enabled=False if quiet else None)
    physics = scene["scene"]["physics"]
    with RunFolder(out, kind="run", resume=resume, overwrite=overwrite):
        try:
            if physics == ["mechanics"]:
                from .static import run_static

                return run_static(scene, Path(out), progress, resume=resume)
            from .transient import run_transient

            return run_transient(scene, Path(out), progress, resume=resume, source=source)
        except NumericalFailure as exc:
            # the build or the first solve failed before the runner had a summary to write:
            # the folder still says how the run ended (while it is locked, so no one else writes)
            from .directory import RunDirectory

            progress.done()
            log.info("run failed before its first step: %s", exc)
            return RunDirectory(out, scene).write_summary("failed", str(exc), 0, {}, {}, where=exc.where)


def check_scene_size(scene: dict) -> None:
    """Refuse (InputError) a built mesh whose expected memory is above the machine's limit.

    Called before a run folder is created, so that nothing is allocated or written for a
    scene that cannot fit.  Meshes read from files are checked when they are read.
    """
    if scene["mesh"]["shape"] != "file":
        from .setup import check_size

        cells = [float(c) for c in scene["mesh"]["cells"]]
        check_size(scene, float(np.prod(cells)), float(np.prod([c + 1 for c in cells])))
