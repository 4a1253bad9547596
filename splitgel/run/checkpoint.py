"""The checkpoint of a transient run: one atomic unit, checked on load.

Layout of ``checkpoint/``: ``state-<seq>.npz`` (every array of the driver's state,
whatever ``state.arrays()`` returns) and ``manifest.json``, which names the one
complete state file, its SHA-256, the state's scalars, the history length and the
scene the run solves (the scene file's text, the ``--set`` overrides and the fully
resolved scene).  A write puts a new state file beside the old one, fsyncs it,
writes the new manifest aside, fsyncs it and swaps it in with :func:`os.replace`;
only then is the old state file removed.  A process killed anywhere in between
leaves either the old manifest with its intact state file or the new one, never
a mixture.  A manifest that is missing, unreadable, of another format, or whose
state file is missing or does not hash to the recorded digest is refused with one
line (:class:`~splitgel.errors.InputError`), never half-used.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import os
import zipfile
from pathlib import Path

import numpy as np

from ..errors import InputError

log = logging.getLogger(__name__)

#: the checkpoint layout this splitgel writes and reads (1: meta.json + state.npz, no scene)
FORMAT = 2
MANIFEST = "manifest.json"


def kill_point(name: str) -> None:
    """Test hook for fault injection: die here if ``SPLITGEL_TEST_KILL_AT`` says so.

    ``SPLITGEL_TEST_KILL_AT = "<name>:<n>"`` ends the process with ``os._exit(137)``
    (no cleanup, like SIGKILL) the n-th time the write step ``name`` is reached.
    Unset (always, outside the tests) this costs one dictionary lookup.
    """
    spec = os.environ.get("SPLITGEL_TEST_KILL_AT")
    if not spec:
        return
    want, _, count = spec.rpartition(":")
    if want != name:
        return
    kill_point.hits = getattr(kill_point, "hits", 0) + 1
    if kill_point.hits >= int(count):
        os._exit(137)


def fsync_dir(path: Path) -> None:
    """Make a rename in ``path`` durable (a no-op where directories cannot be opened)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def atomic_write_bytes(path: Path, data: bytes, step: str | None = None) -> None:
    """Write ``path`` aside, fsync, rename over: readers see the old or the new file."""
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    if step:
        kill_point(f"{step}-written")
    os.replace(tmp, path)
    fsync_dir(path.parent)
    if step:
        kill_point(f"{step}-renamed")


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def write(folder: Path, arrays: dict, meta: dict, scene: dict) -> None:
    """Write one checkpoint into ``folder`` (created) atomically.

    Parameters
    ----------
    folder : Path
        The ``checkpoint/`` folder.
    arrays : dict
        Name -> array: everything the state needs (stored generically).
    meta : dict
        JSON-safe scalars (time, step, totals, history length...).
    scene : dict
        ``{"text", "path", "overrides", "resolved"}``: the problem the run solves.
    """
    folder.mkdir(exist_ok=True)
    old = read_manifest(folder, quiet=True)
    seq = (old or {}).get("seq", 0) + 1
    name = f"state-{seq:06d}.npz"
    tmp = folder / (name + ".tmp")
    with open(tmp, "wb") as fh:
        np.savez(fh, **{k: np.asarray(v) for k, v in arrays.items()})
        fh.flush()
        os.fsync(fh.fileno())
    kill_point("state-written")
    os.replace(tmp, folder / name)
    kill_point("state-renamed")
    manifest = {"format": FORMAT, "seq": seq, "state": name, "sha256": _sha256(folder / name),
                "arrays": sorted(arrays), "meta": meta, "scene": scene}
    atomic_write_bytes(folder / MANIFEST, json.dumps(manifest, indent=1).encode(), step="manifest")
    # the old state file is garbage only now that the new manifest is in place
    for p in folder.iterdir():
        if p.name != name and p.name != MANIFEST and (p.name.startswith("state-") or p.suffix == ".tmp"):
            p.unlink(missing_ok=True)


def read_manifest(folder: Path, quiet: bool = False) -> dict | None:
    """The checked manifest of ``folder``; None if there is no checkpoint.

    With ``quiet`` a damaged checkpoint also gives None (the writer starts a new
    sequence); otherwise it raises :class:`InputError` with one line.
    """
    folder = Path(folder)
    path = folder / MANIFEST
    if not path.exists():
        if not quiet and (folder / "meta.json").exists():
            raise InputError(f"{folder} is a checkpoint of an older splitgel (format 1, this one reads "
                             f"format {FORMAT}): it cannot be resumed; rerun with --overwrite")
        return None
    try:
        manifest = json.loads(path.read_text())
        fmt = manifest.get("format") if isinstance(manifest, dict) else "not an object"
    except (OSError, ValueError, UnicodeDecodeError) as exc:
        if quiet:
            return None
        raise InputError(f"{path} is corrupt ({exc.__class__.__name__}): refusing to resume from it; "
                         "rerun with --overwrite") from None
    if fmt != FORMAT:
        if quiet:
            return None
        raise InputError(f"{path} has checkpoint format {fmt!r}, this splitgel reads format {FORMAT}: "
                         "refusing to resume from it; rerun with --overwrite")
    missing = [k for k in ("state", "sha256", "arrays", "meta", "scene") if k not in manifest]
    if missing:
        if quiet:
            return None
        raise InputError(f"{path} lacks {missing}: refusing to resume from it; rerun with --overwrite")
    return manifest


def read(folder: Path) -> tuple[dict, dict]:
    """``(arrays, manifest)`` of the checkpoint in ``folder``, every part checked.

    Raises
    ------
    InputError
        No checkpoint, or one that is corrupt, partial or of another format.
    """
    folder = Path(folder)
    manifest = read_manifest(folder)
    if manifest is None:
        raise InputError(f"--resume: no checkpoint in {folder}")
    state = folder / str(manifest["state"])
    if state.parent != folder or not state.is_file():
        raise InputError(f"{folder}: the state file {manifest['state']!r} the manifest names is missing; "
                         "refusing to resume; rerun with --overwrite")
    if _sha256(state) != manifest["sha256"]:
        raise InputError(f"{state} does not match the digest in the manifest (damaged): refusing to resume; "
                         "rerun with --overwrite")
    try:
        with np.load(state) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError, KeyError, zipfile.BadZipFile) as exc:  # damaged yet matching its digest
        raise InputError(f"{state} cannot be read ({exc.__class__.__name__}): refusing to resume") from None
    if sorted(arrays) != sorted(manifest["arrays"]):
        raise InputError(f"{state} holds {sorted(arrays)}, the manifest {sorted(manifest['arrays'])}: "
                         "refusing to resume")
    return arrays, manifest


def flatten(d: dict, prefix: str = "") -> dict:
    """Nested dict -> {dotted key: leaf value} (lists are leaves)."""
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict) and v:
            out.update(flatten(v, key + "."))
        else:
            out[key] = v
    return out


def extended_end(stored: dict, given: dict) -> float | None:
    """``given``'s ``time.end`` if it is later than ``stored``'s: a run continued past its former end.

    It is the one difference a resume accepts (:func:`scene_differences` with ``extend``): the
    steps already taken are those the longer run takes too, since a step's size never depends on
    the end except for the last one, which lands on it and is accepted as any other step.
    """
    a = (stored.get("time") or {}).get("end")
    b = (given.get("time") or {}).get("end")
    ok = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in (a, b))
    return float(b) if ok and b > a else None


def scene_differences(stored: dict, given: dict, extend: bool = False) -> list[str]:
    """Dotted keys whose values differ between two resolved scenes, as ``key (stored A, given B)``.

    With ``extend`` a later ``time.end`` in ``given`` is no difference (:func:`extended_end`).

    A key the stored scene lacks is no difference when the given one has the value the key
    had before it existed: the stored run was made before the key existed, and a key is added
    with a default that keeps what runs did before, or with its former value in
    :data:`splitgel.scene.defaults.LEGACY` (so a run checkpointed by an older splitgel resumes,
    as it ran).
    """
    from ..scene.defaults import DEFAULTS, missing_value

    a, b = flatten(json_safe(stored)), flatten(json_safe(given))
    base = {f"{sec}.{key}": json_safe(missing_value(sec, key)) for sec, keys in DEFAULTS.items() for key in keys}
    diffs = []
    later = extend and extended_end(stored, given) is not None
    for k in sorted(set(a) | set(b)):
        if k not in a and k in b and k in base and b[k] == base[k]:
            continue
        if later and k == "time.end":
            continue
        if a.get(k, "<unset>") != b.get(k, "<unset>"):
            diffs.append(f"{k} (stored {a.get(k, '<unset>')!r}, given {b.get(k, '<unset>')!r})")
    return diffs


def json_clean(obj):
    """JSON-safe copy: numpy scalars to Python, NaN/inf to None (JSON has no NaN)."""
    if isinstance(obj, dict):
        return {str(k): json_clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_clean(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_clean(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def json_safe(obj):
    """The value as it comes back from JSON (tuples to lists, numpy to Python)."""
    return json.loads(json.dumps(json_clean(obj)))
