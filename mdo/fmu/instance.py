"""One FMU instance's life cycle: extract, check, load, instantiate, initialise, free.

`FMUInstance` is the layer fmpy calls `fmi2.py`/`fmi3.py` plus the unzipping: it chooses the
interface, checks the variables it is asked to map, unzips into a folder of its own
(`mdo.fmu.unzip`), checks the binary before dlopen (`mdo.fmu.binary`), instantiates and
initialises, and frees everything once (also at exit, also when set-up fails half-way). The raw
calls of an evaluation are its `RawCalls` half (`mdo.fmu.calls`).
"""
from __future__ import annotations

import collections
import logging
import os
import weakref
from pathlib import Path

from mdo.errors import FMUError, InputError
from mdo.fmu.binary import check_shared_library
from mdo.fmu.calls import RawCalls
from mdo.fmu.description import (INTEGER_TYPES, REAL, _fmpy, binary_platforms, extract, interface_flags,
                                  read_model_description, unknown_name_error, variables_of, zip_members)
from mdo.fmu.status import status_name
from mdo.fmu.unzip import make_unzip_dir, remove_unzip_dir

log = logging.getLogger("mdo.fmu")


def _release(state: dict) -> None:
    """Free an instance and delete its unzip folder. Safe to call twice; runs at exit too.

    Only in the process that made it: a forked child that exits normally must not delete the
    folder its parent is still using.
    """
    if state.get("pid", os.getpid()) != os.getpid():
        state.clear()
        return
    fmu = state.pop("fmu", None)
    if fmu is not None:
        try:
            if state.get("initialised"):
                fmu.terminate()
        except Exception:  # pragma: no cover - an FMU failing to terminate must not block freeing
            pass
        try:
            if getattr(fmu, "component", None):
                fmu.freeInstance()
            else:
                fmu.freeLibrary()
        except Exception as exc:  # pragma: no cover
            log.debug("freeing the FMU instance failed: %s", exc)
    d = state.pop("dir", None)
    if d:
        remove_unzip_dir(d)


class FMUInstance(RawCalls):
    """An extracted, instantiated and initialised FMU, with preallocated buffers.

    Pickles by path and settings: the copy re-extracts and re-instantiates.
    """

    def __init__(self, path, *, num_nodes: int = 1, interface: str = "auto", inputs=(), outputs=(),
                 parameters: dict | None = None, step_size: float = 1.0, instance_name: str = "fmu",
                 use_derivatives: bool = True):
        self._args = dict(path=str(path), num_nodes=num_nodes, interface=interface, inputs=tuple(inputs),
                          outputs=tuple(outputs), parameters=dict(parameters or {}), step_size=step_size,
                          instance_name=instance_name, use_derivatives=use_derivatives)
        self.path = Path(path)
        self.num_nodes = int(num_nodes)
        self.step_size = float(step_size)
        self.time = 0.0
        self.messages: collections.deque[str] = collections.deque(maxlen=20)
        self._state: dict = {"pid": os.getpid()}
        self._finalizer = weakref.finalize(self, _release, self._state)
        try:
            self._open(interface, list(inputs), list(outputs), dict(parameters or {}), instance_name,
                       use_derivatives)
        except BaseException:
            self.close()
            raise

    def __reduce__(self):
        return (_rebuild_instance, (self._args,))

    # -- set-up --------------------------------------------------------------

    def _open(self, interface, inputs, outputs, parameters, instance_name, use_derivatives):
        self.md, root = read_model_description(self.path)
        self.version = 3 if self.md.fmiVersion.startswith("3") else 2
        self.vars = variables_of(self.md, self.path, root)
        flags = interface_flags(root)
        kind = self._choose_interface(interface, flags)
        self.kind = kind
        self.flags = flags["ModelExchange" if kind == "ME" else "CoSimulation"]
        model_id = self.flags["modelIdentifier"]

        plat_dir = self._platform_dir()
        members = zip_members(self.path)
        ext = _fmpy().sharedLibraryExtension
        lib_member = f"binaries/{plat_dir}/{model_id}{ext}"
        if lib_member not in members:
            plats = binary_platforms(members)
            raise FMUError(f"no binary for this platform ({plat_dir}: expected {lib_member}); the FMU has "
                           + (f"binaries for: {', '.join(plats)}" if plats else "no binaries at all")
                           + (" and C sources (build them with `fmpy compile`)"
                              if any(m.startswith("sources/") for m in members) else ""),
                           file=str(self.path))

        self.in_vars = [self._var(n, "input", key="inputs") for n in inputs]
        self.out_vars = [self._var(n, "output", key="outputs") for n in outputs]
        self.param_start = {self._var(n, None, key="parameters").name: float(v) for n, v in parameters.items()}
        bad = [n for n in self.param_start if self.vars[n].causality != "parameter"]
        if bad:
            raise FMUError(f"start values can only be given for parameters, not for {bad}",
                           file=str(self.path), key="parameters")

        self.array_mode = self._detect_array_mode()
        self.has_states = bool(self.md.derivatives)
        if kind == "ME" and self.has_states:
            raise FMUError(f"the FMU has {len(self.md.derivatives)} continuous states: Model Exchange is only used "
                           "for algebraic FMUs here; choose interface='CS'", file=str(self.path))
        if kind == "CS" and self.has_states and self.num_nodes > 1 and not self.array_mode:
            raise FMUError("a stateful co-simulation FMU evaluated node by node would mix the nodes' states; "
                           "use num_nodes=1", file=str(self.path))
        dd_flag = "providesDirectionalDerivatives" if self.version == 3 else "providesDirectionalDerivative"
        self.provides_dd = use_derivatives and self.flags.get(dd_flag, "false") == "true"

        d = make_unzip_dir()
        self._state["dir"] = d
        extract(self.path, Path(d))
        self.unzip_dir = d
        check_shared_library(Path(d) / lib_member, self.path, lib_member)
        fmu = self._construct(d, model_id, instance_name)
        self._state["fmu"] = fmu
        self.fmu = fmu
        self._instantiate_and_init()
        self._state["initialised"] = True
        self._bind_hot_path()

    def _choose_interface(self, interface, flags) -> str:
        have = [k for k, tag in (("ME", "ModelExchange"), ("CS", "CoSimulation")) if tag in flags]
        if interface == "auto":
            if not have:
                raise FMUError("the FMU offers neither Model Exchange nor Co-Simulation", file=str(self.path))
            # ME is the conformant path for repeated algebraic evaluation (set/get without stepping).
            me_ok = "ME" in have and not self.md.derivatives
            return "ME" if me_ok else "CS"
        if interface not in ("ME", "CS"):
            raise InputError(f"interface must be 'auto', 'ME' or 'CS', found {interface!r}", key="interface")
        if interface not in have:
            raise FMUError(f"the FMU has no {interface} interface (it offers: {', '.join(have) or 'none'})",
                           file=str(self.path), key="interface")
        return interface

    def _platform_dir(self) -> str:
        fm = _fmpy()
        return fm.platform if self.version == 2 else fm.platform_tuple

    def _var(self, name, causality, key):
        v = self.vars.get(name)
        if v is None:
            raise unknown_name_error(self.path, key, name, self.vars)
        if causality and v.causality != causality:
            raise FMUError(f"variable {name!r} has causality {v.causality!r}, expected {causality!r}",
                           file=str(self.path), key=key)
        if v.type not in REAL:
            raise FMUError(f"variable {name!r} is of type {v.type}; only Real/Float64 variables are mapped",
                           file=str(self.path), key=key)
        return v

    def _detect_array_mode(self) -> bool:
        io = self.in_vars + self.out_vars
        for v in io:
            if v.fixed_shape:
                raise FMUError(f"variable {v.name!r} is an array of fixed shape {v.fixed_shape}; only scalars and "
                               "1-D arrays sized by one structural parameter are supported", file=str(self.path))
        sized = {v.size_vr for v in io if v.size_vr is not None}
        if not sized:
            return False
        if len(sized) > 1 or any(v.size_vr is None for v in io):
            raise FMUError("inputs and outputs must all be scalars or all be arrays sized by the same structural "
                           "parameter", file=str(self.path))
        self.size_vr = sized.pop()
        size_var = next(v for v in self.vars.values() if v.vr == self.size_vr)
        if size_var.causality != "structuralParameter" or size_var.type not in INTEGER_TYPES:
            raise FMUError(f"array size {size_var.name!r} is not an integer structural parameter", file=str(self.path))
        self._check_size_bounds(size_var)
        self.size_var = size_var
        return True

    def _check_size_bounds(self, size_var):
        """num_nodes within the structural parameter's declared min and max, checked here: an FMU
        that does not check them itself would be sized past what it was written for."""
        for bound, raw in (("minimum", size_var.min), ("maximum", size_var.max)):
            if raw is None:
                continue
            try:
                limit = int(raw)
            except ValueError:
                raise FMUError(f"structural parameter {size_var.name!r}: {bound} {raw!r} is not an integer",
                               file=str(self.path)) from None
            if (self.num_nodes < limit) if bound == "minimum" else (self.num_nodes > limit):
                raise FMUError(f"num_nodes = {self.num_nodes} is {'below' if bound == 'minimum' else 'above'} "
                               f"the {bound} {limit} of the structural parameter {size_var.name!r}",
                               file=str(self.path), key="num_nodes")

    def _construct(self, d, model_id, instance_name):
        kw = dict(guid=self.md.guid, unzipDirectory=d, modelIdentifier=model_id, instanceName=instance_name)
        try:
            if self.version == 2:
                from fmpy.fmi2 import FMU2Model, FMU2Slave

                return (FMU2Model if self.kind == "ME" else FMU2Slave)(**kw)
            from fmpy.fmi3 import FMU3Model, FMU3Slave

            return (FMU3Model if self.kind == "ME" else FMU3Slave)(**kw)
        except Exception as exc:
            raise FMUError(f"cannot load the FMU's binary: {exc}", file=str(self.path)) from exc

    def _logger(self):
        """The FMU's log callback. It holds the message queue, not the instance: the finalizer keeps
        the fmpy object alive, and a callback referring to `self` would keep `self` alive forever."""
        messages, name = self.messages, self.path.name

        def logger(status: int, category: bytes | None, message: bytes | None) -> None:
            text = (message or b"").decode("utf-8", "replace")
            cat = (category or b"").decode("utf-8", "replace")
            messages.append(f"[{status_name(status)}] {text}")
            # Discard and worse end in an exception that carries the message: logging those as well
            # would repeat every out-of-domain candidate of a search in the log.
            log.log(logging.WARNING if status == 1 else logging.DEBUG, "%s [%s] %s", name, cat, text)

        return logger

    def _call(self, what: str, fn, *args):
        """A life-cycle call through fmpy, with the FMU's log attached to any failure."""
        try:
            return fn(*args)
        except Exception as exc:
            raise self._error(what, exc) from None

    def _instantiate_and_init(self):
        fmu = self.fmu
        if self.version == 2:
            from fmpy.fmi2 import fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, \
                fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
            from fmpy import calloc, free

            cb = fmi2CallbackFunctions()
            logger = self._logger()
            cb.logger = fmi2CallbackLoggerTYPE(lambda env, name, st, cat, msg: logger(st, cat, msg))
            cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
            cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
            self._callbacks = cb
            self._call("fmi2Instantiate", fmu.instantiate, False, cb, False)
            self._call("fmi2SetupExperiment", fmu.setupExperiment, None, 0.0)
            self._set_start_values()
            self._call("fmi2EnterInitializationMode", fmu.enterInitializationMode)
            self._call("fmi2ExitInitializationMode", fmu.exitInitializationMode)
            if self.kind == "ME":
                self._settle_events()
                self._call("fmi2EnterContinuousTimeMode", fmu.enterContinuousTimeMode)
        else:
            from fmpy.fmi3 import fmi3LogMessageCallback

            logger = self._logger()
            self._log_cb = fmi3LogMessageCallback(lambda env, st, cat, msg: logger(st, cat, msg))
            if self.kind == "ME":
                self._call("fmi3InstantiateModelExchange", fmu.instantiate, False, False, self._log_cb)
            else:
                self._call("fmi3InstantiateCoSimulation", fmu.instantiate, False, False, False, False, self._log_cb)
            if self.array_mode:
                self._call("fmi3EnterConfigurationMode", fmu.enterConfigurationMode)
                setter = getattr(fmu, "set" + self.size_var.type)
                self._call(f"fmi3Set{self.size_var.type}({self.size_var.name})", setter,
                           [self.size_vr], [self.num_nodes])
                self._call("fmi3ExitConfigurationMode", fmu.exitConfigurationMode)
            self._set_start_values()
            self._call("fmi3EnterInitializationMode", fmu.enterInitializationMode, None, 0.0)
            self._call("fmi3ExitInitializationMode", fmu.exitInitializationMode)
            if self.kind == "ME":
                self._settle_events()
                self._call("fmi3EnterContinuousTimeMode", fmu.enterContinuousTimeMode)

    def _settle_events(self):
        """Event iteration after initialisation or a parameter change (ME, in Event Mode)."""
        for _ in range(100):
            if self.version == 2:
                info = self._call("fmi2NewDiscreteStates", self.fmu.newDiscreteStates)
                again, terminate = info[0], info[1]
            else:
                again, terminate, *_ = self._call("fmi3UpdateDiscreteStates", self.fmu.updateDiscreteStates)
            if terminate:
                raise FMUError("the FMU requested termination during event iteration", file=str(self.path))
            if not again:
                return
        raise FMUError("event iteration did not converge in 100 iterations", file=str(self.path))

    def _set_start_values(self):
        if not self.param_start:
            return
        names = list(self.param_start)
        vrs = [self.vars[n].vr for n in names]
        vals = [self.param_start[n] for n in names]
        setter = self.fmu.setReal if self.version == 2 else self.fmu.setFloat64
        self._call("setting start values of " + ", ".join(names), setter, vrs, vals)

    def set_parameters(self, names, values):
        """Change tunable parameters between evaluations (Event Mode for ME, as the standard requires)."""
        vrs = [self.vars[n].vr for n in names]
        f = self.fmu
        setter = f.setReal if self.version == 2 else f.setFloat64
        if self.kind == "ME":
            self._call("EnterEventMode", f.enterEventMode)
            self._call("setting parameters " + ", ".join(names), setter, vrs, [float(v) for v in values])
            self._settle_events()
            self._call("EnterContinuousTimeMode", f.enterContinuousTimeMode)
        else:
            self._call("setting parameters " + ", ".join(names), setter, vrs, [float(v) for v in values])

    def close(self):
        self._finalizer()


def _rebuild_instance(args):
    return FMUInstance(**args)
