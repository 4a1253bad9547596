"""Cell-constant mu with Q1 displacements right after the bath jump (docs/model.md section 6).

Just after t = 0 the gel responds as if incompressible, the saddle-point limit in
which equal-order u-p pairs oscillate.  docs/model.md (section 6) warns that Q1 with cell-constant mu
is not inf-sup stable and may show a checkerboard mu at small steps.  This measures
the amplitude of the (-1)^(i+j) mode of the mu field on a plane-strain block after
steps of 1e-6..1e-5 tbar, for Q1 and for the stable Q2 pair.
"""

import numpy as np
import pytest

from splitgel.run.transient import TransientRun
from splitgel.scene import resolve

N = 10
BASE = {"scene": {"physics": ["mechanics", "diffusion"], "kind": "plane_strain"},
        "material": {"gel": "B03"}, "initial": {"T": 303.0}, "bath": {"T": 283.0, "faces": ["ymax", "xmax"]},
        "mesh": {"size": [1.0, 1.0], "cells": [N, N], "element": "quad"},
        "bc": {"xmin": "symmetry", "ymin": "symmetry"},
        "time": {"end": 5e-5, "dt0": 1e-6, "dt_max": 1e-5, "stop_tol": 0.0},
        "output": {"xdmf": False, "figures": False}}


def checkerboard_ratio(order):
    scene = resolve({**BASE, "mesh": {**BASE["mesh"], "order": order}})
    tr = TransientRun(scene)
    for _, state in tr.split.run(tr.initial_state()):
        last = state
    cent = tr.mesh.p[:, tr.mesh.t].mean(axis=1)
    i, j = (np.floor(cent[k] * N).astype(int) for k in range(2))
    return checkerboard_amplitude(last.mu, i, j), np.ptp(last.mu)


def checkerboard_amplitude(mu, i, j):
    """Amplitude of the (-1)^(i+j) mode of a cell field, relative to the field's range."""
    mode = (-1.0) ** (i + j)
    return abs(np.dot(mu - mu.mean(), mode)) / len(mode) / np.ptp(mu)


def test_the_indicator_sees_a_checkerboard():
    i, j = np.meshgrid(np.arange(N), np.arange(N), indexing="ij")
    i, j = i.ravel(), j.ravel()
    smooth = np.sin(i / N) + j / N
    assert checkerboard_amplitude(smooth, i, j) < 1e-2
    assert checkerboard_amplitude(smooth + 0.05 * (-1.0) ** (i + j), i, j) > 2e-2


@pytest.mark.parametrize("order", [1, 2])
def test_no_checkerboard_after_the_bath_jump(order):
    ratio, spread = checkerboard_ratio(order)
    assert spread > 1e-5  # the boundary layer has started to move
    assert ratio < 1e-2
