"""Many runs of one scene: grids and lists of overrides, run on Dask distributed.

:mod:`.cases` turns ``--grid`` / ``--cases`` into cases with deterministic folder names;
:mod:`.runner` runs them (a ``LocalCluster`` by default, or an existing scheduler) and
gathers ``results.csv``; :func:`sweep` is the entry point of ``splitgel sweep``.
"""

from .cases import Case, cases_from_csv, cases_from_grid, parse_grid
from .runner import results_row, run_cases, sweep

__all__ = ["Case", "cases_from_csv", "cases_from_grid", "parse_grid", "results_row", "run_cases", "sweep"]
