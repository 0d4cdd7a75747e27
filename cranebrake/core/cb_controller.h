/* The e-stop controller's state machine (docs/method.md §6, sampled controllers; a port of controller.py and
   controller_state.py): latch, the braking window every plan starts with, the replay of the plan on the cycle
   grid, the tracking of the plan's speed with variable steps, the re-plan on a guessed cycle, the residual
   swing measurement and the modes DRIVE / BRAKING / REST.

   The controller does not plan. It asks a provider, given at init, for the plan of a job (the latched e-stop
   state, the cycle and the braking stage as applied: what controller.py's _plan_with_fallback receives). With
   `lazy` (controller.py's background mode) and an open braking window the job is recorded at the latch and the
   provider is called only by the first call that needs the plan; meanwhile -a_max is commanded in closed form.
   A caller that plans on a worker takes the recorded job with cb_controller_take_job after each call and makes
   its provider wait for the worker's result (cb_plan_job.submitted says which); a caller that plans in place
   ignores cb_controller_take_job (the same outputs). Without an open window the provider runs in the latching
   call.

   Nothing is allocated after init (the caller's block, sized by cb_controller_size), nothing is global, no
   threads. Units SI; commands and measurements in the plant's x axis. */
#ifndef CB_CONTROLLER_H
#define CB_CONTROLLER_H

#include <stddef.h>

#include "cb_braking.h"
#include "cb_plan.h"
#include "cb_response.h"
#include "cb_status.h"

#define CB_DRIVE 0                 /* modes: the operator's a_ref passes through (0 while an e-stop is requested), */
#define CB_BRAKING 1               /* the plan runs, */
#define CB_REST 2                  /* the plan has ended: 0 until the e-stop is released */
#define CB_AT_REST_SPEED 1e-6      /* m/s: below this, and ... */
#define CB_AT_REST_SWING 1e-6      /* rad: ... with less swing than this, an e-stop has nothing to stop */
#define CB_SETTLE_LIMIT 1.0        /* s: the longest the speed is tracked to zero after the plan ends */
#define CB_CONTROLLER_MESSAGE_SIZE 1280 /* bytes of a log message (a plan name is at most CB_PLAN_TEXT_SIZE) */

typedef struct {
    int e_stop;                    /* the e-stop request */
    double a_ref;                  /* the operator's command (m/s^2) */
    double v_trolley, theta, dtheta; /* measured trolley speed (m/s), swing angle (rad), rate (rad/s) */
} cb_measurement;

/* A plan to make: the latched e-stop state in the PLANT frame (speed, angle, rate after the at-rest clamp; the
   plan's travel frame is `direction` times it), the cycle (s, > 0) and the braking stage as applied for them
   (travel frame; a limited stage's command points into the controller's block and is valid until the
   controller's next call). */
typedef struct {
    double speed, angle, rate;
    double cycle;
    int direction;                 /* +-1: EStopState.travel_direction */
    cb_stage stage;
    double seen, origin;           /* when the e-stop was seen and when the plan starts (s) */
    int submitted;                 /* 1: taken by cb_controller_take_job (a worker makes it); 0: plan in place */
    int slot;                      /* the controller's plan slot (0, 1) the provider's `out` is */
} cb_plan_job;

/* The plan of `job` (controller.py's _plan_with_fallback): writes the plan into `out` (breaks, coefficients
   into out's storage, out->capacity_segments x out->capacity_order at most and segments * order <=
   the controller's max_coefficients; CB_ENOSPACE otherwise), and
   *feasible: whether the requested family (with its robustness) was feasible,
   *running_family, *running_inputs: the plan running (CB_FULL_DECELERATION, 0 for full deceleration),
   *limit_safety_limit: the plant-axis X (direction * X) of the last plan of the chain that had a braking stage
   (NAN when none; the safety_limit output with only the fallback left).
   Any other status than CB_OK is returned by the controller's call that needed the plan, with `reason`.
   CB_ENOSPACE (the plan does not fit) leaves the controller as before the call: the caller may move it into a
   larger block (cb_controller_move) and repeat the call, whose provider then sees the same job again. */
typedef cb_status (*cb_plan_provider)(void *ctx, const cb_plan_job *job, cb_plan *out, int *feasible,
                                      int *running_family, int *running_inputs, double *limit_safety_limit,
                                      char *reason, size_t reason_size);

/* One log message: level "info", "warning" or "error", UTF-8 text (controller.py's texts). */
typedef void (*cb_log_fn)(void *ctx, const char *level, const char *message);

typedef struct {
    cb_rig rig;                    /* L, a_max, g, v_max, rear limit (HUGE_VAL: none) */
    int family, inputs;            /* the requested family's code and N: `running` until a plan says otherwise */
    char family_name[32];          /* its name, for the messages ("steps", "poly", "time-optimal") */
    double cycle_time;             /* s; 0: none (the step size at the e-stop) */
    int lazy;                      /* 1: controller.py's background mode (plan when first needed) */
    cb_plan_provider provider;
    void *provider_ctx;
    cb_log_fn log;                 /* NULL: no messages */
    void *log_ctx;
} cb_controller_config;

typedef struct {
    int max_segments, max_order;   /* a plan's room: segments, coefficients per segment, */
    long max_coefficients;         /* and segments * order in all */
    size_t braking_work;           /* doubles for a limited braking stage (cb_braking_work_size) */
} cb_controller_capacity;

/* The braking window (controller_state.BrakingWindow): the closed-form start of every plan the fallback chain
   can return, for one state and cycle: -a_max (`command`, plant axis) holds for tau + eps < length. */
typedef struct {
    int valid;                     /* 0 before the first e-stop */
    int direction;
    cb_stage stage;
    double length, eps, command, safety_limit;
} cb_window;

typedef struct {
    double command;                /* the last delivered command */
    int mode, braking, planning;
    double stop_time, safety_limit;
    int feasible, fallback;
    int running_family, running_inputs;
    double residual_swing;
    double origin, seen, pending;  /* the latch: when the plan starts, when the e-stop was seen, the command held */
    int has_state;                 /* 0 before the first latch */
    double speed, angle, rate;     /* the latched state (plant frame) */
    int plan_slot;                 /* which of the two plan slots runs (-1: none) */
    int request, job;              /* a plan in the making: recorded / handed to a worker */
    size_t braking_work_needed;    /* after a CB_ENOSPACE of the braking stage: the doubles it needs (else 0) */
} cb_controller_outputs;

typedef struct {                   /* a plan in the controller's storage and its exact response */
    cb_plan plan;
    cb_response response;
    double *u, *v, *z;
} cb_plan_slot;

typedef struct {
    cb_controller_config config;
    cb_controller_capacity capacity;
    double omega;                  /* sqrt(g / L) */
    int mode;
    cb_plan_slot slots[2];
    cb_plan_slot *plan;            /* NULL: none (controller.py's plan is None) */
    double origin;
    int feasible, fallback;
    int running_family, running_inputs; /* CB_FULL_DECELERATION, 0: full deceleration (running None) */
    double residual_swing;
    int has_delivered; double delivered_t, delivered_value;
    int has_last_step; double last_step;
    double seen, pending, state_speed, state_angle, state_rate; /* the latch */
    int has_state;
    int measure_residual;
    int has_guess; double guess;
    int has_limit; double limit_safety_limit;
    int request, job;              /* a plan in the making: recorded (not handed over) / handed to a worker */
    cb_plan_job pending_job;
    cb_window window;
    double steps_cycle;            /* StepTracking */
    int has_braking_step; double braking_step;
    int tracking; double largest_step;
    double *braking_work;
    size_t braking_work_needed;
    cb_controller_outputs outputs;  /* published at the end of every call (cb_controller_outputs_view) */
} cb_controller;

/* Bytes of the caller's block for a controller of this capacity (aligned to double); 0 when out of range. */
size_t cb_controller_size(const cb_controller_capacity *capacity);

/* The controller `from` moved into a new block of a capacity at least as large in every field (its state, plans
   and braking stage copied, pointers rebased); `from`'s block may be freed afterwards. For a caller that grows
   the storage after a CB_ENOSPACE (then repeats the call). CB_EINVAL for a smaller capacity. */
cb_status cb_controller_move(const cb_controller *from, void *block, size_t size,
                             const cb_controller_capacity *capacity, cb_controller **out, char *reason,
                             size_t reason_size);

/* method.md §6: a controller in DRIVE mode in the caller's block (cb_controller_size bytes, double-aligned);
   *out points into it. CB_EINVAL for a bad rig, family, provider or capacity; CB_ENOSPACE for a small block. */
cb_status cb_controller_init(void *block, size_t size, const cb_controller_config *config,
                             const cb_controller_capacity *capacity, cb_controller **out, char *reason,
                             size_t reason_size);

/* controller.py Measurement.bad_value: 1 and (name, value, why) of the first input the controller cannot use
   (a non-finite a_ref, v_trolley, theta, dtheta; theta outside +-pi/2), else 0. Any pointer may be NULL. */
int cb_measurement_bad(const cb_measurement *m, const char **name, double *value, const char **why);

/* method.md §6, EStopController.command: the acceleration (m/s^2) to hold from t until the next communication
   point, into *command; may latch the e-stop (on the previous step's size) and may call the provider. */
cb_status cb_controller_command(cb_controller *c, double t, const cb_measurement *m, double *command,
                                char *reason, size_t reason_size);

/* method.md §6, EStopController.step: advance over [t, t + h) with the inputs measured at t. CB_EINVAL with
   "communication step size ... is longer than the whole stop ..." for a step the plan cannot be held over. */
cb_status cb_controller_step(cb_controller *c, double t, double h, const cb_measurement *m, char *reason,
                             size_t reason_size);

/* The job recorded at the latch and not handed over yet (NULL when none): a caller planning on a worker hands
   it to the worker and marks it taken, so the provider is later called with job->submitted = 1. */
const cb_plan_job *cb_controller_take_job(cb_controller *c);

/* EStopController.close: a plan in the making is dropped (the commands then are 0 where it was needed). */
void cb_controller_close(cb_controller *c);


/* The outputs (method.md §6; EStopController's properties): stop_time from the e-stop to rest (0 while
   planning), safety_limit (plant axis; the window's while planning; the limit plan's with only the fallback). */
void cb_controller_outputs_of(const cb_controller *c, cb_controller_outputs *out);

/* The controller's outputs as of its last call (command, step, take_job, close): a view into the controller
   that a caller may keep (cheaper than cb_controller_outputs_of per query). */
const cb_controller_outputs *cb_controller_outputs_view(const cb_controller *c);

/* The braking window of the last latch or re-plan (controller.py's _window). */
const cb_window *cb_controller_window(const cb_controller *c);

/* The last job recorded (its state, cycle and stage: the latch's, or the re-plan's). */
const cb_plan_job *cb_controller_last_job(const cb_controller *c);

/* Python's repr(float) (the shortest text that reads back as x), for the messages. */
void cb_format_repr(double x, char *out, size_t size);

#endif
