"""Transport on skewed cells: the over-relaxed non-orthogonal correction, measured by MMS.

The family is validation/transport_mms.skewed: Gmsh recombined quads (25-43 degrees of
non-orthogonality) refined uniformly.  Without the correction (the default, monotone
two-point flux) the L2 error stalls at 2.4e-2 (rates 0.32, 0.13, 0.04); with it the error
falls to 2.3e-3 by level 3 (rates 1.10, -0.05, 0.60).
"""

import numpy as np
import pytest

pytest.importorskip("gmsh")

import transport_mms
from splitgel.mesh.quality import nonorthogonality
from splitgel.transport.bridge import MeshView
from splitgel.transport.operator import FVOperator


@pytest.fixture(scope="module")
def family():
    return [transport_mms.skewed(level, 2) for level in range(4)]


def test_mms_on_skewed_quads_converges_only_with_the_correction(family):
    assert min(nonorthogonality(m).max() for m in family) > 25.0
    plain = [transport_mms.mms_error(0, 2, False, mesh=m)[0] for m in family]
    fixed = [transport_mms.mms_error(0, 2, False, mesh=m, nonorthogonal=True)[0] for m in family]
    assert plain[-1] > 2e-2 and plain[-2] / plain[-1] < 1.1     # stalls: inconsistent
    assert fixed[-1] < 3e-3 and fixed[0] / fixed[-1] > 2.5


@pytest.mark.parametrize("tensor", [False, True])
def test_scipy_engine_equals_fipy_engine_on_skewed_cells(family, tensor):
    m = family[1].with_boundaries({"bath": lambda x: np.isclose(x[0], 1.0) | np.isclose(x[1], 0.0)})
    rng = np.random.default_rng(3)
    v = MeshView(m)
    nc = v.ncells
    if tensor:
        A = rng.normal(size=(2, 2, nc)) * 0.3
        K = np.einsum("ikc,jkc->ijc", A, A) + np.eye(2)[:, :, None]
    else:  # scalar: only the non-orthogonal correction is explicit
        K = np.eye(2)[:, :, None] * (1 + rng.random(nc))
    a, s, u0 = rng.random(nc), rng.normal(size=nc), rng.normal(size=nc)
    res = []
    for engine in ("scipy", "fipy"):
        op = FVOperator(v, ["bath"], 0.3, engine=engine, tol=1e-13, max_sweeps=300, nonorthogonal=True)
        u, info = op.solve(K, a, s, u0=u0)
        res.append((u, op.face_flux(K, u), op.inflow(K, u), info.sweeps))
    (u_s, q_s, i_s, _), (u_f, q_f, i_f, sweeps) = res
    assert sweeps > 2  # the FiPy engine really swept a deferred correction
    np.testing.assert_allclose(q_f, q_s, rtol=0, atol=1e-10)
    np.testing.assert_allclose(u_f, u_s, rtol=0, atol=1e-10)
    assert i_f == pytest.approx(i_s, abs=1e-10)
