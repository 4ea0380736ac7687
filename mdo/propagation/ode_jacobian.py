"""The Jacobian of an ODE group's outputs at every node, from its components' own partials.

A `FastODE` runs the group's components in execution order on plain dicts; `ODEJacobian` runs
them the same way and, after each component's `compute`, its `compute_partials`, and carries the
derivatives of every variable with respect to chosen promoted inputs forward through the
connections (forward-mode chain rule, unit conversions included). What comes out is, for each
chosen output, its derivative with respect to each chosen input at the same node -- the block
the Runge-Kutta sensitivities need (`mdo.propagation.sensitivity`).

The ODE convention (dymos's) is assumed: an output at node n depends on the dynamic inputs at
node n only, and on static inputs (parameters without a node axis). Entries of a declared partial
that couple two different nodes are therefore dropped. Components whose partials OpenMDAO
approximates (declare_partials(method='fd'/'cs')) have no compute_partials to call: they are
refused with a message pointing at the finite-difference derivatives.

Tangents are held as (nn, m, ncol) arrays for a dynamic variable of m values per node, and
(1, m, ncol) for a static one (broadcast over the nodes); ncol is the number of seed columns:
one per dynamic chosen input (the derivative with respect to its value at the same node) and one
per element of a static chosen input. The partials of a component between variables of one value
per node (nearly all of an ODE's) are assembled into one (nn, n_out, n_in) array per call and
applied to the stacked input tangents by one batched matrix product; any other declaration goes
entry group by entry group.
"""
from __future__ import annotations

import numpy as np
import openmdao.api as om

from mdo.errors import InputError
from mdo.propagation import openmdao_adapter as omi


class _Partials(dict):
    """The `partials` argument of one component's compute_partials: (of, wrt) relative names ->
    the subjacobian's values (nnz values for a sparse declaration, (size_of, size_wrt) dense), as
    the component set them (a scalar, or an array of the declared size); declared constant
    values (never set by compute_partials) are there from the start. A plain dict: a
    compute_partials sets tens of entries per call, at C speed."""


def _dynamic_names(ev, other) -> set[str]:
    """Absolute names of the variables with a node axis: leading dimension num_nodes in ev and
    other.num_nodes in other (two builds of the same group at different sizes)."""
    out = set()
    for io in ("input", "output"):
        m1 = omi.all_meta(ev.problem.model, io)
        m2 = omi.all_meta(other.problem.model, io)
        for name, meta in m1.items():
            s1, s2 = tuple(meta["shape"]), tuple(m2.get(name, {}).get("shape", ()))
            if s1 and s2 and s1[0] == ev.num_nodes and s2[0] == other.num_nodes and s1[1:] == s2[1:]:
                out.add(name)
    return out


class _Var:
    __slots__ = ("dynamic", "m")

    def __init__(self, dynamic, m):
        self.dynamic, self.m = dynamic, m


class ODEJacobian:
    """evaluate() -> per-node derivatives of outputs `of` w.r.t. promoted inputs `wrt`.

    ev: the FastODE whose current inputs are the point (set them with ev.set_input first);
    other: a FastODE of the same group at another node count (tells node axes from static
    shapes). Seed columns: `columns[name]` gives the slice of each wrt input.
    """

    def __init__(self, ev, other, wrt, of):
        self.ev = ev
        self.nn = nn = ev.num_nodes
        self.of = list(of)
        dyn = _dynamic_names(ev, other)
        self._vars: dict[tuple[int, str], _Var] = {}
        for st in ev.steps:
            pre = st.comp.pathname + "."
            for d in (st.inputs, st.outputs):
                for rel, val in d.items():
                    dynamic = (pre + rel) in dyn
                    m = int(np.size(val)) // nn if dynamic else int(np.size(val))
                    self._vars[(id(d), rel)] = _Var(dynamic, m)
        # seed columns
        self.columns: dict[str, slice] = {}
        ncol = 0
        seeds = []
        for name in wrt:
            targets = ev._targets.get(name)
            if targets is None:
                raise InputError(f"ODE has no promoted input {name!r}; inputs are {sorted(ev._targets)}",
                                 key=name)
            values, key, *_ = targets[0]  # (values, key, factor, offset): FastODE._targets
            v0 = self._vars[(id(values), key)]
            n = 1 if v0.dynamic else v0.m
            if v0.dynamic and v0.m != 1:
                raise InputError(f"ODE input {name!r} has {v0.m} values per node; exact propagation "
                                 "derivatives take inputs of one value per node", key=name)
            self.columns[name] = slice(ncol, ncol + n)
            seeds.append((targets, ncol, n, v0))
            ncol += n
        self.ncol = ncol
        # constant seed tangents per target (the unit conversion factor applied)
        self._seeds = []
        for targets, c0, n, v0 in seeds:
            for d, k, fac, _ in targets:
                if v0.dynamic:
                    t = np.zeros((1, 1, ncol))
                    t[0, 0, c0] = fac
                else:
                    t = np.zeros((1, n, ncol))
                    t[0, np.arange(n), c0 + np.arange(n)] = fac
                self._seeds.append(((id(d), k), t))
        self._plans = [self._component_plan(st) for st in ev.steps]
        self._of_slots = []
        for name in self.of:
            d, k = ev.output_slot(name)
            var = self._vars[(id(d), k)]
            if not var.dynamic or var.m != 1:
                raise InputError(f"ODE output {name!r} must have one value per node for exact "
                                 "propagation derivatives", key=name)
            self._of_slots.append((id(d), k))

    # ------------------------------------------------------------ set-up
    def _component_plan(self, st):
        comp = st.comp
        if omi.approximated(comp):
            raise InputError(f"{comp.pathname} ({type(comp).__name__}) has partials approximated by "
                             "OpenMDAO (method 'fd' or 'cs'): the exact propagation derivatives need every "
                             "component's compute_partials; use derivatives='fd' for this phase",
                             key=comp.pathname)
        pre = comp.pathname + "."
        n = len(pre)
        partials = _Partials()
        pairs = []
        nn = self.nn
        for of_abs, wrt_abs, meta in omi.declared_partials(comp):
            of, wrt = of_abs[n:], wrt_abs[n:]
            if wrt in st.outputs or of not in st.outputs or wrt not in st.inputs:
                continue  # the -1 diagonal of an explicit output, or nothing we carry
            shape = tuple(meta["shape"])
            rows, cols = meta.get("rows"), meta.get("cols")
            val = meta.get("val")
            if rows is None and meta.get("diagonal"):
                rows = cols = np.arange(shape[0])  # declared diagonal: one value per row
            if rows is not None:
                arr = np.zeros(len(rows))
                rows, cols = np.asarray(rows), np.asarray(cols)
            else:
                arr = np.zeros(shape)
                rows, cols = np.unravel_index(np.arange(shape[0] * shape[1]), shape)
            if val is not None:
                arr[...] = np.broadcast_to(np.asarray(val, dtype=float).reshape(arr.shape)
                                           if np.size(val) == arr.size else np.asarray(val, dtype=float),
                                           arr.shape)
            dict.__setitem__(partials, (of, wrt), arr)
            vo, vi = self._vars[(id(st.outputs), of)], self._vars[(id(st.inputs), wrt)]
            if not vo.dynamic and vi.dynamic:
                raise InputError(f"{comp.pathname}: output {of!r} has no node axis but depends on the "
                                 f"node-wise input {wrt!r}; exact propagation derivatives need a "
                                 "node-wise ODE", key=comp.pathname)
            flat_idx = np.arange(rows.size)
            no, a = (rows // vo.m, rows % vo.m) if vo.dynamic else (np.zeros_like(rows), rows)
            ni, b = (cols // vi.m, cols % vi.m) if vi.dynamic else (None, cols)
            keep = (no == ni) if vi.dynamic else np.ones(rows.size, dtype=bool)
            groups = []
            for aa in np.unique(a[keep]):
                for bb in np.unique(b[keep & (a == aa)]):
                    sel = keep & (a == aa) & (b == bb)
                    nodes = no[sel] if vo.dynamic else None
                    vidx = flat_idx[sel]
                    if vo.dynamic and nodes.size == nn and np.array_equal(nodes, np.arange(nn)):
                        nodes = None  # every node, in order
                    if vidx.size == arr.size and np.array_equal(vidx, np.arange(arr.size)):
                        vidx = None
                    groups.append((int(aa), int(bb), nodes, vidx))
            simple = (vo.dynamic and vo.m == 1 and vi.m == 1 and len(groups) == 1
                      and groups[0][2] is None and groups[0][3] is None)
            pairs.append(((id(st.outputs), of), (id(st.inputs), wrt), (of, wrt), vo, groups, simple))
        compute_partials = None if isinstance(comp, om.ExecComp) else st.compute_partials
        if compute_partials is None and pairs:
            raise InputError(f"{comp.pathname} is an ExecComp: its partials need OpenMDAO's vectors; "
                             "use derivatives='fd' for this phase", key=comp.pathname)
        pulls = [((id(st.inputs), rel), (id(sdict), skey), fac, idx)
                 for rel, sdict, skey, fac, off, idx in st.pulls]
        for *_, idx in st.pulls:
            if idx is not None:
                raise InputError(f"{comp.pathname}: a connection with src_indices inside the ODE is not "
                                 "supported by the exact propagation derivatives; use derivatives='fd'",
                                 key=comp.pathname)
        # the block of one-value-per-node pairs: (nn, n_out, n_in) values times stacked input tangents
        souts = sorted({p[0] for p in pairs if p[5]}, key=str)
        sins = sorted({p[1] for p in pairs if p[5]}, key=str)
        block = None
        if souts:
            V = np.zeros((nn, len(souts), len(sins)))
            entries = [(p[2], souts.index(p[0]), sins.index(p[1])) for p in pairs if p[5]]
            block = (V, souts, sins, entries, np.zeros((nn, len(sins), self.ncol)))
        rest = [p for p in pairs if not p[5]]
        return st, partials, pairs, pulls, compute_partials, block, rest

    # ------------------------------------------------------------ use
    def evaluate(self, computed: bool = False) -> np.ndarray:
        """Run every component (values as FastODE.evaluate) and return dF (len(of), ncol, nn).

        computed=True: the components' outputs already hold this point's values (a kernel of the
        same FastODE, compiled or not, was just called at it); only their inputs are gathered
        from them for compute_partials, no compute runs again."""
        ev = self.ev
        nn = self.nn
        ncol = self.ncol
        T: dict = {}
        for key, t in self._seeds:
            T[key] = t
        plan = ev._eval_plan or ev._plan()
        for (st, ins, outs, plain, other, compute), (_, partials, pairs, pulls, cpart, block, rest) \
                in zip(plan, self._plans):
            for d, rel, sdict, skey in plain:
                d[rel] = sdict[skey]
            for rel, sdict, skey, fac, off, idx in other:
                v = sdict[skey]
                ins[rel] = v if (fac == 1.0 and off == 0.0) else (v + off) * fac
            if not computed:
                if compute is None:
                    ev._compute_with_vectors(st)
                else:
                    compute(ins, outs)
            live = False
            for dst, src, fac, _ in pulls:
                t = T.get(src)
                if t is not None:
                    T[dst] = t if fac == 1.0 else t * fac
                    live = True
            if not live and not any(p[1] in T for p in pairs):
                continue
            cpart(ins, partials)
            if block is not None:
                V, souts, sins, entries, Tin = block
                for pkey, o, i in entries:
                    V[:, o, i] = partials[pkey]
                for i, key in enumerate(sins):
                    t = T.get(key)
                    Tin[:, i, :] = 0.0 if t is None else t[:, 0, :]
                Tout = V @ Tin
                for o, key in enumerate(souts):
                    T[key] = Tout[:, o:o + 1, :]
            for okey, ikey, pkey, vo, groups, _ in rest:
                ti = T.get(ikey)
                if ti is None:
                    continue
                vals = partials[pkey]
                if type(vals) is not float:
                    vals = np.asarray(vals)
                    if vals.ndim > 1:
                        vals = vals.reshape(-1)
                to = T.get(okey)
                if to is None:
                    to = T[okey] = np.zeros((nn if vo.dynamic else 1, vo.m, ncol))
                for a, b, nodes, vidx in groups:
                    v = vals if (vidx is None or np.size(vals) == 1) else vals[vidx]
                    v = np.reshape(v, (-1, 1))
                    src = ti[:, b, :]
                    if nodes is None:
                        to[:, a, :] += v * src
                    else:
                        to[nodes, a, :] += v * (src if src.shape[0] == 1 else src[nodes])
        out = np.zeros((len(self.of), self.ncol, nn))
        for i, key in enumerate(self._of_slots):
            t = T.get(key)
            if t is not None:
                out[i] = t[:, 0, :].T
        return out
