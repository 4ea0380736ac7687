"""The compiled (fused) ODE kernel against run_model on the same group: every output, every mode,
out-of-table and non-finite nodes, unit conversions across fused and plain components."""
import numpy as np
import openmdao.api as om
import pytest

from helpers import run_ode, spaceplane_inputs
from mdo.errors import InputError
from mdo.jit import PointKernel, jit_enabled, jitable
from mdo.propagation.fast_ode import FastODE

pytestmark = pytest.mark.skipif(not jit_enabled(), reason="numba not available (or MDO_JIT=0)")

STATES = ("r", "lon", "lat", "v", "gamma", "chi", "m")


def _fused_call(ev, inputs, controls=("alpha", "throttle")):
    rates = [f"{s}_dot" for s in STATES]
    for k, v in inputs.items():
        if k not in STATES and k not in controls:
            ev.set_input(k, v)
    kern = ev.kernel(list(STATES), list(controls), rates)
    x = np.array([inputs[s] for s in STATES])
    u = np.array([inputs[c] for c in controls])
    out = np.full((len(STATES), ev.num_nodes), -1.0)
    kern(x, u, None, out)
    return kern, out


def _compare(ev, p, out, rtol=1e-14):
    names = [n for n in ev.output_meta if "." not in n]
    for name in names:
        np.testing.assert_allclose(ev.output(name), p.get_val(name), rtol=rtol, atol=1e-300, err_msg=name)
    for i, s in enumerate(STATES):
        np.testing.assert_allclose(out[i], p.get_val(f"{s}_dot"), rtol=rtol, atol=1e-300, err_msg=s)


@pytest.mark.parametrize("mode,runs", [("airbreathing", 2), ("rocket", 1)])
@pytest.mark.parametrize("nn", [1, 17])
def test_fused_kernel_equalsrun_ode(mode, runs, nn):
    from disciplines.ode import SpaceplaneODE
    inputs = spaceplane_inputs(nn, np.random.default_rng(nn), mode)
    p = run_ode(SpaceplaneODE, {"mode": mode}, nn, inputs)
    ev = FastODE(SpaceplaneODE, {"mode": mode}, nn)
    kern, out = _fused_call(ev, inputs)
    # the FMU is the one component without a point kernel: it splits the air-breathing ODE in two
    # (its propellant depletion follows it as a component of its own)
    assert len(kern.fused_runs) == runs
    assert sum(map(len, kern.fused_runs)) == 7
    _compare(ev, p, out)


@pytest.mark.parametrize("mode", ["airbreathing", "rocket"])
def test_fused_kernel_out_of_table_and_non_finite_nodes(mode):
    """Above the spline grid (the exact tail), below it (the saturating continuation), both inside the
    compiled loop, and a NaN lane: the same answers as run_model."""
    from disciplines.atmosphere import SMOOTH_Z_MAX, SMOOTH_Z_MIN
    from disciplines.constants import WGS84_A
    from disciplines.ode import SpaceplaneODE
    nn = 6
    inputs = spaceplane_inputs(nn, np.random.default_rng(7), mode)
    cases = {"above": [WGS84_A + SMOOTH_Z_MAX + 3e4, WGS84_A + SMOOTH_Z_MAX + 1.0],
             "below": [WGS84_A + SMOOTH_Z_MIN - 2e3]}
    for label, rs in cases.items():
        case = {k: np.array(v, copy=True) for k, v in inputs.items()}
        case["r"][:len(rs)] = rs
        p = run_ode(SpaceplaneODE, {"mode": mode}, nn, case)
        ev = FastODE(SpaceplaneODE, {"mode": mode}, nn)
        _, out = _fused_call(ev, case)
        _compare(ev, p, out)
    nan_case = {k: np.array(v, copy=True) for k, v in inputs.items()}
    nan_case["v"][2] = np.nan
    nan_case["r"][3] = np.nan
    ev = FastODE(SpaceplaneODE, {"mode": mode}, nn)
    _, out = _fused_call(ev, nan_case)
    finite = np.isfinite(out).all(axis=0)
    assert not finite[2] and not finite[3]
    keep = [0, 1, 4, 5]
    sub = {k: (v[keep] if np.size(v) == nn else v) for k, v in nan_case.items()}
    p = run_ode(SpaceplaneODE, {"mode": mode}, len(keep), sub)
    for i, s in enumerate(STATES):
        np.testing.assert_allclose(out[i, keep], p.get_val(f"{s}_dot"), rtol=1e-14, atol=1e-300)


@pytest.mark.parametrize("mode", ["airbreathing", "rocket"])
def test_fused_kernel_keeps_nodes_far_outside_the_domain_in_the_compiled_loop(mode, monkeypatch):
    """Below the spline grid (the saturating continuation), below the gravity floor, at absurd radii an RK
    stage of a diving candidate reaches: the compiled loop's own point forms, never the generic kernel,
    and the same answers as run_model."""
    import mdo.propagation.fast_ode as F
    from disciplines.atmosphere import SMOOTH_Z_MIN
    from disciplines.constants import WGS84_A
    from disciplines.gravity import _R_FLOOR
    from disciplines.ode import SpaceplaneODE

    calls = []
    build = F.build_fused_kernel

    def counting(fast, x_inputs, u_inputs, rate_outputs, generic):
        def g(x, u, t, out):
            calls.append(1)
            return generic(x, u, t, out)
        return build(fast, x_inputs, u_inputs, rate_outputs, g)

    monkeypatch.setattr(F, "build_fused_kernel", counting)
    nn = 6
    case = spaceplane_inputs(nn, np.random.default_rng(11), mode)
    case["r"][:5] = [WGS84_A + SMOOTH_Z_MIN - 2e3, WGS84_A - 3e5, 0.5 * _R_FLOOR, -3e6, -1e100]
    p = run_ode(SpaceplaneODE, {"mode": mode}, nn, case)
    ev = FastODE(SpaceplaneODE, {"mode": mode}, nn)
    _, out = _fused_call(ev, case)
    assert not calls
    # the soft floors make the field and the air finite at any radius; the folded gravity polynomial
    # and the Legendre form agree to round-off
    _compare(ev, p, out, rtol=1e-13)


def test_fused_kernel_rocket_bad_isp_raises():
    from disciplines.ode import SpaceplaneODE
    nn = 4
    inputs = spaceplane_inputs(nn, np.random.default_rng(3), "rocket")
    inputs["Isp"] = np.array([0.0])
    ev = FastODE(SpaceplaneODE, {"mode": "rocket"}, nn)
    with pytest.raises(InputError, match="Isp"):
        _fused_call(ev, inputs)


def test_fused_kernel_off_gives_the_generic_kernel(monkeypatch):
    from disciplines.ode import SpaceplaneODE
    nn = 5
    inputs = spaceplane_inputs(nn, np.random.default_rng(5), "airbreathing")
    monkeypatch.setenv("MDO_JIT", "0")
    ev = FastODE(SpaceplaneODE, {"mode": "airbreathing"}, nn)
    kern, out = _fused_call(ev, inputs)
    assert not hasattr(kern, "fused_runs")
    monkeypatch.setenv("MDO_JIT", "1")
    kern2, out2 = _fused_call(ev, inputs)
    assert hasattr(kern2, "fused_runs")
    np.testing.assert_allclose(out2, out, rtol=1e-14, atol=1e-300)


# ---- a user-written ODE: point kernels around a plain component, unit conversions both ways

@jitable
def _trig(theta, sin, cos):
    return sin(theta), cos(theta)


@jitable
def _rates(vk, s, c, g):
    # g arrives in km/s**2, vk in m/s
    return vk * s, -vk * c, 1e3 * g * c


class _Trig(om.ExplicitComponent):
    def initialize(self):
        self.options.declare("num_nodes", types=int)

    def setup(self):
        nn = self.options["num_nodes"]
        self.add_input("theta", shape=(nn,), units="rad")
        self.add_output("s", shape=(nn,))
        self.add_output("c", shape=(nn,))

    def compute(self, inputs, outputs):
        outputs["s"], outputs["c"] = _trig(inputs["theta"], np.sin, np.cos)

    def point_kernel(self):
        return PointKernel(_trig, ("theta",), ("s", "c"), (np.sin, np.cos))


class _Rates(om.ExplicitComponent):
    def initialize(self):
        self.options.declare("num_nodes", types=int)

    def setup(self):
        nn = self.options["num_nodes"]
        self.add_input("vk", shape=(nn,), units="m/s")
        self.add_input("s", shape=(nn,))
        self.add_input("c", shape=(nn,))
        self.add_input("g", val=9.80665e-3, shape=(1,), units="km/s**2")
        self.add_output("xdot", shape=(nn,), units="m/s")
        self.add_output("ydot", shape=(nn,), units="m/s")
        self.add_output("vdot", shape=(nn,), units="m/s**2")

    def compute(self, inputs, outputs):
        outputs["xdot"], outputs["ydot"], outputs["vdot"] = _rates(inputs["vk"], inputs["s"], inputs["c"],
                                                                   inputs["g"])

    def point_kernel(self):
        return PointKernel(_rates, ("vk", "s", "c", "g"), ("xdot", "ydot", "vdot"))


class _UserODE(om.Group):
    def initialize(self):
        self.options.declare("num_nodes", types=int)

    def setup(self):
        nn = self.options["num_nodes"]
        self.add_subsystem("trig", _Trig(num_nodes=nn), promotes_inputs=["theta"])
        # a plain component (no point kernel) between the fused ones, its output in km/s
        self.add_subsystem("speed", om.ExecComp("vk = 1.0*v", vk={"units": "km/s", "shape": (nn,)},
                                                v={"units": "km/s", "shape": (nn,)}), promotes_inputs=["v"])
        self.add_subsystem("rates", _Rates(num_nodes=nn), promotes_inputs=["g"],
                           promotes_outputs=["xdot", "ydot", "vdot"])
        self.connect("trig.s", "rates.s")
        self.connect("trig.c", "rates.c")
        self.connect("speed.vk", "rates.vk")
        self.set_input_defaults("g", 9.80665, units="m/s**2")
        self.set_input_defaults("v", np.ones(nn), units="m/s")


def test_fused_kernel_user_ode_with_unit_conversions():
    nn = 9
    rng = np.random.default_rng(11)
    v, theta, g = rng.uniform(0, 10, nn), rng.uniform(0, 3, nn), np.array([9.0])
    p = run_ode(_UserODE, {}, nn, {"v": v, "theta": theta, "g": g})
    ev = FastODE(_UserODE, {}, nn)
    ev.set_input("g", g)
    kern = ev.kernel([None, None, "v"], ["theta"], ["xdot", "ydot", "vdot"])
    assert kern.fused_runs == (("trig",), ("rates",))
    out = np.zeros((3, nn))
    kern(np.array([np.zeros(nn), np.zeros(nn), v]), theta[None, :], None, out)
    for i, name in enumerate(("xdot", "ydot", "vdot")):
        np.testing.assert_allclose(out[i], p.get_val(name), rtol=1e-14, atol=1e-300)
        np.testing.assert_allclose(ev.output(name), p.get_val(name), rtol=1e-14, atol=1e-300)
    # independent numbers: g cos(theta) and v sin(theta)
    np.testing.assert_allclose(out[2], 9.0 * np.cos(theta), rtol=1e-14)
    np.testing.assert_allclose(out[0], v * np.sin(theta), rtol=1e-14)


def test_compiled_kernels_are_loaded_from_the_disk_cache_by_a_later_process(tmp_path):
    """The second process finds the machine code on disk (numba cache hits, no new compilation)."""
    import os
    import subprocess
    import sys
    script = (
        "import numpy as np\n"
        "from disciplines.ode import SpaceplaneODE\n"
        "from mdo.propagation.fast_ode import FastODE\n"
        "import mdo.jit as J\n"
        "ev = FastODE(SpaceplaneODE, {'mode': 'rocket'}, 3)\n"
        "names = ['r_dot', 'lon_dot', 'lat_dot', 'v_dot', 'gamma_dot', 'chi_dot', 'm_dot']\n"
        "k = ev.kernel(['r', 'lon', 'lat', 'v', 'gamma', 'chi', 'm'], ['alpha', 'throttle'], names)\n"
        "x = np.array([[6.39e6] * 3, [0.0] * 3, [0.0] * 3, [900.0] * 3, [0.1] * 3, [1.5] * 3, [2e5] * 3])\n"
        "out = np.zeros((7, 3))\n"
        "k(x, np.array([[0.1] * 3, [1.0] * 3]), None, out)\n"
        "(fn,) = J._COMPILED.values()\n"
        "print(sum(fn.stats.cache_hits.values()), sum(fn.stats.cache_misses.values()), out[3, 0])\n")
    env = dict(os.environ, MDO_CACHE_DIR=str(tmp_path), MDO_JIT="1")
    runs = [subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True)
            for _ in range(2)]
    first, second = (r.stdout.split() for r in runs)
    assert first[:2] == ["0", "1"]     # compiled, then written to the cache
    assert second[:2] == ["1", "0"]    # loaded
    assert first[2] == second[2]
    assert list(tmp_path.glob("kernel_*.py"))
