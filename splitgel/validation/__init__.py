"""Discovery of validation cases.

A case is a module ``validation/<name>.py`` (top level of the checkout) with
``NAME``, ``DESCRIPTION`` and ``run(out: Path, quick: bool = False) -> Report``
(:class:`splitgel.report.Report`).  The folder is ``--dir``, else
``$SPLITGEL_VALIDATION_DIR``, else ``./validation``, else the checkout the
package was installed from.
"""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path

from ..errors import InputError


def validation_dir(explicit: str | None = None) -> Path:
    candidates = [explicit, os.environ.get("SPLITGEL_VALIDATION_DIR"), "validation",
                  Path(__file__).resolve().parents[2] / "validation"]
    for c in candidates:
        if c and Path(c).is_dir():
            return Path(c)
    raise InputError("no validation folder found: run from a splitgel checkout or pass --dir")


def discover(explicit: str | None = None) -> dict:
    """Map of case name -> imported module."""
    folder = validation_dir(explicit)
    cases = {}
    for path in sorted(folder.glob("*.py")):
        if path.name.startswith("_"):
            continue
        spec = importlib.util.spec_from_file_location(f"splitgel_validation_{path.stem}", path)
        mod = importlib.util.module_from_spec(spec)
        # dataclasses look their module up in sys.modules while the class is built
        sys.modules[spec.name] = mod
        spec.loader.exec_module(mod)
        if hasattr(mod, "run"):
            cases[getattr(mod, "NAME", path.stem)] = mod
    return cases
