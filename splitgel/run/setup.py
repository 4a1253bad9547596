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


def memory_limit_bytes(scene: dict) -> int:
    """The memory a run may expect to use: ``solver.memory_limit_gb``, else a machine limit.

    The machine limit is deterministic (not the memory free at the moment): the smaller
    of the total physical memory and the process's address-space limit (RLIMIT_AS).
    """
    import os
    import resource

    gb = scene["solver"]["memory_limit_gb"]
    if gb > 0:
        return int(gb * 1024**3)
    limits = []
    try:
        limits.append(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        pass
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft != resource.RLIM_INFINITY and soft > 0:
        limits.append(int(soft))
    return min(limits) if limits else 1 << 62


#: measured peak memory (issue 16), static 3-D cube, SuperLU, order 1 and 2: about
#: 100 MB + 720 B x dofs^(4/3) (6.6e3 dofs: +105-115 MB; 2.8e4 dofs: +605 MB)
_BASE_BYTES = 150e6
_LU_BYTES_3D = 720.0
#: 2-D fill grows far slower; a generous constant per dof
_BYTES_PER_DOF_2D = 4000.0
#: the transport's FiPy mesh and matrices, per cell
_BYTES_PER_CELL_TRANSPORT = 5000.0


def resource_estimate(scene: dict, ncells: int, npoints_order1: int) -> dict:
    """Displacement dofs and expected peak memory (bytes) of a run on a mesh of this size.

    Parameters
    ----------
    scene : dict
        The resolved scene (dimension, order, physics).
    ncells, npoints_order1 : int
        Cells and vertices of the mesh; order 2 adds about seven nodes per vertex in 3-D
        (three in 2-D).
    """
    dim = 3 if scene["scene"]["kind"] == "3d" else 2
    nodes = float(npoints_order1) * (2 ** dim if scene["mesh"]["order"] == 2 else 1)
    dofs = dim * nodes
    mech = _LU_BYTES_3D * dofs ** (4 / 3) if dim == 3 else _BYTES_PER_DOF_2D * dofs
    transport = _BYTES_PER_CELL_TRANSPORT * ncells if set(scene["scene"]["physics"]) - {"mechanics"} else 0.0
    return {"dofs": dofs, "cells": float(ncells), "bytes": _BASE_BYTES + mech + transport}


def check_size(scene: dict, ncells: float, npoints: float) -> None:
    """Refuse (InputError) a mesh whose expected peak memory is above :func:`memory_limit_bytes`.

    Called before anything of that size is allocated: a box's counts come from
    ``mesh.cells``, a file's from the file.
    """
    est = resource_estimate(scene, ncells, npoints)
    limit = memory_limit_bytes(scene)
    if est["bytes"] > limit:
        src = f"mesh.cells = {scene['mesh']['cells']}" if scene["mesh"]["shape"] != "file" else \
            f"mesh.file ({int(ncells)} cells)"
        how = "solver.memory_limit_gb" if scene["solver"]["memory_limit_gb"] > 0 else \
            "the smaller of total memory and the address-space limit"
        raise InputError(f"{src} at order {scene['mesh']['order']} gives about {est['dofs']:.3g} dofs and an "
                         f"expected peak memory of {est['bytes'] / 1024**3:.3g} GB, above the limit of "
                         f"{limit / 1024**3:.3g} GB ({how}); use fewer mesh.cells or order 1, or raise "
                         "solver.memory_limit_gb if the estimate is too cautious")


def build_mesh(scene: dict):
    """The scene's scikit-fem mesh with named boundaries (the one mesh of the run)."""
    from .. import mesh as meshes

    m, kind = scene["mesh"], scene["scene"]["kind"]
    elem = m["element"]
    if m["shape"] != "file":
        # sized from mesh.cells before anything is allocated
        cells = [float(c) for c in m["cells"]]
        check_size(scene, float(np.prod(cells)), float(np.prod([c + 1 for c in cells])))
    if m["shape"] == "file":
        mesh = meshes.load(m["file"], boundaries=boundary_tests(m["boundaries"]))
        want = {"hex": "MeshHex1", "tet": "MeshTet1", "quad": "MeshQuad1", "tri": "MeshTri1"}[elem]
        if type(mesh).__name__ != want:
            # the scene's checks (transport needs quads/hexes) read mesh.element: it must be the file's
            raise InputError(f"mesh.element = {elem!r} but {m['file']} holds {type(mesh).__name__} cells")
    elif m["shape"] == "box":
        mesh = meshes.box(m["size"], m["cells"], kind=elem, grading=m["grading"])
    elif m["shape"] == "layer":
        width = m["size"][:-1]
        mesh = meshes.layer(width[0] if len(width) == 1 else width, m["size"][-1], m["cells"], kind=elem,
                            grading=m["grading"])
    elif m["shape"] == "disk":
        if kind != "axisymmetric":
            raise InputError('mesh.shape = "disk" is the r-z section of an axisymmetric scene')
        mesh = meshes.axisym_disk(m["size"][0], m["size"][1], m["cells"], kind=elem)
    else:  # pragma: no cover - the loader rejects other shapes
        raise InputError(f"unknown mesh.shape {m['shape']!r}")
    if m["shape"] == "file":
        check_size(scene, mesh.t.shape[1], mesh.p.shape[1])
    if m["distort"] > 0:
        mesh = meshes.distort(mesh, m["distort"], seed=0)
    if scene["imperfection"]["kind"] != "none":
        for name in scene["imperfection"]["faces"]:
            if name not in (mesh.boundaries or {}):
                raise InputError(f"imperfection.faces: boundary {name!r} is not on the mesh (it has: "
                                 f"{', '.join(sorted(mesh.boundaries or {}))})")
        mesh = imperfect(scene, mesh)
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


def symmetry_faces(scene: dict) -> list[str]:
    """Boundaries of the scene whose condition holds the normal displacement (symmetry, roller)."""
    return [name for name, bc in scene["bc"].items() if isinstance(bc, str) and bc in ("symmetry", "roller")]


def imperfect(scene: dict, mesh):
    """``mesh`` with the scene's ``imperfection.*`` applied (see :mod:`splitgel.mesh.imperfection`).

    Nodes on symmetry planes keep their plane.  ``"mode"`` solves the mechanics at the
    first load state (static: ``load.T[0]`` or ``load.mu[0]``; transient: the mesh state
    at the initial fields, an equilibrium by construction) and moves the vertices along the
    lowest eigenmode of its drained tangent.
    """
    from ..mesh import imperfection as imp

    spec = scene["imperfection"]
    keep = imp.plane_mask(mesh, symmetry_faces(scene))
    a = float(spec["amplitude"])
    if spec["kind"] == "random":
        d = imp.random_offsets(mesh, a, spec["seed"], keep)
    elif spec["kind"] == "surface":
        faces = spec["faces"] or scene["bath"]["faces"]
        facets = np.concatenate([np.asarray(mesh.boundaries[f]) for f in faces])
        d = imp.surface_offsets(mesh, facets, a, spec["wavelength"], spec["axis"], spec["depth"], spec["seed"],
                                keep)
    else:
        basis, mode = _critical_mode(scene, mesh)
        d = imp.mode_offsets(mesh, basis, mode, a, keep)
    out = imp.moved(mesh, d)
    imp.check_valid(mesh, out, f"imperfection.kind = {spec['kind']!r}, amplitude = {a:g}")
    _log.info("imperfection %s: largest node offset %.3g (mesh units), smallest cell edge %.3g", spec["kind"],
              float(np.max(np.abs(d))), imp.smallest_edge(mesh))
    return out


def _critical_mode(scene: dict, mesh):
    """The displacement basis and the lowest drained eigenmode at the first load state of ``scene``."""
    from ..mechanics import GelMechanics
    from ..mechanics.stability import lowest_eigenvalues, mass_matrix
    from ..scene import gel_of

    gel = gel_of(scene)
    sv, ini, ld = scene["solver"], scene["initial"], scene["load"]
    mech = GelMechanics(mesh, gel, F0=initial_stretches(scene, gel), kind=scene["scene"]["kind"],
                        order=scene["mesh"]["order"], bcs=mechanics_bcs(scene), T_ref=ini["T"],
                        solver=sv["linear"], rtol=sv["newton_rtol"], maxiter=sv["newton_maxit"])
    mu, T = ini["mu"], ini["T"]
    if ld["T"]:
        T = ld["T"][0]
    elif ld["mu"]:
        mu = ld["mu"][0]
    u = np.zeros(mech.ndofs)
    if (mu, T) != (ini["mu"], ini["T"]):
        res = mech.solve(mu, T, None)
        if not res.converged:
            raise InputError(f'imperfection.kind = "mode": the mechanics did not converge at the first load state '
                             f"(mu = {mu}, T = {T}); use another imperfection kind")
        u = res.u
    _, vec, _ = lowest_eigenvalues(mech.tangent(u, mu, T), mass_matrix(mech), mech.free, modes=1)
    return mech.basis, vec[:, 0]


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


def free_axis(scene: dict) -> int:
    """The mesh axis whose faces are stress-free in the initial state.

    ``"layer"``: the thickness (the last mesh axis: 2 in 3-D, 1 in a 2-D section),
    the lateral stretches being held at ``initial.lam0``.  ``"uniaxial"`` holds the
    thickness and leaves the lateral axis 0 free; ``"free"`` and explicit stretches
    use axis 0 (for explicit stretches axis 0 must be a free direction).
    """
    if scene["initial"]["stretch"] == "layer":
        return 2 if scene["scene"]["kind"] == "3d" else 1
    return 0


def bath_jump_mu(F0: tuple, T1: float, gel: Gel, axis: int = 0) -> float:
    """Chemical potential of the unchanged mesh state at temperature ``T1``.

    The value that keeps the free direction ``axis`` of ``F0`` stress-free at ``T1``:
    ``mu = m1(J0, T1) + Nv (l_axis^2 - 1)/J0``.  For an isotropic ``F0`` this is the
    free-swelling relation (Eq. 54): for the cube 303 K -> 283 K, -0.0160537.  For a
    constrained start the held directions carry the stress, so ``axis`` must be the
    free one (:func:`free_axis`): taking a held stretch would put the gel out of
    equilibrium at t = 0.
    """
    lk = F0[axis]
    J0 = F0[0] * F0[1] * F0[2]
    return float(law.m1(J0, T1, gel) + gel.Nv * (lk**2 - 1.0) / J0)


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
