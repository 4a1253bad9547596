"""Variable-step BDF2 and implicit Euler: coefficients, error estimate, step controller.

The coupled step is an index-1 DAE: the storage ``J'`` (solvent) and the temperature
``T`` are differential, the mechanics is algebraic.  Both schemes are written for the
storage in conservative form.  With ``h = t_{n+1} - t_n``, ``h1 = t_n - t_{n-1}`` and
the step ratio ``w = h / h1``, variable-step BDF2 reads

.. math::

    \\frac{\\alpha_0 (y^{n+1} - y^n) - \\alpha_2 (y^n - y^{n-1})}{h} = f^{n+1},
    \\qquad \\alpha_0 = \\frac{1 + 2w}{1 + w},\\quad \\alpha_2 = \\frac{w^2}{1 + w}

which is implicit Euler with the effective step ``h / alpha_0`` and a known history
rate ``-alpha_2 (y^n - y^{n-1}) / h`` (:func:`coefficients`).  BDF2 is L-stable and,
with variable steps, zero-stable for ``w < 1 + sqrt 2``; the controller caps ``w`` at
:data:`MAX_RATIO`.  Implicit Euler is the case ``alpha_0 = 1, alpha_2 = 0``.

Local error (Milne's device).  The predictor is the polynomial through the last
``p + 1`` accepted values (``p`` = the scheme's order), evaluated at ``t_{n+1}``; the
corrector is the converged step.  For smooth solutions

* implicit Euler, linear predictor: ``LTE = h / (2h + h1) (y_c - y_p)`` (1/3 at
  constant step; the local error is ``+h^2 y''/2``, the predictor's ``-h (h + h1) y''/2``);
* BDF2, quadratic predictor through ``t_n, t_{n-1}, t_{n-2}``:
  ``LTE = (h/alpha_0) / (h + h1 + h2 + h/alpha_0) (y_c - y_p)`` (2/11 at constant step;
  the local error is ``+h^2 (h + h1) y'''/(6 alpha_0)``, the predictor's
  ``-h (h + h1) (h + h1 + h2) y'''/6``).

While fewer values are known (the steps right after the bath jump) the predictor has
the order the history allows, and the estimate is the (larger) predictor difference
itself: conservative.  The error norm is a root mean square over cells of
``LTE / (atol + rtol * scale)`` with ``scale`` the field's distance from its bath value
(see :func:`error_norm`); a step is accepted when the norm is at most 1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: largest step ratio h_{n+1}/h_n for BDF2 (zero-stable below 1 + sqrt 2 = 2.414)
MAX_RATIO = 2.0

#: without a stop test (stop_tol = 0), atol = 0 means this x rtol x the jump
AUTO_ATOL_NO_STOP = 1e-6


def auto_atol(rtol: float, jump: float, stop_tol: float) -> float:
    """The absolute error floor below which nothing matters: ``rtol x stop_tol x jump``.

    Errors of the field that small are below what the run's own stop test (every field
    within ``stop_tol`` of its bath value, relative to the jump) ignores: the lowest
    floor of mu for ``atol = 0`` (the driver's ``OperatorSplit._mu_atol`` raises it
    where the swelling allows).  ``jump`` 0 (mu where only T jumps) counts as 1.
    """
    level = stop_tol if stop_tol > 0 else AUTO_ATOL_NO_STOP
    return rtol * level * (jump or 1.0)


def order(scheme: str) -> int:
    """Order of accuracy of ``scheme``."""
    return 2 if scheme == "bdf2" else 1


@dataclass(frozen=True)
class Coefficients:
    """One step's scheme: effective step and history weight.

    Attributes
    ----------
    dt_eff : float
        ``h / alpha_0``: the step implicit Euler would take with the same leading term.
    beta : float
        ``alpha_2 / alpha_0``: the history term is ``beta (y^n - y^{n-1})``.
    """

    dt_eff: float
    beta: float

    @property
    def bdf2(self) -> bool:
        return self.beta != 0.0


def coefficients(scheme: str, h: float, h1: float | None) -> Coefficients:
    """Coefficients of the step ``h`` after the step ``h1`` (None: no history, Euler)."""
    if scheme != "bdf2" or not h1:
        return Coefficients(h, 0.0)
    w = h / h1
    a0 = (1 + 2 * w) / (1 + w)
    a2 = w * w / (1 + w)
    return Coefficients(h / a0, a2 / a0)


def predict(times: list[float], values: list[np.ndarray], t: float) -> np.ndarray:
    """Value at ``t`` of the polynomial through ``(times[i], values[i])`` (Newton form)."""
    n = len(times)
    coef = [np.asarray(v, float) for v in values]
    for j in range(1, n):
        for i in range(n - 1, j - 1, -1):
            coef[i] = (coef[i] - coef[i - 1]) / (times[i] - times[i - j])
    out = coef[-1]
    for i in range(n - 2, -1, -1):
        out = coef[i] + (t - times[i]) * out
    return out


def lte_factor(scheme: str, steps: list[float], dt_eff: float) -> float:
    """``|LTE| / |y_c - y_p|`` for the scheme and the predictor the history allows.

    Parameters
    ----------
    steps : list of float
        ``[h, h1, h2, ...]``: this step first, then the earlier ones that the predictor
        uses (one fewer than its number of points).
    dt_eff : float
        ``h / alpha_0`` of this step.
    """
    h = steps[0]
    if scheme == "bdf2" and len(steps) >= 3:
        span = h + steps[1] + steps[2]
        return dt_eff / (span + dt_eff)
    if scheme == "euler" and len(steps) >= 2:
        return h / (2 * h + steps[1])
    # a predictor of lower order than the scheme: its own error dominates the difference
    return 1.0


def error_norm(lte: np.ndarray, y_old: np.ndarray, y_new: np.ndarray, y_bath: float,
               rtol: float, atol: float) -> float:
    """Root mean square over cells of ``lte / (atol + rtol * scale)``.

    ``scale`` is the field's distance from its bath value, the root mean square over
    cells of ``y - y_b`` (the larger of the step's two ends): the part of the change still
    to come, of the body as a whole.  An error of ``rtol`` relative to it delays the
    approach by about ``rtol`` times its time constant, the same for t50 as for t99.
    Measuring each cell against its own distance instead would make the cells next to
    the bath, equilibrated early, set the step for the whole run.  A field whose jump is
    zero (mu when only T jumps) is measured on its own excursion from the bath value;
    ``atol`` (kT for mu, K for T) is the floor below which differences no longer matter.
    """
    if lte.size == 0:
        return 0.0
    scale = max(float(np.sqrt(np.mean((y_old - y_bath) ** 2))), float(np.sqrt(np.mean((y_new - y_bath) ** 2))))
    w = np.abs(lte) / (atol + rtol * scale)
    return float(np.sqrt(np.mean(w * w)))


@dataclass(frozen=True)
class Controller:
    """PI step-size controller (Gustafsson) with a safety factor and growth limits.

    ``h_new = h * safety * err^(-kI/k) * err_prev^(kP/k)`` (Hairer & Wanner's form,
    kI = 0.7, kP = 0.4), with ``k`` the scheme's order plus one, bounded to
    ``[shrink, growth]``; a rejected step uses the elementary ``err^(-1/k)``.
    """

    growth: float = 2.0
    shrink: float = 0.2
    safety: float = 0.9
    kI: float = 0.7
    kP: float = 0.4

    def factor(self, err: float, err_prev: float | None, k: int, accepted: bool) -> float:
        err = max(err, 1e-10)
        if not accepted:
            return min(0.9, max(self.shrink, self.safety * err ** (-1.0 / k)))
        f = self.safety * err ** (-self.kI / k)
        if err_prev:
            f *= max(err_prev, 1e-10) ** (self.kP / k)
        return min(self.growth, max(self.shrink, f))
