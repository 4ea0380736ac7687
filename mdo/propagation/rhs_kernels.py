"""The propagators' right-hand sides, generated from a FastODE: generic and fused (compiled).

The generic kernel is straight-line Python: each component's inputs from the state and control
rows, the promoted inputs and the earlier outputs, then its compute (at a few microseconds of
component time per stage, the loops, tuple unpacking and calls of a generic evaluation loop
would be a sizeable share).

The fused kernel compiles runs of point-kernel components into one loop each:

A *run* is a maximal sequence of consecutive components (in execution order) that each offer a
``PointKernel`` (``mdo.jit``). For each run one function is generated and compiled with numba:
a loop over the nodes that reads the node's inputs (from the state and control rows, from
promoted inputs, from earlier outputs), calls each component's point function in order, keeps
intermediate values in registers, and writes every output of the run into a buffer row (and the
state rates straight into the caller's ``out``). Components without a point kernel (an FMU, an
ExecComp) run between the runs through their own ``compute``, as in the generic kernel.

If any node fails a component's validity test (outside a table, below a floor, NaN), or an input
has an unexpected length, the run returns False and the whole evaluation is redone by the generic
kernel: the answer is always the components' own.
"""
from __future__ import annotations

import logging
from typing import Any

import numpy as np

from mdo.jit import compile_source, fingerprint, jit_enabled

_log = logging.getLogger(__name__)


def _point_kernel(step, n):
    """The step's PointKernel if the fused loop can run it, else None."""
    if step.vector_mode:
        return None
    get = getattr(step.comp, "point_kernel", None)
    if get is None:
        return None
    pk = get()
    if pk is None:
        return None
    if any(p.index is not None for p in step.pulls):
        return None
    if set(pk.outputs) != set(step.outputs) or not set(pk.inputs) <= set(step.inputs):
        return None
    if any(np.shape(step.outputs[o]) != (n,) for o in pk.outputs):
        return None
    if any(np.size(step.inputs[i]) not in (1, n) for i in pk.inputs):
        return None
    return pk


def _at(arr):
    """Node k of an input array of n values, or its one value (a static parameter): the stride
    s_<arr> is 1 or 0. The generated source does not depend on the number of nodes or on which
    inputs happen to hold one value, so one compilation serves every batch size."""
    return f"{arr}[k * s_{arr}]"


def _conv(expr, fac, off):
    if fac == 1.0 and off == 0.0:
        return expr
    return f"(({expr} + {off!r}) * {fac!r})"


class _Builder:
    def __init__(self, fast, x_inputs, u_inputs, rate_outputs):
        self.fast = fast
        self.ns: dict[str, Any] = {}
        self._refs: dict[int, str] = {}
        # (id(dict), key) -> (promoted name, factor, offset) for every promoted-input target
        self.target_of = {(id(d), k): (prom, f, o) for prom, tg in fast._targets.items() for d, k, f, o in tg}
        self.producer = {}
        for n_st, st in enumerate(fast.steps):
            for rel in st.outputs:
                self.producer[(id(st.outputs), rel)] = (n_st, rel)
        self.x_row = {name: i for i, name in enumerate(x_inputs) if name is not None}
        self.u_row = {name: j for j, name in enumerate(u_inputs) if name is not None}
        self.rate_rows: dict[tuple[int, str], list[int]] = {}
        for i, name in enumerate(rate_outputs):
            d, k = fast.output_slot(name)
            self.rate_rows.setdefault((id(d), k), []).append(i)
        self.rate_outputs = rate_outputs

    def ref(self, obj, prefix):
        name = self._refs.get(id(obj))
        if name is None:
            name = f"{prefix}{len(self._refs)}"
            self._refs[id(obj)] = name
            self.ns[name] = obj
        return name

    def source_of(self, step, rel):
        """Where a step input comes from: ('out', n_step, rel_out, fac, off) or ('prom', name, fac, off)."""
        for prel, sdict, skey, fac, off, _ in step.pulls:
            if prel == rel:
                n_st, orel = self.producer[(id(sdict), skey)]
                return ("out", n_st, orel, fac, off)
        prom, fac, off = self.target_of[(id(step.inputs), rel)]
        return ("prom", prom, fac, off)


def build_generic_kernel(fast, x_inputs, u_inputs, rate_outputs):
    """kernel(x, u, t, out) through every component's own compute."""
    b = _Builder(fast, x_inputs, u_inputs, rate_outputs)
    py = ["def kernel(x, u, t, out):"]
    for i in range(len(fast.steps)):
        _emit_plain_step(b, py, i, {})
    _emit_rates(b, py, set())
    return _define(b, py, "kernel")


def _emit_rates(b, py, done):
    for i, name in enumerate(b.rate_outputs):
        if i not in done:
            d, k = b.fast.output_slot(name)
            py.append(f"    out[{i}] = {b.ref(d, 'd')}[{k!r}]")
    py.append("    return out")


def _define(b, py, kind):
    ns = dict(b.ns)
    exec(compile("\n".join(py), f"<FastODE {kind} {type(b.fast.problem.model).__name__}>", "exec"), ns)
    return ns["kernel"]


def build_fused_kernel(fast, x_inputs, u_inputs, rate_outputs, generic):
    """A kernel(x, u, t, out) with the point-kernel runs compiled, or None if there is nothing to fuse."""
    if not jit_enabled():
        return None
    n = fast.num_nodes
    pks = [_point_kernel(st, n) for st in fast.steps]
    if not any(pks):
        return None
    b = _Builder(fast, x_inputs, u_inputs, rate_outputs)
    # runs: lists of step indices
    runs: list[list[int]] = []
    for i, pk in enumerate(pks):
        if pk is None:
            continue
        if runs and runs[-1][-1] == i - 1:
            runs[-1].append(i)
        else:
            runs.append([i])
    # every output of a fused step gets a buffer row; its view is the output's home after a call
    buf_row: dict[tuple[int, str], tuple[int, int]] = {}
    buffers = []
    for r, idx in enumerate(runs):
        rows = [(i, o) for i in idx for o in pks[i].outputs]
        buf = np.zeros((len(rows), n))
        buffers.append(buf)
        for j, key in enumerate(rows):
            buf_row[key] = (r, j)
    views = {key: buffers[r][j] for key, (r, j) in buf_row.items()}

    py = ["def kernel(x, u, t, out):"]
    rates_done = set()
    for r, idx in enumerate(runs):
        # Python statements for the non-fused steps before this run
        first = idx[0]
        prev_end = runs[r - 1][-1] + 1 if r else 0
        for i in range(prev_end, first):
            _emit_plain_step(b, py, i, views)
        fn, args = _compile_run(b, idx, pks, buf_row, views, rates_done)
        py.append(f"    if not {b.ref(fn, 'R')}(x, u, {', '.join(args + [b.ref(buffers[r], 'B'), 'out'])}):")
        py.append(f"        return {b.ref(generic, 'G')}(x, u, t, out)")
        for i in idx:
            st = fast.steps[i]
            outs = b.ref(st.outputs, "d")
            for o in pks[i].outputs:
                py.append(f"    {outs}[{o!r}] = {b.ref(views[(i, o)], 'V')}")
    for i in range(runs[-1][-1] + 1, len(fast.steps)):
        _emit_plain_step(b, py, i, views)
    _emit_rates(b, py, rates_done)
    kernel = _define(b, py, "fused kernel")
    _log.debug("fused %d of %d ODE components into %d compiled runs", sum(map(len, runs)), len(fast.steps),
               len(runs))
    kernel.fused_runs = tuple(tuple(fast.steps[i].comp.pathname for i in idx) for idx in runs)
    return kernel


def _emit_plain_step(b, py, i, views):
    """A non-fused step in Python: its inputs from x/u rows, promoted dicts, buffers or outputs."""
    st = b.fast.steps[i]
    ins = b.ref(st.inputs, "d")
    for rel in st.inputs:
        src = b.source_of(st, rel)
        if src[0] == "prom":
            _, prom, fac, off = src
            if prom in b.x_row:
                py.append(f"    {ins}[{rel!r}] = {_conv(f'x[{b.x_row[prom]}]', fac, off)}")
            elif prom in b.u_row:
                py.append(f"    {ins}[{rel!r}] = {_conv(f'u[{b.u_row[prom]}]', fac, off)}")
            # else: set_input wrote it into this dict already
            continue
        _, n_st, orel, fac, off = src
        view = views.get((n_st, orel))
        pull = next(p for p in st.pulls if p.rel == rel)
        expr = b.ref(view, "V") if view is not None else f"{b.ref(pull.src, 'd')}[{pull.key!r}]"
        if pull.index is not None:
            expr = f"{expr}.ravel()[{b.ref(pull.index, 'i')}]"
        py.append(f"    {ins}[{rel!r}] = {_conv(expr, fac, off)}")
    if st.vector_mode:
        py.append(f"    {b.ref(b.fast._compute_with_vectors, 'c')}({b.ref(st, 's')})")
    else:
        py.append(f"    {b.ref(st.compute, 'c')}({ins}, {b.ref(st.outputs, 'd')})")


def _compile_run(b, idx, pks, buf_row, views, rates_done):
    """Generate and compile the run of steps idx; returns (compiled function, Python argument
    expressions to pass after x and u)."""
    fast = b.fast
    ns: dict[str, Any] = {"np": np}
    key = []
    ext_args: list[str] = []        # Python expressions, evaluated at call time
    ext_name: dict[str, str] = {}   # Python expression -> numba argument name
    body: list[str] = []
    local: dict[tuple[int, str], str] = {}
    loaded: dict[str, str] = {}     # input expression -> the local it is read into
    uses_x = uses_u = False

    def external(expr):
        name = ext_name.get(expr)
        if name is None:
            name = f"e{len(ext_args)}"
            ext_name[expr] = name
            ext_args.append(expr)
        return name

    def value(step, rel):
        nonlocal uses_x, uses_u
        src = b.source_of(step, rel)
        if src[0] == "out":
            _, n_st, orel, fac, off = src
            if (n_st, orel) in local:
                expr = local[(n_st, orel)]
            else:
                if (n_st, orel) in views:
                    arr = b.ref(views[(n_st, orel)], "V")
                else:
                    pull = next(p for p in step.pulls if p.rel == rel)
                    arr = f"{b.ref(pull.src, 'd')}[{pull.key!r}]"
                expr = _at(external(arr))
            return _conv(expr, fac, off)
        _, prom, fac, off = src
        if prom in b.x_row:
            uses_x = True
            expr = f"x[{b.x_row[prom]}, k]"
        elif prom in b.u_row:
            uses_u = True
            expr = f"u[{b.u_row[prom]}, k]"
        else:
            # set_input keeps the value in the component's units in its input dict
            return _at(external(f"{b.ref(step.inputs, 'd')}[{rel!r}]"))
        return _conv(expr, fac, off)

    def const_names(consts, prefix):
        names = []
        for j, c in enumerate(consts):
            nm = f"{prefix}_{j}"
            ns[nm] = c
            names.append(nm)
            key.append(f"{nm}={fingerprint(c)}")
        return names

    for i in idx:
        st, pk = fast.steps[i], pks[i]
        fname = f"F{i}"
        ns[fname] = pk.func
        key.append(f"{fname}={fingerprint(pk.func)}")
        args = []
        for rel in pk.inputs:
            expr = value(st, rel)
            if expr not in loaded:
                loaded[expr] = f"a{len(loaded)}"
                body.append(f"        {loaded[expr]} = {expr}")
            args.append(loaded[expr])
        if pk.valid is not None:
            vname = f"W{i}"
            ns[vname] = pk.valid
            key.append(f"{vname}={fingerprint(pk.valid)}")
            vargs = args + const_names(pk.valid_consts, f"W{i}c")
            body.append(f"        if not {vname}({', '.join(vargs)}):")
            body.append("            return False")
        outs = [f"o{i}_{j}" for j in range(len(pk.outputs))]
        call = f"{fname}({', '.join(args + const_names(pk.consts, f'F{i}c'))})"
        body.append(f"        {', '.join(outs)} = {call}")  # one output: the bare value
        for o, loc in zip(pk.outputs, outs):
            local[(i, o)] = loc
            _, row = buf_row[(i, o)]
            body.append(f"        B[{row}, k] = {loc}")
            for rr in b.rate_rows.get((id(st.outputs), o), ()):
                body.append(f"        out[{rr}, k] = {loc}")
                rates_done.add(rr)
    head = [f"def run(x, u, {''.join(a + ', ' for a in ext_name.values())}B, out):", "    n = B.shape[1]"]
    if uses_x:
        head.append("    if x.shape[1] != n:\n        return False")
    if uses_u:
        head.append("    if u.shape[1] != n:\n        return False")
    for nm in ext_name.values():
        head.append(f"    s_{nm} = 0 if {nm}.shape[0] == 1 else 1\n"
                    f"    if s_{nm} and {nm}.shape[0] != n:\n        return False")
    src = "\n".join(head + ["    for k in range(n):"] + body + ["    return True"])
    fn = compile_source(src, ns, "run", src + "\n#" + "|".join(key))
    return fn, ext_args
