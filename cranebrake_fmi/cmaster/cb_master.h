/*
 * The master loop of cranebrake_fmi/loop.py (MasterLoop, plant-first Gauss-Seidel on a given clock) in C,
 * for FMI 2.0 instances a host has loaded: the same FMI calls, in the same order, with the same values, so a
 * run gives the same results bit for bit; the host's per-call interpreter work is gone. The loop's order of
 * calls is the one docs/importing.md ("Latency: `a_cmd` is a direct-feedthrough output") and loop.py's docstring state; the horizon rule is
 * master.py's (the planner's stop_time output). The caller owns every buffer; nothing is allocated here.
 */
#ifndef CB_MASTER_H
#define CB_MASTER_H

#include <stddef.h>

/* The FMI 2.0 signatures (fmi2Component = void *, fmi2ValueReference = unsigned int, fmi2Boolean = int,
   fmi2Status = int; fmi2DoStep's last argument noSetFMUStatePriorToCurrentPoint). */
typedef int (*cbm_get_real)(void *, const unsigned *, size_t, double *);
typedef int (*cbm_set_real)(void *, const unsigned *, size_t, const double *);
typedef int (*cbm_get_boolean)(void *, const unsigned *, size_t, int *);
typedef int (*cbm_set_boolean)(void *, const unsigned *, size_t, const int *);
typedef int (*cbm_do_step)(void *, double, double, int);

#define CBM_PLANT_OUTPUTS 6      /* x_trolley, v_trolley, theta, dtheta, x_payload, v_payload */
#define CBM_MEASUREMENTS 3       /* v_trolley, theta, dtheta: the planner's inputs, rows[k][2..4] */
#define CBM_ROW 7                /* a_cmd, then the plant outputs */

/* The planner and plant instances, their functions and the value references the loop uses. */
typedef struct {
    void *planner, *plant;
    cbm_get_real planner_get_real;
    cbm_set_real planner_set_real;
    cbm_get_boolean planner_get_boolean;
    cbm_set_boolean planner_set_boolean;
    cbm_do_step planner_do_step;
    cbm_get_real plant_get_real;
    cbm_set_real plant_set_real;
    cbm_do_step plant_do_step;
    unsigned plant_outputs[CBM_PLANT_OUTPUTS], measurements[CBM_MEASUREMENTS];
    unsigned e_stop, a_cmd, braking, stop_time, a_trolley;
} cbm_pair;

/* Which call failed (loop.py names them from Fmi2Calls.NAMES). */
enum { CBM_GET_REAL = 0, CBM_SET_REAL = 1, CBM_GET_BOOLEAN = 2, CBM_SET_BOOLEAN = 3, CBM_DO_STEP = 4 };
enum { CBM_PLANNER = 0, CBM_PLANT = 1 };
/* What cbm_run returns. */
enum { CBM_DONE = 0, CBM_HORIZON = 1, CBM_FAILED = 2, CBM_EINVAL = 3 };

/* Where a run stopped: the point k (the next to do when done; the point of the horizon or of the failed call
   otherwise), the failed call's status, FMU and function, the planner's stop_time at the horizon. */
typedef struct {
    long k;
    int status, fmu, call;
    double stop_time;
} cbm_stop;

/*
 * Points k0..end of the loop (loop.py MasterLoop._run, order plant-first, not paced): at each point the plant's
 * outputs into rows[k][1..6], e_stop (k >= k_e, when set_estop) and the measurements rows[k][2..4] into the
 * planner, its a_cmd into rows[k][0] and braking into braking[k]; when `watch` and k >= k_e, the planner's
 * stop_time: published (> 0), or no braking after the e-stop point, is the horizon: return CBM_HORIZON with the
 * point's reads done (the caller fixes n and calls again with `resume` 1 for the rest of that point). Unless
 * n >= 0 and k == n: a_trolley = rows[k][0], doStep planner, doStep plant over [times[k], times[k] + steps[k]].
 * rows: CBM_ROW doubles per point; times, steps: one per point. A status above fmi2Warning stops the run
 * (CBM_FAILED, `stop` names the call). CBM_EINVAL for NULL arguments or k0 > end + 1.
 */
int cbm_run(const cbm_pair *pair, double *rows, int *braking, const double *times, const double *steps, long k0,
            long end, long n, long k_e, int set_estop, int watch, int resume, cbm_stop *stop);

#endif
