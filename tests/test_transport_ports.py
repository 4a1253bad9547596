"""The transport classes are the coupling's ports: the same methods, the same arguments, no own state."""

import dataclasses
import inspect

import numpy as np
import pytest
import skfem

from splitgel.coupling import ports
from splitgel.transport import HeatInfo, HeatTransport, SolventInfo, SolventTransport


def _params(fn):
    return [p for p in inspect.signature(fn).parameters if p != "self"]


@pytest.mark.parametrize("impl, port", [(SolventTransport, ports.SolventPort), (HeatTransport, ports.HeatPort)])
def test_every_port_method_exists_with_the_ports_arguments(impl, port):
    names = [n for n, v in vars(port).items() if callable(v) and not n.startswith("_")]
    assert "solve" in names and "forget_factorizations" in names
    for name in names:
        assert _params(getattr(impl, name)) == _params(getattr(port, name)), name


@pytest.mark.parametrize("result, protocol", [(SolventInfo, ports.SolventResult), (HeatInfo, ports.HeatResult)])
def test_results_are_dataclasses_with_the_protocols_fields(result, protocol):
    fields = {f.name for f in dataclasses.fields(result)}
    wanted = set()
    for cls in protocol.__mro__:
        wanted |= set(getattr(cls, "__annotations__", {}))
    assert wanted and wanted <= fields


def _strip():
    m = skfem.MeshQuad.init_tensor(np.linspace(0, 1, 6), np.linspace(0, 0.2, 2))
    return m.with_boundaries({"xmax": lambda x: np.isclose(x[0], 1)})


def test_solves_write_no_state_a_repeat_is_bit_identical():
    """What the driver's resume relies on: a solve depends on its arguments alone."""
    m = _strip()
    st = SolventTransport(m, ["xmax"], 0.0, J0=2.0)
    h = HeatTransport(m, 1.2e-8, bath_faces=["xmax"], T_bath=283.0)
    before = (dict(vars(st)).keys(), dict(vars(h)).keys())
    nc = 5
    args = (0.1, np.full(nc, -0.01), np.ones(nc), np.ones(nc), np.full(nc, 2.0), 1.0, np.full(nc, 0.5), None)
    mu1, i1 = st.solve(*args)
    st.solve(0.3, np.full(nc, -0.02), *args[2:])     # another solve in between (keeps an LU)
    st.forget_factorizations()
    mu2, i2 = st.solve(*args)
    np.testing.assert_array_equal(mu1, mu2)
    assert i1.inflow == i2.inflow > 0 and np.max(mu1) > -0.01
    hargs = (0.01, np.full(nc, 303.0), np.full(nc, 2.0), np.ones(nc), 1.0)
    T1, _ = h.solve(*hargs)
    h.solve(0.02, np.full(nc, 290.0), *hargs[2:])
    h.forget_factorizations()
    np.testing.assert_array_equal(h.solve(*hargs)[0], T1)
    assert (dict(vars(st)).keys(), dict(vars(h)).keys()) == before
    for obj in (st, h):
        assert not {"mu_old", "Jp_old", "T_old", "accept", "reject"} & set(dir(obj))
