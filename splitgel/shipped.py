"""The scenes and validation cases that ship with splitgel, found in one place.

The repository keeps one copy of each: ``studies/<name>.toml`` (with the mesh files the
scenes name) and ``validation/<case>.py`` at its top level, the paths the README and
users' scripts use.  A wheel carries the same files as package data under
``splitgel/_data/studies`` and ``splitgel/_data/validation`` (copied there by the build
hook in ``setup.py``, never stored twice).  Both layouts keep ``studies/`` beside
``validation/``, so a case that reads ``Path(__file__).parents[1] / "studies"`` works
in either.

:func:`data_root` picks the installed copy when there is one, else the source checkout
the package is imported from (an editable install, or running inside the repository).
Neither depends on the current directory.

Examples
--------
>>> from splitgel import shipped
>>> "cube_method1" in shipped.scene_names()
True
"""

from __future__ import annotations

import logging
import shutil
import tomllib
from pathlib import Path

from .errors import InputError

log = logging.getLogger(__name__)

_PACKAGE = Path(__file__).resolve().parent

#: files of studies/ that are shipped: the scenes and the meshes they read
SCENE_PATTERNS = ("*.toml", "*.msh")


def data_root() -> Path:
    """The folder holding ``studies/`` and ``validation/`` for this installation.

    Raises
    ------
    InputError
        If the package was installed without its data (neither layout is present).
    """
    installed = _PACKAGE / "_data"
    if (installed / "studies").is_dir():
        return installed
    checkout = _PACKAGE.parent
    # a source checkout: the package sits beside the project's own pyproject.toml
    if (checkout / "studies").is_dir() and (checkout / "pyproject.toml").is_file():
        return checkout
    raise InputError(f"this splitgel installation ({_PACKAGE}) ships no studies/ or validation/ "
                     "folder; reinstall it from a release or a checkout")


def studies_dir() -> Path:
    """The shipped ``studies/`` folder (scenes and their meshes)."""
    return data_root() / "studies"


def validation_dir() -> Path:
    """The shipped ``validation/`` folder (the cases ``splitgel validate`` runs)."""
    return data_root() / "validation"


def scene_names() -> list[str]:
    """Names (file stems) of the shipped scenes, sorted."""
    return sorted(p.stem for p in studies_dir().glob("*.toml"))


def scene_path(name: str) -> Path:
    """Path of the shipped scene ``name`` (with or without ``.toml``).

    Raises
    ------
    InputError
        If no shipped scene has that name (the message lists the known ones).
    """
    stem = name.removesuffix(".toml")
    path = studies_dir() / f"{stem}.toml"
    # a name is a file stem, never a path: "../x" must not reach outside studies/
    if "/" in stem or "\\" in stem or not path.is_file():
        raise InputError(f"no shipped scene {name!r}; known scenes: {', '.join(scene_names())}")
    return path


def scene_summary(name: str, width: int = 100) -> str:
    """What the scene is: the first sentence of its leading comment, at most ``width`` characters."""
    words = []
    for line in scene_path(name).read_text().splitlines():
        text = line.strip()
        if not text.startswith("#"):
            break
        words.append(text.lstrip("#").strip())
    text = _first_sentence(" ".join(w for w in words if w))
    return text if len(text) <= width else text[: width - 3].rstrip() + "..."


#: words after which a full stop does not end a sentence ("Fig. 3", "Eqs. 52-53")
_ABBREVIATIONS = ("Fig", "Figs", "Eq", "Eqs", "e.g", "i.e", "cf", "al")


def _first_sentence(text: str) -> str:
    """``text`` up to the first ``.`` or ``:`` that ends a clause outside parentheses."""
    depth = 0
    for i, ch in enumerate(text):
        depth += {"(": 1, ")": -1}.get(ch, 0)
        if depth or ch not in ".:" or text[i + 1:i + 2] not in (" ", ""):
            continue
        if ch == "." and text[:i].split(" ")[-1] in _ABBREVIATIONS:
            continue
        return text[:i]
    return text


def scene_files(name: str) -> list[Path]:
    """The scene file and the shipped files it reads (a relative ``mesh.file``)."""
    path = scene_path(name)
    files = [path]
    mesh_file = tomllib.loads(path.read_text()).get("mesh", {}).get("file")
    if mesh_file and not Path(mesh_file).is_absolute():
        files.append(path.parent / mesh_file)
    return files


def copy_scene(name: str, dest, overwrite: bool = False) -> list[Path]:
    """Copy the shipped scene ``name`` (and the mesh it reads) into the folder ``dest``.

    Parameters
    ----------
    name : str
        A name of :func:`scene_names`.
    dest : str or Path
        Target folder, created if missing.
    overwrite : bool
        Replace files of the same name in ``dest``; without it they are refused, so a
        scene a user has edited is never lost.

    Returns
    -------
    list of Path
        The files written.
    """
    dest = Path(dest)
    sources = scene_files(name)
    base = sources[0].parent
    targets = [dest / src.relative_to(base) for src in sources]
    if not overwrite:
        existing = [str(t) for t in targets if t.exists()]
        if existing:
            raise InputError(f"already there: {', '.join(existing)}; pass --overwrite to replace")
    for src, target in zip(sources, targets):
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(src, target)
        log.debug("copied %s -> %s", src, target)
    return targets
