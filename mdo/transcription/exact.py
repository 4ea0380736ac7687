"""Exact derivatives of a phase's multiple-shooting segment outputs.

The same lane outputs as `MultipleShooting.evaluate(raw=True)` (end states, path states and
controls, fraction flown, the interval peaks' knot data), differentiated with respect to each
segment's input vector z = [x0, control nodes, duration] and the parameters by forward
sensitivities of the Runge-Kutta map (`mdo.propagation.sensitivity`) with the ODE's own partials
(`mdo.propagation.ode_jacobian`). One propagation of one lane per segment replaces the 2 nz + 1
lanes of central differences, and the result is the derivative of the discrete map to round-off.

Stopped lanes are frozen where the nominal run stopped them (sensitivity docstring); the
fraction flown has zero derivative. Single shooting (the global search's problem) keeps finite
differences.
"""
from __future__ import annotations

import numpy as np

from mdo.propagation.ode_jacobian import ODEJacobian
from mdo.propagation.sensitivity import propagate_tangent
from mdo.transcription.control_tangents import near_ties, node_tangents
from mdo.transcription.differences import control_sides, differences, fd_steps
from mdo.transcription.peaks import sample_slopes


class SegmentTangents:
    """Built once per phase numerics; jacobian(z, pvals, param_derivs) as MultipleShooting.fd_jacobian."""

    def __init__(self, numerics, transcription):
        self.N = numerics
        self.tr = transcription  # the lanes are multiple shooting's segments
        self.L = numerics.layout(transcription)
        self._jac: dict = {}

    # ------------------------------------------------------------ ODE Jacobians
    def _wrt(self, param_derivs):
        N = self.N
        xs = [s.name for s in N.spec.states if s.in_ode]
        return xs + list(N.spec.control_names) + list(param_derivs) + [t[0] for t in N.time_inputs]

    def _ode_jacobian(self, nn, of, param_derivs):
        key = (nn, tuple(of), tuple(param_derivs))
        j = self._jac.get(key)
        if j is None:
            cache = self.N.cache
            other = cache.get(3 if nn == 2 else 2)
            j = ODEJacobian(cache.get(nn), other, self._wrt(param_derivs), of)
            self._jac[key] = j
        return j

    def check(self, nseg, param_derivs=()):
        """Build the ODE Jacobians the phase will need (raises InputError for an ODE they cannot take)."""
        N = self.N
        self._ode_jacobian(nseg, [s.rate_source for s in N.spec.states], tuple(param_derivs))
        names = [pk.source[1] for pk in N.peaks if pk.source[0] == "output"]
        if names:
            self._ode_jacobian(N.dense.size * nseg, names, tuple(param_derivs))

    def _split(self, jac, F, param_derivs):
        """F (len(of), ncol, nn) -> Fx (nn, n_of, nx), Fu (nn, n_of, nu), Fp (nn, n_of, np) | None,
        Ft (nn, n_of) | None: the derivative w.r.t. the time (s), through every time input."""
        N = self.N
        Ft = F.transpose(2, 0, 1)
        nn, nof = Ft.shape[0], Ft.shape[1]
        Fx = np.zeros((nn, nof, N.nx))
        for i, s in enumerate(N.spec.states):
            if s.in_ode:
                Fx[:, :, i] = Ft[:, :, jac.columns[s.name].start]
        Fu = np.stack([Ft[:, :, jac.columns[c].start] for c in N.spec.control_names], axis=2) if N.nu else None
        Fp = None
        if param_derivs:
            Fp = np.concatenate([Ft[:, :, jac.columns[p]] for p in param_derivs], axis=2)
        Ftime = None
        for name, fac, _ in N.time_inputs:
            d = Ft[:, :, jac.columns[name].start] * fac
            Ftime = d if Ftime is None else Ftime + d
        return Fx, Fu, Fp, Ftime

    # ------------------------------------------------------------ the Jacobian
    def jacobian(self, z, pvals, param_derivs=(), t0=None):
        """As MultipleShooting.fd_jacobian (t0 and the T0_KEY entry of a time-dependent ODE included)."""
        N, L = self.N, self.L
        zg, yg = L.zgroup, L.ygroup
        nseg, nz = z.shape
        nx, nu, nc = N.nx, N.nu, N.nc
        param_derivs = tuple(param_derivs)
        psize = [int(np.size(pvals[p])) for p in param_derivs]
        npar = sum(psize)
        timed = N.time_dependent
        t0 = np.zeros(nseg) if t0 is None else np.asarray(t0, dtype=float)
        nd = nz + npar + (1 if timed else 0)
        p_cols = slice(nz, nz + npar)
        e_t0 = None
        if timed:
            e_t0 = np.zeros(nd)
            e_t0[-1] = 1.0
        x0 = np.ascontiguousarray(z[:, zg["states"]].T)
        U = z[:, zg["controls"]].reshape(nseg, nu, nc)
        dt = z[:, zg["durations"]][:, 0].copy()
        steps = N.plan.steps
        # Without validity checks every lane whose states stay finite flies its whole segment, and without
        # interval peaks (no dense samples) the tangent propagation below gives every value the lanes'
        # outputs need: no separate propagation for them (it cost as many ODE evaluations as the tangents'
        # own stages). A lane that goes non-finite falls back to that propagation (below).
        values_from_tangents = (not N.npeak and N.dense is None
                                and N._domain(N._rhs(nseg)[0]) is None)
        if values_from_tangents:
            Y0 = None
            flown = np.full(nseg, steps)
        else:
            Y0 = self.tr.evaluate(N, z, pvals, t0, raw=True)
            frac = Y0[:, L.flown[0]]
            with np.errstate(invalid="ignore"):
                flown = np.where(np.isfinite(frac), np.rint(frac * steps), steps).astype(int)

        ev, rhs = N._rhs(nseg)  # the propagation's own kernel (compiled where it can be) for the values
        jac = self._ode_jacobian(nseg, [s.rate_source for s in N.spec.states], param_derivs)
        kbuf = np.empty((nx, nseg))
        N.set_params(ev, pvals, nseg)
        states, controls = N.spec.states, N.spec.control_names

        # the ODE's own partials read the components' inputs, which a compiled kernel leaves alone
        feeds = [(i, s.name) for i, s in enumerate(states) if s.in_ode]
        cfeeds = list(enumerate(controls))

        rfac = N.rate_factors()

        def fj(X, u, t):
            k = rhs(X, u, t, kbuf)  # sets the time inputs too
            for rows, src in ((feeds, X), (cfeeds, u)):
                for i, name in rows:
                    ev.set_input(name, src[i])
            F = jac.evaluate(computed=True)
            if rfac is not None:
                F = F * rfac[:, :, None]  # rows: the rates in the states' units
            return (np.array(k, dtype=float),) + self._split(jac, F, param_derivs)

        # the controls and their tangents at the stage, path and dense times
        ntau = N.plan.tau.size
        npts = N.both_interp.tau.size
        uall = np.zeros((npts, nu, nseg))
        duall = np.zeros((npts, nseg, nu, nd))
        if nu:
            with np.errstate(all="ignore"):
                ctl = N.controls_at_times(U.transpose(1, 0, 2))
            uall = np.concatenate(ctl, axis=0)
            for j, c in enumerate(N.spec.controls):
                T = node_tangents(N.both_interp, U[:, j], c.lower, c.upper)  # (B, npts, nc)
                c0 = zg["controls"].start + j * nc
                duall[:, :, j, c0:c0 + nc] = T.transpose(1, 0, 2)
        ust, dust = uall[:ntau], duall[:ntau]
        P = N.npath
        dupath = duall[ntau:ntau + P]
        ddt = np.zeros(nd)
        ddt[zg["durations"].start] = 1.0
        S0 = np.zeros((nseg, nx, nd))
        S0[:, np.arange(nx), np.arange(nx)] = 1.0
        want_rates = N.npeak > 0

        def tangents(flown):
            with np.errstate(all="ignore"):
                return propagate_tangent(fj, x0, S0, dt, N.plan, ust if nu else None, dust if nu else None, ddt,
                                         p_cols if npar else None, t0=t0, flown=flown, rates=want_rates,
                                         dt0=e_t0)

        res = tangents(flown)
        if Y0 is None:
            Y0 = self._lane_values(res[0], res[2], uall[ntau:ntau + P], x0, dt, ust if nu else None)
            if not np.isfinite(Y0).all():
                # a lane that went non-finite: the propagation stops it where it did (the fraction flown),
                # and the tangents must stop there too
                Y0 = self.tr.evaluate(N, z, pvals, t0, raw=True)
                frac = Y0[:, L.flown[0]]
                with np.errstate(invalid="ignore"):
                    flown = np.where(np.isfinite(frac), np.rint(frac * steps), steps).astype(int)
                res = tangents(flown)
        _, S, rec, S_rec = res[:4]
        ny_raw = Y0.shape[1]
        J = np.zeros((nseg, ny_raw, nd))
        J[:, yg["xf"]] = S
        Sp = S_rec if N.dense is None else S_rec[N.path_steps]
        J[:, yg["xpath"]] = Sp.transpose(1, 2, 0, 3).reshape(nseg, nx * P, nd)
        J[:, yg["upath"]] = dupath.transpose(1, 2, 0, 3).reshape(nseg, nu * P, nd)
        off = L.raw_base  # after the fraction flown: piecewise constant, zero derivatives
        if want_rates:
            R, dR = res[4], res[5]
            h = dt / steps
            dh = ddt / steps
            dud = duall[ntau + P:]
            for pk, blk in zip(N.peaks, self._peak_tangents(rec, S_rec, R, dR, h, dh, uall[ntau + P:], dud,
                                                           pvals, param_derivs, nd, nz, t0, ddt, e_t0)):
                K = blk.shape[2]
                J[:, off:off + 2 * K] = blk.reshape(nseg, 2 * K, nd)
                off += 2 * K
        self._near_tie_columns(J, Y0, z, pvals, t0)
        J[~np.isfinite(Y0).all(axis=1)] = np.nan
        Jz = J[:, :, :nz]
        Jp = {}
        c0 = nz
        for name, size in zip(param_derivs, psize):
            Jp[name] = N.reduce_jacobian(Y0, J[:, :, c0:c0 + size], self.L)
            c0 += size
        if timed:
            from mdo.transcription.numerics import T0_KEY
            Jp[T0_KEY] = N.reduce_jacobian(Y0, J[:, :, nd - 1:nd], self.L)
        return N.reduce_lanes(Y0, self.L), N.reduce_jacobian(Y0, Jz, self.L), Jp

    def _lane_values(self, xf, xpath, upath, x0, dt, ust):
        """The raw lane outputs (multiple_shooting.evaluate's Y) of a propagation without stops and without
        interval peaks, from its final and path states (nx, B), (nx, P, B) and path controls (P, nu, B); a
        lane with non-finite inputs or a non-positive duration is non-finite, as there."""
        L = self.L
        yg = L.ygroup
        nb = xf.shape[1]
        with np.errstate(invalid="ignore"):
            given = np.isfinite(dt) & (dt > 0) & np.isfinite(x0).all(axis=0)
            if ust is not None:
                given &= np.isfinite(ust).all(axis=(0, 1))
        Y = np.empty((nb, L.ny_raw))
        Y[:, yg["xf"]] = xf.T
        Y[:, yg["xpath"]] = xpath.transpose(2, 0, 1).reshape(nb, -1)
        Y[:, yg["upath"]] = upath.transpose(2, 1, 0).reshape(nb, -1)
        Y[:, yg["flown"]] = 1.0
        Y[~given] = np.nan
        return Y

    def _near_tie_columns(self, J, Y0, z, pvals, t0):
        """The columns of pchip nodes near a tie (control_tangents.near_ties) from the propagation's
        differences, as MultipleShooting.fd_jacobian takes them (its steps and its one-sided rule into
        the bounds), all perturbed copies in one batch; J (nseg, ny_raw, nd) raw, in place."""
        N, L = self.N, self.L
        scale = self.tr.scale(N)[None, :]
        near = near_ties(N.spec, L, z, scale)
        if not near.any():
            return
        seg, col = np.nonzero(near)
        h = fd_steps(N.spec.fd_step, z, scale)
        hk = h[seg, col]
        Zp = z[seg].copy()
        Zp[np.arange(seg.size), col] += hk
        Zm = z[seg].copy()
        Zm[np.arange(seg.size), col] -= hk
        Y = self.tr.evaluate(N, np.concatenate([Zp, Zm]), pvals, np.concatenate([t0[seg], t0[seg]]), raw=True)
        m = seg.size
        side = control_sides(N.spec, L, z, h)[seg, col]
        D = differences(Y0[seg], Y[:m, None], Y[m:, None], hk[:, None], side[:, None])
        J[seg, :, col] = D[:, 0]

    def _peak_tangents(self, rec, S_rec, R, dR, h, dh, ud, dud, pvals, param_derivs, nd, nz, t0, ddt, e_t0):
        """Per peak, the tangents (B, 2, K, nd) of its knot values and slopes (peaks.py)."""
        N = self.N
        out = []
        outputs = {}
        names = [pk.source[1] for pk in N.peaks if pk.source[0] == "output"]
        if names:
            outputs = self._dense_output_tangents(names, rec, S_rec, R, dR, h, dh, ud, dud, pvals,
                                                  param_derivs, nd, nz, t0, ddt, e_t0)
        for pk in N.peaks:
            kind, ref = pk.source
            if kind == "state":
                dV = S_rec[:, :, ref].transpose(1, 0, 2)                         # (B, K, nd)
                dS = (dR[:, :, ref] * h[None, :, None]
                      + R[ref][:, :, None] * dh[None, None, :]).transpose(1, 0, 2)
            else:
                dv = dud[:, :, ref] if kind == "control" else outputs[ref]      # (F, B, nd)
                dV = dv.transpose(1, 0, 2)
                dS = sample_slopes(dv, 0).transpose(1, 0, 2)
            out.append(np.stack([dV, dS], axis=1))
        return out

    def _dense_output_tangents(self, names, rec, S_rec, R, dR, h, dh, ud, dud, pvals, param_derivs, nd, nz,
                               t0, ddt, e_t0):
        """Tangents (F, B, nd) of ODE outputs at the dense points: the dense states' tangents (the
        Hermite interpolant of the step-end states and rates is linear in them) through the ODE
        Jacobian there."""
        N = self.N
        D = N.dense
        nb = h.size
        n = D.left
        c = (slice(None), None, None)
        xd = D.states(rec, R, h * D.steps)                                        # (nx, F, B)
        c4 = (slice(None), None, None, None)
        dxd = (D.h00[c4] * S_rec[n] + D.h01[c4] * S_rec[n + 1]
               + (D.h10[c4] * dR[n] + D.h11[c4] * dR[n + 1]) * h[None, :, None, None]
               + (D.h10[c] * R[:, n].transpose(1, 0, 2) + D.h11[c] * R[:, n + 1].transpose(1, 0, 2)
                  ).transpose(0, 2, 1)[..., None] * dh[None, None, None, :])      # (F, B, nx, nd)
        nn = D.size * nb
        ev = N.cache.get(nn)
        jac = self._ode_jacobian(nn, names, param_derivs)
        for i, s in enumerate(N.spec.states):
            if s.in_ode:
                ev.set_input(s.name, xd[i].reshape(nn))
        for j, cn in enumerate(N.spec.control_names):
            ev.set_input(cn, np.ascontiguousarray(ud[:, j]).reshape(nn))
        N.set_params(ev, N._tiled_params(pvals, nb, D.size), nn)
        dtd = h * D.steps
        if e_t0 is not None:
            N.set_time(ev, (t0[None, :] + D.tau[:, None] * dtd[None, :]).reshape(nn))
        with np.errstate(all="ignore"):
            F = jac.evaluate()
        Fx, Fu, Fp, Ft = self._split(jac, F, param_derivs)                # (nn, n_of, .)
        d = np.einsum("noi,nid->nod", Fx, dxd.reshape(nn, N.nx, nd))
        if Fu is not None:
            d += np.einsum("noj,njd->nod", Fu, dud.reshape(nn, N.nu, nd))
        if Fp is not None:
            d[:, :, nz:nz + Fp.shape[2]] += Fp
        if Ft is not None:
            dtime = (e_t0[None, :] + D.tau[:, None] * ddt[None, :])                # (F, nd)
            d += Ft[:, :, None] * np.repeat(dtime, nb, axis=0)[:, None, :]
        return {name: d[:, k].reshape(D.size, nb, nd) for k, name in enumerate(names)}
