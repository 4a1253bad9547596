"""``splitgel fit SCENE.toml --data CURVE.csv --param KEY [--param KEY ...] --out DIR``.

Least squares in the log-parameters (scipy.optimize.least_squares, bounded); the residual
runs go through the sweep's Dask machinery.  Writes ``fit.json`` (values and standard
errors under their dotted keys), ``fit.png`` and ``fitted.toml`` into DIR.  See
:mod:`splitgel.fit`.
"""

from __future__ import annotations

from ..errors import InputError


def add_parser(sub):
    p = sub.add_parser("fit", help="fit scene parameters (e.g. material.Nv, material.D) to a measured curve")
    p.add_argument("scene", help="scene file (TOML)")
    p.add_argument("--data", required=True, metavar="CURVE.csv",
                   help="header time_s and one of volume_ratio, volume_ratio_dry, mass_ratio_dry")
    p.add_argument("--param", dest="params", action="append", default=[], metavar="KEY",
                   help="a dotted scene key to fit (positive values; fitted in its logarithm)")
    p.add_argument("--bounds", action="append", default=[], metavar="KEY=LOW,HIGH",
                   help="bounds of a parameter (default: its initial value / and x 100)")
    p.add_argument("--out", required=True, help="output folder (fit.json, fit.png, fitted.toml, runs/)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="an override for every run (TOML value)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS", help="run on this Dask scheduler")
    p.add_argument("--workers", type=int, default=None, help="LocalCluster workers (default: one per core)")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    return p


def _bounds(specs, params):
    out = {}
    for s in specs:
        key, eq, rest = s.partition("=")
        key = key.strip()
        parts = rest.split(",")
        try:
            lo, hi = (float(x) for x in parts)
        except ValueError:
            raise InputError(f"--bounds {s!r}: expected KEY=LOW,HIGH with numbers") from None
        if key not in params:
            raise InputError(f"--bounds {key}: not a --param")
        if not (0 < lo < hi):
            raise InputError(f"--bounds {key}: need 0 < LOW < HIGH, got {lo}, {hi}")
        out[key] = (lo, hi)
    return out


def main(args) -> int:
    from ..fit import fit

    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers must be at least 1, got {args.workers}")
    res = fit(args.scene, args.data, args.params, args.out, common=args.overrides, scheduler=args.scheduler,
              workers=args.workers, bounds=_bounds(args.bounds, args.params), quiet=args.quiet)
    for k, v in res["params"].items():
        print(f"{k} = {v['value']:.6g} ± {v['stderr']:.2g}")
    print(f"{res['runs']} runs, rms residual {res['rms']:.3g} ({args.out}/fit.json)", flush=True)
    return 0
