"""Transcription hardening: a segment duration of zero or below given as a value is no trajectory
(propagated backwards it gave finite, meaningless states). run_model raises AnalysisError naming the
segments (a driver backs off from it); the batch (AIDEA) path marks the candidate failed."""
import numpy as np
import openmdao.api as om
import pytest

from mdo.transcription.batch import FAIL_PENALTY
from mdo.transcription.trajectory import Trajectory
from test_time_options import _phase, _problem


def _traj(mode):
    traj = Trajectory(transcription=mode)
    traj.add_phase("p", _phase())
    traj.set_objective("p", "c")
    return traj


@pytest.mark.parametrize("mode", ["multiple", "single"])
@pytest.mark.parametrize("dt, named", [([0.0, 1.0], r"segment \[0\] of this phase has \[0.0\] s"),
                                       ([1.0, -0.5], r"segment \[1\] of this phase has \[-0.5\] s"),
                                       ([-1.0, 0.0], r"segments \[0, 1\] of this phase have \[-1.0, 0.0\] s")])
def test_a_non_positive_segment_duration_is_an_analysis_error(mode, dt, named):
    p = _problem(_traj(mode), driver=False)
    p.set_val("p.design.t_duration", dt)
    with pytest.raises(om.AnalysisError, match=r"p.propagate: a segment's duration must be positive; " + named):
        p.run_model()
    p.set_val("p.design.t_duration", [0.5, 1.0])  # and a good value runs again
    p.run_model()
    assert np.isfinite(p.get_val("objective.J")[0])


@pytest.mark.parametrize("mode", ["multiple", "single"])
def test_the_batch_path_fails_candidates_with_non_positive_durations(mode):
    traj = _traj(mode)
    p = _problem(traj, driver=False)
    p.run_model()
    dt = np.array([[0.5, 1.0], [0.0, 1.0], [0.5, -0.1], [0.7, 0.7], [np.inf, 1.0]])
    dv = {"p.design.t_duration": dt, "p.design.controls:u": np.full((5, 6), 0.5)}
    J = traj.evaluate_design_batch(dv)["objective.J"][:, 0]
    assert np.all(np.isfinite(J[[0, 3]]))
    assert np.all(np.isnan(J[[1, 2, 4]]))
    pen = traj.penalty(dv)
    assert np.all(pen[[1, 2, 4]] == FAIL_PENALTY) and np.all(pen[[0, 3]] < FAIL_PENALTY)
