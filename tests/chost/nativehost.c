/*
 * nativehost: a minimal FMI 2.0 / 3.0 co-simulation host for one native cranebrake FMU (CranePlant,
 * EStopSchedule), built for Linux (dlopen) and for Windows with mingw-w64 (LoadLibrary, run under wine), so
 * that the two binaries of an FMU can be compared on the same input sequence.
 *
 * Usage: nativehost FMI LIB TOKEN STEP NSTEPS INPUT_VR [VR=VALUE ...] -- REAL_VR ... [-- BOOL_VR ...]
 *   FMI       2 or 3;  LIB: binaries/<platform>/<model>.so|.dll;  TOKEN: guid / instantiationToken
 *   INPUT_VR  the Real input driven by the fixed sequence below (-1: none)
 *   VR=VALUE  Real parameters set in initialization mode; bVR=0|1 Boolean parameters
 *   REAL_VR   Real outputs printed at every communication point; BOOL_VR: Boolean outputs
 * The input sequence needs no libm (so that it is the same bits on both platforms): A[j] held for HOLD steps,
 * j cycling through A. Prints CSV: k,t,<reals>,<bools>,<hex of each real's IEEE bits>.
 * Exit status: 0 ok, 1 usage, 2 loading, 3 an FMI call failed.
 */
#include <inttypes.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2FunctionTypes.h"
#include "fmi3FunctionTypes.h"

#ifdef _WIN32
#include <windows.h>
typedef HMODULE lib_t;
static lib_t lib_open(const char *p) { return LoadLibraryA(p); }
static void *lib_sym(lib_t h, const char *n) { return (void *)GetProcAddress(h, n); }
#else
#include <dlfcn.h>
typedef void *lib_t;
static lib_t lib_open(const char *p) { return dlopen(p, RTLD_NOW | RTLD_LOCAL); }
static void *lib_sym(lib_t h, const char *n) { return dlsym(h, n); }
#endif

#define MAXV 32
#define HOLD 137
static const double A[] = {0.5, -0.9, 0.3, 0.0, -0.45, 0.9, -0.125, 0.75};

static lib_t lib;
static void *need(const char *name)
{
    void *f = lib_sym(lib, name);
    if (!f) { fprintf(stderr, "missing symbol %s\n", name); exit(2); }
    return f;
}
#define CHECK(call) do { int s_ = (int)(call); if (s_ > 1) { \
    fprintf(stderr, "%s failed with status %d\n", #call, s_); return 3; } } while (0)

static void logger2(fmi2ComponentEnvironment e, fmi2String inst, fmi2Status st, fmi2String cat, fmi2String msg, ...)
{
    va_list ap;
    (void)e;
    va_start(ap, msg);
    fprintf(stderr, "[%s][%d][%s] ", inst ? inst : "?", (int)st, cat ? cat : "");
    vfprintf(stderr, msg, ap);
    fputc('\n', stderr);
    va_end(ap);
}

static void logger3(fmi3InstanceEnvironment e, fmi3Status st, fmi3String cat, fmi3String msg)
{
    (void)e;
    fprintf(stderr, "[%d][%s] %s\n", (int)st, cat ? cat : "", msg ? msg : "");
}

static uint64_t bits(double d) { uint64_t u; memcpy(&u, &d, sizeof u); return u; }

int main(int argc, char **argv)
{
    if (argc < 8) {
        fprintf(stderr, "usage: %s FMI LIB TOKEN STEP NSTEPS INPUT_VR [VR=VAL ...] -- REAL_VR ... [-- BOOL_VR ...]\n",
                argv[0]);
        return 1;
    }
    int fmi = atoi(argv[1]);
    const char *path = argv[2], *token = argv[3];
    double h = strtod(argv[4], NULL);
    long nsteps = atol(argv[5]);
    long input = atol(argv[6]);
    unsigned pvr[MAXV], rvr[MAXV], bvr[MAXV], qvr[MAXV];
    double pval[MAXV], rval[MAXV];
    int qval[MAXV];
    bool qval3[MAXV];
    size_t np = 0, nr = 0, nb = 0, nq = 0;
    int i = 7;
    for (; i < argc && strcmp(argv[i], "--") != 0 && np < MAXV; i++) {
        char *eq = strchr(argv[i], '=');
        if (!eq) { fprintf(stderr, "bad parameter '%s'\n", argv[i]); return 1; }
        if (argv[i][0] == 'b' && nq < MAXV) {
            qvr[nq] = (unsigned)strtoul(argv[i] + 1, NULL, 10);
            qval3[nq] = (qval[nq] = atoi(eq + 1) != 0) != 0;
            nq++;
            continue;
        }
        pvr[np] = (unsigned)strtoul(argv[i], NULL, 10);
        pval[np++] = strtod(eq + 1, NULL);
    }
    for (i++; i < argc && strcmp(argv[i], "--") != 0 && nr < MAXV; i++) rvr[nr++] = (unsigned)strtoul(argv[i], NULL, 10);
    for (i++; i < argc && nb < MAXV; i++) bvr[nb++] = (unsigned)strtoul(argv[i], NULL, 10);

    lib = lib_open(path);
    if (!lib) { fprintf(stderr, "cannot load %s\n", path); return 2; }
    void *c = NULL;
    fmi2CallbackFunctions cb = {logger2, calloc, free, NULL, NULL};
    if (fmi == 2) {
        c = ((fmi2InstantiateTYPE *)need("fmi2Instantiate"))("host", fmi2CoSimulation, token, NULL, &cb, fmi2False,
                                                              fmi2False);
    } else {
        c = ((fmi3InstantiateCoSimulationTYPE *)need("fmi3InstantiateCoSimulation"))(
            "host", token, NULL, fmi3False, fmi3False, fmi3False, fmi3False, NULL, 0, NULL, logger3, NULL);
    }
    if (!c) { fprintf(stderr, "instantiate failed\n"); return 3; }
    fmi2SetRealTYPE *set2 = fmi == 2 ? (fmi2SetRealTYPE *)need("fmi2SetReal") : NULL;
    fmi2GetRealTYPE *get2 = fmi == 2 ? (fmi2GetRealTYPE *)need("fmi2GetReal") : NULL;
    fmi2GetBooleanTYPE *getb2 = fmi == 2 ? (fmi2GetBooleanTYPE *)need("fmi2GetBoolean") : NULL;
    fmi2DoStepTYPE *step2 = fmi == 2 ? (fmi2DoStepTYPE *)need("fmi2DoStep") : NULL;
    fmi3SetFloat64TYPE *set3 = fmi == 3 ? (fmi3SetFloat64TYPE *)need("fmi3SetFloat64") : NULL;
    fmi3GetFloat64TYPE *get3 = fmi == 3 ? (fmi3GetFloat64TYPE *)need("fmi3GetFloat64") : NULL;
    fmi3GetBooleanTYPE *getb3 = fmi == 3 ? (fmi3GetBooleanTYPE *)need("fmi3GetBoolean") : NULL;
    fmi3DoStepTYPE *step3 = fmi == 3 ? (fmi3DoStepTYPE *)need("fmi3DoStep") : NULL;
    if (fmi == 2) {
        CHECK(((fmi2SetupExperimentTYPE *)need("fmi2SetupExperiment"))(c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
        CHECK(((fmi2EnterInitializationModeTYPE *)need("fmi2EnterInitializationMode"))(c));
        if (np) CHECK(set2(c, pvr, np, pval));
        if (nq) CHECK(((fmi2SetBooleanTYPE *)need("fmi2SetBoolean"))(c, qvr, nq, qval));
        CHECK(((fmi2ExitInitializationModeTYPE *)need("fmi2ExitInitializationMode"))(c));
    } else {
        CHECK(((fmi3EnterInitializationModeTYPE *)need("fmi3EnterInitializationMode"))(c, fmi3False, 0.0, 0.0,
                                                                                        fmi3False, 0.0));
        if (np) CHECK(set3(c, pvr, np, pval, np));
        if (nq) CHECK(((fmi3SetBooleanTYPE *)need("fmi3SetBoolean"))(c, qvr, nq, qval3, nq));
        CHECK(((fmi3ExitInitializationModeTYPE *)need("fmi3ExitInitializationMode"))(c));
    }
    double t = 0.0;
    for (long k = 0; k <= nsteps; k++) {
        int bval[MAXV];
        bool bval3[MAXV];
        if (nr) CHECK(fmi == 2 ? get2(c, rvr, nr, rval) : get3(c, rvr, nr, rval, nr));
        if (nb && fmi == 2) CHECK(getb2(c, bvr, nb, bval));
        if (nb && fmi == 3) {
            CHECK(getb3(c, bvr, nb, bval3, nb));
            for (size_t j = 0; j < nb; j++) bval[j] = bval3[j];
        }
        printf("%ld,%.17g", k, t);
        for (size_t j = 0; j < nr; j++) printf(",%.17g", rval[j]);
        for (size_t j = 0; j < nb; j++) printf(",%d", bval[j] != 0);
        for (size_t j = 0; j < nr; j++) printf(",%016" PRIx64, bits(rval[j]));
        printf("\n");
        if (k == nsteps) break;
        if (input >= 0) {
            unsigned vr = (unsigned)input;
            double a = A[(k / HOLD) % (long)(sizeof A / sizeof *A)];
            CHECK(fmi == 2 ? set2(c, &vr, 1, &a) : set3(c, &vr, 1, &a, 1));
        }
        if (fmi == 2) {
            CHECK(step2(c, t, h, fmi2True));
        } else {
            bool event, terminate, early;
            double last;
            CHECK(step3(c, t, h, true, &event, &terminate, &early, &last));
        }
        t = (double)(k + 1) * h;
    }
    if (fmi == 2) {
        CHECK(((fmi2TerminateTYPE *)need("fmi2Terminate"))(c));
        ((fmi2FreeInstanceTYPE *)need("fmi2FreeInstance"))(c);
    } else {
        CHECK(((fmi3TerminateTYPE *)need("fmi3Terminate"))(c));
        ((fmi3FreeInstanceTYPE *)need("fmi3FreeInstance"))(c);
    }
    return 0;
}
