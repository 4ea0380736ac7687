"""The raw calls of an evaluation: set, step, get and directional derivatives of every node.

fmpy's Python wrappers build lists and convert arguments on every call; here each call of the hot
path is bound once, as an argument-free callable over ctypes objects that alias preallocated
numpy buffers (see docs/fmu-interface.md). `RawCalls` is the part of `FMUInstance` that does this;
the instance's life cycle (`mdo.fmu.instance`) sets up what it reads: `fmu` (fmpy's object),
`in_vars`/`out_vars`, `num_nodes`, `array_mode`, `provides_dd`, `kind`, `version`, `messages`.
"""
from __future__ import annotations

import ctypes
import functools
from ctypes import POINTER, c_bool, c_double, c_uint, pointer

import numpy as np

from mdo.errors import FMUError
from mdo.fmu.description import Variable
from mdo.fmu.status import DISCARD, ERROR, FMUEvaluationError, FMUOutputError, status_name


class RawCalls:
    """Buffers and bound calls of one instantiated FMU (a mixin of FMUInstance)."""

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
        """An evaluation call returned `status` (> Warning): Discard and Error are the point's failure
        (FMUEvaluationError, an AnalysisError), Fatal the instance's (FMUError)."""
        raise self._error(what, status)

    def _error(self, what, exc_or_status) -> FMUError:
        if isinstance(exc_or_status, int):
            detail = f"returned {status_name(exc_or_status)}"
        else:
            detail = f"failed: {exc_or_status}"
        recent = list(self.messages)[-5:] if self.messages else []
        self.messages.clear()  # the next failure reports its own messages, not these again
        logtxt = ("; FMU log: " + " | ".join(recent)) if recent else "; the FMU logged nothing"
        cls = FMUEvaluationError if isinstance(exc_or_status, int) and exc_or_status in (DISCARD, ERROR) \
            else FMUError
        return cls(f"{what} {detail}{logtxt}", file=str(self.path))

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
        for calls in self._node_calls:
            set_node, get_node = calls
            st = set_node()
            if st > 1:
                self._fail(f"SetReal/SetFloat64 at node {self._node_calls.index(calls)}", st)
            if step is not None:
                self._step()
            st = get_node()
            if st > 1:
                self._fail(f"GetReal/GetFloat64 at node {self._node_calls.index(calls)}", st)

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
