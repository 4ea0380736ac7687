"""The batch evaluator propagates a phase once per distinct candidate (batch._distinct_lanes): a gradient
stencil's candidates that differ only in a later phase fly the earlier one alike. Checked against each
candidate evaluated alone, bit for bit, on the ascent's AIDEA problem and on a phase with a parameter
that is a design variable."""
from __future__ import annotations

import numpy as np
import openmdao.api as om
import pytest

from mdo.optimize.local_search import fd_points
from mdo.transcription.guess import set_guess

def _design_matrix(prob):
    """Design variable names, sizes, values and bounds, in model units (as evaluate_design_batch takes them)."""
    dvs = prob.model.get_design_vars(recurse=True, use_prom_ivc=True)
    vals = prob.driver.get_design_var_values(driver_scaling=False)
    names = list(dvs)
    sizes = [np.size(vals[k]) for k in names]

    def unscaled(k, side):
        meta, s = dvs[k], sizes[names.index(k)]
        scaler = 1.0 if meta["scaler"] is None else meta["scaler"]
        adder = 0.0 if meta["adder"] is None else meta["adder"]
        return np.broadcast_to(np.ravel(meta[side]) / scaler - adder, (s,))

    x = np.concatenate([np.ravel(vals[k]).astype(float) for k in names])
    lo = np.concatenate([unscaled(k, "lower") for k in names])
    hi = np.concatenate([unscaled(k, "upper") for k in names])
    return names, sizes, np.clip(x, lo, hi), lo, hi


def _as_dv(names, sizes, rows):
    out, i = {}, 0
    for k, s in zip(names, sizes):
        out[k] = rows[:, i:i + s]
        i += s
    return out


def _spy_lanes(monkeypatch, traj):
    """{phase: [lanes propagated per call]}"""
    seen = {}
    for tr in {id(ph.transcription): ph.transcription for ph in traj.phases.values()}.values():
        original = tr.batch_propagate

        def spy(N, inp, name, lanes, *args, _orig=original):
            seen.setdefault(name, []).append(len(lanes))
            return _orig(N, inp, name, lanes, *args)

        monkeypatch.setattr(tr, "batch_propagate", spy)
    return seen


def _assert_each_lane_as_alone(traj, names, sizes, rows, batch):
    for i in range(len(rows)):
        alone = traj.evaluate_design_batch(_as_dv(names, sizes, rows[i:i + 1]))
        for k, v in batch.items():
            np.testing.assert_array_equal(v[i:i + 1], alone[k], err_msg=f"lane {i}, {k}")


def test_a_stencil_on_the_ascent_propagates_the_first_phase_once_per_distinct_candidate(monkeypatch):
    from disciplines import ascent as A
    from mdo.optimize.driver import AIDEADriver
    from mdo.study.strategies import aidea_problem
    from mdo.transcription.heuristic import heuristic_guess

    prob, traj = aidea_problem(A.study(), AIDEADriver(max_evals=100, seed=0, progress=False))
    set_guess(prob, traj, heuristic_guess(traj, A.heuristic_laws(), A.INITIAL).guess)
    prob.final_setup()
    names, sizes, x, lo, hi = _design_matrix(prob)
    pts, _, _ = fd_points(x, lo, hi)
    rows = np.vstack([np.clip(pts, lo, hi), pts[:2]])  # the stencil, and two of its points again
    seen = _spy_lanes(monkeypatch, traj)
    batch = traj.evaluate_design_batch(_as_dv(names, sizes, rows))
    # the candidates distinct in the air-breathing phase's own variables (the rocket phase's start from
    # its end, so there every distinct candidate counts)
    first = np.concatenate([np.full(s, k.split(".")[0] == "airbreathing") for k, s in zip(names, sizes)])
    assert first.any() and not first.all()
    n_first = len(np.unique(rows[:, first], axis=0))
    assert seen["airbreathing"] == [n_first]
    assert seen["rocket"] == [len(np.unique(rows, axis=0))]
    assert n_first < len(rows) / 2  # the rocket phase has most of the variables
    # every candidate gets the bits it gets alone
    _assert_each_lane_as_alone(traj, names, sizes, rows[::9], {k: v[::9] for k, v in batch.items()})
    _assert_each_lane_as_alone(traj, names, sizes, rows[-4:], {k: v[-4:] for k, v in batch.items()})


class _Push(om.ExplicitComponent):
    """x' = v, v' = k u with k an input per node (a dynamic parameter: one value per candidate in a batch)."""

    def initialize(self):
        self.options.declare("num_nodes", types=int)

    def setup(self):
        nn = self.options["num_nodes"]
        ar = np.arange(nn)
        for name in ("v", "u", "k"):
            self.add_input(name, shape=(nn,))
        self.add_output("xdot", shape=(nn,), tags=["dymos.state_rate_source:x"])
        self.add_output("vdot", shape=(nn,), tags=["dymos.state_rate_source:v"])
        self.declare_partials("xdot", "v", rows=ar, cols=ar, val=1.0)
        self.declare_partials("vdot", ["u", "k"], rows=ar, cols=ar)

    def compute(self, inputs, outputs):
        outputs["xdot"] = inputs["v"]
        outputs["vdot"] = inputs["k"] * inputs["u"]

    def compute_partials(self, inputs, partials):
        partials["vdot", "u"] = inputs["k"]
        partials["vdot", "k"] = inputs["u"]


def test_candidates_that_differ_only_in_a_dynamic_parameter_are_not_merged(monkeypatch):
    from mdo.transcription.phase import Phase
    from mdo.transcription.trajectory import Trajectory

    traj = Trajectory(transcription="single")
    ph = Phase(_Push, num_segments=2, num_control_nodes=3, steps_per_segment=4)
    ph.add_state("x", fix_initial=True)
    ph.add_state("v", fix_initial=True)
    ph.add_control("u", lower=-1.0, upper=1.0, val=0.5)
    ph.set_segment_duration_bounds(0.1, 2.0)
    ph.add_parameter("k", 1.0, opt=True, lower=0.5, upper=2.0)
    ph.add_boundary_constraint("x", loc="final", equals=1.0)
    traj.add_phase("p", ph)
    traj.set_objective(time_weight=1.0)
    p = om.Problem(model=traj, reports=False)
    p.driver = om.ScipyOptimizeDriver()
    p.setup()
    p.final_setup()
    assert ph.spec.params[0].dynamic
    names, sizes, x, lo, hi = _design_matrix(p)
    g = [i for i, k in enumerate(names) if k.endswith("parameters:k")]
    assert len(g) == 1
    col = sum(sizes[:g[0]])
    rows = np.repeat(x[None], 5, axis=0)
    rows[1:3, col] = [0.7, 1.6]  # two other values of k; rows 0, 3 and 4 are the same candidate
    seen = _spy_lanes(monkeypatch, traj)
    batch = traj.evaluate_design_batch(_as_dv(names, sizes, rows))
    assert seen["p"] == [3]  # one parameter group, three distinct candidates
    final = batch["p.final:x"][:, 0]
    assert len(set(final[:3])) == 3 and final[0] == final[3] == final[4]
    _assert_each_lane_as_alone(traj, names, sizes, rows, batch)


@pytest.mark.parametrize("n", [1, 4])
def test_all_distinct_candidates_go_through_unchanged(monkeypatch, n):
    from disciplines import ascent as A
    from mdo.optimize.driver import AIDEADriver
    from mdo.study.strategies import aidea_problem
    from mdo.transcription.heuristic import heuristic_guess

    prob, traj = aidea_problem(A.study(), AIDEADriver(max_evals=100, seed=0, progress=False))
    set_guess(prob, traj, heuristic_guess(traj, A.heuristic_laws(), A.INITIAL).guess)
    prob.final_setup()
    names, sizes, x, lo, hi = _design_matrix(prob)
    rng = np.random.default_rng(3)
    rows = np.clip(x[None] * (1 + 0.01 * rng.standard_normal((n, x.size))), lo, hi)
    seen = _spy_lanes(monkeypatch, traj)
    batch = traj.evaluate_design_batch(_as_dv(names, sizes, rows))
    assert seen == {"airbreathing": [n], "rocket": [n]}
    _assert_each_lane_as_alone(traj, names, sizes, rows, batch)
