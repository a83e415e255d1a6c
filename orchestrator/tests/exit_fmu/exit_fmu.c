/* A tiny FMI 2.0 co-simulation FMU for the orchestrator's tests of hostile FMUs: one output
   y = t, and at the step that starts at or after the parameter `fail_at` (seconds) it does what
   the parameter `failure` says: 0 nothing, 1 exit(0), 2 abort(), 3 print "hanging" on
   stderr and never return. Built by the tests with the
   system C compiler (cc -shared -fPIC). Written for this project. */
#include <stdio.h>
#include <stdlib.h>
#include <unistd.h>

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
typedef int fmi2Status; /* 0 OK, 3 Error */
typedef int fmi2Type;
typedef int fmi2StatusKind;

#define EXPORT __attribute__((visibility("default")))
#define OK 0
#define ERR 3

typedef struct {
    double t, fail_at;
    int failure;
} Model;

EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }
EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n,
                                      const fmi2String cats[]) { return OK; }
EXPORT fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                                     fmi2String location, const void *functions,
                                     fmi2Boolean visible, fmi2Boolean logging) {
    Model *m = calloc(1, sizeof(Model));
    if (m) m->fail_at = 1.0, m->failure = 0;
    return m;
}
EXPORT void fmi2FreeInstance(fmi2Component c) { free(c); }
EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tol_defined, fmi2Real tol,
                                      fmi2Real start, fmi2Boolean stop_defined, fmi2Real stop) {
    ((Model *)c)->t = start;
    return OK;
}
EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return OK; }
EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c) { return OK; }
EXPORT fmi2Status fmi2Terminate(fmi2Component c) { return OK; }
EXPORT fmi2Status fmi2Reset(fmi2Component c) { return OK; }
/* vr 0: y (output), vr 1: fail_at (parameter); Integer vr 2: failure (parameter) */
EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                              fmi2Real v[]) {
    Model *m = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == 0) v[i] = m->t;
        else if (vr[i] == 1) v[i] = m->fail_at;
        else return ERR;
    }
    return OK;
}
EXPORT fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                 fmi2Integer v[]) {
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == 2) v[i] = ((Model *)c)->failure;
        else return ERR;
    }
    return OK;
}
EXPORT fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                 fmi2Boolean v[]) { return n ? ERR : OK; }
EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                fmi2String v[]) { return n ? ERR : OK; }
EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                              const fmi2Real v[]) {
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == 1) ((Model *)c)->fail_at = v[i];
        else return ERR;
    }
    return OK;
}
EXPORT fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                 const fmi2Integer v[]) {
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == 2) ((Model *)c)->failure = v[i];
        else return ERR;
    }
    return OK;
}
EXPORT fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                 const fmi2Boolean v[]) { return n ? ERR : OK; }
EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                const fmi2String v[]) { return n ? ERR : OK; }
EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { return ERR; }
EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { return ERR; }
EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { return ERR; }
EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) {
    return ERR;
}
EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[],
                                        size_t n) { return ERR; }
EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n,
                                          fmi2FMUstate *s) { return ERR; }
EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[],
                                               size_t nu, const fmi2ValueReference z[],
                                               size_t nz, const fmi2Real dv[], fmi2Real dz[]) {
    return ERR;
}
EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                              size_t n, const fmi2Integer order[],
                                              const fmi2Real v[]) { return ERR; }
EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                               size_t n, const fmi2Integer order[],
                                               fmi2Real v[]) { return ERR; }
EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean discard) {
    Model *m = c;
    if (t >= m->fail_at) {
        if (m->failure == 1) exit(0);
        if (m->failure == 2) abort();
        if (m->failure == 3) {
            fprintf(stderr, "hanging\n");
            for (;;) pause();
        }
    }
    m->t = t + h;
    return OK;
}
EXPORT fmi2Status fmi2CancelStep(fmi2Component c) { return ERR; }
EXPORT fmi2Status fmi2GetStatus(fmi2Component c, fmi2StatusKind k, fmi2Status *v) { return ERR; }
EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, fmi2StatusKind k, fmi2Real *v) { return ERR; }
EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, fmi2StatusKind k, fmi2Integer *v) {
    return ERR;
}
EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, fmi2StatusKind k, fmi2Boolean *v) {
    return ERR;
}
EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, fmi2StatusKind k, fmi2String *v) {
    return ERR;
}
