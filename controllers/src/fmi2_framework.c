/* FMI 2.0 Co-Simulation glue for the CPG model (in the style of the Modelica Reference-FMUs).
 *
 * Knows nothing about the equations: it reaches the model through model.h
 * (cpg_check_parameters, cpg_initialize, cpg_do_step, cpg_update_outputs) and the
 * generated value-reference table CPG_VARIABLES in config.h (generated from
 * cpg_component/variables.py together with modelDescription.xml).
 *
 * It enforces the FMI 2.0 Co-Simulation state machine: a call that is not allowed in
 * the current state, or on a NULL instance, returns fmi2Error (and logs if it can)
 * without changing the state.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "config.h" /* includes model.h */

#define UNUSED(x) (void)(x)

typedef enum {
    ST_INSTANTIATED = 1 << 0,
    ST_INIT = 1 << 1,
    ST_STEP_COMPLETE = 1 << 2,
    ST_STEP_FAILED = 1 << 3,
    ST_TERMINATED = 1 << 4,
    ST_ERROR = 1 << 5
} FWState;

#define ANY_STATE (ST_INSTANTIATED | ST_INIT | ST_STEP_COMPLETE | ST_STEP_FAILED | ST_TERMINATED | ST_ERROR)
#define GET_STATES (ST_INIT | ST_STEP_COMPLETE | ST_STEP_FAILED | ST_TERMINATED | ST_ERROR)
#define SET_STATES (ST_INSTANTIATED | ST_INIT | ST_STEP_COMPLETE)

/* Everything an FMU state snapshot must restore. */
typedef struct {
    CPGModel model;
    FWState state;
    double start_time, stop_time;
    int stop_time_defined;
    int init_dirty; /* parameters changed in initialization mode: outputs to recompute */
} Snapshot;

#define SNAPSHOT_MAGIC (CPG_RESET_ENABLED ? 0x43504731u /* "CPG1" */ : 0x4b555231u /* "KUR1" */)

typedef struct {
    Snapshot s;
    fmi2CallbackFunctions cb;
    char *instance_name;
    int logging_on; /* logEvents enabled (debug messages with fmi2OK); warnings and errors are always logged */
} Instance;

/* ---------- memory and logging ---------- */

static void *fw_alloc(const fmi2CallbackFunctions *cb, size_t n) {
    void *p = cb && cb->allocateMemory ? cb->allocateMemory(n, 1) : calloc(n, 1);
    if (p) memset(p, 0, n);
    return p;
}

static void fw_free(const fmi2CallbackFunctions *cb, void *p) {
    if (!p) return;
    if (cb && cb->freeMemory) cb->freeMemory(p);
    else free(p);
}

static void fw_log(const Instance *c, fmi2Status status, const char *category, const char *fmt, ...) {
    char buf[512];
    va_list ap;
    if (!c || !c->cb.logger) return;
    if (status == fmi2OK && !c->logging_on) return;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    c->cb.logger(c->cb.componentEnvironment, c->instance_name, status, category, buf);
}

#define LOG_ERROR(c, ...) fw_log((c), fmi2Error, "logStatusError", __VA_ARGS__)

static const char *state_name(FWState s) {
    switch (s) {
    case ST_INSTANTIATED: return "instantiated";
    case ST_INIT: return "initializationMode";
    case ST_STEP_COMPLETE: return "stepComplete";
    case ST_STEP_FAILED: return "stepFailed";
    case ST_TERMINATED: return "terminated";
    default: return "error";
    }
}

/* NULL instance -> fmi2Error (nothing to log with); wrong state -> log and fmi2Error. */
#define CHECK(c, allowed, fname)                                                                           \
    do {                                                                                                   \
        if (!(c)) return fmi2Error;                                                                        \
        if (!((c)->s.state & (allowed))) {                                                                 \
            LOG_ERROR((c), "%s: not allowed in state %s", (fname), state_name((c)->s.state));              \
            return fmi2Error;                                                                              \
        }                                                                                                  \
    } while (0)

/* ---------- variable access through the generated table ---------- */

static void *field_ptr(Instance *c, fmi2ValueReference vr) {
    return (char *)&c->s.model + CPG_VARIABLES[vr].offset;
}

static void set_defaults(Instance *c) {
    size_t vr;
    memset(&c->s.model, 0, sizeof c->s.model);
    for (vr = 0; vr < CPG_N_VARIABLES; vr++) {
        const CPGVariableInfo *v = &CPG_VARIABLES[vr];
        if (v->kind == CPG_KIND_OUTPUT) continue;
        if (v->type == CPG_TYPE_REAL) *(double *)field_ptr(c, (fmi2ValueReference)vr) = v->start;
        else *(int *)field_ptr(c, (fmi2ValueReference)vr) = (int)v->start;
    }
    c->s.model.par.reset_enabled = CPG_RESET_ENABLED; /* structure of this FMU (config.h) */
    c->s.model.par.all_pairs = CPG_ALL_PAIRS;
    c->s.init_dirty = 1;
}

static int check_vr(Instance *c, fmi2ValueReference vr, int type, const char *fname) {
    if (vr >= CPG_N_VARIABLES) {
        LOG_ERROR(c, "%s: unknown value reference %u", fname, (unsigned)vr);
        return 0;
    }
    if (CPG_VARIABLES[vr].type != type) {
        LOG_ERROR(c, "%s: variable %s (value reference %u) has another type", fname, CPG_VARIABLES[vr].name,
                  (unsigned)vr);
        return 0;
    }
    return 1;
}

/* In initialization mode the outputs follow the parameters set so far. */
static void refresh_init_outputs(Instance *c) {
    char msg[256];
    if (c->s.state == ST_INIT && c->s.init_dirty && cpg_check_parameters(&c->s.model.par, msg, sizeof msg) == 0) {
        cpg_initialize(&c->s.model);
        c->s.init_dirty = 0;
    }
}

static fmi2Status get_values(Instance *c, const fmi2ValueReference vr[], size_t nvr, void *value, int type,
                             const char *fname) {
    size_t k;
    CHECK(c, GET_STATES, fname);
    if (nvr > 0 && (!vr || !value)) {
        LOG_ERROR(c, "%s: NULL argument", fname);
        return fmi2Error;
    }
    refresh_init_outputs(c);
    for (k = 0; k < nvr; k++) {
        if (!check_vr(c, vr[k], type, fname)) return fmi2Error;
        if (type == CPG_TYPE_REAL) ((fmi2Real *)value)[k] = *(double *)field_ptr(c, vr[k]);
        else if (type == CPG_TYPE_INTEGER) ((fmi2Integer *)value)[k] = *(int *)field_ptr(c, vr[k]);
        else ((fmi2Boolean *)value)[k] = *(int *)field_ptr(c, vr[k]) ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

/* One value; 'value' points to a double or an int. */
static fmi2Status set_one(Instance *c, fmi2ValueReference vr, int type, const void *value, const char *fname) {
    const CPGVariableInfo *v;
    char msg[384];
    if (!check_vr(c, vr, type, fname)) return fmi2Error;
    v = &CPG_VARIABLES[vr];
    if (v->kind == CPG_KIND_OUTPUT) {
        LOG_ERROR(c, "%s: %s is an output and cannot be set", fname, v->name);
        return fmi2Error;
    }
    if (c->s.state == ST_STEP_COMPLETE && v->kind == CPG_KIND_FIXED) {
        LOG_ERROR(c, "%s: %s is a fixed parameter; it can only be set before exitInitializationMode", fname,
                  v->name);
        return fmi2Error;
    }
    if (type == CPG_TYPE_REAL) {
        double *f = (double *)field_ptr(c, vr), old = *f;
        *f = *(const double *)value;
        if (c->s.state == ST_STEP_COMPLETE && v->kind == CPG_KIND_TUNABLE) {
            if (cpg_check_parameters(&c->s.model.par, msg, sizeof msg) != 0) {
                *f = old;
                LOG_ERROR(c, "%s: rejected %s: %s; keeping %s = %g", fname, v->name, msg, v->name, old);
                return fmi2Error;
            }
            cpg_update_outputs(&c->s.model);
        }
    } else {
        int *f = (int *)field_ptr(c, vr), old = *f;
        *f = type == CPG_TYPE_BOOLEAN ? (*(const int *)value != 0) : *(const int *)value;
        if (c->s.state == ST_STEP_COMPLETE && v->kind == CPG_KIND_TUNABLE) {
            if (cpg_check_parameters(&c->s.model.par, msg, sizeof msg) != 0) {
                *f = old;
                LOG_ERROR(c, "%s: rejected %s: %s; keeping %s = %d", fname, v->name, msg, v->name, old);
                return fmi2Error;
            }
            cpg_update_outputs(&c->s.model);
        }
    }
    if (v->kind != CPG_KIND_INPUT) c->s.init_dirty = 1;
    return fmi2OK;
}

/* ---------- common functions ---------- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    Instance *c = (Instance *)comp;
    size_t k;
    int events = nCategories == 0; /* no categories named: all of them (FMI 2.0, 2.1.5) */
    CHECK(c, ANY_STATE, "fmi2SetDebugLogging");
    for (k = 0; k < nCategories; k++) {
        const char *cat = categories ? categories[k] : NULL;
        if (!cat || (strcmp(cat, "logEvents") && strcmp(cat, "logStatusError") && strcmp(cat, "logStatusWarning"))) {
            LOG_ERROR(c, "fmi2SetDebugLogging: unknown log category %s", cat ? cat : "(null)");
            return fmi2Error;
        }
        if (!strcmp(cat, "logEvents")) events = 1;
    }
    c->logging_on = loggingOn && events ? 1 : 0;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    Instance *c;
    const char *name = instanceName ? instanceName : "";
    UNUSED(fmuResourceLocation);
    UNUSED(visible);
    if (functions && functions->logger) {
        const char *why = NULL;
        if (!instanceName || !instanceName[0]) why = "missing instance name";
        else if (fmuType != fmi2CoSimulation) why = "this FMU supports Co-Simulation only";
        else if (!fmuGUID || strcmp(fmuGUID, INSTANTIATION_TOKEN) != 0) why = "GUID does not match modelDescription.xml";
        if (why) {
            char buf[160];
            snprintf(buf, sizeof buf, "fmi2Instantiate: %s", why);
            functions->logger(functions->componentEnvironment, name, fmi2Error, "logStatusError", buf);
            return NULL;
        }
    } else if (!instanceName || fmuType != fmi2CoSimulation || !fmuGUID || strcmp(fmuGUID, INSTANTIATION_TOKEN) != 0) {
        return NULL;
    }
    c = (Instance *)fw_alloc(functions, sizeof(Instance));
    if (!c) return NULL;
    if (functions) c->cb = *functions;
    c->instance_name = (char *)fw_alloc(functions, strlen(name) + 1);
    if (!c->instance_name) {
        fw_free(functions, c);
        return NULL;
    }
    strcpy(c->instance_name, name);
    c->logging_on = loggingOn ? 1 : 0;
    set_defaults(c);
    c->s.state = ST_INSTANTIATED;
    return (fmi2Component)c;
}

void fmi2FreeInstance(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    fmi2CallbackFunctions cb;
    if (!c) return;
    cb = c->cb;
    fw_free(&cb, c->instance_name);
    fw_free(&cb, c);
}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    Instance *c = (Instance *)comp;
    UNUSED(toleranceDefined);
    UNUSED(tolerance);
    CHECK(c, ST_INSTANTIATED, "fmi2SetupExperiment");
    if (stopTimeDefined && stopTime < startTime) {
        LOG_ERROR(c, "fmi2SetupExperiment: stopTime %g < startTime %g", stopTime, startTime);
        return fmi2Error;
    }
    c->s.start_time = startTime;
    c->s.stop_time = stopTime;
    c->s.stop_time_defined = stopTimeDefined ? 1 : 0;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    CHECK(c, ST_INSTANTIATED, "fmi2EnterInitializationMode");
    c->s.state = ST_INIT;
    c->s.init_dirty = 1;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    char msg[384];
    CHECK(c, ST_INIT, "fmi2ExitInitializationMode");
    if (cpg_check_parameters(&c->s.model.par, msg, sizeof msg) != 0) {
        LOG_ERROR(c, "fmi2ExitInitializationMode: invalid parameter: %s", msg);
        c->s.state = ST_ERROR;
        return fmi2Error;
    }
    cpg_initialize(&c->s.model);
    c->s.init_dirty = 0;
    c->s.state = ST_STEP_COMPLETE;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    CHECK(c, ST_STEP_COMPLETE | ST_STEP_FAILED, "fmi2Terminate");
    c->s.state = ST_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    CHECK(c, ANY_STATE, "fmi2Reset");
    set_defaults(c);
    c->s.start_time = 0.0;
    c->s.stop_time = 0.0;
    c->s.stop_time_defined = 0;
    c->s.state = ST_INSTANTIATED;
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    return get_values((Instance *)comp, vr, nvr, value, CPG_TYPE_REAL, "fmi2GetReal");
}

fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    return get_values((Instance *)comp, vr, nvr, value, CPG_TYPE_INTEGER, "fmi2GetInteger");
}

fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    return get_values((Instance *)comp, vr, nvr, value, CPG_TYPE_BOOLEAN, "fmi2GetBoolean");
}

fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    Instance *c = (Instance *)comp;
    UNUSED(vr);
    UNUSED(value);
    CHECK(c, GET_STATES, "fmi2GetString");
    if (nvr > 0) {
        LOG_ERROR(c, "fmi2GetString: this FMU has no String variables");
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    Instance *c = (Instance *)comp;
    size_t k;
    CHECK(c, SET_STATES, "fmi2SetReal");
    if (nvr > 0 && (!vr || !value)) {
        LOG_ERROR(c, "fmi2SetReal: NULL argument");
        return fmi2Error;
    }
    for (k = 0; k < nvr; k++) {
        double x = value[k];
        if (set_one(c, vr[k], CPG_TYPE_REAL, &x, "fmi2SetReal") != fmi2OK) return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    Instance *c = (Instance *)comp;
    size_t k;
    CHECK(c, SET_STATES, "fmi2SetInteger");
    if (nvr > 0 && (!vr || !value)) {
        LOG_ERROR(c, "fmi2SetInteger: NULL argument");
        return fmi2Error;
    }
    for (k = 0; k < nvr; k++) {
        int x = value[k];
        if (set_one(c, vr[k], CPG_TYPE_INTEGER, &x, "fmi2SetInteger") != fmi2OK) return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    Instance *c = (Instance *)comp;
    size_t k;
    CHECK(c, SET_STATES, "fmi2SetBoolean");
    if (nvr > 0 && (!vr || !value)) {
        LOG_ERROR(c, "fmi2SetBoolean: NULL argument");
        return fmi2Error;
    }
    for (k = 0; k < nvr; k++) {
        int x = value[k] ? 1 : 0;
        if (set_one(c, vr[k], CPG_TYPE_BOOLEAN, &x, "fmi2SetBoolean") != fmi2OK) return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    Instance *c = (Instance *)comp;
    UNUSED(vr);
    UNUSED(value);
    CHECK(c, SET_STATES, "fmi2SetString");
    if (nvr > 0) {
        LOG_ERROR(c, "fmi2SetString: this FMU has no String variables");
        return fmi2Error;
    }
    return fmi2OK;
}

/* ---------- FMU state (the model is plain data, so a snapshot is a copy) ---------- */

#define FMUSTATE_STATES (ST_INSTANTIATED | ST_INIT | ST_STEP_COMPLETE | ST_STEP_FAILED | ST_TERMINATED | ST_ERROR)

fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate) {
    Instance *c = (Instance *)comp;
    CHECK(c, FMUSTATE_STATES, "fmi2GetFMUstate");
    if (!FMUstate) {
        LOG_ERROR(c, "fmi2GetFMUstate: NULL argument");
        return fmi2Error;
    }
    if (!*FMUstate) {
        *FMUstate = fw_alloc(&c->cb, sizeof(Snapshot));
        if (!*FMUstate) {
            LOG_ERROR(c, "fmi2GetFMUstate: out of memory");
            return fmi2Error;
        }
    }
    memcpy(*FMUstate, &c->s, sizeof(Snapshot));
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate FMUstate) {
    Instance *c = (Instance *)comp;
    CHECK(c, FMUSTATE_STATES, "fmi2SetFMUstate");
    if (!FMUstate) {
        LOG_ERROR(c, "fmi2SetFMUstate: NULL state");
        return fmi2Error;
    }
    memcpy(&c->s, FMUstate, sizeof(Snapshot));
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate) {
    Instance *c = (Instance *)comp;
    CHECK(c, FMUSTATE_STATES, "fmi2FreeFMUstate");
    if (FMUstate && *FMUstate) {
        fw_free(&c->cb, *FMUstate);
        *FMUstate = NULL;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate FMUstate, size_t *size) {
    Instance *c = (Instance *)comp;
    UNUSED(FMUstate);
    CHECK(c, FMUSTATE_STATES, "fmi2SerializedFMUstateSize");
    if (!size) {
        LOG_ERROR(c, "fmi2SerializedFMUstateSize: NULL argument");
        return fmi2Error;
    }
    *size = sizeof(unsigned) + sizeof(Snapshot);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
    Instance *c = (Instance *)comp;
    unsigned magic = SNAPSHOT_MAGIC;
    CHECK(c, FMUSTATE_STATES, "fmi2SerializeFMUstate");
    if (!FMUstate || !serializedState || size < sizeof magic + sizeof(Snapshot)) {
        LOG_ERROR(c, "fmi2SerializeFMUstate: NULL state or buffer too small");
        return fmi2Error;
    }
    memcpy(serializedState, &magic, sizeof magic);
    memcpy(serializedState + sizeof magic, FMUstate, sizeof(Snapshot));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    Instance *c = (Instance *)comp;
    unsigned magic = 0;
    CHECK(c, FMUSTATE_STATES, "fmi2DeSerializeFMUstate");
    if (!serializedState || !FMUstate || size != sizeof magic + sizeof(Snapshot)) {
        LOG_ERROR(c, "fmi2DeSerializeFMUstate: NULL argument or wrong size");
        return fmi2Error;
    }
    memcpy(&magic, serializedState, sizeof magic);
    if (magic != SNAPSHOT_MAGIC) {
        LOG_ERROR(c, "fmi2DeSerializeFMUstate: not a state of this FMU");
        return fmi2Error;
    }
    if (!*FMUstate) *FMUstate = fw_alloc(&c->cb, sizeof(Snapshot));
    if (!*FMUstate) {
        LOG_ERROR(c, "fmi2DeSerializeFMUstate: out of memory");
        return fmi2Error;
    }
    memcpy(*FMUstate, serializedState + sizeof magic, sizeof(Snapshot));
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component comp, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    Instance *c = (Instance *)comp;
    UNUSED(vUnknown_ref);
    UNUSED(nUnknown);
    UNUSED(vKnown_ref);
    UNUSED(nKnown);
    UNUSED(dvKnown);
    UNUSED(dvUnknown);
    if (!c) return fmi2Error;
    LOG_ERROR(c, "fmi2GetDirectionalDerivative: not provided (providesDirectionalDerivative = false)");
    return fmi2Error;
}

/* ---------- Model Exchange: not supported ---------- */

#define NOT_ME(c, fname)                                                                                   \
    do {                                                                                                   \
        if (!(c)) return fmi2Error;                                                                        \
        LOG_ERROR((Instance *)(c), "%s: this is a Co-Simulation FMU", fname);                             \
        return fmi2Error;                                                                                  \
    } while (0)

fmi2Status fmi2EnterEventMode(fmi2Component c) { NOT_ME(c, "fmi2EnterEventMode"); }

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *fmi2eventInfo) {
    UNUSED(fmi2eventInfo);
    NOT_ME(c, "fmi2NewDiscreteStates");
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) { NOT_ME(c, "fmi2EnterContinuousTimeMode"); }

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    UNUSED(noSetFMUStatePriorToCurrentPoint);
    UNUSED(enterEventMode);
    UNUSED(terminateSimulation);
    NOT_ME(c, "fmi2CompletedIntegratorStep");
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    UNUSED(time);
    NOT_ME(c, "fmi2SetTime");
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    UNUSED(x);
    UNUSED(nx);
    NOT_ME(c, "fmi2SetContinuousStates");
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    UNUSED(derivatives);
    UNUSED(nx);
    NOT_ME(c, "fmi2GetDerivatives");
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    UNUSED(eventIndicators);
    UNUSED(ni);
    NOT_ME(c, "fmi2GetEventIndicators");
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    UNUSED(x);
    UNUSED(nx);
    NOT_ME(c, "fmi2GetContinuousStates");
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    UNUSED(x_nominal);
    UNUSED(nx);
    NOT_ME(c, "fmi2GetNominalsOfContinuousStates");
}

/* ---------- Co-Simulation ---------- */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    Instance *c = (Instance *)comp;
    UNUSED(vr);
    UNUSED(nvr);
    UNUSED(order);
    UNUSED(value);
    if (!c) return fmi2Error;
    LOG_ERROR(c, "fmi2SetRealInputDerivatives: not supported (canInterpolateInputs = false)");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    Instance *c = (Instance *)comp;
    UNUSED(vr);
    UNUSED(nvr);
    UNUSED(order);
    UNUSED(value);
    if (!c) return fmi2Error;
    LOG_ERROR(c, "fmi2GetRealOutputDerivatives: not supported (maxOutputDerivativeOrder = 0)");
    return fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    Instance *c = (Instance *)comp;
    double t_expected, tol;
    UNUSED(noSetFMUStatePriorToCurrentPoint);
    CHECK(c, ST_STEP_COMPLETE, "fmi2DoStep");
    if (!(communicationStepSize > 0.0) || !isfinite(communicationStepSize)) {
        LOG_ERROR(c, "fmi2DoStep: communicationStepSize = %g s must be > 0", communicationStepSize);
        return fmi2Error;
    }
    t_expected = c->s.start_time + cpg_elapsed(&c->s.model);
    tol = 1e-3 * communicationStepSize;
    if (fabs(currentCommunicationPoint - t_expected) > tol) {
        LOG_ERROR(c, "fmi2DoStep: currentCommunicationPoint = %.17g s, expected %.17g s", currentCommunicationPoint,
                  t_expected);
        return fmi2Error;
    }
    if (c->s.stop_time_defined && currentCommunicationPoint + communicationStepSize > c->s.stop_time + tol) {
        LOG_ERROR(c, "fmi2DoStep: step to %.17g s passes stopTime %.17g s",
                  currentCommunicationPoint + communicationStepSize, c->s.stop_time);
        return fmi2Error;
    }
    if (c->logging_on) {
        int before[CPG_N_LIMBS], i;
        for (i = 0; i < CPG_N_LIMBS; i++) before[i] = c->s.model.out.landings[i];
        cpg_do_step(&c->s.model, communicationStepSize);
        for (i = 0; i < CPG_N_LIMBS; i++)
            if (c->s.model.out.landings[i] != before[i])
                fw_log(c, fmi2OK, "logEvents", "t = %.6f s: limb %d landed at phase %.6f rad%s",
                       c->s.start_time + cpg_elapsed(&c->s.model), i + 1, c->s.model.out.phi_land[i],
                       CPG_RESET_ENABLED ? ", reset to phi_AEP" : " (no reset)");
    } else {
        cpg_do_step(&c->s.model, communicationStepSize);
    }
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component comp) {
    Instance *c = (Instance *)comp;
    if (!c) return fmi2Error;
    LOG_ERROR(c, "fmi2CancelStep: doStep is synchronous; nothing to cancel");
    return fmi2Error;
}

fmi2Status fmi2GetStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Status *value) {
    Instance *c = (Instance *)comp;
    UNUSED(s);
    UNUSED(value);
    CHECK(c, ST_STEP_COMPLETE | ST_STEP_FAILED | ST_TERMINATED, "fmi2GetStatus");
    return fmi2Discard; /* doStep is synchronous: no pending status */
}

fmi2Status fmi2GetRealStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Real *value) {
    Instance *c = (Instance *)comp;
    CHECK(c, ST_STEP_COMPLETE | ST_STEP_FAILED | ST_TERMINATED, "fmi2GetRealStatus");
    if (s == fmi2LastSuccessfulTime && value) {
        *value = c->s.start_time + cpg_elapsed(&c->s.model);
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Integer *value) {
    Instance *c = (Instance *)comp;
    UNUSED(s);
    UNUSED(value);
    CHECK(c, ST_STEP_COMPLETE | ST_STEP_FAILED | ST_TERMINATED, "fmi2GetIntegerStatus");
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Boolean *value) {
    Instance *c = (Instance *)comp;
    CHECK(c, ST_STEP_COMPLETE | ST_STEP_FAILED | ST_TERMINATED, "fmi2GetBooleanStatus");
    if (s == fmi2Terminated && value) {
        *value = fmi2False; /* the CPG never asks to stop */
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component comp, const fmi2StatusKind s, fmi2String *value) {
    Instance *c = (Instance *)comp;
    UNUSED(s);
    UNUSED(value);
    CHECK(c, ST_STEP_COMPLETE | ST_STEP_FAILED | ST_TERMINATED, "fmi2GetStringStatus");
    return fmi2Discard;
}
