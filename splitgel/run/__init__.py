"""Running a resolved scene into a run directory (CONTRACT.md).

``scene.physics`` chooses the runner, and nothing a scene does not list is built:
``["mechanics"]`` is a static continuation in T (or mu); any list with
``"diffusion"`` or ``"heat"`` is transient (method 1, method 2, both, or heat alone).
"""

from __future__ import annotations

from pathlib import Path


def run_scene(scene: dict, out, resume: bool = False, quiet: bool = False) -> dict:
    """Run ``scene`` into the folder ``out``; return the summary (also in summary.json)."""
    from .progress import Progress

    progress = Progress(enabled=False if quiet else None)
    physics = scene["scene"]["physics"]
    if physics == ["mechanics"]:
        from .static import run_static

        return run_static(scene, Path(out), progress, resume=resume)
    from .transient import run_transient

    return run_transient(scene, Path(out), progress, resume=resume)
