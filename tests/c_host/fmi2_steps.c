/* A generic FMI 2.0 co-simulation host in C: loads an unpacked FMU's binary with dlopen, holds
 * its inputs constant and prints its outputs after each of STEPS steps of 10 ms, as a modelling
 * tool started from a desktop menu would (nothing set up in its environment).
 *
 *   fmi2_steps DIR IDENTIFIER GUID STEPS SPEC...
 *
 * SPEC is r:VR=VALUE or b:VR=0|1 for a Real or Boolean input, R:VR, B:VR or I:VR for a Real,
 * Boolean or Integer output.  Prints "step t out..." per step (%.17g, in the order given), then
 * "terminate ok, freed".  Messages of the FMU's logger are printed as "log NAME STATUS: TEXT".
 * Exit status 0 when all calls returned fmi2OK, 1 otherwise.
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef const char *fmi2String;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;

typedef struct {
    void (*logger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

static const char *STATUS[] = {"ok", "warning", "discard", "error", "fatal", "pending"};

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    char text[4096];
    va_list args;
    (void)env;
    (void)category;
    va_start(args, message);
    vsnprintf(text, sizeof text, message, args);
    va_end(args);
    printf("log %s %s: %s\n", name, STATUS[status], text);
}

static void *lib;
static void *sym(const char *name) {
    void *f = dlsym(lib, name);
    if (!f) {
        fprintf(stderr, "missing %s\n", name);
        exit(1);
    }
    return f;
}

typedef fmi2Component (*Instantiate)(fmi2String, fmi2Type, fmi2String, fmi2String, const fmi2CallbackFunctions *,
                                     fmi2Boolean, fmi2Boolean);
typedef fmi2Status (*SetupExperiment)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real);
typedef fmi2Status (*NoArg)(fmi2Component);
typedef void (*FreeInstance)(fmi2Component);
typedef fmi2Status (*SetReal)(fmi2Component, const fmi2ValueReference *, size_t, const fmi2Real *);
typedef fmi2Status (*GetReal)(fmi2Component, const fmi2ValueReference *, size_t, fmi2Real *);
typedef fmi2Status (*SetInt)(fmi2Component, const fmi2ValueReference *, size_t, const fmi2Integer *);
typedef fmi2Status (*GetInt)(fmi2Component, const fmi2ValueReference *, size_t, fmi2Integer *);
typedef fmi2Status (*DoStep)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);

#define MAX_SPECS 32

int main(int argc, char **argv) {
    if (argc < 5 || argc - 5 > MAX_SPECS) {
        fprintf(stderr, "usage: %s DIR IDENTIFIER GUID STEPS SPEC... (r:VR=V b:VR=V R:VR B:VR I:VR)\n", argv[0]);
        return 2;
    }
    char path[4096], resources[4096];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", argv[1], argv[2]);
    snprintf(resources, sizeof resources, "file://%s/resources", argv[1]);
    int steps = atoi(argv[4]), n = argc - 5;
    char kind[MAX_SPECS];
    fmi2ValueReference vr[MAX_SPECS];
    double value[MAX_SPECS];
    for (int i = 0; i < n; i++) {
        const char *s = argv[5 + i];
        if (strlen(s) < 3 || s[1] != ':' || !strchr("rbRBI", s[0])) {
            fprintf(stderr, "bad spec %s\n", s);
            return 2;
        }
        kind[i] = s[0];
        vr[i] = (fmi2ValueReference)strtoul(s + 2, NULL, 10);
        const char *eq = strchr(s, '=');
        value[i] = eq ? strtod(eq + 1, NULL) : 0.0;
    }

    lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "dlopen: %s\n", dlerror());
        return 1;
    }
    Instantiate instantiate = (Instantiate)sym("fmi2Instantiate");
    SetupExperiment setup = (SetupExperiment)sym("fmi2SetupExperiment");
    NoArg enterInit = (NoArg)sym("fmi2EnterInitializationMode");
    NoArg exitInit = (NoArg)sym("fmi2ExitInitializationMode");
    NoArg terminate = (NoArg)sym("fmi2Terminate");
    FreeInstance freeInstance = (FreeInstance)sym("fmi2FreeInstance");
    SetReal setReal = (SetReal)sym("fmi2SetReal");
    GetReal getReal = (GetReal)sym("fmi2GetReal");
    SetInt setBoolean = (SetInt)sym("fmi2SetBoolean");
    GetInt getBoolean = (GetInt)sym("fmi2GetBoolean");
    GetInt getInteger = (GetInt)sym("fmi2GetInteger");
    DoStep doStep = (DoStep)sym("fmi2DoStep");

    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = instantiate(argv[2], fmi2CoSimulation, argv[3], resources, &cb, 0, 0);
    if (!c) {
        fprintf(stderr, "fmi2Instantiate failed\n");
        return 1;
    }
    if (setup(c, 0, 0.0, 0.0, 0, 0.0) != fmi2OK || enterInit(c) != fmi2OK || exitInit(c) != fmi2OK) return 1;
    const double h = 0.01;
    for (int k = 0; k < steps; k++) {
        for (int i = 0; i < n; i++) {
            fmi2Real r = value[i];
            fmi2Boolean b = value[i] != 0.0;
            if (kind[i] == 'r' && setReal(c, &vr[i], 1, &r) != fmi2OK) return 1;
            if (kind[i] == 'b' && setBoolean(c, &vr[i], 1, &b) != fmi2OK) return 1;
        }
        if (doStep(c, k * h, h, 1) != fmi2OK) return 1;
        printf("step %.17g", (k + 1) * h);
        for (int i = 0; i < n; i++) {
            fmi2Real r;
            fmi2Integer j;
            if (kind[i] == 'R') {
                if (getReal(c, &vr[i], 1, &r) != fmi2OK) return 1;
                printf(" %.17g", r);
            } else if (kind[i] == 'B' || kind[i] == 'I') {
                if ((kind[i] == 'B' ? getBoolean : getInteger)(c, &vr[i], 1, &j) != fmi2OK) return 1;
                printf(" %d", j);
            }
        }
        printf("\n");
    }
    fmi2Status st = terminate(c);
    freeInstance(c);
    printf("terminate %s, freed\n", STATUS[st]);
    return st != fmi2OK;
}
