"""``splitgel demo [--out DIR]``: the cube heat-vs-diffusion comparison at a small size."""

from __future__ import annotations


def add_parser(sub):
    p = sub.add_parser("demo", help="cube timescale comparison (method 1 vs method 2) at a small size")
    p.add_argument("--out", default=None,
                   help="output folder (default splitgel-demo, replaced by each demo run)")
    p.add_argument("--overwrite", action="store_true",
                   help="replace an earlier demo in --out (a folder that is not a demo is never cleared)")
    p.add_argument("--cells", type=int, default=3, help="cells per edge of the eighth cube")
    p.add_argument("--order", type=int, default=1, choices=(1, 2), help="displacement order")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    return p


def main(args) -> int:
    from ..errors import InputError
    from ..timescale import compare

    if args.cells < 1:
        raise InputError("--cells must be a positive integer")
    # without --out the demo owns splitgel-demo/ and replaces its own previous run there
    out = args.out or "splitgel-demo"
    result = compare(out, cells=(args.cells,) * 3, order=args.order, quiet=args.quiet,
                     overwrite=args.overwrite or args.out is None)
    for r in result["rows"]:
        t = "not reached" if r["t_swell_tbar"] is None else f"{r['t_swell_tbar']:.4g} ({r['t_swell_s']:.4g} s)"
        print(f"{r['run']:9s} swelling time tbar = {t}; D stretch {r['D_final_stretch']:.6f} "
              f"(analytic {r['analytic_stretch']:.6f}); {r['wall_time_s']:.1f} s wall")
    print(result["sentence"])
    print(f"table, plots and runs in {out}/")
    return 0
