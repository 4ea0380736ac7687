"""evaluate_nodes (mdo.transcription.ode_nodes), the one evaluation of a phase's ODE at given nodes:
the Drift ODE (x' = u + time, c' = u^2 / 2) written out, with the phase's initial time added to the
nodes' times, a fed initial time per node, and the error without the times."""
import numpy as np
import pytest

from mdo.errors import InputError
from mdo.transcription.ode_nodes import evaluate_nodes, node_outputs, set_nodes
from test_any_ode import _drift_problem


def test_the_outputs_are_the_odes_at_those_nodes():
    p, traj = _drift_problem("multiple", "fd", "time", t_initial=1.0, driver=False)
    N = traj.phases["p"].numerics
    rng = np.random.default_rng(4)
    nn = 7
    x, u, t = rng.normal(size=(N.nx, nn)), rng.normal(size=(N.nu, nn)), rng.uniform(0, 1, nn)
    out = node_outputs(evaluate_nodes(N, x, u, N.param_values(), t), ["xdot", "cdot"])
    np.testing.assert_allclose(out["xdot"], u[0] + 1.0 + t, rtol=1e-15)  # 'time' = initial time + t
    np.testing.assert_allclose(out["cdot"], 0.5 * u[0] ** 2, rtol=1e-15)
    ti = rng.uniform(-2, 2, nn)  # a fed initial time per node
    out = node_outputs(evaluate_nodes(N, x, u, N.param_values(), t, ti), ["xdot"])
    np.testing.assert_allclose(out["xdot"], u[0] + ti + t, rtol=1e-15)
    # the outputs read are copies: the next evaluation of that size leaves them alone
    again = node_outputs(evaluate_nodes(N, x, 2 * u, N.param_values(), t, ti), ["xdot"])
    assert not np.allclose(again["xdot"], out["xdot"])
    np.testing.assert_allclose(out["xdot"], u[0] + ti + t, rtol=1e-15)
    with pytest.raises(InputError, match="times"):
        set_nodes(N, x, u, N.param_values())
