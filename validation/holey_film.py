"""Fig. 13, the holey film: where does the symmetric state lose stability, and do slits form at 283 K?

Three measurements on the structured meshes of ``studies/holey_film.toml`` (docs/holey_film.md):

* the **drained onset**: the scene's mechanics alone in equilibrium with the bath (mu = 0) along
  ``load.T`` = 299 ... 275 K, no seed, ``stability.monitor``; ``T_c`` is where the lowest
  eigenvalue of the drained tangent crosses zero (``fig13_holey_film.drained_onset``), on the
  coarse (64 hexes) and medium (144) meshes and, without ``--quick``, the fine (400) and shipped
  (576) ones, with run times;
* the **transient at the paper's 283 K** (seeded hole walls, the scene's dashpot
  ``time.viscosity``) to tbar 60, its holes measured at every step
  (``fig13_holey_film.run_film``), on the coarse mesh and, without ``--quick``, the medium and
  shipped ones: the largest aspect ratio, when the top face shows mutually perpendicular slits,
  and the monitor's losses of stability;
* the **transient below the onset** (coarse 275 K, and without ``--quick`` medium 279 K) to tbar
  45: when the monitor first logs a loss of stability and when the slits form.

What passes is the measured statement of docs/holey_film.md: an onset is found on every mesh and
rises with refinement, by less per added cell along the arc each time; at 283 K a mesh whose
onset lies below 283 K forms no slits and loses no stability, and one whose onset lies above it
(the shipped mesh) forms the pattern at the top face after the monitor's first loss; and below
the onset the slits form at both heights, after the monitor's first loss.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

NAME = "holey_film"
DESCRIPTION = ("Fig. 13 holey film: drained onset T_c per mesh (Q2, structured gmsh hexes), the 283 K "
               "transient's hole shapes (no slits on meshes whose onset is below 283 K, the diamond-plate "
               "slits on the shipped one, whose onset lies above) and the slits below the onset")

ROOT = Path(__file__).resolve().parent.parent
PAPER_T = 283.0
#: the transients' end (the scene's)
T_END = 60.0
#: a bath below each mesh's onset (coarse 278.64 K, medium 281.79 K), and the runs' end there: the
#: slits form at tbar 39-40 (docs/holey_film.md, "Through the snap")
BELOW = {"coarse": 275.0, "medium": 279.0}
T_END_BELOW = 45.0


def _study():
    here = str(ROOT / "studies")
    if here not in sys.path:
        sys.path.insert(0, here)
    import fig13_holey_film  # noqa: PLC0415  (the study is the one home of the measurements)

    return fig13_holey_film


def _film(study, mesh, out, *sets):
    """The scene on ``mesh`` with ``sets``, its holes measured (``run_film``), and its stability losses."""
    import splitgel

    scene = splitgel.load_scene(study.SCENE, [f'mesh.file="{study.MESHES[mesh]}"', "output.xdmf=false",
                                              "output.figures=false", *sets])
    res = study.run_film(scene, out)
    res["losses"] = splitgel.Run(out).summary.get("stability", {}).get("losses", [])
    res["first_loss"] = next(((x["from"], x["tbar"]) for x in res["losses"] if x["event"] == "loss"), None)
    res["mesh"] = mesh
    return res


def _when(t):
    return "none" if t is None else f"at tbar {t:.3g}"


def run(out, quick: bool = False):
    from splitgel.report import Report

    study = _study()
    meshes = ["coarse", "medium"] + ([] if quick else ["fine", "shipped"])
    transients = ["coarse"] + ([] if quick else ["medium", "shipped"])
    rows = []
    with tempfile.TemporaryDirectory() as work:
        work = Path(work)
        onsets = [study.drained_onset(m, work / f"onset_{m}") for m in meshes]
        films = [_film(study, m, work / f"film_{m}", f"time.end={T_END}") for m in transients]
        for f in films:
            f["onset"] = next(o["onset"] for o in onsets if o["mesh"] == f["mesh"])
        # below each mesh's onset: the dashpot of the scene (time.viscosity) carries the run through
        # the snap, and the slits must form, after the monitor's loss of stability
        below = []
        for m in ["coarse"] + ([] if quick else ["medium"]):
            res = _film(study, m, work / f"below_{m}", f"bath.T={BELOW[m]}", f"time.end={T_END_BELOW}")
            res["T"] = BELOW[m]
            below.append(res)
    best = onsets[-1]["onset"]
    for o in onsets:
        err = abs(o["onset"] - best) if (o["onset"] is not None and best is not None) else float("nan")
        rows.append({"series": "drained onset T_c", "mesh": o["mesh"], "hexes": o["hexes"], "T_c": o["onset"],
                     "error": err if o is not onsets[-1] else float("nan"), "wall_time_s": o["wall_time_s"]})
    for f in films:
        aspects = [v for k, v in f["final"].items() if k.endswith(".aspect")]
        rows.append({"series": "transient 283 K", "mesh": f["mesh"], "hexes": None, "T_c": f["onset"],
                     "error": float("nan"), "wall_time_s": f["wall_time_s"], "max_aspect": max(aspects),
                     "min_aspect": min(aspects), "t_pattern": f["t_pattern"], "t_pattern_top": f["t_pattern_top"],
                     "first_loss": None if f["first_loss"] is None else f["first_loss"][1],
                     "losses": len(f["losses"]), "t_end": f["t_end"]})
    for f in below:
        aspects = [v for k, v in f["final"].items() if k.endswith(".aspect")]
        rows.append({"series": f"transient {f['T']:g} K (below T_c)", "mesh": f["mesh"], "hexes": None, "T_c": None,
                     "error": float("nan"), "wall_time_s": f["wall_time_s"], "max_aspect": max(aspects),
                     "min_aspect": min(aspects), "t_pattern": f["t_pattern"], "t_pattern_top": f["t_pattern_top"],
                     "first_loss": None if f["first_loss"] is None else f["first_loss"][1], "t_end": f["t_end"]})
    for r in rows:
        for k in ("max_aspect", "min_aspect", "t_pattern", "t_pattern_top", "first_loss", "losses", "t_end"):
            r.setdefault(k, None)
    tc = [o["onset"] for o in onsets]
    found = None not in tc
    # as measured: T_c rises with refinement, by less per added cell along the arc each time
    # (the meshes add 1, 2 and 1 cells: 3.15, 3.69 and 1.01 K, i.e. 3.15, 1.85 and 1.01 per cell)
    rising = found and all(b > a for a, b in zip(tc, tc[1:]))
    cells = [study.ARC_CELLS[o["mesh"]] for o in onsets]
    rates = [(b - a) / (nb - na) for a, b, na, nb in zip(tc, tc[1:], cells, cells[1:])] if found else []
    converging = found and all(b < a for a, b in zip(rates, rates[1:]))
    # at 283 K: no slits where the mesh's onset lies below 283 K; the pattern at the top face,
    # after the monitor's first loss, where it lies above
    stable = [f for f in films if f["onset"] is not None and f["onset"] < PAPER_T]
    unstable = [f for f in films if f["onset"] is not None and f["onset"] >= PAPER_T]
    no_slits = all(f["t_pattern_top"] is None and not f["losses"] and f["status"] == "ok" for f in stable)
    pattern = all(f["status"] == "ok" and f["t_pattern_top"] is not None and f["first_loss"] is not None
                  and f["first_loss"][1] <= f["t_pattern_top"] for f in unstable)
    slits = all(f["status"] == "ok" and f["t_pattern"] is not None and f["first_loss"] is not None
                and f["first_loss"][1] <= f["t_pattern"] for f in below)
    passed = rising and converging and no_slits and pattern and slits and len(stable) + len(unstable) == len(films)
    summary = ("Drained onset of the symmetric state (lowest eigenvalue of the drained tangent crossing zero "
               "on the static path 299 -> 275 K, no seed): " +
               ", ".join(f"{o['mesh']} ({o['hexes']} hexes) T_c = {o['T_c']:.2f} K in {o['wall_time_s']:.0f} s"
                         if o["T_c"] is not None else
                         (f"{o['mesh']}: path ends at {o['T_stop']:.2f} K (Newton) in {o['wall_time_s']:.0f} s"
                          if o["T_stop"] is not None else f"{o['mesh']}: no loss") for o in onsets) + ". " +
               " ".join(f"Transient at {PAPER_T:g} K on the {f['mesh']} mesh (its onset {f['onset']:.2f} K; "
                        f"seeded walls): to tbar {f['t_end']:.3g} in {f['wall_time_s']:.0f} s, largest aspect ratio "
                        f"{max(v for k, v in f['final'].items() if k.endswith('.aspect')):.3f}, "
                        "perpendicular slits at the top face: "
                        f"{_when(f['t_pattern_top'])}, at both heights: {_when(f['t_pattern'])}, "
                        f"stability losses: {len(f['losses'])}"
                        + (f" (the first in tbar {f['first_loss'][0]:.3g}-{f['first_loss'][1]:.3g})."
                           if f["first_loss"] is not None else ".") for f in films) +
               " " +
               " ".join(f"Below T_c, {f['T']:g} K on the {f['mesh']} mesh (time.viscosity carries it through the "
                        f"snap): the monitor's first loss in tbar {f['first_loss'][0]:.3g}-{f['first_loss'][1]:.3g}, "
                        f"perpendicular slits {_when(f['t_pattern'])}, aspect ratios "
                        f"{min(v for k, v in f['final'].items() if k.endswith('.aspect')):.2f}-"
                        f"{max(v for k, v in f['final'].items() if k.endswith('.aspect')):.2f} at tbar "
                        f"{f['t_end']:.3g}, {f['wall_time_s']:.0f} s." if f["first_loss"] is not None else
                        f"Below T_c, {f['T']:g} K on the {f['mesh']} mesh: no loss of stability logged, "
                        f"slits {_when(f['t_pattern'])}." for f in below) +
               " Pass: an onset found on every mesh, rising with refinement and by less per added cell each "
               f"time; at {PAPER_T:g} K no slits and no loss of stability on a mesh whose onset lies below it, and the "
               "pattern at the top face after the monitor's first loss on one whose onset lies above it; and "
               "below the onset the slits form at both heights, after the monitor's first loss of stability.")
    return Report(NAME, rows, summary=summary, passed=passed)
