"""The ``splitgel`` command line: ``run``, ``equilibrium``, ``validate``, ``demo``, ``scenes``, ``sweep``, ``fit``.

Exit codes: 0 done, 1 numerical failure (message says where and why), 2 bad input
(one line on stderr, no traceback).
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import sys

from ..errors import InputError, NumericalFailure

#: subcommand -> module under splitgel.cli providing ``add_parser(sub)`` and ``main(args)``
COMMANDS = {
    "run": "run",
    "equilibrium": "equilibrium",
    "validate": "validate",
    "demo": "demo",
    "scenes": "scenes",
    "sweep": "sweep",
    "fit": "fit",
}


class _Parser(argparse.ArgumentParser):
    """argparse that reports a usage error as one line and exit code 2."""

    def error(self, message):
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def build_parser() -> argparse.ArgumentParser:
    from .. import __version__

    parser = _Parser(prog="splitgel", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"splitgel {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser, required=True)
    for module in COMMANDS.values():
        mod = importlib.import_module(f"{__name__}.{module}")
        p = mod.add_parser(sub)
        p.set_defaults(_handler=mod.main)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    from ..run.progress import ProgressAwareHandler

    handler = ProgressAwareHandler()
    handler.setFormatter(logging.Formatter("%(levelname)s %(name)s: %(message)s"))
    logging.basicConfig(
        # INFO (what is being built, where a run stops) only for a person at a terminal
        level=logging.DEBUG if args.verbose else (
            logging.INFO if sys.stderr.isatty() and not getattr(args, "quiet", False) else logging.WARNING),
        # a log line clears the progress line first and redraws it after: never glued together
        handlers=[handler],
    )
    if not args.verbose:
        # scikit-fem and FiPy announce every basis they build at INFO
        # (and Dask announces every worker, nanny and connection of a sweep's cluster)
        for noisy in ("skfem", "fipy", "distributed"):
            logging.getLogger(noisy).setLevel(logging.WARNING)
    try:
        return int(args._handler(args) or 0)
    except InputError as exc:
        sys.stderr.write(f"splitgel: error: {exc}\n")
        return 2
    except NumericalFailure as exc:
        sys.stderr.write(f"splitgel: numerical failure: {exc}\n")
        return 1
    except KeyboardInterrupt:
        sys.stderr.write("splitgel: interrupted\n")
        return 130
    except BrokenPipeError:
        # the reader went away (``splitgel ... | head``): say nothing more, and keep Python's
        # own flush at exit from raising again on the closed pipe
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141
    except MemoryError:
        sys.stderr.write("splitgel: error: out of memory: the problem does not fit this machine; use fewer "
                         "mesh.cells (see solver.memory_limit_gb)\n")
        return 2
    except OSError as exc:
        # the environment refused (disk full, permissions, a path that cannot exist): one line
        where = f" {exc.filename}" if exc.filename else ""
        sys.stderr.write(f"splitgel: error: cannot use{where}: {exc.strerror or exc}\n")
        return 2


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
