"""The lane layout (mdo.transcription.layout): each named block of z and y is where the propagation
puts that variable, checked against the single-shooting chain (PhaseNumerics.propagate_chain, which
returns its arrays by state and segment, not through the layout) and against the component's outputs."""
import numpy as np
import pytest

from mdo.transcription.guess import set_guess, single_to_multiple
from test_transcription import _dip_guess, _dip_problem


@pytest.mark.parametrize("mode", ["multiple", "single"])
def test_every_named_block_holds_that_variable(mode):
    p, traj = _dip_problem("intervals", mode=mode, extra=True, driver=False)
    g = _dip_guess()
    set_guess(p, traj, single_to_multiple(traj, g) if mode == "multiple" else g)
    p.run_model()
    ph = traj.phases["p0"]
    N, spec = ph.numerics, ph.spec
    single = mode == "single"
    tr = ph.transcription
    assert tr.name == mode
    L = N.layout(tr)
    nseg, P = N.nseg, N.npath
    assert N.npeak == 3  # y, the ODE output and the control: every kind of peak has its block
    pv = N.param_values()
    U = np.stack([np.asarray(g["phases"]["p0"]["controls"][c.name], dtype=float) for c in spec.controls])
    DT = np.asarray(g["phases"]["p0"]["t_duration"], dtype=float)
    xinit = np.array([[g["initial"][s.name]] for s in spec.states])
    X0, XF, XP, UP, PK, FR = N.propagate_chain(xinit, U[:, None], DT[None], pv, peaks=True, flown=True)
    want = {}
    for i, s in enumerate(spec.states):
        want[f"x_final:{s.name}"] = XF[:, i, 0]
        want[f"path:states:{s.name}"] = XP[:, i, :, 0]
        if single:
            want[f"states:{s.name}"] = X0[:, i, 0]
    for j, c in enumerate(spec.controls):
        want[f"path:controls:{c.name}"] = UP[:, j, :, 0]
    for k, pk in enumerate(N.peaks):
        want[pk.output] = PK[:, k, :, 0]
    assert set(L.y) == set(want)
    # the inputs by name: the chain's own segment starts in multiple shooting
    values = {"t_duration": DT, **{f"controls:{c.name}": U[j] for j, c in enumerate(spec.controls)}}
    for i, s in enumerate(spec.states):
        values[f"initial_states:{s.name}" if single else f"states:{s.name}"] = \
            X0[:1, i, 0] if single else X0[:, i, 0]
    assert set(L.z) == set(values)
    z = L.pack(values)
    y = tr.evaluate(N, z, pv, np.cumsum(DT) - DT)
    lanes = 1 if single else nseg
    assert z.shape == (lanes, L.nz) and y.shape == (lanes, L.ny)
    got = {name: y[:, idx] for name, (idx, _) in L.y.items()}
    flown = y[:, L.flown].ravel()
    for name, v in want.items():
        np.testing.assert_allclose(got[name].ravel(), v.ravel(), rtol=1e-12, atol=1e-12, err_msg=name)
        # and the component's output of that name is that block
        np.testing.assert_allclose(p.get_val(f"p0.propagate.{name}").ravel(), v.ravel(), rtol=1e-12,
                                   atol=1e-12, err_msg=name)
    np.testing.assert_array_equal(flown, FR[:, 0])
    # the scales follow the same blocks
    sc = L.z_scale(spec)
    for s in spec.states:
        assert np.all(sc[L.z[f"initial_states:{s.name}" if single else f"states:{s.name}"][0]] == s.ref)
    assert np.all(sc[L.z["t_duration"][0]] == spec.duration_ref)
    assert L.z["t_duration"][0].size == (nseg if single else 1)
    assert L.y[f"path:states:{spec.states[0].name}"][0].size == (nseg * P if single else P)
