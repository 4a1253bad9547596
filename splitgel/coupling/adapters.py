"""Fit the transport operators to the ports the driver calls.

The operators keep an "accepted" field for their own bookkeeping; the driver
passes every old field explicitly instead (so that a retried step, a resumed
run and a fixed-stress iterate all start from what the driver says).
"""

from __future__ import annotations


class SolventAdapter:
    """:class:`~splitgel.transport.SolventTransport` as a SolventPort."""

    def __init__(self, transport, J0: float):
        self.transport, self.J0 = transport, J0

    def solve(self, dt, mu_iter, Jp_iter, Jp_old, J, Cinv_p, cap, extra_rate):
        return self.transport.solve(dt, Jp_iter, Jp_old, J, Cinv_p, cap, self.J0, mu_iter=mu_iter,
                                    extra_rate=extra_rate)

    def forget_factorizations(self):
        self.transport.forget_factorizations()

    def content(self, Jp) -> float:
        return self.transport.content(Jp)

    def inflow(self, mu, J, Jp, Cinv_p) -> float:
        return self.transport.boundary_flux(mu, J, Jp, Cinv_p)


class HeatAdapter:
    """:class:`~splitgel.transport.HeatTransport` as a HeatPort."""

    def __init__(self, transport):
        self.transport = transport

    def forget_factorizations(self):
        self.transport.forget_factorizations()

    def solve(self, dt, T_old, J, Jp, Cinv_p):
        self.transport.T_old = T_old
        # Picard starts from the given field, not from whatever the last solve left: a step
        # then depends on its arguments alone (a resumed run repeats the original exactly)
        self.transport.T = T_old
        return self.transport.step(dt, J, Jp, Cinv_p)
