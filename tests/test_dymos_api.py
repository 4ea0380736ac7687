"""The dymos-aligned names of Phase and Trajectory (README, "For dymos users"): the new calls, the old
ones still working with a DeprecationWarning that names the new call, the objective that cannot be
bypassed, and the same numbers from the old and the new spelling of one problem."""
import warnings

import numpy as np
import openmdao.api as om
import pytest

from brachistochrone_ode import BrachistochroneODE, brachistochrone, initial_guess
from mdo.errors import InputError
from mdo.transcription.guess import set_guess, single_to_multiple
from mdo.transcription.phase import Phase
from mdo.transcription.trajectory import Trajectory


def _phase(**kw):
    return Phase(BrachistochroneODE, {}, num_segments=2, num_control_nodes=3, steps_per_segment=8, method="rk4",
                 num_path_points=3, **kw)


def _setup(traj):
    p = om.Problem(model=traj, reports=False)
    p.setup()
    p.final_setup()
    return p


# ------------------------------------------------------------------ deprecated names
def test_set_duration_bounds_warns_and_names_the_new_call():
    a, b = _phase(), _phase()
    with pytest.warns(DeprecationWarning, match=r"set_segment_duration_bounds\(lower, upper, ref\)"):
        a.set_duration_bounds(0.05, 2.0, ref=0.5)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        b.set_segment_duration_bounds(0.05, 2.0, ref=0.5)
    assert (a.spec.duration_lower, a.spec.duration_upper, a.spec.duration_ref) == (0.05, 2.0, 0.5)
    assert (b.spec.duration_lower, b.spec.duration_upper, b.spec.duration_ref) == (0.05, 2.0, 0.5)


def test_positional_add_state_warns_and_keeps_the_old_order():
    ph = _phase()
    with pytest.warns(DeprecationWarning, match=r"add_state\('x', rate_source=\.\.\., lower=\.\.\., upper=\.\.\.\)"):
        ph.add_state("x", "xdot", None, 20.0)
    s = ph.spec.states[0]
    assert (s.rate_source, s.lower, s.upper) == ("xdot", None, 20.0)


def test_link_phases_positional_warns_and_names_the_keyword_form():
    traj = Trajectory()
    for n in ("a", "b"):
        ph = traj.add_phase(n, _phase())
        ph.add_state("v")
    with pytest.warns(DeprecationWarning, match=r"link_phases\(phases=\['a', 'b'\]\)"):
        traj.link_phases("a", "b")
    assert traj.links == [("a", "b")]


def test_fix_final_warns_and_names_the_boundary_constraint():
    ph = _phase()
    with pytest.warns(DeprecationWarning, match=r"add_boundary_constraint\('x', loc='final', equals=\.\.\.\)"):
        ph.add_state("x", fix_final=True, final_value=10.0)


def _brach_new_api(two_phases=True, nseg=4):
    """brachistochrone_ode.brachistochrone(two_phases=True) with the new names only."""
    traj = Trajectory()
    for n, first in (("p0", True), ("p1", False)) if two_phases else (("p0", True),):
        ph = Phase(BrachistochroneODE, {}, num_segments=nseg, num_control_nodes=3, steps_per_segment=8, method="rk4",
                   num_path_points=3, control_interp="pchip", derivatives="fd")
        ph.add_state("x", fix_initial=first, ref=10, upper=20.0)
        ph.add_state("y", fix_initial=first, ref=10)
        ph.add_state("v", fix_initial=first, ref=10)
        ph.add_control("theta", lower=0.01, upper=np.pi * 0.99, ref=1)
        ph.set_segment_duration_bounds(0.05, 2.0, ref=1)
        ph.add_parameter("g", 9.80665, units="m/s**2", opt=False, lower=5.0, upper=15.0)
        traj.add_phase(n, ph)
    if two_phases:
        traj.link_phases(phases=["p0", "p1"], vars=["*"])
    last = traj.phases["p1" if two_phases else "p0"]
    last.add_boundary_constraint("x", loc="final", equals=10.0, ref=10)
    last.add_boundary_constraint("y", loc="final", equals=5.0, ref=10)
    last.add_path_constraint("check", upper=100.0, ref=10.0)
    traj.phases["p0"].add_objective("time", loc="final")  # dymos's form: J = total time
    p = om.Problem(model=traj, reports=False)
    p.driver = om.ScipyOptimizeDriver(optimizer="SLSQP", tol=1e-10, maxiter=200, disp=False)
    p.driver.declare_coloring()
    p.setup(force_alloc_complex=False)
    return p, traj


def test_the_old_and_the_new_names_give_the_same_bits():
    """One two-phase problem spelt both ways: the same optimum, to the bit, in as many evaluations."""
    res = []
    for build in (lambda: brachistochrone(two_phases=True, nseg=2), lambda: _brach_new_api(nseg=2)):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            p, traj = build()
        g = initial_guess(traj, 0, nseg=2)
        set_guess(p, traj, single_to_multiple(traj, g))
        p.run_driver()
        res.append((p.get_val("objective.J")[0], p.driver.iter_count, p.model.iter_count,
                    p.get_val("p1.design.t_duration").tobytes()))
    assert res[0] == res[1]
    assert res[0][0] == pytest.approx(1.8016, abs=2e-3)  # the cycloid's time


# ------------------------------------------------------------------ units, equals, indices, vars
def test_units_of_state_and_control_bounds_are_converted():
    traj = Trajectory()
    ph = traj.add_phase("p", _phase())
    ph.add_state("x", units="km", upper=0.02, ref=0.01)
    ph.add_state("y", units="m", ref=10)
    ph.add_state("v", units="km/h", ref=36.0)
    ph.add_control("theta", units="deg", lower=1.0, upper=179.0, val=90.0)
    ph.set_segment_duration_bounds(0.05, 2.0)
    ph.add_boundary_constraint("x", loc="final", equals=1000.0, units="cm")
    ph.add_path_constraint("check", upper=0.1, units="km/s", ref=0.01)
    traj.set_objective(time_weight=1.0)
    p = _setup(traj)
    x, v = ph.spec.states[0], ph.spec.states[2]
    assert (x.units, x.upper, x.ref) == ("m", pytest.approx(20.0), pytest.approx(10.0))
    assert (v.units, v.ref) == ("m/s", pytest.approx(10.0))
    c = ph.spec.controls[0]
    assert (c.lower, c.upper, c.val) == (pytest.approx(np.radians(1)), pytest.approx(np.radians(179)),
                                         pytest.approx(np.pi / 2))
    cons = p.model.get_constraints()
    assert cons["p.final:x"]["equals"] == pytest.approx(10.0)
    assert cons["p.path:check"]["upper"] == pytest.approx(100.0) and cons["p.path:check"]["ref"] == pytest.approx(10.0)
    np.testing.assert_allclose(p.get_val("p.design.controls:theta"), np.pi / 2)


def test_units_that_do_not_convert_are_an_error_naming_both():
    traj = Trajectory()
    ph = traj.add_phase("p", _phase())
    ph.add_state("v", units="kg", ref=10)
    traj.set_objective(time_weight=1.0)
    with pytest.raises(InputError, match=r"state 'v': units 'kg' cannot be converted to its units 'm/s'"):
        _setup(traj)


def test_path_constraint_equals_and_indices():
    traj = Trajectory()
    ph = traj.add_phase("p", _phase())
    for s in "xyv":
        ph.add_state(s)
    ph.add_control("theta")
    ph.add_path_constraint("theta", equals=1.0, indices=[0])
    traj.set_objective(time_weight=1.0)
    p = _setup(traj)
    con = p.model.get_constraints()["p.path:theta"]
    assert con["equals"] == 1.0 and con["size"] == 6
    with pytest.raises(InputError, match=r"equals or lower/upper, not both"):
        ph.add_path_constraint("v", equals=1.0, upper=2.0)
    with pytest.raises(InputError, match=r"equals with enforce='intervals'.*no meaning"):
        ph.add_path_constraint("v", equals=1.0, enforce="intervals")
    with pytest.raises(InputError, match=r"indices must be a list of non-negative integers"):
        ph.add_path_constraint("v", upper=1.0, indices=[-1])
    ph2 = _phase()
    for s in "xyv":
        ph2.add_state(s)
    ph2.add_path_constraint("check", upper=1.0, indices=[1])
    t2 = Trajectory()
    t2.add_phase("p", ph2)
    t2.set_objective(time_weight=1.0)
    with pytest.raises(InputError, match=r"indices \[1\] out of range: it has 1 value per node"):
        _setup(t2)


def _two(vars=None, mode="multiple"):
    traj = Trajectory(transcription=mode)
    for n in ("a", "b"):
        ph = traj.add_phase(n, _phase())
        for s in "xyv":
            ph.add_state(s, fix_initial=n == "a")
        ph.add_control("theta", lower=0.01, upper=3.0)
        ph.set_segment_duration_bounds(0.05, 2.0)
    traj.link_phases(phases=["a", "b"], vars=vars)
    traj.set_objective(time_weight=1.0)
    return traj


def test_link_phases_vars_links_only_those():
    p = _setup(_two(vars=["x", "theta", "time"]))
    links = sorted(k for k in p.model.get_constraints() if k.startswith("linkage."))
    assert links == ["linkage.a__b:theta", "linkage.a__b:x"]
    p = _setup(_two(vars="*"))
    assert len([k for k in p.model.get_constraints() if k.startswith("linkage.")]) == 4
    with pytest.raises(InputError, match=r"'q' is not a state or control of both 'a' and 'b'"):
        _two(vars=["q"])
    with pytest.raises(InputError, match=r"single shooting .* vars leaves out \['v', 'y'\]"):
        _setup(_two(vars=["x"], mode="single"))
    traj = _two()
    with pytest.raises(InputError, match=r"phases must list two or more"):
        traj.link_phases(phases=["a"])
    with pytest.raises(InputError, match=r"connected=True is not supported"):
        traj.link_phases(phases=["a", "b"], connected=True)


# ------------------------------------------------------------------ the objective
def test_openmdaos_add_objective_on_the_trajectory_is_an_error():
    traj = _two()
    with pytest.raises(InputError, match=r"Trajectory.set_objective.*bypass"):
        traj.add_objective("b.propagate.x_final:x")


def test_a_phases_add_objective_is_the_trajectorys():
    """Phase.add_objective('x', loc='final') builds what set_objective('p', 'x') does; 'time' the total time."""
    vals = []
    for how in ("phase", "traj"):
        traj = Trajectory()
        ph = traj.add_phase("p", _phase())
        for s in "xyv":
            ph.add_state(s, fix_initial=True)
        ph.add_control("theta", lower=0.01, upper=3.0, val=1.0)
        ph.set_segment_duration_bounds(0.05, 2.0)
        if how == "phase":
            ph.add_objective("x", loc="final", scaler=0.1)
        else:
            traj.set_objective("p", "x", loc="final", ref=10.0)
        p = _setup(traj)
        p.set_val("p.design.t_duration", [0.3, 0.4])
        p.run_model()
        vals.append((p.get_val("objective.J")[0], p.model.get_objectives()["objective.J"]["ref"]))
        assert vals[-1][0] == pytest.approx(p.get_val("p.propagate.x_final:x")[-1])
    assert vals[0] == vals[1]
    traj = _two()
    traj.phases["b"].add_objective("time")
    with pytest.raises(InputError, match=r"more than one objective: Phase 'b'.add_objective\('time'\), "
                                         r"Trajectory.set_objective"):
        _setup(traj)
    with pytest.raises(InputError, match=r"loc must be 'initial' or 'final'"):
        traj.phases["a"].add_objective("x", loc="middle")
