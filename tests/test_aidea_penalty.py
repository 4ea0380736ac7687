"""Eq. 5 from one function: hand-computed cases, the continuity rule, and driver == transcription."""
import numpy as np
import pytest

from brachistochrone_ode import brachistochrone, initial_guess
from mdo.optimize.driver import AIDEADriver
from mdo.optimize.penalty import PenaltyLayout, continuity_rule, eq5, is_control_continuity, scaled_bounds
from mdo.transcription.guess import set_guess


def test_eq5_by_hand_with_separate_weights():
    meta = {
        "jump": dict(size=2, equals=0.0, lower=None, upper=None, total_scaler=None, total_adder=None,
                     source="p0.continuity.control_jumps:u"),
        "g": dict(size=1, equals=None, lower=1.0, upper=3.0, total_scaler=2.0, total_adder=None, source="c.g"),
        "h": dict(size=1, equals=5.0, lower=None, upper=None, total_scaler=0.1, total_adder=-1.0, source="c.h"),
        "free": dict(size=1, equals=None, lower=-1e30, upper=1e30, total_scaler=None, total_adder=None,
                     source="c.free"),
    }
    obj = np.array([10.0, 20.0])
    cons = {"jump": np.array([[0.5, -0.25], [0.0, 0.0]]),
            # driver units: g = 2 * (raw), bounds 2 and 6
            "g": np.array([[1.0], [7.0]]),
            # h: (raw - 1) * 0.1, equals (5 - 1) * 0.1 = 0.4
            "h": np.array([[0.4], [0.9]]),
            "free": np.array([[1e6], [-1e6]])}
    rule = (lambda name, m: is_control_continuity(m["source"]))
    phi = eq5(obj, cons, meta, w_alpha=3.0, w_beta=100.0, is_continuity=rule)
    # row 0: jumps 0.75 * 3, g below 2 by 1 -> 100, h on target
    # row 1: no jump, g above 6 by 1 -> 100, h off by 0.5 -> 50
    assert phi == pytest.approx([10 + 2.25 + 100.0, 20 + 100.0 + 50.0], rel=1e-14)


def test_failed_candidates_are_inf_or_the_fail_value():
    lay = PenaltyLayout(["c"], [slice(0, 1)], np.array([0.0]), np.array([1.0]), np.array([np.nan]),
                        np.array([False]), 1.0, 10.0)
    assert lay(np.array([1.0, np.nan, 2.0]), np.array([[0.5], [0.5], [np.nan]])).tolist() == [1.0, np.inf, np.inf]
    assert lay(np.array([np.nan]), np.array([[0.5]]), fail_value=1e12)[0] == 1e12


def test_negative_scaler_swaps_the_bounds():
    lo, hi, eq = scaled_bounds(dict(lower=1.0, upper=3.0, equals=None, total_scaler=-2.0, total_adder=1.0), 1)
    assert lo[0] == -8.0 and hi[0] == -4.0 and eq is None


@pytest.mark.parametrize("source,links,expected", [
    ("p0.continuity.control_jumps:alpha", (), True),
    ("traj.rocket.continuity.control_jumps:throttle", (), True),
    ("linkage.a__b:alpha", ("a__b:alpha",), True),
    ("linkage.a__b:m", ("a__b:alpha",), False),  # a state linkage
    ("p0.continuity.defects:x", (), False),
    ("p0.final:x", (), False),
    ("otherlinkage.a__b:alpha", ("a__b:alpha",), False),
])
def test_control_continuity_rule(source, links, expected):
    assert is_control_continuity(source, links) is expected


def test_driver_and_transcription_penalty_are_the_same_function():
    p, traj = brachistochrone("single", nseg=2, nc=3, two_phases=True, driver=False)
    p.driver = AIDEADriver(max_evals=100, progress=False, penalty_weight=50.0, continuity_weight=2.0)
    p.setup()
    set_guess(p, traj, initial_guess(traj, 6, nseg=2))
    p.final_setup()
    d = p.driver
    lower, upper = d._bounds()
    d._prepare_responses()
    d._batch_system = d._find_batch_evaluator()
    d._use_batch = True
    from mdo.parallel import SerialExecutor
    d._executor = SerialExecutor()
    # the control linkage and both phases' control jumps are the w_alpha terms, nothing else
    cont = {name for name, s in zip(d.penalty.names, d.penalty.slices) if d.penalty.continuity[s].all()}
    assert cont == {"linkage.p0__p1:theta", "p0.continuity.control_jumps:theta", "p1.continuity.control_jumps:theta"}
    rng = np.random.default_rng(0)
    x = lower + rng.random((5, lower.size)) * (upper - lower)
    rows = d._fitness(x)
    phi_driver = d.penalty(rows[:, 0], rows[:, 1:])
    dv = {name: x[:, s] / d._designvars[name]["total_scaler"] if d._designvars[name]["total_scaler"] is not None
          else x[:, s] for name, s in d._layout}
    phi_traj = traj.penalty(dv, w_alpha=2.0, w_beta=50.0)
    finite = np.isfinite(phi_driver)
    assert finite.any()
    assert phi_traj[finite] == pytest.approx(phi_driver[finite], rel=1e-12)
    # and the continuity weight alone moves the fitness by w_alpha * sum|jumps|
    jumps = np.zeros(5)
    for name in cont:
        s = d.penalty.slices[d.penalty.names.index(name)]
        jumps += np.abs(rows[:, 1:][:, s]).sum(axis=1)
    phi_a0 = traj.penalty(dv, w_alpha=0.0, w_beta=50.0)
    assert (phi_traj - phi_a0)[finite] == pytest.approx(2.0 * jumps[finite], rel=1e-10)


def test_continuity_rule_of_a_trajectory_inside_a_larger_model():
    from test_aidea_driver_model import nested_problem

    p, traj = nested_problem()
    p.final_setup()
    rule = continuity_rule(p.model)
    flags = {name: rule(name, meta) for name, meta in p.model.get_constraints().items()}
    assert flags["traj.p0.continuity.control_jumps:theta"] and flags["traj.linkage.p0__p1:theta"]
    assert not flags["traj.p1.final:x"]


def test_layout_from_plain_bounds():
    lay = PenaltyLayout.from_bounds(lower=[25.0, -np.inf, 0.0], upper=[np.inf, np.inf, 1.0],
                                    equals=[np.nan, 40.0, np.nan], continuity=[False, False, True],
                                    w_alpha=7.0, w_beta=100.0)
    # 25 - 20 = 5 below, |41 - 40| = 1 off, 1.5 - 1 = 0.5 above (a w_alpha element)
    assert lay(np.array([1.0]), np.array([[20.0, 41.0, 1.5]]))[0] == pytest.approx(1 + 500 + 100 + 3.5)
