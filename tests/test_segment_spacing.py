"""mdo.transcription.timing.SegmentSpacingComp: the segment durations as fixed fractions of the phase
(dymos's fixed segment spacing), checked against the rule written out and by check_partials."""
from __future__ import annotations

import numpy as np
import openmdao.api as om
import pytest

from mdo.transcription.timing import SegmentSpacingComp


def _problem(n, fractions=None):
    p = om.Problem(reports=False)
    p.model.add_subsystem("s", SegmentSpacingComp(num_segments=n, fractions=fractions), promotes=["*"])
    p.setup(force_alloc_complex=True)
    return p


@pytest.mark.parametrize("fractions", [None, [1.0, 2.0, 3.0, 4.0]])
def test_spacing_is_zero_exactly_on_the_fractions_and_its_partials_are_exact(fractions):
    n = 4
    f = np.ones(n) / n if fractions is None else np.asarray(fractions) / np.sum(fractions)
    p = _problem(n, fractions)
    p.set_val("t_duration", 320.0 * f)
    p.run_model()
    np.testing.assert_allclose(p.get_val("spacing"), 0.0, atol=1e-12)
    t = np.array([10.0, 12.0, 7.0, 30.0])
    p.set_val("t_duration", t)
    p.run_model()
    # d_k = n (f_0 t_{k+1} - f_{k+1} t_0): for equal fractions t_{k+1} - t_0
    np.testing.assert_allclose(p.get_val("spacing"), n * (f[0] * t[1:] - f[1:] * t[0]), rtol=1e-14)
    if fractions is None:
        np.testing.assert_allclose(p.get_val("spacing"), t[1:] - t[0], rtol=1e-14)
    data = p.check_partials(method="cs", out_stream=None)
    for comp in data.values():
        for key, d in comp.items():
            assert d["abs error"].forward < 1e-12, key


def test_bad_fractions_are_rejected():
    with pytest.raises(ValueError, match="positive"):
        _problem(3, [1.0, -1.0, 1.0])
    with pytest.raises(ValueError, match="3 positive"):
        _problem(3, [1.0, 1.0])


def test_a_phase_with_fixed_spacing_keeps_its_segments_in_those_shares_in_the_nlp_and_in_batch():
    """Phase.set_segment_spacing: the NLP (SLSQP) ends with the durations in the given shares, the batch
    evaluation computes the same constraint as run_model, and set_linear_guess starts on them."""
    from brachistochrone_ode import BrachistochroneODE
    from mdo.transcription.guess import set_linear_guess
    from mdo.transcription.phase import Phase
    from mdo.transcription.trajectory import Trajectory

    ph = Phase(BrachistochroneODE, num_segments=3, num_control_nodes=3, steps_per_segment=8, method="rk4",
               num_path_points=3, control_interp="linear")
    for s in ("x", "y", "v"):
        ph.add_state(s, fix_initial=True, ref=10)
    ph.add_control("theta", lower=0.01, upper=3.1)
    ph.set_segment_duration_bounds(0.05, 2.0)
    ph.add_parameter("g", 9.80665, units="m/s**2")
    ph.add_boundary_constraint("x", loc="final", equals=10.0, ref=10)
    ph.add_boundary_constraint("y", loc="final", equals=5.0, ref=10)
    ph.set_segment_spacing([1.0, 2.0, 1.0])
    traj = Trajectory()
    traj.add_phase("p0", ph)
    traj.set_objective(time_weight=1.0)
    p = om.Problem(model=traj, reports=False)
    p.driver = om.ScipyOptimizeDriver(optimizer="SLSQP", tol=1e-10, disp=False)
    p.setup()
    set_linear_guess(p, traj, "p0", 2.0, {"x": ((0.0, 10.0), "m"), "y": ((10.0, 5.0), "m"), "v": ((0.0, 9.9), "m/s")},
                     {"theta": ((0.1, 1.8), "rad")})
    np.testing.assert_allclose(p.get_val("p0.design.t_duration"), [0.5, 1.0, 0.5], rtol=1e-15)
    p.run_driver()
    assert p.driver.result.success
    t = p.get_val("p0.design.t_duration")
    np.testing.assert_allclose(t / t.sum(), [0.25, 0.5, 0.25], rtol=1e-10)
    assert t.sum() == pytest.approx(1.8016, abs=2e-3)  # the cycloid's time
    dv = {"p0.design.t_duration": np.array([[0.3, 0.5, 0.2], [0.25, 0.5, 0.25]])}
    out, _ = traj.batch.evaluate_sources(dv)
    for k in range(2):
        p.set_val("p0.design.t_duration", dv["p0.design.t_duration"][k])
        p.run_model()
        np.testing.assert_allclose(out["p0.segment_spacing.spacing"][k], p.get_val("p0.segment_spacing.spacing"),
                                   rtol=1e-14, atol=1e-15)
    with pytest.raises(Exception, match="give 'equal' or 3 positive fractions"):
        ph.set_segment_spacing([1.0, 0.0, 1.0])
