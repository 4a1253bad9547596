"""Running a resolved scene into a run directory (CONTRACT.md).

``scene.physics`` chooses the runner, and nothing a scene does not list is built:
``["mechanics"]`` is a static continuation in T (or mu); any list with
``"diffusion"`` or ``"heat"`` is transient (method 1, method 2, both, or heat alone).
"""

from __future__ import annotations

import logging
from pathlib import Path

from ..errors import InputError, NumericalFailure

log = logging.getLogger(__name__)


def run_scene(scene, out, resume: bool = False, quiet: bool = False, overwrite: bool = False,
              source: dict | None = None) -> dict:
    """Run ``scene`` into the folder ``out``; return the summary (also in summary.json).

    Parameters
    ----------
    scene : dict or RunSetup
        The resolved scene (a :class:`splitgel.Scene` or a plain dict), or its
        :class:`~splitgel.run.model.RunSetup`.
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
    from .setup import as_setup

    if resume and overwrite:
        raise InputError("--resume and --overwrite contradict each other: give one")
    # built once, before the folder is touched: a scene refused here leaves nothing behind
    setup = as_setup(scene)
    check_scene_size(setup)
    progress = Progress(enabled=False if quiet else None)
    with RunFolder(out, kind="run", resume=resume, overwrite=overwrite):
        try:
            if setup.static:
                from .static import run_static

                return run_static(setup, Path(out), progress, resume=resume)
            from .transient import run_transient

            return run_transient(setup, Path(out), progress, resume=resume, source=source)
        except NumericalFailure as exc:
            # the build or the first solve failed before the runner had a summary to write:
            # the folder still says how the run ended (while it is locked, so no one else writes)
            from .directory import RunDirectory

            progress.done()
            log.info("run failed before its first step: %s", exc)
            return RunDirectory(out, setup).write_summary("failed", str(exc), 0, {}, {}, where=exc.where)


def check_scene_size(scene) -> None:
    """Refuse (InputError) a built mesh whose expected memory is above the machine's limit.

    Called before a run folder is created, so that nothing is allocated or written for a
    scene that cannot fit.  Meshes read from files are checked when they are read.
    ``scene``: a :class:`~splitgel.run.model.RunSetup` or a resolved scene.
    """
    from .setup import check_built_size

    check_built_size(scene)
