"""The lane vectors of a phase's propagation, laid out once.

The propagation maps one input vector z per lane to one output vector y per lane.

- Multiple shooting, one lane per segment: z = [x0 (per state 1), U (per control nc node values),
  dt (1)]; y = [xf (per state 1), xpath (per state P), upath (per control P), fraction flown (1),
  peaks (per peak P - 1)].
- Single shooting, one lane per trajectory: z = [xinit (per state 1), U (per control nseg * nc,
  segment-major), DT (nseg)]; y = [X0 (per state nseg), XF (per state nseg), XP (per state nseg * P),
  UP (per control nseg * P), fraction flown (nseg), peaks (per peak nseg * (P - 1))].

Before the peaks are reduced (the raw lane outputs), each peak's block holds its knots' values and
slopes instead (2 K per segment, peaks.py); every block before the peaks is the same.

Each block carries the name of the PropagationComp variable it is (its inputs and outputs), so the
component, the numpy propagation (PhaseNumerics) and its finite differences read one layout.
"""
from __future__ import annotations

import numpy as np


class LaneLayout:
    """Offsets of every block of z and y for one transcription mode.

    z, y: {variable name: (indices in the lane vector, state-like)}; state-like is True for
    inputs the propagated states depend on through the dynamics (states, durations) and for
    outputs that depend on them (all but the interpolated controls). flown: the indices of the
    fraction flown in y. zgroup, ygroup: {group: slice} of the contiguous groups named in the
    module docstring (z: "states", "controls", "durations"; y: "x0" (single shooting only), "xf",
    "xpath", "upath", "flown", "peaks"), with "peaks" the reduced block.
    """

    def __init__(self, spec, nseg: int, npath: int, nc: int, peaks, single: bool, raw_knots=()):
        self.single = bool(single)
        rep = nseg if single else 1  # segments per lane
        P = npath
        states, controls = spec.states, spec.controls
        zb = [("states", [(f"{'initial_states' if single else 'states'}:{s.name}", 1, True) for s in states]),
              ("controls", [(f"controls:{c.name}", rep * nc, False) for c in controls]),
              ("durations", [("t_duration", rep, True)])]
        yb = ([("x0", [(f"states:{s.name}", nseg, True) for s in states])] if single else []) + [
            ("xf", [(f"x_final:{s.name}", rep, True) for s in states]),
            ("xpath", [(f"path:states:{s.name}", rep * P, True) for s in states]),
            ("upath", [(f"path:controls:{c.name}", rep * P, False) for c in controls]),
            ("flown", [(None, rep, True)]),
            ("peaks", [(pk.output, rep * (P - 1), True) for pk in peaks])]
        self.z, self.zgroup, self.nz = self._offsets(zb)
        y, self.ygroup, self.ny = self._offsets(yb)
        self.flown = y.pop(None)[0]
        # keyed state by state (the component declares its partials in this order, and OpenMDAO's
        # total sparsity, found at randomised points, and so the total coloring follow that order)
        order = [f"{kind}:{s.name}" for s in states
                 for kind in (("states", "x_final", "path:states") if single else ("x_final", "path:states"))]
        self.y = {name: y[name] for name in order + [n for n in y if n not in order]}
        #: where the peaks' block starts (raw or reduced)
        self.raw_base = self.ygroup["peaks"].start
        #: the raw lane outputs' length: the peaks' knot data (K knots each: values and slopes)
        self.ny_raw = self.raw_base + sum(2 * K * rep for K in raw_knots)

    @staticmethod
    def _offsets(groups):
        blocks, spans, off = {}, {}, 0
        for group, items in groups:
            start = off
            for name, size, state_like in items:
                blocks[name] = (off + np.arange(size), state_like)
                off += size
            spans[group] = slice(start, off)
        return blocks, spans, off

    def z_scale(self, spec) -> np.ndarray:
        """The scale of each z entry: the states' ref, the controls' ref, the phase's duration_ref."""
        sc = np.empty(self.nz)
        for s in spec.states:
            sc[self.z[f"{'initial_states' if self.single else 'states'}:{s.name}"][0]] = s.ref
        for c in spec.controls:
            sc[self.z[f"controls:{c.name}"][0]] = c.ref
        sc[self.z["t_duration"][0]] = spec.duration_ref
        return sc

    def pack(self, values: dict, nseg: int) -> np.ndarray:
        """z from the component's input values by name: (nz,) in single shooting, (nseg, nz) in
        multiple shooting (each input's leading axis the segment)."""
        if self.single:
            z = np.empty(self.nz)
            for name, (idx, _) in self.z.items():
                z[idx] = np.asarray(values[name], dtype=float).ravel()[:idx.size]
            return z
        z = np.empty((nseg, self.nz))
        for name, (idx, _) in self.z.items():
            z[:, idx] = np.asarray(values[name], dtype=float).reshape(nseg, idx.size)
        return z
