"""The transcriptions as classes (mdo.transcription.transcriptions): chosen per Trajectory or per
Phase, carrying an optional grid, the old string names still accepted. A two-phase brachistochrone
solved with every combination of the two reaches the cycloid's time (1.8016 s from (0, 10) to
(10, 5) with g = 9.80665, the value dymos's brachistochrone example reports)."""
from __future__ import annotations

import warnings

import numpy as np
import openmdao.api as om
import pytest

from brachistochrone_ode import BrachistochroneODE, initial_guess
from mdo.errors import InputError
from mdo.transcription import MultipleShooting, SingleShooting
from mdo.transcription.guess import set_guess, single_to_multiple
from mdo.transcription.phase import Phase
from mdo.transcription.trajectory import Trajectory


def _two_phases(p0_tr, p1_tr, traj_tr="multiple", nseg=2):
    traj = Trajectory(transcription=traj_tr)
    for n, first, tr in (("p0", True, p0_tr), ("p1", False, p1_tr)):
        ph = Phase(BrachistochroneODE, {}, transcription=tr, num_control_nodes=3, steps_per_segment=8,
                   method="rk4", num_path_points=3)
        ph.add_state("x", fix_initial=first, ref=10, upper=20.0)
        ph.add_state("y", fix_initial=first, ref=10)
        ph.add_state("v", fix_initial=first, ref=10)
        ph.add_control("theta", lower=0.01, upper=np.pi * 0.99, ref=1)
        ph.set_segment_duration_bounds(0.05, 2.0, ref=1)
        ph.add_parameter("g", 9.80665, units="m/s**2")
        traj.add_phase(n, ph)
    traj.link_phases(phases=["p0", "p1"], vars=["*"])
    last = traj.phases["p1"]
    last.add_boundary_constraint("x", loc="final", equals=10.0, ref=10)
    last.add_boundary_constraint("y", loc="final", equals=5.0, ref=10)
    traj.phases["p0"].add_objective("time", loc="final")
    p = om.Problem(model=traj, reports=False)
    p.driver = om.ScipyOptimizeDriver(optimizer="SLSQP", tol=1e-10, maxiter=300, disp=False)
    p.setup()
    g = initial_guess(traj, 0, nseg=nseg)
    set_guess(p, traj, single_to_multiple(traj, g))
    return p, traj


@pytest.mark.parametrize("p0_tr, p1_tr", [(MultipleShooting(num_segments=2), MultipleShooting(num_segments=2)),
                                          (MultipleShooting(num_segments=2), SingleShooting(num_segments=2)),
                                          (SingleShooting(num_segments=2), MultipleShooting(num_segments=2))])
def test_each_combination_of_transcriptions_reaches_the_cycloids_time(p0_tr, p1_tr):
    p, traj = _two_phases(p0_tr, p1_tr)
    assert [ph.transcription.name for ph in traj.phases.values()] == [p0_tr.name, p1_tr.name]
    assert traj.phases["p0"].spec.num_segments == 2
    p.run_driver()
    assert p.driver.result.success
    assert p.get_val("objective.J")[0] == pytest.approx(1.8016, abs=2e-3)
    # a single-shooting phase after a link flies on from the previous phase's end, exactly
    if p1_tr.name == "single":
        np.testing.assert_array_equal(p.get_val("p1.propagate.states:x")[:1], p.get_val("p0.propagate.x_final:x")[-1:])
    else:  # a multiple-shooting phase is tied to it by the linkage constraint
        assert abs(p.get_val("p1.design.states:x")[0] - p.get_val("p0.propagate.x_final:x")[-1]) < 1e-6


def test_the_trajectorys_transcription_object_and_its_name_build_the_same_problem():
    res = []
    for tr in ("single", SingleShooting()):
        p, traj = _two_phases(None, None, traj_tr=tr)
        p.run_model()
        res.append((p.get_val("objective.J")[0], p.get_val("p1.propagate.x_final:y").tobytes()))
        assert isinstance(traj.transcription, SingleShooting)
    assert res[0] == res[1]


def test_grid_options_given_twice_must_agree_and_belong_to_phases():
    assert Phase(BrachistochroneODE, transcription=MultipleShooting(num_segments=5)).spec.num_segments == 5
    assert Phase(BrachistochroneODE, num_segments=5, transcription=MultipleShooting(num_segments=5)).spec.num_segments == 5
    ph = Phase(BrachistochroneODE, steps_per_segment=6)
    assert (ph.spec.num_segments, ph.spec.num_control_nodes, ph.spec.method, ph.spec.num_path_points) == (4, 3, "bs3", 7)
    with pytest.raises(InputError, match="num_segments=4 and its transcription's num_segments=5 disagree"):
        Phase(BrachistochroneODE, num_segments=4, transcription=MultipleShooting(num_segments=5))
    with pytest.raises(InputError, match="a grid belongs to a phase"):
        Trajectory(transcription=SingleShooting(num_segments=3))
    with pytest.raises(InputError, match="unknown option 'order'"):
        MultipleShooting(order=3)
    with pytest.raises(InputError, match="transcription must be MultipleShooting"):
        Trajectory(transcription="radau")


def test_comparing_a_transcription_with_its_old_string_name_warns_and_still_answers():
    traj = Trajectory(transcription="single")
    with pytest.warns(DeprecationWarning, match="compare its .name"):
        assert traj.transcription == "single"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        assert traj.transcription != "multiple"
    assert traj.transcription.name == "single" and traj.transcription == SingleShooting()


def test_the_resolved_phase_is_a_copy_and_the_users_spec_stays_as_given():
    """Units given in ft and deg are converted in the resolved spec (what the components use), not in the
    user's: set-up twice converts once, and the user's spec still says what was given."""
    traj = Trajectory()
    ph = Phase(BrachistochroneODE, num_segments=2, steps_per_segment=4, method="rk4", num_path_points=3)
    ph.add_state("x", fix_initial=True, ref=10)
    ph.add_state("y", fix_initial=True, ref=10)
    ph.add_state("v", fix_initial=True, ref=10, lower=0.0, upper=30.0, units="ft/s")
    ph.add_control("theta", lower=1.0, upper=170.0, units="deg")
    ph.add_parameter("g", 9.80665, units="m/s**2")
    traj.add_phase("p0", ph)
    traj.set_objective(time_weight=1.0)
    for _ in range(2):
        p = om.Problem(model=traj, reports=False)
        p.setup()
        v = next(s for s in ph.spec.states if s.name == "v")
        th = ph.spec.controls[0]
        assert (v.units, v.upper, v.given_units) == ("m/s", pytest.approx(30.0 * 0.3048), None)
        assert th.upper == pytest.approx(np.radians(170.0))
        assert v.rate_source == "vdot"  # the ODE's tag, found when resolving
    given = next(s for s in ph.user_spec.states if s.name == "v")
    assert (given.units, given.upper, given.given_units, given.rate_source) == (None, 30.0, "ft/s", None)
    assert ph.user_spec.controls[0].upper == 170.0 and ph.user_spec.controls[0].given_units == "deg"
    # a later add_* starts from the user's spec again
    ph.add_path_constraint("check", upper=100.0)
    assert ph.spec is ph.user_spec
    assert next(s for s in ph.numerics.spec.states if s.name == "v").upper == pytest.approx(30.0 * 0.3048)


def test_an_interval_path_constraint_on_a_dotted_ode_output():
    """An ODE output that is not promoted ('b.check', as dymos's 'aero.mach'): its interval peak is an
    output named without the dot, and the constraint holds between the path points."""
    class Nested(om.Group):
        def initialize(self):
            self.options.declare("num_nodes", types=int)

        def setup(self):
            self.add_subsystem("b", BrachistochroneODE(num_nodes=self.options["num_nodes"]), promotes_inputs=["*"])

    traj = Trajectory()
    ph = Phase(Nested, num_segments=2, num_control_nodes=3, steps_per_segment=4, method="rk4", num_path_points=3)
    for s in ("x", "y", "v"):
        ph.add_state(s, fix_initial=True, ref=10)
    ph.add_control("theta", lower=0.01, upper=3.1)
    ph.add_parameter("g", 9.80665, units="m/s**2")
    ph.add_path_constraint("b.check", upper=100.0, enforce="intervals")
    traj.add_phase("p0", ph)
    traj.set_objective(time_weight=1.0)
    p = om.Problem(model=traj, reports=False)
    p.setup()
    p.set_val("p0.design.controls:theta", np.full((2, 3), 1.0))
    p.set_val("p0.design.t_duration", [0.3, 0.3])
    p.run_model()
    peak = p.get_val("p0.propagate.path_max:b__check")
    assert peak.shape == (2 * 2,)
    assert np.all(peak >= p.get_val("p0.ode.b.check").reshape(2, 3)[:, 1:].ravel() - 1e-12)
    assert "p0.path_max:b.check" in p.model.get_constraints()
