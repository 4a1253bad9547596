"""splitgel: operator-split simulation of temperature-sensitive hydrogels.

Layers, bottom up: ``material`` (pure constitutive functions), ``equilibrium``
(analytic homogeneous states), ``mesh`` (one mesh, two views), ``mechanics``
(scikit-fem), ``transport`` (FiPy, the only module importing it), ``coupling``
(the operator-split driver), ``scene`` and ``run`` (TOML scenes, run directories),
``cli``.

From Python (see :mod:`splitgel.api`)::

    import splitgel
    scene = splitgel.load_scene("studies/cube_method2.toml", {"mesh.cells": [2, 2, 2]})
    run = splitgel.run(scene, out="runs/cube")      # -> Run: .summary, .history, .fields(), .figure()
    for t, state in splitgel.simulate(scene):       # -> (tbar, State) after every step
        ...

``splitgel.equilibrium`` holds the analytic homogeneous equilibria.
"""

import importlib
import logging

# The run-directory subpackage is imported first, under another name, so that the function
# ``run`` below is what ``splitgel.run`` means: Python sets a package's attribute only when it
# first imports the subpackage, and it is in sys.modules from here on, so internal imports
# (``from splitgel.run.transient import ...``, ``from .run import ...``) still reach it.
from . import run as _run_package  # noqa: F401
from .api import (
    InputError,
    NumericalFailure,
    Run,
    Scene,
    State,
    load_scene,
    run,
    simulate,
    validate,
)

# the one place the version is written: pyproject.toml reads it from here (tool.setuptools.dynamic)
__version__ = "0.1.0"

__all__ = ["InputError", "NumericalFailure", "Run", "Scene", "State", "__version__", "equilibrium",
           "load_scene", "run", "simulate", "validate"]

logging.getLogger(__name__).addHandler(logging.NullHandler())


def __getattr__(name):
    # imported on first use: `import splitgel` (and so every CLI start) stays light
    if name == "equilibrium":
        return importlib.import_module(".equilibrium", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
