"""Issue 16, item 3: a transient run started in a constrained ("layer", "uniaxial") state.

The t = 0 state must be the analytic constrained state of splitgel.equilibrium (its
stretches, J, and mu = initial.mu), which the mechanics holds without moving; at t = 0+
only diffusion from the bath changes anything.
"""

import numpy as np
import pytest

from splitgel.equilibrium import layer, uniaxial
from splitgel.run.setup import bath_jump_mu, free_axis
from splitgel.run.transient import TransientRun
from splitgel.scene import gel_of, resolve

LAYER = {  # a plane-strain column through a bonded layer, bath on top (as studies/layer_method1.toml)
    "scene": {"name": "layer", "physics": ["mechanics", "diffusion"], "kind": "plane_strain"},
    "material": {"gel": "B03"},
    "initial": {"T": 303.0, "stretch": "layer", "lam0": 1.2},
    "bath": {"T": 303.0, "mu": 0.0, "faces": ["top"]},
    "mesh": {"shape": "layer", "element": "quad", "size": [0.0625, 1.0], "cells": [1, 4], "order": 1},
    "bc": {"bottom": "fixed", "left": "symmetry", "right": "symmetry"},
    "output": {"probes": {"top": [0.03125, 1.0], "bottom": [0.03125, 0.0]}, "xdmf": False, "figures": False},
    "time": {"end": 1e-3, "stop_tol": 0.0},
}
UNIAXIAL = {  # an eighth cube held at lam0 along z, free laterally, bath on the lateral faces
    "scene": {"name": "uni", "physics": ["mechanics", "diffusion"], "kind": "3d"},
    "material": {"gel": "B03"},
    "initial": {"T": 303.0, "stretch": "uniaxial", "lam0": 2.0},
    "bath": {"T": 303.0, "mu": 0.0, "faces": ["xmax", "ymax"]},
    "mesh": {"size": [0.5, 0.5, 0.5], "cells": [2, 2, 1], "order": 1},
    "bc": {"xmin": "symmetry", "ymin": "symmetry", "zmin": "symmetry", "zmax": {"stretch": 2.0, "axis": 2}},
    "output": {"probes": {"centre": [0.0, 0.0, 0.25]}, "xdmf": False, "figures": False},
    "time": {"end": 1e-3, "stop_tol": 0.0},
}


def _analytic(scene):
    gel, ini = gel_of(scene), scene["initial"]
    eq = (layer if ini["stretch"] == "layer" else uniaxial)(gel, ini["lam0"], ini["mu"])
    (state,) = [s for s in eq.states_at(ini["T"]) if s.stable]
    return state


@pytest.mark.parametrize("doc,sets", [(LAYER, []), (LAYER, ["initial.T=305.5", "bath.T=305.5", "initial.lam0=1.0"]),
                                      (UNIAXIAL, [])], ids=["layer", "layer 305.5 K", "uniaxial"])
def test_t0_state_is_the_analytic_constrained_state(doc, sets):
    scene = resolve(doc, sets)
    exact = _analytic(scene)
    tr = TransientRun(scene)
    lam0 = scene["initial"]["lam0"]
    k = free_axis(scene)
    layer = scene["initial"]["stretch"] == "layer"
    free = exact.extra["thickness_stretch"] if layer else exact.extra["lateral_stretch"]
    assert tr.F0[k] == pytest.approx(free, rel=1e-12)
    assert sorted(tr.F0) == pytest.approx(sorted([free, lam0, lam0 if k != 0 else free]), rel=1e-12)
    assert tr.J0 == pytest.approx(exact.J, rel=1e-10)
    if sets:
        assert tr.J0 == pytest.approx(1.4557, abs=1e-4)  # the unique analytic state
    # the gel is in equilibrium with its initial mu: the free direction is stress-free at it
    np.testing.assert_allclose(tr.mu_init, scene["initial"]["mu"], atol=1e-12)
    state = tr.initial_state()
    np.testing.assert_allclose(state.fields["J"], exact.J, rtol=1e-8)
    assert tr.mech.volume_ratio(state.u) == pytest.approx(1.0, abs=1e-10)


def test_uniaxial_free_axis_is_lateral_and_layer_free_axis_is_the_thickness():
    assert free_axis(resolve(UNIAXIAL)) == 0
    assert free_axis(resolve(LAYER)) == 1
    assert free_axis(resolve(LAYER, ['scene.kind="3d"', "mesh.size=[0.1, 0.1, 1.0]", "mesh.cells=[1, 1, 2]",
                                     'mesh.element="hex"', "output.probes={}"])) == 2
    # the held direction would give another mu: the bug of issue 16 (2.5 % volume lost at t = 0)
    scene = resolve(LAYER)
    tr = TransientRun(scene)
    gel = gel_of(scene)
    assert abs(bath_jump_mu(tr.F0, 303.0, gel, axis=0)) > 1e-3
    assert bath_jump_mu(tr.F0, 303.0, gel, axis=1) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("doc", [LAYER, UNIAXIAL], ids=["layer", "uniaxial"])
def test_bath_equal_to_the_initial_state_moves_nothing(doc):
    tr = TransientRun(resolve(doc))
    vols = [tr.mech.volume_ratio(s.u) for _, s in tr.split.run(tr.initial_state())]
    assert len(vols) > 3
    np.testing.assert_allclose(vols, 1.0, atol=1e-9)


def test_at_t0_plus_only_diffusion_from_the_bath_moves_the_layer():
    # a bath slightly drier than the gel: the top starts to lose solvent, the bottom does not know yet
    tr = TransientRun(resolve(LAYER, ["bath.mu=-0.002", "time.dt0=1e-6", "time.dt_max=1e-6", "time.end=2e-6"]))
    s0 = tr.initial_state()
    J0 = s0.fields["J"].copy()
    # the generator yields the start state first, then each accepted step
    s1 = next(s for _, s in tr.split.run(s0) if s.t > 0)
    height = tr.mesh.p[1, tr.mesh.t].mean(axis=0)  # cell centroids through the thickness
    bottom, top = int(np.argmin(height)), int(np.argmax(height))
    assert s1.t == pytest.approx(1e-6)
    assert s1.mu[top] < 0 and abs(s1.fields["J"][bottom] - J0[bottom]) < 1e-9 * J0[bottom]
    assert s1.fields["J"][top] < J0[top]
