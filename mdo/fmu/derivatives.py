"""The FMU component's partials: sparsity, seeds, directional derivatives, finite differences,
and the complex step through an FMU.

Partials come from the FMU's directional derivatives when it offers them (one call per colour of
the node-stacked Jacobian for array FMUs, per colour of one node's inputs for scalar ones), from
coloured central differences otherwise. Tunable parameters that are component inputs are not
FMI 'knowns': their partials are OpenMDAO finite differences. `Derivatives` is the half of
`FMUComponent` that does this (a mixin: it reads the component's mapping of names and units).
"""
from __future__ import annotations

import ctypes
import logging
from ctypes import POINTER, c_double

import numpy as np

from mdo.fmu.colouring import plan_global, plan_per_node

log = logging.getLogger("mdo.fmu")


class Derivatives:
    """Partials and complex step of FMUComponent."""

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
        n_in, n_out = len(f.in_vars), len(f.out_vars)
        if f.array_mode or not f.provides_dd:
            self._seeds, self._sens, self._scatter, self._scatter_flat = plan_global(self._pairs, nn, n_in, n_out)
        else:
            self._groups = plan_per_node(pattern, nn, n_in, n_out)
        self._bind_pointers()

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
