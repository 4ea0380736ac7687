"""Compiled evaluation of pointwise physics, when numba is there.

A discipline component may describe its outputs as one *point function* of one node's input
values (``PointKernel``). The component's own ``compute`` calls that same function on numpy
arrays (ufuncs broadcast over the nodes) and, on the one-node path, on floats with ``math``; the
fast ODE evaluator (``mdo.propagation.rhs_kernels``) calls it from one compiled loop over the nodes for
a whole run of such components. One description of the physics, three arithmetics.

Why numba: at the batch sizes of a single-shooting search (tens of nodes) a numpy ODE evaluation
is ~80 ufunc calls of ~0.7 us fixed cost each, almost none of it arithmetic; a compiled loop over
the nodes does the same arithmetic in ~1 us. numba compiles the existing Python functions as they
are (no second copy of the physics in C), and ``register_jitable`` leaves them plain Python
functions everywhere else. It is optional: without it (or with ``MDO_JIT=0``) everything runs
through numpy with the same results to round-off.
"""
from __future__ import annotations

import functools
import hashlib
import logging
import os
import sys
import types
from dataclasses import dataclass, field
from pathlib import Path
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


@functools.lru_cache(maxsize=None)
def _file_digest(path: str) -> str:
    try:
        return hashlib.sha1(Path(path).read_bytes()).hexdigest()[:16]
    except OSError:
        return "nofile"


def fingerprint(obj) -> str:
    """A key for a constant baked into compiled code, the same in every process: equal values
    give equal keys, and a Python function's key changes when its module's source file does
    (the compiled code inlines it and whatever it calls there)."""
    if isinstance(obj, np.ndarray):
        return f"a{obj.dtype}{obj.shape}{hashlib.sha1(np.ascontiguousarray(obj).tobytes()).hexdigest()}"
    if isinstance(obj, tuple):
        return "(" + ",".join(fingerprint(o) for o in obj) + ")"
    if isinstance(obj, (bool, int, float, np.floating)):
        return repr(float(obj)) if not isinstance(obj, bool) else repr(obj)
    if callable(obj):
        name = f"{getattr(obj, '__module__', '')}.{getattr(obj, '__qualname__', getattr(obj, '__name__', ''))}"
        code = getattr(obj, "__code__", None)
        if code is None:  # a ufunc or builtin: its name says what it is
            return f"f{name}"
        return f"f{name}:{_file_digest(code.co_filename)}:{hashlib.sha1(code.co_code).hexdigest()[:12]}"
    raise TypeError(f"constant of type {type(obj).__name__} cannot be baked into a compiled kernel")


def cache_dir() -> Path | None:
    """Where compiled kernels are kept between processes (MDO_CACHE_DIR, else the user cache
    directory); None (compile in memory only, with one warning naming the folder) if it cannot be
    written."""
    root = os.environ.get("MDO_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"), "mdo", "kernels")
    path = Path(root)
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / f".probe{os.getpid()}"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        _warn_once(f"unwritable:{path}", "the kernel cache folder %s cannot be written (%s): compiled kernels "
                   "are kept in memory only and compiled again in every process; set MDO_CACHE_DIR to a "
                   "writable folder", path, exc.strerror or exc)
        return None
    return path


_COMPILED: dict[str, Callable] = {}
_WARNED: set[str] = set()


def _warn_once(key: str, msg: str, *args) -> None:
    if key not in _WARNED:
        _WARNED.add(key)
        _log.warning(msg, *args)


def _kernel_files(path: Path) -> list[Path]:
    """The kernel's source and numba's index and data files for it (`__pycache__/<stem>.*`)."""
    cached = path.parent / "__pycache__"
    return [path, *(cached.glob(f"{path.stem}.*") if cached.is_dir() else ())]


def _purge(path: Path) -> None:
    for f in _kernel_files(path):
        try:
            f.unlink()
        except OSError:
            pass


def _write_source(path: Path, text: str) -> None:
    tmp = path.with_suffix(f".{os.getpid()}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)  # atomic: concurrent processes write the same text


def _cache_loads(fn) -> bool:
    """numba's cache index and data files of fn can be read (an emptied or cut-off file raises
    EOFError / UnpicklingError at the first call, in every later process). Reads numba's own
    cache object; where its layout is not the one known here, nothing is checked."""
    cache = getattr(getattr(fn, "_cache", None), "_cache_file", None)
    if cache is None or not hasattr(cache, "_load_index") or not hasattr(cache, "_load_data"):
        return True
    try:
        for name in cache._load_index().values():
            cache._load_data(name)
    except FileNotFoundError:
        return True  # an index entry whose data file is gone: numba recompiles that one itself
    except Exception:  # noqa: BLE001 - any failure to read its own files is what is checked
        return False
    return True


def _load_cached(path: Path, text: str, ns: dict, name: str, digest: str):
    """The kernel's module from its cached source, and the cached njit dispatcher."""
    module = types.ModuleType(f"mdo_kernel_{digest}")
    module.__file__ = str(path)
    module.__dict__.update(ns)
    sys.modules[module.__name__] = module  # numba's cache re-imports it by name on loading
    exec(compile(text, str(path), "exec"), module.__dict__)
    return numba.njit(module.__dict__[name], error_model="numpy", nogil=True, cache=True)


def compile_source(source: str, namespace: dict, name: str, key: str) -> Callable:
    """njit the function `name` defined by `source` with globals `namespace`; one per key.

    The source is written to the cache directory under the key's digest and imported from
    there, so numba's on-disk cache applies: a later process loads the machine code instead of
    compiling again (~1 s a run). The key must name every constant the code bakes in
    (`fingerprint`), since numba's cache treats globals as fixed.
    A cached kernel is used only if its source file holds exactly the generated source and numba's
    files for it can be read; otherwise (an edited, cut-off or emptied file) that kernel's files are
    deleted and it is compiled again, with one warning.
    error_model='numpy': a division by zero gives inf or NaN as in numpy (the candidate is then
    flagged by the propagator), not an exception.
    """
    fn = _COMPILED.get(key)
    if fn is not None:
        return fn
    digest = hashlib.sha1(key.encode()).hexdigest()[:20]
    folder = cache_dir()
    ns = dict(namespace)
    text = source + "\n"
    if folder is not None:
        path = folder / f"kernel_{digest}.py"
        try:
            on_disk = path.read_text() if path.exists() else None
        except (OSError, UnicodeDecodeError):
            on_disk = ""
        if on_disk is not None and on_disk != text:
            _warn_once(f"changed:{path}", "cached kernel %s differs from the generated source (edited or "
                       "cut off): its files are deleted and it is compiled again", path)
            _purge(path)
            on_disk = None
        if on_disk is None:
            _write_source(path, text)
        fn = _load_cached(path, text, ns, name, digest)
        if not _cache_loads(fn):
            _warn_once(f"unreadable:{path}", "numba's cache files of kernel %s cannot be read (cut off or "
                       "emptied): they are deleted and the kernel is compiled again", path)
            _purge(path)
            _write_source(path, text)
            fn = _load_cached(path, text, ns, name, digest)
    else:
        exec(compile(source, f"<mdo fused kernel {name}>", "exec"), ns)
        fn = numba.njit(ns[name], error_model="numpy", nogil=True)
    _COMPILED[key] = fn
    _log.debug("fused kernel %s: %d lines, %s", name, source.count("\n") + 1,
               "cached on disk" if folder is not None else "in memory")
    return fn


def lazy_kernel(source: str, name: str, key: str, namespace: dict | None = None, calls=()) -> Callable:
    """get() -> the njit function `name` defined by `source`, compiled (compile_source) at the first call
    and kept; None without numba (or with MDO_JIT=0), so callers keep their numpy form.

    calls: other lazy kernels that `source` calls by their names. Their compiled functions join the
    namespace, and their sources join the key: numba's cache treats a compiled callee as fixed."""
    kept: list = []

    def get():
        if not kept:
            if not jit_enabled():
                kept.append(None)
            else:
                ns = {"np": np, **(namespace or {})}
                full_key = key
                for dep in calls:
                    ns[dep.kernel_name] = dep()
                    full_key += "\n" + dep.source
                kept.append(compile_source(source, ns, name, full_key))
        return kept[0]

    get.kernel_name, get.source = name, source
    return get
