"""The penalty of eq. 5 (Maddock & Minisci), one function for the AIDEA driver and the transcription.

    phi = J + w_alpha * sum |control-continuity residuals| + w_beta * sum(other constraint violations)

everything in driver-scaled units (OpenMDAO's (value + adder) * scaler). The
violation of a constraint element is |g - equals| for an equality, and
max(0, lower - g) + max(0, g - upper) for an inequality (a bound of magnitude
>= 1e29 is OpenMDAO's "no bound"). The control-continuity residuals are the
paper's alpha terms: the jumps of a control between consecutive segments of a
phase (`<phase>.continuity.control_jumps:<control>`) and the linkage of a
control across a phase switch; `is_control_continuity` is the one rule that
tells them from the rest.

`PenaltyLayout` is built once from OpenMDAO constraint metadata (model units
plus total_scaler/total_adder, as `get_constraints` and the driver's `_cons`
hold them); calling it on the objective and constraint rows of n candidates
gives their n penalised values. A non-finite value marks a failed candidate:
`phi` is +inf there (the AIDEA driver), or `fail_value` when asked for (the
transcription's finite-everywhere penalty).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Iterable, Mapping

import numpy as np

#: OpenMDAO writes a missing bound as +-1e30
_NO_BOUND = 1e29


def is_control_continuity(source: str, control_links: Iterable[str] = ()) -> bool:
    """True if the constraint whose source is `source` (relative to its trajectory) is a control-continuity
    residual: a control jump between segments, or `linkage.<name>` with <name> among `control_links`."""
    if ".continuity.control_jumps:" in source or source.startswith("continuity.control_jumps:"):
        return True
    tail = source.rsplit("linkage.", 1)
    return len(tail) == 2 and (tail[0] == "" or tail[0].endswith(".")) and tail[1] in set(control_links)


def _vec(v, size, fill):
    if v is None:
        return np.full(size, fill, dtype=float)
    return np.broadcast_to(np.asarray(v, dtype=float), (size,)).astype(float)


def scale(v, meta):
    """Model units -> driver units: (v + adder) * scaler, as OpenMDAO does."""
    if meta.get("total_adder") is not None:
        v = v + meta["total_adder"]
    if meta.get("total_scaler") is not None:
        v = v * meta["total_scaler"]
    return v


def scaled_bounds(meta: Mapping, size: int):
    """(lower, upper, equals) of a constraint in driver units; absent bounds are -inf/+inf, equals None."""
    raw_lo = _vec(meta.get("lower"), size, -np.inf)
    raw_hi = _vec(meta.get("upper"), size, np.inf)
    raw_lo = np.where(np.abs(raw_lo) >= _NO_BOUND, -np.inf, raw_lo)
    raw_hi = np.where(np.abs(raw_hi) >= _NO_BOUND, np.inf, raw_hi)
    with np.errstate(invalid="ignore"):
        lo, hi = scale(raw_lo, meta), scale(raw_hi, meta)
    lo, hi = np.minimum(lo, hi), np.maximum(lo, hi)  # a negative scaler swaps them
    lo = np.where(np.isnan(lo), -np.inf, lo)
    hi = np.where(np.isnan(hi), np.inf, hi)
    eq = None
    if meta.get("equals") is not None:
        eq = scale(_vec(meta["equals"], size, np.nan), meta)
    return lo, hi, eq


@dataclass
class PenaltyLayout:
    """Flat layout of every constraint element of a problem (driver units) and the eq. 5 weights.

    names/slices: which columns of the flat constraint row belong to which constraint;
    lower/upper/equals (m,): bounds per element (equals NaN for inequality elements);
    continuity (m,) bool: the w_alpha elements.
    """

    names: list
    slices: list
    lower: np.ndarray
    upper: np.ndarray
    equals: np.ndarray
    continuity: np.ndarray
    w_alpha: float
    w_beta: float

    @classmethod
    def from_meta(cls, cons: Mapping[str, Mapping], w_alpha: float, w_beta: float,
                  is_continuity: Callable[[str, Mapping], bool] = lambda name, meta: False) -> "PenaltyLayout":
        names, slices, lo, hi, eq, cont = [], [], [], [], [], []
        i = 0
        for name, meta in cons.items():
            size = int(meta["size"])
            a, b, e = scaled_bounds(meta, size)
            names.append(name)
            slices.append(slice(i, i + size))
            lo.append(a)
            hi.append(b)
            eq.append(np.full(size, np.nan) if e is None else e)
            cont.append(np.full(size, bool(is_continuity(name, meta))))
            i += size
        cat = (lambda parts, dt=float: np.concatenate(parts).astype(dt) if parts else np.empty(0, dtype=dt))
        return cls(names, slices, cat(lo), cat(hi), cat(eq), cat(cont, bool), float(w_alpha), float(w_beta))

    @classmethod
    def from_bounds(cls, lower=None, upper=None, equals=None, continuity=None, w_alpha: float = 1000.0,
                    w_beta: float = 1000.0) -> "PenaltyLayout":
        """A layout for a plain constraint vector g (m,): lower <= g <= upper, g == equals where equals is
        not NaN (None: no such bound); `continuity` (m,) bool marks the w_alpha elements. For `aidea`."""
        arrays = [np.atleast_1d(np.asarray(v, dtype=float)) for v in (lower, upper, equals) if v is not None]
        if not arrays:
            raise ValueError("from_bounds needs at least one of lower, upper, equals")
        m = arrays[0].size
        lo = np.full(m, -np.inf) if lower is None else np.broadcast_to(np.asarray(lower, float), (m,)).copy()
        hi = np.full(m, np.inf) if upper is None else np.broadcast_to(np.asarray(upper, float), (m,)).copy()
        eq = np.full(m, np.nan) if equals is None else np.broadcast_to(np.asarray(equals, float), (m,)).copy()
        cont = np.zeros(m, bool) if continuity is None else np.broadcast_to(np.asarray(continuity, bool), (m,)).copy()
        return cls(["g"], [slice(0, m)], lo, hi, eq, cont, float(w_alpha), float(w_beta))

    @property
    def size(self) -> int:
        return int(self.lower.size)

    @property
    def is_equality(self) -> np.ndarray:
        return ~np.isnan(self.equals)

    @property
    def weights(self) -> np.ndarray:
        return np.where(self.continuity, self.w_alpha, self.w_beta)

    def flatten(self, cons: Mapping[str, np.ndarray], n: int) -> np.ndarray:
        """{name: (n, size) driver-scaled} -> the (n, m) constraint rows of this layout."""
        if not self.names:
            return np.empty((n, 0))
        return np.concatenate([np.asarray(cons[name], dtype=float).reshape(n, -1) for name in self.names], axis=1)

    def violations(self, g: np.ndarray) -> np.ndarray:
        """(n, m) non-negative violations of the constraint rows g (NaN where g is NaN)."""
        g = np.atleast_2d(np.asarray(g, dtype=float))
        eq = self.is_equality
        with np.errstate(invalid="ignore"):
            ineq = np.maximum(self.lower - g, 0.0) + np.maximum(g - self.upper, 0.0)
            return np.where(eq, np.abs(g - np.where(eq, self.equals, 0.0)), ineq)

    def __call__(self, obj: np.ndarray, g: np.ndarray, fail_value: float = np.inf) -> np.ndarray:
        """eq. 5 for rows of candidates: obj (n,), g (n, m); non-finite -> fail_value."""
        phi = np.asarray(obj, dtype=float).reshape(-1).copy()
        if self.size:
            with np.errstate(invalid="ignore", over="ignore"):
                phi = phi + self.violations(np.asarray(g, dtype=float).reshape(phi.size, -1)) @ self.weights
        return np.where(np.isfinite(phi), phi, fail_value)


def eq5(obj: np.ndarray, cons: Mapping[str, np.ndarray], meta: Mapping[str, Mapping], w_alpha: float,
        w_beta: float, is_continuity: Callable[[str, Mapping], bool] = lambda name, m: False,
        fail_value: float = np.inf) -> np.ndarray:
    """One-shot eq. 5: objective (n,) and constraints {name: (n, size)}, all driver-scaled."""
    layout = PenaltyLayout.from_meta(meta, w_alpha, w_beta, is_continuity)
    obj = np.asarray(obj, dtype=float).reshape(-1)
    return layout(obj, layout.flatten(cons, obj.size), fail_value)


def control_link_names(traj) -> set:
    """Names of the control linkages of a Trajectory (its `_links` rows: name, units, spec, a, b, var, kind)."""
    return {row[0] for row in getattr(traj, "_links", None) or [] if row[6] == "control"}


def continuity_rule(model) -> Callable[[str, Mapping], bool]:
    """(constraint name, meta) -> is it a control-continuity residual, for any trajectory inside `model`."""
    trajs = []
    for sys in model.system_iter(include_self=True, recurse=True):
        if getattr(sys, "_links", None) is not None and hasattr(sys, "phases"):
            pre = sys.pathname + "." if sys.pathname else ""
            trajs.append((pre, control_link_names(sys)))
    trajs.sort(key=lambda t: -len(t[0]))  # the innermost trajectory owning the source decides

    def rule(name: str, meta: Mapping) -> bool:
        src = meta.get("source") or name
        for pre, links in trajs:
            if src.startswith(pre):
                return is_control_continuity(src[len(pre):], links)
        return is_control_continuity(src)

    return rule
