"""Propulsion: the LOX/LH2 rocket of the paper (eq. 7) and the air-breathing engine surrogate.

`Rocket`: T = tau (F_vac - p A_e), mdot = tau F_vac / (g0 Isp). F_vac, Isp and A_e are static
(shape (1,)) design parameters, defaulting to 4 MN, 450 s and 7 m^2 (docs/physics.md).

`AirbreathingEngine`: the smooth SABRE-like surrogate of docs/physics.md,

    Isp(h, M, tau) = Isp_pk exp(-((M - M_pk)/w_M)^2) f_cap(rho V) (1 + k_tau (1 - tau))
    f_cap = x / (1 + x^n)^(1/n),  x = rho V / (rho V)_ref,  V = M a
    mdot = tau mdot_max,  T = mdot g0 Isp

with rho and a from the *exact* US76 layers (disciplines.us76). It is evaluated by the engine
FMU (C99, fmus/engine_surrogate), which reproduces that numpy formula to round-off; the numpy
form is the test oracle in tests/engine_oracle.py.

Out-of-range inputs (documented; nothing raises at run time for state or control inputs):
- Rocket: linear in throttle and p, so finite for any finite input. At high back-pressure
  (p A_e > F_vac) the thrust turns negative; that is the formula's honest extension, and the
  trajectory constraints decide whether such a state is acceptable. A non-positive Isp has no
  meaning and would divide by zero: it raises `InputError` naming `Isp`.
- AirbreathingEngine: finite and smooth for every finite h, M, tau. f_cap uses |x|^n written as
  (x^2)^(n/2), so a negative Mach (negative x) gives a negative, smooth f_cap and thrust instead
  of NaN; tau outside [0, 1] just extends the linear laws. The atmosphere is finite for every
  finite altitude (disciplines.us76).

Propellant depletion (both engines): a vehicle cannot keep burning once its propellant is gone.
Thrust and propellant flow are multiplied by a factor f(m) of the vehicle mass m that is 1 down
to the dry mass m_dry and falls to 0 over a width w below it,

    s = clip((m - m_dry) / w + 1, 0, 1),   f = s^3 (10 - 15 s + 6 s^2)   (quintic smoothstep, C2)

so f = 1 exactly for m >= m_dry (every trajectory that keeps its dry mass is flown with the
engine of eq. 7, bit for bit), f = 0 for m <= m_dry - w, and f is twice continuously
differentiable in m and m_dry. m_dry is an input of shape (1,) in kg (a phase parameter or the
vehicle model's dry mass); w is the option `depletion_width` (kg, default 5 t).

Why below m_dry and why 5 t. The fade is a model of what happens past the burnout bound
m_final >= m_dry that a trajectory problem states anyway, so it must not change any trajectory
that meets the bound; it bounds and smooths the infeasible side instead, where a search samples
and where NLP iterates pass (from the paper's ascent heuristic start, 9 of 159 SLSQP evaluations
burn down to 48 t). It must also be resolved by the fixed-step grids of a transcription: the
rocket burns 906 kg/s in RK4 steps of 3-33 s. Measured on the ascent NLP (heuristic start and the
(4.8, 20.5) deg start): with a 100 kg fade above m_dry the first solve took 3x more evaluations;
with 100 kg below m_dry the second took 13x more and ended on a spurious optimum the refinement
refused (54 m/s of RK4 error); with 5 t below m_dry both converge as without depletion (m_p
within 0.3 kg from the heuristic start, 6 kg from the other). A trajectory that runs dry burns at most w of its
structure, and its burnout constraint reports it. The rocket applies the factor inside
`Rocket`; the air-breathing engine is an FMU, so `PropellantDepletion` applies it to the FMU's
thrust and fuel flow (the SpaceplaneODE wires it after the FMU).
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import openmdao.api as om
from openmdao.vectors.vector import Vector

from disciplines.common import NodeComponent, declare_preset_options, node_arrays, one_real_node, preset_parameters
from disciplines.constants import G0
from mdo.errors import InputError
from mdo.fmu import FMUComponent
from mdo.fmu.build import engine_fmu_path
from mdo.jit import PointKernel, jitable, lazy_kernel

#: SABRE-like calibrated surrogate (docs/physics.md); the agreed interface default.
AB_SABRE = dict(isp_pk=4000.0, mach_pk=4.0, w_mach=5.0, rhov_ref=40.0, n=2.0, k_tau=0.2, mdot_max=50.0)
#: Baseline ramjet/RBCC-like surrogate of the same section.
AB_BASELINE = dict(isp_pk=3500.0, mach_pk=3.0, w_mach=4.0, rhov_ref=60.0, n=2.0, k_tau=0.2, mdot_max=50.0)
AB_PRESETS = {"sabre": AB_SABRE, "baseline": AB_BASELINE}
AB_PARAMETERS = tuple(AB_SABRE)
_G0 = np.array(G0)              # 0-d: as a ufunc operand it skips the Python-scalar conversion


#: Default dry mass (kg) of the depletion model: the ascent vehicle's (VehicleMass defaults).
M_DRY_DEFAULT = 50.1e3
#: Default width (kg) of the depletion fade below the dry mass (module docstring).
DEPLETION_WIDTH = 5000.0


@jitable
def depletion_factor(m, m_dry, width, minimum, maximum):
    """f(m) of the module docstring and df/dm, in either arithmetic: minimum, maximum are
    np.minimum / np.maximum (arrays, complex step, compiled code) or the builtins min / max
    (one node's floats). df/dm_dry = -df/dm."""
    s = maximum(minimum((m - m_dry) / width + 1.0, 1.0), 0.0)
    f = s * s * s * (10.0 + s * (6.0 * s - 15.0))
    q = s * (1.0 - s)
    return f, 30.0 * q * q / width


@jitable
def _rocket(tau, p, f_vac, isp, a_e, m, m_dry, g0, width, minimum, maximum):
    """Thrust and propellant flow, in either arithmetic."""
    f = depletion_factor(m, m_dry, width, minimum, maximum)[0]
    ft = f * tau  # f = 1 exactly away from the dry mass: the same products as without depletion
    return ft * (f_vac - p * a_e), ft * f_vac / (g0 * isp)


@jitable
def _isp_positive(tau, p, f_vac, isp, a_e, m, m_dry):
    return isp > 0.0


@jitable
def _deplete(thrust, mdot, m, m_dry, width, minimum, maximum):
    f = depletion_factor(m, m_dry, width, minimum, maximum)[0]
    return f * thrust, f * mdot


def declare_depletion_options(options) -> None:
    options.declare("depletion_width", types=(int, float), default=DEPLETION_WIDTH,
                    desc="width (kg) below the dry mass over which thrust and propellant flow fade to zero")


def depletion_width(options) -> float:
    """The checked `depletion_width` option (InputError naming it)."""
    w = float(options["depletion_width"])
    if not (np.isfinite(w) and w > 0.0):
        raise InputError(f"depletion_width must be a finite positive mass in kg, found {w!r}",
                         key="depletion_width")
    return w


def _add_depletion_inputs(comp, nn):
    comp.add_input("m", val=np.full(nn, 2.47e5), units="kg", desc="vehicle mass")
    comp.add_input("m_dry", val=M_DRY_DEFAULT, shape=(1,), units="kg", desc="dry mass: no propellant left below it",
                   tags=["dymos.static_target"])


class _Depleting(NodeComponent):
    """A propulsion component whose thrust and flow go smoothly to zero at the dry mass (the depletion
    options and width, shared)."""

    def initialize(self):
        super().initialize()
        declare_depletion_options(self.options)

    def setup(self):
        self._width = depletion_width(self.options)
        self._width_arr = np.array(self._width)


class Rocket(_Depleting):
    """Rocket thrust and propellant flow, eq. (7) of the paper with the back-pressure loss."""

    def setup(self):
        super().setup()
        nn = self.options["num_nodes"]
        self.add_input("throttle", val=np.ones(nn), units=None, desc="throttle setting tau")
        self.add_input("p", val=np.zeros(nn), units="Pa", desc="ambient pressure")
        static = ["dymos.static_target"]
        self.add_input("F_vac", val=4.0e6, shape=(1,), units="N", desc="vacuum thrust at full throttle", tags=static)
        self.add_input("Isp", val=450.0, shape=(1,), units="s", desc="vacuum specific impulse", tags=static)
        self.add_input("A_e", val=7.0, shape=(1,), units="m**2", desc="total nozzle exit area", tags=static)
        _add_depletion_inputs(self, nn)
        self.add_output("thrust", val=np.zeros(nn), units="N", desc="net thrust along body x")
        self.add_output("mdot", val=np.zeros(nn), units="kg/s", desc="propellant mass flow (positive)")
        ar, zc = np.arange(nn), np.zeros(nn, dtype=int)
        self.declare_partials("thrust", ["throttle", "p"], rows=ar, cols=ar)
        self.declare_partials("thrust", ["F_vac", "A_e"], rows=ar, cols=zc)
        self.declare_partials("mdot", "throttle", rows=ar, cols=ar)
        self.declare_partials("mdot", ["F_vac", "Isp"], rows=ar, cols=zc)
        self.declare_partials(["thrust", "mdot"], "m", rows=ar, cols=ar)
        self.declare_partials(["thrust", "mdot"], "m_dry", rows=ar, cols=zc)
        self._one = nn == 1

    @staticmethod
    def _check_isp(isp):
        isp = isp.real
        # Isp is static, shape (1,): compare the scalar (np.all costs more than the rocket itself)
        if not (isp.item() > 0.0 if isp.size == 1 else np.all(isp > 0.0)):
            raise InputError(f"rocket Isp must be positive (s), found {isp}", key="Isp")

    def compute(self, inputs, outputs):
        tau, p = inputs["throttle"], inputs["p"]
        f_vac, isp, a_e = inputs["F_vac"], inputs["Isp"], inputs["A_e"]
        m, m_dry = inputs["m"], inputs["m_dry"]
        self._check_isp(isp)
        x = one_real_node(tau, p, f_vac, isp, a_e, m, m_dry) if self._one else None
        if x is not None:      # one node: float arithmetic (Isp > 0 is checked, so no division by zero)
            outputs["thrust"], outputs["mdot"] = node_arrays(*_rocket(*x, G0, self._width, min, max))
            return
        outputs["thrust"], outputs["mdot"] = _rocket(tau, p, f_vac, isp, a_e, m, m_dry, _G0, self._width_arr,
                                                     np.minimum, np.maximum)

    def point_kernel(self):
        # a non-positive Isp fails the validity test, so the general compute raises its InputError
        return PointKernel(_rocket, ("throttle", "p", "F_vac", "Isp", "A_e", "m", "m_dry"), ("thrust", "mdot"),
                           (G0, self._width, np.minimum, np.maximum), valid=_isp_positive)

    def compute_partials(self, inputs, partials):
        tau, p = inputs["throttle"], inputs["p"]
        f_vac, isp, a_e = inputs["F_vac"], inputs["Isp"], inputs["A_e"]
        self._check_isp(isp)
        f, dfdm = depletion_factor(inputs["m"], inputs["m_dry"], self._width_arr, np.minimum, np.maximum)
        net = f_vac - p * a_e
        flow = f_vac / (G0 * isp)
        ft = f * tau
        partials["thrust", "throttle"] = f * net
        partials["thrust", "p"] = -ft * a_e
        partials["thrust", "F_vac"] = ft
        partials["thrust", "A_e"] = -ft * p
        partials["mdot", "throttle"] = f * flow
        partials["mdot", "F_vac"] = ft / (G0 * isp)
        partials["mdot", "Isp"] = -ft * flow / isp
        partials["thrust", "m"] = dfdm * tau * net
        partials["thrust", "m_dry"] = -dfdm * tau * net
        partials["mdot", "m"] = dfdm * tau * flow
        partials["mdot", "m_dry"] = -dfdm * tau * flow


class PropellantDepletion(_Depleting):
    """The depletion factor of the module docstring applied to an engine's available thrust and
    propellant flow (the air-breathing FMU's): thrust = f(m) thrust_available, mdot = f(m) mdot_available."""

    def setup(self):
        super().setup()
        nn = self.options["num_nodes"]
        self.add_input("thrust_available", val=np.zeros(nn), units="N", desc="engine thrust with propellant left")
        self.add_input("mdot_available", val=np.zeros(nn), units="kg/s", desc="engine propellant flow, ditto")
        _add_depletion_inputs(self, nn)
        self.add_output("thrust", val=np.zeros(nn), units="N", desc="net thrust along body x")
        self.add_output("mdot", val=np.zeros(nn), units="kg/s", desc="propellant mass flow (positive)")
        ar, zc = np.arange(nn), np.zeros(nn, dtype=int)
        self.declare_partials("thrust", ["thrust_available", "m"], rows=ar, cols=ar)
        self.declare_partials("mdot", ["mdot_available", "m"], rows=ar, cols=ar)
        self.declare_partials(["thrust", "mdot"], "m_dry", rows=ar, cols=zc)
        self._one = nn == 1

    def compute(self, inputs, outputs):
        args = (inputs["thrust_available"], inputs["mdot_available"], inputs["m"], inputs["m_dry"])
        x = one_real_node(*args) if self._one else None
        if x is not None:
            outputs["thrust"], outputs["mdot"] = node_arrays(*_deplete(*x, self._width, min, max))
            return
        outputs["thrust"], outputs["mdot"] = _deplete(*args, self._width_arr, np.minimum, np.maximum)

    def point_kernel(self):
        return PointKernel(_deplete, ("thrust_available", "mdot_available", "m", "m_dry"), ("thrust", "mdot"),
                           (self._width, np.minimum, np.maximum))

    def compute_partials(self, inputs, partials):
        thr, mdot = inputs["thrust_available"], inputs["mdot_available"]
        f, dfdm = depletion_factor(inputs["m"], inputs["m_dry"], self._width_arr, np.minimum, np.maximum)
        partials["thrust", "thrust_available"] = f
        partials["mdot", "mdot_available"] = f
        partials["thrust", "m"] = dfdm * thr
        partials["mdot", "m"] = dfdm * mdot
        partials["thrust", "m_dry"] = -dfdm * thr
        partials["mdot", "m_dry"] = -dfdm * mdot


#: FMU parameter name of each surrogate parameter (fmus/engine_surrogate/*/modelDescription.xml).
AB_FMU_PARAMETERS = dict(isp_pk="isp_peak", mach_pk="mach_peak", w_mach="mach_width", rhov_ref="rhov_ref",
                         n="capture_exponent", k_tau="k_throttle", mdot_max="mdot_max")


def declare_airbreathing_options(options) -> None:
    """Options `preset` and one per surrogate parameter: shared with the numpy oracle of the tests."""
    declare_preset_options(options, AB_PRESETS, "sabre", "surrogate parameter")


def airbreathing_parameters(options) -> dict:
    """The surrogate parameters chosen by the options, checked (InputError naming the parameter)."""
    params = preset_parameters(options, AB_PRESETS)
    for key in ("w_mach", "rhov_ref", "n", "mdot_max", "isp_pk"):
        if not np.isfinite(params[key]) or params[key] <= 0.0:
            raise InputError(f"air-breathing parameter {key} must be a finite positive number, "
                             f"found {params[key]!r}", key=key)
    return params


THROTTLE_MARGIN = 1e-3  # the engine FMU's tolerance around [0, 1] (ENGINE_THROTTLE_MARGIN of its C model)
_F8 = np.dtype(float)
_INSIDE_SOURCE = """
def inside(mach, throttle, lo, hi):
    for k in range(mach.shape[0]):
        if not mach[k] >= 0.0:
            return False
        if not (throttle[k] >= lo and throttle[k] <= hi):
            return False
    return True
"""
# the compiled usual-case test of _InDomain.of (the same decisions as its three reductions, NaN included, at
# a tenth of their fixed cost on the tens of nodes of a propagation stage); None without numba
_inside_test = lazy_kernel(_INSIDE_SOURCE, "inside", "propulsion-inside-domain")


class _InDomain:
    """The component's inputs brought into the engine's domain (a mapping by name, as compute reads
    them): Mach 0 at the `reversed` nodes (Mach < 0), throttle clipped to the FMU's margin."""

    def __init__(self, inputs, reversed_nodes, throttle):
        self._inputs = inputs
        self.reversed = reversed_nodes
        mach = inputs["mach"]
        self._vals = {"mach": mach if reversed_nodes is None else np.where(reversed_nodes, 0.0, mach),
                      "throttle": throttle}

    @classmethod
    def of(cls, inputs):
        """None if every node is inside the domain already."""
        tau = inputs["throttle"]
        # every stage of a propagation comes here: one compiled loop (or three reductions) decides the
        # usual case; a NaN fails the test and takes the full one below
        inside = _inside_test()
        mach_in = inputs["mach"]
        if inside is not None and type(mach_in) is np.ndarray and type(tau) is np.ndarray \
                and mach_in.dtype == _F8 and tau.dtype == _F8 and mach_in.ndim == 1 and mach_in.shape == tau.shape:
            if inside(mach_in, tau, -THROTTLE_MARGIN, 1.0 + THROTTLE_MARGIN):
                return None
            mach, t = mach_in, tau
        else:
            mach, t = np.real(np.asarray(mach_in)), np.real(np.asarray(tau))
            if mach.min() >= 0.0 and -THROTTLE_MARGIN <= t.min() and t.max() <= 1.0 + THROTTLE_MARGIN:
                return None
        rev = mach < 0.0  # False for NaN: a NaN goes on to the FMU and comes back NaN
        out = (t < -THROTTLE_MARGIN) | (t > 1.0 + THROTTLE_MARGIN)
        if not rev.any() and not out.any():
            return None
        if out.any():
            tau = np.where(out, np.clip(t, -THROTTLE_MARGIN, 1.0 + THROTTLE_MARGIN), tau)  # saturated: no slope
        return cls(inputs, rev if rev.any() else None, tau)

    def __getitem__(self, name):
        return self._vals[name] if name in self._vals else self._inputs[name]


class AirbreathingEngine(FMUComponent):
    """SABRE-like air-breathing surrogate: thrust, fuel flow and Isp from (h, M, tau), evaluated by the
    engine-surrogate FMU (fmus/engine_surrogate, built by `mdo fmu build`).

    Options: `preset` ("sabre", the default, or "baseline") and any single parameter
    (isp_pk [s], mach_pk, w_mach, rhov_ref [kg/(m^2 s)], n, k_tau, mdot_max [kg/s]) to override it;
    `fmi_version` "3.0" (default: one FMI 3 array call for all nodes) or "2.0" (scalar FMU, looped).
    The numpy form of the same formula is the test oracle (tests/engine_oracle.py).
    """

    def __init__(self, num_nodes=1, **kwargs):
        # num_nodes may be given positionally, as in the agreed interface (Rocket(num_nodes))
        super().__init__(num_nodes=num_nodes, **kwargs)

    def initialize(self):
        super().initialize()
        self.options.declare("fmu", default=None, types=(str, os.PathLike), allow_none=True,
                             desc="engine FMU to use (None: the built engine surrogate of fmi_version)")
        self.options.declare("fmi_version", default="3.0", values=("3.0", "2.0"),
                             desc="3.0: FMI 3 arrays, all nodes in one call; 2.0: scalar FMI 2 FMU, looped")
        declare_airbreathing_options(self.options)

    def model_parameters(self) -> dict:
        return airbreathing_parameters(self.options)

    # The engine model's domain is Mach >= 0 and throttle in [0, 1] (its FMU refuses anything else, for the
    # whole call). Inside the platform's batched propagation (plain arrays, not OpenMDAO vectors) a negative
    # Mach is one failing candidate whose speed went below zero in a stage: its nodes are not handed to the
    # FMU and get NaN outputs, which stop that lane at its last good state (the graded fitness) while the
    # other lanes go on. Run by OpenMDAO itself, it is an AnalysisError, as the FMU's own answer would be.
    # A throttle command past the FMU's margin (an optimiser's trial point a little outside its bounds)
    # saturates there, as an engine control would; within the margin, finite-difference steps across 0 and 1
    # see the smooth formula.
    def compute(self, inputs, outputs):
        dom = _InDomain.of(inputs)
        if dom is None:
            super().compute(inputs, outputs)
            return
        if dom.reversed is not None and isinstance(inputs, Vector):
            # run by OpenMDAO (run_model, a driver's trial point): as the FMU would, and a driver backs off
            k = int(np.flatnonzero(dom.reversed)[0])
            raise om.AnalysisError(f"{self.pathname}: mach[{k}] = {float(np.real(inputs['mach'][k])):g} is outside "
                                   f"the engine's domain (Mach >= 0)")
        super().compute(dom, outputs)
        if dom.reversed is not None:
            for name in self._out_names:
                outputs[name][dom.reversed] = np.nan

    def compute_partials(self, inputs, partials):
        dom = _InDomain.of(inputs)
        super().compute_partials(inputs if dom is None else dom, partials)

    def fmu_settings(self):
        self._params = self.model_parameters()
        fmu = self.options["fmu"]
        path = Path(fmu) if fmu is not None else engine_fmu_path(self.options["fmi_version"])
        return path, {"altitude": "h", "fuel_flow": "mdot"}, {AB_FMU_PARAMETERS[k]: v for k, v in self._params.items()}
