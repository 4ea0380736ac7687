"""Physical constants of the ascent's models, SI units: standard gravity, the WGS-84 ellipsoid and
gravity field, Earth's rotation, and the US Standard Atmosphere 1976's gas constants.

Plain floats only, so a discipline that needs a constant imports it from here without importing a model.
Sources: docs/physics.md.
"""
G0 = 9.80665                      # m/s**2, standard gravity (US76 and Isp definitions)
WGS84_A = 6378137.0               # m
WGS84_F = 1.0 / 298.257223563
WGS84_B = WGS84_A * (1.0 - WGS84_F)
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)
MU_EARTH = 3.986004418e14         # m**3/s**2
OMEGA_EARTH = 7.292115e-5         # rad/s
J2 = 1.08262668e-3                # JGM-3/EGM96 unnormalised zonal coefficients
J3 = -2.53265649e-6
J4 = -1.61962159e-6

R_STAR = 8314.32                  # J/(kmol K), US76 universal gas constant
M0_AIR = 28.9644                  # kg/kmol, sea-level mean molecular weight
R_AIR = R_STAR / M0_AIR           # J/(kg K)
GAMMA_AIR = 1.4
R0_US76 = 6356766.0               # m, effective Earth radius of the geopotential conversion
