"""Cases of a sweep: override sets from ``--grid`` (a product) or ``--cases FILE.csv`` (a list).

A case is an ordered mapping of dotted scene keys to TOML value texts.  Its folder name is
made from those texts alone (a readable part and a digest), so the same case always gets
the same folder and a rerun recognises the cases it has finished.
"""

from __future__ import annotations

import csv
import hashlib
import itertools
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path

from ..errors import InputError

#: longest readable part of a case folder name (the digest makes it unique)
_READABLE_MAX = 60


def toml_value(text: str, where: str):
    """The TOML value ``text`` as ``--set`` reads it (a bare word is a string); InputError naming ``where``."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        if text.strip() and all(c.isalnum() or c in "_-." for c in text.strip()):
            return text.strip()
        raise InputError(f"{where}: {text!r} is not a TOML value") from None


@dataclass(frozen=True)
class Case:
    """One case: ``overrides`` (dotted key -> TOML text), in the order the keys were given."""

    overrides: tuple[tuple[str, str], ...]

    @property
    def sets(self) -> list[str]:
        """The overrides as ``--set`` strings."""
        return [f"{k}={v}" for k, v in self.overrides]

    @property
    def values(self) -> dict:
        """Dotted key -> Python value."""
        return {k: toml_value(v, k) for k, v in self.overrides}

    @property
    def name(self) -> str:
        """The case's folder name: deterministic in its overrides (readable part + 10-hex digest)."""
        canon = ";".join(f"{k}={_canonical(v)}" for k, v in sorted(self.overrides))
        digest = hashlib.sha256(canon.encode()).hexdigest()[:10]
        readable = "_".join(f"{k.rsplit('.', 1)[-1]}-{_canonical(v)}" for k, v in self.overrides)
        readable = re.sub(r"-{2,}", "-", re.sub(r"[^A-Za-z0-9.+-]+", "-", readable))
        readable = readable.strip("-.")[:_READABLE_MAX].strip("-.")
        return f"{readable}_{digest}" if readable else digest


def _canonical(text: str) -> str:
    """A TOML value text in one spelling (``7e-8`` and ``7.0e-08`` name the same case)."""
    import json

    return json.dumps(toml_value(text, "value"), separators=(",", ":"))


def parse_grid(spec: str) -> tuple[str, list[str]]:
    """``KEY=V1,V2,...`` (or ``KEY=V1;V2`` when a value holds commas) -> ``(KEY, [V1, V2, ...])``.

    Raises
    ------
    InputError
        No ``=``, an empty key or value, or a value that is not TOML.
    """
    key, eq, rest = spec.partition("=")
    key = key.strip()
    if not eq or not key or not rest.strip():
        raise InputError(f"--grid {spec!r}: expected KEY=VALUE1,VALUE2,... (semicolons when a value holds commas)")
    parts = [p.strip() for p in rest.split(";" if ";" in rest else ",")]
    if any(not p for p in parts):
        raise InputError(f"--grid {spec!r}: an empty value")
    for p in parts:
        toml_value(p, f"--grid {key}")
    return key, parts


def cases_from_grid(specs: list[str]) -> list[Case]:
    """The product of the ``--grid`` axes, the first axis slowest; a key given twice is refused."""
    axes = [parse_grid(s) for s in specs]
    keys = [k for k, _ in axes]
    dup = sorted({k for k in keys if keys.count(k) > 1})
    if dup:
        raise InputError(f"--grid {dup[0]} is given twice")
    return [Case(tuple(zip(keys, combo))) for combo in itertools.product(*(v for _, v in axes))]


def read_csv_rows(path, option: str) -> list[list[str]]:
    """The non-blank rows of a CSV given on the command line as ``option`` (one InputError if unreadable)."""
    path = Path(path)
    try:
        with path.open(newline="") as fh:
            rows = list(csv.reader(fh))
    except FileNotFoundError:
        raise InputError(f"{option}: file not found: {path}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{option}: cannot read {path}: {exc.__class__.__name__}") from None
    return [r for r in rows if any(c.strip() for c in r)]


def cases_from_csv(path) -> list[Case]:
    """One case per row of a CSV whose header names the dotted keys (each cell a TOML value)."""
    path = Path(path)
    rows = read_csv_rows(path, "--cases")
    if len(rows) < 2:
        raise InputError(f"--cases {path}: needs a header of dotted keys and at least one row")
    header = [h.strip() for h in rows[0]]
    if any(not h for h in header) or len(set(header)) != len(header):
        raise InputError(f"--cases {path}: the header must name each dotted key once, got {header}")
    cases = []
    for i, r in enumerate(rows[1:], start=2):
        if len(r) != len(header):
            raise InputError(f"--cases {path} line {i}: {len(r)} values for {len(header)} keys")
        for k, v in zip(header, r):
            toml_value(v.strip(), f"--cases {path} line {i}, {k}")
        cases.append(Case(tuple((k, v.strip()) for k, v in zip(header, r))))
    return cases


def check_unique(cases: list[Case]) -> None:
    """Two cases with the same overrides would share a folder: refused."""
    seen = {}
    for c in cases:
        if c.name in seen:
            raise InputError(f"cases {seen[c.name]} and {dict(c.overrides)} are the same case")
        seen[c.name] = dict(c.overrides)
