"""``splitgel validate [NAME ...] [--out DIR]``: run validation cases, write reports."""

from __future__ import annotations


def add_parser(sub):
    p = sub.add_parser("validate", help="run validation cases; report error against run time")
    p.add_argument("names", nargs="*", help="cases to run (default: all); 'list' lists them")
    p.add_argument("--out", default="validation-report", help="report directory")
    p.add_argument("--dir", default=None,
                   help="folder holding the validation cases (default: the ones shipped with splitgel)")
    p.add_argument("--quick", action="store_true", help="small versions of each case")
    return p


def main(args) -> int:
    from ..api import validate
    from ..validation import describe

    if args.names == ["list"]:
        for name, text in sorted(describe(args.dir).items()):
            print(f"{name:24s} {text}")
        return 0
    index = validate(args.names or None, out=args.out, quick=args.quick, folder=args.dir)
    print(f"report written to {args.out}/README.md")
    return 0 if all(e["passed"] for e in index) else 1
