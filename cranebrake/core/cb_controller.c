/* The e-stop controller's state machine (docs/method.md §6): see cb_controller.h. Every function mirrors one
   method of controller.py / controller_state.py (named in its comment), operation for operation, so the
   commands are the Python controller's bit for bit (min/max with Python's argument order and NaN behaviour). */
#include "cb_controller.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cb_proof.h" /* cb_format_g */

#define CB_HALF_PI (3.14159265358979323846 / 2)

/* Python's max(a, b) and min(a, b): the first argument unless the second is strictly beyond it. */
static double py_max(double a, double b) { return b > a ? b : a; }
static double py_min(double a, double b) { return b < a ? b : a; }

/* controller.py _clip: min(max(value, -limit), limit). */
static double clip(double value, double limit) { return py_min(py_max(value, -limit), limit); }

static cb_status publish(cb_controller *c, cb_status status);

/* cb_status.h's convention: the reason written, the status returned. */
static cb_status fail(char *reason, size_t reason_size, cb_status status, const char *text)
{
    cb_set_reason(reason, reason_size, text);
    return status;
}

/* Python's format(x, ".6g") (cb_format_g), as the messages print numbers. */
static void g6(double x, char out[48])
{
    if (cb_format_g(x, 6, out, 48) != CB_OK)
        snprintf(out, 48, "?");
}

/* One log message through the caller's callback (none without one). */
static void say(const cb_controller *c, const char *level, const char *message)
{
    if (c->config.log != NULL)
        c->config.log(c->config.log_ctx, level, message);
}

/* Python's repr(float) ("short" float_repr_style): the fewest digits that read back as x, fixed notation for
   exponents -4..15, else d.ddde+XX (the refusal message of method.md §6 prints the step size so). */
void cb_format_repr(double x, char *out, size_t size)
{
    char text[64], digits[40], *e;
    int p, decpt, n, exponent;
    if (out == NULL || size == 0)
        return;
    if (isnan(x)) {
        snprintf(out, size, "nan");
        return;
    }
    if (isinf(x)) {
        snprintf(out, size, x > 0 ? "inf" : "-inf");
        return;
    }
    if (x == 0.0) {
        snprintf(out, size, signbit(x) ? "-0.0" : "0.0");
        return;
    }
    for (p = 1; p <= 17; ++p) { /* the shortest correctly rounded digits that read back as x */
        snprintf(text, sizeof text, "%.*e", p - 1, x);
        if (strtod(text, NULL) == x)
            break;
    }
    e = strchr(text, 'e');
    exponent = (int)strtol(e + 1, NULL, 10);
    n = 0;
    for (char *q = text; q < e; ++q)
        if (*q >= '0' && *q <= '9')
            digits[n++] = *q;
    digits[n] = '\0';
    decpt = exponent + 1; /* x = 0.d1d2... 10^decpt */
    {
        char body[64];
        const char *sign = x < 0 ? "-" : "";
        if (decpt <= -4 || decpt > 16) { /* float_repr_style 'short': exponent notation */
            if (n == 1)
                snprintf(body, sizeof body, "%s%ce%c%02d", sign, digits[0], exponent < 0 ? '-' : '+',
                         abs(exponent));
            else
                snprintf(body, sizeof body, "%s%c.%se%c%02d", sign, digits[0], digits + 1, exponent < 0 ? '-' : '+',
                         abs(exponent));
        } else if (decpt <= 0) {
            snprintf(body, sizeof body, "%s0.%.*s%s", sign, -decpt, "0000", digits);
        } else if (decpt >= n) {
            snprintf(body, sizeof body, "%s%s%.*s.0", sign, digits, decpt - n, "0000000000000000");
        } else {
            snprintf(body, sizeof body, "%s%.*s.%s", sign, decpt, digits, digits + decpt);
        }
        snprintf(out, size, "%s", body);
    }
}

/* -- the block ---------------------------------------------------------------------------------------- */

/* The block: the controller, then two plan slots (breaks, coefficients, u, v, z at the breaks), then the braking
   work. */
static size_t head_bytes(void)
{
    return (sizeof(cb_controller) + 15) / 16 * 16;
}

static int capacity_ok(const cb_controller_capacity *k)
{
    return k != NULL && k->max_segments >= 1 && k->max_order >= 1 && k->max_coefficients >= 1 &&
           k->max_segments < 100000000 && k->max_coefficients < 1000000000L;
}

static size_t slot_doubles(const cb_controller_capacity *k)
{
    size_t s = (size_t)k->max_segments + 1;
    return s + (size_t)k->max_coefficients + 4 * s; /* breaks, coefficients, u, v, z */
}

/* cb_controller_size: the block's bytes (cb_status.h's workspace convention). */
size_t cb_controller_size(const cb_controller_capacity *capacity)
{
    if (!capacity_ok(capacity))
        return 0;
    return head_bytes() + sizeof(double) * (2 * slot_doubles(capacity) + capacity->braking_work);
}

/* method.md §6: a controller in DRIVE mode (EStopController.__init__ / __post_init__: running = requested). */
cb_status cb_controller_init(void *block, size_t size, const cb_controller_config *config,
                             const cb_controller_capacity *capacity, cb_controller **out, char *reason,
                             size_t reason_size)
{
    cb_controller *c;
    double *at;
    cb_status status;
    if (out != NULL)
        *out = NULL;
    if (block == NULL || config == NULL || out == NULL)
        return fail(reason, reason_size, CB_EINVAL, "cb_controller_init: a NULL argument");
    if (((size_t)block) % sizeof(double) != 0)
        return fail(reason, reason_size, CB_ENOSPACE, "cb_controller_init: the block is not aligned to double");
    if (!capacity_ok(capacity))
        return fail(reason, reason_size, CB_EINVAL, "cb_controller_init: the capacity is out of range");
    if (size < cb_controller_size(capacity))
        return fail(reason, reason_size, CB_ENOSPACE, "cb_controller_init: the block is smaller than "
                                                      "cb_controller_size");
    status = cb_rig_check(&config->rig, reason, reason_size);
    if (status != CB_OK)
        return status;
    if (config->provider == NULL)
        return fail(reason, reason_size, CB_EINVAL, "cb_controller_init: no plan provider");
    if (!(config->cycle_time >= 0.0 && config->cycle_time < HUGE_VAL))
        return fail(reason, reason_size, CB_EINVAL, "cb_controller_init: cycle_time must be finite and >= 0");
    if (memchr(config->family_name, '\0', sizeof config->family_name) == NULL)
        return fail(reason, reason_size, CB_EINVAL, "cb_controller_init: family_name is not NUL-terminated");
    c = (cb_controller *)block;
    memset(c, 0, sizeof *c);
    c->config = *config;
    c->capacity = *capacity;
    c->omega = sqrt(config->rig.gravity / config->rig.length);
    c->mode = CB_DRIVE;
    c->feasible = 1;
    c->running_family = config->family;
    c->running_inputs = config->inputs;
    at = (double *)((char *)block + head_bytes());
    for (int k = 0; k < 2; ++k) {
        cb_plan_slot *s = &c->slots[k];
        size_t n = (size_t)capacity->max_segments + 1;
        s->plan.breaks = at;
        s->plan.coefficients = at + n;
        s->u = at + n + capacity->max_coefficients;
        s->v = s->u + n;
        s->z = s->v + n;
        at = s->z + 2 * n;
    }
    c->braking_work = capacity->braking_work > 0 ? at : NULL;
    c->plan = NULL;
    publish(c, CB_OK);
    cb_set_reason(reason, reason_size, "");
    *out = c;
    return CB_OK;
}

/* A pointer into the old block's braking work, rebased into the new one (NULL and outside pointers kept). */
static const double *rebase(const double *p, const double *from, size_t n, double *to)
{
    return p != NULL && from != NULL && p >= from && p < from + n ? to + (p - from) : p;
}

/* cb_controller_move: the state copied, the slots and the braking work re-pointed into the new block. */
cb_status cb_controller_move(const cb_controller *from, void *block, size_t size,
                             const cb_controller_capacity *capacity, cb_controller **out, char *reason,
                             size_t reason_size)
{
    cb_controller *c;
    cb_status status;
    const cb_controller_capacity *old;
    if (from == NULL || capacity == NULL || out == NULL)
        return fail(reason, reason_size, CB_EINVAL, "cb_controller_move: a NULL argument");
    old = &from->capacity;
    if (capacity->max_segments < old->max_segments || capacity->max_order < old->max_order ||
        capacity->max_coefficients < old->max_coefficients || capacity->braking_work < old->braking_work)
        return fail(reason, reason_size, CB_EINVAL, "cb_controller_move: the new capacity is smaller");
    status = cb_controller_init(block, size, &from->config, capacity, &c, reason, reason_size);
    if (status != CB_OK)
        return status;
    {
        cb_plan_slot slots[2];
        double *work = c->braking_work;
        size_t n_old = (size_t)old->max_segments + 1;
        for (int k = 0; k < 2; ++k)
            slots[k] = c->slots[k];
        *c = *from;
        c->capacity = *capacity;
        c->braking_work = work;
        for (int k = 0; k < 2; ++k) {
            cb_plan_slot *s = &c->slots[k];
            const cb_plan_slot *f = &from->slots[k];
            s->plan.breaks = slots[k].plan.breaks, s->plan.coefficients = slots[k].plan.coefficients;
            s->u = slots[k].u, s->v = slots[k].v, s->z = slots[k].z;
            memcpy(s->plan.breaks, f->plan.breaks, sizeof(double) * n_old);
            memcpy(s->plan.coefficients, f->plan.coefficients, sizeof(double) * (size_t)old->max_coefficients);
            memcpy(s->u, f->u, sizeof(double) * n_old);
            memcpy(s->v, f->v, sizeof(double) * n_old);
            memcpy(s->z, f->z, sizeof(double) * 2 * n_old);
            s->plan.capacity_segments = capacity->max_segments, s->plan.capacity_order = capacity->max_order;
            s->response.breaks = s->plan.breaks, s->response.coefficients = s->plan.coefficients;
            s->response.u = s->u, s->response.v = s->v, s->response.z = s->z;
        }
        c->plan = from->plan == NULL ? NULL : &c->slots[from->plan - from->slots];
        if (old->braking_work > 0)
            memcpy(work, from->braking_work, sizeof(double) * old->braking_work);
        c->window.stage.breaks = rebase(from->window.stage.breaks, from->braking_work, old->braking_work, work);
        c->window.stage.levels = rebase(from->window.stage.levels, from->braking_work, old->braking_work, work);
        c->pending_job.stage.breaks = rebase(from->pending_job.stage.breaks, from->braking_work, old->braking_work,
                                             work);
        c->pending_job.stage.levels = rebase(from->pending_job.stage.levels, from->braking_work, old->braking_work,
                                             work);
    }
    publish(c, CB_OK);
    *out = c;
    return CB_OK;
}

/* controller.py Measurement.bad_value. */
int cb_measurement_bad(const cb_measurement *m, const char **name, double *value, const char **why)
{
    const char *names[4] = {"a_ref", "v_trolley", "theta", "dtheta"};
    double values[4];
    if (isfinite(m->a_ref) && isfinite(m->v_trolley) && isfinite(m->dtheta) && -CB_HALF_PI < m->theta &&
        m->theta < CB_HALF_PI)
        return 0;
    values[0] = m->a_ref, values[1] = m->v_trolley, values[2] = m->theta, values[3] = m->dtheta;
    for (int k = 0; k < 4; ++k)
        if (!isfinite(values[k])) {
            if (name) *name = names[k];
            if (value) *value = values[k];
            if (why) *why = "not finite";
            return 1;
        }
    if (fabs(m->theta) >= CB_HALF_PI) {
        if (name) *name = "theta";
        if (value) *value = m->theta;
        if (why) *why = "outside \xc2\xb1\xcf\x80/2 rad";
        return 1;
    }
    return 0;
}

/* -- outputs -------------------------------------------------------------------------------------------- */

/* EStopController.planning: a plan in the making (recorded or handed to a worker). */
static int planning(const cb_controller *c) { return c->request || c->job; }

/* BrakingPlan.duration: the last break. */
static double plan_duration(const cb_plan_slot *s) { return s->plan.breaks[s->plan.segments]; }

/* EStopController.stop_time: e-stop to rest (s); 0 before an e-stop and while the plan is made. */
static double stop_time(const cb_controller *c)
{
    if (planning(c) || c->plan == NULL)
        return 0.0;
    return c->origin - c->seen + plan_duration(c->plan);
}

/* EStopController.safety_limit: X (plant axis); the window's while planning; the limit plan's with only the
   fallback left. */
static double safety_limit(const cb_controller *c)
{
    if (planning(c))
        return c->window.safety_limit;
    if (c->plan == NULL)
        return 0.0;
    if (c->plan->plan.has_stage)
        return c->plan->plan.direction * c->plan->plan.safety_limit;
    return c->has_limit ? c->limit_safety_limit : 0.0;
}

/* cb_controller_outputs_of: EStopController's properties (method.md §6's outputs) and the latch. */
void cb_controller_outputs_of(const cb_controller *c, cb_controller_outputs *out)
{
    out->command = c->has_delivered ? c->delivered_value : 0.0;
    out->mode = c->mode;
    out->braking = c->mode == CB_BRAKING;
    out->planning = planning(c);
    out->stop_time = stop_time(c);
    out->safety_limit = safety_limit(c);
    out->feasible = c->feasible;
    out->fallback = c->fallback;
    out->running_family = c->running_family;
    out->running_inputs = c->running_inputs;
    out->residual_swing = c->residual_swing;
    out->origin = c->origin, out->seen = c->seen, out->pending = c->pending;
    out->has_state = c->has_state;
    out->speed = c->state_speed, out->angle = c->state_angle, out->rate = c->state_rate;
    out->plan_slot = c->plan == NULL ? -1 : (int)(c->plan - c->slots);
    out->request = c->request, out->job = c->job;
    out->braking_work_needed = c->braking_work_needed;
}

/* cb_controller_outputs_view, cb_controller_window, cb_controller_last_job: read-only views (see the header). */
const cb_controller_outputs *cb_controller_outputs_view(const cb_controller *c) { return &c->outputs; }

/* The outputs after a call (every public call ends here, also on failure). */
static cb_status publish(cb_controller *c, cb_status status)
{
    cb_controller_outputs_of(c, &c->outputs);
    return status;
}

const cb_window *cb_controller_window(const cb_controller *c) { return &c->window; }

const cb_plan_job *cb_controller_last_job(const cb_controller *c) { return &c->pending_job; }

/* -- the window, the plan ------------------------------------------------------------------------------- */

/* EStopState.travel_direction: the sign of the trolley speed; at standstill of the payload's motion or offset. */
static int travel_direction(double speed, double angle, double rate, double length)
{
    double values[3];
    values[0] = speed, values[1] = speed - length * rate, values[2] = -angle;
    for (int k = 0; k < 3; ++k)
        if (values[k] != 0.0)
            return values[k] > 0 ? 1 : -1;
    return 1;
}

/* controller.py _open_window / controller_state.BrakingWindow.of (method.md §6 with §2's eq. 11 on the cycle
   grid): the braking stage as applied for the state on `cycle`, -a_max for the shorter of it and |v| / a_max;
   returns whether it covers the first command (BrakingWindow.open) in *open. */
static cb_status open_window(cb_controller *c, double speed, double angle, double rate, double cycle, int *open,
                             char *reason, size_t reason_size)
{
    cb_window w;
    const cb_rig *rig = &c->config.rig;
    char text[CB_REASON_SIZE];
    double h = cycle != 0.0 ? cycle : 0.0;   /* apply_braking: float(cycle) if cycle else 0.0 */
    cb_status status;
    memset(&w, 0, sizeof w);
    w.direction = travel_direction(speed, angle, rate, rig->length);
    status = cb_apply_braking(rig, w.direction * speed, w.direction * angle, w.direction * rate, h,
                              c->braking_work, c->capacity.braking_work, &w.stage, text, sizeof text);
    if (status == CB_ENOSPACE) {
        cb_state start;
        size_t need;
        start.u = 0.0, start.v = w.direction * speed;
        start.z[0] = w.direction * rate, start.z[1] = c->omega * (w.direction * angle);
        need = cb_braking_work_size(rig, &start, h);
        c->braking_work_needed = need;
        snprintf(text, sizeof text, "cb_apply_braking: the limited braking needs %lu doubles of workspace, the "
                 "controller holds %lu (capacity.braking_work)", (unsigned long)need,
                 (unsigned long)c->capacity.braking_work);
        return fail(reason, reason_size, CB_ENOSPACE, text);
    }
    if (status != CB_OK) {
        char full[CB_REASON_SIZE + 32];
        snprintf(full, sizeof full, "cb_apply_braking: %s", text);
        return fail(reason, reason_size, status, full);
    }
    w.valid = 1;
    w.length = py_min(w.stage.duration_applied, fabs(speed) / rig->a_max);
    w.eps = py_max(1e-9 * cycle, 1e-12);
    w.command = py_min(py_max(w.direction * -rig->a_max, -rig->a_max), rig->a_max);
    w.safety_limit = w.direction * w.stage.safety_limit;
    c->window = w;
    *open = w.eps < w.length;
    return CB_OK;
}

/* BrakingPlan.command_at via PiecewiseInput.acceleration_at: u''(t) from the segment table (Horner), 0 outside
   [0, duration) (method.md §6: the replay on the grid). */
static double command_at(const cb_plan_slot *s, double t)
{
    const cb_plan *p = &s->plan;
    int lo = 0, hi = p->segments + 1, m;
    double tau, value = 0.0;
    if (!(0.0 <= t && t < plan_duration(s)))
        return 0.0;
    t = py_max(t, p->breaks[0]);
    while (lo < hi) { /* bisect_right(breaks, t) */
        int mid = (lo + hi) / 2;
        if (t < p->breaks[mid])
            hi = mid;
        else
            lo = mid + 1;
    }
    m = lo - 1;
    if (m >= p->segments)
        return 0.0;
    tau = t - p->breaks[m];
    for (int k = p->order - 1; k >= 0; --k)
        value = value * tau + p->coefficients[(size_t)m * p->order + k];
    return value;
}

/* controller.py _plan_speed: the plan's trolley speed (travel frame) tau after its start; 0 after its end. */
static double plan_speed(const cb_plan_slot *s, double tau)
{
    double out[CB_RESPONSE_FIELDS];
    if (tau >= plan_duration(s))
        return 0.0;
    cb_response_at_one(&s->response, py_max(tau, 0.0), out);
    return out[1];
}

/* controller.py _install: the plan, whether the requested family was feasible, the running one; the mode. */
static void install(cb_controller *c, cb_plan_slot *slot, int feasible, int family, int inputs)
{
    c->plan = slot;
    c->feasible = feasible;
    c->running_family = family;
    c->running_inputs = inputs;
    c->fallback = !feasible;
    if (c->mode != CB_BRAKING && slot != NULL)
        c->mode = plan_duration(slot) > 0 ? CB_BRAKING : CB_REST;
}

/* controller.py _plan_with_fallback through the provider, into the slot not running, with its exact response
   (method.md §1) from the job's state in the plan's travel frame; then _install. */
static cb_status provide(cb_controller *c, char *reason, size_t reason_size)
{
    cb_plan_slot *slot = c->plan == &c->slots[0] ? &c->slots[1] : &c->slots[0];
    cb_plan *p = &slot->plan;
    const cb_plan_job *job = &c->pending_job;
    int feasible = 0, family = CB_FULL_DECELERATION, inputs = 0, d;
    double limit = NAN;
    char text[CB_REASON_SIZE];
    cb_status status;
    double *breaks = p->breaks, *coefficients = p->coefficients;
    memset(p, 0, sizeof *p);
    p->breaks = breaks, p->coefficients = coefficients;
    p->capacity_segments = c->capacity.max_segments;
    p->capacity_order = c->capacity.max_order;
    c->pending_job.slot = (int)(slot - c->slots);
    text[0] = '\0';
    status = c->config.provider(c->config.provider_ctx, job, p, &feasible, &family, &inputs, &limit, text,
                                sizeof text);
    if (status != CB_OK)
        return fail(reason, reason_size, status, text[0] ? text : "the plan provider failed");
    if (p->breaks != breaks || p->coefficients != coefficients || p->segments < 1 || p->order < 1 ||
        p->segments > c->capacity.max_segments || p->order > c->capacity.max_order ||
        (long)p->segments * p->order > c->capacity.max_coefficients || (p->direction != 1 && p->direction != -1))
        return fail(reason, reason_size, CB_EINVAL, "the plan provider's plan is out of the controller's storage "
                                                    "or its direction is not +-1");
    c->has_limit = !isnan(limit);
    c->limit_safety_limit = limit;
    d = p->direction;
    slot->response.segments = p->segments;
    slot->response.order = p->order;
    slot->response.omega = c->omega;
    slot->response.length = c->config.rig.length;
    slot->response.breaks = p->breaks;
    slot->response.coefficients = p->coefficients;
    slot->response.u = slot->u, slot->response.v = slot->v, slot->response.z = slot->z;
    slot->u[0] = 0.0;   /* PlantState.at_estop(state.in_travel_frame(direction), w) */
    slot->v[0] = d * job->speed;
    slot->z[0] = d * job->rate;
    slot->z[1] = c->omega * (d * job->angle);
    status = cb_response_propagate(&slot->response, text, sizeof text);
    if (status != CB_OK)
        return fail(reason, reason_size, status, text);
    install(c, slot, feasible, family, inputs);
    return CB_OK;
}

/* The job of the latched state on `cycle` with the window's braking stage (method.md §6: what every plan of the
   fallback chain gets). */
static void record_job(cb_controller *c, double cycle)
{
    cb_plan_job *j = &c->pending_job;
    j->speed = c->state_speed, j->angle = c->state_angle, j->rate = c->state_rate;
    j->cycle = cycle;
    j->direction = c->window.direction;
    j->stage = c->window.stage;
    j->seen = c->seen, j->origin = c->origin;
    j->submitted = 0;
}

/* controller.py _resolve: the plan now (made here when not handed to a worker, else the worker's), and its
   message. */
static cb_status resolve(cb_controller *c, char *reason, size_t reason_size)
{
    char message[CB_CONTROLLER_MESSAGE_SIZE], a[48], b[48];
    cb_status status;
    int request = c->request, job = c->job;
    if (!c->request && !c->job)
        return CB_OK;
    c->pending_job.submitted = c->job;
    c->request = c->job = 0;
    status = provide(c, reason, reason_size);
    if (status == CB_ENOSPACE) /* the call may be repeated in a larger block */
        c->request = request, c->job = job;
    if (status != CB_OK)
        return status;
    g6(stop_time(c), a), g6(safety_limit(c), b);
    snprintf(message, sizeof message, "plan ready: %s, stop in %s s, safety limit %s m", c->plan->plan.name, a, b);
    say(c, "info", message);
    return CB_OK;
}

/* rig.py EStopState's checks (schema.py: speed and rate finite within [-1000, 1000], the angle within
   (-pi/2, pi/2)), with its texts: CB_EINVAL. */
static cb_status check_state(double speed, double angle, double rate, char *reason, size_t reason_size)
{
    const char *labels[3] = {"speed", "initial angle", "initial rate"};
    const char *ranges[3] = {"[-1000, 1000] m/s", "(-\xcf\x80/2, \xcf\x80/2) rad", "[-1000, 1000] rad/s"};
    double values[3];
    char text[CB_REASON_SIZE], r[48];
    values[0] = speed, values[1] = angle, values[2] = rate;
    for (int k = 0; k < 3; ++k) {
        double x = values[k];
        int inside = k == 1 ? (x > -CB_HALF_PI && x < CB_HALF_PI) : (x >= -1e3 && x <= 1e3);
        if (isfinite(x) && inside)
            continue;
        cb_format_repr(x, r, sizeof r);
        if (!isfinite(x))
            snprintf(text, sizeof text, "%s must be finite, got %s", labels[k], r);
        else
            snprintf(text, sizeof text, "%s must be within %s, got %s", labels[k], ranges[k], r);
        return fail(reason, reason_size, CB_EINVAL, text);
    }
    return CB_OK;
}

/* controller.py _latch (method.md §6: the e-stop latches once; the plan starts at `origin` from the state
   measured at `seen`, advanced exactly under `pending` when origin > seen; a state at rest plans nothing). */
static cb_status latch(cb_controller *c, double seen, double origin, const cb_measurement *m, double pending,
                       double h, char *reason, size_t reason_size)
{
    double speed = m->v_trolley, angle = m->theta, rate = m->dtheta, cycle;
    char message[CB_CONTROLLER_MESSAGE_SIZE], a[48], b[48], e[48];
    int open = 0;
    cb_status status = check_state(speed, angle, rate, reason, reason_size);
    if (status != CB_OK)
        return status;
    if (origin > seen) {
        double br[2], co[1], u[2], v[2], z[4], w = c->omega;
        cb_response r;
        char text[CB_REASON_SIZE];
        br[0] = seen, br[1] = origin, co[0] = pending;
        u[0] = 0.0, v[0] = speed, z[0] = rate, z[1] = w * angle;
        r.segments = 1, r.order = 1, r.omega = w, r.length = c->config.rig.length;
        r.breaks = br, r.coefficients = co, r.u = u, r.v = v, r.z = z;
        status = cb_response_propagate(&r, text, sizeof text);
        if (status != CB_OK) {
            char full[CB_REASON_SIZE + 32];
            snprintf(full, sizeof full, "cb_response_propagate: %s", text);
            return fail(reason, reason_size, status, full);
        }
        speed = v[1], angle = z[3] / w, rate = z[2];
        status = check_state(speed, angle, rate, reason, reason_size);
        if (status != CB_OK)
            return status;
    }
    cycle = c->config.cycle_time != 0.0 ? c->config.cycle_time : h;
    c->origin = origin;
    c->steps_cycle = cycle, c->has_braking_step = 0, c->braking_step = 0.0, c->tracking = 0, c->largest_step = 0.0;
    if (fabs(speed) < CB_AT_REST_SPEED && hypot(angle, rate / c->omega) < CB_AT_REST_SWING)
        speed = angle = rate = 0.0;
    c->seen = seen, c->pending = pending;
    c->state_speed = speed, c->state_angle = angle, c->state_rate = rate, c->has_state = 1;
    status = open_window(c, speed, angle, rate, cycle, &open, reason, reason_size);
    if (status != CB_OK)
        return status;
    record_job(c, cycle);
    if (open && c->config.lazy) {
        c->plan = NULL, c->mode = CB_BRAKING;
        c->feasible = 1, c->fallback = 0;
        c->running_family = c->config.family, c->running_inputs = c->config.inputs;
        c->request = 1, c->job = 0;
        g6(seen, e), g6(c->window.length, a), g6(c->window.safety_limit, b);
        snprintf(message, sizeof message, "e-stop latched at t = %s s: full deceleration now (braking stage %s s, "
                 "safety limit %s m); planning the %s shaping stage in the background", e, a, b,
                 c->config.family_name);
        say(c, "info", message);
        return CB_OK;
    }
    status = provide(c, reason, reason_size);
    if (status != CB_OK)
        return status;
    g6(seen, e), g6(stop_time(c), a), g6(safety_limit(c), b);
    snprintf(message, sizeof message, "e-stop latched at t = %s s: %s, stop in %s s, safety limit %s m", e,
             c->plan->plan.name, a, b);
    say(c, "info", message);
    return CB_OK;
}

/* controller.py _tracked (method.md §6, variable steps): the plan's mean acceleration over the next step
   (estimated as the last) plus the measured speed error taken off over the largest step seen. */
static double tracked(const cb_controller *c, double tau, const cb_measurement *m)
{
    const cb_plan_slot *s = c->plan;
    int d = s->plan.direction;
    double h_next = c->has_last_step && c->last_step != 0.0 ? c->last_step
                    : (s->plan.cycle_time != 0.0 ? s->plan.cycle_time : 1e-3);
    double v_now = plan_speed(s, tau), v_next = plan_speed(s, tau + h_next);
    double error = d * m->v_trolley - v_now;
    double relax = py_max(c->largest_step, h_next);
    return clip(d * ((v_next - v_now) / h_next - error / relax), c->config.rig.a_max);
}

/* controller.py _value (method.md §6): a_ref passed through in DRIVE (0 once an e-stop is requested), 0 at
   rest, the pending command before the plan's start, -a_max inside the window (closed form, with tracking as
   long as the next step ends inside it), else the plan replayed on the grid (or tracked). m may be NULL. */
static cb_status value_at(cb_controller *c, double t, const cb_measurement *m, double *value, char *reason,
                          size_t reason_size)
{
    double tau, ahead, eps;
    if (c->mode == CB_DRIVE) {
        if (m == NULL || m->e_stop)
            *value = 0.0;
        else
            *value = isfinite(m->a_ref) ? clip(m->a_ref, c->config.rig.a_max) : 0.0;
        return CB_OK;
    }
    if (c->mode == CB_REST) {
        *value = 0.0;
        return CB_OK;
    }
    tau = t - c->origin;
    if (tau < 0.0) {
        *value = c->pending;
        return CB_OK;
    }
    ahead = c->tracking ? c->last_step : 0.0;
    if (tau + ahead + c->window.eps < c->window.length && (c->plan == NULL || c->tracking)) {
        *value = c->window.command;
        return CB_OK;
    }
    if (c->plan == NULL) {
        cb_status status = resolve(c, reason, reason_size);
        if (status != CB_OK)
            return status;
        if (c->plan == NULL) { /* closed while the plan was in the making: nothing to command */
            *value = 0.0;
            return CB_OK;
        }
    }
    if (c->tracking && m != NULL) {
        *value = tracked(c, tau, m);
        return CB_OK;
    }
    eps = 1e-9 * (c->plan->plan.cycle_time != 0.0 ? c->plan->plan.cycle_time : 1e-3);
    *value = clip(c->plan->plan.direction * command_at(c->plan, tau + eps), c->config.rig.a_max);
    return CB_OK;
}

/* EStopController.command (method.md §6): latch on the previous step's size (or the cycle time) when an e-stop
   is requested with usable inputs, then the value; remembered as delivered for [t, next step). */
static cb_status command_call(cb_controller *c, double t, const cb_measurement *m, double *command,
                               char *reason, size_t reason_size)
{
    double cycle, value = 0.0;
    cb_status status;
    if (c == NULL || m == NULL || command == NULL)
        return fail(reason, reason_size, CB_EINVAL, "cb_controller_command: a NULL argument");
    cb_set_reason(reason, reason_size, "");
    cycle = c->config.cycle_time != 0.0 ? c->config.cycle_time : (c->has_last_step ? c->last_step : 0.0);
    if (c->mode == CB_DRIVE && m->e_stop && cycle != 0.0 && !cb_measurement_bad(m, NULL, NULL, NULL)) {
        status = latch(c, t, t, m, 0.0, cycle, reason, reason_size);
        if (status != CB_OK)
            return status;
        c->has_guess = c->config.cycle_time == 0.0;
        c->guess = cycle;
    }
    status = value_at(c, t, m, &value, reason, reason_size);
    if (status != CB_OK)
        return status;
    c->has_delivered = 1, c->delivered_t = t, c->delivered_value = value;
    *command = value;
    return CB_OK;
}

/* controller.py _known_until: whether the step ending at `end` needs nothing of a plan still in the making. */
static int known_until(const cb_controller *c, double end, double h)
{
    if (c->plan != NULL)
        return 1;
    return end < c->origin + c->window.length - 1e-9 * py_max(h, 1e-9);
}

/* controller.py _replan (method.md §6: a command latches on the previous step's size; the step re-plans on its
   own size, kept if it starts with the command already delivered at t). */
static cb_status replan(cb_controller *c, double t, double h, double guess, char *reason, size_t reason_size)
{
    char message[CB_CONTROLLER_MESSAGE_SIZE], a[48], b[48], s[48];
    cb_plan_slot *old_plan;
    int old_feasible, old_family, old_inputs, open = 0;
    double value = 0.0;
    cb_status status;
    g6(h, a), g6(guess, b);
    if (c->request) {
        status = open_window(c, c->state_speed, c->state_angle, c->state_rate, h, &open, reason, reason_size);
        if (status != CB_OK)
            return status;
        if (open) { /* both start with full deceleration: take the plan on h */
            record_job(c, h);
            c->steps_cycle = h;
            snprintf(message, sizeof message, "e-stop re-planned on the %s s step at the e-stop (not the previous "
                     "%s s)", a, b);
            say(c, "info", message);
            return CB_OK;
        }
        status = open_window(c, c->state_speed, c->state_angle, c->state_rate, guess, &open, reason, reason_size);
        if (status != CB_OK)
            return status;
        record_job(c, guess);
        status = resolve(c, reason, reason_size);
        if (status != CB_OK)
            return status;
    }
    old_plan = c->plan, old_feasible = c->feasible, old_family = c->running_family, old_inputs = c->running_inputs;
    status = open_window(c, c->state_speed, c->state_angle, c->state_rate, h, &open, reason, reason_size);
    if (status != CB_OK)
        return status;
    record_job(c, h);
    status = provide(c, reason, reason_size);
    if (status != CB_OK)
        return status;
    if (c->has_delivered && c->delivered_t == t) {
        status = value_at(c, t, NULL, &value, reason, reason_size);
        if (status != CB_OK)
            return status;
    }
    if (!c->has_delivered || c->delivered_t != t || value != c->delivered_value) {
        install(c, old_plan, old_feasible, old_family, old_inputs);
        status = open_window(c, c->state_speed, c->state_angle, c->state_rate, guess, &open, reason, reason_size);
        if (status != CB_OK)
            return status;
        snprintf(message, sizeof message, "e-stop planned on a %s s cycle, but the step at the e-stop is %s s", b, a);
        say(c, "warning", message);
        return CB_OK;
    }
    g6(stop_time(c), s);
    snprintf(message, sizeof message, "e-stop re-planned on the %s s step at the e-stop (not the previous %s s): "
             "%s, stop in %s s", a, b, c->plan->plan.name, s);
    say(c, "info", message);
    c->steps_cycle = h;
    return CB_OK;
}

/* controller_state.StepTracking.follow (method.md §6, variable steps): from the first step of another size
   than the plan's cycle (with a fixed cycle time: than the first step of the stop) commands track. */
static void follow(cb_controller *c, double t, double h, int fixed_cycle)
{
    c->largest_step = py_max(c->largest_step, h);
    if (c->tracking || t + h <= c->origin)
        return;
    if (!c->has_braking_step) {
        c->braking_step = !fixed_cycle ? c->steps_cycle : h;
        c->has_braking_step = 1;
    }
    c->tracking = fabs(h - c->braking_step) > 1e-9 * c->braking_step;
}

/* controller.py _done_after: the end of the plan on the grid; with tracking, once the plan has ended and the
   speed predicted at t + h is at rest (or CB_SETTLE_LIMIT has passed). */
static int done_after(const cb_controller *c, double t, double h, const cb_measurement *m)
{
    double end = c->plan != NULL ? c->origin + plan_duration(c->plan) : HUGE_VAL, delivered, speed;
    if (!(t + h >= end - 1e-9 * py_max(h, 1e-9)))
        return 0;
    if (!c->tracking)
        return 1;
    delivered = c->has_delivered && c->delivered_t == t ? c->delivered_value : 0.0;
    speed = m->v_trolley + delivered * h;
    return fabs(speed) < CB_AT_REST_SPEED || t + h >= end + CB_SETTLE_LIMIT;
}

/* EStopController.step (method.md §6): the residual swing at the first step after the plan, the plan when
   this step needs it, the refusal of a step longer than the whole stop, the re-plan on the step's own size,
   the latch (planned from t + h when nothing was read for this step), rest -> drive on release, the end of
   the stop. */
static cb_status step_body(cb_controller *c, double t, double h, const cb_measurement *m, char *reason,
                           size_t reason_size);

/* The step; CB_ENOSPACE leaves the guessed cycle for the repeated call (every other change before a provider's
   or the braking stage's CB_ENOSPACE is made again the same way by the repeated call). */
static cb_status step_call(cb_controller *c, double t, double h, const cb_measurement *m, char *reason,
                           size_t reason_size)
{
    int had_guess = c->has_guess;
    double guess = c->guess;
    cb_status status = step_body(c, t, h, m, reason, reason_size);
    if (status == CB_ENOSPACE)
        c->has_guess = had_guess, c->guess = guess;
    return status;
}

static cb_status step_body(cb_controller *c, double t, double h, const cb_measurement *m, char *reason,
                           size_t reason_size)
{
    cb_status status;
    int had_guess;
    double guess;
    if (c == NULL || m == NULL)
        return fail(reason, reason_size, CB_EINVAL, "cb_controller_step: a NULL argument");
    cb_set_reason(reason, reason_size, "");
    if (c->measure_residual && !cb_measurement_bad(m, NULL, NULL, NULL)) { /* _observe */
        c->residual_swing = hypot(m->theta, m->dtheta / c->omega);
        c->measure_residual = 0;
    }
    if (c->mode == CB_BRAKING && !known_until(c, t + h, h)) {
        status = resolve(c, reason, reason_size);
        if (status != CB_OK)
            return status;
    }
    if (c->mode == CB_BRAKING && c->plan != NULL && h > plan_duration(c->plan)) {
        char text[2 * CB_REASON_SIZE], r[48], d[48];
        cb_format_repr(h, r, sizeof r);
        g6(plan_duration(c->plan), d);
        snprintf(text, sizeof text, "communication step size %s s is longer than the whole stop (%s s): the "
                 "braking command cannot be held that long", r, d);
        return fail(reason, reason_size, CB_EINVAL, text);
    }
    had_guess = c->has_guess, guess = c->guess;
    c->has_guess = 0;
    if (had_guess && c->mode == CB_BRAKING && t == c->origin && h != guess) {
        status = replan(c, t, h, guess, reason, reason_size);
        if (status != CB_OK)
            return status;
    }
    if (c->mode == CB_DRIVE && m->e_stop) {
        double pending = c->has_delivered && c->delivered_t == t ? c->delivered_value : 0.0;
        status = latch(c, t, t + h, m, pending, h, reason, reason_size);
        if (status != CB_OK)
            return status;
    } else if (c->mode == CB_REST && !m->e_stop) {
        c->mode = CB_DRIVE;
        c->plan = NULL;
    }
    if (c->mode == CB_BRAKING) {
        follow(c, t, h, c->config.cycle_time != 0.0);
        if (done_after(c, t, h, m)) {
            char message[CB_CONTROLLER_MESSAGE_SIZE], a[48], b[48];
            c->mode = CB_REST, c->measure_residual = 1;
            g6(t + h, a), g6(stop_time(c), b);
            snprintf(message, sizeof message, "plan complete at t = %s s (e-stop to rest %s s)", a, b);
            say(c, "info", message);
        }
    }
    c->has_last_step = 1, c->last_step = h;
    return CB_OK;
}

cb_status cb_controller_command(cb_controller *c, double t, const cb_measurement *m, double *command,
                                char *reason, size_t reason_size)
{
    cb_status status;
    if (c != NULL)
        c->braking_work_needed = 0;
    status = command_call(c, t, m, command, reason, reason_size);
    return c == NULL ? status : publish(c, status);
}

cb_status cb_controller_step(cb_controller *c, double t, double h, const cb_measurement *m, char *reason,
                             size_t reason_size)
{
    cb_status status;
    if (c != NULL)
        c->braking_work_needed = 0;
    status = step_call(c, t, h, m, reason, reason_size);
    return c == NULL ? status : publish(c, status);
}

const cb_plan_job *cb_controller_take_job(cb_controller *c)
{
    if (c == NULL || !c->request)
        return NULL;
    c->request = 0, c->job = 1;
    c->pending_job.submitted = 1;
    publish(c, CB_OK);
    return &c->pending_job;
}

void cb_controller_close(cb_controller *c)
{
    if (c != NULL) {
        c->request = c->job = 0;
        publish(c, CB_OK);
    }
}
