"""Importing this module sends OpenMDAO's per-problem output folders (`<problem>_out`: reports, coloring files)
to a temporary folder removed at exit, so that a benchmark leaves nothing in the working tree. A workdir the
caller has set already (OPENMDAO_WORKDIR) is kept."""
import atexit
import os
import shutil
import tempfile

if "OPENMDAO_WORKDIR" not in os.environ:
    _tmp = tempfile.mkdtemp(prefix="bench-openmdao-")
    atexit.register(shutil.rmtree, _tmp, ignore_errors=True)
    os.environ["OPENMDAO_WORKDIR"] = _tmp
