/*
 * A tiny FMI 2.0 co-simulation FMU in plain C, used only by the importer's tests
 * (fmi2/tests/import_fake_fmu.rs compiles it with the system C compiler).
 *
 * Variables (see modelDescription.xml beside this file):
 *   Real    0 u (input, start 1)   1 y (output, y = k*u*time... see fmi2DoStep)   2 k (parameter, 2)
 *   Integer 0 n (parameter, 3)     Boolean 0 flag (parameter, false)   String 0 label ("hello")
 * Behaviour hooks for the tests:
 *   u = 13   -> fmi2SetReal returns fmi2Warning (after logging)
 *   u = 666  -> the next fmi2DoStep returns fmi2Fatal
 *   h <= 0   -> fmi2DoStep returns fmi2Error with a message
 *   h > 1    -> fmi2DoStep returns fmi2Discard
 *   label "long" -> logs a 5000-character message
 *   fmi2GetIntegerStatus returns 17 (not an fmi2Status) to test the importer's mapping
 */
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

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

#define GUID "{fake-fmu-0000-0000-0000-000000000001}"
#define LABEL_MAX 64

typedef struct {
    double u, y, k, time;
    int n, flag;
    char label[LABEL_MAX];
} Values;

typedef struct {
    Values v;
    int logging_on;
    char name[64];
    fmi2CallbackFunctions cb;
} Instance;

/* Counters the tests read through fake_counters(). */
static int instantiated = 0;
static int freed = 0;

void fake_counters(int *n_instantiated, int *n_freed)
{
    *n_instantiated = instantiated;
    *n_freed = freed;
}

static void start_values(Values *v)
{
    memset(v, 0, sizeof *v);
    v->u = 1.0;
    v->k = 2.0;
    v->n = 3;
    strcpy(v->label, "hello");
}

#define LOG(inst, status, category, ...) \
    (inst)->cb.logger((inst)->cb.componentEnvironment, (inst)->name, (status), (category), __VA_ARGS__)

const char *fmi2GetTypesPlatform(void) { return "default"; }
const char *fmi2GetVersion(void) { return "2.0"; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[])
{
    Instance *inst = (Instance *)c;
    inst->logging_on = on;
    LOG(inst, fmi2OK, "logAll", "debug logging %s with %d categories%s%s", on ? "on" : "off", (int)n,
        n > 0 ? ", first " : "", n > 0 ? cats[0] : "");
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn)
{
    Instance *inst;
    (void)visible;
    if (functions == NULL || functions->logger == NULL || functions->allocateMemory == NULL)
        return NULL;
    if (type != fmi2CoSimulation || strcmp(guid, GUID) != 0) {
        functions->logger(functions->componentEnvironment, name, fmi2Error, "logStatusError",
                          "fmi2Instantiate: wrong GUID %s or fmuType %d", guid, (int)type);
        return NULL;
    }
    inst = (Instance *)functions->allocateMemory(1, sizeof(Instance));
    if (inst == NULL)
        return NULL;
    inst->cb = *functions;
    inst->logging_on = loggingOn;
    snprintf(inst->name, sizeof inst->name, "%s", name);
    start_values(&inst->v);
    instantiated++;
    LOG(inst, fmi2OK, "logAll", "instantiated %s, visible=%d, logging=%d, resources %s", name, visible,
        loggingOn, resources);
    return inst;
}

void fmi2FreeInstance(fmi2Component c)
{
    Instance *inst = (Instance *)c;
    if (inst == NULL)
        return;
    freed++;
    inst->cb.freeMemory(inst);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol, fmi2Real start,
                               fmi2Boolean stopDef, fmi2Real stop)
{
    Instance *inst = (Instance *)c;
    inst->v.time = start;
    LOG(inst, fmi2OK, "logAll", "setup tolerance %d %g start %g stop %d %g", tolDef, tol, start,
        stopDef, stop);
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    Instance *inst = (Instance *)c;
    inst->v.y = inst->v.k * inst->v.u;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }

fmi2Status fmi2Reset(fmi2Component c)
{
    Instance *inst = (Instance *)c;
    start_values(&inst->v);
    return fmi2OK;
}

static fmi2Status bad_vr(Instance *inst, const char *function, fmi2ValueReference vr)
{
    LOG(inst, fmi2Error, "logStatusError", "%s: unknown value reference %u", function, vr);
    return fmi2Error;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    Instance *inst = (Instance *)c;
    size_t i;
    for (i = 0; i < nvr; i++) {
        switch (vr[i]) {
        case 0: value[i] = inst->v.u; break;
        case 1: value[i] = inst->v.y; break;
        case 2: value[i] = inst->v.k; break;
        default: return bad_vr(inst, "fmi2GetReal", vr[i]);
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    Instance *inst = (Instance *)c;
    fmi2Status status = fmi2OK;
    size_t i;
    for (i = 0; i < nvr; i++) {
        switch (vr[i]) {
        case 0:
            inst->v.u = value[i];
            if (value[i] == 13.0) {
                LOG(inst, fmi2Warning, "logStatusWarning", "u = 13 is unlucky");
                status = fmi2Warning;
            }
            break;
        case 2: inst->v.k = value[i]; break;
        default: return bad_vr(inst, "fmi2SetReal", vr[i]);
        }
    }
    return status;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    Instance *inst = (Instance *)c;
    size_t i;
    for (i = 0; i < nvr; i++) {
        if (vr[i] != 0)
            return bad_vr(inst, "fmi2GetInteger", vr[i]);
        value[i] = inst->v.n;
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    Instance *inst = (Instance *)c;
    size_t i;
    for (i = 0; i < nvr; i++) {
        if (vr[i] != 0)
            return bad_vr(inst, "fmi2SetInteger", vr[i]);
        inst->v.n = value[i];
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    Instance *inst = (Instance *)c;
    size_t i;
    for (i = 0; i < nvr; i++) {
        if (vr[i] != 0)
            return bad_vr(inst, "fmi2GetBoolean", vr[i]);
        value[i] = inst->v.flag ? 7 : 0; /* any non-zero value is true */
    }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    Instance *inst = (Instance *)c;
    size_t i;
    for (i = 0; i < nvr; i++) {
        if (vr[i] != 0)
            return bad_vr(inst, "fmi2SetBoolean", vr[i]);
        inst->v.flag = value[i] != 0;
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    Instance *inst = (Instance *)c;
    size_t i;
    for (i = 0; i < nvr; i++) {
        if (vr[i] != 0)
            return bad_vr(inst, "fmi2GetString", vr[i]);
        value[i] = inst->v.label;
    }
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    Instance *inst = (Instance *)c;
    size_t i;
    for (i = 0; i < nvr; i++) {
        if (vr[i] != 0)
            return bad_vr(inst, "fmi2SetString", vr[i]);
        snprintf(inst->v.label, LABEL_MAX, "%s", value[i]);
        if (strcmp(value[i], "long") == 0) {
            char *big = (char *)malloc(5001);
            memset(big, 'L', 5000);
            big[5000] = '\0';
            LOG(inst, fmi2OK, "logAll", "[%s]", big);
            free(big);
        }
    }
    return fmi2OK;
}

#define STATE_MAGIC 0x46414b45u /* "FAKE" */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    Instance *inst = (Instance *)c;
    if (*state == NULL) {
        *state = inst->cb.allocateMemory(1, sizeof(Values));
        if (*state == NULL)
            return fmi2Error;
    }
    memcpy(*state, &inst->v, sizeof(Values));
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    Instance *inst = (Instance *)c;
    memcpy(&inst->v, state, sizeof(Values));
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    Instance *inst = (Instance *)c;
    inst->cb.freeMemory(*state);
    *state = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{
    (void)c;
    (void)state;
    *size = sizeof(unsigned) + sizeof(Values);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size)
{
    unsigned magic = STATE_MAGIC;
    (void)c;
    if (size != sizeof magic + sizeof(Values))
        return fmi2Error;
    memcpy(bytes, &magic, sizeof magic);
    memcpy(bytes + sizeof magic, state, sizeof(Values));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state)
{
    Instance *inst = (Instance *)c;
    unsigned magic;
    if (size != sizeof magic + sizeof(Values)) {
        LOG(inst, fmi2Error, "logStatusError", "fmi2DeSerializeFMUstate: %u bytes, expected %u",
            (unsigned)size, (unsigned)(sizeof magic + sizeof(Values)));
        return fmi2Error;
    }
    memcpy(&magic, bytes, sizeof magic);
    if (magic != STATE_MAGIC) {
        LOG(inst, fmi2Error, "logStatusError", "fmi2DeSerializeFMUstate: bad magic");
        return fmi2Error;
    }
    if (*state == NULL)
        *state = inst->cb.allocateMemory(1, sizeof(Values));
    memcpy(*state, bytes + sizeof magic, sizeof(Values));
    return fmi2OK;
}

static fmi2Status unsupported(fmi2Component c, const char *function)
{
    Instance *inst = (Instance *)c;
    LOG(inst, fmi2Error, "logStatusError", "%s is not supported", function);
    return fmi2Error;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference k[], size_t nk, const fmi2Real dk[],
                                        fmi2Real du[])
{
    (void)u; (void)nu; (void)k; (void)nk; (void)dk; (void)du;
    return unsupported(c, "fmi2GetDirectionalDerivative");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    return unsupported(c, "fmi2SetRealInputDerivatives");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    return unsupported(c, "fmi2GetRealOutputDerivatives");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior)
{
    Instance *inst = (Instance *)c;
    (void)noSetPrior;
    if (inst->v.u == 666.0) {
        LOG(inst, fmi2Fatal, "logStatusFatal", "the number of the beast at t=%g", t);
        return fmi2Fatal;
    }
    if (!(h > 0.0)) {
        LOG(inst, fmi2Error, "logStatusError", "fmi2DoStep: step size %g must be positive", h);
        return fmi2Error;
    }
    if (h > 1.0) {
        LOG(inst, fmi2Discard, "logStatusDiscard", "fmi2DoStep: step %g too long", h);
        return fmi2Discard;
    }
    inst->v.time = t + h;
    inst->v.y = inst->v.k * inst->v.u * inst->v.time;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) { return unsupported(c, "fmi2CancelStep"); }

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)c;
    if (s != fmi2DoStepStatus)
        return fmi2Discard;
    *value = fmi2OK;
    return fmi2OK;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    Instance *inst = (Instance *)c;
    if (s != fmi2LastSuccessfulTime)
        return fmi2Discard;
    *value = inst->v.time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)c;
    (void)s;
    *value = 0;
    return (fmi2Status)17;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    Instance *inst = (Instance *)c;
    if (s != fmi2Terminated)
        return fmi2Discard;
    *value = inst->v.time >= 10.0;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)c;
    (void)s;
    *value = "fake";
    return fmi2OK;
}
