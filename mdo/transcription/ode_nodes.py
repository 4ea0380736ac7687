"""The one way to evaluate a phase's ODE at a set of nodes outside the propagation.

Path outputs of a batch, the dense samples of interval peaks, time histories and the refinement's
checks all set states, controls, parameters and time into the phase's fast ODE evaluator for nn
nodes, evaluate it once and read outputs: `evaluate_nodes` does that (`set_nodes` sets the inputs
only, for an evaluation of the caller's own); each caller only lays out its nodes (the order is the
caller's: the evaluator sees nn independent points).
"""
from __future__ import annotations

import numpy as np

from mdo.errors import InputError


def evaluate_nodes(N, x, u, pvals: dict, t=None, t_initial=None):
    """Evaluate the ODE of phase numerics N at nn nodes and return its evaluator (its outputs hold
    the values until the next evaluation of that size).

    x (nx, nn): every state of the phase (those not in the ODE are skipped); u (nu, nn) the controls;
    pvals: per parameter one value, or for a dynamic one nn values (see PhaseNumerics.set_params);
    t: the nodes' times since the phase's start (nn), needed by an ODE with time inputs; t_initial:
    the phase's initial time per node (None: the fed one, else the spec's; see set_time)."""
    ev = set_nodes(N, x, u, pvals, t, t_initial)
    with np.errstate(all="ignore"):
        ev.evaluate()
    return ev


def set_nodes(N, x, u, pvals: dict, t=None, t_initial=None):
    """evaluate_nodes without the evaluation: the evaluator for nn nodes with these inputs set (for
    an evaluation of its own, such as the ODE's partials)."""
    nn = np.shape(x)[-1]
    ev = N.cache.get(nn)
    for i, s in enumerate(N.spec.states):
        if s.in_ode:
            ev.set_input(s.name, np.reshape(x[i], nn))
    for j, c in enumerate(N.spec.controls):
        ev.set_input(c.name, np.reshape(u[j], nn))
    N.set_params(ev, pvals, nn)
    if N.time_inputs:
        if t is None:
            raise InputError("evaluating a time-dependent ODE needs the nodes' times", key="time")
        N.set_time(ev, np.asarray(t, dtype=float).reshape(nn), t_initial)
    return ev


def node_outputs(ev, names, shape=None) -> dict:
    """{name: a copy of the evaluator's output, raveled (or reshaped to `shape`)}."""
    return {n: np.array(ev.output(n), dtype=float).reshape(-1 if shape is None else shape) for n in names}
