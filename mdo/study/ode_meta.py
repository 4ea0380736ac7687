"""What a study learns from the ODE a phase names: the class (imported from its `module:Class` path), its
variables with their units (the ODE set up once, at one node), and the physical domain of its inputs that
the class may declare as `input_domain = {name: (low, high)}`."""
from __future__ import annotations

import importlib
import os
import sys

from mdo.study.yamlio import Section


class ODEMeta:
    """The variables, units and physical domain of a phase's ODE, and the phase's states as they are read."""

    def __init__(self, cls, options):
        from mdo.propagation.fast_ode import FastODE

        ev = FastODE(cls, options, 1)
        self.inputs = {k: m["units"] for k, m in ev.input_meta.items()}
        self.outputs = {k: m["units"] for k, m in ev.output_meta.items() if "." not in k}
        self._out_meta = ev.output_meta
        self.rates = ev.state_rate_sources()
        self.states: dict[str, str | None] = {}  # the phase's states, filled as they are read
        self.domain = dict(getattr(cls, "input_domain", {}) or {})

    def __copy__(self):
        new = object.__new__(ODEMeta)
        new.__dict__.update(self.__dict__)
        new.states = {}
        return new

    def state_units(self, name):
        """Units of a state: the ODE input's, else those its rate source declares (as the transcription does)."""
        from mdo.transcription.ode_binding import rate_units

        if name in self.inputs:
            return self.inputs[name]
        if name in self.rates:
            return rate_units(self._out_meta[self.rates[name]])
        return None

    def units(self, name):
        if name in self.states:
            return self.states[name]
        return self.inputs[name] if name in self.inputs else self.outputs.get(name)

    def knows(self, name):
        return name in self.states or name in self.inputs or name in self.outputs


_META_CACHE: dict = {}


def ode_meta(cls, options) -> "ODEMeta":
    """The ODE's variables and units, set up once per (class, options) in a process (a study is often read
    many times: by each worker, by `mdo report`); each study gets its own copy for its states."""
    import copy

    key = (cls, repr(sorted(options.items())))
    if key not in _META_CACHE:
        _META_CACHE[key] = ODEMeta(cls, options)
    return copy.copy(_META_CACHE[key])


def import_ode(sec: Section, key: str, raw: str, what: str = "ODE"):
    if not isinstance(raw, str) or raw.count(":") != 1:
        raise sec.error(key, f"an import path 'package.module:Class' expected, found {raw!r}")
    mod, _, cls = raw.partition(":")
    # an ODE module that sits next to its study imports without setting PYTHONPATH
    here = os.path.dirname(os.path.abspath(sec.ctx.file))
    if here not in sys.path:
        sys.path.append(here)
    try:
        module = importlib.import_module(mod)
    except ImportError as err:
        raise sec.error(key, f"the {what} module {mod!r} does not import: {err}") from None
    except Exception as err:  # the module is there but raises while it is imported
        raise sec.error(key, f"the {what} module {mod!r} does not import: {type(err).__name__}: {err}") from None
    obj = getattr(module, cls, None)
    if obj is None:
        raise sec.error(key, f"module {mod!r} has no {cls!r}")
    from openmdao.core.system import System

    if not (isinstance(obj, type) and issubclass(obj, System)):
        raise sec.error(key, f"{raw!r} is not an OpenMDAO Group or Component class (found a "
                             f"{type(obj).__name__})")
    return obj


def in_domain(sec, key, meta: ODEMeta, name, value, what):
    lo, hi = meta.domain.get(name, (None, None))
    if value is None:
        return
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        rng = f"[{'-inf' if lo is None else f'{lo:g}'}, {'inf' if hi is None else f'{hi:g}'}]"
        units = f" {meta.units(name)}" if meta.units(name) else ""
        raise sec.error(key, f"{what} {value:g}{units} of {name!r} is physically impossible for the model: its "
                             f"domain is {rng}")
