#include <math.h>
#include <stddef.h>

#include "engine_model.h"

#define G0 9.80665
#define R_AIR (8314.32 / 28.9644)
#define GAMMA_AIR 1.4
#define R_EARTH_GEOPOT 6356766.0
#define N_LAYERS 7
#define Z_LOW (-5000.0)     /* below: layer 0 at a saturating altitude */
#define LOW_WIDTH 50000.0
#define Z_TOP_LAYERS 86000.0 /* above: the C1 fit of physics-models section 1 */
#define Z_TOP_FIT 125000.0   /* above: the exponential tail */
#define FIT_SCALE 10000.0
#define TAIL_SCALE_HEIGHT 10000.0
#define TAIL_RELAX 10000.0

/* This is the same atmosphere as disciplines/environment.py (us76, exact form), region by
 * region, so the FMU and the platform's numpy code agree to round-off. */

/* Base geopotential altitude [m], lapse rate [K/m], temperature [K] and ln pressure [ln Pa] of
 * each US76 layer. The pressures are the US76 recurrence from 101325 Pa in double precision (not
 * the 7-digit table: 101325, 22632.06397346291, 5474.888669677774, 868.0186847552278,
 * 110.9063055549659, 66.93887311868727, 3.956420428040725 Pa), so the model is continuous at
 * every break; their logarithms are kept to save a log per evaluation. */
static const double LAYER_H[N_LAYERS] = {0.0, 11000.0, 20000.0, 32000.0, 47000.0, 51000.0, 71000.0};
static const double LAYER_L[N_LAYERS] = {-0.0065, 0.0, 0.001, 0.0028, 0.0, -0.0028, -0.002};
static const double LAYER_T[N_LAYERS] = {288.15, 216.65, 216.65, 228.65, 270.65, 270.65, 214.65};
static const double LAYER_LNP[N_LAYERS] = {11.52608845149651, 10.027122939659227, 8.607927220172527,
                                           6.7662132406443645, 4.708685750764905, 4.203779861442011,
                                           1.3753396841602616};

/* Terms of order 2 and up of the COESA-76 fits of ln rho and ln p in x = (z - 86 km)/10 km; the
 * constant and linear terms are the layer model's own value and slope at 86 km (a C1 join). */
static const double FIT_LNRHO_HIGH[3] = {-0.1349014, 0.03465789, 0.001054189};
static const double FIT_LNP_HIGH[4] = {0.02424227, -0.04043769, 0.03247295, -0.00434302};

/* Temperature, ln p, ln rho and their derivatives per metre of geometric altitude. */
typedef struct {
    double t, dt, lnp, dlnp, lnr, dlnr;
} AtmLogs;

static AtmLogs layers(double z)
{
    AtmLogs s;
    double h = R_EARTH_GEOPOT * z / (R_EARTH_GEOPOT + z);
    double dh_dz = R_EARTH_GEOPOT / (R_EARTH_GEOPOT + z);
    int b = 0;
    dh_dz *= dh_dz;
    while (b + 1 < N_LAYERS && h >= LAYER_H[b + 1]) ++b;
    s.t = LAYER_T[b] + LAYER_L[b] * (h - LAYER_H[b]);
    if (LAYER_L[b] == 0.0)
        s.lnp = LAYER_LNP[b] - G0 * (h - LAYER_H[b]) / (R_AIR * LAYER_T[b]);
    else
        s.lnp = LAYER_LNP[b] - G0 / (R_AIR * LAYER_L[b]) * log(s.t / LAYER_T[b]);
    s.dt = LAYER_L[b] * dh_dz;
    s.dlnp = -G0 / (R_AIR * s.t) * dh_dz;
    s.lnr = s.lnp - log(R_AIR * s.t);
    s.dlnr = s.dlnp - s.dt / s.t;
    return s;
}

/* Value and x-derivative of c0 + c1 x + x^2 (high[0] + high[1] x + ...). */
static double fit_poly(double c0, double c1, const double *high, int nhigh, double x, double *dydx)
{
    double v = 0.0, d = 0.0;
    int i;
    double c[8];
    c[0] = c0;
    c[1] = c1;
    for (i = 0; i < nhigh; ++i) c[i + 2] = high[i];
    for (i = nhigh + 1; i >= 0; --i) {
        d = d * x + v;
        v = v * x + c[i];
    }
    *dydx = d;
    return v;
}

static AtmLogs fit(double z)
{
    AtmLogs j = layers(Z_TOP_LAYERS), s;
    double x = (z - Z_TOP_LAYERS) / FIT_SCALE, dr, dp;
    s.lnr = fit_poly(j.lnr, j.dlnr * FIT_SCALE, FIT_LNRHO_HIGH, 3, x, &dr);
    s.lnp = fit_poly(j.lnp, j.dlnp * FIT_SCALE, FIT_LNP_HIGH, 4, x, &dp);
    s.dlnr = dr / FIT_SCALE;
    s.dlnp = dp / FIT_SCALE;
    s.t = exp(s.lnp - s.lnr) / R_AIR;
    s.dt = s.t * (s.dlnp - s.dlnr);
    return s;
}

/* Above 125 km the slopes of ln rho and ln T relax from their 125 km values to -1/H and 0. */
static AtmLogs tail(double z)
{
    AtmLogs j = fit(Z_TOP_FIT), s;
    double lnt0 = log(j.t), dlnt0 = j.dt / j.t;
    double u = z - Z_TOP_FIT;
    double e = exp(-u / TAIL_RELAX);
    double k = j.dlnr + 1.0 / TAIL_SCALE_HEIGHT;
    double lnt, dlnt;
    s.lnr = j.lnr - u / TAIL_SCALE_HEIGHT + k * TAIL_RELAX * (1.0 - e);
    s.dlnr = -1.0 / TAIL_SCALE_HEIGHT + k * e;
    lnt = lnt0 + dlnt0 * TAIL_RELAX * (1.0 - e);
    dlnt = dlnt0 * e;
    s.t = exp(lnt);
    s.dt = s.t * dlnt;
    s.lnp = s.lnr + log(R_AIR) + lnt;
    s.dlnp = s.dlnr + dlnt;
    return s;
}

/* Below -5 km: layer 0 at zeta = Z_LOW - D tanh((Z_LOW - z)/D), finite for any finite z. */
static AtmLogs below(double z)
{
    double u = (Z_LOW - z) / LOW_WIDTH, th, zeta, dzeta;
    AtmLogs s;
    if (u > 40.0) u = 40.0; /* tanh is 1 to double precision beyond 40 */
    th = tanh(u);
    zeta = Z_LOW - LOW_WIDTH * th;
    dzeta = 1.0 - th * th;
    s = layers(zeta);
    s.dt *= dzeta;
    s.dlnp *= dzeta;
    s.dlnr *= dzeta;
    return s;
}

void engine_default_params(EngineParams *p)
{
    p->isp_peak = 4000.0;
    p->mach_peak = 4.0;
    p->mach_width = 5.0;
    p->rhov_ref = 40.0;
    p->capture_exponent = 2.0;
    p->k_throttle = 0.2;
    p->mdot_max = 50.0;
}

const char *engine_check_params(const EngineParams *p)
{
    if (!(p->mach_width > 0.0) || !isfinite(p->mach_width)) return "mach_width must be a finite number > 0";
    if (!(p->rhov_ref > 0.0) || !isfinite(p->rhov_ref)) return "rhov_ref must be a finite number > 0";
    if (!(p->capture_exponent > 0.0) || !isfinite(p->capture_exponent)) return "capture_exponent must be a finite number > 0";
    if (!(p->isp_peak > 0.0) || !isfinite(p->isp_peak)) return "isp_peak must be a finite number > 0";
    if (!(p->mdot_max > 0.0) || !isfinite(p->mdot_max)) return "mdot_max must be a finite number > 0";
    if (!isfinite(p->mach_peak) || !isfinite(p->k_throttle)) return "mach_peak and k_throttle must be finite";
    return NULL;
}

const char *engine_input_domain(int c, const double *values, size_t n, size_t *first)
{
    size_t i;
    const double lo = c == 2 ? -ENGINE_THROTTLE_MARGIN : 0.0, hi = 1.0 + ENGINE_THROTTLE_MARGIN;
    if (c == 0) return NULL;
    for (i = 0; i < n; ++i)
        if (values[i] < lo || (c == 2 && values[i] > hi)) {  /* false for NaN */
            *first = i;
            return c == 1 ? "Mach >= 0" : "0 <= throttle <= 1";
        }
    return NULL;
}

void engine_atmosphere(double z, double *rho, double *a, double *drho_dz, double *da_dz)
{
    AtmLogs s;
    if (z < Z_LOW) s = below(z);
    else if (z <= Z_TOP_LAYERS) s = layers(z);
    else if (z <= Z_TOP_FIT) s = fit(z);
    else s = tail(z); /* also NaN, which stays NaN */
    *rho = exp(s.lnr);
    *a = sqrt(GAMMA_AIR * R_AIR * s.t);
    *drho_dz = *rho * s.dlnr;
    *da_dz = 0.5 * *a * s.dt / s.t;
}

void engine_eval(const EngineParams *p, double altitude, double mach, double throttle,
                 double out[ENGINE_N_OUT], double jac[ENGINE_N_OUT * ENGINE_N_IN])
{
    double rho, a, drho, da;
    double n = p->capture_exponent;
    double dm, bell, x, xn, base, pw, fcap, dfcap, kt, isp, mdot;

    engine_atmosphere(altitude, &rho, &a, &drho, &da);
    dm = (mach - p->mach_peak) / p->mach_width;
    bell = exp(-dm * dm);
    x = rho * a * mach / p->rhov_ref;
    /* |x|^n as (x^2)^(n/2): the smooth min(1, x) stays odd in x, so a negative x cannot give NaN. */
    xn = pow(x * x, 0.5 * n);
    base = 1.0 + xn;
    pw = (n == 2.0) ? 1.0 / sqrt(base) : pow(base, -1.0 / n);
    fcap = x * pw;
    kt = 1.0 + p->k_throttle * (1.0 - throttle);
    isp = p->isp_peak * bell * fcap * kt;
    mdot = throttle * p->mdot_max;

    out[0] = mdot * G0 * isp;
    out[1] = mdot;
    out[2] = isp;

    if (jac) {
        double disp_dh, disp_dm, disp_dt;
        dfcap = pw / base;
        disp_dh = p->isp_peak * bell * kt * dfcap * mach * (drho * a + rho * da) / p->rhov_ref;
        disp_dm = p->isp_peak * kt * (-2.0 * dm / p->mach_width * bell * fcap
                                      + bell * dfcap * rho * a / p->rhov_ref);
        disp_dt = -p->isp_peak * bell * fcap * p->k_throttle;
        jac[0] = mdot * G0 * disp_dh;
        jac[1] = mdot * G0 * disp_dm;
        jac[2] = p->mdot_max * G0 * isp + mdot * G0 * disp_dt;
        jac[3] = 0.0;
        jac[4] = 0.0;
        jac[5] = p->mdot_max;
        jac[6] = disp_dh;
        jac[7] = disp_dm;
        jac[8] = disp_dt;
    }
}
