"""Adaptive propagation of one trajectory with scipy's solve_ivp, with events.

Used for refinement (re-propagating a solution at 1e-9 to certify it) and for
event-terminated phases of the heuristic. The right-hand side is the same fast
ODE evaluation as the fixed-step propagator, at one node.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.integrate import solve_ivp

from mdo.errors import InputError

METHODS = ("RK45", "DOP853")


@dataclass
class Event:
    """g(t, x, outputs) = 0 stops (terminal) or is recorded. outputs maps ODE output names to scalars."""
    name: str
    func: Callable
    direction: float = 0.0
    terminal: bool = True


@dataclass
class AdaptiveResult:
    t: np.ndarray
    x: np.ndarray  # (nx, nt)
    sol: object  # dense output, callable t -> (nx,)
    status: int
    event: str | None  # name of the terminal event that fired
    t_event: float | None
    x_event: np.ndarray | None
    nfev: int


class SingleODE:
    """rhs of one trajectory: states and controls in, state rates and any named outputs out."""

    def __init__(self, numerics):
        self.N = numerics
        # the propagators' own right-hand side at one node (compiled where the components allow; the time
        # inputs and the rates' units handled there): after a call, outputs() reads that call's values
        self.ev, self.rhs = numerics._rhs(1)
        self.nx = len(numerics.spec.states)
        self.nfev = 0

    def set_params(self, pvals):
        self.N.set_params(self.ev, pvals, 1)

    def __call__(self, x, u, t=None):
        """t: the time since the phase's start (s), for an ODE with time inputs."""
        out = np.empty((self.nx, 1))
        tt = None if t is None else np.array([float(t)])
        with np.errstate(all="ignore"):
            k = self.rhs(np.asarray(x, dtype=float).reshape(-1, 1), np.asarray(u, dtype=float).reshape(-1, 1), tt,
                         out)
        self.nfev += 1
        return np.asarray(k)[:, 0]

    def outputs(self, names):
        return {n: float(np.asarray(self.ev.output(n)).ravel()[0]) for n in names}


class _TooManyEvaluations(Exception):
    pass


def _counted(rhs, max_nfev):
    count = [0]

    def fun(t, x):
        count[0] += 1
        if count[0] > max_nfev:
            raise _TooManyEvaluations
        return rhs(t, x)
    return fun


def propagate_adaptive(rhs: Callable, x0, t_span, method="DOP853", rtol=1e-9, atol=None,
                       events: list[Event] | None = None, outputs: Callable | None = None,
                       max_step=np.inf, max_nfev: int | None = None) -> AdaptiveResult:
    """rhs(t, x) -> dx/dt for one trajectory. outputs(t, x) -> dict feeds event functions.

    max_nfev: a propagation that needs more right-hand-side evaluations ends as failed (status -1, no dense
    output). A trajectory flown far outside its model's domain (a random first guess diving thousands of
    kilometres below the ground) otherwise costs minutes of ever smaller steps before it fails anyway.
    """
    if method not in METHODS:
        raise InputError(f"adaptive method must be one of {METHODS}, got {method!r}", key="method")
    x0 = np.asarray(x0, dtype=float)
    events = events or []
    ev_funcs = []
    for e in events:
        def f(t, x, _e=e):
            return float(_e.func(t, x, outputs(t, x) if outputs is not None else {}))
        f.terminal = e.terminal
        f.direction = e.direction
        ev_funcs.append(f)
    fun = rhs if max_nfev is None else _counted(rhs, max_nfev)
    try:
        with np.errstate(all="ignore"):
            sol = solve_ivp(fun, t_span, x0, method=method, rtol=rtol,
                            atol=1e-9 if atol is None else atol, events=ev_funcs or None,
                            dense_output=True, max_step=max_step)
    except _TooManyEvaluations:
        return AdaptiveResult(np.array([t_span[0]]), x0[:, None], None, -1, None, None, None, int(max_nfev))
    fired, te, xe = None, None, None
    if sol.status == 1:
        for e, tl, xl in zip(events, sol.t_events, sol.y_events):
            if e.terminal and len(tl):
                if te is None or tl[0] < te:
                    fired, te, xe = e.name, float(tl[0]), np.array(xl[0])
    return AdaptiveResult(sol.t, sol.y, sol.sol, sol.status, fired, te, xe, sol.nfev)
