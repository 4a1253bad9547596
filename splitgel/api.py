"""The Python interface (CONTRACT.md, "Python"): scenes, runs, and the driver's states.

A thin layer over what ``splitgel run`` does, so that a script, a notebook and the
command line give the same numbers::

    import splitgel

    scene = splitgel.load_scene("studies/cube_method2.toml", {"mesh.cells": [2, 2, 2]})
    run = splitgel.run(scene, out="runs/cube")        # a Run: summary, history, fields
    run.history["D.stretch"].iloc[-1]

    for t, state in splitgel.simulate(scene):           # nothing written without out=
        print(t, state.probes["D"]["stretch"])

Everything here is re-exported from :mod:`splitgel`.  Bad input raises
:class:`~splitgel.errors.InputError` (the command line's exit 2).
"""

from __future__ import annotations

import json
import logging
import math
import os
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import InputError, NumericalFailure

log = logging.getLogger(__name__)

__all__ = ["InputError", "NumericalFailure", "Run", "Scene", "State", "load_scene", "run", "simulate", "validate"]


# -- scenes ------------------------------------------------------------------------------

class Scene(dict):
    """A resolved scene: every key, layered over the defaults and validated.

    It is the nested dict of the scene file's tables, one entry per section (the
    record a run saves, and what dotted-key overrides act on), and it remembers where it
    came from (:attr:`source`), so that a run started from Python checkpoints the same
    record as ``splitgel run`` and can be resumed by either.  What a run reads of it is
    :attr:`setup`, the scene built once into typed objects (``scene.setup.material.Nv``).
    Build one with :func:`load_scene`; :func:`run` and :func:`simulate` also take a
    path or a plain dict of sections (layered over the defaults).

    Parameters
    ----------
    resolved : dict
        A resolved scene (as :func:`splitgel.scene.resolve` returns).
    source : dict, optional
        ``{"text", "path", "overrides"}``: the scene file's text and absolute path and
        the overrides applied to it (``KEY=VALUE`` strings); None where there is no file.

    Attributes
    ----------
    source : dict
    """

    def __init__(self, resolved: Mapping, source: Mapping | None = None):
        super().__init__(resolved)
        self.source = {"text": None, "path": None, "overrides": [], **(source or {})}

    @property
    def name(self) -> str:
        """``scene.name``."""
        return self["scene"]["name"]

    @property
    def setup(self):
        """The scene built into typed objects: a :class:`splitgel.run.model.RunSetup`.

        Its tables are frozen dataclasses (``setup.time.dt0``, ``setup.mesh.cells``), with
        what a run derives from them (the gel, the initial stretches ``F0``, the bath's
        jump, the boundary conditions, the probe points, the time stepping).  Built afresh
        from the dict at each access (a few milliseconds): keep the result.

        Raises
        ------
        InputError
            A bath with no equilibrium, or an initial state with no single stable one.
        """
        from .run.setup import build_setup

        return build_setup(self)

    def __reduce__(self):
        # pickling (e.g. to a worker process) keeps the source record, not only the dict
        return (Scene, (dict(self), self.source))


def _toml_value(value, key: str) -> str:
    """A Python value written as the TOML value ``--set KEY=VALUE`` would read back."""
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        v = float(value)
        return repr(v) if math.isfinite(v) else ("nan" if math.isnan(v) else ("inf" if v > 0 else "-inf"))
    if isinstance(value, str):
        return json.dumps(value)  # a JSON string is a valid TOML basic string
    if isinstance(value, (list, tuple, np.ndarray)):
        return "[" + ", ".join(_toml_value(v, key) for v in value) + "]"
    if isinstance(value, Mapping):
        return "{" + ", ".join(f"{json.dumps(str(k))} = {_toml_value(v, key)}" for k, v in value.items()) + "}"
    raise InputError(f"override {key}: cannot use a {type(value).__name__} as a scene value")


def _override_strings(overrides) -> list[str]:
    """``KEY=VALUE`` strings (as ``--set`` takes) from strings or a mapping of dotted key -> value."""
    if overrides is None:
        return []
    if isinstance(overrides, str):
        # a lone string would otherwise be iterated character by character
        return [overrides]
    if isinstance(overrides, Mapping):
        return [f"{k}={_toml_value(v, k)}" for k, v in overrides.items()]
    out = list(overrides)
    if not all(isinstance(o, str) for o in out):
        raise InputError("overrides must be a mapping of dotted key -> value or a list of 'KEY=VALUE' strings")
    return out


def load_scene(path, overrides=None) -> Scene:
    """Read a scene file, layer it over the defaults, apply overrides, validate it.

    Parameters
    ----------
    path : str or path-like
        A TOML scene file (see ``splitgel/scene/defaults.py`` for every key).
    overrides : mapping or list of str, optional
        Either ``{"mesh.cells": [2, 2, 2], "material.Nv": 0.005}`` (dotted key -> Python
        value) or ``["mesh.cells=[2, 2, 2]"]`` (``--set`` strings, VALUE a TOML value).

    Returns
    -------
    Scene

    Raises
    ------
    InputError
        A missing or unreadable file, invalid TOML, an unknown key (the message
        suggests the closest one) or a value out of range.

    Examples
    --------
    >>> scene = load_scene("studies/free_swelling.toml", {"material.Nv": 0.005})
    >>> scene.setup.material.Nv
    0.005
    """
    from .scene.loader import read_scene_text, resolve_text

    path = Path(path)
    sets = _override_strings(overrides)
    text = read_scene_text(path)
    return _built(Scene(resolve_text(text, path, sets), {"text": text, "path": str(path.resolve()), "overrides": sets}))


def _built(scene: Scene) -> Scene:
    """``scene``, once its setup builds: input only the build can judge (a bath's equilibrium) fails here."""
    scene.setup  # noqa: B018 - built for its InputError
    return scene


def _as_scene(scene, overrides=None) -> Scene:
    """A :class:`Scene` from a Scene, a path or a dict of sections."""
    sets = _override_strings(overrides)
    if isinstance(scene, Scene):
        if not sets:
            return scene
        # re-resolved from its own file, so that the record of the overrides stays whole
        if scene.source.get("text") is not None:
            from .scene.loader import resolve_text

            all_sets = [*scene.source.get("overrides", []), *sets]
            return _built(Scene(resolve_text(scene.source["text"], scene.source["path"], all_sets),
                                {**scene.source, "overrides": all_sets}))
    if isinstance(scene, (str, os.PathLike)):
        return load_scene(scene, sets)
    if isinstance(scene, Mapping):
        from .scene.loader import resolve

        # a resolved scene resolves to itself, so a Scene or a plain dict of a few sections both work
        return _built(Scene(resolve(dict(scene), sets), {"overrides": sets}))
    raise InputError(f"a scene is a Scene, a path to a TOML file or a dict of sections, not {type(scene).__name__}")


def _default_out(scene: Scene) -> Path:
    from .run.folder import safe_name

    return Path("runs") / safe_name(scene.name)


# -- runs --------------------------------------------------------------------------------

def run(scene, out=None, *, overrides=None, resume: bool = False, overwrite: bool = False,
        quiet: bool = False) -> Run:
    """Run one scene into a run folder, as ``splitgel run`` does, and return the :class:`Run`.

    Parameters
    ----------
    scene : Scene, str, path-like or dict
        A :class:`Scene`, a TOML scene file, or a dict of sections layered over the defaults.
    out : str or path-like, optional
        The run folder (default ``runs/<scene.name>``).  A non-empty folder is refused
        unless ``resume`` or ``overwrite``.
    overrides : mapping or list of str, optional
        As for :func:`load_scene`, applied on top of ``scene``.
    resume : bool
        Continue the run checkpointed in ``out``; the scene must be the stored one.
    overwrite : bool
        Replace an earlier splitgel run in ``out`` (only a splitgel run folder is cleared).
    quiet : bool
        No progress line (it is shown only on a terminal anyway).

    Returns
    -------
    Run
        Its ``summary["status"]`` is ``"ok"``, ``"failed"`` (a numerical failure: the
        message says where and why; what was computed is saved) or ``"interrupted"``
        (Ctrl-C, which stops between steps; continue with ``resume=True``).

    Raises
    ------
    InputError
        Bad scene, folder in use or not a run folder, a checkpoint of another scene.

    See Also
    --------
    simulate : the same integration as a generator of states.
    """
    from .run import run_scene

    scene = _as_scene(scene, overrides)
    out = Path(out) if out is not None else _default_out(scene)
    run_scene(scene, out, resume=resume, quiet=quiet, overwrite=overwrite, source=scene.source)
    return Run(out)


class Run:
    """A run folder (CONTRACT.md, "Run directory"), read back.

    Parameters
    ----------
    path : str or path-like
        A folder written by :func:`run`, :func:`simulate` with ``out`` or ``splitgel run``.

    Attributes
    ----------
    path : pathlib.Path

    Raises
    ------
    InputError
        ``path`` has no ``summary.json``.
    """

    def __init__(self, path):
        self.path = Path(path)
        if not (self.path / "summary.json").is_file():
            raise InputError(f"{self.path} is not a finished splitgel run (no summary.json)")

    def __repr__(self) -> str:
        return f"Run({str(self.path)!r}, status={self.status!r})"

    @property
    def summary(self) -> dict:
        """``summary.json``: ``status``, ``message``, ``resolved``, ``final``, ``probes``, timings, ..."""
        return json.loads((self.path / "summary.json").read_text())

    @property
    def status(self) -> str:
        """``"ok"``, ``"failed"`` or ``"interrupted"``."""
        return self.summary["status"]

    @property
    def history(self):
        """``history.csv`` as a :class:`pandas.DataFrame`, one row per accepted step or load point.

        Columns as in CONTRACT.md (``t_s``, ``tbar``, ``dt``, ``volume_ratio``,
        ``<probe>.stretch``, ...); a value not computed is NaN.  Empty if the run failed
        before its first row.
        """
        import pandas as pd

        path = self.path / "history.csv"
        if not path.is_file() or path.stat().st_size == 0:
            return pd.DataFrame()
        return pd.read_csv(path)

    def fields(self):
        """Iterate over ``fields.xdmf``: ``(t, meshio.Mesh)`` per frame, oldest first.

        Each mesh is the mesh state (the geometry is written once) with the frame's
        ``point_data`` (``displacement``: warp by it for the deformed shape) and
        ``cell_data`` (``J``, ``mu``, ``T``, ``mean_stress``, ``von_mises``, where
        written).  ``t`` is tbar (the load point's index for a static run).

        Raises
        ------
        InputError
            The run wrote no fields (``output.xdmf = false``).
        """
        return self._frames(self._xdmf())

    @staticmethod
    def _frames(path):
        import meshio

        with meshio.xdmf.TimeSeriesReader(str(path)) as reader:
            points, cells = reader.read_points_cells()
            for k in range(reader.num_steps):
                t, point_data, cell_data = reader.read_data(k)
                yield float(t), meshio.Mesh(points, cells, point_data=point_data, cell_data=cell_data)

    def _xdmf(self):
        path = self.path / "fields.xdmf"
        if not path.is_file():
            raise InputError(f"{self.path} has no fields.xdmf (output.xdmf = false?)")
        return path

    def frame(self, frame: int = -1) -> dict:
        """One frame of ``fields.xdmf`` as plain arrays.

        Parameters
        ----------
        frame : int
            Frame index (negative from the end; default the last, the final state).

        Returns
        -------
        dict
            ``t`` (tbar; the load point's index for a static run), ``frames`` (how many
            there are), ``points`` (npoints, dim), ``cells`` (ncells, nodes per cell),
            ``displacement`` (npoints, dim) and the cell fields ``J``, ``mu``, ``T``,
            ``mean_stress`` and ``von_mises`` where written.

        Raises
        ------
        InputError
            The run wrote no fields (``output.xdmf = false``) or ``frame`` is out of range.
        """
        import meshio

        path = self._xdmf()
        with meshio.xdmf.TimeSeriesReader(str(path)) as reader:
            points, cells = reader.read_points_cells()
            n = reader.num_steps
            if not -n <= frame < n:
                raise InputError(f"frame {frame} out of range: {path} has {n} frames")
            t, point_data, cell_data = reader.read_data(frame % n)
        out = {"t": float(t), "frames": n, "points": np.asarray(points), "cells": np.asarray(cells[0].data)}
        out.update({k: np.asarray(v) for k, v in point_data.items()})
        # one cell block per mesh (a splitgel mesh has one element type)
        out.update({k: np.asarray(v[0]) for k, v in cell_data.items()})
        return out

    def figure(self, columns=None):
        """A plot of the history: probe stretches (or ``columns``) against tbar, or the load path.

        Parameters
        ----------
        columns : list of str, optional
            History columns to plot (default every ``<probe>.stretch``, else ``volume_ratio``).

        Returns
        -------
        matplotlib.figure.Figure
            Not shown or saved: ``run.figure().savefig("x.png")``; a notebook shows it.
        """
        from matplotlib.figure import Figure

        h = self.history
        fig = Figure(figsize=(6, 4))
        ax = fig.add_subplot()
        if h.empty:
            ax.set_title(f"{self.path.name}: no history")
            return fig
        cols = list(columns) if columns else ([c for c in h.columns if c.endswith(".stretch")] or ["volume_ratio"])
        missing = [c for c in cols if c not in h.columns]
        if missing:
            raise InputError(f"no history column {missing[0]!r}; there are: {', '.join(h.columns)}")
        static = self.summary["resolved"]["scene"]["physics"] == ["mechanics"]
        if static:
            # a static run's rows are load points: its x axis is the load
            x = "T" if h["T"].nunique() > 1 or h["mu"].nunique() <= 1 else "mu"
            for c in cols:
                ax.plot(h[x], h[c], "o-", ms=3, label=c)
            ax.set_xlabel("T (K)" if x == "T" else "mu (kT)")
        else:
            pos = h["tbar"] > 0  # a log time axis (the transients span decades) leaves t = 0 out
            for c in cols:
                ax.semilogx(h["tbar"][pos], h[c][pos], label=c)
            ax.set_xlabel("tbar = D t / L^2")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
        ax.set_title(self.summary["resolved"]["scene"]["name"])
        fig.tight_layout()
        return fig


# -- states ------------------------------------------------------------------------------

# eq=False: field-wise == on arrays has no single truth value; states compare by identity
@dataclass(frozen=True, eq=False)
class State:
    """The public view of one state of a run (a copy: read-only arrays).

    Attributes
    ----------
    t : float
        tbar = D t / L^2 (0 for a static scene).
    t_s : float
        Time in seconds.
    step : int
        Accepted steps so far (static scenes: the load point's index).
    u : ndarray (npoints, dim)
        Displacement at the mesh points, from the initial mesh state (zeros without mechanics).
    J : ndarray (ncells,)
        Swelling ratio J = det F (volume over dry volume), cell means.
    mu : ndarray (ncells,)
        Chemical potential of the solvent (kT), per cell.
    T : ndarray (ncells,)
        Temperature (K), per cell.
    volume_ratio : float
        Current volume / initial mesh volume (the history's ``volume_ratio``).
    probes : dict
        ``{probe: {quantity: value}}`` at ``output.probes``: ``stretch`` (J^(1/3)), ``J``,
        ``T`` / ``mu`` where solved, displacement ``ux``... and ``mises``; the history's
        ``<probe>.<quantity>`` columns are these values.
    """

    t: float
    t_s: float
    step: int
    u: np.ndarray = field(repr=False)
    J: np.ndarray = field(repr=False)
    mu: np.ndarray = field(repr=False)
    T: np.ndarray = field(repr=False)
    volume_ratio: float = 0.0
    probes: dict = field(default_factory=dict)


def _frozen(a, n=None) -> np.ndarray:
    a = np.array(np.broadcast_to(np.asarray(a, float), (n,)) if n is not None else a, dtype=float)
    a.flags.writeable = False
    return a


def _transient_state(tr, s) -> State:
    n = tr.ncells
    u = tr.mech.nodal_displacement(s.u) if tr.has_mech else np.zeros(tr.mesh.p.shape[::-1])
    return State(t=float(s.t), t_s=float(s.t * tr.time_scale_s), step=int(s.step), u=_frozen(u),
                 J=_frozen(s.fields["J"]), mu=_frozen(s.mu, n), T=_frozen(s.T, n),
                 volume_ratio=float(tr.mech.volume_ratio(s.u)) if tr.has_mech else 1.0,
                 probes=tr.probe_values(s))


def _static_state(mech, index, point) -> State:
    n = len(point["fields"]["J"])
    return State(t=0.0, t_s=0.0, step=index, u=_frozen(mech.nodal_displacement(point["u"])),
                 J=_frozen(point["fields"]["J"]), mu=_frozen(point["mu"], n), T=_frozen(point["T"], n),
                 volume_ratio=float(point["row"]["volume_ratio"]), probes=point["probes"])


def simulate(scene, out=None, *, overrides=None, resume: bool = False, overwrite: bool = False):
    """Integrate a scene step by step: a generator of ``(t, state)``.

    A transient scene yields its initial state (t = 0) and then every accepted step
    of the operator-split driver; a static scene (``scene.physics = ["mechanics"]``)
    yields one state per converged load point of ``load.T`` / ``load.mu``.  The loop
    may stop early (``break``).

    Parameters
    ----------
    scene : Scene, str, path-like or dict
        As for :func:`run`.
    out : str or path-like, optional
        Also write the run folder as :func:`run` does (history row, fields frame and
        checkpoint before each state is yielded; summary at the end).  A loop that stops
        early leaves a checkpoint and a summary with status ``"interrupted"``: it can be
        continued with ``resume=True``.  That happens when the generator is closed: at
        once for a ``for`` loop's own generator, else call its ``close()`` (the run folder
        stays locked until then).  Without ``out`` nothing is written.
    overrides : mapping or list of str, optional
        As for :func:`load_scene`.
    resume, overwrite : bool
        As for :func:`run` (with ``out`` only).  A resumed run yields the steps after
        its checkpoint.

    Yields
    ------
    t : float
        ``state.t`` (tbar; 0 for static scenes, whose ``state.T`` holds the load).
    state : State
        A read-only copy; keeping it costs memory, not accuracy.

    Raises
    ------
    InputError
        Bad scene (raised by this call); a folder that cannot be used or a scene that
        cannot be built, e.g. a probe outside the mesh (raised by the first ``next``).
    NumericalFailure
        A step (or a load point) that failed; with ``out``, after the summary saying
        ``"failed"`` is written.

    Examples
    --------
    >>> import splitgel
    >>> for t, s in splitgel.simulate("studies/cube_method2.toml",                 # doctest: +SKIP
    ...                               overrides={"mesh.cells": [2, 2, 2], "mesh.order": 1}):
    ...     print(f"{t:.3g} {s.probes['D']['stretch']:.6f} {s.T.max():.2f}")
    """
    from .run import check_scene_size

    scene = _as_scene(scene, overrides)
    if out is None and (resume or overwrite):
        raise InputError("resume and overwrite apply to a run folder: give out=")
    if resume and overwrite:
        raise InputError("resume and overwrite contradict each other: give one")
    setup = scene.setup
    check_scene_size(setup)
    if setup.static and resume:
        raise InputError("resume applies to transient scenes; a static sweep is rerun from its start")
    if out is None:
        return _static_states(setup) if setup.static else _transient_states(setup)
    return _written_states(scene, setup, Path(out), resume, overwrite)


def _transient_states(setup):
    from .run.transient import TransientRun

    tr = TransientRun(setup)
    for t, s in tr.split.run(tr.initial_state()):
        yield float(t), _transient_state(tr, s)


def _static_states(setup):
    from .run.static import static_points

    for i, point in enumerate(static_points(setup)):
        yield 0.0, _static_state(point["mech"], i, point)


def _written_states(scene, setup, out, resume, overwrite):
    from .run.folder import RunFolder
    from .run.progress import Progress

    # no progress line: the caller's own loop body runs between the steps
    progress = Progress(enabled=False)
    with RunFolder(out, kind="run", resume=resume, overwrite=overwrite):
        if setup.static:
            from .run.static import iter_static

            gen = iter_static(setup, out, progress, reraise=True)
            try:
                for i, point in enumerate(gen):
                    yield 0.0, _static_state(point["mech"], i, point)
            finally:
                gen.close()
        else:
            from .run.transient import iter_transient

            # no SIGINT handler: it would stay installed while the caller's code runs
            gen = iter_transient(setup, out, progress, resume=resume, source=scene.source,
                                 handle_sigint=False, reraise=True)
            try:
                for tr, s in gen:
                    yield float(s.t), _transient_state(tr, s)
            finally:
                gen.close()


# -- validation --------------------------------------------------------------------------

def validate(names=None, out="validation-report", *, quick: bool = False, folder=None) -> list[dict]:
    """Run validation cases and write their report, as ``splitgel validate`` does.

    Parameters
    ----------
    names : list of str, optional
        Cases to run (default: all; ``splitgel validate list`` lists them).
    out : str or path-like
        The report folder: ``README.md`` (a table of the cases), ``index.json`` and one
        sub-folder per case (Markdown, CSV and a plot of error against run time).  An
        earlier report there is replaced; any other non-empty folder is refused.
    quick : bool
        Small versions of each case.
    folder : str or path-like, optional
        Where the case files are (default ``$SPLITGEL_VALIDATION_DIR``, else the cases
        shipped with the package; the current directory is never searched).

    Returns
    -------
    list of dict
        Per case: ``name``, ``passed``, ``summary``, ``rows``, ``wall_time_s``.

    Raises
    ------
    InputError
        An unknown case name, no validation folder, a folder that is not a report.
    """
    from .report import markdown_table, write_report
    from .run.folder import RunFolder
    from .validation import describe, discover

    known = describe(folder)
    names = list(names) if names else sorted(known)
    unknown = [n for n in names if n not in known]
    if unknown:
        raise InputError(f"unknown validation case {unknown[0]!r}; known: {', '.join(sorted(known))}")
    out = Path(out)
    index = []
    # the report folder is validate's own: an earlier report there is replaced, anything else refused
    with RunFolder(out, kind="validate", overwrite=True):
        cases = discover(folder)  # this runs the case files: only once the names are known
        for name in names:
            log.info("validation case %s", name)
            t0 = time.perf_counter()
            report = cases[name].run(out / name, quick=quick)
            entry = write_report(report, out / name)
            entry["wall_time_s"] = round(time.perf_counter() - t0, 2)
            index.append(entry)
            log.info("%s: %s (%.1f s)", name, "PASS" if report.passed else "FAIL", entry["wall_time_s"])
        (out / "index.json").write_text(json.dumps(index, indent=1))
        rows = [{"case": e["name"], "passed": e["passed"], "wall_time_s": e["wall_time_s"],
                 "report": f"{e['name']}/{e['name']}.md"} for e in index]
        (out / "README.md").write_text("# splitgel validation report\n\n" + markdown_table(rows))
    return index
