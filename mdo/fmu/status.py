"""FMI status codes and the exceptions an FMU call turns into."""
from __future__ import annotations

import openmdao.api as om

from mdo.errors import FMUError

STATUS = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")
DISCARD, ERROR, FATAL = 2, 3, 4


def status_name(status: int) -> str:
    return STATUS[status] if 0 <= status < len(STATUS) else str(status)


class FMUOutputError(FMUError, om.AnalysisError):
    """The FMU returned NaN outputs from finite inputs. An AnalysisError, so drivers can back off.

    NaN inputs are not an FMU failure: their nodes give NaN outputs, as numpy code would, and the
    batch's other nodes are unaffected (a diverged member of a batched propagation must not stop
    the others).
    """


class FMUEvaluationError(FMUError, om.AnalysisError):
    """An evaluation call (set, step, get, derivatives) returned Discard or Error: most often inputs
    outside the model's domain, which the FMU names in its log (attached to the message). An
    AnalysisError, so a driver treats the point as failed instead of stopping. Fatal stays a plain
    FMUError: the instance cannot be used again."""
