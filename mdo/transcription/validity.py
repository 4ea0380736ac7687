"""The model's domain: where a propagated lane is stopped.

Every segment is propagated with lanes stopped at the edge of the domain
(mdo.propagation.rk.propagate_fixed): a lane whose Runge-Kutta step ends where its rates are not
finite, or where a state or ODE output named in `domain_checks` (the phase's validity checks: name,
lower, upper) is out of its range, keeps the start of that step, its last state inside the domain,
with zero rates, to the end of the segment. So every value computed from finite inputs is finite --
a random candidate in the bounds gives finite segment end states, path points and defects -- and the
stop shows up where it belongs: in the constraints (the stop state is far from where the segment
should have gone) and in the fraction of the segment flown (1 for a lane never stopped), which the
propagation returns with the states. The next segment starts from its own initial state (in single
shooting, the previous segment's end state, so from the stop).
"""
from __future__ import annotations

import numpy as np

from mdo.errors import InputError
from mdo.jit import lazy_kernel


def domain_test(spec, checks_given, ev):
    """domain(x) -> (B,) bool, lanes outside the checks [(name, lower, upper)] at the stage just
    evaluated by ev (whose outputs still hold that stage's values); None without checks."""
    rows = {s.name: i for i, s in enumerate(spec.states)}
    checks = []
    for name, lo, hi in checks_given:
        if name in rows:
            checks.append((rows[name], None, lo, hi))
        elif name in ev.output_meta:
            checks.append((None, ev.output_slot(name), lo, hi))
        else:
            raise InputError(f"validity check on {name!r}: not a state or ODE output; choose from "
                             f"{sorted(set(rows) | set(ev.output_meta))}", key=f"validity.{name}")
    if not checks:
        return None

    def domain(x):
        bad = None
        for row, slot, lo, hi in checks:
            v = x[row] if slot is None else slot[0][slot[1]]
            for b in ((v < lo) if lo is not None else None, (v > hi) if hi is not None else None):
                if b is not None:
                    bad = b if bad is None else bad | b
        return bad

    domain.outside = _compiled_outside(checks)
    return domain


# The propagation tests every step start: rates finite and states (and ODE outputs) in their ranges. On the
# tens of lanes of a single-shooting search the numpy form is some ten calls of fixed cost a step; compiled,
# it is one. The same decisions, NaN included: a comparison with NaN is False, so a NaN value is out only
# through the rates it gives.
_OUTSIDE_SOURCE = """
def outside(k, x, rows, lo, hi, y, ylo, yhi):
    nx, nb = k.shape
    bad = np.zeros(nb, dtype=np.bool_)
    for b in range(nb):
        for i in range(nx):
            if not np.isfinite(k[i, b]):
                bad[b] = True
                break
        if bad[b]:
            continue
        for j in range(rows.shape[0]):
            v = x[rows[j], b]
            if v < lo[j] or v > hi[j]:
                bad[b] = True
                break
        if bad[b]:
            continue
        for j in range(y.shape[0]):
            v = y[j, b]
            if v < ylo[j] or v > yhi[j]:
                bad[b] = True
                break
    return bad
"""


_outside_kernel = lazy_kernel(_OUTSIDE_SOURCE, "outside", "validity-outside")


def _compiled_outside(checks):
    """outside(k, x) -> (B,) bool, the propagator's step test (mdo.propagation.rk._outside: rates k not all
    finite, or a state of x or an ODE output out of the checks), or None where it does not apply (then the
    numpy form runs); None without numba."""
    fn = _outside_kernel()
    if fn is None:
        return None

    def limits(part):
        return (np.array([-np.inf if c[2] is None else float(c[2]) for c in part]),
                np.array([np.inf if c[3] is None else float(c[3]) for c in part]))

    on_states = [c for c in checks if c[1] is None]
    on_outputs = [c for c in checks if c[1] is not None]
    rows = np.array([c[0] for c in on_states], dtype=np.int64)
    lo, hi = limits(on_states)
    ylo, yhi = limits(on_outputs)
    slots = [c[1] for c in on_outputs]
    f8 = np.dtype(float)
    none = np.empty((0, 0))

    def outside(k, x):
        if k.dtype != f8 or x.dtype != f8 or k.ndim != 2 or x.shape != k.shape:
            return None
        vals = [d[key] for d, key in slots]
        if any(type(v) is not np.ndarray or v.dtype != f8 or v.size != k.shape[1] for v in vals):
            return None
        if not vals:
            y = none
        else:
            y = vals[0].reshape(1, -1) if len(vals) == 1 else np.array(vals).reshape(len(vals), -1)
        return fn(k, x, rows, lo, hi, y, ylo, yhi)
    return outside


def impossible_parameters(spec, pvals) -> list[str]:
    """The parameters among pvals {name: value} outside their ODE's physical domain (its class's
    input_domain): values no trajectory can have, a negative area or thrust."""
    return [p.name for p in spec.params if impossible(p, pvals[p.name])]


def impossible_candidates(spec, pv_all, n) -> np.ndarray:
    """(n,) bool: the candidates whose parameters pv_all {name: (n, ...)} are impossible (above)."""
    bad = np.zeros(n, dtype=bool)
    for p in spec.params:
        bad |= impossible(p, np.asarray(pv_all[p.name], dtype=float).reshape(n, -1))
    return bad


def impossible(p, value) -> np.ndarray | bool:
    """Whether parameter p's value lies outside its ODE's physical domain (per candidate for a batch
    (n, ...) of values, else one bool)."""
    if getattr(p, "domain", None) is None:
        return False
    lo, hi = p.domain
    v = np.asarray(value, dtype=float)
    v = v.reshape(v.shape[0], -1) if v.ndim > 1 else v.reshape(1, -1)
    out = np.zeros(v.shape[0], dtype=bool)
    if lo is not None:
        out |= np.any(v < lo, axis=1)
    if hi is not None:
        out |= np.any(v > hi, axis=1)
    return out if np.ndim(value) > 1 else bool(out[0])


def domain_text(p):
    """A parameter's domain as [lower, upper] units, for messages."""
    lo, hi = p.domain
    return f"[{'-inf' if lo is None else lo}, {'inf' if hi is None else hi}] {p.units or ''}".rstrip()
