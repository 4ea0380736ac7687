"""Keep OpenMDAO's own notices out of a study user's terminal.

OpenMDAO's deprecation and set-up notices (a top-level solver that computes gradients, constraints the
design point does not move, a sentinel its plugins still use) are about its internals and are meant for
model authors; `mdo -v` shows them. OpenMDAO installs its own warning filters when it is imported, so these
go in after that import.
"""
from __future__ import annotations

import warnings


def quiet_framework_warnings() -> None:
    import openmdao.api  # noqa: F401  (its filters first, so that ours take precedence)
    from openmdao.utils.om_warnings import OpenMDAOWarning

    warnings.filterwarnings("ignore", category=DeprecationWarning)
    warnings.filterwarnings("ignore", category=OpenMDAOWarning)
