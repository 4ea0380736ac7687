"""The "did you mean" hint of every study error message: one wording, one matching rule."""
from __future__ import annotations

import difflib


def did_you_mean(name, choices, cutoff: float = 0.6) -> str:
    """"; did you mean 'x'?" for the closest of `choices` to `name`, or "" when none is close."""
    near = difflib.get_close_matches(str(name), [str(c) for c in choices], n=1, cutoff=cutoff)
    return f"; did you mean {near[0]!r}?" if near else ""
