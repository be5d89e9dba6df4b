/*
 * fmi3.c - FMI 3.0 co-simulation wrapper of the native test FMUs, around the
 * equations in model.h (KIND_ME_INTEGRATOR is FMI 2 only).
 *
 * Build:  gcc -c -fPIC -O2 -fvisibility=hidden -DKIND_<KIND> -I<fmi headers> fmi3.c
 *         gcc -shared -fPIC -O2 fmi3.o guid.c -o <id>.so -lm
 *         where guid.c holds: const char native_guid[] = "{...}";  (build.py does this)
 * Every function declared by fmi3Functions.h is exported; what the model does
 * not support returns fmi3Error (instantiation functions return NULL).
 * Float64 vr 0 is the independent variable "time". Event mode is accepted
 * but there are never events. FMU state get/set/serialize is supported.
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "model.h"

/* GUID / instantiation token: defined in a one-line C file that build.py links in, so that
   copies under other model identifiers only need a re-link, not a re-compile. */
extern const char native_guid[];
#ifdef MODEL_EXCHANGE
#error "the model exchange kind exists for FMI 2 only"
#endif

typedef enum { MODE_INSTANTIATED, MODE_INIT, MODE_STEP, MODE_EVENT, MODE_TERMINATED } Mode;

typedef struct {
    double r[NR];
    Mode mode;
} State;

typedef struct {
    State s;
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback logger;
    int logging;
} Inst;

static void log_msg(Inst *c, fmi3Status status, const char *category, const char *fmt, ...)
{
    char buf[512];
    va_list ap;
    if (!c->logger || (!c->logging && status < fmi3Discard)) return; /* problems are always reported */
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    c->logger(c->env, status, category, buf);
}

static fmi3Status unsupported(fmi3Instance c, const char *fn)
{
    if (c) log_msg((Inst *)c, fmi3Error, "logStatusError", "%s is not supported", fn);
    return fmi3Error;
}

#define CHECK(c) do { if (!(c)) return fmi3Error; } while (0)

/* ---- instantiation ---- */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean loggingOn, size_t n, const fmi3String cats[])
{
    (void)n; (void)cats;
    CHECK(c);
    ((Inst *)c)->logging = loggingOn;
    return fmi3OK;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String token, fmi3String resourcePath,
                                         fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed, const fmi3ValueReference required[],
                                         size_t nRequired, fmi3InstanceEnvironment env,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    Inst tmp, *c;
    (void)instanceName; (void)resourcePath; (void)visible; (void)eventModeUsed; (void)earlyReturnAllowed;
    (void)required; (void)nRequired; (void)intermediateUpdate;
    memset(&tmp, 0, sizeof tmp);
    tmp.env = env;
    tmp.logger = logMessage;
    tmp.logging = loggingOn;
    if (!token || strcmp(token, native_guid) != 0) {
        log_msg(&tmp, fmi3Error, "logStatusError", "wrong instantiationToken %s, expected %s",
                token ? token : "(null)", native_guid);
        return NULL;
    }
    c = (Inst *)calloc(1, sizeof(Inst));
    if (!c) return NULL;
    *c = tmp;
    model_defaults(c->s.r);
    model_update(c->s.r, 0);
    log_msg(c, fmi3OK, "logEvents", "instantiated");
    return c;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String token, fmi3String resourcePath,
                                          fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment env, fmi3LogMessageCallback logMessage)
{
    (void)instanceName; (void)token; (void)resourcePath; (void)visible; (void)loggingOn;
    if (logMessage) logMessage(env, fmi3Error, "logStatusError", "model exchange is not supported");
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String token, fmi3String resourcePath,
                                               fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment env, fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lock, fmi3UnlockPreemptionCallback unlock)
{
    (void)instanceName; (void)token; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lock; (void)unlock;
    if (logMessage) logMessage(env, fmi3Error, "logStatusError", "scheduled execution is not supported");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance c) { free(c); }

/* ---- modes ---- */

fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    CHECK(c);
    ((Inst *)c)->s.r[VR_TIME] = startTime;
    ((Inst *)c)->s.mode = MODE_INIT;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance c)
{
    Inst *m = (Inst *)c;
    CHECK(c);
    model_update(m->s.r, 0);
    m->s.mode = MODE_STEP;
    log_msg(m, fmi3OK, "logEvents", "initialized at t=%g", m->s.r[VR_TIME]);
    return fmi3OK;
}

fmi3Status fmi3EnterEventMode(fmi3Instance c)
{
    CHECK(c);
    ((Inst *)c)->s.mode = MODE_EVENT;
    return fmi3OK;
}

fmi3Status fmi3EnterStepMode(fmi3Instance c)
{
    CHECK(c);
    ((Inst *)c)->s.mode = MODE_STEP;
    return fmi3OK;
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance c)
{
    CHECK(c);
    return fmi3OK;
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *needUpdate, fmi3Boolean *terminate,
                                    fmi3Boolean *nominalsChanged, fmi3Boolean *valuesChanged,
                                    fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime)
{
    CHECK(c);
    *needUpdate = *terminate = *nominalsChanged = *valuesChanged = *nextEventTimeDefined = fmi3False;
    *nextEventTime = 0.0;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance c)
{
    CHECK(c);
    ((Inst *)c)->s.mode = MODE_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance c)
{
    Inst *m = (Inst *)c;
    CHECK(c);
    memset(&m->s, 0, sizeof m->s);
    model_defaults(m->s.r);
    model_update(m->s.r, 0);
    return fmi3OK;
}

/* ---- variables ---- */

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[],
                          size_t nValues)
{
    Inst *m = (Inst *)c;
    size_t i;
    CHECK(c && nvr == nValues);
    model_update(m->s.r, m->s.mode >= MODE_STEP);
    for (i = 0; i < nvr; i++) {
        if (vr[i] >= NR) {
            log_msg(m, fmi3Error, "logStatusError", "fmi3GetFloat64: unknown value reference %u", vr[i]);
            return fmi3Error;
        }
        values[i] = m->s.r[vr[i]];
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 values[],
                          size_t nValues)
{
    Inst *m = (Inst *)c;
    size_t i;
    CHECK(c && nvr == nValues);
    for (i = 0; i < nvr; i++) {
        int ok = vr[i] < NR && (model_is_input((int)vr[i]) ||
                                (model_is_parameter((int)vr[i]) && m->s.mode < MODE_STEP));
        if (!ok) {
            log_msg(m, fmi3Error, "logStatusError", "fmi3SetFloat64: value reference %u cannot be set now", vr[i]);
            return fmi3Error;
        }
        m->s.r[vr[i]] = values[i];
    }
    model_update(m->s.r, m->s.mode >= MODE_STEP); /* direct feedthrough: outputs follow inputs at once */
    return fmi3OK;
}

#define NO_VARIABLES(T)                                                                                   \
    fmi3Status fmi3Get##T(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3##T v[], size_t n) \
    {                                                                                                     \
        (void)vr; (void)v; (void)n;                                                                       \
        CHECK(c);                                                                                         \
        return nvr == 0 ? fmi3OK : unsupported(c, "fmi3Get" #T);                                          \
    }                                                                                                     \
    fmi3Status fmi3Set##T(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3##T v[],   \
                          size_t n)                                                                       \
    {                                                                                                     \
        (void)vr; (void)v; (void)n;                                                                       \
        CHECK(c);                                                                                         \
        return nvr == 0 ? fmi3OK : unsupported(c, "fmi3Set" #T);                                          \
    }
NO_VARIABLES(Float32)
NO_VARIABLES(Int8)
NO_VARIABLES(UInt8)
NO_VARIABLES(Int16)
NO_VARIABLES(UInt16)
NO_VARIABLES(Int32)
NO_VARIABLES(UInt32)
NO_VARIABLES(Int64)
NO_VARIABLES(UInt64)
NO_VARIABLES(Boolean)
NO_VARIABLES(String)

fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, size_t sizes[],
                         fmi3Binary v[], size_t n)
{
    (void)vr; (void)sizes; (void)v; (void)n;
    CHECK(c);
    return nvr == 0 ? fmi3OK : unsupported(c, "fmi3GetBinary");
}

fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const size_t sizes[],
                         const fmi3Binary v[], size_t n)
{
    (void)vr; (void)sizes; (void)v; (void)n;
    CHECK(c);
    return nvr == 0 ? fmi3OK : unsupported(c, "fmi3SetBinary");
}

fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Clock v[])
{
    (void)vr; (void)v;
    CHECK(c);
    return nvr == 0 ? fmi3OK : unsupported(c, "fmi3GetClock");
}

fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock v[])
{
    (void)vr; (void)v;
    CHECK(c);
    return nvr == 0 ? fmi3OK : unsupported(c, "fmi3SetClock");
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c, fmi3ValueReference vr, size_t *n)
{
    (void)vr; (void)n;
    return unsupported(c, "fmi3GetNumberOfVariableDependencies");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference dependent, size_t elemDep[],
                                       fmi3ValueReference independents[], size_t elemInd[],
                                       fmi3DependencyKind kinds[], size_t n)
{
    (void)dependent; (void)elemDep; (void)independents; (void)elemInd; (void)kinds; (void)n;
    return unsupported(c, "fmi3GetVariableDependencies");
}

/* ---- FMU state ---- */

fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *state)
{
    CHECK(c && state);
    if (!*state) *state = malloc(sizeof(State));
    if (!*state) return fmi3Error;
    memcpy(*state, &((Inst *)c)->s, sizeof(State));
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState state)
{
    CHECK(c && state);
    memcpy(&((Inst *)c)->s, state, sizeof(State));
    return fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *state)
{
    CHECK(c && state);
    free(*state);
    *state = NULL;
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState state, size_t *size)
{
    (void)state;
    CHECK(c && size);
    *size = sizeof(State);
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState state, fmi3Byte bytes[], size_t size)
{
    CHECK(c && state && size == sizeof(State));
    memcpy(bytes, state, sizeof(State));
    return fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte bytes[], size_t size, fmi3FMUState *state)
{
    CHECK(c && state && size == sizeof(State));
    if (!*state) *state = malloc(sizeof(State));
    if (!*state) return fmi3Error;
    memcpy(*state, bytes, sizeof(State));
    return fmi3OK;
}

/* ---- unsupported: derivatives, configuration, clocks, model exchange ---- */

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nU,
                                        const fmi3ValueReference knowns[], size_t nK, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sens[], size_t nSens)
{
    (void)unknowns; (void)nU; (void)knowns; (void)nK; (void)seed; (void)nSeed; (void)sens; (void)nSens;
    return unsupported(c, "fmi3GetDirectionalDerivative");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nU,
                                    const fmi3ValueReference knowns[], size_t nK, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sens[], size_t nSens)
{
    (void)unknowns; (void)nU; (void)knowns; (void)nK; (void)seed; (void)nSeed; (void)sens; (void)nSens;
    return unsupported(c, "fmi3GetAdjointDerivative");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance c) { return unsupported(c, "fmi3EnterConfigurationMode"); }
fmi3Status fmi3ExitConfigurationMode(fmi3Instance c) { return unsupported(c, "fmi3ExitConfigurationMode"); }

fmi3Status fmi3GetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                  fmi3Float64 intervals[], fmi3IntervalQualifier q[])
{
    (void)vr; (void)nvr; (void)intervals; (void)q;
    return unsupported(c, "fmi3GetIntervalDecimal");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                   fmi3UInt64 counters[], fmi3UInt64 resolutions[], fmi3IntervalQualifier q[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions; (void)q;
    return unsupported(c, "fmi3GetIntervalFraction");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 shifts[])
{
    (void)vr; (void)nvr; (void)shifts;
    return unsupported(c, "fmi3GetShiftDecimal");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    return unsupported(c, "fmi3GetShiftFraction");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                  const fmi3Float64 intervals[])
{
    (void)vr; (void)nvr; (void)intervals;
    return unsupported(c, "fmi3SetIntervalDecimal");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    return unsupported(c, "fmi3SetIntervalFraction");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 shifts[])
{
    (void)vr; (void)nvr; (void)shifts;
    return unsupported(c, "fmi3SetShiftDecimal");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    return unsupported(c, "fmi3SetShiftFraction");
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c) { return unsupported(c, "fmi3EnterContinuousTimeMode"); }

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean noSetPrior, fmi3Boolean *enterEventMode,
                                       fmi3Boolean *terminateSimulation)
{
    (void)noSetPrior; (void)enterEventMode; (void)terminateSimulation;
    return unsupported(c, "fmi3CompletedIntegratorStep");
}

fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 time)
{
    (void)time;
    return unsupported(c, "fmi3SetTime");
}

fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 x[], size_t nx)
{
    (void)x; (void)nx;
    return unsupported(c, "fmi3SetContinuousStates");
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 dx[], size_t nx)
{
    (void)dx; (void)nx;
    return unsupported(c, "fmi3GetContinuousStateDerivatives");
}

fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 z[], size_t nz)
{
    (void)z; (void)nz;
    return unsupported(c, "fmi3GetEventIndicators");
}

fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t nx)
{
    (void)x; (void)nx;
    return unsupported(c, "fmi3GetContinuousStates");
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 nominals[], size_t nx)
{
    (void)nominals; (void)nx;
    return unsupported(c, "fmi3GetNominalsOfContinuousStates");
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *n)
{
    (void)n;
    return unsupported(c, "fmi3GetNumberOfEventIndicators");
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *n)
{
    (void)n;
    return unsupported(c, "fmi3GetNumberOfContinuousStates");
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance c, fmi3ValueReference clock, fmi3Float64 t)
{
    (void)clock; (void)t;
    return unsupported(c, "fmi3ActivateModelPartition");
}

/* ---- co-simulation ---- */

fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues)
{
    (void)vr; (void)nvr; (void)orders; (void)values; (void)nValues;
    return unsupported(c, "fmi3GetOutputDerivatives");
}

fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 t, fmi3Float64 h, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime)
{
    Inst *m = (Inst *)c;
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK(c);
    *eventHandlingNeeded = *terminateSimulation = *earlyReturn = fmi3False;
    *lastSuccessfulTime = t;
    if (m->s.mode != MODE_STEP || h < 0) {
        log_msg(m, fmi3Error, "logStatusError", "fmi3DoStep: not in step mode or negative step size");
        return fmi3Error;
    }
    if (model_step(m->s.r, t, h)) {
        log_msg(m, fmi3Discard, "logStatusDiscard", "fmi3DoStep: discarding the step from t=%.17g", t);
        return fmi3Discard;
    }
    m->s.r[VR_TIME] = t + h;
    *lastSuccessfulTime = t + h;
    model_update(m->s.r, 1);
    return fmi3OK;
}
