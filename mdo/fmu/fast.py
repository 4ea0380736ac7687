"""The generated fast compute of FMUComponent: FMI 3 array FMUs without unit conversion or
parameter inputs (the engine surrogate).

This module can be deleted: FMUComponent then always takes its general compute, with the same
results (the same FMU calls on the same values) at a higher fixed cost per call.
"""
from __future__ import annotations

import logging
import sys

import numpy as np

log = logging.getLogger("mdo.fmu")

# The fast compute reuses an output block once sys.getrefcount says only its ring refers to it.
# That count is exact in CPython with the GIL; elsewhere the fast compute copies instead.
_REFCOUNTS_EXACT = sys.implementation.name == "cpython" and getattr(sys, "_is_gil_enabled", lambda: True)()
# The fast ODE evaluator holds one call's outputs while the next runs (two blocks in turn); eight
# leave room for callers that keep a few calls' outputs.
_RING_MAX = 8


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


def make_fast_compute(comp):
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
    f = comp.instance
    if f is None or not comp.options["fast_path"] or not f.array_mode or not comp._identity \
            or comp._param_names:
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
    n_out = len(comp._out_names)
    lines = ["def fast_compute(inputs, outputs):"]
    # Inputs: a memoryview slice assignment copies a float64 array of the row's shape for
    # ~0.07 us against ~0.09 for ndarray assignment (half of that for an array exported before,
    # about the same for a fresh one); it refuses anything else (another dtype or byte order,
    # a shape to broadcast, a scalar), and then numpy assigns every row, converting as ever.
    if comp._in_names:
        lines.append("    try:")
        for k, (row, name) in enumerate(zip(f.in_buf, comp._in_names)):
            ns[f"r{k}"], ns[f"m{k}"] = row, memoryview(row)
            lines.append(f"        m{k}[:] = inputs[{name!r}]")
        lines += ["    except (TypeError, ValueError, NotImplementedError):"]
        lines += [f"        r{k}[...] = inputs[{name!r}]" for k, name in enumerate(comp._in_names)]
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
    lines += [f"    outputs[{name!r}] = v[{k}]" for k, name in enumerate(comp._out_names)]
    lines.append("    fmu.holds_in_buf = True")
    exec(compile("\n".join(lines), f"<FMUComponent fast compute {f.path.name}>", "exec"), ns)
    if ring is not None:
        spare()  # the first block, so the first call finds it
    fast = ns["fast_compute"]
    fast.ring = ns["ring"]  # for inspection (tests): the blocks in use
    return fast
