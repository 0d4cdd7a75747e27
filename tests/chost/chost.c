/*
 * chost: a minimal non-Python FMI 2.0 co-simulation master for the cranebrake FMUs.
 *
 * Loads CranePlant and CraneBrakePlanner from their *unzipped* FMU folders with
 * dlopen/dlsym (FMI 2.0 C API, standard headers fmi2FunctionTypes.h /
 * fmi2TypesPlatform.h) and co-simulates an e-stop scenario, by default:
 *
 *   plant:   L = 0.5, v0 = 0.27 (all other parameters at their start values)
 *   planner: L = 0.5, a_max = 0.9 (steps shaper, N = 4, cycle_time = 0 -> step size)
 *   (--length, --speed, --a-max, --shaper, --inputs change them)
 *   e-stop requested at t >= t_estop (default 1 s), step h (default 1 ms), stop t_stop (default 4 s)
 *
 * Master order at every communication point t_k = k*h (k = 0..N, N = round(t_stop/h)):
 *   1. get plant outputs (x_trolley, v_trolley, theta, dtheta, x_payload)
 *   2. set planner inputs e_stop = (t_k >= t_estop), a_ref = 0, v_trolley, theta, dtheta
 *   3. get planner a_cmd (direct feedthrough), braking
 *   4. set plant a_trolley = a_cmd
 *   5. (k < N) fmi2DoStep(planner, t_k, h), fmi2DoStep(plant, t_k, h)
 *
 * Output (stdout): CSV header + one row per communication point
 *   t,a_cmd,x_trolley,v_trolley,theta,dtheta,x_payload,braking
 * printed with %.17g (round-trips doubles exactly), then '#' summary lines
 * (key=value): max_x_payload, t_max_x_payload, payload_excursion (max x_payload minus the
 * trolley position at the e-stop), safety_limit, stop_time, residual_swing, plan_feasible.
 *
 * The FMUs embed CPython (fmu_src/runtime): binaries/linux64/<model>.so is not linked against libpython and
 * finds its interpreter itself ($CRANEBRAKE_FMU_PYTHON, else the first python3 on PATH; see
 * docs/importing.md), so this host needs no LD_PRELOAD, PYTHONHOME or PYTHONPATH.  After the run every
 * instance is freed and both libraries are dlclose'd before exit (the FMUs must survive that).
 *
 * Usage: chost [--logging 0|1] [--t-stop S] [--step H] [--t-estop S] [--shaper K] [--inputs N]
 *              [--length L] [--speed V] [--a-max A] [--realtime 0|1] [--timing FILE] [--end free|exit]
 *              [--runs N] PLANT_DIR PLANNER_DIR
 *   --shaper K, --inputs N: the planner's shaper (1 steps, 2 poly, 3 time-optimal) and n_inputs (1, 4);
 *   --length, --speed, --a-max: the rig (plant and planner L, plant v0, planner a_max; 0.5, 0.27, 0.9);
 *   --realtime 1: each communication point starts at its wall-clock tick (start + k*h, CLOCK_MONOTONIC),
 *             prints "# missed_deadlines=M" (points that ended after the next tick);
 *   --timing FILE: per communication point k,t,planner_s,point_s: the wall time of the planner's calls
 *             (set inputs, get a_cmd and braking, doStep) and of all the point's FMI calls (both FMUs);
 *             with --end free also prints "# terminate_free_s=S", the wall time of both FMUs' fmi2Terminate
 *             and fmi2FreeInstance;
 *   --end exit: exit(0) right after the loop, without fmi2Terminate/fmi2FreeInstance/dlclose (a host
 *             that just leaves; default free: terminate, free, dlclose, return from main);
 *   --runs N: run the scenario N times, each in its own process (this program again, stdout discarded),
 *             one after the other; prints "runs=N exit0=K failed=F" and the first failures' statuses.
 * Exit status: 0 ok, 1 FMI error, 2 usage/loading error.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <spawn.h>
#include <sys/wait.h>
#include <fcntl.h>
#include <unistd.h>
#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2FunctionTypes.h"

typedef struct {
    const char *dir;        /* unzipped FMU folder */
    char model_id[256];
    char guid[256];
    char *xml;              /* modelDescription.xml contents */
    void *lib;
    fmi2Component c;
    fmi2InstantiateTYPE *instantiate;
    fmi2FreeInstanceTYPE *free_instance;
    fmi2SetupExperimentTYPE *setup_experiment;
    fmi2EnterInitializationModeTYPE *enter_init;
    fmi2ExitInitializationModeTYPE *exit_init;
    fmi2TerminateTYPE *terminate;
    fmi2GetRealTYPE *get_real;
    fmi2SetRealTYPE *set_real;
    fmi2GetBooleanTYPE *get_boolean;
    fmi2SetBooleanTYPE *set_boolean;
    fmi2GetIntegerTYPE *get_integer;
    fmi2SetIntegerTYPE *set_integer;
    fmi2DoStepTYPE *do_step;
} Fmu;

static void die(int code, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    fputs("chost: ", stderr);
    vfprintf(stderr, fmt, ap);
    fputc('\n', stderr);
    va_end(ap);
    exit(code);
}

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    (void)env;
    va_list ap;
    va_start(ap, message);
    fprintf(stderr, "[%s] status=%d category=%s: ", instance ? instance : "?", (int)status,
            category ? category : "");
    vfprintf(stderr, message, ap);
    fputc('\n', stderr);
    va_end(ap);
}

static char *read_file(const char *path)
{
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    char *buf = malloc((size_t)n + 1);
    if (!buf || fread(buf, 1, (size_t)n, f) != (size_t)n) die(2, "cannot read %s", path);
    buf[n] = '\0';
    fclose(f);
    return buf;
}

/* Value of attribute `name` inside the start tag beginning at `tag` (quote-aware scan). */
static int tag_attr(const char *tag, const char *name, char *out, size_t outlen)
{
    size_t nlen = strlen(name);
    const char *p = tag;
    while (*p && *p != '>') {
        if (*p == '"' || *p == '\'') {            /* skip a quoted value */
            const char *q = strchr(p + 1, *p);
            if (!q) return 0;
            p = q + 1;
            continue;
        }
        if ((p[-1] == ' ' || p[-1] == '\t' || p[-1] == '\n' || p[-1] == '\r') &&
            strncmp(p, name, nlen) == 0 && p[nlen] == '=' && (p[nlen + 1] == '"' || p[nlen + 1] == '\'')) {
            const char *v = p + nlen + 2, *e = strchr(v, p[nlen + 1]);
            if (!e || (size_t)(e - v) >= outlen) return 0;
            memcpy(out, v, (size_t)(e - v));
            out[e - v] = '\0';
            return 1;
        }
        p++;
    }
    return 0;
}

static fmi2ValueReference vr_of(const Fmu *m, const char *var)
{
    const char *p = m->xml;
    char buf[256];
    while ((p = strstr(p, "<ScalarVariable")) != NULL) {
        p += strlen("<ScalarVariable");
        if (tag_attr(p, "name", buf, sizeof buf) && strcmp(buf, var) == 0) {
            if (!tag_attr(p, "valueReference", buf, sizeof buf)) break;
            return (fmi2ValueReference)strtoul(buf, NULL, 10);
        }
    }
    die(2, "%s: no variable %s in modelDescription.xml", m->model_id, var);
    return 0;
}

static void *sym(Fmu *m, const char *name)
{
    void *f = dlsym(m->lib, name);
    if (!f) die(2, "%s: missing symbol %s: %s", m->model_id, name, dlerror());
    return f;
}

static void load(Fmu *m, const char *dir)
{
    char path[PATH_MAX], real[PATH_MAX];
    if (!realpath(dir, real)) die(2, "no such FMU folder: %s", dir);
    m->dir = strdup(real);
    snprintf(path, sizeof path, "%s/modelDescription.xml", m->dir);
    if (!(m->xml = read_file(path))) die(2, "cannot open %s", path);
    const char *root = strstr(m->xml, "<fmiModelDescription");
    const char *cs = strstr(m->xml, "<CoSimulation");
    if (!root || !tag_attr(root + 20, "guid", m->guid, sizeof m->guid)) die(2, "%s: no guid", path);
    if (!cs || !tag_attr(cs + 13, "modelIdentifier", m->model_id, sizeof m->model_id))
        die(2, "%s: no CoSimulation modelIdentifier", path);
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", m->dir, m->model_id);
    /* RTLD_LOCAL: the two FMUs export the same fmi2* names. */
    m->lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!m->lib) die(2, "dlopen %s failed: %s", path, dlerror());
    m->instantiate = sym(m, "fmi2Instantiate");
    m->free_instance = sym(m, "fmi2FreeInstance");
    m->setup_experiment = sym(m, "fmi2SetupExperiment");
    m->enter_init = sym(m, "fmi2EnterInitializationMode");
    m->exit_init = sym(m, "fmi2ExitInitializationMode");
    m->terminate = sym(m, "fmi2Terminate");
    m->get_real = sym(m, "fmi2GetReal");
    m->set_real = sym(m, "fmi2SetReal");
    m->get_boolean = sym(m, "fmi2GetBoolean");
    m->set_boolean = sym(m, "fmi2SetBoolean");
    m->get_integer = sym(m, "fmi2GetInteger");
    m->set_integer = sym(m, "fmi2SetInteger");
    m->do_step = sym(m, "fmi2DoStep");
}

static fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

static void check(const Fmu *m, fmi2Status s, const char *what)
{
    if (s != fmi2OK) die(1, "%s: %s returned status %d", m->model_id, what, (int)s);
}

static void instantiate(Fmu *m, const char *instance_name, double t0, double t_stop, int logging_on)
{
    /* FMI 2.0 fmuResourceLocation: a file URI, file:///abs/path/resources, percent-encoded. */
    char uri[3 * PATH_MAX + 32] = "file://", path[PATH_MAX + 16];
    snprintf(path, sizeof path, "%s/resources", m->dir);
    for (const unsigned char *p = (const unsigned char *)path; *p; p++) {
        size_t n = strlen(uri);
        if ((*p >= 'a' && *p <= 'z') || (*p >= 'A' && *p <= 'Z') || (*p >= '0' && *p <= '9') ||
            strchr("/-._~", *p))
            uri[n] = (char)*p, uri[n + 1] = '\0';
        else
            snprintf(uri + n, sizeof uri - n, "%%%02X", *p);
    }
    m->c = m->instantiate(instance_name, fmi2CoSimulation, m->guid, uri, &callbacks, fmi2False,
                          logging_on ? fmi2True : fmi2False);
    if (!m->c) die(1, "%s: fmi2Instantiate failed", m->model_id);
    check(m, m->setup_experiment(m->c, fmi2False, 0.0, t0, fmi2True, t_stop), "fmi2SetupExperiment");
}

static void set_r(const Fmu *m, const char *name, double v)
{
    fmi2ValueReference vr = vr_of(m, name);
    check(m, m->set_real(m->c, &vr, 1, &v), "fmi2SetReal");
}

static void set_i(const Fmu *m, const char *name, int v)
{
    fmi2ValueReference vr = vr_of(m, name);
    check(m, m->set_integer(m->c, &vr, 1, &v), "fmi2SetInteger");
}

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void sleep_until(double when)
{
    struct timespec ts = {(time_t)when, (long)((when - floor(when)) * 1e9)};
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, NULL) != 0) {}
}

/* --runs N: this program again, N times, one process after the other; 0 iff every run exited 0. */
static int run_many(long runs, char **argv, int runs_index)
{
    char self[PATH_MAX];
    ssize_t len = readlink("/proc/self/exe", self, sizeof self - 1);
    if (len <= 0) die(2, "cannot find this program (/proc/self/exe)");
    self[len] = '\0';
    char *args[64];
    int k = 0;
    for (int i = 0; argv[i] && k < 62; i++)
        if (i != runs_index && i != runs_index + 1) args[k++] = argv[i];
    args[k] = NULL;
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, "/dev/null", O_WRONLY, 0);
    extern char **environ;
    long ok = 0, failed = 0;
    for (long r = 0; r < runs; r++) {
        pid_t pid;
        int status = 0;
        if (posix_spawn(&pid, self, &actions, NULL, args, environ) != 0) die(2, "cannot start %s", self);
        while (waitpid(pid, &status, 0) < 0) {}
        if (WIFEXITED(status) && WEXITSTATUS(status) == 0) { ok++; continue; }
        if (failed++ < 10)
            fprintf(stderr, "chost: run %ld: %s %d\n", r + 1, WIFSIGNALED(status) ? "signal" : "exit status",
                    WIFSIGNALED(status) ? WTERMSIG(status) : WEXITSTATUS(status));
    }
    posix_spawn_file_actions_destroy(&actions);
    printf("runs=%ld exit0=%ld failed=%ld\n", runs, ok, failed);
    return failed ? 1 : 0;
}

int main(int argc, char **argv)
{
    long runs = 0;
    int runs_index = 0;
    int logging_on = 0;
    double t_stop = 4.0, h = 1e-3, t_estop = 1.0;
    int shaper = 1, n_inputs = 4, free_at_end = 1, realtime = 0;
    double length = 0.5, speed = 0.27, a_max = 0.9;
    const char *timing = NULL;
    int i = 1;
    for (; i < argc && strncmp(argv[i], "--", 2) == 0; i += 2) {
        if (i + 1 >= argc) die(2, "option %s needs a value", argv[i]);
        if (strcmp(argv[i], "--runs") == 0) runs = atol(argv[i + 1]), runs_index = i;
        else if (strcmp(argv[i], "--logging") == 0) logging_on = atoi(argv[i + 1]) != 0;
        else if (strcmp(argv[i], "--t-stop") == 0) t_stop = atof(argv[i + 1]);
        else if (strcmp(argv[i], "--step") == 0) h = atof(argv[i + 1]);
        else if (strcmp(argv[i], "--t-estop") == 0) t_estop = atof(argv[i + 1]);
        else if (strcmp(argv[i], "--shaper") == 0) shaper = atoi(argv[i + 1]);
        else if (strcmp(argv[i], "--inputs") == 0) n_inputs = atoi(argv[i + 1]);
        else if (strcmp(argv[i], "--length") == 0) length = atof(argv[i + 1]);
        else if (strcmp(argv[i], "--speed") == 0) speed = atof(argv[i + 1]);
        else if (strcmp(argv[i], "--a-max") == 0) a_max = atof(argv[i + 1]);
        else if (strcmp(argv[i], "--realtime") == 0) realtime = atoi(argv[i + 1]) != 0;
        else if (strcmp(argv[i], "--timing") == 0) timing = argv[i + 1];
        else if (strcmp(argv[i], "--end") == 0) {
            if (strcmp(argv[i + 1], "free") && strcmp(argv[i + 1], "exit")) die(2, "--end free|exit");
            free_at_end = strcmp(argv[i + 1], "free") == 0;
        }
        else die(2, "unknown option %s", argv[i]);
    }
    if (argc - i != 2)
        die(2, "usage: chost [--logging 0|1] [--t-stop S] [--step H] [--t-estop S] [--shaper K] [--inputs N] "
            "[--length L] [--speed V] [--a-max A] [--realtime 0|1] [--timing FILE] [--end free|exit] [--runs N] "
            "PLANT_DIR PLANNER_DIR");
    if (!(h > 0.0) || !(t_stop > 0.0)) die(2, "step and t-stop must be > 0");
    if (runs_index) {
        if (runs < 1) die(2, "--runs needs a count >= 1");
        return run_many(runs, argv, runs_index);
    }

    Fmu plant = {0}, planner = {0};
    load(&plant, argv[i]);
    load(&planner, argv[i + 1]);

    instantiate(&plant, "plant", 0.0, t_stop, logging_on);
    instantiate(&planner, "planner", 0.0, t_stop, logging_on);
    check(&plant, plant.enter_init(plant.c), "fmi2EnterInitializationMode");
    check(&planner, planner.enter_init(planner.c), "fmi2EnterInitializationMode");
    set_r(&plant, "L", length);
    set_r(&plant, "v0", speed);
    set_r(&planner, "L", length);
    set_r(&planner, "a_max", a_max);
    set_i(&planner, "shaper", shaper);
    set_i(&planner, "n_inputs", n_inputs);
    check(&plant, plant.exit_init(plant.c), "fmi2ExitInitializationMode");
    check(&planner, planner.exit_init(planner.c), "fmi2ExitInitializationMode");

    const fmi2ValueReference plant_out[5] = {vr_of(&plant, "x_trolley"), vr_of(&plant, "v_trolley"),
                                             vr_of(&plant, "theta"), vr_of(&plant, "dtheta"),
                                             vr_of(&plant, "x_payload")};
    const fmi2ValueReference plant_in = vr_of(&plant, "a_trolley");
    const fmi2ValueReference pl_in[4] = {vr_of(&planner, "a_ref"), vr_of(&planner, "v_trolley"),
                                         vr_of(&planner, "theta"), vr_of(&planner, "dtheta")};
    const fmi2ValueReference pl_estop = vr_of(&planner, "e_stop");
    const fmi2ValueReference pl_cmd = vr_of(&planner, "a_cmd");
    const fmi2ValueReference pl_braking = vr_of(&planner, "braking");
    const fmi2ValueReference pl_feasible = vr_of(&planner, "plan_feasible");
    const fmi2ValueReference pl_info[3] = {vr_of(&planner, "safety_limit"), vr_of(&planner, "stop_time"),
                                           vr_of(&planner, "residual_swing")};

    const long n = lround(t_stop / h);
    double max_xp = -INFINITY, t_max_xp = 0.0, x_at_estop = NAN;
    double *point_s = calloc((size_t)n + 1, sizeof *point_s), *planner_s = calloc((size_t)n + 1, sizeof *planner_s);
    if (!point_s || !planner_s) die(2, "out of memory");
    long missed = 0;
    const double start = now();
    printf("t,a_cmd,x_trolley,v_trolley,theta,dtheta,x_payload,braking\n");
    for (long k = 0; k <= n; k++) {
        const double t = (double)k * h;
        double y[5], u[4], a_cmd;
        fmi2Boolean e_stop = t >= t_estop, braking;
        if (realtime) sleep_until(start + (double)k * h);
        const double t0 = now();
        check(&plant, plant.get_real(plant.c, plant_out, 5, y), "fmi2GetReal");
        const double t1 = now();
        u[0] = 0.0; u[1] = y[1]; u[2] = y[2]; u[3] = y[3];
        check(&planner, planner.set_boolean(planner.c, &pl_estop, 1, &e_stop), "fmi2SetBoolean");
        check(&planner, planner.set_real(planner.c, pl_in, 4, u), "fmi2SetReal");
        check(&planner, planner.get_real(planner.c, &pl_cmd, 1, &a_cmd), "fmi2GetReal");
        check(&planner, planner.get_boolean(planner.c, &pl_braking, 1, &braking), "fmi2GetBoolean");
        const double t2 = now();
        check(&plant, plant.set_real(plant.c, &plant_in, 1, &a_cmd), "fmi2SetReal");
        const double t3 = now();
        printf("%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%d\n", t, a_cmd, y[0], y[1], y[2], y[3], y[4],
               braking ? 1 : 0);
        if (e_stop && isnan(x_at_estop)) x_at_estop = y[0];
        if (y[4] > max_xp) { max_xp = y[4]; t_max_xp = t; }
        double t4 = now(), t5 = t4, t6 = t4;
        if (k < n) {
            check(&planner, planner.do_step(planner.c, t, h, fmi2True), "fmi2DoStep");
            t5 = now();
            check(&plant, plant.do_step(plant.c, t, h, fmi2True), "fmi2DoStep");
            t6 = now();
        }
        planner_s[k] = (t2 - t1) + (t5 - t4);
        point_s[k] = (t3 - t0) + (t6 - t4);
        if (realtime && t6 > start + (double)(k + 1) * h) missed++;
    }
    if (timing) {
        FILE *f = fopen(timing, "w");
        if (!f) die(2, "cannot write %s", timing);
        fprintf(f, "k,t,planner_s,point_s\n");
        for (long k = 0; k <= n; k++) fprintf(f, "%ld,%.17g,%.9e,%.9e\n", k, (double)k * h, planner_s[k], point_s[k]);
        fclose(f);
    }
    if (realtime) printf("# missed_deadlines=%ld\n", missed);
    free(point_s);
    free(planner_s);
    double info[3];
    fmi2Boolean feasible;
    check(&planner, planner.get_real(planner.c, pl_info, 3, info), "fmi2GetReal");
    check(&planner, planner.get_boolean(planner.c, &pl_feasible, 1, &feasible), "fmi2GetBoolean");
    printf("# max_x_payload=%.17g\n", max_xp);
    printf("# t_max_x_payload=%.17g\n", t_max_xp);
    printf("# payload_excursion=%.17g\n", max_xp - x_at_estop);
    printf("# safety_limit=%.17g\n", info[0]);
    printf("# stop_time=%.17g\n", info[1]);
    printf("# residual_swing=%.17g\n", info[2]);
    printf("# plan_feasible=%d\n", feasible ? 1 : 0);
    fflush(stdout);
    if (!free_at_end) exit(0);   /* --end exit: a host that leaves without terminating or freeing */

    const double end0 = now();
    check(&planner, planner.terminate(planner.c), "fmi2Terminate");
    check(&plant, plant.terminate(plant.c), "fmi2Terminate");
    planner.free_instance(planner.c);
    plant.free_instance(plant.c);
    if (timing) printf("# terminate_free_s=%.9e\n", now() - end0);   /* a plan in flight is cancelled and waited for */
    if (dlclose(planner.lib) || dlclose(plant.lib)) die(2, "dlclose failed: %s", dlerror());
    free(planner.xml);
    free(plant.xml);
    free((void *)planner.dir);
    free((void *)plant.dir);
    return 0;
}
