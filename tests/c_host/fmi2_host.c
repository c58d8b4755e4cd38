/* A minimal FMI 2.0 co-simulation host in C: loads an unpacked FMU's binary with dlopen
 * and steps it through the C API, as any non-Python FMI tool does.
 *
 *   fmi2_host DIR IDENTIFIER GUID VR_F_D VR_BRAKE_1 VR_BRAKE_2 VR_X VR_Y VR_THETA STEPS
 *
 * Drives the plant with F_d = 6 N, Brake 1 on for the first half, and prints
 * "step t x y theta" per step (%.17g).  Then it saves the FMU state, steps on, restores
 * it (also through serialise/deserialise) and steps again, and prints whether the
 * repeated steps are bit-identical.  Last it sends F_d = NaN and prints the doStep
 * status (fmi2Error through the FMU's shim), then terminates and frees the instance.
 * It instantiates with loggingOn = false: errors reach the logger all the same.
 * Exit status 0 when all calls behaved, 1 otherwise.
 */
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Boolean;
typedef char fmi2Byte;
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
static int n_errors_logged = 0;

/* the message is a printf format, as in every FMI 2.0 logger */
static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    char text[4096];
    va_list args;
    (void)env;
    (void)category;
    va_start(args, message);
    vsnprintf(text, sizeof text, message, args);
    va_end(args);
    if (status >= fmi2Error) n_errors_logged++;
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
typedef fmi2Status (*SetBoolean)(fmi2Component, const fmi2ValueReference *, size_t, const fmi2Boolean *);
typedef fmi2Status (*DoStep)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
typedef fmi2Status (*GetState)(fmi2Component, fmi2FMUstate *);
typedef fmi2Status (*SetState)(fmi2Component, fmi2FMUstate);
typedef fmi2Status (*FreeState)(fmi2Component, fmi2FMUstate *);
typedef fmi2Status (*StateSize)(fmi2Component, fmi2FMUstate, size_t *);
typedef fmi2Status (*Serialize)(fmi2Component, fmi2FMUstate, fmi2Byte *, size_t);
typedef fmi2Status (*Deserialize)(fmi2Component, const fmi2Byte *, size_t, fmi2FMUstate *);

static SetReal setReal;
static GetReal getReal;
static SetBoolean setBoolean;
static DoStep doStep;
static fmi2ValueReference vr_in[1], vr_brakes[2], vr_out[3];
static const double h = 0.01;

static int step(fmi2Component c, int k, int steps, double out[3]) {
    fmi2Real force = 6.0;
    fmi2Boolean brakes[2] = {k < steps / 2, 0};
    if (setReal(c, vr_in, 1, &force) != fmi2OK || setBoolean(c, vr_brakes, 2, brakes) != fmi2OK) return 1;
    if (doStep(c, k * h, h, 1) != fmi2OK) return 1;
    return getReal(c, vr_out, 3, out) != fmi2OK;
}

int main(int argc, char **argv) {
    if (argc != 11) {
        fprintf(stderr, "usage: %s DIR IDENTIFIER GUID VR_F_D VR_B1 VR_B2 VR_X VR_Y VR_THETA STEPS\n", argv[0]);
        return 2;
    }
    char path[4096], resources[4096];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", argv[1], argv[2]);
    snprintf(resources, sizeof resources, "file://%s/resources", argv[1]);
    vr_in[0] = atoi(argv[4]);
    vr_brakes[0] = atoi(argv[5]);
    vr_brakes[1] = atoi(argv[6]);
    for (int i = 0; i < 3; i++) vr_out[i] = atoi(argv[7 + i]);
    int steps = atoi(argv[10]);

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
    GetState getState = (GetState)sym("fmi2GetFMUstate");
    SetState setState = (SetState)sym("fmi2SetFMUstate");
    FreeState freeState = (FreeState)sym("fmi2FreeFMUstate");
    StateSize stateSize = (StateSize)sym("fmi2SerializedFMUstateSize");
    Serialize serialize = (Serialize)sym("fmi2SerializeFMUstate");
    Deserialize deserialize = (Deserialize)sym("fmi2DeSerializeFMUstate");
    setReal = (SetReal)sym("fmi2SetReal");
    getReal = (GetReal)sym("fmi2GetReal");
    setBoolean = (SetBoolean)sym("fmi2SetBoolean");
    doStep = (DoStep)sym("fmi2DoStep");

    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = instantiate("plant", fmi2CoSimulation, argv[3], resources, &cb, 0, 0);
    if (!c) {
        fprintf(stderr, "fmi2Instantiate failed\n");
        return 1;
    }
    if (setup(c, 0, 0.0, 0.0, 0, 0.0) != fmi2OK || enterInit(c) != fmi2OK || exitInit(c) != fmi2OK) return 1;

    double out[3], first[3], again[3];
    int half = steps / 2;
    for (int k = 0; k < half; k++) {
        if (step(c, k, steps, out)) return 1;
        printf("step %.17g %.17g %.17g %.17g\n", (k + 1) * h, out[0], out[1], out[2]);
    }
    fmi2FMUstate saved = NULL, restored = NULL;
    if (getState(c, &saved) != fmi2OK) return 1;
    for (int k = half; k < steps; k++) {
        if (step(c, k, steps, first)) return 1;
        printf("step %.17g %.17g %.17g %.17g\n", (k + 1) * h, first[0], first[1], first[2]);
    }
    /* restore through the serialised form */
    size_t size = 0;
    if (stateSize(c, saved, &size) != fmi2OK || size == 0) return 1;
    fmi2Byte *bytes = malloc(size);
    if (serialize(c, saved, bytes, size) != fmi2OK || deserialize(c, bytes, size, &restored) != fmi2OK) return 1;
    free(bytes);
    if (setState(c, restored) != fmi2OK) return 1;
    for (int k = half; k < steps; k++)
        if (step(c, k, steps, again)) return 1;
    printf("state %zu bytes, repeat %s\n", size, memcmp(first, again, sizeof first) == 0 ? "identical" : "DIFFERENT");
    freeState(c, &saved);
    freeState(c, &restored);

    fmi2Real bad = NAN;
    setReal(c, vr_in, 1, &bad);
    fmi2Status s1 = doStep(c, steps * h, h, 1);
    fmi2Status s2 = doStep(c, steps * h, h, 1);
    printf("nan doStep %s then %s, errors logged %d\n", STATUS[s1], STATUS[s2], n_errors_logged);
    fmi2Status st = terminate(c);
    freeInstance(c);
    printf("terminate %s, freed\n", STATUS[st]);
    return 0;
}
