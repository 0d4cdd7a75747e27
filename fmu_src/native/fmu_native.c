/*
 * fmu_native.c: the FMI-version-free part of a native cranebrake FMU instance (see fmu_native.h). The
 * messages are those of the Python runtime (fmu_src/fmi2_runtime.py, fmu_src/fmi_table.py) word for word,
 * so the status contract of docs/importing.md reads the same for both kinds of FMU.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmu_native.h"
#include "model.h"

const char *const LOG_CATEGORY[] = {"logStatusWarning", "logStatusDiscard", "logStatusError", "logStatusFatal",
                                    "logAll"};
const unsigned N_LOG_CATEGORIES = sizeof LOG_CATEGORY / sizeof *LOG_CATEGORY;

static const char *const CAUSALITY_NAME[] = {"parameter", "input", "output", "local"};

/* ------------------------------------------------------------------------------- number formatting */
void format_real(char *out, size_t size, double x)
{
    if (isnan(x)) { snprintf(out, size, "nan"); return; }
    if (isinf(x)) { snprintf(out, size, x < 0 ? "-inf" : "inf"); return; }
    char buf[40];
    int p = 1;
    for (; p < 17; p++) {                      /* the shortest decimal that reads back as x */
        snprintf(buf, sizeof buf, "%.*e", p - 1, x);
        if (strtod(buf, NULL) == x) break;
    }
    snprintf(buf, sizeof buf, "%.*e", p - 1, x);
    char digits[24];
    size_t nd = 0;
    const char *s = buf;
    int negative = *s == '-';
    if (negative) s++;
    for (; *s && *s != 'e' && *s != 'E'; s++)
        if (*s >= '0' && *s <= '9' && nd + 1 < sizeof digits) digits[nd++] = *s;
    while (nd > 1 && digits[nd - 1] == '0') nd--;
    digits[nd] = '\0';
    int e = *s ? atoi(s + 1) : 0;
    char text[64];
    size_t n = 0;
    if (negative) text[n++] = '-';
    if (e >= -4 && e < 16) {                   /* fixed notation, as repr does for 1e-4 <= |x| < 1e16 */
        if (e >= 0) {
            for (int i = 0; i <= e; i++) text[n++] = (size_t)i < nd ? digits[i] : '0';
            text[n++] = '.';
            if ((size_t)e + 1 < nd)
                for (size_t i = (size_t)e + 1; i < nd; i++) text[n++] = digits[i];
            else
                text[n++] = '0';
        } else {
            text[n++] = '0';
            text[n++] = '.';
            for (int i = 0; i < -e - 1; i++) text[n++] = '0';
            for (size_t i = 0; i < nd; i++) text[n++] = digits[i];
        }
        text[n] = '\0';
    } else {
        text[n++] = digits[0];
        if (nd > 1) {
            text[n++] = '.';
            for (size_t i = 1; i < nd; i++) text[n++] = digits[i];
        }
        snprintf(text + n, sizeof text - n, "e%c%02d", e < 0 ? '-' : '+', e < 0 ? -e : e);
    }
    snprintf(out, size, "%s", text);
}

/* A variable's value as the messages write it (Python's repr of a float, an int, True/False). */
static void format_value(char *out, size_t size, int kind, double value)
{
    if (kind == KIND_FLOAT64) format_real(out, size, value);
    else if (kind == KIND_INT32) snprintf(out, size, "%d", (int)value);
    else snprintf(out, size, "%s", value != 0.0 ? "True" : "False");
}

/* ------------------------------------------------------------------------------------- logging */
static unsigned category_bit(const char *category)
{
    for (unsigned i = 0; i < N_LOG_CATEGORIES; i++)
        if (category && strcmp(category, LOG_CATEGORY[i]) == 0) return 1u << i;
    return 0;
}

void log_text(const Core *c, int status, const char *category, const char *message)
{
    if (status < STATUS_ERROR &&
        !(c->logging_on && (c->categories & (category_bit(category) | category_bit("logAll")))))
        return;
    c->emit(c, status, category, message);
}

void log_format(const Core *c, int status, const char *fmt, ...)
{
    char buf[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    log_text(c, status, status >= STATUS_FATAL ? "logStatusFatal" : status >= STATUS_ERROR ? "logStatusError"
                        : status == STATUS_WARNING ? "logStatusWarning" : "logAll", buf);
}

int set_debug_logging(Core *c, const char *function, int logging_on, size_t n, const char *const categories[])
{
    int status;
    if (refused(c, function, ANY_BUT_FATAL, &status)) return status;
    unsigned mask = n ? 0 : ALL_CATEGORIES;
    for (size_t i = 0; i < n; i++) {
        unsigned bit = categories ? category_bit(categories[i]) : 0;
        if (!bit) {
            log_format(c, STATUS_ERROR, "%s: unknown log category %s (declared: logStatusWarning, "
                       "logStatusDiscard, logStatusError, logStatusFatal, logAll)", function,
                       categories && categories[i] ? categories[i] : "(null)");
            return STATUS_ERROR;
        }
        mask |= bit;
    }
    c->logging_on = logging_on;
    c->categories = mask;
    return STATUS_OK;
}

/* ------------------------------------------------------------------------------------ the state */
static void start_values(Values *v)
{
    for (int i = 0; i < N_VARIABLES; i++) {
        const Variable *var = &VARIABLES[i];
        v->real[i] = var->kind == KIND_FLOAT64 ? var->start : 0.0;
        v->integer[i] = var->kind == KIND_INT32 ? (int)var->start : 0;
        v->boolean[i] = var->kind == KIND_BOOLEAN ? var->start != 0.0 : 0;
    }
}

void core_init(Core *c, const char *name, int logging_on, void *model_data)
{
    snprintf(c->name, sizeof c->name, "%s", name);
    c->logging_on = logging_on;
    c->categories = ALL_CATEGORIES;
    c->state = INSTANTIATED;
    c->start_time = c->time = 0.0;
    c->model = model_data;
    start_values(&c->values);
}

int refused(Core *c, const char *function, unsigned allowed, int *status)
{
    if (!c) return *status = STATUS_ERROR, 1;
    if (c->state == FATAL && !(allowed & IN(FATAL))) {
        log_format(c, STATUS_FATAL, "%s: instance %s is unusable after a fatal error (%s)", function, c->name,
                   c->reason);
        return *status = STATUS_FATAL, 1;
    }
    if (allowed & IN(c->state)) return 0;
    char states[200] = "";
    for (int s = INSTANTIATED; s <= FATAL; s++)
        if (allowed & IN(s))
            snprintf(states + strlen(states), sizeof states - strlen(states), "%s%s", *states ? ", " : "",
                     c->state_names[s]);
    log_format(c, STATUS_ERROR, "%s called in state %s (allowed in: %s)%s%s%s", function,
               c->state_names[c->state], states, c->state == ERROR ? " [error since: " : "",
               c->state == ERROR ? c->reason : "", c->state == ERROR ? "]" : "");
    return *status = STATUS_ERROR, 1;
}

/* --------------------------------------------------------------------------------------- values */
static int no_call(Core *c, const char *function, unsigned allowed, const unsigned vr[], size_t n,
                   const void *value, int *status)
{
    if (refused(c, function, allowed, status)) return 1;
    if (n == 0) return *status = STATUS_OK, 1;
    if (vr && value) return 0;
    log_format(c, STATUS_ERROR, "%s: NULL value reference or value array for %lu values", function,
               (unsigned long)n);
    return *status = STATUS_ERROR, 1;
}

static int is_time(const Core *c, unsigned vr) { return c->has_time && vr == (unsigned)N_VARIABLES; }

/* Unknown value reference, or one of another kind: logged, 1. */
static int wrong_reference(Core *c, const char *function, int kind, unsigned vr)
{
    if (vr < (unsigned)N_VARIABLES && VARIABLES[vr].kind == kind) return 0;
    if (is_time(c, vr) && kind == KIND_FLOAT64) return 0;
    if (vr < (unsigned)N_VARIABLES || is_time(c, vr))
        log_format(c, STATUS_ERROR, "%s: value reference %u is %s, a %s variable, not a %s", function, vr,
                   is_time(c, vr) ? "time" : VARIABLES[vr].name,
                   c->kind_names[is_time(c, vr) ? KIND_FLOAT64 : VARIABLES[vr].kind], c->kind_names[kind]);
    else
        log_format(c, STATUS_ERROR, "%s: unknown value reference %u", function, vr);
    return 1;
}

int get_values(Core *c, const char *function, int kind, const unsigned vr[], size_t n, void *value)
{
    int status;
    if (no_call(c, function, READABLE, vr, n, value, &status)) return status;
    for (size_t i = 0; i < n; i++)
        if (wrong_reference(c, function, kind, vr[i])) return STATUS_ERROR;
    char why[400] = "";
    if (c->state == STEP_MODE && model_read(c->model, &c->values, c->time, vr, n, c, why, sizeof why)) {
        log_format(c, STATUS_ERROR, "%s: outputs not available: %s", function, why);
        return STATUS_ERROR;
    }
    for (size_t i = 0; i < n; i++) {
        unsigned r = vr[i];
        if (kind == KIND_FLOAT64) ((double *)value)[i] = is_time(c, r) ? c->time : c->values.real[r];
        else if (kind == KIND_INT32) ((int *)value)[i] = c->values.integer[r];
        else if (c->c_bool) ((_Bool *)value)[i] = c->values.boolean[r] != 0;
        else ((int *)value)[i] = c->values.boolean[r] != 0;
    }
    return STATUS_OK;
}

static void bound_text(char *out, size_t size, const Variable *v, int upper)
{
    if (!(upper ? v->has_max : v->has_min)) snprintf(out, size, upper ? "inf" : "-inf");
    else format_value(out, size, v->kind, upper ? v->max : v->min);
}

/* Why `value` is not a value of variable v (not finite, outside [min, max]): 1 and the text, else 0. */
static int value_problem(const Variable *v, double value, char *out, size_t size)
{
    if (v->kind == KIND_BOOLEAN) return 0;
    char text[40], lo[40], hi[40];
    /* the value is formatted only for a message: printing a double costs more than the whole call */
    if (v->kind == KIND_FLOAT64 && !isfinite(value)) {
        format_value(text, sizeof text, v->kind, value);
        snprintf(out, size, "%s %s = %s is not finite", CAUSALITY_NAME[v->causality], v->name, text);
        return 1;
    }
    if ((v->has_min && value < v->min) || (v->has_max && value > v->max)) {
        format_value(text, sizeof text, v->kind, value);
        bound_text(lo, sizeof lo, v, 0);
        bound_text(hi, sizeof hi, v, 1);
        snprintf(out, size, "%s %s = %s is outside [%s, %s]", CAUSALITY_NAME[v->causality], v->name, text, lo, hi);
        return 1;
    }
    return 0;
}

static double value_at(const Core *c, int kind, const void *value, size_t i)
{
    if (kind == KIND_FLOAT64) return ((const double *)value)[i];
    if (kind == KIND_INT32) return ((const int *)value)[i];
    return c->c_bool ? (double)(((const _Bool *)value)[i] != 0) : (double)(((const int *)value)[i] != 0);
}

/* Why the importer may not set vr to `value` now (fmi_table._checker): 1 and the text, else 0. */
static int set_problem(const Core *c, unsigned vr, double value, char *out, size_t size)
{
    if (is_time(c, vr)) return snprintf(out, size, "time is the independent variable and cannot be set"), 1;
    const Variable *v = &VARIABLES[vr];
    if (v->causality != CAUSALITY_PARAMETER && v->causality != CAUSALITY_INPUT)
        return snprintf(out, size, "%s is %s %s and cannot be set", v->name,
                        v->causality == CAUSALITY_OUTPUT ? "an" : "a", CAUSALITY_NAME[v->causality]), 1;
    if (v->fixed && c->state == STEP_MODE)
        return snprintf(out, size, "%s is a fixed parameter and cannot be set after initialization", v->name), 1;
    char why[300];
    if (value_problem(v, value, why, sizeof why)) return snprintf(out, size, "%s: value not taken", why), 1;
    return 0;
}

int set_values(Core *c, const char *function, int kind, const unsigned vr[], size_t n, const void *value)
{
    int status;
    if (no_call(c, function, WRITABLE, vr, n, value, &status)) return status;
    char why[400];
    for (size_t i = 0; i < n; i++) {                 /* every value is checked first: all or nothing */
        if (wrong_reference(c, function, kind, vr[i])) return STATUS_ERROR;
        if (set_problem(c, vr[i], value_at(c, kind, value, i), why, sizeof why)) {
            log_format(c, STATUS_ERROR, "%s: %s", function, why);
            return STATUS_ERROR;
        }
    }
    for (size_t i = 0; i < n; i++) {
        double v = value_at(c, kind, value, i);
        if (kind == KIND_FLOAT64) c->values.real[vr[i]] = v;
        else if (kind == KIND_INT32) c->values.integer[vr[i]] = (int)v;
        else c->values.boolean[vr[i]] = v != 0.0;
    }
    return STATUS_OK;
}

/* ----------------------------------------------------------------------------------- life cycle */
int setup_experiment(Core *c, const char *function, double start_time)
{
    int status;
    if (refused(c, function, IN(INSTANTIATED), &status)) return status;
    c->start_time = c->time = start_time;
    return STATUS_OK;
}

int enter_initialization(Core *c, const char *function)
{
    int status;
    if (refused(c, function, IN(INSTANTIATED), &status)) return status;
    c->state = INIT_MODE;
    return STATUS_OK;
}

static double parameter_value(const Core *c, int vr)
{
    int kind = VARIABLES[vr].kind;
    return kind == KIND_FLOAT64 ? c->values.real[vr] : kind == KIND_INT32 ? c->values.integer[vr]
                                                                           : c->values.boolean[vr];
}

/* Every parameter checked again (finite, [min, max]), then the model built: step mode; else the error
   state (only get, reset, free from there). */
int exit_initialization(Core *c, const char *function)
{
    int status;
    if (refused(c, function, IN(INIT_MODE), &status)) return status;
    char why[400] = "";
    int bad = 0;
    for (int vr = 0; vr < N_VARIABLES && !bad; vr++)
        if (VARIABLES[vr].causality == CAUSALITY_PARAMETER)
            bad = value_problem(&VARIABLES[vr], parameter_value(c, vr), why, sizeof why);
    if (!bad) bad = model_start(c->model, &c->values, c->start_time, c, why, sizeof why) != 0;
    if (bad) {
        log_format(c, STATUS_ERROR, "%s: invalid parameter: %s", function, why);
        c->state = ERROR;
        snprintf(c->reason, sizeof c->reason, "%s failed (see the log above)", function);
        return STATUS_ERROR;
    }
    c->state = STEP_MODE;
    c->time = c->start_time;
    return STATUS_OK;
}

/* One communication step [t, t + h]; an Error (bad step size, a step the model cannot take) leaves the
   instance as it was. */
int do_step(Core *c, const char *function, double t, double h)
{
    int status;
    if (refused(c, function, IN(STEP_MODE), &status)) return status;
    char ts[40], hs[40], why[300];
    if (!(isfinite(h) && h > 0.0)) {
        format_real(ts, sizeof ts, t);
        format_real(hs, sizeof hs, h);
        log_format(c, STATUS_ERROR, "%s: communication step size must be finite and > 0, got %s (t = %s s, "
                   "step %s s): step not taken", function, hs, ts, hs);
        return STATUS_ERROR;
    }
    if (model_step(c->model, &c->values, t, h, c, why, sizeof why)) {
        format_real(ts, sizeof ts, t);
        format_real(hs, sizeof hs, h);
        log_format(c, STATUS_ERROR, "%s: step failed: %s (t = %s s, step %s s): step not taken", function, why, ts,
                   hs);
        return STATUS_ERROR;
    }
    c->time = t + h;
    return STATUS_OK;
}

int terminate_instance(Core *c, const char *function)
{
    int status;
    if (refused(c, function, IN(STEP_MODE), &status)) return status;
    c->state = TERMINATED;
    return STATUS_OK;
}

/* Back to instantiated with the start values (the model's data zeroed). */
int reset_instance(Core *c, const char *function)
{
    int status;
    if (refused(c, function, ANY_BUT_FATAL, &status)) return status;
    model_release(c->model);
    memset(c->model, 0, model_data_size());
    start_values(&c->values);
    c->state = INSTANTIATED;
    c->start_time = c->time = 0.0;
    c->reason[0] = '\0';
    return STATUS_OK;
}

void free_instance(Core *c) { model_release(c->model); }

int unsupported(Core *c, const char *function, const char *why)
{
    int status;
    if (refused(c, function, ANY_BUT_FATAL, &status)) return status;
    log_format(c, STATUS_ERROR, "%s: not supported (%s)", function, why);
    return STATUS_ERROR;
}
