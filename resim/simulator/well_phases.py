"""The phase split of the wells' flows: what each connection takes from or puts into its
particle, and the wells' water and oil rates (see :mod:`resim.simulator.wells` for the
connections and their flows).

A 2D well's connection c carries w_c q of its well's rate; a 3D well's connections carry
their own flows (:func:`resim.simulator.wells.connection_flows`). A producing connection
takes its particle's fluid (water fraction f_c); an injector injects water; a connection
flowing against its well puts back fluid: a 2D producer its particles' own, a 3D producer
the mixture its producing connections take, a 3D injector's connection that produces takes
its particle's fluid.
"""

import numpy as np


def phase_rates(wells, rates, fraction, flows=None):
    """(water (W,), oil (W,)) [m^3/s], positive for production, of well rates (W,) [+ into
    the reservoir] with the water fractional flow (N,) of the reservoir.

    A 2D well's connection c carries w_c q: a producing well takes the fluid of its
    particles (water fraction sum w_c f_c), an injector injects water, a producer that
    cross-flows into the reservoir puts back its particles' fluid. A 3D well's connections
    carry their ``flows`` (:func:`connection_flows`, required): a producing connection takes
    its particle's fluid, an injector's injecting connection water, a producer's connection
    that cross-flows puts back the mixture its producing connections take.
    """
    water = np.zeros(len(wells))
    oil = np.zeros(len(wells))
    for k, (well, rate) in enumerate(zip(wells, rates)):
        if well.by_drawdown:
            flow = _drawdown_flows(well, flows, k)
            share = _connection_water_shares(well, flow, fraction)
            water[k] = -float(flow @ share) + 0.0      # + 0.0: no negative zeros
            oil[k] = -float(flow @ (1.0 - share)) + 0.0
            continue
        share = 1.0 if (rate > 0 and well.is_injector) else \
            float(well.weights @ fraction[well.particles])
        water[k] = -rate * share + 0.0
        oil[k] = -rate * (1.0 - share) + 0.0
    return water, oil


def connection_rates(wells, rates, fraction, flows=None):
    """(total (C,), water (C,)) [m^3/s], positive for production, of every well's
    connections, well after well (flows as :func:`phase_rates`; a 2D well's connection c
    carries w_c q of its well's fluid)."""
    totals, waters = [np.zeros(0)], [np.zeros(0)]
    for k, (well, rate) in enumerate(zip(wells, rates)):
        if well.by_drawdown:
            flow = _drawdown_flows(well, flows, k)
            share = _connection_water_shares(well, flow, fraction)
        else:
            flow = rate * well.weights
            share = 1.0 if (rate > 0 and well.is_injector) else \
                float(well.weights @ fraction[well.particles])
        totals.append(-flow + 0.0)
        waters.append(-flow * share + 0.0)
    return np.concatenate(totals), np.concatenate(waters)


def external_terms(wells, rates, fraction, n_particles, flows=None):
    """(water entering (N,), total entering (N,), total leaving (N,)) [m^3/s] through the
    wells' connections (flows as :func:`phase_rates`)."""
    water_in = np.zeros(n_particles)
    total_in = np.zeros(n_particles)
    leaving = np.zeros(n_particles)
    for k, (well, rate) in enumerate(zip(wells, rates)):
        i = well.particles
        if well.by_drawdown:
            flow = _drawdown_flows(well, flows, k)
            entering = np.maximum(flow, 0.0)
            np.add.at(total_in, i, entering)
            np.add.at(water_in, i, entering * _connection_water_shares(well, flow, fraction))
            np.add.at(leaving, i, np.maximum(-flow, 0.0))
            continue
        flow = rate * well.weights
        if rate > 0:
            water_share = 1.0 if well.is_injector else fraction[i]
            np.add.at(total_in, i, flow)
            np.add.at(water_in, i, flow * water_share)
        else:
            np.add.at(leaving, i, -flow)
    return water_in, total_in, leaving


def _drawdown_flows(well, flows, k):
    if flows is None:
        raise ValueError(f"well {well.name!r} shares its rate between its connections by "
                         "drawdown: its connection flows (connection_flows) are needed")
    return flows[k]


def _connection_water_shares(well, flow, fraction):
    """(C,) the water fraction of each connection's flow of a 3D well (phase_rates doc)."""
    own = fraction[well.particles]
    producing = flow < 0
    if well.is_injector:
        return np.where(producing, own, 1.0)
    if producing.any() and not producing.all():
        mixed = float(flow[producing] @ own[producing] / flow[producing].sum())
        return np.where(producing, own, mixed)
    return own
