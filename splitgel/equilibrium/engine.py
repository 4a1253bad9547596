"""One engine for every homogeneous equilibrium of docs/model.md section 5.

Each case (free swelling, uniaxial constraint, constrained layer) reduces to a
scalar relation between the swelling ratio ``J`` and the temperature at a given
bath chemical potential ``mu``::

    mu = a(J) + T b(J),   b(J) = (B0 - B1)/J^2 + 2 B1/J^3

because chi0 and chi1 are affine in T.  ``a(J)`` is the case's elastic term plus
the athermal part of ``m1``.  Hence every equilibrium curve is explicit,
``T(J) = (mu - a(J))/b(J)``, which traces unstable branches as easily as stable
ones.  Turning points are the zeros of ``dT/dJ``, i.e. of
``g(J) = a'(J) b(J) + (mu - a(J)) b'(J)``; a state is stable where
``dmu/dJ|_T = a'(J) + T b'(J) > 0``.

Everything is computed in ``u = ln(J - 1)`` so that states near the dry limit
(``J -> 1``) keep full relative precision and the root scan spans many decades.

Branches: the turning points and the pole of ``T(J)`` (``b = 0``) cut the J axis
into pieces on which ``T(J)`` is monotone, so each piece holds at most one state
at any T.  Those pieces are the *branches*; stability is constant on each.
"""

from __future__ import annotations

import abc
import logging
import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

from ..errors import InputError
from ..material.params import Gel

log = logging.getLogger(__name__)

#: Scan range of ``J - 1`` (states outside it are not reported).
X_MIN, X_MAX = 1e-12, 1e8
#: Scan grid density (points per decade of ``J - 1``).
PER_DECADE = 60
#: Temperatures are solved in blocks of this many to bound memory.
_BLOCK = 256


@dataclass(frozen=True)
class State:
    """One homogeneous equilibrium state.

    Attributes
    ----------
    T : float
        Temperature (K).
    J : float
        Swelling ratio (current / dry volume).
    stretch : float
        ``J**(1/3)``, whatever the case.
    stable : bool
        ``dmu/dJ > 0`` along the case's deformation path.
    branch : int
        Index of the monotone piece of ``T(J)`` the state lies on (0 = driest).
    extra : dict
        Case-specific quantities (``lateral_stretch``, ``s33``, ...), stresses in kT/nu.
    """

    T: float
    J: float
    stretch: float
    stable: bool
    branch: int = 0
    extra: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        """JSON-ready dict: ``T, J, stretch, stable`` and the case's extra keys."""
        d = {"T": self.T, "J": self.J, "stretch": self.stretch, "stable": self.stable}
        d.update(self.extra)
        return d


@dataclass(frozen=True)
class TurningPoint:
    """A fold of the equilibrium curve, where ``dT/dJ = 0`` (and ``dmu/dJ|_T = 0``)."""

    T: float
    J: float

    def as_dict(self) -> dict:
        return {"T": self.T, "J": self.J}


@dataclass(frozen=True)
class Curve:
    """All states at each of a set of temperatures, as flat arrays (one entry per state).

    Attributes
    ----------
    T, J, stretch : ndarray
        Temperature, swelling ratio, ``J**(1/3)``.
    stable : ndarray of bool
    branch : ndarray of int
        Branch index (see :class:`State`); states with one index form one line.
    extra : dict of ndarray
        Case-specific quantities.
    turning_points : list of TurningPoint
        Those inside the temperature range.
    """

    T: np.ndarray
    J: np.ndarray
    stretch: np.ndarray
    stable: np.ndarray
    branch: np.ndarray
    extra: dict
    turning_points: list

    def __len__(self) -> int:
        return int(self.T.size)

    @property
    def states(self) -> list[State]:
        """The same data as a list of :class:`State`."""
        keys = list(self.extra)
        return [
            State(float(self.T[i]), float(self.J[i]), float(self.stretch[i]), bool(self.stable[i]),
                  int(self.branch[i]), {k: float(self.extra[k][i]) for k in keys})
            for i in range(len(self))
        ]


@dataclass(frozen=True)
class Branch:
    """A sampled piece of the parametric curve ``T(J)`` (monotone, constant stability)."""

    index: int
    J: np.ndarray
    T: np.ndarray
    stable: bool
    extra: dict


def check_positive(value, name, what="number") -> float:
    """``value`` as a float, or :class:`InputError` unless positive and finite."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = math.nan
    if not (math.isfinite(v) and v > 0):
        raise InputError(f"{name} must be a positive finite {what}, got {value!r}")
    return v


def check_temperature(T, name="T") -> float:
    """``T`` as a float, or :class:`InputError` unless positive and finite."""
    return check_positive(T, name, what="temperature in K")


class HomogeneousEquilibrium(abc.ABC):
    """Equilibria of one homogeneous case; subclasses supply the elastic term.

    Subclasses implement :meth:`elastic` (the network's contribution to mu along the
    case's path, and its J-derivative) and :meth:`derived` (case quantities).

    Parameters
    ----------
    gel : Gel
        Material constants.
    mu : float
        Bath chemical potential in kT (0 = pure water).
    """

    kind = "generic"

    def __init__(self, gel: Gel, mu: float = 0.0):
        if not isinstance(gel, Gel):
            raise InputError(f"gel must be a splitgel Gel, got {type(gel).__name__}")
        try:
            mu = float(mu)
        except (TypeError, ValueError):
            raise InputError(f"mu must be a finite number, got {mu!r}") from None
        if not math.isfinite(mu):
            raise InputError(f"mu must be a finite number, got {mu!r}")
        self.gel, self.mu = gel, mu
        self._c1, self._c0 = gel.B0 - gel.B1, 2.0 * gel.B1
        if self._c1 == 0 and self._c0 == 0:
            raise InputError("chi does not depend on T (B0 = B1 = 0): no temperature curve")
        u = np.linspace(math.log(X_MIN), math.log(X_MAX),
                        int(PER_DECADE * math.log10(X_MAX / X_MIN)) + 1)
        self._tp_u = self._turning_u(u)
        breaks = [u[0], *self._tp_u, u[-1]]
        # The pole of T(J): b(J) = 0 where (B0 - B1) J + 2 B1 = 0.
        if self._c1 != 0:
            Jb = -self._c0 / self._c1
            if X_MIN < Jb - 1 < X_MAX:
                breaks.append(math.log(Jb - 1.0))
        self._breaks = np.unique(np.asarray(breaks))
        # Adding the breaks to the scan grid makes every grid cell lie inside one
        # monotone piece, so two close states near a fold can never hide in one cell.
        self._grid = np.unique(np.concatenate([u, self._breaks]))

    # --- the case's contribution -------------------------------------------------
    @abc.abstractmethod
    def elastic(self, J):
        """Network part of mu along the path and its J-derivative, ``(e, de/dJ)``."""

    def derived(self, J) -> dict:
        """Case-specific quantities at swelling ratio ``J`` (arrays)."""
        return {}

    # --- the scalar relation in u = ln(J - 1) --------------------------------------
    def _a(self, x):
        g = self.gel
        J = 1.0 + x
        e, _ = self.elastic(J)
        return e + (np.log(x) - np.log1p(x)) + 1.0 / J + (g.A0 - g.A1) / J**2 + 2.0 * g.A1 / J**3

    def _da(self, x):
        g = self.gel
        J = 1.0 + x
        _, de = self.elastic(J)
        return de + 1.0 / (J**2 * x) - 2.0 * (g.A0 - g.A1) / J**3 - 6.0 * g.A1 / J**4

    def _b(self, x):
        J = 1.0 + x
        return self._c1 / J**2 + self._c0 / J**3

    def _db(self, x):
        J = 1.0 + x
        return -2.0 * self._c1 / J**3 - 3.0 * self._c0 / J**4

    def _f(self, u, T):
        x = np.exp(u)
        return self._a(x) + T * self._b(x) - self.mu

    def _df_du(self, u, T):
        x = np.exp(u)
        return (self._da(x) + T * self._db(x)) * x

    def _T_of_u(self, u):
        x = np.exp(u)
        with np.errstate(divide="ignore", invalid="ignore"):
            return (self.mu - self._a(x)) / self._b(x)

    def _turning_u(self, u):
        def g(uu):
            x = np.exp(uu)
            return self._da(x) * self._b(x) + (self.mu - self._a(x)) * self._db(x)

        gv = g(u)
        idx = np.nonzero(np.sign(gv[:-1]) * np.sign(gv[1:]) < 0)[0]
        roots = [brentq(g, u[i], u[i + 1], xtol=1e-15, rtol=1e-15, maxiter=200) for i in idx]
        roots += list(u[np.nonzero(gv == 0)[0]])
        return sorted(roots)

    # --- public scalar functions ----------------------------------------------------
    def mu_at(self, J, T):
        """Chemical potential of the homogeneous state with swelling ratio ``J`` at ``T``."""
        x = np.asarray(J, dtype=float) - 1.0
        return self._a(x) + np.asarray(T, dtype=float) * self._b(x)

    def dmu_dJ(self, J, T):
        """``dmu/dJ`` at fixed T along the case's path (> 0: stable)."""
        x = np.asarray(J, dtype=float) - 1.0
        return self._da(x) + np.asarray(T, dtype=float) * self._db(x)

    def temperature(self, J):
        """The explicit curve ``T(J) = (mu - a(J))/b(J)`` (any sign; inf at the pole)."""
        return self._T_of_u(np.log(np.asarray(J, dtype=float) - 1.0))

    # --- states -------------------------------------------------------------------
    def _refine(self, lo, hi, T):
        """Vectorised bracketed Newton in u (bisection whenever Newton leaves the bracket)."""
        flo = self._f(lo, T)
        x = 0.5 * (lo + hi)
        for _ in range(200):
            fx = self._f(x, T)
            same = np.sign(fx) == np.sign(flo)
            lo = np.where(same, x, lo)
            flo = np.where(same, fx, flo)
            hi = np.where(same, hi, x)
            with np.errstate(divide="ignore", invalid="ignore"):
                xn = x - fx / self._df_du(x, T)
            inside = (xn > lo) & (xn < hi)
            xn = np.where(inside, xn, 0.5 * (lo + hi))
            xn = np.where(fx == 0, x, xn)
            done = np.abs(xn - x) <= 2e-16 * (1.0 + np.abs(x))
            x = xn
            if done.all():
                break
        else:  # pragma: no cover - Newton/bisection always converges on a sign change
            log.warning("equilibrium root refinement did not converge to round-off")
        return x

    def _solve(self, Ts):
        """All roots for each temperature in ``Ts``: ``(index into Ts, u)``, sorted."""
        Ts = np.asarray(Ts, dtype=float)
        it_all, u_all = [], []
        for start in range(0, Ts.size, _BLOCK):
            Tb = Ts[start:start + _BLOCK]
            F = self._f(self._grid[None, :], Tb[:, None])
            s = np.sign(F)
            it, ig = np.nonzero(s[:, :-1] * s[:, 1:] < 0)
            u = self._refine(self._grid[ig], self._grid[ig + 1], Tb[it])
            iz, gz = np.nonzero(s == 0)
            it_all += [it + start, iz + start]
            u_all += [u, self._grid[gz]]
        it = np.concatenate(it_all)
        u = np.concatenate(u_all)
        order = np.lexsort((u, it))
        return it[order], u[order]

    def _arrays(self, Ts):
        Ts = np.asarray(Ts, dtype=float)
        it, u = self._solve(Ts)
        T = Ts[it]
        J = 1.0 + np.exp(u)
        stable = self.dmu_dJ(J, T) > 0
        branch = np.searchsorted(self._breaks, u, side="right") - 1
        return T, J, stable, branch

    def states_at(self, T) -> list[State]:
        """Every equilibrium state at temperature ``T`` (K), driest first.

        Parameters
        ----------
        T : float
            Positive finite temperature.

        Returns
        -------
        list of State
            Usually one, three inside the transition window.  Only states with
            ``1e-12 < J - 1 < 1e8`` are found.
        """
        T = check_temperature(T)
        return self._make_curve(*self._arrays([T]), []).states

    def state(self, T) -> State:
        """The unique state at ``T``; InputError if there are several or none."""
        states = self.states_at(T)
        if len(states) != 1:
            raise InputError(f"{len(states)} equilibrium states at T = {T} K, not one")
        return states[0]

    def _make_curve(self, T, J, stable, branch, tps):
        return Curve(T=T, J=J, stretch=np.cbrt(J), stable=stable, branch=branch,
                     extra=self.derived(J), turning_points=tps)

    def curve(self, T_lo, T_hi, points=201) -> Curve:
        """All states at ``points`` equally spaced temperatures in ``[T_lo, T_hi]``.

        Returns
        -------
        Curve
            Flat arrays, one entry per state (several per T inside the window).
        """
        T_lo, T_hi = check_temperature(T_lo, "T_lo"), check_temperature(T_hi, "T_hi")
        if not T_lo < T_hi:
            raise InputError(f"the temperature range must have T_lo < T_hi, got {T_lo} .. {T_hi}")
        if int(points) != points or points < 2:
            raise InputError(f"points must be an integer >= 2, got {points!r}")
        Ts = np.linspace(T_lo, T_hi, int(points))
        tps = [tp for tp in self.turning_points() if T_lo <= tp.T <= T_hi]
        return self._make_curve(*self._arrays(Ts), tps)

    def turning_points(self) -> list[TurningPoint]:
        """Folds of the curve at positive finite T, by increasing J.

        All folds of the formula are returned, including any outside the chi fit
        range (for PNIPAM, one near J = 1.046, T = 148 K); filter by T as needed.
        Located by brentq on ``g = a' b + (mu - a) b'`` in ``ln(J - 1)`` to ~1e-15.
        """
        out = []
        for u in self._tp_u:
            T = float(self._T_of_u(u))
            if math.isfinite(T) and T > 0:
                out.append(TurningPoint(T=T, J=float(1.0 + math.exp(u))))
        return out

    def branches(self, T_lo, T_hi, points=400) -> list[Branch]:
        """The parametric curve ``T(J)`` sampled on each branch, clipped to ``[T_lo, T_hi]``.

        Smooth through the folds (it is parametrised by J), for plotting.
        """
        T_lo, T_hi = check_temperature(T_lo, "T_lo"), check_temperature(T_hi, "T_hi")
        if not T_lo < T_hi:
            raise InputError(f"the temperature range must have T_lo < T_hi, got {T_lo} .. {T_hi}")
        it, u_end = self._solve([T_lo, T_hi])
        b_end = np.searchsorted(self._breaks, u_end, side="right") - 1
        T_brk = self._T_of_u(self._breaks)
        out = []
        for k in range(self._breaks.size - 1):
            cand = list(u_end[b_end == k])
            for j in (k, k + 1):
                if np.isfinite(T_brk[j]) and T_lo <= T_brk[j] <= T_hi:
                    cand.append(self._breaks[j])
            if len(cand) < 2:
                continue
            u = np.linspace(min(cand), max(cand), int(points))
            T = self._T_of_u(u)
            keep = np.isfinite(T) & (T >= T_lo * (1 - 1e-12)) & (T <= T_hi * (1 + 1e-12))
            u, T = u[keep], T[keep]
            if u.size < 2:
                continue
            J = 1.0 + np.exp(u)
            mid = u.size // 2
            stable = bool(self.dmu_dJ(J[mid], T[mid]) > 0)
            out.append(Branch(index=k, J=J, T=T, stable=stable, extra=self.derived(J)))
        return out

    def __repr__(self) -> str:
        return f"{type(self).__name__}(Nv={self.gel.Nv}, mu={self.mu})"
