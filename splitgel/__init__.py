"""splitgel: operator-split simulation of temperature-sensitive hydrogels.

Layers, bottom up: ``material`` (pure constitutive functions), ``equilibrium``
(analytic homogeneous states), ``mesh`` (one mesh, two views), ``mechanics``
(scikit-fem), ``transport`` (FiPy, the only module importing it), ``coupling``
(the operator-split driver), ``scene`` and ``run`` (TOML scenes, run directories),
``cli``.
"""

import logging

__version__ = "0.1.0"

logging.getLogger(__name__).addHandler(logging.NullHandler())
