/* python_loader.c: see python_loader.h. */
#define _GNU_SOURCE
#include "python_loader.h"

#include <dlfcn.h>
#include <errno.h>
#include <pthread.h>
#include <spawn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

extern char **environ;

PyApi py;

#define MIN_MAJOR 3
#define MIN_MINOR 11
#define Py_file_input 257 /* Include/compile.h, part of the stable ABI */

static pthread_mutex_t lock = PTHREAD_MUTEX_INITIALIZER;
static int ready, started;

/* Printed by the queried interpreter, NUL separated: version, libpython, base_prefix, prefix,
 * exec_prefix, executable, then every sys.path entry.  libpython is "" for a static build and
 * "!<path>" for a shared build whose library is not installed (Debian's python3 without libpython3.X). */
static const char QUERY[] =
    "import os, sys, sysconfig\n"
    "v = sysconfig.get_config_var\n"
    "lib = ''\n"
    "if v('Py_ENABLE_SHARED'):\n"
    "    for n in (v('INSTSONAME'), v('LDLIBRARY')):\n"
    "        p = os.path.join(v('LIBDIR') or '', n or '')\n"
    "        if n and os.path.isfile(p):\n"
    "            lib = p\n"
    "            break\n"
    "        if n and not lib:\n"
    "            lib = '!' + p\n"
    "f = ['%d.%d.%d' % sys.version_info[:3], lib, sys.base_prefix, sys.prefix, sys.exec_prefix,\n"
    "     sys.executable] + sys.path\n"
    "sys.stdout.buffer.write(b'\\0'.join(os.fsencode(x) for x in f))\n";

/* Run in the new interpreter with `_query` = the bytes above: take over the queried configuration, and
 * mark the interpreter as one an FMU runtime started (the bundle's error messages tell the fix for a
 * host that is not Python: fmu_src/bundle_init.py). */
static const char CONFIGURE[] =
    "import os, sys\n"
    "_f = [os.fsdecode(x) for x in _query.split(b'\\0')]\n"
    "sys.prefix, sys.exec_prefix, sys.executable = _f[3], _f[4], _f[5]\n"
    "sys.path[:] = _f[6:]\n"
    "sys._cranebrake_fmu_embedded = True\n";

static int fail(char *err, size_t errlen, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(err, errlen, fmt, ap);
    va_end(ap);
    return -1;
}

static int bind(void *lib, char *err, size_t errlen)
{
#define BIND(field, name)                                                                  \
    do {                                                                                   \
        *(void **)(&py.field) = dlsym(lib, name);                                          \
        if (!py.field) return fail(err, errlen, "libpython has no symbol %s", name);       \
    } while (0)
    BIND(IsInitialized, "Py_IsInitialized");
    BIND(InitializeEx, "Py_InitializeEx");
    BIND(DecodeLocale, "Py_DecodeLocale");
    BIND(EvalSaveThread, "PyEval_SaveThread");
    BIND(GILStateEnsure, "PyGILState_Ensure");
    BIND(GILStateRelease, "PyGILState_Release");
    BIND(CompileString, "Py_CompileString");
    BIND(EvalCode, "PyEval_EvalCode");
    BIND(DictNew, "PyDict_New");
    BIND(DictGetItemString, "PyDict_GetItemString");
    BIND(DictSetItemString, "PyDict_SetItemString");
    BIND(BytesFromStringAndSize, "PyBytes_FromStringAndSize");
    BIND(GetAttrString, "PyObject_GetAttrString");
    BIND(CallFunction, "PyObject_CallFunction");
    BIND(VaBuildValue, "Py_VaBuildValue");
    BIND(CallObject, "PyObject_CallObject");
    BIND(LongAsLong, "PyLong_AsLong");
    BIND(DecRef, "Py_DecRef");
    BIND(ErrOccurred, "PyErr_Occurred");
    BIND(ErrFetch, "PyErr_Fetch");
    BIND(ErrClear, "PyErr_Clear");
    BIND(ObjectStr, "PyObject_Str");
    BIND(UnicodeAsUTF8AndSize, "PyUnicode_AsUTF8AndSize");
#undef BIND
    *(void **)(&py.SetPythonHome) = dlsym(lib, "Py_SetPythonHome");
    return 0;
}

/* The python executable to ask: $CRANEBRAKE_FMU_PYTHON, else the first python3 on PATH. */
static int find_python(char *out, size_t outlen, char *err, size_t errlen)
{
    const char *given = getenv("CRANEBRAKE_FMU_PYTHON");
    const char *name = given && *given ? given : "python3";
    if (strchr(name, '/')) {
        if (access(name, X_OK) != 0)
            return fail(err, errlen, "CRANEBRAKE_FMU_PYTHON=%s is not an executable file (%s)", name,
                        strerror(errno));
        snprintf(out, outlen, "%s", name);
        return 0;
    }
    const char *path = getenv("PATH");
    if (!path || !*path) path = "/usr/bin:/bin";
    for (const char *p = path; *p;) {
        const char *end = strchr(p, ':');
        size_t n = end ? (size_t)(end - p) : strlen(p);
        snprintf(out, outlen, "%.*s/%s", (int)(n ? n : 1), n ? p : ".", name);
        if (access(out, X_OK) == 0) return 0;
        p += n + (end ? 1 : 0);
    }
    return fail(err, errlen, "no %s on PATH (%s) and CRANEBRAKE_FMU_PYTHON is not set: set it to a "
                "python >= %d.%d executable that has numpy and scipy", name, path, MIN_MAJOR, MIN_MINOR);
}

/* Run `python -c QUERY`; its stdout (NUL separated fields) into a malloc'ed buffer. */
static char *run_query(const char *python, size_t *len, char *err, size_t errlen)
{
    int fd[2];
    if (pipe(fd) != 0) { fail(err, errlen, "pipe: %s", strerror(errno)); return NULL; }
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_adddup2(&actions, fd[1], STDOUT_FILENO);
    posix_spawn_file_actions_addclose(&actions, fd[0]);
    posix_spawn_file_actions_addclose(&actions, fd[1]);
    char *argv[] = {(char *)python, (char *)"-c", (char *)QUERY, NULL};
    pid_t pid;
    int rc = posix_spawn(&pid, python, &actions, NULL, argv, environ);
    posix_spawn_file_actions_destroy(&actions);
    close(fd[1]);
    if (rc != 0) {
        close(fd[0]);
        fail(err, errlen, "cannot start %s: %s", python, strerror(rc));
        return NULL;
    }
    size_t cap = 4096, n = 0;
    char *buf = malloc(cap);
    for (;;) {
        if (!buf) break;
        if (n == cap) {
            char *bigger = realloc(buf, cap *= 2);
            if (!bigger) { free(buf); buf = NULL; break; }
            buf = bigger;
        }
        ssize_t got = read(fd[0], buf + n, cap - n);
        if (got < 0 && errno == EINTR) continue;
        if (got <= 0) break;
        n += (size_t)got;
    }
    close(fd[0]);
    int status = 0;
    while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {}
    if (!buf) { fail(err, errlen, "out of memory"); return NULL; }
    if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
        free(buf);
        fail(err, errlen, "%s could not be queried for its configuration (exit status %d)", python,
             WIFEXITED(status) ? WEXITSTATUS(status) : -1);
        return NULL;
    }
    if (n == cap) {
        char *bigger = realloc(buf, cap + 1);
        if (!bigger) { free(buf); fail(err, errlen, "out of memory"); return NULL; }
        buf = bigger;
    }
    buf[n] = '\0';
    *len = n;
    return buf;
}

static int start_interpreter(char *err, size_t errlen)
{
    char python[4096];
    if (find_python(python, sizeof python, err, errlen)) return -1;
    size_t len = 0;
    char *query = run_query(python, &len, err, errlen);
    if (!query) return -1;
    const char *field[6];
    size_t k = 0;
    for (size_t start = 0; start <= len && k < 6; start += strlen(query + start) + 1)
        field[k++] = query + start;    /* run_query NUL-terminates the buffer */
    int major = 0, minor = 0;
    if (k < 6 || sscanf(field[0], "%d.%d", &major, &minor) != 2) {
        free(query);
        return fail(err, errlen, "%s gave an unreadable configuration", python);
    }
    if (major != MIN_MAJOR || minor < MIN_MINOR) {
        fail(err, errlen, "%s is Python %s; the FMU needs Python >= %d.%d with numpy and scipy "
             "(set CRANEBRAKE_FMU_PYTHON)", python, field[0], MIN_MAJOR, MIN_MINOR);
        free(query);
        return -1;
    }
    if (*field[1] == '!') {
        fail(err, errlen, "%s (Python %s) is a shared-library build but its libpython %s is not installed: "
             "install it (Debian/Ubuntu: apt install libpython%d.%d) or name another Python in "
             "CRANEBRAKE_FMU_PYTHON", python, field[0], field[1] + 1, major, minor);
        free(query);
        return -1;
    }
    if (!*field[1]) {
        fail(err, errlen, "%s (Python %s) is not a shared-library build (no libpython): the FMU cannot "
             "embed it; use a Python built with --enable-shared (Debian/Ubuntu's, conda's, pyenv with "
             "PYTHON_CONFIGURE_OPTS=--enable-shared) via CRANEBRAKE_FMU_PYTHON", python, field[0]);
        free(query);
        return -1;
    }
    void *lib = dlopen(field[1], RTLD_NOW | RTLD_GLOBAL);
    if (!lib) {
        fail(err, errlen, "cannot load %s (libpython of %s): %s", field[1], python, dlerror());
        free(query);
        return -1;
    }
    if (bind(lib, err, errlen)) { free(query); return -1; }
    if (!py.IsInitialized()) {
        /* kept for the life of the process, as Py_SetPythonHome requires */
        wchar_t *home = py.DecodeLocale(field[2], NULL);
        if (py.SetPythonHome && home) py.SetPythonHome(home);
        else setenv("PYTHONHOME", field[2], 1);
        py.InitializeEx(0);            /* 0: no signal handlers, the host owns SIGINT */
        if (!py.SetPythonHome) unsetenv("PYTHONHOME");
        PyObject *globals = py.DictNew();
        PyObject *data = py.BytesFromStringAndSize(query, (Py_ssize_t)len);
        PyObject *code = py.CompileString(CONFIGURE, "<cranebrake fmu configure>", Py_file_input);
        PyObject *result = NULL;
        if (globals && data && code && py.DictSetItemString(globals, "_query", data) == 0)
            result = py.EvalCode(code, globals, globals);
        int ok = result != NULL;
        if (!ok) py_error_text(err, errlen);
        if (result) py.DecRef(result);
        if (code) py.DecRef(code);
        if (data) py.DecRef(data);
        if (globals) py.DecRef(globals);
        py.EvalSaveThread();           /* release the GIL: every FMI call takes it */
        if (!ok) { free(query); return -1; }
        started = 1;
    }
    free(query);
    return 0;
}

int py_ensure(char *err, size_t errlen)
{
    pthread_mutex_lock(&lock);
    int rc = 0;
    if (!ready) {
        int (*is_initialized)(void) = (int (*)(void))dlsym(RTLD_DEFAULT, "Py_IsInitialized");
        if (is_initialized && is_initialized()) rc = bind(RTLD_DEFAULT, err, errlen);
        else rc = start_interpreter(err, errlen);
        ready = rc == 0;
    }
    pthread_mutex_unlock(&lock);
    return rc;
}

int py_started_here(void)
{
    pthread_mutex_lock(&lock);
    int rc = started;
    pthread_mutex_unlock(&lock);
    return rc;
}

void py_error_text(char *out, size_t outlen)
{
    PyObject *type = NULL, *value = NULL, *tb = NULL;
    py.ErrFetch(&type, &value, &tb);
    const char *name = "?", *text = "";
    PyObject *name_obj = type ? py.GetAttrString(type, "__name__") : NULL;
    PyObject *name_str = name_obj ? py.ObjectStr(name_obj) : NULL;
    PyObject *value_str = value ? py.ObjectStr(value) : NULL;
    if (name_str) name = py.UnicodeAsUTF8AndSize(name_str, NULL);
    if (value_str) text = py.UnicodeAsUTF8AndSize(value_str, NULL);
    snprintf(out, outlen, "%s: %s", name ? name : "?", text ? text : "");
    py.ErrClear();
    if (value_str) py.DecRef(value_str);
    if (name_str) py.DecRef(name_str);
    if (name_obj) py.DecRef(name_obj);
    if (type) py.DecRef(type);
    if (value) py.DecRef(value);
    if (tb) py.DecRef(tb);
}
