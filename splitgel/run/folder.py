"""An output folder belongs to one run: an OS lock, a manifest, and clear rules for reuse.

A folder written by splitgel holds ``splitgel-run.json`` (what wrote it) and
``.splitgel.lock``, on which the writing process holds an exclusive
:func:`fcntl.flock` for its whole life.  The kernel drops the lock when the process
dies however it dies, so a killed run never blocks its own ``--resume``, while a
second process on the same folder is refused at once.

Reuse: an empty (or new) folder is taken; a non-empty one only with ``resume``
(the same run continues: the checkpoint decides whether it is the same run) or
``overwrite``, which clears it first, and only if its manifest shows it is a
splitgel folder of the same kind: nothing else is ever deleted.
"""

from __future__ import annotations

import json
import logging
import os
import re
import shutil
import time
from pathlib import Path

from ..errors import InputError

log = logging.getLogger(__name__)

LOCK = ".splitgel.lock"
MANIFEST = "splitgel-run.json"
#: longest folder name made from scene.name (file systems allow 255 bytes)
_NAME_MAX = 100


def safe_name(name: str) -> str:
    """``scene.name`` as one harmless path component: no separators, no ``..``, no leading dot.

    >>> safe_name("../x"), safe_name("/etc/passwd"), safe_name(".."), safe_name("a/../../b")
    ('x', 'etc_passwd', 'scene', 'a_b')
    """
    s = re.sub(r"[^A-Za-z0-9._-]+", "_", str(name))
    s = re.sub(r"_+", "_", re.sub(r"\.{2,}", "_", s)).strip("._")
    s = s[:_NAME_MAX].strip("._")
    return s or "scene"


def _os_error(path: Path, what: str, exc: OSError) -> InputError:
    return InputError(f"cannot {what} {path}: {exc.strerror or exc.__class__.__name__}")


def ensure_folder(path) -> Path:
    """Create the folder ``path`` (and parents); any OS refusal is one-line :class:`InputError`."""
    path = Path(path)
    try:
        if path.exists() and not path.is_dir():
            raise InputError(f"output folder {path} exists and is not a folder")
        path.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise InputError(f"cannot create the output folder {path}: a part of the path is a file") from None
    except OSError as exc:
        raise _os_error(path, "create the output folder", exc) from None
    if not os.access(path, os.W_OK | os.X_OK):
        raise InputError(f"output folder {path} is not writable")
    return path


def recognised(path: Path) -> dict | None:
    """The manifest of a splitgel folder (or a stand-in for a run of an older splitgel); else None."""
    try:
        m = json.loads((path / MANIFEST).read_text())
        if isinstance(m, dict) and m.get("tool") == "splitgel":
            return m
    except (OSError, ValueError):
        pass
    try:  # a run folder written before the manifest existed: its summary names the scene and versions
        s = json.loads((path / "summary.json").read_text())
        if isinstance(s, dict) and "resolved" in s and "versions" in s:
            return {"tool": "splitgel", "kind": "run", "format": 0}
    except (OSError, ValueError):
        pass
    return None


class RunFolder:
    """Claim ``path`` for one run (a context manager holding the lock).

    Parameters
    ----------
    path : path
    kind : str
        ``"run"``, ``"demo"``, ``"validate"``: ``overwrite`` clears only a folder of this kind.
    resume : bool
        The folder's own run continues (its content is kept).
    overwrite : bool
        Clear a recognised splitgel folder of this kind first.

    Raises
    ------
    InputError
        The path cannot be a folder, another process holds the lock, or the folder is
        not empty and neither ``resume`` nor (a permitted) ``overwrite`` applies.
    """

    def __init__(self, path, kind: str = "run", resume: bool = False, overwrite: bool = False):
        self.path = Path(path)
        self.kind, self.resume, self.overwrite = kind, resume, overwrite
        self._fd = None

    def __enter__(self) -> RunFolder:
        import fcntl

        path = ensure_folder(self.path)
        try:
            fd = os.open(path / LOCK, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise _os_error(path / LOCK, "create the lock file", exc) from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip()
            os.close(fd)
            raise InputError(f"{path} is in use by another splitgel process"
                             f"{f' (pid {holder})' if holder else ''}: wait for it to end or use another --out") \
                from None
        self._fd = fd
        try:
            os.ftruncate(fd, 0)
            os.pwrite(fd, str(os.getpid()).encode(), 0)
            self._check_contents(path)
            if not self.resume or not (path / MANIFEST).exists():
                _write_manifest(path, self.kind)
        except BaseException:
            self.release()
            raise
        return self

    def _check_contents(self, path: Path) -> None:
        others = sorted(p.name for p in path.iterdir() if p.name != LOCK)
        if self.resume or not _holds_results(path, others):
            return
        found = recognised(path)
        if self.overwrite:
            if found is None:
                raise InputError(f"--overwrite: {path} is not a splitgel folder (no {MANIFEST}); "
                                 "refusing to delete anything in it")
            if found.get("kind", "run") != self.kind:
                raise InputError(f"--overwrite: {path} holds a splitgel {found.get('kind')} folder, "
                                 f"not a {self.kind} folder; refusing to delete it")
            for name in others:
                p = path / name
                if p.is_dir() and not p.is_symlink():
                    shutil.rmtree(p)
                else:
                    p.unlink()
            log.info("cleared %s (--overwrite)", path)
            return
        what = f"a splitgel {found.get('kind', 'run')} folder" if found else f"{len(others)} entries"
        hint = ("use --resume to continue its run, --overwrite to replace it, or another --out"
                if self.kind == "run" else "use --overwrite to replace it or another --out")
        raise InputError(f"output folder {path} is not empty ({what}): {hint}")

    def release(self) -> None:
        """Drop the lock (also done by the kernel when the process ends)."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __exit__(self, *exc) -> None:
        self.release()


def _holds_results(path: Path, names: list[str]) -> bool:
    """Anything but the marker and empty folders: a run refused before its first result leaves none."""
    for name in names:
        p = path / name
        if name == MANIFEST:
            continue
        if p.is_dir() and not p.is_symlink() and not any(p.iterdir()):
            continue
        return True
    return False


def _write_manifest(path: Path, kind: str) -> None:
    from .. import __version__
    from .checkpoint import atomic_write_bytes

    m = {"tool": "splitgel", "kind": kind, "format": 1, "version": __version__,
         "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    atomic_write_bytes(path / MANIFEST, json.dumps(m, indent=1).encode())
