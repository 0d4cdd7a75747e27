/*
 * python_loader: find a CPython (>= 3.11) for the FMU at run time and call it through the stable ABI.
 *
 * The FMU binary is NOT linked against libpython.  py_ensure() either binds to an interpreter the
 * process already runs (FMPy, libcosimpy, another of our FMUs: Py_IsInitialized() found and true), or
 * starts one: $CRANEBRAKE_FMU_PYTHON, else the first python3 on PATH, is asked (one child process, no
 * shell) for its libpython, base prefix, prefix, executable and sys.path; that libpython is dlopen'ed
 * RTLD_GLOBAL (numpy's extension modules resolve Py* through the global namespace), initialised
 * without signal handlers and given the queried sys.path/sys.prefix/sys.executable (and
 * sys._cranebrake_fmu_embedded = True: a host that is not Python); the GIL is then released.  The
 * interpreter is never finalised.
 */
#ifndef CRANEBRAKE_PYTHON_LOADER_H
#define CRANEBRAKE_PYTHON_LOADER_H

#include <stdarg.h>
#include <stddef.h>
#include <wchar.h>

typedef struct _object PyObject;         /* opaque: only pointers cross this boundary */
typedef ptrdiff_t Py_ssize_t;
typedef int PyGILState_STATE;

/* The part of the stable ABI the runtime uses (all functions, no macros). */
typedef struct {
    int (*IsInitialized)(void);
    void (*InitializeEx)(int);
    void (*SetPythonHome)(const wchar_t *);       /* may be NULL (removed in newer Pythons) */
    wchar_t *(*DecodeLocale)(const char *, size_t *);
    void *(*EvalSaveThread)(void);
    PyGILState_STATE (*GILStateEnsure)(void);
    void (*GILStateRelease)(PyGILState_STATE);
    PyObject *(*CompileString)(const char *, const char *, int);
    PyObject *(*EvalCode)(PyObject *, PyObject *, PyObject *);
    PyObject *(*DictNew)(void);
    PyObject *(*DictGetItemString)(PyObject *, const char *);
    int (*DictSetItemString)(PyObject *, const char *, PyObject *);
    PyObject *(*BytesFromStringAndSize)(const char *, Py_ssize_t);
    PyObject *(*GetAttrString)(PyObject *, const char *);
    PyObject *(*CallFunction)(PyObject *, const char *, ...);
    PyObject *(*VaBuildValue)(const char *, va_list);
    PyObject *(*CallObject)(PyObject *, PyObject *);
    long (*LongAsLong)(PyObject *);
    void (*DecRef)(PyObject *);
    PyObject *(*ErrOccurred)(void);
    void (*ErrFetch)(PyObject **, PyObject **, PyObject **);
    void (*ErrClear)(void);
    PyObject *(*ObjectStr)(PyObject *);
    const char *(*UnicodeAsUTF8AndSize)(PyObject *, Py_ssize_t *);
} PyApi;

extern PyApi py;

/* Make an interpreter usable (thread safe, idempotent).  0 on success; else -1 and the reason in err. */
int py_ensure(char *err, size_t errlen);

/* The pending Python exception as "Type: message" into out (cleared afterwards); GIL held. */
void py_error_text(char *out, size_t outlen);

/* 1 if py_ensure() started the interpreter (no Python host): nobody else will finalize it. */
int py_started_here(void);

#endif
