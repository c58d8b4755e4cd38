/* FMI 2.0 co-simulation shim in front of pythonfmu's binary: a failed call returns fmi2Error.
 *
 * pythonfmu 0.7 cannot return fmi2Error from Python: our slaves (slave_base.py) log a
 * failure with status fmi2Error and then return False from do_step (which pythonfmu reports
 * as fmi2Discard) or nothing (fmi2OK).  fmu_build.py compiles this file into
 * binaries/linux64/<modelIdentifier>.so and ships pythonfmu's library beside it as
 * PYTHONFMU_LIBRARY (a -D define, e.g. "MamrPlant_pythonfmu.so").
 *
 * Every FMI 2.0 co-simulation function is forwarded to that library, loaded on first use
 * from the folder this file's library was loaded from.  The logger callback given to
 * fmi2Instantiate is replaced by one that records, per instance, whether a message with
 * status fmi2Error arrived during the current call; then fmi2OK, fmi2Warning and
 * fmi2Discard become fmi2Error (fmi2Fatal stays fatal).  So the shim sees every message, it
 * instantiates pythonfmu with logging on and does the host's filtering itself: messages
 * with status fmi2Error or fmi2Fatal always reach the host's logger (as in the FMI reference
 * FMUs), others only with logging on and, when the host named categories, in one of them.
 * A message is forwarded unchanged, as the argument of a "%s" format.
 *
 * Before pythonfmu's library, the shim loads the Python runtime it needs (load_python below), so
 * a host with an empty environment needs no LD_PRELOAD.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <pthread.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifndef PYTHONFMU_LIBRARY
#error "compile with -DPYTHONFMU_LIBRARY='\"<modelIdentifier>_pythonfmu.so\"'"
#endif
#ifndef PYTHON_VERSION
#error "compile with -DPYTHON_VERSION='\"3.11\"' (the Python pythonfmu's library embeds)"
#endif

#define EXPORT __attribute__((visibility("default")))

typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char *fmi2String;
typedef char fmi2Byte;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef enum { fmi2DoStepStatus, fmi2PendingStatus, fmi2LastSuccessfulTime, fmi2Terminated } fmi2StatusKind;

typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
typedef void *(*fmi2CallbackAllocateMemory)(size_t, size_t);
typedef void (*fmi2CallbackFreeMemory)(void *);
typedef void (*fmi2StepFinished)(fmi2ComponentEnvironment, fmi2Status);

typedef struct {
    fmi2CallbackLogger logger;
    fmi2CallbackAllocateMemory allocateMemory;
    fmi2CallbackFreeMemory freeMemory;
    fmi2StepFinished stepFinished;
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

/* ------------------------------------------------------------------ the wrapped library */
#define FUNCTIONS(X)                                                                                        \
    X(const char *, fmi2GetTypesPlatform, (void))                                                           \
    X(const char *, fmi2GetVersion, (void))                                                                 \
    X(fmi2Status, fmi2SetDebugLogging, (fmi2Component, fmi2Boolean, size_t, const fmi2String[]))            \
    X(fmi2Component, fmi2Instantiate,                                                                       \
      (fmi2String, fmi2Type, fmi2String, fmi2String, const fmi2CallbackFunctions *, fmi2Boolean, fmi2Boolean)) \
    X(void, fmi2FreeInstance, (fmi2Component))                                                              \
    X(fmi2Status, fmi2SetupExperiment, (fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real)) \
    X(fmi2Status, fmi2EnterInitializationMode, (fmi2Component))                                             \
    X(fmi2Status, fmi2ExitInitializationMode, (fmi2Component))                                              \
    X(fmi2Status, fmi2Terminate, (fmi2Component))                                                           \
    X(fmi2Status, fmi2Reset, (fmi2Component))                                                               \
    X(fmi2Status, fmi2GetReal, (fmi2Component, const fmi2ValueReference[], size_t, fmi2Real[]))             \
    X(fmi2Status, fmi2GetInteger, (fmi2Component, const fmi2ValueReference[], size_t, fmi2Integer[]))       \
    X(fmi2Status, fmi2GetBoolean, (fmi2Component, const fmi2ValueReference[], size_t, fmi2Boolean[]))       \
    X(fmi2Status, fmi2GetString, (fmi2Component, const fmi2ValueReference[], size_t, fmi2String[]))         \
    X(fmi2Status, fmi2SetReal, (fmi2Component, const fmi2ValueReference[], size_t, const fmi2Real[]))       \
    X(fmi2Status, fmi2SetInteger, (fmi2Component, const fmi2ValueReference[], size_t, const fmi2Integer[]))  \
    X(fmi2Status, fmi2SetBoolean, (fmi2Component, const fmi2ValueReference[], size_t, const fmi2Boolean[]))  \
    X(fmi2Status, fmi2SetString, (fmi2Component, const fmi2ValueReference[], size_t, const fmi2String[]))    \
    X(fmi2Status, fmi2GetFMUstate, (fmi2Component, fmi2FMUstate *))                                          \
    X(fmi2Status, fmi2SetFMUstate, (fmi2Component, fmi2FMUstate))                                            \
    X(fmi2Status, fmi2FreeFMUstate, (fmi2Component, fmi2FMUstate *))                                         \
    X(fmi2Status, fmi2SerializedFMUstateSize, (fmi2Component, fmi2FMUstate, size_t *))                       \
    X(fmi2Status, fmi2SerializeFMUstate, (fmi2Component, fmi2FMUstate, fmi2Byte[], size_t))                  \
    X(fmi2Status, fmi2DeSerializeFMUstate, (fmi2Component, const fmi2Byte[], size_t, fmi2FMUstate *))        \
    X(fmi2Status, fmi2GetDirectionalDerivative,                                                             \
      (fmi2Component, const fmi2ValueReference[], size_t, const fmi2ValueReference[], size_t,               \
       const fmi2Real[], fmi2Real[]))                                                                       \
    X(fmi2Status, fmi2SetRealInputDerivatives,                                                              \
      (fmi2Component, const fmi2ValueReference[], size_t, const fmi2Integer[], const fmi2Real[]))           \
    X(fmi2Status, fmi2GetRealOutputDerivatives,                                                             \
      (fmi2Component, const fmi2ValueReference[], size_t, const fmi2Integer[], fmi2Real[]))                 \
    X(fmi2Status, fmi2DoStep, (fmi2Component, fmi2Real, fmi2Real, fmi2Boolean))                             \
    X(fmi2Status, fmi2CancelStep, (fmi2Component))                                                          \
    X(fmi2Status, fmi2GetStatus, (fmi2Component, const fmi2StatusKind, fmi2Status *))                       \
    X(fmi2Status, fmi2GetRealStatus, (fmi2Component, const fmi2StatusKind, fmi2Real *))                     \
    X(fmi2Status, fmi2GetIntegerStatus, (fmi2Component, const fmi2StatusKind, fmi2Integer *))               \
    X(fmi2Status, fmi2GetBooleanStatus, (fmi2Component, const fmi2StatusKind, fmi2Boolean *))               \
    X(fmi2Status, fmi2GetStringStatus, (fmi2Component, const fmi2StatusKind, fmi2String *))

#define DECLARE(ret, name, args) ret(*name) args;
static struct {
    FUNCTIONS(DECLARE)
} lib;
#undef DECLARE

static void *handle;
static char load_error[4200];
static pthread_once_t load_once = PTHREAD_ONCE_INIT;

/* pythonfmu's library embeds CPython but is not linked to libpython: its Python C API symbols
 * must be loaded, globally, before it is.  A Python host has them already; any other host (a C
 * program, a modelling tool started from a desktop menu) gets them here, from the first of
 *   1. $MAMR_COSIM_LIBPYTHON (an override, for a Python that lives elsewhere),
 *   2. PYTHON_LIBRARY, the libpython this FMU was built with (a -D define, its absolute path),
 *   3. PYTHON_SONAME (e.g. "libpython3.11.so.1.0"), found by the dynamic loader's search,
 * that loads.  When none does, the reason names each one tried and what the loader said. */
#ifndef PYTHON_LIBRARY
#define PYTHON_LIBRARY ""
#endif
#ifndef PYTHON_SONAME
#define PYTHON_SONAME "libpython" PYTHON_VERSION ".so.1.0"
#endif
#ifndef PYTHON_HOME
#define PYTHON_HOME ""
#endif
#define LIBPYTHON_OVERRIDE "MAMR_COSIM_LIBPYTHON"

/* HOME (its first len characters) holds lib/pythonX.Y/encodings of the Python pythonfmu embeds */
static int is_python_home(const char *home, int len) {
    char path[4096];
    if (snprintf(path, sizeof path, "%.*s/lib/python%s/encodings/__init__.py", len, home, PYTHON_VERSION) >=
        (int)sizeof path)
        return 0;
    FILE *f = fopen(path, "r");
    if (!f) return 0;
    fclose(f);
    return 1;
}

/* A runtime this shim loaded does not know its home when the host is not a Python (a Python
 * installed outside the system prefix then finds 'encodings' but not its extension modules):
 * unless the host set PYTHONHOME, it is the home of the Python the FMU was built with, when that
 * Python is still there. */
static void default_python_home(void) {
    const char *home = getenv("PYTHONHOME");
    if ((home && *home) || !*PYTHON_HOME || !is_python_home(PYTHON_HOME, (int)strlen(PYTHON_HOME))) return;
    setenv("PYTHONHOME", PYTHON_HOME, 0);
}

static int load_python(void) {
    if (dlsym(RTLD_DEFAULT, "Py_IsInitialized")) return 1; /* a Python host, or loaded before */
    const char *override = getenv(LIBPYTHON_OVERRIDE);
    const char *candidates[3] = {override && *override ? override : NULL, *PYTHON_LIBRARY ? PYTHON_LIBRARY : NULL,
                                 PYTHON_SONAME};
    const char *labels[3] = {"$" LIBPYTHON_OVERRIDE, "built with", "loader search"};
    size_t used = (size_t)snprintf(load_error, sizeof load_error,
                                   "fmi2 error shim: cannot load the Python " PYTHON_VERSION " runtime (tried");
    for (int i = 0; i < 3; i++) {
        if (!candidates[i]) continue;
        if (dlopen(candidates[i], RTLD_NOW | RTLD_GLOBAL)) {
            load_error[0] = '\0';
            default_python_home();
            return 1;
        }
        const char *why = dlerror();
        if (used < sizeof load_error)
            used += (size_t)snprintf(load_error + used, sizeof load_error - used, " %s %s: %s;", labels[i],
                                     candidates[i], why ? why : "unknown error");
    }
    if (used < sizeof load_error)
        snprintf(load_error + used, sizeof load_error - used,
                 " set " LIBPYTHON_OVERRIDE " to a libpython" PYTHON_VERSION " or see 'mamr-cosim fmu-env')");
    return 0;
}

static void load_library(void) {
    Dl_info info;
    char path[4096];
    if (!load_python()) return;
    if (!dladdr((void *)&load_library, &info) || !info.dli_fname) {
        snprintf(load_error, sizeof load_error, "fmi2 error shim: cannot find its own path");
        return;
    }
    const char *slash = strrchr(info.dli_fname, '/');
    int dir_len = slash ? (int)(slash - info.dli_fname) : 1;
    const char *dir = slash ? info.dli_fname : ".";
    if (snprintf(path, sizeof path, "%.*s/%s", dir_len, dir, PYTHONFMU_LIBRARY) >= (int)sizeof path) {
        snprintf(load_error, sizeof load_error, "fmi2 error shim: path too long");
        return;
    }
    void *h = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!h) {
        snprintf(load_error, sizeof load_error, "fmi2 error shim: cannot load %s", dlerror());
        return;
    }
#define RESOLVE(ret, name, args)                                                                 \
    *(void **)(&lib.name) = dlsym(h, #name);                                                     \
    if (!lib.name) {                                                                             \
        snprintf(load_error, sizeof load_error, "fmi2 error shim: %s has no %s", path, #name); \
        dlclose(h);                                                                              \
        memset(&lib, 0, sizeof lib);                                                             \
        return;                                                                                  \
    }
    FUNCTIONS(RESOLVE)
#undef RESOLVE
    handle = h;
}

static int loaded(void) {
    pthread_once(&load_once, load_library);
    return handle != NULL;
}

__attribute__((destructor)) static void unload_library(void) {
    if (handle) dlclose(handle);
    handle = NULL;
}

/* ------------------------------------------------------------------ instances */
typedef struct {
    fmi2CallbackFunctions inner_callbacks; /* what pythonfmu sees (it keeps the pointer) */
    fmi2CallbackLogger user_logger;
    fmi2ComponentEnvironment user_environment;
    fmi2Component inner;
    int error_logged;  /* a message with status fmi2Error arrived during the current call */
    int logging_on;    /* the host's debug logging setting */
    size_t n_categories;
    char **categories; /* the host's categories (none: all) */
} Instance;

static void free_categories(Instance *s) {
    for (size_t i = 0; i < s->n_categories; i++) free(s->categories[i]);
    free(s->categories);
    s->categories = NULL;
    s->n_categories = 0;
}

static int category_allowed(const Instance *s, fmi2String category) {
    if (!s->logging_on) return 0;
    if (s->n_categories == 0) return 1;
    for (size_t i = 0; i < s->n_categories; i++)
        if (strcmp(s->categories[i], category ? category : "") == 0) return 1;
    return 0;
}

static void shim_logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                        fmi2String message, ...) {
    Instance *s = (Instance *)env;
    if (!s) return;
    if (status == fmi2Error) s->error_logged = 1;
    if (s->user_logger && (status >= fmi2Error || category_allowed(s, category)))
        s->user_logger(s->user_environment, name, status, category, "%s", message ? message : "");
}

static void host_log(const fmi2CallbackFunctions *f, fmi2String name, fmi2Status status, const char *text) {
    if (f && f->logger) f->logger(f->componentEnvironment, name, status, "logStatusFatal", "%s", text);
}

/* A wrong PYTHONHOME kills the host inside Py_Initialize ("init_fs_encoding: No module named
 * 'encodings'") before any FMI status can be returned.  When no interpreter runs yet in this
 * process and PYTHONHOME is set, it must hold lib/pythonX.Y/encodings of the Python that
 * pythonfmu's library embeds; otherwise fmi2Instantiate fails with one logged line. */
static int python_home_ok(char *why, size_t size) {
    int (*is_initialized)(void);
    *(void **)(&is_initialized) = dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    if (is_initialized && is_initialized()) return 1;
    const char *home = getenv("PYTHONHOME");
    if (!home || !*home) return 1;
    const char *colon = strchr(home, ':'); /* "prefix:exec_prefix": the library is under prefix */
    int len = colon ? (int)(colon - home) : (int)strlen(home);
    if (is_python_home(home, len)) return 1;
    snprintf(why, size,
             "PYTHONHOME=%s is not a Python %s home (no %.*s/lib/python%s/encodings); unset PYTHONHOME or "
             "set it to the prefix of the Python %s installation (see 'mamr-cosim fmu-env')",
             home, PYTHON_VERSION, len, home, PYTHON_VERSION, PYTHON_VERSION);
    return 0;
}

static fmi2Status result(Instance *s, fmi2Status status) {
    if (s->error_logged && status < fmi2Error) return fmi2Error;
    return status;
}

#define BEGIN(c)                             \
    Instance *s = (Instance *)(c);           \
    if (!s || !s->inner) return fmi2Error;   \
    s->error_logged = 0;

/* ------------------------------------------------------------------ FMI functions */
EXPORT const char *fmi2GetTypesPlatform(void) { return loaded() ? lib.fmi2GetTypesPlatform() : "default"; }

EXPORT const char *fmi2GetVersion(void) { return loaded() ? lib.fmi2GetVersion() : "2.0"; }

EXPORT fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                                     fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                                     fmi2Boolean visible, fmi2Boolean loggingOn) {
    char why[8192];
    if (!python_home_ok(why, sizeof why)) {
        host_log(functions, instanceName, fmi2Fatal, why);
        return NULL;
    }
    if (!loaded()) {
        host_log(functions, instanceName, fmi2Fatal, load_error);
        return NULL;
    }
    Instance *s = calloc(1, sizeof *s);
    if (!s) {
        host_log(functions, instanceName, fmi2Fatal, "fmi2 error shim: out of memory");
        return NULL;
    }
    if (functions) {
        s->user_logger = functions->logger;
        s->user_environment = functions->componentEnvironment;
        s->inner_callbacks.allocateMemory = functions->allocateMemory;
        s->inner_callbacks.freeMemory = functions->freeMemory;
        s->inner_callbacks.stepFinished = functions->stepFinished;
    }
    s->inner_callbacks.logger = shim_logger;
    s->inner_callbacks.componentEnvironment = s;
    s->logging_on = loggingOn != 0;
    /* pythonfmu drops every message (even errors) with logging off: keep it on, filter here */
    s->inner = lib.fmi2Instantiate(instanceName, fmuType, fmuGUID, fmuResourceLocation, &s->inner_callbacks,
                                   visible, 1);
    if (!s->inner) {
        free(s);
        return NULL;
    }
    return s;
}

EXPORT void fmi2FreeInstance(fmi2Component c) {
    Instance *s = (Instance *)c;
    if (!s) return;
    if (s->inner) lib.fmi2FreeInstance(s->inner);
    free_categories(s);
    free(s);
}

EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                                      const fmi2String categories[]) {
    BEGIN(c)
    free_categories(s);
    s->logging_on = loggingOn != 0;
    if (nCategories > 0 && categories) {
        s->categories = calloc(nCategories, sizeof *s->categories);
        if (!s->categories) return fmi2Error;
        for (size_t i = 0; i < nCategories; i++) {
            s->categories[i] = strdup(categories[i] ? categories[i] : "");
            if (!s->categories[i]) {
                free_categories(s);
                return fmi2Error;
            }
            s->n_categories = i + 1;
        }
    }
    return result(s, lib.fmi2SetDebugLogging(s->inner, 1, 0, NULL));
}

#define FORWARD(name, params, args)                 \
    EXPORT fmi2Status name params {                 \
        BEGIN(c)                                    \
        return result(s, lib.name args);            \
    }

FORWARD(fmi2SetupExperiment,
        (fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance, fmi2Real startTime,
         fmi2Boolean stopTimeDefined, fmi2Real stopTime),
        (s->inner, toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime))
FORWARD(fmi2EnterInitializationMode, (fmi2Component c), (s->inner))
FORWARD(fmi2ExitInitializationMode, (fmi2Component c), (s->inner))
FORWARD(fmi2Terminate, (fmi2Component c), (s->inner))
FORWARD(fmi2Reset, (fmi2Component c), (s->inner))
FORWARD(fmi2GetReal, (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]),
        (s->inner, vr, nvr, value))
FORWARD(fmi2GetInteger, (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]),
        (s->inner, vr, nvr, value))
FORWARD(fmi2GetBoolean, (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]),
        (s->inner, vr, nvr, value))
FORWARD(fmi2GetString, (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]),
        (s->inner, vr, nvr, value))
FORWARD(fmi2SetReal, (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]),
        (s->inner, vr, nvr, value))
FORWARD(fmi2SetInteger,
        (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]),
        (s->inner, vr, nvr, value))
FORWARD(fmi2SetBoolean,
        (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]),
        (s->inner, vr, nvr, value))
FORWARD(fmi2SetString, (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]),
        (s->inner, vr, nvr, value))
FORWARD(fmi2GetFMUstate, (fmi2Component c, fmi2FMUstate *state), (s->inner, state))
FORWARD(fmi2SetFMUstate, (fmi2Component c, fmi2FMUstate state), (s->inner, state))
FORWARD(fmi2FreeFMUstate, (fmi2Component c, fmi2FMUstate *state), (s->inner, state))
FORWARD(fmi2SerializedFMUstateSize, (fmi2Component c, fmi2FMUstate state, size_t *size), (s->inner, state, size))
FORWARD(fmi2SerializeFMUstate, (fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size),
        (s->inner, state, bytes, size))
FORWARD(fmi2DeSerializeFMUstate, (fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state),
        (s->inner, bytes, size, state))
FORWARD(fmi2GetDirectionalDerivative,
        (fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
         const fmi2ValueReference vKnown_ref[], size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[]),
        (s->inner, vUnknown_ref, nUnknown, vKnown_ref, nKnown, dvKnown, dvUnknown))
FORWARD(fmi2SetRealInputDerivatives,
        (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer order[],
         const fmi2Real value[]),
        (s->inner, vr, nvr, order, value))
FORWARD(fmi2GetRealOutputDerivatives,
        (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer order[], fmi2Real value[]),
        (s->inner, vr, nvr, order, value))
FORWARD(fmi2DoStep,
        (fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
         fmi2Boolean noSetFMUStatePriorToCurrentPoint),
        (s->inner, currentCommunicationPoint, communicationStepSize, noSetFMUStatePriorToCurrentPoint))
FORWARD(fmi2CancelStep, (fmi2Component c), (s->inner))
FORWARD(fmi2GetStatus, (fmi2Component c, const fmi2StatusKind kind, fmi2Status *value), (s->inner, kind, value))
FORWARD(fmi2GetRealStatus, (fmi2Component c, const fmi2StatusKind kind, fmi2Real *value), (s->inner, kind, value))
FORWARD(fmi2GetIntegerStatus, (fmi2Component c, const fmi2StatusKind kind, fmi2Integer *value),
        (s->inner, kind, value))
FORWARD(fmi2GetBooleanStatus, (fmi2Component c, const fmi2StatusKind kind, fmi2Boolean *value),
        (s->inner, kind, value))
FORWARD(fmi2GetStringStatus, (fmi2Component c, const fmi2StatusKind kind, fmi2String *value),
        (s->inner, kind, value))
