"""Compiled evaluation of pointwise physics, when numba is there.

A discipline component may describe its outputs as one *point function* of one node's input
values (``PointKernel``). The component's own ``compute`` calls that same function on numpy
arrays (ufuncs broadcast over the nodes) and, on the one-node path, on floats with ``math``; the
fast ODE evaluator (``mdo.propagation.fused``) calls it from one compiled loop over the nodes for
a whole run of such components. One description of the physics, three arithmetics.

Why numba: at the batch sizes of a single-shooting search (tens of nodes) a numpy ODE evaluation
is ~80 ufunc calls of ~0.7 us fixed cost each, almost none of it arithmetic; a compiled loop over
the nodes does the same arithmetic in ~1 us. numba compiles the existing Python functions as they
are (no second copy of the physics in C), and ``register_jitable`` leaves them plain Python
functions everywhere else. It is optional: without it (or with ``MDO_JIT=0``) everything runs
through numpy with the same results to round-off.
"""
from __future__ import annotations

import hashlib
import logging
import os
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

_log = logging.getLogger(__name__)

try:  # pragma: no cover - exercised by whichever way the environment is
    import numba
    from numba.extending import register_jitable as _register_jitable
except ImportError:  # pragma: no cover
    numba = None
    _register_jitable = None


def jitable(func):
    """Mark a point function as compilable from compiled code; it stays a plain Python function."""
    if _register_jitable is None:
        return func
    return _register_jitable(func)


def jit_enabled() -> bool:
    """numba is importable and not switched off by the environment variable MDO_JIT=0."""
    return numba is not None and os.environ.get("MDO_JIT", "1").strip() not in ("0", "false", "no", "off")


@dataclass(frozen=True)
class PointKernel:
    """A component's outputs as one function of one node's input values.

    func(*inputs, *consts) returns the outputs in the order of ``outputs`` (a bare value when there
    is one output). It must be marked ``@jitable`` and use only what numba compiles in nopython
    mode (float arithmetic, ``np`` ufuncs on scalars, tuples and arrays of floats as consts).
    valid(*inputs, *valid_consts) -> bool, optional: False for a node the point function does not
    cover (outside a table, below a floor, NaN); the evaluator then takes the component's general
    ``compute`` for that evaluation, so the answer is always the component's.
    Inputs of size 1 (static parameters) are read as their one value at every node.
    """

    func: Callable
    inputs: tuple
    outputs: tuple
    consts: tuple = ()
    valid: Callable | None = None
    valid_consts: tuple = field(default=())


def fingerprint(obj) -> str:
    """A key for a constant baked into compiled code: equal values give equal keys."""
    if isinstance(obj, np.ndarray):
        return f"a{obj.dtype}{obj.shape}{hashlib.sha1(np.ascontiguousarray(obj).tobytes()).hexdigest()}"
    if isinstance(obj, tuple):
        return "(" + ",".join(fingerprint(o) for o in obj) + ")"
    if isinstance(obj, (bool, int, float, np.floating)):
        return repr(float(obj)) if not isinstance(obj, bool) else repr(obj)
    if callable(obj):
        return f"f{getattr(obj, '__module__', '')}.{getattr(obj, '__qualname__', getattr(obj, '__name__', ''))}" \
               f"@{id(obj)}"
    raise TypeError(f"constant of type {type(obj).__name__} cannot be baked into a compiled kernel")


_COMPILED: dict[str, Callable] = {}


def compile_source(source: str, namespace: dict, name: str, key: str) -> Callable:
    """njit the function `name` defined by `source` with globals `namespace`; one compilation per key.

    error_model='numpy': a division by zero gives inf or NaN as in numpy (the candidate is then
    flagged by the propagator), not an exception.
    """
    fn = _COMPILED.get(key)
    if fn is None:
        ns = dict(namespace)
        exec(compile(source, f"<mdo fused kernel {name}>", "exec"), ns)
        fn = numba.njit(ns[name], error_model="numpy", nogil=True)
        _COMPILED[key] = fn
        _log.debug("compiled fused kernel %s (%d lines)", name, source.count("\n") + 1)
    return fn
