"""The trajectory's algebraic outputs, written once.

The components (PropagationComp, ContinuityComp, LinkageComp, ObjectiveComp) compute these for one
design; the batch path (batch.py) computes them for n candidates at once. Both call the functions
here, which take any leading (candidate) axes, so a rule cannot drift between the two.
"""
from __future__ import annotations

import numpy as np


def state_defects(x_final, x_start):
    """Defects of a state (eq. 2): x_final, x_start (..., nseg) -> (..., nseg - 1), each segment's end
    minus the next segment's start."""
    return x_final[..., :-1] - x_start[..., 1:]


def control_jumps(u):
    """Control continuity between segments: node values u (..., nseg, nc) -> (..., nseg - 1), each
    segment's first node minus the previous segment's last."""
    return u[..., 1:, 0] - u[..., :-1, -1]


def link_residual(a, b):
    """Linkage of two phases (eq. 3): the value at the start of the later phase b minus the value at
    the end of the earlier phase a."""
    return b - a


def objective(value, durations, scale=1.0, offset=0.0, time_weight=0.0):
    """J = offset + scale * value + time_weight * (each phase's summed segment durations), eq. 4.
    value: (...) or None (no value term); durations: per phase (..., nseg)."""
    j = offset
    if value is not None:
        j = j + scale * value
    for dt in durations:
        j = j + time_weight * np.sum(dt, axis=-1)
    return j


def path_times(dt, tau):
    """Times of the path points since the phase's start: durations dt (..., nseg) and the points'
    fractions tau (P,) of a segment -> (..., nseg * P), segment-major."""
    dt = np.asarray(dt, dtype=float)
    start = np.concatenate([np.zeros(dt.shape[:-1] + (1,)), np.cumsum(dt, axis=-1)[..., :-1]], axis=-1)
    return (start[..., :, None] + tau * dt[..., :, None]).reshape(dt.shape[:-1] + (-1,))


def unflown_time(flown, dt):
    """The time of each segment not flown (the lane left the model's domain): (1 - fraction flown)
    * duration."""
    return (1.0 - flown) * dt


def segment_spacing(durations, fractions):
    """Fixed segment spacing (dymos's segment_ends): durations (..., n), fractions f (n, summing to 1) ->
    (..., n - 1), n (f_0 t_{k+1} - f_{k+1} t_0), zero when every segment is its fraction of the phase."""
    f = np.asarray(fractions, dtype=float)
    return (f[0] * durations[..., 1:] - f[1:] * durations[..., :1]) * f.size
