"""Every scene key, its default and its meaning (the layered parameter set).

Layers, lowest first: these defaults, the ``material.gel`` preset, the scene
file, ``--set KEY=VALUE`` overrides.  A key not listed here is an error, except
inside the free-form tables named in :data:`FREE_TABLES`.
"""

from __future__ import annotations

#: section -> key -> (default, meaning)
DEFAULTS: dict[str, dict[str, tuple]] = {
    "scene": {
        "name": ("scene", "a name for the run"),
        "physics": (["mechanics"], 'processes built and solved: any of "mechanics", "diffusion", "heat"'),
        "kind": ("3d", '"3d", "plane_strain" or "axisymmetric"'),
        "length_m": (1e-3, "physical size (m) of one mesh length unit; tbar = D t / L^2 uses it for t_s"),
    },
    "material": {
        "gel": ("", 'optional preset ("B03", "B07") giving Nv and D'),
        "Nv": (0.01, "crosslink density N nu (-)"),
        "D": (1.2e-8, "solvent diffusivity (m^2/s)"),
        "A0": (-12.947, "chi0 = A0 + B0 T"),
        "B0": (0.04496, "chi0 = A0 + B0 T (1/K)"),
        "A1": (17.92, "chi1 = A1 + B1 T"),
        "B1": (-0.0569, "chi1 = A1 + B1 T (1/K)"),
    },
    "initial": {
        "T": (303.0, "temperature (K) of the state the mesh is drawn in"),
        "mu": (0.0, "chemical potential (kT) of that state"),
        "stretch": ("free", '"free" (free-swelling equilibrium at initial T, mu), "uniaxial" or "layer" '
                    '(the analytic constrained state with initial.lam0 along / across the last mesh axis), '
                    'a number, or [l1, l2, l3]'),
        "lam0": (1.0, 'the held stretch of initial.stretch = "uniaxial" or "layer"'),
    },
    "bath": {
        "T": (303.0, "bath temperature (K) after t = 0"),
        "mu": (0.0, "bath chemical potential (kT) after t = 0"),
        "faces": ([], "boundary names in contact with the bath (transport scenes)"),
    },
    "mesh": {
        "shape": ("box", '"box", "layer", "disk" (axisymmetric r-z section), "annulus" (3-D hex plate swept '
                         'about z) or "file"'),
        "size": ([1.0, 1.0, 1.0], "lengths of the box / [width, thickness] of a layer / [radius, thickness] of a "
                                  "disk / [r_in, r_out, height] of an annulus (cells: [n_r, n_theta, n_z])"),
        "cells": ([4, 4, 4], "cells per direction"),
        "element": ("hex", '"hex", "quad", "tet" or "tri" (tri/tet: mechanics-only scenes)'),
        "order": (1, "polynomial order of the displacement (1 or 2)"),
        "file": ("", "mesh file read with meshio (shape = \"file\")"),
        "grading": ([1.0], "box, layer and disk: per axis (one number: all axes), the first cell's size over the "
                           "last's; > 1 puts small cells at the max faces (the bath faces of the shipped scenes)"),
        "distort": (0.0, "random interior node perturbation, as a fraction of the cell size"),
        "boundaries": ({}, 'shape = "file": extra named boundaries for files without physical groups (VTK): '
                           'NAME = {axis = k, at = x} (boundary facets on the plane x_k = x) or '
                           'NAME = {center = [x, y(, z)], radius = r} (boundary facets whose midpoints lie '
                           'within r of the centre in its first 2 or 3 coordinates: a hole about z, a sphere)'),
    },
    "bc": {},
    "load": {
        "T": ([], "static scenes: the temperature path (K), one history row per converged point"),
        "mu": ([], "static scenes: a bath chemical-potential path (kT) instead of T"),
        "continuation": ("parameter", '"parameter" (step the parameter through the listed values; stops at a '
                                      'limit point) or "arclength" (pseudo-arc-length through folds: load.T or '
                                      'load.mu is then [start, end], one history row per arc-length point)'),
        "ds0": (0.25, 'arclength: first arc-length step (units of the parameter, see docs of '
                      'splitgel.mechanics.arclength)'),
        "ds_min": (1e-6, "arclength: smallest step before the path stops with a diagnosis"),
        "ds_max": (1.0, "arclength: largest arc-length step"),
        "max_steps": (2000, "arclength: accepted steps at most"),
    },
    "time": {
        "end": (1.0, "end time in tbar = D t / L^2"),
        "dt0": (1e-6, "first step (tbar)"),
        "dt_min": (1e-12, "smallest step before the run stops with a diagnosis"),
        "scheme": ("bdf2", '"bdf2" (variable-step BDF2: second order, L-stable; the first step implicit '
                           'Euler) or "euler" (implicit Euler, first order; for comparison)'),
        "rtol": (3e-4, "local error per step relative to the field's (mu, T) RMS distance from its bath value; "
                       "0 = no error control (steps sized by max_change alone). See docs/accuracy.md"),
        "atol": (0.0, "absolute error floor for mu (kT); 0 = relative control down to 1 % of the change of mu "
                      "or of the swelling it drives, whichever is smaller (docs/accuracy.md)"),
        "atol_T": (0.0, "absolute error floor for T (K); 0 = 1e-2 x rtol x the jump of T"),
        "dt_max": (0.05, "largest step (tbar): a safety limit, not the accuracy knob"),
        "growth": (1.5, "largest step growth factor (BDF2: at most 2)"),
        "max_change": (0.25, "safety limit: largest change of mu (or T) in one step as a fraction of the "
                             "initial jump (with rtol = 0 the accuracy knob of implicit Euler)"),
        "coupling": ("auto", '"monolithic" (one Newton on displacement and mu together: about half the linear '
                             'solves, and regular where the drained mechanics folds), "fixed-stress" (transport '
                             'and drained mechanics in turn, iterated to the same fixed point) or "auto" '
                             '(monolithic, but fixed-stress when solver.transport_engine = "fipy", whose solves '
                             'the coupled Newton would bypass, or when the mechanics solves iteratively, '
                             'solver.linear gmres-amg / cg-amg, whose scaling a coupled factorisation would '
                             'lose); see docs/accuracy.md'),
        "iterations": (30, "fixed-stress iterations per step at most (1 = one-pass staggering)"),
        "tol": (1e-8, "coupled residual tolerance of the fixed-stress iterations"),
        "fs_anderson": (3, "Anderson acceleration depth of the fixed-stress loop on mu (0: plain loop); "
                           "the same fixed point, about half the iterations"),
        "fs_forcing": (0.1, "inexact mechanics inside the fixed-stress loop: each mechanics solve stops at "
                            "fs_forcing x (mass residual / tol) times its tolerance (never looser than "
                            "needed); the accepted state is always solved to the full tolerance. 0: every "
                            "solve to the full tolerance"),
        "fs_beta": (1.0, "fixed-stress stabiliser = fs_beta x dJ/dmu at fixed (Ibar, sigma_m); any positive "
                         "value has the same fixed point"),
        "viscosity": (0.0, "mechanics regularisation time eta (tbar): a dashpot min(eta / dt, 100) d (u - u_n) "
                           "in parallel with the gel in every step, d the diagonal of the network's stiffness; it "
                           "keeps the step regular where the quasi-static mechanics snaps (a fold or "
                           "bifurcation: the holey film) and lags the quasi-static path by about eta. "
                           "0: quasi-static (docs/holey_film.md)"),
        "max_steps": (100000, "accepted steps at most (0: no limit); a run that creeps at tiny steps stops "
                              "with a diagnosis instead of running for ever"),
        "stop_tol": (1e-5, "stop once every transport field is within stop_tol of its bath value, relative "
                           "to the initial jump, and the solvent content moves by at most 1e-3 of its change "
                           "so far per unit log t (0: run to time.end)"),
    },
    "solver": {
        "linear": ("auto", 'mechanics linear solver: "auto" (by size: a direct factorisation below about 40k '
                           'unknowns of 3-D Q1 / 100k of Q2, else gmres-amg; the choice and its reason go to '
                           'summary.json), "superlu", "superlu-colamd", "gmres-amg", "cg-amg", "pardiso"'),
        "newton_rtol": (1e-12, "Newton residual tolerance relative to a unit stress; keep it well below "
                               "time.tol times the drained stiffness, or small mu changes get no response"),
        "newton_maxit": (30, "Newton iterations at most"),
        "reuse_factorization": (True, "transient runs: modified Newton keeping the mechanics factorisation "
                                      "across solves and steps (refactorised when a step contracts poorly, "
                                      "after a failed step, and at every checkpoint step so that a resumed run "
                                      "repeats exactly)"),
        "transport": ("gmres-lu", 'transport linear solver: "gmres-lu" (GMRES preconditioned by a sparse LU kept '
                                  'between solves until the driver drops it, renewed when GMRES needs more '
                                  'than 10 iterations) or "lu" (a fresh sparse LU per solve); "pcg" and '
                                  '"gmres" are deprecated names of "gmres-lu" (what they ran)'),
        "transport_engine": ("scipy", 'who solves the transport\'s finite-volume system, built from one '
                                      'description (face coefficients, sources, boundary values): "scipy" '
                                      '(assembled as one sparse matrix, tangential flux implicit) or "fipy" '
                                      "(FiPy's own TransientTerm, ImplicitSourceTerm and DiffusionTerm with our "
                                      "face coefficients, r-weighting and exact volumes, the tangential flux "
                                      "swept as an explicit source); see docs/model.md section 9"),
        "transport_tol": (1e-10, "transport linear solver tolerance (relative to the right-hand side)"),
        "field_transfer": ("quadratic", 'how the cells\' mu and T reach the mechanics\' quadrature points: '
                                        '"quadratic" (a least-squares quadratic fit over the cells sharing a vertex, '
                                        'with the bath value on bath faces, added to "linear" by a smooth limiter; '
                                        'cell means kept), "linear" (limited least-squares gradient) or "constant" '
                                        '(the cell value)'),
        "memory_limit_gb": (0.0, "refuse a mesh whose expected peak memory exceeds this (GB); 0: the smaller of "
                                 "total memory and the process's address-space limit"),
        "snap": (False, "a full-tolerance mechanics solve whose Newton fails is retried by a damped descent of the "
                        "energy to the next stable state: a snap through a fold of the drained equilibrium (the "
                        "buckled annulus, the holey film) is followed instead of cutting the step to dt_min; off: "
                        "the step is cut back, and a run that cannot pass stops with its diagnosis"),
        "nonorthogonal": (False, "over-relaxed non-orthogonal correction of the transport flux: converges on "
                                 "skewed cells (Gmsh quads/hexes around holes), where the plain two-point flux "
                                 "does not, but is not monotone (may overshoot the bath value)"),
    },
    "stability": {
        "monitor": (False, "lowest eigenvalues of the drained tangent K phi = lambda M phi (M the L2 mass, at fixed "
                           "mu and T) at the converged points of a static path, or every stability.every accepted "
                           "steps of a transient run; history column stability.lambda_min (and "
                           "stability.negative, the number of negative eigenvalues), events in summary.json; "
                           "shift-invert Lanczos with inertia counts (LOBPCG with AMG first from 150k free dofs); one "
                           "point of a 14.7k-dof 3-D Q2 mesh costs about 30 s"),
        "every": (1, "compute at every N-th converged point or accepted step (empty history cell elsewhere)"),
        "modes": (3, "eigenvalues computed per point"),
        "on_loss": ("report", 'what a loss of stability does: "report" (log it with its place and the region of '
                              'the mode, list it in summary.json; static paths: classified as limit point or '
                              'bifurcation), "stop" (also end the path or run there, status ok, the loss in the '
                              'message) or "perturb" (add stability.perturb_amplitude x the critical mode to the '
                              'displacement and go on: branch switching)'),
        "perturb_amplitude": (0.0, 'on_loss = "perturb": the largest displacement of the added mode (mesh length '
                                   'units); 0: 1e-3 x the smallest cell edge'),
    },
    "imperfection": {
        "kind": ("none", 'a stated geometric imperfection of the mesh nodes (part of the problem, unlike '
                         'mesh.distort): "none", "random" (every node by a seeded uniform offset of at most '
                         'amplitude per component), "surface" (the nodes of imperfection.faces along their '
                         'outward normal) or "mode" (the vertices along the lowest eigenmode of the drained '
                         'tangent at the first load state); nodes on symmetry planes keep their plane'),
        "amplitude": (0.0, "the largest node offset (mesh length units)"),
        "seed": (0, 'seed of the random generator ("random"; "surface" with wavelength 0)'),
        "faces": ([], '"surface": the boundary names whose nodes move (empty: the bath faces)'),
        "wavelength": (0.0, '"surface": offset = amplitude cos(2 pi s / wavelength), s the coordinate '
                            'imperfection.axis; 0: seeded random offsets (see imperfection.shortest)'),
        "shortest": (0.0, '"surface" with wavelength 0: the shortest wavelength of a seeded random cosine '
                          'series of s (even about the surface\'s ends), the same surface on every mesh; '
                          '0: an independent random offset per node, a defect that steepens as the mesh is refined'),
        "axis": (0, '"surface": the mesh axis of the coordinate s'),
        "depth": (0.0, '"surface": nodes within this distance of the surface move with it, by 1 - d/depth '
                       '(0: the surface nodes alone)'),
    },
    "contact": {
        "faces": ([], "2-D scenes: boundary names of a free surface that may fold onto itself (creases); "
                      "frictionless node-to-segment penalty self-contact (splitgel.mechanics.contact); [] = off"),
        "penalty": (100.0, "contact pressure (kT/nu) per mesh length of penetration; the largest penetration "
                           "is in summary.json (contact.max_penetration): keep it well below the surface cells"),
        "depth": (0.0, "largest penetration (mesh lengths) still taken as contact; 0 = twice the longest "
                       "surface segment"),
        "relax": (True, "a load step whose Newton solve fails is retried by a damped Newton descent of the "
                        "energy (to the next stable state: the snap of a crease; splitgel.mechanics.relax), of "
                        "at most 300 linear solves, 3000 at a static path's smallest step before it would stop"),
    },
    "output": {
        "probes": ({}, "named points (mesh coordinates) whose histories are recorded"),
        "xdmf": (True, "write fields.xdmf for ParaView"),
        "every": (1, "write fields every N accepted steps"),
        "figures": (True, "write PNG figures"),
        "checkpoint_every": (10, "checkpoint every N accepted steps (0: never)"),
    },
}

#: tables whose keys are user names, not schema keys
FREE_TABLES = {("bc",), ("output", "probes"), ("mesh", "boundaries")}

PHYSICS = ("mechanics", "diffusion", "heat")
SCHEMES = ("bdf2", "euler")

#: time.coupling choices
COUPLINGS = ("auto", "monolithic", "fixed-stress")

#: what a key meant before it existed, where that is not its default: a scene resolved by an
#: older splitgel (a checkpoint) lacks the key and keeps running as it did (the split; the
#: cell value in each element, from before solver.field_transfer)
LEGACY = {("time", "coupling"): "fixed-stress", ("solver", "field_transfer"): "constant"}


def missing_value(section: str, key: str):
    """The value of ``section.key`` for a resolved scene that lacks it (an older checkpoint)."""
    return LEGACY.get((section, key), DEFAULTS[section][key][0])
CONTINUATIONS = ("parameter", "arclength")
KINDS = ("3d", "plane_strain", "axisymmetric")
SHAPES = ("box", "layer", "disk", "annulus", "file")
IMPERFECTIONS = ("none", "random", "surface", "mode")
ON_LOSS = ("report", "stop", "perturb")
ELEMENTS = ("hex", "quad", "tet", "tri")
