"""Fast evaluation of an ODE group, derived from the group itself.

The group is built once per batch size in a private Problem. From it we read
the leaf components in execution order and, for each component input, where
its value comes from: another component's output (with unit conversion if
the units differ) or a promoted group input that the caller supplies (else its
default). Evaluation then calls each component's `compute` on plain dicts of
numpy arrays: no physics is copied, and OpenMDAO's per-call framework cost is
not paid at every Runge-Kutta stage.

Components whose `compute` needs OpenMDAO vectors (ExecComp) are driven
through their own vectors instead, which is slower but still correct.

What is read from OpenMDAO's internals goes through `mdo.propagation.openmdao_adapter`.
"""
from __future__ import annotations

import logging
from typing import Any, NamedTuple

import numpy as np
import openmdao.api as om
from openmdao.core.component import Component
from openmdao.utils.units import unit_conversion

from mdo.errors import InputError
from mdo.propagation import openmdao_adapter as omi
from mdo.propagation.rhs_kernels import build_fused_kernel, build_generic_kernel
from mdo.propagation.table_kernels import fast_methods

_log = logging.getLogger(__name__)


_WRAP = "ode"


def _ambiguous_inputs(model) -> dict:
    """After a failed setup: promoted inputs of several targets with different units or values ->
    (value, units) of the first target."""
    out = {}
    meta = omi.all_meta(model, "input")
    local = omi.local_meta(model, "input")
    for prom, names in omi.promoted_inputs(model):
        if len(names) < 2:
            continue
        units = [meta[a]["units"] for a in names]
        vals = [np.asarray(local[a]["val"], dtype=float) for a in names]
        if len(set(units)) > 1 or any(v.shape != vals[0].shape or not np.array_equal(v, vals[0])
                                      for v in vals[1:]):
            out[prom] = (vals[0], units[0])
    return out


class Pull(NamedTuple):
    """Where a component input's value comes from: another component's output, ``src[key]``, times
    ``factor`` after adding ``offset`` (a unit conversion), at the flat indices ``index`` (None: all)."""
    rel: str
    src: dict
    key: str
    factor: float
    offset: float
    index: np.ndarray | None


class _Step:
    """One component of the ODE: its inputs and outputs as plain dicts, where its inputs come from, and
    the compute and compute_partials to call on them (the component's own, or a batched equivalent from
    `mdo.propagation.table_kernels` giving the same results)."""
    __slots__ = ("comp", "inputs", "outputs", "pulls", "vector_mode", "compute", "compute_partials")

    def __init__(self, comp, inputs, outputs, vector_mode):
        self.comp = comp
        self.inputs = inputs
        self.outputs = outputs
        self.pulls: list[Pull] = []
        self.vector_mode = vector_mode
        fast = None if vector_mode else fast_methods(comp)
        self.compute, self.compute_partials = fast or (comp.compute, getattr(comp, "compute_partials", None))


def _needs_vectors(comp) -> bool:
    return isinstance(comp, om.ExecComp)


class FastODE:
    """Evaluate ode_class(num_nodes=num_nodes, **ode_options) without run_model (a Group, or a
    single component).

    set_input(name, value) sets a promoted input; evaluate() runs every
    component; output(name) reads a promoted output. Values are in the units
    the promoted name has in the group (the units `get_val` reports).
    """

    def __init__(self, ode_class, ode_options: dict | None, num_nodes: int):
        self.num_nodes = int(num_nodes)
        opts = dict(ode_options or {})
        #: promoted input -> (value, units) given to set_input_defaults: inputs promoted from several
        #: targets whose units or values differ, which OpenMDAO refuses to guess
        self.ambiguous: dict[str, tuple] = {}
        prob, wrapped = self._problem(ode_class, opts, {})
        try:
            prob.setup(check=False)
            prob.final_setup()
        except RuntimeError:
            self.ambiguous = _ambiguous_inputs(prob.model)
            if not self.ambiguous:
                raise
            # as a dymos phase does by connecting its states and controls: one source per name, in
            # the first target's units
            prob, wrapped = self._problem(ode_class, opts, self.ambiguous)
            prob.setup(check=False)
            prob.final_setup()
        # names as the ODE itself has them, without the wrapper's prefix (the Phase adds the ODE as
        # its subsystem 'ode' unwrapped)
        strip = len(_WRAP) + 1 if wrapped else 0
        self.problem = prob
        model = prob.model
        meta_in = omi.all_meta(model, "input")
        meta_out = omi.all_meta(model, "output")
        conns = omi.connections(model)
        self.steps: list[_Step] = []
        out_home: dict[str, tuple[dict, str]] = {}
        # promoted input -> list of (values, key, factor, offset), values[key] a component input: plain tuples,
        # unpacked on the hot path (set_input, the exact sensitivities), where CPython unpacks an exact tuple
        # in about half the time of a NamedTuple
        self._targets: dict[str, list[tuple[dict, str, float, float]]] = {}
        self.input_meta: dict[str, dict[str, Any]] = {}
        self.output_meta: dict[str, dict[str, Any]] = {}
        for comp in model.system_iter(recurse=True, typ=Component):
            if comp.pathname.startswith("_auto_ivc"):
                continue
            if not isinstance(comp, om.ExplicitComponent):
                raise InputError(f"the fast ODE evaluator supports explicit components only; "
                                 f"{comp.pathname} is {type(comp).__name__}", key=comp.pathname)
            vec = _needs_vectors(comp)
            pre = comp.pathname + "."
            in_names, out_names = omi.variable_names(comp, "input"), omi.variable_names(comp, "output")
            ins = {}
            for rel in in_names:
                ins[rel] = np.array(prob.get_val(pre + rel), dtype=float)
            outs = {rel: np.array(prob.get_val(pre + rel), dtype=float) for rel in out_names}
            step = _Step(comp, ins, outs, vec)
            for rel in in_names:
                abs_in = pre + rel
                src = conns[abs_in]
                tgt_units = meta_in[abs_in]["units"]
                src_units = meta_out[src]["units"]
                fac, off = 1.0, 0.0
                if tgt_units != src_units and tgt_units is not None and src_units is not None:
                    fac, off = unit_conversion(src_units, tgt_units)
                idx = omi.src_indices(model, abs_in)
                if src.startswith("_auto_ivc."):
                    prom = omi.promoted_name(model, abs_in, "input")
                    if prom not in self.input_meta:
                        self.input_meta[prom] = {"units": src_units,
                                                 "shape": tuple(meta_out[src]["shape"]),
                                                 "default": np.array(prob.get_val(prom), dtype=float),
                                                 "tags": set(meta_in[abs_in].get("tags", ()))}
                    if idx is not None:
                        raise InputError(f"promoted ODE input {prom} with src_indices is not supported "
                                         "by the fast evaluator", key=prom)
                    self._targets.setdefault(prom, []).append((ins, rel, fac, off))
                    ins[rel] = self._convert(self.input_meta[prom]["default"], fac, off)
                else:
                    sdict, skey = out_home[src]
                    step.pulls.append(Pull(rel, sdict, skey, fac, off, idx))
            for rel in out_names:
                abs_out = pre + rel
                out_home[abs_out] = (outs, rel)
                prom = omi.promoted_name(model, abs_out, "output")
                self.output_meta[prom] = {"units": meta_out[abs_out]["units"],
                                          "shape": tuple(meta_out[abs_out]["shape"]),
                                          "tags": set(meta_out[abs_out].get("tags", ())),
                                          "abs": abs_out[strip:], "_abs": abs_out}
            self.steps.append(step)
        self._out_home = {prom: out_home[m["_abs"]] for prom, m in self.output_meta.items()}
        self.abs_outputs = {k[strip:]: v for k, v in out_home.items()}
        self._eval_plan = None

    def _problem(self, ode_class, opts, defaults):
        """(Problem, wrapped): the ODE as the model, or inside a wrapper group that promotes all of
        it when it is a bare component or needs input defaults."""
        ode = ode_class(num_nodes=self.num_nodes, **opts)
        wrapped = bool(defaults) or not isinstance(ode, om.Group)
        if wrapped:
            model = om.Group()
            model.add_subsystem(_WRAP, ode, promotes=["*"])
            for prom, (val, units) in defaults.items():
                model.set_input_defaults(prom, val=val, units=units)
            ode = model
        return om.Problem(model=ode, reports=False), wrapped

    @staticmethod
    def _convert(val, fac, off):
        if fac == 1.0 and off == 0.0:
            return val
        return (val + off) * fac

    # ------------------------------------------------------------------ use
    def set_input(self, name: str, value) -> None:
        try:
            targets = self._targets[name]
        except KeyError:
            raise InputError(f"ODE has no promoted input {name!r}; inputs are "
                             f"{sorted(self._targets)}", key=name) from None
        value = np.asarray(value, dtype=float)
        for d, k, fac, off in targets:
            d[k] = self._convert(value, fac, off)

    def output_slot(self, name: str):
        """(dict, key) where a promoted output's latest value lives."""
        try:
            return self._out_home[name]
        except KeyError:
            raise InputError(f"ODE has no promoted output {name!r}; outputs are "
                             f"{sorted(self._out_home)}", key=name) from None

    def _plan(self):
        # Per component: the pulls that are a plain reference copy (most of them) apart from
        # those needing an index or a unit conversion, so the hot loop does no per-pull tests.
        plan = []
        for st in self.steps:
            plain = tuple((st.inputs, rel, sdict, skey) for rel, sdict, skey, fac, off, idx in st.pulls
                          if idx is None and fac == 1.0 and off == 0.0)
            other = tuple(tuple(p) for p in st.pulls  # exact tuples: the loop below unpacks them
                          if not (p.index is None and p.factor == 1.0 and p.offset == 0.0))
            plan.append((st, st.inputs, st.outputs, plain, other,
                         None if st.vector_mode else st.compute))
        self._eval_plan = tuple(plan)
        return self._eval_plan

    def evaluate(self) -> None:
        plan = self._eval_plan or self._plan()
        for st, ins, outs, plain, other, compute in plan:
            for d, rel, sdict, skey in plain:
                d[rel] = sdict[skey]
            for rel, sdict, skey, fac, off, idx in other:
                v = sdict[skey]
                if idx is not None:
                    v = v.ravel()[idx]
                ins[rel] = v if (fac == 1.0 and off == 0.0) else (v + off) * fac
            if compute is None:
                self._compute_with_vectors(st)
            else:
                compute(ins, outs)

    def kernel(self, x_inputs, u_inputs, rate_outputs, fused: bool = True):
        """A right-hand side f(x, u, t, out) for the Runge-Kutta stages (t is not used).

        Row i of x goes to promoted input x_inputs[i] (None: the ODE does not
        read it), row j of u to u_inputs[j]; every component runs; row i of out
        receives promoted output rate_outputs[i]. After a call, output() gives
        the values of that call (until the next one).

        With numba, runs of components that offer a point kernel are compiled
        into one loop over the nodes each (`mdo.propagation.rhs_kernels`); fused=False,
        or nothing to fuse, gives the generic kernel.
        """
        generic = build_generic_kernel(self, x_inputs, u_inputs, rate_outputs)
        if fused:
            fast = build_fused_kernel(self, x_inputs, u_inputs, rate_outputs, generic)
            if fast is not None:
                return fast
        return generic

    @staticmethod
    def _compute_with_vectors(st: _Step) -> None:
        vin, vout = omi.vectors(st.comp)
        for k, v in st.inputs.items():
            vin[k] = v
        st.comp.compute(vin, vout)
        for k in st.outputs:
            st.outputs[k] = np.array(vout[k])

    def output(self, name: str) -> np.ndarray:
        d, k = self.output_slot(name)
        return d[k]

    def abs_output(self, abs_name: str) -> np.ndarray:
        d, k = self.abs_outputs[abs_name]
        return d[k]

    def state_rate_sources(self) -> dict[str, str]:
        """state name -> promoted output tagged dymos.state_rate_source:<state>."""
        found = {}
        for prom, meta in self.output_meta.items():
            for tag in meta["tags"]:
                if tag.startswith("dymos.state_rate_source:"):
                    found[tag.split(":", 1)[1]] = prom
        return found


class FastODECache:
    """One FastODE per batch size for one (ode_class, options)."""

    def __init__(self, ode_class, ode_options: dict | None = None):
        self.ode_class = ode_class
        self.ode_options = dict(ode_options or {})
        self._by_size: dict[int, FastODE] = {}

    def get(self, num_nodes: int) -> FastODE:
        ev = self._by_size.get(int(num_nodes))
        if ev is None:
            ev = FastODE(self.ode_class, self.ode_options, int(num_nodes))
            self._by_size[int(num_nodes)] = ev
            _log.debug("built fast ODE %s for %d nodes", self.ode_class.__name__, num_nodes)
        return ev
