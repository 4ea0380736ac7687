#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "engine_common.h"

static const double INPUT_START[ENGINE_N_IN] = {5000.0, 1.25, 1.0};
static const char *const INPUT_NAME[ENGINE_N_IN] = {"altitude", "mach", "throttle"};

static void emit(const EngineInstance *e, int error, const char *category, const char *fmt, va_list ap)
{
    char buf[512];
    if (!e || !e->emit) return;
    if (!error && !e->logging_on) return;
    vsnprintf(buf, sizeof buf, fmt, ap);
    e->emit(e, error, category, buf);
}

void engine_log(const EngineInstance *e, const char *category, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    emit(e, 0, category, fmt, ap);
    va_end(ap);
}

int engine_fail(const EngineInstance *e, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    emit(e, 1, "logStatusError", fmt, ap);
    va_end(ap);
    return ENGINE_ERROR;
}

static double *param_slot(EngineParams *p, size_t k)
{
    switch (k) {
    case 0: return &p->isp_peak;
    case 1: return &p->mach_peak;
    case 2: return &p->mach_width;
    case 3: return &p->rhov_ref;
    case 4: return &p->capture_exponent;
    case 5: return &p->k_throttle;
    case 6: return &p->mdot_max;
    default: return NULL;
    }
}

static int group_index(uint32_t vr, uint32_t first, uint32_t count)
{
    return (vr >= first && vr - first < count) ? (int)(vr - first) : -1;
}

int engine_output_index(const EngineInstance *e, uint32_t vr) { return group_index(vr, e->vr->output0, ENGINE_N_OUT); }
int engine_input_index(const EngineInstance *e, uint32_t vr) { return group_index(vr, e->vr->input0, ENGINE_N_IN); }
static int param_index(const EngineInstance *e, uint32_t vr) { return group_index(vr, e->vr->param0, ENGINE_N_PARAMS); }

static int initialised(const EngineInstance *e)
{
    return e->state == ENGINE_INITIALIZATION || e->state == ENGINE_EVENT || e->state == ENGINE_CONTINUOUS
           || e->state == ENGINE_STEP;
}

int engine_resize(EngineInstance *e, size_t n)
{
    size_t c, i;
    if (n != e->n) {
        double *in = malloc(sizeof(double) * ENGINE_N_IN * n);
        double *out = malloc(sizeof(double) * ENGINE_N_OUT * n);
        double *jac = malloc(sizeof(double) * ENGINE_N_IN * ENGINE_N_OUT * n);
        if (!in || !out || !jac) {
            free(in); free(out); free(jac);
            return ENGINE_ERROR;
        }
        free(e->in); free(e->out); free(e->jac);
        e->in = in; e->out = out; e->jac = jac;
        e->n = n;
    }
    for (c = 0; c < ENGINE_N_IN; ++c)
        for (i = 0; i < n; ++i) e->in[c * n + i] = INPUT_START[c];
    e->dirty = 1;
    e->jac_dirty = 1;
    return ENGINE_OK;
}

int engine_init(EngineInstance *e, const char *name, const char *token, const char *expected_token)
{
    size_t len;
    if (!name || !token) return ENGINE_ERROR;
    len = strlen(name) + 1;
    e->name = malloc(len);
    if (e->name) memcpy(e->name, name, len);
    if (strcmp(token, expected_token) != 0)
        return engine_fail(e, "instantiation token mismatch: expected %s, got %s", expected_token, token);
    engine_default_params(&e->par);
    if (!e->name || engine_resize(e, 1) != ENGINE_OK) return engine_fail(e, "out of memory");
    e->state = ENGINE_INSTANTIATED;
    engine_log(e, "logEvents", "instantiated %s (%s)", e->name, e->is_cs ? "CS" : "ME");
    return ENGINE_OK;
}

void engine_free(EngineInstance *e)
{
    if (!e) return;
    free(e->in); free(e->out); free(e->jac); free(e->name);
    free(e);
}

static void update(EngineInstance *e)
{
    size_t i, k, n = e->n;
    double o[ENGINE_N_OUT];
    if (!e->dirty) return;
    for (i = 0; i < n; ++i) {
        engine_eval(&e->par, e->in[i], e->in[n + i], e->in[2 * n + i], o, NULL);
        for (k = 0; k < ENGINE_N_OUT; ++k) e->out[k * n + i] = o[k];
    }
    e->dirty = 0;
}

static void update_jacobian(EngineInstance *e)
{
    size_t i, k, n = e->n;
    double o[ENGINE_N_OUT], j[ENGINE_N_OUT * ENGINE_N_IN];
    if (!e->jac_dirty) return;
    for (i = 0; i < n; ++i) {
        engine_eval(&e->par, e->in[i], e->in[n + i], e->in[2 * n + i], o, j);
        for (k = 0; k < ENGINE_N_OUT; ++k) e->out[k * n + i] = o[k];
        for (k = 0; k < ENGINE_N_OUT * ENGINE_N_IN; ++k) e->jac[k * n + i] = j[k];
    }
    e->dirty = 0;
    e->jac_dirty = 0;
}

/* ---- state machine ------------------------------------------------------- */

int engine_setup_time(EngineInstance *e, const char *fn, double start_time)
{
    if (!e) return ENGINE_ERROR;
    if (e->state != ENGINE_INSTANTIATED) return engine_fail(e, "%s: only allowed after instantiation", fn);
    e->time = start_time;
    return ENGINE_OK;
}

int engine_enter_initialization(EngineInstance *e, const char *fn)
{
    if (!e) return ENGINE_ERROR;
    if (e->state != ENGINE_INSTANTIATED) return engine_fail(e, "%s: only allowed after instantiation", fn);
    e->state = ENGINE_INITIALIZATION;
    return ENGINE_OK;
}

int engine_exit_initialization(EngineInstance *e, const char *fn)
{
    const char *bad;
    if (!e) return ENGINE_ERROR;
    if (e->state != ENGINE_INITIALIZATION) return engine_fail(e, "%s: not in Initialization Mode", fn);
    bad = engine_check_params(&e->par);
    if (bad) return engine_fail(e, "invalid parameter: %s", bad);
    update(e);
    e->state = e->is_cs ? ENGINE_STEP : ENGINE_EVENT;
    return ENGINE_OK;
}

int engine_enter_event_mode(EngineInstance *e, const char *fn)
{
    if (!e) return ENGINE_ERROR;
    if (e->is_cs) return engine_fail(e, "%s: this instance does not use Event Mode", fn);
    if (e->state != ENGINE_CONTINUOUS && e->state != ENGINE_EVENT)
        return engine_fail(e, "%s: not in Continuous-Time Mode", fn);
    e->state = ENGINE_EVENT;
    return ENGINE_OK;
}

int engine_require_event_mode(EngineInstance *e, const char *fn)
{
    if (!e) return ENGINE_ERROR;
    if (e->state != ENGINE_EVENT) return engine_fail(e, "%s: not in Event Mode", fn);
    return ENGINE_OK;
}

int engine_enter_continuous_time_mode(EngineInstance *e, const char *fn)
{
    if (engine_require_event_mode(e, fn) != ENGINE_OK) return ENGINE_ERROR;
    e->state = ENGINE_CONTINUOUS;
    return ENGINE_OK;
}

int engine_terminate(EngineInstance *e, const char *fn)
{
    if (!e) return ENGINE_ERROR;
    if (!initialised(e) || e->state == ENGINE_INITIALIZATION)
        return engine_fail(e, "%s: the instance is not initialised", fn);
    e->state = ENGINE_TERMINATED;
    return ENGINE_OK;
}

int engine_reset(EngineInstance *e)
{
    if (!e) return ENGINE_ERROR;
    engine_default_params(&e->par);
    if (engine_resize(e, 1) != ENGINE_OK) return engine_fail(e, "out of memory");
    e->time = 0.0;
    e->state = ENGINE_INSTANTIATED;
    return ENGINE_OK;
}

int engine_set_time(EngineInstance *e, double time)
{
    if (!e) return ENGINE_ERROR;
    e->time = time;
    return ENGINE_OK;
}

int engine_do_step(EngineInstance *e, const char *fn, double current_point, double step_size)
{
    if (!e) return ENGINE_ERROR;
    if (!e->is_cs || e->state != ENGINE_STEP)
        return engine_fail(e, "%s: not an initialised Co-Simulation instance in Step Mode", fn);
    if (step_size < 0.0) return engine_fail(e, "%s: negative communication step size %g", fn, step_size);
    /* The model is algebraic: a step only moves time and refreshes the outputs. */
    update(e);
    e->time = current_point + step_size;
    return ENGINE_OK;
}

int engine_unsupported(EngineInstance *e, const char *fn)
{
    if (!e) return ENGINE_ERROR;
    return engine_fail(e, "%s is not supported by this FMU", fn);
}

int engine_no_states(EngineInstance *e, const char *fn, size_t n)
{
    if (!e) return ENGINE_ERROR;
    if (n != 0)
        return engine_fail(e, "%s: this FMU has no continuous states or event indicators (got %lu)", fn,
                           (unsigned long)n);
    return ENGINE_OK;
}

/* ---- values --------------------------------------------------------------- */

static size_t value_count(const EngineInstance *e, uint32_t vr)
{
    return (engine_input_index(e, vr) >= 0 || engine_output_index(e, vr) >= 0) ? e->n : 1;
}

static int check_count(const EngineInstance *e, const char *fn, size_t total, size_t nvalues)
{
    if (total == nvalues) return ENGINE_OK;
    return engine_fail(e, "%s: expected nValues = %lu for these value references, got %lu", fn,
                       (unsigned long)total, (unsigned long)nvalues);
}

int engine_get_values(EngineInstance *e, const char *fn, const uint32_t vr[], size_t nvr,
                      double values[], size_t nvalues)
{
    size_t k, total = 0, pos = 0, n;
    if (!e) return ENGINE_ERROR;
    if (e->state == ENGINE_TERMINATED) return engine_fail(e, "%s: the instance is terminated", fn);
    for (k = 0; k < nvr; ++k) {
        if (vr[k] != e->vr->time && engine_input_index(e, vr[k]) < 0 && engine_output_index(e, vr[k]) < 0
            && param_index(e, vr[k]) < 0)
            return engine_fail(e, "%s: no Float64 (Real) variable with value reference %u", fn, (unsigned)vr[k]);
        total += value_count(e, vr[k]);
    }
    if (check_count(e, fn, total, nvalues) != ENGINE_OK) return ENGINE_ERROR;
    update(e);
    n = e->n;
    for (k = 0; k < nvr; ++k) {
        int c = engine_input_index(e, vr[k]), r = engine_output_index(e, vr[k]);
        if (c >= 0) {
            memcpy(values + pos, e->in + (size_t)c * n, sizeof(double) * n);
            pos += n;
        } else if (r >= 0) {
            memcpy(values + pos, e->out + (size_t)r * n, sizeof(double) * n);
            pos += n;
        } else if (vr[k] == e->vr->time) {
            values[pos++] = e->time;
        } else {
            values[pos++] = *param_slot(&e->par, (size_t)param_index(e, vr[k]));
        }
    }
    return ENGINE_OK;
}

int engine_set_values(EngineInstance *e, const char *fn, const uint32_t vr[], size_t nvr,
                      const double values[], size_t nvalues)
{
    size_t k, total = 0, pos, n;
    EngineParams trial;
    const char *bad;
    if (!e) return ENGINE_ERROR;
    for (k = 0; k < nvr; ++k) {
        if (engine_input_index(e, vr[k]) >= 0) {
            if (e->state == ENGINE_TERMINATED || e->state == ENGINE_CONFIGURATION)
                return engine_fail(e, "%s: inputs cannot be set in this state", fn);
        } else if (param_index(e, vr[k]) >= 0) {
            /* Tunable parameters change in Event or Step Mode, never in Continuous-Time Mode. */
            if (e->state == ENGINE_CONTINUOUS || e->state == ENGINE_TERMINATED || e->state == ENGINE_CONFIGURATION)
                return engine_fail(e, "%s: parameter (value reference %u) cannot be set in this state; "
                                      "enter Event Mode first", fn, (unsigned)vr[k]);
        } else {
            return engine_fail(e, "%s: value reference %u is not an input or a parameter", fn, (unsigned)vr[k]);
        }
        total += value_count(e, vr[k]);
    }
    if (check_count(e, fn, total, nvalues) != ENGINE_OK) return ENGINE_ERROR;
    n = e->n;
    trial = e->par;
    for (k = 0, pos = 0; k < nvr; ++k) {
        int p = param_index(e, vr[k]);
        if (p >= 0) *param_slot(&trial, (size_t)p) = values[pos];
        pos += value_count(e, vr[k]);
    }
    bad = engine_check_params(&trial);
    if (bad) return engine_fail(e, "%s: invalid parameter: %s", fn, bad);
    /* Inputs outside the model's domain: refused before anything changes, naming the first one. */
    for (k = 0, pos = 0; k < nvr; ++k) {
        int c = engine_input_index(e, vr[k]);
        size_t i = 0;
        if (c >= 0 && (bad = engine_input_domain(c, values + pos, n, &i)) != NULL)
            return engine_fail(e, "%s: %s[%lu] = %g is outside the model's domain (%s)", fn,
                               INPUT_NAME[c], (unsigned long)i, values[pos + i], bad);
        pos += value_count(e, vr[k]);
    }
    for (k = 0, pos = 0; k < nvr; ++k) {
        int c = engine_input_index(e, vr[k]);
        if (c >= 0) memcpy(e->in + (size_t)c * n, values + pos, sizeof(double) * n);
        pos += value_count(e, vr[k]);
    }
    e->par = trial;
    e->dirty = 1;
    e->jac_dirty = 1;
    return ENGINE_OK;
}

/* ---- derivatives ------------------------------------------------------------ */

int engine_derivative(EngineInstance *e, const char *fn, int adjoint,
                      const uint32_t unknowns[], size_t nunknowns, const uint32_t knowns[], size_t nknowns,
                      const double seed[], size_t nseed, double sensitivity[], size_t nsensitivity)
{
    size_t a, b, i, n, nres, nsd;
    const uint32_t *res_vr, *seed_vr;
    if (!e) return ENGINE_ERROR;
    if (!initialised(e)) return engine_fail(e, "%s: the instance is not initialised", fn);
    for (a = 0; a < nunknowns; ++a)
        if (engine_output_index(e, unknowns[a]) < 0)
            return engine_fail(e, "%s: unknown %u is not an output", fn, (unsigned)unknowns[a]);
    for (b = 0; b < nknowns; ++b)
        if (engine_input_index(e, knowns[b]) < 0)
            return engine_fail(e, "%s: known %u is not an input", fn, (unsigned)knowns[b]);
    n = e->n;
    /* The result runs over the unknowns (directional) or the knowns (adjoint), the seed over the
     * other set; the node-wise Jacobian is diagonal in the nodes, so both are one product. */
    res_vr = adjoint ? knowns : unknowns;
    nres = adjoint ? nknowns : nunknowns;
    seed_vr = adjoint ? unknowns : knowns;
    nsd = adjoint ? nunknowns : nknowns;
    if (nseed != nsd * n || nsensitivity != nres * n)
        return engine_fail(e, "%s: expected nSeed = %lu and nSensitivity = %lu, got %lu and %lu", fn,
                           (unsigned long)(nsd * n), (unsigned long)(nres * n), (unsigned long)nseed,
                           (unsigned long)nsensitivity);
    update_jacobian(e);
    for (a = 0; a < nres; ++a) {
        double *s = sensitivity + a * n;
        for (i = 0; i < n; ++i) s[i] = 0.0;
        for (b = 0; b < nsd; ++b) {
            uint32_t out_vr = adjoint ? seed_vr[b] : res_vr[a], in_vr = adjoint ? res_vr[a] : seed_vr[b];
            size_t r = (size_t)engine_output_index(e, out_vr), c = (size_t)engine_input_index(e, in_vr);
            const double *jrc = e->jac + (ENGINE_N_IN * r + c) * n;
            const double *sd = seed + b * n;
            for (i = 0; i < n; ++i) s[i] += jrc[i] * sd[i];
        }
    }
    return ENGINE_OK;
}
