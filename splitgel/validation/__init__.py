"""Discovery of validation cases.

A case is a module ``validation/<name>.py`` with ``NAME``, ``DESCRIPTION`` and
``run(out: Path, quick: bool = False) -> Report`` (:class:`splitgel.report.Report`).
The cases ship with the package (:func:`splitgel.shipped.validation_dir`: the wheel's
copy, or the checkout's ``validation/`` for an editable install), so
``splitgel validate`` works from any folder.  Another folder is used only when asked
for by name, with ``--dir`` or ``$SPLITGEL_VALIDATION_DIR``; the current directory is
never searched, so a stray ``validation/`` folder there is never imported.
"""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path

from ..errors import InputError
from ..shipped import validation_dir as shipped_validation_dir


def validation_dir(explicit: str | None = None) -> Path:
    """The folder of validation cases: ``explicit``, else ``$SPLITGEL_VALIDATION_DIR``, else the shipped one.

    Raises
    ------
    InputError
        If the folder asked for does not exist, or the installation ships none.
    """
    chosen = explicit or os.environ.get("SPLITGEL_VALIDATION_DIR")
    if chosen:
        if not Path(chosen).is_dir():
            where = "--dir" if explicit else "$SPLITGEL_VALIDATION_DIR"
            raise InputError(f"validation folder {chosen} ({where}) does not exist")
        return Path(chosen)
    return shipped_validation_dir()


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
