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


def _case_files(folder: Path) -> list[Path]:
    return [p for p in sorted(folder.glob("*.py")) if not p.name.startswith("_")]


def describe(explicit: str | None = None) -> dict:
    """Map of case name -> description, read from the files without running them.

    ``splitgel validate list`` uses this: listing must not execute code found in a
    folder (possibly the current directory's ``validation/``).  Only the literal
    ``NAME`` and ``DESCRIPTION`` assignments and the presence of a ``run`` function
    are read, with :mod:`ast`.
    """
    import ast

    out = {}
    for path in _case_files(validation_dir(explicit)):
        try:
            tree = ast.parse(path.read_text(), filename=str(path))
        except (SyntaxError, UnicodeDecodeError, OSError):
            continue
        consts, has_run = {}, False
        for node in tree.body:
            if isinstance(node, ast.FunctionDef) and node.name == "run":
                has_run = True
            elif isinstance(node, ast.Assign) and len(node.targets) == 1 and isinstance(node.targets[0], ast.Name):
                try:
                    consts[node.targets[0].id] = ast.literal_eval(node.value)
                except ValueError:
                    pass
        if has_run:
            out[str(consts.get("NAME", path.stem))] = str(consts.get("DESCRIPTION", ""))
    return out


def discover(explicit: str | None = None) -> dict:
    """Map of case name -> imported module (this runs the case files: only for cases to run)."""
    folder = validation_dir(explicit)
    cases = {}
    for path in _case_files(folder):
        spec = importlib.util.spec_from_file_location(f"splitgel_validation_{path.stem}", path)
        mod = importlib.util.module_from_spec(spec)
        # dataclasses look their module up in sys.modules while the class is built
        sys.modules[spec.name] = mod
        spec.loader.exec_module(mod)
        if hasattr(mod, "run"):
            cases[getattr(mod, "NAME", path.stem)] = mod
    return cases
