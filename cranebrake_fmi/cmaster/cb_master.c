/*
 * The master loop of loop.py in C (cb_master.h): plant-first Gauss-Seidel, the call order of docs/importing.md
 * ("The host's loop") and loop.py's docstring, the horizon of master.py's docstring.
 */
#include "cb_master.h"

#define FAILED 1   /* a status above fmi2Warning */

static int failed(cbm_stop *stop, long k, int status, int fmu, int call)
{
    stop->k = k;
    stop->status = status;
    stop->fmu = fmu;
    stop->call = call;
    return CBM_FAILED;
}

/* loop.py MasterLoop._run for order "plant-first", untimed (cb_master.h). */
int cbm_run(const cbm_pair *p, double *rows, int *braking, const double *times, const double *steps, long k0,
            long end, long n, long k_e, int set_estop, int watch, int resume, cbm_stop *stop)
{
    static const int on = 1, off = 0;
    if (!p || !rows || !braking || !times || !steps || !stop || k0 < 0 || k0 > end + 1) return CBM_EINVAL;
    stop->status = 0;
    stop->fmu = stop->call = -1;
    for (long k = k0; k <= end; k++) {
        double *row = rows + (size_t)k * CBM_ROW;
        int st;
        if (!(resume && k == k0)) {
            if ((st = p->plant_get_real(p->plant, p->plant_outputs, CBM_PLANT_OUTPUTS, row + 1)) > FAILED)
                return failed(stop, k, st, CBM_PLANT, CBM_GET_REAL);
            if (set_estop && (st = p->planner_set_boolean(p->planner, &p->e_stop, 1, k >= k_e ? &on : &off)) > FAILED)
                return failed(stop, k, st, CBM_PLANNER, CBM_SET_BOOLEAN);
            if ((st = p->planner_set_real(p->planner, p->measurements, CBM_MEASUREMENTS, row + 2)) > FAILED)
                return failed(stop, k, st, CBM_PLANNER, CBM_SET_REAL);
            if ((st = p->planner_get_real(p->planner, &p->a_cmd, 1, row)) > FAILED)
                return failed(stop, k, st, CBM_PLANNER, CBM_GET_REAL);
            if ((st = p->planner_get_boolean(p->planner, &p->braking, 1, braking + k)) > FAILED)
                return failed(stop, k, st, CBM_PLANNER, CBM_GET_BOOLEAN);
            if (watch && k >= k_e) {
                double stop_time = 0.0;
                if ((st = p->planner_get_real(p->planner, &p->stop_time, 1, &stop_time)) > FAILED)
                    return failed(stop, k, st, CBM_PLANNER, CBM_GET_REAL);
                if (stop_time > 0.0 || (k > k_e && !braking[k])) {
                    stop->k = k;
                    stop->stop_time = stop_time;
                    return CBM_HORIZON;
                }
            }
        }
        if (n < 0 || k < n) {
            if ((st = p->plant_set_real(p->plant, &p->a_trolley, 1, row)) > FAILED)
                return failed(stop, k, st, CBM_PLANT, CBM_SET_REAL);
            if ((st = p->planner_do_step(p->planner, times[k], steps[k], 1)) > FAILED)
                return failed(stop, k, st, CBM_PLANNER, CBM_DO_STEP);
            if ((st = p->plant_do_step(p->plant, times[k], steps[k], 1)) > FAILED)
                return failed(stop, k, st, CBM_PLANT, CBM_DO_STEP);
        }
    }
    stop->k = end + 1;
    return CBM_DONE;
}
