"""Run the cases of a sweep on Dask distributed and gather ``results.csv``.

Every case is an ordinary run folder under the sweep's ``--out`` (``<out>/cases/<case.name>``),
written by :func:`splitgel.run` in a worker process.  A case is finished when its
``summary.json`` says ``"ok"`` or ``"failed"``: a rerun skips it.  A case whose worker died
(no summary, or ``"interrupted"``) is taken up again by the next worker (the scheduler
reschedules the task of a lost worker): it resumes from its checkpoint if it has one and is
restarted (``overwrite``: the folder is a splitgel run folder) otherwise.  The run folder's
lock is an ``flock``, released by the kernel when its process dies, so a dead worker never
blocks its case.

By default the cases run on a :class:`distributed.LocalCluster` of one single-threaded
worker process per core, with the BLAS and OpenMP thread counts set to 1 in the workers
(two levels of threads on the same cores only fight).  ``scheduler`` names an existing
Dask scheduler instead; its workers must see ``out`` at the same path (a shared file system).
"""

from __future__ import annotations

import csv
import json
import logging
import os
import time
from pathlib import Path

from ..errors import InputError
from .cases import Case, check_unique

log = logging.getLogger(__name__)

#: thread-count variables of the common BLAS / OpenMP builds, set to 1 in the workers
THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS",
               "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS")
#: the fixed columns of results.csv after the overrides
FIXED = ("case", "status", "wall_time_s", "message", "volume_ratio", "volume_ratio_dry", "mass_ratio_dry",
         "J_mean")


def case_status(folder: Path) -> str | None:
    """``"ok"`` or ``"failed"`` for a finished case folder, else None (absent, running, killed, interrupted)."""
    try:
        s = json.loads((folder / "summary.json").read_text())
    except (OSError, ValueError):
        return None
    st = s.get("status") if isinstance(s, dict) else None
    return st if st in ("ok", "failed") else None


def run_case(source: dict, sets: list[str], folder: str) -> dict:
    """Run one case into ``folder`` (in a worker); return its results row (see :func:`results_row`).

    Parameters
    ----------
    source : dict
        ``{"text", "path"}`` of the scene file (the workers need not see the file itself).
    sets : list of str
        Every ``--set`` of this case: the sweep's common ones, then the case's own.
    folder : str
        The case's run folder.
    """
    from ..api import Scene, run
    from ..run.checkpoint import read_manifest
    from ..scene.loader import resolve_text

    folder = Path(folder)
    t0 = time.perf_counter()
    if case_status(folder) is None:
        scene = Scene(resolve_text(source["text"], source["path"], sets),
                      {"text": source["text"], "path": source["path"], "overrides": list(sets)})
        resume = folder.is_dir() and read_manifest(folder / "checkpoint", quiet=True) is not None
        # a folder left by a dead worker without a checkpoint is restarted (it is a run folder)
        overwrite = not resume and folder.is_dir() and any(folder.iterdir())
        try:
            run(scene, folder, resume=resume, overwrite=overwrite, quiet=True)
        except InputError as exc:
            # e.g. a checkpoint damaged by the kill: start the case afresh once
            log.warning("case %s: %s; restarting it", folder.name, exc)
            run(scene, folder, overwrite=True, quiet=True)
    row = results_row(folder)
    if row.get("wall_time_s") is None:
        row["wall_time_s"] = round(time.perf_counter() - t0, 3)
    return row


def results_row(folder: Path) -> dict:
    """``status``, ``wall_time_s``, ``message`` and the final values of a case's summary.json.

    The probe values come as ``<probe>.<quantity>``.
    """
    folder = Path(folder)
    try:
        s = json.loads((folder / "summary.json").read_text())
    except (OSError, ValueError):
        return {"case": folder.name, "status": "missing", "message": "no summary.json"}
    final = s.get("final", {})
    row = {"case": folder.name, "status": s.get("status"), "wall_time_s": s.get("wall_time_s"),
           "message": s.get("message", "")}
    for k in ("volume_ratio", "volume_ratio_dry", "mass_ratio_dry", "J_mean", "tbar", "t_s"):
        if k in final:
            row[k] = final[k]
    for p, q in (s.get("probes") or {}).items():
        for k, v in q.items():
            row[f"{p}.{k}"] = v
    return row


def write_results(path: Path, cases: list[Case], rows: dict) -> None:
    """``results.csv``: one row per case (the overrides under their dotted keys first), atomically."""
    keys = []
    for c in cases:
        keys += [k for k, _ in c.overrides if k not in keys]
    extra = []
    for r in rows.values():
        extra += [k for k in r if k not in FIXED and k not in extra]
    columns = keys + list(FIXED) + extra
    tmp = path.with_suffix(".csv.tmp")
    with tmp.open("w", newline="") as fh:
        w = csv.DictWriter(fh, columns, extrasaction="ignore")
        w.writeheader()
        for c in cases:
            r = rows.get(c.name, {"case": c.name, "status": "pending"})
            w.writerow({**dict(c.values), **{k: ("" if v is None else v) for k, v in r.items()}})
    os.replace(tmp, path)


def _client(scheduler: str | None, workers: int | None):
    """A Dask client: on ``scheduler``, else on a new LocalCluster (closed with the client)."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:  # pragma: no cover - a plain dependency
        raise InputError("splitgel sweep needs dask distributed: pip install 'dask[distributed]'") from None
    # importing distributed configures its loggers at INFO (every worker, nanny and connection):
    # quiet unless the caller asked for debug output
    quiet = logging.getLogger().getEffectiveLevel() > logging.DEBUG
    if quiet:
        logging.getLogger("distributed").setLevel(logging.WARNING)
    if scheduler:
        try:
            return Client(scheduler, timeout="20s"), None
        except (OSError, TimeoutError) as exc:
            raise InputError(f"--scheduler {scheduler}: cannot connect ({exc.__class__.__name__})") from None
    n = workers or os.cpu_count() or 1
    # the workers are new processes that inherit this environment: one thread each for BLAS/OpenMP
    saved = {v: os.environ.get(v) for v in THREAD_VARS}
    os.environ.update({v: "1" for v in THREAD_VARS})
    try:
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0",
                               silence_logs=logging.WARNING if quiet else False)
    finally:
        for v, old in saved.items():
            if old is None:
                os.environ.pop(v, None)
            else:
                os.environ[v] = old
    return Client(cluster), cluster


class _Session:
    """A Dask client for the length of a ``with`` block (a given client is left open)."""

    def __init__(self, client=None, scheduler=None, workers=None):
        self.given, self.scheduler, self.workers = client, scheduler, workers
        self.client = self.cluster = None

    def __enter__(self):
        if self.given is not None:
            self.client = self.given
        else:
            self.client, self.cluster = _client(self.scheduler, self.workers)
        return self.client

    def __exit__(self, *exc):
        if self.given is None:
            self.client.close()
            if self.cluster is not None:
                self.cluster.close()


def run_cases(source: dict, common: list[str], cases: list[Case], folder: Path, *, client=None,
              scheduler: str | None = None, workers: int | None = None, progress=None,
              on_row=None) -> dict:
    """Run ``cases`` into ``folder/<case.name>``; return ``{case.name: results row}``.

    Finished cases are not run again.  ``on_row(name, row)`` is called as each case ends.
    """
    from distributed import as_completed

    folder = Path(folder)
    check_unique(cases)
    rows, todo = {}, []
    for c in cases:
        if case_status(folder / c.name) is not None:
            rows[c.name] = results_row(folder / c.name)
        else:
            todo.append(c)
    done = len(rows)
    if progress is not None:
        progress.update(f"{done}/{len(cases)} cases done", force=True)
    if not todo:
        return rows
    with _Session(client, scheduler, workers) as cl:
        futures = {}
        for c in todo:
            # pure=False: a rerun must run again; the key names the case (shown on the dashboard)
            f = cl.submit(run_case, source, [*common, *c.sets], str(folder / c.name), pure=False,
                          key=f"splitgel-case-{c.name}-{time.monotonic_ns()}")
            futures[f] = c
        for f in as_completed(futures):
            c = futures[f]
            try:
                row = f.result()
            except Exception as exc:  # noqa: BLE001 - a case that could not run is recorded, the sweep goes on
                # a numerical failure is a summary "failed", not an exception: this is a lost case
                # (its worker killed more often than the scheduler allows) or a bug
                row = {**results_row(folder / c.name), "status": "failed",
                       "message": f"{type(exc).__name__}: {exc}".splitlines()[0]}
            rows[c.name] = row
            done += 1
            if on_row is not None:
                on_row(c.name, row)
            log.info("case %s: %s (%d/%d done)", c.name, row.get("status"), done, len(cases))
            if progress is not None:
                progress.update(f"{done}/{len(cases)} cases done ({c.name}: {row.get('status')})", force=True)
    return rows


def sweep(scene_path, cases: list[Case], out, *, common=None, client=None, scheduler=None, workers=None,
          quiet: bool = False) -> Path:
    """Run ``cases`` of the scene file ``scene_path`` into ``out``; write ``out/results.csv``.

    Parameters
    ----------
    scene_path : path
        The scene (TOML).
    cases : list of Case
    out : path
        The sweep folder: ``cases/<case>/`` run folders, ``results.csv``, ``sweep.json``.
    common : list of str, optional
        ``--set`` overrides for every case (a case's own override of the same key wins).
    client : distributed.Client, optional
        Run on this client (left open); else on ``scheduler`` or a new LocalCluster of
        ``workers`` processes (default one per core).
    quiet : bool
        No progress line.

    Returns
    -------
    Path
        ``out/results.csv``.

    Raises
    ------
    InputError
        A case whose scene does not resolve (checked for every case before any runs).
    """
    from ..api import load_scene
    from ..run.folder import ensure_folder
    from ..run.progress import Progress

    common = list(common or [])
    if not cases:
        raise InputError("a sweep needs --grid or --cases")
    check_unique(cases)
    for c in cases:
        # bad input is found here, before a worker starts: one line, exit 2
        load_scene(scene_path, [*common, *c.sets])
    scene = load_scene(scene_path, common)
    source = {"text": scene.source["text"], "path": scene.source["path"]}
    out = ensure_folder(out)
    case_dir = ensure_folder(out / "cases")
    (out / "sweep.json").write_text(json.dumps({"scene": source["path"], "common": common,
                                                "cases": [dict(c.overrides) for c in cases]}, indent=1))
    results = out / "results.csv"
    rows = {}

    def on_row(name, row):
        rows[name] = row
        write_results(results, cases, rows)  # a killed sweep keeps the table of what finished

    progress = Progress(enabled=False if quiet else None)  # shown on a terminal only, as for a run
    try:
        rows.update(run_cases(source, common, cases, case_dir, client=client, scheduler=scheduler,
                              workers=workers, progress=progress, on_row=on_row))
    finally:
        progress.done()
    write_results(results, cases, rows)
    return results
