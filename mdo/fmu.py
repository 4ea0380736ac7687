"""Any FMI 2.0 or 3.0 FMU as a vectorised OpenMDAO component.

`FMUComponent` reads the variables, units, causality and dependencies from
the modelDescription, evaluates all `num_nodes` nodes per `compute`, and takes
its partials from the FMU's directional derivatives when it offers them
(colored finite differences otherwise).

Two evaluation paths:

* FMI 3 FMUs whose inputs and outputs are arrays sized by one structural
  parameter are resized to `num_nodes` in Configuration Mode; one set/get
  pair then evaluates every node.
* Any other FMU (FMI 2, scalar FMI 3) is called node by node.

Model Exchange is used for algebraic (stateless) evaluation: set, then get,
in Continuous-Time Mode. Co-Simulation-only FMUs are driven as the standard
requires: set, doStep, get; each call advances the FMU's time by
`step_size`.

The hot path calls the FMU library's set/get functions directly, without
ctypes argument conversion, with argument objects made once that alias
preallocated numpy buffers: fmpy's Python wrappers build lists per call and
cost several times more (see docs/fmu-interface.md). fmpy is used for metadata,
extraction and the life cycle. FMI 3 array FMUs without unit conversion or
parameter inputs (the engine surrogate) take a generated fast compute
(`FMUComponent._make_fast_compute`).
"""
from __future__ import annotations

import collections
import ctypes
import difflib
import functools
import logging
import os
import shutil
import sys
import tempfile
import weakref
import xml.etree.ElementTree as ET
import zipfile
from ctypes import POINTER, c_bool, c_double, c_uint, pointer
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import openmdao.api as om

from mdo.errors import FMUError, InputError

log = logging.getLogger(__name__)

SUPPORTED_VERSIONS = ("2.0", "3.0")
_TMP_PREFIX = "mdo-fmu-"
_STATUS = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")
_REAL = ("Real", "Float64")
# The fast compute reuses an output block once sys.getrefcount says only its ring refers to it.
# That count is exact in CPython with the GIL; elsewhere the fast compute copies instead.
_REFCOUNTS_EXACT = sys.implementation.name == "cpython" and getattr(sys, "_is_gil_enabled", lambda: True)()
# The fast ODE evaluator holds one call's outputs while the next runs (two blocks in turn); eight
# leave room for callers that keep a few calls' outputs.
_RING_MAX = 8


class FMUOutputError(FMUError, om.AnalysisError):
    """The FMU returned NaN outputs from finite inputs. An AnalysisError, so drivers can back off.

    NaN inputs are not an FMU failure: their nodes give NaN outputs, as numpy code would, and the
    batch's other nodes are unaffected (a diverged member of a batched propagation must not stop
    the others).
    """


# ---------------------------------------------------------------------------
# Model description


@dataclass(frozen=True)
class Variable:
    name: str
    vr: int
    type: str
    causality: str
    variability: str
    units: str | None  # OpenMDAO spelling, or None for dimensionless / no unit
    fmu_unit: str | None
    start: str | None
    size_vr: int | None  # FMI 3: value reference of the structural parameter sizing a 1-D array
    fixed_shape: tuple[int, ...]  # FMI 3: dimensions given by a start value
    description: str


def _fmpy():
    import fmpy

    return fmpy


def _zip_members(path: Path) -> list[str]:
    with zipfile.ZipFile(path) as zf:
        return zf.namelist()


def _binary_platforms(members: list[str]) -> list[str]:
    plats = sorted({m.split("/")[1] for m in members if m.startswith("binaries/") and m.count("/") >= 2
                    and not m.endswith("/")})
    return plats


def check_fmu_file(path: str | os.PathLike) -> Path:
    """Missing file, not a zip, no modelDescription.xml: each gets an FMUError naming the file."""
    p = Path(path)
    if not p.is_file():
        raise FMUError("FMU file not found" + (" (it is a folder)" if p.is_dir() else ""), file=str(p))
    if not zipfile.is_zipfile(p):
        raise FMUError("not an FMU: the file is not a zip archive", file=str(p))
    if "modelDescription.xml" not in _zip_members(p):
        raise FMUError("not an FMU: the archive has no modelDescription.xml at its root", file=str(p))
    return p


def read_model_description(path: str | os.PathLike):
    """fmpy's ModelDescription, after the file checks and with the FMI version checked."""
    p = check_fmu_file(path)
    with zipfile.ZipFile(p) as zf:
        raw = zf.read("modelDescription.xml")
    try:
        root = ET.fromstring(raw)
    except ET.ParseError as exc:
        raise FMUError(f"modelDescription.xml is not valid XML: {exc}", file=str(p)) from None
    version = root.get("fmiVersion") or ""
    if version not in SUPPORTED_VERSIONS and not version.startswith("3.0."):
        raise FMUError(f"unsupported FMI version {version!r}: FMUComponent supports FMI "
                       + " and ".join(SUPPORTED_VERSIONS), file=str(p))
    try:
        md = _fmpy().read_model_description(str(p), validate=False)
    except Exception as exc:  # fmpy raises bare Exceptions for malformed descriptions
        raise FMUError(f"cannot read modelDescription.xml: {exc}", file=str(p)) from exc
    return md, root


def _interface_flags(root: ET.Element) -> dict[str, dict[str, str]]:
    """Capability attributes per interface, read from the XML itself: fmpy 0.3.32 misses some
    FMI 3 flags (providesDirectionalDerivatives is reported False, FMPy #878)."""
    return {tag: dict(el.attrib) for tag in ("ModelExchange", "CoSimulation", "ScheduledExecution")
            if (el := root.find(tag)) is not None}


def _om_units(unit: str | None, md, path: Path, var: str) -> str | None:
    if unit is None or unit in ("", "1", "-"):
        return None
    from openmdao.utils.units import valid_units

    if valid_units(unit):
        return unit
    # Not an OpenMDAO spelling: rebuild it from the SI exponents of its UnitDefinition.
    for u in md.unitDefinitions or []:
        if u.name == unit and u.baseUnit is not None:
            b = u.baseUnit
            if b.factor != 1.0 or b.offset != 0.0:
                break
            parts = [f"{sym}**{e}" if e != 1 else sym
                     for sym, e in (("kg", b.kg), ("m", b.m), ("s", b.s), ("A", b.A), ("K", b.K),
                                    ("mol", b.mol), ("cd", b.cd), ("rad", b.rad)) if e]
            spelled = "*".join(parts) if parts else None
            if spelled is None or valid_units(spelled):
                return spelled
    raise FMUError(f"unit {unit!r} of variable {var!r} has no OpenMDAO equivalent; give the "
                   "variable's units in the `variables` option", file=str(path))


def variables_of(md, path: Path) -> dict[str, Variable]:
    out = {}
    for v in md.modelVariables:
        size_vr, fixed = None, ()
        dims = getattr(v, "dimensions", None) or []
        if len(dims) == 1 and dims[0].valueReference is not None:
            size_vr = dims[0].valueReference
        elif dims:
            fixed = tuple(int(d.start) if d.start is not None else -1 for d in dims)
        out[v.name] = Variable(
            name=v.name, vr=v.valueReference, type=v.type, causality=v.causality or "local",
            variability=v.variability or "continuous",
            units=_om_units(v.unit, md, path, v.name) if v.type in _REAL else None,
            fmu_unit=v.unit, start=v.start, size_vr=size_vr, fixed_shape=fixed,
            description=v.description or "")
    return out


def unknown_name_error(path: Path, key: str, name: str, known) -> FMUError:
    close = difflib.get_close_matches(name, list(known), n=5, cutoff=0.5)
    hint = f"; close names: {', '.join(close)}" if close else "; the FMU has: " + ", ".join(sorted(known)[:20])
    return FMUError(f"no variable {name!r} in the FMU{hint}", file=str(path), key=key)


def describe_fmu(path: str | os.PathLike) -> str:
    """Text listing of an FMU: variables, units, capabilities and binary platforms."""
    p = Path(path)
    md, root = read_model_description(p)
    flags = _interface_flags(root)
    lines = [f"{p.name}: {md.modelName} (FMI {md.fmiVersion})"]
    if md.description:
        lines.append(f"  {md.description}")
    lines.append(f"  generated by: {md.generationTool or '?'}")
    plats = _binary_platforms(_zip_members(p))
    has_sources = any(m.startswith("sources/") for m in _zip_members(p))
    lines.append("  platforms: " + (", ".join(plats) if plats else "none")
                 + (" (+ C sources)" if has_sources else ""))
    lines.append("  interfaces:")
    for tag, attrs in flags.items():
        caps = ", ".join(f"{k}={v}" for k, v in sorted(attrs.items()) if k != "modelIdentifier")
        lines.append(f"    {tag} ({attrs.get('modelIdentifier')}): {caps or 'no optional capabilities'}")
    lines.append("  variables:")
    header = f"    {'name':<24} {'vr':>4} {'type':<8} {'causality':<20} {'variability':<12} {'unit':<12} {'start':<10} shape"
    lines.append(header)
    names = {v.valueReference: v.name for v in md.modelVariables}
    for v in md.modelVariables:
        dims = getattr(v, "dimensions", None) or []
        shape = "x".join(names.get(d.valueReference, "?") if d.valueReference is not None else str(d.start)
                         for d in dims) or "scalar"
        lines.append(f"    {v.name:<24} {v.valueReference:>4} {v.type:<8} {v.causality or '':<20} "
                     f"{v.variability or '':<12} {v.unit or '-':<12} {str(v.start) if v.start is not None else '':<10} {shape}")
    return "\n".join(lines)


# ---------------------------------------------------------------------------
# One FMU instance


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
        shutil.rmtree(d, ignore_errors=True)


class FMUInstance:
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
        self.vars = variables_of(self.md, self.path)
        flags = _interface_flags(root)
        kind = self._choose_interface(interface, flags)
        self.kind = kind
        self.flags = flags["ModelExchange" if kind == "ME" else "CoSimulation"]
        model_id = self.flags["modelIdentifier"]

        plat_dir = self._platform_dir()
        members = _zip_members(self.path)
        ext = _fmpy().sharedLibraryExtension
        lib_member = f"binaries/{plat_dir}/{model_id}{ext}"
        if lib_member not in members:
            plats = _binary_platforms(members)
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

        d = tempfile.mkdtemp(prefix=_TMP_PREFIX)
        self._state["dir"] = d
        _fmpy().extract(str(self.path), unzipdir=d)
        self.unzip_dir = d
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
        if v.type not in _REAL:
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
        if size_var.causality != "structuralParameter" or size_var.type not in ("UInt64", "Int64", "UInt32", "Int32"):
            raise FMUError(f"array size {size_var.name!r} is not an integer structural parameter", file=str(self.path))
        self.size_var = size_var
        return True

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
            messages.append(f"[{_STATUS[status] if 0 <= status < len(_STATUS) else status}] {text}")
            log.log(logging.WARNING if status >= 1 else logging.DEBUG, "%s [%s] %s", name, cat, text)

        return logger

    def _call(self, what: str, fn, *args):
        """A life-cycle call through fmpy, with the FMU's log attached to any failure."""
        try:
            return fn(*args)
        except Exception as exc:
            raise self._error(what, exc) from None

    def _error(self, what, exc_or_status) -> FMUError:
        if isinstance(exc_or_status, int):
            detail = f"returned {_STATUS[exc_or_status] if exc_or_status < len(_STATUS) else exc_or_status}"
        else:
            detail = f"failed: {exc_or_status}"
        recent = list(self.messages)[-5:] if self.messages else []
        logtxt = ("; FMU log: " + " | ".join(recent)) if recent else "; the FMU logged nothing"
        return FMUError(f"{what} {detail}{logtxt}", file=str(self.path))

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

    def _bind_hot_path(self):
        nn, f = self.num_nodes, self.fmu
        self.n_in, self.n_out = len(self.in_vars), len(self.out_vars)
        self.inst = f.component
        self.in_vrs = (c_uint * max(self.n_in, 1))(*[v.vr for v in self.in_vars])
        self.out_vrs = (c_uint * max(self.n_out, 1))(*[v.vr for v in self.out_vars])
        dbl = POINTER(c_double)
        p = "fmi2" if self.version == 2 else "fmi3"
        self._dostep = getattr(f.dll, f"{p}DoStep") if self.kind == "CS" else None
        self._dd = getattr(f.dll, f"{p}GetDirectionalDerivative") if self.provides_dd else None
        if self.version == 3 and self.kind == "CS":
            self._step_flags = [pointer(c_bool()) for _ in range(3)]
            self._step_last = pointer(c_double())
        if self.array_mode:
            # Input-major (n_in, nn): one array per variable, in value-reference order of the call.
            self.in_buf = np.zeros((self.n_in, nn))
            self.out_buf = np.zeros((self.n_out, nn))
            self._in_ptr = self.in_buf.ctypes.data_as(dbl)
        else:
            # Node-major (nn, n_in): each node's values are contiguous for its own set/get call.
            self.in_buf = np.zeros((nn, self.n_in))
            self.out_buf = np.zeros((nn, self.n_out))
            self._in_ptrs = [ctypes.cast(self.in_buf.ctypes.data + 8 * self.n_in * j, dbl) for j in range(nn)]
            self._out_ptrs = [ctypes.cast(self.out_buf.ctypes.data + 8 * self.n_out * j, dbl) for j in range(nn)]
        self._out_flat = self.out_buf.reshape(-1)
        if not self._out_flat.size:  # argmax of nothing raises; an FMU without outputs has no NaN
            self._out_flat = np.zeros(1)
        self._out_values = memoryview(self._out_flat)
        # Set by FMUComponent.compute: the FMU holds exactly in_buf (array mode), so compute_partials
        # can tell whether it must push its point again without compute copying in_buf each call.
        self.holds_in_buf = False
        self._bind_raw_calls()

    def _bind_raw_calls(self):
        """The set and get of every evaluation as argument-free callables.

        fmpy's bound functions declare argtypes, so ctypes converts each of the five arguments on
        every call (~0.9 us a call). The same symbols without argtypes, called with ctypes objects
        made once (the instance handle, the value-reference arrays, the counts as c_size_t and
        pointers that alias in_buf/out_buf), cost ~0.35 us. The counts must be c_size_t objects:
        a bare Python int would travel as a C int.
        """
        dll, v3 = self.fmu.dll, self.version == 3
        raw_set = dll["fmi3SetFloat64" if v3 else "fmi2SetReal"]  # __getitem__: a new, unprototyped pointer
        raw_get = dll["fmi3GetFloat64" if v3 else "fmi2GetReal"]
        raw_set.restype = raw_get.restype = ctypes.c_int
        if self.provides_dd:
            self._raw_dd = dll["fmi3GetDirectionalDerivative" if v3 else "fmi2GetDirectionalDerivative"]
            self._raw_dd.restype = ctypes.c_int
        self._inst_arg = inst = ctypes.c_void_p(self.inst)
        n_in, n_out = ctypes.c_size_t(self.n_in), ctypes.c_size_t(self.n_out)
        if self.array_mode:
            self._set_all = functools.partial(raw_set, inst, self.in_vrs, n_in, self._in_ptr,
                                              ctypes.c_size_t(self.n_in * self.num_nodes))
            self._get_args = (raw_get, inst, self.out_vrs, n_out)
            self._get_all = self.getter_into(self.out_buf)
        else:
            tail_in, tail_out = (n_in,) if v3 else (), (n_out,) if v3 else ()
            self._node_calls = [(functools.partial(raw_set, inst, self.in_vrs, n_in, pin, *tail_in),
                                 functools.partial(raw_get, inst, self.out_vrs, n_out, pout, *tail_out))
                                for pin, pout in zip(self._in_ptrs, self._out_ptrs)]

    def getter_into(self, dest: np.ndarray):
        """Array mode: an argument-free call that gets every output into `dest`, a C-contiguous
        float array of shape (n_out, num_nodes) that the caller keeps alive. Returns the status."""
        if not (dest.shape == (self.n_out, self.num_nodes) and dest.dtype == np.float64
                and dest.flags.c_contiguous):
            raise ValueError(f"getter_into needs a C-contiguous float64 array of shape "
                             f"{(self.n_out, self.num_nodes)}, found {dest.dtype} {dest.shape}")
        return functools.partial(*self._get_args, dest.ctypes.data_as(POINTER(c_double)),
                                 ctypes.c_size_t(dest.size))

    def directional_call(self, seed_ptr, sens_ptr, n_seed: int, n_sens: int):
        """An argument-free GetDirectionalDerivative of every output along `seed_ptr` (n_seed values
        over all inputs) into `sens_ptr` (n_sens values); the caller keeps both buffers alive."""
        n_out, n_in = ctypes.c_size_t(self.n_out), ctypes.c_size_t(self.n_in)
        if self.version == 3:
            args = (self._inst_arg, self.out_vrs, n_out, self.in_vrs, n_in, seed_ptr, ctypes.c_size_t(n_seed),
                    sens_ptr, ctypes.c_size_t(n_sens))
        else:
            args = (self._inst_arg, self.out_vrs, n_out, self.in_vrs, n_in, seed_ptr, sens_ptr)
        return functools.partial(self._raw_dd, *args)

    # -- evaluation ----------------------------------------------------------

    def _fail(self, what, status):
        raise self._error(what, status)

    def _step(self):
        t, h = self.time, self.step_size
        if self.version == 2:
            st = self._dostep(self.inst, t, h, True)
        else:
            st = self._dostep(self.inst, t, h, True, *self._step_flags, self._step_last)
            if st <= 1 and self._step_flags[1].contents.value:
                raise FMUError(f"the FMU requested termination at t = {t}", file=str(self.path))
        if st > 1:
            self._fail(f"DoStep(t={t}, h={h})", st)
        self.time = t + h

    def evaluate(self):
        """in_buf -> out_buf for every node."""
        if self.array_mode:
            st = self._set_all()
            if st > 1:
                self._fail("fmi3SetFloat64", st)
            if self._dostep is not None:
                self._step()
            st = self._get_all()
            if st > 1:
                self._fail("fmi3GetFloat64", st)
        else:
            self._evaluate_loop()
        self.check_nan()

    def check_nan(self):
        """Raise FMUOutputError if out_buf holds NaN from finite inputs.

        argmax stops at, and returns, the first NaN, so the element it points to is NaN exactly
        when any is; it is the cheapest full scan numpy offers for small arrays (~0.2 us against
        ~0.3 for a dot and ~0.6 for a sum), and a memoryview reads that element as a Python float
        at half the cost of ndarray.item.
        """
        v = self._out_values[self._out_flat.argmax()]
        if v != v:
            self._nan_check()

    def _evaluate_loop(self):
        step = self._dostep
        for set_node, get_node in self._node_calls:
            st = set_node()
            if st > 1:
                self._fail("SetReal/SetFloat64", st)
            if step is not None:
                self._step()
            st = get_node()
            if st > 1:
                self._fail("GetReal/GetFloat64", st)

    def _nan_check(self):
        """NaN outputs where every input is finite are the FMU's failure: raise. NaN inputs give NaN
        outputs at their nodes, as numpy would; those pass through for the caller to judge."""
        out = self.out_buf if self.array_mode else self.out_buf.T
        inp = self.in_buf if self.array_mode else self.in_buf.T
        nan_nodes = np.isnan(out).any(axis=0)
        failed = nan_nodes & np.isfinite(inp).all(axis=0)
        if not failed.any():
            return
        bad = {v.name: np.flatnonzero(np.isnan(out[k]) & failed)[:5].tolist() for k, v in enumerate(self.out_vars)
               if (np.isnan(out[k]) & failed).any()}
        node = int(np.flatnonzero(failed)[0])
        at = ", ".join(f"{v.name}={inp[k][node]:.6g}" for k, v in enumerate(self.in_vars))
        raise FMUOutputError(f"NaN outputs {bad} (output: first node indices) from finite inputs; "
                             f"inputs at node {node}: {at}", file=str(self.path))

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

    def set_inputs_only(self, node: int | None = None):
        """Push in_buf (all nodes, or one node in loop mode) without reading outputs."""
        st = self._set_all() if self.array_mode else self._node_calls[node][0]()
        if st > 1:
            self._fail("SetReal/SetFloat64", st)
        if self._dostep is not None:
            self._step()

    def variable_dependencies(self, out_var: Variable):
        """FMI 3 per-element dependencies: arrays (dep element, independent vr, independent element), 0-based."""
        from fmpy.fmi3 import fmi3DependencyKind

        n = ctypes.c_size_t()
        fn = self.fmu.dll.fmi3GetNumberOfVariableDependencies
        st = fn(self.inst, out_var.vr, ctypes.byref(n))
        if st > 1:
            self._fail(f"fmi3GetNumberOfVariableDependencies({out_var.name})", st)
        k = n.value
        ed = (ctypes.c_size_t * max(k, 1))()
        ind = (c_uint * max(k, 1))()
        ei = (ctypes.c_size_t * max(k, 1))()
        kinds = (fmi3DependencyKind * max(k, 1))()
        st = self.fmu.dll.fmi3GetVariableDependencies(self.inst, out_var.vr, ed, ind, ei, kinds, k)
        if st > 1:
            self._fail(f"fmi3GetVariableDependencies({out_var.name})", st)
        return (np.array(ed[:k], dtype=np.int64) - 1, np.array(ind[:k], dtype=np.int64),
                np.array(ei[:k], dtype=np.int64) - 1)

    def close(self):
        self._finalizer()


def _rebuild_instance(args):
    return FMUInstance(**args)


# ---------------------------------------------------------------------------
# The OpenMDAO component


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


class _OutputBlock:
    """Memory for one call's outputs in the fast compute: a (n_out, nn) block, its row views (the
    arrays handed out), the bound get into it, and its bound argmax and a memoryview of it for
    the NaN scan (FMUInstance.check_nan).

    free_block / free_view: the reference counts of the block and of a view when only the block's
    own structure refers to them, measured once it is in its ring (count_references).
    """

    __slots__ = ("block", "views", "get", "argmax", "values", "free_block", "free_view")

    def __init__(self, block: np.ndarray, getter_into):
        self.block = block
        self.views = tuple(block)
        flat = block.reshape(-1) if block.size else np.zeros(1)
        self.argmax, self.values = flat.argmax, memoryview(flat)
        self.get = getter_into(block) if getter_into is not None else _status_ok
        self.free_block = self.free_view = None

    def count_references(self):
        # Measured through the same expressions the fast compute tests (attribute, then the
        # views tuple), so the temporary references of the call are counted alike.
        self.free_block = sys.getrefcount(self.block)
        v = self.views
        counts = {sys.getrefcount(v[k]) for k in range(len(v))}
        self.free_view = counts.pop() if len(counts) == 1 else None
        if counts:  # pragma: no cover - views made alike and counted alike never disagree
            self.free_block = None  # then never reuse this block


def _status_ok() -> int:
    return 0


class FMUComponent(om.ExplicitComponent):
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

    # -- set-up ------------------------------------------------------------------

    def fmu_settings(self) -> tuple[Path, dict, dict]:
        """(FMU path, variables map, parameter start values) for this setup; subclasses that wrap a
        particular FMU override this instead of rewriting the options."""
        return Path(self.options["fmu"]), dict(self.options["variables"]), dict(self.options["parameters"])

    def setup(self):
        self._close_fmu()  # setup may run again: never leak the previous instance
        opts = self.options
        path, variables, start = self.fmu_settings()
        md, _ = read_model_description(path)
        fmu_vars = variables_of(md, path)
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
        ins = [v.name for v in fmu_vars.values() if v.causality == "input" and v.type in _REAL]
        outs = [v.name for v in fmu_vars.values() if v.causality == "output" and v.type in _REAL]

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
        self._fast = self._make_fast_compute()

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

    def setup_partials(self):
        f = self._fmu
        nn = self.options["num_nodes"]
        pattern = self._sparsity()
        self._pairs = []  # (of, wrt, k_out, c_in, rows, cols)
        for (k, c), (rows, cols) in pattern.items():
            of, wrt = self._out_names[k], self._in_names[c]
            self.declare_partials(of, wrt, rows=rows, cols=cols)
            self._pairs.append((of, wrt, k, c, rows, cols))
        if not f.provides_dd and pattern:
            log.info("%s: no directional derivatives; partials by colored central differences", f.path.name)
        init_deps = {u.variable.name: (None if u.dependencies is None else {d.name for d in u.dependencies})
                     for u in (f.md.initialUnknowns or [])}
        for fmu_name, pname in zip(self._param_names, self._param_om):
            # Parameters are not 'knowns' of FMI directional derivatives; central differences are exact to ~1e-10.
            # InitialUnknowns says which outputs depend on which parameters.
            for k, ov in enumerate(f.out_vars):
                deps = init_deps.get(ov.name)
                if deps is not None and fmu_name not in deps:
                    continue
                self.declare_partials(self._out_names[k], pname, method="fd", step=self.options["fd_step"],
                                      step_calc="rel_avg", form="central")
        if pattern:
            self._plan_derivatives(pattern, nn)

    def _sparsity(self):
        """{(k_out, c_in): (rows, cols)} of the node-stacked Jacobian."""
        f = self._fmu
        nn = self.options["num_nodes"]
        deps = {}
        for u in f.md.outputs:
            names = None if u.dependencies is None else {d.name for d in u.dependencies}
            deps[u.variable.name] = names
        pattern = {}
        per_element = f.array_mode and f.flags.get("providesPerElementDependencies") == "true"
        for k, ov in enumerate(f.out_vars):
            listed = deps.get(ov.name)
            cs = [c for c, iv in enumerate(f.in_vars) if listed is None or iv.name in listed]
            if not f.array_mode:
                ar = np.arange(nn)
                for c in cs:
                    pattern[k, c] = (ar, ar)
            elif per_element:
                ed, ind, ei = f.variable_dependencies(ov)
                for c in cs:
                    sel = ind == f.in_vars[c].vr
                    if sel.any():
                        pattern[k, c] = (ed[sel], ei[sel])
            else:
                rows, cols = np.meshgrid(np.arange(nn), np.arange(nn), indexing="ij")
                for c in cs:
                    pattern[k, c] = (rows.ravel(), cols.ravel())
        return pattern

    def _plan_derivatives(self, pattern, nn):
        """Seeds for the partials.

        Directional derivatives in array mode, and finite differences in either mode: greedy coloring
        of the columns of the node-stacked Jacobian, so columns that share no row go into one seed.
        Directional derivatives in loop mode: the same coloring over the inputs of one node.
        """
        f = self._fmu
        if f.array_mode or not f.provides_dd:
            self._plan_global(nn)
        else:
            self._plan_per_node(pattern, nn)
        self._bind_pointers()

    def _plan_global(self, nn):
        f = self._fmu
        n_in = len(f.in_vars)
        col_rows = collections.defaultdict(list)  # global column -> global rows
        entries = []  # (pair index, entry index, global row, global column)
        for p, (of, wrt, k, c, rows, cols) in enumerate(self._pairs):
            for e, (r, cc) in enumerate(zip(rows.tolist(), cols.tolist())):
                g_r, g_c = k * nn + r, c * nn + cc
                col_rows[g_c].append(g_r)
                entries.append((p, e, g_r, g_c))
        colors, used = {}, []
        for g_c in sorted(col_rows):
            rs = col_rows[g_c]
            for ci, occupied in enumerate(used):
                if not any(r in occupied for r in rs):
                    occupied.update(rs)
                    colors[g_c] = ci
                    break
            else:
                used.append(set(rs))
                colors[g_c] = len(used) - 1
        self._seeds = np.zeros((len(used), n_in * nn))
        for g_c, ci in colors.items():
            self._seeds[ci, g_c] = 1.0
        self._sens = np.zeros((len(used), len(f.out_vars) * nn))
        # Per pair, in entry order: (color, global row, global column), so scattering is vectorised.
        per_pair = collections.defaultdict(list)
        for p, e, g_r, g_c in entries:
            per_pair[p].append((e, colors[g_c], g_r, g_c))
        self._scatter = []
        for p in range(len(self._pairs)):
            items = sorted(per_pair[p])
            self._scatter.append(tuple(np.array([t[i] for t in items], dtype=np.int64) for i in (1, 2, 3)))
        # The same (color, row) pairs as indices into the flattened sensitivities: one 1-D take per pair.
        self._scatter_flat = [ci * self._sens.shape[1] + gr for ci, gr, _ in self._scatter]

    def _plan_per_node(self, pattern, nn):
        f = self._fmu
        n_in, n_out = len(f.in_vars), len(f.out_vars)
        touches = [{k for (k, c) in pattern if c == ci} for ci in range(n_in)]
        groups = []
        for ci in range(n_in):
            if not touches[ci]:
                continue
            for g in groups:
                if not (g["rows"] & touches[ci]):
                    g["cols"].append(ci)
                    g["rows"] |= touches[ci]
                    break
            else:
                groups.append({"cols": [ci], "rows": set(touches[ci])})
        self._groups = []
        for g in groups:
            seed = np.zeros(n_in)
            seed[g["cols"]] = 1.0
            self._groups.append((seed, np.zeros((nn, n_out)), set(g["cols"])))

    def _bind_pointers(self):
        """ctypes views of the derivative buffers (rebuilt after unpickling: pointers cannot travel)."""
        f = self._fmu
        dbl = POINTER(c_double)
        self._ptrs = {}
        if not f.provides_dd or not self._pairs:
            return
        if f.array_mode:
            n_known, n_unknown = len(f.in_vars) * f.num_nodes, len(f.out_vars) * f.num_nodes
            self._ptrs["dd"] = [f.directional_call(seed.ctypes.data_as(dbl), sens.ctypes.data_as(dbl), n_known,
                                                   n_unknown) for seed, sens in zip(self._seeds, self._sens)]
        else:
            n_in, n_out = len(f.in_vars), len(f.out_vars)
            # Per node, one call per seed group, each writing that node's row of the group's buffer.
            self._ptrs["dd"] = [
                [f.directional_call(seed.ctypes.data_as(dbl), ctypes.cast(sens.ctypes.data + 8 * n_out * j, dbl),
                                    n_in, n_out) for seed, sens, _ in self._groups]
                for j in range(f.num_nodes)]

    # -- evaluation ----------------------------------------------------------------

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

    def _make_fast_compute(self):
        """compute() for the common case: FMI 3 arrays, no unit conversion, no parameter inputs.

        The single-shooting propagation calls compute some 400 times per trajectory on small
        batches, so the fixed cost per call is what counts. Everything the call needs is bound
        once, and the body is generated as straight-line code for this FMU's variables (loops and
        tuple unpacking over three names cost a tenth of the call). The same FMU calls on the same
        values as the general path, so the same bits.

        Outputs: callers keep the arrays they are given (the fast ODE evaluator reads them after
        later calls), so each call needs memory that no output still readable uses. Rather than
        get into out_buf, copy and cut views (a third of the call), the outputs are got straight
        into one of a few preallocated blocks (`_OutputBlock`), whose row views are handed out.
        A block is reused only when sys.getrefcount of the block and of each of its views is back
        to what the ring alone holds: an output still referenced anywhere, or any view, slice or
        memoryview made from one (they all refer to the block), keeps its block out of use. When
        every block is held the ring grows, up to _RING_MAX blocks, and past that each call hands
        out a fresh copy as the general path does.
        """
        f = self._fmu
        if f is None or not self.options["fast_path"] or not f.array_mode or not self._identity \
                or self._param_names:
            return None
        ring = [] if _REFCOUNTS_EXACT else None
        get_all = f._get_all
        told = []

        def spare():
            if ring is not None and len(ring) < _RING_MAX:
                ring.append(_OutputBlock(np.empty((f.n_out, f.num_nodes)), f.getter_into))
                ring[-1].count_references()
                return ring[-1]
            if ring and not told:
                told.append(True)
                log.debug("%s: the caller holds the outputs of %d calls; further outputs are copies",
                          f.path.name, len(ring))
            st = get_all()
            if st > 1:
                f._fail("fmi3GetFloat64", st)
            f.check_nan()
            return _OutputBlock(f.out_buf.copy(), None)

        def nan_found(block):
            f.out_buf[...] = block
            f._nan_check()

        ns = {"fmu": f, "set_all": f._set_all, "step": f._step, "spare": spare,
              "ring": ring if ring is not None else (), "rc": sys.getrefcount, "fail": f._fail,
              "nan_found": nan_found}
        n_out = len(self._out_names)
        lines = ["def fast_compute(inputs, outputs):"]
        # Inputs: a memoryview slice assignment copies a float64 array of the row's shape for
        # ~0.07 us against ~0.09 for ndarray assignment (half of that for an array exported before,
        # about the same for a fresh one); it refuses anything else (another dtype or byte order,
        # a shape to broadcast, a scalar), and then numpy assigns every row, converting as ever.
        if self._in_names:
            lines.append("    try:")
            for k, (row, name) in enumerate(zip(f.in_buf, self._in_names)):
                ns[f"r{k}"], ns[f"m{k}"] = row, memoryview(row)
                lines.append(f"        m{k}[:] = inputs[{name!r}]")
            lines += ["    except (TypeError, ValueError, NotImplementedError):"]
            lines += [f"        r{k}[...] = inputs[{name!r}]" for k, name in enumerate(self._in_names)]
        lines += ["    st = set_all()",
                  "    if st > 1:",
                  "        fail('fmi3SetFloat64', st)"]
        if f._dostep is not None:
            lines.append("    step()")
        # Views first: the block of the previous call is busy through its views, not the block.
        free = " and ".join([f"rc(v[{k}]) == b.free_view" for k in range(n_out)] + ["rc(b.block) == b.free_block"])
        lines += ["    for b in ring:",
                  "        v = b.views",
                  f"        if {free}:",
                  "            break",
                  "    else:",
                  "        b = spare()",
                  "        v = b.views",
                  "    st = b.get()",
                  "    if st > 1:",
                  "        fail('fmi3GetFloat64', st)",
                  "    x = b.values[b.argmax()]",
                  "    if x != x:",
                  "        nan_found(b.block)"]
        lines += [f"    outputs[{name!r}] = v[{k}]" for k, name in enumerate(self._out_names)]
        lines.append("    fmu.holds_in_buf = True")
        exec(compile("\n".join(lines), f"<FMUComponent fast compute {f.path.name}>", "exec"), ns)
        if ring is not None:
            spare()  # the first block, so the first call finds it
        return ns["fast_compute"]

    def _compute_complex(self, inputs, outputs):
        """Complex step through the FMU: real part evaluated, imaginary part = J . imag(inputs).

        An FMU computes in real arithmetic, so the imaginary part that a complex step would carry is
        rebuilt from the directional derivative along the imaginary direction (a finite difference
        along it when the FMU has no derivatives, and for parameter inputs). That is what complex
        step yields to first order, so groups that check or compute derivatives by complex step
        work with an FMU inside.
        """
        f = self._fmu
        names = self._in_names + self._param_om
        real = {n: np.real(inputs[n]) for n in names}
        imag = {n: np.imag(inputs[n]) for n in names}
        self._load_inputs(real)
        f.evaluate()
        base = self._fmu_outputs()
        d_in = np.stack([imag[n] / self._in_scale[k][0] for k, n in enumerate(self._in_names)], axis=0) \
            if self._in_names else np.zeros((0, f.num_nodes))
        tangent = np.zeros_like(base)
        if np.any(d_in):
            tangent += self._directional(real, d_in)
        for i, pname in enumerate(self._param_om):
            dp = float(imag[pname][0])
            if dp:
                tangent += dp * self._param_slope(real, i)
        self._load_inputs(real)  # leave the FMU at the real point
        f.evaluate()
        f.holds_in_buf = f.array_mode
        for k, name in enumerate(self._out_names):
            factor, offset = self._out_scale[k]
            outputs[name] = (base[k] + offset) * factor + 1j * (tangent[k] * factor)

    def _fmu_outputs(self):
        """Copy of the current outputs as (n_out, nn), in FMU units."""
        f = self._fmu
        return f.out_buf.copy() if f.array_mode else f.out_buf.T.copy()

    def _directional(self, real, d_in):
        """J . d_in for a direction in FMU input units, shape (n_in, nn) -> (n_out, nn)."""
        f = self._fmu
        nn = f.num_nodes
        if f.provides_dd and f.array_mode:
            seed = np.ascontiguousarray(d_in, dtype=float).ravel()
            sens = np.zeros(len(f.out_vars) * nn)
            dbl = POINTER(c_double)
            st = f._dd(f.inst, f.out_vrs, len(f.out_vars), f.in_vrs, len(f.in_vars), seed.ctypes.data_as(dbl),
                       seed.size, sens.ctypes.data_as(dbl), sens.size)
            if st > 1:
                f._fail("fmi3GetDirectionalDerivative", st)
            return sens.reshape(len(f.out_vars), nn)
        if f.provides_dd:
            n_in, n_out = len(f.in_vars), len(f.out_vars)
            out = np.zeros((n_out, nn))
            seed, sens = np.zeros(n_in), np.zeros(n_out)
            dbl = POINTER(c_double)
            ps, pv = seed.ctypes.data_as(dbl), sens.ctypes.data_as(dbl)
            for j in range(nn):
                if not d_in[:, j].any():
                    continue
                f.set_inputs_only(j)
                seed[:] = d_in[:, j]
                if f.version == 3:
                    st = f._dd(f.inst, f.out_vrs, n_out, f.in_vrs, n_in, ps, n_in, pv, n_out)
                else:
                    st = f._dd(f.inst, f.out_vrs, n_out, f.in_vrs, n_in, ps, pv)
                if st > 1:
                    f._fail("GetDirectionalDerivative", st)
                out[:, j] = sens
            return out
        # No derivatives: central difference along the direction.
        x = f.in_buf.copy()
        step = self.options["fd_step"] * max(1.0, float(np.max(np.abs(x)))) / float(np.max(np.abs(d_in)))
        direction = d_in if f.array_mode else d_in.T
        res = []
        for sgn in (1.0, -1.0):
            f.in_buf[...] = x + sgn * step * direction
            f.evaluate()
            res.append(self._fmu_outputs())
        f.in_buf[...] = x
        return (res[0] - res[1]) / (2.0 * step)

    def _param_slope(self, real, i):
        """d outputs / d parameter i by central differences (parameters are not FMI 'knowns')."""
        name = self._param_om[i]
        p0 = float(real[name][0])
        h = self.options["fd_step"] * max(1.0, abs(p0))
        res = []
        for sgn in (1.0, -1.0):
            shifted = dict(real)
            shifted[name] = np.array([p0 + sgn * h])
            self._load_inputs(shifted)
            self._fmu.evaluate()
            res.append(self._fmu_outputs())
        self._load_inputs(real)
        return (res[0] - res[1]) / (2.0 * h)

    def compute_partials(self, inputs, partials):
        f = self._fmu
        if not self._pairs:
            return
        if self.under_complex_step:
            inputs = {n: np.real(inputs[n]) for n in self._in_names + self._param_om}
        if f.holds_in_buf:
            self._last_set = f.in_buf.copy()  # what the FMU holds, before in_buf is reloaded
            f.holds_in_buf = False
        self._load_inputs(inputs)
        if not f.provides_dd:
            self._fd_partials(partials)
        elif f.array_mode:
            # Bytes, not values: the question is whether the FMU holds exactly these inputs.
            if self._last_set is None or self._last_set.tobytes() != f.in_buf.tobytes():
                f.set_inputs_only()
                self._last_set = f.in_buf.copy()
            for dd in self._ptrs["dd"]:
                st = dd()
                if st > 1:
                    f._fail("fmi3GetDirectionalDerivative", st)
            sens = self._sens.reshape(-1)
            for (of, wrt, k, c, rows, cols), at in zip(self._pairs, self._scatter_flat):
                partials[of, wrt] = self._unit_scaled(sens[at], k, c)
        else:
            self._loop_partials(partials)

    def _fd_partials(self, partials):
        """Colored central differences: two evaluations per color, relative steps per column."""
        f = self._fmu
        nn = f.num_nodes
        x = f.in_buf.copy()
        x_stacked = x if f.array_mode else x.T  # (n_in, nn), the layout of the global columns
        steps = self.options["fd_step"] * np.maximum(1.0, np.abs(x_stacked)).ravel()
        for ci, seed in enumerate(self._seeds):
            d = (seed * steps).reshape(len(f.in_vars), nn)
            res = []
            for sgn in (1.0, -1.0):
                f.in_buf[...] = x + sgn * (d if f.array_mode else d.T)
                f.evaluate()
                res.append(self._fmu_outputs().ravel())
            self._sens[ci] = 0.5 * (res[0] - res[1])
        f.in_buf[...] = x
        f.evaluate()  # leave the FMU at the unperturbed point
        self._last_set = x.copy() if f.array_mode else None
        for p, (of, wrt, k, c, rows, cols) in enumerate(self._pairs):
            ci, gr, gc = self._scatter[p]
            partials[of, wrt] = self._unit_scaled(self._sens[ci, gr] / steps[gc], k, c)

    def _loop_partials(self, partials):
        f = self._fmu
        for j, calls in enumerate(self._ptrs["dd"]):
            f.set_inputs_only(j)
            for dd in calls:
                st = dd()
                if st > 1:
                    f._fail("GetDirectionalDerivative", st)
        for of, wrt, k, c, rows, cols in self._pairs:
            sens = next(g[1] for g in self._groups if c in g[2])
            partials[of, wrt] = self._unit_scaled(sens[:, k], k, c)

    def _unit_scaled(self, values, k, c):
        if self._identity:
            return values
        return values * (self._out_scale[k][0] / self._in_scale[c][0])

    # -- life cycle ----------------------------------------------------------------

    def _close_fmu(self):
        self._fast = None
        if self._fmu is not None:
            self._fmu.close()
            self._fmu = None

    def cleanup(self):
        super().cleanup()
        self._close_fmu()
