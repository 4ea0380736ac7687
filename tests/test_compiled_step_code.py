"""The compiled forms of per-step code in the propagation give the numpy forms' results, bit for bit.

- the Runge-Kutta combination x + sum_j (a_ij h) k_j of the stage inputs and the step update
  (mdo.propagation.rk), with lanes stopped at the domain's edge;
- the propagator's step test (mdo.propagation.rk._outside): rates finite, states and ODE outputs inside the
  phase's validity checks (mdo.transcription.validity.domain_test);
- the engine's usual-case domain test (disciplines.propulsion._InDomain.of: Mach >= 0, throttle within the
  FMU's margin around [0, 1]);
- the interval peaks of the lanes (mdo.transcription.peaks.LanePeaks.lane_peaks against peaks.peak).
"""
from types import SimpleNamespace

import numpy as np
import pytest

from disciplines import propulsion
from disciplines.propulsion import THROTTLE_MARGIN, _InDomain
from mdo.jit import jit_enabled
from mdo.propagation import rk
from mdo.propagation.rk import FixedStepPlan, _outside, propagate_fixed
from mdo.transcription.validity import domain_test

pytestmark = pytest.mark.skipif(not jit_enabled(), reason="numba is not installed or MDO_JIT=0")

STATES = ["r", "v", "gamma", "m"]


def _domain(outputs):
    spec = SimpleNamespace(states=[SimpleNamespace(name=n) for n in STATES])
    ev = SimpleNamespace(output_meta={"h": {}}, output_slot=lambda name: (outputs, name))
    return domain_test(spec, [("h", -10.0, 1000.0), ("m", 1.0, None), ("v", None, 7.5e3)], ev)


def _numpy_outside(k, x, domain):
    """The numpy form, with the compiled test taken away."""
    fused, domain.outside = domain.outside, None
    try:
        return _outside(k, x, domain)
    finally:
        domain.outside = fused


def _spoil(rng, a, share=0.1):
    a = a.copy()
    pick = rng.random(a.shape) < share
    a[pick] = rng.choice([np.nan, np.inf, -np.inf], size=int(pick.sum()))
    return a


@pytest.mark.parametrize("seed", range(5))
def test_compiled_step_test_agrees_with_numpy(seed):
    rng = np.random.default_rng(seed)
    nb = 40
    outputs = {"h": rng.uniform(-30.0, 1100.0, nb)}
    domain = _domain(outputs)
    assert domain.outside is not None
    x = np.vstack([rng.uniform(6.3e6, 6.5e6, nb), rng.uniform(-100.0, 8e3, nb), rng.uniform(-1, 1, nb),
                   rng.uniform(-5.0, 2e5, nb)])
    k = rng.standard_normal((4, nb))
    for kk, xx, hh in ((k, x, outputs["h"]), (_spoil(rng, k), x, outputs["h"]),
                       (k, _spoil(rng, x), _spoil(rng, outputs["h"])), (_spoil(rng, k), _spoil(rng, x), outputs["h"])):
        outputs["h"] = hh
        got = domain.outside(kk, xx)
        assert got is not None
        want = _numpy_outside(kk, xx, domain)
        assert got.dtype == bool and np.array_equal(got, want)
        assert np.array_equal(_outside(kk, xx, domain), want)
    # the three ranges each decide some lane in this sample, so the test above compares real decisions
    outputs["h"] = rng.uniform(-30.0, 1100.0, nb)
    assert _numpy_outside(k, x, domain).any() and not _numpy_outside(k, x, domain).all()


def test_compiled_step_test_leaves_other_arrays_to_numpy():
    outputs = {"h": np.zeros(3, dtype=complex)}
    domain = _domain(outputs)
    k, x = np.zeros((4, 3)), np.full((4, 3), 10.0)
    assert domain.outside(k, x) is None  # a complex ODE output (complex step)
    outputs["h"] = np.array([0.0, 2000.0, 0.0])
    assert domain.outside(k.astype(complex), x) is None
    assert np.array_equal(_outside(k, x, domain), [False, True, False])


# usual: the short test passes; unchanged: of() hands the inputs on as they are (a NaN takes the full test,
# which passes it on to the FMU, whose answer is NaN)
@pytest.mark.parametrize("mach, throttle, usual, unchanged", [
    ([0.0, 2.0, 5.0], [0.0, 0.5, 1.0], True, True),
    ([0.0, 2.0], [-THROTTLE_MARGIN, 1.0 + THROTTLE_MARGIN], True, True),
    ([-1e-12, 2.0], [0.5, 0.5], False, False),
    ([1.0, 2.0], [0.5, 1.0 + 2 * THROTTLE_MARGIN], False, False),
    ([1.0, 2.0], [-2 * THROTTLE_MARGIN, 0.5], False, False),
    ([np.nan, 2.0], [0.5, 0.5], False, True),
    ([1.0, 2.0], [0.5, np.nan], False, True),
])
def test_engine_domain_usual_case_agrees_with_the_reductions(mach, throttle, usual, unchanged):
    m, t = np.array(mach), np.array(throttle)
    inside = propulsion._inside_test()
    reductions = bool(m.min() >= 0.0 and -THROTTLE_MARGIN <= t.min() and t.max() <= 1.0 + THROTTLE_MARGIN)
    assert inside(m, t, -THROTTLE_MARGIN, 1.0 + THROTTLE_MARGIN) is reductions is usual
    dom = _InDomain.of({"mach": m, "throttle": t, "h": np.zeros_like(m)})
    assert (dom is None) is unchanged


def _pendulum(x, u, t, out):
    # a forced pendulum whose damping depends on the control: nonlinear, non-autonomous
    out[0] = x[1]
    out[1] = -np.sin(x[0]) - u[0] * x[1] + 0.3 * np.cos(2.0 * t)
    return out


@pytest.mark.parametrize("method", ["rk4", "heun", "bs3"])
def test_compiled_combination_gives_the_numpy_bits(method, monkeypatch):
    rng = np.random.default_rng(3)
    nb, steps = 30, 17
    plan = FixedStepPlan(method, steps, record=[0, 5, 11, 17])
    x0 = np.vstack([rng.uniform(-2, 2, nb), rng.uniform(-3, 3, nb)])
    dt = rng.uniform(0.5, 6.0, nb)
    u = rng.uniform(0.0, 0.5, (len(plan.tau), 1, nb))
    domain = _pendulum_domain()

    def run():
        flown = np.empty(nb, dtype=int)
        rates = np.empty((2, steps + 1, nb))
        xf, rec = propagate_fixed(_pendulum, x0, dt, plan, u, t0=0.25, rates=rates, flown=flown, domain=domain)
        xf2, rec2 = propagate_fixed(_pendulum, x0, dt, plan, u, t0=0.25)
        return xf, rec, rates, flown, xf2, rec2

    assert rk._combine() is not None
    compiled = run()
    monkeypatch.setattr(rk, "_combine", lambda: None)
    reference = run()
    for a, b in zip(compiled, reference):
        assert np.array_equal(a, b)
    flown = compiled[3]
    assert (flown < steps).any() and (flown == steps).any()  # lanes stopped and lanes flown through


def _pendulum_domain():
    # out of the domain past |theta| = 2.5 rad: some of the sampled lanes swing that far
    def domain(x):
        return np.abs(x[0]) > 2.5
    return domain


@pytest.mark.parametrize("kind", ["max", "min"])
@pytest.mark.parametrize("seed", range(3))
def test_compiled_interval_peaks_give_the_numpy_bits(kind, seed):
    from mdo.transcription.peaks import _compiled_peaks, peak

    rng = np.random.default_rng(seed)
    K, B, stride = 13, 25, 3
    windows = np.arange((K - 1) // stride)[:, None] * stride + np.arange(stride + 1)[None, :]
    a = rng.standard_normal((2, K, B))
    # degenerate pieces: flat (a = b = 0: ties everywhere), linear (A = 0), quadratic (A = 0 only)
    a[:, 0:2, 0] = 0.0
    a[0, 3:5, 1], a[1, 3:5, 1] = 1.5, 0.0
    a[0, 3, 2], a[0, 4, 2], a[1, 3, 2], a[1, 4, 2] = 0.0, 1.0, 1.0, 1.0
    # non-finite knots and slopes
    pick = rng.random(a.shape) < 0.03
    a[pick] = rng.choice([np.nan, np.inf, -np.inf], size=int(pick.sum()))
    out = np.empty((windows.shape[0], B))
    _compiled_peaks()(a, windows, 1.0 if kind == "max" else -1.0, out)
    with np.errstate(all="ignore"):
        ref = peak(a[0].T, a[1].T, windows, kind)[0].T
    assert np.array_equal(out, ref, equal_nan=True)
    assert np.isnan(ref).any() and np.isfinite(ref).any()  # the sample exercises both
