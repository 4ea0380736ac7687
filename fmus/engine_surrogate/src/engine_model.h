/* Air-breathing engine surrogate (physics-models section 5, SABRE-like set),
 * with the US Standard Atmosphere 1976 layers it needs for rho and the speed
 * of sound. Pure functions: no state, no globals, so any number of FMU
 * instances can share the library. */
#ifndef ENGINE_MODEL_H
#define ENGINE_MODEL_H

#include <stddef.h>

#define ENGINE_N_IN 3  /* altitude [m], Mach [-], throttle [-] */
#define ENGINE_N_OUT 3 /* thrust [N], fuel mass flow [kg/s], Isp [s] */

typedef struct {
    double isp_peak;         /* s: peak specific impulse */
    double mach_peak;        /* -: Mach number of the peak */
    double mach_width;       /* -: Gaussian width of the Isp(Mach) bell */
    double rhov_ref;         /* kg/(m2 s): capture reference mass flux (rho V)_ref */
    double capture_exponent; /* -: n of the smooth min(1, x) capture limit */
    double k_throttle;       /* -: Isp gain from lean running at part throttle */
    double mdot_max;         /* kg/s: fuel mass flow at full throttle */
} EngineParams;

/* The documented defaults (SABRE-like set). */
void engine_default_params(EngineParams *p);

/* Returns 0 if the parameters are usable, else a static message. */
const char *engine_check_params(const EngineParams *p);

/* The inputs' domain: Mach >= 0 and throttle in [0, 1]. Outside it the formula gives negative
 * thrust and Isp, or a negative or excess fuel flow, with nothing to say so. The throttle has a
 * margin of ENGINE_THROTTLE_MARGIN for what callers do at a bound of [0, 1]: the central differences
 * of a propagation's sensitivities (steps of 1e-6 to 1e-5 of a control's scale), solvers that relax
 * bounds (IPOPT: 1e-8), the round-off of interpolated controls. NaN is inside: its outputs are NaN.
 * For the n values of input c (0 altitude, 1 Mach, 2 throttle): 0 if all are inside the domain,
 * else a static description of the domain, with *first the index of the first value outside. */
#define ENGINE_THROTTLE_MARGIN 1e-3
const char *engine_input_domain(int c, const double *values, size_t n, size_t *first);

/* Density [kg/m3] and speed of sound [m/s] at geometric altitude z [m] (US76 layers, C1 fit over
 * 86-125 km, relaxing exponential tail above, saturating continuation below -5 km), and
 * their derivatives with respect to z. */
void engine_atmosphere(double z, double *rho, double *a, double *drho_dz, double *da_dz);

/* out[0..2] = thrust, fuel flow, Isp. If jac is not null it receives
 * d out[r] / d in[c] at jac[3 r + c], in = (altitude, Mach, throttle). */
void engine_eval(const EngineParams *p, double altitude, double mach, double throttle,
                 double out[ENGINE_N_OUT], double jac[ENGINE_N_OUT * ENGINE_N_IN]);

#endif
