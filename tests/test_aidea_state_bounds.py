"""AIDEA's single-shooting problem holds the phases' state bounds (strategies.bound_states): along the path, or at
the segment initial states for a bound the study holds there only (the paper's reading of the phase-1 speed)."""
from pathlib import Path

import numpy as np
import pytest

from mdo.study.schema import load
from mdo.study.strategies import aidea_problem

REPO = Path(__file__).resolve().parents[1]


def _problem(name):
    from mdo.optimize.driver import AIDEADriver

    study = load(REPO / "studies" / name)
    drv = AIDEADriver(preset="maddock2018", max_evals=100, seed=0, progress=False)
    prob, traj = aidea_problem(study, drv)
    prob.final_setup()
    return study, prob, traj


@pytest.mark.parametrize("name", ["ssto_ascent.yaml", "ssto_ascent_paper.yaml"])
def test_every_bounded_state_is_a_constraint_where_the_study_holds_it(name):
    study, prob, traj = _problem(name)
    cons = prob.model.get_constraints(recurse=True, use_prom_ivc=True)
    starts_only = set(study.certification.bounds_at_segment_starts_only)
    assert starts_only == ({"airbreathing.v"} if "paper" in name else set())
    for k, (pn, ph) in enumerate(traj.phases.items()):
        nseg, npath = ph.spec.num_segments, ph.spec.num_path_points
        for s in ph.spec.states:
            meta = cons[f"{pn}.state_bounds:{s.name}"]
            at_starts = f"{pn}.{s.name}" in starts_only
            where = "states" if at_starts else "path:states"
            assert meta["source"].endswith(f"{pn}.propagate.{where}:{s.name}")
            n = nseg if at_starts else nseg * npath
            first = 1 if (k == 0 and s.fix_initial) else 0
            assert list(meta["indices"].flat()) == list(range(first, n))
            assert meta["lower"] == pytest.approx(s.lower) and meta["upper"] == pytest.approx(s.upper)
            assert meta["ref"] == pytest.approx(s.ref)
    # the study's own path constraints are still there, next to the bounds
    assert any(c.endswith("path:h") for c in cons)


def test_bounds_read_the_flown_states_in_batch_and_in_run_model_and_grade_looping_trajectories():
    """Random points of the box: the batch evaluator's state-bound values equal run_model's path states at the
    constraint's indices; and the box holds trajectories that leave the bounds (v < 200 m/s or |gamma| > 90 deg
    in the rocket phase), which the rule now grades."""
    study, prob, traj = _problem("ssto_ascent.yaml")
    dvs = prob.model.get_design_vars(recurse=True, use_prom_ivc=True)
    rng = np.random.default_rng(3)
    n = 12
    dv = {}
    for name, meta in dvs.items():
        lo = np.broadcast_to(np.asarray(meta["lower"], float), (meta["size"],))
        hi = np.broadcast_to(np.asarray(meta["upper"], float), (meta["size"],))
        dv[name] = lo + rng.random((n, meta["size"])) * (hi - lo)
    out = traj.evaluate_design_batch(dv)
    cons = prob.model.get_constraints(recurse=True, use_prom_ivc=True)
    viol_rocket = np.zeros(n)
    for i in (0, 5):
        for name, v in dv.items():
            prob.set_val(name, v[i].reshape(np.shape(prob.get_val(name))))
        prob.run_model()
        for pn, ph in traj.phases.items():
            for s in ph.spec.states:
                alias = f"{pn}.state_bounds:{s.name}"
                idx = cons[alias]["indices"].flat()
                path = np.ravel(prob.get_val(f"{pn}.propagate.path:states:{s.name}"))[idx]
                np.testing.assert_allclose(out[alias][i], path, rtol=1e-10, atol=1e-9, err_msg=alias)
    for s in ("v", "gamma"):
        st = next(x for x in traj.phases["rocket"].spec.states if x.name == s)
        val = np.asarray(out[f"rocket.state_bounds:{s}"])
        viol_rocket += (np.maximum(st.lower - val, 0) + np.maximum(val - st.upper, 0)).sum(axis=1)
    assert np.count_nonzero(viol_rocket > 0) >= 2, viol_rocket


def _random_rocket_speeds(study, n=24, seed=3):
    """Min over the rocket phase's path of v, and its time not flown, for n uniform points of AIDEA's box."""
    from mdo.study.build import build_problem

    prob, traj = build_problem(study, "single", driver=False)
    dvs = prob.model.get_design_vars(recurse=True, use_prom_ivc=True)
    rng = np.random.default_rng(seed)
    dv = {}
    for name, meta in dvs.items():
        lo = np.broadcast_to(np.asarray(meta["lower"], float), (meta["size"],))
        hi = np.broadcast_to(np.asarray(meta["upper"], float), (meta["size"],))
        dv[name] = lo + rng.random((n, meta["size"])) * (hi - lo)
    prob.final_setup()
    vals, bad = traj.batch.evaluate_sources(dv, n)
    assert not np.any(bad)
    return (np.asarray(vals["rocket.propagate.path:states:v"]).reshape(n, -1).min(axis=1),
            np.asarray(vals["rocket.propagate.t_unflown"]).reshape(n, -1).sum(axis=1))


def test_the_ascent_stops_a_trajectory_before_its_speed_goes_through_zero(tmp_path):
    """The study's validity v >= 1 m/s (the point-mass equations divide by v): uniform points of the box whose
    rocket phase would fly through v = 0 -- and on at v < 0, with meaningless flight-path angles -- are stopped
    there instead, and graded by the time they did not fly. The same points without the entry do go below."""
    study = load(REPO / "studies" / "ssto_ascent.yaml")
    for ph in study.phases.values():
        v = next(c for c in ph.validity if c.name == "v")
        assert v.lower == pytest.approx(1.0) and v.upper is None
    vmin, unflown = _random_rocket_speeds(study)
    text = (REPO / "studies" / "ssto_ascent.yaml").read_text()
    assert text.count("      v: {lower: 1 m/s}\n") == 2
    (tmp_path / "no_v.yaml").write_text(text.replace("      v: {lower: 1 m/s}\n", ""))
    vmin_free, _ = _random_rocket_speeds(load(tmp_path / "no_v.yaml"))
    assert np.any(vmin_free < 0.0), vmin_free  # the points that the rule stops
    assert np.all(vmin >= 1.0), vmin
    below = vmin_free < 1.0
    assert np.all(unflown[below] > 0.0), unflown[below]
