"""mdo.transcription.timing.SegmentSpacingComp: the segment durations as fixed fractions of the phase
(dymos's fixed segment spacing), checked against the rule written out and by check_partials."""
from __future__ import annotations

import numpy as np
import openmdao.api as om
import pytest

from mdo.transcription.timing import SegmentSpacingComp


def _problem(n, fractions=None):
    p = om.Problem(reports=False)
    p.model.add_subsystem("s", SegmentSpacingComp(num_segments=n, fractions=fractions), promotes=["*"])
    p.setup(force_alloc_complex=True)
    return p


@pytest.mark.parametrize("fractions", [None, [1.0, 2.0, 3.0, 4.0]])
def test_spacing_is_zero_exactly_on_the_fractions_and_its_partials_are_exact(fractions):
    n = 4
    f = np.ones(n) / n if fractions is None else np.asarray(fractions) / np.sum(fractions)
    p = _problem(n, fractions)
    p.set_val("t_duration", 320.0 * f)
    p.run_model()
    np.testing.assert_allclose(p.get_val("spacing"), 0.0, atol=1e-12)
    t = np.array([10.0, 12.0, 7.0, 30.0])
    p.set_val("t_duration", t)
    p.run_model()
    # d_k = n (f_0 t_{k+1} - f_{k+1} t_0): for equal fractions t_{k+1} - t_0
    np.testing.assert_allclose(p.get_val("spacing"), n * (f[0] * t[1:] - f[1:] * t[0]), rtol=1e-14)
    if fractions is None:
        np.testing.assert_allclose(p.get_val("spacing"), t[1:] - t[0], rtol=1e-14)
    data = p.check_partials(method="cs", out_stream=None)
    for comp in data.values():
        for key, d in comp.items():
            assert d["abs error"].forward < 1e-12, key


def test_bad_fractions_are_rejected():
    with pytest.raises(ValueError, match="positive"):
        _problem(3, [1.0, -1.0, 1.0])
    with pytest.raises(ValueError, match="3 positive"):
        _problem(3, [1.0, 1.0])
