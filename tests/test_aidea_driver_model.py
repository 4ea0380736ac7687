"""AIDEADriver on a Trajectory inside a larger model: batch evaluator found, first guesses per cluster, x0."""
import numpy as np
import openmdao.api as om
import pytest

from brachistochrone_ode import BrachistochroneODE, initial_guess
from mdo.errors import InputError
from mdo.optimize.driver import AIDEADriver
from mdo.transcription.guess import get_guess, set_guess, single_to_multiple


def two_phase_trajectory(nseg=2, nc=3, steps=8):
    from mdo.transcription.phase import Phase
    from mdo.transcription.trajectory import Trajectory

    traj = Trajectory(transcription="single")
    for name, first in (("p0", True), ("p1", False)):
        ph = Phase(BrachistochroneODE, {}, num_segments=nseg, num_control_nodes=nc, steps_per_segment=steps,
                   method="rk4", num_path_points=3, control_interp="pchip")
        ph.add_state("x", fix_initial=first, ref=10, upper=20.0)
        ph.add_state("y", fix_initial=first, ref=10)
        ph.add_state("v", fix_initial=first, ref=10)
        ph.add_control("theta", lower=0.01, upper=np.pi * 0.99, ref=1)
        ph.set_duration_bounds(0.05, 2.0, ref=1)
        ph.add_parameter("g", 9.80665, units="m/s**2", opt=False)
        traj.add_phase(name, ph)
    traj.link_phases("p0", "p1")
    ph = traj.phases["p1"]
    ph.add_boundary_constraint("x", loc="final", equals=10.0, ref=10)
    ph.add_boundary_constraint("y", loc="final", equals=5.0, ref=10)
    ph.add_path_constraint("check", upper=100.0, ref=10.0)
    traj.set_objective(time_weight=1.0)
    return traj


def nested_problem(outer_constraint=False, **driver_opts):
    """The trajectory as subsystem 'traj' of a model that also holds components of its own."""
    p = om.Problem(reports=False)
    p.model.add_subsystem("other", om.ExecComp("z = 3 * w"))
    traj = p.model.add_subsystem("traj", two_phase_trajectory())
    if outer_constraint:
        p.model.add_subsystem("post", om.ExecComp("tt = 2 * J"))
        p.model.connect("traj.objective.J", "post.J")
        p.model.add_constraint("post.tt", upper=100.0)
    if driver_opts:
        p.driver = AIDEADriver(progress=False, **driver_opts)
    p.setup()
    set_guess(p, traj, initial_guess(traj, 1, nseg=2))
    return p, traj


def spy(traj):
    calls = []
    orig = traj.evaluate_design_batch

    def wrapped(dv):
        calls.append({k: np.array(v) for k, v in dv.items()})
        return orig(dv)

    traj.evaluate_design_batch = wrapped
    return calls


def test_batch_evaluator_found_inside_a_larger_model():
    p, traj = nested_problem(max_evals=1500, seed=2)
    calls = spy(traj)
    p.run_driver()
    d = p.driver
    assert d._batch_system is traj
    assert sum(len(next(iter(c.values()))) for c in calls) == d.aidea_result.nfev == 1500
    sizes = [len(next(iter(c.values()))) for c in calls]
    # generations of 20, local-search stencils of 2 D = 32, line-search points, the budget's remainder last
    assert 20 in sizes and 32 in sizes and set(sizes[:-1]) <= {1, 20, 32}
    # the final point is in the model and its penalised value is the best one
    assert np.isfinite(d.aidea_result.fun)
    assert p.get_val("traj.objective.J")[0] > 1.79  # above the cycloid's optimum time


def test_a_response_outside_the_trajectory_means_point_by_point():
    p, traj = nested_problem(outer_constraint=True, max_evals=150, seed=2)
    calls = spy(traj)
    p.run_driver()
    assert p.driver._batch_system is None and calls == []
    assert p.driver.aidea_result.nfev == 150
    with pytest.raises(InputError) as err:
        q, _ = nested_problem(outer_constraint=True, max_evals=150, seed=2, batch=True)
        q.run_driver()
    assert err.value.key == "batch"


def test_cluster_guesses_are_first_guesses_of_the_trajectory():
    p, traj = nested_problem(max_evals=1500, seed=2)
    p.run_driver()
    pairs = p.driver.cluster_guesses(n=3)
    assert 1 <= len(pairs) <= 3
    assert [c["rank"] for c, _ in pairs] == list(range(1, len(pairs) + 1))
    for cluster, guess in pairs:
        for pn in ("p0", "p1"):
            theta = np.asarray(cluster["design_vars"][f"traj.{pn}.design.controls:theta"]).ravel()
            assert np.array_equal(guess["phases"][pn]["controls"]["theta"].ravel(), theta)
            dt = np.asarray(cluster["design_vars"][f"traj.{pn}.design.t_duration"]).ravel()
            assert np.array_equal(guess["phases"][pn]["t_duration"], dt)
        # the guess's segment states are the propagation's: the exact single -> multiple mapping agrees
        ms = single_to_multiple(traj, guess)
        for pn in ("p0", "p1"):
            for s in ("x", "y", "v"):
                np.testing.assert_allclose(ms["phases"][pn]["states"][s], guess["phases"][pn]["states"][s],
                                           rtol=1e-12, atol=1e-12)
    # the model is left at the last cluster's point
    last = get_guess(p, traj)
    assert np.array_equal(last["phases"]["p1"]["t_duration"], pairs[-1][1]["phases"]["p1"]["t_duration"])
    with pytest.raises(InputError):
        p.driver.cluster_guesses(n=-1)


def test_initial_points_start_the_first_population():
    p, traj = nested_problem(max_evals=200, seed=2, include_model_point=True)
    p.final_setup()
    x_model = {k: np.array(v).ravel() for k, v in p.driver.get_design_var_values(driver_scaling=False).items()}
    second = {k: v * 1.05 for k, v in x_model.items()}
    second["traj.p0.design.t_duration"] = np.array([0.4, 0.4])
    p.driver.options["initial_population"] = [second]
    calls = spy(traj)
    p.run_driver()
    first = calls[0]
    for k, v in x_model.items():
        np.testing.assert_allclose(first[k][0], v, rtol=1e-15)
        np.testing.assert_allclose(first[k][1], second[k], rtol=1e-15)
    q, _ = nested_problem(max_evals=200, seed=2, initial_population=[{"no_such_var": 1.0}])
    with pytest.raises(InputError) as err:
        q.run_driver()
    assert err.value.key == "initial_population[0]"
