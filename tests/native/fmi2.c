/*
 * fmi2.c - FMI 2.0 wrapper of the native test FMUs (co-simulation, or model
 * exchange for KIND_ME_INTEGRATOR), around the equations in model.h.
 *
 * Build:  gcc -c -fPIC -O2 -fvisibility=hidden -DKIND_<KIND> -I<fmi headers> fmi2.c
 *         gcc -shared -fPIC -O2 fmi2.o guid.c -o <id>.so -lm
 *         where guid.c holds: const char native_guid[] = "{...}";  (build.py does this)
 * Every function declared by fmi2Functions.h is exported; what the model does
 * not support returns fmi2Error. FMU state get/set/serialize is supported:
 * the state is a plain copy of the variable vector and mode.
 */
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"
#include "model.h"

/* GUID / instantiation token: defined in a one-line C file that build.py links in, so that
   copies under other model identifiers only need a re-link, not a re-compile. */
extern const char native_guid[];

typedef enum { MODE_INSTANTIATED, MODE_INIT, MODE_RUN, MODE_TERMINATED } Mode;

typedef struct {
    double r[NR];
    Mode mode;
    double last_successful_time;
} State;

typedef struct {
    State s;
    fmi2CallbackFunctions cb;
    char name[256];
    int logging;
} Comp;

static void log_msg(Comp *c, fmi2Status status, const char *category, const char *fmt, ...)
{
    char buf[512];
    va_list ap;
    if (!c->logging && status < fmi2Discard) return; /* problems are always reported */
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    c->cb.logger(c->cb.componentEnvironment, c->name, status, category, buf);
}

static fmi2Status unsupported(fmi2Component c, const char *fn)
{
    if (c) log_msg((Comp *)c, fmi2Error, "logStatusError", "%s is not supported", fn);
    return fmi2Error;
}

#define CHECK(c) do { if (!(c)) return fmi2Error; } while (0)

/* ---- common functions ---- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t n, const fmi2String cats[])
{
    (void)n; (void)cats;
    CHECK(c);
    ((Comp *)c)->logging = loggingOn;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String resourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    Comp tmp, *c;
    (void)resourceLocation; (void)visible;
    if (!functions || !functions->logger || !functions->allocateMemory || !functions->freeMemory) return NULL;
    memset(&tmp, 0, sizeof tmp);
    tmp.cb = *functions;
    tmp.logging = loggingOn;
    snprintf(tmp.name, sizeof tmp.name, "%s", instanceName ? instanceName : "");
    if (!fmuGUID || strcmp(fmuGUID, native_guid) != 0) {
        log_msg(&tmp, fmi2Error, "logStatusError", "wrong GUID %s, expected %s", fmuGUID ? fmuGUID : "(null)", native_guid);
        return NULL;
    }
#ifdef MODEL_EXCHANGE
    if (fmuType != fmi2ModelExchange) {
#else
    if (fmuType != fmi2CoSimulation) {
#endif
        log_msg(&tmp, fmi2Error, "logStatusError", "unsupported fmuType %d", (int)fmuType);
        return NULL;
    }
    c = (Comp *)functions->allocateMemory(1, sizeof(Comp));
    if (!c) {
        log_msg(&tmp, fmi2Fatal, "logStatusFatal", "out of memory");
        return NULL;
    }
    *c = tmp;
    model_defaults(c->s.r);
    model_update(c->s.r, 0);
    log_msg(c, fmi2OK, "logEvents", "instantiated");
    return c;
}

void fmi2FreeInstance(fmi2Component c)
{
    if (c) ((Comp *)c)->cb.freeMemory(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    CHECK(c);
    ((Comp *)c)->s.r[VR_TIME] = startTime;
    ((Comp *)c)->s.last_successful_time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    CHECK(c);
    ((Comp *)c)->s.mode = MODE_INIT;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    Comp *m = (Comp *)c;
    CHECK(c);
    model_update(m->s.r, 0);
    m->s.mode = MODE_RUN;
    log_msg(m, fmi2OK, "logEvents", "initialized at t=%g", m->s.r[VR_TIME]);
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    CHECK(c);
    ((Comp *)c)->s.mode = MODE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    Comp *m = (Comp *)c;
    CHECK(c);
    memset(&m->s, 0, sizeof m->s);
    model_defaults(m->s.r);
    model_update(m->s.r, 0);
    return fmi2OK;
}

/* ---- variables ---- */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    Comp *m = (Comp *)c;
    size_t i;
    CHECK(c);
    model_update(m->s.r, m->s.mode >= MODE_RUN);
    for (i = 0; i < nvr; i++) {
        if (vr[i] < 1 || vr[i] >= NR) {
            log_msg(m, fmi2Error, "logStatusError", "fmi2GetReal: unknown value reference %u", vr[i]);
            return fmi2Error;
        }
        value[i] = m->s.r[vr[i]];
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    Comp *m = (Comp *)c;
    size_t i;
    CHECK(c);
    for (i = 0; i < nvr; i++) {
        int ok = vr[i] < NR && (model_is_input((int)vr[i]) ||
                                (model_is_parameter((int)vr[i]) && m->s.mode < MODE_RUN));
        if (!ok) {
            log_msg(m, fmi2Error, "logStatusError", "fmi2SetReal: value reference %u cannot be set now", vr[i]);
            return fmi2Error;
        }
        m->s.r[vr[i]] = value[i];
    }
    model_update(m->s.r, m->s.mode >= MODE_RUN); /* direct feedthrough: outputs follow inputs at once */
    return fmi2OK;
}

#define NO_VARIABLES(fn, CT)                                                                     \
    fmi2Status fn(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, CT value[])        \
    {                                                                                            \
        (void)vr; (void)value;                                                                   \
        CHECK(c);                                                                                \
        return nvr == 0 ? fmi2OK : unsupported(c, #fn);                                          \
    }
NO_VARIABLES(fmi2GetInteger, fmi2Integer)
NO_VARIABLES(fmi2GetBoolean, fmi2Boolean)
NO_VARIABLES(fmi2GetString, fmi2String)
NO_VARIABLES(fmi2SetInteger, const fmi2Integer)
NO_VARIABLES(fmi2SetBoolean, const fmi2Boolean)
NO_VARIABLES(fmi2SetString, const fmi2String)

/* ---- FMU state ---- */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    Comp *m = (Comp *)c;
    CHECK(c && state);
    if (!*state) *state = m->cb.allocateMemory(1, sizeof(State));
    if (!*state) return fmi2Error;
    memcpy(*state, &m->s, sizeof(State));
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    CHECK(c && state);
    memcpy(&((Comp *)c)->s, state, sizeof(State));
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    CHECK(c && state);
    if (*state) ((Comp *)c)->cb.freeMemory(*state);
    *state = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{
    (void)state;
    CHECK(c && size);
    *size = sizeof(State);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size)
{
    CHECK(c && state && size == sizeof(State));
    memcpy(bytes, state, sizeof(State));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state)
{
    CHECK(c && state && size == sizeof(State));
    if (!*state) *state = ((Comp *)c)->cb.allocateMemory(1, sizeof(State));
    if (!*state) return fmi2Error;
    memcpy(*state, bytes, sizeof(State));
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dz[], fmi2Real du[])
{
    (void)u; (void)nu; (void)z; (void)nz; (void)dz; (void)du;
    return unsupported(c, "fmi2GetDirectionalDerivative");
}

/* ---- model exchange ---- */

#ifdef MODEL_EXCHANGE
#define ME_ONLY(c, fn) CHECK(c)
#define CS_ONLY(c, fn) return unsupported(c, fn)
#else
#define ME_ONLY(c, fn) return unsupported(c, fn)
#define CS_ONLY(c, fn) CHECK(c)
#endif

fmi2Status fmi2EnterEventMode(fmi2Component c)
{
    ME_ONLY(c, "fmi2EnterEventMode");
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info)
{
    ME_ONLY(c, "fmi2NewDiscreteStates");
    memset(info, 0, sizeof *info); /* no events: all flags false */
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c)
{
    ME_ONLY(c, "fmi2EnterContinuousTimeMode");
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetPrior, fmi2Boolean *enterEventMode,
                                       fmi2Boolean *terminateSimulation)
{
    (void)noSetPrior;
    ME_ONLY(c, "fmi2CompletedIntegratorStep");
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time)
{
    ME_ONLY(c, "fmi2SetTime");
    ((Comp *)c)->s.r[VR_TIME] = time;
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx)
{
    ME_ONLY(c, "fmi2SetContinuousStates");
#ifdef MODEL_EXCHANGE
    CHECK(nx == 1);
    ((Comp *)c)->s.r[VR_X] = x[0];
#else
    (void)x; (void)nx;
#endif
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t nx)
{
    ME_ONLY(c, "fmi2GetDerivatives");
#ifdef MODEL_EXCHANGE
    CHECK(nx == 1);
    model_update(((Comp *)c)->s.r, ((Comp *)c)->s.mode >= MODE_RUN);
    dx[0] = ((Comp *)c)->s.r[VR_DER_X];
#else
    (void)dx; (void)nx;
#endif
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t nz)
{
    (void)z;
    ME_ONLY(c, "fmi2GetEventIndicators");
    return nz == 0 ? fmi2OK : fmi2Error;
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx)
{
    ME_ONLY(c, "fmi2GetContinuousStates");
#ifdef MODEL_EXCHANGE
    CHECK(nx == 1);
    model_update(((Comp *)c)->s.r, ((Comp *)c)->s.mode >= MODE_RUN);
    x[0] = ((Comp *)c)->s.r[VR_X];
#else
    (void)x; (void)nx;
#endif
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real nominals[], size_t nx)
{
    size_t i;
    ME_ONLY(c, "fmi2GetNominalsOfContinuousStates");
    for (i = 0; i < nx; i++) nominals[i] = 1.0;
    return fmi2OK;
}

/* ---- co-simulation ---- */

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

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    Comp *m = (Comp *)c;
    (void)noSetFMUStatePriorToCurrentPoint;
    CS_ONLY(c, "fmi2DoStep");
#ifndef MODEL_EXCHANGE
    if (m->s.mode != MODE_RUN || h < 0) {
        log_msg(m, fmi2Error, "logStatusError", "fmi2DoStep: not in step mode or negative step size");
        return fmi2Error;
    }
    if (model_step(m->s.r, t, h)) {
        log_msg(m, fmi2Discard, "logStatusDiscard", "fmi2DoStep: discarding the step from t=%.17g", t);
        return fmi2Discard;
    }
    m->s.r[VR_TIME] = t + h;
    m->s.last_successful_time = t + h;
    model_update(m->s.r, 1);
#else
    (void)m; (void)t; (void)h;
#endif
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) { return unsupported(c, "fmi2CancelStep"); }

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)s; (void)value;
    return unsupported(c, "fmi2GetStatus");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    CS_ONLY(c, "fmi2GetRealStatus");
    if (s != fmi2LastSuccessfulTime) return fmi2Discard; /* status not available */
    *value = ((Comp *)c)->s.last_successful_time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s; (void)value;
    CS_ONLY(c, "fmi2GetIntegerStatus");
    return fmi2Discard;
}

/* fmi2Terminated is deliberately "not available" (fmi2Discard): a discarded step is the
   master's problem to solve; fmpy then raises instead of silently ending the run. */
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    (void)s; (void)value;
    CS_ONLY(c, "fmi2GetBooleanStatus");
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)s; (void)value;
    CS_ONLY(c, "fmi2GetStringStatus");
    return fmi2Discard;
}
