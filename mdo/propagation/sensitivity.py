"""Forward sensitivities of the fixed-step Runge-Kutta map: the derivative of exactly what
`mdo.propagation.rk.propagate_fixed` computes, not of the continuous ODE.

For a step of length h = dt / steps from x with stages
    X_i = x + h sum_j a_ij K_j,   K_i = f(X_i, u_i, p),   x' = x + h sum_j b_j K_j,
the tangents along a direction (a perturbation of the segment's initial state, control nodes,
duration and parameters) are
    dX_i = dx + sum_j a_ij (h dK_j + dh K_j),
    dK_i = f_x dX_i + f_u du_i + f_p dp,
    dx'  = dx + sum_j b_j (h dK_j + dh K_j),
propagated together with the states, every lane of the batch at once, with f_x, f_u, f_p from
the ODE's own partials (`mdo.propagation.ode_jacobian`). All directions of a lane are carried in
one (nx, nd) matrix, so a stage costs one ODE Jacobian and one batched matrix product whatever
the number of directions.

Stopped lanes (`propagate_fixed(flown=...)`): given the number of steps each lane flew in the
nominal propagation, the lane is frozen at that step boundary (its rates and their tangents are
zero from there on), which is what the nominal computation returns; the tangent is that of the
stop state. The number of steps flown is piecewise constant in the inputs, so this is the
derivative wherever it exists. Where the stop is found inside the tangent run differs from the
nominal run only through round-off, so the nominal run's count is used.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from mdo.errors import InputError
from mdo.propagation.rk import FixedStepPlan

# fj(x (nx, B), u (nu, B) | None, t (B,)) -> (k (nx, B), Fx (B, nx, nx), Fu (B, nx, nu) | None,
#                                            Fp (B, nx, np) | None)
TangentRHS = Callable


def propagate_tangent(fj: TangentRHS, x0: np.ndarray, S0: np.ndarray, dt: np.ndarray, plan: FixedStepPlan,
                      u: np.ndarray | None = None, du: np.ndarray | None = None,
                      ddt: np.ndarray | None = None, p_cols: slice | None = None,
                      t0: np.ndarray | float = 0.0, flown: np.ndarray | None = None, rates: bool = False,
                      dt0: np.ndarray | None = None):
    """States and their tangents over one segment per lane.

    x0 (nx, B); S0 (B, nx, nd) the tangent of x0 along the nd directions; dt (B,); u (ntau, nu, B)
    the controls at plan.tau and du (ntau, B, nu, nd) their tangents; ddt (nd,) the tangent of
    the duration (the same for every lane); p_cols: the directions that are the parameters (Fp's
    columns); flown (B,) int, steps flown by each lane in the nominal run (None: all); dt0 (nd,)
    the tangent of the start time t0 (a time-dependent ODE: fj then returns Ft (B, nx), the rates'
    derivative w.r.t. the time, as a fifth value; a stage at t0 + tau dt moves by dt0 + tau ddt).
    Returns x_final (nx, B), S_final (B, nx, nd), rec (nx, nrec, B), S_rec (nrec, B, nx, nd)
    [, with rates=True the rates at every step end (nx, steps + 1, B) and their tangents
    (steps + 1, B, nx, nd)].
    """
    tab = plan.tableau
    steps, s = plan.steps, tab.stages
    fsal = plan.fsal
    x = np.array(x0, dtype=float, copy=True)
    nx, nb = x.shape
    S = np.array(S0, dtype=float, copy=True)
    nd = S.shape[2]
    dt = np.broadcast_to(np.asarray(dt, dtype=float), (nb,))
    h = dt / steps
    hb = h[:, None, None]
    dh = np.zeros(nd) if ddt is None else np.asarray(ddt, dtype=float) / steps
    times = np.asarray(t0, dtype=float) + plan.tau[:, None] * dt[None, :]
    rec = np.empty((nx, len(plan.record), nb))
    S_rec = np.empty((len(plan.record), nb, nx, nd))
    rec_pos = plan._rec_pos
    if 0 in rec_pos:
        rec[:, rec_pos[0]] = x
        S_rec[rec_pos[0]] = S
    R = dR = None
    if rates:
        if plan.tau[-1] != 1.0:
            raise InputError(f"{tab.name}: no stage at the segment end, so the end rate's controls are "
                             "not interpolated", key="method")
        R = np.empty((nx, steps + 1, nb))
        dR = np.empty((steps + 1, nb, nx, nd))
    freeze = None if flown is None else np.asarray(flown)

    def stage(X, dX, ti, active):
        k, Fx, Fu, Fp, *rest = fj(X, None if u is None else u[ti], times[ti])
        k = np.array(k, dtype=float, copy=True)
        dk = Fx @ dX
        if rest and rest[0] is not None:
            dtime = plan.tau[ti] * (np.zeros(nd) if ddt is None else np.asarray(ddt, dtype=float))
            if dt0 is not None:
                dtime = dtime + dt0
            dk += rest[0][:, :, None] * dtime[None, None, :]
        if Fu is not None and du is not None:
            dk += Fu @ du[ti]
        if Fp is not None and p_cols is not None:
            dk[:, :, p_cols] += Fp
        if active is not None:
            k[:, ~active] = 0.0
            dk[~active] = 0.0
        return k, dk

    a_nz, b_nz = plan._a_nz, plan._b_nz
    first = None  # FSAL: the last stage of the step before, at this step's start
    for step in range(steps):
        idx = plan._stage_list[step]
        active = None if freeze is None else step < freeze
        if active is not None and active.all():
            active = None
        K, dK = [None] * s, [None] * s
        for i in range(s):
            if i == 0 and first is not None:
                K[0], dK[0] = first
                if active is not None:
                    K[0] = np.where(active, K[0], 0.0)
                    dK[0] = np.where(active[:, None, None], dK[0], 0.0)
                continue
            if fsal and i == s - 1:
                break  # evaluated at the new state below (it is the next step's first stage)
            X, dX = x, S
            if i and a_nz[i]:
                X = x.copy()
                dX = S.copy()
                for j, aij in a_nz[i]:
                    X += (aij * h) * K[j]
                    dX += aij * (hb * dK[j] + K[j].T[:, :, None] * dh[None, None, :])
            K[i], dK[i] = stage(X, dX, idx[i], active)
        if rates:
            R[:, step] = K[0]
            dR[step] = dK[0]
        for j, bj in b_nz:
            x += (bj * h) * K[j]
            S += bj * (hb * dK[j] + K[j].T[:, :, None] * dh[None, None, :])
        if fsal and (step < steps - 1 or rates):
            nxt = step + 1 if step < steps - 1 else None
            ti = plan._stage_list[step][s - 1]
            # the next step's first stage; after the last step, the rate at the segment end, which a
            # lane that flew every step keeps
            act = None if freeze is None else (step + 1 < freeze if nxt is not None else freeze >= steps)
            first = stage(x, S, ti, None if act is None or act.all() else act)
            if nxt is None:
                R[:, steps], dR[steps] = first
        else:
            first = None
        pos = rec_pos.get(step + 1)
        if pos is not None:
            rec[:, pos] = x
            S_rec[pos] = S
    for n, f in plan._rec_repeats:
        rec[:, n] = rec[:, f]
        S_rec[n] = S_rec[f]
    if rates and not fsal:
        act = None if freeze is None else (freeze >= steps)
        R[:, steps], dR[steps] = stage(x, S, len(plan.tau) - 1, None if act is None or act.all() else act)
    if rates:
        return x, S, rec, S_rec, R, dR
    return x, S, rec, S_rec
