"""The Trajectory's batch protocol drives the AIDEA driver end to end (single shooting)."""
import pytest

from mdo.transcription.guess import set_guess
from brachistochrone_ode import brachistochrone, initial_guess


def test_aidea_driver_uses_the_batch_protocol():
    AIDEADriver = pytest.importorskip("mdo.optimize.driver").AIDEADriver
    p, traj = brachistochrone("single", nseg=2, nc=3, steps=8, driver=False)
    p.driver = AIDEADriver(max_evals=2500, seed=3, progress=False)
    p.setup()
    set_guess(p, traj, initial_guess(traj, 1, nseg=2))
    calls = []
    orig = traj.evaluate_design_batch

    def spy(dv):
        calls.append(next(iter(dv.values())).shape[0])
        return orig(dv)

    traj.evaluate_design_batch = spy
    p.run_driver()
    assert calls and max(calls) > 1  # whole generations in one call
    # a feasible-ish descent: end point near (10, 5), time above the cycloid's optimum 1.8016 s
    assert abs(p.get_val("p0.propagate.x_final:x")[-1] - 10.0) < 0.2
    assert abs(p.get_val("p0.propagate.x_final:y")[-1] - 5.0) < 0.2
    assert 1.79 < p.get_val("objective.J")[0] < 3.0
