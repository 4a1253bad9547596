"""``splitgel equilibrium {free,uniaxial,layer}``: analytic homogeneous states.

Prints a table (or one JSON object with ``--json``) of every equilibrium state at
``--T`` or at ``--points`` temperatures in ``--T-range``, with stability and the
turning points (those in the range; with ``--T``, those in the chi fit range
273.15-373.15 K, since the formula's fold near 148 K is an extrapolation); ``--out DIR``
also writes ``equilibrium.csv`` and ``equilibrium.png``.
"""

from __future__ import annotations

import csv
import json
import logging
from pathlib import Path

from ..errors import InputError

log = logging.getLogger(__name__)


def add_parser(sub):
    p = sub.add_parser(
        "equilibrium",
        help="analytic homogeneous equilibria (free swelling, uniaxial constraint, bonded layer)",
        description=__doc__.splitlines()[0],
    )
    p.add_argument("case", choices=["free", "uniaxial", "layer"],
                   help="free: stress-free swelling; uniaxial: l3 = lam0 fixed, lateral free; "
                        "layer: l1 = l2 = lam0 fixed, top free")
    p.add_argument("--Nv", type=float, default=None,
                   help="crosslink density N*nu (default 0.01, or the --gel preset's)")
    p.add_argument("--gel", choices=["B03", "B07"], default=None, help="paper gel preset")
    p.add_argument("--lam0", type=float, default=None,
                   help="fixed stretch from the dry state (uniaxial, layer; required there)")
    p.add_argument("--mu", type=float, default=0.0, help="bath chemical potential in kT (default 0)")
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--T", type=float, default=None, metavar="VALUE", help="temperature in K")
    g.add_argument("--T-range", type=float, nargs=2, default=None, metavar=("LO", "HI"),
                   help="temperature range in K (with --points)")
    p.add_argument("--points", type=int, default=101, help="temperatures in --T-range (default 101)")
    p.add_argument("--out", default=None, metavar="DIR", help="write equilibrium.csv and equilibrium.png")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    return p


def _build(args):
    from ..equilibrium import CASES
    from ..material.params import Gel

    try:
        gel = Gel.preset(args.gel) if args.gel else Gel()
        if args.Nv is not None:
            gel = gel.replace(Nv=args.Nv)
    except ValueError as exc:
        raise InputError(str(exc)) from None
    if args.case == "free":
        if args.lam0 is not None:
            raise InputError("--lam0 does not apply to free swelling (use uniaxial or layer)")
        return CASES["free"](gel, mu=args.mu)
    if args.lam0 is None:
        raise InputError(f"{args.case} needs --lam0 (the fixed stretch from the dry state)")
    return CASES[args.case](gel, lam0=args.lam0, mu=args.mu)


def _compute(eq, args):
    from ..equilibrium.engine import check_temperature
    from ..material.params import CHI_FIT_RANGE

    if args.T is not None:
        T = check_temperature(args.T, "--T")
        states = eq.states_at(T)
        lo, hi = min(T, CHI_FIT_RANGE[0]), max(T, CHI_FIT_RANGE[1])
        window = (max(1.0, min(T, 280.0) - 2.0), max(T, 312.0) + 2.0)
        if not states:
            raise InputError(f"no equilibrium state at T = {T} K for mu = {eq.mu} "
                             f"(none with 1e-12 < J-1 < 1e8)")
    else:
        lo = check_temperature(args.T_range[0], "--T-range LO")
        hi = check_temperature(args.T_range[1], "--T-range HI")
        if not lo < hi:
            raise InputError(f"--T-range needs LO < HI, got {lo} {hi}")
        if args.points < 2:
            raise InputError(f"--points must be at least 2, got {args.points}")
        states = eq.curve(lo, hi, args.points).states
        window = (lo, hi)
        if not states:
            raise InputError(f"no equilibrium state in {lo} .. {hi} K for mu = {eq.mu}")
    folds = [tp for tp in eq.turning_points() if lo <= tp.T <= hi]
    return states, folds, window


def _write(out, eq, states, folds, window):
    from ..equilibrium.plot import plot_curve
    from ..run.folder import ensure_folder

    out = ensure_folder(Path(out))
    rows = [{**s.as_dict(), "branch": s.branch} for s in states]
    with open(out / "equilibrium.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    plot_curve(eq, window[0], window[1], out / "equilibrium.png", states=states)
    log.info("wrote %s and %s", out / "equilibrium.csv", out / "equilibrium.png")


def _table(eq, states, folds) -> str:
    keys = list(states[0].as_dict())
    lines = [f"# {eq!r}", "  ".join(f"{k:>17s}" for k in keys)]
    for s in states:
        d = s.as_dict()
        lines.append("  ".join(f"{str(d[k]):>17s}" if isinstance(d[k], bool) else f"{d[k]:17.10g}"
                               for k in keys))
    if folds:
        lines.append("# turning points (T K, J): " + ", ".join(f"({f.T:.10g}, {f.J:.10g})" for f in folds))
    else:
        lines.append("# no turning points in the range")
    return "\n".join(lines)


def main(args) -> int:
    eq = _build(args)
    states, folds, window = _compute(eq, args)
    if args.out:
        _write(args.out, eq, states, folds, window)
    if args.json:
        print(json.dumps({"states": [s.as_dict() for s in states],
                          "turning_points": [f.as_dict() for f in folds]}))
    else:
        print(_table(eq, states, folds))
    return 0
