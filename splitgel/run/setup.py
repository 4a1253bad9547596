"""From a resolved scene to the objects a run needs: mesh, initial state, probes.

Shared by every runner so that a scene means the same thing whatever its physics.
"""

from __future__ import annotations

import logging

import numpy as np

from ..errors import InputError
from ..material import law
from ..material.params import Gel

_log = logging.getLogger(__name__)

#: non-orthogonality (deg) above which a transport scene without the correction is warned about
SKEW_WARN_DEG = 10.0


def build_mesh(scene: dict):
    """The scene's scikit-fem mesh with named boundaries (the one mesh of the run)."""
    from .. import mesh as meshes

    m, kind = scene["mesh"], scene["scene"]["kind"]
    elem = m["element"]
    if m["shape"] == "file":
        mesh = meshes.load(m["file"], boundaries=boundary_tests(m["boundaries"]))
        want = {"hex": "MeshHex1", "tet": "MeshTet1", "quad": "MeshQuad1", "tri": "MeshTri1"}[elem]
        if type(mesh).__name__ != want:
            # the scene's checks (transport needs quads/hexes) read mesh.element: it must be the file's
            raise InputError(f"mesh.element = {elem!r} but {m['file']} holds {type(mesh).__name__} cells")
    elif m["shape"] == "box":
        mesh = meshes.box(m["size"], m["cells"], kind=elem)
    elif m["shape"] == "layer":
        width = m["size"][:-1]
        mesh = meshes.layer(width[0] if len(width) == 1 else width, m["size"][-1], m["cells"], kind=elem)
    elif m["shape"] == "disk":
        if kind != "axisymmetric":
            raise InputError('mesh.shape = "disk" is the r-z section of an axisymmetric scene')
        mesh = meshes.axisym_disk(m["size"][0], m["size"][1], m["cells"], kind=elem)
    else:  # pragma: no cover - the loader rejects other shapes
        raise InputError(f"unknown mesh.shape {m['shape']!r}")
    if m["distort"] > 0:
        mesh = meshes.distort(mesh, m["distort"], seed=0)
    dim = mesh.p.shape[0]
    if dim != (3 if kind == "3d" else 2):
        raise InputError(f"the mesh is {dim}-D but scene.kind = {kind!r}")
    transport = any(p in scene["scene"]["physics"] for p in ("diffusion", "heat"))
    if transport and not scene["solver"]["nonorthogonal"]:
        from ..mesh.quality import nonorthogonality

        angle = float(nonorthogonality(mesh).max())
        if angle > SKEW_WARN_DEG:
            _log.warning("mesh faces up to %.1f deg non-orthogonal: the two-point transport flux is not consistent "
                         "there (docs/gmsh.md); solver.nonorthogonal = true corrects it but is not monotone", angle)
    for name in list(scene["bc"]) + list(scene["bath"]["faces"]):
        if name not in (mesh.boundaries or {}):
            known = ", ".join(sorted(mesh.boundaries or {}))
            raise InputError(f"boundary {name!r} is not on the mesh (it has: {known})")
    return mesh


def boundary_tests(specs: dict) -> dict:
    """``mesh.boundaries`` specs -> name: callable(x) -> bool on facet midpoints.

    A plane ``{axis, at}`` takes facets within ``1e-9`` (times the size of the numbers)
    of it; a ``{center, radius}`` takes facets whose midpoints are within the radius,
    so the chords of a curved hole, which lie inside its circle, all count.
    """
    out = {}
    for name, spec in (specs or {}).items():
        if "axis" in spec:
            out[name] = _on_plane(int(spec["axis"]), float(spec["at"]))
        else:
            out[name] = _within(np.asarray(spec["center"], float), float(spec["radius"]))
    return out


def _on_plane(k, at):
    tol = 1e-9 * max(1.0, abs(at))
    return lambda x: np.abs(x[k] - at) <= tol


def _within(c, r):
    return lambda x: np.linalg.norm(x[:len(c)] - c.reshape(-1, *([1] * (x.ndim - 1))), axis=0) <= r * (1 + 1e-9)


def initial_stretches(scene: dict, gel: Gel) -> tuple[float, float, float]:
    """``(l1, l2, l3)`` of the mesh state ``F0 = diag(l1, l2, l3)`` (from the dry network)."""
    from ..equilibrium import free_swelling, layer, uniaxial

    ini = scene["initial"]
    st, T, mu = ini["stretch"], ini["T"], ini["mu"]
    if isinstance(st, list):
        return tuple(float(x) for x in st)
    if not isinstance(st, str):
        return (float(st),) * 3
    thick = 2 if scene["scene"]["kind"] == "3d" else 1
    eq = {"free": lambda: free_swelling(gel, mu), "uniaxial": lambda: uniaxial(gel, ini["lam0"], mu),
          "layer": lambda: layer(gel, ini["lam0"], mu)}[st]()
    states = [s for s in eq.states_at(T) if s.stable]
    if not states:
        raise InputError(f"initial.stretch = {st!r}: no equilibrium state at initial.T = {T} K, initial.mu = {mu} "
                         "kT; give the stretches explicitly")
    if len(states) > 1:
        raise InputError(f"initial.stretch = {st!r}: {len(states)} stable states at initial.T = {T} K "
                         "(inside the transition window); give the stretches explicitly")
    s = states[0]
    if st == "free":
        return (s.stretch,) * 3
    ls = [0.0, 0.0, 0.0]
    for k in range(3):
        if st == "uniaxial":
            ls[k] = ini["lam0"] if k == thick else s.extra["lateral_stretch"]
        else:
            ls[k] = s.extra["thickness_stretch"] if k == thick else ini["lam0"]
    if scene["scene"]["kind"] != "3d":
        # out-of-plane (axis 2) of a 2-D scene: the in-plane lateral value
        ls[2] = ls[0]
    return tuple(ls)


def bath_jump_mu(F0: tuple, T1: float, gel: Gel) -> float:
    """Chemical potential of the unchanged mesh state at temperature ``T1``.

    The value that keeps the x direction of ``F0`` stress-free at ``T1``:
    ``mu = m1(J0, T1) + Nv (l1^2 - 1)/J0``.  For an isotropic ``F0`` this is the
    free-swelling relation (Eq. 54): for the cube 303 K -> 283 K, -0.0160537.
    """
    l1 = F0[0]
    J0 = F0[0] * F0[1] * F0[2]
    return float(law.m1(J0, T1, gel) + gel.Nv * (l1**2 - 1.0) / J0)


def mechanics_bcs(scene: dict) -> dict:
    """Scene ``bc`` table -> the mechanics' boundary-condition spec."""
    out = {}
    for name, bc in scene["bc"].items():
        if isinstance(bc, str):
            out[name] = "symmetry" if bc == "roller" else bc
        else:
            out[name] = ("stretch", int(bc["axis"]), float(bc["stretch"]))
    return out


def probe_points(scene: dict, mesh) -> dict:
    """Named probe points (mesh coordinates), checked to lie in the body."""
    pts = {}
    lo, hi = mesh.p.min(axis=1), mesh.p.max(axis=1)
    tol = 1e-9 * max(1.0, float(np.max(hi - lo)))
    for name, x in scene["output"]["probes"].items():
        x = np.asarray(x, dtype=float)
        if np.any(x < lo - tol) or np.any(x > hi + tol):
            raise InputError(f"probe {name} at {x.tolist()} is outside the body (bounding box {lo.tolist()} "
                             f"to {hi.tolist()})")
        pts[name] = x
    return pts


def containing_elements(mesh, points: dict) -> dict:
    """Element index holding each probe point (nearest centroid where the finder misses)."""
    finder = mesh.element_finder()
    cent = mesh.p[:, mesh.t].mean(axis=1)
    out = {}
    for name, x in points.items():
        try:
            out[name] = int(finder(*x[:, None])[0])
        except ValueError:
            out[name] = int(np.argmin(np.sum((cent - x[:, None]) ** 2, axis=0)))
    return out
