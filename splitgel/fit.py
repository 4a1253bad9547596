"""Fit scene parameters to a measured swelling curve (``splitgel fit``).

The data is a CSV with ``time_s`` and one of ``volume_ratio`` (V over the initial mesh
state's volume, as in history.csv), ``volume_ratio_dry`` or ``mass_ratio_dry``.  The
parameters are dotted scene keys with positive values (``material.Nv``, ``material.D``);
they are fitted by :func:`scipy.optimize.least_squares` in their logarithms, within bounds.

Every residual evaluation is a run of the scene, through the machinery of ``splitgel sweep``
(:func:`splitgel.sweep.run_cases`): the runs of one Jacobian's finite-difference columns are
submitted together and run in parallel, and a run already made (the same overrides) is read
back instead of being repeated.  Each run ends at the data's last time converted to tbar with
the trial D (``tbar = D t / L^2``), rounded up on a grid of ratio ``END_GRID`` so that nearby
trials share runs (the history up to a time does not depend on a later end).

Adaptive steps make a run's output slightly non-smooth in its parameters, so the
finite-difference step is fixed (``FD_STEP`` in the log-parameter, forward differences) and
the runs use a time tolerance well below it (``time.rtol = RUN_RTOL`` unless ``--set``).

Method 1 (mechanics and diffusion, no heat): the history in tbar does not depend on D, which
only rescales time.  D is then not a run parameter: its residuals and its Jacobian column
come from the same runs (interpolated at ``D t / L^2``), so fitting D costs no runs.

Standard errors: from the Jacobian at the optimum, ``cov = s^2 (J^T J)^-1`` in the
log-parameters with ``s^2 = |r|^2 / (m - n)``, then ``se(p) = p se(ln p)`` (first order).
"""

from __future__ import annotations

import json
import logging
import math
from pathlib import Path

import numpy as np

from .errors import InputError, NumericalFailure
from .sweep.cases import read_csv_rows

log = logging.getLogger(__name__)

COLUMNS = ("volume_ratio", "volume_ratio_dry", "mass_ratio_dry")
#: the fixed finite-difference step in ln(parameter)
FD_STEP = 1e-3
#: time tolerance of the residual runs (well below FD_STEP: see the module docstring)
RUN_RTOL = 1e-5
#: run ends are rounded up to END_GRID**k x (a reference time) so that nearby trials share runs
END_GRID = 1.1
#: default bounds: the initial value times / divided by this
BOUND_FACTOR = 100.0


def read_data(path) -> tuple[np.ndarray, np.ndarray, str]:
    """``(time_s, values, column)`` of a measured curve (one clear InputError for anything wrong)."""
    path = Path(path)
    rows = read_csv_rows(path, "--data")
    if not rows:
        raise InputError(f"--data {path}: empty")
    header = [h.strip() for h in rows[0]]
    cols = [c for c in COLUMNS if c in header]
    if "time_s" not in header or len(cols) != 1:
        raise InputError(f"--data {path}: the header needs time_s and exactly one of {', '.join(COLUMNS)}, "
                         f"got {header}")
    it, iv = header.index("time_s"), header.index(cols[0])
    try:
        t = np.array([float(r[it]) for r in rows[1:]])
        v = np.array([float(r[iv]) for r in rows[1:]])
    except (ValueError, IndexError):
        raise InputError(f"--data {path}: every row needs numbers under time_s and {cols[0]}") from None
    if len(t) < 3:
        raise InputError(f"--data {path}: {len(t)} points; a fit needs at least 3")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(v)) and np.all(t >= 0) and np.all(np.diff(t) > 0)):
        raise InputError(f"--data {path}: time_s must be finite, non-negative and increasing, values finite")
    return t, v, cols[0]


def _get(setup, key: str):
    """The value of the dotted scene key ``key`` in the typed setup (``material.Nv``: ``setup.material.Nv``)."""
    from .scene.defaults import DEFAULTS

    sec, _, name = key.partition(".")
    if name not in DEFAULTS.get(sec, {}):
        raise InputError(f"--param {key}: no such scene key")
    return getattr(setup.table(sec), name)


class _Model:
    """The scene's prediction of the data column at the data times, for log-parameters ``x``."""

    def __init__(self, scene_path, params, t, column, common, folder, client, scheduler, workers):
        from .api import load_scene

        self.scene_path, self.params, self.t, self.column = scene_path, list(params), t, column
        #: the user's scene (with their --set): what fitted.toml writes, without the fit's own run settings
        self.user_scene = load_scene(scene_path, common)
        self.common = [*common]
        if not any(s.split("=", 1)[0].strip() == "time.rtol" for s in self.common):
            self.common.append(f"time.rtol={RUN_RTOL!r}")
        # the runs' outputs that a fit reads are history.csv and summary.json
        self.common += ["output.xdmf=false", "output.figures=false"]
        self.scene = load_scene(scene_path, self.common)
        self.setup = setup = self.scene.setup
        self.source = {"text": self.scene.source["text"], "path": self.scene.source["path"]}
        self.L = float(setup.scene.length_m)
        self.D_scene = float(setup.material.D)
        #: D only rescales time (method 1: no heat)
        self.D_free = "material.D" in self.params and not setup.has_heat
        self.folder, self.client, self.scheduler, self.workers = Path(folder), client, scheduler, workers
        self.runs = 0
        self._curves = {}  # case name -> (tbar, values, at equilibrium)

    def values(self, x) -> dict:
        return {k: float(math.exp(xi)) for k, xi in zip(self.params, x)}

    def _D(self, p):
        return p.get("material.D", self.D_scene)

    def _case(self, p):
        from .sweep.cases import Case

        D = self._D(p)
        tbar_end = D * float(self.t[-1]) / self.L**2 * math.exp(2 * FD_STEP)
        # rounded up on a geometric grid: trials with nearby D share their runs
        end = END_GRID ** math.ceil(math.log(tbar_end) / math.log(END_GRID))
        ov = [(k, repr(v)) for k, v in p.items() if not (self.D_free and k == "material.D")]
        return Case(tuple([*ov, ("time.end", repr(float(f"{end:.12g}")))]))

    def curves(self, trials: list[dict]) -> None:
        """Make (in parallel) the runs of ``trials`` not yet made."""
        from .sweep.runner import run_cases

        need = {}
        for p in trials:
            c = self._case(p)
            if c.name not in self._curves:
                need[c.name] = c
        if not need:
            return
        rows = run_cases(self.source, self.common, list(need.values()), self.folder, client=self.client,
                         scheduler=self.scheduler, workers=self.workers)
        self.runs += len(need)
        for name, row in rows.items():
            if row.get("status") != "ok":
                raise NumericalFailure(f"fit: the run {self.folder / name} failed: {row.get('message')}",
                                       {"case": name})
            import pandas as pd

            h = pd.read_csv(self.folder / name / "history.csv")
            self._curves[name] = (h["tbar"].to_numpy(), h[self.column].to_numpy(),
                                  "equilibrium" in str(row.get("message", "")))

    def predict(self, p: dict) -> np.ndarray:
        """The data column at the data times for parameters ``p`` (its run must be made)."""
        from scipy.interpolate import PchipInterpolator

        tb, y, eq = self._curves[self._case(p).name]
        s = self._D(p) * self.t / self.L**2
        if s[-1] > tb[-1] * (1 + 1e-9) and not eq:
            raise NumericalFailure(f"fit: the run ends at tbar = {tb[-1]:.6g} before the data's {s[-1]:.6g}")
        # monotone cubic: smooth in the data times (so in D) and no overshoot between steps
        f = PchipInterpolator(tb, y, extrapolate=False)
        out = f(np.minimum(s, tb[-1]))
        return np.where(s >= tb[-1], y[-1], out)


def fit(scene_path, data, params, out, *, common=None, client=None, scheduler=None, workers=None,
        bounds=None, quiet=True) -> dict:
    """Fit ``params`` of the scene to the curve in ``data``; write fit.json, fit.png, fitted.toml in ``out``.

    Parameters
    ----------
    scene_path : path
        The scene (TOML).
    data : path
        CSV with ``time_s`` and one of :data:`COLUMNS`.
    params : list of str
        Dotted scene keys with positive values.
    out : path
        Output folder (``runs/`` holds every residual run).
    common : list of str, optional
        ``--set`` overrides for every run.
    client, scheduler, workers
        As for :func:`splitgel.sweep.sweep`.
    bounds : dict, optional
        Dotted key -> (low, high); default the initial value / and x :data:`BOUND_FACTOR`.

    Returns
    -------
    dict
        The content of fit.json: ``params`` (key -> ``value``, ``stderr``, ``initial``), ``runs``,
        ``rms``, ``nfev``, ``njev``, ``success``, ``message``.
    """
    from scipy.optimize import least_squares

    from .run.folder import ensure_folder
    from .sweep.runner import _Session

    t, y, column = read_data(data)
    params = list(params)
    if not params:
        raise InputError("a fit needs at least one --param")
    if len(set(params)) != len(params):
        raise InputError("a --param is given twice")
    out = ensure_folder(out)
    with _Session(client, scheduler, workers) as cl:
        model = _Model(scene_path, params, t, column, list(common or []), out / "runs", cl, None, None)
        p0 = {}
        for k in params:
            v = _get(model.setup, k)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0:
                raise InputError(f"--param {k}: a fitted parameter needs a positive number, the scene has {v!r}")
            p0[k] = float(v)
        bounds = bounds or {}
        lo = np.log([bounds.get(k, (p0[k] / BOUND_FACTOR, None))[0] for k in params])
        hi = np.log([bounds.get(k, (None, p0[k] * BOUND_FACTOR))[1] for k in params])
        x0 = np.log([p0[k] for k in params])
        if len(t) <= len(params):
            raise InputError(f"--data: {len(t)} points for {len(params)} parameters")

        def trials(x):
            """The base point and its forward-difference points (the D step costs no run in method 1)."""
            base = model.values(x)
            pts = [base]
            for i, k in enumerate(params):
                if model.D_free and k == "material.D":
                    continue
                xi = np.array(x, float)
                xi[i] += FD_STEP
                pts.append(model.values(xi))
            return base, pts

        def fun(x):
            base = model.values(x)
            model.curves([base])
            return model.predict(base) - y

        def jac(x):
            base, pts = trials(x)
            model.curves(pts)  # the columns' runs together: in parallel on the cluster
            r0 = model.predict(base)
            cols = []
            for i in range(len(params)):
                xi = np.array(x, float)
                xi[i] += FD_STEP
                cols.append((model.predict(model.values(xi)) - r0) / FD_STEP)
            return np.stack(cols, axis=1)

        res = least_squares(fun, x0, jac=jac, bounds=(lo, hi), x_scale=1.0, method="trf")
        Jm = jac(res.x)
        m, n = len(y), len(params)
        s2 = float(res.fun @ res.fun) / max(m - n, 1)
        try:
            cov = s2 * np.linalg.inv(Jm.T @ Jm)
            se_log = np.sqrt(np.clip(np.diag(cov), 0.0, None))
        except np.linalg.LinAlgError:
            se_log = np.full(n, np.nan)
        best = model.values(res.x)
        result = {
            "scene": str(Path(scene_path).resolve()), "data": str(Path(data).resolve()), "column": column,
            "params": {k: {"value": best[k], "stderr": float(best[k] * se_log[i]), "initial": p0[k],
                           "bounds": [float(math.exp(lo[i])), float(math.exp(hi[i]))]}
                       for i, k in enumerate(params)},
            "runs": model.runs, "rms": float(math.sqrt(float(res.fun @ res.fun) / m)), "nfev": int(res.nfev),
            "njev": int(res.njev or 0), "success": bool(res.success), "message": str(res.message),
            "fd_step_log": FD_STEP, "D_rescales_time": model.D_free, "common": model.common,
        }
        fitted = model.predict(best)
    (out / "fit.json").write_text(json.dumps(result, indent=1))
    _figure(out / "fit.png", t, y, fitted, column, result)
    (out / "fitted.toml").write_text(fitted_scene_toml(model.user_scene, best))
    log.info("fit: %s in %d runs", ", ".join(f"{k} = {v:.6g}" for k, v in best.items()), model.runs)
    return result


def _figure(path, t, y, fitted, column, result):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6, 4))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.plot(t, y, "o", ms=4, label="data")
    ax.plot(t, fitted, "-", label="fit: " + ", ".join(
        f"{k.split('.')[-1]} = {v['value']:.4g} ± {v['stderr']:.2g}" for k, v in result["params"].items()))
    ax.set_xlabel("t (s)")
    ax.set_ylabel(column)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def fitted_scene_toml(scene: dict, values: dict) -> str:
    """The resolved scene as a TOML scene file, with the fitted values (every key written)."""
    from .api import _toml_value

    doc = json.loads(json.dumps(scene))
    for k, v in values.items():
        sec, _, name = k.partition(".")
        doc[sec][name] = v
    # the preset would be overridden anyway by the written Nv and D; it stays for the record
    doc["scene"]["name"] = f"{doc['scene']['name']}_fit"
    lines = ["# written by splitgel fit: the fitted scene (every key resolved; see fit.json)"]
    fitted = ", ".join(f"{k} = {v:.6g}" for k, v in values.items())
    lines.append(f"# fitted: {fitted}")
    for sec, keys in doc.items():
        lines.append(f"\n[{sec}]")
        for k, v in keys.items():
            if isinstance(v, dict) and not v:
                continue
            lines.append(f"{k} = {_toml_value(v, f'{sec}.{k}')}")
    return "\n".join(lines) + "\n"
