"""The Phase's old names and forms, kept for one release with a deprecation warning that says what to
call instead (README: for dymos users)."""
from __future__ import annotations

import warnings

from mdo.errors import InputError

#: add_state's old positional order after the name
_STATE_ORDER = ("rate_source", "lower", "upper", "ref", "defect_ref", "fix_initial", "fix_final", "final_value")


def positional_state_args(name, args, given: dict) -> dict:
    """add_state(name, *args): the positional arguments in their old order over the keywords `given` (in
    that order too); warns."""
    if len(args) > len(_STATE_ORDER):
        raise InputError(f"add_state {name!r}: too many positional arguments", key=f"states.{name}")
    warnings.warn(f"Phase.add_state({name!r}, ...) with positional arguments after the name is "
                  f"deprecated; pass them by keyword: add_state({name!r}, "
                  + ", ".join(f"{k}=..." for k in _STATE_ORDER[:len(args)]) + ")", DeprecationWarning, stacklevel=3)
    return {**given, **dict(zip(_STATE_ORDER, args))}


def warn_fix_final(name):
    warnings.warn(f"add_state({name!r}, fix_final=True, final_value=...) is deprecated (in dymos "
                  f"fix_final means a fixed design variable); call add_boundary_constraint({name!r}, "
                  f"loc='final', equals=...)", DeprecationWarning, stacklevel=3)


def warn_set_duration_bounds():
    warnings.warn("Phase.set_duration_bounds is deprecated: it bounds each segment's duration; call "
                  "Phase.set_segment_duration_bounds(lower, upper, ref) (the phase's total duration: "
                  "Phase.set_time_options(duration_bounds=...))", DeprecationWarning, stacklevel=3)
