"""``splitgel sweep SCENE.toml (--grid KEY=V1,V2 ... | --cases FILE.csv) --out DIR [--set ...] [--scheduler ADDR]``.

Every case is its own run folder under ``DIR/cases/``; ``DIR/results.csv`` has one row per
case.  A rerun skips the finished cases.  See :mod:`splitgel.sweep.runner`.
"""

from __future__ import annotations

from ..errors import InputError


def add_parser(sub):
    p = sub.add_parser("sweep", help="run one scene over a grid or a list of overrides (on Dask)")
    p.add_argument("scene", help="scene file (TOML)")
    p.add_argument("--grid", action="append", default=[], metavar="KEY=V1,V2",
                   help="one axis of the grid: TOML values separated by commas, or by semicolons when a "
                        "value holds commas ('mesh.cells=[4,4,4];[8,8,8]'); the axes multiply")
    p.add_argument("--cases", default=None, metavar="FILE.csv",
                   help="a list of cases instead: the header names the dotted keys, one row per case")
    p.add_argument("--out", required=True, help="the sweep folder (results.csv, cases/)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="an override common to every case (TOML value)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on this Dask scheduler (e.g. tcp://host:8786); its workers must see --out at "
                        "the same path. Default: a LocalCluster, one single-threaded worker per core")
    p.add_argument("--workers", type=int, default=None, help="LocalCluster workers (default: one per core)")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    return p


def main(args) -> int:
    from ..sweep import cases_from_csv, cases_from_grid, sweep

    if args.cases and args.grid:
        raise InputError("give --grid or --cases, not both")
    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers must be at least 1, got {args.workers}")
    cases = cases_from_csv(args.cases) if args.cases else cases_from_grid(args.grid)
    results = sweep(args.scene, cases, args.out, common=args.overrides, scheduler=args.scheduler,
                    workers=args.workers, quiet=args.quiet)
    import csv

    with results.open() as fh:
        rows = list(csv.DictReader(fh))
    failed = [r for r in rows if r["status"] != "ok"]
    print(f"{len(rows) - len(failed)}/{len(rows)} cases ok ({results})", flush=True)
    # a failed case is news, not an error of the sweep: exit 1 as for a failed run
    return 1 if failed else 0
