"""The lane vectors of a phase's propagation, laid out once.

The propagation maps one input vector z per lane to one output vector y per lane. What a lane is
belongs to the transcription (mdo.transcription.transcriptions): a segment in multiple shooting, a
whole phase in single shooting. Each transcription lists its blocks; this module turns the lists
into offsets.

Before the peaks are reduced (the raw lane outputs), each peak's block holds its knots' values and
slopes instead (2 K per segment, peaks.py); every block before the peaks is the same.

Each block carries the name of the PropagationComp variable it is (its inputs and outputs), so the
component, the numpy propagation (PhaseNumerics) and its finite differences read one layout.
"""
from __future__ import annotations

import numpy as np


class LaneLayout:
    """Offsets of every block of z and y for one transcription.

    z_blocks, y_blocks: [(group, [(variable name, size, state-like)])] in lane order; state-like is
    True for inputs the propagated states depend on through the dynamics (states, durations) and
    for outputs that depend on them (all but the interpolated controls). The y block named None is
    the fraction flown. y_first: the y names that lead the `y` dict, in that order. rep: segments
    per lane; nseg: the phase's segments.

    z, y: {variable name: (indices in the lane vector, state-like)}; flown: the indices of the
    fraction flown in y. zgroup, ygroup: {group: slice} (z: "states", "controls", "durations";
    y: the transcription's groups, ending with "flown" and "peaks"), with "peaks" the reduced block.
    """

    def __init__(self, z_blocks, y_blocks, y_first, rep: int, nseg: int, raw_knots=()):
        self.rep = int(rep)
        #: lanes per phase: the leading axis of the component's inputs split into lanes
        self.lanes = nseg // self.rep
        self.z, self.zgroup, self.nz = self._offsets(z_blocks)
        #: the z indices of the states, one per state in spec order
        self.z_states = np.arange(self.zgroup["states"].start, self.zgroup["states"].stop)
        y, self.ygroup, self.ny = self._offsets(y_blocks)
        self.flown = y.pop(None)[0]
        # the component declares its partials in this order, and OpenMDAO's total sparsity, found
        # at randomised points, and so the total coloring follow that order
        self.y = {name: y[name] for name in list(y_first) + [n for n in y if n not in y_first]}
        #: where the peaks' block starts (raw or reduced)
        self.raw_base = self.ygroup["peaks"].start
        #: the raw lane outputs' length: the peaks' knot data (K knots each: values and slopes)
        self.ny_raw = self.raw_base + sum(2 * K * self.rep for K in raw_knots)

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
        sc[self.zgroup["states"]] = [s.ref for s in spec.states]  # one entry per state in every lane
        for c in spec.controls:
            sc[self.z[f"controls:{c.name}"][0]] = c.ref
        sc[self.z["t_duration"][0]] = spec.duration_ref
        return sc

    def pack(self, values: dict) -> np.ndarray:
        """z (lanes, nz) from the component's input values by name, each input's leading axis the
        segment."""
        z = np.empty((self.lanes, self.nz))
        for name, (idx, _) in self.z.items():
            z[:, idx] = np.asarray(values[name], dtype=float).reshape(self.lanes, idx.size)
        return z
