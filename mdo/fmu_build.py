"""Deprecated name of `mdo.fmu.build` (kept for one release)."""
import warnings

from mdo.fmu.build import *  # noqa: F401,F403
from mdo.fmu.build import build_all, build_dir, build_fmu, engine_fmu_path, stored_hash  # noqa: F401

warnings.warn("mdo.fmu_build is now mdo.fmu.build", DeprecationWarning, stacklevel=2)
