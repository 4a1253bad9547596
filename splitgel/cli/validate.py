"""``splitgel validate [NAME ...] [--out DIR]``: run validation cases, write reports."""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path

from ..errors import InputError

log = logging.getLogger(__name__)


def add_parser(sub):
    p = sub.add_parser("validate", help="run validation cases; report error against run time")
    p.add_argument("names", nargs="*", help="cases to run (default: all); 'list' lists them")
    p.add_argument("--out", default="validation-report", help="report directory")
    p.add_argument("--dir", default=None, help="folder holding the validation cases")
    p.add_argument("--quick", action="store_true", help="small versions of each case")
    return p


def main(args) -> int:
    from ..validation import describe, discover

    known = describe(args.dir)
    if args.names == ["list"]:
        for name, text in sorted(known.items()):
            print(f"{name:24s} {text}")
        return 0
    names = args.names or sorted(known)
    unknown = [n for n in names if n not in known]
    if unknown:
        raise InputError(f"unknown validation case {unknown[0]!r}; known: {', '.join(sorted(known))}")
    from ..run.folder import RunFolder

    out = Path(args.out)
    # the report folder is validate's own: an earlier report there is replaced, anything else refused
    with RunFolder(out, kind="validate", overwrite=True):
        cases = discover(args.dir)
        return _run_cases(cases, names, out, args)


def _run_cases(cases, names, out, args) -> int:
    from ..report import markdown_table, write_report

    index = []
    for name in names:
        log.info("validation case %s", name)
        t0 = time.perf_counter()
        report = cases[name].run(out / name, quick=args.quick)
        entry = write_report(report, out / name)
        entry["wall_time_s"] = round(time.perf_counter() - t0, 2)
        index.append(entry)
        log.info("%s: %s (%.1f s)", name, "PASS" if report.passed else "FAIL", entry["wall_time_s"])
    (out / "index.json").write_text(json.dumps(index, indent=1))
    rows = [{"case": e["name"], "passed": e["passed"], "wall_time_s": e["wall_time_s"],
             "report": f"{e['name']}/{e['name']}.md"} for e in index]
    (out / "README.md").write_text("# splitgel validation report\n\n" + markdown_table(rows))
    print(f"report written to {out}/README.md")
    return 0 if all(e["passed"] for e in index) else 1
