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
    return domain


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
