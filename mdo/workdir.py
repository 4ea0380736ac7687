"""OpenMDAO's per-problem output folders (`<problem>_out`: reports, coloring files) in a temporary folder."""
from __future__ import annotations

import atexit
import os
import shutil
import tempfile


def use_temporary_workdir(prefix: str = "mdo-openmdao-") -> str:
    """Point OPENMDAO_WORKDIR at a temporary folder removed at exit, so that a script (a benchmark, say)
    leaves nothing in the working tree; a workdir the caller has set already is kept. Returns the workdir."""
    if "OPENMDAO_WORKDIR" not in os.environ:
        tmp = tempfile.mkdtemp(prefix=prefix)
        atexit.register(shutil.rmtree, tmp, ignore_errors=True)
        os.environ["OPENMDAO_WORKDIR"] = tmp
    return os.environ["OPENMDAO_WORKDIR"]
