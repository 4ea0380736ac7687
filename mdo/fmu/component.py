"""Any FMI 2.0 or 3.0 FMU as a vectorised OpenMDAO component.

`FMUComponent` reads the variables, units, causality and dependencies from the modelDescription
(`mdo.fmu.description`), evaluates all `num_nodes` nodes per `compute` through one FMU instance
(`mdo.fmu.instance`), and takes its partials from the FMU's directional derivatives when it
offers them, coloured finite differences otherwise (`mdo.fmu.derivatives`).

Two evaluation paths:

* FMI 3 FMUs whose inputs and outputs are arrays sized by one structural parameter are resized to
  `num_nodes` in Configuration Mode; one set/get pair then evaluates every node.
* Any other FMU (FMI 2, scalar FMI 3) is called node by node.

Model Exchange is used for algebraic (stateless) evaluation: set, then get, in Continuous-Time
Mode. Co-Simulation-only FMUs are driven as the standard requires: set, doStep, get; each call
advances the FMU's time by `step_size`. FMI 3 array FMUs without unit conversion or parameter
inputs take the generated fast compute of `mdo.fmu.fast` when that module is there.
"""
from __future__ import annotations

import logging
import os
from pathlib import Path

import numpy as np
import openmdao.api as om

from mdo.errors import FMUError, InputError
from mdo.fmu.derivatives import Derivatives
from mdo.fmu.description import REAL, Variable, read_model_description, unknown_name_error, variables_of
from mdo.fmu.instance import FMUInstance

try:  # the fast compute is one removable module
    from mdo.fmu.fast import make_fast_compute
except ImportError:  # pragma: no cover
    make_fast_compute = None

log = logging.getLogger("mdo.fmu")


def _parse_map(fmu_vars, mapping, path):
    """variables option -> {fmu name: (om name, units override or None)}."""
    out = {}
    for fmu_name, spec in (mapping or {}).items():
        if fmu_name not in fmu_vars:
            raise unknown_name_error(path, f"variables.{fmu_name}", fmu_name, fmu_vars)
        if isinstance(spec, str):
            out[fmu_name] = (spec, None)
        elif isinstance(spec, dict):
            unknown = set(spec) - {"name", "units"}
            if unknown:
                raise InputError(f"unknown keys {sorted(unknown)} (expected 'name' and/or 'units')",
                                 key=f"variables.{fmu_name}")
            out[fmu_name] = (spec.get("name", fmu_name), spec.get("units"))
        else:
            raise InputError(f"expected an OpenMDAO name or a dict with 'name'/'units', found {spec!r}",
                             key=f"variables.{fmu_name}")
    return out



class FMUComponent(Derivatives, om.ExplicitComponent):
    """An FMI 2.0 / 3.0 FMU evaluated at `num_nodes` nodes.

    Every Real input of the FMU becomes an OpenMDAO input of shape (num_nodes,),
    every Real output an output, both in the FMU's units. Parameters listed in
    `parameter_inputs` become OpenMDAO inputs of shape (1,) (e.g. an engine
    scale as a design variable); their partials are finite differences.

    compute() also works on plain dicts of arrays. The arrays it puts in `outputs`
    are never written again while anything refers to them (or to a view of them);
    with the fast path, an output nobody refers to any more lends its memory, and
    the array object itself, to a later call.
    """

    def initialize(self):
        self.options.declare("fmu", types=(str, os.PathLike), desc="path of the .fmu file")
        self.options.declare("num_nodes", types=int, default=1, lower=1)
        self.options.declare("variables", types=dict, default={},
                             desc="FMU name -> OpenMDAO name, or -> {'name': ..., 'units': ...}")
        self.options.declare("parameters", types=dict, default={},
                             desc="start values of FMU parameters (FMU names)")
        self.options.declare("parameter_inputs", types=(list, tuple), default=(),
                             desc="tunable FMU parameters that become OpenMDAO inputs")
        self.options.declare("interface", values=("auto", "ME", "CS"), default="auto",
                             desc="auto: Model Exchange when the FMU is algebraic and offers it")
        self.options.declare("step_size", types=float, default=1.0,
                             desc="communication step of each doStep (Co-Simulation only)")
        self.options.declare("use_directional_derivatives", types=bool, default=True,
                             desc="False forces colored finite differences")
        self.options.declare("fd_step", types=float, default=1e-6,
                             desc="relative step of the finite differences (parameters, FMUs without derivatives)")
        self.options.declare("fast_path", types=bool, default=True,
                             desc="FMI 3 arrays without unit conversion or parameter inputs: the generated "
                                  "fast compute (False: the general path, for comparison)")
        self._fmu = None
        self._fast = None

    # -- pickling: the FMU travels as its path and settings ----------------------

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_fmu"] = None
        state["_ptrs"] = None
        state["_fast"] = None
        state["_fmu_args"] = self._fmu._args if self._fmu is not None else None
        if isinstance(state.get("_problem_meta"), dict):
            # The model weakref cannot travel; a copy is used through compute() and partials only.
            state["_problem_meta"] = dict(state["_problem_meta"], model_ref=None)
        return state

    def __setstate__(self, state):
        args = state.pop("_fmu_args", None)
        self.__dict__.update(state)
        if args is not None:
            self._fmu = FMUInstance(**args)
            self._bind_buffers()
            self._bind_pointers()
            # The new instance holds the start values: push parameter inputs again on the first compute.
            self._param_last = np.full(len(self._param_names), np.nan)

    # -- public handles ------------------------------------------------------------

    @property
    def instance(self) -> FMUInstance | None:
        """The FMU instance this setup evaluates (None before setup and after cleanup)."""
        return self._fmu

    @property
    def fast_compute(self):
        """The generated compute this setup takes (`mdo.fmu.fast`), or None where the general
        compute applies (FMI 2, unit conversion, parameter inputs, fast_path=False)."""
        return self._fast

    # -- set-up ------------------------------------------------------------------

    def fmu_settings(self) -> tuple[Path, dict, dict]:
        """(FMU path, variables map, parameter start values) for this setup; subclasses that wrap a
        particular FMU override this instead of rewriting the options."""
        return Path(self.options["fmu"]), dict(self.options["variables"]), dict(self.options["parameters"])

    def setup(self):
        self.close_instance()  # setup may run again: never leak the previous instance
        opts = self.options
        path, variables, start = self.fmu_settings()
        md, root = read_model_description(path)
        fmu_vars = variables_of(md, path, root)
        rename = _parse_map(fmu_vars, variables, path)
        for i, p in enumerate(opts["parameter_inputs"]):
            v = fmu_vars.get(p)
            if v is None:
                raise unknown_name_error(path, f"parameter_inputs[{i}]", p, fmu_vars)
            if v.causality != "parameter" or v.variability != "tunable":
                raise FMUError(f"{p!r} is a {v.variability} {v.causality}; only tunable parameters can be inputs",
                               file=str(path), key=f"parameter_inputs[{i}]")
        for p in start:
            if p not in fmu_vars:
                raise unknown_name_error(path, f"parameters.{p}", p, fmu_vars)
        ins = [v.name for v in fmu_vars.values() if v.causality == "input" and v.type in REAL]
        outs = [v.name for v in fmu_vars.values() if v.causality == "output" and v.type in REAL]

        self._fmu = FMUInstance(path, num_nodes=opts["num_nodes"], interface=opts["interface"], inputs=ins,
                                outputs=outs, parameters=start, step_size=opts["step_size"],
                                instance_name=self.pathname or "fmu",
                                use_derivatives=opts["use_directional_derivatives"])
        f = self._fmu
        nn = opts["num_nodes"]
        self._in_names, self._out_names = [], []
        self._in_scale, self._out_scale = [], []
        for v in f.in_vars:
            name, units, scale = self._om_side(v, rename)
            self._in_names.append(name)
            self._in_scale.append(scale)
            self.add_input(name, val=self._start(v), shape=nn, units=units, desc=v.description)
        for v in f.out_vars:
            name, units, scale = self._om_side(v, rename)
            self._out_names.append(name)
            self._out_scale.append(scale)
            self.add_output(name, val=0.0, shape=nn, units=units, desc=v.description)
        self._param_names, self._param_om = list(opts["parameter_inputs"]), []
        for p in self._param_names:
            v = fmu_vars[p]
            name, units, scale = self._om_side(v, rename)
            if scale != (1.0, 0.0):
                raise InputError("unit conversion of parameter inputs is not supported", key=f"variables.{p}")
            self._param_om.append(name)
            self.add_input(name, val=float(start.get(p, v.start)), shape=1, units=units, desc=v.description)
        self._param_last = np.array([float(start.get(p, fmu_vars[p].start)) for p in self._param_names])
        self._bind_buffers()

    def _bind_buffers(self):
        self._identity = all(s == (1.0, 0.0) for s in self._in_scale + self._out_scale)
        self._last_set = None
        self._fast = make_fast_compute(self) if make_fast_compute is not None else None

    def _om_side(self, v: Variable, rename):
        name, units = rename.get(v.name, (v.name, None))
        if units is None or v.units is None:
            return name, units if units is not None else v.units, (1.0, 0.0)
        from openmdao.utils.units import unit_conversion

        try:
            factor, offset = unit_conversion(v.units, units)
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"cannot convert the FMU's unit {v.units!r} to {units!r}: {exc}",
                             key=f"variables.{v.name}") from None
        # OpenMDAO: om = (fmu + offset) * factor
        return name, units, (float(factor), float(offset))

    @staticmethod
    def _start(v: Variable) -> float:
        try:
            return float(str(v.start).split()[0]) if v.start is not None else 0.0
        except ValueError:
            return 0.0

    def _load_inputs(self, inputs):
        f = self._fmu
        buf = f.in_buf
        if f.array_mode:
            for k, name in enumerate(self._in_names):
                buf[k] = inputs[name]
        else:
            for k, name in enumerate(self._in_names):
                buf[:, k] = inputs[name]
        if not self._identity:
            for k, (factor, offset) in enumerate(self._in_scale):
                if (factor, offset) != (1.0, 0.0):
                    col = buf[k] if f.array_mode else buf[:, k]
                    col *= 1.0 / factor
                    col -= offset
        if self._param_names:
            vals = np.array([inputs[n][0] for n in self._param_om])
            if not np.array_equal(vals, self._param_last):
                f.set_parameters(self._param_names, vals)
                self._param_last = vals
                self._last_set = None

    def compute(self, inputs, outputs):
        # Only inputs[name] / outputs[name] are used, so plain dicts of arrays work as well as vectors.
        if self.under_complex_step:
            self._compute_complex(inputs, outputs)
            return
        fast = self._fast
        if fast is not None:
            fast(inputs, outputs)
            return
        self.compute_general(inputs, outputs)

    def compute_general(self, inputs, outputs):
        """compute() through the general path even where the fast compute applies: the reference
        the fast one is compared with (same FMU calls on the same values, so the same bits)."""
        self._load_inputs(inputs)
        f = self._fmu
        f.evaluate()
        out = f.out_buf
        arr = f.array_mode
        for k, name in enumerate(self._out_names):
            v = out[k] if arr else out[:, k]
            factor, offset = self._out_scale[k]
            outputs[name] = v.copy() if (factor, offset) == (1.0, 0.0) else (v + offset) * factor
        f.holds_in_buf = arr

    # -- life cycle ----------------------------------------------------------------

    def close_instance(self):
        """Free the FMU instance (and its unzip folder) now; setup makes a new one."""
        self._fast = None
        if self._fmu is not None:
            self._fmu.close()
            self._fmu = None

    def cleanup(self):
        super().cleanup()
        self.close_instance()
