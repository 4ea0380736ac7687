"""Former home of the environment models, kept for one release so that existing imports work.

The models now live in their own modules: ``disciplines.constants`` (physical constants),
``disciplines.us76`` (the exact US Standard Atmosphere 1976), ``disciplines.atmosphere`` (its smooth
form and the Atmosphere component), ``disciplines.gravity`` (WGS-84 J2-J4 gravity and the Gravity
component) and ``disciplines.geodesy`` (altitude over the WGS-84 ellipsoid and the Altitude component).
Importing this module warns (DeprecationWarning) and re-exports their public names.
"""
import warnings

from disciplines.atmosphere import (SMOOTH_DZ, SMOOTH_Z_MAX, SMOOTH_Z_MIN, Atmosphere, smooth_atmosphere_error,
                                    us76_smooth, us76_smooth_with_derivatives)
from disciplines.constants import (G0, GAMMA_AIR, J2, J3, J4, M0_AIR, MU_EARTH, OMEGA_EARTH, R0_US76, R_AIR, R_STAR,
                                   WGS84_A, WGS84_B, WGS84_E2, WGS84_F)
from disciplines.geodesy import Altitude, ellipsoid_altitude, ellipsoid_radius
from disciplines.gravity import Gravity, gravity, gravity_with_derivatives
from disciplines.us76 import Z_LOW, Z_TOP_FIT, Z_TOP_LAYERS, us76, us76_with_derivatives

__all__ = ["Altitude", "Atmosphere", "G0", "GAMMA_AIR", "Gravity", "J2", "J3", "J4", "M0_AIR", "MU_EARTH",
           "OMEGA_EARTH", "R0_US76", "R_AIR", "R_STAR", "SMOOTH_DZ", "SMOOTH_Z_MAX", "SMOOTH_Z_MIN", "WGS84_A",
           "WGS84_B", "WGS84_E2", "WGS84_F", "Z_LOW", "Z_TOP_FIT", "Z_TOP_LAYERS", "ellipsoid_altitude",
           "ellipsoid_radius", "gravity", "gravity_with_derivatives", "smooth_atmosphere_error", "us76",
           "us76_smooth", "us76_smooth_with_derivatives", "us76_with_derivatives"]

warnings.warn("disciplines.environment is deprecated: import from disciplines.constants, disciplines.us76, "
              "disciplines.atmosphere, disciplines.gravity or disciplines.geodesy", DeprecationWarning, stacklevel=2)
