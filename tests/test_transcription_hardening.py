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


def test_validity_checks_act_in_the_multiple_shooting_nlp_path():
    """Issue #12 found the validity checks (the model's domain) acting in the batch path only. They act
    in run_model in multiple shooting too: a segment that leaves the domain is stopped at its edge
    (the path stays inside it), the time not flown is reported, the defect after it shows the stop,
    and the derivatives there are finite."""
    from test_graded_fitness import _falling_bead, _hand_unflown
    p, traj = _falling_bead("multiple")
    theta, dt = 0.3, 0.5
    p.set_val("p0.design.controls:theta", np.full((2, 3), theta))
    p.set_val("p0.design.t_duration", [dt, dt])
    p.run_model()
    un1, k = _hand_unflown(theta, dt)
    assert 0 < k < 8  # stopped inside segment 1
    assert p.get_val("p0.propagate.t_unflown")[0] == pytest.approx(un1, abs=1e-12)
    assert np.all(p.get_val("p0.propagate.path:states:v") <= 3.0)
    assert p.get_val("p0.propagate.x_final:v")[0] <= 3.0
    assert abs(p.get_val("p0.continuity.defects:v")[0]) > 0.1  # segment 2's guessed start (v = 0) is not the stop
    J = p.compute_totals()
    assert all(np.all(np.isfinite(v)) for v in J.values())
