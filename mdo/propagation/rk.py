"""Batched fixed-step explicit Runge-Kutta.

B independent trajectories (segments x candidates x perturbed copies) advance
in lock-step; state arrays are laid out (nx, B) so that each state is one
contiguous row, which is what the ODE evaluator consumes without copying.
The step length of trajectory b is dt[b] / steps, so the stage times in
normalised segment time are the same for every trajectory: the controls at
every stage can be interpolated once, before the loop.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from mdo.errors import InputError
from mdo.jit import lazy_kernel
from mdo.propagation.tableau import Tableau, get_tableau

# rhs(x (nx, B), u (nu, B) | None, t (B,), out (nx, B)) -> (nx, B)
RHS = Callable[[np.ndarray, "np.ndarray | None", np.ndarray, np.ndarray], np.ndarray]


class FixedStepPlan:
    """Everything about a fixed-step propagation that does not depend on the data.

    tau: the distinct normalised times (in [0, 1]) at which the integrator
    evaluates the right-hand side; stage_index[k, i] points into tau for stage
    i of step k. record: step boundaries (0..steps) at which states are kept.
    """

    def __init__(self, method: str | Tableau, steps: int, record=None):
        if int(steps) != steps or steps < 1:
            raise InputError(f"steps per segment must be a positive integer, got {steps!r}",
                             key="steps_per_segment")
        self.tableau = get_tableau(method)
        self.steps = int(steps)
        tab = self.tableau
        raw = (np.arange(self.steps)[:, None] + tab.c[None, :]) / self.steps
        # Round so that the end of step k and the start of step k+1 share an entry.
        key = np.round(raw * 2 ** 40) / 2 ** 40
        self.tau, inv = np.unique(key, return_inverse=True)
        self.stage_index = inv.reshape(raw.shape)
        self.record = (np.arange(self.steps + 1) if record is None
                       else np.asarray(record, dtype=int))
        if self.record.size and (self.record.min() < 0 or self.record.max() > self.steps):
            raise InputError(f"record points must lie in 0..{self.steps}", key="record")
        # step boundary -> its first position in record; a boundary listed again is copied there
        # after the loop (the path points of a segment may repeat one when steps < points)
        self._rec_pos: dict[int, int] = {}
        self._rec_repeats: list[tuple[int, int]] = []
        for n, j in enumerate(self.record.tolist()):
            if j in self._rec_pos:
                self._rec_repeats.append((n, self._rec_pos[j]))
            else:
                self._rec_pos[j] = n
        self.a_nz = [[(j, tab.a[i, j]) for j in range(i) if tab.a[i, j] != 0.0]
                     for i in range(tab.stages)]
        self.b_nz = [(j, tab.b[j]) for j in range(tab.stages) if tab.b[j] != 0.0]
        self.fsal = tab.fsal
        self._stage_list = self.stage_index.tolist()  # Python ints index faster than numpy scalars
        self._a_nz = [[(j, float(a)) for j, a in row] for row in self.a_nz]
        self._b_nz = [(j, float(b)) for j, b in self.b_nz]

    @property
    def evaluations(self) -> int:
        """Right-hand-side evaluations per propagation."""
        s = self.tableau.stages
        # FSAL: the first stage of step k is the last of step k-1, and the last
        # stage of the final step is not needed
        return self.steps * (s - 1) if self.fsal else self.steps * s


def _setup(x0, dt, plan, t0):
    """What both stepping loops form once per call: the state, the stage coefficients times h, the
    stage times, the stage and scratch buffers, and the record (its first point filled)."""
    x = np.array(x0, dtype=float, copy=True)
    nx, nb = x.shape
    dt = np.asarray(dt, dtype=float)
    if dt.shape != (nb,):
        dt = np.broadcast_to(dt, (nb,))
    t0 = np.asarray(t0, dtype=float)
    h = dt / plan.steps
    # The stage coefficients times h, formed once per call rather than at every stage; the
    # products and sums of the loops are the same floating-point operations in the same order as
    # x + sum_j (a_ij h) k_j, so the result does not depend on this arrangement.
    ah = [[(j, aij * h) for j, aij in row] for row in plan._a_nz]
    bh = [(j, bj * h) for j, bj in plan._b_nz]
    times = t0 + plan.tau[:, None] * dt[None, :]  # (len(tau), B)
    kr = list(np.empty((plan.tableau.stages, nx, nb)))  # row views made once, not at every stage
    rec = np.empty((nx, len(plan.record), nb))
    if 0 in plan._rec_pos:
        rec[:, plan._rec_pos[0]] = x
    return x, ah, bh, times, kr, np.empty((nx, nb)), np.empty((nx, nb)), rec


# x + sum_q c_q k_q, term by term in order, over the (nx, B) entries: k_q = K[js[q]], c_q per lane (B,)
_COMBINE_SOURCE = """
def combine(x, K, js, cs, out):
    nx, nb = x.shape
    for i in range(nx):
        for b in range(nb):
            v = x[i, b]
            for q in range(js.shape[0]):
                v = v + cs[q, b] * K[js[q], i, b]
            out[i, b] = v
"""
# the step's update x <- x + sum_q c_q k_q in place (combine), and bad[b]: lane b's new state not all finite
_UPDATE_FINITE_SOURCE = """
def update_finite(x, K, js, cs, bad):
    combine(x, K, js, cs, x)
    nx, nb = x.shape
    for b in range(nb):
        bad[b] = False
        for i in range(nx):
            if not np.isfinite(x[i, b]):
                bad[b] = True
                break
"""
# On the tens of lanes of a single-shooting search numpy's fixed cost per call is what a step costs: two
# calls per term; compiled, one call per combination.
_combine = lazy_kernel(_COMBINE_SOURCE, "combine", "rk-combine")
_update_finite = lazy_kernel(_UPDATE_FINITE_SOURCE, "update_finite", "rk-update-finite", calls=(_combine,))


def _outside(k, xi, domain):
    """(B,) bool: lanes whose rates k are not all finite or whose state xi is out of the domain.

    A domain test may carry `outside(k, xi)`, the whole of this test in one call (or None where it does
    not apply), e.g. compiled (mdo.transcription.validity)."""
    fused = getattr(domain, "outside", None)
    if fused is not None:
        bad = fused(k, xi)
        if bad is not None:
            return bad
    bad = ~np.isfinite(k).all(axis=0)
    if domain is not None:
        extra = domain(xi)
        if extra is not None:
            bad |= extra
    return bad


def propagate_fixed(rhs: RHS, x0: np.ndarray, dt: np.ndarray, plan: FixedStepPlan,
                    u: np.ndarray | None = None, t0: np.ndarray | float = 0.0, rates: np.ndarray | None = None,
                    flown: np.ndarray | None = None, domain: Callable | None = None):
    """Advance x0 (nx, B) over durations dt (B,) with plan.steps steps.

    u: controls at plan.tau, shape (len(tau), nu, B), or None.
    rates: optional (nx, steps + 1, B) buffer that receives the rate at every step end: each
    step's first stage is the rate at its start, so only the final end costs an evaluation.
    Returns (x_final (nx, B), x_record (nx, len(plan.record), B)).

    Stopping lanes at the edge of the model's domain (when `flown`, an int (B,) array, is given;
    it receives the number of steps each lane flew). A state is out of the domain if a rate
    evaluated there is not finite or if domain(x) (a (B,) bool array, or None; called right after
    the right-hand side was evaluated at x, so it may read the evaluator's outputs) says so. Each
    step start is tested (and so each step end: it is the next start), and a step that ends
    non-finite is out as well. A lane is stopped at the last step start inside the domain: if
    step k ends outside, the lane keeps the start of step k and flew k steps. The state at the
    segment end is evaluated once more (the rate at the end, which `rates` needs anyway) unless
    the plan has no stage at tau = 1; then only its finiteness is tested. A stopped lane's rates
    are zero from then on, the recorded states after the stop repeat the stop state, so every
    returned value is finite for finite inputs. Lanes that stay in the domain get the same
    results, bit for bit, as without stopping.
    """
    x, ah, bh, times, kr, xs, tmp, rec = _setup(x0, dt, plan, t0)
    nx, nb = x.shape
    steps = plan.steps
    s = plan.tableau.stages
    rec_pos = plan._rec_pos
    fsal = plan.fsal
    multiply, add = np.multiply, np.add
    combine = None if fsal else _combine()
    if combine is not None:
        # the stage inputs and the step's update x + sum_j (c_j h) k_j as one compiled call each: the same
        # products and sums in the same order (no fused multiply-add), so the same bits as the numpy form
        K = kr[0].base
        stage_terms = [(np.array([j for j, _ in row], dtype=np.int64), np.array([c for _, c in row]))
                       if row else None for row in ah]
        update_terms = (np.array([j for j, _ in bh], dtype=np.int64), np.array([c for _, c in bh]))
        update_finite = _update_finite()
        end_bad = np.empty(nb, dtype=bool)
    stage_list = plan._stage_list
    have_first = False
    # Stopping lanes at the edge of the domain (the docstring's second paragraph) is a few checks per
    # step under `check`, in the one stepping loop: a propagation without it pays only the flag tests.
    # The checks cost a few array operations each, against a right-hand side of a few tens of
    # microseconds, so they are made once per step, not at every stage: the domain at the
    # evaluation at the step's start state (the first stage; for FSAL tableaux the last stage of
    # the step before, at the same state) and finiteness of the state the step ends at. A stage
    # that leaves the domain inside a step goes unnoticed unless it makes the step's result
    # non-finite, which then stops the lane at the step's start. A stopped lane's rates are set to
    # zero after every evaluation, so its stages are evaluated at its stop state (inside the
    # domain: no non-finite values, which would send a compiled kernel to its general fallback).
    check = flown is not None
    any_stopped = False
    if check:
        stopped = np.zeros(nb, dtype=bool)
        n_flown = np.full(nb, steps, dtype=int)
        start = x.copy()   # the state at the start of the current step
        prev = x.copy()    # ... and of the step before

        def stop(lanes, state, n):
            nonlocal any_stopped
            x[:, lanes] = state[:, lanes]
            kr[0][:, lanes] = 0.0   # an FSAL tableau's next first stage
            n_flown[lanes] = n
            stopped[lanes] = True
            any_stopped = True

    for step in range(steps):
        if check:
            prev, start = start, prev
            start[...] = x
            out_first = out_end = None
        idx = stage_list[step]
        last = step == steps - 1
        for i in range(s):
            if i == 0 and have_first:
                continue
            if fsal and i == s - 1 and last:
                break  # the last FSAL stage only feeds a step that does not exist
            row = ah[i]
            if i == 0 or not row:
                xi = x
            elif combine is not None:
                combine(x, K, stage_terms[i][0], stage_terms[i][1], xs)
                xi = xs
            else:
                j, c = row[0]
                multiply(c, kr[j], out=xs)
                add(x, xs, out=xs)
                for j, c in row[1:]:
                    multiply(c, kr[j], out=tmp)
                    add(xs, tmp, out=xs)
                xi = xs
            ti = idx[i]
            ki = kr[i]
            r = rhs(xi, None if u is None else u[ti], times[ti], ki)
            if r is not ki:
                ki[...] = r
            if check:
                if any_stopped:
                    np.copyto(ki, 0.0, where=stopped)
                if i == 0:                       # at the step's start state
                    out_first = _outside(ki, xi, domain)
                elif fsal and i == s - 1:        # at the step's end state (the next step's first stage)
                    out_end = _outside(ki, xi, domain)
        if rates is not None:
            rates[:, step] = kr[0]
        if fsal and not last:
            # The last stage's input x + sum_j a_sj h k_j is, term for term in the same order,
            # x + sum_j b_j h k_j (that is what FSAL means): the new state is already in xs,
            # and the last stage's rate is the next first one; swap buffers instead of copying.
            x, xs = xs, x
            kr[0], kr[s - 1] = kr[s - 1], kr[0]
            have_first = True
        elif combine is not None:
            if check:  # the update and the finiteness of the state it gives, in one call
                update_finite(x, K, update_terms[0], update_terms[1], end_bad)
                out_end = end_bad
            else:
                combine(x, K, update_terms[0], update_terms[1], x)
        else:
            for j, c in bh:
                multiply(c, kr[j], out=tmp)
                add(x, tmp, out=x)
        if check:
            if out_end is None:
                out_end = ~np.isfinite(x).all(axis=0)
            if any_stopped:
                if out_first is not None:
                    out_first &= ~stopped
                out_end &= ~stopped
            if out_first is not None and out_first.any():
                # the step's start is out: back to the start of the step before
                stop(out_first, prev, max(step - 1, 0))
                out_end &= ~out_first
            if out_end.any():
                stop(out_end, start, step)
        pos = rec_pos.get(step + 1)
        if pos is not None:
            rec[:, pos] = x
    if not check:
        for n, first in plan._rec_repeats:
            rec[:, n] = rec[:, first]
        if rates is not None:
            if plan.tau[-1] != 1.0:
                raise InputError(f"{plan.tableau.name}: no stage at the segment end, so the end rate's "
                                 "controls are not interpolated", key="method")
            rates[:, steps] = rhs(x, None if u is None else u[-1], times[-1], tmp)  # tmp: a contiguous buffer
        return x, rec
    end_rate = rates[:, steps] if rates is not None else tmp
    if plan.tau[-1] == 1.0:
        r = rhs(x, None if u is None else u[-1], times[-1], end_rate)
        if r is not end_rate:
            end_rate[...] = r
        bad = _outside(end_rate, x, domain) & ~stopped
    elif rates is not None:
        raise InputError(f"{plan.tableau.name}: no stage at the segment end, so the end rate's "
                         "controls are not interpolated", key="method")
    else:
        bad = ~np.isfinite(x).all(axis=0) & ~stopped
    if bad.any():
        stop(bad, start, steps - 1)
    if any_stopped:
        end_rate[:, stopped] = 0.0
        # the record after the stop repeats the stop state, with zero rates
        after = (plan.record[:, None] > n_flown[None, :]) & stopped[None, :]
        np.copyto(rec, x[:, None, :], where=after[None])
        if rates is not None:
            later = (np.arange(steps + 1)[:, None] > n_flown[None, :]) & stopped[None, :]
            np.copyto(rates, 0.0, where=later[None])
    for n, first in plan._rec_repeats:
        rec[:, n] = rec[:, first]
    flown[...] = n_flown
    return x, rec
