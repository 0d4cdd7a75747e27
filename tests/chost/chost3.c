/*
 * chost3: a minimal non-Python FMI 3.0 co-simulation master for the cranebrake FMUs (build/fmi3/).
 *
 * The scenario, master order and output of chost.c (the FMI 2.0 host), through the FMI 3.0 C API:
 * CranePlant and CraneBrakePlanner from their unzipped folders (binaries/x86_64-linux/<id>.so, dlopen),
 * plant L = 0.5, v0 = 0.27; planner L = 0.5, a_max = 0.9; e-stop from t >= t_estop; at every point
 * t_k = k*h: plant outputs -> planner inputs -> planner a_cmd, braking -> plant a_trolley -> fmi3DoStep
 * planner, plant.  stdout: the CSV and '#' summary lines of chost.c, printed with %.17g, so the two
 * hosts' outputs can be compared byte for byte (tests/fmu/test_fmi3.py).  Headers: FMPy's fmpy/c-code.
 *
 * Usage: chost3 [--logging 0|1] [--t-stop S] [--step H] [--t-estop S] PLANT_DIR PLANNER_DIR
 * Exit status: 0 ok, 1 FMI error, 2 usage/loading error.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3FunctionTypes.h"

typedef struct {
    char dir[PATH_MAX];
    char model_id[256];
    char token[256];
    char *xml;
    void *lib;
    fmi3Instance c;
    fmi3InstantiateCoSimulationTYPE *instantiate;
    fmi3FreeInstanceTYPE *free_instance;
    fmi3EnterInitializationModeTYPE *enter_init;
    fmi3ExitInitializationModeTYPE *exit_init;
    fmi3TerminateTYPE *terminate;
    fmi3GetFloat64TYPE *get_float64;
    fmi3SetFloat64TYPE *set_float64;
    fmi3GetBooleanTYPE *get_boolean;
    fmi3SetBooleanTYPE *set_boolean;
    fmi3DoStepTYPE *do_step;
} Fmu;

static void die(int code, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    fputs("chost3: ", stderr);
    vfprintf(stderr, fmt, ap);
    fputc('\n', stderr);
    va_end(ap);
    exit(code);
}

static void log_message(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message)
{
    fprintf(stderr, "[%s] status=%d category=%s: %s\n", env ? (const char *)env : "?", (int)status,
            category ? category : "", message ? message : "");
}

/* The value of attribute `name` of the first element after `from` whose start tag contains `anchor`. */
static void attribute(const Fmu *m, const char *from, const char *anchor, const char *name, char *out,
                      size_t outlen)
{
    const char *start = strstr(m->xml, from);
    const char *at = start ? strstr(start, anchor) : NULL;
    const char *end = at ? strchr(at, '>') : NULL;
    while (at && end && at > m->xml && *at != '<') at--;      /* back to the element's '<' */
    char key[64];
    snprintf(key, sizeof key, " %s=\"", name);
    const char *v = at ? strstr(at, key) : NULL;
    const char *q = v && v < end ? strchr(v + strlen(key), '"') : NULL;
    if (!q || (size_t)(q - v - strlen(key)) >= outlen) die(2, "%s: no %s in the element of %s", m->dir, name, anchor);
    memcpy(out, v + strlen(key), (size_t)(q - v - strlen(key)));
    out[q - v - strlen(key)] = '\0';
}

static fmi3ValueReference vr_of(const Fmu *m, const char *var)
{
    char anchor[300], buf[32];
    snprintf(anchor, sizeof anchor, " name=\"%s\"", var);
    attribute(m, "<ModelVariables", anchor, "valueReference", buf, sizeof buf);
    return (fmi3ValueReference)strtoul(buf, NULL, 10);
}

static void *sym(Fmu *m, const char *name)
{
    void *f = dlsym(m->lib, name);
    if (!f) die(2, "%s: missing symbol %s: %s", m->model_id, name, dlerror());
    return f;
}

static void load(Fmu *m, const char *dir)
{
    char path[PATH_MAX + 320];
    if (!realpath(dir, m->dir)) die(2, "no such FMU folder: %s", dir);
    snprintf(path, sizeof path, "%s/modelDescription.xml", m->dir);
    FILE *f = fopen(path, "rb");
    if (!f) die(2, "cannot open %s", path);
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    if (n < 0 || !(m->xml = malloc((size_t)n + 1)) || fread(m->xml, 1, (size_t)n, f) != (size_t)n)
        die(2, "cannot read %s", path);
    m->xml[n] = '\0';
    fclose(f);
    attribute(m, "<fmiModelDescription", "<fmiModelDescription", "instantiationToken", m->token, sizeof m->token);
    attribute(m, "<CoSimulation", "<CoSimulation", "modelIdentifier", m->model_id, sizeof m->model_id);
    snprintf(path, sizeof path, "%s/binaries/x86_64-linux/%s.so", m->dir, m->model_id);
    m->lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);        /* RTLD_LOCAL: both FMUs export fmi3* */
    if (!m->lib) die(2, "dlopen %s failed: %s", path, dlerror());
    m->instantiate = sym(m, "fmi3InstantiateCoSimulation");
    m->free_instance = sym(m, "fmi3FreeInstance");
    m->enter_init = sym(m, "fmi3EnterInitializationMode");
    m->exit_init = sym(m, "fmi3ExitInitializationMode");
    m->terminate = sym(m, "fmi3Terminate");
    m->get_float64 = sym(m, "fmi3GetFloat64");
    m->set_float64 = sym(m, "fmi3SetFloat64");
    m->get_boolean = sym(m, "fmi3GetBoolean");
    m->set_boolean = sym(m, "fmi3SetBoolean");
    m->do_step = sym(m, "fmi3DoStep");
}

static void check(const Fmu *m, fmi3Status s, const char *what)
{
    if (s != fmi3OK) die(1, "%s: %s returned status %d", m->model_id, what, (int)s);
}

static void instantiate(Fmu *m, const char *instance_name, int logging_on)
{
    char resources[PATH_MAX + 16];
    snprintf(resources, sizeof resources, "%s/resources/", m->dir);   /* FMI 3.0: a native path */
    m->c = m->instantiate(instance_name, m->token, resources, fmi3False, logging_on ? fmi3True : fmi3False,
                          fmi3False, fmi3False, NULL, 0, (fmi3InstanceEnvironment)instance_name, log_message, NULL);
    if (!m->c) die(1, "%s: fmi3InstantiateCoSimulation failed", m->model_id);
}

static void set_f(const Fmu *m, const char *name, double v)
{
    fmi3ValueReference vr = vr_of(m, name);
    check(m, m->set_float64(m->c, &vr, 1, &v, 1), "fmi3SetFloat64");
}

int main(int argc, char **argv)
{
    int logging_on = 0;
    double t_stop = 4.0, h = 1e-3, t_estop = 1.0;
    int i = 1;
    for (; i < argc && strncmp(argv[i], "--", 2) == 0; i += 2) {
        if (i + 1 >= argc) die(2, "option %s needs a value", argv[i]);
        if (strcmp(argv[i], "--logging") == 0) logging_on = atoi(argv[i + 1]) != 0;
        else if (strcmp(argv[i], "--t-stop") == 0) t_stop = atof(argv[i + 1]);
        else if (strcmp(argv[i], "--step") == 0) h = atof(argv[i + 1]);
        else if (strcmp(argv[i], "--t-estop") == 0) t_estop = atof(argv[i + 1]);
        else die(2, "unknown option %s", argv[i]);
    }
    if (argc - i != 2) die(2, "usage: chost3 [--logging 0|1] [--t-stop S] [--step H] [--t-estop S] PLANT_DIR PLANNER_DIR");
    if (!(h > 0.0) || !(t_stop > 0.0)) die(2, "step and t-stop must be > 0");

    Fmu plant = {0}, planner = {0};
    load(&plant, argv[i]);
    load(&planner, argv[i + 1]);
    instantiate(&plant, "plant", logging_on);
    instantiate(&planner, "planner", logging_on);
    check(&plant, plant.enter_init(plant.c, fmi3False, 0.0, 0.0, fmi3True, t_stop), "fmi3EnterInitializationMode");
    check(&planner, planner.enter_init(planner.c, fmi3False, 0.0, 0.0, fmi3True, t_stop),
          "fmi3EnterInitializationMode");
    set_f(&plant, "L", 0.5);
    set_f(&plant, "v0", 0.27);
    set_f(&planner, "L", 0.5);
    set_f(&planner, "a_max", 0.9);
    check(&plant, plant.exit_init(plant.c), "fmi3ExitInitializationMode");
    check(&planner, planner.exit_init(planner.c), "fmi3ExitInitializationMode");

    const fmi3ValueReference plant_out[5] = {vr_of(&plant, "x_trolley"), vr_of(&plant, "v_trolley"),
                                             vr_of(&plant, "theta"), vr_of(&plant, "dtheta"),
                                             vr_of(&plant, "x_payload")};
    const fmi3ValueReference plant_in = vr_of(&plant, "a_trolley");
    const fmi3ValueReference pl_in[4] = {vr_of(&planner, "a_ref"), vr_of(&planner, "v_trolley"),
                                         vr_of(&planner, "theta"), vr_of(&planner, "dtheta")};
    const fmi3ValueReference pl_estop = vr_of(&planner, "e_stop");
    const fmi3ValueReference pl_cmd = vr_of(&planner, "a_cmd");
    const fmi3ValueReference pl_braking = vr_of(&planner, "braking");
    const fmi3ValueReference pl_feasible = vr_of(&planner, "plan_feasible");
    const fmi3ValueReference pl_info[3] = {vr_of(&planner, "safety_limit"), vr_of(&planner, "stop_time"),
                                           vr_of(&planner, "residual_swing")};

    const long n = lround(t_stop / h);
    double max_xp = -INFINITY, t_max_xp = 0.0, x_at_estop = NAN;
    printf("t,a_cmd,x_trolley,v_trolley,theta,dtheta,x_payload,braking\n");
    for (long k = 0; k <= n; k++) {
        const double t = (double)k * h;
        double y[5], u[4], a_cmd;
        fmi3Boolean e_stop = t >= t_estop, braking, event, terminate, early;
        double last;
        check(&plant, plant.get_float64(plant.c, plant_out, 5, y, 5), "fmi3GetFloat64");
        u[0] = 0.0; u[1] = y[1]; u[2] = y[2]; u[3] = y[3];
        check(&planner, planner.set_boolean(planner.c, &pl_estop, 1, &e_stop, 1), "fmi3SetBoolean");
        check(&planner, planner.set_float64(planner.c, pl_in, 4, u, 4), "fmi3SetFloat64");
        check(&planner, planner.get_float64(planner.c, &pl_cmd, 1, &a_cmd, 1), "fmi3GetFloat64");
        check(&planner, planner.get_boolean(planner.c, &pl_braking, 1, &braking, 1), "fmi3GetBoolean");
        check(&plant, plant.set_float64(plant.c, &plant_in, 1, &a_cmd, 1), "fmi3SetFloat64");
        printf("%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%d\n", t, a_cmd, y[0], y[1], y[2], y[3], y[4],
               braking ? 1 : 0);
        if (e_stop && isnan(x_at_estop)) x_at_estop = y[0];
        if (y[4] > max_xp) { max_xp = y[4]; t_max_xp = t; }
        if (k < n) {
            Fmu *both[2] = {&planner, &plant};
            for (int j = 0; j < 2; j++) {
                check(both[j], both[j]->do_step(both[j]->c, t, h, fmi3True, &event, &terminate, &early, &last),
                      "fmi3DoStep");
                if (event || terminate || early || last != t + h)
                    die(1, "%s: fmi3DoStep(%.17g, %.17g) returned event %d, terminate %d, early return %d, "
                        "last successful time %.17g", both[j]->model_id, t, h, event, terminate, early, last);
            }
        }
    }
    double info[3];
    fmi3Boolean feasible;
    check(&planner, planner.get_float64(planner.c, pl_info, 3, info, 3), "fmi3GetFloat64");
    check(&planner, planner.get_boolean(planner.c, &pl_feasible, 1, &feasible, 1), "fmi3GetBoolean");
    printf("# max_x_payload=%.17g\n", max_xp);
    printf("# t_max_x_payload=%.17g\n", t_max_xp);
    printf("# payload_excursion=%.17g\n", max_xp - x_at_estop);
    printf("# safety_limit=%.17g\n", info[0]);
    printf("# stop_time=%.17g\n", info[1]);
    printf("# residual_swing=%.17g\n", info[2]);
    printf("# plan_feasible=%d\n", feasible ? 1 : 0);
    fflush(stdout);

    check(&planner, planner.terminate(planner.c), "fmi3Terminate");
    check(&plant, plant.terminate(plant.c), "fmi3Terminate");
    planner.free_instance(planner.c);
    plant.free_instance(plant.c);
    if (dlclose(planner.lib) || dlclose(plant.lib)) die(2, "dlclose failed: %s", dlerror());
    free(planner.xml);
    free(plant.xml);
    return 0;
}
