"""Scene files: TOML read, layered over the defaults, validated strictly.

>>> scene = load_scene("studies/free_swelling.toml", overrides=["material.Nv=0.005"])
>>> scene["material"]["Nv"]
0.005

Every problem is an :class:`~splitgel.errors.InputError` whose message is one
line naming the key (and the closest valid key for a typo).
"""

from __future__ import annotations

import copy
import difflib
import logging
import math
import tomllib
from pathlib import Path

from ..errors import InputError
from ..material.params import CHI_FIT_RANGE, PRESETS, Gel
from .defaults import (
    CONTINUATIONS,
    COUPLINGS,
    DEFAULTS,
    ELEMENTS,
    FREE_TABLES,
    IMPERFECTIONS,
    KINDS,
    ON_LOSS,
    PHYSICS,
    SCHEMES,
    SHAPES,
)

_log = logging.getLogger(__name__)


def defaults() -> dict:
    """The default scene as a nested dict."""
    return {sec: {k: copy.deepcopy(v[0]) for k, v in keys.items()} for sec, keys in DEFAULTS.items()}


def all_keys() -> list[str]:
    return [f"{s}.{k}" for s, keys in DEFAULTS.items() for k in keys] + [s for s in DEFAULTS]


def _suggest(key: str) -> str:
    close = difflib.get_close_matches(key, all_keys(), n=1, cutoff=0.6)
    return f" (did you mean '{close[0]}'?)" if close else ""


def parse_override(text: str) -> tuple[list[str], object]:
    """``"a.b=VALUE"`` -> (["a", "b"], value), VALUE read as a TOML value.

    A bare word that is not valid TOML (``material.gel=B07``) is taken as a string.
    """
    if "=" not in text:
        raise InputError(f"--set expects KEY=VALUE, got {text!r}")
    key, raw = text.split("=", 1)
    key = key.strip()
    if not key:
        raise InputError(f"--set expects KEY=VALUE, got {text!r}")
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        if raw.strip() and all(c.isalnum() or c in "_-." for c in raw.strip()):
            value = raw.strip()
        else:
            raise InputError(f"--set {key}: {raw!r} is not a TOML value") from None
    return key.split("."), value


def _merge(base: dict, layer: dict, prefix: tuple = ()) -> None:
    for key, value in layer.items():
        path = prefix + (key,)
        dotted = ".".join(path)
        if len(path) == 1:
            if key not in DEFAULTS:
                raise InputError(f"unknown section '{key}'{_suggest(key)}")
            if not isinstance(value, dict):
                raise InputError(f"'{key}' must be a table")
            if (key,) in FREE_TABLES:
                base[key] = {**base.get(key, {}), **value}
            else:
                _merge(base[key], value, path)
            continue
        section = DEFAULTS[path[0]]
        if len(path) == 2 and key not in section:
            raise InputError(f"unknown key '{dotted}'{_suggest(dotted)}")
        if path in FREE_TABLES:
            if not isinstance(value, dict):
                raise InputError(f"'{dotted}' must be a table of name = value")
            base[key] = {**base.get(key, {}), **value}
        else:
            base[key] = value


def _set_path(doc: dict, path: list[str], value) -> None:
    if len(path) == 1:
        raise InputError(f"--set {path[0]}: give a full key such as '{path[0]}.name'")
    sec = path[0]
    if sec not in DEFAULTS:
        raise InputError(f"unknown section '{sec}'{_suggest(sec)}")
    if (sec,) in FREE_TABLES or (tuple(path[:2]) in FREE_TABLES and len(path) > 2):
        node = doc[sec]
        for p in path[1:-1]:
            node = node.setdefault(p, {})
        node[path[-1]] = value
        return
    dotted = ".".join(path)
    if len(path) != 2 or path[1] not in DEFAULTS[sec]:
        raise InputError(f"unknown key '{dotted}'{_suggest(dotted)}")
    doc[sec][path[1]] = value


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _check_types(doc: dict) -> None:
    for sec, keys in DEFAULTS.items():
        for key, (default, _) in keys.items():
            v = doc[sec][key]
            where = f"{sec}.{key}"
            if isinstance(default, bool):
                ok = isinstance(v, bool)
                want = "true or false"
            elif isinstance(default, float):
                ok = _is_number(v)
                want = "a finite number"
            elif isinstance(default, int):
                ok = isinstance(v, int) and not isinstance(v, bool)
                want = "an integer"
            elif isinstance(default, list):
                ok = isinstance(v, list)
                want = "a list"
            elif isinstance(default, dict):
                ok = isinstance(v, dict)
                want = "a table"
            elif where == "initial.stretch":
                ok = v in ("free", "uniaxial", "layer") or _is_number(v) or (
                    isinstance(v, list) and len(v) == 3 and all(_is_number(x) for x in v))
                want = '"free", "uniaxial", "layer", a number or [l1, l2, l3]'
            else:
                ok = isinstance(v, str)
                want = "a string"
            if not ok:
                raise InputError(f"{where} must be {want}, got {v!r}")
            if isinstance(default, float):
                doc[sec][key] = float(v)


def _positive(doc, sec, key, strict=True):
    v = doc[sec][key]
    if not (v > 0 if strict else v >= 0):
        raise InputError(f"{sec}.{key} must be {'positive' if strict else 'non-negative'}, got {v!r}")


def _check_values(doc: dict) -> None:
    sc, mat, mesh, time = doc["scene"], doc["material"], doc["mesh"], doc["time"]
    phys = sc["physics"]
    if not phys or any(p not in PHYSICS for p in phys) or len(set(phys)) != len(phys):
        raise InputError(f"scene.physics must be a non-empty list of distinct {PHYSICS}, got {phys!r}")
    if sc["kind"] not in KINDS:
        raise InputError(f"scene.kind must be one of {KINDS}, got {sc['kind']!r}")
    _positive(doc, "scene", "length_m")
    if mat["gel"] and mat["gel"] not in PRESETS:
        raise InputError(f"material.gel must be one of {sorted(PRESETS)} or empty, got {mat['gel']!r}")
    _positive(doc, "material", "Nv")
    _positive(doc, "material", "D")
    lo, hi = CHI_FIT_RANGE
    for where, T in [("initial.T", doc["initial"]["T"]), ("bath.T", doc["bath"]["T"])] + [
            (f"load.T[{i}]", t) for i, t in enumerate(doc["load"]["T"])]:
        if not _is_number(T) or not lo <= T <= hi:
            raise InputError(f"{where} = {T!r} K is outside the range the chi fit is meant for ({lo}-{hi} K)")
    for i, m in enumerate(doc["load"]["mu"]):
        if not _is_number(m):
            raise InputError(f"load.mu[{i}] must be a finite number, got {m!r}")
    if mesh["shape"] not in SHAPES:
        raise InputError(f"mesh.shape must be one of {SHAPES}, got {mesh['shape']!r}")
    if mesh["element"] not in ELEMENTS:
        raise InputError(f"mesh.element must be one of {ELEMENTS}, got {mesh['element']!r}")
    if mesh["order"] not in (1, 2):
        raise InputError(f"mesh.order must be 1 or 2, got {mesh['order']!r}")
    dim = 3 if sc["kind"] == "3d" else 2
    if mesh["shape"] != "file":
        if len(mesh["size"]) != dim or not all(_is_number(x) and x > 0 for x in mesh["size"]):
            raise InputError(f"mesh.size must be {dim} positive numbers for a {sc['kind']} scene, got {mesh['size']!r}")
        if len(mesh["cells"]) != dim or not all(isinstance(n, int) and not isinstance(n, bool) and n >= 1
                                                 for n in mesh["cells"]):
            raise InputError(f"mesh.cells must be {dim} positive integers, got {mesh['cells']!r}")
    elif not mesh["file"]:
        raise InputError('mesh.shape = "file" needs mesh.file')
    for name, spec in mesh["boundaries"].items():
        _check_boundary(name, spec, mesh["shape"])
    want_elem = ("hex", "tet") if dim == 3 else ("quad", "tri")
    if mesh["element"] not in want_elem:
        raise InputError(f"mesh.element = {mesh['element']!r} does not fit a {sc['kind']} scene (use {want_elem})")
    if any(p in phys for p in ("diffusion", "heat")) and mesh["element"] in ("tet", "tri"):
        raise InputError("transport (diffusion, heat) needs a quad or hex mesh: FiPy does not converge on tri/tet")
    if not 0 <= mesh["distort"] < 0.5:
        raise InputError(f"mesh.distort must be in [0, 0.5), got {mesh['distort']!r}")
    st = doc["initial"]["stretch"]
    _positive(doc, "initial", "lam0")
    if not isinstance(st, str):
        ls = [st] * 3 if _is_number(st) else st
        if min(ls) <= 0 or ls[0] * ls[1] * ls[2] <= 1.0:
            raise InputError(f"initial.stretch = {st!r} gives J = l1 l2 l3 <= 1: the dry network is J = 1")
    for key in ("end", "dt0", "dt_min", "dt_max", "tol", "max_change"):
        _positive(doc, "time", key)
    _positive(doc, "time", "stop_tol", strict=False)
    _positive(doc, "time", "rtol", strict=False)
    _positive(doc, "time", "atol", strict=False)
    _positive(doc, "time", "atol_T", strict=False)
    g = doc["mesh"]["grading"]
    ndim = 3 if sc["kind"] == "3d" else 2
    if len(g) not in (1, ndim) or not all(_is_number(x) and x > 0 for x in g):
        raise InputError(f"mesh.grading must be 1 or {ndim} positive numbers, got {g!r}")
    if doc["mesh"]["shape"] in ("file", "annulus") and any(x != 1 for x in g):
        raise InputError(f"mesh.grading = {g!r}: only the box, layer and disk builders grade their cells "
                         f"(mesh.shape = {doc['mesh']['shape']!r}); set mesh.grading = [1.0]")
    if doc["solver"]["field_transfer"] not in ("linear", "quadratic", "constant"):
        raise InputError(f"solver.field_transfer must be \"linear\", \"quadratic\" or \"constant\", got "
                         f"{doc['solver']['field_transfer']!r}")
    if time["scheme"] not in SCHEMES:
        raise InputError(f"time.scheme must be one of {', '.join(SCHEMES)}, got {time['scheme']!r}")
    if time["coupling"] not in COUPLINGS:
        raise InputError(f"time.coupling must be one of {', '.join(COUPLINGS)}, got {time['coupling']!r}")
    if time["coupling"] == "monolithic" and doc["solver"]["transport_engine"] == "fipy":
        raise InputError('time.coupling = "monolithic" solves the solvent balance inside the coupled Newton, so '
                         'FiPy would not run: use time.coupling = "auto" or "fixed-stress" with '
                         'solver.transport_engine = "fipy"')
    if time["growth"] < 1.0:
        raise InputError(f"time.growth must be >= 1, got {time['growth']}")
    _positive(doc, "time", "fs_beta")
    if time["max_steps"] < 0:
        raise InputError(f"time.max_steps must be >= 0, got {time['max_steps']}")
    if time["fs_anderson"] < 0:
        raise InputError(f"time.fs_anderson must be >= 0, got {time['fs_anderson']}")
    if time["iterations"] < 1:
        raise InputError(f"time.iterations must be >= 1, got {time['iterations']}")
    if not time["dt_min"] <= time["dt0"] <= time["dt_max"]:
        raise InputError("time steps must satisfy dt_min <= dt0 <= dt_max")
    if doc["solver"]["newton_maxit"] < 1:
        raise InputError(f"solver.newton_maxit must be >= 1, got {doc['solver']['newton_maxit']}")
    _positive(doc, "solver", "newton_rtol")
    _positive(doc, "solver", "transport_tol")
    _positive(doc, "solver", "memory_limit_gb", strict=False)
    _check_time_scale(doc)
    _check_transport_solver(doc["solver"])
    if doc["output"]["every"] < 1 or doc["output"]["checkpoint_every"] < 0:
        raise InputError("output.every must be >= 1 and output.checkpoint_every >= 0")
    for name, bc in doc["bc"].items():
        _check_bc(name, bc)
    for name, pt in doc["output"]["probes"].items():
        if not (isinstance(pt, list) and len(pt) == dim and all(_is_number(x) for x in pt)):
            raise InputError(f"output.probes.{name} must be {dim} numbers (mesh coordinates), got {pt!r}")
    if not all(isinstance(f, str) for f in doc["bath"]["faces"]):
        raise InputError("bath.faces must be a list of boundary names")
    if "diffusion" in phys and "mechanics" not in phys:
        raise InputError('scene.physics: "diffusion" needs "mechanics" (the solvent content is carried by J)')
    transient = "diffusion" in phys or "heat" in phys
    if transient and not doc["bath"]["faces"]:
        raise InputError("a transient scene needs bath.faces: with no face in contact with the bath nothing happens")
    if phys == ["mechanics"] and not (doc["load"]["T"] or doc["load"]["mu"]):
        raise InputError("a static scene needs load.T (or load.mu): the path to follow")
    if doc["load"]["T"] and doc["load"]["mu"]:
        raise InputError("give load.T or load.mu, not both")
    _check_continuation(doc["load"])
    _check_stability(doc["stability"], "mechanics" in phys)
    _check_imperfection(doc["imperfection"], dim, phys == ["mechanics"] and not doc["bath"]["faces"])
    # whether the bath has an equilibrium is physics, not a value's range: the run's setup
    # (splitgel.run.setup.build_setup) solves for it


def _check_transport_solver(sv):
    """``solver.transport`` (an old name is logged and replaced by its honest one) and the engine."""
    from ..transport._fipy import DEPRECATED, SOLVERS
    from ..transport.operator import ENGINES

    name = sv["transport"]
    if name in DEPRECATED:
        new = DEPRECATED[name]
        _log.warning('solver.transport = "%s" is deprecated: it runs %s; write "%s"', name, SOLVERS[new], new)
        sv["transport"] = new
    elif name not in SOLVERS:
        raise InputError(f"solver.transport must be one of {', '.join(SOLVERS)}, got {name!r}")
    if sv["transport_engine"] not in ENGINES:
        raise InputError(f"solver.transport_engine must be one of {', '.join(ENGINES)}, "
                         f"got {sv['transport_engine']!r}")


def _check_continuation(load):
    """``load.continuation`` and, for arc length, a [start, end] range and consistent steps."""
    how = load["continuation"]
    if how not in CONTINUATIONS:
        raise InputError(f"load.continuation must be one of {CONTINUATIONS}, got {how!r}")
    for key in ("ds0", "ds_min", "ds_max"):
        if not load[key] > 0:
            raise InputError(f"load.{key} must be positive, got {load[key]!r}")
    if not load["ds_min"] <= load["ds0"] <= load["ds_max"]:
        raise InputError("load steps must satisfy ds_min <= ds0 <= ds_max")
    if load["max_steps"] < 1:
        raise InputError(f"load.max_steps must be >= 1, got {load['max_steps']}")
    if how == "arclength":
        param = "T" if load["T"] else "mu"
        rng = load[param]
        if rng and (len(rng) != 2 or rng[0] == rng[1]):
            raise InputError(f'load.continuation = "arclength": load.{param} must be [start, end] with '
                             f"start != end, got {rng!r}")


def _check_stability(st, has_mechanics):
    """``stability.*``: ``on_loss`` one of :data:`ON_LOSS`; counts and amplitudes in range."""
    if st["monitor"] and not has_mechanics:
        raise InputError('stability.monitor needs "mechanics" in scene.physics (it checks the mechanics\' tangent)')
    if st["on_loss"] not in ON_LOSS:
        raise InputError(f'stability.on_loss must be "report" (log the loss and list it in summary.json), '
                         f'"stop" (end the run or path at the first loss) or "perturb" (add '
                         f'stability.perturb_amplitude x the critical mode and go on), got {st["on_loss"]!r}')
    if st["every"] < 1 or st["modes"] < 1:
        raise InputError("stability.every and stability.modes must be >= 1")
    if not _is_number(st["perturb_amplitude"]) or st["perturb_amplitude"] < 0:
        raise InputError(f"stability.perturb_amplitude must be >= 0 (mesh length units; 0: 1e-3 x the smallest "
                         f"cell), got {st['perturb_amplitude']!r}")


def _check_imperfection(imp, dim, no_bath):
    """``imperfection.*``: a known kind with a positive amplitude; the surface's faces and axis."""
    kind = imp["kind"]
    if kind not in IMPERFECTIONS:
        raise InputError(f"imperfection.kind must be one of {', '.join(IMPERFECTIONS)}, got {kind!r}")
    for key in ("amplitude", "wavelength", "depth", "shortest"):
        if not _is_number(imp[key]) or imp[key] < 0:
            raise InputError(f"imperfection.{key} must be a number >= 0 (mesh length units), got {imp[key]!r}")
    if kind != "none" and imp["amplitude"] <= 0:
        raise InputError(f'imperfection.kind = "{kind}" needs imperfection.amplitude > 0 (the largest node offset)')
    if not isinstance(imp["seed"], int) or isinstance(imp["seed"], bool):
        raise InputError(f"imperfection.seed must be an integer, got {imp['seed']!r}")
    if not isinstance(imp["axis"], int) or isinstance(imp["axis"], bool) or not 0 <= imp["axis"] < dim:
        raise InputError(f"imperfection.axis must be a mesh axis 0..{dim - 1}, got {imp['axis']!r}")
    if not all(isinstance(f, str) for f in imp["faces"]):
        raise InputError("imperfection.faces must be a list of boundary names")
    if kind == "surface" and not imp["faces"] and no_bath:
        raise InputError('imperfection.kind = "surface" needs imperfection.faces (this scene has no bath.faces '
                         "to default to)")


def _check_time_scale(doc):
    """Quantities derived from the keys must be finite too: tbar's clock L^2 / D and time.end in seconds.

    A subnormal D or an extreme length passes every per-key check yet would write inf
    and nan into the history's ``t_s``.
    """
    import sys

    L, D = doc["scene"]["length_m"], doc["material"]["D"]
    if D < sys.float_info.min:
        raise InputError(f"material.D = {D!r} m^2/s is below the smallest normal number: not a diffusivity")
    scale = L * L / D
    if not (math.isfinite(scale) and scale > 0):
        raise InputError(f"scene.length_m = {L!r} m and material.D = {D!r} m^2/s give tbar's time scale "
                         f"L^2/D = {scale!r} s: not a finite positive number")
    if not math.isfinite(doc["time"]["end"] * scale):
        raise InputError(f"time.end = {doc['time']['end']!r} is {doc['time']['end'] * scale!r} s "
                         f"(L^2/D = {scale:.3g} s): not finite")


BC_WORDS = ("fixed", "symmetry", "roller", "free")


def _check_boundary(name, spec, shape):
    where = f"mesh.boundaries.{name}"
    if shape != "file":
        raise InputError(f'{where}: extra boundaries are for mesh.shape = "file" (built shapes name their own)')
    if isinstance(spec, dict) and set(spec) == {"axis", "at"} and spec["axis"] in (0, 1, 2) \
            and _is_number(spec["at"]):
        return
    if isinstance(spec, dict) and set(spec) == {"center", "radius"} and isinstance(spec["center"], list) \
            and len(spec["center"]) in (2, 3) and all(_is_number(x) for x in spec["center"]) \
            and _is_number(spec["radius"]) and spec["radius"] > 0:
        return
    raise InputError(f"{where} must be {{axis = 0|1|2, at = x}} or {{center = [x, y(, z)], radius = r > 0}}, "
                     f"got {spec!r}")


def _check_bc(name, bc):
    if isinstance(bc, str):
        if bc not in BC_WORDS:
            raise InputError(f"bc.{name} must be one of {BC_WORDS} or {{stretch = lam, axis = k}}, got {bc!r}")
        return
    if isinstance(bc, dict) and set(bc) == {"stretch", "axis"} and _is_number(bc["stretch"]) \
            and bc["stretch"] > 0 and bc["axis"] in (0, 1, 2):
        return
    raise InputError(f"bc.{name} must be one of {BC_WORDS} or {{stretch = lam > 0, axis = 0|1|2}}, got {bc!r}")


def resolve(doc: dict | None = None, overrides: list[str] | tuple = ()) -> dict:
    """Layer ``doc`` and ``overrides`` over the defaults; validate; return the resolved scene."""
    resolved = defaults()
    doc = doc or {}
    _merge(resolved, doc)
    user_material = set(doc.get("material", {}))
    for text in overrides:
        path, value = parse_override(text)
        _set_path(resolved, path, value)
        if path[0] == "material" and len(path) == 2:
            user_material.add(path[1])
    gel = resolved["material"]["gel"]
    if gel:
        if not isinstance(gel, str) or gel not in PRESETS:
            raise InputError(f"material.gel must be one of {sorted(PRESETS)} or empty, got {gel!r}")
        for k, v in PRESETS[gel].items():
            if k not in user_material:
                resolved["material"][k] = v
    _check_types(resolved)
    _check_values(resolved)
    return resolved


def read_scene_text(path) -> str:
    """The text of the scene file at ``path`` (InputError of one line if it cannot be read)."""
    try:
        return Path(path).read_text()
    except FileNotFoundError:
        raise InputError(f"scene file not found: {path}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read scene file {path}: {exc.__class__.__name__}") from None


def load_scene(path, overrides: list[str] | tuple = ()) -> dict:
    """Read, layer and validate the scene file at ``path``."""
    return resolve_text(read_scene_text(path), Path(path), overrides)


def resolve_text(text: str, path, overrides: list[str] | tuple = ()) -> dict:
    """Resolve the scene whose TOML ``text`` was read from ``path`` (relative mesh files are from there)."""
    path = Path(path)
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML: {exc}") from None
    resolved = resolve(doc, overrides)
    if resolved["mesh"]["file"] and not Path(resolved["mesh"]["file"]).is_absolute():
        resolved["mesh"]["file"] = str((path.parent / resolved["mesh"]["file"]).resolve())
    return resolved


def gel_of(scene: dict) -> Gel:
    """The :class:`Gel` of a resolved scene."""
    m = scene["material"]
    return Gel(Nv=m["Nv"], D=m["D"], A0=m["A0"], B0=m["B0"], A1=m["A1"], B1=m["B1"])
