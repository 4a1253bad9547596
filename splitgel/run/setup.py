"""From a resolved scene to the objects a run needs, built once: the typed setup, mesh, mechanics, probes.

:func:`build_setup` turns a resolved scene (the nested dict of :mod:`splitgel.scene`)
into a :class:`~splitgel.run.model.RunSetup`: its tables typed, and what follows from
them computed once (the gel, the initial stretches, the bath's initial jump, the
mechanics' boundary conditions, the probe points, the time stepping, and the check that
the bath has an equilibrium).  The runners read nothing else of the scene.  Shared by
every runner so that a scene means the same thing whatever its physics.
"""

from __future__ import annotations

import copyreg
import dataclasses
import logging
from collections.abc import Mapping
from types import MappingProxyType

import numpy as np

from ..coupling.driver import StepControl
from ..errors import InputError
from ..material import law
from ..material.params import Gel
from .model import TABLES, RunSetup, frozen

_log = logging.getLogger(__name__)


def build_setup(scene: Mapping) -> RunSetup:
    """The :class:`RunSetup` of a resolved scene (the one place a scene's dict is read).

    Parameters
    ----------
    scene : dict
        A resolved scene (:func:`splitgel.scene.resolve`); a key it lacks (a scene
        checkpointed before that key existed) takes its default.

    Raises
    ------
    InputError
        A bath with no equilibrium (diffusion scenes), or an ``initial.stretch`` with no
        single stable state to start from.
    """
    t = {sec: cls.from_table(scene.get(sec)) for sec, cls in TABLES.items()}
    sc, ini, bath = t["scene"], t["initial"], t["bath"]
    m = t["material"]
    gel = Gel(Nv=m.Nv, D=m.D, A0=m.A0, B0=m.B0, A1=m.A1, B1=m.B1)
    if "diffusion" in sc.physics:
        check_bath_has_equilibrium(gel, bath.T, bath.mu)
    F0 = _initial_stretches(ini, sc.kind, gel)
    axis = _free_axis(ini.stretch, sc.kind)
    bc = frozen(scene.get("bc", {}))
    derived = {}
    if any(p in sc.physics for p in ("diffusion", "heat")):
        T0, T1 = ini.T, bath.T
        # the gel's own temperature right after t = 0: the bath's if heat is instantaneous
        T_gel = T0 if "heat" in sc.physics else T1
        # method 2 (diffusion instantaneous): mu = bath everywhere
        mu_gel = bath_jump_mu(F0, T_gel, gel, axis) if "diffusion" in sc.physics else bath.mu
        derived = {"T_init": T_gel, "mu_init": mu_gel,
                   "mu_scale": max(abs(bath.mu - mu_gel), abs(bath.mu - bath_jump_mu(F0, T1, gel, axis))),
                   "T_scale": abs(T1 - T0)}
    return RunSetup(resolved=scene, bc=bc, gel=gel, F0=F0, J0=float(np.prod(F0)), free_axis=axis,
                    mechanics_bcs=MappingProxyType(_mechanics_bcs(bc)), symmetry_faces=_symmetry_faces(bc),
                    probes=MappingProxyType({k: np.asarray(x, dtype=float) for k, x in t["output"].probes.items()}),
                    step_control=step_control(t["time"], t["output"].checkpoint_every),
                    time_scale_s=sc.length_m ** 2 / gel.D, **t, **derived)



def _reduce_setup(setup: RunSetup):
    # a setup pickles and deep-copies as its record, rebuilt (read-only mappings do not pickle;
    # the build takes a few milliseconds); registered here so that model.py needs no setup import
    return build_setup, (setup.resolved,)


copyreg.pickle(RunSetup, _reduce_setup)

def as_setup(scene) -> RunSetup:
    """``scene`` as a :class:`RunSetup`: itself, a :class:`splitgel.Scene`'s setup, or a resolved dict built."""
    if isinstance(scene, RunSetup):
        return scene
    return build_setup(scene)


def step_control(time, checkpoint_every: int) -> StepControl:
    """The driver's :class:`StepControl` of the typed ``[time]`` table: every key (``end`` as ``t_end``).

    ``output.checkpoint_every`` is its ``refresh_every``: the kept factorisations are
    dropped where a checkpoint is written, so that a resumed run repeats the original.
    """
    names = {f.name for f in dataclasses.fields(StepControl)} - {"t_end", "refresh_every"}
    return StepControl(t_end=time.end, refresh_every=checkpoint_every,
                       **{k: v for k, v in time.items() if k in names})


def check_bath_has_equilibrium(gel: Gel, T: float, mu: float) -> None:
    """A bath mu above what any swollen state can hold has no equilibrium: the gel swells forever."""
    from ..equilibrium import free_swelling

    if not free_swelling(gel, mu).states_at(T):
        raise InputError(f"bath.mu = {mu:g} kT at bath.T = {T:g} K: no swollen state is in equilibrium with it "
                         "(the gel would take up solvent without bound); pure water is mu = 0")


#: non-orthogonality (deg) above which a transport scene without the correction is warned about
SKEW_WARN_DEG = 10.0


def memory_limit_bytes(limit_gb: float) -> int:
    """The memory a run may expect to use: ``solver.memory_limit_gb`` (``limit_gb``), else a machine limit.

    The machine limit is deterministic (not the memory free at the moment): the smaller
    of the total physical memory and the process's address-space limit (RLIMIT_AS).
    """
    import os
    import resource

    if limit_gb > 0:
        return int(limit_gb * 1024**3)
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


def resource_estimate(setup, ncells: int, npoints_order1: int) -> dict:
    """Displacement dofs and expected peak memory (bytes) of a run on a mesh of this size.

    Parameters
    ----------
    setup : RunSetup or dict
        The run's setup (dimension, order, physics), or a resolved scene.
    ncells, npoints_order1 : int
        Cells and vertices of the mesh; order 2 adds about seven nodes per vertex in 3-D
        (three in 2-D).
    """
    s = as_setup(setup)
    dim = s.dim
    nodes = float(npoints_order1) * (2 ** dim if s.mesh.order == 2 else 1)
    dofs = dim * nodes
    mech = _LU_BYTES_3D * dofs ** (4 / 3) if dim == 3 else _BYTES_PER_DOF_2D * dofs
    transport = _BYTES_PER_CELL_TRANSPORT * ncells if set(s.physics) - {"mechanics"} else 0.0
    return {"dofs": dofs, "cells": float(ncells), "bytes": _BASE_BYTES + mech + transport}


def check_size(setup, ncells: float, npoints: float) -> None:
    """Refuse (InputError) a mesh whose expected peak memory is above :func:`memory_limit_bytes`.

    Called before anything of that size is allocated: a box's counts come from
    ``mesh.cells``, a file's from the file.
    """
    s = as_setup(setup)
    est = resource_estimate(s, ncells, npoints)
    limit = memory_limit_bytes(s.solver.memory_limit_gb)
    if est["bytes"] > limit:
        src = f"mesh.cells = {list(s.mesh.cells)}" if s.mesh.shape != "file" else f"mesh.file ({int(ncells)} cells)"
        how = "solver.memory_limit_gb" if s.solver.memory_limit_gb > 0 else \
            "the smaller of total memory and the address-space limit"
        raise InputError(f"{src} at order {s.mesh.order} gives about {est['dofs']:.3g} dofs and an "
                         f"expected peak memory of {est['bytes'] / 1024**3:.3g} GB, above the limit of "
                         f"{limit / 1024**3:.3g} GB ({how}); use fewer mesh.cells or order 1, or raise "
                         "solver.memory_limit_gb if the estimate is too cautious")


def check_built_size(setup) -> None:
    """:func:`check_size` of a built mesh's ``mesh.cells`` (a mesh file is checked once it is read)."""
    s = as_setup(setup)
    if s.mesh.shape != "file":
        cells = [float(c) for c in s.mesh.cells]
        check_size(s, float(np.prod(cells)), float(np.prod([c + 1 for c in cells])))


def build_mesh(setup):
    """The scene's scikit-fem mesh with named boundaries (the one mesh of the run)."""
    from .. import mesh as meshes

    s = as_setup(setup)
    m, kind = s.mesh, s.scene.kind
    elem = m.element
    size, cells = list(m.size), list(m.cells)
    # sized from mesh.cells before anything is allocated
    check_built_size(s)
    if m.shape == "file":
        mesh = meshes.load(m.file, boundaries=boundary_tests(m.boundaries))
        want = {"hex": "MeshHex1", "tet": "MeshTet1", "quad": "MeshQuad1", "tri": "MeshTri1"}[elem]
        if type(mesh).__name__ != want:
            # the scene's checks (transport needs quads/hexes) read mesh.element: it must be the file's
            raise InputError(f"mesh.element = {elem!r} but {m.file} holds {type(mesh).__name__} cells")
    elif m.shape == "box":
        mesh = meshes.box(size, cells, kind=elem, grading=list(m.grading))
    elif m.shape == "layer":
        width = size[:-1]
        mesh = meshes.layer(width[0] if len(width) == 1 else width, size[-1], cells, kind=elem,
                            grading=list(m.grading))
    elif m.shape == "disk":
        if kind != "axisymmetric":
            raise InputError('mesh.shape = "disk" is the r-z section of an axisymmetric scene')
        mesh = meshes.axisym_disk(size[0], size[1], cells, kind=elem, grading=list(m.grading))
    elif m.shape == "annulus":
        if kind != "3d" or elem != "hex":
            raise InputError('mesh.shape = "annulus" is a 3-D hex mesh (scene.kind = "3d", mesh.element = "hex")')
        mesh = meshes.annulus(*size, cells)
    else:  # pragma: no cover - the loader rejects other shapes
        raise InputError(f"unknown mesh.shape {m.shape!r}")
    if m.shape == "file":
        check_size(s, mesh.t.shape[1], mesh.p.shape[1])
    if m.distort > 0:
        mesh = meshes.distort(mesh, m.distort, seed=0)
    if s.imperfection.kind != "none":
        for name in s.imperfection.faces:
            if name not in (mesh.boundaries or {}):
                raise InputError(f"imperfection.faces: boundary {name!r} is not on the mesh (it has: "
                                 f"{', '.join(sorted(mesh.boundaries or {}))})")
        mesh = imperfect(s, mesh)
    dim = mesh.p.shape[0]
    if dim != s.dim:
        raise InputError(f"the mesh is {dim}-D but scene.kind = {kind!r}")
    if (s.has_diffusion or s.has_heat) and not s.solver.nonorthogonal:
        from ..mesh.quality import nonorthogonality

        angle = float(nonorthogonality(mesh).max())
        if angle > SKEW_WARN_DEG:
            _log.warning("mesh faces up to %.1f deg non-orthogonal: the two-point transport flux is not consistent "
                         "there (docs/gmsh.md); solver.nonorthogonal = true corrects it but is not monotone", angle)
    for name in list(s.bc) + list(s.bath.faces):
        if name not in (mesh.boundaries or {}):
            known = ", ".join(sorted(mesh.boundaries or {}))
            raise InputError(f"boundary {name!r} is not on the mesh (it has: {known})")
    return mesh


def build_mechanics(setup, mesh, reuse_factorization: bool = False):
    """The scene's :class:`~splitgel.mechanics.GelMechanics` on ``mesh`` (static and transient runs).

    ``reuse_factorization``: modified Newton (transient runs take ``solver.reuse_factorization``).
    """
    from ..mechanics import GelMechanics

    s = as_setup(setup)
    sv = s.solver
    return GelMechanics(mesh, s.gel, F0=s.F0, kind=s.scene.kind, order=s.mesh.order, bcs=dict(s.mechanics_bcs),
                        T_ref=s.initial.T, solver=sv.linear, rtol=sv.newton_rtol, maxiter=sv.newton_maxit,
                        reuse_factorization=reuse_factorization, contact=s.contact_spec, snap=sv.snap)


def symmetry_faces(setup) -> list[str]:
    """Boundaries of the scene whose condition holds the normal displacement (symmetry, roller)."""
    return list(as_setup(setup).symmetry_faces)


def _symmetry_faces(bc: Mapping) -> tuple:
    return tuple(name for name, c in bc.items() if isinstance(c, str) and c in ("symmetry", "roller"))


def imperfect(setup, mesh):
    """``mesh`` with the scene's ``imperfection.*`` applied (see :mod:`splitgel.mesh.imperfection`).

    Nodes on symmetry planes keep their plane.  ``"mode"`` solves the mechanics at the
    first load state (static: ``load.T[0]`` or ``load.mu[0]``; transient: the mesh state
    at the initial fields, an equilibrium by construction) and moves the vertices along the
    lowest eigenmode of its drained tangent.
    """
    from ..mesh import imperfection as imp

    s = as_setup(setup)
    spec = s.imperfection
    keep = imp.plane_mask(mesh, list(s.symmetry_faces))
    a = float(spec.amplitude)
    if spec.kind == "random":
        d = imp.random_offsets(mesh, a, spec.seed, keep)
    elif spec.kind == "surface":
        faces = spec.faces or s.bath.faces
        facets = np.concatenate([np.asarray(mesh.boundaries[f]) for f in faces])
        d = imp.surface_offsets(mesh, facets, a, spec.wavelength, spec.axis, spec.depth, spec.seed, keep,
                                spec.shortest)
    else:
        basis, mode = _critical_mode(s, mesh)
        d = imp.mode_offsets(mesh, basis, mode, a, keep)
    out = imp.moved(mesh, d)
    imp.check_valid(mesh, out, f"imperfection.kind = {spec.kind!r}, amplitude = {a:g}")
    _log.info("imperfection %s: largest node offset %.3g (mesh units), smallest cell edge %.3g", spec.kind,
              float(np.max(np.abs(d))), imp.smallest_edge(mesh))
    return out


def _critical_mode(s: RunSetup, mesh):
    """The displacement basis and the lowest drained eigenmode at the first load state of the scene."""
    from ..mechanics import GelMechanics
    from ..mechanics.stability import lowest_eigenvalues, mass_matrix

    sv, ini, ld = s.solver, s.initial, s.load
    mech = GelMechanics(mesh, s.gel, F0=s.F0, kind=s.scene.kind, order=s.mesh.order, bcs=dict(s.mechanics_bcs),
                        T_ref=ini.T, solver=sv.linear, rtol=sv.newton_rtol, maxiter=sv.newton_maxit)
    mu, T = ini.mu, ini.T
    if ld.T:
        T = ld.T[0]
    elif ld.mu:
        mu = ld.mu[0]
    u = np.zeros(mech.ndofs)
    if (mu, T) != (ini.mu, ini.T):
        res = mech.solve(mu, T, None)
        if not res.converged:
            raise InputError(f'imperfection.kind = "mode": the mechanics did not converge at the first load state '
                             f"(mu = {mu}, T = {T}); use another imperfection kind")
        u = res.u
    _, vec, _ = lowest_eigenvalues(mech.tangent(u, mu, T), mass_matrix(mech), mech.free, modes=1)
    return mech.basis, vec[:, 0]


def boundary_tests(specs: Mapping) -> dict:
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


def initial_stretches(setup, gel: Gel | None = None) -> tuple[float, float, float]:
    """``(l1, l2, l3)`` of the mesh state ``F0 = diag(l1, l2, l3)`` (from the dry network).

    ``setup`` a :class:`RunSetup` or a resolved scene; ``gel`` (default the scene's) the
    material whose equilibrium ``"free"``, ``"uniaxial"`` and ``"layer"`` start from.
    """
    s = as_setup(setup)
    return s.F0 if gel is None or gel == s.gel else _initial_stretches(s.initial, s.scene.kind, gel)


def _initial_stretches(ini, kind: str, gel: Gel) -> tuple[float, float, float]:
    from ..equilibrium import free_swelling, layer, uniaxial

    st, T, mu = ini.stretch, ini.T, ini.mu
    if isinstance(st, tuple):
        return tuple(float(x) for x in st)
    if not isinstance(st, str):
        return (float(st),) * 3
    thick = 2 if kind == "3d" else 1
    eq = {"free": lambda: free_swelling(gel, mu), "uniaxial": lambda: uniaxial(gel, ini.lam0, mu),
          "layer": lambda: layer(gel, ini.lam0, mu)}[st]()
    states = [x for x in eq.states_at(T) if x.stable]
    if not states:
        raise InputError(f"initial.stretch = {st!r}: no equilibrium state at initial.T = {T} K, initial.mu = {mu} "
                         "kT; give the stretches explicitly")
    if len(states) > 1:
        raise InputError(f"initial.stretch = {st!r}: {len(states)} stable states at initial.T = {T} K "
                         "(inside the transition window); give the stretches explicitly")
    x = states[0]
    if st == "free":
        return (x.stretch,) * 3
    ls = [0.0, 0.0, 0.0]
    for k in range(3):
        if st == "uniaxial":
            ls[k] = ini.lam0 if k == thick else x.extra["lateral_stretch"]
        else:
            ls[k] = x.extra["thickness_stretch"] if k == thick else ini.lam0
    if kind != "3d":
        # out-of-plane (axis 2) of a 2-D scene: the in-plane lateral value
        ls[2] = ls[0]
    return tuple(ls)


def free_axis(setup) -> int:
    """The mesh axis whose faces are stress-free in the initial state.

    ``"layer"``: the thickness (the last mesh axis: 2 in 3-D, 1 in a 2-D section),
    the lateral stretches being held at ``initial.lam0``.  ``"uniaxial"`` holds the
    thickness and leaves the lateral axis 0 free; ``"free"`` and explicit stretches
    use axis 0 (for explicit stretches axis 0 must be a free direction).
    """
    return as_setup(setup).free_axis


def _free_axis(stretch, kind: str) -> int:
    if stretch == "layer":
        return 2 if kind == "3d" else 1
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


def mechanics_bcs(setup) -> dict:
    """The scene's ``bc`` table -> the mechanics' boundary-condition spec."""
    return dict(as_setup(setup).mechanics_bcs)


def _mechanics_bcs(bc: Mapping) -> dict:
    out = {}
    for name, c in bc.items():
        if isinstance(c, str):
            out[name] = "symmetry" if c == "roller" else c
        else:
            out[name] = ("stretch", int(c["axis"]), float(c["stretch"]))
    return out


def probe_points(setup, mesh) -> dict:
    """Named probe points (mesh coordinates), checked to lie in the body."""
    pts = {}
    lo, hi = mesh.p.min(axis=1), mesh.p.max(axis=1)
    tol = 1e-9 * max(1.0, float(np.max(hi - lo)))
    for name, x in as_setup(setup).probes.items():
        x = np.array(x, dtype=float)
        if np.any(x < lo - tol) or np.any(x > hi + tol):
            raise InputError(f"probe {name} at {x.tolist()} is outside the body (bounding box {lo.tolist()} "
                             f"to {hi.tolist()})")
        pts[name] = x
    return pts
