"""The trajectory's algebraic outputs (mdo.transcription.formulas) are one rule for the components and
the batch path: for random candidates, the batch path's defects, control jumps, linkage, objective,
path times and unflown time equal run_model's, and both equal the definitions written out here."""
import numpy as np
import pytest

from mdo.transcription.formulas import control_jumps, objective, path_times, state_defects
from mdo.transcription.trajectory import Trajectory
from test_time_options import _phase, _problem


def _two_phases(mode):
    traj = Trajectory(transcription=mode)
    traj.add_phase("p0", _phase(nseg=3))
    traj.add_phase("p1", _phase(nseg=2, first=False))
    traj.link_phases(phases=["p0", "p1"])  # the states and the continuous control u
    traj.set_objective("p1", "x", loc="final", scale=-2.0, offset=0.25, time_weight=0.75)
    return traj


@pytest.mark.parametrize("mode", ["multiple", "single"])
def test_batch_and_components_compute_the_same_rules(mode):
    traj = _two_phases(mode)
    p = _problem(traj)
    p.run_model()
    dvs = p.driver.get_design_var_values(driver_scaling=False)
    rng = np.random.default_rng(12)
    n = 4
    batch = {k: np.asarray(v, dtype=float).ravel()[None] + rng.uniform(-0.2, 0.2, (n, np.size(v)))
             for k, v in dvs.items()}
    for pn in traj.phases:
        batch[f"{pn}.design.t_duration"] = rng.uniform(0.6, 1.4, (n, traj.phases[pn].numerics.nseg))
    out, bad = traj.batch.evaluate_sources(batch)
    assert not bad.any()
    names = ["objective.J", "linkage.*"]
    for pn in traj.phases:
        names += [f"{pn}.continuity.*", f"{pn}.propagate.path:time_phase", f"{pn}.propagate.t_unflown"]
    keys = [k for k in out if any(k == m or (m.endswith("*") and k.startswith(m[:-1])) for m in names)]
    assert {"linkage.p0__p1:u", "objective.J"} <= set(keys)
    assert ("linkage.p0__p1:x" in keys) == (mode == "multiple")  # single shooting chains the states
    assert any(".control_jumps:" in k for k in keys)
    assert any(".defects:" in k for k in keys) == (mode == "multiple")
    meta = p.model.get_design_vars(recurse=True, use_prom_ivc=True)
    for i in range(n):
        for k, v in batch.items():
            idx = meta[k]["indices"]
            full = np.array(p.get_val(k), dtype=float)
            if idx is None:
                full[...] = v[i].reshape(full.shape)
            else:
                full.flat[idx.flat()] = v[i]
            p.set_val(k, full)
        p.run_model()
        for k in keys:
            np.testing.assert_allclose(out[k][i].ravel(), p.get_val(k).ravel(), rtol=1e-12, atol=1e-14,
                                       err_msg=k)
        # the definitions, written out
        dts = [p.get_val(f"{pn}.design.t_duration") for pn in traj.phases]
        J = 0.25 - 2.0 * p.get_val("p1.propagate.x_final:x")[-1] + 0.75 * sum(d.sum() for d in dts)
        assert p.get_val("objective.J")[0] == pytest.approx(J, rel=1e-14)
        u = p.get_val("p0.design.controls:u")
        np.testing.assert_array_equal(p.get_val("p0.continuity.control_jumps:u"), u[1:, 0] - u[:-1, -1])
        if mode == "multiple":
            xf, x0 = p.get_val("p0.propagate.x_final:v"), p.get_val("p0.design.states:v")
            np.testing.assert_allclose(out["p0.continuity.defects:v"][i], xf[:-1] - x0[1:], rtol=1e-12, atol=1e-14)
        t0 = np.concatenate([[0.0], np.cumsum(dts[0])[:-1]])
        np.testing.assert_allclose(out["p0.propagate.path:time_phase"][i],
                                   (t0[:, None] + traj.phases["p0"].numerics.path_tau * dts[0][:, None]).ravel(),
                                   rtol=1e-15)
        # a control link: the later phase's first node minus the earlier phase's last
        u1 = p.get_val("p1.design.controls:u")
        np.testing.assert_array_equal(p.get_val("linkage.p0__p1:u"), [u1[0, 0] - u[-1, -1]])
        np.testing.assert_array_equal(out["linkage.p0__p1:u"][i], [u1[0, 0] - u[-1, -1]])


def test_the_rules_take_leading_candidate_axes():
    rng = np.random.default_rng(5)
    xf, x0 = rng.normal(size=(2, 4, 3))
    np.testing.assert_array_equal(state_defects(xf, x0)[1], xf[1, :-1] - x0[1, 1:])
    u = rng.normal(size=(2, 4, 3))
    np.testing.assert_array_equal(control_jumps(u)[1], [u[1, k + 1, 0] - u[1, k, -1] for k in range(3)])
    dt = rng.uniform(1, 2, (2, 3))
    tau = np.array([0.0, 0.5, 1.0])
    t = path_times(dt, tau).reshape(2, 3, 3)
    np.testing.assert_allclose(t[1, 2], dt[1, :2].sum() + tau * dt[1, 2], rtol=1e-15)
    np.testing.assert_allclose(objective(np.array([1.0, 2.0]), [dt], 3.0, 0.5, 2.0),
                               0.5 + 3.0 * np.array([1.0, 2.0]) + 2.0 * dt.sum(axis=1), rtol=1e-15)
    assert objective(None, [dt[0]], time_weight=1.0) == pytest.approx(dt[0].sum())
