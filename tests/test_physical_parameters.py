"""Parameters outside the physical domain an ODE class declares (`input_domain`, in its inputs' units)
are rejected in every path: when the phase is built (InputError), in run_model (AnalysisError, so a
gradient driver backs off), and in batch evaluation (a failed candidate, finite penalty). The
spaceplane's S_ref, F_vac and Isp are such parameters."""
from __future__ import annotations

import numpy as np
import openmdao.api as om
import pytest

from brachistochrone_ode import BrachistochroneODE
from mdo.errors import InputError
from mdo.transcription.batch import FAIL_PENALTY
from mdo.transcription.phase import Phase
from mdo.transcription.trajectory import Trajectory


class BoundedGravityODE(BrachistochroneODE):
    input_domain = {"g": (0.0, 20.0)}  # m/s**2, the ODE input's units


def _problem(g, units="m/s**2", mode="multiple"):
    ph = Phase(BoundedGravityODE, num_segments=2, num_control_nodes=3, steps_per_segment=4, method="rk4",
               num_path_points=3)
    for s in ("x", "y", "v"):
        ph.add_state(s, fix_initial=True, ref=10)
    ph.add_control("theta", lower=0.01, upper=3.1, ref=1)
    ph.set_segment_duration_bounds(0.05, 2.0)
    ph.add_parameter("g", g, units=units)
    traj = Trajectory(transcription=mode)
    traj.add_phase("p0", ph)
    traj.set_objective(time_weight=1.0)
    p = om.Problem(model=traj, reports=False)
    p.setup()
    p.set_val("p0.design.controls:theta", np.full((2, 3), 1.0))
    p.set_val("p0.design.t_duration", [0.4, 0.4])
    p.final_setup()
    return p, traj


def test_a_parameter_outside_the_domain_is_rejected_when_the_phase_is_built_in_its_own_units():
    # 60 ft/s**2 = 18.29 m/s**2 is inside [0, 20] m/s**2; 70 ft/s**2 = 21.34 m/s**2 is not
    _problem(60.0, units="ft/s**2")
    with pytest.raises(InputError, match=r"parameter 'g' = \[70.0\] ft/s\*\*2 is outside .*BoundedGravityODE") as e:
        _problem(70.0, units="ft/s**2")
    assert e.value.key == "parameters.g"
    with pytest.raises(InputError, match="parameter 'g'"):
        _problem(-9.8)


@pytest.mark.parametrize("mode", ["multiple", "single"])
def test_run_model_with_an_impossible_parameter_raises_an_analysis_error(mode):
    p, _ = _problem(9.8, mode=mode)
    p.run_model()
    assert np.all(np.isfinite(p.get_val("p0.propagate.x_final:v")))
    p.set_val("parameters:g", -1.0)
    with pytest.raises(om.AnalysisError, match=r"parameter 'g' = \[-1.0\] is outside its physical domain"):
        p.run_model()


def test_batch_evaluation_marks_candidates_with_impossible_parameters_failed():
    _, traj = _problem(9.8, mode="single")
    dv = {"parameters:g": np.array([[9.8], [-1.0], [25.0]]),
          "p0.design.t_duration": np.full((3, 2), 0.4)}
    _, bad = traj.batch.evaluate_sources(dv)
    assert bad.tolist() == [False, True, True]
    pen = traj.penalty(dv)
    assert np.isfinite(pen).all() and pen[0] < FAIL_PENALTY and pen[1] == pen[2] == FAIL_PENALTY


def test_the_spaceplane_rejects_a_negative_reference_area_thrust_or_isp():
    from disciplines.ode import SpaceplaneODE
    for name in ("S_ref", "F_vac", "Isp"):
        ph = Phase(SpaceplaneODE, {"mode": "rocket"}, num_segments=1, steps_per_segment=2, num_path_points=3)
        for s in ("r", "lon", "lat", "v", "gamma", "chi", "m"):
            ph.add_state(s)
        ph.add_parameter(name, -1.0)
        with pytest.raises(InputError, match=f"parameter '{name}' = \\[-1.0\\]"):
            ph.numerics


def test_a_static_target_tag_that_the_inputs_shape_contradicts_is_named():
    """dymos's static_target: one value for every node. An ODE that tags an input so but sizes it by
    num_nodes is inconsistent; a parameter on it is refused with both facts."""
    class Contradicting(BrachistochroneODE):
        def setup(self):
            super().setup()
            self.add_subsystem("extra", om.ExecComp("z = 2.0 * k", z={"shape": (self.options["num_nodes"],)},
                                                    k={"shape": (self.options["num_nodes"],),
                                                       "tags": ["dymos.static_target"]}), promotes=["k"])

    ph = Phase(Contradicting, num_segments=1, steps_per_segment=2, num_path_points=3)
    for s in ("x", "y", "v"):
        ph.add_state(s)
    ph.add_parameter("k", 1.0)
    with pytest.raises(InputError, match=r"parameter 'k': Contradicting tags its input 'dymos.static_target' "
                                         r"but gives it one value per node"):
        ph.numerics
